"""The plant's right-hand-side parts over whole logs (_core.plant_actuator_chain, _core.plant_forces) and eq. 5
on arrays: a whole-log call equals a loop of single-state calls bit for bit, the actuator chains alone follow
the plant's own integration, bad shapes are errors naming the argument."""
import json

import numpy as np
import pandas as pd
import pytest

import vtvl
from vtvl import _core
from vtvl.files import default_path
from vtvl.plant import COMMAND_COLUMNS
from vtvl.validation.compare import base_scenario

VEHICLE = default_path("vehicle").read_text()
SCENARIO = default_path("scenario").read_text()
KE = json.loads(VEHICLE)["engines"]["throttle"]["ke"]


def test_eq5_on_arrays_equals_the_scalar_calls():
    xi = np.linspace(-0.2, 1.0, 25)
    s = _core.effective_throttle(KE, xi)
    assert s.shape == xi.shape
    assert np.array_equal(s, [_core.effective_throttle(KE, float(x)) for x in xi])
    assert (s[xi < 0] == 0).all()  # floored at 0
    back = _core.throttle_state_for(KE, s[xi >= 0])
    np.testing.assert_allclose(back, xi[xi >= 0], atol=1e-13)


def _command_series():
    t = np.arange(0.0, 3.0, 0.1)
    u = np.zeros((len(t), 4))
    u[:, 1] = np.where((t >= 0.5) & (t < 1.5), np.deg2rad(5.0), np.deg2rad(-3.0))  # past the 2 deg play both ways
    u[:, 2] = np.where(t >= 1.0, np.deg2rad(4.0), 0.0)
    u[:, 3] = np.where(t >= 2.0, 0.45, 0.6)
    return t, u


def test_actuator_chain_follows_the_plants_own_integration():
    # Tight tolerances on both: at the plant's default rtol (1e-4) the two step sequences differ (the plant's
    # error norm covers the body too) and the play's flanks are met at instants ~1e-4 rad apart.
    tol = {"rtol": 1e-9, "atol": 1e-11}
    t, u = _command_series()
    xi0 = 0.8
    sigma0 = _core.effective_throttle(KE, xi0)
    cmds = pd.DataFrame(np.column_stack([t, u]), columns=["time_s"] + COMMAND_COLUMNS)
    run = vtvl.run_plant(scenario=base_scenario({"throttle_state": xi0}), commands=cmds, plant="mismatch", seed=0,
                         duration_s=3.0, truth_dt_s=0.01, wind=False, sensor_noise=False, flat_earth=True,
                         ground=False, **tol)
    tr = run.truth
    chain = pd.DataFrame(_core.plant_actuator_chain(VEHICLE, "mismatch", t, u, tr.time_s.to_numpy(), sigma0,
                                                    np.zeros(3), tol), columns=_core.plant_actuator_columns)
    for axis in "xyz":
        np.testing.assert_allclose(chain[f"gimbal_{axis}_rad"], tr[f"gimbal_{axis}_rad"], atol=2e-6)
        np.testing.assert_allclose(chain[f"thrust_axis_{axis}_rad"], tr[f"thrust_axis_{axis}_rad"], atol=2e-6)
    np.testing.assert_allclose(chain["throttle_state"], tr["throttle_state"], atol=2e-6)
    assert np.ptp(chain["gimbal_y_rad"]) > np.deg2rad(1)  # the chain did move


def _random_states(n, seed=1):
    L = _core.plant_state_layout
    rng = np.random.default_rng(seed)
    x = np.zeros((n, L["n"]))
    q = np.array([np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0]) + 0.03 * rng.standard_normal((n, 4))
    x[:, L["q"]:L["q"] + 4] = q / np.linalg.norm(q, axis=1, keepdims=True)
    x[:, L["omega_i"]:L["omega_i"] + 3] = 0.1 * rng.standard_normal((n, 3))
    x[:, L["dr"]:L["dr"] + 3] = rng.uniform(-0.5, 0.5, (n, 3))
    x[:, L["v"]:L["v"] + 3] = rng.standard_normal((n, 3))
    for b in ("gimbal", "flex"):
        x[:, L[b]:L[b] + 3] = np.deg2rad(2) * rng.standard_normal((n, 3))
    x[:, L["throttle"]] = rng.uniform(0.5, 0.9, n)
    x[:, L["fuel"]] = rng.uniform(0.2, 1.0, n)
    return x


