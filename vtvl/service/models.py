"""Response schemas of the REST API (one family per resource).

One policy for non-finite numbers in every JSON response, event streams
included: they are sent as ``null`` (:func:`vtvl.study.model.json_safe`); the store alone keeps
them tagged, for an exact round trip.
"""
from __future__ import annotations

from typing import Any, Literal, Optional

from pydantic import BaseModel, Field


State = Literal["pending", "running", "complete", "failed", "cancelled"]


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


class ProgressSummary(BaseModel):
    tasks_total: int
    tasks_ended: int
    fraction: float = Field(description="tasks ended / tasks (the study's own read adds the running tasks' "
                                        "evaluation fractions)")
    evaluations_stored: int
    evaluations_planned: Optional[int]
    seconds_left: Optional[float] = Field(None, description="time left of the study [s]: the running tasks' cost-"
                                                            "model estimates at their measured pace and the pending "
                                                            "ones at the same pace; null until a task has one")


class StudySummary(BaseModel):
    id: int
    name: str
    owner: Optional[str]
    state: State
    created_at: float
    updated_at: float
    tasks: TaskCounts
    objectives: list[str]
    progress: ProgressSummary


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


class Progress(ProgressSummary):
    fraction: float = Field(description="tasks ended / tasks, plus the running tasks' evaluation fractions")
    flight_seconds_planned: Optional[float] = Field(None, description="the cost bound's measure: planned "
                                                                      "flights x simulated seconds a flight")
    last_event_id: int = Field(description="the newest stored event (SSE id)")
    running: list[RunningTask]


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


class TaskRow(BaseModel):
    task_id: int
    task_key: str
    state: str
    attempts: int
    lease_owner: Optional[str]
    requests: Optional[int] = Field(None, description="optimizer requests so far (running: the newest "
                                                      "iteration event's) or in all (ended)")
    evaluations: Optional[int] = Field(None, description="evaluations asked for so far, or in all")
    objective: Optional[float] = Field(None, description="the scalarised objective: best so far, or the result")
    feasible: Optional[bool] = None
    result: Optional[str] = Field(None, description="the optimizer's result code (NLopt), once ended")
    convergence: Optional[dict[str, Any]] = Field(None, description="the task's convergence record ("
                                                                    "'converged': bool, 'reason'), where "
                                                                    "the optimizer judged it")
    error: Optional[str] = None
    started_at: Optional[float] = None
    finished_at: Optional[float] = None


class TaskList(BaseModel):
    study_id: int
    items: list[TaskRow]


class DesignColumns(BaseModel):
    key: list[str] = Field(description="the design's key (the {key} of /designs/{key}/...)")
    task_id: list[Optional[int]] = Field(description="the task whose optimizer evaluated it first")
    feasible: list[bool]
    dominated: list[bool] = Field(description="dominated by another feasible design of the map (infeasible: "
                                              "true)")
    failed_seeds: list[int]
    design: dict[str, list[Optional[float]]] = Field(description="variable -> values")
    objective: dict[str, list[Optional[float]]] = Field(description="objective -> Monte Carlo statistic")
    seed_status: list[list[str]] = Field(description="per design, per seed (the order of 'seeds'): ok, "
                                                     "failed, diverged")
    seed_metric: dict[str, list[list[Optional[float]]]] = Field(description="metric -> per design, per seed")


class DesignOptimum(BaseModel):
    task_ids: list[int] = Field(description="the tasks whose optimum this design is")
    figures: dict[str, Optional[float]] = Field(description="per objective m, where the study validated its "
                                                            "optima on held-out seeds: train_<m>, heldout_<m>, "
                                                            "heldout_delta_<m>, heldout_delta_<m>_lo, _hi")
    convergence: list[Optional[dict[str, Any]]] = Field(description="the convergence record of each task")


class Designs(BaseModel):
    study_id: int
    objectives: list[str]
    variables: list[str]
    integer_variables: list[str]
    color_by: Optional[str] = Field(description="the integer variable the map is coloured by")
    seeds: list[int]
    seed_metrics: list[str] = Field(description="the per-seed metrics of seed_metric (the objectives' and "
                                                "the constraints' quantities)")
    count: int
    evaluations_stored: int
    hypervolume: Optional[float]
    reference_point: Optional[list[Optional[float]]]
    flown: bool = Field(description="false for an analytic evaluator: its designs have no flight")
    columns: DesignColumns
    optima: dict[str, DesignOptimum] = Field(description="design key -> what the task optima among the "
                                                         "designs add")


class FlightJob(BaseModel):
    job_id: int
    study_id: int
    design_key: str
    seed: int
    state: Literal["pending", "running", "complete", "failed"]
    error: Optional[str] = None
    result: Optional[dict[str, Any]] = Field(None, description="complete: {columns: {time_s, pos_e_m, ...: "
                                                               "[values]}, metrics, rows, step, seed}")


class DesignFiles(BaseModel):
    study_id: int
    design_key: str
    design: dict[str, Optional[float]]
    vehicle: dict[str, Any]
    controller: dict[str, Any]


class Me(BaseModel):
    name: str
    scope: Literal["read", "submit", "admin"]
    can_submit: bool = Field(description="may submit and cancel")
    sees_all: bool = Field(description="sees every owner's studies")
    local_mode: bool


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
