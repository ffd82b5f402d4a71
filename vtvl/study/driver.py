"""The optimizer driver: NLopt (SLSQP by default) over one task's unit-box problem, to the task's result.

A task runs: the roughness estimate at the start point and the steps it gives
(:meth:`TaskProblem.estimate_noise`), the optimizer, a finite-difference
gradient at the reported point (from the cache when the optimizer asked for
one there) and vtvl's convergence verdict on it (:mod:`vtvl.study.convergence`),
then the held-out validation of the reported point beside the baseline
design (:mod:`vtvl.study.heldout`).

:func:`solve_task` computes and returns; it persists nothing but the
evaluations its problem stores as they complete (the cache a resumed task
replays). The task's result and its Pareto point are the caller's to store
(:mod:`vtvl.study.lifecycle`: the one claim -> solve -> persist path).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from vtvl.study import convergence, heldout
from vtvl.study.model import ResolvedStudy
from vtvl.study.plan import gradient_based
from vtvl.study.problem import DesignResult, ProgressCallback, TaskProblem
from vtvl.study.store import Store

BOBYQA_PENALTY = 1e3  # BOBYQA takes bounds only: constraints enter as a quadratic penalty


@dataclass
class Solved:
    """A task's outcome as the optimizer left it: its result (stored on the task) and its Pareto point."""
    result: dict
    point: DesignResult


def optimize(problem: TaskProblem, z0: np.ndarray) -> dict:
    import nlopt
    st = problem.study.optimizer
    alg = getattr(nlopt, st.algorithm)
    nlopt.srand(int(st.random_seed))
    opt = nlopt.opt(alg, problem.n)
    opt.set_lower_bounds(np.zeros(problem.n))
    opt.set_upper_bounds(np.ones(problem.n))
    opt.set_maxeval(int(st.max_evaluations))
    opt.set_ftol_rel(st.ftol_rel)
    if st.ftol_abs:
        opt.set_ftol_abs(st.ftol_abs)
    opt.set_xtol_rel(st.xtol_rel)
    with_gradient = gradient_based(problem.study)
    penalised = st.algorithm == "LN_BOBYQA"
    m = len(problem.request_at(z0, with_gradient)[0].g)

    def objective(z, grad):
        base, gf, gg = problem.request_at(z, grad.size > 0)
        f = base.scalar
        if penalised:
            viol = np.maximum(np.array(base.g), 0.0)
            f += BOBYQA_PENALTY * float(viol @ viol)
        if grad.size > 0:
            grad[:] = gf
        return float(f)

    def constraints(result, z, grad):
        base, gf, gg = problem.request_at(z, grad.size > 0)
        result[:] = base.g
        if grad.size > 0:
            grad[:, :] = gg

    opt.set_min_objective(objective)
    if m and not penalised:
        opt.add_inequality_mconstraint(constraints, [problem.study.optimizer.constraint_tol] * m)
    status = "ok"
    try:
        zopt = opt.optimize(z0.copy())
        code = opt.last_optimize_result()
    except nlopt.RoundoffLimited:
        zopt, code, status = None, nlopt.ROUNDOFF_LIMITED, "roundoff limited"
    except RuntimeError as e:  # nlopt.failure, generic
        zopt, code, status = None, opt.last_optimize_result(), f"nlopt failure: {e}"
    names = {getattr(nlopt, n): n for n in ("SUCCESS", "STOPVAL_REACHED", "FTOL_REACHED", "XTOL_REACHED",
                                            "MAXEVAL_REACHED", "MAXTIME_REACHED", "FAILURE", "INVALID_ARGS",
                                            "OUT_OF_MEMORY", "ROUNDOFF_LIMITED", "FORCED_STOP")}
    return {"code": int(code), "result": names.get(int(code), str(code)), "status": status,
            "z_final": None if zopt is None else [float(x) for x in zopt],
            "stopped_normally": int(code) in (nlopt.SUCCESS, nlopt.FTOL_REACHED, nlopt.XTOL_REACHED,
                                              nlopt.STOPVAL_REACHED)}


def last_step(history: list[dict]) -> Optional[float]:
    """Unit-box distance between the last two distinct points the optimizer asked for."""
    pts = []
    for e in history:
        if not pts or e["z"] != pts[-1]:
            pts.append(e["z"])
    if len(pts) < 2:
        return None
    return float(np.linalg.norm(np.array(pts[-1]) - np.array(pts[-2])))



def solve_task(rs: ResolvedStudy, task: dict, store: Store, executor,
               on_progress: Optional[ProgressCallback] = None, progress_state: Optional[dict] = None) -> Solved:
    """Run one task's optimizer; returns its result and Pareto point (the caller stores them)."""
    problem = TaskProblem(rs, task, store, task["study_id"], executor, on_progress, progress_state)
    z0 = problem.unit({**problem.fixed, **rs.initial_values()})
    t0 = time.perf_counter()
    problem.estimate_noise(z0)
    info = optimize(problem, z0)
    requests = problem.requests
    if problem.best is not None:
        _, z_best, res = problem.best
    else:  # nothing feasible: report the last point the optimizer reached (or the start)
        z_best = np.array(info["z_final"]) if info["z_final"] is not None else z0
        res = problem.request_at(z_best, False)[0]
    steps = last_step(problem.history)
    base, grad_f, grad_g = problem.request_at(z_best, True)  # the convergence test's gradient (cached if asked)
    conv = convergence.assess(z_best, base.scalar, grad_f, base.g, grad_g, res.feasible,
                              [d["gradient_error"] for d in problem.noise], rs.study.optimizer.gtol,
                              problem.gradients, requests, steps, info["result"])
    info["converged"] = conv["converged"]
    held = heldout.validate(problem, res.values, res.objectives, res.objective_se)
    problem._emit({"event": "heldout", "converged": conv["converged"], "convergence_reason": conv["reason"],
                   "heldout": {m: {k: r[k] for k in ("train", "heldout", "delta", "delta_lo", "delta_hi")}
                               for m, r in held["metrics"].items()}})
    result = {
        "task_key": task["task_key"], "pareto": problem.request, "fixed": problem.fixed,
        "design": res.values, "z": [float(x) for x in z_best], "objective": res.scalar,
        "objectives": res.objectives, "constraints": res.constraints, "feasible": res.feasible,
        "optimizer": {**info, "algorithm": rs.study.optimizer.algorithm, "requests": requests},
        "objective_se": res.objective_se, "convergence": conv, "heldout": held,
        "noise": [{k: v for k, v in d.items() if k != "levels"} for d in problem.noise],
        "evaluations": len(problem.keys_seen), "seeds": problem.seeds, "history": problem.history,
        "run": {"computed": problem.computed, "lost": problem.lost, "wall_time_s": time.perf_counter() - t0},
    }
    return Solved(result, res)
