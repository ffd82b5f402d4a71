"""The high-fidelity plant from Python: open-loop runs under a command table.

`run_plant` returns pandas DataFrames: `sensors` in exactly the columns of the
measured-log format (../shared/docs/measured-data.md; an empty cell - NaN -
where a sensor was not sampled), `truth` with the true state in the same names
plus omega, gimbal, thrust, fuel and wind, and `wind`.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from vtvl import _core
from vtvl.files import PathOrDict, default_path, read_json_source

COMMAND_COLUMNS = ["cmd_gimbal_x_rad", "cmd_gimbal_y_rad", "cmd_gimbal_z_rad", "cmd_throttle"]
ENGINE_COLUMN = "cmd_engine_on"  # optional: the engine switch (1 on, 0 cut); absent = on
SENSOR_COLUMNS = {
    "imu": ["gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s", "accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2"],
    "attitude": ["att_qw", "att_qx", "att_qy", "att_qz"],
    "position": ["pos_n_m", "pos_e_m", "pos_d_m", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s"],
    "encoder": ["meas_gimbal_x_rad", "meas_gimbal_y_rad", "meas_gimbal_z_rad"],
    "load_cell": ["meas_thrust_N"],
    "altimeter": ["height_agl_m"],   # the sample's validity flag decides: out of range -> empty cell
    "leg_contact": ["leg_contact"],  # any leg switch closed (the bit mask stays in the core's arrays)
}


@dataclass
class PlantRun:
    """What an open-loop plant run returns."""
    sensors: pd.DataFrame
    truth: pd.DataFrame
    wind: pd.DataFrame
    contact: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)


def _vehicle_text(vehicle: PathOrDict | None, effects: dict | None) -> str:
    _, _, doc = read_json_source(vehicle if vehicle is not None else default_path("vehicle"), "vehicle")
    if effects:
        doc = json.loads(json.dumps(doc))
        doc.setdefault("effects", {}).update(effects)
        read_json_source(doc, "vehicle")  # NaN check with key paths
    return json.dumps(doc)


def sensor_frame(sensors: dict, commands: pd.DataFrame) -> pd.DataFrame:
    """Merge per-sensor sample arrays into one measured-log table (NaN = not sampled)."""
    parts = []
    for kind, cols in SENSOR_COLUMNS.items():
        arr = np.asarray(sensors.get(kind, np.zeros((0, 1 + len(cols)))))
        if kind == "altimeter" and len(arr):
            arr = arr[arr[:, 2] > 0.5]  # valid readings only
        if len(arr):
            parts.append(pd.DataFrame(arr[:, 1:1 + len(cols)], columns=cols,
                                      index=pd.Index(np.round(arr[:, 0], 9), name="time_s")))
    df = pd.concat(parts, axis=1).sort_index() if parts else pd.DataFrame(index=pd.Index([], name="time_s"))
    df = df.groupby(level=0).first()
    # The command in force at each sample instant (zero-order hold).
    t = df.index.to_numpy()
    idx = np.searchsorted(commands["time_s"].to_numpy(), t + 1e-9, side="right") - 1
    idx = np.clip(idx, 0, len(commands) - 1)
    ccols = COMMAND_COLUMNS + ([ENGINE_COLUMN] if ENGINE_COLUMN in commands.columns else [])
    cmds = commands[ccols].to_numpy(float)[idx]
    for j, c in enumerate(ccols):
        df.insert(j, c, cmds[:, j])
    out = df.reset_index()
    order = ["time_s"] + ccols + [c for k in ("encoder", "load_cell", "imu", "attitude", "position", "altimeter",
                                              "leg_contact") for c in SENSOR_COLUMNS[k]]
    return out[[c for c in order if c in out.columns]]


def run_plant(vehicle: PathOrDict | None = None, scenario: PathOrDict | None = None,
              commands: pd.DataFrame | None = None, plant: str = "mismatch", effects: dict | None = None,
              seed: int = 0, duration_s: float | None = None, truth_dt_s: float = 0.01, **options) -> PlantRun:
    """Run the plant open loop under `commands` (`time_s` + the four `cmd_*` columns, held;
    an optional `cmd_engine_on` column of 0/1 switches the engines, absent = on).

    `effects` maps effect names of measured-data.md to their parameters and is
    merged into the vehicle's `effects`. Options: wind, sensor_noise,
    gyro_bias_instability, earth_rotation, j2, flat_earth, ground, rtol, atol,
    cg_offset_m, gravity, servo_reaction_torque, servo_reaction_inertia_scale,
    landing_surface_height_m.
    """
    vtext = _vehicle_text(vehicle, effects)
    stext, _, sdoc = read_json_source(scenario if scenario is not None else default_path("scenario"), "scenario")
    if commands is None:
        raise ValueError("run_plant: commands (a DataFrame with time_s and cmd_* columns) are required")
    missing = [c for c in ["time_s"] + COMMAND_COLUMNS if c not in commands.columns]
    if missing:
        raise ValueError(f"commands: missing column(s) {', '.join(missing)}")
    duration = float(duration_s if duration_s is not None else sdoc["duration_s"])
    t_cmd = commands["time_s"].to_numpy(float)
    u_cmd = np.ascontiguousarray(commands[COMMAND_COLUMNS].to_numpy(float))
    engine_on: list[bool] = []
    if ENGINE_COLUMN in commands.columns:
        e = commands[ENGINE_COLUMN].to_numpy(float)
        if not np.isin(e, (0.0, 1.0)).all():
            raise ValueError(f"commands: column {ENGINE_COLUMN} must be 0 or 1")
        engine_on = [bool(x) for x in e]
    r = _core.run_plant(vtext, stext, plant, int(seed), list(t_cmd), u_cmd, duration, truth_dt_s, dict(options),
                        engine_on)
    if r["status"] != "ok":
        raise RuntimeError(f"plant integration failed: {r['status']}")
    truth = pd.DataFrame(r["truth"], columns=_core.plant_truth_columns)
    truth["on_ground"] = truth["on_ground"] > 0.5
    truth["engine_on"] = truth["engine_on"] > 0.5
    wind = truth[["time_s", "wind_n_m_s", "wind_e_m_s", "wind_d_m_s"]].copy()
    stats = {k: r[k] for k in ("steps_accepted", "steps_rejected", "rhs_evaluations")}
    return PlantRun(sensor_frame(r["sensors"], commands), truth, wind, r["contact"], stats)
