"""The study runner through the real executor path: analytic optima, failures, Pareto sets, resume."""
import json
import math
import os
import signal
import sqlite3
import subprocess
import time

import pytest

from vtvl.study import LocalExecutor, Store, create_study, run_study, run_task
from vtvl.study.pareto import dominates

from study_helpers import PYTHON, REPO, rosenbrock


@pytest.fixture(scope="module")
def local():
    with LocalExecutor(workers=2) as ex:
        yield ex


def test_slsqp_finds_the_constrained_rosenbrock_optimum(tmp_path, local):
    store = Store(tmp_path / "r.db")
    sid, _ = create_study(store, rosenbrock())
    events = []
    summary = run_study(store, sid, local, on_progress=events.append)
    (task,) = store.tasks(sid)
    r = task["result"]
    assert task["state"] == "complete" and r["feasible"] and r["optimizer"]["converged"]
    # known optimum of min Rosenbrock s.t. x^2 + y^2 <= 1
    assert r["design"]["x"] == pytest.approx(0.7864, abs=2e-3)
    assert r["design"]["y"] == pytest.approx(0.6177, abs=2e-3)
    assert r["objective"] == pytest.approx(0.045675, abs=1e-4)
    assert r["constraints"]["g"]["value"] <= 1 + 1e-6
    # every evaluation stored once; progress reported evaluations and iterations
    assert summary["evaluations"] == r["evaluations"] == store.count_evaluations(sid)
    its = [e for e in events if e["event"] == "iteration"]
    assert its and its[-1]["best_objective"] == pytest.approx(r["objective"])
    assert max(e["evaluations_done"] for e in events) == r["evaluations"]
    assert all(e["evaluations_total"] >= e["evaluations_done"] for e in events if "evaluations_total" in e)
    # COBYLA (derivative free) gets there too, on the same path
    doc = rosenbrock(optimizer={"algorithm": "LN_COBYLA", "max_evaluations": 3000, "ftol_rel": 1e-12,
                                "xtol_rel": 1e-10})
    sid2, _ = create_study(store, doc)
    run_study(store, sid2, local)
    r2 = store.tasks(sid2)[0]["result"]
    assert r2["design"]["x"] == pytest.approx(0.7864, abs=2e-3) and r2["feasible"]
    assert r2["objective"] == pytest.approx(0.045675, abs=1e-4)


def _unconstrained_rosenbrock(tmp_path, executor, evaluator: str, max_evaluations: int):
    """Rosenbrock from (0, 0) without the disc, with an analytic evaluator that fails towards (1, 1): run to
    its one task's end; the store, the study id and the task's result."""
    store = Store(tmp_path / f"{evaluator}.db")
    doc = rosenbrock(evaluator=f"vtvl.study.analytic:{evaluator}", constraints=[])
    doc["variables"][0]["initial"], doc["variables"][1]["initial"] = 0.0, 0.0
    doc["optimizer"] = {"max_evaluations": max_evaluations, "ftol_rel": 1e-8, "xtol_rel": 1e-8, "fd_step": 1e-6}
    sid, _ = create_study(store, doc)
    summary = run_study(store, sid, executor)
    assert summary["tasks"]["complete"] == 1
    return store, sid, store.tasks(sid)[0]["result"]


def test_failed_and_diverged_evaluations_are_infeasible_not_fatal(tmp_path, local):
    store, sid, r = _unconstrained_rosenbrock(tmp_path, local, "rosenbrock_failing", 60)
    assert r["feasible"] and r["design"]["x"] <= 0.9 and r["design"]["y"] <= 1.1
    statuses = {e["status"] for e in store.evaluations(sid)}
    assert "ok" in statuses and statuses & {"failed", "diverged"}
    bad = [e for e in store.evaluations(sid) if e["status"] != "ok"]
    assert all(e["error"] for e in bad)


def test_evaluations_a_dead_process_lost_are_counted_on_the_task_and_not_stored(tmp_path, local):
    """The simulator's process dies for x > 0.9 (os._exit, a segfault's stand-in): the pool breaks, the
    batch's unfinished evaluations come back lost. They are failed designs for this run only (not stored,
    so a later run computes them), the pool is rebuilt, the task goes on, and its result counts them."""
    store, sid, r = _unconstrained_rosenbrock(tmp_path, local, "rosenbrock_crashing", 40)
    assert r["run"]["lost"] > 0, "the optimizer reached x > 0.9 (the unconstrained optimum is (1, 1))"
    assert r["feasible"] and r["design"]["x"] <= 0.9
    stored = store.evaluations(sid)
    assert stored and all(e["status"] == "ok" for e in stored)
    assert not [e for e in stored if e["design"]["x"] > 0.9], "a crashed evaluation was stored"
    assert r["run"]["computed"] == len(stored)  # one task: each evaluation it computed stored once, none lost


