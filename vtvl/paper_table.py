"""`vtvl paper-table`: the scenarios of the paper over N seeds beside its Table 4, and a flight-test table.

Flies every scenario label of the scenario file that can fly here (III and IV
need the tuned controller of the paper-weights study; a label whose files are
missing is listed with the reason) over the same seeds (common random numbers).

Table 4 is flown in the `paper_compat` landing mode (TABLE4_LANDING_MODE: the
vehicle hovers at z = 0 to 60 s, eqs. 18-20 as the paper computes them) and
prints, per scenario, the mean and 95 % interval of the three metrics, the
number of stable runs, and the paper's single-seed value. Beside it, the
paper's claims as paired comparisons (IV against II, IV against I, III
against II): per metric the mean of the per-seed differences with its 95 %
Student-t interval, as a change relative to the baseline's mean, next to the
paper's relative change. The seeds are common to every scenario, so the
pairing removes the seed-to-seed spread.

Both tables are flown on seeds 100-119 by default (FIRST_SEED): the weight-tuning
studies train on seeds 0-9 and hold out 100-119, so a tuned scenario is judged
on seeds it was not fitted to.

The flight-test table flies the same labels and seeds in the `flight_test`
landing mode (touchdown detected from the sensors, engines cut) and gives
the touchdown metrics (FLIGHT_TEST_METRICS) with the same interval rules
(`vtvl.stats`), the number of tipped flights, and the paired differences of
the touchdown error, the fuel to touchdown and the fuel over the hover burn
(the rest error too; FLIGHT_TEST_PAIRS: II-I, III-II, and the flight-test-tuned III-ft and IV-ft,
labels Table 4 leaves out, against II and I).

A core that does not know the `landing_mode` option yet flies its default;
each table records the mode requested and the mode the flights report.
Writes DIR/table4.json, DIR/table4.md, DIR/flight_test.json and DIR/flight_test.md.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from vtvl import _core
from vtvl.files import default_path, read_json_source
from vtvl.simulate import simulate, summarize, t_quantile_975
from vtvl.stats import (BOOTSTRAP_RESAMPLES, MIN_SEEDS_FOR_INTERVAL, STUDENT_T, TOO_FEW_SEEDS, format_interval,
                        interval_method)

METRICS = ("landing_error_xy_m", "fuel_used_kg", "rms_position_error_m")
HEADERS = ("landing error xy [m]", "fuel used [kg]", "RMS position error [m]")
ORDER = ("I", "II", "II-naive", "III", "IV", "pid")
#: the labels flown with the weights tuned in flight-test mode (paper-weights-flight-test study): the
#: flight-test table's, not Table 4's
FLIGHT_TEST_TUNED = ("III-ft", "IV-ft")
FLIGHT_TEST_ORDER = ("I", "II", "III", "IV", "III-ft", "IV-ft", "II-naive", "pid")
#: the first seed of both tables: the tuning studies train on seeds 0-9 and hold out 100-119, so the
#: tables are flown on the held-out seeds
FIRST_SEED = 100
# (scenario, baseline): the paper's claims "IV vs II" and "IV vs I", and III vs II (tuning on the mismatch plant).
PAIRS = (("IV", "II"), ("IV", "I"), ("III", "II"))

TABLE4_LANDING_MODE = "paper_compat"
FLIGHT_TEST_LANDING_MODE = "flight_test"
FLIGHT_TEST_METRICS = ("touchdown_error_xy_m", "touchdown_v_down_m_s", "detection_delay_s",
                       "fuel_to_touchdown_kg", "fuel_excess_over_hover_kg", "rest_error_xy_m")
FLIGHT_TEST_HEADERS = ("touchdown error xy [m]", "touchdown v_down [m/s]", "detection delay [s]",
                       "fuel to touchdown [kg]", "fuel over hover [kg]", "rest error xy [m]")
FLIGHT_TEST_PAIRS = (("II", "I"), ("III", "II"), ("III-ft", "II"), ("IV-ft", "II"), ("IV-ft", "I"))
FLIGHT_TEST_PAIRED = ("touchdown_error_xy_m", "rest_error_xy_m", "fuel_to_touchdown_kg", "fuel_excess_over_hover_kg")


def paired_change(x: list[float], base: list[float]) -> dict:
    """Mean per-seed difference x - base with its 95 % CI (Student t), absolute and relative to mean(base)."""
    n = len(x)
    if n != len(base) or n == 0:
        raise ValueError(f"paired comparison needs equal, non-empty seed lists (got {n} and {len(base)})")
    d = [a - b for a, b in zip(x, base)]
    mean = sum(d) / n
    # one seed has no spread to judge by: no interval, nothing significant
    half = t_quantile_975(n - 1) * math.sqrt(sum((v - mean) ** 2 for v in d) / (n - 1)) / math.sqrt(n) \
        if n > 1 else math.nan
    ref = sum(base) / n
    rel = (lambda v: 100.0 * v / ref) if ref != 0 else (lambda v: math.nan)
    rel_lo, rel_hi = rel(mean - half), rel(mean + half)
    if rel_lo > rel_hi:  # a negative baseline mean turns the interval round
        rel_lo, rel_hi = rel_hi, rel_lo
    return {"diff_mean": mean, "diff_ci95": [mean - half, mean + half],
            "rel_pct": rel(mean), "rel_ci95_pct": [rel_lo, rel_hi],
            "significant": n > 1 and ((mean - half > 0) or (mean + half < 0))}


def comparisons(rows: list[dict], paper: dict, pairs=PAIRS, metrics=METRICS) -> list[dict]:
    """The paired comparisons of `pairs` whose two scenarios were both flown on the same seeds.

    A metric is paired over the seeds on which both scenarios report it (a seed without a touchdown
    has none); `n` says how many, and a metric neither reports is left out.
    """
    by = {r["scenario"]: r for r in rows if "per_seed" in r}
    out = []
    for a, b in pairs:
        if a not in by or b not in by or by[a]["seeds"] != by[b]["seeds"]:
            continue
        c = {"scenario": a, "baseline": b, "metrics": {}}
        for m in metrics:
            xa, xb = by[a]["per_seed"].get(m), by[b]["per_seed"].get(m)
            if xa is None or xb is None:
                continue
            both = [(u, v) for u, v in zip(xa, xb) if _finite(u) and _finite(v)]
            if not both:
                continue
            c["metrics"][m] = {**paired_change([u for u, _ in both], [v for _, v in both]), "n": len(both)}
            pa, pb = (paper.get(a) or {}).get(m), (paper.get(b) or {}).get(m)
            c["metrics"][m]["paper_rel_pct"] = 100.0 * (pa - pb) / pb if pa is not None and pb else None
        out.append(c)
    return out


def _finite(v) -> bool:
    return v is not None and math.isfinite(v)


def paper_results() -> dict:
    _, _, doc = read_json_source(default_path("results"), "results")
    return doc.get("scenarios", {})


def simulate_in_mode(label: str, landing_mode: str, **kwargs):
    """simulate(label, landing_mode=..., **kwargs), and what mode the flights report.

    A core that rejects the option (one from before the mission manager) flies its default instead;
    one that ignores it reports no `landing_mode`. Returns (run, {"requested", "flown", "note"?}).
    """
    info = {"requested": landing_mode}
    try:
        run = simulate(label, landing_mode=landing_mode, **kwargs)
    except (TypeError, ValueError, _core.InputError) as e:
        if "landing_mode" not in str(e):
            raise
        run = simulate(label, **kwargs)
        info["note"] = f"this core does not take landing_mode: {e}"
    df = run.metrics
    flown = sorted({str(v) for v in df["landing_mode"].dropna()}) if "landing_mode" in df else []
    info["flown"] = flown[0] if len(flown) == 1 else (flown or None)
    if not flown and "note" not in info:
        info["note"] = "the flights report no landing_mode: a core from before the mission manager"
    elif flown and flown != [landing_mode]:
        info["note"] = f"requested {landing_mode}, the flights report {', '.join(flown)}"
    return run, info


def run_table(seeds: int = 20, labels: list[str] | None = None, nmpc_method: str = "", threads: int = 0,
              progress=None, landing_mode: str = TABLE4_LANDING_MODE, metrics=METRICS, pairs=PAIRS,
              paired_metrics=None, first_seed: int = 0, order=ORDER, exclude=FLIGHT_TEST_TUNED) -> dict:
    """Fly `labels` over seeds first_seed .. first_seed + seeds - 1 in `landing_mode`; per row the summaries
    of `metrics`. Without `labels`: the scenario file's labels in `order`, then the rest, less `exclude`.

    The default is Table 4 (paper_compat, eqs. 18-20, the paper's pairs); `run_flight_test_table`
    is the same with the touchdown metrics in flight-test mode.
    """
    _, _, sdoc = read_json_source(default_path("scenario"), "scenario")
    cases = list(sdoc.get("scenarios", {}))
    labels = labels or [c for c in order if c in cases] + [c for c in cases if c not in order and c not in exclude]
    seed_list = list(range(int(first_seed), int(first_seed) + int(seeds)))
    paper = paper_results()
    rows, modes = [], []
    for label in labels:
        t0 = time.perf_counter()
        try:
            run, mode = simulate_in_mode(label, landing_mode, seeds=seed_list, nmpc_method=nmpc_method,
                                         threads=threads, keep_trajectories=False)
        except _core.InputError as e:
            rows.append({"scenario": label, "error": str(e)})
            continue
        modes.append(mode)
        rows.append(table_row(label, run, metrics, paper.get(label), mode, time.perf_counter() - t0))
        if progress:
            progress(label, rows[-1])
    return {"seeds": seed_list, "nmpc_method": nmpc_method or "file",
            "landing_mode": merge_modes(landing_mode, modes), "metrics": list(metrics), "rows": rows,
            "comparisons": comparisons(rows, paper, pairs, paired_metrics or metrics)}


def run_flight_test_table(seeds: int = 20, labels: list[str] | None = None, nmpc_method: str = "",
                          threads: int = 0, progress=None, first_seed: int = 0) -> dict:
    """The flight-test table: touchdown metrics in flight-test mode, paired as FLIGHT_TEST_PAIRS (the
    flight-test-tuned III-ft and IV-ft against II and I)."""
    return run_table(seeds, labels, nmpc_method, threads, progress, FLIGHT_TEST_LANDING_MODE,
                     FLIGHT_TEST_METRICS, FLIGHT_TEST_PAIRS, FLIGHT_TEST_PAIRED, first_seed,
                     order=FLIGHT_TEST_ORDER, exclude=())


def table_row(label: str, run, metrics, paper: dict | None, mode: dict, wall_s: float) -> dict:
    """One scenario's row: summaries of the metrics it reports, counts, per-seed values for the pairing."""
    s = summarize(run.metrics)
    df = run.metrics.sort_values("seed")
    failures = [(r["seed"], r["metrics"].get("reason", "")) for r in run.runs if not r["metrics"].get("stable", True)]
    row = {"scenario": label, "runs": s["runs"], "stable_runs": s["stable_runs"],
           "unstable": [{"seed": int(k), "reason": why} for k, why in failures],
           **{m: s[m] for m in metrics if m in s}, "paper": paper,
           "seeds": [int(k) for k in df["seed"]],
           # None where a seed lacks the metric (no touchdown), so the JSON stays standard
           "per_seed": {m: [float(v) if math.isfinite(v) else None for v in df[m].astype(float)]
                        for m in metrics if m in df},
           "landing_mode": mode, "config": run.config, "wall_s": wall_s}
    if "tipped_runs" in s:
        row["tipped_runs"] = s["tipped_runs"]
    return row


def merge_modes(requested: str, modes: list[dict]) -> dict:
    """The table's landing mode: requested, flown (one value when every row agrees) and the rows' notes."""
    flown = {json.dumps(m.get("flown")) for m in modes}
    out = {"requested": requested, "flown": modes[0].get("flown") if len(flown) == 1 else None}  # None: no rows
    notes = sorted({m["note"] for m in modes if "note" in m})
    if notes:
        out["note"] = "; ".join(notes)
    return out


def _cell(row: dict, m: str, fmt: str = ".3f") -> str:
    if m not in row:
        return "-"
    s = row[m]
    missing = f" ({s['missing']} seeds without it)" if s.get("missing") else ""
    return f"{s['mean']:{fmt}} {format_interval(s, fmt)}{missing}"


def _mode_line(table: dict) -> str:
    mode = table.get("landing_mode")
    if not mode:
        return ""
    line = f"Landing mode: {mode['requested']}"
    if mode.get("flown") != mode["requested"]:
        line += f" requested; flown: {mode.get('flown') or 'the core default'}"
    return line + (f" ({mode['note']})" if mode.get("note") else "") + "."


def _seeds_line(table: dict) -> str:
    seeds = table["seeds"]
    span = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ", ".join(map(str, seeds))
    held = (" (held out from the weight-tuning studies, which train on seeds 0-9)"
            if seeds and min(seeds) >= FIRST_SEED else "")
    return f"Seeds: {span}{held}, common to every scenario."


def _interval_line(n: int, metrics) -> str:
    if n < MIN_SEEDS_FOR_INTERVAL:
        return f"Intervals: {TOO_FEW_SEEDS} ({n} seeds, at least {MIN_SEEDS_FOR_INTERVAL} needed)."
    signed = [m for m in metrics if interval_method(m) == STUDENT_T]
    return (f"Intervals: 95 % of the mean; bootstrap percentile ({BOOTSTRAP_RESAMPLES} resamples, fixed seed) for "
            "the non-negative metrics" + (f", Student t for the signed {', '.join(signed)}" if signed else "") + ".")


def _comparison_lines(table: dict, metrics, headers, paper_column: bool) -> list[str]:
    n = len(table["seeds"])
    if not table.get("comparisons"):
        return []
    lines = ["", f"Paired over the same {n} seeds: mean per-seed change, in % of the baseline's "
                 "mean [95 % Student-t CI of the paired difference, in the same units]; * where the CI excludes zero.",
             ""]
    if paper_column:
        lines += ["| comparison | " + " | ".join(f"{h} | paper" for h in headers) + " |",
                  "|---|" + "---|---|" * len(headers)]
    else:
        lines += ["| comparison | " + " | ".join(f"{h}: change [95 % CI] | in % of baseline" for h in headers) + " |",
                  "|---|" + "---|---|" * len(headers)]
    for c in table["comparisons"]:
        cells = []
        for m in metrics:
            v = c["metrics"].get(m)
            if v is None:
                cells += ["-", "-"]
                continue
            lo, hi = v["rel_ci95_pct"]
            star = " *" if v["significant"] else ""
            if paper_column:
                cells.append(f"{v['rel_pct']:+.2f} % [{lo:+.2f}, {hi:+.2f}]{star}")
                cells.append("-" if v["paper_rel_pct"] is None else f"{v['paper_rel_pct']:+.1f} %")
            else:
                dlo, dhi = v["diff_ci95"]
                seeds = "" if v.get("n", n) == n else f" ({v['n']} seeds)"
                cells.append(f"{v['diff_mean']:+.4f} [{dlo:+.4f}, {dhi:+.4f}]{star}{seeds}")
                cells.append(f"{v['rel_pct']:+.2f} % [{lo:+.2f}, {hi:+.2f}]")
        lines.append(f"| {c['scenario']} vs {c['baseline']} | " + " | ".join(cells) + " |")
    return lines


def markdown(table: dict) -> str:
    """Table 4 beside the paper's values, the paired claims, the landing mode and the interval rule."""
    n = len(table["seeds"])
    lines = [f"| scenario | stable | " + " | ".join(f"{h}, mean [95 % CI] over {n} seeds | paper"
                                                   for h in HEADERS) + " |",
             "|---|---|" + "---|---|" * len(HEADERS)]
    for r in table["rows"]:
        if "error" in r:
            lines.append(f"| {r['scenario']} | not flown: {r['error']} |" + " |" * (2 * len(HEADERS)))
            continue
        p = r.get("paper") or {}
        cells = []
        for m in METRICS:
            cells += [_cell(r, m), f"{p[m]:.3f}" if m in p else "-"]
        lines.append(f"| {r['scenario']} | {r['stable_runs']}/{r['runs']} | " + " | ".join(cells) + " |")
    lines += ["", _seeds_line(table), _interval_line(n, METRICS)] + (
        [_mode_line(table)] if table.get("landing_mode") else [])
    lines += _comparison_lines(table, METRICS, HEADERS, paper_column=True)
    return "\n".join(lines) + "\n"


def flight_test_markdown(table: dict) -> str:
    """The flight-test table: touchdown metrics per scenario, tipped count, the FLIGHT_TEST_PAIRS."""
    n = len(table["seeds"])
    lines = ["| scenario | stable | tipped | " + " | ".join(f"{h}, mean [95 % CI] over {n} seeds"
                                                           for h in FLIGHT_TEST_HEADERS) + " |",
             "|---|---|---|" + "---|" * len(FLIGHT_TEST_HEADERS)]
    for r in table["rows"]:
        if "error" in r:
            lines.append(f"| {r['scenario']} | not flown: {r['error']} |" + " |" * (1 + len(FLIGHT_TEST_HEADERS)))
            continue
        tipped = f"{r['tipped_runs']}/{r['runs']}" if "tipped_runs" in r else "-"
        lines.append(f"| {r['scenario']} | {r['stable_runs']}/{r['runs']} | {tipped} | "
                     + " | ".join(_cell(r, m, ".4f" if m.endswith("_kg") else ".3f")
                                  for m in FLIGHT_TEST_METRICS) + " |")
    lines += ["", _seeds_line(table), _interval_line(n, FLIGHT_TEST_METRICS)] + (
        [_mode_line(table)] if table.get("landing_mode") else [])
    if not any(m in r for r in table["rows"] for m in FLIGHT_TEST_METRICS):
        lines.append("No flight reports the touchdown metrics (a core before the mission manager): '-' throughout.")
    headers = [FLIGHT_TEST_HEADERS[FLIGHT_TEST_METRICS.index(m)] for m in FLIGHT_TEST_PAIRED]
    lines += _comparison_lines(table, FLIGHT_TEST_PAIRED, headers, paper_column=False)
    return "\n".join(lines) + "\n"


def cmd_paper_table(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def progress(label, row):
        if "error" in row:
            print(f"  {label}: not flown ({row['error']})", file=sys.stderr)
        else:
            print(f"  {label} ({row['landing_mode']['requested']}): {row['stable_runs']}/{row['runs']} stable, "
                  f"{row['wall_s']:.0f} s", file=sys.stderr)

    labels = args.scenario or None
    written = []

    def publish(name: str, table: dict, md: str, title: str) -> None:
        (out / f"{name}.json").write_text(json.dumps(table, indent=2) + "\n")
        (out / f"{name}.md").write_text(md)
        print(f"{title}\n")
        print(md)
        written.extend([out / f"{name}.md", out / f"{name}.json"])

    if args.table in ("table4", "both"):
        table = run_table(args.seeds, labels, args.method or "", args.threads, progress,
                          first_seed=args.first_seed)
        publish("table4", table, markdown(table), f"Table 4 (eqs. 18-20, {TABLE4_LANDING_MODE} mode)")
    if args.table in ("flight-test", "both"):
        table = run_flight_test_table(args.seeds, labels, args.method or "", args.threads, progress,
                                      first_seed=args.first_seed)
        publish("flight_test", table, flight_test_markdown(table),
                f"Flight test ({FLIGHT_TEST_LANDING_MODE} mode: touchdown detected, engines cut)")
    print(f"  written: {', '.join(map(str, written))}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("paper-table",
                       help="the paper's scenarios over N seeds beside its Table 4, and a flight-test table")
    p.add_argument("--seeds", type=int, default=20, help="seeds per scenario (default 20)")
    p.add_argument("--first-seed", type=int, default=FIRST_SEED,
                   help=f"first seed (default {FIRST_SEED}: the tuning studies' held-out seeds; they train on 0-9)")
    p.add_argument("--scenario", action="append", help="only this scenario label (repeatable)")
    p.add_argument("--method", default=None, choices=["sqp", "rti"], help="NMPC method (default: the file's)")
    p.add_argument("--threads", type=int, default=0, help="C++ threads (default: all cores)")
    p.add_argument("--table", default="both", choices=["table4", "flight-test", "both"],
                   help="Table 4 (paper_compat mode), the flight-test table, or both (default)")
    p.add_argument("--out", default="out/paper-table", help="output folder (default: out/paper-table)")
    p.set_defaults(func=cmd_paper_table)
