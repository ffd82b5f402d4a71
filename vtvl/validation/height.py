"""The vehicle's height above the ground under it, from a flight log (what `ground_effect` sees).

The comparison evaluates the model at the measured state; the ground effect makes the thrust
depend on the feet's height, so the height's measurement noise would enter the model's specific
force (2 cm of position noise at 10 Hz is a few accelerometer sigmas in the ground effect's
exponential near the ground). Two pieces:

    smooth_down_position    the down position from the position and velocity fixes and the
                            accelerometer (a Kalman filter with a Rauch-Tung-Striebel pass over
                            the IMU instants): millimetres where the fixes give centimetres
    landing_surface_height  the surface the altimeter sees once the vehicle is clear of the pad,
                            as a height above the take-off ground (a landing surface need not be
                            at the take-off pad's height)
"""
from __future__ import annotations

import numpy as np
import pandas as pd

STANDARD_GRAVITY_M_S2 = 9.80665


def smooth_down_position(t: np.ndarray, a_down: np.ndarray, idx: np.ndarray, p_meas: np.ndarray,
                         v_meas: np.ndarray, sig_p: float, sig_v: float, sig_a: np.ndarray,
                         sig_b_rate: float = 1e-3) -> np.ndarray:
    """Smoothed down position at the instants t (N,) [m].

    a_down (N,): the measured kinematic down acceleration without gravity's constant part
    ((R f)_d, f the accelerometer's specific force); the state (p, v, b) has b the remaining
    constant acceleration (local gravity, a slow accelerometer error) as a random walk of
    sig_b_rate [m/s^2/sqrt(s)]. idx: the IMU instant of each fix; p_meas, v_meas its down position
    and velocity (sig_p, sig_v one-sample sigmas); sig_a (N,): the one-sample sigma of a_down."""
    n = len(t)
    meas = {int(k): (float(p), float(v)) for k, p, v in zip(idx, p_meas, v_meas)}
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    Rm = np.diag([sig_p ** 2, sig_v ** 2])
    k0 = int(idx[0])
    x = np.array([p_meas[0], v_meas[0], STANDARD_GRAVITY_M_S2])
    P = np.diag([sig_p ** 2, sig_v ** 2, 0.05 ** 2])
    xf = np.zeros((n, 3)); Pf = np.zeros((n, 3, 3)); xp = np.zeros((n, 3)); Pp = np.zeros((n, 3, 3))
    Fs = np.zeros((n, 3, 3))
    for k in range(n):
        if k > 0:
            dt = t[k] - t[k - 1]
            a = 0.5 * (a_down[k] + a_down[k - 1])
            F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
            sa = 0.5 * (sig_a[k] + sig_a[k - 1])
            g = np.array([0.5 * dt * dt, dt, 0.0])
            Q = np.outer(g, g) * sa ** 2 * 0.5  # trapezoid of two samples: half the one-sample variance
            Q[2, 2] += sig_b_rate ** 2 * dt
            x = F @ x + g * a
            P = F @ P @ F.T + Q
            Fs[k] = F
        xp[k], Pp[k] = x, P
        if k in meas and k >= k0:
            y = np.array(meas[k]) - H @ x
            S = H @ P @ H.T + Rm
            K = P @ H.T @ np.linalg.inv(S)
            x = x + K @ y
            P = (np.eye(3) - K @ H) @ P
        xf[k], Pf[k] = x, P
    xs = xf.copy()
    for k in range(n - 2, -1, -1):
        C = Pf[k] @ Fs[k + 1].T @ np.linalg.inv(Pp[k + 1])
        xs[k] = xf[k] + C @ (xs[k + 1] - xp[k + 1])
    return xs[:, 0]


def landing_surface_height(d: pd.DataFrame, vehicle: dict, t_imu: np.ndarray, R: np.ndarray,
                           feet_height: np.ndarray, valid: np.ndarray) -> dict | None:
    """The ground the altimeter sees in the comparison window, as a height above the take-off ground.

    The altimeter (`height_agl_m`, measured-data.md) reads the slant range along body -x from its
    mount less the mount's height above the feet's plane. The model's reading over the take-off
    ground follows from the feet's height at the measured state; the median of
    (measured - model) x (the beam's down component) over the window is the height of the surface
    below the vehicle above the take-off pad (robust to the altimeter's noise and to the few samples
    taken over the pad). None without altimeter samples in the window."""
    if "height_agl_m" not in d.columns:
        return None
    alt = vehicle.get("sensors", {}).get("altimeter", {})
    feet = np.asarray(vehicle.get("landing_gear", {}).get("feet_body_m", []), float)
    if "position_body_m" not in alt or feet.ndim != 2 or len(feet) == 0:
        return None
    pa = np.asarray(alt["position_body_m"], float)
    zero = float(pa[0] - feet[:, 0].mean())
    tt = d["time_s"].to_numpy(float)
    ok = d["height_agl_m"].notna().to_numpy()
    ta, hm = tt[ok], d.loc[ok, "height_agl_m"].to_numpy(float)
    # each altimeter sample at its nearest IMU instant
    k = np.clip(np.searchsorted(t_imu, ta), 1, len(t_imu) - 1)
    k = np.where(np.abs(t_imu[k - 1] - ta) < np.abs(t_imu[k] - ta), k - 1, k)
    use = valid[k]
    if use.sum() < 10:
        return None
    k, hm = k[use], hm[use]
    Rk = R[k]
    beam_d = -Rk[:, 2, 0]
    down = beam_d > 0.5  # within 60 deg of vertical
    if down.sum() < 10:
        return None
    k, hm, Rk, beam_d = k[down], hm[down], Rk[down], beam_d[down]
    # the model's take-off ground below the altimeter: feet height + the lowest foot's depth below the mount
    foot_rel = np.einsum("nij,kj->nki", Rk, feet - pa)[:, :, 2].max(axis=1)
    reading = (feet_height[k] + foot_rel) / beam_d - zero
    h_ls = float(-np.median((hm - reading) * beam_d))
    return {"height_m": h_ls, "samples": int(len(k))}
