"""Independent log generator: flights and bench runs of the contract's comparison model with hidden effects.

Written apart from vtvl/ and core/ (see model.py for what was read); numpy + scipy.integrate.solve_ivp. A flight
stands on the ground with the engines running, takes off under a truth-state PD+I controller (50 Hz), hovers with
gimbal sweeps and throttle steps added to the commands (so actuator effects stand above the noise), optionally moves
fast sideways or hovers near the ground, descends and lands; the log runs to just after touchdown. While on the
ground the body is held (the ground's forces are not modelled: the contract leaves those samples out). Sensors:
white noise from the vehicle file, discrete sigma = density * sqrt(rate) for the IMU, explicit seeds.

Writes NAME.json + NAME.csv in the format of measured-data.md (vehicle: a copy of the comparison vehicle file beside
the log, no effects listed).

    python tests/independent/gen.py OUTDIR [CASE ...]     # the cases of cases.py (all if none named)
"""
import json
import math
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import model as mdl  # noqa: E402

VEHICLE_FILE = Path(__file__).resolve().parents[2] / "jobs" / "paper" / "vehicle.json"
DT_IMU = 0.005          # 200 Hz, the vehicle file's imu_rate_hz
CMD_EVERY = 4           # commands at 50 Hz
GIMBAL_COLS = ["cmd_gimbal_x_rad", "cmd_gimbal_y_rad", "cmd_gimbal_z_rad"]
ENC_COLS = ["meas_gimbal_x_rad", "meas_gimbal_y_rad", "meas_gimbal_z_rad"]

# state layout of the flight integration
IQ, IW, IP, IV, IF, IM, IPL, IG, IGD, IT, ITD, IXI, IXID, IFUEL = 0, 4, 7, 10, 13, 17, 20, 23, 26, 29, 32, 35, 36, 37
NX = 38


class Actuators:
    """Command filter -> servo motor (rate limit) -> backlash -> eq. 10 gimbal servo -> mount flex; eqs. 4-5 throttle.

    The order of the gimbal chain: measured-data.md names the rate limit "the servo motor cannot turn faster than
    this" and the backlash "play between servo motor and gimbal"; the eq. 10 second-order servo is the gimbal's
    response to the gimbal side of the play (docs/validation.md states the chain so). This generator first put the
    eq. 10 servo before the play (its output the "motor"); that reading disagreed with the project's on every
    backlash and rate-limit log, bench and flight alike, and the contract's text did not decide between them (see
    the #16 closing note). Without the rate limit the motor is the filtered command itself; with it, the motor
    follows the filtered command, never faster than the limit, and catches up with the time constant
    MOTOR_CATCH_UP_S (docs/validation.md states 1 ms; this generator first used 2 ms, which the roll gyro sees).
    """

    MOTOR_CATCH_UP_S = 0.001

    def __init__(self, veh, effects):
        self.veh, self.eff = veh, effects
        self.servo = veh.servo
        if "servo_dynamics" in effects:
            s = effects["servo_dynamics"]
            self.servo = [(2 * math.pi * s["natural_freq_hz"], s["damping_ratio"])] * 3
        self.kc, self.ke = veh.kc, veh.ke
        if "throttle_dynamics" in effects:
            self.kc, self.ke = effects["throttle_dynamics"]["kc"], effects["throttle_dynamics"]["ke"]
        self.hw = np.array(effects["gimbal_backlash"]["half_width_rad"], float) if "gimbal_backlash" in effects \
            else None
        self.rate = effects["gimbal_rate_limit"]["rate_rad_s"] if "gimbal_rate_limit" in effects else None
        self.flex = None
        if "mount_compliance" in effects:
            c = effects["mount_compliance"]
            self.flex = (2 * math.pi * c["natural_freq_hz"], c["damping_ratio"])
        self.delay = effects["throttle_delay"]["delay_s"] if "throttle_delay" in effects else 0.0

    def gimbal_rates(self, filt, filt_dot, m, pl, g, gd, th, thd):
        """Derivatives of motor, play output, gimbal angle and rate, thrust-axis angle and rate (all 3-vectors)."""
        if self.rate is None:
            m_dot = filt_dot.copy()
        else:
            m_dot = np.clip(filt_dot + (filt - m) / self.MOTOR_CATCH_UP_S, -self.rate, self.rate)
        if self.hw is not None:
            pl_dot = np.zeros(3)
            for i in range(3):
                gap = m[i] - pl[i]
                if (gap >= self.hw[i] and m_dot[i] > 0) or (gap <= -self.hw[i] and m_dot[i] < 0):
                    pl_dot[i] = m_dot[i]
        else:
            pl_dot = m_dot
        gdd = np.array([w * w * (pl[i] - g[i]) - 2 * z * w * gd[i] for i, (w, z) in enumerate(self.servo)])
        if self.flex is not None:
            w, z = self.flex
            th_dot, thd_dot = thd.copy(), w * w * (g - th) - 2 * z * w * thd
        else:
            th_dot, thd_dot = gd.copy(), gdd
        return m_dot, pl_dot, gd.copy(), gdd, th_dot, thd_dot

    def throttle_rates(self, sig_u, xi, xid):
        return xid, self.kc * (sig_u - mdl.effective_throttle(self.ke, xi)) - self.kc * xid

    def project(self, x, im, ipl, ig=None, it=None):
        """Hold the play exactly after a step (the ODE keeps it only to its tolerance); without the flex the thrust
        axis is the gimbal (angles and rates at ig, it: 6 entries each)."""
        if self.hw is not None:
            x[ipl:ipl + 3] = np.clip(x[ipl:ipl + 3], x[im:im + 3] - self.hw, x[im:im + 3] + self.hw)
        else:
            x[ipl:ipl + 3] = x[im:im + 3]
        if self.flex is None and ig is not None:
            x[it:it + 3], x[it + 3:it + 6] = x[ig:ig + 3], x[ig + 3:ig + 6]


