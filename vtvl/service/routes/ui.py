"""/ui: the browser dashboard - plain HTML and JavaScript modules from vtvl/service/ui/, and Plotly's
bundled plotly.min.js served from the installed plotly package (nothing is fetched from another host).

The page uses the REST and SSE routes like any client (vtvl/service/ui/api.js); these routes only serve
its files, to anyone (they hold no data), outside the OpenAPI document.
"""
from __future__ import annotations

import importlib.resources
from functools import lru_cache
from pathlib import Path

from fastapi import APIRouter, HTTPException
from fastapi.responses import FileResponse, RedirectResponse, Response

router = APIRouter(include_in_schema=False)

UI_DIR = Path(str(importlib.resources.files("vtvl.service").joinpath("ui")))  # the page's files, package data
TYPES = {".js": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8",
         ".html": "text/html; charset=utf-8"}
# the page's own files are small and change with the package: revalidated; plotly's is versioned by its package
HEADERS = {"Cache-Control": "no-cache", "X-Content-Type-Options": "nosniff"}
CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; "
       "connect-src 'self'; object-src 'none'; base-uri 'none'; frame-ancestors 'none'")


@lru_cache(maxsize=1)
def plotly_js() -> Path:
    """plotly.min.js of the installed plotly package (its offline bundle)."""
    try:
        path = Path(str(importlib.resources.files("plotly").joinpath("package_data", "plotly.min.js")))
    except ModuleNotFoundError as e:  # pragma: no cover - plotly is a dependency of vtvl
        raise RuntimeError("the dashboard needs the plotly package (pip install plotly)") from e
    if not path.is_file():
        raise RuntimeError(f"the plotly package has no bundled plotly.min.js at {path.name}")
    return path


@router.get("/ui")
def index() -> Response:
    return FileResponse(UI_DIR / "index.html", media_type=TYPES[".html"],
                        headers={**HEADERS, "Content-Security-Policy": CSP})


@router.get("/ui/")
def index_slash() -> Response:
    return RedirectResponse("/ui", status_code=308)


@router.get("/favicon.ico")
def favicon() -> Response:
    return Response(status_code=204)  # no icon; a browser asks for one on any page of the service


@router.get("/ui/static/plotly.min.js")
def plotly() -> Response:
    from plotly.offline import get_plotlyjs_version
    return FileResponse(plotly_js(), media_type=TYPES[".js"],
                        headers={"Cache-Control": "max-age=86400", "X-Content-Type-Options": "nosniff",
                                 "X-Plotly-Version": get_plotlyjs_version()})


@router.get("/ui/static/{name}")
def static(name: str) -> Response:
    path = UI_DIR / name
    if "/" in name or name.startswith(".") or path.suffix not in TYPES or not path.is_file():
        raise HTTPException(status_code=404, detail=f"no file {name!r} in the dashboard")
    return FileResponse(path, media_type=TYPES[path.suffix], headers=HEADERS)
