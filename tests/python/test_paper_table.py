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
