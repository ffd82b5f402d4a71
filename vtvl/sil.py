"""Software in the loop: the plant and the flight software as two processes on LCM.

    vtvl plant --lcm URL --scenario S --seed N [--realtime] --out RESULT.json
    vtvl fsw   --lcm URL --scenario S [--vehicle V] [--controller C]

`vtvl plant` flies the high-fidelity plant of scenario label S (the closed
loop's plant side, `_core.fly_sil_plant`, core/sil/plant_link.hpp): it
publishes the vehicle's sensors (schemas/lcm/sil/: imu_t, attitude_t,
position_t, gimbal_encoder_t, load_cell_t, altimeter_t, leg_switches_t) and a
tick_t of its clock, and applies the command_t it receives. `vtvl fsw` execs
`vtvl_fsw_lcm` (core/sil/fsw_lcm.c), which runs the C API's flight-software
handle on those messages, with the controller file as the case S flies it.

Lock-step (default): the plant waits for the command of every tick; with the
flight software's wall-time cap off the flight is the in-process one
(`vtvl simulate`, same seed) bit for bit. Real time (`--realtime`): the plant
runs on the wall clock and reports the command latency and deadline misses.
No command within the timeout: the result says `aborted` and the plant exits 3.

A flight recorded with `lcm-logger` (the channels VTVL_SIL_.*) is a measured
log: :func:`convert_lcmlog` (`vtvl log convert X.lcmlog -o X.csv`) writes the
flight log of ../shared/docs/measured-data.md with its sidecar, from the
VTVL_SIL_META message the plant publishes (vehicle, initial state).
"""
from __future__ import annotations

import copy
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"
SENSOR_CHANNELS = {  # channel: (sensor kind of vtvl.plant.sensor_frame, message type, fields -> values)
    "VTVL_SIL_IMU": ("imu", "imu_t", lambda m: [*m.gyro_rad_s, *m.accel_m_s2]),
    "VTVL_SIL_ATTITUDE": ("attitude", "attitude_t", lambda m: list(m.q_body_to_ned)),
    "VTVL_SIL_POSVEL": ("position", "position_t", lambda m: [*m.position_ned_m, *m.velocity_ned_m_s]),
    "VTVL_SIL_ENCODER": ("encoder", "gimbal_encoder_t", lambda m: list(m.gimbal_rad)),
    "VTVL_SIL_LOAD_CELL": ("load_cell", "load_cell_t", lambda m: [m.thrust_N]),
    "VTVL_SIL_ALTIMETER": ("altimeter", "altimeter_t", lambda m: [m.height_m, m.valid]),
    "VTVL_SIL_LEGS": ("leg_contact", "leg_switches_t", lambda m: [1.0 if m.any_closed else 0.0, float(m.closed_mask)]),
}


def lcmtypes():
    """The generated package vtvl.lcmtypes.sil (lcm-gen at build time)."""
    try:
        from vtvl.lcmtypes import sil
    except ImportError as e:  # pragma: no cover - a broken build
        raise ImportError("vtvl.lcmtypes.sil is missing: lcm-gen generates it when the package is built "
                          "(make setup)") from e
    return sil


def fsw_binary() -> Path:
    """The flight-software process vtvl_fsw_lcm (vtvl.resources.program)."""
    from vtvl import resources
    return resources.program("vtvl_fsw_lcm")


def _files(scenario: str, vehicle, controller, scenario_file):
    """(vehicle text+doc, scenario text+doc, controller doc as case `scenario` flies it, the case)."""
    from vtvl import _core
    from vtvl.simulate import read_case_files
    cf = read_case_files(scenario, vehicle, controller, scenario_file)
    vtext, vdoc, stext, sdoc, ctext, cdoc, case = cf.vtext, cf.vdoc, cf.stext, cf.sdoc, cf.ctext, cf.cdoc, cf.case
    # the controller file as the case flies it (the EKF's process model, the backlash inverse)
    changes = _core.scenario_case_controller(ctext, stext, scenario)
    cdoc = copy.deepcopy(cdoc)
    cdoc.setdefault("ekf", {})["process_model_includes"] = list(changes["ekf_process_model_includes"])
    if "actuator_compensation" in cdoc:
        cdoc["actuator_compensation"]["gimbal_backlash_inverse"] = bool(changes["gimbal_backlash_inverse"])
    return (vtext, vdoc), (stext, sdoc), (ctext, cdoc), case


