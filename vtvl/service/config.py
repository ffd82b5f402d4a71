"""Service configuration: a TOML file (``deploy/config.example.toml``) read into pydantic models.

Every setting has a default, so ``vtvl serve --db FILE`` runs without a file.
API tokens are listed under ``[[tokens]]``, each with a ``name`` (the owner
of the studies it submits), a ``scope`` (``submit``, ``read`` or ``admin``)
and either the token itself (``token``) or its SHA-256 (``token_sha256``, so
the file need not hold the secret). No token at all means local single-user
mode: every request is the user ``local`` with the ``submit`` scope.
"""
from __future__ import annotations

import hashlib
import tomllib
from pathlib import Path
from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, model_validator

from vtvl import resources

# the analytic problems with known optima; rosenbrock_failing (a simulator that raises on purpose) is
# test-only and must be allowed explicitly
DEFAULT_EVALUATORS = ["vtvl.study.evaluate:closed_loop", "vtvl.study.analytic:rosenbrock",
                      "vtvl.study.analytic:two_quadratics"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TokenConfig(_Model):
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")
    scope: Literal["submit", "read", "admin"] = "submit"
    token: Optional[str] = Field(default=None, min_length=16)
    token_sha256: Optional[str] = Field(default=None, pattern=r"^[0-9a-f]{64}$")

    @model_validator(mode="after")
    def _one_secret(self):
        if (self.token is None) == (self.token_sha256 is None):
            raise ValueError(f"token {self.name!r}: give exactly one of 'token' and 'token_sha256'")
        return self

    @property
    def digest(self) -> str:
        return self.token_sha256 or hashlib.sha256(self.token.encode()).hexdigest()


class ServiceConfig(_Model):
    db: str = "studies.db"                      # the SQLite store (also the queue the workers claim from)
    host: str = "127.0.0.1"
    port: int = Field(default=8720, ge=0, le=65535)
    lcm_url: Optional[str] = None               # subscribe to worker progress here; None: the store only
    max_body_bytes: int = Field(default=1 << 20, ge=1024)   # request bodies above: 413
    max_queued_per_token: int = Field(default=8, ge=1)      # pending + running studies per owner; above: 429
    max_tasks_per_study: int = Field(default=256, ge=1)
    max_evaluations_per_task: int = Field(default=500, ge=1)  # the optimizer's budget
    max_seeds: int = Field(default=64, ge=1)
    # work bounds: a study costs planned flights (the planner's evaluations) x simulated seconds per flight
    max_flight_duration_s: float = Field(default=600.0, gt=0)        # one flight's simulated length [s]
    max_flight_seconds_per_study: float = Field(default=2e6, gt=0)   # planned flights x flight seconds
    max_flight_seconds_per_token: float = Field(default=1e7, gt=0)   # summed over an owner's queued studies
    page_size_max: int = Field(default=200, ge=1)
    # relative base paths of submitted studies start here and must stay inside files_root (default:
    # the shipped jobs/studies and jobs/, see vtvl.resources)
    study_dir: str = Field(default_factory=lambda: str(resources.studies_dir()))
    files_root: str = Field(default_factory=lambda: str(resources.jobs_dir()))
    allowed_evaluators: list[str] = Field(default_factory=lambda: list(DEFAULT_EVALUATORS))
    sse_poll_s: float = Field(default=1.0, gt=0)      # the store is read at least this often per SSE client
    sse_keepalive_s: float = Field(default=15.0, gt=0)
    sse_max_stream_s: float = Field(default=600.0, gt=0)  # a stream ends after this; clients resume (Last-Event-ID)
    max_flights_per_study: int = Field(default=100, ge=0)  # flights on demand (the dashboard's) a study may ask
    report_trajectories: bool = True                  # fly the best point per objective for the report
    tokens: list[TokenConfig] = Field(default_factory=list)

    @model_validator(mode="after")
    def _unique(self):
        names = [t.name for t in self.tokens]
        digests = [t.digest for t in self.tokens]
        if len(set(digests)) != len(digests):
            raise ValueError("two tokens share one secret")
        if len(set(names)) != len(names):
            raise ValueError("token names must be unique (a name owns studies)")
        return self

    @property
    def local_mode(self) -> bool:
        return not self.tokens


def load_config(path: Optional[str | Path] = None, **overrides) -> ServiceConfig:
    """The configuration of a TOML file (its [service] table and [[tokens]]), with overrides on top."""
    data: dict = {}
    if path is not None:
        raw = tomllib.loads(Path(path).read_text())
        unknown = set(raw) - {"service", "tokens"}
        if unknown:
            raise ValueError(f"{path}: unknown table(s) {', '.join(sorted(unknown))} (have [service], [[tokens]])")
        data.update(raw.get("service", {}))
        if "tokens" in raw:
            data["tokens"] = raw["tokens"]
        base = Path(path).resolve().parent
        if "db" in data and not Path(data["db"]).is_absolute():
            data["db"] = str(base / data["db"])
    data.update({k: v for k, v in overrides.items() if v is not None})
    return ServiceConfig.model_validate(data)
