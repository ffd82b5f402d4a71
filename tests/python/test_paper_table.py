"""`vtvl paper-table`: the scenarios beside the paper's Table 4."""
import json

from vtvl.cli import main
from vtvl.paper_table import markdown, paper_results, run_table
from vtvl.simulate import simulate


def test_table_rows_are_the_summaries_of_the_same_seeds():
    t = run_table(seeds=3, labels=["pid"])
    row = t["rows"][0]
    direct = simulate("pid", seeds=range(3), keep_trajectories=False, landing_mode="paper_compat").metrics
    assert row["stable_runs"] == int(direct["stable"].sum()) == 3
    assert abs(row["fuel_used_kg"]["mean"] - direct["fuel_used_kg"].mean()) < 1e-12
    # three seeds are too few for an interval (at least 5)
    assert row["landing_error_xy_m"]["ci95"] is None
    assert row["landing_error_xy_m"]["interval"] == "too few seeds for an interval"
    assert row["landing_mode"]["requested"] == "paper_compat"


def test_markdown_carries_the_paper_values_and_names_what_cannot_fly(tmp_path, monkeypatch):
    paper = paper_results()
    t = {"seeds": [0], "rows": [
        {"scenario": "I", "runs": 1, "stable_runs": 1, "paper": paper["I"],
         **{m: {"mean": 1.0, "std": 0.0, "ci95": [1.0, 1.0]}
            for m in ("landing_error_xy_m", "fuel_used_kg", "rms_position_error_m")}},
        {"scenario": "III", "error": "controller_file missing"}]}
    md = markdown(t)
    assert f"{paper['I']['fuel_used_kg']:.3f}" in md and f"{paper['I']['rms_position_error_m']:.3f}" in md
    assert "| III | not flown: controller_file missing |" in md


def test_cli_writes_json_and_markdown(tmp_path, capsys):
    assert main(["paper-table", "--seeds", "1", "--scenario", "pid", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "table4.json").read_text())
    assert doc["rows"][0]["scenario"] == "pid" and doc["rows"][0]["runs"] == 1
    assert doc["landing_mode"]["requested"] == "paper_compat"
    assert (tmp_path / "table4.md").read_text().startswith("| scenario |")
    # the flight-test table beside it, from the same core (whatever touchdown metrics it reports)
    ft = json.loads((tmp_path / "flight_test.json").read_text())
    assert ft["landing_mode"]["requested"] == "flight_test" and ft["rows"][0]["runs"] == 1
    md = (tmp_path / "flight_test.md").read_text()
    assert md.startswith("| scenario | stable | tipped |") and "too few seeds for an interval" in md
    out = capsys.readouterr().out
    assert "Table 4 (eqs. 18-20, paper_compat mode)" in out and "Flight test (flight_test mode" in out


def test_paired_change_matches_scipy_paired_t_interval():
    import numpy as np
    from scipy import stats
    from vtvl.paper_table import paired_change
    rng = np.random.default_rng(7)
    base = rng.normal(0.2, 0.05, 20)
    x = base * 0.8 + rng.normal(0.0, 0.01, 20)
    c = paired_change(list(x), list(base))
    d = x - base
    lo, hi = stats.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
    assert abs(c["diff_mean"] - d.mean()) < 1e-12
    assert abs(c["diff_ci95"][0] - lo) < 1e-6 and abs(c["diff_ci95"][1] - hi) < 1e-6
    assert abs(c["rel_pct"] - 100 * d.mean() / base.mean()) < 1e-9
    # significance agrees with the paired t-test at 5 %
    assert c["significant"] == (stats.ttest_rel(x, base).pvalue < 0.05)


