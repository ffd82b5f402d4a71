"""One evaluated design flown again, with its trajectory: the report's trajectory figure and the
dashboard's flight chart, and the worker's runner of the flight jobs that ask for it.

Trajectories are not stored with the evaluations. :func:`fly` flies one
design of a study on one seed the way the study's evaluator flew it (the
same case: vehicle and controller of the design, the study's scenario,
estimator, NMPC method and compute delay), so the flight's metrics are those
of the stored evaluation of that design and seed. :func:`trajectory_payload`
keeps the columns the report's flight figure draws (:func:`vtvl.figures.flight_figure`:
positions and references in ENU, velocities, body rates and gimbal angles in
degrees, thrust), decimated to at most ``max_rows`` rows. :func:`run_flight_job`
runs one job of the store's flight queue (:meth:`vtvl.study.store.Store.claim_flight`)
and stores its result; ``vtvl worker`` calls it before it claims a task.
"""
from __future__ import annotations

import math
from typing import Callable, Optional

MAX_ROWS = 1500  # a 60 s flight at 10 Hz is 600 rows; the plant's 200 Hz log is thinned to this


def fly(rs, design: dict, seed: int, stop: Optional[Callable[[], bool]] = None):
    """(trajectory DataFrame, the flight's metrics) of one design of the resolved study `rs` on `seed`."""
    import vtvl
    docs = rs.design_documents(design)
    b = rs.study.base
    run = vtvl.simulate(b.scenario_label, seeds=[int(seed)], vehicle=docs["vehicle"], controller=docs["controller"],
                        scenario_file=rs.scenario, estimator=b.estimator, nmpc_method=b.nmpc_method,
                        compute_delay_s=b.compute_delay_s, threads=1, keep_trajectories=True, stop=stop,
                        **({"landing_mode": b.landing_mode} if b.landing_mode else {}))
    metrics = dict(run.runs[0]["metrics"])
    metrics["stable"] = bool(metrics["stable"])
    return next(iter(run.trajectories.values())), metrics


def trajectory_payload(df, max_rows: int = MAX_ROWS) -> dict:
    """The flight figure's series as plain lists (ENU; degrees for rates and angles), every k-th row so
    that at most `max_rows` remain (the last row always kept)."""
    import numpy as np
    n = len(df)
    step = max(1, math.ceil(n / max_rows))
    idx = np.unique(np.r_[np.arange(0, n, step), n - 1]) if n else np.arange(0)
    d = df.iloc[idx]
    cols = {
        "time_s": d.time_s,
        "pos_e_m": d.pos_e_m, "pos_n_m": d.pos_n_m, "pos_u_m": -d.pos_d_m,
        "ref_e_m": d.ref_e_m, "ref_n_m": d.ref_n_m, "ref_u_m": -d.ref_d_m,
        "vel_e_m_s": d.vel_e_m_s, "vel_n_m_s": d.vel_n_m_s, "vel_u_m_s": -d.vel_d_m_s,
        **{f"omega_{a}_deg_s": np.rad2deg(d[f"omega_{a}_rad_s"]) for a in "xyz"},
        **{f"gimbal_{a}_deg": np.rad2deg(d[f"gimbal_{a}_rad"]) for a in "xyz"},
        "thrust_N": d.thrust_N, "cmd_throttle": d.cmd_throttle,
    }
    return {"rows": int(len(d)), "rows_flown": int(n), "step": int(step),
            "columns": {k: [float(x) for x in np.asarray(v, float)] for k, v in cols.items()}}


def run_flight_job(store, job: dict, owner: str, stop: Optional[Callable[[], bool]] = None) -> str:
    """Fly a claimed flight job and store its result (or its error); returns the job's final state,
    'released' when `stop` said so during the flight (the job goes back to the queue), or 'lost' when the
    lease was taken over meanwhile."""
    from vtvl.study.model import DEFAULT_EVALUATOR, load_study
    try:
        spec = store.study_spec(job["study_id"])
        if spec.get("evaluator", DEFAULT_EVALUATOR) != DEFAULT_EVALUATOR:
            raise ValueError(f"the evaluator {spec.get('evaluator')} is analytic: its designs are not flown")
        rs = load_study(spec)
        df, metrics = fly(rs, job["design"], job["seed"], stop=stop)
        result = {"seed": int(job["seed"]), "design_key": job["design_key"], "design": job["design"],
                  "scenario_label": rs.study.base.scenario_label, "metrics": metrics, **trajectory_payload(df)}
    except Exception as e:  # noqa: BLE001 - a failed flight is the job's result, never the worker's crash
        if stop is not None and stop():
            store.release_flight(job["job_id"], owner)
            return "released"
        return "failed" if store.fail_flight(job["job_id"], owner, f"{type(e).__name__}: {e}") else "lost"
    return "complete" if store.complete_flight(job["job_id"], owner, result) else "lost"
