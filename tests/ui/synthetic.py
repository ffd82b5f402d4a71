"""A study with many stored evaluations, filled through the store API: the dashboard's one-payload test and
the design-map bench (bench/ui_bench.py). The designs lie on a grid of the two-quadratics problem, their
metrics are the analytic evaluator's own (vtvl.study.analytic.two_quadratics) on each of the study's seeds."""
from __future__ import annotations

import hashlib
import math

from service_helpers import study


def fill_design_study(store, evaluations: int, owner: str = "local", name: str = "many-designs") -> int:
    """A study of `evaluations` stored evaluations (evaluations / seeds designs), owned by `owner`; its id."""
    from vtvl.study.analytic import two_quadratics
    from vtvl.study.plan import code_version, create_study
    doc = study(name, divisions=1)
    sid, rs = create_study(store, doc)
    with store.transaction() as c:
        c.execute("UPDATE studies SET owner = ? WHERE study_id = ?", (owner, sid))
    seeds = [int(s) for s in rs.study.monte_carlo_seeds]
    n = evaluations // len(seeds)
    side = math.ceil(math.sqrt(n))
    cv = code_version()
    with store.transaction():
        for i in range(n):
            design = {"x": -1.0 + 3.0 * (i % side) / max(1, side - 1), "y": -1.0 + 2.0 * (i // side) / max(1, side - 1)}
            case = {"design": design}
            for seed in seeds:
                key = hashlib.sha256(f"{name}|{i}|{seed}".encode()).hexdigest()
                store.put_evaluation(key, study_id=sid, task_id=None, design=design, seed=seed, code_version=cv,
                                     status="ok", metrics=two_quadratics(case, seed), error=None, wall_time_s=0.0,
                                     worker="synthetic")
    return sid