def test_forces_over_a_log_equal_single_state_calls_bit_for_bit():
    x = _random_states(40)
    wind = np.random.default_rng(2).standard_normal((40, 3))
    on = (np.arange(40) % 5 != 0).astype(float)
    whole = _core.plant_forces(VEHICLE, SCENARIO, "mismatch", x, wind, on)
    assert whole["force_body_N"].shape == (40, 3)
    for k in range(40):
        one = _core.plant_forces(VEHICLE, SCENARIO, "mismatch", x[k:k + 1], wind[k:k + 1], on[k:k + 1])
        for name, arr in whole.items():
            assert np.array_equal(arr[k:k + 1], one[name]), name
    # the thrust along the states' throttle (eq. 6 with the vehicle's T_max), no fuel flow when cut
    v = json.loads(VEHICLE)
    assert (whole["fuel_flow_kg_s"][on == 0] == 0).all()
    assert (whole["thrust_each_N"] > 0).all()
    assert np.abs(whole["force_body_N"][:, 0]).max() < 2 * v["engines"]["thrust_max_each_N"] + 50


def test_bad_shapes_name_the_argument():
    x = _random_states(3)
    with pytest.raises(ValueError, match="states must be an \\(N, 38\\) array"):
        _core.plant_forces(VEHICLE, SCENARIO, "ideal", x[:, :37])
    with pytest.raises(ValueError, match="wind"):
        _core.plant_forces(VEHICLE, SCENARIO, "ideal", x, np.zeros(3))
    with pytest.raises(ValueError, match="engine_on"):
        _core.plant_forces(VEHICLE, SCENARIO, "ideal", x, None, np.ones(2))
    t, u = _command_series()
    with pytest.raises(ValueError, match="u_cmd must be an \\(N, 4\\) array"):
        _core.plant_actuator_chain(VEHICLE, "ideal", t, u[:, :3], t, 0.5, np.zeros(3))
    with pytest.raises(ValueError, match="gimbal0"):
        _core.plant_actuator_chain(VEHICLE, "ideal", t, u, t, 0.5, np.zeros(2))
    with pytest.raises(ValueError, match="t_cmd"):
        _core.plant_actuator_chain(VEHICLE, "ideal", t[::-1].copy(), u, t, 0.5, np.zeros(3))



def test_sensors_over_a_log_equal_single_state_calls_and_read_the_state():
    # the samples themselves against Plant::sensors_at: tests/core/test_plant_hardware.cpp
    L = _core.plant_state_layout
    x = _random_states(30, seed=4)
    on = (np.arange(30) % 7 != 0).astype(float)
    r = _core.plant_sensors(VEHICLE, SCENARIO, "mismatch", x, None, on)
    f = _core.plant_forces(VEHICLE, SCENARIO, "mismatch", x, None, on)
    for j in (0, 13, 29):
        one = _core.plant_sensors(VEHICLE, SCENARIO, "mismatch", x[j:j + 1], None, on[j:j + 1])
        for name, arr in r.items():
            assert np.array_equal(arr[j:j + 1], one[name]), name
    np.testing.assert_array_equal(r["gyro_rad_s"], x[:, L["omega_i"]:L["omega_i"] + 3])  # no bias configured
    np.testing.assert_array_equal(r["encoder_rad"], x[:, L["gimbal"]:L["gimbal"] + 3])
    np.testing.assert_array_equal(r["load_cell_N"], f["thrust_each_N"])
    q = x[:, L["q"]:L["q"] + 4]
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    np.testing.assert_allclose(np.abs(r["attitude"]), np.abs(q), atol=1e-15)
    # the accelerometer: thrust and drag (no ground contact this high) over a mass between dry and full
    airborne = f["contact"] == 0
    m = np.linalg.norm(f["force_body_N"][airborne], axis=1) / np.linalg.norm(r["accel_m_s2"][airborne], axis=1)
    v = json.loads(VEHICLE)
    assert airborne.sum() > 10 and (m > 1.0).all() and (m < 20.0).all()
    np.testing.assert_allclose(np.cross(f["force_body_N"][airborne], r["accel_m_s2"][airborne]), 0, atol=1e-9)
    assert set(np.unique(r["altimeter_flag"])) <= {-1.0, 0.0, 1.0}
    assert r["leg_switch_raw"].shape == (30, len(v["landing_gear"]["feet_body_m"]))
    with pytest.raises(ValueError, match="states must be an \\(N, 38\\) array"):
        _core.plant_sensors(VEHICLE, SCENARIO, "ideal", x[:, :37])
