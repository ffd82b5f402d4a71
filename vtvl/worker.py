"""`vtvl worker`: claims study tasks from the store's queue, runs them, reports progress.

    vtvl worker --db FILE [--dask ADDR | --workers N | --inline] [--lcm URL]
                [--lease S] [--heartbeat S] [--poll S] [--max-attempts N] [--exit-when-idle]

The loop: claim one task (the store's atomic ``UPDATE ... RETURNING`` with a
lease), renew the lease by heartbeat while its optimizer runs, store the
result, claim the next. Progress events (one per optimizer request, and a
``progress`` event at most once a second while a batch of evaluations runs)
are stored in the database and published on LCM (``--lcm URL``) on the
study's channel; the lifecycle events the store writes itself (task start /
done / failed, study done) are published after the change.

The worker checks whether it must stop between every two evaluations, while
a batch is planned, and every 0.25 s on its heartbeat thread, which also
stops the flights under way (the executor's stop: a long flight ends at its
next controller step through the core's stop callback): on SIGTERM (or
SIGINT) it gives its task back to the queue without spending an attempt
(:meth:`Store.release_task`) and exits 0; when the study was cancelled it
ends the task as failed ('cancelled'); when its lease was taken over (it
stalled longer than the lease) it drops the task. One evaluation has a
wall-clock limit (``--eval-time-limit``, default 600 s): over it, the
evaluation is a failure and its design infeasible. A worker killed
with SIGKILL leaves its lease to expire; the next claim after that takes the
task over (the evaluations already stored are replayed, not recomputed).

Test hook (environment): ``VTVL_WORKER_PAUSE_AFTER_CLAIM_S`` makes the
worker sleep that long right after a claim, before the first heartbeat and
before any evaluation - the window a ``kill -9`` test aims at. The worker
prints ``claimed task N`` on stdout when it holds a claim.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from typing import Optional

from vtvl.study.store import Store, worker_id

LIFECYCLE_KINDS = ("task_start", "task_done", "task_retry", "task_failed", "task_cancelled", "task_released",
                   "study_done", "study_cancelled")


class StopTask(BaseException):
    """Raised to abandon a task. NLopt turns an exception in a callback into a forced stop that returns
    (``RoundoffLimited``), so the guard also remembers the reason and the store proxy refuses the result."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class GuardedExecutor:
    """An executor that asks ``check()`` before a batch, while it is planned and after every evaluation,
    and stops when told; :meth:`request_stop` (any thread) also stops the evaluations under way.
    Every job carries the worker's time limit per evaluation (``time_limit_s``)."""

    def __init__(self, inner, check, time_limit_s: Optional[float] = None):
        self.inner, self.check = inner, check
        self.workers = inner.workers
        self.time_limit_s = time_limit_s
        self.stopped: Optional[str] = None
        self.cut_short: Optional[str] = None  # the error of an evaluation the stop ended under way

    def _stop(self, reason: str):
        self.stopped = reason
        return StopTask(reason)

    def request_stop(self, reason: str) -> None:
        """Stop now: the running flights at their next controller step, the queued jobs at once."""
        if self.stopped is None:
            self.stopped = reason
        stop = getattr(self.inner, "stop", None)
        if stop is not None:
            stop()

    def check_planning(self) -> None:
        """Asked by the runner while it builds a batch (a large one takes a while)."""
        reason = self.stopped or self.check()
        if reason:
            raise self._stop(reason)

    def run(self, jobs: list[dict]):
        reason = self.stopped or self.check(force=True)
        if reason:
            raise self._stop(reason)
        if self.time_limit_s:
            jobs = [{**j, "time_limit_s": self.time_limit_s} for j in jobs]
        for rec in self.inner.run(jobs):
            reason = self.stopped or self.check()
            if reason and rec.get("lost"):
                self.cut_short = rec.get("error")
                raise self._stop(reason)  # a flight cut short is no result: not stored
            yield rec  # the runner stores it before asking for the next one
            reason = self.stopped or self.check()
            if reason:
                raise self._stop(reason)

    def close(self) -> None:
        self.inner.close()


