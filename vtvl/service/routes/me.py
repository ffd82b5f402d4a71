"""/v1/me: who the caller's token is and what it may do (the dashboard hides what the scope forbids)."""
from __future__ import annotations

from fastapi import APIRouter

from vtvl.service.auth import CurrentPrincipal
from vtvl.service.deps import ConfigDep
from vtvl.service.models import Me

router = APIRouter(prefix="/v1", tags=["health"])


@router.get("/me", response_model=Me, responses={401: {"description": "missing or unknown token"}})
async def me(who: CurrentPrincipal, cfg: ConfigDep) -> Me:
    """The token's name and scope (local mode: 'local', submit)."""
    return Me(name=who.name, scope=who.scope, can_submit=who.can_submit, sees_all=who.sees_all,
              local_mode=cfg.local_mode)
