"""The design map: every design a study evaluated on all of its seeds, aggregated and ranked by dominance."""
from __future__ import annotations

import hashlib
import math

from vtvl.study import pareto as pareto_math
from vtvl.study.model import canonical_json, load_study
from vtvl.study.problem import TaskProblem
from vtvl.study.store import Store


def design_key(code_version: str, design: dict) -> str:
    """A design's short name in a study: the first 16 hex digits of sha256 of (code version, design)."""
    return hashlib.sha256(canonical_json([code_version, design]).encode()).hexdigest()[:16]


def design_map(store: Store, study_id: int, per_seed: bool = False) -> dict:
    """Every design the study evaluated on all of its seeds - the optimizers' iterates and their
    finite-difference points - with its Monte Carlo objectives and its feasibility under the study's
    constraints (a task's epsilon limits are that task's business, not the design's), and which of the
    feasible ones no other evaluated design dominates.

    The map is the wider picture of the design space the same flights bought; the task optima
    (`pareto_points`) are normally among its designs. Returns {"objectives": names, "designs": [{design,
    code_version, objectives, feasible, dominated, task_id, failed_seeds, key}], "hypervolume",
    "reference_point"} (the reference of the study's own hypervolume, so the two compare). A design is
    aggregated per code version (a study resumed after a rebuild keeps the builds apart). Evaluations
    belong to the study that computed them first (the store shares them by key): designs a study found
    cached from another study are in that study's map, not in this one's. `key` is :func:`design_key`;
    with `per_seed` each design also has "seeds": [{seed, status, metrics}] in the study's seed order, and
    the map "seeds" (that order).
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
    # a design's documents only where its aggregation reads them (a design quantity, a bound that is a path):
    # building them is a deep copy of the base files per design
    needs_docs = problem.needs_design_quantities or any(
        isinstance(b, str) for c in rs.study.constraints for b in (c.lower, c.upper))
    rows = []
    for g in groups.values():
        if not all(sd in g["recs"] for sd in seeds):
            continue  # a batch cut off mid-way: not a Monte Carlo estimate
        docs = rs.design_documents(g["design"]) if needs_docs else {}
        res = problem._aggregate(g["design"], docs, [g["recs"][sd] for sd in seeds])
        objs = [res.objectives.get(m, math.nan) for m in names]
        feasible = (res.failed_seeds == 0 and all(math.isfinite(v) for v in objs)
                    and all(x <= tol for c in res.constraints.values() for x in c["g"]))
        row = {"design": g["design"], "code_version": g["code_version"], "objectives": dict(zip(names, objs)),
               "feasible": feasible, "dominated": True, "task_id": g["task_id"], "failed_seeds": res.failed_seeds,
               "key": design_key(g["code_version"], g["design"])}
        if per_seed:
            row["seeds"] = [{"seed": sd, "status": g["recs"][sd]["status"], "metrics": g["recs"][sd]["metrics"]}
                            for sd in seeds]
        rows.append(row)
    feas = [r for r in rows if r["feasible"]]
    pts = [[r["objectives"][m] for m in names] for r in feas]
    for i in pareto_math.non_dominated(pts):
        feas[i]["dominated"] = False
    nd = [pts[i] for i, r in enumerate(feas) if not r["dominated"]]
    ref = store.hypervolume(study_id)[1] or (pareto_math.default_reference(nd) if nd else None)
    if per_seed:
        out["seeds"] = seeds
    out.update(designs=rows, reference_point=list(ref) if ref else None,
               hypervolume=pareto_math.hypervolume(nd, ref) if ref and nd else 0.0)
    return out
