"""Reference test: the contract's comparison model (model.py, written apart from the project) against the plant.

The project side is reached only through the core's public bindings (_core.plant_forces, plant_actuator_chain,
plant_state_layout, plant_actuator_columns); the vehicle and scenario files are passed as text. Both sides are
evaluated on the same states and commands. Where measured-data.md and the plant define the same thing they must
agree to 1e-9; a term where they disagree is checked in its own test_contract_<term> with the contract's formula
as the truth. The bindings give forces and moments, not accelerations, so the rigid-body equations are checked
through their right-hand-side terms (thrust, drag, reaction torque; no other moment in the comparison model).
"""
import copy
import json
import math

import numpy as np
import pytest

import model as mdl
from vtvl import _core

from gen import VEHICLE_FILE

SCENARIO_FILE = VEHICLE_FILE.parent / "scenario.json"
VEH = json.loads(VEHICLE_FILE.read_text())
SCEN = SCENARIO_FILE.read_text()
L = _core.plant_state_layout
N = 24
# 1e-9 relative; 1e-7 N (N m) absolute because the ISA constants of the two sides differ at ~5e-8 of the density
TOL = {"rtol": 1e-9, "atol": 5e-7}


def _vehicle_json(effects=None):
    v = copy.deepcopy(VEH)
    if effects:
        v["effects"] = effects
    return json.dumps(v)


def _states(seed=3, n=N):
    """States well above the ground, at rest-ish attitude near hover, gimbal moving (rates), throttle mid-range."""
    rng = np.random.default_rng(seed)
    site = mdl.Vehicle(VEH).site
    down_ecef = site["c_ne"][2]
    x = np.zeros((n, L["n"]))
    q = np.array([math.cos(math.pi / 4), 0, math.sin(math.pi / 4), 0]) + 0.05 * rng.standard_normal((n, 4))
    x[:, L["q"]:L["q"] + 4] = q / np.linalg.norm(q, axis=1, keepdims=True)
    x[:, L["omega_i"]:L["omega_i"] + 3] = 0.2 * rng.standard_normal((n, 3))
    x[:, L["dr"]:L["dr"] + 3] = -10.0 * down_ecef + 0.3 * rng.standard_normal((n, 3))
    x[:, L["v"]:L["v"] + 3] = 2.0 * rng.standard_normal((n, 3))
    g = np.radians(3) * rng.standard_normal((n, 3))
    gr = 0.8 * rng.standard_normal((n, 3))
    for b in ("gimbal", "flex", "motor"):
        x[:, L[b]:L[b] + 3] = g
    x[:, L["gimbal_rate"]:L["gimbal_rate"] + 3] = gr
    x[:, L["flex_rate"]:L["flex_rate"] + 3] = gr
    x[:, L["cmd"]:L["cmd"] + 3] = g + np.radians(1) * rng.standard_normal((n, 3))
    # the servo's input: in the plant's state the output side of the play, the filtered command where there is none
    x[:, L["play"]:L["play"] + 3] = x[:, L["cmd"]:L["cmd"] + 3]
    x[:, L["cmd"] + 3] = rng.uniform(0.5, 0.9, n)
    x[:, L["throttle"]] = rng.uniform(0.6, 0.98, n)
    x[:, L["throttle_rate"]] = 0.3 * rng.standard_normal(n)
    x[:, L["fuel"]] = rng.uniform(0.2, 0.5, n)
    return x


def _plant(x, effects=None, plant="ideal"):
    return _core.plant_forces(_vehicle_json(effects), SCEN, plant, x)


