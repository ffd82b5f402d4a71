"""The `vtvl` CLI run as a user runs it: a real subprocess."""
import json
import subprocess
import sys

import pytest

import vtvl


def run(*args, check=True):
    return subprocess.run([sys.executable, "-m", "vtvl.cli", *args], capture_output=True, text=True, check=check)


def test_vehicle_show_json_matches_the_model():
    out = json.loads(run("vehicle", "show", "--json").stdout)
    mp = vtvl.mass_properties()
    assert out["mass_kg"] == pytest.approx(4.638, abs=1e-9)
    assert out["cg_body_m"][0] == pytest.approx(mp["cg_body_m"][0])
    # thrust = weight at the trim, and the throttle ratio is weight over total max thrust
    h = out["hover_trim"]
    assert h["thrust_total_N"] == pytest.approx(4.638 * 9.80665)
    assert h["throttle_ratio"] == pytest.approx(4.638 * 9.80665 / 52.0)
    assert h["feasible"] is True


def test_vehicle_show_table_names_quantities():
    out = run("vehicle", "show").stdout
    for word in ("total mass", "CG", "inertia", "hover throttle ratio", "4.638000"):
        assert word in out


def test_bad_vehicle_file_gives_clear_error(tmp_path):
    doc = json.loads(vtvl.files.default_path("vehicle").read_text())
    doc["engines"]["thrust_max_each_N"] = -3
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    r = run("vehicle", "show", str(bad), check=False)
    assert r.returncode == 2
    assert "engines.thrust_max_each_N" in r.stderr and "bad.json" in r.stderr
    assert "Traceback" not in r.stderr
