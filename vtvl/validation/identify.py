"""The paper's section 4.1 identification tools.

Thrust-stand step response (eqs. 4-5):

    xi'' = kc (sigma_u - sigma) - kc xi',   sigma = (e^(ke xi) - 1) / (e^ke - 1),   T = sigma T_max

`identify_throttle` fits kc and ke (bounded NLopt, from a coarse grid) to the
load-cell thrust of one engine under the logged throttle command, the engine
starting at rest at the first command. The simulation here is our own RK4 of
the two equations (independent of the plant), on a 2 ms grid.

Bifilar torsional pendulum: a body hung on two parallel wires of length L,
spacing d (so each wire is d/2 from the axis), twisted by a small angle.
Each wire carries m g / 2 and leans by (d/2) theta / L, so the restoring
torque is m g (d/2)^2 theta / L and

    J = m g (d/2)^2 / (L omega^2) = m g d^2 / (16 pi^2 f^2 L).

`pendulum_frequency` finds the dominant frequency of the motion signal: the
FFT peak (Hann window, zero padding), refined by parabolic interpolation of
the log magnitude and then by a least-squares sine fit around it. A
motion-energy signal (pooled optical-flow magnitude, as in the paper)
oscillates at twice the swing frequency: `signal="energy"` halves it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

G0 = 9.80665


def simulate_throttle(t: np.ndarray, u: np.ndarray, kc: float, ke: float, t_max_N: float,
                      dt: float = 2e-3, sigma0: float | None = None) -> np.ndarray:
    """Thrust of one engine at the instants `t` under the zero-order-held command `u` (eqs. 4-6)."""
    t = np.asarray(t, float)
    u = np.clip(np.asarray(u, float), 0, 1)
    grid = np.arange(t[0] if t[0] < 0 else 0.0, t[-1] + dt, dt)
    ug = u[np.clip(np.searchsorted(t, grid + 1e-12, side="right") - 1, 0, len(u) - 1)]
    from vtvl import _core
    sigma = _core.effective_throttle  # eq. 5 (vtvl/throttle_map.hpp)
    s0 = float(u[0] if sigma0 is None else sigma0)
    xi = _core.throttle_state_for(ke, s0)
    xd = 0.0

    def acc(x, v, uu):
        return kc * (uu - sigma(ke, x)) - kc * v

    out = np.empty(len(grid))
    for i, uu in enumerate(ug):
        out[i] = sigma(ke, xi)
        k1x, k1v = xd, acc(xi, xd, uu)
        k2x, k2v = xd + 0.5 * dt * k1v, acc(xi + 0.5 * dt * k1x, xd + 0.5 * dt * k1v, uu)
        k3x, k3v = xd + 0.5 * dt * k2v, acc(xi + 0.5 * dt * k2x, xd + 0.5 * dt * k2v, uu)
        k4x, k4v = xd + dt * k3v, acc(xi + dt * k3x, xd + dt * k3v, uu)
        xi += dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        xd += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return np.interp(t, grid, out) * t_max_N


@dataclass
class ThrottleFit:
    kc: float
    ke: float
    t_max_N: float
    rms_N: float
    samples: int

    def as_dict(self):
        return {"kc": self.kc, "ke": self.ke, "t_max_N": self.t_max_N, "residual_rms_N": self.rms_N,
                "samples": self.samples, "model": "xi'' = kc (sigma_u - sigma) - kc xi'; "
                "sigma = (e^(ke xi) - 1)/(e^ke - 1); T = sigma T_max (eqs. 4-6)"}


def identify_throttle(t, u, thrust_N, t_max_N: float, fit_t_max: bool = False) -> ThrottleFit:
    """Fit kc, ke (and T_max if asked) to a thrust-stand step response."""
    import nlopt
    t = np.asarray(t, float)
    thrust = np.asarray(thrust_N, float)
    ok = np.isfinite(thrust)
    # decimate to <= 2000 samples for speed (the response is smooth)
    stride = max(1, int(ok.sum() // 2000))
    idx = np.flatnonzero(ok)[::stride]
    # command: zero-order hold of every row (commands may be sampled where thrust is not)
    def sse(p):
        kc, ke = math.exp(p[0]), p[1]
        tm = p[2] if fit_t_max else t_max_N
        pred = simulate_throttle(t, u, kc, ke, tm)[idx]
        return float(np.sum((thrust[idx] - pred) ** 2))
    grid = [(math.log(kc), ke) for kc in (5, 10, 20, 40, 80) for ke in (1, 3, 5, 7, 9)]
    fg = [sse(list(g) + ([t_max_N] if fit_t_max else [])) for g in grid]
    x0 = list(grid[int(np.argmin(fg))]) + ([t_max_N] if fit_t_max else [])
    n = len(x0)
    opt = nlopt.opt(nlopt.LN_BOBYQA, n)
    lo = [math.log(0.5), 0.2] + ([0.5 * t_max_N] if fit_t_max else [])
    hi = [math.log(500.0), 15.0] + ([1.5 * t_max_N] if fit_t_max else [])
    opt.set_lower_bounds(lo)
    opt.set_upper_bounds(hi)
    opt.set_min_objective(lambda x, g: sse(x))
    opt.set_xtol_rel(1e-7)
    opt.set_maxeval(300)
    x = opt.optimize(x0)
    tm = x[2] if fit_t_max else t_max_N
    rms = math.sqrt(opt.last_optimum_value() / len(idx))
    return ThrottleFit(float(math.exp(x[0])), float(x[1]), float(tm), rms, int(len(idx)))


def identify_throttle_log(path, t_max_N: float | None = None, fit_t_max: bool = False) -> ThrottleFit:
    """From a thrust_bench log (with sidecar) or a plain CSV with time_s, cmd_throttle, meas_thrust_N."""
    from pathlib import Path
    from vtvl.validation.logs import read_log
    p = Path(path)
    sidecar = (p.with_suffix(".json") if p.suffix in (".csv", ".parquet") else p.with_name(p.name + ".json"))
    if sidecar.exists():
        log = read_log(p)
        d = log.data
        if t_max_N is None:
            t_max_N = float(log.vehicle["engines"]["thrust_max_each_N"])
    else:
        d = pd.read_csv(p)
        for c in ("time_s", "cmd_throttle", "meas_thrust_N"):
            if c not in d.columns:
                raise ValueError(f"{p}: column {c}: missing (a thrust-stand series needs time_s, cmd_throttle, "
                                 "meas_thrust_N)")
        if t_max_N is None:
            raise ValueError(f"{p}: no sidecar: give the maximum thrust per engine (--tmax)")
    u = d["cmd_throttle"].ffill().bfill().to_numpy(float)
    return identify_throttle(d["time_s"].to_numpy(float), u, d["meas_thrust_N"].to_numpy(float), t_max_N, fit_t_max)


# --- bifilar pendulum --------------------------------------------------------------------------

def pendulum_frequency(t, y, signal: str = "angle", f_min_hz: float = 0.05) -> dict:
    """Dominant frequency [Hz] of a pendulum's motion signal (FFT peak, parabolic, sine fit)."""
    from scipy.optimize import minimize_scalar
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    dt = float(np.median(np.diff(t)))
    # resample to a uniform grid (video frames may jitter)
    tu = np.arange(t[0], t[-1], dt)
    yu = np.interp(tu, t, y)
    yu = yu - yu.mean()
    n = len(yu)
    nfft = 1 << int(math.ceil(math.log2(n * 8)))
    spec = np.abs(np.fft.rfft(yu * np.hanning(n), nfft))
    freqs = np.fft.rfftfreq(nfft, dt)
    band = freqs >= f_min_hz
    k = int(np.flatnonzero(band)[np.argmax(spec[band])])
    f_fft = float(freqs[k])
    if 0 < k < len(spec) - 1:
        a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
        delta = 0.5 * (a - c) / (a - 2 * b + c)
        f_par = float(freqs[k] + delta * (freqs[1] - freqs[0]))
    else:
        f_par = f_fft
    # local sine fit with a slow exponential decay: amplitude and phase linear, frequency searched
    tt = tu - tu[0]
    env = np.abs(yu)
    decay = 0.0
    if n > 20:
        half = n // 2
        e1, e2 = env[:half].mean(), env[half:].mean()
        if e1 > 0 and e2 > 0:
            decay = max(0.0, math.log(e1 / e2) / (tt[-1] / 2))
    def rss(f):
        w = np.exp(-decay * tt)
        A = np.stack([w * np.sin(2 * np.pi * f * tt), w * np.cos(2 * np.pi * f * tt), np.ones_like(tt)], 1)
        coef, *_ = np.linalg.lstsq(A, yu, rcond=None)
        r = yu - A @ coef
        return float(r @ r)
    df = freqs[1] - freqs[0]
    sol = minimize_scalar(rss, bounds=(f_par - 2 * df, f_par + 2 * df), method="bounded",
                          options={"xatol": 1e-9})
    f = float(sol.x)
    factor = 0.5 if signal == "energy" else 1.0
    return {"frequency_hz": f * factor, "fft_peak_hz": f_fft * factor, "parabolic_hz": f_par * factor,
            "signal": signal, "samples": int(n), "sample_rate_hz": 1.0 / dt}


