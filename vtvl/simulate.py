"""Closed-loop flights of the paper's scenarios, Monte Carlo summaries, figures.

`simulate(scenario="II", seeds=...)` flies the plant -> EKF -> NMPC (or the
PID+FF baseline) stack in the C++ core, one flight per seed, on C++ threads.
Each seed draws sensor noise, turbulence and a CG offset within the
scenario's bounds; the same seeds serve every configuration (common random
numbers), so configurations are compared flight for flight. `summarize`
gives each metric's mean with the interval `vtvl.stats` assigns it.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from vtvl import _core
from vtvl.files import PathOrDict, default_path, read_json_source
from vtvl.stats import count_summary, format_interval, metric_summary, t_quantile_975  # noqa: F401

HEADLINE = ["landing_error_xy_m", "fuel_used_kg", "rms_position_error_m"]
# the flight-test landing's metrics (issue 15); a core that does not report them yet leaves them out
LANDING_METRICS = ["touchdown_time_s", "touchdown_error_xy_m", "rest_error_xy_m", "touchdown_v_down_m_s",
                   "touchdown_v_horizontal_m_s", "touchdown_tilt_deg", "touchdown_body_rate_deg_s",
                   "detection_delay_s", "max_body_rate_after_cut_deg_s", "takeoff_excursion_xy_m",
                   "fuel_to_touchdown_kg", "fuel_to_engines_off_kg", "fuel_excess_over_hover_kg",
                   "touchdown_n_m", "touchdown_e_m"]
SUMMARY_METRICS = HEADLINE + ["fuel_used_fraction", "max_tilt_deg", "peak_gimbal_x_deg", "peak_gimbal_y_deg",
                              "peak_gimbal_z_deg", "touchdown_speed_m_s", "qp_iterations_median",
                              "qp_iterations_p99", "solve_time_median_s", "solve_time_p99_s",
                              "min_fuel_kg"] + LANDING_METRICS


@dataclass
class ScenarioRun:
    """The flights of one scenario: per-seed metrics, trajectories, summary."""
    scenario: str
    runs: list[dict]
    trajectories: dict[int, pd.DataFrame] = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    sensor_logs: dict[int, pd.DataFrame] = field(default_factory=dict)  # measured-log tables (keep_sensors)
    # the controller's own commands per step, before the backlash inverse (keep_sensors)
    controller_commands: dict[int, pd.DataFrame] = field(default_factory=dict)

    @property
    def metrics(self) -> pd.DataFrame:
        return pd.DataFrame([{"seed": r["seed"], **r["metrics"]} for r in self.runs])

    def summary(self) -> dict:
        return summarize(self.metrics)


def summarize(df: pd.DataFrame) -> dict:
    """Per metric of SUMMARY_METRICS present in df: mean, std, seeds used and the 95 % interval.

    The interval follows `vtvl.stats` (bootstrap percentile for non-negative metrics, Student t for signed
    ones, None with `interval` = "too few seeds for an interval" below 5 seeds). `runs`, `stable_runs`
    and, when reported, `tipped_runs` count seeds; `landing_mode` lists the modes the flights report.
    """
    n = len(df)
    out = {"runs": int(n), "stable_runs": int(df["stable"].sum()) if n and "stable" in df else 0}
    if "tipped" in df:
        out["tipped_runs"] = count_summary(df["tipped"])["count"]
    if "landing_mode" in df:
        out["landing_mode"] = sorted({str(v) for v in df["landing_mode"].dropna()})
    for m in SUMMARY_METRICS:
        if m in df:
            out[m] = metric_summary(m, pd.to_numeric(df[m], errors="coerce").to_numpy(float))
    return out


@dataclass
class CaseFiles:
    """The files one scenario case flies, read and checked: texts (for the core), documents, the case."""
    vtext: str
    vdoc: dict
    stext: str
    sdoc: dict
    ctext: str
    clabel: str
    cdoc: dict
    plant: str
    kind: str
    case: dict


def read_case_files(scenario: str, vehicle=None, controller=None, scenario_file=None) -> CaseFiles:
    """Read the vehicle and scenario files (the shipped defaults where None), resolve the case `scenario`
    (:func:`resolve_case`) and read and validate its controller file."""
    vtext, _, vdoc = read_json_source(vehicle if vehicle is not None else default_path("vehicle"), "vehicle")
    stext, slabel, sdoc = read_json_source(scenario_file if scenario_file is not None else default_path("scenario"),
                                           "scenario")
    plant, kind, ctrl_src, case = resolve_case(sdoc, slabel, scenario, controller)
    ctext, clabel, cdoc = read_json_source(ctrl_src, "controller")
    _core.validate_controller(ctext, clabel)
    return CaseFiles(vtext, vdoc, stext, sdoc, ctext, clabel, cdoc, plant, kind, case)


def resolve_case(scenario_doc: dict, scenario_label_path: str, label: str, controller: PathOrDict | None):
    """(plant, controller kind, controller source, case) of a scenario label.

    The core resolves the case (vtvl/scenario_case.hpp, `_core.scenario_case`: plant, controller kind, EKF
    model, backlash inverse, NMPC prediction backlash) and flies it (`scenario_case` of
    `_core.simulate_closed_loop`); here only the tuned controller file is found, relative to the scenario file.
    """
    case = _core.scenario_case(json.dumps(scenario_doc), label, scenario_label_path)
    ctrl = controller
    if case["controller_file"] and controller is None:
        base = Path(scenario_label_path).parent if not scenario_label_path.startswith("<") else default_path("scenario").parent
        ctrl = (base / case["controller_file"]).resolve()
        if not ctrl.exists():
            raise _core.InputError(f"{scenario_label_path}: scenarios.{label}.controller_file: {ctrl} does not exist "
                                   "(run the paper-weights design study to make it)")
    if ctrl is None:
        ctrl = default_path("controller")
    return case["plant"], case["controller"], ctrl, case


def engine_switch_commands(cmds: pd.DataFrame, switch_times, switch_states) -> pd.DataFrame:
    """The command table with the engine switch as a `cmd_engine_on` column (0/1), a row added
    at every switch instant (the commands in force held), so the zero-order hold keeps both."""
    t_sw = np.asarray(switch_times, float)
    s_sw = np.asarray(switch_states, float)
    extra = cmds.iloc[np.clip(np.searchsorted(cmds.time_s.to_numpy(), t_sw + 1e-12, side="right") - 1, 0,
                              len(cmds) - 1)].copy()
    extra["time_s"] = t_sw
    out = pd.concat([cmds, extra]).sort_values("time_s", kind="stable").drop_duplicates("time_s", keep="last")
    idx = np.clip(np.searchsorted(t_sw, out.time_s.to_numpy() + 1e-12, side="right") - 1, 0, len(t_sw) - 1)
    out["cmd_engine_on"] = s_sw[idx] if len(t_sw) else 1.0
    return out.reset_index(drop=True)


def simulate(scenario: str = "I", seeds=(0,), vehicle: PathOrDict | None = None,
             controller: PathOrDict | None = None, scenario_file: PathOrDict | None = None,
             estimator: str = "ekf", nmpc_method: str = "", compute_delay_s: float = 0.01,
             measured_delay: bool = False, threads: int = 0, keep_trajectories: bool = True,
             progress=None, stop=None, **plant_options) -> ScenarioRun:
    """Fly `scenario` (a label of the scenario file) once per seed.

    `stop`: a callable the core asks once per controller step; when it returns true the flight ends
    at once with RuntimeError ('flight stopped by the caller at t = ... s')."""
    cf = read_case_files(scenario, vehicle, controller, scenario_file)
    vtext, stext, ctext, clabel = cf.vtext, cf.stext, cf.ctext, cf.clabel
    plant, kind, case = cf.plant, cf.kind, cf.case
    seeds = [int(s) for s in seeds]
    core_options = dict(plant_options)
    runs: list[dict] = []
    chunk = max(1, threads or (_os_cpus()))
    for i in range(0, len(seeds), chunk):
        part = seeds[i:i + chunk]
        runs += _core.simulate_closed_loop(vtext, ctext, stext, "", "", estimator, nmpc_method, compute_delay_s,
                                           measured_delay, True, part, threads, keep_trajectories, core_options,
                                           stop=stop, scenario_case=scenario)
        if progress:
            progress(len(runs), len(seeds))
    result = ScenarioRun(scenario, [], {}, {"plant": plant, "controller": kind, "controller_file": str(clabel),
                                            "estimator": estimator, "nmpc_method": nmpc_method or "file",
                                            "compute_delay_s": compute_delay_s,
                                            "nmpc_prediction_backlash": bool(core_options.get(
                                                "nmpc_prediction_backlash", case["nmpc_prediction_backlash"])),
                                            "deterministic": not measured_delay})
    for r in runs:
        if "sensors" in r:
            from vtvl.plant import COMMAND_COLUMNS, sensor_frame
            cmds = engine_switch_commands(pd.DataFrame(r.pop("commands"), columns=["time_s"] + COMMAND_COLUMNS),
                                          r.pop("engine_on_times_s"), r.pop("engine_on_states"))
            result.sensor_logs[r["seed"]] = sensor_frame(r.pop("sensors"), cmds)
            result.controller_commands[r["seed"]] = pd.DataFrame(r.pop("controller_commands"),
                                                                 columns=COMMAND_COLUMNS)
        traj = pd.DataFrame(r.pop("trajectory"), columns=r.pop("columns"))
        traj["on_ground"] = traj["on_ground"] > 0.5
        if keep_trajectories:
            result.trajectories[r["seed"]] = traj
        result.runs.append(r)
    return result


def _os_cpus() -> int:
    import os
    return os.cpu_count() or 1


def progress_bar(done: int, total: int, width: int = 30) -> None:
    filled = int(width * done / max(1, total))
    sys.stderr.write(f"\r  [{'#' * filled}{'.' * (width - filled)}] {done}/{total} flights")
    if done >= total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def write_outputs(run: ScenarioRun, out: Path, figures: bool = True) -> dict:
    """metrics.json, trajectories (Parquet) and figures in `out`."""
    out.mkdir(parents=True, exist_ok=True)
    metrics = {"scenario": run.scenario, "config": run.config,
               "runs": [{"seed": r["seed"], **r["metrics"]} for r in run.runs], "summary": run.summary()}
    tmp = out / "metrics.json.tmp"
    tmp.write_text(json.dumps(metrics, indent=2))
    tmp.replace(out / "metrics.json")  # never a half-written result
    paths = {"metrics": out / "metrics.json"}
    if run.trajectories:
        frames = [df.assign(seed=seed) for seed, df in run.trajectories.items()]
        pd.concat(frames).to_parquet(out / "trajectories.parquet", index=False)
        paths["trajectories"] = out / "trajectories.parquet"
    if figures and run.trajectories:
        from vtvl.figures import dispersion_figure, flight_figure
        first = run.runs[0]["seed"]
        mode = landing_mode_text(run)
        paths["figure"] = flight_figure(run.trajectories[first], out / f"scenario_{run.scenario}_seed{first}.png",
                                        f"Scenario {run.scenario} (seed {first}{', ' + mode if mode else ''})")
        if len(run.runs) > 1:
            paths["dispersion"] = dispersion_figure(run, out / f"scenario_{run.scenario}_landing_dispersion.png")
    return paths


def landing_mode_text(run: ScenarioRun) -> str:
    """'flight_test mode' (the modes the flights report), or '' from a core that reports none."""
    df = run.metrics
    modes = sorted({str(v) for v in df["landing_mode"].dropna()}) if "landing_mode" in df else []
    return f"{' / '.join(modes)} mode" if modes else ""


def print_table(run: ScenarioRun, file=sys.stdout) -> None:
    df = run.metrics
    mode = landing_mode_text(run)
    print(f"scenario {run.scenario} ({run.config['plant']} plant, {run.config['controller']}, "
          f"{run.config['estimator']}{', ' + mode if mode else ''}):", file=file)
    header = f"  {'seed':>6} {'landing xy [m]':>15} {'fuel [kg]':>11} {'RMS [m]':>9} {'tilt [deg]':>11} {'stable':>7}"
    print(header, file=file)
    for _, r in df.iterrows():
        print(f"  {int(r.seed):>6} {r.landing_error_xy_m:>15.4e} {r.fuel_used_kg:>11.4e} {r.rms_position_error_m:>9.4f}"
              f" {r.max_tilt_deg:>11.2f} {str(bool(r.stable)):>7}" + ("" if r.stable else f"  ({r.reason})"), file=file)
    if len(df) > 1:
        s = run.summary()
        print("  mean, 95 % interval of the mean (bootstrap percentile if non-negative, else Student t):", file=file)
        for m in HEADLINE + [m for m in LANDING_METRICS if m in s and m not in ("touchdown_n_m", "touchdown_e_m")]:
            print(f"    {m:<30} {s[m]['mean']:.4e}  {format_interval(s[m], '.4e')}  (sd {s[m]['std']:.2e}"
                  + (f", {s[m]['missing']} seeds without it" if s[m]["missing"] else "") + ")", file=file)
        print(f"    stable on {s['stable_runs']} of {s['runs']} seeds"
              + (f", tipped on {s['tipped_runs']}" if "tipped_runs" in s else ""), file=file)
