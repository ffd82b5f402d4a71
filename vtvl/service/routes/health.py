"""/v1/health: is the service up, which schema, which mode (no token needed)."""
from __future__ import annotations

from fastapi import APIRouter, Request

from vtvl.service.models import Health, TaskCounts

router = APIRouter(prefix="/v1", tags=["health"])


@router.get("/health", response_model=Health)
def health(request: Request) -> Health:
    import vtvl
    store, cfg = request.app.state.store, request.app.state.config
    counts = dict(store._conn().execute("SELECT state, COUNT(*) FROM tasks GROUP BY state").fetchall())
    return Health(status="ok", version=vtvl.__version__, schema_version=store.schema_version,
                  local_mode=cfg.local_mode, lcm=cfg.lcm_url, lcm_live=request.app.state.relay.live,
                  sse_clients=sum(len(q) for q in request.app.state.relay.queues.values()),
                  lcm_messages=request.app.state.relay.subscriber.received if request.app.state.relay.subscriber else 0,
                  tasks=TaskCounts(**{k: int(counts.get(k, 0)) for k in ("pending", "running", "complete",
                                                                              "failed")}))
