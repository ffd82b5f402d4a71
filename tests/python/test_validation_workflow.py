"""The discrepancy workflow on synthetic logs from the high-fidelity plant.

For each effect of measured-data.md a log of a kind that shows it is made
with the effect hidden in the plant (the model is the log vehicle without
it): the effect must be named first, its scored parameters within the
table's tolerance and the held-out gap must shrink by at least half. The
representative subset runs in `make test`; VTVL_TEST_FULL=1 adds a second
parameter value for every effect and more log kinds (`make test-full`).
"""
import base64
import json
import os
import re

import numpy as np
import pytest

from vtvl.validation.effects import LIBRARY, within_tolerance
from vtvl.validation.synth import synth_log
from vtvl.validation.workflow import discrepancy

FULL = os.environ.get("VTVL_TEST_FULL") == "1"

# (effect, kind, parameters, flight duration [s] or None, flight profile, in the subset)
CASES = [
    ("gimbal_backlash", "gimbal_bench", {"half_width_rad": [0.01, 0.03, 0.03]}, None, "paper", True),
    ("gimbal_backlash", "gimbal_bench", {"half_width_rad": [0.02, 0.015, 0.04]}, None, "paper", False),
    ("gimbal_rate_limit", "gimbal_bench", {"rate_rad_s": 0.6}, None, "paper", True),
    ("gimbal_rate_limit", "gimbal_bench", {"rate_rad_s": 1.5}, None, "paper", False),
    ("servo_dynamics", "gimbal_bench", {"natural_freq_hz": 5.0, "damping_ratio": 0.5}, None, "paper", True),
    ("servo_dynamics", "gimbal_bench", {"natural_freq_hz": 15.0, "damping_ratio": 0.9}, None, "paper", False),
    ("throttle_delay", "thrust_bench", {"delay_s": 0.08}, None, "paper", True),
    ("throttle_delay", "thrust_bench", {"delay_s": 0.2}, None, "paper", False),
    ("throttle_delay", "flight", {"delay_s": 0.08}, 15.0, "paper", False),
    ("throttle_dynamics", "thrust_bench", {"kc": 12.0, "ke": 3.5}, None, "paper", True),
    ("throttle_dynamics", "thrust_bench", {"kc": 35.0, "ke": 6.5}, None, "paper", False),
    ("thrust_scale", "thrust_bench", {"scale": 0.9}, None, "paper", True),
    ("thrust_scale", "thrust_bench", {"scale": 1.1}, None, "paper", False),
    ("thrust_scale", "flight", {"scale": 0.95}, 15.0, "paper", False),
    ("mount_compliance", "flight", {"natural_freq_hz": 6.0, "damping_ratio": 0.2}, 16.0, "fast", True),
    ("mount_compliance", "flight", {"natural_freq_hz": 9.0, "damping_ratio": 0.35}, 16.0, "fast", False),
    ("aero_drag", "flight", {"cda_body_m2": [0.014, 0.4, 0.4]}, 16.0, "fast", True),
    ("aero_drag", "flight", {"cda_body_m2": [0.014, 0.6, 0.3]}, 16.0, "fast", False),
    ("cg_offset", "flight", {"offset_m": [0.0, 0.015, -0.01]}, 15.0, "paper", True),
    ("cg_offset", "flight", {"offset_m": [0.0, -0.01, 0.02]}, 15.0, "paper", False),
    ("gyro_bias", "flight", {"bias_rad_s": [0.003, -0.004, 0.005]}, 15.0, "paper", True),
    ("gyro_bias", "flight", {"bias_rad_s": [-0.002, 0.006, 0.001]}, 15.0, "paper", False),
    ("ground_effect", "flight", {"gain": 0.3, "height_scale_m": 0.3}, 15.0, "low", True),
    ("ground_effect", "flight", {"gain": 0.5, "height_scale_m": 0.2}, 15.0, "low", False),
    ("thrust_misalignment", "flight", {"angle_rad": [0.01, -0.015]}, 15.0, "paper", True),
    ("thrust_misalignment", "flight", {"angle_rad": [-0.02, 0.008]}, 15.0, "paper", False),
    # the hover profile flies with a gimbal multisine on the commands (synth_log excite_rad)
    ("servo_reaction_torque", "flight", {"inertia_scale": 1.0}, 14.0, "hover", True),
    ("servo_reaction_torque", "flight", {"inertia_scale": 0.6}, 14.0, "hover", False),
]
EXCITE = (0.0, 0.05, 0.05)
SELECTED = [c for c in CASES if FULL or c[5]]


def test_the_subset_covers_every_effect_of_the_library():
    assert {c[0] for c in CASES if c[5]} == set(LIBRARY)
    for name in LIBRARY:  # at least two parameter values per effect in the full set
        assert len({json.dumps(c[2]) for c in CASES if c[0] == name}) >= 2
    for name, kind, *_ in CASES:
        assert kind in LIBRARY[name].kinds


@pytest.mark.parametrize("name,kind,params,duration,profile,_", SELECTED,
                         ids=[f"{c[0]}-{c[1]}-{i}" for i, c in enumerate(SELECTED)])
def test_a_hidden_effect_is_named_fitted_and_the_gap_shrinks(tmp_path, name, kind, params, duration, profile, _):
    data, _m = synth_log(kind, tmp_path / "log", {name: params}, seed=11, duration_s=duration, profile=profile,
                         excite_rad=EXCITE if profile == "hover" else None)
    r = discrepancy(data, tmp_path / "out").report
    assert r["effects"], r
    first = r["effects"][0]
    assert first["name"] == name, [(e["name"], e["parameters"]) for e in r["effects"]]
    ok, msg = within_tolerance(name, first["parameters"], params)
    assert ok, msg
    assert r["gap_after"]["value"] <= 0.5 * r["gap_before"]["value"], (r["gap_before"], r["gap_after"])
    assert r["verdict"] == "explained"
    assert r["where"], "a significant gap says where it is"


