"""`make bench`: one table of vtvl's speed figures, with the machine noted.

Runs the Google Benchmark binary of the core (build/core/vtvl_bench) and a
Python harness for end-to-end figures, prints median and p99 per item and
writes the results as JSON to bench/results/. Never asserts on time.
"""
from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
BENCH_BIN = REPO / "build" / "core" / "vtvl_bench"


def machine() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "machine": platform.machine()}


def core_benchmarks(filter_: str = ".") -> list[dict]:
    """Google Benchmark items with median and p99 over repetitions."""
    if not BENCH_BIN.exists():
        raise FileNotFoundError(f"{BENCH_BIN} not built (make bench builds it)")
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        # The JSON goes to a file: some benchmarks print their own tables to stdout.
        path = Path(tmp) / "core.json"
        subprocess.run([str(BENCH_BIN), f"--benchmark_filter={filter_}", "--benchmark_repetitions=15",
                        "--benchmark_min_time=0.05", f"--benchmark_out={path}", "--benchmark_out_format=json"],
                       capture_output=True, text=True, check=True)
        data = json.loads(path.read_text())
    per: dict[str, list[float]] = {}
    unit: dict[str, str] = {}
    items: dict[str, float] = {}
    for b in data["benchmarks"]:
        if b.get("run_type") != "iteration":
            continue
        name = b["run_name"]
        per.setdefault(name, []).append(b["real_time"])
        unit[name] = b["time_unit"]
        if "items_per_second" in b:
            items.setdefault(name, b["items_per_second"])
    rows = []
    for name, t in per.items():
        row = {"item": name, "unit": unit[name], "median": statistics.median(t), "p99": float(np.percentile(t, 99)),
               "repetitions": len(t)}
        if name in items:
            row["per_second"] = items[name]
        rows.append(row)
    return rows


def timed(fn, repeats: int) -> dict:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return {"median": statistics.median(ts), "p99": float(np.percentile(ts, 99)), "repetitions": repeats, "unit": "s"}


def end_to_end() -> list[dict]:
    import vtvl
    rows = []
    for method in ("sqp", "rti"):
        try:
            r = timed(lambda: vtvl.simulate("II", seeds=[1], nmpc_method=method, keep_trajectories=False,
                                            threads=1), 3)
            rows.append({"item": f"60 s scenario II flight, NMPC {method.upper()}, one core", **r})
        except Exception as e:  # the table reports what failed instead of stopping
            rows.append({"item": f"60 s scenario II flight, NMPC {method.upper()}", "error": str(e)})
    try:
        n = 8
        t0 = time.perf_counter()
        vtvl.simulate("II", seeds=list(range(n)), keep_trajectories=False, threads=os.cpu_count() or 1)
        dt = time.perf_counter() - t0
        rows.append({"item": f"Monte Carlo scenario II, {n} flights on {os.cpu_count()} cores", "median": n / dt,
                     "unit": "flights/s"})
    except Exception as e:
        rows.append({"item": "Monte Carlo scenario II", "error": str(e)})
    try:
        r = timed(lambda: vtvl.simulate("pid", seeds=[1], estimator="truth", keep_trajectories=False, threads=1), 3)
        rows.append({"item": "60 s PID+FF flight (truth feedback), one core", **r})
    except Exception as e:
        rows.append({"item": "60 s PID+FF flight", "error": str(e)})
    return rows


def fmt(v: float, unit: str) -> str:
    if unit in ("ns", "us", "ms", "s"):
        scale = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[unit]
        s = v * scale
        if s < 1e-6:
            return f"{s * 1e9:.1f} ns"
        if s < 1e-3:
            return f"{s * 1e6:.2f} us"
        if s < 1:
            return f"{s * 1e3:.2f} ms"
        return f"{s:.3f} s"
    return f"{v:.4g} {unit}"


def main(argv=None) -> int:
    m = machine()
    print(f"vtvl benchmarks - {m['cpu']}, {m['cores']} cores, Python {m['python']}")
    print(f"{'item':<60} {'median':>14} {'p99':>14} {'rate':>16}")
    rows = []
    try:
        rows += core_benchmarks()
    except Exception as e:
        rows.append({"item": "core (Google Benchmark)", "error": str(e)})
    rows += end_to_end()
    for r in rows:
        if "error" in r:
            print(f"{r['item']:<60} {'failed: ' + r['error'][:60]}")
            continue
        rate = f"{r['per_second']:.3g}/s" if "per_second" in r else ""
        p99 = fmt(r["p99"], r["unit"]) if "p99" in r else ""
        print(f"{r['item']:<60} {fmt(r['median'], r['unit']):>14} {p99:>14} {rate:>16}")
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    path = out / f"bench-{stamp}.json"
    path.write_text(json.dumps({"machine": m, "time": stamp, "rows": rows}, indent=2))
    print(f"results: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
