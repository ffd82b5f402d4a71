"""`make bench` / `vtvl bench`: one table of vtvl's speed figures, headed by the machine.

    vtvl bench [run] [--quick] [--skip PART,...]   the table; JSON to bench/results/<timestamp>.json
    vtvl bench compare A.json B.json               two runs side by side with ratios B / A

Parts (``--skip`` takes their names):

- ``core``: Google Benchmark (build/core/vtvl_bench): the NMPC full SQP and
  RTI step along a closed-loop run on the prediction model (median and p99
  per step from the binary's own per-step timer), the C API's steps (NMPC SQP,
  RTI feedback, EKF update, the whole flight-software step, on ten seconds of
  the prediction model flown by vtvl_fsw), and the other core items;
- ``casadi``: the same OCP in CasADi + IPOPT and sqpmethod + qrqp (full and
  one iteration) beside our SQP/RTI, in the same run (bench/nmpc_casadi.py),
  with the ratios;
- ``flight``: a 60 s scenario II flight with NMPC SQP and RTI on one core,
  and Monte Carlo flights per second of scenario II on all cores;
- ``study``: evaluations per second of design studies (analytic evaluator:
  runner, NLopt and store; short closed-loop flights on all cores);
- ``dask``: evaluations per second of a small closed-loop study on a Dask
  cluster on loopback at one and two Dask workers (started by
  deploy/cluster.sh, as deploy/multihost.md puts them on hosts), and the
  ratio, from bench/dask_bench.py;
- ``service``: the REST latency of GET /v1/studies/{id} on a study of 10,000
  stored evaluations (p50, p99), the delay of a cancel and of a SIGTERM inside
  a long flight, and the LCM -> SSE delay (skipped, saying why, where `unshare -n` is not available)
  from bench/service_bench.py;
- ``ui``: the dashboard's time to the first render of the design-map chart for a
  study of 10,000 evaluations (p50 of 5 headless chromium loads, bench/ui_bench.py).
- ``sil``: software in the loop on the wall clock (bench/sil_bench.py): a
  scenario II flight of `vtvl plant --realtime` against `vtvl fsw` over LCM,
  the command latency p50 / p99 and the deadline misses (skipped, saying why,
  where `unshare -n` is not available).

Every item that fails is a row saying so; the table never stops on one.
Benchmarks never assert on time.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
BENCH_BIN = REPO / "build" / "core" / "vtvl_bench"
RESULTS = REPO / "bench" / "results"
SCHEMA = "vtvl.bench/1"
PARTS = ("core", "casadi", "flight", "study", "dask", "service", "ui", "sil")
TIME_UNITS = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}


def machine() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "machine": platform.machine(),
            "system": f"{platform.system()} {platform.release()}", "host": platform.node()}


def _load_bench_module(name: str):
    spec = importlib.util.spec_from_file_location(f"vtvl_bench_{name}", REPO / "bench" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _error(key: str, item: str, e: BaseException) -> dict:
    return {"key": key, "item": item, "error": f"{type(e).__name__}: {e}"}


# ---------------------------------------------------------------------------------------------- parts

NMPC_ITEMS = {"BM_NmpcSqpStep": ("nmpc_sqp_step", "NMPC full SQP step (Google Benchmark, per step)"),
              "BM_NmpcRtiStep": ("nmpc_rti_step", "NMPC RTI step (Google Benchmark, per step)"),
              # the C API (bench/core/bench_capi.cpp): ten seconds of the prediction model flown by vtvl_fsw
              "BM_CApiNmpcSqpStep": ("capi_nmpc_sqp_step", "C API vtvl_nmpc_step, SQP (per step)"),
              "BM_CApiNmpcRtiFeedback": ("capi_nmpc_rti_feedback", "C API vtvl_nmpc_feedback, RTI feedback phase"),
              "BM_CApiEkfUpdate": ("capi_ekf_update", "C API vtvl_ekf_update (one 0.1 s interval)"),
              "BM_CApiFswStep": ("capi_fsw_step", "C API vtvl_fsw_step (EKF, mission, observer, NMPC, inverse)")}


def core_benchmarks(quick: bool = False) -> list[dict]:
    """Google Benchmark items: NMPC steps from their per-step counters, the rest median/p99 over repetitions."""
    if not BENCH_BIN.exists():
        raise FileNotFoundError(f"{BENCH_BIN} not built (make bench builds it)")
    reps = 3 if quick else 15
    with tempfile.TemporaryDirectory() as tmp:
        # The JSON goes to a file: some benchmarks print their own tables to stdout.
        path = Path(tmp) / "core.json"
        subprocess.run([str(BENCH_BIN), f"--benchmark_repetitions={reps}", "--benchmark_min_time=0.05",
                        f"--benchmark_out={path}", "--benchmark_out_format=json"],
                       capture_output=True, text=True, check=True)
        data = json.loads(path.read_text())
    per: dict[str, list[dict]] = {}
    for b in data["benchmarks"]:
        if b.get("run_type") == "iteration":
            per.setdefault(b["run_name"], []).append(b)
    rows = []
    for name, runs in per.items():
        base = name.split("/")[0]  # run names carry their settings: BM_NmpcSqpStep/iterations:400
        if base in NMPC_ITEMS and all("median_us" in r for r in runs):
            key, item = NMPC_ITEMS[base]
            # each repetition replays the closed-loop run and times every step: the median of the
            # repetitions' per-step medians and p99s
            rows.append({"key": key, "item": item, "unit": "s",
                         "median": statistics.median(r["median_us"] for r in runs) * 1e-6,
                         "p99": statistics.median(r["p99_us"] for r in runs) * 1e-6, "repetitions": len(runs),
                         "sqp_iterations_per_step": runs[0].get("sqp_it_per_step"),
                         "qp_iterations_per_step": runs[0].get("qp_it_per_step"),
                         "linearisation_median_s": statistics.median(r.get("prep_median_us", 0.0) for r in runs) * 1e-6})
            continue
        t = [r["real_time"] * TIME_UNITS.get(r["time_unit"], 1.0) for r in runs]
        row = {"key": f"core.{name}", "item": f"core {name}", "unit": "s", "median": statistics.median(t),
               "p99": float(np.percentile(t, 99)), "repetitions": len(t)}
        if "items_per_second" in runs[0]:
            row["per_second"] = runs[0]["items_per_second"]
        rows.append(row)
    order = {k: i for i, k in enumerate(v[0] for v in NMPC_ITEMS.values())}
    rows.sort(key=lambda r: order.get(r["key"], len(order)))
    return rows


def casadi_rows(steps: int) -> list[dict]:
    mod = _load_bench_module("nmpc_casadi")
    r = mod.compare(steps, quiet=True)
    s = r["solvers"]
    v = r["casadi_version"]
    rows = []
    labels = [("ours_sqp", "same OCP: ours SQP (Python driver, C++ timer)"),
              ("ours_rti", "same OCP: ours RTI (Python driver, C++ timer)"),
              ("casadi IPOPT", f"same OCP: CasADi {v} + IPOPT"),
              ("casadi sqpmethod+qrqp GN full", f"same OCP: CasADi {v} sqpmethod+qrqp, full"),
              ("casadi sqpmethod+qrqp GN 1 it", f"same OCP: CasADi {v} sqpmethod+qrqp, 1 iteration")]
    for k, label in labels:
        rows.append({"key": f"casadi.{k}", "item": label, "unit": "s", "median": s[k]["median_s"], "p99": s[k]["p99_s"],
                     "repetitions": s[k]["steps"]})
    for k, ratio in r["ratios"].items():
        rows.append({"key": f"ratio.{k}", "item": f"ratio {k} (median, same run)", "unit": "x", "median": ratio})
    return rows


def timed(fn, repeats: int) -> dict:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return {"median": statistics.median(ts), "p99": float(np.percentile(ts, 99)), "repetitions": repeats, "unit": "s"}


def flight_rows(quick: bool = False) -> list[dict]:
    import vtvl
    rows = []
    repeats = 1 if quick else 3
    for method in ("sqp", "rti"):
        key, item = f"flight_ii_{method}", f"60 s scenario II flight, NMPC {method.upper()}, one core"
        try:
            r = timed(lambda: vtvl.simulate("II", seeds=[1], nmpc_method=method, keep_trajectories=False,
                                            threads=1), repeats)
            rows.append({"key": key, "item": item, **r})
        except Exception as e:  # the table reports what failed instead of stopping
            rows.append(_error(key, item, e))
    cores = os.cpu_count() or 1
    n = 2 * cores if quick else 4 * cores
    key, item = "monte_carlo_ii", f"Monte Carlo scenario II (SQP), {n} flights on {cores} cores"
    try:
        t0 = time.perf_counter()
        vtvl.simulate("II", seeds=list(range(n)), keep_trajectories=False, threads=cores)
        rows.append({"key": key, "item": item, "median": n / (time.perf_counter() - t0), "unit": "flights/s"})
    except Exception as e:
        rows.append(_error(key, item, e))
    return rows


def _tiny_closed_loop_study() -> dict:
    return {
        "schema": "vtvl.study/1", "name": "bench-closed-loop",
        "base": {"scenario_label": "I", "estimator": "truth", "nmpc_method": "rti", "duration_s": 10.0},
        "seeds": [0, 1],
        "variables": [{"name": "w_position_xy", "paths": ["controller.nmpc.weights.output.position[0]",
                                                          "controller.nmpc.weights.output.position[1]"],
                       "lower": 0.5, "upper": 10.0, "scale": "log"}],
        "objectives": [{"metric": "rms_position_error_m"}],
        "optimizer": {"max_evaluations": 6, "ftol_rel": 1e-4, "xtol_rel": 1e-3},
    }


def _analytic_study() -> dict:
    return {
        "schema": "vtvl.study/1", "name": "bench-analytic", "base": {"scenario_label": "pid", "estimator": "truth"},
        "evaluator": "vtvl.study.analytic:two_quadratics", "seeds": [0, 1],
        "variables": [{"name": "x", "path": "controller.nmpc.weights.output.position[0]", "lower": -1.5,
                       "upper": 1.5, "initial": -1.0},
                      {"name": "y", "path": "controller.nmpc.weights.output.position[1]", "lower": -1.5,
                       "upper": 1.5, "initial": 1.0}],
        "objectives": [{"metric": "f1"}, {"metric": "f2"}],
        "pareto": {"weighted_sum": {"divisions": 8}, "reference_point": [1.5, 1.5]},
        "optimizer": {"max_evaluations": 40, "ftol_rel": 1e-10, "xtol_rel": 1e-8, "fd_step": 1e-6},
    }


def study_rows() -> list[dict]:
    from vtvl.study import InlineExecutor, LocalExecutor, Store, create_study, run_study
    rows = []
    cores = os.cpu_count() or 1
    for key, item, doc, make_ex in (
            ("study_analytic", "design study, analytic evaluator, one process (runner + NLopt + store)",
             _analytic_study(), InlineExecutor),
            ("study_closed_loop", f"design study, 10 s scenario I RTI flights, {cores} worker processes",
             _tiny_closed_loop_study(), LocalExecutor)):
        try:
            with tempfile.TemporaryDirectory() as d:
                store = Store(Path(d) / "bench.db")
                sid, _ = create_study(store, doc)
                with make_ex() as ex:
                    s = run_study(store, sid, ex)
                store.close()
            rows.append({"key": key, "item": item, "median": s["evaluations"] / s["run"]["wall_time_s"],
                         "unit": "evaluations/s", "evaluations": s["evaluations"]})
        except Exception as e:
            rows.append(_error(key, item, e))
    return rows


def dask_rows(quick: bool = False) -> list[dict]:
    mod = _load_bench_module("dask_bench")
    repeats = 1 if quick else 3
    try:
        r = mod.bench_dask(repeats, (1, 2))
    except Exception as e:
        return [_error("dask_study", "design study on a loopback Dask cluster", e)]
    rows = []
    for n in (1, 2):
        rates = r[n]["per_second"]
        rows.append({"key": f"dask_study_{n}", "unit": "evaluations/s", "median": statistics.median(rates),
                     "item": f"design study on Dask (loopback), 30 s RTI flights: {n} worker{'s' * (n > 1)}, "
                             f"load {r[n]['load_average']:.1f}",
                     "repetitions": len(rates), "evaluations": r[n]["evaluations"],
                     "load_average": r[n]["load_average"]})
    rows.append({"key": "dask_study_speedup", "item": "  Dask: 2 workers / 1 worker (evaluations per second)",
                 "unit": "x", "median": rows[1]["median"] / rows[0]["median"]})
    return rows


def service_rows(quick: bool = False) -> list[dict]:
    mod = _load_bench_module("service_bench")
    rows = []
    key, item = "rest_get_study", "service REST GET /v1/studies/{id}, 10,000 evaluations, 4 loopback clients"
    try:
        r = mod.bench_rest(1000 if quick else 4000, 4)
        rows.append({"key": key, "item": item, "unit": "s", "median": r["p50_s"], "p99": r["p99_s"],
                     "per_second": r["requests_per_s"], "repetitions": r["requests"]})
    except Exception as e:
        rows.append(_error(key, item, e))
    try:
        r = mod.bench_stop(1 if quick else 3)
        for how, label in (("cancel", "cancel -> task ended"), ("sigterm", "SIGTERM -> worker exited")):
            rows.append({"key": f"stop_{how}", "item": f"service stop inside a 600 s flight: {label}", "unit": "s",
                         "median": r[f"{how}_s"]["median_s"], "max": r[f"{how}_s"]["max_s"],
                         "repetitions": r[f"{how}_s"]["n"]})
    except Exception as e:
        rows.append(_error("stop", "service stop inside a long flight", e))
    key, item = "lcm_sse_delay", "service LCM publish -> SSE receive"
    try:
        r = mod.bench_lcm(100 if quick else 300)
        if "skipped" in r:
            rows.append({"key": key, "item": item, "skipped": r["skipped"]})
        elif "p50_s" in r:
            rows.append({"key": key, "item": item, "unit": "s", "median": r["p50_s"], "p99": r["p99_s"],
                         "repetitions": r["relayed_live"]})
        else:
            rows.append({"key": key, "item": item, "skipped": "no event was relayed live"})
    except Exception as e:
        rows.append(_error(key, item, e))
    return rows


def ui_rows(quick: bool = False) -> list[dict]:
    rows = []
    for cache, key, item in [
            (True, "ui_design_map_render", "dashboard: design map first render, 10,000 evaluations (goal 1 s)"),
            (False, "ui_design_map_render_cold", "dashboard: the same, browser cache off (plotly.min.js compiled)")]:
        try:
            r = _load_bench_module("ui_bench").bench_design_map(10000, 3 if quick else 5, cache=cache)
            rows.append({"key": key, "item": item, "unit": "s", "median": r["p50_s"], "max": r["max_s"],
                         "repetitions": r["loads"]})
        except Exception as e:
            rows.append(_error(key, item, e))
    return rows


def sil_rows(quick: bool = False) -> list[dict]:
    mod = _load_bench_module("sil_bench")
    dur = 20.0 if quick else 60.0
    key, item = "sil_command_latency", f"SIL real time over LCM, {dur:.0f} s scenario II: command latency"
    try:
        r = mod.bench_sil(dur)
        if "skipped" in r:
            return [{"key": key, "item": item, "skipped": r["skipped"]}]
        if "latency_p50_ms" not in r:
            return [{"key": key, "item": item, "skipped": "no control instant was answered"}]
        return [{"key": key, "item": item, "unit": "ms", "median": r["latency_p50_ms"], "p99": r["latency_p99_ms"],
                 "repetitions": r["answered"]},
                {"key": "sil_deadline_misses", "item": f"SIL real time: deadline misses of {r['control_instants']} "
                                                       "control instants", "unit": "misses",
                 "median": r["deadline_misses"]}]
    except Exception as e:
        return [_error(key, item, e)]


# ---------------------------------------------------------------------------------------------- table

def fmt(v, unit: str) -> str:
    if v is None:
        return ""
    if unit in TIME_UNITS:
        s = v * TIME_UNITS[unit]
        if s < 1e-6:
            return f"{s * 1e9:.1f} ns"
        if s < 1e-3:
            return f"{s * 1e6:.2f} us"
        if s < 1:
            return f"{s * 1e3:.2f} ms"
        return f"{s:.3f} s"
    if unit == "x":
        return f"{v:.2f}x"
    return f"{v:.4g} {unit}"


def header(m: dict) -> str:
    return f"vtvl benchmarks - {m['cpu']}, {m['cores']} cores ({m.get('machine', '?')}, Python {m['python']})"


def print_table(doc: dict, file=sys.stdout) -> None:
    print(header(doc["machine"]), file=file)
    print(f"{'item':<72} {'median':>12} {'p99':>12} {'rate':>12}", file=file)
    for r in doc["rows"]:
        if "error" in r:
            print(f"{r['item']:<72} failed: {r['error'][:80]}", file=file)
        elif "skipped" in r:
            print(f"{r['item']:<72} skipped: {r['skipped']}", file=file)
        else:
            rate = f"{r['per_second']:.4g}/s" if "per_second" in r else ""
            print(f"{r['item']:<72} {fmt(r['median'], r['unit']):>12} {fmt(r.get('p99'), r['unit']):>12} {rate:>12}",
                  file=file)


def run(quick: bool = False, skip=(), out_dir: Path = RESULTS) -> tuple[dict, Path]:
    m = machine()
    rows: list[dict] = []
    if "core" not in skip:
        try:
            rows += core_benchmarks(quick)
        except Exception as e:
            rows.append(_error("core", "core (Google Benchmark)", e))
    if "casadi" not in skip:
        try:
            rows += casadi_rows(40 if quick else 100)
        except Exception as e:
            rows.append(_error("casadi", "same OCP in CasADi (bench/nmpc_casadi.py)", e))
    if "flight" not in skip:
        rows += flight_rows(quick)
    if "study" not in skip:
        rows += study_rows()
    if "dask" not in skip:
        rows += dask_rows(quick)
    if "service" not in skip:
        try:
            rows += service_rows(quick)
        except Exception as e:
            rows.append(_error("service", "service (bench/service_bench.py)", e))
    if "ui" not in skip:
        rows += ui_rows(quick)
    if "sil" not in skip:
        rows += sil_rows(quick)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    import vtvl
    doc = {"schema": SCHEMA, "machine": m, "time": stamp,
           "code_version": f"{vtvl.__version__}+{getattr(vtvl._core, 'git_commit', 'unknown')}", "rows": rows}
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{stamp}.json"
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return doc, path


def read_results(path) -> dict:
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: cannot read bench results: {e}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("rows"), list) or "machine" not in doc:
        raise ValueError(f"{path}: not a vtvl bench result (needs machine and rows)")
    return doc


def compare_results(a: dict, b: dict) -> list[dict]:
    """Rows matched by key (items only one run has are listed too): A, B and B / A for median and p99."""
    def keyed(doc):
        return {r.get("key", r["item"]): r for r in doc["rows"]}
    ka, kb = keyed(a), keyed(b)
    keys = list(ka) + [k for k in kb if k not in ka]
    out = []
    for k in keys:
        ra, rb = ka.get(k), kb.get(k)
        row = {"key": k, "item": (ra or rb)["item"], "unit": (ra or rb).get("unit"), "a": ra, "b": rb}
        for stat in ("median", "p99"):
            va = ra.get(stat) if ra else None
            vb = rb.get(stat) if rb else None
            row[f"{stat}_ratio"] = vb / va if isinstance(va, (int, float)) and isinstance(vb, (int, float)) and va \
                else None
        out.append(row)
    return out


def print_compare(a: dict, b: dict, name_a: str, name_b: str, file=sys.stdout) -> None:
    print(f"A: {name_a} - {header(a['machine'])}, {a.get('time', '?')}", file=file)
    print(f"B: {name_b} - {header(b['machine'])}, {b.get('time', '?')}", file=file)
    print("ratio = B / A (times: below 1 is faster; rates: above 1 is faster)", file=file)
    print(f"{'item':<72} {'A median':>12} {'B median':>12} {'ratio':>7} {'A p99':>12} {'B p99':>12} {'ratio':>7}",
          file=file)

    def cell(r, stat, unit):
        if r is None:
            return "-"
        if "error" in r:
            return "failed"
        if "skipped" in r:
            return "skipped"
        return fmt(r.get(stat), unit) or "-"

    for row in compare_results(a, b):
        unit = row["unit"] or ""
        ratios = [f"{row[f'{s}_ratio']:.3f}" if row[f"{s}_ratio"] is not None else "" for s in ("median", "p99")]
        print(f"{row['item']:<72} {cell(row['a'], 'median', unit):>12} {cell(row['b'], 'median', unit):>12} "
              f"{ratios[0]:>7} {cell(row['a'], 'p99', unit):>12} {cell(row['b'], 'p99', unit):>12} {ratios[1]:>7}",
              file=file)


def main_run(args) -> int:
    skip = {s.strip() for s in (args.skip or "").split(",") if s.strip()}
    bad = skip - set(PARTS)
    if bad:
        print(f"vtvl bench: --skip: unknown part(s) {', '.join(sorted(bad))} (have {', '.join(PARTS)})",
              file=sys.stderr)
        return 2
    doc, path = run(args.quick, skip, Path(args.out_dir) if args.out_dir else RESULTS)
    print_table(doc)
    print(f"results: {path}")
    return 0


def main_compare(args) -> int:
    try:
        a, b = read_results(args.a), read_results(args.b)
    except ValueError as e:
        print(f"vtvl bench compare: {e}", file=sys.stderr)
        return 2
    print_compare(a, b, args.a, args.b)
    return 0


def _add_run_options(p) -> None:
    p.add_argument("--quick", action="store_true", help="fewer repetitions (a rough table in a few minutes)")
    p.add_argument("--skip", default="", help=f"comma-separated parts to leave out: {', '.join(PARTS)}")
    p.add_argument("--out-dir", default=None, help="where the results JSON goes (default bench/results)")


def register(sub) -> None:
    p = sub.add_parser("bench", help="the benchmark table (JSON to bench/results/); compare two runs")
    _add_run_options(p)
    p.set_defaults(func=main_run)
    bsub = p.add_subparsers(dest="bench_command")
    r = bsub.add_parser("run", help="run the benchmarks and print the table (the default)")
    _add_run_options(r)
    r.set_defaults(func=main_run)
    c = bsub.add_parser("compare", help="print two results files side by side with ratios B / A")
    c.add_argument("a", help="results JSON (A)")
    c.add_argument("b", help="results JSON (B)")
    c.set_defaults(func=main_compare)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vtvl.bench")
    register(ap.add_subparsers(dest="command"))
    args = ap.parse_args(["bench", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
