"""The app factory and `vtvl serve`.

:func:`create_app` builds everything from a :class:`ServiceConfig` (no
import-time globals): the store on the configured database (migrated on
open), the LCM relay (started with the app, if ``lcm_url`` is set), the
routes. Each test builds its own app on its own temporary database.
`vtvl serve` is in :mod:`vtvl.service.cli`.
"""
from __future__ import annotations

import asyncio
import contextlib
import logging
import re
import sys
from collections import OrderedDict

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from fastapi.responses import JSONResponse

from vtvl.service.config import ServiceConfig, load_config
from vtvl.service.limits import BodySizeLimit
from vtvl.service.relay import Relay

log = logging.getLogger("vtvl.service")

LOCAL_MODE_BANNER = ("\n" + "!" * 78 + "\n"
                     "!!  vtvl service: NO API TOKEN CONFIGURED - LOCAL SINGLE-USER MODE.\n"
                     "!!  Every request is the user 'local' and may submit and cancel studies.\n"
                     "!!  Bind to loopback only, or list [[tokens]] in the configuration file.\n"
                     + "!" * 78 + "\n")


class _Cache:
    """A few finished reports (they take a flight per objective to draw)."""

    def __init__(self, size: int = 8):
        self.size, self.items = size, OrderedDict()

    def get(self, key):
        if key in self.items:
            self.items.move_to_end(key)
            return self.items[key]
        return None

    def put(self, key, value) -> None:
        self.items[key] = value
        self.items.move_to_end(key)
        while len(self.items) > self.size:
            self.items.popitem(last=False)


def create_app(config: ServiceConfig | None = None) -> FastAPI:
    from vtvl.service.designs import DesignCache
    from vtvl.service.routes import designs, health, me, studies, ui
    from vtvl.study.store import Store
    cfg = config or ServiceConfig()
    relay = Relay(cfg.lcm_url)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        if cfg.local_mode:
            log.warning(LOCAL_MODE_BANNER)
            sys.stderr.write(LOCAL_MODE_BANNER)
            sys.stderr.flush()
        relay.start(asyncio.get_running_loop())
        try:
            yield
        finally:
            relay.stop()

    import vtvl
    app = FastAPI(title="vtvl design-study service", version=vtvl.__version__, lifespan=lifespan,
                  description="Submit VTVL co-design studies, follow their progress, fetch Pareto sets and reports.")
    app.state.config = cfg
    app.state.store = Store(cfg.db)
    app.state.relay = relay
    app.state.reports = _Cache()
    app.state.designs = DesignCache()

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        detail = []
        for e in exc.errors():
            loc = list(e.get("loc", ()))
            detail.append({"loc": loc, "path": ".".join(str(x) for x in loc[1:]), "msg": e.get("msg", ""),
                           "type": e.get("type", "")})
        return JSONResponse(status_code=422, content={"detail": detail})

    allow: list = []  # (path regex, methods) of the documented routes, built on the first 405

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        if exc.status_code == 405:  # Allow: every method of every route on this path, not the first one's
            if not allow:
                for path, ops in app.openapi()["paths"].items():
                    rx = re.compile("^" + re.sub(r"\\\{[^/]+?\\\}", "[^/]+", re.escape(path)) + "$")
                    methods = {m.upper() for m in ops}
                    allow.append((rx, methods | ({"HEAD"} if "GET" in methods else set())))
            methods = set().union(*[m for rx, m in allow if rx.match(request.url.path)])
            if methods:
                exc.headers = {**(exc.headers or {}), "Allow": ", ".join(sorted(methods))}
        return await http_exception_handler(request, exc)

    app.include_router(health.router)
    app.include_router(studies.router)
    app.include_router(designs.router)
    app.include_router(me.router)
    app.include_router(ui.router)
    app.add_middleware(BodySizeLimit, max_bytes=cfg.max_body_bytes)
    return app
