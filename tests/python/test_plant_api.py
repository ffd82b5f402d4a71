"""vtvl.run_plant: the measured-log columns, sample rates, effects switches."""
import numpy as np
import pandas as pd
import pytest

import vtvl
from vtvl.plant import COMMAND_COLUMNS

MEASURED_LOG_COLUMNS = {
    "time_s", "cmd_gimbal_x_rad", "cmd_gimbal_y_rad", "cmd_gimbal_z_rad", "cmd_throttle",
    "meas_gimbal_x_rad", "meas_gimbal_y_rad", "meas_gimbal_z_rad", "meas_thrust_N",
    "gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s", "accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2",
    "att_qw", "att_qx", "att_qy", "att_qz", "pos_n_m", "pos_e_m", "pos_d_m", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s",
    "height_agl_m", "leg_contact",
}


def commands(duration=2.0, pitch_deg=0.0):
    trim = vtvl.hover_trim()["throttle_ratio"]
    t = np.arange(0.0, duration, 0.1)
    return pd.DataFrame({"time_s": t, "cmd_gimbal_x_rad": 0.0,
                         "cmd_gimbal_y_rad": np.where((t >= 0.5) & (t < 1.0), np.deg2rad(pitch_deg), 0.0),
                         "cmd_gimbal_z_rad": 0.0, "cmd_throttle": trim + 0.03})


def test_sensor_columns_are_the_measured_log_format():
    r = vtvl.run_plant(commands=commands(), plant="ideal", duration_s=2.0, seed=3)
    assert set(r.sensors.columns) == MEASURED_LOG_COLUMNS
    assert (np.diff(r.sensors.time_s) > 0).all()
    # sampled at their own rates: position at 10 Hz, attitude at 50 Hz, IMU at 200 Hz
    assert r.sensors.pos_n_m.notna().sum() == 20
    assert r.sensors.att_qw.notna().sum() == 100
    assert r.sensors.gyro_x_rad_s.notna().sum() == 400
    assert set(r.truth.columns) >= {"time_s", "pos_n_m", "omega_x_rad_s", "gimbal_y_rad", "thrust_N", "fuel_kg"}


def test_position_sensor_is_truth_plus_noise_of_the_vehicle_file():
    r = vtvl.run_plant(commands=commands(10.0), plant="ideal", duration_s=10.0, seed=5, wind=False)
    s = r.sensors.dropna(subset=["pos_n_m"]).set_index("time_s")
    tr = r.truth.set_index(np.round(r.truth.time_s, 6))
    err = s.pos_n_m.to_numpy() - tr.loc[np.round(s.index, 6), "pos_n_m"].to_numpy()
    # vehicle.json: position_noise_m = 0.02; 100 samples -> the sample sd within about 25 %
    assert 0.014 < err.std() < 0.027


def test_backlash_effect_hides_a_small_gimbal_command():
    cmds = commands(2.0, pitch_deg=1.0)
    ideal = vtvl.run_plant(commands=cmds, plant="ideal", duration_s=2.0, seed=1, sensor_noise=False, wind=False)
    play = vtvl.run_plant(commands=cmds, plant="ideal", duration_s=2.0, seed=1, sensor_noise=False, wind=False,
                          effects={"gimbal_backlash": {"half_width_rad": [0.0, np.deg2rad(2.0), 0.0]}})
    assert ideal.truth.gimbal_y_rad.abs().max() > np.deg2rad(0.9)
    # a 1 deg command inside a 2 deg half-width play never reaches the gimbal
    assert play.truth.gimbal_y_rad.abs().max() < np.deg2rad(0.01)


def test_thrust_scale_effect_scales_the_load_cell():
    cmds = commands(1.0)
    a = vtvl.run_plant(commands=cmds, plant="ideal", duration_s=1.0, seed=2, sensor_noise=False)
    b = vtvl.run_plant(commands=cmds, plant="ideal", duration_s=1.0, seed=2, sensor_noise=False,
                       effects={"thrust_scale": {"scale": 0.9}})
    # same commanded throttle: the engines give 90 % of the thrust (initial trim differs, compare at the end)
    ra = a.truth.thrust_N.iloc[-1]
    rb = b.truth.thrust_N.iloc[-1]
    assert rb / ra == pytest.approx(0.9, rel=0.01)


