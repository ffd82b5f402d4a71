"""Synthetic measured logs from the high-fidelity plant with hidden effects.

    gimbal_bench  the gimbal frame clamped (the body held on the ground), a
                  command profile of steps, reversals and sweeps on each axis
    thrust_bench  one engine's load cell under throttle steps and ramps
    flight        a closed-loop flight (the controller of a scenario label,
                  `I` by default: the NMPC) with the effects in the plant; no wind
                  and no Monte Carlo CG offset unless asked for; optionally a
                  gimbal multisine added to the commands (`excite_rad`, per axis)

The log's sidecar names the model vehicle (without the hidden effects); the
hidden effects are recorded under the extra sidecar key `synthetic`, which
the workflow never reads.
"""
from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pandas as pd

from vtvl.validation.compare import base_scenario, throttle_state_of
from vtvl.validation.effects import LIBRARY
from vtvl.validation.logs import COMMAND_COLUMNS, OPTIONAL, REQUIRED, write_log


def parse_hide(spec: str) -> tuple[str, dict]:
    """`NAME=param:v[,v...][;param:v...]` (';' or '/' between parameters) -> (name, parameters)."""
    if "=" not in spec:
        raise ValueError(f"--hide {spec!r}: expected EFFECT=PARAM:VALUES")
    name, rest = spec.split("=", 1)
    name = name.strip()
    if name not in LIBRARY:
        raise ValueError(f"--hide {spec!r}: unknown effect {name!r} (known: {', '.join(LIBRARY)})")
    cand = LIBRARY[name]
    sizes = {p.name: p.size for p in cand.params}
    params = {}
    for part in rest.replace("/", ";").split(";"):
        part = part.strip()
        if not part:
            continue
        if ":" not in part:
            raise ValueError(f"--hide {spec!r}: expected PARAM:VALUES, got {part!r}")
        pn, vals = part.split(":", 1)
        pn = pn.strip()
        if pn not in sizes:
            raise ValueError(f"--hide {spec!r}: {name} has no parameter {pn!r} (has {', '.join(sizes)})")
        try:
            v = [float(x) for x in vals.split(",") if x.strip()]
        except ValueError:
            raise ValueError(f"--hide {spec!r}: {pn}: values must be numbers") from None
        if len(v) != sizes[pn]:
            raise ValueError(f"--hide {spec!r}: {pn} takes {sizes[pn]} value(s), got {len(v)}")
        params[pn] = v[0] if sizes[pn] == 1 else v
    missing = [p for p in sizes if p not in params]
    if missing:
        raise ValueError(f"--hide {spec!r}: missing parameter(s) {', '.join(missing)}")
    return name, params


def gimbal_bench_commands(duration_s: float = 20.0, seed: int = 0) -> pd.DataFrame:
    """Steps, reversals and a chirp per axis, inside the command limits (3, 15, 15 deg)."""
    rng = np.random.default_rng(seed + 1000)
    t = np.round(np.arange(0.0, duration_s, 0.02), 9)
    amp = np.array([0.045, 0.15, 0.15])
    cols = {}
    for ax in range(3):
        u = np.zeros_like(t)
        # segment 1: steps of random sign and size, 0.8 s each
        seg = t < duration_s * 0.4
        levels = rng.uniform(0.3, 1.0, 64) * rng.choice([-1, 1], 64)
        u[seg] = amp[ax] * levels[(t[seg] / 0.8).astype(int) % 64]
        # segment 2: a triangle wave (slow reversals) then a chirp
        seg2 = (t >= duration_s * 0.4) & (t < duration_s * 0.7)
        ts = t[seg2] - duration_s * 0.4
        per = 2.0 + 0.5 * ax
        u[seg2] = amp[ax] * (2 * np.abs(2 * (ts / per - np.floor(ts / per + 0.5))) - 1)
        seg3 = t >= duration_s * 0.7
        tc = t[seg3] - duration_s * 0.7
        u[seg3] = 0.7 * amp[ax] * np.sin(2 * np.pi * (0.3 + 0.25 * tc) * tc)
        u[0] = 0.0
        cols[f"cmd_gimbal_{'xyz'[ax]}_rad"] = u
    df = pd.DataFrame({"time_s": t, **cols, "cmd_throttle": 0.0})
    return df


