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


def rosenbrock_crashing(case: dict, seed: int) -> dict:
    """Rosenbrock whose "simulator" kills its own process for x > 0.9 (a segfault's stand-in): only for a
    process-pool executor, where the evaluation comes back lost (never inline: it would end the caller)."""
    _hooks(case, seed)
    x, y = case["design"]["x"], case["design"]["y"]
    if x > 0.9:
        os._exit(70)
    return {"f": (1 - x) ** 2 + 100 * (y - x * x) ** 2, "g": x * x + y * y, "stable": True}


def two_quadratics(case: dict, seed: int) -> dict:
    """Two objectives f1 = x^2 + y^2, f2 = (x - 1)^2 + y^2: the Pareto set is y = 0, x in [0, 1],
    the front f2 = (1 - sqrt(f1))^2; `seed` adds a zero-mean offset over seeds {0, 1}."""
    _hooks(case, seed)
    x, y = case["design"]["x"], case["design"]["y"]
    d = 0.01 * (1 if seed % 2 else -1)
    return {"f1": x * x + y * y + d, "f2": (x - 1) ** 2 + y * y - d, "stable": True}


_ROUGH_TERMS = 24
_ROUGH_Z_STAR = (0.35, 0.6)


def _rough_parameters(n: int):
    """The fixed high-frequency terms of `roughness` (a fixed numpy Generator: the same r every call)."""
    import numpy as np
    rng = np.random.default_rng(17)
    omega = rng.uniform(2e4, 6e4, _ROUGH_TERMS)
    direction = rng.normal(size=(_ROUGH_TERMS, n))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    phase = rng.uniform(0.0, 2.0 * np.pi, _ROUGH_TERMS)
    return omega, direction, phase


def roughness(z) -> float:
    """r(z) = sqrt(2 / K) sum_k sin(omega_k d_k . z + phi_k), K = 24 fixed terms with omega in [2e4, 6e4]
    per unit of z: deterministic, of unit amplitude (root mean square 1 over z), rough on every scale a
    finite difference in the unit box uses - to ECnoise it is noise of standard deviation 1."""
    import numpy as np
    z = np.asarray(z, float)
    omega, direction, phase = _rough_parameters(len(z))
    return float(np.sqrt(2.0 / _ROUGH_TERMS) * np.sum(np.sin(omega * (direction @ z) + phase)))


def rough_bowl(case: dict, seed: int) -> dict:
    """f = 100 |z - z*|^2 + A r(z) on the unit box (design x, y), z* = (0.35, 0.6), A = 10^noise_exponent
    (an integer design variable, so one study holds a task per amplitude); the seed does not enter."""
    _hooks(case, seed)
    d = case["design"]
    z = (d["x"], d["y"])
    amp = 10.0 ** float(d.get("noise_exponent", -6))
    f = 100.0 * sum((a - b) ** 2 for a, b in zip(z, _ROUGH_Z_STAR)) + amp * roughness(z)
    return {"f": f, "stable": True}


def _seed_normal(seed: int) -> float:
    import numpy as np
    return float(np.random.default_rng([int(seed), 20240617]).standard_normal())


def overfit(case: dict, seed: int) -> dict:
    """f = (s - 1)^2 + 0.5 e_seed (s - 1), e_seed a standard normal per seed, design s (a scale variable: the
    baseline design s = 1 is the optimum of the mean over all seeds). Over a few training seeds the optimum
    moves to 1 - 0.25 mean(e): better there, not better on new seeds - the study whose export must be refused."""
    _hooks(case, seed)
    s = case["design"]["s"]
    return {"f": (s - 1.0) ** 2 + 0.5 * _seed_normal(seed) * (s - 1.0), "stable": True}
