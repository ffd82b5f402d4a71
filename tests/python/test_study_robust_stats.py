"""The study's Monte Carlo statistics, margins, probability bound, seed rules and Holm's correction
(vtvl.study.mc_stats, vtvl.study.plan.check_seed_rules, vtvl.study.heldout.holm).

Against hand-computed values (order statistics of 1..20, the Clopper-Pearson closed form for n of n,
ln(1 - c) / ln(p)) and independent references (scipy's bootstrap standard error, scipy's exact binomial
interval). No flights.
"""
import math

import numpy as np
import pytest
from scipy import stats

from study_helpers import rosenbrock
from vtvl.study import mc_stats
from vtvl.study.heldout import holm, paired
from vtvl.study.model import StudyFileError, load_study
from vtvl.study.plan import plan_tasks

X20 = list(range(1, 21))  # 1, 2, ..., 20


def test_mean_and_its_standard_error_by_hand():
    v, se = mc_stats.statistic(X20, "mean")
    assert v == 10.5
    assert se == pytest.approx(math.sqrt(35.0) / math.sqrt(20), rel=1e-12)  # sd of 1..20 is sqrt(35)


def test_quantiles_and_tail_mean_by_hand():
    # p90 of 1..20: position 19 * 0.9 = 17.1 -> 18 + 0.1 (19 - 18)
    assert mc_stats.statistic(X20, "p90")[0] == pytest.approx(18.1, abs=1e-12)
    assert mc_stats.statistic(X20, "p95")[0] == pytest.approx(19.05, abs=1e-12)
    # cvar90 of 20 values: the mean of the worst 2
    assert mc_stats.statistic(X20, "cvar90")[0] == pytest.approx(19.5, abs=1e-12)
    # of 15 values the worst 10 % are 1.5 values: all of the largest and half of the next
    assert mc_stats.cvar(range(1, 16), 0.9) == pytest.approx((15 + 0.5 * 14) / 1.5, abs=1e-12)
    # of 10 values, the largest
    assert mc_stats.cvar([3, 1, 4, 1, 5, 9, 2, 6, 5, 3], 0.9) == pytest.approx(9.0, abs=1e-12)
    assert mc_stats.statistic([2.0, 7.0], "max") == (7.0, pytest.approx(mc_stats.statistic([2.0, 7.0], "max")[1]))


def test_bootstrap_standard_errors_match_scipy_and_repeat():
    x = np.random.default_rng(5).lognormal(0.0, 0.6, 40)
    for name, fn in (("p90", lambda s, axis: np.quantile(s, 0.9, axis=axis)),
                     ("cvar90", lambda s, axis: np.apply_along_axis(lambda r: mc_stats.cvar(r, 0.9), axis, s))):
        v, se = mc_stats.statistic(x, name)
        ref = stats.bootstrap((x,), fn, n_resamples=4000, method="percentile", vectorized=True,
                              random_state=np.random.default_rng(1)).standard_error
        assert se == pytest.approx(ref, rel=0.15), name
        assert mc_stats.statistic(x, name) == (v, se)  # a fixed bootstrap seed: the same values, the same error
    assert mc_stats.statistic([4.0] * 25, "p90")[1] == 0.0
    assert math.isnan(mc_stats.statistic([4.0], "mean")[1])


def test_margin_of_a_p95_against_a_limit():
    rates = [100.0 + 5 * k for k in range(20)]             # 100 .. 195 deg/s
    p95 = mc_stats.statistic(rates, "p95")[0]
    assert p95 == pytest.approx(190.25, abs=1e-12)          # 190 + 0.05 * 5
    assert mc_stats.margin(p95, 200.0, "upper") == pytest.approx(p95 / 200.0 - 1.0)
    assert mc_stats.margin(p95, 150.0, "lower") < 0
    # smooth: a small change of the worst flights moves it (the 'all seeds' step would not)
    moved = mc_stats.statistic(rates[:-1] + [196.0], "p95")[0]
    assert 0 < moved - p95 < 1.0