NO_EFFECT = [("gimbal_bench", s) for s in (0, 1, 2, 3)] + [("thrust_bench", s) for s in (4, 5, 6)] + \
            [("flight", s) for s in (7, 8, 9)]


@pytest.mark.parametrize("kind,seed", NO_EFFECT)
def test_no_hidden_effect_gives_no_significant_discrepancy(tmp_path, kind, seed):
    data, _ = synth_log(kind, tmp_path / "log", {}, seed=seed, duration_s=12.0 if kind == "flight" else None)
    r = discrepancy(data, tmp_path / "out").report
    assert r["verdict"] == "no significant discrepancy", r["gap_before"]
    assert r["effects"] == []


def test_two_hidden_effects_are_both_named(tmp_path):
    hidden = {"gimbal_backlash": {"half_width_rad": [0.01, 0.03, 0.03]}, "thrust_scale": {"scale": 0.93}}
    data, _ = synth_log("flight", tmp_path / "log", hidden, seed=5, duration_s=12.0)
    r = discrepancy(data, tmp_path / "out").report
    names = [e["name"] for e in r["effects"]]
    assert set(hidden) <= set(names), names
    scale = next(e for e in r["effects"] if e["name"] == "thrust_scale")
    assert within_tolerance("thrust_scale", scale["parameters"], hidden["thrust_scale"])[0]
    assert r["gap_after"]["value"] <= 0.5 * r["gap_before"]["value"]


def test_an_effect_outside_the_library_is_unexplained_and_located(tmp_path):
    # A 7 Hz thrust ripple of 1 N on the load cell: no candidate of the table makes it.
    def ripple(df):
        df = df.copy()
        m = df["meas_thrust_N"].notna()
        df.loc[m, "meas_thrust_N"] += 1.0 * np.sin(2 * np.pi * 7.0 * df.loc[m, "time_s"])
        return df
    data, _ = synth_log("thrust_bench", tmp_path / "log", {}, seed=3, post=ripple)
    r = discrepancy(data, tmp_path / "out").report
    assert r["verdict"] == "unexplained", [(e["name"], e["evidence"]) for e in r["effects"]]
    assert r["effects"] == []
    assert r["where"] and r["where"][0]["channel"] == "meas_thrust_N"
    assert r["gap_before"]["per_channel"]["meas_thrust_N"] > 1.0


def test_report_files_follow_the_format(tmp_path):
    data, _ = synth_log("gimbal_bench", tmp_path / "log", {"gimbal_backlash": {"half_width_rad": [0.01, 0.03, 0.03]}},
                        seed=2)
    from vtvl.cli import main  # noqa: F401 - the CLI module imports
    import argparse
    from vtvl.validation.cli import register
    p = argparse.ArgumentParser(prog="vtvl")
    register(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(["discrepancy", str(data), "--out", str(tmp_path / "out")])
    assert args.func(args) == 0
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert set(rep) == {"schema", "log", "gap_before", "where", "effects", "gap_after", "updated_vehicle", "verdict"}
    assert rep["schema"] == "vtvl.discrepancy-report/1" and rep["log"] == "log.csv"
    assert set(rep["gap_before"]) == {"metric", "value", "per_channel"} and rep["gap_before"]["metric"] == \
        rep["gap_after"]["metric"]
    assert set(rep["where"][0]) == {"channel", "t_start_s", "t_end_s", "note"}
    e = rep["effects"][0]
    assert set(e) == {"name", "parameters", "evidence"}
    assert {"criterion", "score", "runner_up", "runner_up_score"} <= set(e["evidence"])
    assert rep["updated_vehicle"] == "vehicle.updated.json"
    # the updated vehicle loads and carries the fitted effect; re-running on it leaves no gap
    import vtvl
    upd = json.loads((tmp_path / "out" / "vehicle.updated.json").read_text())
    vtvl.load_vehicle(upd)
    assert upd["effects"]["gimbal_backlash"] == e["parameters"]
    meta = json.loads((tmp_path / "log.json").read_text())
    meta["vehicle"] = upd
    (tmp_path / "log.json").write_text(json.dumps(meta))
    assert discrepancy(data).report["verdict"] == "no significant discrepancy"
    # the HTML page is self-contained with an embedded PNG
    html = (tmp_path / "out" / "report.html").read_text()
    m = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    assert m and base64.b64decode(m.group(1))[:8] == b"\x89PNG\r\n\x1a\n"
    assert "http" not in html.replace("http-equiv", "")


def test_synth_cli_parses_effect_parameters(tmp_path):
    from vtvl.validation.synth import parse_hide
    assert parse_hide("gimbal_backlash=half_width_rad:0.01,0.03,0.03") == \
        ("gimbal_backlash", {"half_width_rad": [0.01, 0.03, 0.03]})
    assert parse_hide("ground_effect=gain:0.3;height_scale_m:0.2") == \
        ("ground_effect", {"gain": 0.3, "height_scale_m": 0.2})
    with pytest.raises(ValueError, match="takes 3 value"):
        parse_hide("gimbal_backlash=half_width_rad:0.01")
    with pytest.raises(ValueError, match="unknown effect"):
        parse_hide("gimbal_wobble=x:1")
