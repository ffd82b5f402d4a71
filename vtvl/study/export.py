"""A study's chosen design, out of the store: the selected point and its controller / vehicle files."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

from vtvl.study.model import load_study
from vtvl.study.store import Store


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


def _write_document(doc: dict, path) -> str:
    """Write a JSON document atomically (a temporary file renamed over the target); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(p.suffix + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    tmp.replace(p)
    return str(p)


def export_design(store: Store, study_id: int, controller_file=None, vehicle_file=None,
                  weights: Optional[list[float]] = None) -> dict:
    """Write the selected design's full controller (and/or vehicle) file, validated by the core."""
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
        written["controller"] = _write_document(ctrl, controller_file)
    if vehicle_file:
        veh = docs["vehicle"]
        veh["notes"] = note
        vtvl.load_vehicle(veh)
        written["vehicle"] = _write_document(veh, vehicle_file)
    return {"point": point, "written": written}
