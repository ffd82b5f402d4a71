"""The design map: every design a study evaluated on all of its seeds, aggregated and ranked by dominance."""
from __future__ import annotations

import math

from vtvl.study import pareto as pareto_math
from vtvl.study.model import canonical_json, load_study
from vtvl.study.problem import TaskProblem
from vtvl.study.store import Store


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
