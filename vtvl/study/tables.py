"""The study's tables: its Pareto points flattened into rows (design.*, objective.*, reported.*).

Only the store and pandas: the service's downloads (CSV, Parquet) use this
without importing the optimizer.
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


def pareto_frame(store: Store, study_id: int, all_points: bool = False):
    """The study's Pareto points as a DataFrame: design, objectives, feasibility, reported columns."""
    import pandas as pd
    rows = []
    for p in store.pareto_points(study_id, non_dominated_only=not all_points):
        rows.append(_flat_row({"task_id": p["task_id"], "feasible": p["feasible"], "dominated": p["dominated"]},
                              p["design"], p["objectives"], p["reported"]))
    return pd.DataFrame(rows)
