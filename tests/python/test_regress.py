"""vtvl regress: a perturbed controller weight (or log, or study) fails on the metric it moves,
passes again once the baseline is updated; the JUnit file lists every job; `vtvl bench compare`."""
import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import vtvl

PAPER = vtvl.files.PAPER_DIR
REPO = Path(__file__).resolve().parents[2]  # the checkout: regress is a development tool reading it


def regress(*args):
    return subprocess.run([sys.executable, "-m", "vtvl.cli", "regress", *args], capture_output=True, text=True)


def make_job(tmp_path, controller_name="files/controller.json"):
    job = {
        "schema": "vtvl.regression-job/1", "name": "pid-job", "kind": "scenario", "fast": True,
        "scenario": "pid", "seeds": [0], "estimator": "truth", "controller": controller_name,
        "metrics": {
            "landing_error_xy_m": {"abs_tol": 1e-6, "rel_tol": 1e-6, "reason": "deterministic"},
            "rms_position_error_m": {"abs_tol": 1e-6, "rel_tol": 1e-6, "reason": "deterministic"},
            "stable": {"reason": "must stay stable"},
        },
    }
    (tmp_path / "pid-job.json").write_text(json.dumps(job))
    return tmp_path / "pid-job.json"


def test_perturbed_gain_regresses_then_passes_with_updated_baseline(tmp_path):
    ctrl = json.loads((PAPER / "controller.json").read_text())
    ctrl["pid_ff_baseline"]["gains"] = {
        "attitude_kp": [16, 25, 25], "attitude_ki": [1, 2, 2], "attitude_kd": [8, 9, 9],
        "position_kp": [1.2, 1.2, 2.0], "position_ki": [0.2, 0.2, 0.4], "position_kd": [1.8, 1.8, 2.4]}
    (tmp_path / "files").mkdir()
    (tmp_path / "files" / "controller.json").write_text(json.dumps(ctrl))
    job = make_job(tmp_path)
    r = regress("--jobs-dir", str(tmp_path), "--update-baseline", "--reason", "test baseline")
    assert r.returncode == 0, r.stdout + r.stderr
    history = json.loads(job.read_text())["baseline_history"]
    assert history[-1]["reason"] == "test baseline"
    assert regress("--jobs-dir", str(tmp_path)).returncode == 0
    # perturb one weight: the position loop's proportional gain
    ctrl["pid_ff_baseline"]["gains"]["position_kp"] = [0.6, 0.6, 2.0]
    (tmp_path / "files" / "controller.json").write_text(json.dumps(ctrl))
    junit = tmp_path / "junit.xml"
    r = regress("--jobs-dir", str(tmp_path), "--junit", str(junit))
    assert r.returncode == 1
    assert "REGRESSED" in r.stdout and "rms_position_error_m" in r.stdout
    suites = ET.parse(junit).getroot()
    assert [s.get("name") for s in suites] == ["pid-job"]
    failed = [c.get("name") for c in suites.iter("testcase") if c.find("failure") is not None]
    assert "rms_position_error_m" in failed
    r = regress("--jobs-dir", str(tmp_path), "--update-baseline", "--reason", "gain change accepted")
    assert r.returncode == 0
    assert regress("--jobs-dir", str(tmp_path)).returncode == 0


def test_junit_lists_every_job(tmp_path):
    for name in ("a", "b"):
        job = json.loads((PAPER.parent / "regression" / "pid-baseline.json").read_text())
        job["name"] = name
        job["seeds"] = [0]
        (tmp_path / f"{name}.json").write_text(json.dumps(job))
    junit = tmp_path / "j.xml"
    regress("--jobs-dir", str(tmp_path), "--junit", str(junit))
    assert sorted(s.get("name") for s in ET.parse(junit).getroot()) == ["a", "b"]


def test_job_without_reason_is_refused(tmp_path):
    job = make_job(tmp_path)
    doc = json.loads(job.read_text())
    del doc["metrics"]["stable"]["reason"]
    job.write_text(json.dumps(doc))
    (tmp_path / "files").mkdir()
    shutil.copy(PAPER / "controller.json", tmp_path / "files" / "controller.json")
    r = regress("--jobs-dir", str(tmp_path))
    assert r.returncode == 1 and "metrics.stable.reason" in r.stdout


# ---------------------------------------------------------------------------------------------- new job kinds

JOBS = REPO / "jobs" / "regression"


def junit_failures(path):
    root = ET.parse(path).getroot()
    return [s.get("name") for s in root], [c.get("name") for c in root.iter("testcase") if c.find("failure") is not None]


