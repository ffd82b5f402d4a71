"""Issue 19, findings 1 and 6: cancel and SIGTERM stop a long flight inside it; a time limit per
evaluation; pool processes die with their worker.

Real `vtvl worker` processes (inline and with a local process pool) flying
real closed-loop flights (the paper's scenario I, NMPC + truth state, made
600 s long) on a real SQLite file. No LCM, so no network namespace is
needed. The checks are against what a finished flight would have left: a
stored evaluation (there must be none), and the simulated time at which the
core says it stopped (far below the 600 s of the flight). The waits are hang
guards only.
"""
from __future__ import annotations

import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "service")]

from e2e_helpers import Cluster, wait_for  # noqa: E402

from vtvl.study.plan import create_study  # noqa: E402
from vtvl.study.store import Store  # noqa: E402

FLIGHT_S = 600.0


def long_flight_study(name: str, seeds=(0,)) -> dict:
    return {
        "schema": "vtvl.study/1", "name": name,
        "base": {"scenario_label": "I", "estimator": "truth", "duration_s": FLIGHT_S},
        "seeds": list(seeds), "validation_seeds": [101, 102],  # few held-out flights: each runs to its limit
        "variables": [{"name": "w", "path": "controller.nmpc.weights.output.position[0]", "mode": "scale",
                       "lower": 0.5, "upper": 2.0, "initial": 1.0}],
        "objectives": [{"metric": "fuel_used_kg"}],
        "pareto": {"weighted_sum": {"weights": [[1]]}},
        "optimizer": {"algorithm": "LN_COBYLA", "max_evaluations": 1},
    }


def flight_under_way(calls: Path) -> bool:
    """The evaluator wrote its line (VTVL_STUDY_CALL_LOG): the flight has started."""
    return calls.exists() and calls.read_text().count("\n") >= 1


def stopped_at(log: str) -> float:
    m = re.search(r"flight stopped by the caller at t = ([0-9.]+) s", log)
    assert m, log[-2000:]
    return float(m.group(1))


@pytest.mark.parametrize("pool", [False, True], ids=["inline", "process-pool"])
def test_cancel_stops_a_long_flight_inside_it(tmp_path, pool):
    c = Cluster(tmp_path, lcm_url=None)
    store = Store(c.db)
    sid, _ = create_study(store, long_flight_study("cancel-flight"))
    calls = tmp_path / "calls.log"
    env = {"VTVL_STUDY_CALL_LOG": str(calls)}
    try:
        w = c.start_worker("w", env, lease_s=60) if not pool else _pool_worker(c, "w", env=env)
        wait_for(lambda: flight_under_way(calls), timeout_s=300, what="the flight to start")
        time.sleep(0.5)  # well inside it: the flight takes several seconds of wall time
        assert store.cancel_study(sid) is None
        wait_for(lambda: store.tasks(sid)[0]["state"] != "running", timeout_s=300, what="the task to end")
        assert w.term() == 0
        log = w.text()
    finally:
        c.close()
    (t,) = store.tasks(sid)
    assert t["state"] == "failed" and t["error"] == "cancelled"
    assert store.count_evaluations(sid) == 0, "a flight cut short is no result: nothing stored"
    assert stopped_at(log) < FLIGHT_S / 4, "the flight stopped well before its simulated end"
    assert store.pareto_points(sid, non_dominated_only=False) == []


def _pool_worker(c: Cluster, name: str, lease_s: float = 60, extra=(), env=None):
    from e2e_helpers import PYTHON, Proc
    args = [PYTHON, "-m", "vtvl.cli", "worker", "--db", c.db, "--workers", "1", "--lease", str(lease_s),
            "--heartbeat", "0.3", "--poll", "0.1", "--name", name, "--max-attempts", "5", *extra]
    w = Proc(name, args, c.dir, env)
    c.procs.append(w)
    return w


def test_sigterm_stops_a_long_flight_and_gives_the_task_back(tmp_path):
    c = Cluster(tmp_path, lcm_url=None)
    store = Store(c.db)
    sid, _ = create_study(store, long_flight_study("sigterm-flight"))
    calls = tmp_path / "calls.log"
    try:
        w = _pool_worker(c, "w", env={"VTVL_STUDY_CALL_LOG": str(calls)})
        wait_for(lambda: flight_under_way(calls), timeout_s=300, what="the flight to start")
        time.sleep(0.5)
        assert w.term(timeout_s=120) == 0
        log = w.text()
    finally:
        c.close()
    (t,) = store.tasks(sid)
    assert t["state"] == "pending" and t["attempts"] == 0 and t["lease_owner"] is None, t
    assert store.count_evaluations(sid) == 0
    assert "released (shutdown)" in log
    assert stopped_at(log) < FLIGHT_S / 4


def test_an_evaluation_over_its_time_limit_fails_and_the_study_goes_on(tmp_path):
    c = Cluster(tmp_path, lcm_url=None)
    store = Store(c.db)
    sid, _ = create_study(store, long_flight_study("time-limit"))
    try:
        w = c.start_worker("w", lease_s=60, extra=["--eval-time-limit", "1"])
        wait_for(lambda: store.tasks(sid)[0]["state"] not in ("pending", "running"), timeout_s=300,
                 what="the task to end")
        assert w.term() == 0
    finally:
        c.close()
    evs = store.evaluations(sid)
    assert evs and all(e["status"] == "failed" and "time limit of 1 s" in e["error"] for e in evs), evs
    assert all(e["wall_time_s"] < 30 for e in evs), "stopped near its limit, not at the flight's end"
    (t,) = store.tasks(sid)
    assert t["state"] == "complete" and t["result"]["feasible"] is False


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            children.setdefault(ppid, []).append(int(d))
    out, todo = set(), [pid]
    while todo:
        for ch in children.get(todo.pop(), []):
            if ch not in out:
                out.add(ch)
                todo.append(ch)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")  # a zombie has ended; only its exit status is left


def test_kill9_of_a_worker_leaves_none_of_its_pool_processes(tmp_path):
    """24 queued flights of ~10 s on 2 pool processes: before, they ran on for minutes after the kill."""
    c = Cluster(tmp_path, lcm_url=None)
    store = Store(c.db)
    create_study(store, long_flight_study("kill9-pool", seeds=range(24)))
    try:
        w = _pool_worker(c, "w", extra=["--workers", "2"])
        wait_for(lambda: "claimed task" in w.text(), timeout_s=120, what="the claim")
        # the pool is up: two evaluation processes, the forkserver they come from, the resource tracker
        kids = wait_for(lambda: (lambda d: d if len(d) >= 4 else None)(_descendants(w.pid)), timeout_s=120,
                        what="the pool's processes")
        time.sleep(1.0)
        os.kill(w.pid, signal.SIGKILL)
        w.p.wait(10)
        wait_for(lambda: not any(_alive(p) for p in kids), timeout_s=60, every_s=0.1,
                 what="the pool's processes to end with their worker")
        left = [p for p in kids if _alive(p)]
    finally:
        c.close()
    assert len(kids) >= 4 and left == []
