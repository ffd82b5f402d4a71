"""The `vtvl` command line.

    vtvl vehicle show [FILE] [--json] [--fuel KG]   mass properties and hover trim
    vtvl simulate --scenario II [--seeds N] [--out DIR]   closed-loop flights, metrics, figures
    vtvl demo [--out DIR]                           the main job on the shipped defaults
    vtvl paper-table [--seeds 20] [--out DIR]       the paper's scenarios over N seeds beside Table 4
    vtvl plant / vtvl fsw --lcm URL --scenario S    software in the loop (vtvl/sil.py)
    vtvl log convert X.lcmlog -o X.csv              a recorded SIL flight as a measured log
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vtvl.vehicle_summary import print_vehicle_table, vehicle_summary


def cmd_vehicle_show(args) -> int:
    s = vehicle_summary(args.file, args.fuel)
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        print_vehicle_table(s)
    return 0


def cmd_simulate(args) -> int:
    from vtvl.simulate import print_table, progress_bar, simulate, write_outputs
    seeds = list(range(args.seed, args.seed + args.seeds))
    run = simulate(args.scenario, seeds=seeds, vehicle=args.vehicle, controller=args.controller,
                   scenario_file=args.scenario_file, estimator=args.estimator, nmpc_method=args.method or "",
                   compute_delay_s=args.delay, measured_delay=args.measured_delay, threads=args.threads,
                   progress=progress_bar if len(seeds) > 1 else None)
    print_table(run)
    paths = write_outputs(run, Path(args.out), figures=not args.no_figures)
    for k, p in paths.items():
        print(f"  {k}: {p}")
    return 0


def cmd_demo(args) -> int:
    from vtvl.demo import run_demo
    return run_demo(Path(args.out), seeds=range(args.seeds))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="vtvl", description="Co-design and validation of small jet VTVL vehicles")
    sub = p.add_subparsers(dest="command", required=True)

    veh = sub.add_parser("vehicle", help="vehicle files")
    vsub = veh.add_subparsers(dest="vehicle_command", required=True)
    show = vsub.add_parser("show", help="mass properties at the initial fuel and the hover trim")
    show.add_argument("file", nargs="?", default=None, help="vehicle JSON (default: jobs/paper/vehicle.json)")
    show.add_argument("--json", action="store_true", help="print JSON instead of a table")
    show.add_argument("--fuel", type=float, default=None, help="fuel on board [kg] (default: initial)")
    show.set_defaults(func=cmd_vehicle_show)

    sim = sub.add_parser("simulate", help="closed-loop flights of a scenario (plant -> EKF -> NMPC)")
    sim.add_argument("--scenario", default="I", help="scenario label of the scenario file (I, II, III, IV, pid, ...)")
    sim.add_argument("--seeds", type=int, default=1, help="number of Monte Carlo seeds (default 1)")
    sim.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    sim.add_argument("--vehicle", default=None, help="vehicle JSON (default: jobs/paper/vehicle.json)")
    sim.add_argument("--controller", default=None, help="controller JSON (default: the scenario's)")
    sim.add_argument("--scenario-file", default=None, help="scenario JSON (default: jobs/paper/scenario.json)")
    sim.add_argument("--estimator", default="ekf", choices=["ekf", "truth"], help="state estimate the controller sees")
    sim.add_argument("--method", default=None, choices=["sqp", "rti"], help="NMPC method (default: the controller file's)")
    sim.add_argument("--delay", type=float, default=0.01, help="fixed compute delay [s] (default 0.01)")
    sim.add_argument("--measured-delay", action="store_true",
                     help="apply the measured solve time as the delay (non-deterministic)")
    sim.add_argument("--threads", type=int, default=0, help="C++ threads for Monte Carlo (default: all cores)")
    sim.add_argument("--out", default="out/simulate", help="output folder (default: out/simulate)")
    sim.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sim.set_defaults(func=cmd_simulate)

    from vtvl import bench, paper_table, regress, sil
    from vtvl.study.cli import register as register_study
    from vtvl.worker import register as register_worker
    from vtvl.service.cli import register as register_serve
    from vtvl.validation.cli import register as register_validation
    regress.register(sub)
    paper_table.register(sub)
    bench.register(sub)
    register_study(sub)
    register_worker(sub)
    register_serve(sub)
    register_validation(sub)
    sil.register(sub)

    demo = sub.add_parser("demo", help="run the main job on the shipped defaults")
    demo.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    demo.add_argument("--seeds", type=int, default=2, help="seeds per scenario (default 2)")
    demo.set_defaults(func=cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    from vtvl._core import InputError
    args = build_parser().parse_args(argv)
    from vtvl.study.client import ClientError
    try:
        return args.func(args)
    except (InputError, ClientError) as e:
        print(f"vtvl: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
