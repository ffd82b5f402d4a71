"""CI regression jobs: `vtvl regress [JOB ...] [--update-baseline] [--junit FILE]`.

A job (`jobs/regression/*.json`, schema `vtvl.regression-job/1`) names what to
run, the metrics to watch, a stored baseline per metric and a tolerance
(absolute and relative) with the reason for it. Kinds:

- ``scenario``: a scenario label flown over fixed seeds (`vtvl.simulate`);
  metrics are the per-flight metrics, aggregated by ``statistic``.
- ``nmpc_trace``: a stored closed-loop trace (estimated state, previous
  command, time and mass at every controller step; made once by
  `tools/make_nmpc_trace.py`) replayed through `vtvl.Nmpc` step by step, warm
  started as in flight: the QP/SQP iteration counts (median, p99, max, total)
  do not depend on the closed loop, so their tolerance can be tight.
- ``discrepancy``: the validation workflow on synthetic logs made in the run
  from a fixed seed and hidden effect(s): per log the named effects (exact
  list), the verdict and the gap reduction.
- ``study``: a tiny design study run into a temporary SQLite store in this
  process: the Pareto set's size, best value per objective and hypervolume.

A numeric metric regresses when |now - baseline| > abs_tol + rel_tol *
|baseline|; booleans, strings and lists must be equal. Updating baselines
rewrites the job file and records the reason and the code version; it is
always an explicit act.

A development tool: the jobs, their baselines and traces live in a
repository checkout (``jobs/regression``), and a trace names the files it was
made with relative to the repository. ``--repo DIR`` names that checkout;
without it, the checkout this vtvl runs from (an editable install). An
installed wheel has none, and says so.
"""
from __future__ import annotations

import json
import math
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from vtvl import _core, resources

JOBS_SUBDIR = Path("jobs") / "regression"  # the jobs folder, relative to the repository
SCHEMA = "vtvl.regression-job/1"
COMMON_KEYS = {"schema", "name", "description", "kind", "metrics", "baseline_history", "fast"}
KIND_KEYS = {
    "scenario": {"scenario", "seeds", "estimator", "nmpc_method", "vehicle", "controller", "scenario_file",
                 "landing_mode"},
    "nmpc_trace": {"trace", "vehicle", "controller", "scenario_file", "nmpc_method"},
    "discrepancy": {"logs", "vehicle"},
    "study": {"study"},
}
KIND_REQUIRED = {"scenario": ("scenario",), "nmpc_trace": ("trace",), "discrepancy": ("logs",), "study": ("study",)}
JOB_KEYS = COMMON_KEYS | set().union(*KIND_KEYS.values())  # every key some kind takes
METRIC_KEYS = {"baseline", "abs_tol", "rel_tol", "reason", "statistic"}
STATISTICS = ("mean", "max", "min", "median")
TRACE_SCHEMA = "vtvl.nmpc-trace/1"
TRACE_METRICS = {f"{c}_iterations_{s}" for c in ("qp", "sqp") for s in ("median", "p99", "max", "total")} | {
    "steps_not_optimized", "command_max_deviation"}
LOG_KEYS = {"kind", "hide", "seed", "duration_s", "profile"}
LOG_METRICS = ("effects", "verdict", "gap_reduction", "gap_before", "gap_after")
STUDY_METRICS = {"pareto_points", "hypervolume", "evaluations", "tasks_complete"}


class JobError(ValueError):
    """A malformed regression job (names the file and key)."""


def repo_root(repo: str | Path | None = None) -> Path:
    """The repository checkout regression jobs read: ``repo`` if given, else the one vtvl runs from."""
    if repo is not None:
        root = Path(repo).resolve()
        if not (root / JOBS_SUBDIR).is_dir():
            raise JobError(f"--repo {repo}: not a vtvl checkout (no {JOBS_SUBDIR}/ in it)")
        return root
    root = resources.checkout()
    if root is None:
        raise JobError("vtvl regress is a development tool: it reads a repository checkout's jobs/regression, "
                       "and this vtvl is an installed package, not a checkout; give --repo DIR (or --jobs-dir)")
    return root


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
        if not _numeric(self.now) or not _numeric(self.baseline):
            return None
        return float(self.now) - float(self.baseline)


