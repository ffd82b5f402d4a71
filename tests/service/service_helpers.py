"""Shared pieces of the service tests: small analytic studies, an app on a temporary database."""
from __future__ import annotations

import copy
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

# two objectives on the plane: the Pareto set is y = 0, x in [0, 1] (vtvl.study.analytic.two_quadratics)
TWO_QUADRATICS = {
    "schema": "vtvl.study/1", "name": "two-quadratics",
    "base": {"scenario_label": "pid", "estimator": "truth"},
    "evaluator": "vtvl.study.analytic:two_quadratics", "seeds": [0, 1],
    "variables": [
        {"name": "x", "path": "controller.nmpc.weights.output.position[0]", "lower": -1.0, "upper": 2.0,
         "initial": 0.3},
        {"name": "y", "path": "controller.nmpc.weights.output.position[1]", "lower": -1.0, "upper": 1.0,
         "initial": 0.5},
    ],
    "objectives": [{"metric": "f1"}, {"metric": "f2"}],
    "pareto": {"weighted_sum": {"divisions": 3}},
    "optimizer": {"max_evaluations": 30, "fd_step": 1e-4},
}


def study(name: str = "two-quadratics", divisions: int = 3, **changes) -> dict:
    doc = copy.deepcopy(TWO_QUADRATICS)
    doc["name"] = name
    doc["pareto"]["weighted_sum"]["divisions"] = divisions
    doc.update(changes)
    return doc


def run_worker_inline(db: str, **kw) -> int:
    """Run the queue dry in this process (a real Worker on the real store, evaluations inline)."""
    from vtvl.study.executors import InlineExecutor
    from vtvl.study.store import Store
    from vtvl.worker import Worker
    store = Store(db)
    w = Worker(store, InlineExecutor(), lease_s=kw.pop("lease_s", 30), heartbeat_s=kw.pop("heartbeat_s", 1),
               out=open(os.devnull, "w"), **kw)
    w.serve(exit_when_idle=True)
    store.close()
    return w.tasks_done


PYTHON = sys.executable


# a closed-loop study small enough for a test: scenario I, 4 s flights, one variable, two seeds
TINY_FLOWN = {
    "schema": "vtvl.study/1", "name": "tiny-flown",
    "base": {"scenario_label": "I", "estimator": "truth", "nmpc_method": "rti", "duration_s": 4.0},
    "seeds": [0, 1],
    "variables": [{"name": "w_position_xy", "paths": ["controller.nmpc.weights.output.position[0]",
                                                      "controller.nmpc.weights.output.position[1]"],
                   "lower": 0.5, "upper": 10.0, "scale": "log"}],
    "objectives": [{"metric": "rms_position_error_m"}, {"metric": "fuel_used_kg"}],
    "pareto": {"weighted_sum": {"weights": [[0.5, 0.5]]}},
    "optimizer": {"max_evaluations": 2, "ftol_rel": 1e-2},
}