def _contract(x, effects=None, heights=None, reaction=None):
    """The comparison model's body force and moment about the CG (model.py), row by row."""
    effects = effects or {}
    veh = mdl.Vehicle(VEH)
    f_out, m_out, t_out = [], [], []
    for k, row in enumerate(x):
        _, cg, _ = veh.mass_properties(row[L["fuel"]])
        if "cg_offset" in effects:
            cg = cg + np.array(effects["cg_offset"]["offset_m"])
        sigma = mdl.effective_throttle(veh.ke, row[L["throttle"]])
        t_each = mdl.thrust_each(veh, sigma, effects, None if heights is None else heights[k])
        d = row[L["gimbal"]:L["gimbal"] + 3]
        mis = effects.get("thrust_misalignment", {}).get("angle_rad", (0.0, 0.0))
        f, m = mdl.thrust_force_moment(veh, t_each, d, cg, mis)
        r_b = mdl.quat_to_dcm(row[L["q"]:L["q"] + 4])
        h = 0.0 if heights is None else heights[k]
        cda = np.array(effects["aero_drag"]["cda_body_m2"]) if "aero_drag" in effects else veh.cda
        # the plant's state: q body to the site's NED, v in ECEF axes (found by probing the bindings); the density
        # at the site's altitude, as the plant has it (the contract does not say at which altitude)
        fd, md = mdl.drag_force_moment(cda, veh.cp, cg, mdl.isa_density(veh.site_alt),
                                       r_b.T @ (veh.site["c_ne"] @ row[L["v"]:L["v"] + 3]))
        f, m = f + fd, m + md
        if reaction is not None:
            m = m + reaction(veh, row)
        f_out.append(f)
        m_out.append(m)
        t_out.append(t_each)
    return np.array(f_out), np.array(m_out), np.array(t_out)


def _servo_accel(veh, row):
    """Eq. 10 with the vehicle's servo, driven by the filtered command in the state."""
    d = row[L["gimbal"]:L["gimbal"] + 3]
    dd = row[L["gimbal_rate"]:L["gimbal_rate"] + 3]
    c = row[L["cmd"]:L["cmd"] + 3]
    return np.array([w * w * (c[i] - d[i]) - 2 * z * w * dd[i] for i, (w, z) in enumerate(veh.servo)])


def test_thrust_magnitude_eqs_5_6():
    x = _states()
    p = _plant(x)
    _, _, t_each = _contract(x)
    np.testing.assert_allclose(p["thrust_each_N"], t_each, **TOL)


def test_force_thrust_and_drag():
    x = _states()
    p = _plant(x)
    f, _, _ = _contract(x, heights=p["height_m"])
    np.testing.assert_allclose(p["force_body_N"], f, **TOL)


def test_contract_moment_no_servo_reaction_torque():
    """The comparison model's moment: M_T + M_drag only (no servo reaction torque), with the gimbal moving."""
    x = _states()
    p = _plant(x)
    _, m, _ = _contract(x, heights=p["height_m"])
    np.testing.assert_allclose(p["moment_body_Nm"], m, **TOL)


def test_moment_at_rest_gimbal_thrust_and_drag():
    """With the gimbal at rest the moment is the thrust's and the drag's."""
    x = _states()
    for b in ("gimbal_rate", "flex_rate"):
        x[:, L[b]:L[b] + 3] = 0.0
    x[:, L["cmd"]:L["cmd"] + 3] = x[:, L["gimbal"]:L["gimbal"] + 3]
    p = _plant(x)
    _, m, _ = _contract(x, heights=p["height_m"])
    np.testing.assert_allclose(p["moment_body_Nm"], m, **TOL)


EFFECTS = {
    "thrust_scale": {"scale": 0.93},
    "cg_offset": {"offset_m": [0.01, 0.015, -0.012]},
    "thrust_misalignment": {"angle_rad": [0.02, -0.03]},
    "aero_drag": {"cda_body_m2": [0.02, 0.3, 0.25]},
    "ground_effect": {"gain": 0.2, "height_scale_m": 0.3},
}


def _at_rest(x):
    for b in ("gimbal_rate", "flex_rate"):
        x[:, L[b]:L[b] + 3] = 0.0
    x[:, L["cmd"]:L["cmd"] + 3] = x[:, L["gimbal"]:L["gimbal"] + 3]
    x[:, L["play"]:L["play"] + 3] = x[:, L["gimbal"]:L["gimbal"] + 3]
    return x


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_effect_force_and_moment(name):
    x = _at_rest(_states(seed=5))
    if name == "ground_effect":  # near the ground, not touching it
        site = mdl.Vehicle(VEH).site
        x[:, L["dr"]:L["dr"] + 3] = -np.linspace(0.6, 1.5, len(x))[:, None] * site["c_ne"][2]
    eff = {name: EFFECTS[name]}
    p = _plant(x, eff)
    f, m, t_each = _contract(x, eff, heights=p["height_m"])
    np.testing.assert_allclose(p["thrust_each_N"], t_each, **TOL)
    np.testing.assert_allclose(p["force_body_N"], f, **TOL)
    np.testing.assert_allclose(p["moment_body_Nm"], m, **TOL)


