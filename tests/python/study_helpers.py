"""Shared study documents for the test_study_* files."""
import copy
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PYTHON = sys.executable

ROSENBROCK = {
    "schema": "vtvl.study/1", "name": "rosenbrock-disc",
    "base": {"scenario_label": "pid", "estimator": "truth"},
    "evaluator": "vtvl.study.analytic:rosenbrock",
    "seeds": [0, 1],
    "variables": [
        {"name": "x", "path": "controller.nmpc.weights.output.position[0]", "lower": -1.5, "upper": 1.5,
         "initial": -1.0},
        {"name": "y", "path": "controller.nmpc.weights.output.position[1]", "lower": -1.5, "upper": 1.5,
         "initial": 1.0},
    ],
    "objectives": [{"metric": "f"}],
    "constraints": [{"quantity": "g", "upper": 1.0}],
    "optimizer": {"max_evaluations": 200, "ftol_rel": 1e-10, "xtol_rel": 1e-8, "fd_step": 1e-7},
}


def rosenbrock(**changes) -> dict:
    doc = copy.deepcopy(ROSENBROCK)
    for k, v in changes.items():
        doc[k] = v
    return doc