def fly_plant(scenario: str = "I", seed: int = 0, lcm_url: str = DEFAULT_URL, realtime: bool = False,
              vehicle=None, controller=None, scenario_file=None, compute_delay_s: float = 0.01,
              command_timeout_s: float | None = None, startup_timeout_s: float = 60.0, **plant_options) -> dict:
    """One flight of the plant against the flight software on `lcm_url`; the result dict (metrics, trajectory,
    commands, timing) of `_core.fly_sil_plant`, or {'aborted': True, 'reason', 't_s'}."""
    from vtvl import _core
    (vtext, vdoc), (stext, sdoc), (ctext, _), case = _files(scenario, vehicle, controller, scenario_file)
    if command_timeout_s is None:
        command_timeout_s = 0.5 if realtime else 2.0
    meta = {"vehicle": vdoc, "initial_state": {k: v for k, v in sdoc.get("initial_state", {}).items()
                                               if not k.endswith("_note")},
            "scenario": scenario, "seed": int(seed), "mode": "realtime" if realtime else "lockstep",
            "plant": case["plant"]}
    opts = {"keep_sensors": True, **plant_options}
    return _core.fly_sil_plant(vtext, ctext, stext, scenario, int(seed), float(compute_delay_s), opts, lcm_url,
                               not realtime, float(command_timeout_s), float(startup_timeout_s), json.dumps(meta))


def timing_summary(timing: dict) -> dict:
    """Command latency p50 / p99 / max [ms], its jitter (standard deviation) and the deadline misses."""
    lat = np.asarray(timing.get("command_latency_s", []), float) * 1e3
    out = {"mode": timing.get("mode"), "control_instants": int(timing.get("control_instants", 0)),
           "deadline_misses": int(timing.get("deadline_misses", 0)), "answered": int(len(lat)),
           "max_behind_s": float(timing.get("max_behind_s", 0.0))}
    if len(lat):
        out.update({"latency_p50_ms": float(np.percentile(lat, 50)), "latency_p99_ms": float(np.percentile(lat, 99)),
                    "latency_max_ms": float(lat.max()), "jitter_ms": float(lat.std())})
    return out


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, float) and not np.isfinite(v):
        return None
    return v


def cmd_plant(args) -> int:
    opts = {}
    if args.no_wind:
        opts["wind"] = False
    if args.no_cg_offset:
        opts["draw_cg_offset"] = False
    if args.landing_mode:
        opts["landing_mode"] = args.landing_mode
    r = fly_plant(args.scenario, args.seed, args.lcm, args.realtime, args.vehicle, args.controller,
                  args.scenario_file, args.delay, args.timeout, args.startup_timeout, **opts)
    r["timing_summary"] = timing_summary(r["timing"])
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(json.dumps(_jsonable(r)))
        tmp.replace(out)
    if r["aborted"]:
        print(f"vtvl plant: flight aborted at t = {r['t_s']:.2f} s: {r['reason']}", file=sys.stderr)
        return 3
    m = r["metrics"]
    ts = r["timing_summary"]
    print(f"scenario {args.scenario} seed {args.seed} over LCM ({ts['mode']}): stable {m['stable']}, "
          f"landing error {m['landing_error_xy_m']:.4f} m, fuel {m['fuel_used_kg']:.4f} kg, t_end {m['t_end_s']:.2f} s")
    if ts["mode"] == "realtime" and ts["answered"]:
        print(f"  command latency p50 {ts['latency_p50_ms']:.2f} ms, p99 {ts['latency_p99_ms']:.2f} ms, "
              f"jitter {ts['jitter_ms']:.2f} ms; deadline misses {ts['deadline_misses']} of {ts['control_instants']}")
    return 0