@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_contract_servo_reaction_torque(scale):
    """servo_reaction_torque: -(d h_g/dt)_body - w x h_g with eq. 10's accelerations, added to M_T + M_drag."""
    x = _states(seed=7)
    eff = {"servo_reaction_torque": {"inertia_scale": scale}}
    p = _plant(x, eff)

    def reaction(veh, row):
        d = row[L["gimbal"]:L["gimbal"] + 3]
        dd = row[L["gimbal_rate"]:L["gimbal_rate"] + 3]
        return mdl.reaction_torque(veh, scale, d, dd, _servo_accel(veh, row), row[L["omega_i"]:L["omega_i"] + 3])
    _, m, _ = _contract(x, heights=p["height_m"], reaction=reaction)
    np.testing.assert_allclose(p["moment_body_Nm"], m, **TOL)


def _chain_check(trim_std_deg):
    from scipy.integrate import solve_ivp
    veh = mdl.Vehicle(VEH)
    t_cmd = np.arange(0.0, 2.0, 0.05)
    rng = np.random.default_rng(11)
    u = np.column_stack([np.radians([trim_std_deg, 2, 2]) * rng.standard_normal((len(t_cmd), 3)), rng.uniform(0.5, 1.0, len(t_cmd))])
    t_out = np.arange(0.0, 2.0, 0.01)
    sigma0 = 0.7
    tol = {"rtol": 1e-11, "atol": 1e-13}
    chain = _core.plant_actuator_chain(_vehicle_json(), "ideal", t_cmd, u, t_out, sigma0, np.zeros(3), tol)
    cols = list(_core.plant_actuator_columns)

    def rhs(t, s, uk):
        dx = np.zeros(10)
        dx[0:4] = (uk - s[0:4]) / veh.tau_cmd
        for i, (w, z) in enumerate(veh.servo):
            dx[4 + i] = s[7 + i]
            dx[7 + i] = w * w * (s[i] - s[4 + i]) - 2 * z * w * s[7 + i]
        return dx
    # throttle integrated alongside
    def rhs_all(t, s, uk):
        dx = np.zeros(12)
        dx[:10] = rhs(t, s[:10], uk)
        dx[10] = s[11]
        dx[11] = veh.kc * (min(max(s[3], 0.0), 1.0) - mdl.effective_throttle(veh.ke, s[10])) - veh.kc * s[11]
        return dx
    s = np.zeros(12)
    s[3] = sigma0
    s[10] = mdl.throttle_state_for(veh.ke, sigma0)
    out = {}
    edges = list(t_cmd) + [t_out[-1] + 1e-9]
    for k in range(len(t_cmd)):
        te = [t for t in t_out if edges[k] <= t < edges[k + 1]]
        sol = solve_ivp(rhs_all, (edges[k], edges[k + 1]), s, method="DOP853", rtol=1e-12, atol=1e-14,
                        t_eval=te + [edges[k + 1]], args=(u[k],))
        for j, t in enumerate(te):
            out[t] = sol.y[:, j]
        s = sol.y[:, -1]
    mine = np.array([out[t] for t in t_out])
    for i, a in enumerate("xyz"):
        np.testing.assert_allclose(chain[:, cols.index(f"gimbal_{a}_rad")], mine[:, 4 + i], rtol=0, atol=1e-9)
        np.testing.assert_allclose(chain[:, cols.index(f"cmd_filtered_gimbal_{a}_rad")], mine[:, i], rtol=0,
                                   atol=1e-9)
    np.testing.assert_allclose(chain[:, cols.index("throttle_state")], mine[:, 10], rtol=0, atol=1e-9)


def test_actuator_chain_filter_servo_throttle():
    """Command filter, eq. 10 servo and eqs. 4-5 throttle under zero-order-held commands within the limits."""
    _chain_check(trim_std_deg=0.8)


def test_contract_command_filter_takes_the_logged_command():
    """The contract: the command filter on each logged command. The plant clips the trim command at the vehicle's
    command_limits_deg (3 deg) first; a logged trim command beyond it is followed by the contract, not the plant."""
    _chain_check(trim_std_deg=2.0)
