"""The one task lifecycle on the in-process path (`vtvl study run`, `vtvl regress`), on a real SQLite store:
a cancel stops the running task, a refused result is not done, a dead local lease is reset with its event.

The store is changed from inside the run at known points (the optimizer's progress events), so each case
happens at the same place of the run every time; what the tests check is what the store holds afterwards.
"""
import os
import socket
import subprocess

from vtvl.study import InlineExecutor, Store, create_study, run_study, run_task
from vtvl.study.lifecycle import TaskRunner
from vtvl.study.runner import release_dead_local_leases
from vtvl.study.store import public_state

from study_helpers import rosenbrock


def two_task_doc() -> dict:
    doc = rosenbrock()
    doc["variables"].append({"name": "horizon", "path": "controller.nmpc.prediction_horizon", "type": "integer",
                             "values": [8, 9]})
    return doc


def test_a_study_cancelled_while_it_runs_in_process_stops_its_tasks_and_records_the_cancel(tmp_path):
    db = tmp_path / "c.db"
    store = Store(db)
    sid, _ = create_study(store, two_task_doc())
    first, second = store.tasks(sid)
    canceller = Store(db)  # another client (the service's DELETE) on the same file
    events = []

    def on_progress(ev):
        events.append(ev)
        if ev["event"] == "iteration" and ev["iteration"] == 2 and not canceller.is_cancelled(sid):
            assert canceller.cancel_study(sid) is None

    with InlineExecutor() as ex:
        summary = run_study(store, sid, ex, on_progress=on_progress, owner="local")
    # the running task stopped at its next check and ended as cancelled; the pending one never started
    t1, t2 = store.get_task(first["task_id"]), store.get_task(second["task_id"])
    assert (t1["state"], t1["error"], t1["lease_owner"], t1["result"]) == ("failed", "cancelled", None, None)
    assert (t2["state"], t2["error"], t2["attempts"]) == ("failed", "cancelled", 0)
    assert public_state(store.get_study(sid)) == "cancelled"
    kinds = [(e["kind"], e["task_id"], e["data"].get("error")) for e in store.events(sid)]
    assert ("study_cancelled", None, None) in kinds
    assert kinds[-1] == ("task_failed", first["task_id"], "cancelled")
    assert [k for k in kinds if k[0] == "task_start"] == [("task_start", first["task_id"], None)]
    # nothing of the abandoned optimizer but the evaluations of the two requests it made before the cancel
    assert store.pareto_points(sid, non_dominated_only=False) == []
    assert summary["run"]["computed"] == 0 and summary["tasks"]["failed"] == 2
    iterations = [e["iteration"] for e in events if e["event"] == "iteration"]
    assert max(iterations) == 2, "the task went on after the cancel"
    assert store.count_evaluations(sid) == 2 * 3 * 2  # 2 SLSQP requests: a point, its 2 FD neighbours, x 2 seeds
    stopped = [e for e in events if e["event"] == "task_stopped"]
    assert [(e["task_id"], e["state"], e["reason"]) for e in stopped] == [(first["task_id"], "cancelled",
                                                                            "cancelled")]
    assert not [e for e in events if e["event"] == "task_done"]


def _cobyla_doc(max_evaluations: int) -> dict:
    doc = rosenbrock(optimizer={"algorithm": "LN_COBYLA", "max_evaluations": max_evaluations,
                                "ftol_rel": 1e-14, "xtol_rel": 1e-14})
    doc["variables"][0]["initial"] = doc["variables"][1]["initial"] = 0.0  # feasible from the start
    return doc


def test_a_result_the_store_refuses_after_the_lease_was_lost_is_not_done(tmp_path):
    """The lease goes to another owner after the task's last evaluations (the held-out validation after the
    optimizer's last request): no check comes after it, so the store's complete_task is what refuses the
    result, and the runner must not count it."""
    n = 4
    db = tmp_path / "l.db"
    store = Store(db)
    sid, _ = create_study(store, _cobyla_doc(n))
    (t,) = store.tasks(sid)
    thief = Store(db)
    stolen = []

    def on_progress(ev):  # after the last batch: the lease (expired, never renewed) goes to another worker
        if ev["event"] == "heldout":
            stolen.append(thief.claim_task("thief", 600, task_id=t["task_id"]))

    with InlineExecutor() as ex:
        runner = TaskRunner(store, ex, "victim", lease_s=-1.0, heartbeat_s=3600, watch_s=3600)
        task = runner.claim(study_id=sid)
        out = runner.run(task, on_progress)
    assert stolen and stolen[0] is not None and stolen[0]["lease_owner"] == "thief"
    assert out.state == "lost" and not out.done and out.reason == "lease lost before the result was stored"
    assert out.result is not None and out.result["optimizer"]["requests"] == n  # the optimizer did finish
    after = store.get_task(t["task_id"])
    assert (after["state"], after["lease_owner"], after["result"]) == ("running", "thief", None)
    assert store.pareto_points(sid, non_dominated_only=False) == []  # stored with the result, or not at all
    assert [e["kind"] for e in store.events(sid)] == ["task_start", "task_start"]

    # run_task / run_study: a refused result is None, and a study's run does not count its evaluations
    sid2, _ = create_study(store, {**_cobyla_doc(n), "name": "refused-2"})
    (t2,) = store.tasks(sid2)

    def steal(ev):
        if ev["event"] == "iteration" and ev["iteration"] == n:
            assert thief.release_task(t2["task_id"], "victim") and thief.claim_task("thief", 600,
                                                                                    task_id=t2["task_id"])

    with InlineExecutor() as ex:
        summary = run_study(store, sid2, ex, on_progress=steal, owner="victim")
    assert summary["run"]["computed"] == 0 and summary["tasks"]["running"] == 1 and summary["pareto"] == []
    assert store.get_task(t2["task_id"])["lease_owner"] == "thief"
    with InlineExecutor() as ex:
        assert run_task(store, t2["task_id"], ex, owner="victim") is None  # not claimable: the thief holds it


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def test_the_lease_of_a_dead_local_process_is_reset_by_the_store_with_its_event(tmp_path):
    store = Store(tmp_path / "d.db")
    sid, _ = create_study(store, two_task_doc())
    host = socket.gethostname()
    dead, alive = f"{host}:{_dead_pid()}", f"{host}:{os.getpid()}"
    t_dead = store.claim_task(dead, 600, study_id=sid)
    t_alive = store.claim_task(alive, 600, study_id=sid)
    mark = store.last_event_id(sid)
    assert release_dead_local_leases(store, sid) == 1
    reset = store.get_task(t_dead["task_id"])
    assert (reset["state"], reset["lease_owner"], reset["lease_expires_at"]) == ("pending", None, None)
    assert reset["attempts"] == 1, "the killed run spent its attempt"
    assert store.get_task(t_alive["task_id"])["lease_owner"] == alive  # a live process keeps its lease
    (ev,) = store.events(sid, mark)
    assert (ev["kind"], ev["task_id"], ev["data"]["owner"]) == ("task_released", t_dead["task_id"], dead)
    assert "is gone" in ev["data"]["reason"]
    assert release_dead_local_leases(store, sid) == 0  # once
    # the reset task runs again in this process and completes
    store.release_task(t_alive["task_id"], alive)
    with InlineExecutor() as ex:
        summary = run_study(store, sid, ex)
    assert summary["tasks"]["complete"] == 2 and summary["run"]["computed"] > 0
    assert store.get_task(t_dead["task_id"])["attempts"] == 2


