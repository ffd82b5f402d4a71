"""Bearer API tokens: who is asking, and what may they do.

A request names its token in ``Authorization: Bearer <token>``; the token's
SHA-256 is looked up among the configured ones (constant-time compare).
Scopes: ``read`` sees its owner's studies, ``submit`` also submits and
cancels them, ``admin`` sees and cancels every study. A missing or unknown
token is 401; a token without the scope for the action is 403; another
owner's study is 404 (its existence is not disclosed). With no token
configured the service runs in local single-user mode: every request is
``local`` with the ``submit`` scope.
"""
from __future__ import annotations

import hashlib
import hmac
from dataclasses import dataclass
from typing import Annotated, Optional

from fastapi import Depends, HTTPException, Request

from vtvl.service.deps import ConfigDep

LOCAL_USER = "local"


@dataclass(frozen=True)
class Principal:
    name: str
    scope: str  # read | submit | admin

    @property
    def can_submit(self) -> bool:
        return self.scope in ("submit", "admin")

    @property
    def sees_all(self) -> bool:
        return self.scope == "admin"

    def owns(self, owner: Optional[str]) -> bool:
        return self.sees_all or owner == self.name


def _unauthorized(msg: str) -> HTTPException:
    return HTTPException(status_code=401, detail=msg, headers={"WWW-Authenticate": "Bearer"})


def _principal(request: Request, cfg) -> Principal:
    if cfg.local_mode:
        return Principal(LOCAL_USER, "submit")
    header = request.headers.get("authorization")
    if not header:
        raise _unauthorized("missing bearer token (Authorization: Bearer <token>)")
    scheme, _, token = header.partition(" ")
    token = token.strip()
    if scheme.lower() != "bearer" or not token:
        raise _unauthorized("the Authorization header must be 'Bearer <token>'")
    digest = hashlib.sha256(token.encode("utf-8", "surrogateescape")).hexdigest()
    found = None
    for t in cfg.tokens:  # every entry compared: the time does not tell which one matched
        if hmac.compare_digest(t.digest, digest):
            found = t
    if found is None:
        raise _unauthorized("unknown token")
    return Principal(found.name, found.scope)


async def principal(request: Request, cfg: ConfigDep) -> Principal:
    """The caller (async: a hash and a compare need no thread of the pool)."""
    return _principal(request, cfg)


async def optional_principal(request: Request, cfg: ConfigDep) -> Optional[Principal]:
    """The caller if it named a valid token (or in local mode), else None: for routes open to anyone."""
    try:
        return _principal(request, cfg)
    except HTTPException:
        return None


async def submitter(who: Annotated[Principal, Depends(principal)]) -> Principal:
    if not who.can_submit:
        raise HTTPException(status_code=403, detail=f"token {who.name!r} is read-only: it cannot submit or cancel")
    return who


CurrentPrincipal = Annotated[Principal, Depends(principal)]
MaybePrincipal = Annotated[Optional[Principal], Depends(optional_principal)]
CurrentSubmitter = Annotated[Principal, Depends(submitter)]
