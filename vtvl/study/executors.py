"""Executors: where a batch of evaluations runs.

One small interface: ``executor.run(jobs)`` takes a list of job dicts (see
`vtvl.study.evaluate.evaluate_one`) and yields one result record per job as
each completes (in completion order; each record carries its job's ``key``).
A job that cannot run (a worker process died, a Dask task was lost) yields
a ``failed`` record; ``run`` never raises for a single job.

- :class:`LocalExecutor`: `concurrent.futures.ProcessPoolExecutor` with the
  'forkserver' context (or 'spawn'), all cores by default.
- :class:`DaskExecutor`: a `dask.distributed.Client` on a scheduler address
  (or scheduler file).

Both run the same `evaluate_one`, so a result does not depend on where it
was computed.

``executor.stop()`` (any thread) ends a batch early: queued jobs are
cancelled and running ones see their stop event (`vtvl.study.evaluate`),
so a long flight ends within one controller step; both come back ``lost``.
The next ``run`` starts afresh. A local pool's processes die with their
worker: each asks the kernel for SIGKILL when its parent dies
(``PR_SET_PDEATHSIG``) and watches the worker's pidfd (with 'forkserver'
their parent is the forkserver, which lives as long as any of them does);
the forkserver and the resource tracker then exit on their own, so a
``kill -9`` or an OOM kill of the worker leaves nothing running.
"""
from __future__ import annotations

import concurrent.futures as cf
import ctypes
import multiprocessing as mp
import os
import select
import signal
import sys
import threading
import time
from typing import Iterable, Iterator, Optional, Protocol

from vtvl.study.evaluate import evaluate_one, set_stop_event

PR_SET_PDEATHSIG = 1


def die_with_parent() -> bool:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux); False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def die_with(pid: int) -> None:
    """SIGKILL this process as soon as process `pid` ends (a thread waiting on its pidfd; polling where
    pidfds are missing). A forkserver's children need it: their parent is the forkserver, which itself
    lives as long as any of them does."""
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):
        fd = None

    def wait_then_die() -> None:
        if fd is not None:
            select.select([fd], [], [])
        else:
            while True:
                time.sleep(0.5)
                try:
                    os.kill(pid, 0)
                except ProcessLookupError:
                    break
                except PermissionError:
                    pass
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=wait_then_die, daemon=True, name=f"die-with-{pid}").start()


def _pool_init(stop_event, worker_pid: int) -> None:
    die_with_parent()  # the parent itself ('spawn')
    die_with(worker_pid)  # the worker that owns the pool, whoever forked us ('forkserver')
    set_stop_event(stop_event)


class Executor(Protocol):
    workers: int

    def run(self, jobs: list[dict]) -> Iterator[dict]: ...

    def stop(self) -> None: ...

    def close(self) -> None: ...


def _lost(job: dict, why: str) -> dict:
    # lost: the infrastructure failed, not the evaluation; the runner treats it as infeasible
    # for this run but does not store it, so a later run computes it
    return {"key": job["key"], "status": "failed", "metrics": None, "error": why, "wall_time_s": None,
            "worker": None, "lost": True}


class InlineExecutor:
    """Runs jobs in the calling process, one after another (debugging, tiny problems)."""

    workers = 1

    def __init__(self):
        self._stop = threading.Event()

    def run(self, jobs: list[dict]) -> Iterator[dict]:
        self._stop.clear()
        set_stop_event(self._stop)
        for job in jobs:
            if self._stop.is_set():
                yield _lost(job, "stopped")
                continue
            yield evaluate_one(job)

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LocalExecutor:
    """Local worker processes (default all cores; 'forkserver' where available, else 'spawn')."""

    def __init__(self, workers: Optional[int] = None, context: Optional[str] = None):
        self.workers = int(workers or os.cpu_count() or 1)
        if context is None:
            context = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        if context not in ("forkserver", "spawn"):
            raise ValueError("context must be 'forkserver' or 'spawn' (fork is unsafe with the core's threads)")
        self.context = context
        self._pool: Optional[cf.ProcessPoolExecutor] = None
        self._stop = mp.get_context(context).Event()
        self._futures: dict = {}

    def _get_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context(self.context),
                                                initializer=_pool_init, initargs=(self._stop, os.getpid()))
        return self._pool

    def stop(self) -> None:
        self._stop.set()
        for fut in list(self._futures):
            fut.cancel()

    def run(self, jobs: list[dict]) -> Iterator[dict]:
        if not jobs:
            return
        self._stop.clear()
        pool = self._get_pool()
        futures = {pool.submit(evaluate_one, job): job for job in jobs}
        self._futures = futures
        broken = False
        for fut in cf.as_completed(futures):
            try:
                yield fut.result()
            except cf.process.BrokenProcessPool as e:
                broken = True
                yield _lost(futures[fut], f"worker process died: {e}")
            except cf.CancelledError:
                yield _lost(futures[fut], "stopped")
            except Exception as e:  # noqa: BLE001
                yield _lost(futures[fut], f"{type(e).__name__}: {e}")
        if broken:  # a dead worker breaks the pool for good: start a fresh one next time
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class DaskExecutor:
    """A Dask distributed cluster: ``address`` is 'tcp://host:port' or a scheduler file (.json)."""

    def __init__(self, address: str, timeout_s: float = 30.0):
        from dask.distributed import Client
        if str(address).endswith(".json") and os.path.exists(address):
            self.client = Client(scheduler_file=address, timeout=timeout_s)
        else:
            self.client = Client(address, timeout=timeout_s)
        self._own = True
        info = self.client.scheduler_info()
        self.workers = max(1, sum(int(w.get("nthreads", 1)) for w in info.get("workers", {}).values()))

    def run(self, jobs: list[dict]) -> Iterator[dict]:
        from dask.distributed import as_completed
        if not jobs:
            return
        futures = self.client.map(evaluate_one, jobs, pure=False, key=[f"vtvl-eval-{j['key']}" for j in jobs])
        self._futures = futures
        by_key = {f.key: j for f, j in zip(futures, jobs)}
        for fut in as_completed(futures):
            try:
                yield fut.result()
            except Exception as e:  # noqa: BLE001 - a lost task is a failed evaluation
                yield _lost(by_key[fut.key], f"dask: {type(e).__name__}: {e}")
            finally:
                fut.release()

    def stop(self) -> None:  # queued jobs only: a Dask worker's running flight ends on its own
        for fut in list(getattr(self, "_futures", [])):
            fut.cancel()

    def close(self) -> None:
        if self._own:
            self.client.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def make_executor(dask_address: Optional[str] = None, workers: Optional[int] = None) -> Executor:
    """The CLI's choice: Dask when an address is given, local processes otherwise."""
    if dask_address:
        return DaskExecutor(dask_address)
    return LocalExecutor(workers)
