"""The landing dispersion figure: touchdown points and the ellipses of a fitted 2-D normal.

The radii against scipy's chi-square quantiles, the ellipses against the share
of a large normal sample they hold, the points against the metrics they come
from. Synthetic runs only: no flights.
"""
import numpy as np
import pandas as pd
import pytest
from scipy import stats

from vtvl.figures import (ELLIPSE_PROBABILITIES, MIN_SEEDS_FOR_ELLIPSES, dispersion_ellipses, dispersion_figure,
                          dispersion_plan, ellipse_curve, landing_points, mahalanobis_radius)
from vtvl.simulate import ScenarioRun


def synthetic_run(n: int, touchdown: bool = True, seed: int = 0, drop=()):
    rng = np.random.default_rng(seed)
    runs = []
    for k in range(n):
        m = {"stable": True, "landing_error_xy_m": 0.1}
        if touchdown:
            m["touchdown_n_m"] = 0.5 + float(rng.normal(0.05, 0.04)) if k not in drop else float("nan")
            m["touchdown_e_m"] = float(rng.normal(-0.02, 0.02)) if k not in drop else float("nan")
        runs.append({"seed": k, "metrics": m})
    trajectories = {}
    for k in range(n):
        # the last row: CG and reference at t_end (reference ends at the target 0.5 m north)
        trajectories[k] = pd.DataFrame({"time_s": [59.9, 60.0], "pos_n_m": [0.5, 0.5 + 0.01 * k],
                                        "pos_e_m": [0.0, -0.02 * k], "ref_n_m": [0.5, 0.5], "ref_e_m": [0.0, 0.0]})
    return ScenarioRun("II", runs, trajectories, {"plant": "mismatch"})


def test_mahalanobis_radii_are_square_roots_of_the_chi2_2_quantiles():
    assert ELLIPSE_PROBABILITIES == (0.6827, 0.9545, 0.9973)
    radii = [mahalanobis_radius(p) for p in ELLIPSE_PROBABILITIES]
    assert radii == pytest.approx([np.sqrt(stats.chi2.ppf(p, 2)) for p in ELLIPSE_PROBABILITIES], rel=1e-12)
    assert [round(r, 2) for r in radii] == [1.52, 2.49, 3.44]


def test_fitted_ellipses_hold_their_probability_of_a_normal_sample():
    rng = np.random.default_rng(42)
    cov = np.array([[0.04 ** 2, 0.6 * 0.04 * 0.02], [0.6 * 0.04 * 0.02, 0.02 ** 2]])
    pts = rng.multivariate_normal([0.03, -0.01], cov, 20000)
    for e in dispersion_ellipses(pts[:, 0], pts[:, 1]):
        p, n = e["probability"], e["of"]
        assert abs(e["inside"] / n - p) < 4 * np.sqrt(p * (1 - p) / n), e  # binomial spread
        assert e["cov"] == pytest.approx(np.cov(pts.T), rel=1e-12)


def test_ellipse_curve_is_at_the_mahalanobis_radius_of_the_fitted_covariance():
    mean, cov = np.array([0.1, -0.2]), np.array([[2.0, 0.7], [0.7, 0.5]])
    curve = ellipse_curve(mean, cov, 2.49)
    d = curve - mean
    assert np.sqrt(np.einsum("ij,jk,ik->i", d, np.linalg.inv(cov), d)) == pytest.approx(2.49, rel=1e-12)


def test_points_are_the_touchdown_metrics_against_the_reference_end_else_the_end_positions():
    run = synthetic_run(6, drop=(2,))
    lp = landing_points(run)
    df = run.metrics.drop(index=2)
    assert lp["what"].startswith("touchdown") and lp["without"] == [2] and lp["seeds"] == [0, 1, 3, 4, 5]
    assert lp["north"] == pytest.approx(df["touchdown_n_m"] - 0.5) and lp["east"] == pytest.approx(df["touchdown_e_m"])
    old = landing_points(synthetic_run(6, touchdown=False))
    assert old["what"] == "CG at t_end"
    assert old["north"] == pytest.approx(0.01 * np.arange(6)) and old["east"] == pytest.approx(-0.02 * np.arange(6))


def test_ellipses_from_ten_seeds_up_points_only_below(tmp_path):
    few = dispersion_plan(synthetic_run(MIN_SEEDS_FOR_ELLIPSES - 1))
    assert few["ellipses"] == [] and "points only, the ellipses need 10" in few["notes"][0]
    many = dispersion_plan(synthetic_run(MIN_SEEDS_FOR_ELLIPSES))
    assert [e["radius"] for e in many["ellipses"]] == pytest.approx([1.52, 2.49, 3.44], abs=0.005)
    pts = np.column_stack([many["points"]["east"], many["points"]["north"]])
    assert many["ellipses"][0]["mean"] == pytest.approx(pts.mean(axis=0))
    for n in (4, 20):
        path = dispersion_figure(synthetic_run(n, seed=n), tmp_path / f"dispersion_{n}.png")
        assert path.stat().st_size > 10_000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
