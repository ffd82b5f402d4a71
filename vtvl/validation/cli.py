"""Subcommands of the validation workflow, wired into `vtvl` by `register(subparsers)`.

    vtvl discrepancy LOG.csv --out DIR      (or LOG.lcmlog: a recorded SIL flight, converted first)
    vtvl synth-log --kind KIND --hide EFFECT=PARAMS ... --seed S --out NAME
    vtvl identify thrust LOG [--tmax N]
    vtvl identify pendulum SERIES --mass KG --length M --spacing M [--column C] [--signal angle|energy]
"""
from __future__ import annotations

import json
import sys
from pathlib import Path


def cmd_discrepancy(args) -> int:
    from vtvl.validation.logs import LogFormatError
    from vtvl.validation.workflow import discrepancy
    try:
        log = args.log
        if str(log).endswith(".lcmlog"):  # a software-in-the-loop recording (vtvl/sil.py): as a measured log first
            from vtvl.sil import convert_lcmlog
            log, _ = convert_lcmlog(log, Path(args.out) / Path(log).with_suffix("").name)
        r = discrepancy(log, args.out, progress=(lambda s: print(s, file=sys.stderr)) if args.verbose else None)
    except LogFormatError as e:
        print(f"vtvl: error: {e}", file=sys.stderr)
        return 2
    rep = r.report
    print(f"{rep['log']}: {rep['verdict']}")
    print(f"  gap before {rep['gap_before']['value']:.4g}, after {rep['gap_after']['value']:.4g}")
    for e in rep["effects"]:
        print(f"  effect {e['name']}: {json.dumps(e['parameters'])} (score {e['evidence']['score']:.1f}, "
              f"runner-up {e['evidence']['runner_up']})")
    for w in rep["where"][:3]:
        print(f"  where: {w['channel']} {w['t_start_s']:.1f}-{w['t_end_s']:.1f} s: {w['note']}")
    print(f"  written: {Path(args.out) / 'report.json'}, vehicle.updated.json, report.html")
    return 0


def cmd_synth_log(args) -> int:
    from vtvl.validation.synth import parse_hide, synth_log
    hidden = {}
    try:
        for h in args.hide or []:
            name, params = parse_hide(h)
            hidden[name] = params
    except ValueError as e:
        print(f"vtvl: error: {e}", file=sys.stderr)
        return 2
    data, meta = synth_log(args.kind, args.out, hidden, seed=args.seed, vehicle=args.vehicle,
                           duration_s=args.duration, controller=args.controller, estimator=args.estimator,
                           profile=args.profile, wind=args.wind, fmt=args.format,
                           excite_rad=args.excite)
    print(f"  {data}\n  {meta}")
    return 0


def cmd_identify_thrust(args) -> int:
    from vtvl.validation.identify import identify_throttle_log
    try:
        f = identify_throttle_log(args.log, args.tmax, args.fit_tmax)
    except ValueError as e:
        print(f"vtvl: error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(f.as_dict(), indent=2))
    return 0


def cmd_identify_pendulum(args) -> int:
    from vtvl.validation.identify import identify_pendulum
    try:
        r = identify_pendulum(args.series, args.mass, args.length, args.spacing, args.column, args.signal)
    except ValueError as e:
        print(f"vtvl: error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(r, indent=2))
    return 0


def register(subparsers) -> None:
    """Add `discrepancy`, `synth-log` and `identify` to the `vtvl` parser's subparsers."""
    d = subparsers.add_parser("discrepancy", help="compare a measured log with the model, name the missing effect")
    d.add_argument("log", help="NAME.csv or NAME.parquet (with NAME.json beside it), or a SIL recording NAME.lcmlog")
    d.add_argument("--out", default="out/discrepancy", help="output folder (default: out/discrepancy)")
    d.add_argument("--verbose", action="store_true", help="print every candidate's fit")
    d.set_defaults(func=cmd_discrepancy)

    s = subparsers.add_parser("synth-log", help="write a synthetic measured log with hidden effects")
    s.add_argument("--kind", required=True, choices=["gimbal_bench", "thrust_bench", "flight"])
    s.add_argument("--hide", action="append", metavar="EFFECT=PARAMS",
                   help="e.g. gimbal_backlash=half_width_rad:0.01,0.03,0.03 or thrust_scale=scale:0.9; "
                        "several parameters separated by ';' or '/': ground_effect=gain:0.3/height_scale_m:0.3")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True, help="NAME: writes NAME.csv (or .parquet) and NAME.json")
    s.add_argument("--vehicle", default=None, help="model vehicle file (default: jobs/paper/vehicle.json)")
    s.add_argument("--duration", type=float, default=None, help="seconds (default: 20 for benches, the scenario's for flights)")
    s.add_argument("--controller", default="I", help="scenario label whose controller flies (flight; default I: the NMPC)")
    s.add_argument("--estimator", default="truth", choices=["truth", "ekf"])
    s.add_argument("--excite", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="flight: a gimbal multisine of these amplitudes [rad] added to the commands from 3 s")
    s.add_argument("--profile", default="paper", choices=["paper", "fast", "low", "hover"],
                   help="flight reference: paper (Table 3), fast (lateral moves), low (hops near the ground)")
    s.add_argument("--wind", action="store_true", help="fly in the scenario's wind (default: still air)")
    s.add_argument("--format", default="csv", choices=["csv", "parquet"])
    s.set_defaults(func=cmd_synth_log)

    i = subparsers.add_parser("identify", help="section 4.1 identification (thrust stand, bifilar pendulum)")
    isub = i.add_subparsers(dest="identify_command", required=True)
    t = isub.add_parser("thrust", help="fit kc, ke of eqs. 4-5 to a thrust-stand step response")
    t.add_argument("log", help="thrust_bench log, or a CSV with time_s, cmd_throttle, meas_thrust_N")
    t.add_argument("--tmax", type=float, default=None, help="maximum thrust per engine [N] (default: the vehicle's)")
    t.add_argument("--fit-tmax", action="store_true", help="fit the maximum thrust too")
    t.set_defaults(func=cmd_identify_thrust)
    p = isub.add_parser("pendulum", help="inertia from a bifilar torsional pendulum's motion signal")
    p.add_argument("series", help="CSV with time_s and a signal column")
    p.add_argument("--mass", type=float, required=True, help="suspended mass [kg]")
    p.add_argument("--length", type=float, required=True, help="wire length L [m]")
    p.add_argument("--spacing", type=float, required=True, help="distance between the two wires d [m]")
    p.add_argument("--column", default=None, help="signal column (default: the first after time_s)")
    p.add_argument("--signal", default="angle", choices=["angle", "energy"],
                   help="angle-like signal, or motion energy (oscillates at twice the swing frequency)")
    p.set_defaults(func=cmd_identify_pendulum)
