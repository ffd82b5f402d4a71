"""The Dask executor on a real scheduler and two workers (subprocesses on 127.0.0.1) gives the
local executor's results, bit for bit."""
import json
import os
import subprocess
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("dask.distributed")

from vtvl.study import DaskExecutor, LocalExecutor, Store, create_study, run_study  # noqa: E402
from vtvl.study.evaluate import evaluate_one  # noqa: E402

from study_helpers import PYTHON, REPO, rosenbrock  # noqa: E402

DASK = str(Path(PYTHON).with_name("dask"))


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    d = tmp_path_factory.mktemp("dask")
    sched_file = d / "scheduler.json"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file)], cwd=REPO, env=env,
                              stdout=subprocess.DEVNULL, stderr=open(d / "scheduler.log", "w"))]
    try:
        deadline = time.time() + 60
        while not sched_file.exists() and time.time() < deadline:
            time.sleep(0.1)
        assert sched_file.exists(), (d / "scheduler.log").read_text()
        for i in range(2):
            procs.append(subprocess.Popen([DASK, "worker", "--scheduler-file", str(sched_file), "--nworkers", "1",
                                           "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"],
                                          cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                                          stderr=open(d / f"worker{i}.log", "w")))
        ex = DaskExecutor(str(sched_file))
        ex.client.wait_for_workers(2, timeout=90)
        ex.workers = 2
        yield ex
        ex.close()
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def _results(store, sid):
    return [(t["task_key"], t["result"]["design"], t["result"]["objective"], t["result"]["history"])
            for t in store.tasks(sid)]


def test_dask_study_equals_local_study(tmp_path, cluster):
    doc = rosenbrock()
    doc["variables"].append({"name": "horizon", "path": "controller.nmpc.prediction_horizon", "type": "integer",
                             "values": [8, 9]})
    doc["optimizer"] = {"max_evaluations": 30, "ftol_rel": 1e-10, "xtol_rel": 1e-8, "fd_step": 1e-7}
    a, b = Store(tmp_path / "dask.db"), Store(tmp_path / "local.db")
    sa, _ = create_study(a, doc)
    sb, _ = create_study(b, doc)
    run_study(a, sa, cluster)
    with LocalExecutor(workers=2) as ex:
        run_study(b, sb, ex)
    assert _results(a, sa) == _results(b, sb)
    ea = {e["eval_key"]: e["metrics"] for e in a.evaluations(sa)}
    eb = {e["eval_key"]: e["metrics"] for e in b.evaluations(sb)}
    assert ea == eb and len(ea) > 0
    assert {e["worker"] for e in a.evaluations(sa)} != {e["worker"] for e in b.evaluations(sb)}


def test_dask_closed_loop_flights_equal_local_flights(cluster):
    """Real flights (PID baseline, 10 s): the same bits wherever they run."""
    scenario = json.loads((REPO / "jobs" / "paper" / "scenario.json").read_text())
    scenario["duration_s"] = 10.0
    vehicle = json.loads((REPO / "jobs" / "paper" / "vehicle.json").read_text())
    controller = json.loads((REPO / "jobs" / "paper" / "controller.json").read_text())
    jobs = [{"key": f"k{s}", "evaluator": "vtvl.study.evaluate:closed_loop", "seed": s,
             "case": {"vehicle": vehicle, "controller": controller, "scenario": scenario, "scenario_label": "pid",
                      "estimator": "truth", "nmpc_method": "", "compute_delay_s": 0.01, "design": {}}}
            for s in range(4)]
    remote = {r["key"]: r for r in cluster.run(jobs)}
    with LocalExecutor(workers=2) as ex:
        local = {r["key"]: r for r in ex.run(jobs)}
    inline = {j["key"]: evaluate_one(j) for j in jobs}
    for k in inline:
        assert remote[k]["status"] == local[k]["status"] == "ok"
        strip = lambda m: {n: v for n, v in m.items() if not n.startswith("solve_time")}  # noqa: E731
        assert strip(remote[k]["metrics"]) == strip(local[k]["metrics"]) == strip(inline[k]["metrics"])
