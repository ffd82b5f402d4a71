"""Interval rules of the Monte Carlo summaries (vtvl.stats, vtvl.simulate.summarize).

Checked against independent references: scipy's Student-t interval, the
exact bootstrap distribution of a small sample (every resample enumerated),
hand-counted seeds. Synthetic per-seed data only: no flights.
"""
import itertools
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from vtvl.simulate import LANDING_METRICS, SUMMARY_METRICS, summarize
from vtvl.stats import (BOOTSTRAP, NONNEGATIVE_METRICS, SIGNED_METRICS, STUDENT_T, TOO_FEW_SEEDS,
                        bootstrap_percentile_ci95, format_interval, metric_summary)


def test_skewed_error_interval_stays_at_or_above_zero_where_student_t_goes_negative():
    x = np.array([0.001] * 9 + [1.0])  # one seed lands far away
    t_lo, _ = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert t_lo < 0  # what the old summary printed for a distance
    s = metric_summary("touchdown_error_xy_m", x)
    assert s["interval"] == BOOTSTRAP
    lo, hi = s["ci95"]
    assert 0.001 <= lo <= x.mean() <= hi <= 1.0


def test_bootstrap_percentile_interval_matches_the_exact_bootstrap_distribution():
    x = np.array([0.10, 0.20, 0.40, 0.80, 1.60])
    # every one of the 5^5 equally likely resamples: the exact bootstrap distribution of the mean
    exact = np.sort([x[list(i)].mean() for i in itertools.product(range(5), repeat=5)])
    cdf = np.arange(1, len(exact) + 1) / len(exact)
    q025, q975 = exact[np.searchsorted(cdf, 0.025)], exact[np.searchsorted(cdf, 0.975)]
    lo, hi = bootstrap_percentile_ci95(x)
    # 2000 resamples estimate a 2.5 % quantile to a few per cent of the interval's width
    width = q975 - q025
    assert abs(lo - q025) < 0.05 * width and abs(hi - q975) < 0.05 * width


def test_bootstrap_is_deterministic_and_exact_on_constant_data():
    rng = np.random.default_rng(3)
    x = rng.exponential(0.1, 20)
    assert bootstrap_percentile_ci95(x) == bootstrap_percentile_ci95(x.copy())
    assert metric_summary("fuel_used_kg", x) == metric_summary("fuel_used_kg", list(x))
    assert bootstrap_percentile_ci95([0.17] * 8) == [0.17, 0.17]


def test_signed_metric_keeps_the_student_t_interval():
    x = np.array([-0.004, 0.002, 0.001, -0.001, 0.003, 0.0005])
    s = metric_summary("fuel_excess_over_hover_kg", x)
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert s["interval"] == STUDENT_T and s["ci95"] == pytest.approx([lo, hi], rel=1e-9)


def test_fewer_than_five_seeds_have_no_interval_and_missing_seeds_do_not_count():
    four = metric_summary("landing_error_xy_m", [0.1, 0.2, 0.3, 0.4])
    assert four["ci95"] is None and four["interval"] == TOO_FEW_SEEDS == "too few seeds for an interval"
    assert four["mean"] == pytest.approx(0.25) and four["std"] == pytest.approx(np.std([0.1, 0.2, 0.3, 0.4], ddof=1))
    assert format_interval(four) == TOO_FEW_SEEDS
    five = metric_summary("landing_error_xy_m", [0.1, 0.2, 0.3, 0.4, 0.5])
    assert five["ci95"] is not None and five["n"] == 5
    # six seeds, two without a touchdown: four values, too few
    gaps = metric_summary("touchdown_error_xy_m", [0.1, math.nan, 0.3, 0.2, math.nan, 0.4])
    assert (gaps["n"], gaps["missing"], gaps["ci95"]) == (4, 2, None)
    assert gaps["mean"] == pytest.approx(0.25)


def test_every_summarised_metric_is_classified_by_name():
    for m in SUMMARY_METRICS:
        assert (m in NONNEGATIVE_METRICS) != (m in SIGNED_METRICS), m
    assert {"touchdown_v_down_m_s", "detection_delay_s", "fuel_excess_over_hover_kg"} <= SIGNED_METRICS
    assert {"touchdown_error_xy_m", "rest_error_xy_m", "fuel_to_touchdown_kg", "touchdown_time_s",
            "max_body_rate_after_cut_deg_s", "landing_error_xy_m"} <= NONNEGATIVE_METRICS


def test_summarize_works_on_any_subset_of_the_landing_metrics():
    rng = np.random.default_rng(11)
    n = 12
    tipped = [False] * n
    tipped[4] = tipped[9] = True
    df = pd.DataFrame({"seed": range(n), "stable": [True] * 11 + [False], "tipped": tipped,
                       "landing_mode": ["flight_test"] * n,
                       "landing_error_xy_m": rng.exponential(0.05, n),
                       "touchdown_error_xy_m": rng.exponential(0.05, n),
                       "touchdown_v_down_m_s": rng.normal(0.3, 0.05, n)})
    s = summarize(df)
    assert (s["runs"], s["stable_runs"], s["tipped_runs"], s["landing_mode"]) == (12, 11, 2, ["flight_test"])
    assert s["touchdown_error_xy_m"]["interval"] == BOOTSTRAP and s["touchdown_error_xy_m"]["ci95"][0] >= 0
    assert s["touchdown_v_down_m_s"]["interval"] == STUDENT_T
    assert s["landing_error_xy_m"]["mean"] == pytest.approx(df["landing_error_xy_m"].mean())
    absent = set(LANDING_METRICS) - {"touchdown_error_xy_m", "touchdown_v_down_m_s"}
    assert not absent & set(s)
    # a core from before the mission manager: none of them, no tipped count, the old keys still there
    old = summarize(df[["seed", "stable", "landing_error_xy_m"]])
    assert "tipped_runs" not in old and {"mean", "std", "ci95"} <= set(old["landing_error_xy_m"])


def test_printed_table_names_the_mode_the_interval_or_its_absence_and_the_tipped_count():
    import io
    from vtvl.simulate import ScenarioRun, print_table

    def run(n):
        runs = [{"seed": k, "metrics": {"stable": True, "reason": "", "landing_mode": "flight_test",
                                        "landing_error_xy_m": 0.01 * (k + 1), "fuel_used_kg": 0.16,
                                        "rms_position_error_m": 0.3, "max_tilt_deg": 2.0,
                                        "touchdown_error_xy_m": 0.02 * (k + 1), "tipped": k == 1}}
                for k in range(n)]
        return ScenarioRun("II", runs, {}, {"plant": "mismatch", "controller": "nmpc", "estimator": "ekf"})

    out = io.StringIO()
    print_table(run(3), file=out)
    text = out.getvalue()
    assert "ekf, flight_test mode):" in text and "tipped on 1" in text
    assert text.count(TOO_FEW_SEEDS) == 4  # the three headline metrics and the touchdown error
    out = io.StringIO()
    print_table(run(6), file=out)
    lo, hi = bootstrap_percentile_ci95(0.02 * np.arange(1, 7))
    assert TOO_FEW_SEEDS not in out.getvalue() and f"[{lo:.4e}, {hi:.4e}]" in out.getvalue()