def short_trace(tmp_path, steps=40):
    """The first `steps` steps of the committed trace (paths in it stay relative to the repository)."""
    doc = json.loads((JOBS / "traces" / "scenario-I-30s.json").read_text())
    doc["steps"] = {k: v[:steps] for k, v in doc["steps"].items()}
    (tmp_path / "files").mkdir(exist_ok=True)  # beside the jobs, not in the jobs folder itself
    (tmp_path / "files" / "trace.json").write_text(json.dumps(doc))
    return doc


def test_trace_replay_reproduces_the_closed_loop_that_made_it(tmp_path):
    # A fresh 2 s trace: the replay (a new Nmpc, warm started step by step) must return the very
    # commands and iteration counts the closed loop got when it made the trace.
    from vtvl.regress import make_nmpc_trace, read_trace, replay_trace
    doc = make_nmpc_trace(tmp_path / "t.json", "I", duration_s=2.0)
    assert len(doc["steps"]["t_s"]) == 20
    trace = read_trace(tmp_path / "t.json")
    made = trace["made_with"]
    r = replay_trace(trace, REPO / made["vehicle"], REPO / made["controller"], REPO / made["scenario_file"], "sqp")
    assert r["command_max_deviation"] == 0.0
    assert r["qp_iterations_total"] == sum(doc["steps"]["qp_iterations"])
    assert r["sqp_iterations_max"] == max(doc["steps"]["sqp_iterations"])
    assert r["steps_not_optimized"] == 0


def test_nmpc_trace_job_fails_on_a_perturbed_weight_then_passes_with_updated_baseline(tmp_path):
    short_trace(tmp_path)
    ctrl = json.loads((PAPER / "controller.json").read_text())
    (tmp_path / "files" / "controller.json").write_text(json.dumps(ctrl))
    job = {"schema": "vtvl.regression-job/1", "name": "trace-job", "kind": "nmpc_trace", "trace": "files/trace.json",
           "controller": "files/controller.json",
           "metrics": {"qp_iterations_total": {"abs_tol": 0, "reason": "deterministic"},
                       "sqp_iterations_total": {"abs_tol": 0, "reason": "deterministic"},
                       "command_max_deviation": {"abs_tol": 1e-9, "reason": "the replay returns the recorded commands"}}}
    (tmp_path / "trace-job.json").write_text(json.dumps(job))
    assert regress("--jobs-dir", str(tmp_path), "--update-baseline", "--reason", "first").returncode == 0
    saved = json.loads((tmp_path / "trace-job.json").read_text())["metrics"]
    assert saved["command_max_deviation"]["baseline"] < 1e-9  # the trace's own controller gives its commands
    assert regress("--jobs-dir", str(tmp_path)).returncode == 0
    # a ten times heavier position weight changes the OCP the QP solver sees at every step
    ctrl["nmpc"]["weights"]["output"]["position"] = [10 * w for w in ctrl["nmpc"]["weights"]["output"]["position"]]
    (tmp_path / "files" / "controller.json").write_text(json.dumps(ctrl))
    junit = tmp_path / "j.xml"
    r = regress("--jobs-dir", str(tmp_path), "--junit", str(junit))
    assert r.returncode == 1, r.stdout
    names, failed = junit_failures(junit)
    assert names == ["trace-job"]
    assert "qp_iterations_total" in failed and "command_max_deviation" in failed
    assert regress("--jobs-dir", str(tmp_path), "--update-baseline", "--reason", "heavier weight").returncode == 0
    assert regress("--jobs-dir", str(tmp_path)).returncode == 0


def test_discrepancy_job_fails_when_the_named_effects_change(tmp_path):
    job = {"schema": "vtvl.regression-job/1", "name": "disc-job", "kind": "discrepancy",
           "logs": {"bench": {"kind": "thrust_bench", "hide": {"thrust_scale": {"scale": 0.9}}, "seed": 11}},
           "metrics": {"bench.effects": {"reason": "exact"}, "bench.verdict": {"reason": "exact"},
                       "bench.gap_reduction": {"abs_tol": 0.01, "reason": "deterministic"}}}
    path = tmp_path / "disc-job.json"
    path.write_text(json.dumps(job))
    assert regress("--jobs-dir", str(tmp_path), "--update-baseline", "--reason", "first").returncode == 0
    m = json.loads(path.read_text())["metrics"]
    assert m["bench.effects"]["baseline"] == ["thrust_scale"]  # the hidden effect, found
    assert m["bench.gap_reduction"]["baseline"] >= 0.5
    # the log now hides a throttle delay instead: the named effects move, the job says so
    job["logs"]["bench"]["hide"] = {"throttle_delay": {"delay_s": 0.08}}
    job["metrics"] = json.loads(path.read_text())["metrics"]
    path.write_text(json.dumps(job))
    junit = tmp_path / "j.xml"
    r = regress("--jobs-dir", str(tmp_path), "--junit", str(junit))
    assert r.returncode == 1 and "REGRESSED" in r.stdout
    names, failed = junit_failures(junit)
    assert names == ["disc-job"] and "bench.effects" in failed
    assert regress("--jobs-dir", str(tmp_path), "--update-baseline", "--reason", "other effect").returncode == 0
    assert json.loads(path.read_text())["metrics"]["bench.effects"]["baseline"] == ["throttle_delay"]
    assert regress("--jobs-dir", str(tmp_path)).returncode == 0


