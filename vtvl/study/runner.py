"""The study runner: NLopt (SLSQP by default) over unit-box design variables.

A study is a set of independent tasks; one task = one optimizer run for one
combination of the integer variables (the engine count, enumerated outside
the continuous search) and one Pareto point (a weighted sum over the
objectives' simplex, or an epsilon-constraint level). Any process can run a
task by id (:func:`run_task`): the task's inputs live in the store, so a
worker needs only the database and an executor.

Each objective (and gradient) request of the optimizer is one batch, the
design point and its forward-difference neighbours (one step per variable,
in unit-box coordinates, backward at the upper bound) times the Monte Carlo
seeds, handed to the executor at once, so the neighbours run in parallel.
Every evaluation is looked up in the store first by its key (design, seed,
code version); only the missing ones are computed, and each is stored as
soon as it completes. A study killed mid-way therefore resumes by replaying
its optimizers from the store - the optimizer is deterministic, so the
replay asks for the same points - and ends with the result of an
uninterrupted run, without computing anything twice.

A failed or diverged evaluation (exception, non-finite metric, lost worker)
makes its design infeasible (the implicit constraint ``evaluations_ok``)
and never stops the study. Solve times are carried beside the results
(``reported``), never into objectives or constraints.
"""
from __future__ import annotations

import hashlib
import itertools
import math
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from vtvl.study import pareto as pareto_math
from vtvl.study.model import (DESIGN_QUANTITIES, ResolvedStudy, Study, canonical_json, load_study)
from vtvl.study.store import Store, worker_id
from vtvl.study.tables import _flat_row, pareto_frame  # noqa: F401 - re-exported: vtvl.study.runner.pareto_frame

ProgressCallback = Callable[[dict], None]
FAILED_OBJECTIVE = 1e6  # the scalarised objective of a design without one successful seed
BOBYQA_PENALTY = 1e3  # BOBYQA takes bounds only: constraints enter as a quadratic penalty
LEASE_S = 120.0
HEARTBEAT_S = 30.0


def code_version() -> str:
    """vtvl.__version__ + the core's git commit: part of every evaluation key."""
    import vtvl
    return f"{vtvl.__version__}+{getattr(vtvl._core, 'git_commit', 'unknown')}"


# ---------------------------------------------------------------------------------------------- planning

def pareto_requests(study: Study) -> list[dict]:
    """The Pareto points of a study: weighted sums over the simplex, then epsilon constraints."""
    n = len(study.objectives)
    out: list[dict] = []
    ws = study.pareto.weighted_sum
    weights: list[list[float]] = []
    if ws is not None:
        weights += [list(map(float, w)) for w in ws.weights or []]
        if ws.divisions:
            d = ws.divisions
            for combo in itertools.product(range(d + 1), repeat=n):
                if sum(combo) == d:
                    weights.append([c / d for c in combo])
    if not weights and not study.pareto.epsilon:
        weights = [[1.0 / n] * n]
    seen = set()
    for w in weights:
        s = sum(w)
        w = [x / s for x in w]
        key = tuple(round(x, 12) for x in w)
        if key in seen:
            continue
        seen.add(key)
        out.append({"kind": "weighted_sum", "weights": w,
                    "label": "ws[" + ",".join(f"{x:.6g}" for x in w) + "]"})
    for e in study.pareto.epsilon:
        lim = ",".join(f"{m}<={v:.6g}" for m, v in sorted(e.limits.items()))
        out.append({"kind": "epsilon", "minimize": e.minimize, "limits": dict(e.limits),
                    "label": f"eps[min {e.minimize}; {lim}]"})
    return out


def plan_tasks(rs: ResolvedStudy) -> list[tuple[str, dict]]:
    """(task_key, task spec) for every integer combination x Pareto point."""
    ints = rs.study.integers
    tasks = []
    for combo in itertools.product(*[v.values for v in ints]) if ints else [()]:
        fixed = {v.name: int(c) for v, c in zip(ints, combo)}
        for req in pareto_requests(rs.study):
            key = "|".join([f"{k}={v}" for k, v in fixed.items()] + [req["label"]])
            tasks.append((key, {"fixed": fixed, "pareto": req}))
    return tasks