def test_comparisons_carry_the_papers_claims():
    from vtvl.paper_table import comparisons
    paper = paper_results()
    rows = [{"scenario": s, "seeds": [0, 1, 2], "per_seed": {m: [1.0, 2.0, 3.0 + k]
             for m in ("landing_error_xy_m", "fuel_used_kg", "rms_position_error_m")}}
            for k, s in enumerate(("I", "II", "IV"))]
    cs = {(c["scenario"], c["baseline"]): c for c in comparisons(rows, paper)}
    assert set(cs) == {("IV", "II"), ("IV", "I")}  # III was not flown
    # the paper's claims (results.json "claims"): IV vs II landing -72.1 %, fuel -7.36 %; IV vs I landing -82.1 %
    assert abs(cs[("IV", "II")]["metrics"]["landing_error_xy_m"]["paper_rel_pct"] + 72.1) < 0.1
    assert abs(cs[("IV", "II")]["metrics"]["fuel_used_kg"]["paper_rel_pct"] + 7.36) < 0.05
    assert abs(cs[("IV", "I")]["metrics"]["landing_error_xy_m"]["paper_rel_pct"] + 82.1) < 0.1
    # per-seed differences of IV - II: 0, 0, 1 -> mean 1/3
    assert abs(cs[("IV", "II")]["metrics"]["fuel_used_kg"]["diff_mean"] - 1 / 3) < 1e-12
    md = markdown({"seeds": [0, 1, 2], "rows": [], "comparisons": list(cs.values())})
    assert "| IV vs II |" in md and "-72.1 %" in md


def test_one_seed_has_no_interval_and_nothing_significant():
    import math
    from vtvl.paper_table import paired_change
    c = paired_change([0.1], [0.2])
    assert c["diff_mean"] == -0.1 and not c["significant"]
    assert all(math.isnan(v) for v in c["diff_ci95"] + c["rel_ci95_pct"])


# ---- landing modes and the flight-test table (synthetic flights: no core change needed) ----

import math  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from vtvl import paper_table  # noqa: E402
from vtvl.simulate import ScenarioRun  # noqa: E402
from vtvl.stats import TOO_FEW_SEEDS  # noqa: E402

# per scenario: touchdown error scale, fuel to touchdown, fuel over hover (the fake flights' truth)
FAKE = {"I": (0.05, 0.150, 0.004), "II": (0.08, 0.152, 0.006), "III": (0.06, 0.151, 0.005)}


def fake_simulate(calls, knows_landing_mode=True, reports_mode=True):
    """A stand-in for vtvl.simulate: deterministic per-seed metrics, common to the modes but for the mode."""
    def simulate(label, seeds=(0,), landing_mode=None, **kwargs):
        calls.append((label, landing_mode))
        if landing_mode is not None and not knows_landing_mode:
            raise paper_table._core.InputError("plant_options: unknown option 'landing_mode'")
        if label not in FAKE:
            raise paper_table._core.InputError(f"scenarios.{label}.controller_file: missing")
        err, fuel, excess = FAKE[label]
        runs = []
        for k in seeds:
            rng = np.random.default_rng(1000 + k)  # common random numbers: the seed's draw is shared
            u = rng.random(4)
            m = {"stable": True, "reason": "", "landing_error_xy_m": err * (1 + u[0]),
                 "fuel_used_kg": fuel + 0.02, "rms_position_error_m": 0.1 + u[1] / 100}
            if landing_mode == "flight_test" or (landing_mode is None and not knows_landing_mode):
                m.update(touchdown_error_xy_m=err * (0.5 + u[0]), touchdown_v_down_m_s=0.3 + 0.05 * (u[1] - 0.5),
                         detection_delay_s=0.05 + 0.02 * u[2], fuel_to_touchdown_kg=fuel + 0.001 * u[3],
                         fuel_excess_over_hover_kg=excess + 0.001 * (u[3] - 0.5),
                         rest_error_xy_m=err * (0.6 + u[0]), tipped=bool(k == 3 and label == "II"))
            if reports_mode and knows_landing_mode:
                m["landing_mode"] = landing_mode or "flight_test"
            runs.append({"seed": k, "metrics": m})
        return ScenarioRun(label, runs, {}, {"plant": "fake"})
    return simulate


