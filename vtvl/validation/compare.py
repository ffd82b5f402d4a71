"""Where model and log disagree: residuals per channel, the gap metric, "where".

Bench logs are replayed open loop through the model (the log vehicle's
`ideal` plant plus its `effects`, no sensor noise) and compared channel by
channel. A flight is unstable open loop, so it is compared by equation error
at the measured state. All the physics is the core's (one source for a
simulation and a comparison): the actuator chains (command filter, eq. 10
servo, backlash, flex, throttle) are replayed open loop from the logged
commands by `_core.plant_actuator_chain` (they do not depend on the body),
and the specific force and angular acceleration (thrust, drag, servo
reaction torque where the vehicle lists it, the rigid body's
J w_dot = M - w x J w) come from `_core.plant_forces` at the measured states
with the replayed actuators. Then

- `accel_*`: accelerometer minus the model's specific force, sample by sample;
- `gyro_*`: gyro minus the model's angular acceleration integrated over 1 s
  windows, reset at every window (the window's initial rate is its mean);
- `att_*`: attitude measurements minus the gyro integrated over 10 s
  windows from the window's start attitude (shows a gyro bias);
- `meas_gimbal_*` (when the flight log has encoders): as for a gimbal bench.

A flight is compared from lift-off to the first ground contact after it
(`comparison_window`, measured-data.md); the samples outside carry contact
forces no sensor measures. Wind is taken as zero. The measured state's down
position comes from the fixes and the accelerometer, and is referred to the
ground the altimeter sees once clear of the pad (vtvl.validation.height): the
ground effect depends on it.
"""
from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from vtvl.validation.effects import ACTUATOR_EFFECTS
from vtvl.validation.height import landing_surface_height, smooth_down_position
from vtvl.validation.logs import ACCEL, ATT, GYRO, MEAS_GIMBAL, MeasuredLog, noise_levels

BLOCK_S = 0.5          # fit / held-out blocks alternate every BLOCK_S seconds
GYRO_WINDOW_S = 1.0    # reset of the integrated angular-acceleration residual
ATT_WINDOW_S = 10.0    # reset of the gyro-integrated attitude residual
WHERE_WINDOW_S = 1.0   # time resolution of "where"
LIFTOFF_CLEARANCE_M = 0.05  # measured-data.md: lift-off by the altimeter or the feet's clearance
EARTH_RATE_RAD_S = 7.2921150e-5