class Flight:
    """Rigid body + actuators + effects (library and generator-only extras) of one flight."""

    def __init__(self, veh, effects, extra):
        self.veh, self.eff, self.extra = veh, effects, extra or {}
        self.act = Actuators(veh, effects)
        self.site = veh.site
        self.cg_off = np.array(effects["cg_offset"]["offset_m"], float) if "cg_offset" in effects else np.zeros(3)
        self.mis = effects["thrust_misalignment"]["angle_rad"] if "thrust_misalignment" in effects else (0.0, 0.0)
        self.cda = np.array(effects["aero_drag"]["cda_body_m2"], float) if "aero_drag" in effects else veh.cda
        self.rts = effects["servo_reaction_torque"]["inertia_scale"] if "servo_reaction_torque" in effects else None
        self.j_scale = np.array(self.extra["inertia_error"]["scale"], float) if "inertia_error" in self.extra \
            else None
        self.ground_d = None  # NED down coordinate of the ground (set at the start)

    def mass(self, fuel):
        m, cg, j = self.veh.mass_properties(max(fuel, 0.0))
        if self.j_scale is not None:
            j = j * np.sqrt(np.outer(self.j_scale, self.j_scale))
        return m, cg + self.cg_off, j

    def origin_height(self, x, r_bn, cg):
        return self.ground_d - (x[IP + 2] - (r_bn @ cg)[2])

    def feet_height(self, x, r_bn, cg):
        d = x[IP + 2] + (r_bn @ (self.veh.feet - cg).T)[2]
        return float(self.ground_d - d.max())

    def loads(self, t, x, sigma):
        """Body force, moment about the true CG, thrust per engine, for the state x."""
        q = x[IQ:IQ + 4]
        r_bn = mdl.quat_to_dcm(q)
        m, cg, j = self.mass(x[IFUEL])
        h = self.origin_height(x, r_bn, cg)
        t_each = mdl.thrust_each(self.veh, sigma, self.eff, h, t, self.extra)
        f, mom = mdl.thrust_force_moment(self.veh, t_each, x[IT:IT + 3], cg, self.mis)
        rho = mdl.isa_density(self.veh.site_alt + h)
        fd, md = mdl.drag_force_moment(self.cda, self.veh.cp, cg, rho, r_bn.T @ x[IV:IV + 3])
        f, mom = f + fd, mom + md
        if "roll_swirl_torque" in self.extra:
            mom = mom + np.array([self.extra["roll_swirl_torque"]["torque_per_N_m"] * t_each * self.veh.n_eng, 0, 0])
        return f, mom, t_each, m, cg, j, r_bn

    def rhs(self, t, x, u, t_start, f_start, held):
        """u: the 4 commands (held) over this sub-interval; the command filter is solved exactly from f_start."""
        a = self.act
        dx = np.zeros(NX)
        filt = u + (f_start - u) * math.exp(-(t - t_start) / self.veh.tau_cmd)
        filt_dot = (u - filt) / self.veh.tau_cmd
        g, gd = x[IG:IG + 3], x[IGD:IGD + 3]
        m_dot, pl_dot, g_dot, gdd, th_dot, thd_dot = a.gimbal_rates(
            filt[:3], filt_dot[:3], x[IM:IM + 3], x[IPL:IPL + 3], g, gd, x[IT:IT + 3], x[ITD:ITD + 3])
        dx[IM:IM + 3], dx[IPL:IPL + 3], dx[IG:IG + 3], dx[IGD:IGD + 3] = m_dot, pl_dot, g_dot, gdd
        dx[IT:IT + 3], dx[ITD:ITD + 3] = th_dot, thd_dot
        sig_u = min(max(filt[3], 0.0), 1.0)
        dx[IXI], dx[IXID] = a.throttle_rates(sig_u, x[IXI], x[IXID])
        sigma = mdl.effective_throttle(a.ke, x[IXI])
        f, mom, t_each, m, cg, j, r_bn = self.loads(t, x, sigma)
        dx[IFUEL] = -self.veh.n_eng * (self.veh.idle_flow + self.veh.flow_per_n * t_each) if x[IFUEL] > 0 else 0.0
        if held:
            return dx
        w = x[IW:IW + 3]
        if self.rts is not None:
            mom = mom + mdl.reaction_torque(self.veh, self.rts, g, gd, gdd, w)
        dx[IW:IW + 3] = mdl.rigid_body_rates(j, mom, w)
        dx[IQ:IQ + 4] = mdl.quaternion_rates(x[IQ:IQ + 4], w, r_bn, self.site)
        dx[IP:IP + 3] = x[IV:IV + 3]
        dx[IV:IV + 3] = mdl.translational_rates(m, r_bn, f, x[IV:IV + 3], self.site)
        return dx


