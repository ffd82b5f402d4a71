"""/v1/health: is the service up, which schema, which mode (no token needed)."""
from __future__ import annotations

from fastapi import APIRouter, Request

from vtvl.service.models import Health, TaskCounts

router = APIRouter(prefix="/v1", tags=["health"])


@router.get("/health", response_model=Health)
def health(request: Request) -> Health:
    import vtvl
    store, cfg, relay = request.app.state.store, request.app.state.config, request.app.state.relay
    return Health(status="ok", version=vtvl.__version__, schema_version=store.schema_version,
                  local_mode=cfg.local_mode, lcm=cfg.lcm_url, lcm_live=relay.live,
                  sse_clients=sum(len(q) for q in relay.queues.values()),
                  lcm_messages=relay.subscriber.received if relay.subscriber else 0,
                  tasks=TaskCounts(**store.queue_counts()))