def test_pareto_set_of_two_quadratics_is_non_dominated(tmp_path, local):
    doc = rosenbrock(evaluator="vtvl.study.analytic:two_quadratics", constraints=[],
                     objectives=[{"metric": "f1"}, {"metric": "f2"}])
    doc["pareto"] = {"weighted_sum": {"divisions": 4}, "epsilon": [{"minimize": "f1", "limits": {"f2": 0.5}}],
                     "reference_point": [1.5, 1.5]}
    doc["optimizer"] = {"max_evaluations": 50, "ftol_rel": 1e-10, "xtol_rel": 1e-8, "fd_step": 1e-6}
    store = Store(tmp_path / "p.db")
    sid, _ = create_study(store, doc)
    summary = run_study(store, sid, local)
    assert summary["tasks"]["complete"] == 6
    front = store.pareto_points(sid)
    objs = [(p["objectives"]["f1"], p["objectives"]["f2"]) for p in front]
    assert len(objs) >= 4
    for i, a in enumerate(objs):
        assert not any(dominates(b, a) for j, b in enumerate(objs) if j != i)
    for p in front:  # on the analytic front: y = 0, f2 = (1 - sqrt(f1))^2 (seed offsets cancel in the mean)
        assert abs(p["design"]["y"]) < 1e-3
        f1, f2 = p["objectives"]["f1"], p["objectives"]["f2"]
        assert f2 == pytest.approx((1 - math.sqrt(f1)) ** 2, abs=1e-4)
    eps = [t for t in store.tasks(sid) if t["spec"]["pareto"]["kind"] == "epsilon"][0]["result"]
    assert eps["objectives"]["f2"] <= 0.5 + 1e-5 and eps["objectives"]["f1"] == pytest.approx(
        (1 - math.sqrt(0.5)) ** 2, abs=1e-4)
    # hypervolume: points on the front give a staircase below the area the whole front dominates in
    # the box [0, 1.5]^2, which is 1.5 * 1.5 - integral_0^1 (1 - sqrt(t))^2 dt = 2.25 - 1/6
    hv = summary["hypervolume"]
    exact = 2.25 - 1.0 / 6.0
    assert summary["reference_point"] == [1.5, 1.5]
    assert 0.85 * exact < hv <= exact + 1e-9


def test_design_map_holds_every_evaluated_design_and_its_own_front(tmp_path, local):
    """The map of every design evaluated on all seeds: the task optima are in it, its non-dominated flags are
    right by brute force, and (two quadratics with a known front) its front lies on the analytic one."""
    from vtvl.study.pareto import hypervolume
    from vtvl.study.design_map import design_map
    doc = rosenbrock(evaluator="vtvl.study.analytic:two_quadratics", constraints=[],
                     objectives=[{"metric": "f1"}, {"metric": "f2"}])
    doc["pareto"] = {"weighted_sum": {"divisions": 2}, "reference_point": [1.5, 1.5]}
    doc["optimizer"] = {"max_evaluations": 30, "ftol_rel": 1e-10, "xtol_rel": 1e-8, "fd_step": 1e-6}
    store = Store(tmp_path / "m.db")
    sid, rs = create_study(store, doc)
    summary = run_study(store, sid, local)
    m = design_map(store, sid)
    designs = m["designs"]
    # one row per distinct design of the evaluations table on the training seeds (the held-out flights of
    # the baseline design are on the validation seeds only: not a training estimate)
    with sqlite3.connect(tmp_path / "m.db") as c:
        distinct = c.execute("SELECT COUNT(DISTINCT design_json) FROM evaluations WHERE study_id = ? AND seed IN "
                             "(0, 1)", (sid,)).fetchone()[0]
    assert len(designs) == distinct > len(store.tasks(sid))
    # the task optima are in the map with the same objectives
    for p in store.pareto_points(sid, non_dominated_only=False):
        hits = [d for d in designs if d["design"] == p["design"]]
        assert len(hits) == 1 and hits[0]["objectives"] == pytest.approx(p["objectives"], abs=1e-12)
    # dominance by brute force over the feasible designs
    feas = [d for d in designs if d["feasible"]]
    pts = [(d["objectives"]["f1"], d["objectives"]["f2"]) for d in feas]
    for d, a in zip(feas, pts):
        assert d["dominated"] == any(dominates(b, a) or (b == a and e is not d and feas.index(e) < feas.index(d))
                                     for e, b in zip(feas, pts))
    nd = [a for d, a in zip(feas, pts) if not d["dominated"]]
    # more points than the task optima, never less hypervolume; every point on or above the analytic front
    assert m["hypervolume"] == pytest.approx(hypervolume(nd, [1.5, 1.5]))
    assert m["hypervolume"] >= summary["hypervolume"] - 1e-12
    for f1, f2 in pts:
        assert f2 >= (1 - math.sqrt(min(f1, 1.0))) ** 2 - 1e-9
    # the report draws the map and says how many designs it holds
    from vtvl.study.report import build_report
    html = build_report(store, sid)
    assert f"<p id='design-map'>{len(designs)} designs evaluated on every seed" in html
    assert f"{len(feas)} feasible, {len(nd)} non-dominated" in html and "alt='design map f1 vs f2'" in html
    # and the CLI exports it
    import pandas as pd
    from vtvl.cli import main
    assert main(["study", "pareto", str(sid), "--db", str(tmp_path / "m.db"), "--designs",
                 "--csv", str(tmp_path / "map.csv")]) == 0
    df = pd.read_csv(tmp_path / "map.csv")
    assert len(df) == len(designs) and int((df["feasible"] & ~df["dominated"]).sum()) == len(nd)