def _numeric(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _study_objectives(path: Path, job: dict) -> list[str]:
    src = job["study"]
    if isinstance(src, str):
        try:
            src = json.loads((path.parent / src).read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise JobError(f"{path}: study: cannot read {src}: {e}") from None
    if not isinstance(src, dict):
        raise JobError(f"{path}: study: must be a study file path or an inline study document")
    return [o.get("metric") for o in src.get("objectives", []) if isinstance(o, dict)]


def _known_metrics(path: Path, job: dict) -> set[str] | None:
    """The metric names a job of this kind can watch (None: checked when the job runs)."""
    kind = job["kind"]
    if kind == "nmpc_trace":
        return TRACE_METRICS
    if kind == "discrepancy":
        return {f"{log}.{m}" for log in job["logs"] for m in LOG_METRICS}
    if kind == "study":
        return STUDY_METRICS | {f"best.{o}" for o in _study_objectives(path, job)}
    return None


def load_job(path: Path) -> dict:
    try:
        job = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise JobError(f"{path}: cannot read job: {e}") from None
    if not isinstance(job, dict):
        raise JobError(f"{path}: a job is a JSON object")
    if job.get("schema") != SCHEMA:
        raise JobError(f"{path}: schema: must be {SCHEMA!r}")
    for k in ("name", "kind", "metrics"):
        if k not in job:
            raise JobError(f"{path}: {k}: missing required key")
    kind = job["kind"]
    if kind not in KIND_KEYS:
        raise JobError(f"{path}: kind: must be one of {', '.join(repr(k) for k in KIND_KEYS)}, got {kind!r}")
    unknown = set(job) - COMMON_KEYS - KIND_KEYS[kind]
    if unknown:
        k = sorted(unknown)[0]
        why = f"not a key of a {kind!r} job" if k in JOB_KEYS else "unknown key"
        raise JobError(f"{path}: {k}: {why}")
    for k in KIND_REQUIRED[kind]:
        if k not in job:
            raise JobError(f"{path}: {k}: missing required key of a {kind!r} job")
    if kind == "scenario" and not isinstance(job.get("seeds", [0]), list):
        raise JobError(f"{path}: seeds: must be a list of integers")
    if kind == "nmpc_trace":
        trace = path.parent / str(job["trace"])
        if not trace.is_file():
            raise JobError(f"{path}: trace: {trace} does not exist (tools/make_nmpc_trace.py makes one)")
    if kind == "discrepancy":
        if not isinstance(job["logs"], dict) or not job["logs"]:
            raise JobError(f"{path}: logs: must be an object of log name -> log spec")
        for name, spec in job["logs"].items():
            if not isinstance(spec, dict):
                raise JobError(f"{path}: logs.{name}: must be an object")
            bad = set(spec) - LOG_KEYS
            if bad:
                raise JobError(f"{path}: logs.{name}.{sorted(bad)[0]}: unknown key (have {', '.join(sorted(LOG_KEYS))})")
            if spec.get("kind") not in ("gimbal_bench", "thrust_bench", "flight"):
                raise JobError(f"{path}: logs.{name}.kind: must be gimbal_bench, thrust_bench or flight")
            if not isinstance(spec.get("hide", {}), dict):
                raise JobError(f"{path}: logs.{name}.hide: must be an object of effect -> parameters")
            from vtvl.validation.effects import LIBRARY
            for eff in spec.get("hide", {}):
                if eff not in LIBRARY:
                    raise JobError(f"{path}: logs.{name}.hide.{eff}: unknown effect (known: {', '.join(LIBRARY)})")
    if not isinstance(job["metrics"], dict) or not job["metrics"]:
        raise JobError(f"{path}: metrics: must be a non-empty object of metric -> tolerance")
    known = _known_metrics(path, job)
    for name, spec in job["metrics"].items():
        if not isinstance(spec, dict):
            raise JobError(f"{path}: metrics.{name}: must be an object")
        if known is not None and name not in known:
            raise JobError(f"{path}: metrics.{name}: not a metric of a {kind!r} job (have {', '.join(sorted(known))})")
        bad = set(spec) - METRIC_KEYS
        if bad:
            raise JobError(f"{path}: metrics.{name}.{sorted(bad)[0]}: unknown key")
        if "reason" not in spec:
            raise JobError(f"{path}: metrics.{name}.reason: every tolerance needs its reason")
        for tk in ("abs_tol", "rel_tol"):
            if tk in spec and (not _numeric(spec[tk]) or spec[tk] < 0):
                raise JobError(f"{path}: metrics.{name}.{tk}: must be a number >= 0")
        if spec.get("statistic", "mean") not in STATISTICS:
            raise JobError(f"{path}: metrics.{name}.statistic: must be one of {', '.join(STATISTICS)}")
    return job


def _resolve(job_path: Path, value):
    return None if value is None else (job_path.parent / value).resolve()


def run_job(job_path: Path, job: dict, repo: str | Path | None = None) -> dict:
    """Runs a job and returns the watched statistics of its metrics (``repo``: see :func:`repo_root`)."""
    if job["kind"] == "nmpc_trace":
        return run_nmpc_trace(job_path, job, repo)
    return RUNNERS[job["kind"]](job_path, job)


def run_scenario(job_path: Path, job: dict) -> dict:
    from vtvl.simulate import simulate
    run = simulate(job["scenario"], seeds=job.get("seeds", [0]), estimator=job.get("estimator", "ekf"),
                   nmpc_method=job.get("nmpc_method", ""), vehicle=_resolve(job_path, job.get("vehicle")),
                   controller=_resolve(job_path, job.get("controller")),
                   scenario_file=_resolve(job_path, job.get("scenario_file")), keep_trajectories=False, threads=0,
                   **({"landing_mode": job["landing_mode"]} if "landing_mode" in job else {}))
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


# ---------------------------------------------------------------------------------------------- nmpc_trace

def read_trace(path: Path) -> dict:
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise JobError(f"{path}: cannot read trace: {e}") from None
    if doc.get("schema") != TRACE_SCHEMA:
        raise JobError(f"{path}: schema: must be {TRACE_SCHEMA!r}")
    steps = doc.get("steps")
    cols = ("t_s", "x_est", "u_prev", "mass_kg", "u")
    if not isinstance(steps, dict) or any(c not in steps for c in cols):
        raise JobError(f"{path}: steps: needs {', '.join(cols)}")
    n = len(steps["t_s"])
    for c in cols:
        if len(steps[c]) != n:
            raise JobError(f"{path}: steps.{c}: {len(steps[c])} rows, steps.t_s has {n}")
    return doc


def replay_trace(trace: dict, vehicle, controller, scenario, method: str = "") -> dict:
    """Every step of a trace through one `vtvl.Nmpc` (warm started from its previous step, as in flight)."""
    from vtvl.nmpc import Nmpc
    overrides = {"max_solve_time_s": 0.0}  # no wall-time cap: the counts must not depend on the machine's load
    if method:
        overrides["method"] = method
    nmpc = Nmpc(vehicle, controller, scenario, **overrides)
    s = trace["steps"]
    qp, sqp, dev, not_opt = [], [], [], 0
    for t, x, up, m, u_rec in zip(s["t_s"], s["x_est"], s["u_prev"], s["mass_kg"], s["u"]):
        u, rep = nmpc.solve(np.asarray(x, float), float(t), np.asarray(up, float), float(m))
        qp.append(int(rep["qp_iterations"]))
        sqp.append(int(rep["sqp_iterations"]))
        not_opt += 0 if rep["optimized"] else 1
        dev.append(float(np.max(np.abs(np.asarray(u) - np.asarray(u_rec, float)))))
    out = {"steps_not_optimized": not_opt, "command_max_deviation": float(max(dev))}
    for name, xs in (("qp", qp), ("sqp", sqp)):
        a = np.asarray(xs, float)
        # p99 by the nearest rank: an observed count, never an interpolation between two
        out[f"{name}_iterations_median"] = float(np.median(a))
        out[f"{name}_iterations_p99"] = float(np.percentile(a, 99, method="inverted_cdf"))
        out[f"{name}_iterations_max"] = int(a.max())
        out[f"{name}_iterations_total"] = int(a.sum())
    return out


def _trace_sources(job_path: Path, job: dict, trace: dict, repo: str | Path | None = None):
    """Vehicle, controller and scenario of a trace job: the job's own, else what the trace was made with
    (paths relative to the repository, see :func:`repo_root`)."""
    made = trace.get("made_with", {})
    out = []
    for key in ("vehicle", "controller", "scenario_file"):
        if job.get(key) is not None:
            out.append(_resolve(job_path, job[key]))
        elif made.get(key) is not None:
            out.append((repo_root(repo) / made[key]).resolve())
        else:
            from vtvl.files import default_path
            out.append(default_path("scenario" if key == "scenario_file" else key))
    return out


def run_nmpc_trace(job_path: Path, job: dict, repo: str | Path | None = None) -> dict:
    trace = read_trace(job_path.parent / job["trace"])
    vehicle, controller, scenario = _trace_sources(job_path, job, trace, repo)
    method = job.get("nmpc_method", trace.get("made_with", {}).get("nmpc_method", ""))
    res = replay_trace(trace, vehicle, controller, scenario, method)
    return {k: res[k] for k in job["metrics"]}


def make_nmpc_trace(out: Path, scenario_label: str = "I", duration_s: float = 30.0,
                    wind_ned_m_s=(0.0, 1.0, 0.0), digits: int = 10, repo: str | Path | None = None) -> dict:
    """A closed-loop trace for `nmpc_trace` jobs: the NMPC (SQP, no wall-time cap) flies the vehicle model
    (flat Earth, Dormand-Prince, a steady wind the controller does not know) along the scenario's
    reference; at each controller step the state it was given (the model's state rounded to `digits`
    significant digits: the "estimate"), its previous command, the time, the mass it believed in, the
    command it returned and its iteration counts (for reference: the job replays, it never reads them)
    are stored. Paths are stored relative to the repository (``repo``, see :func:`repo_root`)."""
    import vtvl
    from vtvl.files import default_path
    from vtvl.model import COMMAND_COLUMNS, hover_initial_state, simulate_open_loop
    from vtvl.nmpc import Nmpc
    from vtvl.simulate import resolve_case
    import pandas as pd
    scen_path = default_path("scenario")
    sdoc = json.loads(Path(scen_path).read_text())
    plant, kind, ctrl_path, case = resolve_case(sdoc, str(scen_path), scenario_label, None)
    if kind != "nmpc":
        raise ValueError(f"scenario {scenario_label!r} does not fly the NMPC")
    veh_path = default_path("vehicle")
    v = vtvl.load_vehicle(veh_path)
    nmpc = Nmpc(veh_path, ctrl_path, scen_path, method="sqp", max_solve_time_s=0.0)
    Ts = nmpc.sample_time_s
    x = hover_initial_state(v)
    u_prev = np.array([0.0, 0.0, 0.0, v.hover_trim(v.mass_properties(float(x[21]))["mass_kg"])["throttle_ratio"]])
    rnd = np.vectorize(lambda a: float(f"{a:.{digits}g}"))
    steps = {"t_s": [], "x_est": [], "u_prev": [], "mass_kg": [], "u": [], "qp_iterations": [], "sqp_iterations": []}
    for k in range(int(round(duration_s / Ts))):
        t = round(k * Ts, 9)
        x_est = rnd(x[:21])
        mass = float(f"{v.mass_properties(float(x[21]))['mass_kg']:.{digits}g}")
        u, rep = nmpc.solve(x_est, t, u_prev, mass)
        steps["t_s"].append(t)
        steps["x_est"].append(x_est.tolist())
        steps["u_prev"].append(u_prev.tolist())
        steps["mass_kg"].append(mass)
        steps["u"].append([float(c) for c in u])
        steps["qp_iterations"].append(int(rep["qp_iterations"]))
        steps["sqp_iterations"].append(int(rep["sqp_iterations"]))
        cmds = pd.DataFrame([[0.0, *u]], columns=["time_s"] + COMMAND_COLUMNS)
        traj = simulate_open_loop(v, cmds, t_end=Ts, x0=x, output_dt_s=Ts, wind_ned_m_s=wind_ned_m_s)
        x = traj.iloc[-1][1:].to_numpy(float)
        u_prev = np.asarray(u, float)
    root = repo_root(repo)
    rel = lambda p: str(Path(p).resolve().relative_to(root))  # noqa: E731
    doc = {"schema": TRACE_SCHEMA,
           "description": (f"closed-loop trace: NMPC SQP on the vehicle model, scenario {scenario_label}'s reference, "
                           f"first {duration_s:g} s at {1 / Ts:g} Hz, steady wind {list(wind_ned_m_s)} m/s NED"),
           "made_by": "tools/make_nmpc_trace.py", "code_version": f"{_core.__version__}+{_core.git_commit}",
           "made_with": {"vehicle": rel(veh_path), "controller": rel(ctrl_path), "scenario_file": rel(scen_path),
                         "scenario_label": scenario_label, "nmpc_method": "sqp"},
           "steps": steps}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    return doc


# ---------------------------------------------------------------------------------------------- discrepancy

def run_discrepancy(job_path: Path, job: dict) -> dict:
    from vtvl.validation.synth import synth_log
    from vtvl.validation.workflow import discrepancy
    vehicle = _resolve(job_path, job.get("vehicle"))
    out = {}
    with tempfile.TemporaryDirectory(prefix="vtvl-regress-") as tmp:
        for name, spec in job["logs"].items():
            try:
                data, _ = synth_log(spec["kind"], Path(tmp) / name, spec.get("hide", {}), seed=int(spec.get("seed", 0)),
                                    vehicle=vehicle, duration_s=spec.get("duration_s"),
                                    profile=spec.get("profile", "paper"))
            except ValueError as e:
                raise JobError(f"{job_path}: logs.{name}: {e}") from None
            r = discrepancy(data).report
            before, after = float(r["gap_before"]["value"]), float(r["gap_after"]["value"])
            vals = {"effects": [e["name"] for e in r["effects"]], "verdict": r["verdict"],
                    "gap_before": before, "gap_after": after,
                    "gap_reduction": (1.0 - after / before) if before > 0 else 0.0}
            for m, v in vals.items():
                if f"{name}.{m}" in job["metrics"]:
                    out[f"{name}.{m}"] = v
    return out


# ---------------------------------------------------------------------------------------------- study

def run_study_job(job_path: Path, job: dict) -> dict:
    from vtvl.study import InlineExecutor, Store, create_study, load_study, run_study
    from vtvl.study.model import StudyFileError
    src = job["study"]
    base_dir = job_path.parent
    if isinstance(src, str):
        src = (job_path.parent / src).resolve()
        base_dir = src.parent
    try:
        rs = load_study(src, base_dir)
    except StudyFileError as e:
        raise JobError(f"{job_path}: study: {e}") from None
    with tempfile.TemporaryDirectory(prefix="vtvl-regress-") as tmp:
        store = Store(Path(tmp) / "study.db")
        try:
            sid, _ = create_study(store, rs)
            with InlineExecutor() as ex:
                s = run_study(store, sid, ex)
        finally:
            store.close()
    vals = {"pareto_points": len(s["pareto"]), "hypervolume": float(s["hypervolume"]),
            "evaluations": int(s["evaluations"]), "tasks_complete": int(s["tasks"]["complete"])}
    for o in s["objectives"]:
        col = [p["objectives"][o] for p in s["pareto"]]
        vals[f"best.{o}"] = float(min(col)) if col else math.nan
    return {k: vals[k] for k in job["metrics"]}


RUNNERS = {"scenario": run_scenario, "nmpc_trace": run_nmpc_trace, "discrepancy": run_discrepancy,
           "study": run_study_job}


def compare(job: dict, now: dict) -> list[MetricResult]:
    results = []
    for name, spec in job["metrics"].items():
        base = spec.get("baseline")
        val = now[name]
        if _numeric(val) and (base is None or _numeric(base)):
            tol = spec.get("abs_tol", 0.0) + spec.get("rel_tol", 0.0) * abs(base if base is not None else 0.0)
            ok = base is not None and math.isfinite(val) and abs(val - base) <= tol
        else:  # booleans, verdicts, lists of effect names: exact equality
            tol = 0.0
            ok = base is not None and type(val) is type(base) and val == base
        results.append(MetricResult(job["name"], name, base, val, tol, ok))
    return results


def show(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool) or isinstance(v, str):
        return str(v)
    if isinstance(v, list):
        return "[" + ",".join(map(str, v)) + "]"
    if isinstance(v, int):
        return str(v)
    return f"{v:.5g}"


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
    repo = None  # named jobs or a jobs folder need a checkout only for a trace's files (asked then)
    if args.repo or not (args.jobs or args.jobs_dir):
        try:
            repo = repo_root(args.repo)
        except JobError as e:
            print(f"vtvl regress: {e}", file=sys.stderr)
            return 2
    jobs_dir = Path(args.jobs_dir) if args.jobs_dir else (repo / JOBS_SUBDIR if repo else None)
    paths = [Path(p) for p in args.jobs] if args.jobs else sorted(jobs_dir.glob("*.json"))
    if not paths:
        print(f"vtvl regress: no jobs in {jobs_dir}", file=sys.stderr)
        return 2
    if args.update_baseline and not args.reason:
        print("vtvl regress: --update-baseline needs --reason", file=sys.stderr)
        return 2
    per_job = []
    regressed = False
    print(f"{'job':<24} {'metric':<36} {'baseline':>16} {'now':>16} {'delta':>11} {'tolerance':>10}  verdict")
    for p in paths:
        t0 = time.perf_counter()
        try:
            job = load_job(p)
            if args.fast_only and not job.get("fast", False):
                continue
            now = run_job(p, job, repo)
        except Exception as e:  # a job that cannot run is an error in the table and the JUnit file, not a crash
            if not isinstance(e, (JobError, _core.InputError)):
                e = f"{p}: {type(e).__name__}: {e}"
            per_job.append((p.stem, [], time.perf_counter() - t0, str(e)))
            print(f"{p.stem:<24} error: {e}")
            regressed = True
            continue
        if args.update_baseline:
            update_baseline(p, job, now, args.reason)
            job = load_job(p)
        results = compare(job, now)
        seconds = time.perf_counter() - t0
        per_job.append((job["name"], results, seconds, None))
        print(f"{job['name']:<24} ({job['kind']} job, {seconds:.1f} s)")
        for r in results:
            d = "" if r.delta is None else f"{r.delta:+.3e}"
            print(f"{job['name']:<24} {r.metric:<36} {show(r.baseline):>16} {show(r.now):>16} {d:>11} "
                  f"{r.tolerance:>10.3g}  {'ok' if r.passed else 'REGRESSED'}")
            regressed |= not r.passed
    if args.junit:
        write_junit(Path(args.junit), per_job)
    return 1 if regressed else 0


def register(sub) -> None:
    p = sub.add_parser("regress", help="run CI regression jobs and compare with their baselines")
    p.add_argument("jobs", nargs="*", help="job files (default: every job in the jobs folder)")
    p.add_argument("--repo", default=None, help="the repository checkout the jobs belong to (default: the checkout "
                   "this vtvl runs from); a trace's files are relative to it")
    p.add_argument("--jobs-dir", default=None, help="folder of jobs (default: REPO/jobs/regression); every *.json directly "
                   "in it is a job: keep traces, studies and controller files in subfolders")
    p.add_argument("--update-baseline", action="store_true", help="rewrite the baselines with what runs now")
    p.add_argument("--reason", default=None, help="why the baseline changes (required with --update-baseline)")
    p.add_argument("--junit", default=None, help="write JUnit XML here")
    p.add_argument("--fast-only", action="store_true", help="only the jobs marked fast (what CI runs)")
    p.set_defaults(func=main)