def thrust_bench_commands(duration_s: float = 20.0, seed: int = 0) -> pd.DataFrame:
    """Throttle steps between 0.3 and 1 (held 1-1.5 s), then a slow ramp up and down."""
    rng = np.random.default_rng(seed + 2000)
    t = np.round(np.arange(0.0, duration_s, 0.02), 9)
    u = np.full_like(t, 0.5)
    step_end = duration_s * 0.7
    edges = [0.5]
    while edges[-1] < step_end:
        edges.append(edges[-1] + rng.uniform(1.0, 1.5))
    levels = rng.uniform(0.3, 1.0, len(edges))
    for k in range(len(edges) - 1):
        u[(t >= edges[k]) & (t < edges[k + 1])] = levels[k]
    tr = t >= step_end
    x = (t[tr] - step_end) / (duration_s - step_end)
    u[tr] = 0.4 + 0.55 * (1 - np.abs(2 * x - 1))
    return pd.DataFrame({"time_s": t, "cmd_gimbal_x_rad": 0.0, "cmd_gimbal_y_rad": 0.0, "cmd_gimbal_z_rad": 0.0,
                         "cmd_throttle": u})


FAST_WAYPOINTS = [(0.0, [0, 0, 0]), (1.0, [0, -1, -3]), (5.0, [0, 0, -3]), (8.0, [5, 0, -3]),
                  (12.0, [5, 0, -3]), (15.0, [0, 4, -3]), (19.0, [0, 4, -3]), (22.0, [0, 0, -3]),
                  (40.0, [0, 0, -3]), (50.0, [0, 0, 0])]


# Hops near the ground (the CG starts 0.4 m above the feet: -0.3 m puts the feet 0.3 m up).
LOW_WAYPOINTS = [(0.0, [0, 0, 0]), (1.0, [0, 0, -0.3]), (5.0, [0, 0, -0.3]), (7.0, [0, 0, -1.5]),
                 (10.0, [0, 0, -1.5]), (12.0, [0, 0, -0.5]), (40.0, [0, 0, -0.5])]
# A hover at 2 m (for gimbal excitation: the servo reaction, compliance and backlash stand out).
HOVER_WAYPOINTS = [(0.0, [0, 0, 0]), (1.5, [0, 0, -2.0]), (60.0, [0, 0, -2.0])]
PROFILES = {"fast": FAST_WAYPOINTS, "low": LOW_WAYPOINTS, "hover": HOVER_WAYPOINTS}
EXCITATION_START_S = 3.0  # the gimbal multisine starts once the vehicle hovers


def flight_scenario(profile: str = "paper", cg_bounds=(0.0, 0.0, 0.0)) -> dict:
    """The scenario a synthetic flight flies: paper (Table 3), fast (lateral moves), low (near the ground)."""
    sc = base_scenario()
    sc["disturbances"]["cg_offset_bounds_m"] = [float(c) for c in cg_bounds]
    if profile in PROFILES:
        sc["reference"]["waypoints"] = [{"t_s": t, "position_ned_m": p} for t, p in PROFILES[profile]]
    elif profile != "paper":
        raise ValueError(f"flight profile must be one of paper, {', '.join(PROFILES)}, got {profile!r}")
    return sc


def _vehicle_doc(vehicle) -> dict:
    from vtvl.files import default_path, read_json_source
    _, _, doc = read_json_source(vehicle if vehicle is not None else default_path("vehicle"), "vehicle")
    return copy.deepcopy(doc)


