"""The study's tables: its Pareto points and its design map flattened into rows (design.*, objective.*,
reported.*).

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


def pareto_frame(store: Store, study_id: int, all_points: bool = False):
    """The study's Pareto points as a DataFrame: design, objectives, feasibility, reported columns."""
    import pandas as pd
    rows = []
    for p in store.pareto_points(study_id, non_dominated_only=not all_points):
        rows.append(_flat_row({"task_id": p["task_id"], "feasible": p["feasible"], "dominated": p["dominated"]},
                              p["design"], p["objectives"], p["reported"]))
    return pd.DataFrame(rows)


def design_map_frame(store: Store, study_id: int):
    """design_map as a DataFrame: task_id, code_version, feasible, dominated, failed_seeds, design.*, objective.*."""
    import pandas as pd
    from vtvl.study.design_map import design_map
    head = ("task_id", "code_version", "feasible", "dominated", "failed_seeds")
    rows = [_flat_row({k: d[k] for k in head}, d["design"], d["objectives"])
            for d in design_map(store, study_id)["designs"]]
    return pd.DataFrame(rows, columns=None if rows else list(head))
