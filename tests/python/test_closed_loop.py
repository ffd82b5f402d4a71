"""The closed loop of the paper: plant -> EKF -> NMPC (or PID+FF) at 10 Hz.

Checks the scenarios against the thresholds the issue sets (and against the
paper's Table 4 ranges), hard input bounds, determinism and thread
independence of Monte Carlo summaries, and the CLI's outputs.
"""
import json
import subprocess
import sys

import numpy as np
import pytest

import vtvl
from vtvl.simulate import simulate, summarize

PAPER = vtvl.files.default_path("controller").parent
CONTROLLER = json.loads(vtvl.files.default_path("controller").read_text())
LIMITS_DEG = CONTROLLER["nmpc"]["input_constraints"]["gimbal_abs_max_deg"]


@pytest.fixture(scope="module")
def scenario_I():
    return simulate("I", seeds=[0])


def test_scenario_I_is_stable_accurate_and_burns_paper_fuel(scenario_I):
    m = scenario_I.runs[0]["metrics"]
    assert m["stable"], m["reason"]
    assert m["landing_error_xy_m"] < 0.5
    assert 0.12 <= m["fuel_used_kg"] <= 0.22  # the paper: 0.173 kg
    assert m["t_end_s"] == pytest.approx(60.0)


def test_scenario_I_never_violates_hard_input_bounds(scenario_I):
    traj = scenario_I.trajectories[0]
    for axis, lim in zip("xyz", LIMITS_DEG):
        assert np.abs(traj[f"cmd_gimbal_{axis}_rad"]).max() <= np.deg2rad(lim) * (1 + 1e-9)
    # the NMPC's throttle stays inside [0.5, 1] after the first controller instant while it
    # flies (phases take-off to terminal descent: 1-3); from touchdown on the mission idles it
    flying = (traj.time_s > 0.02) & traj.phase.between(1, 3)
    thr = traj.loc[flying, "cmd_throttle"]
    assert thr.min() >= 0.5 - 1e-9 and thr.max() <= 1.0 + 1e-9
    assert (traj.loc[traj.phase >= 4, "cmd_throttle"] == 0.0).all()  # idle command (0: the plant holds idle)


def test_pid_baseline_completes_scenario_I():
    m = simulate("pid", seeds=[0]).runs[0]["metrics"]
    assert m["stable"], m["reason"]
    assert m["landing_error_xy_m"] < 1.0


def test_same_seed_gives_identical_metrics():
    a = simulate("pid", seeds=[3], keep_trajectories=False).runs[0]["metrics"]
    b = simulate("pid", seeds=[3], keep_trajectories=False).runs[0]["metrics"]
    timing = {"solve_time_median_s", "solve_time_p99_s"}
    assert {k: v for k, v in a.items() if k not in timing} == {k: v for k, v in b.items() if k not in timing}


def test_monte_carlo_summary_does_not_depend_on_thread_count():
    one = simulate("I", seeds=range(4), threads=1, nmpc_method="rti", keep_trajectories=False)
    two = simulate("I", seeds=range(4), threads=2, nmpc_method="rti", keep_trajectories=False)
    s1, s2 = one.summary(), two.summary()
    for k in ("landing_error_xy_m", "fuel_used_kg", "rms_position_error_m"):
        assert s1[k] == s2[k]


def test_summary_intervals_bootstrap_nonnegative_and_student_t_signed():
    import pandas as pd
    from scipy import stats
    signed = [-0.02, 0.01, 0.03, -0.01, 0.02]
    df = pd.DataFrame({"stable": [True] * 5, "fuel_used_kg": [1.0, 2.0, 3.0, 4.0, 5.0],
                       "landing_error_xy_m": [0.0] * 5, "rms_position_error_m": [0.0] * 5,
                       "touchdown_n_m": signed})
    s = summarize(df)
    lo, hi = stats.t.interval(0.95, 4, loc=np.mean(signed), scale=stats.sem(signed))
    assert s["touchdown_n_m"]["ci95"] == pytest.approx([lo, hi]) and s["touchdown_n_m"]["interval"] == "student_t"
    # fuel cannot be negative: a bootstrap percentile interval inside the values' range
    f = s["fuel_used_kg"]
    assert f["interval"] == "bootstrap_percentile" and 1.0 <= f["ci95"][0] < 3.0 < f["ci95"][1] <= 5.0
    assert s["landing_error_xy_m"]["ci95"] == [0.0, 0.0]