def test_same_seed_same_data_other_seed_differs():
    cmds = commands(1.0)
    a = vtvl.run_plant(commands=cmds, seed=7, duration_s=1.0)
    b = vtvl.run_plant(commands=cmds, seed=7, duration_s=1.0)
    c = vtvl.run_plant(commands=cmds, seed=8, duration_s=1.0)
    pd.testing.assert_frame_equal(a.sensors, b.sensors)
    assert not a.sensors.equals(c.sensors)


def test_missing_command_column_is_refused():
    with pytest.raises(ValueError, match="cmd_throttle"):
        vtvl.run_plant(commands=commands().drop(columns=["cmd_throttle"]), duration_s=1.0)


def test_engine_cut_column_stops_the_fuel_flow_and_spools_the_thrust_down():
    cmds = commands(4.0)
    cmds["cmd_engine_on"] = np.where(cmds.time_s < 2.0, 1.0, 0.0)
    r = vtvl.run_plant(commands=cmds, plant="ideal", duration_s=4.0, seed=1, sensor_noise=False, wind=False,
                       ground=False)
    tr = r.truth
    on, off = tr[tr.time_s < 1.99], tr[tr.time_s > 2.01]
    assert on.engine_on.all() and not off.engine_on.any()
    # the fuel equals the integral of the flow law while on and stays constant after the cut
    ff = vtvl.load_vehicle_dict()["engines"]["fuel_flow"]
    flow = 2 * ff["idle_kg_s"] + ff["per_thrust_kg_per_N_s"] * on.thrust_N.to_numpy()
    burnt = np.trapezoid(flow, on.time_s)
    assert abs((tr.fuel_kg.iloc[0] - on.fuel_kg.iloc[-1]) - burnt) < 1e-3 * burnt
    assert np.ptp(off.fuel_kg) == 0.0
    assert off.thrust_N.iloc[-1] < 0.1 * on.thrust_N.iloc[-1]
    assert r.sensors.cmd_engine_on.isin([0.0, 1.0]).all()
    with pytest.raises(ValueError, match="cmd_engine_on"):
        bad = cmds.copy()
        bad["cmd_engine_on"] = 0.5
        vtvl.run_plant(commands=bad, plant="ideal", duration_s=1.0)


def test_altimeter_and_leg_switches_in_the_measured_log_columns():
    r = vtvl.run_plant(commands=commands(3.0), plant="ideal", duration_s=3.0, seed=2, wind=False)
    s = r.sensors
    alt = s.dropna(subset=["height_agl_m"])
    assert len(alt) == 150  # 50 Hz over 3 s (all within range)
    legs = s.dropna(subset=["leg_contact"])
    assert len(legs) == 600  # 200 Hz
    assert set(legs.leg_contact.unique()) <= {0.0, 1.0}
    # the altimeter follows the true feet height within its noise (vehicle file: 0.02 m)
    tr = r.truth.set_index(np.round(r.truth.time_s, 6))
    h_true = tr.loc[np.round(alt.time_s, 6), "height_m"].to_numpy()
    err = alt.height_agl_m.to_numpy() - h_true
    assert abs(err.mean()) < 0.01 and 0.012 < err.std() < 0.03


def test_measured_log_binary_columns_are_checked(tmp_path):
    from vtvl.validation.logs import LogFormatError, read_log, write_log
    r = vtvl.run_plant(commands=commands(1.0), plant="ideal", duration_s=1.0, seed=2)
    df = r.sensors.copy()
    df["cmd_engine_on"] = 1.0
    write_log(tmp_path / "ok", "flight", df, vtvl.load_vehicle_dict())
    log = read_log(tmp_path / "ok.csv")
    assert {"cmd_engine_on", "height_agl_m", "leg_contact"} <= set(log.columns)
    i = int(df.leg_contact.first_valid_index())
    df.loc[i, "leg_contact"] = 2.0
    write_log(tmp_path / "bad", "flight", df, vtvl.load_vehicle_dict())
    with pytest.raises(LogFormatError, match=rf"row {i + 1}: column leg_contact: must be 0 or 1"):
        read_log(tmp_path / "bad.csv")
