"""The published tuned files (jobs/tuned/) and the scenario labels that fly them: each file's provenance
agrees with the study results committed beside it (jobs/results/) and with the held-out export rule."""
import json

import pytest

from vtvl import _core

from study_helpers import REPO

SCENARIO = REPO / "jobs" / "paper" / "scenario.json"
TUNED = REPO / "jobs" / "tuned"
RESULTS = REPO / "jobs" / "results"


def _prov(path):
    doc = json.loads(path.read_text())
    return doc, json.loads(doc["provenance_note"])


@pytest.mark.parametrize("label, file", [("III", "paper-weights.controller.json"),
                                         ("IV", "paper-weights.controller.json"),
                                         ("III-ft", "paper-weights.flight-test.controller.json"),
                                         ("IV-ft", "paper-weights.flight-test.controller.json")])
def test_each_tuned_label_flies_its_study_file(label, file):
    case = _core.scenario_case(SCENARIO.read_text(), label, str(SCENARIO))
    assert case["controller_file"] == f"../tuned/{file}" and (TUNED / file).exists()
    assert case["plant"] == ("mismatch" if label.startswith("III") else "ideal")


@pytest.mark.parametrize("study, file", [("paper-weights", "paper-weights.controller.json"),
                                         ("paper-weights-flight-test", "paper-weights.flight-test.controller.json")])
def test_a_tuned_file_is_what_its_study_result_says(study, file):
    doc, prov = _prov(TUNED / file)
    summary = json.loads((RESULTS / study / "summary.json").read_text())
    assert prov["study"] == summary["study"] == study
    verdict = summary["export_verdict"]
    assert prov["export_verdict"]["export"] == verdict["export"] and not prov["forced"]
    (task,) = [t for t in summary["tasks"] if t["task_id"] == summary["selected_task"]]
    assert prov["design"] == pytest.approx(task["result"]["design"], rel=1e-15)
    assert prov["heldout"]["metrics"] == task["result"]["heldout"]["metrics"]
    assert len(prov["heldout"]["seeds"]) >= 20 and len(prov["training_seeds"]) >= 10
    assert not set(prov["heldout"]["seeds"]) & set(prov["training_seeds"])
    weights = doc["nmpc"]["weights"]
    initial = json.loads((REPO / "jobs" / "paper" / "controller.json").read_text())["nmpc"]["weights"]
    if verdict["export"]:  # the optimum, written: its weights are the design's, not the initial ones
        assert prov["baseline_kept"] is False and weights != initial
        assert weights["output"]["position"][0] == pytest.approx(prov["design"]["w_position_xy"], rel=1e-12)
        assert weights["slack"] == pytest.approx(prov["design"]["w_slack"], rel=1e-12)
    else:  # refused on the held-out seeds: the initial weights kept, the refused optimum named
        assert prov["baseline_kept"] is True and weights == initial and "BASELINE" in doc["notes"]


def test_the_codesign_files_are_the_study_results_verdict():
    summary = json.loads((RESULTS / "codesign" / "summary.json").read_text())
    vdoc, vprov = _prov(TUNED / "codesign.vehicle.json")
    cdoc, cprov = _prov(TUNED / "codesign.controller.json")
    assert vprov == cprov and vprov["study"] == summary["study"] == "codesign"
    assert vprov["export_verdict"]["export"] == summary["export_verdict"]["export"]
    assert vprov["task_id"] == summary["selected_task"]
    design = vprov["written_design"] if vprov["baseline_kept"] else vprov["design"]
    assert vdoc["engines"]["count"] == design["engines"]
    assert vdoc["fuel"]["initial_kg"] == pytest.approx(design["fuel_kg"], rel=1e-12)
    assert cdoc["nmpc"]["weights"]["output"]["position"][0] == pytest.approx(design["w_position_xy"], rel=1e-12)
    # the vehicle and controller the core accepts
    import vtvl
    vtvl.load_vehicle(str(TUNED / "codesign.vehicle.json"))
    vtvl.load_controller(str(TUNED / "codesign.controller.json"))
