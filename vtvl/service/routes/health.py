"""/v1/health: is the service up, which schema (no token needed); details for a token that may see them.

Without a valid token (when tokens are configured) the answer is ``status``
(``ok``, or ``down`` with a 503 when the store cannot be read) and the
store's ``schema_version`` only: nothing about other owners' queues or where
LCM runs. An admin token (or local mode) sees everything.
"""
from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from vtvl.service.auth import MaybePrincipal
from vtvl.service.deps import ConfigDep, RelayDep, StoreDep
from vtvl.service.models import Health, TaskCounts

router = APIRouter(prefix="/v1", tags=["health"])


@router.get("/health", response_model=Health, response_model_exclude_none=True,
            responses={503: {"model": Health, "description": "the store cannot be read"}})
def health(store: StoreDep, cfg: ConfigDep, relay: RelayDep, who: MaybePrincipal):
    import vtvl
    try:
        schema_version = store.schema_version
        counts = store.queue_counts() if who is not None and (cfg.local_mode or who.sees_all) else None
    except Exception:  # noqa: BLE001 - the store is gone: say so, with nothing else
        return JSONResponse(status_code=503, content={"status": "down"})
    out = Health(status="ok", schema_version=schema_version)
    if who is None:
        return out
    out.version, out.local_mode, out.lcm_live = vtvl.__version__, cfg.local_mode, relay.live
    out.sse_clients, out.sse_dropped = relay.clients, relay.dropped
    out.lcm_messages = relay.subscriber.received if relay.subscriber else 0
    if counts is not None:
        out.lcm, out.tasks = cfg.lcm_url, TaskCounts(**counts)
    return out
