"""One evaluation (design case x seed), as run inside an executor's worker.

`evaluate_one(job)` is the only function the executors ship to workers: it
imports the study's evaluator (``module:function``), runs it for one seed
and returns a plain record; it never raises (a failure or a non-finite
metric becomes a record with status ``failed`` / ``diverged``, which the
runner treats as infeasible).

The default evaluator, :func:`closed_loop`, flies one closed-loop flight in
the C++ core (`vtvl.simulate`, one C++ thread: the executor parallelises).

Stopping (:func:`stop_reason`): an executor hands its processes a stop event
(:func:`set_stop_event`: a ``threading.Event`` in-process, a
``multiprocessing`` event in a pool); a job may carry ``time_limit_s``. An
evaluator asks :func:`stop_reason` where it can - the closed loop once per
controller step, through the core's stop callback - and gives up. A job
stopped by the event (a cancel, a shutdown) comes back ``lost``: not a
result, never stored, computed again by whoever runs it next. A job over its
time limit is a ``failed`` evaluation (an infeasible design), stored like any
other failure.
"""
from __future__ import annotations

import importlib
import math
import os
import socket
import time
import traceback
from typing import Callable, Optional

_CACHE: dict[str, Callable] = {}
_STOP: dict = {"event": None, "deadline": None, "limit_s": None}


class EvaluationStopped(Exception):
    """Raised by an evaluator that gave up because :func:`stop_reason` said so."""


def set_stop_event(event) -> None:
    """The event (threading or multiprocessing) that tells this process's evaluations to stop."""
    _STOP["event"] = event


def stop_reason() -> Optional[str]:
    """'stopped' (the executor's stop event is set), 'time limit' (the job's), or None: go on."""
    ev = _STOP["event"]
    if ev is not None and ev.is_set():
        return "stopped"
    deadline = _STOP["deadline"]
    if deadline is not None and time.monotonic() > deadline:
        return "time limit"
    return None


def should_stop() -> bool:
    """stop_reason() as the core's stop callback wants it."""
    return stop_reason() is not None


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
    limit = job.get("time_limit_s")
    _STOP["deadline"] = time.monotonic() + float(limit) if limit else None
    _STOP["limit_s"] = limit
    try:
        if stop_reason() == "stopped":
            raise EvaluationStopped("stopped before it started")
        metrics = dict(resolve_evaluator(job["evaluator"])(job["case"], int(job["seed"])))
        out["metrics"] = metrics
        bad = _non_finite(metrics)
        if bad:
            out["status"], out["error"] = "diverged", "non-finite metric(s): " + ", ".join(sorted(bad))
    except Exception as e:  # noqa: BLE001 - every failure is a record, never a crash
        why = stop_reason()
        out["status"] = "failed"
        if why == "stopped":  # a cancel or a shutdown: not a result of this design
            out["error"], out["lost"] = f"stopped: {e}", True
        elif why == "time limit":
            out["error"] = f"over the time limit of {float(limit):g} s per evaluation ({e})"
        else:
            out["error"] = f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"
    finally:
        _STOP["deadline"] = None
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def closed_loop(case: dict, seed: int) -> dict:
    """Per-seed metrics of one closed-loop flight of the case's vehicle, controller and scenario.

    Test hook: ``VTVL_STUDY_CALL_LOG`` names a file that gets one line per flight as it starts (as the
    analytic evaluators do), so a test knows a flight is under way."""
    import vtvl
    log = os.environ.get("VTVL_STUDY_CALL_LOG")
    if log:
        import json
        with open(log, "a") as f:
            f.write(json.dumps({"design": case["design"], "seed": seed, "pid": os.getpid()}, sort_keys=True) + "\n")
    run = vtvl.simulate(case["scenario_label"], seeds=[seed], vehicle=case["vehicle"], controller=case["controller"],
                        scenario_file=case["scenario"], estimator=case.get("estimator", "ekf"),
                        nmpc_method=case.get("nmpc_method", ""), compute_delay_s=case.get("compute_delay_s", 0.01),
                        threads=1, keep_trajectories=False, stop=should_stop,
                        **({"landing_mode": case["landing_mode"]} if case.get("landing_mode") else {}))
    m = dict(run.runs[0]["metrics"])
    m["stable"] = bool(m["stable"])
    return m