def create_study(store: Store, source, base_dir=None) -> tuple[int, ResolvedStudy]:
    """Load a study file and put it in the store (idempotent: the same study gives the same id)."""
    rs = source if isinstance(source, ResolvedStudy) else load_study(source, base_dir)
    sid = store.create_study(rs.name, rs.hash, rs.resolved_doc, code_version(), plan_tasks(rs))
    return sid, rs


# ---------------------------------------------------------------------------------------------- problem

@dataclass
class DesignResult:
    """Aggregates of one design over the seeds."""
    values: dict
    objectives: dict            # metric -> Monte Carlo statistic (NaN if no seed succeeded)
    constraints: dict           # label -> {"value", "lower", "upper", "g"} (g <= 0 feasible, normalised)
    reported: dict              # beside the results: solve times, QP iterations, T/W
    failed_seeds: int
    feasible: bool = False
    scalar: float = math.nan    # the task's scalarised objective
    g: list = field(default_factory=list)  # the task's constraint vector (<= 0)


def _stat(values: list[float], statistic: str) -> float:
    if not values:
        return math.nan
    if statistic == "max":
        return float(max(values))
    if statistic == "min":
        return float(min(values))
    return float(math.fsum(values) / len(values))


class TaskProblem:
    """One task's optimisation problem over z in [0, 1]^n, evaluated through an executor and the store."""

    def __init__(self, rs: ResolvedStudy, task: dict, store: Store, study_id: int, executor,
                 on_progress: Optional[ProgressCallback] = None, progress_state: Optional[dict] = None):
        self.rs, self.study, self.task = rs, rs.study, task
        self.store, self.study_id, self.executor = store, study_id, executor
        self.on_progress = on_progress
        self.progress = progress_state if progress_state is not None else {"done": 0, "total": 0}
        self.fixed = dict(task["spec"]["fixed"])
        self.request = task["spec"]["pareto"]
        self.vars = self.study.continuous
        self.n = len(self.vars)
        self.seeds = self.study.monte_carlo_seeds
        self.code = code_version()
        self.scenario_hash = hashlib.sha256(canonical_json(rs.scenario).encode()).hexdigest()
        self.steps = np.array([v.fd_step or self.study.optimizer.fd_step for v in self.vars])
        self.cache: dict[bytes, tuple[DesignResult, Optional[np.ndarray], Optional[np.ndarray]]] = {}
        self.requests = 0
        self.keys_seen: set[str] = set()
        self.computed = 0
        self.best: Optional[tuple[float, np.ndarray, DesignResult]] = None
        self.history: list[dict] = []
        names = [o.metric for o in self.study.objectives]
        self.obj_index = {m: i for i, m in enumerate(names)}
        self.needs_design_quantities = any(c.quantity in DESIGN_QUANTITIES for c in self.study.constraints) or \
            any(o.metric in DESIGN_QUANTITIES for o in self.study.objectives)

    # -- coordinates
    def physical(self, z: np.ndarray) -> dict:
        values = dict(self.fixed)
        for v, zi in zip(self.vars, z):
            zi = min(max(float(zi), 0.0), 1.0)
            if zi in (0.0, 1.0):  # the bounds themselves, exactly
                values[v.name] = float(v.lower if zi == 0.0 else v.upper)
            elif v.scale == "log":
                values[v.name] = float(math.exp(math.log(v.lower) + zi * (math.log(v.upper) - math.log(v.lower))))
            else:
                values[v.name] = float(v.lower + zi * (v.upper - v.lower))
        return values

    def unit(self, values: dict) -> np.ndarray:
        z = []
        for v in self.vars:
            x = values[v.name]
            if v.scale == "log":
                z.append((math.log(x) - math.log(v.lower)) / (math.log(v.upper) - math.log(v.lower)))
            else:
                z.append((x - v.lower) / (v.upper - v.lower))
        return np.clip(np.array(z, float), 0.0, 1.0)

    # -- evaluation
    def _case(self, values: dict, docs: dict) -> tuple[dict, str]:
        b = self.study.base
        case = {"evaluator": self.study.evaluator, "design": values, "vehicle": docs["vehicle"],
                "controller": docs["controller"], "scenario": self.rs.scenario, "scenario_label": b.scenario_label,
                "estimator": b.estimator, "nmpc_method": b.nmpc_method, "compute_delay_s": b.compute_delay_s}
        hashed = {k: v for k, v in case.items() if k != "scenario"}
        hashed["scenario_sha256"] = self.scenario_hash
        return case, hashlib.sha256(canonical_json(hashed).encode()).hexdigest()

    def eval_key(self, case_hash: str, seed: int) -> str:
        return hashlib.sha256(f"{case_hash}|seed={int(seed)}|code={self.code}".encode()).hexdigest()

    def evaluate_points(self, zs: list[np.ndarray]) -> list[DesignResult]:
        """One batch: every point x every seed, cached evaluations from the store, the rest on the executor."""
        designs = []
        jobs: dict[str, dict] = {}
        planning = getattr(self.executor, "check_planning", None)  # a worker's: cancel and shutdown, promptly
        for z in zs:
            if planning is not None:
                planning()
            values = self.physical(z)
            docs = self.rs.design_documents(values)
            case, chash = self._case(values, docs)
            keys = [self.eval_key(chash, s) for s in self.seeds]
            designs.append((values, docs, keys))
            for s, k in zip(self.seeds, keys):
                jobs.setdefault(k, {"key": k, "evaluator": self.study.evaluator, "case": case, "seed": s})
        stored = self.store.get_evaluations(jobs)
        records = {k: r for k, r in stored.items()}
        todo = [j for k, j in jobs.items() if k not in stored]
        new_keys = [k for k in jobs if k not in self.keys_seen]
        self.keys_seen.update(jobs)
        self.progress["done"] += len([k for k in new_keys if k in stored])
        self._emit({"event": "batch", "points": len(zs), "evaluations": len(jobs), "cached": len(jobs) - len(todo)})
        for rec in self.executor.run(todo):
            job = jobs[rec["key"]]
            if not rec.get("lost"):
                self.store.put_evaluation(rec["key"], study_id=self.study_id, task_id=self.task["task_id"],
                                          design=job["case"]["design"], seed=job["seed"], code_version=self.code,
                                          status=rec["status"], metrics=rec["metrics"], error=rec["error"],
                                          wall_time_s=rec["wall_time_s"], worker=rec["worker"])
            records[rec["key"]] = rec
            self.computed += 1
            self.progress["done"] += 1
            self._emit({"event": "evaluation", "status": rec["status"]})
        return [self._aggregate(values, docs, [records[k] for k in keys]) for values, docs, keys in designs]

    def _design_quantities(self, docs: dict) -> dict:
        if not self.needs_design_quantities:
            return {}
        import vtvl
        try:
            trim = vtvl.hover_trim(vtvl.load_vehicle(docs["vehicle"]))
            return {"thrust_to_weight": float(trim["thrust_to_weight"])}
        except Exception:  # noqa: BLE001 - an invalid vehicle is an infeasible design
            return {"thrust_to_weight": math.nan}

    def _aggregate(self, values: dict, docs: dict, recs: list[dict]) -> DesignResult:
        ok = [r["metrics"] for r in recs if r["status"] == "ok"]
        failed = len(recs) - len(ok)
        dq = self._design_quantities(docs)

        def series(name: str) -> list[float]:
            if name in dq:
                return [dq[name]]
            return [float(m[name]) for m in ok if name in m]

        objectives = {o.metric: _stat(series(o.metric), o.statistic) for o in self.study.objectives}
        constraints = {}
        for c in self.study.constraints:
            if c.statistic == "all":
                good = sum(1 for r in recs if r["status"] == "ok" and bool(r["metrics"].get(c.quantity, False)))
                frac_bad = 1.0 - good / len(recs)
                constraints[c.label] = {"value": good, "of": len(recs), "g": [frac_bad]}
                continue
            value = _stat(series(c.quantity), c.statistic)
            lower = self.rs.bound_value(c.lower, docs)
            upper = self.rs.bound_value(c.upper, docs)
            g = []
            for bound, sign in ((lower, -1.0), (upper, 1.0)):
                if bound is None:
                    continue
                scale = c.scale or (abs(bound) if bound != 0 else 1.0)
                g.append(sign * (value - bound) / scale if math.isfinite(value) else 1.0)
            constraints[c.label] = {"value": value, "lower": lower, "upper": upper, "g": g}
        constraints["evaluations_ok"] = {"value": len(ok), "of": len(recs), "g": [failed / len(recs)]}
        reported = {}
        for name in ("solve_time_median_s", "solve_time_p99_s", "qp_iterations_p99", "sqp_iterations_p99",
                     "qp_iterations_median"):
            xs = series(name)
            if xs:
                reported[name + ("_max" if name.endswith("p99") or name.endswith("p99_s") else "_mean")] = \
                    _stat(xs, "max" if "p99" in name else "mean")
        reported.update(dq)
        reported["wall_time_s_mean"] = _stat([r["wall_time_s"] for r in recs if r.get("wall_time_s") is not None],
                                             "mean")
        res = DesignResult(values, objectives, constraints, reported, failed)
        res.scalar, res.g = self._scalarise(res)
        tol = self.study.optimizer.constraint_tol
        res.feasible = failed == 0 and all(x <= tol for x in res.g) and math.isfinite(res.scalar)
        return res

    def _scalarise(self, res: DesignResult) -> tuple[float, list[float]]:
        objs = self.study.objectives
        g: list[float] = []
        for c in res.constraints.values():
            g += c["g"]
        req = self.request
        if req["kind"] == "weighted_sum":
            terms = [w * res.objectives[o.metric] / o.scale for w, o in zip(req["weights"], objs) if w > 0]
            f = math.fsum(terms)
        else:
            o = objs[self.obj_index[req["minimize"]]]
            f = res.objectives[o.metric] / o.scale
            for m, lim in sorted(req["limits"].items()):
                om = objs[self.obj_index[m]]
                val = res.objectives[m]
                g.append((val - lim) / om.scale if math.isfinite(val) else 1.0)
        if not math.isfinite(f):
            f = FAILED_OBJECTIVE
        return f, g

    # -- the optimizer's callbacks
    def request_at(self, z: np.ndarray, need_grad: bool):
        key = np.asarray(z, float).tobytes()
        hit = self.cache.get(key)
        if hit is not None and (not need_grad or hit[1] is not None):
            return hit
        z = np.clip(np.asarray(z, float), 0.0, 1.0)
        points = [z]
        signs = []
        if need_grad:
            for i in range(self.n):
                h = self.steps[i]
                zi = z.copy()
                sign = 1.0 if z[i] + h <= 1.0 else -1.0
                zi[i] = z[i] + sign * h
                points.append(zi)
                signs.append(sign)
        results = self.evaluate_points(points)
        base = results[0]
        grad_f = grad_g = None
        if need_grad:
            grad_f = np.zeros(self.n)
            grad_g = np.zeros((len(base.g), self.n))
            for i, r in enumerate(results[1:]):
                d = signs[i] * self.steps[i]
                grad_f[i] = (r.scalar - base.scalar) / d
                grad_g[:, i] = (np.array(r.g) - np.array(base.g)) / d
        self.requests += 1
        entry = (base, grad_f, grad_g)
        self.cache[key] = entry
        self._record(z, base)
        return entry

    def _record(self, z: np.ndarray, res: DesignResult) -> None:
        if res.feasible and (self.best is None or res.scalar < self.best[0]):
            self.best = (res.scalar, z.copy(), res)
        self.history.append({"request": self.requests, "z": z.tolist(), "scalar": res.scalar,
                             "feasible": res.feasible})
        self._emit({"event": "iteration", "iteration": self.requests, "objective": res.scalar,
                    "feasible": res.feasible, "best_objective": self.best[0] if self.best else None})

    def _emit(self, event: dict) -> None:
        if self.on_progress is None:
            return
        event.update({"study_id": self.study_id, "task_id": self.task["task_id"], "task_key": self.task["task_key"],
                      "evaluations_done": self.progress["done"], "evaluations_total": self.progress["total"]})
        try:
            self.on_progress(event)
        except Exception:  # noqa: BLE001 - a progress display never stops a study
            pass


