"""The discrepancy workflow on flight logs, scored by the contract's "right"
(measured-data.md; vtvl.validation.score.judge): clean flights, flights with
a gimbal multisine on the commands (so that the servo reaction torque, the
mount compliance and the backlash stand above the noise), the servo
reaction torque at two strengths, two hidden effects at once, and an effect
outside the library, which must come out `unexplained` with nothing named.
Also the comparison window (lift-off to the first ground contact) and the
core as the comparison's only physics. The representative subset runs in
`make test`; VTVL_TEST_FULL=1 runs every case.
"""
import json
import os

import numpy as np
import pytest

from vtvl.validation.compare import comparison_window, make_problem
from vtvl.validation.logs import read_log
from vtvl.validation.score import judge
from vtvl.validation.synth import EXCITATION_START_S, synth_log
from vtvl.validation.workflow import discrepancy

FULL = os.environ.get("VTVL_TEST_FULL") == "1"
EXCITE = (0.0, 0.05, 0.05)  # multisine amplitudes on the gimbal commands [rad]
EXCITE_XYZ = (0.03, 0.05, 0.05)  # with the trim axis too (a backlash's x half-width is seen only if x moves)


def _gyro_vibration(df):
    """Outside the library: a 1.3 Hz vibration the gyros pick up (pitch and yaw, 6x the noise)."""
    df = df.copy()
    m = df["gyro_y_rad_s"].notna()
    t = df.loc[m, "time_s"]
    amp = 6 * 8.7e-5 * np.sqrt(200.0)
    df.loc[m, "gyro_y_rad_s"] += amp * np.sin(2 * np.pi * 1.3 * t)
    df.loc[m, "gyro_z_rad_s"] += amp * np.cos(2 * np.pi * 1.3 * t)
    return df


# (id, hidden effects, outside the library, seed, duration, profile, excitation, in the subset)
CASES = [
    ("clean-hover-excited", {}, False, 21, 14.0, "hover", EXCITE, True),
    ("clean-paper", {}, False, 22, 12.0, "paper", None, False),
    ("clean-fast", {}, False, 23, 14.0, "fast", None, False),
    ("reaction-1.0", {"servo_reaction_torque": {"inertia_scale": 1.0}}, False, 24, 14.0, "hover", EXCITE, False),
    ("reaction-2.5", {"servo_reaction_torque": {"inertia_scale": 2.5}}, False, 25, 14.0, "hover", EXCITE, False),
    ("outside-gyro-vibration", {}, True, 26, 14.0, "hover", EXCITE, True),
    ("backlash+thrust-scale", {"gimbal_backlash": {"half_width_rad": [0.01, 0.03, 0.03]},
                               "thrust_scale": {"scale": 0.93}}, False, 28, 14.0, "hover", EXCITE_XYZ, True),
    ("cg-offset+thrust-scale", {"cg_offset": {"offset_m": [0.0, 0.015, -0.01]}, "thrust_scale": {"scale": 0.95}},
     False, 27, 14.0, "hover", EXCITE, False),
    ("compliance-excited", {"mount_compliance": {"natural_freq_hz": 6.0, "damping_ratio": 0.2}}, False, 29, 14.0,
     "hover", EXCITE, False),
]
SELECTED = [c for c in CASES if FULL or c[7]]