def test_table4_flies_paper_compat_and_the_flight_test_table_flight_test(monkeypatch):
    calls = []
    monkeypatch.setattr(paper_table, "simulate", fake_simulate(calls))
    t4 = paper_table.run_table(seeds=6, labels=["I", "II"])
    ft = paper_table.run_flight_test_table(seeds=6, labels=["I", "II"])
    assert calls == [("I", "paper_compat"), ("II", "paper_compat"), ("I", "flight_test"), ("II", "flight_test")]
    assert t4["landing_mode"] == {"requested": "paper_compat", "flown": "paper_compat"}
    assert ft["landing_mode"] == {"requested": "flight_test", "flown": "flight_test"}
    assert "Landing mode: paper_compat." in paper_table.markdown(t4)
    assert "Landing mode: flight_test." in paper_table.flight_test_markdown(ft)


def test_a_core_without_landing_mode_still_flies_both_tables_and_says_so(monkeypatch):
    calls = []
    monkeypatch.setattr(paper_table, "simulate", fake_simulate(calls, knows_landing_mode=False))
    t4 = paper_table.run_table(seeds=5, labels=["I"])
    assert calls == [("I", "paper_compat"), ("I", None)]  # asked, refused, flown in the default
    assert t4["landing_mode"]["flown"] is None and "does not take landing_mode" in t4["landing_mode"]["note"]
    assert t4["rows"][0]["runs"] == 5
    assert "flown: the core default" in paper_table.markdown(t4)
    # a core that takes the option but reports no mode is named too
    calls.clear()
    monkeypatch.setattr(paper_table, "simulate", fake_simulate(calls, reports_mode=False))
    ft = paper_table.run_flight_test_table(seeds=5, labels=["I"])
    assert "report no landing_mode" in ft["landing_mode"]["note"]


def test_flight_test_table_summaries_tipped_count_and_paired_differences(monkeypatch):
    from scipy import stats
    monkeypatch.setattr(paper_table, "simulate", fake_simulate([]))
    ft = paper_table.run_flight_test_table(seeds=20, labels=["I", "II", "III", "IV"])
    rows = {r["scenario"]: r for r in ft["rows"]}
    assert "error" in rows["IV"]
    assert rows["II"]["tipped_runs"] == 1 and rows["I"]["tipped_runs"] == 0
    for label in ("I", "II", "III"):
        for m in ("touchdown_error_xy_m", "fuel_to_touchdown_kg", "rest_error_xy_m"):
            lo, hi = rows[label][m]["ci95"]
            assert 0 <= lo <= rows[label][m]["mean"] <= hi and rows[label][m]["interval"] == "bootstrap_percentile"
        assert rows[label]["touchdown_v_down_m_s"]["interval"] == "student_t"
    cs = {(c["scenario"], c["baseline"]): c for c in ft["comparisons"]}
    assert set(cs) == {("II", "I"), ("III", "II")}
    assert set(cs[("II", "I")]["metrics"]) == set(paper_table.FLIGHT_TEST_PAIRED)
    # the fake's II - I touchdown error is (0.08 - 0.05) (0.5 + u0) per seed: the paired t interval by hand
    u0 = np.array([np.random.default_rng(1000 + k).random(4)[0] for k in range(20)])
    d = 0.03 * (0.5 + u0)
    lo, hi = stats.t.interval(0.95, 19, loc=d.mean(), scale=stats.sem(d))
    v = cs[("II", "I")]["metrics"]["touchdown_error_xy_m"]
    assert v["diff_mean"] == pytest.approx(d.mean(), rel=1e-9) and v["diff_ci95"] == pytest.approx([lo, hi], rel=1e-9)
    assert v["significant"] and v["n"] == 20
    # fuel over hover: III - II = -0.001 kg exactly on every seed
    e = cs[("III", "II")]["metrics"]["fuel_excess_over_hover_kg"]
    assert e["diff_mean"] == pytest.approx(-0.001, abs=1e-12)
    md = paper_table.flight_test_markdown(ft)
    assert "| II | 20/20 | 1/20 |" in md and "| II vs I |" in md and "| III vs II |" in md
    assert "| IV | not flown:" in md