# ---------------------------------------------------------------------------------------------- optimizer

def _optimize(problem: TaskProblem, z0: np.ndarray) -> dict:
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
    gradient_based = st.algorithm.startswith("LD_")
    penalised = st.algorithm == "LN_BOBYQA"
    m = len(problem.request_at(z0, gradient_based)[0].g)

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
            "converged": int(code) in (nlopt.SUCCESS, nlopt.FTOL_REACHED, nlopt.XTOL_REACHED,
                                       nlopt.STOPVAL_REACHED)}


def solve_task(rs: ResolvedStudy, task: dict, store: Store, study_id: int, executor,
               on_progress: Optional[ProgressCallback] = None, progress_state: Optional[dict] = None) -> dict:
    """Run one task's optimizer; returns its result (and stores its Pareto point)."""
    problem = TaskProblem(rs, task, store, study_id, executor, on_progress, progress_state)
    z0 = problem.unit({**problem.fixed, **rs.initial_values()})
    t0 = time.perf_counter()
    info = _optimize(problem, z0)
    if problem.best is not None:
        _, z_best, res = problem.best
    else:  # nothing feasible: report the last point the optimizer reached (or the start)
        z_best = np.array(info["z_final"]) if info["z_final"] is not None else z0
        res = problem.request_at(z_best, False)[0]
    result = {
        "task_key": task["task_key"], "pareto": problem.request, "fixed": problem.fixed,
        "design": res.values, "z": [float(x) for x in z_best], "objective": res.scalar,
        "objectives": res.objectives, "constraints": res.constraints, "feasible": res.feasible,
        "optimizer": {**info, "algorithm": rs.study.optimizer.algorithm, "requests": problem.requests},
        "evaluations": len(problem.keys_seen), "seeds": problem.seeds, "history": problem.history,
        "run": {"computed": problem.computed, "wall_time_s": time.perf_counter() - t0},
    }
    store.add_pareto_point(study_id, task["task_id"], res.values, res.objectives,
                           {k: v for k, v in res.constraints.items()}, res.reported, res.feasible)
    return result