def test_cli_writes_metrics_trajectories_and_figures(tmp_path):
    r = subprocess.run([sys.executable, "-m", "vtvl.cli", "simulate", "--scenario", "pid", "--seeds", "2",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["scenario"] == "pid" and len(doc["runs"]) == 2
    for run in doc["runs"]:
        assert {"seed", "landing_error_xy_m", "fuel_used_kg", "rms_position_error_m", "stable"} <= set(run)
    assert {"mean", "std", "ci95", "interval", "n"} <= set(doc["summary"]["fuel_used_kg"])
    assert doc["summary"]["fuel_used_kg"]["interval"] == "too few seeds for an interval"  # 2 seeds
    import pandas as pd
    traj = pd.read_parquet(tmp_path / "trajectories.parquet")
    assert set(traj.seed) == {0, 1}
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert any("dispersion" in p for p in pngs) and len(pngs) == 2
    assert "landing xy" in r.stdout and "too few seeds for an interval" in r.stdout


def test_unknown_scenario_label_is_a_clear_error():
    with pytest.raises(vtvl.InputError, match="no scenario named 'V'"):
        simulate("V", seeds=[0])


def test_nmpc_flight_is_bit_deterministic():
    a = simulate("I", seeds=[5], nmpc_method="rti", keep_trajectories=False).runs[0]["metrics"]
    b = simulate("I", seeds=[5], nmpc_method="rti", keep_trajectories=False).runs[0]["metrics"]
    timing = {"solve_time_median_s", "solve_time_p99_s"}
    assert {k: v for k, v in a.items() if k not in timing} == {k: v for k, v in b.items() if k not in timing}


# ---- scenario II: backlash and compliance in the plant, backlash in the EKF and its inverse ----

@pytest.fixture(scope="module")
def scenario_II_ten():
    # The paper's claim (robustness to the mismatch) as the paper flies it: paper_compat.
    return simulate("II", seeds=range(10), keep_trajectories=False, landing_mode="paper_compat")


@pytest.fixture(scope="module")
def scenario_II_flight_test():
    return simulate("II", seeds=range(10), keep_trajectories=False)


def test_scenario_II_flight_test_touches_down_detects_and_cuts(scenario_II_flight_test):
    """Flight-test mode: every seed flies the plan to a touchdown on the dispersed pad, the
    mission detects it from the sensors within 0.2 s of the true first contact, cuts the
    engines, and the touchdown is gentle and on target (the plant's truth as the judge)."""
    for r in scenario_II_flight_test.runs:
        m = r["metrics"]
        assert m["landing_mode"] == "flight_test"
        assert m["touched_down"] and not m["abort_reason"], (r["seed"], m["abort_reason"])
        assert 49.5 < m["touchdown_time_s"] < 51.5  # the plan's arrival at 50.3 s, the pad +-5 cm
        assert 0.0 <= m["detection_delay_s"] <= 0.2
        assert m["touchdown_v_down_m_s"] <= 0.5
        assert m["touchdown_error_xy_m"] < 0.3
        assert m["engines_off_time_s"] > m["touchdown_time_s"]
        phases = [p for _, p in r["mission_events"]]
        assert phases[:4] == ["take-off", "flight", "terminal descent", "touchdown"]
        assert "engines off" in phases
        # fuel: what was burnt to the cut equals the end's (no flow with the engines off)
        assert m["fuel_to_engines_off_kg"] == pytest.approx(m["fuel_used_kg"], abs=1e-12)
        assert m["fuel_to_touchdown_kg"] < m["fuel_to_engines_off_kg"]


def test_scenario_II_is_stable_on_ten_of_ten_seeds(scenario_II_ten):
    runs = [r["metrics"] for r in scenario_II_ten.runs]
    assert [r["stable"] for r in runs] == [True] * 10, [r["reason"] for r in runs]
    for m in runs:
        assert m["landing_error_xy_m"] < 1.0
        assert 0.12 <= m["fuel_used_kg"] <= 0.22  # the paper: 0.175 kg
        assert m["max_tilt_deg"] < 30 and m["max_body_rate_deg_s"] < 90


def test_without_the_backlash_inverse_scenario_II_limit_cycles():
    # The mechanism the inverse removes: the motor has to cross the play
    # (2 x 1-2 deg) at every reversal before the gimbal moves, a delay the
    # NMPC's backlash-free model does not know; the roll axis (trim servo,
    # +-3 deg with 1 deg play) limit-cycles at tens of deg/s.
    with_inv = simulate("II", seeds=[1], nmpc_method="rti")
    doc = json.loads((PAPER / "controller.json").read_text())
    doc["actuator_compensation"]["gimbal_backlash_inverse"] = False
    without = simulate("II", seeds=[1], nmpc_method="rti", controller=doc)

    def roll_rate_sd(run):
        t = run.trajectories[1]
        return float(np.degrees(t.loc[(t.time_s > 5) & (t.time_s < 45), "omega_x_rad_s"].std()))

    assert with_inv.runs[0]["metrics"]["stable"]
    # The limit cycle: the roll rate's spread ten times that with the inverse and peaks near
    # the 90 deg/s limit (since the plant contract - exact servo reaction torques, motor
    # travel - it peaks at about 75 deg/s on this seed, below the verdict's threshold).
    assert roll_rate_sd(without) > 5 * roll_rate_sd(with_inv)
    assert without.runs[0]["metrics"]["max_body_rate_deg_s"] > 2 * with_inv.runs[0]["metrics"]["max_body_rate_deg_s"]


def test_ideal_model_cases_fly_a_controller_without_backlash_models():
    from vtvl import _core
    text = (PAPER / "controller.json").read_text()
    stext = (PAPER / "scenario.json").read_text()
    file_ekf = json.loads(text)["ekf"]["process_model_includes"]
    ideal = _core.scenario_case_controller(text, stext, "I")
    assert ideal == {"ekf_process_model_includes": [], "gimbal_backlash_inverse": False}
    # II flies the file as it is
    assert _core.scenario_case_controller(text, stext, "II") == {
        "ekf_process_model_includes": file_ekf,
        "gimbal_backlash_inverse": json.loads(text)["actuator_compensation"]["gimbal_backlash_inverse"]}


# ---- II-naive: the backlash also in the NMPC prediction model ----

@pytest.fixture(scope="module")
def scenario_II_naive():
    return simulate("II-naive", seeds=range(4))


def test_II_naive_flies_the_play_in_the_nmpc_without_the_backlash_inverse():
    from vtvl import _core
    text = (PAPER / "controller.json").read_text()
    stext = (PAPER / "scenario.json").read_text()
    ctrl = _core.scenario_case_controller(text, stext, "II-naive")
    assert ctrl["gimbal_backlash_inverse"] is False  # the model handles the play instead
    assert ctrl["ekf_process_model_includes"] == json.loads(text)["ekf"]["process_model_includes"]  # as in II
    assert _core.scenario_case(stext, "II-naive")["nmpc_prediction_backlash"] is True
    assert _core.scenario_case(stext, "II")["nmpc_prediction_backlash"] is False


def test_II_naive_is_unstable_where_II_is_stable(scenario_II_naive, scenario_II_ten):
    # The paper: with the backlash in the NMPC's prediction model the mismatch
    # scenario is unstable. Ours: inside the play the predicted servo does not
    # move with the command (dv/du ~ 0), the SQP finds no descent in the
    # gimbal commands and leaves them near the play's centre while the CG
    # offset's moment tips the vehicle past the tilt threshold.
    assert scenario_II_naive.config["nmpc_prediction_backlash"] is True
    naive = {r["seed"]: r["metrics"] for r in scenario_II_naive.runs}
    ref = {r["seed"]: r["metrics"] for r in scenario_II_ten.runs}
    hw = np.deg2rad(json.loads((PAPER / "scenario.json").read_text())["disturbances"]["gimbal_backlash_half_width_deg"])
    for seed, m in naive.items():
        assert ref[seed]["stable"], ref[seed]["reason"]
        assert not m["stable"]
        assert m["reason"].startswith(("tilt above 30", "body rate above", "position error above")), m["reason"]
        assert " at t = " in m["reason"]
        assert m["rms_position_error_m"] > ref[seed]["rms_position_error_m"]
        t_fail = float(m["reason"].split(" at t = ")[1].split(" s")[0])
        traj = scenario_II_naive.trajectories[seed]
        before = traj[traj.time_s <= t_fail]
        for i, axis in enumerate("xyz"):
            assert np.abs(before[f"cmd_gimbal_{axis}_rad"]).max() < hw[i]  # never past the play's flank


def test_unknown_nmpc_prediction_effect_is_a_clear_error():
    from vtvl.simulate import resolve_case
    doc = json.loads((PAPER / "scenario.json").read_text())
    doc["scenarios"]["II-naive"]["nmpc_prediction_includes"] = ["mount_compliance"]
    with pytest.raises(vtvl.InputError, match=r"scenarios\.II-naive\.nmpc_prediction_includes\[0\]"):
        resolve_case(doc, "<scenario>", "II-naive", None)


def test_II_naive_verdict_hinges_on_the_smoothing_of_the_play():
    # A wider softplus (eps = 0.3 hw instead of 0.05 hw) leaks the gradient
    # of the gimbal commands into the play and the same seeds fly stably.
    soft = simulate("II-naive", seeds=range(4), keep_trajectories=False, nmpc_prediction_backlash_smoothing=0.3)
    for r in soft.runs:
        m = r["metrics"]
        assert m["stable"], m["reason"]
        assert m["landing_error_xy_m"] < 1.0


def test_scenario_II_gimbal_commands_are_within_what_the_motor_reaches():
    """Gimbal authority (plant contract): every gimbal-side command the NMPC issues is within
    the motor's travel less the play, and every motor command (after the backlash inverse)
    within the travel, so the plant's clamp never cuts a command short."""
    import vtvl
    v = vtvl.load_vehicle_dict()
    travel = np.deg2rad(v["gimbal"]["motor"]["travel_limits_deg"])
    play = np.deg2rad(v["gimbal"]["backlash_half_width_deg"])
    run = simulate("II", seeds=[0], keep_trajectories=False, keep_sensors=True)
    ctrl = run.controller_commands[0]
    motor = run.sensor_logs[0]
    assert len(ctrl) >= 500
    for k, axis in enumerate("xyz"):
        c = f"cmd_gimbal_{axis}_rad"
        assert np.abs(ctrl[c]).max() <= travel[k] - play[k] + 1e-12
        assert np.abs(motor[c]).max() <= travel[k] + 1e-12
    # the inverse really sends the motor past the gimbal-side command by the play
    assert np.abs(motor["cmd_gimbal_y_rad"]).max() > np.abs(ctrl["cmd_gimbal_y_rad"]).max()
