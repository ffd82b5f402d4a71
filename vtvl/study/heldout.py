"""Held-out validation: a design flown on seeds the optimizer never saw, beside the baseline, and the export rule.

A study's ``validation_seeds`` are disjoint from its training seeds (default:
20 seeds from 1000 up, training seeds skipped). At the end of every task its
optimum is flown on them, and so is the study's baseline design - the base
documents as they are, no variable set - on the same seeds (common random
numbers, shared by all tasks through the evaluation cache).
:func:`validate` returns the record stored with the task's result and its
Pareto point, per objective metric:

- ``train``: the objective's statistic on the training seeds (``train_se``
  its standard error), ``heldout``: the same statistic of the design on the
  validation seeds (``heldout_se``), ``baseline``: the baseline's;
- ``delta``: the mean paired per-seed difference design - baseline of the
  metric, with its 95 % Student-t interval ``delta_lo`` / ``delta_hi`` and in
  % of the baseline's mean (``rel_pct``, ``rel_lo_pct``, ``rel_hi_pct``), from
  :func:`vtvl.paper_table.paired_change`, over the seeds both flew; ``p_better``
  and ``p_worse`` the one-sided paired t-test p-values (objectives are
  minimised: better is a negative difference);

and for the flights: evaluations that failed on either side, the stable
flights of the design, and the one-sided 95 % Clopper-Pearson lower bound of
its probability of a stable flight on these seeds.

Export rule (:func:`export_verdict`): the selected design is exported only
if it is significantly better than the baseline on at least one objective -
Holm's step-down correction at 5 % over every "better" test of every
non-dominated design and objective - and significantly worse on none (one-
sided p < 0.05 uncorrected, the stricter guard), with no failed held-out
flight. A refused export stops unless forced; the verdict and the figures go
into the exported file's provenance either way.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from vtvl.study import mc_stats

ALPHA = 0.05


def _p_values(d: list[float]) -> tuple[float, float]:
    """One-sided paired t-test p-values (mean < 0, mean > 0) of differences d."""
    n = len(d)
    if n < 2:
        return 1.0, 1.0
    mean = math.fsum(d) / n
    sd = float(np.std(np.asarray(d, float), ddof=1))
    if sd == 0.0 or not math.isfinite(sd):
        if mean < 0:
            return 0.0, 1.0
        if mean > 0:
            return 1.0, 0.0
        return 0.5, 0.5
    from scipy.stats import t
    stat = mean / (sd / math.sqrt(n))
    return float(t.cdf(stat, n - 1)), float(t.sf(stat, n - 1))


def paired(design: list[float], base: list[float]) -> dict:
    """Paired comparison of per-seed values (NaN where a seed has no value): difference, interval, p-values."""
    from vtvl.paper_table import paired_change
    both = [(a, b) for a, b in zip(design, base) if math.isfinite(a) and math.isfinite(b)]
    out = {"n": len(both), "delta": math.nan, "delta_lo": math.nan, "delta_hi": math.nan, "rel_pct": math.nan,
           "rel_lo_pct": math.nan, "rel_hi_pct": math.nan, "p_better": 1.0, "p_worse": 1.0}
    if not both:
        return out
    c = paired_change([a for a, _ in both], [b for _, b in both])
    out.update(delta=c["diff_mean"], delta_lo=c["diff_ci95"][0], delta_hi=c["diff_ci95"][1], rel_pct=c["rel_pct"],
               rel_lo_pct=c["rel_ci95_pct"][0], rel_hi_pct=c["rel_ci95_pct"][1])
    out["p_better"], out["p_worse"] = _p_values([a - b for a, b in both])
    return out


def _series(recs: list[dict], metric: str, dq: dict) -> list[float]:
    if metric in dq:
        return [float(dq[metric])] * len(recs)
    out = []
    for r in recs:
        m = r.get("metrics") or {}
        out.append(float(m[metric]) if r["status"] == "ok" and metric in m else math.nan)
    return out


def _design_quantities(problem, docs: dict) -> dict:
    return problem._design_quantities(docs)


def validate(problem, values: dict, train: Optional[dict] = None, train_se: Optional[dict] = None) -> dict:
    """Fly a design and the baseline on the study's validation seeds (one batch, through the task's executor
    and the store) and compare them (module docstring). `train`: the design's training objectives."""
    rs = problem.rs
    seeds = [int(s) for s in problem.study.heldout_seeds]
    base_values = rs.baseline_values()
    design_docs = rs.design_documents(values)
    base_docs = rs.base_documents()
    rec_d, rec_b = problem.evaluate_cases([(values, design_docs), (base_values, base_docs)], seeds)
    dq_d, dq_b = _design_quantities(problem, design_docs), _design_quantities(problem, base_docs)
    metrics = {}
    for o in problem.study.objectives:
        xd, xb = _series(rec_d, o.metric, dq_d), _series(rec_b, o.metric, dq_b)
        hd, hd_se = mc_stats.statistic([x for x in xd if math.isfinite(x)], o.statistic)
        hb, _ = mc_stats.statistic([x for x in xb if math.isfinite(x)], o.statistic)
        metrics[o.metric] = {"statistic": o.statistic,
                             "train": (train or {}).get(o.metric, math.nan),
                             "train_se": (train_se or {}).get(o.metric, math.nan),
                             "heldout": hd, "heldout_se": hd_se, "baseline": hb, **paired(xd, xb)}
    stable = sum(1 for r in rec_d if r["status"] == "ok" and bool((r.get("metrics") or {}).get("stable", False)))
    stable_b = sum(1 for r in rec_b if r["status"] == "ok" and bool((r.get("metrics") or {}).get("stable", False)))
    return {"seeds": seeds, "baseline_design": base_values, "metrics": metrics,
            "failed": {"design": sum(1 for r in rec_d if r["status"] != "ok"),
                       "baseline": sum(1 for r in rec_b if r["status"] != "ok")},
            "stable": {"design": stable, "baseline": stable_b, "of": len(seeds), "confidence": 0.95,
                       "cp_lower": mc_stats.clopper_pearson_lower(stable, len(seeds), 0.95)}}