def bifilar_inertia(mass_kg: float, spacing_m: float, length_m: float, frequency_hz: float, g: float = G0) -> float:
    """J = m g d^2 / (16 pi^2 f^2 L) (d = wire spacing, L = wire length)."""
    return mass_kg * g * spacing_m ** 2 / (16 * math.pi ** 2 * frequency_hz ** 2 * length_m)


def bifilar_frequency(mass_kg: float, spacing_m: float, length_m: float, inertia_kgm2: float, g: float = G0) -> float:
    """The inverse: the swing frequency [Hz] of a body of inertia J."""
    return math.sqrt(mass_kg * g * spacing_m ** 2 / (16 * math.pi ** 2 * inertia_kgm2 * length_m))


def identify_pendulum(path, mass_kg: float, length_m: float, spacing_m: float, column: str | None = None,
                      signal: str = "angle", g: float = G0) -> dict:
    """From a CSV series (time_s + one signal column, the first other column unless named)."""
    d = pd.read_csv(path)
    if "time_s" not in d.columns:
        raise ValueError(f"{path}: column time_s: missing")
    col = column or next((c for c in d.columns if c != "time_s"), None)
    if col is None or col not in d.columns:
        raise ValueError(f"{path}: column {column or '(signal)'}: missing")
    fr = pendulum_frequency(d["time_s"].to_numpy(float), d[col].to_numpy(float), signal)
    J = bifilar_inertia(mass_kg, spacing_m, length_m, fr["frequency_hz"], g)
    return {**fr, "column": col, "inertia_kgm2": J, "mass_kg": mass_kg, "length_m": length_m,
            "spacing_m": spacing_m, "g_m_s2": g, "formula": "J = m g d^2 / (16 pi^2 f^2 L)"}