class _GuardedStore:
    """The store as the runner sees it inside a worker: no Pareto point from an abandoned optimizer."""

    def __init__(self, store: Store, guard: GuardedExecutor):
        self._store, self._guard = store, guard

    def __getattr__(self, name):
        return getattr(self._store, name)

    def add_pareto_point(self, *args, **kwargs):
        if self._guard.stopped:
            raise StopTask(self._guard.stopped)
        return self._store.add_pareto_point(*args, **kwargs)


WATCH_S = 0.25  # how often a running task asks whether it must stop (cancel, shutdown, lost lease)


class _Heartbeat(threading.Thread):
    """Renews the lease every `every_s`; every WATCH_S asks `watch()` (the cancel / shutdown check)."""

    def __init__(self, store: Store, task_id: int, owner: str, lease_s: float, every_s: float, watch=None):
        super().__init__(daemon=True, name=f"heartbeat-{task_id}")
        self.store, self.task_id, self.owner, self.lease_s, self.every_s = store, task_id, owner, lease_s, every_s
        self.watch = watch
        self.stop = threading.Event()
        self.lost = False
        self.beats = 0

    def run(self) -> None:
        next_beat = time.monotonic() + self.every_s
        while not self.stop.wait(min(WATCH_S, max(0.0, next_beat - time.monotonic()))):
            if self.watch is not None:
                try:
                    self.watch()
                except Exception:  # noqa: BLE001 - a busy database: ask again
                    pass
            if time.monotonic() < next_beat:
                continue
            next_beat = time.monotonic() + self.every_s
            try:
                if self.store.heartbeat(self.task_id, self.owner, self.lease_s):
                    self.beats += 1
                else:
                    self.lost = True
                    if self.watch is not None:
                        self.watch()
                    break
            except Exception:  # noqa: BLE001 - a busy database: the next beat tries again
                pass
        self.store.close()


