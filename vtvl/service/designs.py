"""The design map as one compact payload: ``GET /v1/studies/{id}/designs`` (and the dashboard's chart).

Every design the study evaluated on all of its seeds (:func:`vtvl.study.design_map.design_map`)
in columns, not one object a design: names once, values in lists, so a
study of 10,000 evaluations is one response of a few hundred kilobytes. Beside
the Monte Carlo objectives each design carries its per-seed status and the
per-seed values of the metrics the study uses (its objectives' and its
constraints' quantities). ``optima`` adds, for the designs that are a task's
optimum, what the task knows about them: the held-out figures
(``train_<m>``, ``heldout_<m>``, ``heldout_delta_<m>`` with ``_lo`` / ``_hi``,
from the point's ``heldout`` record where the study validated its optima) and
the task's convergence record. Non-finite numbers are ``null`` like every
response. :class:`DesignCache` keeps the payload of a study until its row or
its evaluation count changes.
"""
from __future__ import annotations

from collections import OrderedDict
from typing import Optional

from vtvl.study.model import json_safe
from vtvl.study.model import DEFAULT_EVALUATOR, canonical_json
from vtvl.study.store import Store


def heldout_figures(point: dict, metrics: list[str]) -> dict:
    """The held-out figures of a Pareto point with a held-out record (``heldout.metrics[m]`` = {train,
    heldout, delta, delta_lo, delta_hi}); {} for a point without one."""
    h = (point.get("heldout") or {}).get("metrics") or {}
    out = {}
    for m in metrics:
        r = h.get(m)
        if not r:
            continue
        out[f"train_{m}"] = r.get("train", point["objectives"].get(m))
        out[f"heldout_{m}"] = r.get("heldout")
        for k in ("delta", "delta_lo", "delta_hi"):
            out[f"heldout_{k.replace('delta', 'delta_' + m, 1)}"] = r.get(k)
    return out


def designs_payload(store: Store, study_id: int) -> dict:
    """The /designs payload of one study (module docstring; schema :class:`vtvl.service.models.Designs`)."""
    from vtvl.study.design_map import design_map
    spec = store.study_spec(study_id)
    names = [o["metric"] for o in spec["objectives"]]
    variables = [v["name"] for v in spec.get("variables", [])]
    integers = [v["name"] for v in spec.get("variables", []) if v.get("type") == "integer"]
    seed_metrics = list(dict.fromkeys(names + [c["quantity"] for c in spec.get("constraints", [])
                                               if c.get("quantity")]))
    dmap = design_map(store, study_id, per_seed=True)
    rows = dmap["designs"]
    seeds = dmap.get("seeds", [])

    def per_seed(d: dict, m: str) -> list:
        out = []
        for s in d["seeds"]:
            v = (s["metrics"] or {}).get(m)
            out.append(float(v) if isinstance(v, (int, float)) else None)
        return out

    cols = {
        "key": [d["key"] for d in rows], "task_id": [d["task_id"] for d in rows],
        "feasible": [bool(d["feasible"]) for d in rows], "dominated": [bool(d["dominated"]) for d in rows],
        "failed_seeds": [int(d["failed_seeds"]) for d in rows],
        "design": {v: [d["design"].get(v) for d in rows] for v in variables},
        "objective": {m: [d["objectives"].get(m) for d in rows] for m in names},
        "seed_status": [[s["status"] for s in d["seeds"]] for d in rows],
        "seed_metric": {m: [per_seed(d, m) for d in rows] for m in seed_metrics},
    }
    by_design = {canonical_json(d["design"]): d["key"] for d in rows}
    optima: dict[str, dict] = {}
    for p in store.pareto_points(study_id, non_dominated_only=False):
        key = by_design.get(canonical_json(p["design"]))
        if key is None:
            continue
        o = optima.setdefault(key, {"task_ids": [], "figures": {}, "convergence": []})
        o["task_ids"].append(p["task_id"])
        o["figures"].update(heldout_figures(p, names))
        o["convergence"].append(p.get("convergence"))
    return json_safe({
        "study_id": study_id, "objectives": names, "variables": variables, "integer_variables": integers,
        "color_by": integers[0] if integers else None, "seeds": seeds, "seed_metrics": seed_metrics,
        "count": len(rows), "evaluations_stored": int(store.study_row(study_id).get("evaluations_stored") or 0),
        "hypervolume": dmap.get("hypervolume"), "reference_point": dmap.get("reference_point"),
        "flown": spec.get("evaluator", DEFAULT_EVALUATOR) == DEFAULT_EVALUATOR, "columns": cols, "optima": optima})


class DesignCache:
    """The newest /designs payloads (as JSON bytes) of a few studies, keyed by what changes them: the
    study's row (updated_at: a task started or ended) and its evaluation count."""

    def __init__(self, size: int = 4):
        self.size, self.items = size, OrderedDict()

    @staticmethod
    def version(row: dict) -> str:
        return f"{row['study_id']}-{int(row.get('evaluations_stored') or 0)}-{row['updated_at']!r}"

    def get(self, study_id: int, version: str) -> Optional[tuple[bytes, dict]]:
        hit = self.items.get(study_id)
        if hit is not None and hit[0] == version:
            self.items.move_to_end(study_id)
            return hit[1], hit[2]
        return None

    def put(self, study_id: int, version: str, body: bytes, payload: dict) -> None:
        self.items[study_id] = (version, body, payload)
        self.items.move_to_end(study_id)
        while len(self.items) > self.size:
            self.items.popitem(last=False)