class _Heartbeat(threading.Thread):
    def __init__(self, store: Store, task_id: int, owner: str, lease_s: float, every_s: float):
        super().__init__(daemon=True)
        self.store, self.task_id, self.owner, self.lease_s, self.every_s = store, task_id, owner, lease_s, every_s
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.wait(self.every_s):
            try:
                self.store.heartbeat(self.task_id, self.owner, self.lease_s)
            except Exception:  # noqa: BLE001
                pass
        self.store.close()


def run_task(store: Store, task_id: int, executor, on_progress: Optional[ProgressCallback] = None,
             owner: Optional[str] = None, lease_s: float = LEASE_S, heartbeat_s: float = HEARTBEAT_S,
             progress_state: Optional[dict] = None, claimed: Optional[dict] = None) -> Optional[dict]:
    """Claim task `task_id` (unless `claimed` is its claim), run it, store the result.

    Returns the result, or None when the task could not be claimed (complete, or leased by another worker).
    """
    owner = owner or worker_id()
    task = claimed or store.claim_task(owner, lease_s, task_id=task_id)
    if task is None:
        return None
    study = store.get_study(task["study_id"])
    rs = load_study(study["spec"])
    if progress_state is None:
        per_request = (1 + (len(rs.study.continuous) if rs.study.optimizer.algorithm.startswith("LD_") else 0)) \
            * len(rs.study.monte_carlo_seeds)
        progress_state = {"done": 0, "total": per_request * rs.study.optimizer.max_evaluations}
    user_progress = on_progress

    def on_progress(ev: dict) -> None:  # every event carries the counts
        if user_progress is not None:
            ev.setdefault("evaluations_done", progress_state["done"])
            ev.setdefault("evaluations_total", progress_state["total"])
            user_progress(ev)

    beat = _Heartbeat(store, task["task_id"], owner, lease_s, heartbeat_s)
    beat.start()
    if user_progress:
        on_progress({"event": "task_start", "study_id": task["study_id"], "task_id": task["task_id"],
                     "task_key": task["task_key"]})
    try:
        result = solve_task(rs, task, store, task["study_id"], executor, on_progress if user_progress else None,
                            progress_state)
    except Exception as e:  # noqa: BLE001 - recorded on the task; the study goes on
        beat.stop.set()
        store.fail_task(task["task_id"], owner, f"{type(e).__name__}: {e}")
        if user_progress:
            on_progress({"event": "task_failed", "task_id": task["task_id"], "error": str(e)})
        return None
    beat.stop.set()
    store.complete_task(task["task_id"], owner, result)
    if user_progress:
        on_progress({"event": "task_done", "study_id": task["study_id"], "task_id": task["task_id"],
                     "task_key": task["task_key"], "objective": result["objective"],
                     "feasible": result["feasible"], "requests": result["optimizer"]["requests"]})
    return result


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
    import socket
    host = socket.gethostname()
    n = 0
    for t in store.tasks(study_id):
        owner = t.get("lease_owner") or ""
        h, _, pid = owner.rpartition(":")
        if t["state"] == "running" and h == host and pid.isdigit() and not _pid_alive(int(pid)):
            with store.transaction() as c:
                n += c.execute("UPDATE tasks SET state = 'pending', lease_owner = NULL, lease_expires_at = NULL "
                               "WHERE task_id = ? AND lease_owner = ? AND state = 'running'",
                               (t["task_id"], owner)).rowcount
    return n