def test_tiny_nmpc_weight_study_converges(tmp_path, local):
    """Two NMPC weights, two seeds, a 10 s flight of scenario I (real closed-loop evaluations)."""
    doc = {
        "schema": "vtvl.study/1", "name": "tiny-nmpc",
        "base": {"scenario_label": "I", "estimator": "truth", "nmpc_method": "rti", "duration_s": 10.0},
        "seeds": [0, 1], "validation_seeds": [2, 3],
        "variables": [
            {"name": "w_position_xy", "paths": ["controller.nmpc.weights.output.position[0]",
                                                "controller.nmpc.weights.output.position[1]"],
             "lower": 0.5, "upper": 10.0, "scale": "log"},
            {"name": "w_velocity", "paths": ["controller.nmpc.weights.output.velocity[0]",
                                             "controller.nmpc.weights.output.velocity[1]",
                                             "controller.nmpc.weights.output.velocity[2]"],
             "lower": 0.5, "upper": 10.0, "scale": "log"}],
        "objectives": [{"metric": "rms_position_error_m", "scale": 1.0}, {"metric": "fuel_used_kg", "scale": 0.03}],
        "constraints": [{"quantity": "qp_iterations_p99", "statistic": "max", "upper": 500}],
        "pareto": {"weighted_sum": {"weights": [[1, 0], [0.5, 0.5]]}},
        "optimizer": {"max_evaluations": 8, "ftol_rel": 1e-2, "xtol_rel": 1e-2, "fd_step": 0.02},
    }
    store = Store(tmp_path / "t.db")
    sid, _ = create_study(store, doc)
    summary = run_study(store, sid, local)
    assert summary["tasks"]["complete"] == 2
    for t in store.tasks(sid):
        r = t["result"]
        hist = [h["scalar"] for h in r["history"]]
        # vtvl's verdict, not NLopt's stop: converged exactly when the projected gradient is within tolerance
        c = r["convergence"]
        assert r["optimizer"]["converged"] == c["converged"] == (r["feasible"] and c["projected_gradient"]
                                                                  <= c["tolerance"])
        assert c["reason"] and c["gradients"] >= 1
        assert r["objective"] <= hist[0] + 1e-12  # never worse than the start
        assert math.isfinite(r["objective"])
    evals = store.evaluations(sid)
    assert evals and all(e["seed"] in (0, 1, 2, 3) for e in evals)
    assert {e["seed"] for e in evals if e["design"] == store.pareto_points(sid)[0]["design"]} == {0, 1, 2, 3}
    ok = [e for e in evals if e["status"] == "ok"]
    assert ok and all("qp_iterations_p99" in e["metrics"] and "solve_time_median_s" in e["metrics"] for e in ok)
    objs = [(p["objectives"]["rms_position_error_m"], p["objectives"]["fuel_used_kg"])
            for p in store.pareto_points(sid)]
    for i, a in enumerate(objs):
        assert not any(dominates(b, a) for j, b in enumerate(objs) if j != i)
    # solve times are reported beside the results, never in them
    for p in store.pareto_points(sid, non_dominated_only=False):
        assert "solve_time_median_s_mean" in p["reported"] and "qp_iterations_p99_max" in p["reported"]