def smooth_step(t, t0, t1):
    if t <= t0:
        return 0.0, 0.0
    if t >= t1:
        return 1.0, 0.0
    s = (t - t0) / (t1 - t0)
    return 0.5 - 0.5 * math.cos(math.pi * s), 0.5 * math.pi * math.sin(math.pi * s) / (t1 - t0)


class Profile:
    """Reference height and north position over time: take-off, hover (optionally low), fast moves, landing."""

    def __init__(self, p):
        self.p = p
        self.t_up = p.get("t_takeoff", 0.6)
        self.h = p.get("hover_height_m", 1.5)
        self.low = p.get("low_hover")  # (height, duration) near the ground before the climb
        # the descent starts so that the reference reaches the ground landing_margin_s before the log ends
        self.t_hover_end = p["duration_s"] - self.h / p.get("descent_m_s", 0.4) - p.get("landing_margin_s", 1.0)

    def ref(self, t):
        p = self.p
        t0 = self.t_up
        if self.low:
            h_low, dur = self.low
            s1, ds1 = smooth_step(t, t0, t0 + 1.5)
            s2, ds2 = smooth_step(t, t0 + 1.5 + dur, t0 + 3.5 + dur)
            h, dh = h_low * s1 + (self.h - h_low) * s2, h_low * ds1 + (self.h - h_low) * ds2
        else:
            s, ds = smooth_step(t, t0, t0 + 2.5)
            h, dh = self.h * s, self.h * ds
        if t > self.t_hover_end:
            rate = p.get("descent_m_s", 0.4)
            h, dh = max(self.h - rate * (t - self.t_hover_end), p.get("ref_floor_m", -0.3)), -rate
        pos, vel = np.zeros(2), np.zeros(2)
        for move in p.get("moves", []):  # (t_start, t_end, distance[, axis: 0 north (default), 1 east])
            ta, tb, dist = move[:3]
            axis = move[3] if len(move) > 3 else 0
            s, ds = smooth_step(t, ta, tb)
            pos[axis], vel[axis] = pos[axis] + dist * s, vel[axis] + dist * ds
        return np.array([pos[0], pos[1], -h]), np.array([vel[0], vel[1], -dh])

    def excitation(self, t):
        """Gimbal sweeps (multi-sine per axis) and throttle steps added to the controller's commands."""
        p = self.p
        ta, tb = p.get("excite_window", (4.0, self.t_hover_end - 0.5))
        g, thr = np.zeros(3), 0.0
        if ta <= t <= tb:
            amp = p.get("excite_gimbal_deg", 1.5)
            ramp = min(1.0, (t - ta) / 0.5, (tb - t) / 0.5)
            for axis, freqs, scale in ((0, (1.1, 2.9, 4.7), 0.5), (1, (0.7, 1.9, 3.7, 5.3), 1.0),
                                       (2, (0.9, 2.3, 4.1, 6.1), 1.0)):
                for k, f in enumerate(freqs):
                    g[axis] += math.radians(amp * scale) / len(freqs) ** 0.5 * math.sin(2 * math.pi * f * (t - ta)
                                                                                        + 1.3 * k + axis)
            step = p.get("excite_throttle", 0.04)
            thr = step * (1 if int((t - ta) / 1.5) % 2 == 0 else -1) * ramp
            g *= ramp
        return g, thr


