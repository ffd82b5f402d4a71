"""Response schemas of the REST API (one family per resource).

One policy for non-finite numbers in every JSON response, event streams
included: they are sent as ``null`` (:func:`finite`); the store alone keeps
them tagged, for an exact round trip.
"""
from __future__ import annotations

import math
from typing import Any, Literal, Optional

from pydantic import BaseModel, Field

State = Literal["pending", "running", "complete", "failed", "cancelled"]


def finite(x: Any) -> Any:
    """JSON-safe: non-finite floats become None, recursively (responses never carry NaN)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    return x


class TaskCounts(BaseModel):
    pending: int = 0
    running: int = 0
    complete: int = 0
    failed: int = 0


class StudyCreated(BaseModel):
    id: int
    name: str
    state: State
    tasks: int = Field(description="tasks planned (integer values x Pareto points)")
    evaluations_planned: int = Field(description="upper bound: optimizer budget x batch size x tasks")
    existing: bool = Field(description="true when this owner had submitted the same study: its id is returned")
    location: str


class StudySummary(BaseModel):
    id: int
    name: str
    owner: Optional[str]
    state: State
    created_at: float
    updated_at: float
    tasks: TaskCounts


class StudyPage(BaseModel):
    items: list[StudySummary]
    total: int
    limit: int
    offset: int
    next: Optional[str] = Field(description="the next page's URL, if any")


class RunningTask(BaseModel):
    task_id: int
    task_key: str
    attempts: int
    lease_owner: Optional[str]
    iteration: Optional[int] = None
    evaluations_done: Optional[int] = None
    evaluations_total: Optional[int] = None
    best_objective: Optional[float] = None
    seconds_left: Optional[float] = Field(None, description="time left of this task at its measured rate "
                                                            "(an upper bound: the planner's budget)")
    seconds_per_evaluation: Optional[float] = None


class Progress(BaseModel):
    tasks_total: int
    tasks_ended: int
    fraction: float = Field(description="tasks ended / tasks, plus the running tasks' evaluation fractions")
    evaluations_stored: int
    evaluations_planned: Optional[int]
    flight_seconds_planned: Optional[float] = Field(None, description="the cost bound's measure: planned "
                                                                      "flights x simulated seconds a flight")
    last_event_id: int = Field(description="the newest stored event (SSE id)")
    running: list[RunningTask]
    seconds_left: Optional[float] = Field(None, description="time left of the study: the running tasks' and the "
                                                            "pending ones at the same pace")


class BestPoint(BaseModel):
    metric: str
    value: Optional[float]
    task_id: int
    design: dict[str, Optional[float]]
    objectives: dict[str, Optional[float]]


class ParetoSummary(BaseModel):
    points: int = Field(description="non-dominated feasible points")
    hypervolume: Optional[float]
    reference_point: list[Optional[float]]


class TaskError(BaseModel):
    task_id: int
    task_key: str
    state: str
    error: str


class StudyDetail(StudySummary):
    objectives: list[str]
    progress: Progress
    best: list[BestPoint]
    pareto: ParetoSummary
    errors: list[TaskError]
    links: dict[str, str]


class ParetoPoint(BaseModel):
    task_id: int
    design: dict[str, Optional[float]]
    objectives: dict[str, Optional[float]]
    constraints: dict[str, Any] = Field(description="label -> {value, lower, upper, g} (g <= 0: feasible)")
    reported: dict[str, Optional[float]] = Field(description="beside the results: solve times, T/W, ...")
    feasible: bool
    dominated: bool
    heldout: Optional[dict[str, Any]] = Field(None, description="the point on the validation seeds beside the "
                                              "baseline design: per objective train, heldout, delta [delta_lo, "
                                              "delta_hi], p-values; failed and stable flights (null: not validated)")
    heldout_columns: dict[str, Any] = Field(default_factory=dict, description="train_<m>, heldout_<m>, "
                                            "heldout_delta_<m>[_lo|_hi], converged, convergence (as pareto.csv)")
    convergence: Optional[dict[str, Any]] = Field(None, description="vtvl's convergence record of the task: "
                                                  "converged, reason, projected_gradient, tolerance, gradients, "
                                                  "last_step (null: unknown)")


class TaskResult(BaseModel):
    task_id: int
    task_key: str
    state: str
    converged: Optional[bool] = Field(None, description="vtvl's verdict (null: not finished or unknown)")
    convergence: Optional[dict[str, Any]] = None
    verdict: str


class ParetoJson(BaseModel):
    study_id: int
    objectives: list[str]
    points: list[ParetoPoint]
    tasks: list[TaskResult] = Field(default_factory=list, description="every task's convergence verdict")
    export_verdict: Optional[dict[str, Any]] = Field(None, description="the held-out export rule on the "
                                                     "selected point: export, reason, better, worse")


class Cancelled(BaseModel):
    id: int
    state: State
    tasks: TaskCounts


class Health(BaseModel):
    """Without a token (when tokens are configured) only ``status`` and ``schema_version``; an admin
    token (or local mode) sees everything; another valid token all but the LCM URL and the queue."""
    status: Literal["ok", "down"]
    schema_version: Optional[int] = Field(None, description="the store's schema (PRAGMA user_version)")
    version: Optional[str] = None
    local_mode: Optional[bool] = None
    lcm_live: Optional[bool] = None
    lcm: Optional[str] = Field(None, description="the LCM URL (admin)")
    sse_clients: Optional[int] = Field(None, description="open event streams")
    sse_dropped: Optional[int] = Field(None, description="live copies a full relay queue dropped (the store "
                                                         "fills them in)")
    lcm_messages: Optional[int] = Field(None, description="progress messages received on LCM since start")
    tasks: Optional[TaskCounts] = Field(None, description="tasks of every owner by state (admin)")
