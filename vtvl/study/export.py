"""A study's chosen design, out of the store: the selected point and its controller / vehicle files.

The export rule (:func:`vtvl.study.heldout.export_verdict`): the selected
design is written only if it is significantly better than the baseline
design on at least one objective on the held-out seeds (Holm over every
non-dominated design and objective) and significantly worse on none;
otherwise :class:`ExportRefused`, unless ``force`` (write the refused design
anyway) or ``keep_baseline`` (write the baseline design - the study's base
files - in its place: what a scenario that flies the export should fly when
the study found nothing better; the provenance names the refused optimum and
the verdict, and ``"baseline_kept": true``). The written file's
``notes`` say what the design is worth, in words, and its ``provenance_note``
holds the figures as JSON: the training and held-out objectives, the paired
differences and their intervals, the verdict (and whether it was forced),
the task's convergence record.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

from vtvl._core import InputError
from vtvl.study.model import canonical_json, json_safe, load_study
from vtvl.study.store import Store


class ExportRefused(InputError):
    """The selected design is not significantly better on the held-out seeds (or worse somewhere)."""

    def __init__(self, message: str, verdict: dict):
        super().__init__(message)
        self.verdict = verdict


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


def _heldout_words(point: dict) -> str:
    h = point.get("heldout")
    if not h:
        return "no held-out validation"
    parts = []
    for m, r in h["metrics"].items():
        parts.append(f"{m} {r['train']:.6g} on the training seeds, {r['heldout']:.6g} held out, "
                     f"{r['rel_pct']:+.1f} % [{r['rel_lo_pct']:+.1f}, {r['rel_hi_pct']:+.1f}] against the baseline")
    return f"on {len(h['seeds'])} held-out seeds paired with the baseline design: " + "; ".join(parts)


def provenance(rs, study_id: int, point: dict, verdict: dict, forced: bool) -> dict:
    """What the exported file records about where it came from and what it is worth."""
    from vtvl.study.convergence import verdict as conv_verdict
    return {"study": rs.name, "store_study_id": study_id, "task_id": point["task_id"], "design": point["design"],
            "training_objectives": point["objectives"], "training_seeds": rs.study.monte_carlo_seeds,
            "heldout": point.get("heldout"),
            "export_verdict": {k: verdict[k] for k in ("export", "reason", "better", "worse", "alpha")},
            "forced": bool(forced), "convergence": point.get("convergence"),
            "convergence_verdict": conv_verdict(point.get("convergence"))}


def export_design(store: Store, study_id: int, controller_file=None, vehicle_file=None,
                  weights: Optional[list[float]] = None, force: bool = False, keep_baseline: bool = False) -> dict:
    """Write the selected design's full controller (and/or vehicle) file, validated by the core, if the
    export rule lets it (module docstring); ExportRefused otherwise, unless `force` (the design anyway)
    or `keep_baseline` (the baseline design instead, its provenance saying why)."""
    if force and keep_baseline:
        raise InputError("export: --force and --keep-baseline exclude each other")
    import vtvl
    from vtvl.study.convergence import verdict as conv_verdict
    from vtvl.study.heldout import export_verdict
    study = store.get_study(study_id)
    rs = load_study(study["spec"])
    point = select_point(store, study_id, weights)
    verdict = export_verdict(store.pareto_points(study_id), point["task_id"])
    if not verdict["export"] and not force and not keep_baseline:
        raise ExportRefused(f"study {study_id}: task {point['task_id']}'s design is not exported: {verdict['reason']}"
                            " (give --force to write it anyway, or --keep-baseline to write the baseline design in "
                            "its place; the provenance then records the verdict)", verdict)
    baseline = keep_baseline and not verdict["export"]
    docs = rs.base_documents() if baseline else rs.design_documents(point["design"])
    written = {}
    prov = provenance(rs, study_id, point, verdict, force and not verdict["export"])
    prov["baseline_kept"] = baseline
    if baseline:
        prov["written_design"] = rs.baseline_values()
        note = (f"the BASELINE design, kept by the design study {rs.name!r} (store study {study_id}): its selected "
                f"optimum (task {point['task_id']}: "
                + ", ".join(f"{k} = {v:.6g}" for k, v in point["design"].items())
                + ") was refused by the held-out export rule: " + verdict["reason"] + "; " + _heldout_words(point)
                + f"; optimizer: {conv_verdict(point.get('convergence'))}; written: the base files' values "
                + ", ".join(f"{k} = {v:.6g}" for k, v in rs.baseline_values().items()))
    else:
        note = (f"written by the design study {rs.name!r} (store study {study_id}, task {point['task_id']}): "
                + ", ".join(f"{k} = {v:.6g}" for k, v in point["design"].items())
                + "; training objectives: " + ", ".join(f"{k} = {v:.6g}" for k, v in point["objectives"].items())
                + "; " + _heldout_words(point)
                + f"; export verdict: {'exported' if verdict['export'] else 'REFUSED, written with --force'}: "
                + verdict["reason"] + f"; optimizer: {conv_verdict(point.get('convergence'))}")
    prov_text = canonical_json(json_safe(prov))
    if controller_file:
        ctrl = docs["controller"]
        ctrl["name"] = f"{rs.name}-baseline-kept" if baseline else f"{rs.name}-tuned"
        ctrl["notes"] = note
        ctrl["provenance_note"] = prov_text
        vtvl.load_controller(ctrl)
        written["controller"] = _write_document(ctrl, controller_file)
    if vehicle_file:
        veh = docs["vehicle"]
        veh["notes"] = note
        veh["provenance_note"] = prov_text
        vtvl.load_vehicle(veh)
        written["vehicle"] = _write_document(veh, vehicle_file)
    return {"point": point, "written": written, "verdict": verdict, "provenance": prov}


