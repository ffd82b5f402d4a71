"""`vtvl study ...`: run design studies, read their Pareto sets.

    vtvl study run STUDY.json --db FILE [--dask ADDR] [--workers N] [--task ID] [--force-export]
    vtvl study pareto --db FILE STUDY_ID [--csv F | --parquet F] [--all]
    vtvl study export --db FILE STUDY_ID [--controller F] [--vehicle F] [--force | --keep-baseline]

`run` prints the cost model before it starts (vtvl.study.cost) and the time
left while it runs; `run` and `pareto` print every point's training and
held-out objectives with the paired difference from the baseline design, and
every task's convergence verdict; `export` refuses a design that is not
significantly better on the held-out seeds (vtvl.study.heldout) unless
``--force``.
    vtvl study status [ID] (--db FILE | --url URL [--token T])
    vtvl study submit STUDY.json --url URL [--token T]
    vtvl study watch ID --url URL [--token T]
    vtvl study report ID -o FILE --url URL [--token T]

(submit, watch, report and status --url talk to a service: vtvl.study.client)

Wired into `vtvl` by ``vtvl.study.cli.register(subparsers)``; also runs as
``python -m vtvl.study ...``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path


def _duration(s) -> str:
    if not isinstance(s, (int, float)) or not math.isfinite(s):
        return "-"
    return f"{s:.0f} s" if s < 120 else (f"{s / 60:.1f} min" if s < 7200 else f"{s / 3600:.1f} h")


class ProgressBar:
    """`on_progress` for a terminal: evaluations done / total, iteration, best objective, time left."""

    def __init__(self, stream=None, width: int = 28):  # None: sys.stderr when called (not at import)
        self.stream, self.width = stream or sys.stderr, width
        self.last = 0.0
        self.iteration, self.best = 0, None

    def __call__(self, ev: dict) -> None:
        kind = ev.get("event")
        if kind == "task_start":
            self.iteration, self.best = 0, None
            self.stream.write(f"\n  task {ev['task_id']} {ev['task_key']}\n")
        elif kind in ("iteration", "evaluation", "batch"):
            if kind == "iteration":
                self.iteration, self.best = ev["iteration"], ev.get("best_objective")
            now = time.monotonic()
            if kind != "iteration" and now - self.last < 0.2:
                return
            self.last = now
            done, total = ev.get("evaluations_done", 0), max(1, ev.get("evaluations_total", 1))
            filled = min(self.width, int(self.width * done / total))
            best = self.best
            best_s = f"{best:.5g}" if isinstance(best, float) and math.isfinite(best) else "-"
            left = ev.get("seconds_left")
            self.stream.write(f"\r  [{'#' * filled}{'.' * (self.width - filled)}] {done}/{total} evaluations"
                              f"  iteration {self.iteration}  best {best_s}  left <= {_duration(left)}    ")
        elif kind == "task_done":
            from vtvl.study.convergence import verdict
            self.stream.write(f"\n  task {ev['task_id']} done: objective {ev['objective']:.6g}, "
                              f"feasible {ev['feasible']}, {ev['requests']} optimizer requests; "
                              f"{verdict(ev.get('convergence'))}\n")
        elif kind == "task_failed":
            self.stream.write(f"\n  task {ev['task_id']} failed: {ev['error']}\n")
        elif kind == "task_stopped":
            self.stream.write(f"\n  task {ev['task_id']} {ev['state']} ({ev['reason']})\n")
        self.stream.flush()


def _print_pareto(summary: dict, file=None) -> None:
    file = file or sys.stdout  # looked up now: a stream bound at import may since have been replaced
    pts = summary["pareto"]
    print(f"study {summary['study_id']}: {summary['state']}, tasks {summary['tasks']}, "
          f"{summary['evaluations']} evaluations stored", file=file)
    if not pts:
        print("  no feasible point", file=file)
        return
    names = summary["objectives"]
    print("  non-dominated points:", file=file)
    for p in pts:
        objs = "  ".join(f"{k}={p['objectives'][k]:.5g}" for k in names)
        design = ", ".join(f"{k}={v:.5g}" for k, v in p["design"].items())
        print(f"    task {p['task_id']:>3}: {objs}   [{design}]", file=file)
    print(f"  hypervolume ({', '.join(names)}; reference "
          f"{', '.join(f'{r:.5g}' for r in summary['reference_point'])}): {summary['hypervolume']:.6g}", file=file)
    _print_heldout(pts, names, file)
    for key, v in (summary.get("convergence") or {}).items():
        print(f"    {key}: {v}", file=file)


def _print_heldout(pts: list[dict], names: list[str], file) -> None:
    """train_<m>, heldout_<m>, heldout_delta_<m> [_lo, _hi] per point (vtvl.study.tables.heldout_columns)."""
    from vtvl.study.tables import heldout_columns
    h = next((p["heldout"] for p in pts if p.get("heldout")), None)
    if h is None:
        print("  held-out validation: none stored (a store from before validation)", file=file)
        return
    print(f"  held out: {len(h['seeds'])} validation seeds ({h['seeds'][0]}..{h['seeds'][-1]}), paired with the "
          "baseline design (the base files); delta = design - baseline, 95 % interval", file=file)
    for p in pts:
        c = heldout_columns(p, names)
        cells = []
        for m in names:
            cells.append(f"{m}: train_{m}={c[f'train_{m}']:.5g} heldout_{m}={c[f'heldout_{m}']:.5g} "
                         f"heldout_delta_{m}={c[f'heldout_delta_{m}']:+.4g} "
                         f"[{c[f'heldout_delta_{m}_lo']:+.4g}, {c[f'heldout_delta_{m}_hi']:+.4g}]")
        print(f"    task {p['task_id']:>3}: " + "; ".join(cells) + f"; {c['convergence']}", file=file)


def cmd_run(args) -> int:
    from vtvl.study.executors import make_executor
    from vtvl.study.export import export_design
    from vtvl.study.plan import create_study
    from vtvl.study.runner import run_study, run_task, study_summary
    from vtvl.study.store import Store
    from vtvl.study import cost
    store = Store(args.db)
    sid, rs = create_study(store, args.study)
    n_tasks = len(store.tasks(sid))
    print(f"study {sid} ({rs.name}): {n_tasks} tasks, {len(rs.study.monte_carlo_seeds)} training seeds, "
          f"{len(rs.study.heldout_seeds)} validation seeds, {rs.study.optimizer.algorithm}", file=sys.stderr)
    progress = None if args.quiet else ProgressBar()
    t0 = time.perf_counter()
    with make_executor(args.dask, args.workers) as ex:
        est = cost.estimate(rs, 1 if args.task is not None else n_tasks, getattr(ex, "workers", 1) or 1,
                            cost.calibrate(rs, store, sid, ex))
        print(cost.describe(est), file=sys.stderr)
        if args.task is not None:
            res = run_task(store, args.task, ex, progress)
            if res is None:
                print(f"task {args.task}: not claimable (complete or leased elsewhere)", file=sys.stderr)
            summary = study_summary(store, sid)
            computed = res["run"]["computed"] if res else 0
        else:
            summary = run_study(store, sid, ex, progress)
            computed = summary["run"]["computed"]
    wall = time.perf_counter() - t0
    print(file=sys.stderr)
    _print_pareto(summary)
    print(f"  computed {computed} evaluations in {wall:.1f} s ({computed / wall if wall > 0 else 0:.2f} /s)")
    for key, n in summary["optimizer_requests"].items():
        print(f"    {key}: {n} optimizer requests")
    export = getattr(rs, "export", None)
    refused = False
    if export and summary["state"] == "complete" and summary["pareto"]:
        from vtvl.study.export import ExportRefused
        base = Path(args.study).resolve().parent
        try:
            out = export_design(store, sid,
                                controller_file=(base / export.controller_file) if export.controller_file else None,
                                vehicle_file=(base / export.vehicle_file) if export.vehicle_file else None,
                                force=args.force_export)
        except ExportRefused as e:
            print(f"  export refused: {e}", file=sys.stderr)
            refused = True
        else:
            print(f"  export verdict: {out['verdict']['reason']}" + ("" if out["verdict"]["export"] else
                                                                    " (written with --force-export)"))
            for k, p in out["written"].items():
                print(f"  {k}: {p}")
    return 0 if summary["tasks"]["failed"] == 0 and not refused else 1


def cmd_pareto(args) -> int:
    from vtvl.study.runner import study_summary
    from vtvl.study.tables import pareto_frame
    from vtvl.study.store import Store
    store = Store(args.db)
    try:
        summary = study_summary(store, args.study_id)
    except KeyError as e:
        print(f"vtvl: error: {e.args[0]}", file=sys.stderr)
        return 2
    if args.designs:
        from vtvl.study.tables import design_map_frame
        df = design_map_frame(store, args.study_id)
        nd = int((df["feasible"] & ~df["dominated"]).sum()) if len(df) else 0
        print(f"  design map: {len(df)} designs evaluated on every seed, "
              f"{int(df['feasible'].sum()) if len(df) else 0} feasible, {nd} non-dominated")
    else:
        df = pareto_frame(store, args.study_id, all_points=args.all)
    if args.csv:
        df.to_csv(args.csv, index=False)
        print(f"  csv: {args.csv}")
    elif args.parquet:
        df.to_parquet(args.parquet, index=False)
        print(f"  parquet: {args.parquet}")
    _print_pareto(summary)
    return 0


def cmd_export(args) -> int:
    from vtvl.study.export import export_design
    from vtvl.study.store import Store
    from vtvl.study.model import json_safe
    out = export_design(Store(args.db), args.study_id, args.controller, args.vehicle, force=args.force,
                        keep_baseline=args.keep_baseline)
    print(json.dumps(json_safe({"task_id": out["point"]["task_id"], "design": out["point"]["design"],
                              "baseline_kept": out["provenance"]["baseline_kept"],
                              "objectives": out["point"]["objectives"], "written": out["written"],
                              "verdict": {k: out["verdict"][k] for k in ("export", "reason", "better", "worse")},
                              "forced": out["provenance"]["forced"]}), indent=2))
    return 0


def cmd_status(args) -> int:
    from vtvl.study import client
    if args.url or (not args.db and os.environ.get("VTVL_URL")):
        try:
            return client.cmd_status_remote(args)
        except client.ClientError as e:
            print(f"vtvl: error: {e}", file=sys.stderr)
            return 2
    if not args.db:
        print("vtvl: error: give --db FILE (a local store) or --url URL (a service)", file=sys.stderr)
        return 2
    from vtvl.study.store import Store
    for s in Store(args.db).list_studies():
        print(f"  {s['study_id']:>4}  {s['name']:<32} {s['state']:<9} {s['complete']}/{s['tasks']} tasks")
    return 0


def register(subparsers) -> argparse.ArgumentParser:
    """Add `study` and its commands to the `vtvl` command line (subparsers of build_parser)."""
    st = subparsers.add_parser("study", help="design studies: NLopt co-design, Pareto fronts")
    sub = st.add_subparsers(dest="study_command", required=True)

    run = sub.add_parser("run", help="run (or resume) a study file's tasks")
    run.add_argument("study", help="study JSON (jobs/studies/*.json)")
    run.add_argument("--db", required=True, help="SQLite store (created if missing)")
    run.add_argument("--dask", default=None, metavar="ADDR",
                     help="Dask scheduler address (tcp://host:8786) or scheduler file; default local processes")
    run.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    run.add_argument("--task", type=int, default=None, help="run only this task id")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--force-export", action="store_true",
                     help="write the study's export even if the held-out validation refuses it (recorded)")
    run.set_defaults(func=cmd_run)

    par = sub.add_parser("pareto", help="a study's non-dominated points and hypervolume")
    par.add_argument("study_id", type=int)
    par.add_argument("--db", required=True)
    out = par.add_mutually_exclusive_group()
    out.add_argument("--csv", default=None, help="write the points as CSV")
    out.add_argument("--parquet", default=None, help="write the points as Parquet")
    par.add_argument("--all", action="store_true", help="every task's point, dominated and infeasible too")
    par.add_argument("--designs", action="store_true",
                     help="every design evaluated on all seeds (iterates and finite-difference points), "
                          "with its own non-dominated flags, instead of the task optima")
    par.set_defaults(func=cmd_pareto)

    exp = sub.add_parser("export", help="write the selected design's controller / vehicle file")
    exp.add_argument("study_id", type=int)
    exp.add_argument("--db", required=True)
    exp.add_argument("--controller", default=None, help="controller JSON to write")
    exp.add_argument("--vehicle", default=None, help="vehicle JSON to write")
    exp.add_argument("--force", action="store_true",
                     help="write the design even if it is not significantly better on the held-out seeds "
                          "(the file's provenance records the verdict)")
    exp.add_argument("--keep-baseline", action="store_true",
                     help="when the held-out rule refuses the design, write the baseline design (the study's base "
                          "files) instead, the refused optimum and the verdict in its provenance")
    exp.set_defaults(func=cmd_export)

    stat = sub.add_parser("status", help="the studies of a store, or of a service (--url)")
    stat.add_argument("study_id", type=int, nargs="?", default=None, help="one study (with --url)")
    stat.add_argument("--db", default=None, help="a local SQLite store")
    from vtvl.study import client
    client.add_connection(stat)
    stat.set_defaults(func=cmd_status)
    client.register(sub)
    return st


def main(argv: list[str] | None = None) -> int:
    from vtvl._core import InputError
    p = argparse.ArgumentParser(prog="vtvl")
    register(p.add_subparsers(dest="command", required=True))
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] != ["study"]:
        argv = ["study"] + argv
    args = p.parse_args(argv)
    try:
        return args.func(args)
    except InputError as e:
        print(f"vtvl: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
