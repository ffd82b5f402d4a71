"""The `vtvl` command line.

    vtvl vehicle show [FILE] [--json] [--fuel KG]   mass properties and hover trim
    vtvl simulate --scenario II [--seeds N] [--out DIR]   closed-loop flights, metrics, figures
    vtvl demo [--out DIR]                           the main job on the shipped defaults
    vtvl paper-table [--seeds 20] [--out DIR]       the paper's scenarios over N seeds beside Table 4
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def _vehicle_summary(path: str | None, fuel_kg: float | None) -> dict:
    import vtvl
    v = vtvl.load_vehicle(path)
    fuel = v.fuel_initial_kg if fuel_kg is None else fuel_kg
    mp = v.mass_properties(fuel)
    trim = vtvl.hover_trim(v, fuel)
    return {
        "vehicle": v.name,
        "file": str(path) if path else str(vtvl.files.default_path("vehicle")),
        "engine_count": v.engine_count,
        "fuel_kg": fuel,
        "mass_kg": mp["mass_kg"],
        "cg_body_m": mp["cg_body_m"].tolist(),
        "inertia_about_cg_kgm2": mp["inertia_kgm2"].tolist(),
        "hover_trim": {
            "throttle_ratio": trim["throttle_ratio"],
            "throttle_state": trim["throttle_state"],
            "thrust_total_N": trim["thrust_total_N"],
            "thrust_to_weight": trim["thrust_to_weight"],
            "feasible": bool(trim["feasible"]),
        },
    }


def _print_vehicle_table(s: dict) -> None:
    J = np.array(s["inertia_about_cg_kgm2"])
    cg = s["cg_body_m"]
    h = s["hover_trim"]
    rows = [
        ("vehicle", s["vehicle"], ""),
        ("engines", f"{s['engine_count']}", ""),
        ("fuel on board", f"{s['fuel_kg']:.4f}", "kg"),
        ("total mass", f"{s['mass_kg']:.6f}", "kg"),
        ("CG (body x, y, z)", f"{cg[0]:.6f}, {cg[1]:.6f}, {cg[2]:.6f}", "m"),
        ("inertia Jxx, Jyy, Jzz", f"{J[0,0]:.6e}, {J[1,1]:.6e}, {J[2,2]:.6e}", "kg m^2"),
        ("inertia Jxy, Jxz, Jyz", f"{J[0,1]:.3e}, {J[0,2]:.3e}, {J[1,2]:.3e}", "kg m^2"),
        ("hover throttle ratio", f"{h['throttle_ratio']:.6f}", "-"),
        ("hover throttle state xi", f"{h['throttle_state']:.6f}", "-"),
        ("hover thrust", f"{h['thrust_total_N']:.4f}", "N"),
        ("thrust / weight (max)", f"{h['thrust_to_weight']:.4f}", "-"),
    ]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    for name, val, unit in rows:
        print(f"  {name:<{w0}}  {val:>{w1}}  {unit}")
    if not h["feasible"]:
        print("  WARNING: the engines cannot hover this vehicle (throttle ratio > 1)")


def cmd_vehicle_show(args) -> int:
    s = _vehicle_summary(args.file, args.fuel)
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        _print_vehicle_table(s)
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

    from vtvl import bench, paper_table, regress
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