def test_clopper_pearson_lower_bound():
    assert mc_stats.clopper_pearson_lower(59, 59, 0.95) == pytest.approx(0.05 ** (1 / 59), rel=1e-12)
    assert mc_stats.clopper_pearson_lower(59, 59, 0.95) >= 0.95 > mc_stats.clopper_pearson_lower(58, 58, 0.95)
    assert mc_stats.clopper_pearson_lower(1, 1, 0.95) == pytest.approx(0.05)
    assert mc_stats.clopper_pearson_lower(0, 20, 0.95) == 0.0
    # the one-sided 95 % bound is the lower end of the two-sided exact 90 % interval
    ref = stats.binomtest(8, 10).proportion_ci(confidence_level=0.90, method="exact").low
    assert mc_stats.clopper_pearson_lower(8, 10, 0.95) == pytest.approx(ref, rel=1e-9)


def test_seed_count_rule_for_a_probability():
    assert mc_stats.seeds_for_probability(0.95, 0.95) == 59     # ln 0.05 / ln 0.95 = 58.4
    assert mc_stats.seeds_for_probability(0.90, 0.95) == 29     # 28.4
    assert mc_stats.seeds_for_probability(0.99, 0.95) == 299    # 298.1
    assert mc_stats.seeds_for_probability(0.5, 0.75) == 2       # ln 0.25 / ln 0.5 = 2 exactly


def test_planner_refuses_a_quantile_objective_on_too_few_seeds():
    doc = rosenbrock(objectives=[{"metric": "f", "statistic": "p90"}], seeds=list(range(5)))
    with pytest.raises(StudyFileError) as e:
        plan_tasks(load_study(doc))
    assert e.value.path == "objectives[0].statistic" and "20" in e.value.reason and "5" in e.value.reason
    # 20 training seeds but 4 validation seeds: the held-out statistic is refused too
    doc = rosenbrock(objectives=[{"metric": "f", "statistic": "cvar90"}], seeds=list(range(20)),
                     validation_seeds=[100, 101, 102, 103])
    with pytest.raises(StudyFileError) as e:
        plan_tasks(load_study(doc))
    assert e.value.path == "validation_seeds" and "20" in e.value.reason and "4" in e.value.reason
    assert plan_tasks(load_study(rosenbrock(objectives=[{"metric": "f", "statistic": "p90"}],
                                            seeds=list(range(20)))))


def test_planner_refuses_a_probability_constraint_on_too_few_seeds():
    c = {"quantity": "stable", "statistic": "probability", "lower": 0.95}
    doc = rosenbrock(constraints=[c], seeds=list(range(30)))
    with pytest.raises(StudyFileError) as e:
        plan_tasks(load_study(doc))
    assert e.value.path == "constraints[0].statistic"
    assert "59" in e.value.reason and "30" in e.value.reason
    assert plan_tasks(load_study(rosenbrock(constraints=[c], seeds=list(range(59)))))


def test_validation_seeds_disjoint_and_defaulted():
    with pytest.raises(StudyFileError) as e:
        load_study(rosenbrock(validation_seeds=[7, 1]))
    assert e.value.path == "validation_seeds[1]"
    rs = load_study(rosenbrock(seeds=[1000, 1003]))
    assert rs.study.heldout_seeds == [1001, 1002] + list(range(1004, 1022))
    assert rs.resolved_doc["validation_seeds"] == rs.study.heldout_seeds


def test_holm_step_down_by_hand():
    # sorted 0.005 <= 0.05/4, 0.01 <= 0.05/3, 0.03 > 0.05/2: stop
    assert holm([0.01, 0.04, 0.03, 0.005]) == [True, False, False, True]
    assert holm([0.2, 0.001]) == [False, True]
    assert holm([]) == []


def test_paired_difference_interval_and_p_values():
    base = [1.0, 2.0, 3.0, 4.0, 5.0]
    design = [0.9, 1.7, 2.9, 3.6, 4.8]
    r = paired(design, base)
    d = np.array(design) - np.array(base)
    t = stats.ttest_rel(design, base, alternative="less")
    assert r["delta"] == pytest.approx(d.mean())
    assert r["p_better"] == pytest.approx(t.pvalue, rel=1e-9)
    lo, hi = stats.t.interval(0.95, 4, loc=d.mean(), scale=stats.sem(d))
    assert (r["delta_lo"], r["delta_hi"]) == (pytest.approx(lo), pytest.approx(hi))
    # a seed without a value on one side is left out of the pairing
    r2 = paired(design + [math.nan], base + [6.0])
    assert r2["n"] == 5 and r2["delta"] == pytest.approx(r["delta"])
