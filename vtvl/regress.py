"""CI regression jobs: `vtvl regress [JOB ...] [--update-baseline] [--junit FILE]`.

A job (`jobs/regression/*.json`, schema `vtvl.regression-job/1`) names what to
run - a scenario over fixed seeds (`kind: "scenario"`) - the metrics to watch,
a stored baseline per metric and a tolerance (absolute and relative) with the
reason for it. A metric regresses when |now - baseline| > abs_tol + rel_tol *
|baseline| (booleans must be equal). Updating baselines rewrites the job file
and records the reason and the code version; it is always an explicit act.
"""
from __future__ import annotations

import json
import math
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from vtvl import _core
from vtvl.files import REPO_ROOT

DEFAULT_JOBS_DIR = REPO_ROOT / "jobs" / "regression"
SCHEMA = "vtvl.regression-job/1"
JOB_KEYS = {"schema", "name", "description", "kind", "scenario", "seeds", "estimator", "nmpc_method",
            "vehicle", "controller", "scenario_file", "metrics", "baseline_history", "fast"}
METRIC_KEYS = {"baseline", "abs_tol", "rel_tol", "reason", "statistic"}


class JobError(ValueError):
    """A malformed regression job (names the file and key)."""


@dataclass
class MetricResult:
    job: str
    metric: str
    baseline: object
    now: object
    tolerance: float
    passed: bool

    @property
    def delta(self):
        if isinstance(self.now, bool) or self.baseline is None:
            return None
        return float(self.now) - float(self.baseline)


def load_job(path: Path) -> dict:
    try:
        job = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise JobError(f"{path}: cannot read job: {e}") from None
    if job.get("schema") != SCHEMA:
        raise JobError(f"{path}: schema: must be {SCHEMA!r}")
    unknown = set(job) - JOB_KEYS
    if unknown:
        raise JobError(f"{path}: {sorted(unknown)[0]}: unknown key")
    for k in ("name", "kind", "metrics"):
        if k not in job:
            raise JobError(f"{path}: {k}: missing required key")
    if job["kind"] != "scenario":
        raise JobError(f"{path}: kind: must be 'scenario'")
    for name, spec in job["metrics"].items():
        bad = set(spec) - METRIC_KEYS
        if bad:
            raise JobError(f"{path}: metrics.{name}.{sorted(bad)[0]}: unknown key")
        if "reason" not in spec:
            raise JobError(f"{path}: metrics.{name}.reason: every tolerance needs its reason")
    return job


def _resolve(job_path: Path, value):
    return None if value is None else (job_path.parent / value).resolve()


def run_job(job_path: Path, job: dict) -> dict:
    """Runs a job and returns the watched statistics of its metrics."""
    from vtvl.simulate import simulate
    run = simulate(job["scenario"], seeds=job.get("seeds", [0]), estimator=job.get("estimator", "ekf"),
                   nmpc_method=job.get("nmpc_method", ""), vehicle=_resolve(job_path, job.get("vehicle")),
                   controller=_resolve(job_path, job.get("controller")),
                   scenario_file=_resolve(job_path, job.get("scenario_file")), keep_trajectories=False, threads=0)
    df = run.metrics
    out = {}
    for name, spec in job["metrics"].items():
        stat = spec.get("statistic", "mean")
        if name == "stable":
            out[name] = bool(df["stable"].all())
            continue
        if name not in df:
            raise JobError(f"{job_path}: metrics.{name}: not a metric of a flight (have {', '.join(df.columns)})")
        x = df[name].to_numpy(float)
        out[name] = float({"mean": np.mean, "max": np.max, "min": np.min, "median": np.median}[stat](x))
    return out


def compare(job: dict, now: dict) -> list[MetricResult]:
    results = []
    for name, spec in job["metrics"].items():
        base = spec.get("baseline")
        val = now[name]
        if isinstance(val, bool) or isinstance(base, bool):
            ok = base is not None and bool(val) == bool(base)
            tol = 0.0
        else:
            tol = spec.get("abs_tol", 0.0) + spec.get("rel_tol", 0.0) * abs(base if base is not None else 0.0)
            ok = base is not None and math.isfinite(val) and abs(val - base) <= tol
        results.append(MetricResult(job["name"], name, base, val, tol, ok))
    return results


