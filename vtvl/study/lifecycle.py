"""One task's lifecycle: claim -> solve -> persist, under a lease, stopping on cancel, shutdown or a lost lease.

Every task runs through :class:`TaskRunner`, in a `vtvl worker` as in the
in-process `vtvl study run` and `vtvl regress`:

1. *claim*: the store's atomic ``UPDATE ... RETURNING`` with a lease
   (:meth:`Store.claim_task`);
2. *solve*: :func:`vtvl.study.driver.solve_task` on a :class:`GuardedExecutor`,
   while a :class:`Heartbeat` thread renews the lease every ``heartbeat_s``
   and every ``watch_s`` asks whether the task must stop;
3. *persist*: :meth:`Store.complete_task` with the task's Pareto point, one
   transaction that only acts while this owner holds the task.

The task must stop when its study was cancelled, when its lease was taken
over (it stalled longer than the lease), or on shutdown (the caller's
``shutdown`` event: a worker's SIGTERM). The guard asks before a batch of
evaluations, while it is planned and after every evaluation; the heartbeat
thread also stops the flights under way (the executor's stop: a long flight
ends at its next controller step). Then nothing of the abandoned optimizer
is stored but its finished evaluations: on shutdown the task goes back to
the queue without spending an attempt (:meth:`Store.release_task`), on a
cancel it ends as failed ('cancelled'), with a lost lease it is dropped (the
new owner finishes it). A task whose result the store refuses (its lease
was lost after the last check) is ``lost`` too, never done. An exception
fails the task, retried up to ``max_attempts`` claims.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Callable, Optional

from vtvl.study.problem import ProgressCallback
from vtvl.study.store import Store, worker_id

LEASE_S = 120.0
HEARTBEAT_S = 30.0
WATCH_S = 0.25  # how often a running task asks whether it must stop (cancel, shutdown, lost lease)
CHECK_S = 0.5   # between two evaluations, the store is asked at most this often (and before every batch)


class StopTask(BaseException):
    """Raised to abandon a task. NLopt turns an exception in a callback into a forced stop that returns
    (``RoundoffLimited``), so the guard also remembers the reason, and the runner stores no result."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class GuardedExecutor:
    """An executor that asks ``check()`` before a batch, while it is planned and after every evaluation,
    and stops when told; :meth:`request_stop` (any thread) also stops the evaluations under way.
    Every job carries the time limit per evaluation (``time_limit_s``) if there is one.

    The inner executor outlives the guard (a worker's next task runs on it), so once its task is over the
    guard is :meth:`retire`-d: a stop asked after that (a heartbeat thread's late check sees the finished
    task as "lease lost") must not reach the next task's evaluations, which would come back lost and be
    taken for failed designs."""

    def __init__(self, inner, check, time_limit_s: Optional[float] = None):
        self.inner, self.check = inner, check
        self.workers = inner.workers
        self.time_limit_s = time_limit_s
        self.stopped: Optional[str] = None
        self.cut_short: Optional[str] = None  # the error of an evaluation the stop ended under way
        self._lock = threading.RLock()  # re-entrant: a signal handler may ask for a stop on the thread that holds it
        self._retired = False

    def retire(self) -> None:
        """The task is over: from now on :meth:`request_stop` leaves the inner executor alone. Returns after
        any stop under way on another thread has reached the inner executor (before its next run)."""
        with self._lock:
            self._retired = True

    def _stop(self, reason: str):
        self.stopped = reason
        return StopTask(reason)

    def request_stop(self, reason: str) -> None:
        """Stop now: the running flights at their next controller step, the queued jobs at once."""
        with self._lock:
            if self._retired:
                return
            if self.stopped is None:
                self.stopped = reason
            stop = getattr(self.inner, "stop", None)
            if stop is not None:
                stop()

    def check_planning(self) -> None:
        """Asked by the task problem while it builds a batch (a large one takes a while)."""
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
            yield rec  # the task problem stores it before asking for the next one
            reason = self.stopped or self.check()
            if reason:
                raise self._stop(reason)

    def close(self) -> None:
        self.inner.close()