class Worker:
    def __init__(self, store: Store, executor, owner: Optional[str] = None, lcm_url: Optional[str] = None,
                 lease_s: float = 60.0, heartbeat_s: float = 10.0, poll_s: float = 1.0, max_attempts: int = 3,
                 out=None, eval_time_limit_s: Optional[float] = None):
        self.store, self.executor = store, executor
        self.owner = owner or worker_id()
        self.lease_s, self.heartbeat_s, self.poll_s, self.max_attempts = lease_s, heartbeat_s, poll_s, max_attempts
        self.stop = threading.Event()
        self.eval_time_limit_s = eval_time_limit_s
        self.guard: Optional[GuardedExecutor] = None  # the running task's
        self.out = out or sys.stdout
        self.publisher = None
        if lcm_url:
            from vtvl.progress_lcm import Publisher
            self.publisher = Publisher(lcm_url, self.owner)
        self.tasks_done = 0

    def say(self, text: str) -> None:
        self.out.write(f"worker {self.owner}: {text}\n")
        self.out.flush()

    # -- events
    def _publish(self, events: list[dict]) -> None:
        if self.publisher is not None:
            for ev in events:
                self.publisher.publish(ev)

    def _publish_lifecycle(self, study_id: int, after_id: int, task_id: Optional[int]) -> None:
        if self.publisher is None:
            return
        evs = [e for e in self.store.events(study_id, after_id, kinds=LIFECYCLE_KINDS)
               if e["task_id"] in (None, task_id)]
        self._publish(evs)

    def _event(self, study_id: int, task_id: int, kind: str, data: dict) -> None:
        try:
            eid = self.store.add_event(study_id, kind, data, task_id=task_id)
        except Exception:  # noqa: BLE001 - progress never stops a study
            return
        self._publish([{"event_id": eid, "study_id": study_id, "task_id": task_id, "kind": kind,
                        "data": {**data, "kind": kind, "study_id": study_id, "task_id": task_id}}])

    # -- one task
    def run_claimed(self, task: dict) -> str:
        """Run a claimed task to its end; returns 'complete', 'failed', 'retry', 'released', 'cancelled' or 'lost'."""
        from vtvl.study.model import load_study
        from vtvl.study.runner import solve_task
        tid, sid = task["task_id"], task["study_id"]
        pause = float(os.environ.get("VTVL_WORKER_PAUSE_AFTER_CLAIM_S", "0") or 0)
        if pause > 0:
            time.sleep(pause)
        guarded = GuardedExecutor(self.executor, lambda force=False: check(force), self.eval_time_limit_s)
        self.guard = guarded
        watch_store = Store(self.store.path)

        def watch() -> None:  # on the heartbeat thread: stop the flights under way when told
            reason = "shutdown" if self.stop.is_set() else ("lease lost" if beat.lost else None)
            reason = reason or watch_store.should_stop(tid, self.owner)
            if reason:
                guarded.request_stop(reason)

        beat = _Heartbeat(watch_store, tid, self.owner, self.lease_s, self.heartbeat_s, watch)
        beat.start()
        rs = load_study(self.store.get_study(sid)["spec"])
        st = rs.study
        per_request = (1 + (len(st.continuous) if st.optimizer.algorithm.startswith("LD_") else 0)) \
            * len(st.monte_carlo_seeds)
        progress = {"done": 0, "total": per_request * st.optimizer.max_evaluations}
        last = {"t": 0.0, "checked": 0.0, "best": None}

        def check(force: bool = False) -> Optional[str]:
            if self.stop.is_set():
                return "shutdown"
            if beat.lost:
                return "lease lost"
            now = time.monotonic()
            if force or now - last["checked"] > 0.5:
                last["checked"] = now
                try:
                    return self.store.should_stop(tid, self.owner)
                except Exception:  # noqa: BLE001 - a busy database: ask again later
                    return None
            return None

        def on_progress(ev: dict) -> None:
            kind = ev.get("event")
            if kind == "iteration":
                last["best"] = ev.get("best_objective")
                self._event(sid, tid, "iteration", {
                    "task_key": task["task_key"], "iteration": ev["iteration"], "objective": ev["objective"],
                    "feasible": ev["feasible"], "best_objective": ev.get("best_objective"),
                    "evaluations_done": ev["evaluations_done"], "evaluations_total": ev["evaluations_total"]})
                last["t"] = time.monotonic()
            elif kind == "evaluation" and time.monotonic() - last["t"] >= 1.0:
                last["t"] = time.monotonic()
                self._event(sid, tid, "progress", {
                    "task_key": task["task_key"], "best_objective": last["best"],
                    "evaluations_done": ev["evaluations_done"], "evaluations_total": ev["evaluations_total"]})

        mark = self.store.last_event_id(sid)
        try:
            result = solve_task(rs, task, _GuardedStore(self.store, guarded), sid, guarded, on_progress, progress)
            if guarded.stopped:
                raise StopTask(guarded.stopped)
        except StopTask as e:
            beat.stop.set()
            self.guard = None
            mark = self.store.last_event_id(sid)
            if e.reason == "shutdown":
                self.store.release_task(tid, self.owner)
                outcome = "released"
            elif e.reason == "cancelled":
                self.store.fail_task(tid, self.owner, "cancelled", retry=False)
                outcome = "cancelled"
            else:
                outcome = "lost"
            self._publish_lifecycle(sid, mark, tid)
            self.say(f"task {tid} {outcome} ({e.reason})"
                     + (f"; an evaluation under way ended: {guarded.cut_short.splitlines()[0]}" if guarded.cut_short
                        else ""))
            return outcome
        except Exception as e:  # noqa: BLE001 - recorded on the task; the queue goes on
            beat.stop.set()
            self.guard = None
            mark = self.store.last_event_id(sid)
            self.store.fail_task(tid, self.owner, f"{type(e).__name__}: {e}", retry=True,
                                 max_attempts=self.max_attempts)
            self._publish_lifecycle(sid, mark, tid)
            self.say(f"task {tid} failed: {type(e).__name__}: {e}")
            return "failed"
        beat.stop.set()
        self.guard = None
        mark = self.store.last_event_id(sid)
        ok = self.store.complete_task(tid, self.owner, result)
        self._publish_lifecycle(sid, mark, tid)
        self.tasks_done += 1
        self.say(f"task {tid} {'complete' if ok else 'finished after its lease was lost'}: "
                 f"objective {result['objective']:.6g}, {result['run']['computed']} evaluations computed")
        return "complete" if ok else "lost"

    # -- the loop
    def claim(self) -> Optional[dict]:
        mark = self.store.last_event_id(None)
        task = self.store.claim_task(self.owner, self.lease_s, max_attempts=self.max_attempts)
        if task is not None:
            self.say(f"claimed task {task['task_id']} (study {task['study_id']}, attempt {task['attempts']})")
            self._publish_lifecycle(task["study_id"], mark, task["task_id"])
        return task

    def serve(self, exit_when_idle: bool = False) -> int:
        self.say(f"started on {self.store.path}" + (f", LCM {self.publisher.url}" if self.publisher else ""))
        while not self.stop.is_set():
            try:
                task = self.claim()
            except Exception as e:  # noqa: BLE001 - e.g. a database briefly unavailable
                self.say(f"claim failed: {type(e).__name__}: {e}")
                task = None
            if task is None:
                if exit_when_idle:
                    break
                self.stop.wait(self.poll_s)
                continue
            self.run_claimed(task)
        self.say(f"stopped after {self.tasks_done} tasks")
        return 0


