"""Study files: refusals name the field path; design paths map values into the documents."""
import copy
import json

import pytest

import vtvl
from vtvl.study.model import StudyFileError, load_study, parse_path
from vtvl.study.plan import plan_tasks

from study_helpers import REPO, rosenbrock

CODESIGN = REPO / "jobs" / "studies" / "codesign.json"
PAPER_WEIGHTS = REPO / "jobs" / "studies" / "paper-weights.json"


def refused(doc) -> StudyFileError:
    with pytest.raises(StudyFileError) as e:
        load_study(doc)
    return e.value


def test_unknown_path_is_refused_with_the_field_path():
    doc = rosenbrock()
    doc["variables"][1]["path"] = "controller.nmpc.weights.output.positon[1]"
    e = refused(doc)
    assert e.path == "variables[1].path"
    assert "positon" in str(e)
    doc = rosenbrock()
    doc["variables"][0]["path"] = "vehicle.fuel.tanks[3].fraction"
    e = refused(doc)
    assert e.path == "variables[0].path" and "no index 3" in str(e)
    doc = rosenbrock()
    doc["variables"][0] = {"name": "x", "paths": ["controller.nmpc.weights.slack", "controller.nmpc.nope"],
                           "lower": 1, "upper": 2}
    assert refused(doc).path == "variables[0].paths[1]"


def test_empty_bound_is_refused_with_the_field_path():
    doc = rosenbrock()
    doc["variables"][1]["lower"], doc["variables"][1]["upper"] = 2.0, 2.0
    e = refused(doc)
    assert e.path == "variables[1].upper" and "empty bound" in str(e)
    doc["variables"][1]["lower"] = 3.0
    assert refused(doc).path == "variables[1].upper"


def test_non_numeric_weight_is_refused_with_the_field_path():
    doc = rosenbrock(objectives=[{"metric": "f"}, {"metric": "g"}], constraints=[])
    doc["pareto"] = {"weighted_sum": {"weights": [[1, 0], [0.5, "half"]]}}
    e = refused(doc)
    assert e.path == "pareto.weighted_sum.weights[1][1]"
    doc = rosenbrock()
    doc["variables"][0]["lower"] = "low"
    assert refused(doc).path == "variables[0].lower"
    doc = rosenbrock()
    doc["objectives"][0]["scale"] = "big"
    assert refused(doc).path == "objectives[0].scale"


def test_other_refusals():
    doc = rosenbrock()
    doc["variables"][0]["bogus"] = 1
    assert refused(doc).path == "variables[0].bogus"
    doc = rosenbrock()
    doc["variables"][0].update(scale="log", lower=0.0)
    assert refused(doc).path == "variables[0].lower"
    doc = rosenbrock(objectives=[{"metric": "f"}, {"metric": "g"}], constraints=[])
    doc["pareto"] = {"weighted_sum": {"weights": [[1, 0, 0]]}}
    assert refused(doc).path == "pareto.weighted_sum.weights[0]"
    doc = rosenbrock(evaluator="vtvl.study.evaluate:closed_loop")
    assert refused(doc).path == "objectives[0].metric"  # 'f' is not a flight metric
    doc = rosenbrock(evaluator="vtvl.study.evaluate:closed_loop", objectives=[{"metric": "solve_time_p99_s"}],
                     constraints=[])
    assert "repeatable" in str(refused(doc))


def test_parse_path():
    assert parse_path("controller.nmpc.weights.output.position[2]") == \
        ("controller", ["nmpc", "weights", "output", "position", 2])
    assert parse_path("vehicle.fuel.tanks[1].fraction") == ("vehicle", ["fuel", "tanks", 1, "fraction"])
    for bad in ("scenario.duration_s", "vehicle", "vehicle..x", "vehicle.x[a]"):
        with pytest.raises(ValueError):
            parse_path(bad)


