"""Running a study in this process (`vtvl study run`, `vtvl regress`): its tasks one after another.

Each task goes through the one lifecycle every runner shares
(:class:`vtvl.study.lifecycle.TaskRunner`: claim -> solve -> persist, lease,
heartbeat, cancel), here with this process as the owner (``host:pid``). A
run killed mid-way leaves its leases behind; the next run on this host gives
back those whose process is gone (:func:`release_dead_local_leases`) and
resumes them from the stored evaluations.
"""
from __future__ import annotations

import os
import socket
import time
from typing import Optional

from vtvl.study.lifecycle import HEARTBEAT_S, LEASE_S, TaskRunner
from vtvl.study.model import load_study
from vtvl.study.plan import evaluations_per_task
from vtvl.study.problem import ProgressCallback
from vtvl.study.store import Store


def run_task(store: Store, task_id: int, executor, on_progress: Optional[ProgressCallback] = None,
             owner: Optional[str] = None, lease_s: float = LEASE_S, heartbeat_s: float = HEARTBEAT_S,
             progress_state: Optional[dict] = None, claimed: Optional[dict] = None) -> Optional[dict]:
    """Claim task `task_id` (unless `claimed` is its claim), run it, store the result.

    Returns the result, or None when the task could not be claimed (complete, or leased by another worker)
    or did not complete (failed, cancelled, its lease lost)."""
    runner = TaskRunner(store, executor, owner, lease_s, heartbeat_s)
    task = claimed or runner.claim(task_id=task_id)
    if task is None:
        return None
    out = runner.run(task, on_progress, progress_state)
    return out.result if out.done else None


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True



def release_dead_local_leases(store: Store, study_id: int) -> int:
    """Give back tasks leased by processes of this host that no longer exist (a killed local run)."""
    host = socket.gethostname()
    n = 0
    for t in store.task_states(study_id):
        owner = t.get("lease_owner") or ""
        h, _, pid = owner.rpartition(":")
        if t["state"] == "running" and h == host and pid.isdigit() and not _pid_alive(int(pid)):
            n += store.release_task(t["task_id"], owner, refund_attempt=False,
                                    reason=f"process {pid} of this host is gone")
    return n


def run_study(store: Store, study_id: int, executor, on_progress: Optional[ProgressCallback] = None,
              owner: Optional[str] = None) -> dict:
    """Run every claimable task of a study in this process; returns the study summary.

    A task counts (``run.computed``) only when its result was stored."""
    runner = TaskRunner(store, executor, owner)
    release_dead_local_leases(store, study_id)
    rs = load_study(store.get_study(study_id)["spec"])
    progress = {"done": 0, "total": evaluations_per_task(rs.study) * len(store.task_states(study_id))}
    t0 = time.perf_counter()
    computed = 0
    while True:
        task = runner.claim(study_id=study_id)
        if task is None:
            break
        out = runner.run(task, on_progress, progress)
        if out.done:
            computed += out.result["run"]["computed"]
    s = study_summary(store, study_id)
    s["run"] = {"computed": computed, "wall_time_s": time.perf_counter() - t0}
    return s


def study_summary(store: Store, study_id: int) -> dict:
    """The study as it stands: state, task counts, evaluations, non-dominated points (with their held-out
    records), hypervolume, every complete task's convergence verdict."""
    from vtvl.study.convergence import verdict
    tasks = store.tasks(study_id)
    hv, ref = store.hypervolume(study_id)
    return {
        "study_id": study_id, "state": store.get_study(study_id)["state"],
        "objectives": [o["metric"] for o in store.get_study(study_id)["spec"]["objectives"]],
        "tasks": {s: sum(1 for t in tasks if t["state"] == s) for s in ("pending", "running", "complete", "failed")},
        "evaluations": store.count_evaluations(study_id),
        "pareto": store.pareto_points(study_id), "hypervolume": hv, "reference_point": ref,
        "optimizer_requests": {t["task_key"]: (t["result"] or {}).get("optimizer", {}).get("requests")
                               for t in tasks},
        "convergence": {t["task_key"]: verdict((t["result"] or {}).get("convergence")) for t in tasks
                        if t["state"] == "complete"},
    }