def cmd_worker(args) -> int:
    from vtvl.study.executors import InlineExecutor, make_executor
    store = Store(args.db)
    executor = InlineExecutor() if args.inline else make_executor(args.dask, args.workers)
    w = Worker(store, executor, owner=args.name, lcm_url=args.lcm, lease_s=args.lease, heartbeat_s=args.heartbeat,
               poll_s=args.poll, max_attempts=args.max_attempts, eval_time_limit_s=args.eval_time_limit or None)

    def on_signal(signum, frame):
        w.stop.set()
        if w.guard is not None:  # the flights under way stop at their next controller step
            w.guard.request_stop("shutdown")

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    try:
        return w.serve(exit_when_idle=args.exit_when_idle)
    finally:
        executor.close()
        store.close()


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("worker", help="claim and run design-study tasks from a store's queue")
    p.add_argument("--db", required=True, help="SQLite store (the service's database)")
    p.add_argument("--dask", default=None, metavar="ADDR", help="evaluate on a Dask cluster (tcp://host:8786)")
    p.add_argument("--workers", type=int, default=None, help="local evaluation processes (default: all cores)")
    p.add_argument("--inline", action="store_true", help="evaluate in this process (tiny or analytic studies)")
    p.add_argument("--lcm", default=None, metavar="URL",
                   help="publish progress on LCM (e.g. 'udpm://239.255.76.67:7667?ttl=0')")
    p.add_argument("--name", default=None, help="worker id in leases (default host:pid)")
    p.add_argument("--lease", type=float, default=60.0, help="lease length [s] (default 60)")
    p.add_argument("--heartbeat", type=float, default=10.0, help="heartbeat period [s] (default 10)")
    p.add_argument("--poll", type=float, default=1.0, help="idle queue poll period [s] (default 1)")
    p.add_argument("--max-attempts", type=int, default=3, help="claims before a task is failed (default 3)")
    p.add_argument("--exit-when-idle", action="store_true", help="exit when no task is claimable")
    p.add_argument("--eval-time-limit", type=float, default=600.0, metavar="S",
                   help="wall-clock limit of one evaluation [s]; over it the design is infeasible (default 600; "
                        "0: none)")
    p.set_defaults(func=cmd_worker)
    return p
