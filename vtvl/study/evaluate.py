"""One evaluation (design case x seed), as run inside an executor's worker.

`evaluate_one(job)` is the only function the executors ship to workers: it
imports the study's evaluator (``module:function``), runs it for one seed
and returns a plain record; it never raises (a failure or a non-finite
metric becomes a record with status ``failed`` / ``diverged``, which the
runner treats as infeasible).

The default evaluator, :func:`closed_loop`, flies one closed-loop flight in
the C++ core (`vtvl.simulate`, one C++ thread: the executor parallelises).
"""
from __future__ import annotations

import importlib
import math
import os
import socket
import time
import traceback
from typing import Callable

_CACHE: dict[str, Callable] = {}


def resolve_evaluator(ref: str) -> Callable:
    fn = _CACHE.get(ref)
    if fn is None:
        module, _, name = ref.partition(":")
        fn = getattr(importlib.import_module(module), name)
        _CACHE[ref] = fn
    return fn


def _non_finite(metrics: dict) -> list[str]:
    return [k for k, v in metrics.items()
            if isinstance(v, float) and not math.isfinite(v)]


def evaluate_one(job: dict) -> dict:
    """{'key', 'status': ok|failed|diverged, 'metrics', 'error', 'wall_time_s', 'worker'} of one job."""
    t0 = time.perf_counter()
    out = {"key": job["key"], "status": "ok", "metrics": None, "error": None,
           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        metrics = dict(resolve_evaluator(job["evaluator"])(job["case"], int(job["seed"])))
        out["metrics"] = metrics
        bad = _non_finite(metrics)
        if bad:
            out["status"], out["error"] = "diverged", "non-finite metric(s): " + ", ".join(sorted(bad))
    except Exception as e:  # noqa: BLE001 - every failure is a record, never a crash
        out["status"] = "failed"
        out["error"] = f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def closed_loop(case: dict, seed: int) -> dict:
    """Per-seed metrics of one closed-loop flight of the case's vehicle, controller and scenario."""
    import vtvl
    run = vtvl.simulate(case["scenario_label"], seeds=[seed], vehicle=case["vehicle"], controller=case["controller"],
                        scenario_file=case["scenario"], estimator=case.get("estimator", "ekf"),
                        nmpc_method=case.get("nmpc_method", ""), compute_delay_s=case.get("compute_delay_s", 0.01),
                        threads=1, keep_trajectories=False)
    m = dict(run.runs[0]["metrics"])
    m["stable"] = bool(m["stable"])
    return m
