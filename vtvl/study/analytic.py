"""Analytic "simulators" with known optima, pluggable as a study's evaluator.

They read the design from ``case["design"]`` (variable name -> value) and
return metrics like the closed-loop evaluator does, so the runner, the store
and the executors are exercised on the same path as real flights.

Test hooks (environment): ``VTVL_STUDY_ANALYTIC_SLEEP_S`` makes each call
take that long (stopping early when its executor says so, like a flight);
``VTVL_STUDY_CALL_LOG`` names a file that gets one line per call (the design
and seed), to count computations across processes.
"""
from __future__ import annotations

import json
import os
import time


def _hooks(case: dict, seed: int) -> None:
    delay = float(os.environ.get("VTVL_STUDY_ANALYTIC_SLEEP_S", "0") or 0)
    if delay > 0:  # in slices, asking whether to stop, as a long flight does
        from vtvl.study.evaluate import EvaluationStopped, stop_reason
        end = time.monotonic() + delay
        while (left := end - time.monotonic()) > 0:
            if stop_reason():
                raise EvaluationStopped(stop_reason())
            time.sleep(min(left, 0.01))
    log = os.environ.get("VTVL_STUDY_CALL_LOG")
    if log:
        line = json.dumps({"design": case["design"], "seed": seed}, sort_keys=True) + "\n"
        fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, line.encode())
        finally:
            os.close(fd)


def rosenbrock(case: dict, seed: int) -> dict:
    """f = (1 - x)^2 + 100 (y - x^2)^2 and the disc g = x^2 + y^2 (constrained: min on g <= 1 at about
    (0.7864, 0.6177), f = 0.04567; unconstrained at (1, 1))."""
    _hooks(case, seed)
    x, y = case["design"]["x"], case["design"]["y"]
    return {"f": (1 - x) ** 2 + 100 * (y - x * x) ** 2, "g": x * x + y * y, "stable": True}


def rosenbrock_failing(case: dict, seed: int) -> dict:
    """Rosenbrock whose "simulator" raises for x > 0.9 and diverges (NaN) for y > 1.1: the unconstrained
    optimum (1, 1) cannot be evaluated, so the runner must record failures and carry on."""
    _hooks(case, seed)
    x, y = case["design"]["x"], case["design"]["y"]
    if x > 0.9:
        raise RuntimeError("simulated solver failure")
    f = (1 - x) ** 2 + 100 * (y - x * x) ** 2
    return {"f": float("nan") if y > 1.1 else f, "g": x * x + y * y, "stable": True}


def two_quadratics(case: dict, seed: int) -> dict:
    """Two objectives f1 = x^2 + y^2, f2 = (x - 1)^2 + y^2: the Pareto set is y = 0, x in [0, 1],
    the front f2 = (1 - sqrt(f1))^2; `seed` adds a zero-mean offset over seeds {0, 1}."""
    _hooks(case, seed)
    x, y = case["design"]["x"], case["design"]["y"]
    d = 0.01 * (1 if seed % 2 else -1)
    return {"f1": x * x + y * y + d, "f2": (x - 1) ** 2 + y * y - d, "stable": True}