def holm(p_values: list[float], alpha: float = ALPHA) -> list[bool]:
    """Holm's step-down: which hypotheses are rejected at family-wise level alpha."""
    order = sorted(range(len(p_values)), key=lambda i: (p_values[i], i))
    rejected = [False] * len(p_values)
    m = len(p_values)
    for rank, i in enumerate(order):
        if p_values[i] <= alpha / (m - rank):
            rejected[i] = True
        else:
            break
    return rejected


def export_verdict(points: list[dict], selected_task: int, alpha: float = ALPHA) -> dict:
    """Whether the selected point may be exported (module docstring), over the non-dominated `points`
    (each with its task_id and heldout record). Returns {export, reason, better, worse, tests}."""
    tests = []
    for p in points:
        h = p.get("heldout") or {}
        for m, rec in sorted((h.get("metrics") or {}).items()):
            tests.append({"task_id": p["task_id"], "metric": m, "p_better": float(rec.get("p_better", 1.0)),
                          "p_worse": float(rec.get("p_worse", 1.0))})
    rejected = holm([t["p_better"] for t in tests], alpha)
    for t, r in zip(tests, rejected):
        t["better_holm"] = r
        t["worse"] = t["p_worse"] < alpha
    sel = next((p for p in points if p["task_id"] == selected_task), None)
    mine = [t for t in tests if t["task_id"] == selected_task]
    better = [t["metric"] for t in mine if t["better_holm"]]
    worse = [t["metric"] for t in mine if t["worse"]]
    h = (sel or {}).get("heldout")
    if not h:
        ok, reason = False, "the design has no held-out validation (a store from before validation)"
    elif h["failed"]["design"]:
        ok, reason = False, f"{h['failed']['design']} of its {len(h['seeds'])} held-out flights failed"
    elif worse:
        ok, reason = False, f"significantly worse than the baseline on {', '.join(worse)} (one-sided p < {alpha:g})"
    elif not better:
        ok, reason = False, (f"not significantly better than the baseline on any objective (Holm over "
                             f"{len(tests)} tests at {alpha:g})")
    else:
        ok, reason = True, (f"significantly better on {', '.join(better)} (Holm over {len(tests)} tests at "
                            f"{alpha:g}), significantly worse on none")
    return {"export": ok, "reason": reason, "better": better, "worse": worse, "tests": tests, "alpha": alpha}