def run_study(store: Store, study_id: int, executor, on_progress: Optional[ProgressCallback] = None,
              owner: Optional[str] = None) -> dict:
    """Run every claimable task of a study in this process; returns the study summary."""
    owner = owner or worker_id()
    release_dead_local_leases(store, study_id)
    study = store.get_study(study_id)
    rs = load_study(study["spec"])
    tasks = store.tasks(study_id)
    per_request = (1 + (len(rs.study.continuous) if rs.study.optimizer.algorithm.startswith("LD_") else 0)) \
        * len(rs.study.monte_carlo_seeds)
    progress = {"done": 0, "total": per_request * rs.study.optimizer.max_evaluations * len(tasks)}
    t0 = time.perf_counter()
    computed = 0
    while True:
        task = store.claim_task(owner, LEASE_S, study_id=study_id)
        if task is None:
            break
        res = run_task(store, task["task_id"], executor, on_progress, owner, progress_state=progress, claimed=task)
        if res is not None:
            computed += res["run"]["computed"]
    s = study_summary(store, study_id)
    s["run"] = {"computed": computed, "wall_time_s": time.perf_counter() - t0}
    return s


def study_summary(store: Store, study_id: int) -> dict:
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
    }


# ---------------------------------------------------------------------------------------------- results

def select_point(store: Store, study_id: int, weights: Optional[list[float]] = None) -> dict:
    """The non-dominated feasible point minimising the normalised weighted sum (select_weights, else equal)."""
    spec = store.get_study(study_id)["spec"]
    objs = spec["objectives"]
    w = weights or (spec.get("pareto") or {}).get("select_weights") or [1.0] * len(objs)
    pts = store.pareto_points(study_id)
    if not pts:
        raise ValueError(f"study {study_id} has no feasible Pareto point")
    return min(pts, key=lambda p: (math.fsum(wi * p["objectives"][o["metric"]] / o.get("scale", 1.0)
                                             for wi, o in zip(w, objs)), p["task_id"]))