def test_study_job_fails_when_the_pareto_set_moves(tmp_path):
    study = json.loads((JOBS / "studies" / "two-quadratics.json").read_text())
    (tmp_path / "files").mkdir()
    (tmp_path / "files" / "study.json").write_text(json.dumps(study))
    job = json.loads((JOBS / "study-pareto.json").read_text())
    job.pop("baseline_history", None)
    for spec in job["metrics"].values():
        spec.pop("baseline", None)
    job["study"] = "files/study.json"
    (tmp_path / "study-job.json").write_text(json.dumps(job))
    assert regress("--jobs-dir", str(tmp_path), "--update-baseline", "--reason", "first").returncode == 0
    m = json.loads((tmp_path / "study-job.json").read_text())["metrics"]
    # the analytic front runs from (f1, f2) = (0, 1) to (1, 0): both minima are 0, up to the seed offset
    # (+-0.01, cancelling in the mean), and the hypervolume is below the exact 2.25 - 1/6
    assert abs(m["best.f1"]["baseline"]) < 1e-5 and abs(m["best.f2"]["baseline"]) < 1e-5
    assert m["pareto_points"]["baseline"] == 5
    assert 0.85 * (2.25 - 1 / 6) < m["hypervolume"]["baseline"] <= 2.25 - 1 / 6 + 1e-9
    assert regress("--jobs-dir", str(tmp_path)).returncode == 0
    # narrow x to [-1.5, 0.5]: f2 = (x - 1)^2 can no longer reach 0
    study["variables"][0]["upper"] = 0.5
    (tmp_path / "files" / "study.json").write_text(json.dumps(study))
    junit = tmp_path / "j.xml"
    r = regress("--jobs-dir", str(tmp_path), "--junit", str(junit))
    assert r.returncode == 1
    names, failed = junit_failures(junit)
    assert names == ["study-pareto"] and "best.f2" in failed and "hypervolume" in failed and "best.f1" not in failed
    assert regress("--jobs-dir", str(tmp_path), "--update-baseline", "--reason", "narrower x").returncode == 0
    assert json.loads((tmp_path / "study-job.json").read_text())["metrics"]["best.f2"]["baseline"] == \
        pytest.approx(0.25, abs=1e-4)
    assert regress("--jobs-dir", str(tmp_path)).returncode == 0


def test_junit_lists_every_job_of_every_kind(tmp_path):
    short_trace(tmp_path, steps=5)
    jobs = {
        "s": {"kind": "scenario", "scenario": "pid", "seeds": [0], "estimator": "truth",
              "metrics": {"stable": {"reason": "r"}}},
        "t": {"kind": "nmpc_trace", "trace": "files/trace.json", "metrics": {"qp_iterations_max": {"reason": "r"}}},
        "d": {"kind": "discrepancy", "logs": {"l": {"kind": "thrust_bench", "seed": 4}},
              "metrics": {"l.effects": {"reason": "r"}}},
        "y": {"kind": "study", "study": str(JOBS / "studies" / "two-quadratics.json"),
              "metrics": {"pareto_points": {"reason": "r"}}},
        "bad": {"kind": "nmpc_trace", "trace": "missing.json", "metrics": {"qp_iterations_max": {"reason": "r"}}},
    }
    for name, j in jobs.items():
        (tmp_path / f"{name}.json").write_text(json.dumps({"schema": "vtvl.regression-job/1", "name": name, **j}))
    junit = tmp_path / "j.xml"
    r = regress("--jobs-dir", str(tmp_path), "--junit", str(junit))
    assert r.returncode == 1  # no baselines yet, and one job cannot run
    root = ET.parse(junit).getroot()
    assert sorted(s.get("name") for s in root) == ["bad", "d", "s", "t", "y"]
    bad = next(s for s in root if s.get("name") == "bad")
    assert "missing.json" in bad.find("testcase/error").get("message")