def update_baseline(job_path: Path, job: dict, now: dict, reason: str) -> None:
    for name, spec in job["metrics"].items():
        spec["baseline"] = now[name]
    job.setdefault("baseline_history", []).append({
        "time": datetime.now(timezone.utc).isoformat(timespec="seconds"), "reason": reason,
        "code_version": f"{_core.__version__}+{_core.git_commit}"})
    tmp = job_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(job, indent=2) + "\n")
    tmp.replace(job_path)


def write_junit(path: Path, per_job: list[tuple[str, list[MetricResult], float, str | None]]) -> None:
    suites = ET.Element("testsuites", name="vtvl regress")
    for job_name, results, seconds, error in per_job:
        failures = sum(not r.passed for r in results) + (1 if error else 0)
        suite = ET.SubElement(suites, "testsuite", name=job_name, tests=str(max(1, len(results))),
                              failures=str(failures), time=f"{seconds:.3f}")
        if error:
            case = ET.SubElement(suite, "testcase", classname=job_name, name="run")
            ET.SubElement(case, "error", message=error)
        for r in results:
            case = ET.SubElement(suite, "testcase", classname=job_name, name=r.metric)
            if not r.passed:
                ET.SubElement(case, "failure", message=f"{r.metric}: now {r.now} vs baseline {r.baseline} "
                                                       f"(tolerance {r.tolerance:g})")
    ET.ElementTree(suites).write(path, encoding="utf-8", xml_declaration=True)


def main(args) -> int:
    jobs_dir = Path(args.jobs_dir) if args.jobs_dir else DEFAULT_JOBS_DIR
    paths = [Path(p) for p in args.jobs] if args.jobs else sorted(jobs_dir.glob("*.json"))
    if not paths:
        print(f"vtvl regress: no jobs in {jobs_dir}", file=sys.stderr)
        return 2
    if args.update_baseline and not args.reason:
        print("vtvl regress: --update-baseline needs --reason", file=sys.stderr)
        return 2
    per_job = []
    regressed = False
    print(f"{'job':<28} {'metric':<26} {'baseline':>12} {'now':>12} {'delta':>11} {'tolerance':>10}  verdict")
    for p in paths:
        t0 = time.perf_counter()
        try:
            job = load_job(p)
            if args.fast_only and not job.get("fast", False):
                continue
            now = run_job(p, job)
        except (JobError, _core.InputError) as e:
            per_job.append((p.stem, [], time.perf_counter() - t0, str(e)))
            print(f"{p.stem:<28} error: {e}")
            regressed = True
            continue
        if args.update_baseline:
            update_baseline(p, job, now, args.reason)
            job = load_job(p)
        results = compare(job, now)
        per_job.append((job["name"], results, time.perf_counter() - t0, None))
        for r in results:
            d = "" if r.delta is None else f"{r.delta:+.3e}"
            b = "-" if r.baseline is None else (str(r.baseline) if isinstance(r.baseline, bool) else f"{r.baseline:.5g}")
            n = str(r.now) if isinstance(r.now, bool) else f"{r.now:.5g}"
            print(f"{job['name']:<28} {r.metric:<26} {b:>12} {n:>12} {d:>11} {r.tolerance:>10.3g}  "
                  f"{'ok' if r.passed else 'REGRESSED'}")
            regressed |= not r.passed
    if args.junit:
        write_junit(Path(args.junit), per_job)
    return 1 if regressed else 0


def register(sub) -> None:
    p = sub.add_parser("regress", help="run CI regression jobs and compare with their baselines")
    p.add_argument("jobs", nargs="*", help="job files (default: every job in the jobs folder)")
    p.add_argument("--jobs-dir", default=None, help="folder of jobs (default: jobs/regression)")
    p.add_argument("--update-baseline", action="store_true", help="rewrite the baselines with what runs now")
    p.add_argument("--reason", default=None, help="why the baseline changes (required with --update-baseline)")
    p.add_argument("--junit", default=None, help="write JUnit XML here")
    p.add_argument("--fast-only", action="store_true", help="only the jobs marked fast (what CI runs)")
    p.set_defaults(func=main)