class Controller:
    """Truth-state PD+I position and attitude control of the nominal vehicle; gimbal from the moment map."""

    def __init__(self, veh):
        self.veh = veh
        self.m, self.cg, self.j = veh.mass_properties(veh.fuel0)
        b = np.zeros((3, 3))
        eps = 1e-6
        for i in range(3):
            dp, dm = np.zeros(3), np.zeros(3)
            dp[i], dm[i] = eps, -eps
            b[:, i] = (mdl.thrust_force_moment(veh, 1.0, dp, self.cg)[1]
                       - mdl.thrust_force_moment(veh, 1.0, dm, self.cg)[1]) / (2 * eps)
        self.b_unit = b
        self.int_p = np.zeros(3)
        self.int_a = np.zeros(3)
        self.kp_a, self.kd_a, self.ki_a = np.array([49.0, 25.0, 25.0]), np.array([11.2, 8.0, 8.0]), \
            np.array([20.0, 8.0, 8.0])
        self.kp_p, self.kd_p, self.ki_p = 1.2, 1.8, 0.3
        self.sigma = 0.8

    def __call__(self, x, p_ref, v_ref, dt, airborne, site):
        q = x[IQ:IQ + 4]
        r_bn = mdl.quat_to_dcm(q)
        e_p = p_ref - x[IP:IP + 3]
        if airborne:
            self.int_p = np.clip(self.int_p + e_p * dt, -2.0, 2.0)
        a_des = self.kp_p * e_p + self.kd_p * (v_ref - x[IV:IV + 3]) + self.ki_p * self.int_p
        a_des[:2] = np.clip(a_des[:2], -1.0, 1.0)
        f_des = self.m * (a_des - site["gravity_ned"])
        bx = f_des / np.linalg.norm(f_des)
        up = np.array([0.0, 0.0, -1.0])
        tilt = math.acos(min(1.0, bx @ up))
        if tilt > math.radians(8):
            ax = np.cross(up, bx)
            ax /= np.linalg.norm(ax)
            bx = mdl.quat_to_dcm(mdl.quat_from_rotvec(ax * math.radians(8))) @ up
        y = np.array([0.0, 1.0, 0.0]) - bx[1] * bx
        y /= np.linalg.norm(y)
        r_des = np.column_stack([bx, y, np.cross(bx, y)])
        r_e = r_bn.T @ r_des
        e_a = 0.5 * np.array([r_e[2, 1] - r_e[1, 2], r_e[0, 2] - r_e[2, 0], r_e[1, 0] - r_e[0, 1]])
        w_rel = x[IW:IW + 3] - r_bn.T @ site["omega_earth_ned"]
        if airborne:
            self.int_a = np.clip(self.int_a + e_a * dt, -0.05, 0.05)
        alpha = self.kp_a * e_a - self.kd_a * w_rel + self.ki_a * self.int_a
        thrust = max(f_des @ (r_bn @ mdl.E_X), 0.0)
        sigma = min(max(thrust / (self.veh.n_eng * self.veh.t_max_each), 0.3), 1.0)
        t_each = max(mdl.effective_throttle(self.veh.ke, x[IXI]), 0.3) * self.veh.t_max_each
        gimbal = np.linalg.solve(self.b_unit * t_each, self.j @ alpha) if airborne else np.zeros(3)
        return gimbal, sigma


def _noise(rng, sigma, shape):
    return sigma * rng.standard_normal(shape)


def _contact_switch(t, contact, debounce):
    """The leg switch: a change is reported once it has held for the debounce time."""
    out = np.empty_like(contact)
    rep, cand, since = contact[0], contact[0], t[0]
    for k, (tk, c) in enumerate(zip(t, contact)):
        if c != cand:
            cand, since = c, tk
        if cand != rep and tk - since >= debounce - 1e-12:
            rep = cand
        out[k] = rep
    return out


