"""The queue under real worker processes on one SQLite file (no LCM, so no network namespace needed)."""
from __future__ import annotations

import sys
import threading
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "service")]

from e2e_helpers import Cluster, wait_for  # noqa: E402
from service_helpers import run_worker_inline, study  # noqa: E402

from vtvl.study.plan import create_study  # noqa: E402
from vtvl.study.store import Store  # noqa: E402


def test_eight_workers_claiming_at_once_run_every_task_exactly_once(tmp_path):
    c = Cluster(tmp_path, lcm_url=None)
    try:
        # a lease far longer than any stall of eight processes on two loaded cores: this test is about the
        # claim; a lease that expired under load is taken over (test_study_lifecycle.py, test_study_store.py)
        workers = [c.start_worker(f"w{i}", lease_s=60.0, extra=["--poll", "0.02"]) for i in range(8)]
        wait_for(lambda: all("started on" in w.text() for w in workers), what="eight idle workers")
        store = Store(c.db)  # the study appears while all eight are polling: they claim at once
        doc = study("eight", divisions=23, optimizer={"max_evaluations": 8, "fd_step": 1e-4})
        sid, _ = create_study(store, doc)
        wait_for(lambda: store.get_study(sid)["state"] == "complete", timeout_s=300, what="the study")
        codes = [w.term() for w in workers]
        logs = [w.text() for w in workers]
    finally:
        c.close()
    assert codes == [0] * 8, "every worker exits cleanly on SIGTERM"
    assert all("stopped after" in t for t in logs)
    assert not any("database is locked" in t or "Traceback" in t for t in logs)
    tasks = store.tasks(sid)
    assert len(tasks) == 24 and all(t["state"] == "complete" and t["attempts"] == 1 for t in tasks)
    starts = store.events(sid, 0, 10000, kinds=("task_start",))
    assert sorted(e["task_id"] for e in starts) == sorted(t["task_id"] for t in tasks), "each task claimed once"
    claimed_by = {e["data"]["owner"] for e in starts}
    assert len(claimed_by) >= 4, claimed_by  # the claims really were spread over the workers
    done = store.events(sid, 0, 10000, kinds=("task_done",))
    assert len(done) == 24
    # each task's evaluations computed by the worker that held it, none twice
    ref_db = str(tmp_path / "ref.db")
    rsid, _ = create_study(Store(ref_db), doc)
    run_worker_inline(ref_db)
    n, distinct = store._conn().execute("SELECT COUNT(*), COUNT(DISTINCT eval_key) FROM evaluations").fetchone()
    assert n == distinct == Store(ref_db).count_evaluations(rsid)
    # and each task took the optimizer's path it takes alone: no evaluation of one worker's task was lost to
    # another's stop (a finished task's late heartbeat once stopped the next task's evaluations)
    ref = {t["task_key"]: t["result"] for t in Store(ref_db).tasks(rsid)}
    for t in tasks:
        r = t["result"]
        assert (r["history"], r["z"], r["evaluations"]) == (ref[t["task_key"]]["history"], ref[t["task_key"]]["z"],
                                                            ref[t["task_key"]]["evaluations"]), t["task_key"]


def test_sigterm_gives_the_lease_back_without_spending_an_attempt(tmp_path):
    c = Cluster(tmp_path, lcm_url=None)
    store = Store(c.db)
    sid, _ = create_study(store, study("sigterm", divisions=1))
    try:
        w = c.start_worker("t", {"VTVL_STUDY_ANALYTIC_SLEEP_S": "0.05"}, lease_s=600)
        wait_for(lambda: store.count_evaluations(sid) >= 3, what="evaluations under way")
        assert w.term() == 0
        log = w.text()
    finally:
        c.close()
    assert "released (shutdown)" in log and "stopped after 0 tasks" in log
    tasks = store.tasks(sid)
    assert all(t["state"] == "pending" and t["lease_owner"] is None and t["attempts"] == 0 for t in tasks), tasks
    kept = store.count_evaluations(sid)
    assert store.events(sid, 0, 100, kinds=("task_released",))
    # the next worker resumes from the stored evaluations: the study completes, nothing recomputed twice
    run_worker_inline(c.db)
    assert store.get_study(sid)["state"] == "complete"
    n, distinct = store._conn().execute("SELECT COUNT(*), COUNT(DISTINCT eval_key) FROM evaluations").fetchone()
    assert n == distinct > kept


