"""The vehicle model from Python: mass properties, hover trim, open-loop flight.

State layout (eq. 1, 21 states) and the 22nd open-loop state, the fuel mass.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

from vtvl import _core
from vtvl.files import PathOrDict, load_vehicle

STATE_NAMES = (
    ["att_qw", "att_qx", "att_qy", "att_qz"]
    + ["omega_x_rad_s", "omega_y_rad_s", "omega_z_rad_s"]
    + ["pos_n_m", "pos_e_m", "pos_d_m"]
    + ["vel_n_m_s", "vel_e_m_s", "vel_d_m_s"]
    + ["gimbal_x_rad", "gimbal_y_rad", "gimbal_z_rad"]
    + ["gimbal_rate_x_rad_s", "gimbal_rate_y_rad_s", "gimbal_rate_z_rad_s"]
    + ["throttle_state", "throttle_state_rate"]
)
COMMAND_COLUMNS = ["cmd_gimbal_x_rad", "cmd_gimbal_y_rad", "cmd_gimbal_z_rad", "cmd_throttle"]


def state_names(with_fuel: bool = False) -> list[str]:
    """Names of the state vector's elements (NED, body FRD, SI units)."""
    return STATE_NAMES + (["fuel_kg"] if with_fuel else [])


def _vehicle(vehicle) -> "_core.Vehicle":
    return vehicle if isinstance(vehicle, _core.Vehicle) else load_vehicle(vehicle)


def mass_properties(vehicle: PathOrDict | "_core.Vehicle" = None, fuel_kg: float | None = None) -> dict:
    """Total mass, CG and inertia about the CG (body axes) at `fuel_kg` (default: initial fuel)."""
    v = _vehicle(vehicle)
    return v.mass_properties(v.fuel_initial_kg if fuel_kg is None else fuel_kg)


def hover_trim(vehicle: PathOrDict | "_core.Vehicle" = None, fuel_kg: float | None = None) -> dict:
    """Throttle ratio and throttle state giving thrust = weight, with the mass properties."""
    v = _vehicle(vehicle)
    fuel = v.fuel_initial_kg if fuel_kg is None else fuel_kg
    mp = v.mass_properties(fuel)
    trim = v.hover_trim(mp["mass_kg"])
    trim["mass_kg"] = mp["mass_kg"]
    trim["weight_N"] = mp["mass_kg"] * v.gravity_m_s2
    trim["thrust_to_weight"] = v.engine_count * v.thrust_max_each_N / trim["weight_N"]
    return trim


def hover_initial_state(vehicle: "_core.Vehicle", fuel_kg: float | None = None) -> np.ndarray:
    """The 22-state hover equilibrium at the origin with `fuel_kg` on board."""
    fuel = vehicle.fuel_initial_kg if fuel_kg is None else fuel_kg
    x = vehicle.hover_state(vehicle.mass_properties(fuel)["mass_kg"])
    return np.concatenate([x, [fuel]])


def simulate_open_loop(vehicle, commands: pd.DataFrame | None = None, t_end: float = 60.0, x0: Sequence[float] | None = None,
                       method: str = "dp54", rtol: float = 1e-4, atol: float = 1e-7, output_dt_s: float = 0.01,
                       wind_ned_m_s=(0.0, 0.0, 0.0), air_density_kg_m3: float = 1.225,
                       renormalize_quaternion: bool = True) -> pd.DataFrame:
    """Fly the flat-Earth model open loop under zero-order-held commands.

    `commands` has `time_s` and the four `cmd_*` columns; by default the hover
    trim is held. Returns a DataFrame with `time_s`, the state names and `fuel_kg`.
    """
    v = _vehicle(vehicle)
    x0 = hover_initial_state(v) if x0 is None else np.asarray(x0, float)
    if commands is None:
        trim = v.hover_trim(v.mass_properties(float(x0[21]))["mass_kg"])
        commands = pd.DataFrame({"time_s": [0.0], "cmd_gimbal_x_rad": [0.0], "cmd_gimbal_y_rad": [0.0],
                                 "cmd_gimbal_z_rad": [0.0], "cmd_throttle": [trim["throttle_ratio"]]})
    missing = [c for c in ["time_s"] + COMMAND_COLUMNS if c not in commands.columns]
    if missing:
        raise ValueError(f"commands: missing column(s) {', '.join(missing)}")
    t_cmd = commands["time_s"].to_numpy(float)
    u_cmd = np.ascontiguousarray(commands[COMMAND_COLUMNS].to_numpy(float))
    r = v.simulate(x0, list(t_cmd), u_cmd, float(t_end), method, rtol, atol, 1e-3, output_dt_s,
                   np.asarray(wind_ned_m_s, float), air_density_kg_m3, renormalize_quaternion)
    if r["status"] != "ok":
        raise RuntimeError(f"open-loop simulation failed: {r['status']}")
    df = pd.DataFrame(r["states"], columns=state_names(with_fuel=True))
    df.insert(0, "time_s", r["time_s"])
    df.attrs["stats"] = {k: r[k] for k in ("steps_accepted", "steps_rejected", "rhs_evaluations")}
    return df