def _kill_study_doc():
    doc = rosenbrock()
    # two tasks: an integer variable enumerated outside the continuous search
    doc["variables"].append({"name": "horizon", "path": "controller.nmpc.prediction_horizon", "type": "integer",
                             "values": [8, 9]})
    doc["optimizer"] = {"max_evaluations": 40, "ftol_rel": 1e-10, "xtol_rel": 1e-8, "fd_step": 1e-7}
    return doc


def _run_cli(study, db, log, wait=True):
    env = dict(os.environ, VTVL_STUDY_CALL_LOG=str(log), VTVL_STUDY_ANALYTIC_SLEEP_S="0.02")
    p = subprocess.Popen([PYTHON, "-m", "vtvl.study", "run", str(study), "--db", str(db), "--workers", "2",
                          "--quiet"], cwd=REPO, env=env, start_new_session=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    if wait:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err.decode()[-2000:]
    return p


def _rows(db):
    if not os.path.exists(db):
        return 0
    try:
        c = sqlite3.connect(db, timeout=5)
        return c.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def _calls(log):
    if not os.path.exists(log):
        return []
    return [json.dumps(json.loads(l), sort_keys=True) for l in open(log).read().splitlines() if l.strip()]


def test_killed_study_resumes_without_recomputing(tmp_path):
    study = tmp_path / "study.json"
    study.write_text(json.dumps(_kill_study_doc()))
    db, log1, log2 = tmp_path / "k.db", tmp_path / "calls1.log", tmp_path / "calls2.log"
    p = _run_cli(study, db, log1, wait=False)
    deadline = time.time() + 120
    while _rows(db) < 60 and time.time() < deadline and p.poll() is None:
        time.sleep(0.05)
    assert p.poll() is None, "the runner finished before it could be killed"
    os.killpg(p.pid, signal.SIGKILL)  # the runner and its worker processes
    p.wait()
    store = Store(db)
    after_kill = {(json.dumps({"design": e["design"], "seed": e["seed"]}, sort_keys=True)): e["eval_key"]
                  for e in store.evaluations(1)}
    assert 60 <= len(after_kill)
    assert store.get_study(1)["state"] != "complete"

    _run_cli(study, db, log2)
    calls2 = _calls(log2)
    assert not set(calls2) & set(after_kill), "a stored evaluation was computed again"
    assert len(calls2) == len(set(calls2)), "an evaluation was computed twice in one run"
    total = store.count_evaluations()
    assert total == len(after_kill) + len(calls2)
    keys = [r[0] for r in sqlite3.connect(db).execute("SELECT eval_key FROM evaluations")]
    assert len(keys) == len(set(keys)) == total
    assert store.get_study(1)["state"] == "complete"

    # the same study uninterrupted: same evaluations, same results
    db_ref, log_ref = tmp_path / "ref.db", tmp_path / "ref.log"
    _run_cli(study, db_ref, log_ref)
    ref = Store(db_ref)
    assert len(_calls(log_ref)) == ref.count_evaluations() == total
    got = {e["eval_key"]: e["metrics"] for e in store.evaluations(1)}
    want = {e["eval_key"]: e["metrics"] for e in ref.evaluations(1)}
    assert got == want
    for a, b in zip(store.tasks(1), ref.tasks(1)):
        assert a["task_key"] == b["task_key"] and a["state"] == b["state"] == "complete"
        for k in ("design", "z", "objective", "objectives", "feasible", "evaluations", "history"):
            assert a["result"][k] == b["result"][k], k
        assert a["result"]["optimizer"]["requests"] == b["result"]["optimizer"]["requests"]
    assert [p["design"] for p in store.pareto_points(1)] == [p["design"] for p in ref.pareto_points(1)]


def test_one_task_by_id_in_a_worker(tmp_path, local):
    """What the service's workers do: open the store, run ONE task by id."""
    store = Store(tmp_path / "w.db")
    doc = _kill_study_doc()
    doc["optimizer"]["max_evaluations"] = 10
    sid, _ = create_study(store, doc)
    t2 = store.tasks(sid)[1]
    res = run_task(Store(tmp_path / "w.db"), t2["task_id"], local, owner="worker-a")
    assert res is not None and store.get_task(t2["task_id"])["state"] == "complete"
    assert store.get_task(store.tasks(sid)[0]["task_id"])["state"] == "pending"
    assert run_task(store, t2["task_id"], local) is None  # complete: not claimable again
    assert len(store.pareto_points(sid, non_dominated_only=False)) == 1
