"""One study as a status read shows it: state, progress, best point per objective, Pareto summary.

The service's ``GET /v1/studies/{id}`` (and anything else that polls a
study) reads it through :func:`study_view`. Its work does not grow with the
study's size: the task list comes without documents or results, the
evaluation count is the counter on the study's row (a trigger keeps it), a
running task's newest progress is one index lookup, and the Pareto summary
uses the non-dominated points only (one per task at most).
"""
from __future__ import annotations

from typing import Any

from vtvl.study import pareto as pareto_math
from vtvl.study.store import Store, public_state

COUNTED = ("pending", "running", "complete", "failed")


def study_view(store: Store, row: dict) -> dict[str, Any]:
    """The status of a study from its row (:meth:`Store.study_row`); plain data, non-finite floats kept."""
    sid = row["study_id"]
    spec = store.study_spec(sid)
    tasks = store.task_states(sid)
    counts = {k: sum(1 for t in tasks if t["state"] == k) for k in COUNTED}
    names = [o["metric"] for o in spec["objectives"]]
    running, frac = running_tasks(store, tasks)
    frac += float(counts["complete"] + counts["failed"])
    seconds_left = time_left(running, counts)
    points = store.pareto_points(sid)
    best = []
    for m in names:
        cands = [p for p in points if isinstance(p["objectives"].get(m), float)]
        if cands:
            p = min(cands, key=lambda p: (p["objectives"][m], p["task_id"]))
            best.append({"metric": m, "value": p["objectives"][m], "task_id": p["task_id"], "design": p["design"],
                         "objectives": p["objectives"]})
    vectors = [[p["objectives"][m] for m in names] for p in points]
    try:
        ref = (spec.get("pareto") or {}).get("reference_point") or pareto_math.default_reference(vectors)
        hv = pareto_math.hypervolume(vectors, ref) if ref else 0.0
    except Exception:  # noqa: BLE001 - no finite reference yet
        hv, ref = None, []
    errors = [{"task_id": t["task_id"], "task_key": t["task_key"], "state": t["state"], "error": t["error"]}
              for t in tasks if t.get("error")]
    return {
        "id": sid, "name": row["name"], "owner": row.get("owner"), "state": public_state(row),
        "created_at": row["created_at"], "updated_at": row["updated_at"], "tasks": counts, "objectives": names,
        "progress": {"tasks_total": len(tasks), "tasks_ended": counts["complete"] + counts["failed"],
                     "fraction": frac / len(tasks) if tasks else 1.0,
                     "evaluations_stored": int(row.get("evaluations_stored") or 0),
                     "evaluations_planned": row.get("evaluations_total"),
                     "flight_seconds_planned": row.get("flight_seconds_planned"),
                     "last_event_id": store.last_event_id(sid), "running": running,
                     "seconds_left": seconds_left},
        "best": best,
        "pareto": {"points": len(points), "hypervolume": hv, "reference_point": list(ref or [])},
        "errors": errors,
    }


def running_tasks(store: Store, tasks: list[dict]) -> tuple[list[dict], float]:
    """The running tasks with their newest progress (one index lookup each), and the sum of their evaluation
    fractions."""
    running, frac = [], 0.0
    for t in tasks:
        if t["state"] != "running":
            continue
        ev = store.newest_task_event(t["task_id"], ("iteration", "progress"))
        d = ev["data"] if ev else {}
        rt = {"task_id": t["task_id"], "task_key": t["task_key"], "attempts": t["attempts"],
              "lease_owner": t["lease_owner"], "iteration": d.get("iteration"),
              "evaluations_done": d.get("evaluations_done"), "evaluations_total": d.get("evaluations_total"),
              "best_objective": d.get("best_objective"), "seconds_left": d.get("seconds_left"),
              "seconds_per_evaluation": d.get("seconds_per_evaluation")}
        if rt["evaluations_done"] is not None and rt["evaluations_total"]:
            frac += min(1.0, rt["evaluations_done"] / rt["evaluations_total"])
        running.append(rt)
    return running, frac


def time_left(running: list[dict], counts: dict) -> float | None:
    """The study's time left [s]: the running tasks' own estimates (the cost model's, at their measured pace),
    and the pending tasks at the running tasks' pace; None while no running task has an estimate."""
    lefts = [r["seconds_left"] for r in running if isinstance(r.get("seconds_left"), (int, float))]
    if not lefts:
        return None
    per_task = [r["evaluations_total"] * r["seconds_per_evaluation"] for r in running
                if r.get("evaluations_total") and isinstance(r.get("seconds_per_evaluation"), (int, float))]
    pending = counts["pending"] * (sum(per_task) / len(per_task) if per_task else 0.0) / max(1, len(running))
    return max(lefts) + pending
