"""Malformed (and a few well-formed) variants of the shipped input files.

Shared by test_schemas.py (the JSON Schemas must refuse them) and
test_loaders.py (the core loaders must refuse them with vtvl.InputError). Each
variant is a deep copy of a file of jobs/paper/ with one fault, and the key
path of the offending key. This module depends on nothing but the standard
library, so it can describe the contract independently of both checkers.
"""
from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Union

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "jobs" / "paper"

#: kind -> shipped file of that kind
SHIPPED_FILES = {
    "vehicle": PAPER / "vehicle.json",
    "controller": PAPER / "controller.json",
    "scenario": PAPER / "scenario.json",
    "paper-results": PAPER / "results.json",
}
KINDS = tuple(SHIPPED_FILES)
#: kinds the core loads (vtvl.load_<kind>)
LOADER_KINDS = ("vehicle", "controller", "scenario")

KeyPath = tuple  # of str (object keys) and int (array indices)
NAN = float("nan")
INF = float("inf")


@lru_cache(maxsize=None)
def _shipped_text(kind: str) -> str:
    return SHIPPED_FILES[kind].read_text(encoding="utf-8")


def shipped(kind: str) -> dict:
    """A fresh copy of the shipped file of ``kind``."""
    return json.loads(_shipped_text(kind))