def simulate_flight(case, veh):
    """Integrate one flight. Returns the flight model, the 200 Hz sample times and states, the true contact, the
    command instants and commands, lift-off and touchdown times."""
    prof_p = case["profile"]
    fl = Flight(veh, case.get("effects", {}), case.get("extra", {}))
    ctl = Controller(veh)
    prof = Profile(prof_p)
    a = fl.act
    x = np.zeros(NX)
    q0 = np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0])
    x[IQ:IQ + 4] = q0
    r0 = mdl.quat_to_dcm(q0)
    x[IW:IW + 3] = r0.T @ veh.site["omega_earth_ned"]  # at rest relative to the Earth
    _, cg0, _ = fl.mass(veh.fuel0)
    fl.ground_d = (r0 @ (veh.feet - cg0).T)[2].max()  # the CG at the log's origin, the ground under the feet
    sig0 = prof_p.get("sigma_ground", 0.55)
    x[IF + 3] = sig0
    x[IXI] = mdl.throttle_state_for(a.ke, sig0)
    x[IFUEL] = veh.fuel0
    dt_cmd = CMD_EVERY * DT_IMU
    n_cmd = int(round(prof_p["duration_s"] / dt_cmd))
    cmd = np.zeros((n_cmd, 4))
    ts, xs, contact = [], [], []
    state, t_lift, t_touch = "ground", None, None

    def thr_at(t):
        k = int(math.floor((t - a.delay) / dt_cmd + 1e-9))
        return sig0 if k < 0 else cmd[min(k, n_cmd - 1), 3]

    for i in range(n_cmd):
        t0, t1 = i * dt_cmd, (i + 1) * dt_cmd
        if state == "done":
            cmd[i] = cmd[i - 1]
            for k in range(CMD_EVERY):
                ts.append(t0 + k * DT_IMU)
                xs.append(x.copy())
                contact.append(1)
            if t0 > t_touch + 0.5:
                cmd = cmd[:i + 1]
                break
            continue
        p_ref, v_ref = prof.ref(t0)
        if t0 < prof.t_up:
            g_cmd, s_cmd = np.zeros(3), sig0 + (t0 / prof.t_up) * 0.3
        else:
            g_cmd, s_cmd = ctl(x, p_ref, v_ref, dt_cmd, state == "air", veh.site)
            ex_g, ex_t = prof.excitation(t0)
            g_cmd, s_cmd = g_cmd + ex_g, s_cmd + ex_t
        cmd[i, :3] = np.clip(g_cmd, -veh.cmd_limits, veh.cmd_limits)
        cmd[i, 3] = min(max(s_cmd, 0.0), 1.0)
        cuts = {t0, t1}
        if a.delay:
            cuts |= {j * dt_cmd + a.delay for j in range(i - int(a.delay / dt_cmd) - 1, i + 1)
                     if t0 < j * dt_cmd + a.delay < t1}
        cuts = [c for c in sorted(cuts) if c == t0 or c - t0 > 1e-9 and t1 - c > 1e-9 or c == t1]
        samples = [t0 + k * DT_IMU for k in range(CMD_EVERY)]
        held = state == "ground"
        for ta, tb in zip(cuts[:-1], cuts[1:]):
            # each sample in exactly one sub-interval, also when a cut falls on a sample instant
            grid = [s for s in samples if ta - 1e-9 <= s < tb - 1e-9]
            te = [max(s, ta) for s in grid]
            u_sub = np.array([*cmd[i, :3], thr_at(0.5 * (ta + tb))])
            f_start = x[IF:IF + 4].copy()
            sol = solve_ivp(fl.rhs, (ta, tb), x, method="RK45", rtol=1e-7, atol=1e-9, max_step=5e-3,
                            t_eval=te + [tb], args=(u_sub, ta, f_start, held))
            if not sol.success:
                raise RuntimeError(f"{case['name']}: integration failed at t={ta}: {sol.message}")
            for k, s in enumerate(grid):
                ts.append(s)
                xs.append(sol.y[:, k].copy())
                contact.append(1 if held else 0)
            x = sol.y[:, -1].copy()
            x[IF:IF + 4] = u_sub + (f_start - u_sub) * math.exp(-(tb - ta) / veh.tau_cmd)
        a.project(x, IM, IPL, IG, IT)
        x[IQ:IQ + 4] /= np.linalg.norm(x[IQ:IQ + 4])
        if state == "ground":
            sigma = mdl.effective_throttle(a.ke, x[IXI])
            f, _, _, m, _, _, r_bn = fl.loads(t1, x, sigma)
            if -(r_bn @ f)[2] > m * veh.site["gravity_ned"][2]:
                state, t_lift = "air", t1
        else:
            m, cg, _ = fl.mass(x[IFUEL])
            r_bn = mdl.quat_to_dcm(x[IQ:IQ + 4])
            tilt = math.degrees(math.acos(min(1.0, -(r_bn @ mdl.E_X)[2])))
            if tilt > 30:
                raise RuntimeError(f"{case['name']}: the flight tipped over ({tilt:.0f} deg at t={t1:.2f})")
            if fl.feet_height(x, r_bn, cg) <= 0.0 and t1 > t_lift + 1.0:
                state, t_touch = "done", t1
                x[IV:IV + 3] = 0.0  # held by the ground from here (outside the compared window)
                x[IW:IW + 3] = r_bn.T @ veh.site["omega_earth_ned"]
    steps = np.diff(ts)
    if len(ts) and not np.allclose(steps, DT_IMU, rtol=0, atol=1e-9):
        raise RuntimeError(f"{case['name']}: the sample grid has a gap or a repeat (steps {steps.min()}..{steps.max()} s)")
    if t_touch is None:
        m, cg, _ = fl.mass(x[IFUEL])
        hf = fl.feet_height(x, mdl.quat_to_dcm(x[IQ:IQ + 4]), cg)
        raise RuntimeError(f"{case['name']}: no touchdown within {prof_p['duration_s']} s (feet {hf:.3f} m above "
                           f"the ground, descending at {x[IV + 2]:.3f} m/s, throttle command {cmd[-1, 3]:.3f})")
    return fl, np.array(ts), np.array(xs), np.array(contact), cmd, t_lift, t_touch


