"""One task's optimisation problem: unit-box coordinates, batches of evaluations, Monte Carlo aggregation.

Each objective (and gradient) request of the optimizer is one batch, the
design point and its finite-difference neighbours (one step per variable,
in unit-box coordinates: forward, backward at the upper bound; or central,
one-sided at the box edges) times the Monte Carlo seeds, handed to the
executor at once, so the neighbours run in parallel. The steps are chosen
per variable from the objective's measured roughness at the start point
(:meth:`TaskProblem.estimate_noise`, :mod:`vtvl.study.noise`) unless the
study fixes them (``fd_step``); a study that fixes every step gets no
estimate (and its convergence test no gradient error: gtol alone).

Objectives and constraints are statistics over the training seeds
(:mod:`vtvl.study.mc_stats`: mean, p90, cvar90, max, min; for constraints also
p95 margins, ``all`` seeds and the Clopper-Pearson ``probability`` bound);
each objective carries its standard error (``objective_se``).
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
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from vtvl.study import mc_stats
from vtvl.study import noise as noise_mod
from vtvl.study.model import DESIGN_QUANTITIES, ResolvedStudy, canonical_json
from vtvl.study.plan import code_version
from vtvl.study.store import Store

ProgressCallback = Callable[[dict], None]
FAILED_OBJECTIVE = 1e6  # the scalarised objective of a design without one successful seed


@dataclass
class DesignResult:
    """Aggregates of one design over the seeds."""
    values: dict
    objectives: dict            # metric -> Monte Carlo statistic (NaN if no seed succeeded)
    constraints: dict           # label -> {"value", "lower", "upper", "g"} (g <= 0 feasible, normalised)
    reported: dict              # beside the results: solve times, QP iterations, T/W
    failed_seeds: int
    objective_se: dict = field(default_factory=dict)  # metric -> standard error of the statistic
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
        self.progress.setdefault("computed", 0)
        self.progress.setdefault("t0", time.monotonic())
        self.fixed = dict(task["spec"]["fixed"])
        self.request = task["spec"]["pareto"]
        self.vars = self.study.continuous
        self.n = len(self.vars)
        self.seeds = self.study.monte_carlo_seeds
        self.code = code_version()
        self.scenario_hash = hashlib.sha256(canonical_json(rs.scenario).encode()).hexdigest()
        st = self.study.optimizer
        self.difference = st.fd_difference
        self.fixed_steps = [v.fd_step or st.fd_step for v in self.vars]  # None: chosen from the roughness
        self.steps = np.array([h if h else noise_mod.H_STEP[1] for h in self.fixed_steps], float)
        self.forward_steps = self.steps.copy()  # a central difference's one-sided step at a box edge
        self.noise: Optional[list[dict]] = None
        self.gradients = 0
        self.last_gradient: Optional[tuple[np.ndarray, np.ndarray, np.ndarray]] = None  # z, grad f, grad g
        self.cache: dict[bytes, tuple[DesignResult, Optional[np.ndarray], Optional[np.ndarray]]] = {}
        self.requests = 0
        self.keys_seen: set[str] = set()
        self.computed = 0
        self.lost = 0  # evaluations the executor lost (a dead process, a failed host): not stored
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
        if b.landing_mode:  # only when set: a study that leaves it to the scenario keeps its evaluation keys
            case["landing_mode"] = b.landing_mode
        hashed = {k: v for k, v in case.items() if k != "scenario"}
        hashed["scenario_sha256"] = self.scenario_hash
        return case, hashlib.sha256(canonical_json(hashed).encode()).hexdigest()

    def eval_key(self, case_hash: str, seed: int) -> str:
        return hashlib.sha256(f"{case_hash}|seed={int(seed)}|code={self.code}".encode()).hexdigest()

    def evaluate_points(self, zs: list[np.ndarray]) -> list[DesignResult]:
        """One batch: every point x every training seed, cached evaluations from the store, the rest on the
        executor; aggregated over the seeds."""
        planning = getattr(self.executor, "check_planning", None)  # a worker's: cancel and shutdown, promptly
        designs = []
        for z in zs:
            if planning is not None:
                planning()
            values = self.physical(z)
            designs.append((values, self.rs.design_documents(values)))
        recs = self.evaluate_cases(designs, self.seeds)
        return [self._aggregate(values, docs, r) for (values, docs), r in zip(designs, recs)]

    def evaluate_cases(self, designs: list[tuple[dict, dict]], seeds: list[int]) -> list[list[dict]]:
        """One batch of (values, documents) designs x seeds: the records, per design in seed order."""
        jobs: dict[str, dict] = {}
        keyed = []
        planning = getattr(self.executor, "check_planning", None)
        for values, docs in designs:
            if planning is not None:
                planning()
            case, chash = self._case(values, docs)
            keys = [self.eval_key(chash, s) for s in seeds]
            keyed.append(keys)
            for s, k in zip(seeds, keys):
                jobs.setdefault(k, {"key": k, "evaluator": self.study.evaluator, "case": case, "seed": s})
        stored = self.store.get_evaluations(jobs)
        records = {k: r for k, r in stored.items()}
        todo = [j for k, j in jobs.items() if k not in stored]
        new_keys = [k for k in jobs if k not in self.keys_seen]
        self.keys_seen.update(jobs)
        self.progress["done"] += len([k for k in new_keys if k in stored])
        self._emit({"event": "batch", "points": len(designs), "evaluations": len(jobs), "cached": len(jobs) - len(todo)})
        for rec in self.executor.run(todo):
            job = jobs[rec["key"]]
            if rec.get("lost"):
                self.lost += 1  # a failed design for this run only; a later run computes it
            else:
                self.store.put_evaluation(rec["key"], study_id=self.study_id, task_id=self.task["task_id"],
                                          design=job["case"]["design"], seed=job["seed"], code_version=self.code,
                                          status=rec["status"], metrics=rec["metrics"], error=rec["error"],
                                          wall_time_s=rec["wall_time_s"], worker=rec["worker"])
                self.computed += 1
            records[rec["key"]] = rec
            self.progress["done"] += 1
            self.progress["computed"] += 1
            self._emit({"event": "evaluation", "status": rec["status"]})
        return [[records[k] for k in keys] for keys in keyed]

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

        objectives, objective_se = {}, {}
        for o in self.study.objectives:
            objectives[o.metric], objective_se[o.metric] = mc_stats.statistic(series(o.metric), o.statistic)
        constraints = {}
        for c in self.study.constraints:
            if c.statistic in ("all", "probability"):
                good = sum(1 for r in recs if r["status"] == "ok" and bool(r["metrics"].get(c.quantity, False)))
                if c.statistic == "all":
                    constraints[c.label] = {"value": good, "of": len(recs), "g": [1.0 - good / len(recs)]}
                else:
                    bound = mc_stats.clopper_pearson_lower(good, len(recs), c.confidence)
                    constraints[c.label] = {"value": bound, "count": good, "of": len(recs), "lower": c.lower,
                                            "confidence": c.confidence, "g": [float(c.lower) - bound]}
                continue
            value = mc_stats.statistic(series(c.quantity), c.statistic)[0]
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
        reported.update({f"{m}_se": v for m, v in objective_se.items()})  # each objective's standard error
        reported["wall_time_s_mean"] = _stat([r["wall_time_s"] for r in recs if r.get("wall_time_s") is not None],
                                             "mean")
        res = DesignResult(values, objectives, constraints, reported, failed, objective_se)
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
        stencils = []  # per variable: (index of the + point, index of the - point or None (the centre), step)
        if need_grad:
            for i in range(self.n):
                h = self.steps[i]
                if self.difference == "central" and z[i] - h >= 0.0 and z[i] + h <= 1.0:
                    for d in (h, -h):
                        zi = z.copy()
                        zi[i] = z[i] + d
                        points.append(zi)
                    stencils.append((len(points) - 2, len(points) - 1, 2.0 * h))
                    continue
                h = self.forward_steps[i]
                zi = z.copy()
                sign = 1.0 if z[i] + h <= 1.0 else -1.0
                zi[i] = z[i] + sign * h
                points.append(zi)
                stencils.append((len(points) - 1, None, sign * h))
        results = self.evaluate_points(points)
        base = results[0]
        grad_f = grad_g = None
        if need_grad:
            grad_f = np.zeros(self.n)
            grad_g = np.zeros((len(base.g), self.n))
            for i, (a, b, d) in enumerate(stencils):
                lo = results[b] if b is not None else base
                grad_f[i] = (results[a].scalar - lo.scalar) / d
                grad_g[:, i] = (np.array(results[a].g) - np.array(lo.g)) / d
            self.gradients += 1
            self.last_gradient = (z.copy(), grad_f.copy(), grad_g.copy())
        self.requests += 1
        entry = (base, grad_f, grad_g)
        self.cache[key] = entry
        self._record(z, base)
        return entry

    def estimate_noise(self, z0: np.ndarray) -> list[dict]:
        """The objective's roughness per variable at z0 and the finite-difference steps it gives
        (vtvl.study.noise); steps the study fixes (fd_step) stay. Done once per task."""
        if self.noise is not None:
            return self.noise
        if all(self.fixed_steps):  # the study fixed every step: no estimate, the convergence test uses gtol alone
            self.noise = [{"fixed": True, "h_used": float(h), "gradient_error": 0.0, "eps_f": None}
                          for h in self.steps]
            return self.noise
        start = self.evaluate_points([np.asarray(z0, float)])[0]
        if start.failed_seeds or not math.isfinite(start.scalar):  # nothing to measure the roughness of
            why = f"the start point failed on {start.failed_seeds} of {len(self.seeds)} seeds"
            self.noise = [{"fixed": bool(h), "h_used": float(h or noise_mod.FALLBACK_STEP), "gradient_error": 0.0,
                           "eps_f": None, "skipped": why} for h in self.fixed_steps]
            self.steps[:] = self.forward_steps[:] = [d["h_used"] for d in self.noise]
            return self.noise
        f0 = start.scalar
        self.noise = noise_mod.estimate(lambda pts: [r.scalar for r in self.evaluate_points(pts)], z0, f0,
                                        self.difference)
        for i, d in enumerate(self.noise):
            forward = noise_mod.fd_step(d["eps_f"], d["f2"], difference="forward")
            fixed = self.fixed_steps[i]
            self.steps[i] = fixed or d["h"]
            self.forward_steps[i] = fixed or forward
            d["h_used"] = float(self.steps[i])
            d["fixed"] = bool(fixed)
            d["gradient_error"] = noise_mod.gradient_error(d, float(self.steps[i]), self.difference)
        return self.noise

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
        from vtvl.study.cost import seconds_left
        pr = self.progress
        event.update({"study_id": self.study_id, "task_id": self.task["task_id"], "task_key": self.task["task_key"],
                      "evaluations_done": pr["done"], "evaluations_total": pr["total"],
                      "seconds_left": seconds_left(pr["done"], pr["total"], pr["computed"],
                                                   time.monotonic() - pr["t0"]),
                      "seconds_per_evaluation": (time.monotonic() - pr["t0"]) / pr["computed"]
                      if pr["computed"] else None})
        try:
            self.on_progress(event)
        except Exception:  # noqa: BLE001 - a progress display never stops a study
            pass
