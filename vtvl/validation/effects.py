"""The candidate library: one parametrised change to the model per effect of
measured-data.md, with bounds, the log kinds that can show it, how it is
fitted (bounded NLopt, or a grid where the cost is not smooth) and how a fit
is scored against a known value (the table "Which log shows which effect").
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Param:
    """One named parameter (scalar or vector) of an effect."""
    name: str        # parameter name of measured-data.md
    size: int        # 1 = scalar, else a list of this length
    lower: tuple     # bounds per element
    upper: tuple
    initial: tuple   # first guess per element
    log_scale: bool = False  # search in log space (rates, frequencies)


@dataclass(frozen=True)
class Candidate:
    """One effect the workflow can name."""
    name: str
    params: tuple            # Param...
    kinds: tuple             # log kinds that show it
    method: str = "nlopt"    # "nlopt" | "grid" (non-smooth costs: backlash width, delay)
    scored: tuple = ()       # (param, element indices) scored in tests
    tolerance: str = ""      # how the fit is judged
    separable_axes: bool = False  # grid per gimbal axis (axes decoupled)
    description: str = ""

    @property
    def n_free(self) -> int:
        return sum(p.size for p in self.params)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.concatenate([np.asarray(p.lower, float) for p in self.params])
        hi = np.concatenate([np.asarray(p.upper, float) for p in self.params])
        return lo, hi

    def initial(self) -> np.ndarray:
        return np.concatenate([np.asarray(p.initial, float) for p in self.params])

    def log_mask(self) -> np.ndarray:
        return np.concatenate([np.full(p.size, p.log_scale) for p in self.params])

    def to_effect(self, theta) -> dict:
        """The `effects` entry {param: value} of a flat parameter vector."""
        theta = np.asarray(theta, float)
        out, k = {}, 0
        for p in self.params:
            v = theta[k:k + p.size]
            out[p.name] = float(v[0]) if p.size == 1 else [float(x) for x in v]
            k += p.size
        return out

    def from_effect(self, effect: dict) -> np.ndarray:
        vals = []
        for p in self.params:
            v = effect[p.name]
            vals.extend([v] if p.size == 1 else list(v))
        return np.asarray(vals, float)


def _p(name, size, lo, hi, init, log=False):
    rep = (lambda v: tuple(v) if isinstance(v, (list, tuple)) else (v,) * size)
    return Param(name, size, rep(lo), rep(hi), rep(init), log)


LIBRARY: dict[str, Candidate] = {c.name: c for c in [
    Candidate("gimbal_backlash", (_p("half_width_rad", 3, 0.0, 0.06, 0.01),), ("gimbal_bench", "flight"),
              method="grid", scored=(("half_width_rad", (0, 1, 2)),), tolerance="20 % of the largest half-width",
              separable_axes=True, description="play between servo motor and gimbal, per axis"),
    Candidate("mount_compliance", (_p("natural_freq_hz", 1, 2.0, 40.0, 10.0, True),
                                   _p("damping_ratio", 1, 0.03, 1.5, 0.3, True)), ("flight",),
              scored=(("natural_freq_hz", (0,)), ("damping_ratio", (0,))), tolerance="20 %",
              description="the thrust axis lags the gimbal angle through a second-order flex"),
    Candidate("gimbal_rate_limit", (_p("rate_rad_s", 1, 0.05, 4.0, 1.0, True),), ("gimbal_bench", "flight"),
              method="grid", scored=(("rate_rad_s", (0,)),), tolerance="20 %",
              description="the servo motor cannot turn faster than this"),
    Candidate("servo_dynamics", (_p("natural_freq_hz", 1, 1.0, 40.0, 10.0, True),
                                 _p("damping_ratio", 1, 0.1, 2.0, 0.7, True)), ("gimbal_bench", "flight"),
              scored=(("natural_freq_hz", (0,)), ("damping_ratio", (0,))), tolerance="20 %",
              description="the gimbal servo's true bandwidth differs from the model"),
    Candidate("throttle_delay", (_p("delay_s", 1, 0.0, 0.5, 0.05),), ("thrust_bench", "flight"),
              method="grid", scored=(("delay_s", (0,)),), tolerance="20 %",
              description="a pure transport delay between throttle command and engine"),
    Candidate("throttle_dynamics", (_p("kc", 1, 2.0, 100.0, 20.0, True), _p("ke", 1, 0.5, 10.0, 5.0)),
              ("thrust_bench", "flight"), scored=(("kc", (0,)), ("ke", (0,))), tolerance="20 %",
              description="the spool-up constants of eqs. 4-5 differ from the model"),
    Candidate("thrust_scale", (_p("scale", 1, 0.5, 1.5, 1.0),), ("thrust_bench", "flight"),
              scored=(("scale", (0,)),), tolerance="20 % of its distance from 1",
              description="the engines give this fraction of the modelled thrust"),
    Candidate("aero_drag", (_p("cda_body_m2", 3, 0.0, 1.5, (0.014, 0.12, 0.12)),), ("flight",),
              scored=(("cda_body_m2", (1, 2)),), tolerance="20 % of the largest (y and z)",
              description="body drag per axis, from air-relative velocity"),
    Candidate("cg_offset", (_p("offset_m", 3, -0.05, 0.05, 0.0),), ("flight",),
              scored=(("offset_m", (1, 2)),), tolerance="20 % of the largest (y and z)",
              description="the centre of gravity is displaced from the model's"),
    Candidate("gyro_bias", (_p("bias_rad_s", 3, -0.05, 0.05, 0.0),), ("flight",),
              scored=(("bias_rad_s", (0, 1, 2)),), tolerance="20 % of the largest",
              description="constant gyro bias"),
    Candidate("ground_effect", (_p("gain", 1, 0.0, 2.0, 0.2), _p("height_scale_m", 1, 0.02, 3.0, 0.3, True)),
              ("flight",), scored=(("gain", (0,)), ("height_scale_m", (0,))), tolerance="30 %",
              description="thrust rises near the ground: T (1 + gain exp(-h / height_scale))"),
    Candidate("thrust_misalignment", (_p("angle_rad", 2, -0.1, 0.1, 0.0),), ("flight",),
              scored=(("angle_rad", (0, 1)),), tolerance="20 % of the largest",
              description="the thrust axis is tilted about body y and z at zero gimbal"),
    Candidate("servo_reaction_torque", (_p("inertia_scale", 1, 0.0, 5.0, 1.0),), ("flight",),
              scored=(("inertia_scale", (0,)),), tolerance="20 %",
              description="the body feels the reaction of the gimbal assembly's angular momentum"),
]}

# Candidates whose parameters change the actuator chains the plant replays
# (the others act on the rigid-body equations and are evaluated in Python).
ACTUATOR_EFFECTS = {"gimbal_backlash", "mount_compliance", "gimbal_rate_limit", "servo_dynamics",
                    "throttle_delay", "throttle_dynamics"}


def candidates_for(kind: str) -> list[Candidate]:
    """The candidates a log kind can show: measured-data.md's table, and in a flight also the servo's rate limit and
    bandwidth and the spool-up constants (a flight log carries the gimbal encoders and the accelerations that show
    them; the table names only the bench where each is best seen). The CG offset's bounds are those of a plausible
    loading error, +-5 cm on every axis: along x a CG shift scales every gimbal moment arm, as an inertia error
    does, and a wider bound would let it absorb a disagreement the library cannot name."""
    return [c for c in LIBRARY.values() if kind in c.kinds]


def within_tolerance(name: str, fitted: dict, true: dict) -> tuple[bool, str]:
    """Whether a fitted effect is within the table's tolerance of the true one."""
    c = LIBRARY[name]
    msgs, ok = [], True
    for pname, idx in c.scored:
        f = np.atleast_1d(np.asarray(fitted[pname], float))[list(idx)]
        t = np.atleast_1d(np.asarray(true[pname], float))[list(idx)]
        if name == "thrust_scale":
            tol = 0.2 * abs(t[0] - 1.0)
            err = np.abs(f - t)
        elif name in ("gimbal_backlash", "aero_drag", "cg_offset", "gyro_bias", "thrust_misalignment"):
            tol = 0.2 * np.max(np.abs(t))
            err = np.abs(f - t)
        else:
            frac = 0.3 if name == "ground_effect" else 0.2
            tol = frac * np.abs(t)
            err = np.abs(f - t)
        good = bool(np.all(err <= tol + 1e-12))
        ok &= good
        msgs.append(f"{pname}{list(idx) if len(idx) > 1 else ''}: fitted {np.round(f, 5).tolist()} "
                    f"true {np.round(t, 5).tolist()} tol {np.round(tol, 5).tolist()}")
    return ok, "; ".join(msgs)