def test_paired_differences_use_the_seeds_both_scenarios_report():
    from vtvl.paper_table import comparisons
    nan = math.nan
    rows = [{"scenario": "I", "seeds": [0, 1, 2, 3], "per_seed": {"touchdown_error_xy_m": [0.1, 0.2, nan, 0.4]}},
            {"scenario": "II", "seeds": [0, 1, 2, 3], "per_seed": {"touchdown_error_xy_m": [0.2, 0.2, 0.3, nan]}}]
    c = comparisons(rows, {}, pairs=(("II", "I"),), metrics=("touchdown_error_xy_m", "fuel_to_touchdown_kg"))[0]
    assert set(c["metrics"]) == {"touchdown_error_xy_m"}  # nobody reports the fuel
    v = c["metrics"]["touchdown_error_xy_m"]
    assert v["n"] == 2 and v["diff_mean"] == pytest.approx(0.05)  # seeds 0 and 1: +0.1 and 0


def test_too_few_seeds_say_so_in_both_tables(monkeypatch):
    monkeypatch.setattr(paper_table, "simulate", fake_simulate([]))
    t4 = paper_table.run_table(seeds=3, labels=["I"])
    ft = paper_table.run_flight_test_table(seeds=3, labels=["I"])
    assert t4["rows"][0]["fuel_used_kg"]["ci95"] is None
    for md in (paper_table.markdown(t4), paper_table.flight_test_markdown(ft)):
        assert md.count(TOO_FEW_SEEDS) >= 3


def test_relative_interval_of_a_negative_baseline_stays_ordered():
    # fuel_excess_over_hover_kg is negative: dividing by its mean turns the interval round
    import numpy as np
    from scipy import stats
    from vtvl.paper_table import paired_change
    rng = np.random.default_rng(3)
    base = rng.normal(-1.3e-3, 5e-5, 20)
    x = base + rng.normal(1e-5, 2e-5, 20)
    c = paired_change(list(x), list(base))
    lo, hi = stats.t.interval(0.95, 19, loc=(x - base).mean(), scale=stats.sem(x - base))
    rel = sorted([100 * lo / base.mean(), 100 * hi / base.mean()])
    assert c["rel_ci95_pct"][0] <= c["rel_pct"] <= c["rel_ci95_pct"][1]
    assert np.allclose(c["rel_ci95_pct"], rel, rtol=1e-6)


def test_default_labels_and_seeds_table4_leaves_the_flight_test_tuned_labels_to_the_flight_test_table(monkeypatch):
    calls = []
    monkeypatch.setattr(paper_table, "simulate", fake_simulate(calls))
    t4 = paper_table.run_table(seeds=2, first_seed=100)
    flown4 = [label for label, _ in calls]
    # the shipped scenario file's labels, Table 4's order first; III-ft / IV-ft are the flight-test table's
    assert flown4[:6] == ["I", "II", "II-naive", "III", "IV", "pid"] and "III-ft" not in flown4
    assert t4["seeds"] == [100, 101]
    assert "Seeds: 100-101 (held out from the weight-tuning studies" in paper_table.markdown(t4)
    calls.clear()
    ft = paper_table.run_flight_test_table(seeds=2, first_seed=100)
    flown = [label for label, _ in calls]
    assert flown[:6] == ["I", "II", "III", "IV", "III-ft", "IV-ft"] and ft["seeds"] == [100, 101]
    # the fake has no III-ft: its row says why, and its pairs are left out, not faked
    rows = {r["scenario"]: r for r in ft["rows"]}
    assert "error" in rows["III-ft"] and "error" in rows["IV-ft"]
    assert {(c["scenario"], c["baseline"]) for c in ft["comparisons"]} == {("II", "I"), ("III", "II")}
