"""Dask scale-out benchmark: evaluations per second of a fixed closed-loop study at one and two Dask workers.

    .venv/bin/python bench/dask_bench.py [--repeats N]

A Dask scheduler and its workers on loopback, each started by deploy/cluster.sh
(the roles deploy/multihost.md puts on separate hosts), one thread per worker
process; the study runs in this process (runner, NLopt, SQLite store) on a
DaskExecutor, a fresh store each repetition so every evaluation is computed.
The study (:func:`_study`): 30 s scenario I RTI flights, four seeds, one
variable (a batch of 8 flights per optimizer request). Figures printed, never
asserted; the load average at the start goes with them (on a machine whose
cores are busy with other work, two workers gain less).
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CLUSTER = REPO / "deploy" / "cluster.sh"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LoopbackCluster:
    """A scheduler and `add_worker()` workers on 127.0.0.1 (deploy/cluster.sh roles); `close` ends them."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.procs: list[subprocess.Popen] = []
        self._start("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", str(self.port)])

    def _start(self, name: str, args: list[str]) -> None:
        log = open(self.log_dir / f"{name}.log", "wb")
        self.procs.append(subprocess.Popen(["bash", str(CLUSTER), *args], cwd=REPO, stdout=log,
                                           stderr=subprocess.STDOUT,
                                           env={**os.environ, "VTVL_PYTHON": sys.executable}))

    def add_worker(self) -> None:
        n = len(self.procs)
        self._start(f"worker-{n}", ["dask-worker", "--scheduler", self.address, "--host", "127.0.0.1",
                                    "--procs", "1", "--name", f"bench-{n}"])

    def close(self) -> None:
        for p in reversed(self.procs):
            p.terminate()
        for p in reversed(self.procs):
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _study() -> dict:
    """`vtvl.bench`'s tiny closed-loop study, with 30 s flights and four seeds: a request is 8 flights of about
    0.1-0.2 s each, so the flights, not the round trips to the scheduler, make most of the time."""
    from vtvl.bench import _tiny_closed_loop_study
    doc = _tiny_closed_loop_study()
    doc["name"] = "bench-dask"
    doc["base"]["duration_s"] = 30.0
    doc["seeds"] = [0, 1, 2, 3]
    return doc


def run_once(executor) -> tuple[float, int]:
    """One run of the study in a fresh store: (evaluations per second, evaluations)."""
    from vtvl.study import Store, create_study, run_study
    with tempfile.TemporaryDirectory() as d:
        store = Store(Path(d) / "bench.db")
        sid, _ = create_study(store, _study())
        s = run_study(store, sid, executor)
        store.close()
    return s["evaluations"] / s["run"]["wall_time_s"], s["evaluations"]


def bench_dask(repeats: int = 3, workers=(1, 2)) -> dict:
    """{n: {"per_second": [...], "evaluations": N, "load_average": L}} for each Dask worker count in `workers`
    (increasing; L: the 1-minute load average before its runs)."""
    from vtvl.study import DaskExecutor
    out: dict[int, dict] = {}
    with tempfile.TemporaryDirectory() as d:
        cluster = LoopbackCluster(Path(d))
        ex = None
        try:
            for n in workers:
                while len(cluster.procs) - 1 < n:
                    cluster.add_worker()
                if ex is None:
                    deadline = time.monotonic() + 120
                    while True:
                        try:
                            ex = DaskExecutor(cluster.address, timeout_s=10)
                            break
                        except OSError:
                            if time.monotonic() > deadline:
                                raise
                            time.sleep(0.5)
                ex.client.wait_for_workers(n, timeout=120)
                ex.workers = n
                load, rates, evals = os.getloadavg()[0], [], 0
                for _ in range(repeats):
                    r, evals = run_once(ex)
                    rates.append(r)
                out[n] = {"per_second": rates, "evaluations": evals, "load_average": load}
        finally:
            if ex is not None:
                ex.close()
            cluster.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    r = bench_dask(args.repeats)
    for n, v in r.items():
        print(f"{n} Dask worker(s): {statistics.median(v['per_second']):.3g} evaluations/s "
              f"(median of {len(v['per_second'])}, {v['evaluations']} evaluations each, load average "
              f"{v['load_average']:.2f} on {os.cpu_count()} cores)")
    print(json.dumps(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