def export_design(store: Store, study_id: int, controller_file=None, vehicle_file=None,
                  weights: Optional[list[float]] = None) -> dict:
    """Write the selected design's full controller (and/or vehicle) file, validated by the core."""
    import json
    from pathlib import Path
    import vtvl
    study = store.get_study(study_id)
    rs = load_study(study["spec"])
    point = select_point(store, study_id, weights)
    docs = rs.design_documents(point["design"])
    written = {}
    note = (f"written by the design study {rs.name!r} (store study {study_id}, task {point['task_id']}): "
            + ", ".join(f"{k} = {v:.6g}" for k, v in point["design"].items())
            + "; Monte Carlo means: " + ", ".join(f"{k} = {v:.6g}" for k, v in point["objectives"].items()))
    if controller_file:
        ctrl = docs["controller"]
        ctrl["name"] = f"{rs.name}-tuned"
        ctrl["notes"] = note
        vtvl.load_controller(ctrl)
        p = Path(controller_file)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_suffix(p.suffix + ".tmp")
        tmp.write_text(json.dumps(ctrl, indent=2) + "\n")
        tmp.replace(p)
        written["controller"] = str(p)
    if vehicle_file:
        veh = docs["vehicle"]
        veh["notes"] = note
        vtvl.load_vehicle(veh)
        p = Path(vehicle_file)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_suffix(p.suffix + ".tmp")
        tmp.write_text(json.dumps(veh, indent=2) + "\n")
        tmp.replace(p)
        written["vehicle"] = str(p)
    return {"point": point, "written": written}


