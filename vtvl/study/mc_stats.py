"""What a study's per-seed values say: Monte Carlo statistics, smooth margins, a probability bound, seed rules.

Every study objective and constraint is a statistic over the training seeds,
flown with common random numbers (every design on the same seeds), so for
fixed seeds it is a deterministic function of the design:

- ``mean`` (default), ``p90`` (the 0.9 quantile, linear interpolation between
  order statistics: numpy's default, piecewise linear in the values, so
  finite differences see it move) and ``cvar90`` (the mean of the worst 10 %:
  the Rockafellar-Uryasev minimum ``min_t t + sum(max(x - t, 0)) / (0.1 n)``,
  exact for any n; for n = 20 the mean of the two largest values); ``max``,
  ``min`` and, for constraints, ``p95``. :func:`statistic` returns the value
  and its standard error: ``s / sqrt(n)`` for the mean, the standard deviation
  of the statistic over ``BOOTSTRAP_RESAMPLES`` bootstrap resamples of the
  seeds (numpy Generator seeded with ``BOOTSTRAP_SEED``, as vtvl.stats) for
  every other statistic.
- A smooth margin constraint is a quantile statistic against a bound:
  ``p95(max_body_rate_deg_s) <= 200`` is ``g = (p95 - 200) / 200 <= 0``
  (:func:`margin`), a piecewise-linear function of the flights, unlike the
  step of "every seed", which finite differences cannot see.
- :func:`clopper_pearson_lower` is the one-sided Clopper-Pearson lower bound
  of a success probability (a stable flight) at confidence c from k of n.
- Seed rules (the planner refuses a study that breaks them, naming both
  numbers): a quantile statistic needs ``QUANTILE_MIN_SEEDS`` (20) seeds; a
  probability constraint ``P(stable) >= p`` at confidence c needs
  ``n >= ln(1 - c) / ln(p)`` seeds (:func:`seeds_for_probability`: 59 for 95 %
  at 95 %), the fewest with which n stable flights of n can show it at all.
"""
from __future__ import annotations

import math

import numpy as np

from vtvl.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED

QUANTILE_MIN_SEEDS = 20
QUANTILES = {"p90": 0.90, "p95": 0.95}
TAIL_MEANS = {"cvar90": 0.90}
OBJECTIVE_STATISTICS = ("mean", "p90", "cvar90", "max", "min")
CONSTRAINT_STATISTICS = ("mean", "p90", "p95", "cvar90", "max", "min", "all", "probability")


def needs_quantile_seeds(name: str) -> bool:
    """Whether a statistic is a quantile or tail mean (and so needs QUANTILE_MIN_SEEDS seeds)."""
    return name in QUANTILES or name in TAIL_MEANS


def cvar(x, q: float) -> float:
    """Conditional value at risk: the mean of the worst (largest) 1 - q of the values, exact (R-U minimum)."""
    x = np.sort(np.asarray(x, float))
    n = len(x)
    # t + sum(max(x - t, 0)) / ((1 - q) n) is convex and piecewise linear in t: its minimum is at a value
    excess = np.maximum(x[None, :] - x[:, None], 0.0).sum(axis=1)
    return float(np.min(x + excess / ((1.0 - q) * n)))


def _value(x: np.ndarray, name: str) -> float:
    if name == "mean":
        return float(math.fsum(x) / len(x))
    if name == "max":
        return float(np.max(x))
    if name == "min":
        return float(np.min(x))
    if name in QUANTILES:
        return float(np.quantile(x, QUANTILES[name]))
    if name in TAIL_MEANS:
        return cvar(x, TAIL_MEANS[name])
    raise ValueError(f"unknown statistic {name!r}")


def statistic(values, name: str = "mean") -> tuple[float, float]:
    """(value, standard error) of a statistic over per-seed values; (nan, nan) without any value.

    The mean's standard error is s / sqrt(n); every other statistic's is the bootstrap standard deviation
    (fixed seed: the same values always give the same error). One value has no error (nan)."""
    x = np.asarray([v for v in values], float)
    if len(x) == 0:
        return math.nan, math.nan
    value = _value(x, name)
    if len(x) < 2:
        return value, math.nan
    if name == "mean":
        return value, float(np.std(x, ddof=1) / math.sqrt(len(x)))
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    idx = rng.integers(0, len(x), size=(BOOTSTRAP_RESAMPLES, len(x)))
    boots = np.array([_value(x[i], name) for i in idx])
    return value, float(np.std(boots, ddof=1))


def margin(value: float, bound: float, side: str, scale: float | None = None) -> float:
    """The normalised constraint value g (<= 0 holds) of `value` against a lower or upper bound."""
    s = scale or (abs(bound) if bound != 0 else 1.0)
    if not math.isfinite(value):
        return 1.0
    return (value - bound) / s if side == "upper" else (bound - value) / s


def clopper_pearson_lower(successes: int, n: int, confidence: float = 0.95) -> float:
    """One-sided Clopper-Pearson lower bound of a probability from `successes` of `n` at `confidence`."""
    if n <= 0:
        return 0.0
    if successes <= 0:
        return 0.0
    if successes >= n:
        return float((1.0 - confidence) ** (1.0 / n))
    from scipy.stats import beta
    return float(beta.ppf(1.0 - confidence, successes, n - successes + 1))


def seeds_for_probability(p: float, confidence: float = 0.95) -> int:
    """The fewest seeds with which all-stable flights show P >= p at `confidence`: ceil(ln(1 - c) / ln p)."""
    if not (0.0 < p < 1.0 and 0.0 < confidence < 1.0):
        raise ValueError(f"probability {p} and confidence {confidence} must lie in (0, 1)")
    return int(math.ceil(math.log(1.0 - confidence) / math.log(p) - 1e-12))
