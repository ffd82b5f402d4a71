"""`vtvl worker`: claims study tasks from the store's queue, runs them, reports progress.

    vtvl worker --db FILE [--dask ADDR | --workers N | --inline] [--lcm URL]
                [--lease S] [--heartbeat S] [--poll S] [--max-attempts N] [--exit-when-idle]

The loop: claim one task, run it through the lifecycle every runner shares
(:class:`vtvl.study.lifecycle.TaskRunner`: lease, heartbeat, the checks for
cancel, shutdown and a lost lease, the result stored only while the lease
holds), claim the next. Beside that loop a thread runs the flights on demand
the dashboard asks for (the store's ``flight_jobs`` queue,
:mod:`vtvl.study.flight`): one flight each, bounded by the study's flight
length, and someone is waiting for them, so they do not wait for a task to end.
Progress events (one per optimizer request, a ``progress`` event at most
once a second while a batch of evaluations runs, both with ``seconds_left``,
and a ``heldout`` event with the task's held-out figures and convergence
verdict)
are stored in the database and published on LCM (``--lcm URL``) on the
study's channel; the lifecycle events the store writes itself (task start /
done / failed, study done) are published after the change.

On SIGTERM (or SIGINT) the worker stops the flights under way (a long
flight ends at its next controller step), gives its task back to the queue
without spending an attempt and exits 0; when the study was cancelled it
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

from vtvl.study.lifecycle import TaskRunner
from vtvl.study.store import Store, worker_id

LIFECYCLE_KINDS = ("task_start", "task_done", "task_retry", "task_failed", "task_cancelled", "task_released",
                   "study_done", "study_cancelled")


class Worker:
    def __init__(self, store: Store, executor, owner: Optional[str] = None, lcm_url: Optional[str] = None,
                 lease_s: float = 60.0, heartbeat_s: float = 10.0, poll_s: float = 1.0, max_attempts: int = 3,
                 out=None, eval_time_limit_s: Optional[float] = None):
        self.store, self.executor = store, executor
        self.owner = owner or worker_id()
        self.lease_s, self.heartbeat_s, self.poll_s, self.max_attempts = lease_s, heartbeat_s, poll_s, max_attempts
        self.stop = threading.Event()
        self.eval_time_limit_s = eval_time_limit_s
        self.out = out or sys.stdout
        self.publisher = None
        if lcm_url:
            from vtvl.progress_lcm import Publisher
            self.publisher = Publisher(lcm_url, self.owner)
        self.runner = TaskRunner(store, executor, self.owner, lease_s, heartbeat_s, max_attempts, eval_time_limit_s,
                                 shutdown=self.stop, on_change=self._publish_lifecycle if self.publisher else None)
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
        """Run a claimed task to its end; returns 'complete', 'failed', 'released', 'cancelled' or 'lost'."""
        tid, sid = task["task_id"], task["study_id"]
        pause = float(os.environ.get("VTVL_WORKER_PAUSE_AFTER_CLAIM_S", "0") or 0)
        if pause > 0:
            time.sleep(pause)
        last = {"t": 0.0, "best": None}

        def on_progress(ev: dict) -> None:
            kind = ev.get("event")
            if kind == "iteration":
                last["best"] = ev.get("best_objective")
                self._event(sid, tid, "iteration", {
                    "task_key": task["task_key"], "iteration": ev["iteration"], "objective": ev["objective"],
                    "feasible": ev["feasible"], "best_objective": ev.get("best_objective"),
                    "evaluations_done": ev["evaluations_done"], "evaluations_total": ev["evaluations_total"],
                    "seconds_left": ev.get("seconds_left"), "seconds_per_evaluation": ev.get("seconds_per_evaluation")})
                last["t"] = time.monotonic()
            elif kind == "evaluation" and time.monotonic() - last["t"] >= 1.0:
                last["t"] = time.monotonic()
                self._event(sid, tid, "progress", {
                    "task_key": task["task_key"], "best_objective": last["best"],
                    "evaluations_done": ev["evaluations_done"], "evaluations_total": ev["evaluations_total"],
                    "seconds_left": ev.get("seconds_left"), "seconds_per_evaluation": ev.get("seconds_per_evaluation")})
            elif kind == "heldout":  # the task's optimum on the validation seeds, and its convergence verdict
                self._event(sid, tid, "heldout", {
                    "task_key": task["task_key"], "converged": ev["converged"],
                    "convergence_reason": ev["convergence_reason"], "heldout": ev["heldout"],
                    "evaluations_done": ev["evaluations_done"], "evaluations_total": ev["evaluations_total"]})

        out = self.runner.run(task, on_progress)
        if out.state == "failed":
            self.say(f"task {tid} failed: {out.reason}")
        elif out.result is not None:  # the optimizer finished: its result stored, or refused (lease lost)
            self.tasks_done += 1 if out.done else 0
            r = out.result
            self.say(f"task {tid} {'complete' if out.done else 'finished after its lease was lost'}: "
                     f"objective {r['objective']:.6g}, {r['run']['computed']} evaluations computed"
                     + (f", {r['run']['lost']} lost (the executor failed them: taken as failed designs in this run, "
                        "not stored)" if r["run"].get("lost") else ""))
        else:
            self.say(f"task {tid} {out.state} ({out.reason})"
                     + (f"; an evaluation under way ended: {out.cut_short.splitlines()[0]}" if out.cut_short
                        else ""))
        return out.state

    # -- the loop
    def claim(self) -> Optional[dict]:
        mark = self.store.last_event_id(None)
        task = self.runner.claim()
        if task is not None:
            self.say(f"claimed task {task['task_id']} (study {task['study_id']}, attempt {task['attempts']})")
            self._publish_lifecycle(task["study_id"], mark, task["task_id"])
        return task

    def fly_one(self) -> bool:
        """Run one flight job of the store's flight queue, if there is one; True if one ran."""
        from vtvl.study.flight import run_flight_job
        job = self.store.claim_flight(self.owner, lease_s=self.lease_s * 2, max_attempts=2)
        if job is None:
            return False
        self.say(f"flying design {job['design_key']} of study {job['study_id']} (seed {job['seed']}, flight job "
                 f"{job['job_id']})")
        state = run_flight_job(self.store, job, self.owner, stop=self.stop.is_set)
        self.say(f"flight job {job['job_id']} {state}")
        return True

    def serve(self, exit_when_idle: bool = False) -> int:
        self.say(f"started on {self.store.path}" + (f", LCM {self.publisher.url}" if self.publisher else ""))
        flights = threading.Thread(target=self._flight_loop, name="flights", daemon=True)
        flights.start()
        while not self.stop.is_set():
            try:
                task = self.claim()
            except Exception as e:  # noqa: BLE001 - e.g. a database briefly unavailable
                self.say(f"claim failed: {type(e).__name__}: {e}")
                task = None
            if task is None:
                if exit_when_idle:
                    while self.fly_one():  # the flights asked for, before going
                        pass
                    break
                self.stop.wait(self.poll_s)
                continue
            self.run_claimed(task)
        self.stop.set()
        flights.join(timeout=5)
        self.say(f"stopped after {self.tasks_done} tasks")
        return 0

    def _flight_loop(self) -> None:
        while not self.stop.is_set():
            try:
                if self.fly_one():
                    continue
            except Exception as e:  # noqa: BLE001 - e.g. a database briefly unavailable
                self.say(f"flight claim failed: {type(e).__name__}: {e}")
            self.stop.wait(self.poll_s)


def cmd_worker(args) -> int:
    from vtvl.study.executors import InlineExecutor, make_executor
    store = Store(args.db)
    executor = InlineExecutor() if args.inline else make_executor(args.dask, args.workers)
    w = Worker(store, executor, owner=args.name, lcm_url=args.lcm, lease_s=args.lease, heartbeat_s=args.heartbeat,
               poll_s=args.poll, max_attempts=args.max_attempts, eval_time_limit_s=args.eval_time_limit or None)

    def on_signal(signum, frame):
        w.stop.set()
        w.runner.request_stop("shutdown")  # the flights under way stop at their next controller step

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