def test_a_late_stop_from_a_finished_task_does_not_reach_the_next_task_on_the_same_executor(tmp_path):
    """A worker runs its tasks one after another on one executor. The heartbeat thread of a finished task
    may still be in its watch() - under load it is - and see the completed task as "lease lost": its stop
    must not reach the next task's evaluations, which would come back lost, be taken for failed designs and
    send the next task's optimizer elsewhere, silently (a CI run of test_concurrency.py found this)."""
    db = tmp_path / "late.db"
    store = Store(db)
    sid, _ = create_study(store, two_task_doc())
    guards, late = [], []

    def on_progress(ev):
        if runner.guard is not None and runner.guard not in guards:
            guards.append(runner.guard)
        # inside the second task's first batch: the first task's heartbeat, late, asks its guard to stop
        if ev["event"] == "evaluation" and len(guards) == 2 and not late:
            late.append(guards[0])
            guards[0].request_stop("lease lost")

    with InlineExecutor() as ex:
        runner = TaskRunner(store, ex, "w", heartbeat_s=3600, watch_s=3600)
        outs = [runner.run(runner.claim(study_id=sid), on_progress) for _ in range(2)]
    assert late and [o.state for o in outs] == ["complete", "complete"]
    second = outs[1].result
    assert second["constraints"]["evaluations_ok"]["value"] == second["constraints"]["evaluations_ok"]["of"]
    # the same study in a store of its own, nobody stopping anything: the same path, the same evaluations
    ref = Store(tmp_path / "ref.db")
    rsid, _ = create_study(ref, two_task_doc())
    with InlineExecutor() as ex:
        run_study(ref, rsid, ex, owner="ref")
    by_key = {t["task_key"]: t["result"] for t in ref.tasks(rsid)}
    for out in outs:
        r = by_key[out.result["task_key"]]
        assert out.result["history"] == r["history"] and out.result["z"] == r["z"]
    assert store.count_evaluations(sid) == ref.count_evaluations(rsid)


def test_retire_waits_for_a_stop_under_way_and_a_retired_guard_stops_nothing():
    """The window the test above cannot hit: a stop on the heartbeat thread already inside the executor's
    stop() when the runner retires the guard. retire() returns only after that stop is through (the next
    task's run then clears it); after retire() no stop reaches the executor. A signal handler asking for a
    stop on the thread that holds the guard's lock does not deadlock (the lock is re-entrant)."""
    import threading
    import time as _time

    from vtvl.study.lifecycle import GuardedExecutor

    class Inner:
        workers = 1

        def __init__(self):
            self.entered, self.release, self.stops = threading.Event(), threading.Event(), 0

        def stop(self):
            self.stops += 1
            self.entered.set()
            assert self.release.wait(10)

    inner = Inner()
    guard = GuardedExecutor(inner, lambda force=False: None)
    stopper = threading.Thread(target=guard.request_stop, args=("lease lost",))
    stopper.start()
    assert inner.entered.wait(10)
    retired = threading.Event()
    retirer = threading.Thread(target=lambda: (guard.retire(), retired.set()))
    retirer.start()
    _time.sleep(0.2)
    assert not retired.is_set(), "retire() returned while a stop was still reaching the executor"
    inner.release.set()
    stopper.join(10)
    retirer.join(10)
    assert retired.is_set() and inner.stops == 1 and guard.stopped == "lease lost"
    guard.request_stop("shutdown")  # late: ignored
    assert inner.stops == 1
    # re-entrant: a stop asked while this thread holds the lock (a signal handler during retire()) returns
    inner2 = Inner()
    inner2.release.set()
    g2 = GuardedExecutor(inner2, lambda force=False: None)
    with g2._lock:
        g2.request_stop("shutdown")
    assert inner2.stops == 1