def fsw_command(scenario: str = "I", lcm_url: str = DEFAULT_URL, vehicle=None, controller=None, scenario_file=None,
                landing_mode: str = "", method: str = "", max_solve_time_s: float = 0.0,
                idle_timeout_s: float = 10.0, workdir: str | Path | None = None) -> list[str]:
    """The vtvl_fsw_lcm command line (the files it reads written to `workdir`, a new temporary folder by default)."""
    (vtext, _), (stext, sdoc), (_, cdoc), case = _files(scenario, vehicle, controller, scenario_file)
    if case["controller"] != "nmpc" or case["nmpc_prediction_backlash"]:
        raise ValueError(f"scenario {scenario}: software in the loop flies the C API's NMPC flight software "
                         "(no PID, no NMPC prediction backlash)")
    d = Path(workdir) if workdir else Path(tempfile.mkdtemp(prefix="vtvl-fsw-"))
    d.mkdir(parents=True, exist_ok=True)
    (d / "vehicle.json").write_text(vtext)
    (d / "scenario.json").write_text(stext)
    (d / "controller.json").write_text(json.dumps(cdoc))
    mode = landing_mode or sdoc.get("landing", {}).get("mode", "flight_test")
    cmd = [str(fsw_binary()), "--lcm", lcm_url, "--vehicle", str(d / "vehicle.json"), "--controller",
           str(d / "controller.json"), "--scenario", str(d / "scenario.json"),
           "--flight-test", "1" if mode == "flight_test" else "0", "--max-solve-time", repr(float(max_solve_time_s)),
           "--idle-timeout", repr(float(idle_timeout_s))]
    if method:
        cmd += ["--method", method]
    return cmd


def cmd_fsw(args) -> int:
    try:
        cmd = fsw_command(args.scenario, args.lcm, args.vehicle, args.controller, args.scenario_file,
                          args.landing_mode or "", args.method or "", args.max_solve_time, args.idle_timeout)
    except (ValueError, FileNotFoundError) as e:
        print(f"vtvl: error: {e}", file=sys.stderr)
        return 2
    sys.stdout.flush()
    os.execv(cmd[0], cmd)
    return 0  # pragma: no cover


def read_lcmlog(path: str | Path) -> dict:
    """The messages of a recorded SIL flight: {'meta', 'sensors' (kind -> (n, 1 + width)), 'commands' (frame)}.

    A log holding several flights keeps the last one (its session); LogFormatError names the file otherwise."""
    import lcm
    from vtvl.validation.logs import LogFormatError
    sil = lcmtypes()
    path = Path(path)
    try:
        log = lcm.EventLog(str(path), "r")
    except (IOError, OSError) as e:
        raise LogFormatError(f"{path}: cannot read the LCM log: {e}") from None
    types = {ch: getattr(sil, t) for ch, (_, t, _) in SENSOR_CHANNELS.items()}
    rows: dict[int, dict] = {}
    for ev in log:
        ch = ev.channel
        if ch == "VTVL_SIL_META":
            m = sil.meta_t.decode(ev.data)
            rows.setdefault(m.session, {"sensors": {}, "commands": [], "meta": None})["meta"] = json.loads(m.json)
        elif ch == "VTVL_SIL_COMMAND":
            m = sil.command_t.decode(ev.data)
            rows.setdefault(m.session, {"sensors": {}, "commands": [], "meta": None})["commands"].append(
                [m.t_s, *m.gimbal_rad, m.throttle, 1.0 if m.engine_on else 0.0])
        elif ch in types:
            m = types[ch].decode(ev.data)
            kind, _, values = SENSOR_CHANNELS[ch]
            rows.setdefault(m.session, {"sensors": {}, "commands": [], "meta": None})["sensors"].setdefault(
                kind, []).append([m.t_s, *values(m)])
    log.close()
    flights = [(s, r) for s, r in rows.items() if r["meta"] is not None and r["commands"]]
    if not flights:
        raise LogFormatError(f"{path}: no SIL flight in the log (a VTVL_SIL_META message and commands; "
                             "record the channels 'VTVL_SIL_.*' from before the plant starts)")
    _, r = flights[-1]
    from vtvl.plant import COMMAND_COLUMNS
    cmds = pd.DataFrame(r["commands"], columns=["time_s"] + COMMAND_COLUMNS + ["cmd_engine_on"])
    cmds = cmds.drop_duplicates("time_s", keep="last").sort_values("time_s", kind="stable").reset_index(drop=True)
    vals = cmds[COMMAND_COLUMNS + ["cmd_engine_on"]].to_numpy()
    keep = np.ones(len(cmds), bool)
    keep[1:] = np.any(vals[1:] != vals[:-1], axis=1)
    sensors = {k: np.asarray(v, float) for k, v in r["sensors"].items()}
    return {"meta": r["meta"], "sensors": sensors, "commands": cmds[keep].reset_index(drop=True)}


