"""Planning a study: its tasks (integer combinations x Pareto points), its evaluation budget, its store entry.

A study is a set of independent tasks; one task = one optimizer run for one
combination of the integer variables (the engine count, enumerated outside
the continuous search) and one Pareto point (a weighted sum over the
objectives' simplex, or an epsilon-constraint level). The planned budget
(:func:`evaluations_per_task`, broken down by :func:`task_budget`) is the one
formula the service's cost bound, its ``evaluations_planned``, the cost
model (:mod:`vtvl.study.cost`) and every runner's progress total use: the
optimizer's requests, the roughness estimate (:mod:`vtvl.study.noise`), the
gradient of the convergence test and the held-out validation flights (the
optimum and the baseline design on every validation seed).

The planner refuses a study whose seeds cannot support its statistics
(:func:`check_seed_rules`, message naming both numbers): a quantile or tail
objective or constraint (p90, p95, cvar90) needs 20 training seeds (and 20
validation seeds), a probability constraint ``ln(1 - c) / ln(p)`` training
seeds (:mod:`vtvl.study.mc_stats`).
"""
from __future__ import annotations

import itertools
import math

from vtvl.study import mc_stats, noise
from vtvl.study.model import ResolvedStudy, Study, StudyFileError, load_study
from vtvl.study.store import Store


def code_version() -> str:
    """vtvl.__version__ + the core's git commit: part of every evaluation key."""
    import vtvl
    return f"{vtvl.__version__}+{getattr(vtvl._core, 'git_commit', 'unknown')}"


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


def check_seed_rules(study: Study, label: str = "<study>") -> None:
    """Refuse statistics the seeds cannot support (StudyFileError naming the field and both numbers)."""
    n_train, n_val = len(study.monte_carlo_seeds), len(study.heldout_seeds)
    need = mc_stats.QUANTILE_MIN_SEEDS
    items = [(f"objectives[{i}]", o.statistic) for i, o in enumerate(study.objectives)] + \
        [(f"constraints[{i}]", c.statistic) for i, c in enumerate(study.constraints)]
    for here, stat in items:
        if not mc_stats.needs_quantile_seeds(stat):
            continue
        if n_train < need:
            raise StudyFileError(label, f"{here}.statistic", f"the statistic {stat!r} needs at least {need} training "
                                 f"seeds; the study has {n_train}")
        if here.startswith("objectives") and n_val < need:
            raise StudyFileError(label, "validation_seeds", f"the statistic {stat!r} needs at least {need} "
                                 f"validation seeds; the study has {n_val}")
    for i, c in enumerate(study.constraints):
        if c.statistic != "probability":
            continue
        need_p = mc_stats.seeds_for_probability(float(c.lower), c.confidence)
        if n_train < need_p:
            raise StudyFileError(label, f"constraints[{i}].statistic", (
                f"P({c.quantity}) >= {c.lower:g} at {100 * c.confidence:g} % confidence needs at least {need_p} "
                f"training seeds (ln(1 - {c.confidence:g}) / ln({c.lower:g}) = "
                f"{math.log(1 - c.confidence) / math.log(c.lower):.2f}); the study has {n_train}"))


def plan_tasks(rs: ResolvedStudy) -> list[tuple[str, dict]]:
    """(task_key, task spec) for every integer combination x Pareto point; refuses broken seed rules."""
    check_seed_rules(rs.study, rs.label)
    ints = rs.study.integers
    tasks = []
    for combo in itertools.product(*[v.values for v in ints]) if ints else [()]:
        fixed = {v.name: int(c) for v, c in zip(ints, combo)}
        for req in pareto_requests(rs.study):
            key = "|".join([f"{k}={v}" for k, v in fixed.items()] + [req["label"]])
            tasks.append((key, {"fixed": fixed, "pareto": req}))
    return tasks


def gradient_based(study: Study) -> bool:
    """Whether the study's algorithm asks for gradients (NLopt's LD_*): then a request is a point and its
    forward-difference neighbours."""
    return study.optimizer.algorithm.startswith("LD_")


def gradient_points(study: Study) -> int:
    """Neighbours of one finite-difference gradient: n forward, 2 n central."""
    return len(study.continuous) * (2 if study.optimizer.fd_difference == "central" else 1)


def evaluations_per_request(study: Study) -> int:
    """Flights of one optimizer request: the point (and its finite-difference neighbours, for a
    gradient-based algorithm) times the Monte Carlo seeds."""
    points = 1 + (gradient_points(study) if gradient_based(study) else 0)
    return points * len(study.monte_carlo_seeds)


def noise_points(study: Study, expected: bool = False) -> int:
    """Points of the roughness estimate (vtvl.study.noise): ECnoise's m + 1 per try (up to all its steps),
    two second differences, a third for central differences, per variable; `expected`: one ECnoise try."""
    if all(v.fd_step or study.optimizer.fd_step for v in study.continuous):
        return 0  # every step fixed: no estimate
    tries = 1 if expected else len(noise.ECNOISE_STEPS) + 1
    per_var = (noise.M_POINTS + 1) * tries + 4 + (4 if study.optimizer.fd_difference == "central" else 0)
    return 1 + len(study.continuous) * per_var


def task_budget(study: Study, expected: bool = False) -> dict:
    """Evaluations of one task by purpose (at most, or `expected` for the roughness estimate's one try)."""
    seeds = len(study.monte_carlo_seeds)
    return {"optimizer": evaluations_per_request(study) * study.optimizer.max_evaluations,
            "noise": noise_points(study, expected) * seeds,
            "convergence": gradient_points(study) * seeds,
            "validation": 2 * len(study.heldout_seeds)}


def evaluations_per_task(study: Study) -> int:
    """The most evaluations one task can ask for: the optimizer's budget of requests x a request's flights,
    the roughness estimate, the convergence test's gradient and the held-out validation (design and
    baseline on every validation seed)."""
    return sum(task_budget(study).values())


def requests_to_converge(study: Study) -> int:
    """A rule of thumb for the optimizer requests a task needs to converge: a quasi-Newton method (SLSQP)
    forms its Hessian from about n gradients and then takes a few more steps, 4 (n + 1); a model-based
    derivative-free one (COBYLA, BOBYQA) first needs about 2 n + 1 points for its model, 10 (n + 1)."""
    n = len(study.continuous)
    return 4 * (n + 1) if gradient_based(study) else 10 * (n + 1)


def create_study(store: Store, source, base_dir=None) -> tuple[int, ResolvedStudy]:
    """Load a study file and put it in the store (idempotent: the same study gives the same id)."""
    rs = source if isinstance(source, ResolvedStudy) else load_study(source, base_dir)
    sid = store.create_study(rs.name, rs.hash, rs.resolved_doc, code_version(), plan_tasks(rs))
    return sid, rs