class Heartbeat(threading.Thread):
    """Renews the lease every `every_s`; every `watch_s` asks `watch()` (the cancel / shutdown check).

    Uses the store's connection of its own thread and closes it when stopped."""

    def __init__(self, store: Store, task_id: int, owner: str, lease_s: float, every_s: float, watch=None,
                 watch_s: float = WATCH_S):
        super().__init__(daemon=True, name=f"heartbeat-{task_id}")
        self.store, self.task_id, self.owner, self.lease_s, self.every_s = store, task_id, owner, lease_s, every_s
        self.watch, self.watch_s = watch, watch_s
        self.stop = threading.Event()
        self.lost = False
        self.beats = 0

    def run(self) -> None:
        next_beat = time.monotonic() + self.every_s
        while not self.stop.wait(min(self.watch_s, max(0.0, next_beat - time.monotonic()))):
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


@dataclass
class Outcome:
    """How a task run ended. `state`: 'complete', 'failed' (an exception; the store retries it or not),
    'released' (shutdown), 'cancelled' or 'lost' (the lease went to another owner, before or at the store)."""
    state: str
    result: Optional[dict] = None     # the optimizer's result, if it finished (stored only when complete)
    reason: Optional[str] = None      # the stop's reason or the error
    cut_short: Optional[str] = None   # the error of an evaluation the stop ended under way

    @property
    def done(self) -> bool:
        return self.state == "complete"


