"""Planning a study: its tasks (integer combinations x Pareto points), its evaluation budget, its store entry.

A study is a set of independent tasks; one task = one optimizer run for one
combination of the integer variables (the engine count, enumerated outside
the continuous search) and one Pareto point (a weighted sum over the
objectives' simplex, or an epsilon-constraint level). The planned budget
(:func:`evaluations_per_task`) is the one formula the service's cost bound,
its ``evaluations_planned`` and every runner's progress total use.
"""
from __future__ import annotations

import itertools

from vtvl.study.model import ResolvedStudy, Study, load_study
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


def gradient_based(study: Study) -> bool:
    """Whether the study's algorithm asks for gradients (NLopt's LD_*): then a request is a point and its
    forward-difference neighbours."""
    return study.optimizer.algorithm.startswith("LD_")


def evaluations_per_request(study: Study) -> int:
    """Flights of one optimizer request: the point (and its forward-difference neighbours, for a
    gradient-based algorithm) times the Monte Carlo seeds."""
    points = 1 + (len(study.continuous) if gradient_based(study) else 0)
    return points * len(study.monte_carlo_seeds)


def evaluations_per_task(study: Study) -> int:
    """The most evaluations one task can ask for: its optimizer's budget of requests x a request's flights."""
    return evaluations_per_request(study) * study.optimizer.max_evaluations


def create_study(store: Store, source, base_dir=None) -> tuple[int, ResolvedStudy]:
    """Load a study file and put it in the store (idempotent: the same study gives the same id)."""
    rs = source if isinstance(source, ResolvedStudy) else load_study(source, base_dir)
    sid = store.create_study(rs.name, rs.hash, rs.resolved_doc, code_version(), plan_tasks(rs))
    return sid, rs