def dotted(path: KeyPath) -> str:
    """('engines', 'mounts', 1, 'position_body_m') -> 'engines.mounts[1].position_body_m'."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else part
    return out


def has_nonfinite(value: Any) -> bool:
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, dict):
        return any(has_nonfinite(v) for v in value.values())
    if isinstance(value, list):
        return any(has_nonfinite(v) for v in value)
    return False


def _parent(doc: Any, path: KeyPath) -> Any:
    node = doc
    for part in path[:-1]:
        node = node[part]
    return node


@dataclass(frozen=True)
class Op:
    """One edit of a document at ``path``."""

    path: KeyPath
    apply: Callable[[Any, Any], None]  # (parent container, last key) -> None
    what: str

    def __call__(self, doc: dict) -> None:
        self.apply(_parent(doc, self.path), self.path[-1])


def set_(path: KeyPath, value: Any) -> Op:
    """Set (or add) ``path`` to ``value``."""

    def apply(parent: Any, key: Any) -> None:
        if isinstance(parent, dict) or key < len(parent):
            parent[key] = copy.deepcopy(value)
        else:
            raise IndexError(key)

    return Op(tuple(path), apply, f"set to {value!r}")


def delete(path: KeyPath) -> Op:
    def apply(parent: Any, key: Any) -> None:
        del parent[key]

    return Op(tuple(path), apply, "deleted")


def edit(path: KeyPath, change: Callable[[Any], Any]) -> Op:
    """Replace the value at ``path`` by ``change(value)`` (applied to a copy)."""

    def apply(parent: Any, key: Any) -> None:
        parent[key] = change(copy.deepcopy(parent[key]))

    return Op(tuple(path), apply, "edited")


@dataclass(frozen=True)
class Variant:
    kind: str
    name: str
    ops: tuple  # of Op, applied in order
    path: KeyPath  # the offending key
    also: tuple = ()  # other key paths a checker may name for the same fault
    meaning: str = ""

    @property
    def id(self) -> str:
        return f"{self.kind}-{self.name}"

    @property
    def dotted(self) -> str:
        return dotted(self.path)

    @property
    def dotted_key(self) -> str:
        """The dotted path of the offending key, without a trailing element index:
        what a loader message must contain ('x.cg_body_m' for a bad 'x.cg_body_m[0]')."""
        path = list(self.path)
        while path and isinstance(path[-1], int):
            path.pop()
        return dotted(tuple(path))

    @property
    def acceptable_dotted_keys(self) -> tuple:
        out = [self.dotted_key]
        for p in self.also:
            k = list(p)
            while k and isinstance(k[-1], int):
                k.pop()
            out.append(dotted(tuple(k)))
        return tuple(out)

    def build(self) -> dict:
        doc = shipped(self.kind)
        for op in self.ops:
            op(doc)
        return doc

    @property
    def nonfinite(self) -> bool:
        return has_nonfinite(self.build())

    def __str__(self) -> str:  # pytest shows this in failures
        return f"{self.id} ({self.dotted})"


def variant(kind: str, name: str, *ops: Op, path: Union[KeyPath, None] = None,
            also: tuple = (), meaning: str = "") -> Variant:
    """A variant whose offending key is ``path`` (default: the last op's path)."""
    return Variant(kind, name, tuple(ops), tuple(path if path is not None else ops[-1].path),
                   tuple(tuple(a) for a in also), meaning)


# --------------------------------------------------------------------------
# Effects of docs/measured-data.md, a complete and valid example.
EFFECTS_EXAMPLE = {
    "gimbal_backlash": {"half_width_rad": [0.017, 0.035, 0.035]},
    "mount_compliance": {"natural_freq_hz": 12.0, "damping_ratio": 0.15},
    "gimbal_rate_limit": {"rate_rad_s": 3.5},
    "servo_dynamics": {"natural_freq_hz": 8.0, "damping_ratio": 0.6},
    "throttle_delay": {"delay_s": 0.05},
    "throttle_dynamics": {"kc": 18.0, "ke": 4.5},
    "thrust_scale": {"scale": 0.95},
    "aero_drag": {"cda_body_m2": [0.014, 0.12, 0.12]},
    "cg_offset": {"offset_m": [0.0, 0.005, -0.003]},
    "gyro_bias": {"bias_rad_s": [0.001, -0.0005, 0.0002]},
    "ground_effect": {"gain": 0.1, "height_scale_m": 0.3},
    "thrust_misalignment": {"angle_rad": [0.005, -0.003]},
    "servo_reaction_torque": {"inertia_scale": 1.0},
}

#: effect name -> {parameter: vector length or None for a scalar}, from docs/measured-data.md
EFFECT_PARAMETERS = {
    "gimbal_backlash": {"half_width_rad": 3},
    "mount_compliance": {"natural_freq_hz": None, "damping_ratio": None},
    "gimbal_rate_limit": {"rate_rad_s": None},
    "servo_dynamics": {"natural_freq_hz": None, "damping_ratio": None},
    "throttle_delay": {"delay_s": None},
    "throttle_dynamics": {"kc": None, "ke": None},
    "thrust_scale": {"scale": None},
    "aero_drag": {"cda_body_m2": 3},
    "cg_offset": {"offset_m": 3},
    "gyro_bias": {"bias_rad_s": 3},
    "ground_effect": {"gain": None, "height_scale_m": None},
    "thrust_misalignment": {"angle_rad": 2},
    "servo_reaction_torque": {"inertia_scale": None},
}

PID_GAINS_EXAMPLE = {  # the tuned gains the shipped controller file holds
    "attitude_kp": [16.0, 25.0, 25.0],
    "attitude_ki": [1.0, 2.0, 2.0],
    "attitude_kd": [8.0, 9.0, 9.0],
    "position_kp": [1.2, 1.2, 2.0],
    "position_ki": [0.2, 0.2, 0.4],
    "position_kd": [1.8, 1.8, 2.4],
}

V = "vehicle"
C = "controller"
S = "scenario"
R = "paper-results"

MS = ("mass", "structure")
INERTIA = MS + ("inertia_about_own_cg_kgm2",)
GAINS = ("pid_ff_baseline", "gains")


def _effects(**entries: Any) -> Op:
    return set_(("effects",), entries)


def _with_gains(**changes: Any) -> Op:
    gains = copy.deepcopy(PID_GAINS_EXAMPLE)
    for k, v in changes.items():
        if v is None:
            del gains[k]
        else:
            gains[k] = v
    return set_(GAINS, gains)


def _drop(*keys: str) -> Callable[[dict], dict]:
    def change(d: dict) -> dict:
        for k in keys:
            d.pop(k)
        return d

    return change


# --------------------------------------------------------------------------
# Well-formed variants: the schemas and the loaders must accept them.
VALID_VARIANTS = [
    variant(V, "all-effects", _effects(**EFFECTS_EXAMPLE), meaning="every effect of measured-data.md switched on"),
    variant(V, "empty-effects", _effects(), meaning="an effects object listing none"),
    variant(V, "without-dry-totals",
            edit(("mass",), _drop("dry_kg", "dry_includes_engines", "cg_dry_body_m", "inertia_dry_kgm2")),
            meaning="the measured dry totals are optional"),
    variant(V, "without-mounts", delete(("engines", "mounts")), meaning="engines placed by layout.rule"),
    variant(V, "four-engines-by-layout", set_(("engines", "count"), 4),
            meaning="count differs from the listed mounts: layout.rule applies"),
    variant(V, "two-tanks-sequential", set_(("fuel", "drain"), "sequential"),
            set_(("fuel", "tanks"), [
                {"name": "upper", "position_body_m": [0.5, 0.0, 0.0], "fraction": 0.6},
                {"name": "lower", "position_body_m": [0.3, 0.0, 0.0], "fraction": 0.4}])),
    variant(C, "pid-gains-not-tuned", set_(GAINS, None)),
    variant(C, "rti-solver", set_(("nmpc", "solver", "method"), "rti")),
    variant(C, "ekf-without-effects", set_(("ekf", "process_model_includes"), []),
            set_(("actuator_compensation", "gimbal_backlash_inverse"), False)),
    variant(C, "no-actuator-compensation", delete(("actuator_compensation",))),
    variant(S, "case-ekf-without-effects", set_(("scenarios", "II", "ekf_process_model_includes"), [])),
    variant(S, "numeric-throttle-state", set_(("initial_state", "throttle_state"), 0.8)),
    variant(S, "wind-sections-disabled",
            set_(("wind", "shear", "enabled"), False),
            set_(("wind", "dryden", "enabled"), False),
            set_(("wind", "gust", "enabled"), True)),
    variant(S, "extra-scenario-label",
            set_(("scenarios", "II-naive"), {"plant": "mismatch", "weights": "initial",
                                             "description": "backlash in the NMPC prediction model"})),
    variant(R, "extra-scenario-label",
            set_(("scenarios", "II-naive"), {"landing_error_xy_m": 0.5, "fuel_used_kg": 0.17,
                                             "rms_position_error_m": 2.0})),
]


# --------------------------------------------------------------------------
# Malformed variants: each must be refused, naming `path`.
MALFORMED_VARIANTS = [
    # ---- vehicle -----------------------------------------------------------
    variant(V, "unknown-top-key", set_(("unexpected_top_key",), 1)),
    variant(V, "unknown-key-deep", set_(MS + ("colour",), "red")),
    variant(V, "unknown-key-in-mount", set_(("engines", "mounts", 1, "twist_rad"), 0.0)),
    variant(V, "unknown-key-in-servo", set_(("gimbal", "servo", "pitch_y", "stiffness"), 1.0)),
    variant(V, "missing-structure-mass", delete(MS + ("mass_kg",))),
    variant(V, "missing-fuel-tanks", delete(("fuel", "tanks"))),
    variant(V, "missing-mount-position", delete(("engines", "mounts", 0, "position_body_m"))),
    variant(V, "missing-schema-id", delete(("schema",))),
    variant(V, "negative-structure-mass", set_(MS + ("mass_kg",), -3.238)),
    variant(V, "negative-engine-mass", set_(("engines", "mass_each_kg"), -0.45)),
    variant(V, "negative-fuel", set_(("fuel", "initial_kg"), -0.5)),
    variant(V, "zero-damping-mount-compliance", set_(("gimbal", "mount_compliance", "damping_ratio"), 0.0)),
    variant(V, "zero-damping-servo", set_(("gimbal", "servo", "yaw_z", "damping_ratio"), 0)),
    variant(V, "zero-natural-frequency", set_(("gimbal", "servo", "trim_x", "natural_freq_hz"), 0.0)),
    variant(V, "nan-thrust", set_(("engines", "thrust_max_each_N"), NAN)),
    variant(V, "nan-in-vector", set_(MS + ("cg_body_m", 0), NAN)),
    variant(V, "infinite-damping", set_(("gimbal", "mount_compliance", "damping_ratio"), INF)),
    variant(V, "short-vector", set_(("engines", "mounts", 1, "position_body_m"), [0.01, -0.088388])),
    variant(V, "long-vector", set_(("aero", "cda_body_m2"), [0.014, 0.12, 0.12, 0.12])),
    variant(V, "inertia-short-row", set_(INERTIA + (2,), [0.0, 0.007031195])),
    variant(V, "inertia-two-rows", edit(INERTIA, lambda m: m[:2])),
    variant(V, "inertia-negative-diagonal", set_(INERTIA + (1, 1), -0.3413103)),
    variant(V, "count-as-string", set_(("engines", "count"), "2")),
    variant(V, "count-fractional", set_(("engines", "count"), 2.5)),
    variant(V, "count-zero", set_(("engines", "count"), 0)),
    variant(V, "flag-as-string", set_(("mass", "dry_includes_engines"), "yes")),
    variant(V, "structure-as-list", set_(MS, [3.238])),
    variant(V, "wrong-schema-id", set_(("schema",), "vtvl.vehicle/2")),
    variant(V, "schema-id-of-other-kind", set_(("schema",), "vtvl.controller/1")),
    variant(V, "fraction-above-one", set_(("fuel", "tanks", 0, "fraction"), 1.5)),
    variant(V, "fraction-negative", set_(("fuel", "tanks", 0, "fraction"), -0.1)),
    variant(V, "unknown-drain", set_(("fuel", "drain"), "random")),
    variant(V, "no-tanks", set_(("fuel", "tanks"), [])),
    variant(V, "latitude-out-of-range", set_(("site", "latitude_deg"), 95.0)),
    variant(V, "negative-noise", set_(("sensors", "position_noise_m"), -0.02)),
    variant(V, "zero-rate", set_(("sensors", "imu_rate_hz"), 0.0)),
    variant(V, "gimbal-limit-above-90-deg", set_(("gimbal", "command_limits_deg", 1), 120.0)),
    variant(V, "landing-gear-two-feet", set_(("landing_gear", "feet_body_m"), [[0, 0.1, 0.1], [0, -0.1, -0.1]])),
    variant(V, "landing-gear-negative-stiffness", set_(("landing_gear", "stiffness_N_m_each"), -5.0)),
    variant(V, "landing-gear-missing-friction", delete(("landing_gear", "friction_coefficient"))),
    variant(V, "missing-landing-gear", delete(("landing_gear",))),
    variant(V, "altimeter-unknown-key", set_(("sensors", "altimeter", "beam_deg"), 3.0)),
    variant(V, "leg-switch-negative-debounce", set_(("sensors", "leg_switches", "debounce_s"), -0.1)),
    variant(V, "idle-throttle-one", set_(("engines", "idle_throttle"), 1.0)),
    variant(V, "motor-travel-above-90-deg", set_(("gimbal", "motor", "travel_limits_deg", 2), 95.0)),
    variant(V, "effect-wrong-parameter-name",
            _effects(gimbal_backlash={"half_width_deg": [1.0, 2.0, 2.0]}),
            path=("effects", "gimbal_backlash", "half_width_deg"),
            also=[("effects", "gimbal_backlash", "half_width_rad")],
            meaning="the unknown name, or the required half_width_rad it leaves missing"),
    variant(V, "effect-unknown-name", _effects(gimbal_slop={"half_width_rad": [0.01, 0.02, 0.02]}),
            path=("effects", "gimbal_slop")),
    variant(V, "effect-extra-parameter",
            _effects(mount_compliance={"natural_freq_hz": 12.0, "damping_ratio": 0.15, "stiffness_N_m": 5.0}),
            path=("effects", "mount_compliance", "stiffness_N_m")),
    variant(V, "effect-missing-parameter", _effects(ground_effect={"gain": 0.1}),
            path=("effects", "ground_effect", "height_scale_m")),
    variant(V, "effect-zero-damping", _effects(servo_dynamics={"natural_freq_hz": 8.0, "damping_ratio": 0.0}),
            path=("effects", "servo_dynamics", "damping_ratio")),
    variant(V, "effect-wrong-length", _effects(thrust_misalignment={"angle_rad": [0.0, 0.0, 0.0]}),
            path=("effects", "thrust_misalignment", "angle_rad")),
    variant(V, "effect-nan", _effects(gyro_bias={"bias_rad_s": [0.0, NAN, 0.0]}),
            path=("effects", "gyro_bias", "bias_rad_s", 1)),
    variant(V, "effect-not-object", _effects(thrust_scale=0.95), path=("effects", "thrust_scale")),

    # ---- controller --------------------------------------------------------
    variant(C, "unknown-top-key", set_(("unexpected_top_key",), True)),
    variant(C, "unknown-key-deep", set_(("nmpc", "weights", "output", "jerk"), [1, 1, 1])),
    variant(C, "unknown-key-in-solver", set_(("nmpc", "solver", "line_search"), True)),
    variant(C, "missing-sample-time", delete(("nmpc", "sample_time_s"))),
    variant(C, "missing-ekf-rate", delete(("ekf", "rate_hz"))),
    variant(C, "negative-weight", set_(("nmpc", "weights", "output", "position", 2), -2.0)),
    variant(C, "negative-slack-weight", set_(("nmpc", "weights", "slack"), -50)),
    variant(C, "zero-sample-time", set_(("nmpc", "sample_time_s"), 0.0)),
    variant(C, "zero-tolerance", set_(("nmpc", "solver", "tolerance"), 0.0)),
    variant(C, "zero-gravity", set_(("nmpc", "prediction_gravity_m_s2"), 0.0)),
    variant(C, "nan-slack-weight", set_(("nmpc", "weights", "slack"), NAN)),
    variant(C, "nan-in-weight", set_(("nmpc", "weights", "input", "gimbal", 0), NAN)),
    variant(C, "short-vector", set_(("nmpc", "weights", "input", "gimbal"), [0.1, 1])),
    variant(C, "long-throttle-weight", set_(("nmpc", "weights", "input_rate", "throttle"), [1, 1])),
    variant(C, "horizon-as-string", set_(("nmpc", "prediction_horizon"), "8")),
    variant(C, "horizon-zero", set_(("nmpc", "prediction_horizon"), 0)),
    variant(C, "flag-as-string", set_(("nmpc", "solver", "warm_start"), "true")),
    variant(C, "wrong-schema-id", set_(("schema",), "vtvl.controller/0")),
    variant(C, "throttle-max-fraction-above-one",
            set_(("nmpc", "input_constraints", "throttle_max_fraction_of_max"), 1.2)),
    variant(C, "throttle-min-fraction-negative",
            set_(("nmpc", "input_constraints", "throttle_min_fraction_of_max"), -0.1)),
    variant(C, "unknown-solver-method", set_(("nmpc", "solver", "method"), "ipopt")),
    variant(C, "control-block-zero", set_(("nmpc", "control_horizon_blocks", 1), 0)),
    variant(C, "control-block-fractional", set_(("nmpc", "control_horizon_blocks", 0), 2.5)),
    variant(C, "no-control-blocks", set_(("nmpc", "control_horizon_blocks"), [])),
    variant(C, "ekf-unknown-effect", set_(("ekf", "process_model_includes", 1), "backlash")),
    variant(C, "gain-negative", _with_gains(attitude_kp=[-1.0, 25.0, 25.0]), path=GAINS + ("attitude_kp", 0)),
    variant(C, "gain-missing", _with_gains(position_kd=None), path=GAINS + ("position_kd",)),
    variant(C, "gain-short-vector", _with_gains(attitude_kd=[1.5, 2.5]), path=GAINS + ("attitude_kd",)),
    variant(C, "gain-unknown-key", _with_gains(yaw_ff=[1.0, 1.0, 1.0]), path=GAINS + ("yaw_ff",)),
    variant(C, "gain-nan", _with_gains(position_kp=[1.2, NAN, 2.0]), path=GAINS + ("position_kp", 1)),
    variant(C, "gains-wrong-type", set_(GAINS, "tuned")),
    variant(C, "compensation-dead-zone-negative", set_(("actuator_compensation", "dead_zone_deg"), -0.1)),
    variant(C, "compensation-dead-zone-huge", set_(("actuator_compensation", "dead_zone_deg"), 5.0)),
    variant(C, "compensation-flag-as-string", set_(("actuator_compensation", "gimbal_backlash_inverse"), "yes")),
    variant(C, "compensation-unknown-key", set_(("actuator_compensation", "friction_inverse"), True)),
    variant(C, "compensation-missing-dead-zone", delete(("actuator_compensation", "dead_zone_deg"))),
    variant(S, "case-ekf-unknown-effect", set_(("scenarios", "I", "ekf_process_model_includes"), ["backlash"]),
            path=("scenarios", "I", "ekf_process_model_includes", 0)),

    # ---- scenario ----------------------------------------------------------
    variant(S, "unknown-top-key", set_(("unexpected_top_key",), {})),
    variant(S, "unknown-key-in-waypoint", set_(("reference", "waypoints", 2, "velocity_ned_m_s"), [0, 0, 0])),
    variant(S, "unknown-key-in-gust", set_(("wind", "gust", "phase_deg"), 0.0)),
    variant(S, "unknown-key-in-scenario", set_(("scenarios", "III", "seed"), 3)),
    variant(S, "missing-duration", delete(("duration_s",))),
    variant(S, "missing-waypoint-time", delete(("reference", "waypoints", 3, "t_s"))),
    variant(S, "missing-scenario-weights", delete(("scenarios", "II", "weights"))),
    variant(S, "negative-duration", set_(("duration_s",), -60.0)),
    variant(S, "negative-waypoint-time", set_(("reference", "waypoints", 0, "t_s"), -1.0)),
    variant(S, "negative-backlash", set_(("disturbances", "gimbal_backlash_half_width_deg", 0), -1.0)),
    variant(S, "zero-tolerance", set_(("simulation", "relative_tolerance"), 0.0)),
    variant(S, "zero-controller-rate", set_(("simulation", "controller_rate_hz"), 0)),
    variant(S, "zero-gust-length", set_(("wind", "gust", "length_m", 2), 0.0)),
    variant(S, "nan-in-waypoint", set_(("reference", "waypoints", 1, "position_ned_m", 2), NAN)),
    variant(S, "nan-duration", set_(("duration_s",), NAN)),
    variant(S, "no-waypoints", set_(("reference", "waypoints"), [])),
    variant(S, "short-vector", set_(("reference", "waypoints", 1, "position_ned_m"), [0, -1])),
    variant(S, "quaternion-three-elements",
            set_(("initial_state", "quaternion_body_to_ned"), [0.7071068, 0.0, 0.7071068])),
    variant(S, "throttle-state-unknown-string", set_(("initial_state", "throttle_state"), "trim")),
    variant(S, "throttle-state-wrong-type", set_(("initial_state", "throttle_state"), [0.5])),
    variant(S, "throttle-state-above-one", set_(("initial_state", "throttle_state"), 1.5)),
    variant(S, "flag-as-string", set_(("wind", "dryden", "enabled"), "no")),
    variant(S, "finite-state-as-number", set_(("stability", "finite_state"), 1)),
    variant(S, "wrong-schema-id", set_(("schema",), "vtvl.scenario/0")),
    variant(S, "unknown-plant", set_(("scenarios", "II", "plant"), "real")),
    variant(S, "scenario-not-object", set_(("scenarios", "I"), "ideal")),
    variant(S, "no-scenarios", set_(("scenarios",), {})),
    variant(S, "unknown-wind-standard", set_(("wind", "standard"), "MIL-HDBK-1797")),
    variant(S, "tilt-above-180-deg", set_(("stability", "max_tilt_deg"), 200.0)),

    # ---- paper results (schema only: the core has no loader for them) ------
    variant(R, "unknown-top-key", set_(("unexpected_top_key",), 0)),
    variant(R, "unknown-metric", set_(("scenarios", "I", "max_tilt_deg"), 3.0)),
    variant(R, "missing-metric", delete(("scenarios", "IV", "fuel_used_kg"))),
    variant(R, "missing-claims", delete(("claims",))),
    variant(R, "negative-fuel", set_(("scenarios", "II", "fuel_used_kg"), -0.17537)),
    variant(R, "negative-landing-error", set_(("scenarios", "I", "landing_error_xy_m"), -0.19)),
    variant(R, "nan-rms-error", set_(("scenarios", "III", "rms_position_error_m"), NAN)),
    variant(R, "infinite-landing-error", set_(("scenarios", "IV", "landing_error_xy_m"), INF)),
    variant(R, "metric-as-string", set_(("scenarios", "I", "landing_error_xy_m"), "0.19387")),
    variant(R, "claims-not-list", set_(("claims",), "IV vs II: landing error -72.1 %")),
    variant(R, "claim-not-string", set_(("claims", 1), 72.1)),
    variant(R, "wrong-schema-id", set_(("schema",), "vtvl.results/1")),
    variant(R, "no-scenarios", set_(("scenarios",), {})),
    variant(R, "bad-scenario-label",
            set_(("scenarios", "scenario I"), {"landing_error_xy_m": 0.19, "fuel_used_kg": 0.17,
                                               "rms_position_error_m": 1.1})),
    variant(R, "empty-source", set_(("source",), "")),
]


def of_kind(variants: list, kinds: tuple) -> list:
    return [v for v in variants if v.kind in kinds]


__all__ = [
    "EFFECTS_EXAMPLE",
    "EFFECT_PARAMETERS",
    "KINDS",
    "LOADER_KINDS",
    "MALFORMED_VARIANTS",
    "PID_GAINS_EXAMPLE",
    "SHIPPED_FILES",
    "VALID_VARIANTS",
    "Variant",
    "dotted",
    "has_nonfinite",
    "of_kind",
    "shipped",
]
