"""`vtvl paper-table`: the scenarios beside the paper's Table 4."""
import json

from vtvl.cli import main
from vtvl.paper_table import markdown, paper_results, run_table
from vtvl.simulate import simulate


def test_table_rows_are_the_summaries_of_the_same_seeds():
    t = run_table(seeds=3, labels=["pid"])
    row = t["rows"][0]
    direct = simulate("pid", seeds=range(3), keep_trajectories=False).metrics
    assert row["stable_runs"] == int(direct["stable"].sum()) == 3
    assert abs(row["fuel_used_kg"]["mean"] - direct["fuel_used_kg"].mean()) < 1e-12
    lo, hi = row["landing_error_xy_m"]["ci95"]
    assert lo <= direct["landing_error_xy_m"].mean() <= hi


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


def test_cli_writes_json_and_markdown(tmp_path):
    assert main(["paper-table", "--seeds", "1", "--scenario", "pid", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "table4.json").read_text())
    assert doc["rows"][0]["scenario"] == "pid" and doc["rows"][0]["runs"] == 1
    assert (tmp_path / "table4.md").read_text().startswith("| scenario |")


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