def synth_frame(kind: str, hidden: dict, seed: int = 0, vehicle=None, duration_s: float | None = None,
                controller: str = "I", estimator: str = "truth", profile: str = "paper",
                wind: bool = False, post=None, excite_rad=None) -> tuple[pd.DataFrame, dict]:
    """(samples in the kind's columns, sidecar extras) of a synthetic log."""
    import vtvl
    doc = _vehicle_doc(vehicle)
    truth_doc = copy.deepcopy(doc)
    if hidden:
        truth_doc.setdefault("effects", {}).update(copy.deepcopy(hidden))
    extra = {}
    if kind in ("gimbal_bench", "thrust_bench"):
        dur = float(duration_s or 20.0)
        cmds = gimbal_bench_commands(dur, seed) if kind == "gimbal_bench" else thrust_bench_commands(dur, seed)
        ke = float(truth_doc.get("effects", {}).get("throttle_dynamics", {}).get("ke", doc["engines"]["throttle"]["ke"]))
        init = {"throttle_state": throttle_state_of(float(cmds["cmd_throttle"].iloc[0]), ke)}
        run = vtvl.run_plant(vehicle=truth_doc, scenario=base_scenario(init), commands=cmds, plant="ideal",
                             seed=seed, duration_s=dur, wind=False, sensor_noise=True, flat_earth=True,
                             flat_earth_gravity_m_s2=100.0, ground=True)
        df = run.sensors
    elif kind == "flight":
        sc = flight_scenario(profile)
        if duration_s:
            sc["duration_s"] = float(duration_s)
        # The profile flown as the paper flies it (paper_compat: engines on, no ground contact model,
        # so the leg switches read 0 throughout and the comparison window starts by the altimeter):
        # a flight log's comparison window is lift-off to first contact anyway. The plant's landing
        # surface is drawn per seed within the scenario's bound of the pad's height; once clear of the
        # pad the altimeter and the ground effect see it (vtvl.validation.height finds it).
        opts = {}
        if excite_rad is not None:  # a gimbal multisine on the commands (closed_loop.hpp), from EXCITATION_START_S
            opts = {"gimbal_excitation_rad": np.asarray(excite_rad, float),
                    "gimbal_excitation_start_s": EXCITATION_START_S}
        run = vtvl.simulate(controller, seeds=[seed], vehicle=truth_doc, scenario_file=sc, estimator=estimator,
                            keep_sensors=True, wind=wind, landing_mode="paper_compat", **opts)
        df = run.sensor_logs[seed]
        extra["initial_state"] = {k: v for k, v in sc["initial_state"].items() if k != "quaternion_note"}
        extra["metrics"] = {k: run.runs[0]["metrics"][k] for k in ("stable", "landing_error_xy_m", "max_tilt_deg")}
    else:
        raise ValueError(f"kind must be gimbal_bench, thrust_bench or flight, got {kind!r}")
    cols = [c for c in REQUIRED[kind] + OPTIONAL[kind] if c in df.columns]
    df = df[cols].copy()
    if post is not None:
        df = post(df)
    return df, extra


def synth_log(kind: str, out: str | Path, hidden: dict | None = None, seed: int = 0, vehicle=None,
              duration_s: float | None = None, controller: str = "I", estimator: str = "truth",
              profile: str = "paper", wind: bool = False, fmt: str = "csv", post=None,
              excite_rad=None) -> tuple[Path, Path]:
    """Write OUT.csv (or .parquet) + OUT.json: a log of `kind` with the `hidden` effects in the plant."""
    from vtvl.files import default_path
    hidden = hidden or {}
    df, extra = synth_frame(kind, hidden, seed, vehicle, duration_s, controller, estimator, profile, wind, post,
                            excite_rad)
    vref = Path(vehicle) if isinstance(vehicle, (str, Path)) else (vehicle if vehicle is not None else default_path("vehicle"))
    desc = (f"synthetic {kind} log from the vtvl high-fidelity plant, seed {seed}"
            + (f", controller {controller}" if kind == "flight" else "")
            + (f", gimbal excitation {list(excite_rad)} rad" if kind == "flight" and excite_rad is not None else "")
            + (f"; hidden effects: {json.dumps(hidden)}" if hidden else "; no hidden effect"))
    init = extra.pop("initial_state", None)
    meta = {"synthetic": {"hidden_effects": hidden, "seed": seed, **extra}}
    return write_log(out, kind, df, vref, desc, init, fmt, meta)
