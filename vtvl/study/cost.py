"""A study's cost before it starts: flights x flight seconds x measured seconds per flight second here.

The flights are the planner's (:func:`vtvl.study.plan.task_budget`: optimizer
requests, roughness estimate, convergence gradient, held-out validation) x
tasks; the flight seconds the scenario's duration (after ``base.duration_s``).
The machine's speed is measured once per run (:func:`calibrate`) on a flight
the study needs anyway: the baseline design on the first validation seed,
flown through the run's executor and stored like every evaluation (a resumed
run reads its stored wall time instead of flying it again), timed with its
set-up included; an analytic evaluator gives seconds per evaluation instead. :func:`estimate` turns these into the expected and
the longest run time over the executor's workers, and the budget a task would
need to converge (:func:`vtvl.study.plan.requests_to_converge`, a rule of
thumb); :func:`describe` is what `vtvl study run` prints before it starts.
While a study runs, its progress (CLI bar, SSE events, report) shows the
time left from the rate measured so far (:func:`seconds_left`).
"""
from __future__ import annotations

from typing import Optional

from vtvl.study.model import DEFAULT_EVALUATOR, ResolvedStudy
from vtvl.study.plan import evaluations_per_request, requests_to_converge, task_budget

def flight_seconds(rs: ResolvedStudy) -> float:
    """Simulated seconds of one flight of the study (0 for an analytic evaluator)."""
    if rs.study.evaluator != DEFAULT_EVALUATOR:
        return 0.0
    return float(rs.scenario.get("duration_s") or 0.0)


def calibrate(rs: ResolvedStudy, store, study_id: int, executor) -> dict:
    """The measured speed: {seconds_per_flight_second (a flight) or seconds_per_evaluation (analytic)}, from the
    baseline design on the first validation seed (flown and stored now, or read from the store)."""
    from vtvl.study.problem import TaskProblem
    tasks = store.tasks(study_id)
    problem = TaskProblem(rs, tasks[0], store, study_id, executor)
    seed = int(rs.study.heldout_seeds[0])
    rec = problem.evaluate_cases([(rs.baseline_values(), rs.base_documents())], [seed])[0][0]
    wall = float(rec.get("wall_time_s") or 0.0)
    dur = flight_seconds(rs)
    out = {"calibration_status": rec["status"], "calibration_wall_s": wall, "calibration_seed": seed}
    if dur > 0:
        out.update(calibration_flight_s=dur, seconds_per_flight_second=wall / dur)
    else:
        out.update(seconds_per_evaluation=wall)
    return out


def estimate(rs: ResolvedStudy, n_tasks: int, workers: int, calib: dict) -> dict:
    """Expected and longest run time of the study, and what converging would take (module docstring)."""
    st = rs.study
    dur = flight_seconds(rs)
    per_eval = calib["seconds_per_flight_second"] * dur if "seconds_per_flight_second" in calib \
        else calib.get("seconds_per_evaluation", 0.0)
    workers = max(1, int(workers))
    most, expected = task_budget(st), task_budget(st, expected=True)
    need = requests_to_converge(st)
    extra = max(0, need - st.optimizer.max_evaluations) * evaluations_per_request(st)
    out = {"tasks": n_tasks, "workers": workers, "flight_s": dur, "seconds_per_evaluation": per_eval,
           "flights_max": sum(most.values()) * n_tasks, "flights_expected": sum(expected.values()) * n_tasks,
           "budget": most, "requests_budget": st.optimizer.max_evaluations, "requests_to_converge": need,
           **calib}
    out["seconds_expected"] = out["flights_expected"] * per_eval / workers
    out["seconds_max"] = out["flights_max"] * per_eval / workers
    out["seconds_to_converge"] = (out["flights_max"] + extra * n_tasks) * per_eval / workers
    return out


def _t(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


def describe(est: dict) -> str:
    """The lines `vtvl study run` prints before it starts."""
    b = est["budget"]
    speed = (f"{est['seconds_per_flight_second']:.3g} s per flight second ({est['flight_s']:g} s flights)"
             if "seconds_per_flight_second" in est else f"{est['seconds_per_evaluation']:.3g} s per evaluation")
    lines = [f"cost model: {est['tasks']} tasks x (optimizer {b['optimizer']} + roughness {b['noise']} + convergence "
             f"{b['convergence']} + held-out {b['validation']}) = at most {est['flights_max']} flights, about "
             f"{est['flights_expected']}; measured {speed}; {est['workers']} workers: about "
             f"{_t(est['seconds_expected'])}, at most {_t(est['seconds_max'])}"]
    if est["requests_budget"] < est["requests_to_converge"]:
        lines.append(f"  budget: {est['requests_budget']} optimizer requests a task; converging takes about "
                     f"{est['requests_to_converge']} (4 (n + 1) for SLSQP, 10 (n + 1) derivative-free): "
                     f"optimizer.max_evaluations = {est['requests_to_converge']} would take at most "
                     f"{_t(est['seconds_to_converge'])}; the task may end 'not converged'")
    else:
        lines.append(f"  budget: {est['requests_budget']} optimizer requests a task (converging takes about "
                     f"{est['requests_to_converge']})")
    return "\n".join(lines)


def seconds_left(done: int, total: int, computed: int, elapsed_s: float) -> Optional[float]:
    """Time left at the rate measured so far (None before the first computed evaluation); an upper bound
    when `total` is the planner's."""
    if computed <= 0 or elapsed_s <= 0:
        return None
    return max(0, total - done) * elapsed_s / computed
