"""Service benchmarks: figures printed, never asserted.

    .venv/bin/python bench/service_bench.py [--only rest,lcm,store] [--requests N] [--clients N]

1. REST: p50 / p99 latency of GET /v1/studies/{id} under load from loopback clients
   (real uvicorn, a finished study of 4 tasks with 10,000 stored evaluations).
2. LCM -> SSE: the delay from a worker-side publish (study_progress_t on the study's
   channel) to the SSE client receiving the relayed event. Needs LCM multicast: the
   bench re-runs this part inside `unshare -n` (loopback only) when it is root.
3. Store: evaluations recorded per second by 8 processes on one SQLite file, through
   `Store.put_evaluation` (one transaction each) and through 8 real `vtvl worker`
   processes on an analytic study (claims, optimizer, events included); beside Optuna's
   RDB storage on SQLite (8 processes, `study.optimize` of a trivial objective).
4. Stop: the delay from a cancel (and from a SIGTERM) to the end of the task, while a real
   `vtvl worker` (a process pool of one) flies a 600 s closed-loop flight (NMPC, scenario I).
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "tests" / "service"), str(REPO / "tests" / "e2e")]


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1))))]


def machine() -> str:
    from vtvl.bench import machine as machine_facts
    m = machine_facts()
    return (f"{m['host']} | {m['cpu']} | {m['cores']} CPUs | {m['system']} | "
            f"Python {m['python']} | SQLite {sqlite3.sqlite_version}")


# ---------------------------------------------------------------------------------------------- 1. REST

def _fill_evaluations(store, sid: int, total: int) -> None:
    """Top the study up to `total` stored evaluations (distinct keys, the shape the runner writes)."""
    have = store.count_evaluations(sid)
    with store.transaction() as conn:
        for i in range(have, total):
            conn.execute("INSERT INTO evaluations (eval_key, study_id, task_id, design_json, seed, code_version, "
                         "status, metrics_json, error, wall_time_s, worker, created_at) "
                         "VALUES (?, ?, NULL, ?, 0, 'bench', 'ok', ?, NULL, 0.001, 'bench', ?)",
                         (f"bench-{sid}-{i}", sid, json.dumps({"x": i * 1e-4, "y": 0.0}),
                          json.dumps({"f1": 1.0, "f2": 1.0, "stable": True}), time.time()))


def bench_rest(requests: int, clients: int, stored_evaluations: int = 10000) -> dict:
    import httpx
    from e2e_helpers import Cluster
    from service_helpers import run_worker_inline, study
    from vtvl.study.plan import create_study
    from vtvl.study.store import Store
    with tempfile.TemporaryDirectory() as d:
        c = Cluster(Path(d), lcm_url=None)
        store = Store(c.db)
        sid, _ = create_study(store, study("bench"))
        store._conn().execute("UPDATE studies SET owner = 'local'")
        run_worker_inline(c.db)
        _fill_evaluations(store, sid, stored_evaluations)
        try:
            c.start_service()
            url = f"{c.url}/v1/studies/{sid}"
            lat: list[float] = []
            lock = threading.Lock()

            def client(n: int) -> None:
                mine = []
                with httpx.Client() as h:
                    h.get(url)  # connect
                    for _ in range(n):
                        t0 = time.perf_counter()
                        r = h.get(url)
                        mine.append(time.perf_counter() - t0)
                        assert r.status_code == 200
                with lock:
                    lat.extend(mine)

            t0 = time.perf_counter()
            ts = [threading.Thread(target=client, args=(requests // clients,)) for _ in range(clients)]
            for t in ts:
                t.start()
            for t in ts:
                t.join()
            wall = time.perf_counter() - t0
        finally:
            c.close()
    print(f"REST GET /v1/studies/{{id}} ({stored_evaluations} stored evaluations): {len(lat)} requests, "
          f"{clients} keep-alive loopback clients: "
          f"p50 {pct(lat, 50) * 1e3:.2f} ms, p99 {pct(lat, 99) * 1e3:.2f} ms, max {max(lat) * 1e3:.1f} ms, "
          f"{len(lat) / wall:.0f} requests/s")
    return {"requests": len(lat), "clients": clients, "p50_s": pct(lat, 50), "p99_s": pct(lat, 99), "max_s": max(lat),
            "requests_per_s": len(lat) / wall, "stored_evaluations": stored_evaluations}


# ---------------------------------------------------------------------------------------------- 4. stop

def bench_stop(repetitions: int = 3) -> dict:
    """Seconds from a cancel / a SIGTERM to the end of a task whose worker is inside a long flight."""
    import signal
    from e2e_helpers import PYTHON, Proc, wait_for
    from vtvl.study.plan import create_study
    from vtvl.study.store import Store
    sys.path.insert(0, str(REPO / "tests" / "e2e"))
    from test_stop import long_flight_study
    out = {"cancel_s": [], "sigterm_s": []}
    with tempfile.TemporaryDirectory() as d:
        for rep in range(repetitions):
            for how in ("cancel", "sigterm"):
                db = str(Path(d) / f"{how}-{rep}.db")
                store = Store(db)
                sid, _ = create_study(store, long_flight_study(f"stop-{how}-{rep}"))
                calls = Path(d) / f"{how}-{rep}.calls"
                w = Proc(f"{how}-{rep}", [PYTHON, "-m", "vtvl.cli", "worker", "--db", db, "--workers", "1",
                                          "--lease", "60", "--heartbeat", "5", "--poll", "0.1"], Path(d),
                         {"VTVL_STUDY_CALL_LOG": str(calls)})
                try:
                    wait_for(lambda: calls.exists() and calls.read_text(), timeout_s=300, what="the flight")
                    time.sleep(1.0)  # inside the flight (about 10 s of wall time)
                    t0 = time.perf_counter()
                    if how == "cancel":
                        store.cancel_study(sid)
                        wait_for(lambda: store.tasks(sid)[0]["state"] != "running", timeout_s=600, every_s=0.005,
                                 what="the task to end")
                    else:
                        w.p.send_signal(signal.SIGTERM)
                        w.p.wait(600)
                    out[f"{how}_s"].append(time.perf_counter() - t0)
                finally:
                    w.close()
    res = {k: {"median_s": statistics.median(v), "max_s": max(v), "n": len(v)} for k, v in out.items()}
    print(f"stop inside a 600 s flight (`vtvl worker --workers 1`): cancel -> task ended median "
          f"{res['cancel_s']['median_s'] * 1e3:.0f} ms (max {res['cancel_s']['max_s'] * 1e3:.0f} ms), SIGTERM -> "
          f"worker exited median {res['sigterm_s']['median_s'] * 1e3:.0f} ms (max "
          f"{res['sigterm_s']['max_s'] * 1e3:.0f} ms), {repetitions} each")
    return res


# ---------------------------------------------------------------------------------------------- 2. LCM -> SSE

LCM_RESULT = "VTVL_BENCH_LCM_RESULT "


def bench_lcm(n: int) -> dict:
    """LCM -> SSE delays ({"skipped": why} when `unshare -n` is not available)."""
    if os.environ.get("VTVL_BENCH_NETNS") != "1":
        import shutil
        if shutil.which("unshare") is None:
            why = "`unshare` is not installed (util-linux), so multicast cannot be kept in a namespace"
            print(f"LCM -> SSE: skipped ({why})")
            return {"skipped": why}
        if os.geteuid() != 0:
            why = "needs root for `unshare -n`, so that multicast stays in a namespace"
            print(f"LCM -> SSE: skipped ({why})")
            return {"skipped": why}
        setup = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo"
        r = subprocess.run(["unshare", "-n", "sh", "-c", f'{setup} && exec "$0" "$1" --only lcm --events "$2"',
                            sys.executable, __file__, str(n)], env={**os.environ, "VTVL_BENCH_NETNS": "1"},
                           check=False, capture_output=True, text=True)
        result = None
        for line in r.stdout.splitlines():
            if line.startswith(LCM_RESULT):
                result = json.loads(line[len(LCM_RESULT):])
            else:
                print(line)
        if result is None:
            why = f"`unshare -n` run failed (exit {r.returncode}): {(r.stderr.strip().splitlines() or ['?'])[-1]}"
            print(f"LCM -> SSE: skipped ({why})")
            return {"skipped": why}
        return result
    from e2e_helpers import LCM_URL, Cluster, wait_for
    from service_helpers import study
    from vtvl.progress_lcm import Publisher
    from vtvl.study.client import iter_events
    from vtvl.study.plan import create_study
    from vtvl.study.store import Store
    import httpx
    with tempfile.TemporaryDirectory() as d:
        c = Cluster(Path(d))
        store = Store(c.db)
        sid, _ = create_study(store, study("lcm-bench"))
        store._conn().execute("UPDATE studies SET owner = 'local'")
        try:
            c.start_service()
            got: list[dict] = []
            recv_at: list[int] = []

            def reader():
                for ev in iter_events(c.url, sid):
                    recv_at.append(int(time.time() * 1e6))
                    got.append(ev)
                    if ev["event"] == "study_cancelled":
                        return

            t = threading.Thread(target=reader, daemon=True)
            t.start()
            wait_for(lambda: httpx.get(f"{c.url}/v1/health").json()["sse_clients"] == 1, what="SSE client")
            pub = Publisher(LCM_URL, "bench")
            for i in range(n):
                data = {"iteration": i, "evaluations_done": i, "evaluations_total": n, "best_objective": 1.0 / (i + 1)}
                eid = store.add_event(sid, "iteration", data, task_id=1)
                pub.publish({"event_id": eid, "study_id": sid, "task_id": 1, "kind": "iteration",
                             "data": {**data, "kind": "iteration", "study_id": sid, "task_id": 1}})
                time.sleep(0.01)
            time.sleep(0.5)
            store.cancel_study(sid)
            t.join(30)
        finally:
            c.close()
    delays = [(ra - ev["data"]["published_utime"]) / 1e3 for ev, ra in zip(got, recv_at)
              if isinstance(ev["data"], dict) and ev["data"].get("published_utime")]
    relay = [(ev["data"]["relayed_utime"] - ev["data"]["published_utime"]) / 1e3 for ev in got
             if isinstance(ev["data"], dict) and ev["data"].get("published_utime")]
    print(f"LCM publish -> SSE receive: {len(delays)} of {n} events relayed live "
          f"({n - len(delays)} came from the store): p50 {pct(delays, 50):.2f} ms, p99 {pct(delays, 99):.2f} ms "
          f"(publish -> service LCM thread: p50 {pct(relay, 50):.2f} ms)")
    result = {"events": n, "relayed_live": len(delays)}
    if delays:
        result.update({"p50_s": pct(delays, 50) / 1e3, "p99_s": pct(delays, 99) / 1e3})
    print(LCM_RESULT + json.dumps(result))
    return result


# ---------------------------------------------------------------------------------------------- 3. store throughput

def _put_many(db: str, start: int, n: int, barrier) -> None:
    from vtvl.study.store import Store
    s = Store(db)
    metrics = {"f1": 0.5, "f2": 0.25, "stable": True, "qp_iterations_p99": 12.0, "landing_error_xy_m": 0.031}
    barrier.wait()
    for i in range(start, start + n):
        s.put_evaluation(f"key-{i:012d}", study_id=None, task_id=None, design={"x": i * 1e-3, "y": -i * 1e-3},
                         seed=i % 3, code_version="bench", status="ok", metrics=metrics, error=None,
                         wall_time_s=1e-3, worker=f"bench:{os.getpid()}")


def _optuna_many(url: str, name: str, n: int, barrier) -> None:
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    st = optuna.load_study(study_name=name, storage=url)
    barrier.wait()
    st.optimize(lambda t: t.suggest_float("x", -1, 1) ** 2 + t.suggest_float("y", -1, 1) ** 2, n_trials=n)


def _procs(target, args_of, k: int) -> float:
    ctx = mp.get_context("spawn")
    barrier = ctx.Barrier(k + 1)
    ps = [ctx.Process(target=target, args=(*args_of(i), barrier)) for i in range(k)]
    for p in ps:
        p.start()
    barrier.wait()
    t0 = time.perf_counter()
    for p in ps:
        p.join()
    assert all(p.exitcode == 0 for p in ps), [p.exitcode for p in ps]
    return time.perf_counter() - t0


def bench_store(per_worker: int, workers: int = 8) -> None:
    from vtvl.study.store import Store
    with tempfile.TemporaryDirectory() as d:
        db = str(Path(d) / "s.db")
        Store(db).close()
        wall = _procs(_put_many, lambda i: (db, i * per_worker, per_worker), workers)
        n = Store(db).count_evaluations()
        assert n == workers * per_worker
    store_rate = n / wall
    print(f"store: {workers} processes x {per_worker} put_evaluation (a transaction each): "
          f"{store_rate:.0f} evaluations/s ({wall:.2f} s)")

    from e2e_helpers import Cluster, wait_for
    from service_helpers import study
    from vtvl.study.plan import create_study
    with tempfile.TemporaryDirectory() as d:
        c = Cluster(Path(d), lcm_url=None)
        s = Store(c.db)
        try:
            ws = [c.start_worker(f"w{i}", extra=["--poll", "0.02"]) for i in range(workers)]
            wait_for(lambda: all("started on" in w.text() for w in ws), what="workers")
            doc = study("throughput", divisions=63, optimizer={"max_evaluations": 40, "fd_step": 1e-4})
            t0 = time.perf_counter()
            sid, _ = create_study(s, doc)
            wait_for(lambda: s.get_study(sid)["state"] == "complete", timeout_s=600, every_s=0.01, what="study")
            wall = time.perf_counter() - t0
        finally:
            c.close()
        n = s.count_evaluations(sid)
    worker_rate = n / wall
    print(f"workers: {workers} `vtvl worker --inline` processes, analytic study of 64 tasks: {n} evaluations "
          f"recorded in {wall:.2f} s = {worker_rate:.0f} evaluations/s (claims, SLSQP, events included)")

    try:
        import optuna
    except ImportError:
        print("optuna: not installed (pip install optuna): no comparison")
        return
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with tempfile.TemporaryDirectory() as d:
        url = f"sqlite:///{d}/optuna.db"
        optuna.create_study(study_name="bench", storage=url)
        per = max(50, per_worker // 20)
        wall = _procs(_optuna_many, lambda i: (url, "bench", per), workers)
        n = len(optuna.load_study(study_name="bench", storage=url).trials)
    opt_rate = n / wall
    print(f"optuna {optuna.__version__} RDBStorage on SQLite: {workers} processes x {per} trials: "
          f"{opt_rate:.0f} trials/s ({wall:.2f} s)")
    print(f"ratio: store {store_rate / opt_rate:.1f}x, full workers {worker_rate / opt_rate:.1f}x Optuna "
          f"(goal: 10x)")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="rest,lcm,store,stop")
    ap.add_argument("--requests", type=int, default=4000)
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--events", type=int, default=300)
    ap.add_argument("--evaluations", type=int, default=2000, help="per store process")
    args = ap.parse_args()
    parts = args.only.split(",")
    if os.environ.get("VTVL_BENCH_NETNS") != "1":
        print(f"machine: {machine()}")
    if "rest" in parts:
        bench_rest(args.requests, args.clients)
    if "lcm" in parts:
        bench_lcm(args.events)
    if "store" in parts:
        bench_store(args.evaluations)
    if "stop" in parts:
        bench_stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
