"""Interval rules for the Monte Carlo summaries of per-seed flight metrics.

One place decides which interval a metric's mean gets in `vtvl simulate`,
`vtvl paper-table` and `ScenarioRun.summary()`:

- A non-negative metric (an error, a speed magnitude, a fuel mass, a time, a
  rate, an iteration count: `NONNEGATIVE_METRICS`, listed by name) gets the
  bootstrap percentile interval of its mean: `BOOTSTRAP_RESAMPLES` resamples
  of the seeds drawn by a numpy Generator seeded with `BOOTSTRAP_SEED`, so the
  same values always give the same interval. A resampled mean lies between
  the smallest and the largest value, so the interval never goes below zero,
  which the Student-t interval of a skewed error does over few seeds.
- Any other (signed) metric gets the Student-t interval of its mean.
- With fewer than `MIN_SEEDS_FOR_INTERVAL` seeds there is no interval:
  `ci95` is None and `interval` says `TOO_FEW_SEEDS`.
- A boolean metric (`stable`, `tipped`) is counted, not averaged.

Missing values (NaN: a seed that did not reach the event a metric measures)
are left out and counted. Paired differences between scenarios are signed
and keep their Student-t intervals (`vtvl.paper_table.paired_change`).
"""
from __future__ import annotations

import math

import numpy as np

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 20240615
MIN_SEEDS_FOR_INTERVAL = 5
TOO_FEW_SEEDS = "too few seeds for an interval"
BOOTSTRAP = "bootstrap_percentile"
STUDENT_T = "student_t"

# Metrics that cannot be negative by definition; their intervals must not be either.
NONNEGATIVE_METRICS = frozenset({
    # the paper's eqs. 18-20 and the closed loop's other magnitudes
    "landing_error_xy_m", "fuel_used_kg", "rms_position_error_m", "fuel_used_fraction", "min_fuel_kg",
    "max_tilt_deg", "peak_gimbal_x_deg", "peak_gimbal_y_deg", "peak_gimbal_z_deg", "max_body_rate_deg_s",
    "max_position_error_m", "touchdown_speed_m_s",
    "qp_iterations_median", "qp_iterations_p99", "sqp_iterations_median", "sqp_iterations_p99",
    "solve_time_median_s", "solve_time_p99_s", "controller_failures", "t_end_s",
    # the flight-test landing (issue 15)
    "touchdown_time_s", "touchdown_error_xy_m", "rest_error_xy_m", "touchdown_v_horizontal_m_s",
    "touchdown_tilt_deg", "touchdown_body_rate_deg_s", "max_body_rate_after_cut_deg_s",
    "takeoff_excursion_xy_m", "fuel_to_touchdown_kg", "fuel_to_engines_off_kg",
})
# Signed on purpose, so Student t: touchdown_v_down_m_s is a velocity component (NED down, positive when
# sinking), detection_delay_s is negative for a detection before first contact, fuel_excess_over_hover_kg is
# negative for a flight that burns less than hovering for as long, touchdown_n_m / touchdown_e_m are positions.
SIGNED_METRICS = frozenset({"touchdown_v_down_m_s", "detection_delay_s", "fuel_excess_over_hover_kg",
                            "touchdown_n_m", "touchdown_e_m", "final_vertical_speed_m_s"})
COUNTED_METRICS = ("stable", "tipped")


def t_quantile_975(dof: int) -> float:
    """Two-sided 95 % Student-t quantile."""
    from scipy.stats import t
    return float(t.ppf(0.975, dof))


def bootstrap_percentile_ci95(x, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> list[float]:
    """Percentile interval (2.5 %, 97.5 %) of the mean over `resamples` bootstrap resamples of x."""
    x = np.asarray(x, float)
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, len(x), size=(resamples, len(x)))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    # the resampled means lie in [min, max]; clip the last rounding of the mean so that holds exactly
    return [float(max(lo, x.min())), float(min(hi, x.max()))]


def student_t_ci95(x) -> list[float]:
    x = np.asarray(x, float)
    mean, n = float(np.mean(x)), len(x)
    half = t_quantile_975(n - 1) * float(np.std(x, ddof=1)) / math.sqrt(n)
    return [mean - half, mean + half]


def interval_method(metric: str) -> str:
    return BOOTSTRAP if metric in NONNEGATIVE_METRICS else STUDENT_T


def metric_summary(metric: str, values) -> dict:
    """Mean, standard deviation, seeds used and the 95 % interval of one metric's per-seed values.

    Keys: mean, std, ci95 ([lo, hi] or None), interval (the method, or TOO_FEW_SEEDS), n, missing.
    """
    x = np.asarray(values, float)
    missing = int(np.count_nonzero(~np.isfinite(x)))
    x = x[np.isfinite(x)]
    n = len(x)
    out = {"mean": float(np.mean(x)) if n else math.nan, "std": float(np.std(x, ddof=1)) if n > 1 else 0.0,
           "n": n, "missing": missing}
    if n < MIN_SEEDS_FOR_INTERVAL:
        out.update(ci95=None, interval=TOO_FEW_SEEDS)
    elif interval_method(metric) == BOOTSTRAP:
        out.update(ci95=bootstrap_percentile_ci95(x), interval=BOOTSTRAP)
    else:
        out.update(ci95=student_t_ci95(x), interval=STUDENT_T)
    return out


def count_summary(values) -> dict:
    """How many seeds have a boolean metric true, of how many that report it."""
    v = [bool(b) for b in values if b is not None and not (isinstance(b, float) and math.isnan(b))]
    return {"count": sum(v), "of": len(v)}


def format_interval(s: dict, fmt: str = ".3f") -> str:
    """'[lo, hi]' of a metric summary, or the reason it has none."""
    if s.get("ci95") is None:
        return s.get("interval", TOO_FEW_SEEDS)
    lo, hi = s["ci95"]
    return f"[{lo:{fmt}}, {hi:{fmt}}]"