def _fmt(v):
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else repr(float(v))


def _write_csv(path, columns, data):
    """data: dict column -> array with NaN where not sampled."""
    n = len(data["time_s"])
    with open(path, "w") as f:
        f.write(",".join(columns) + "\n")
        for k in range(n):
            f.write(",".join("" if math.isnan(data[c][k]) else f"{data[c][k]:.10g}" for c in columns) + "\n")


def _every(n, step):
    m = np.zeros(n, bool)
    m[::step] = True
    return m


def flight_log(case, veh, rng):
    fl, t, xs, contact, cmd, t_lift, t_touch = simulate_flight(case, veh)
    s = veh.sensors
    n = len(t)
    nan = np.full(n, np.nan)
    data = {"time_s": t}
    at_cmd = _every(n, CMD_EVERY)
    k_cmd = np.minimum(np.arange(n) // CMD_EVERY, len(cmd) - 1)
    for j, c in enumerate(GIMBAL_COLS + ["cmd_throttle"]):
        data[c] = np.where(at_cmd, cmd[k_cmd, j], np.nan)
    data["cmd_engine_on"] = np.where(at_cmd, 1.0, np.nan)
    eff = case.get("effects", {})
    bias = np.array(eff["gyro_bias"]["bias_rad_s"]) if "gyro_bias" in eff else np.zeros(3)
    fs = s["imu_rate_hz"]
    sg, sa = s["gyro_noise_density_rad_s_sqrt_hz"] * math.sqrt(fs), s["accel_noise_density_m_s2_sqrt_hz"] * math.sqrt(fs)
    gyro = xs[:, IW:IW + 3] + bias + _noise(rng, sg, (n, 3))
    acc = np.zeros((n, 3))
    for k in range(n):
        x = xs[k]
        r_bn = mdl.quat_to_dcm(x[IQ:IQ + 4])
        if contact[k] and (t_lift is None or t[k] < t_lift or t[k] >= t_touch):
            acc[k] = -r_bn.T @ veh.site["gravity_ned"]
        else:
            f, _, _, m, _, _, _ = fl.loads(t[k], x, mdl.effective_throttle(fl.act.ke, x[IXI]))
            acc[k] = f / m
    acc += _noise(rng, sa, (n, 3))
    for j, ax in enumerate("xyz"):
        data[f"gyro_{ax}_rad_s"] = gyro[:, j]
        data[f"accel_{ax}_m_s2"] = acc[:, j]
    enc = xs[:, IG:IG + 3] + _noise(rng, math.radians(s["gimbal_encoder_noise_deg"]), (n, 3))
    for j, c in enumerate(ENC_COLS):
        data[c] = enc[:, j]
    att_every = int(round(fs / s["attitude_rate_hz"]))
    q_meas = np.full((n, 4), np.nan)
    for k in range(0, n, att_every):
        dq = mdl.quat_from_rotvec(_noise(rng, math.radians(s["attitude_noise_deg"]), 3))
        qm = mdl.quat_mul(xs[k, IQ:IQ + 4], dq)
        q_meas[k] = qm / np.linalg.norm(qm)
    for j, c in enumerate(["att_qw", "att_qx", "att_qy", "att_qz"]):
        data[c] = q_meas[:, j]
    pos_every = int(round(fs / s["position_rate_hz"]))
    p0 = xs[0, IP:IP + 3]
    pm, vm = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    pm[::pos_every] = xs[::pos_every, IP:IP + 3] - p0 + _noise(rng, s["position_noise_m"], (len(range(0, n, pos_every)), 3))
    vm[::pos_every] = xs[::pos_every, IV:IV + 3] + _noise(rng, s["velocity_noise_m_s"], (len(range(0, n, pos_every)), 3))
    for j, ax in enumerate("ned"):
        data[f"pos_{ax}_m"] = pm[:, j]
        data[f"vel_{ax}_m_s"] = vm[:, j]
    alt = s["altimeter"]
    alt_every = int(round(fs / alt["rate_hz"]))
    h = nan.copy()
    mount = np.array(alt["position_body_m"], float)
    for k in range(0, n, alt_every):
        x = xs[k]
        r_bn = mdl.quat_to_dcm(x[IQ:IQ + 4])
        _, cg, _ = fl.mass(x[IFUEL])
        h_mount = fl.ground_d - (x[IP + 2] + (r_bn @ (mount - cg))[2])
        c = -(r_bn @ mdl.E_X)[2]
        reading = h_mount / c - mount[0] + _noise(rng, alt["noise_m"], 1)[0]
        if alt["range_min_m"] <= reading <= alt["range_max_m"]:
            h[k] = reading
    data["height_agl_m"] = h
    ls = s["leg_switches"]
    data["leg_contact"] = _contact_switch(t, contact.astype(float), ls["debounce_s"])
    columns = ["time_s"] + GIMBAL_COLS + ["cmd_throttle", "cmd_engine_on"] + ENC_COLS + \
        [f"gyro_{a}_rad_s" for a in "xyz"] + [f"accel_{a}_m_s2" for a in "xyz"] + \
        ["att_qw", "att_qx", "att_qy", "att_qz"] + [f"pos_{a}_m" for a in "ned"] + [f"vel_{a}_m_s" for a in "ned"] + \
        ["height_agl_m", "leg_contact"]
    info = {"t_liftoff_s": t_lift, "t_touchdown_s": t_touch, "duration_s": float(t[-1]),
            "max_height_m": float(-(xs[:, IP + 2] - p0[2]).min()),
            "max_speed_m_s": float(np.linalg.norm(xs[:, IV:IV + 3], axis=1).max())}
    initial = {"position_ned_m": [0.0, 0.0, 0.0], "velocity_ned_m_s": [0.0, 0.0, 0.0],
               "quaternion_body_to_ned": [float(v) for v in xs[0, IQ:IQ + 4]],
               "omega_body_rad_s": [0.0, 0.0, 0.0], "gimbal_rad": [0.0, 0.0, 0.0],
               "throttle_state": float(xs[0, IXI])}
    return columns, data, initial, info


def gimbal_bench_commands(t, p):
    """Steps past the play on each axis in turn, then multi-sine sweeps on all three."""
    u = np.zeros((len(t), 3))
    amp = np.radians(p.get("step_deg", [2.0, 5.0, 5.0]))
    for k, tk in enumerate(t):
        seg = int(tk // 1.0)
        if seg < 12:
            axis = seg // 4
            u[k, axis] = amp[axis] * (1, -1, 0.5, 0)[seg % 4]
        else:
            for axis, freqs in ((0, (0.8, 2.1, 4.3)), (1, (0.6, 1.7, 3.9, 7.1)), (2, (0.7, 2.3, 4.9, 6.7))):
                for j, f in enumerate(freqs):
                    u[k, axis] += amp[axis] / len(freqs) ** 0.5 * math.sin(2 * math.pi * f * (tk - 12) + j)
    return u


def bench_log(case, veh, rng):
    kind = case["kind"]
    eff = case.get("effects", {})
    a = Actuators(veh, eff)
    dur = case["profile"]["duration_s"]
    dt_cmd = CMD_EVERY * DT_IMU
    n_cmd = int(round(dur / dt_cmd))
    t_cmd = np.arange(n_cmd) * dt_cmd
    s = veh.sensors
    if kind == "gimbal_bench":
        u = gimbal_bench_commands(t_cmd, case["profile"])
        x = np.zeros(15)  # filter 3, motor 3, play output 3, gimbal 3, gimbal rate 3

        def rhs(t, x, ui):
            dx = np.zeros(15)
            dx[0:3] = (ui - x[0:3]) / veh.tau_cmd
            m_dot, pl_dot, g_dot, gdd, _, _ = a.gimbal_rates(x[0:3], dx[0:3], x[3:6], x[6:9], x[9:12], x[12:15],
                                                             x[9:12], x[12:15])
            dx[3:6], dx[6:9], dx[9:12], dx[12:15] = m_dot, pl_dot, g_dot, gdd
            return dx
        ts, out = [], []
        for i in range(n_cmd):
            t0 = t_cmd[i]
            te = [t0 + k * DT_IMU for k in range(CMD_EVERY)]
            sol = solve_ivp(rhs, (t0, t0 + dt_cmd), x, rtol=1e-8, atol=1e-10, max_step=2.5e-3,
                            t_eval=te + [t0 + dt_cmd], args=(u[i],))
            ts += te
            out += [sol.y[9:12, k] for k in range(CMD_EVERY)]  # the encoders read the gimbal
            x = sol.y[:, -1].copy()
            a.project(x, 3, 6)
        t = np.array(ts)
        n = len(t)
        data = {"time_s": t}
        at_cmd = _every(n, CMD_EVERY)
        for j, c in enumerate(GIMBAL_COLS):
            data[c] = np.where(at_cmd, u[np.minimum(np.arange(n) // CMD_EVERY, n_cmd - 1), j], np.nan)
        enc = np.array(out) + _noise(rng, math.radians(s["gimbal_encoder_noise_deg"]), (n, 3))
        for j, c in enumerate(ENC_COLS):
            data[c] = enc[:, j]
        return ["time_s"] + GIMBAL_COLS + ENC_COLS, data, None, {"duration_s": float(t[-1])}
    # thrust bench: one engine on a load cell
    levels = case["profile"].get("levels", [0.4, 0.9, 0.6, 1.0, 0.3, 0.75, 0.5, 0.95])
    hold = dur / len(levels)
    u = np.array([levels[min(int(tk // hold), len(levels) - 1)] for tk in t_cmd])
    sig0 = levels[0]
    x = np.array([sig0, mdl.throttle_state_for(a.ke, sig0), 0.0])

    def thr_at(t):
        k = int(math.floor((t - a.delay) / dt_cmd + 1e-9))
        return sig0 if k < 0 else u[min(k, n_cmd - 1)]

    def rhs(t, x):
        f_dot = (thr_at(t) - x[0]) / veh.tau_cmd
        xi_dot, xid_dot = a.throttle_rates(min(max(x[0], 0.0), 1.0), x[1], x[2])
        return [f_dot, xi_dot, xid_dot]
    ts, th = [], []
    for i in range(n_cmd):
        t0, t1 = t_cmd[i], t_cmd[i] + dt_cmd
        cuts = sorted({t0, t1} | {j * dt_cmd + a.delay for j in range(i - int(a.delay / dt_cmd) - 1, i + 1)
                                  if a.delay and t0 < j * dt_cmd + a.delay < t1})
        cuts = [c for c in cuts if c == t0 or c - t0 > 1e-9 and t1 - c > 1e-9 or c == t1]
        for ta, tb in zip(cuts[:-1], cuts[1:]):
            grid = [t0 + k * DT_IMU for k in range(CMD_EVERY) if ta - 1e-9 <= t0 + k * DT_IMU < tb - 1e-9]
            te = [max(s, ta) for s in grid]  # each sample in exactly one sub-interval
            sol = solve_ivp(rhs, (ta, tb), x, rtol=1e-9, atol=1e-11, max_step=2.5e-3, t_eval=te + [tb])
            ts += grid
            th += [mdl.thrust_each(veh, mdl.effective_throttle(a.ke, sol.y[1, k]), eff) for k in range(len(te))]
            x = sol.y[:, -1].copy()
    t = np.array(ts)
    n = len(t)
    at_cmd = _every(n, CMD_EVERY)
    data = {"time_s": t, "cmd_throttle": np.where(at_cmd, u[np.minimum(np.arange(n) // CMD_EVERY, n_cmd - 1)], np.nan),
            "meas_thrust_N": np.array(th) + _noise(rng, s["load_cell_noise_N"], n)}
    return ["time_s", "cmd_throttle", "meas_thrust_N"], data, None, {"duration_s": float(t[-1])}


def write_case(case, outdir, vehicle_file=VEHICLE_FILE):
    """Simulate one case and write OUTDIR/NAME.json + NAME.csv (+ vehicle.json); returns the generation info."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    if not (outdir / "vehicle.json").exists():
        shutil.copyfile(vehicle_file, outdir / "vehicle.json")
    veh = mdl.Vehicle(vehicle_file)
    rng = np.random.default_rng(case["seed"])
    t0 = time.perf_counter()
    if case["kind"] == "flight":
        columns, data, initial, info = flight_log(case, veh, rng)
    else:
        columns, data, initial, info = bench_log(case, veh, rng)
    _write_csv(outdir / f"{case['name']}.csv", columns, data)
    meta = {"schema": "vtvl.measured-log/1", "kind": case["kind"], "vehicle": "vehicle.json",
            "description": f"independent generator (tests/independent/gen.py), case {case['name']}: "
                           f"{case.get('description', '')}"}
    if initial is not None:
        meta["initial_state"] = initial
    (outdir / f"{case['name']}.json").write_text(json.dumps(meta, indent=2) + "\n")
    info["gen_seconds"] = time.perf_counter() - t0
    return info


def main(argv):
    import cases as cs
    if not argv:
        print(__doc__)
        return 2
    out, names = argv[0], argv[1:]
    chosen = [c for c in cs.CASES if not names or c["name"] in names]
    unknown = set(names) - {c["name"] for c in chosen}
    if unknown:
        print(f"unknown case(s): {sorted(unknown)}", file=sys.stderr)
        return 2
    for c in chosen:
        info = write_case(c, out)
        print(f"{c['name']:40s} {info['gen_seconds']:6.1f} s  " +
              " ".join(f"{k}={v:.3g}" for k, v in info.items() if k != "gen_seconds" and v is not None))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