def design_map(store: Store, study_id: int) -> dict:
    """Every design the study evaluated on all of its seeds - the optimizers' iterates and their
    finite-difference points - with its Monte Carlo objectives and its feasibility under the study's
    constraints (a task's epsilon limits are that task's business, not the design's), and which of the
    feasible ones no other evaluated design dominates.

    The map is the wider picture of the design space the same flights bought; the task optima
    (`pareto_points`) are normally among its designs. Returns {"objectives": names, "designs": [{design,
    code_version, objectives, feasible, dominated, task_id, failed_seeds}], "hypervolume",
    "reference_point"} (the reference of the study's own hypervolume, so the two compare). A design is
    aggregated per code version (a study resumed after a rebuild keeps the builds apart). Evaluations
    belong to the study that computed them first (the store shares them by key): designs a study found
    cached from another study are in that study's map, not in this one's.
    """
    study = store.get_study(study_id)
    rs = load_study(study["spec"])
    names = [o.metric for o in rs.study.objectives]
    tasks = store.tasks(study_id)
    out = {"objectives": names, "designs": [], "hypervolume": 0.0, "reference_point": None}
    if not tasks:
        return out
    problem = TaskProblem(rs, tasks[0], store, study_id, executor=None)  # its aggregation, not its request
    seeds = [int(s) for s in problem.seeds]
    groups: dict[str, dict] = {}
    for e in store.evaluations(study_id):
        g = groups.setdefault(canonical_json([e["code_version"], e["design"]]),
                              {"design": e["design"], "code_version": e["code_version"], "task_id": e["task_id"],
                               "recs": {}})
        g["recs"].setdefault(int(e["seed"]), e)
    tol = rs.study.optimizer.constraint_tol
    rows = []
    for g in groups.values():
        if not all(sd in g["recs"] for sd in seeds):
            continue  # a batch cut off mid-way: not a Monte Carlo estimate
        res = problem._aggregate(g["design"], rs.design_documents(g["design"]), [g["recs"][sd] for sd in seeds])
        objs = [res.objectives.get(m, math.nan) for m in names]
        feasible = (res.failed_seeds == 0 and all(math.isfinite(v) for v in objs)
                    and all(x <= tol for c in res.constraints.values() for x in c["g"]))
        rows.append({"design": g["design"], "code_version": g["code_version"], "objectives": dict(zip(names, objs)),
                     "feasible": feasible, "dominated": True, "task_id": g["task_id"],
                     "failed_seeds": res.failed_seeds})
    feas = [r for r in rows if r["feasible"]]
    pts = [[r["objectives"][m] for m in names] for r in feas]
    for i in pareto_math.non_dominated(pts):
        feas[i]["dominated"] = False
    nd = [pts[i] for i, r in enumerate(feas) if not r["dominated"]]
    ref = store.hypervolume(study_id)[1] or (pareto_math.default_reference(nd) if nd else None)
    out.update(designs=rows, reference_point=list(ref) if ref else None,
               hypervolume=pareto_math.hypervolume(nd, ref) if ref and nd else 0.0)
    return out


def design_map_frame(store: Store, study_id: int):
    """design_map as a DataFrame: task_id, code_version, feasible, dominated, failed_seeds, design.*, objective.*."""
    import pandas as pd
    head = ("task_id", "code_version", "feasible", "dominated", "failed_seeds")
    rows = [_flat_row({k: d[k] for k in head}, d["design"], d["objectives"])
            for d in design_map(store, study_id)["designs"]]
    return pd.DataFrame(rows, columns=None if rows else list(head))
