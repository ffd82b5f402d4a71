"""The discrepancy workflow: read a log, find where model and data disagree,
name the effect(s), add them to the vehicle and show the gap shrink.

    report = discrepancy("NAME.csv", out_dir="DIR")

writes DIR/report.json (format of measured-data.md), DIR/vehicle.updated.json
and DIR/report.html.
"""
from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from pathlib import Path

from vtvl.validation.compare import gap, make_problem, significant_channels, where
from vtvl.validation.fit import ALPHA, MIN_EXPLAINED_FRACTION, SearchResult, search
from vtvl.validation.logs import MeasuredLog, read_log

REPORT_SCHEMA = "vtvl.discrepancy-report/1"
CRITERION = (f"BIC on held-out samples with the sensor noise as known variance (score = BIC drop = chi2 drop - k ln N); "
             f"kept if the held-out chi2 drop exceeds chi2_k(1 - {ALPHA}/m), m = candidates tried (Bonferroni), "
             f"and explains >= {int(100 * MIN_EXPLAINED_FRACTION)} % of the excess chi2")


@dataclass
class DiscrepancyResult:
    report: dict
    updated_vehicle: dict
    log: MeasuredLog
    search: SearchResult
    residuals_before: dict
    residuals_after: dict
    problem: object


def discrepancy(log_path, out_dir=None, progress=None, max_effects: int = 4) -> DiscrepancyResult:
    log = read_log(log_path)
    problem = make_problem(log)
    base = dict(problem.base_effects)
    res0 = problem.residuals(base)
    gap_before = gap(problem, res0)
    sig0 = significant_channels(problem, res0)
    if sig0:
        sr = search(problem, max_effects=max_effects, progress=progress)
    else:
        sr = SearchResult(base, [], [], [])
    res1 = problem.residuals(sr.effects)
    sig1 = significant_channels(problem, res1) if sig0 else {}
    if not sig0:
        verdict = "no significant discrepancy"
    elif not sr.accepted or sig1:
        # No candidate set brings the model within the noise on the held-out samples: the
        # disagreement is structural. What the candidates absorbed is reported beside, not as the cause.
        verdict = "unexplained"
    else:
        verdict = "explained"
    named = []
    for a in sr.accepted:
        step = next((s for s in sr.steps if s.accepted is not None and s.accepted.name == a.name), None)
        runner = None
        if step is not None:
            others = [r for r in step.ranked if r.name != a.name]
            runner = others[0] if others else None
        named.append({"name": a.name, "parameters": a.effect,
                        "evidence": {"criterion": CRITERION, "score": float(a.score),
                                     "runner_up": runner.name if runner else None,
                                     "runner_up_score": float(runner.score) if runner else None,
                                     "heldout_chi2_drop": float(a.drop),
                                     "explained_fraction_of_excess": float(a.explained_fraction),
                                     "threshold": float(step.threshold) if step else None,
                                     "candidates_tried": len(step.ranked) if step else 0}})
    updated = copy.deepcopy(log.vehicle)
    if verdict == "explained":
        effects, gap_after = named, gap(problem, res1)
        if sr.effects:
            updated["effects"] = copy.deepcopy(sr.effects)
    else:  # the model stays as it was
        effects, gap_after = [], gap_before
        res1 = res0
    report = {
        "schema": REPORT_SCHEMA,
        "log": log.name,
        "gap_before": gap_before,
        "where": where(problem, res0),
        "effects": effects,
        "gap_after": gap_after,
        "updated_vehicle": "vehicle.updated.json",
        "verdict": verdict,
    }
    if getattr(problem, "window", None) is not None:
        report["comparison_window"] = dict(problem.window)
    if verdict == "unexplained":
        tried = []
        for i, s in enumerate(sr.steps):
            for f in s.ranked:
                tried.append({"step": i + 1, "name": f.name, "parameters": f.effect, "score": float(f.score),
                              "heldout_chi2_drop": float(f.drop),
                              "explained_fraction_of_excess": float(f.explained_fraction),
                              "significant": bool(f.significant)})
        partial_res = problem.residuals(sr.effects)
        report["unexplained"] = {
            "note": ("no candidate set of the library brings the model within the sensor noise on the held-out "
                     "samples; the residual sits in the channels and windows below"),
            "channels": {k: float(v) for k, v in (sig1 or sig0).items()},
            "where": where(problem, partial_res) if named else report["where"],
            "candidates_tried": tried,
            "partial_effects": named,
            "gap_with_partial_effects": gap(problem, partial_res) if named else gap_before,
        }
    result = DiscrepancyResult(report, updated, log, sr, res0, res1, problem)
    if out_dir is not None:
        write_outputs(result, Path(out_dir))
    return result


def write_outputs(result: DiscrepancyResult, out: Path) -> dict:
    import vtvl
    from vtvl.validation.report import write_html
    out.mkdir(parents=True, exist_ok=True)
    vtvl.load_vehicle(result.updated_vehicle)  # the updated model must load
    (out / "vehicle.updated.json").write_text(json.dumps(result.updated_vehicle, indent=2))
    tmp = out / "report.json.tmp"
    tmp.write_text(json.dumps(result.report, indent=2))
    tmp.replace(out / "report.json")
    html = write_html(result, out / "report.html")
    return {"report": out / "report.json", "vehicle": out / "vehicle.updated.json", "html": html}