@pytest.mark.parametrize("change,message", [
    ({"seeds": [0]}, "seeds: not a key of a 'nmpc_trace' job"),
    ({"kind": "flight"}, "kind: must be one of"),
    ({"metrics": {"qp_iterations_mean": {"reason": "r"}}}, "metrics.qp_iterations_mean: not a metric of a 'nmpc_trace' job"),
    ({"metrics": {"qp_iterations_max": {"reason": "r", "abs_tol": -1}}}, "metrics.qp_iterations_max.abs_tol"),
])
def test_malformed_jobs_are_refused_naming_the_key(tmp_path, change, message):
    short_trace(tmp_path, steps=2)
    job = {"schema": "vtvl.regression-job/1", "name": "j", "kind": "nmpc_trace", "trace": "files/trace.json",
           "metrics": {"qp_iterations_max": {"reason": "r"}}, **change}
    (tmp_path / "j.json").write_text(json.dumps(job))
    r = regress("--jobs-dir", str(tmp_path))
    assert r.returncode == 1 and str(tmp_path / "j.json") in r.stdout and message in r.stdout, r.stdout


def test_discrepancy_log_keys_are_checked(tmp_path):
    job = {"schema": "vtvl.regression-job/1", "name": "j", "kind": "discrepancy",
           "logs": {"l": {"kind": "thrust_bench", "hide": {"thrust_wobble": {}}}}, "metrics": {"l.effects": {"reason": "r"}}}
    (tmp_path / "j.json").write_text(json.dumps(job))
    r = regress("--jobs-dir", str(tmp_path))
    assert r.returncode == 1 and "logs.l.hide.thrust_wobble: unknown effect" in r.stdout


def test_shipped_jobs_load_and_the_fast_ones_cover_every_kind():
    from vtvl.regress import load_job
    jobs = [load_job(p) for p in sorted(JOBS.glob("*.json"))]
    assert {j["kind"] for j in jobs if j.get("fast")} == {"scenario", "nmpc_trace", "discrepancy", "study"}
    assert {"I", "II"} <= {j["scenario"] for j in jobs if j["kind"] == "scenario"}
    for j in jobs:
        assert all("baseline" in m for m in j["metrics"].values()), j["name"]


# ---------------------------------------------------------------------------------------------- bench compare

def test_bench_compare_prints_both_runs_with_ratios(tmp_path):
    machine = {"cpu": "Test CPU", "cores": 2, "python": "3.x", "machine": "x86_64"}
    a = {"machine": machine, "time": "A", "rows": [
        {"key": "nmpc_sqp_step", "item": "NMPC full SQP step", "unit": "s", "median": 0.004, "p99": 0.010},
        {"key": "monte_carlo", "item": "Monte Carlo flights", "unit": "flights/s", "median": 1.5},
        {"key": "lcm", "item": "LCM -> SSE", "skipped": "no unshare"}]}
    b = {"machine": {**machine, "cpu": "Other CPU"}, "time": "B", "rows": [
        {"key": "nmpc_sqp_step", "item": "NMPC full SQP step", "unit": "s", "median": 0.002, "p99": 0.015},
        {"key": "monte_carlo", "item": "Monte Carlo flights", "unit": "flights/s", "median": 3.0},
        {"key": "only_b", "item": "new item", "unit": "s", "median": 1.0}]}
    (tmp_path / "a.json").write_text(json.dumps(a))
    (tmp_path / "b.json").write_text(json.dumps(b))
    r = subprocess.run([sys.executable, "-m", "vtvl.cli", "bench", "compare", str(tmp_path / "a.json"),
                        str(tmp_path / "b.json")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    lines = {ln.split("  ")[0].strip(): ln for ln in r.stdout.splitlines()}
    assert "Test CPU" in r.stdout and "Other CPU" in r.stdout
    sqp = lines["NMPC full SQP step"].split()
    assert "4.00" in sqp and "2.00" in sqp and "0.500" in sqp and "1.500" in sqp  # median 4 -> 2 ms, p99 10 -> 15 ms
    assert "2.000" in lines["Monte Carlo flights"]
    assert "skipped" in lines["LCM -> SSE"] and lines["new item"].split()[2] == "-"
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    r = subprocess.run([sys.executable, "-m", "vtvl.cli", "bench", "compare", str(bad), str(tmp_path / "b.json")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "not a vtvl bench result" in r.stderr
