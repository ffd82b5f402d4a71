"""vtvl regress: a perturbed controller weight fails on the metric it moves,
passes again once the baseline is updated; the JUnit file lists every job."""
import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import vtvl

PAPER = vtvl.files.PAPER_DIR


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