def test_design_documents_engine_count_tanks_ties_and_scale():
    rs = load_study(CODESIGN)
    # the study creates the forward and aft tanks and drops the measured dry totals
    tanks = rs.vehicle["fuel"]["tanks"]
    assert [t["name"] for t in tanks] == ["forward", "aft"]
    assert not any(k.startswith(("dry", "cg_dry", "inertia_dry")) for k in rs.vehicle["mass"])
    values = {"engines": 3, **rs.initial_values()}
    values.update(fuel_kg=0.6, aft_fraction=0.25, inertia_scale=1.1)
    docs = rs.design_documents(values)
    v = docs["vehicle"]
    assert v["engines"]["count"] == 3 and isinstance(v["engines"]["count"], int)
    assert v["fuel"]["initial_kg"] == 0.6
    assert v["fuel"]["tanks"][1]["fraction"] == 0.25 and v["fuel"]["tanks"][0]["fraction"] == 0.75
    base_J = rs.vehicle["mass"]["structure"]["inertia_about_own_cg_kgm2"]
    J = v["mass"]["structure"]["inertia_about_own_cg_kgm2"]
    assert J[1][1] == pytest.approx(1.1 * base_J[1][1]) and J[1][2] == pytest.approx(1.1 * base_J[1][2])
    assert rs.vehicle["engines"]["count"] == 2  # the base is untouched
    # the core takes the modified vehicle: three engines on the ring, the CG moved aft by the fuel split
    model = vtvl.load_vehicle(v)
    assert model.engine_count == 3
    fwd = rs.design_documents({**values, "aft_fraction": 0.0})["vehicle"]
    aft = rs.design_documents({**values, "aft_fraction": 1.0})["vehicle"]
    cg_f = vtvl.mass_properties(fwd)["cg_body_m"][0]
    cg_a = vtvl.mass_properties(aft)["cg_body_m"][0]
    assert cg_f > cg_a  # body +x points up: the aft tank lowers the CG
    trim = vtvl.hover_trim(v)
    assert trim["thrust_to_weight"] > vtvl.hover_trim(rs.vehicle)["thrust_to_weight"]
    # engine count 2..4 enumerated, one task per count and Pareto point
    keys = [k for k, _ in plan_tasks(rs)]
    assert {k.split("|")[0] for k in keys} == {"engines=2", "engines=3", "engines=4"}
    assert len(keys) == len(set(keys))


def test_shipped_studies_load():
    for path in (CODESIGN, PAPER_WEIGHTS):
        rs = load_study(path)
        ctrl = rs.design_documents({**{v.name: v.values[0] for v in rs.study.integers}, **rs.initial_values()})
        vtvl.load_controller(ctrl["controller"])
        vtvl.load_vehicle(ctrl["vehicle"])
    pw = load_study(PAPER_WEIGHTS)
    assert pw.study.base.scenario_label == "II"
    assert pw.scenario["scenarios"]["II"]["plant"] == "mismatch"
    assert any(b.path == "controller.nmpc.weights.slack" for v in pw.study.variables for b in v.bindings())


def test_resolved_study_is_self_contained_and_hash_stable(tmp_path):
    rs = load_study(CODESIGN)
    again = load_study(json.loads(json.dumps(rs.resolved_doc)))
    assert again.hash == rs.hash
    doc = copy.deepcopy(rs.resolved_doc)
    doc["seeds"] = [5]
    assert load_study(doc).hash != rs.hash


def test_landing_mode_reaches_the_flights_and_a_touchdown_metric_needs_a_touchdown(tmp_path):
    from vtvl.study.evaluate import closed_loop
    from vtvl.study.problem import TaskProblem
    from vtvl.study.plan import create_study
    from vtvl.study.store import Store
    doc = json.loads(PAPER_WEIGHTS.read_text())
    assert doc["base"]["landing_mode"] == "paper_compat"
    doc["objectives"][1]["metric"] = "touchdown_error_xy_m"
    with pytest.raises(StudyFileError) as err:
        load_study(copy.deepcopy(doc), base_dir=REPO / "jobs" / "studies")
    e = str(err.value)
    assert "objectives[1].metric" in e and "paper_compat flies no touchdown" in e
    doc["base"]["landing_mode"] = "flight_test"
    doc["base"]["duration_s"] = 4.0
    rs = load_study(doc, base_dir=REPO / "jobs" / "studies")
    store = Store(tmp_path / "s.db")
    sid, _ = create_study(store, rs)
    problem = TaskProblem(rs, store.tasks(sid)[0], store, sid, executor=None)
    case, case_hash = problem._case(rs.baseline_values(), rs.base_documents())
    assert case["landing_mode"] == "flight_test"
    m = closed_loop(case, 100)
    assert m["landing_mode"] == "flight_test" and "touchdown_error_xy_m" in m
    # the same design in paper_compat: another evaluation key, a flight without the touchdown metrics
    doc["base"]["landing_mode"] = "paper_compat"
    doc["objectives"][1]["metric"] = "landing_error_xy_m"
    rs2 = load_study(doc, base_dir=REPO / "jobs" / "studies")
    case2, hash2 = TaskProblem(rs2, store.tasks(sid)[0], store, sid, executor=None)._case(
        rs2.baseline_values(), rs2.base_documents())
    assert hash2 != case_hash and closed_loop(case2, 100)["landing_mode"] == "paper_compat"
    # a study that leaves the mode to the scenario file keeps its evaluation keys: no landing_mode in the case
    doc["base"]["landing_mode"] = ""
    rs3 = load_study(doc, base_dir=REPO / "jobs" / "studies")
    case3, _ = TaskProblem(rs3, store.tasks(sid)[0], store, sid, executor=None)._case(
        rs3.baseline_values(), rs3.base_documents())
    assert "landing_mode" not in case3
