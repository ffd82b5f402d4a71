"""The study's tables: its Pareto points and its design map flattened into rows (design.*, objective.*,
reported.*), the points with their held-out columns and convergence verdict.

Held-out columns of a point, per objective metric m (:mod:`vtvl.study.heldout`):
``train_<m>`` (the statistic on the training seeds), ``heldout_<m>`` (on the
validation seeds), ``heldout_delta_<m>`` with ``_lo`` / ``_hi`` (the mean paired
per-seed difference from the baseline design and its 95 % interval); then
``converged`` and ``convergence`` (the verdict and its reason). A point of a
store from before validation has them empty (NaN, None).

Only the store and pandas at import: the service's downloads (CSV, Parquet)
use this without importing the optimizer (the design map's aggregation is
imported when its table is asked for).
"""
from __future__ import annotations

from typing import Optional

from vtvl.study.store import Store


def _flat_row(head: dict, design: dict, objectives: dict, reported: Optional[dict] = None) -> dict:
    """One table row of a point: the head columns, then design.*, objective.* (and reported.*)."""
    row = dict(head)
    row.update({f"design.{k}": v for k, v in design.items()})
    row.update({f"objective.{k}": v for k, v in objectives.items()})
    row.update({f"reported.{k}": v for k, v in (reported or {}).items()})
    return row


def heldout_columns(point: dict, metrics: list[str]) -> dict:
    """The held-out and convergence columns of one Pareto point (module docstring)."""
    nan = float("nan")
    h = (point.get("heldout") or {}).get("metrics") or {}
    row = {}
    for m in metrics:
        r = h.get(m) or {}
        row[f"train_{m}"] = r.get("train", point["objectives"].get(m, nan))
        row[f"heldout_{m}"] = r.get("heldout", nan)
        row[f"heldout_delta_{m}"] = r.get("delta", nan)
        row[f"heldout_delta_{m}_lo"] = r.get("delta_lo", nan)
        row[f"heldout_delta_{m}_hi"] = r.get("delta_hi", nan)
    conv = point.get("convergence")
    row["converged"] = None if conv is None else bool(conv.get("converged"))
    from vtvl.study.convergence import verdict
    row["convergence"] = verdict(conv)
    return row


def pareto_frame(store: Store, study_id: int, all_points: bool = False):
    """The study's Pareto points as a DataFrame: design, objectives, feasibility, reported columns, then the
    held-out and convergence columns."""
    import pandas as pd
    metrics = [o["metric"] for o in store.study_spec(study_id)["objectives"]]
    rows = []
    for p in store.pareto_points(study_id, non_dominated_only=not all_points):
        row = _flat_row({"task_id": p["task_id"], "feasible": p["feasible"], "dominated": p["dominated"]},
                        p["design"], p["objectives"], p["reported"])
        row.update(heldout_columns(p, metrics))
        rows.append(row)
    return pd.DataFrame(rows)


def design_map_frame(store: Store, study_id: int):
    """design_map as a DataFrame: task_id, code_version, feasible, dominated, failed_seeds, design.*, objective.*."""
    import pandas as pd
    from vtvl.study.design_map import design_map
    head = ("task_id", "code_version", "feasible", "dominated", "failed_seeds")
    rows = [_flat_row({k: d[k] for k in head}, d["design"], d["objectives"])
            for d in design_map(store, study_id)["designs"]]
    return pd.DataFrame(rows, columns=None if rows else list(head))