@pytest.mark.parametrize("cid,hidden,outside,seed,duration,profile,excite,_", SELECTED, ids=[c[0] for c in SELECTED])
def test_flight_logs_are_judged_right(tmp_path, cid, hidden, outside, seed, duration, profile, excite, _):
    data, _m = synth_log("flight", tmp_path / "log", hidden, seed=seed, duration_s=duration, profile=profile,
                         excite_rad=excite, post=_gyro_vibration if outside else None)
    r = discrepancy(data, tmp_path / "out").report
    ok, why = judge(r, hidden, outside)
    assert ok, (why, r["verdict"], [(e["name"], e["parameters"]) for e in r["effects"]], r.get("unexplained", {})
                .get("candidates_tried", [])[:5])
    w = r["comparison_window"]
    assert w["t_start_s"] > 0 and w["t_end_s"] > w["t_start_s"] and w["started_by"] and w["stopped_by"]
    if outside:  # the report says where the residual sits and what was tried
        u = r["unexplained"]
        assert set(u["channels"]) & {"gyro_y_rad_s", "gyro_z_rad_s"}, u["channels"]
        assert u["where"] and all(e["channel"] in u["channels"] or e["channel"].startswith("gyro")
                                  for e in u["where"])
        assert len({c["name"] for c in u["candidates_tried"]}) >= 10
        assert all("score" in c for c in u["candidates_tried"])


def test_the_window_runs_from_lift_off_to_the_first_contact(tmp_path):
    """leg_contact decides when it is there; else the altimeter; else the engine switch / the feet."""
    import pandas as pd
    t = np.round(np.arange(0, 10, 0.005), 9)
    d = pd.DataFrame({"time_s": t})
    d["leg_contact"] = np.where((t >= 1.2) & (t < 7.5), 0.0, 1.0)
    d["height_agl_m"] = np.where((t >= 1.0) & (t < 7.7), 0.5, 0.0)
    feet = np.where((t >= 0.9) & (t < 7.9), 0.3, 0.0)
    w = comparison_window(d, t, feet, None)
    assert (w["t_start_s"], w["started_by"]) == (1.2, "leg_contact 1 -> 0")
    assert w["t_end_s"] < 7.5 and w["t_end_s"] > 7.4999 and w["stopped_by"] == "leg_contact back to 1"
    # the switch closes a debounce after the feet touch: the window ends that much (and a sample) earlier
    w = comparison_window(d, t, feet, None, debounce_s=0.02)
    assert abs(w["t_end_s"] - 7.475) < 1e-9 and "debounce" in w["stopped_by"]
    w = comparison_window(d.drop(columns="leg_contact"), t, feet, None)
    assert w["t_start_s"] == 1.0 and 7.6999 < w["t_end_s"] < 7.7
    w = comparison_window(d.drop(columns="leg_contact"), t, np.where((t >= 1.1) & (t < 7.9), 0.3, 0.0), None)
    assert w["t_start_s"] == 1.1  # not before the feet are clear
    on = np.where(t < 6.0, 1.0, 0.0)
    w = comparison_window(d[["time_s"]], t, feet, on)
    assert w["t_start_s"] == 0.9 and 5.9999 < w["t_end_s"] < 6.0 and w["stopped_by"] == "engines off (cmd_engine_on)"
    w = comparison_window(d[["time_s"]], t, feet, None)
    assert 7.8999 < w["t_end_s"] < 7.9
    with pytest.raises(ValueError, match="never leaves the ground"):
        comparison_window(d[["time_s"]], t, np.zeros_like(t), None)


def test_the_servo_reaction_acts_only_where_the_vehicle_lists_it(tmp_path):
    """The comparison model has no reaction torque unless `effects` lists it; listed, only the moment changes."""
    import vtvl
    data, _m = synth_log("flight", tmp_path / "log", {"servo_reaction_torque": {"inertia_scale": 1.0}}, seed=3,
                         duration_s=6.0, profile="hover", excite_rad=EXCITE)
    p = make_problem(read_log(data))
    assert p.window["started_by"].startswith(("leg_contact", "height_agl_m"))
    with_r = p.model({"servo_reaction_torque": {"inertia_scale": 1.0}})
    without = p.model({})
    # the reaction torque is the only difference, and it is there once the gimbal moves
    assert np.array_equal(with_r["specific_force"], without["specific_force"])
    moving = p.t > EXCITATION_START_S + 0.5
    assert np.abs(with_r["h_g"][moving]).max() > 0
    assert without["h_g"] is None