class TaskRunner:
    """Claims and runs one store's tasks for one owner (module docstring: the lifecycle).

    `on_change(study_id, mark, task_id)` is called after every change the store makes to a task (claim
    excepted), `mark` the study's last event id before it: a worker publishes the lifecycle events."""

    def __init__(self, store: Store, executor, owner: Optional[str] = None, lease_s: float = LEASE_S,
                 heartbeat_s: float = HEARTBEAT_S, max_attempts: int = 3, eval_time_limit_s: Optional[float] = None,
                 shutdown: Optional[threading.Event] = None, watch_s: float = WATCH_S,
                 on_change: Optional[Callable[[int, int, int], None]] = None):
        self.store, self.executor = store, executor
        self.owner = owner or worker_id()
        self.lease_s, self.heartbeat_s, self.max_attempts = lease_s, heartbeat_s, max_attempts
        self.eval_time_limit_s = eval_time_limit_s
        self.shutdown = shutdown or threading.Event()
        self.watch_s = watch_s
        self.on_change = on_change
        self.guard: Optional[GuardedExecutor] = None  # the running task's

    def claim(self, study_id: Optional[int] = None, task_id: Optional[int] = None) -> Optional[dict]:
        """Lease the next claimable task (of a study, or this one); None if there is none."""
        return self.store.claim_task(self.owner, self.lease_s, study_id=study_id, task_id=task_id,
                                     max_attempts=self.max_attempts)

    def request_stop(self, reason: str) -> None:
        """Stop the running task's evaluations now (any thread, e.g. a signal handler)."""
        guard = self.guard
        if guard is not None:
            guard.request_stop(reason)

    def _changed(self, study_id: int, task_id: int, change: Callable[[], object]):
        if self.on_change is None:
            return change()
        mark = self.store.last_event_id(study_id)
        out = change()
        self.on_change(study_id, mark, task_id)
        return out

    def run(self, task: dict, on_progress: Optional[ProgressCallback] = None,
            progress: Optional[dict] = None) -> Outcome:
        """Solve a claimed task and store its end; `progress` ({"done", "total"} evaluations) may be shared
        by several tasks. `on_progress` gets the optimizer's events and task_start / task_done / task_failed /
        task_stopped, each with the counts."""
        from vtvl.study.driver import solve_task
        from vtvl.study.model import load_study
        from vtvl.study.plan import evaluations_per_task
        store, owner = self.store, self.owner
        tid, sid = task["task_id"], task["study_id"]
        last = {"checked": 0.0}

        def check(force: bool = False) -> Optional[str]:
            if self.shutdown.is_set():
                return "shutdown"
            if beat.lost:
                return "lease lost"
            now = time.monotonic()
            if force or now - last["checked"] > CHECK_S:
                last["checked"] = now
                try:
                    return store.should_stop(tid, owner)
                except Exception:  # noqa: BLE001 - a busy database: ask again later
                    return None
            return None

        def watch() -> None:  # on the heartbeat thread: stop the flights under way when told
            reason = "shutdown" if self.shutdown.is_set() else ("lease lost" if beat.lost else None)
            reason = reason or store.should_stop(tid, owner)
            if reason:
                guard.request_stop(reason)

        guard = GuardedExecutor(self.executor, check, self.eval_time_limit_s)
        beat = Heartbeat(store, tid, owner, self.lease_s, self.heartbeat_s, watch, self.watch_s)
        self.guard = guard
        beat.start()
        emit = None
        try:
            rs = load_study(store.get_study(sid)["spec"])
            if progress is None:
                progress = {"done": 0, "total": evaluations_per_task(rs.study)}
            if on_progress is not None:
                def emit(ev: dict) -> None:  # every event carries the counts
                    ev.setdefault("evaluations_done", progress["done"])
                    ev.setdefault("evaluations_total", progress["total"])
                    on_progress(ev)
                emit({"event": "task_start", "study_id": sid, "task_id": tid, "task_key": task["task_key"]})
            solved = solve_task(rs, task, store, guard, emit, progress)
            if guard.stopped:
                raise StopTask(guard.stopped)
        except StopTask as e:
            beat.stop.set()
            if e.reason == "shutdown":
                self._changed(sid, tid, lambda: store.release_task(tid, owner))
                state = "released"
            elif e.reason == "cancelled":
                self._changed(sid, tid, lambda: store.fail_task(tid, owner, "cancelled", retry=False))
                state = "cancelled"
            else:
                state = "lost"
            out = Outcome(state, reason=e.reason, cut_short=guard.cut_short)
        except Exception as e:  # noqa: BLE001 - recorded on the task; the study goes on
            beat.stop.set()
            error = f"{type(e).__name__}: {e}"
            self._changed(sid, tid, lambda: store.fail_task(tid, owner, error, retry=True,
                                                            max_attempts=self.max_attempts))
            if emit is not None:
                emit({"event": "task_failed", "task_id": tid, "error": str(e)})
            return Outcome("failed", reason=error)
        else:
            beat.stop.set()
            p = solved.point
            point = {"design": p.values, "objectives": p.objectives, "constraints": dict(p.constraints),
                     "reported": p.reported, "feasible": p.feasible, "heldout": solved.result.get("heldout"),
                     "convergence": solved.result.get("convergence")}
            ok = self._changed(sid, tid, lambda: store.complete_task(tid, owner, solved.result, point))
            out = Outcome("complete" if ok else "lost", result=solved.result,
                          reason=None if ok else "lease lost before the result was stored")
            if ok and emit is not None:
                r = solved.result
                emit({"event": "task_done", "study_id": sid, "task_id": tid, "task_key": task["task_key"],
                      "objective": r["objective"], "feasible": r["feasible"], "requests": r["optimizer"]["requests"],
                      "convergence": r.get("convergence"), "heldout": r.get("heldout")})
        finally:
            beat.stop.set()
            guard.retire()  # a late watch() on the heartbeat thread cannot stop the next task's evaluations
            self.guard = None
            # it ends at its next wait; a watch() blocked on a busy database is given up on after its busy timeout
            beat.join(timeout=max(0.0, min(self.lease_s, store.timeout_s + self.watch_s)))
        if not out.done and emit is not None:
            emit({"event": "task_stopped", "study_id": sid, "task_id": tid, "task_key": task["task_key"],
                  "state": out.state, "reason": out.reason})
        return out