def effects_key(effects: dict) -> str:
    return json.dumps(effects, sort_keys=True)


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (body -> NED) of scalar-first quaternions (N, 4)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], -1)


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors of quaternions (N, 4)."""
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    ang = 2 * np.arctan2(s, q[..., 0])
    k = np.where(s > 1e-12, ang / np.maximum(s, 1e-300), 2.0)
    return v * k[..., None]


def quat_exp(r: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(r, axis=-1)
    k = np.where(a > 1e-12, np.sin(a / 2) / np.maximum(a, 1e-300), 0.5)
    return np.concatenate([np.cos(a / 2)[..., None], r * k[..., None]], -1)


# --------------------------------------------------------------------------------------------
# The actuator replay through the plant
# --------------------------------------------------------------------------------------------

def base_scenario(initial_state: dict | None = None) -> dict:
    from vtvl.files import default_path, read_json_source
    _, _, doc = read_json_source(default_path("scenario"), "scenario")
    doc = copy.deepcopy(doc)
    if initial_state:
        doc["initial_state"].update({k: v for k, v in initial_state.items()})
    return doc


def throttle_state_of(sigma: float, ke: float) -> float:
    """xi with sigma = (e^(ke xi) - 1) / (e^ke - 1) (eq. 5), sigma within [0, 1] (the core's, vtvl/throttle_map.hpp)."""
    from vtvl import _core
    return float(_core.throttle_state_for(float(ke), float(sigma)))


def replay_actuators(vehicle: dict, effects: dict, commands: pd.DataFrame, duration_s: float,
                     sigma0: float, gimbal0=(0.0, 0.0, 0.0), truth_dt_s: float = 0.005) -> pd.DataFrame:
    """The plant's actuator chains under the commands, open loop, the body held on the ground.

    The gimbal servo, backlash, flex and the throttle do not depend on the
    body's motion, so the body flies free (flat Earth, no ground contact: the
    fastest integration) and only the actuator states are used.
    `sigma0` is the initial (steady) throttle ratio; the throttle state starts
    at its eq. 5 value with the ke in force.
    """
    import vtvl
    ke = float(effects.get("throttle_dynamics", {}).get("ke", vehicle["engines"]["throttle"]["ke"]))
    init = {"gimbal_rad": [float(g) for g in gimbal0], "throttle_state": throttle_state_of(sigma0, ke),
            "velocity_ned_m_s": [0, 0, 0], "omega_body_rad_s": [0, 0, 0], "position_ned_m": [0, 0, 0]}
    eff = {k: v for k, v in effects.items() if k in ACTUATOR_EFFECTS or k == "thrust_scale"}
    doc = copy.deepcopy(vehicle)
    doc["effects"] = eff
    if not eff:
        doc.pop("effects")
    run = vtvl.run_plant(vehicle=doc, scenario=base_scenario(init), commands=commands, plant="ideal",
                         seed=0, duration_s=duration_s, truth_dt_s=truth_dt_s, wind=False, sensor_noise=False,
                         flat_earth=True, ground=False)
    return run.truth


# --------------------------------------------------------------------------------------------
# Problems: residuals per channel for a set of effects
# --------------------------------------------------------------------------------------------

@dataclass
class Channel:
    name: str
    t: np.ndarray          # sample times [s]
    sigma: float           # noise yardstick of one sample (unit of the channel)
    fit: np.ndarray        # bool: samples the fit uses
    hold: np.ndarray       # bool: held-out samples (gap and ranking)
    unit: str = ""


class Problem:
    """A log with the model it is compared with; `residuals(effects)` per channel."""
    kind: str
    channels: list[Channel]

    def __init__(self, log: MeasuredLog):
        self.log = log
        self.vehicle = log.vehicle
        self.base_effects = dict(log.vehicle.get("effects", {}))
        self.noise = noise_levels(log.vehicle)
        self.cmds = log.commands()
        self.duration = float(log.data["time_s"].iloc[-1]) + 1e-6
        self._cache: dict[str, dict] = {}
        self.evaluations = 0

    def _channel(self, name, t, sigma, unit=""):
        blk = np.floor(t / BLOCK_S).astype(int)
        fit = blk % 2 == 0
        return Channel(name, t, float(sigma), fit, ~fit, unit)

    def residuals(self, effects: dict) -> dict[str, np.ndarray]:
        key = effects_key(effects)
        if key not in self._cache:
            if len(self._cache) > 256:
                self._cache.clear()
            self.evaluations += 1
            self._cache[key] = self._residuals(effects)
        return self._cache[key]

    def _residuals(self, effects):  # pragma: no cover - abstract
        raise NotImplementedError

    def conditions(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Named conditions as (time grid, bool mask) for "where"."""
        return {}


def _interp(t_src, y_src, t):
    return np.interp(t, t_src, y_src)


class BenchProblem(Problem):
    """gimbal_bench: encoders vs the replayed gimbal; thrust_bench: load cell vs one engine's thrust."""

    def __init__(self, log: MeasuredLog):
        super().__init__(log)
        self.kind = log.kind
        d = log.data
        names = MEAS_GIMBAL if log.kind == "gimbal_bench" else ["meas_thrust_N"]
        self.meas = {}
        self.channels = []
        for c in names:
            ok = d[c].notna().to_numpy()
            t = d["time_s"].to_numpy(float)[ok]
            self.meas[c] = d[c].to_numpy(float)[ok]
            self.channels.append(self._channel(c, t, self.noise[c], "rad" if "gimbal" in c else "N"))
        self.n_engines = int(self.vehicle["engines"]["count"])
        if log.kind == "thrust_bench":
            self.cmds[["cmd_gimbal_x_rad", "cmd_gimbal_y_rad", "cmd_gimbal_z_rad"]] = 0.0
        else:
            self.cmds["cmd_throttle"] = 0.0
        self.gimbal0 = self.gimbal_start()  # once: every replay starts there

    def gimbal_start(self) -> list[float]:
        """Where the gimbal (and the chain before it) stands at the start: the first encoder reading of each axis
        on a gimbal bench (a log may start with the gimbal at rest anywhere, the first command a step away from
        it); the first command where the log has no encoders."""
        d = self.log.data
        out = []
        for ax in "xyz":
            enc = d[f"meas_gimbal_{ax}_rad"].dropna() if f"meas_gimbal_{ax}_rad" in d else None
            out.append(float(enc.iloc[0]) if enc is not None and len(enc) else float(self.cmds[f"cmd_gimbal_{ax}_rad"].iloc[0]))
        return out

    def predict(self, effects: dict) -> dict[str, np.ndarray]:
        sigma0 = float(np.clip(self.cmds["cmd_throttle"].iloc[0], 0, 1)) if self.kind == "thrust_bench" else 0.0
        g0 = self.gimbal0
        tr = replay_actuators(self.vehicle, effects, self.cmds, self.duration, sigma0, g0)
        tt = tr["time_s"].to_numpy()
        out = {}
        for ch in self.channels:
            if self.kind == "gimbal_bench":
                src = tr[ch.name.replace("meas_", "")].to_numpy()
            else:
                src = tr["thrust_N"].to_numpy() / self.n_engines
            out[ch.name] = _interp(tt, src, ch.t)
        return out

    def _residuals(self, effects):
        pred = self.predict(effects)
        return {c.name: self.meas[c.name] - pred[c.name] for c in self.channels}

    def conditions(self):
        t = self.cmds["time_s"].to_numpy()
        tg = np.arange(0, self.duration, 0.005)
        out = {}
        if self.kind == "gimbal_bench":
            mask = np.zeros_like(tg, bool)
            for c in ("cmd_gimbal_x_rad", "cmd_gimbal_y_rad", "cmd_gimbal_z_rad"):
                u = np.interp(tg, t, self.cmds[c].to_numpy())
                du = np.sign(np.round(np.diff(u, prepend=u[0]), 12))
                last, rev_t = 0.0, []
                for i in np.flatnonzero(du):
                    if last and du[i] != last:
                        rev_t.append(tg[i])
                    last = du[i]
                for r in rev_t:
                    mask |= (tg >= r) & (tg < r + 0.3)
            out["around command reversals"] = (tg, mask)
        else:
            u = np.interp(tg, t, self.cmds["cmd_throttle"].to_numpy())
            du = np.abs(np.diff(u, prepend=u[0]))
            mask = np.zeros_like(tg, bool)
            for i in np.flatnonzero(du > 0.02):
                mask |= (tg >= tg[i]) & (tg < tg[i] + 0.5)
            out["after throttle steps"] = (tg, mask)
        return out


def comparison_window(d: pd.DataFrame, t_imu: np.ndarray, feet_height: np.ndarray,
                      engine_on_imu: np.ndarray | None, debounce_s: float = 0.0) -> dict:
    """Where a flight log is compared (measured-data.md): from lift-off to the first ground contact after it.

    Lift-off: the first `leg_contact` change from 1 to 0, else the first `height_agl_m` above 5 cm,
    else the first IMU instant with the model's feet (at the measured position and attitude) 5 cm
    clear of the take-off ground. The end: `leg_contact` back to 1; without the contact columns,
    the first sample with the engines off after lift-off (`cmd_engine_on`), and otherwise the feet
    back within 5 cm of the ground. No end found: the log's last IMU sample.

    A leg switch reports a change once it has held for `debounce_s` (the vehicle file's
    `sensors.leg_switches.debounce_s`): the feet touched between one sample and `debounce_s` before
    the switch closed, so the window ends that much (and one sample) earlier, before any sample that
    may carry a contact force.
    """
    tt = d["time_s"].to_numpy(float)
    t0, t_end = None, None
    started = stopped = None
    has = lambda c: c in d.columns and d[c].notna().sum() > 1
    if has("leg_contact"):
        ok = d["leg_contact"].notna().to_numpy()
        tl, lc = tt[ok], d.loc[ok, "leg_contact"].to_numpy(float)
        off = np.flatnonzero((lc[1:] < 0.5) & (lc[:-1] > 0.5))
        if len(off):
            t0, started = float(tl[off[0] + 1]), "leg_contact 1 -> 0"
            back = np.flatnonzero((tl > t0) & (lc > 0.5))
            if len(back):
                t_end, stopped = float(tl[back[0]]), "leg_contact back to 1"
                if debounce_s > 0:
                    dt = float(np.median(np.diff(tl))) if len(tl) > 1 else 0.0
                    t_end = max(t0, t_end - debounce_s - dt)
                    stopped += f", less the switches' {debounce_s:g} s debounce and one sample"
    if t0 is None and has("height_agl_m"):
        ok = d["height_agl_m"].notna().to_numpy()
        th, h = tt[ok], d.loc[ok, "height_agl_m"].to_numpy(float)
        up = np.flatnonzero(h > LIFTOFF_CLEARANCE_M)
        if len(up):
            t0, started = float(th[up[0]]), f"height_agl_m above {LIFTOFF_CLEARANCE_M} m"
            # the legs' springs unload before the feet leave: not before the feet are clear too
            clear = np.flatnonzero(feet_height > LIFTOFF_CLEARANCE_M)
            if len(clear) and t_imu[clear[0]] > t0:
                t0, started = float(t_imu[clear[0]]), started + f" and the feet {LIFTOFF_CLEARANCE_M} m clear"
            if not has("leg_contact"):
                down = np.flatnonzero((th > t0) & (h <= LIFTOFF_CLEARANCE_M))
                if len(down):
                    t_end, stopped = float(th[down[0]]), f"height_agl_m back within {LIFTOFF_CLEARANCE_M} m"
    if t0 is None:
        up = np.flatnonzero(feet_height > LIFTOFF_CLEARANCE_M)
        if not len(up):
            raise ValueError("flight log: the vehicle never leaves the ground (no leg_contact change, no "
                             f"height_agl_m above {LIFTOFF_CLEARANCE_M} m, the feet never {LIFTOFF_CLEARANCE_M} m "
                             "clear at the logged position)")
        t0, started = float(t_imu[up[0]]), f"feet {LIFTOFF_CLEARANCE_M} m clear of the ground (position)"
    contact_cols = has("leg_contact") or has("height_agl_m")
    if t_end is None and not contact_cols:
        if engine_on_imu is not None:
            cut = np.flatnonzero((t_imu > t0) & (engine_on_imu < 0.5))
            if len(cut):
                t_end, stopped = float(t_imu[cut[0]]), "engines off (cmd_engine_on)"
        if t_end is None:
            down = np.flatnonzero((t_imu > t0) & (feet_height <= LIFTOFF_CLEARANCE_M))
            if len(down):
                t_end, stopped = float(t_imu[down[0]]), f"feet back within {LIFTOFF_CLEARANCE_M} m (position)"
    if t_end is None:
        t_end, stopped = float(t_imu[-1]), "end of the log"
    # the samples outside [t0, t_end) are left out (open at the end: the contact sample carries contact forces)
    return {"t_start_s": t0, "t_end_s": float(np.nextafter(t_end, -np.inf)) if stopped != "end of the log" else t_end,
            "started_by": started, "stopped_by": stopped}


class FlightProblem(Problem):
    """Equation error of a flight log at the measured state (see the module doc)."""

    def __init__(self, log: MeasuredLog):
        super().__init__(log)
        import vtvl
        self.kind = "flight"
        d = log.data
        v = vtvl.load_vehicle(self.vehicle)
        self.v = v
        self.fuel0 = float(v.fuel_initial_kg)
        init = log.meta.get("initial_state", {}) or {}
        self.scenario_json = json.dumps(base_scenario({k: v_ for k, v_ in init.items() if k != "quaternion_note"}))
        site = self.vehicle.get("site", {})
        lat = math.radians(float(site.get("latitude_deg", 0.0)))
        self.earth_rate_ned = EARTH_RATE_RAD_S * np.array([math.cos(lat), 0.0, -math.sin(lat)])

        tt = d["time_s"].to_numpy(float)
        imu = d["gyro_x_rad_s"].notna().to_numpy()
        self.t = tt[imu]
        self.gyro = d.loc[imu, GYRO].to_numpy(float)
        self.has_accel = all(c in d.columns for c in ACCEL) and d.loc[imu, ACCEL[0]].notna().all()
        self.accel = d.loc[imu, ACCEL].to_numpy(float) if self.has_accel else None
        # attitude (measured, or the gyro integrated from the initial state)
        q_init = np.asarray(init.get("quaternion_body_to_ned", [math.sqrt(0.5), 0, math.sqrt(0.5), 0]), float)
        self.has_att = all(c in d.columns for c in ATT) and d[ATT[0]].notna().sum() > 10
        if self.has_att:
            ok = d["att_qw"].notna().to_numpy()
            self.att_t = tt[ok]
            qa = d.loc[ok, ATT].to_numpy(float)
            qa /= np.linalg.norm(qa, axis=1, keepdims=True)
            for i in range(1, len(qa)):  # sign continuity
                if np.dot(qa[i], qa[i - 1]) < 0:
                    qa[i] = -qa[i]
            self.att_q = qa
            q_imu = np.stack([np.interp(self.t, self.att_t, qa[:, k]) for k in range(4)], 1)
            self.q = q_imu / np.linalg.norm(q_imu, axis=1, keepdims=True)
        else:
            self.q = self._integrate_gyro(q_init)
        self.R = quat_to_rot(self.q)
        # velocity and position (smoothed by a 3-point mean) at the IMU instants
        pv = d["pos_n_m"].notna().to_numpy()
        tp = tt[pv]
        def smooth(x):
            if len(x) < 3:
                return x
            y = x.copy()
            y[1:-1] = (x[:-2] + x[1:-1] + x[2:]) / 3
            return y
        self.vel = np.stack([np.interp(self.t, tp, smooth(d.loc[pv, c].to_numpy(float))) for c in
                             ("vel_n_m_s", "vel_e_m_s", "vel_d_m_s")], 1)
        self.pos = np.stack([np.interp(self.t, tp, smooth(d.loc[pv, c].to_numpy(float))) for c in
                             ("pos_n_m", "pos_e_m", "pos_d_m")], 1)
        if self.has_accel and len(tp) > 3:
            # the height enters the model (ground effect): the down position from the fixes and the
            # accelerometer (vtvl.validation.height), not the fixes' centimetres of noise
            a_down = np.einsum("nj,nj->n", self.R[:, 2, :], self.accel)
            tilt_s = np.sqrt(np.clip(1.0 - self.R[:, 2, 0] ** 2, 0.0, 1.0))
            sig_a = np.hypot(self.noise[ACCEL[0]], np.linalg.norm(self.accel, axis=1) * self.noise["att_x_rad"] * tilt_s)
            k = np.clip(np.searchsorted(self.t, tp), 1, len(self.t) - 1)
            k = np.where(np.abs(self.t[k - 1] - tp) < np.abs(self.t[k] - tp), k - 1, k)
            self.pos[:, 2] = smooth_down_position(self.t, a_down, k, d.loc[pv, "pos_d_m"].to_numpy(float),
                                                  d.loc[pv, "vel_d_m_s"].to_numpy(float), self.noise["pos_d_m"],
                                                  self.noise["vel_d_m_s"], sig_a)
        # the engine switch (cmd_engine_on, zero-order hold; absent = on) at the commands and the IMU instants
        ct = self.cmds["time_s"].to_numpy(float)
        if "cmd_engine_on" in d.columns and d["cmd_engine_on"].notna().any():
            on = d["cmd_engine_on"].ffill().bfill().to_numpy(float)
            self.engine_on_imu = on[imu]
            # the command table rows: each row's switch is the one in force at its time
            idx = np.clip(np.searchsorted(tt, ct, side="right") - 1, 0, len(tt) - 1)
            self.engine_on_cmd = on[idx]
            self.has_engine = True
        else:
            self.engine_on_imu = np.ones(len(self.t))
            self.engine_on_cmd = None
            self.has_engine = False
        ts = init.get("throttle_state", "hover trim")
        self._init_throttle = ts
        self.gimbal0 = init.get("gimbal_rad", [0.0, 0.0, 0.0])
        # the instants the actuator chains are evaluated at: the IMU's and the encoders'
        self.has_enc = all(c in d.columns for c in MEAS_GIMBAL) and d[MEAS_GIMBAL[0]].notna().sum() > 10
        te_all = tt[d[MEAS_GIMBAL[0]].notna().to_numpy()] if self.has_enc else np.zeros(0)
        self.t_chain = np.union1d(self.t, te_all) if self.has_enc else self.t
        self._imu_in_chain = np.searchsorted(self.t_chain, self.t)
        # feet height above the take-off ground of the model (the core's feet geometry at the measured states)
        self.ground_shift = np.zeros(len(self.t))
        f0 = self._forces(self.base_effects, self._chain(self.base_effects), np.full(len(self.t), self.fuel0))
        self.height = f0["height_m"]
        debounce = float(self.vehicle.get("sensors", {}).get("leg_switches", {}).get("debounce_s", 0.0))
        self.window = comparison_window(d, self.t, self.height, self.engine_on_imu if self.has_engine else None,
                                        debounce)
        self.valid = (self.t >= self.window["t_start_s"]) & (self.t <= self.window["t_end_s"])
        # the ground under the vehicle once it is clear of the pad: the altimeter's (ground_effect's height)
        self.landing_surface = landing_surface_height(d, self.vehicle, self.t, self.R, self.height, self.valid)
        if self.landing_surface is not None:
            h_ls = self.landing_surface["height_m"]
            clear = np.flatnonzero(self.valid & (self.height > max(0.0, h_ls) + LIFTOFF_CLEARANCE_M))
            if len(clear):
                self.ground_shift[clear[0]:] = h_ls
                self.window["landing_surface_height_m"] = h_ls

        self.channels = []
        if self.has_accel:
            for c in ACCEL:
                self.channels.append(self._channel(c, self.t[self.valid], self.noise[c], "m/s^2"))
        self.win_gyro = self._windows(GYRO_WINDOW_S)
        for c in GYRO:
            self.channels.append(self._channel(c, self.t[self.win_gyro >= 0], self.noise[c], "rad/s"))
        if self.has_att:
            self._prepare_attitude()
            for k, a in enumerate("xyz"):
                self.channels.append(self._channel(f"att_{a}_rad", self.att_res_t, self.noise[f"att_{a}_rad"], "rad"))
        self.enc = {}
        if self.has_enc:
            w0, w1 = self.window["t_start_s"], self.window["t_end_s"]
            for c in MEAS_GIMBAL:
                ok = d[c].notna().to_numpy() & (tt >= w0) & (tt <= w1)
                self.enc[c] = (tt[ok], d.loc[ok, c].to_numpy(float))
                self.channels.append(self._channel(c, tt[ok], self.noise[c], "rad"))

    # -- preparation -----------------------------------------------------------------------
    def _windows(self, w: float) -> np.ndarray:
        """Window index per IMU sample (-1 = not used): windows of w seconds inside valid stretches."""
        idx = np.full(len(self.t), -1)
        k = 0
        i = 0
        n = len(self.t)
        while i < n:
            if not self.valid[i]:
                i += 1
                continue
            j = i
            while j < n and self.valid[j] and self.t[j] - self.t[i] < w - 1e-9:
                j += 1
            if j - i >= 10:
                idx[i:j] = k
                k += 1
            i = j
        return idx

    def _rel_rate(self, gyro, q):
        R = quat_to_rot(q)
        return gyro - np.einsum("nji,j->ni", R, self.earth_rate_ned)

    def _integrate_gyro(self, q0):
        q = np.empty((len(self.t), 4))
        q[0] = q0
        for i in range(1, len(self.t)):
            dt = self.t[i] - self.t[i - 1]
            R = quat_to_rot(q[i - 1][None])[0]
            w = 0.5 * (self.gyro[i] + self.gyro[i - 1]) - R.T @ self.earth_rate_ned
            q[i] = quat_mul(q[i - 1], quat_exp(w * dt))
            q[i] /= np.linalg.norm(q[i])
        return q

    def _prepare_attitude(self):
        """Gyro-propagated attitude per 10 s window; e_w and B(t) of the bias correction."""
        t = self.t
        w_rel = self._rel_rate(self.gyro, self.q)
        win = np.floor((t - t[0]) / ATT_WINDOW_S).astype(int)
        # propagation Phi (body(t) -> body(t0)) per window, and B = int R_Phi dtau
        phi = np.empty((len(t), 4))
        B = np.zeros((len(t), 3, 3))
        Rp = np.empty((len(t), 3, 3))
        for i in range(len(t)):
            if i == 0 or win[i] != win[i - 1]:
                phi[i] = (1, 0, 0, 0)
                Rp[i] = np.eye(3)
                B[i] = 0
                continue
            dt = t[i] - t[i - 1]
            phi[i] = quat_mul(phi[i - 1], quat_exp(0.5 * (w_rel[i] + w_rel[i - 1]) * dt))
            Rp[i] = quat_to_rot(phi[i][None])[0]
            B[i] = B[i - 1] + 0.5 * (Rp[i] + Rp[i - 1]) * dt
        # attitude samples: nearest IMU instant (they coincide for the plant's rates)
        j = np.clip(np.searchsorted(t, self.att_t), 0, len(t) - 1)
        jm = np.clip(j - 1, 0, len(t) - 1)
        j = np.where(np.abs(t[jm] - self.att_t) < np.abs(t[j] - self.att_t), jm, j)
        ok = np.abs(t[j] - self.att_t) < 0.003
        j, qa = j[ok], self.att_q[ok]
        # the window's start attitude: the measured one at the window's first IMU sample
        start = np.array([np.flatnonzero(win == w)[0] for w in win[j]])
        q0 = self.q[start]
        q_prop = quat_mul(q0, phi[j])
        conj = q_prop * np.array([1, -1, -1, -1])
        e = quat_log(quat_mul(conj, qa))
        self.att_e_w = np.einsum("nij,nj->ni", Rp[j], e)
        self.att_B = B[j]
        self.att_win = win[j]
        self.att_res_t = self.att_t[ok]

    # -- the model: the core's actuator chains and forces (one source of physics) -------------
    def _sigma0(self, effects):
        if isinstance(self._init_throttle, (int, float)):
            ke = float(effects.get("throttle_dynamics", {}).get("ke", self.vehicle["engines"]["throttle"]["ke"]))
            from vtvl import _core
            return float(_core.effective_throttle(ke, float(self._init_throttle)))  # eq. 5
        # The hover trim of the model as logged (the candidates' scale is left out: the time
        # before lift-off is outside the residuals, and the actuator replay stays cached).
        trim = self.v.hover_trim(self.v.mass_properties(self.v.fuel_initial_kg)["mass_kg"])["throttle_ratio"]
        return float(min(1.0, trim / float(self.base_effects.get("thrust_scale", {}).get("scale", 1.0))))

    def _vehicle_json(self, effects: dict) -> str:
        doc = copy.deepcopy(self.vehicle)
        doc.pop("effects", None)
        if effects:
            doc["effects"] = copy.deepcopy(effects)
        return json.dumps(doc)

    def _chain(self, effects):
        """The actuator blocks (plant_actuator_columns) at self.t_chain under the logged commands."""
        from vtvl import _core
        eff = {k: v for k, v in effects.items() if k in ACTUATOR_EFFECTS}
        sigma0 = self._sigma0(effects)
        key = "chain:" + effects_key(eff) + f":{sigma0:.12g}"
        if key not in self._cache:
            c = self.cmds
            u = np.ascontiguousarray(c[["cmd_gimbal_x_rad", "cmd_gimbal_y_rad", "cmd_gimbal_z_rad",
                                        "cmd_throttle"]].to_numpy(float))
            on = None if self.engine_on_cmd is None else np.ascontiguousarray(self.engine_on_cmd, float)
            self._cache[key] = _core.plant_actuator_chain(
                self._vehicle_json(eff), "ideal", np.ascontiguousarray(c["time_s"].to_numpy(float)), u,
                np.ascontiguousarray(self.t_chain), sigma0, np.asarray(self.gimbal0, float), {}, on)
        return self._cache[key]

    def _forces(self, effects, chain, fuel):
        """_core.plant_forces at the measured states (attitude, inertial rate = gyro - bias, position,
        velocity) with the replayed actuators and `fuel`."""
        from vtvl import _core
        L = _core.plant_state_layout
        n = len(self.t)
        x = np.zeros((n, L["n"]))
        x[:, L["q"]:L["q"] + 4] = self.q
        bias = np.asarray(effects.get("gyro_bias", {}).get("bias_rad_s", [0.0, 0.0, 0.0]), float)
        x[:, L["omega_i"]:L["omega_i"] + 3] = self.gyro - bias
        x[:, L["dr"]:L["dr"] + 3] = self.pos
        # referred to the ground under the vehicle (the core's feet height is above the take-off ground)
        x[:, L["dr"] + 2] += self.ground_shift
        x[:, L["v"]:L["v"] + 3] = self.vel
        x[:, L["cmd"]:L["fuel"]] = chain[self._imu_in_chain]
        x[:, L["fuel"]] = fuel
        return _core.plant_forces(self._vehicle_json(effects), self.scenario_json, "ideal", x, None,
                                  np.ascontiguousarray(self.engine_on_imu, float),
                                  {"ground": False, "wind": False, "sensor_noise": False}, "ned")

    def model(self, effects: dict) -> dict:
        """Specific force, angular acceleration (and the servo reaction's h_g) at the IMU instants."""
        chain = self._chain(effects)
        # the fuel burnt since t = 0 under the model's fuel flow (which does not depend on the fuel left)
        f1 = self._forces(effects, chain, np.full(len(self.t), self.fuel0))
        flow = f1["fuel_flow_kg_s"]
        tt = np.concatenate([[0.0], self.t])
        ff = np.concatenate([[flow[0]], flow])
        burnt = np.concatenate([[0.0], np.cumsum(0.5 * (ff[1:] + ff[:-1]) * np.diff(tt))])[1:]
        f = self._forces(effects, chain, np.maximum(self.fuel0 - burnt, 0.0))
        Jinv = np.linalg.inv(f["inertia_kgm2"].reshape(-1, 3, 3))
        h_g = f["servo_reaction_momentum_body_Nms"] if "servo_reaction_torque" in effects else None
        alpha = f["angular_acceleration_body_rad_s2"]
        if h_g is not None:
            # the -J^-1 (dh_g/dt)_body part is integrated exactly (as -J^-1 dh_g) in the gyro residual
            alpha = alpha + np.einsum("nij,nj->ni", Jinv, f["servo_reaction_momentum_rate_body_Nm"])
        bias = np.asarray(effects.get("gyro_bias", {}).get("bias_rad_s", [0.0, 0.0, 0.0]), float)
        return {"specific_force": f["specific_force_body_m_s2"], "alpha": alpha, "Jinv": Jinv, "h_g": h_g,
                "bias": bias, "chain": chain, "height": f["height_m"]}

    def _residuals(self, effects):
        from vtvl import _core
        m = self.model(effects)
        out = {}
        if self.has_accel:
            r = self.accel - m["specific_force"]
            for k, c in enumerate(ACCEL):
                out[c] = r[self.valid, k]
        # integrated angular-acceleration residual per window, reset at every window
        w = self.gyro - m["bias"]
        dt = np.diff(self.t)
        alpha = m["alpha"]
        inc = 0.5 * (alpha[1:] + alpha[:-1]) * dt[:, None]
        Jinv_mid = 0.5 * (m["Jinv"][1:] + m["Jinv"][:-1])
        if m["h_g"] is not None:
            inc -= np.einsum("nij,nj->ni", Jinv_mid, np.diff(m["h_g"], axis=0))
        cum = np.concatenate([np.zeros((1, 3)), np.cumsum(inc, axis=0)])
        used = self.win_gyro >= 0
        res = np.zeros((used.sum(), 3))
        wi = self.win_gyro[used]
        raw = (w - cum)[used]
        for k in range(3):
            means = np.bincount(wi, raw[:, k]) / np.bincount(wi)
            res[:, k] = raw[:, k] - means[wi]
        for k, c in enumerate(GYRO):
            out[c] = res[:, k]
        if self.has_att:
            e = self.att_e_w + np.einsum("nij,j->ni", self.att_B, m["bias"])
            for k, a in enumerate("xyz"):
                means = np.bincount(self.att_win, e[:, k]) / np.maximum(1, np.bincount(self.att_win))
                out[f"att_{a}_rad"] = e[:, k] - means[self.att_win]
        if self.has_enc:
            cols = list(_core.plant_actuator_columns)
            for k, c in enumerate(MEAS_GIMBAL):
                te, ye = self.enc[c]
                j = cols.index(f"gimbal_{'xyz'[k]}_rad")
                out[c] = ye - m["chain"][np.searchsorted(self.t_chain, te), j]
        return out

    def conditions(self):
        t = self.t
        speed = np.linalg.norm(self.vel, axis=1)
        hi = max(0.5, float(np.quantile(speed, 0.8)))
        out = {"near the ground": (t, (self.height < 0.5) & self.valid),
               "at high speed": (t, speed > hi)}
        tc = self.cmds["time_s"].to_numpy()
        mask = np.zeros_like(t, bool)
        for c in ("cmd_gimbal_y_rad", "cmd_gimbal_z_rad"):
            u = np.interp(t, tc, self.cmds[c].to_numpy())
            du = np.diff(u, prepend=u[0])
            s = np.sign(np.where(np.abs(du) > 1e-6, du, 0))
            nz = np.flatnonzero(s)
            for i0, i1 in zip(nz[:-1], nz[1:]):
                if s[i0] != s[i1]:
                    mask |= (t >= t[i1]) & (t < t[i1] + 0.3)
        out["around command reversals"] = (t, mask)
        u = np.interp(t, tc, self.cmds["cmd_throttle"].to_numpy())
        du = np.abs(np.diff(u, prepend=u[0]))
        m2 = np.zeros_like(t, bool)
        for i in np.flatnonzero(du > 0.05):
            m2 |= (t >= t[i]) & (t < t[i] + 0.5)
        out["after throttle steps"] = (t, m2)
        return out


def make_problem(log: MeasuredLog) -> Problem:
    return FlightProblem(log) if log.kind == "flight" else BenchProblem(log)


# --------------------------------------------------------------------------------------------
# The gap and its significance
# --------------------------------------------------------------------------------------------

GAP_METRIC = ("noise-normalised excess RMS on held-out samples: sqrt(max(0, mean((r/sigma)^2) - 1)), "
              "sigma = the vehicle file's sensor noise; 0 = agrees within the noise; value = mean over channels")


def chi2_per_channel(problem: Problem, res: dict, which: str = "hold") -> dict[str, tuple[float, int]]:
    out = {}
    for ch in problem.channels:
        m = getattr(ch, which)
        r = res[ch.name][m] / ch.sigma
        out[ch.name] = (float(np.sum(r * r)), int(m.sum()))
    return out


def gap(problem: Problem, res: dict) -> dict:
    """The gap metric (report format) on the held-out samples."""
    per = {}
    for name, (chi2, n) in chi2_per_channel(problem, res).items():
        per[name] = float(math.sqrt(max(0.0, chi2 / max(n, 1) - 1.0)))
    ratios = [chi2 / max(n, 1) for chi2, n in chi2_per_channel(problem, res).values()]
    value = float(math.sqrt(max(0.0, float(np.mean(ratios)) - 1.0))) if ratios else 0.0
    return {"metric": GAP_METRIC, "value": value, "per_channel": per}


EFFECT_SIZE_FLOOR = 0.10   # chi2/N - 1 below this is "within the noise" (systematic RMS < 0.32 sigma)


def significant_channels(problem: Problem, res: dict, alpha: float = 0.01) -> dict[str, float]:
    """Channels whose held-out chi2/N exceeds 1 beyond chance (Bonferroni over channels) and the floor."""
    from scipy.stats import chi2 as chi2_dist
    per = chi2_per_channel(problem, res)
    m = max(1, len(per))
    out = {}
    for name, (c2, n) in per.items():
        if n < 10:
            continue
        crit = chi2_dist.ppf(1 - alpha / m, n) / n - 1.0
        excess = c2 / n - 1.0
        if excess > max(crit, EFFECT_SIZE_FLOOR):
            out[name] = excess
    return out


def where(problem: Problem, res: dict, max_entries: int = 6) -> list[dict]:
    """Channels, time windows and conditions in which the residual concentrates."""
    sig = significant_channels(problem, res)
    entries = []
    conds = problem.conditions()
    for ch in problem.channels:
        if ch.name not in sig:
            continue
        r2 = (res[ch.name] / ch.sigma) ** 2 - 1.0
        total = float(np.sum(np.maximum(r2, 0)))
        if total <= 0:
            continue
        wi = np.floor(ch.t / WHERE_WINDOW_S).astype(int)
        nw = wi.max() + 1
        ex = np.bincount(wi, r2, minlength=nw)
        cnt = np.bincount(wi, minlength=nw)
        per = np.where(cnt > 0, ex / np.maximum(cnt, 1), 0.0)
        thr = max(EFFECT_SIZE_FLOOR * 5, float(np.mean(np.maximum(per[cnt > 0], 0))))
        hot = per > thr
        # merge consecutive hot windows
        spans, k = [], 0
        while k < nw:
            if hot[k]:
                j = k
                while j + 1 < nw and hot[j + 1]:
                    j += 1
                spans.append((k, j))
                k = j + 1
            else:
                k += 1
        if not spans:
            spans = [(int(np.argmax(per)), int(np.argmax(per)))]
        # conditions: where the excess per sample is at least twice that elsewhere
        notes = []
        for cname, (tg, mask) in conds.items():
            inside = np.interp(ch.t, tg, mask.astype(float)) > 0.5
            if inside.sum() < 10 or (~inside).sum() < 10:
                continue
            a, b = float(np.mean(r2[inside])), float(np.mean(r2[~inside]))
            if a > 2 * max(b, 0.05) and a > 1.0:
                share = float(np.sum(np.maximum(r2[inside], 0)) / total)
                notes.append((cname, share, float(np.mean(inside))))
        cond_txt = "; ".join(f"{c}: {100 * s:.0f} % of the excess in {100 * f:.0f} % of the samples"
                             for c, s, f in notes)
        rms = math.sqrt(max(0.0, float(np.mean(r2)) + 1.0))
        spans.sort(key=lambda s: -float(np.sum(ex[s[0]:s[1] + 1])))
        for s0, s1 in spans[:3]:
            share = float(np.sum(np.maximum(ex[s0:s1 + 1], 0)) / total)
            entries.append({
                "channel": ch.name,
                "t_start_s": float(s0 * WHERE_WINDOW_S),
                "t_end_s": float(min((s1 + 1) * WHERE_WINDOW_S, ch.t[-1])),
                "note": (f"residual RMS {rms:.2f} x noise ({ch.sigma:.3g} {ch.unit}) over the channel; "
                         f"{100 * share:.0f} % of its excess in this span"
                         + (f"; concentrates {cond_txt}" if cond_txt else "")),
                "_weight": total * share,
            })
    entries.sort(key=lambda e: -e["_weight"])
    for e in entries:
        e.pop("_weight")
    return entries[:max_entries]