def convert_lcmlog(path: str | Path, out: str | Path, fmt: str = "csv") -> tuple[Path, Path]:
    """Write OUT.csv (or .parquet) + OUT.json, the flight log of a recorded SIL flight."""
    from vtvl.plant import sensor_frame
    from vtvl.validation.logs import OPTIONAL, REQUIRED, write_log
    rec = read_lcmlog(path)
    df = sensor_frame(rec["sensors"], rec["commands"])
    df = df[[c for c in REQUIRED["flight"] + OPTIONAL["flight"] if c in df.columns]]
    meta = rec["meta"]
    desc = (f"software-in-the-loop flight recorded over LCM ({Path(path).name}): scenario {meta.get('scenario')}, "
            f"seed {meta.get('seed')}, {meta.get('mode')}")
    out = Path(out)
    return write_log(out, "flight", df, meta["vehicle"], desc, meta.get("initial_state"), fmt)


def cmd_log_convert(args) -> int:
    from vtvl.validation.logs import LogFormatError
    try:
        data, meta = convert_lcmlog(args.log, args.out, "parquet" if str(args.out).endswith(".parquet") else "csv")
    except LogFormatError as e:
        print(f"vtvl: error: {e}", file=sys.stderr)
        return 2
    print(f"  {data}\n  {meta}")
    return 0


def register(subparsers) -> None:
    """Add `plant`, `fsw` and `log convert` to the `vtvl` parser's subparsers."""
    def common(p):
        p.add_argument("--lcm", default=DEFAULT_URL, help=f"LCM URL (default {DEFAULT_URL})")
        p.add_argument("--scenario", default="I", help="scenario label of the scenario file (default I)")
        p.add_argument("--scenario-file", default=None, help="scenario JSON (default: jobs/paper/scenario.json)")
        p.add_argument("--vehicle", default=None, help="vehicle JSON (default: jobs/paper/vehicle.json)")
        p.add_argument("--controller", default=None, help="controller JSON (default: the scenario's)")
        p.add_argument("--landing-mode", default=None, choices=["flight_test", "paper_compat"],
                       help="default: the scenario's landing.mode (the same on both sides)")

    p = subparsers.add_parser("plant", help="software in the loop: the high-fidelity plant as a process on LCM")
    common(p)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--realtime", action="store_true", help="wall-clock pacing (default: lock-step, deterministic)")
    p.add_argument("--delay", type=float, default=0.01, help="lock-step compute delay [s] (default 0.01)")
    p.add_argument("--timeout", type=float, default=None,
                   help="command timeout [s] (default 2 in lock-step, 0.5 in real time): the flight is aborted")
    p.add_argument("--startup-timeout", type=float, default=60.0, help="wait for the flight software [s] (default 60)")
    p.add_argument("--no-wind", action="store_true", help="still air")
    p.add_argument("--no-cg-offset", action="store_true", help="no Monte Carlo CG offset")
    p.add_argument("--out", default=None, help="result JSON (metrics, trajectory, commands, timing)")
    p.set_defaults(func=cmd_plant)

    f = subparsers.add_parser("fsw", help="software in the loop: the C API's flight software as a process on LCM")
    common(f)
    f.add_argument("--method", default=None, choices=["sqp", "rti"], help="NMPC method (default: the file's)")
    f.add_argument("--max-solve-time", type=float, default=0.0, help="the NMPC's wall-time cap [s] (0: none)")
    f.add_argument("--idle-timeout", type=float, default=10.0, help="exit when the plant is silent this long [s]")
    f.set_defaults(func=cmd_fsw)

    lg = subparsers.add_parser("log", help="recorded logs")
    lsub = lg.add_subparsers(dest="log_command", required=True)
    c = lsub.add_parser("convert", help="a recorded SIL flight (.lcmlog) into the measured-log format")
    c.add_argument("log", help="X.lcmlog (lcm-logger, channels VTVL_SIL_.*)")
    c.add_argument("-o", "--out", required=True, help="X.csv or X.parquet (X.json written beside it)")
    c.set_defaults(func=cmd_log_convert)
