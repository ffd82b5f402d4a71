"""`vtvl paper-table`: the scenarios of the paper over N seeds beside its Table 4.

Flies every scenario label of the scenario file that can fly here (III and IV
need the tuned controller of the paper-weights study; a label whose files are
missing is listed with the reason) over the same seeds (common random numbers)
and prints, per scenario, the mean and 95 % confidence interval of the three
metrics of eqs. 18-20, the number of stable runs, and the paper's single-seed
value. Beside it, the paper's claims as paired comparisons (IV against II,
IV against I, III against II): per metric the mean of the per-seed
differences with its 95 % confidence interval, as a change relative to the
baseline's mean, next to the paper's relative change. The seeds are common to
every scenario, so the pairing removes the seed-to-seed spread.
Writes DIR/table4.json and DIR/table4.md.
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

METRICS = ("landing_error_xy_m", "fuel_used_kg", "rms_position_error_m")
HEADERS = ("landing error xy [m]", "fuel used [kg]", "RMS position error [m]")
ORDER = ("I", "II", "II-naive", "III", "IV", "pid")
# (scenario, baseline): the paper's claims "IV vs II" and "IV vs I", and III vs II (tuning on the mismatch plant).
PAIRS = (("IV", "II"), ("IV", "I"), ("III", "II"))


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
    return {"diff_mean": mean, "diff_ci95": [mean - half, mean + half],
            "rel_pct": rel(mean), "rel_ci95_pct": [rel(mean - half), rel(mean + half)],
            "significant": n > 1 and ((mean - half > 0) or (mean + half < 0))}


def comparisons(rows: list[dict], paper: dict) -> list[dict]:
    """The paired comparisons of PAIRS whose two scenarios were both flown on the same seeds."""
    by = {r["scenario"]: r for r in rows if "per_seed" in r}
    out = []
    for a, b in PAIRS:
        if a not in by or b not in by or by[a]["seeds"] != by[b]["seeds"]:
            continue
        c = {"scenario": a, "baseline": b, "metrics": {}}
        for m in METRICS:
            c["metrics"][m] = paired_change(by[a]["per_seed"][m], by[b]["per_seed"][m])
            pa, pb = (paper.get(a) or {}).get(m), (paper.get(b) or {}).get(m)
            c["metrics"][m]["paper_rel_pct"] = 100.0 * (pa - pb) / pb if pa is not None and pb else None
        out.append(c)
    return out


def paper_results() -> dict:
    _, _, doc = read_json_source(default_path("results"), "results")
    return doc.get("scenarios", {})


def run_table(seeds: int = 20, labels: list[str] | None = None, nmpc_method: str = "", threads: int = 0,
              progress=None) -> dict:
    _, _, sdoc = read_json_source(default_path("scenario"), "scenario")
    cases = list(sdoc.get("scenarios", {}))
    labels = labels or [c for c in ORDER if c in cases] + [c for c in cases if c not in ORDER]
    paper = paper_results()
    rows = []
    for label in labels:
        t0 = time.perf_counter()
        try:
            run = simulate(label, seeds=range(seeds), nmpc_method=nmpc_method, threads=threads,
                           keep_trajectories=False)
        except _core.InputError as e:
            rows.append({"scenario": label, "error": str(e)})
            continue
        s = summarize(run.metrics)
        df = run.metrics.sort_values("seed")
        failures = [(r["seed"], r["metrics"]["reason"]) for r in run.runs if not r["metrics"]["stable"]]
        rows.append({"scenario": label, "runs": s["runs"], "stable_runs": s["stable_runs"],
                     "unstable": [{"seed": int(k), "reason": why} for k, why in failures],
                     **{m: s[m] for m in METRICS if m in s}, "paper": paper.get(label),
                     "seeds": [int(k) for k in df["seed"]],
                     "per_seed": {m: [float(v) for v in df[m]] for m in METRICS},
                     "config": run.config, "wall_s": time.perf_counter() - t0})
        if progress:
            progress(label, rows[-1])
    return {"seeds": list(range(seeds)), "nmpc_method": nmpc_method or "file", "rows": rows,
            "comparisons": comparisons(rows, paper)}


def _cell(row: dict, m: str) -> str:
    if m not in row:
        return "-"
    s = row[m]
    return f"{s['mean']:.3f} [{s['ci95'][0]:.3f}, {s['ci95'][1]:.3f}]"


def markdown(table: dict) -> str:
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
    if table.get("comparisons"):
        lines += ["", f"Paired over the same {n} seeds: mean per-seed change, in % of the baseline's "
                      "mean [95 % CI of the paired difference, in the same units]; * where the CI excludes zero.", "",
                  "| comparison | " + " | ".join(f"{h} | paper" for h in HEADERS) + " |",
                  "|---|" + "---|---|" * len(HEADERS)]
        for c in table["comparisons"]:
            cells = []
            for m in METRICS:
                v = c["metrics"][m]
                lo, hi = v["rel_ci95_pct"]
                cells.append(f"{v['rel_pct']:+.2f} % [{lo:+.2f}, {hi:+.2f}]{' *' if v['significant'] else ''}")
                cells.append("-" if v["paper_rel_pct"] is None else f"{v['paper_rel_pct']:+.1f} %")
            lines.append(f"| {c['scenario']} vs {c['baseline']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def cmd_paper_table(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def progress(label, row):
        if "error" in row:
            print(f"  {label}: not flown ({row['error']})", file=sys.stderr)
        else:
            print(f"  {label}: {row['stable_runs']}/{row['runs']} stable, {row['wall_s']:.0f} s", file=sys.stderr)

    table = run_table(args.seeds, args.scenario or None, args.method or "", args.threads, progress)
    md = markdown(table)
    (out / "table4.json").write_text(json.dumps(table, indent=2) + "\n")
    (out / "table4.md").write_text(md)
    print(md)
    print(f"  written: {out / 'table4.md'}, {out / 'table4.json'}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("paper-table", help="the paper's scenarios over N seeds beside its Table 4")
    p.add_argument("--seeds", type=int, default=20, help="seeds per scenario (default 20)")
    p.add_argument("--scenario", action="append", help="only this scenario label (repeatable)")
    p.add_argument("--method", default=None, choices=["sqp", "rti"], help="NMPC method (default: the file's)")
    p.add_argument("--threads", type=int, default=0, help="C++ threads (default: all cores)")
    p.add_argument("--out", default="out/paper-table", help="output folder (default: out/paper-table)")
    p.set_defaults(func=cmd_paper_table)