def test_cancel_stops_a_running_task_at_its_next_check(tmp_path):
    import os
    from vtvl.study.executors import InlineExecutor
    from vtvl.worker import Worker
    db = str(tmp_path / "s.db")
    store = Store(db)
    sid, _ = create_study(store, study("cancel", divisions=1))
    os.environ["VTVL_STUDY_ANALYTIC_SLEEP_S"] = "0.02"
    try:
        w = Worker(Store(db), InlineExecutor(), lease_s=60, heartbeat_s=0.2, out=open(os.devnull, "w"))
        t = threading.Thread(target=w.serve, kwargs={"exit_when_idle": True})
        t.start()
        wait_for(lambda: store.count_evaluations(sid) >= 3, what="a running task")
        assert store.cancel_study(sid) is None
        t.join(60)
    finally:
        del os.environ["VTVL_STUDY_ANALYTIC_SLEEP_S"]
    assert not t.is_alive()
    tasks = store.tasks(sid)
    assert all(t["state"] == "failed" and t["error"] == "cancelled" for t in tasks)
    assert store.pareto_points(sid, non_dominated_only=False) == []  # no result from an abandoned optimizer
    assert store.cancel_study(sid) == "cancelled"


def test_a_lease_expired_on_its_last_attempt_fails_the_task_instead_of_stranding_it(tmp_path):
    store = Store(str(tmp_path / "s.db"))
    doc = study("strand")
    doc["pareto"] = {"weighted_sum": {"weights": [[1, 1]]}}  # one task
    sid, _ = create_study(store, doc)
    for i in range(3):  # three workers claim and die; each lease runs out
        t = store.claim_task(f"dead{i}", lease_s=-1.0, max_attempts=3)
        assert t is not None and t["attempts"] == i + 1
    assert store.claim_task("alive", lease_s=60, max_attempts=3) is None
    (t,) = store.tasks(sid)
    assert t["state"] == "failed" and "lease expired on attempt 3" in t["error"]
    assert store.get_study(sid)["state"] == "failed"
    assert [e["kind"] for e in store.events(sid)][-2:] == ["task_failed", "study_done"]


def test_kill9_of_a_worker_in_a_cancelled_study_ends_its_task_as_cancelled(tmp_path):
    """Issue 19, finding 3: the claim skips cancelled studies, so nothing took over such a task: it stayed
    `running` for ever. Now the sweep that runs with every claim ends it as cancelled, with an event."""
    c = Cluster(tmp_path, lcm_url=None)
    store = Store(c.db)
    doc = study("cancel-dead")
    doc["pareto"] = {"weighted_sum": {"weights": [[1, 1]]}}  # one task
    sid, _ = create_study(store, doc)
    try:
        w1 = c.start_worker("doomed", {"VTVL_STUDY_ANALYTIC_SLEEP_S": "0.05"}, lease_s=1.5)
        wait_for(lambda: store.count_evaluations(sid) >= 3, what="evaluations under way")
        w1.kill9()
        assert store.cancel_study(sid) is None
        (t,) = store.tasks(sid)
        assert t["state"] == "running"  # the dead worker's lease still runs
        w2 = c.start_worker("survivor", lease_s=1.5)
        wait_for(lambda: store.tasks(sid)[0]["state"] != "running", timeout_s=120, what="the dead lease to end")
        assert w2.term() == 0
        log = w2.text()
    finally:
        c.close()
    (t,) = store.tasks(sid)
    assert t["state"] == "failed" and t["error"] == "cancelled" and t["lease_owner"] is None, t
    assert "claimed task" not in log, "a cancelled study's task is never claimed again"
    evs = store.events(sid, 0, 1000, kinds=("task_cancelled",))
    assert [e["task_id"] for e in evs] == [t["task_id"]]
    assert store.queue_counts()["running"] == 0
    from vtvl.study.store import public_state
    assert public_state(store.get_study(sid)) == "cancelled"
