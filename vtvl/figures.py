"""Figures like the paper's Figs. 5-8: outputs y(t) against the reference
(positions in ENU, as the paper plots them), gimbal angles and thrust; and the
landing dispersion of a Monte Carlo set.

The dispersion figure draws where each seed's CG touched down (the
touchdown_n_m / touchdown_e_m metrics, against the reference's final point),
or, from a core that does not report a touchdown, where it ended, with the
68.27 / 95.45 / 99.73 % ellipses of a 2-D normal fitted to the points (sample
mean and covariance) as launch-vehicle dispersion tools draw them: for a 2-D
normal the squared Mahalanobis distance is chi-square with 2 degrees of
freedom, so the ellipse holding p of the probability has radius
sqrt(-2 ln(1 - p)) = 1.52, 2.49 and 3.44. Below MIN_SEEDS_FOR_ELLIPSES seeds a
fitted covariance means little: points only, with a note.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def flight_figure(df: pd.DataFrame, path: Path, title: str) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(5, 1, figsize=(9, 12), sharex=True)
    t = df.time_s
    enu = {"E": (df.pos_e_m, df.ref_e_m), "N": (df.pos_n_m, df.ref_n_m), "U": (-df.pos_d_m, -df.ref_d_m)}
    for (name, (p, r)), c in zip(enu.items(), ["C0", "C1", "C2"]):
        ax[0].plot(t, p, color=c, label=f"{name}")
        ax[0].plot(t, r, color=c, ls="--", lw=1, label=f"{name} ref")
    ax[0].set_ylabel("position ENU [m]")
    ax[0].legend(ncol=3, fontsize=8)
    for name, col, c in [("E", "vel_e_m_s", "C0"), ("N", "vel_n_m_s", "C1"), ("U", "vel_d_m_s", "C2")]:
        ax[1].plot(t, -df[col] if name == "U" else df[col], color=c, label=f"v_{name}")
    ax[1].set_ylabel("velocity ENU [m/s]")
    ax[1].legend(ncol=3, fontsize=8)
    for i, a in enumerate("xyz"):
        ax[2].plot(t, np.rad2deg(df[f"omega_{a}_rad_s"]), label=f"$\\omega_{a}$")
    ax[2].set_ylabel("body rate [deg/s]")
    ax[2].legend(ncol=3, fontsize=8)
    for i, a in enumerate("xyz"):
        ax[3].plot(t, np.rad2deg(df[f"gimbal_{a}_rad"]), label=f"$\\delta_{a}$")
    ax[3].set_ylabel("gimbal [deg]")
    ax[3].legend(ncol=3, fontsize=8)
    ax[4].plot(t, df.thrust_N, label="thrust")
    ax[4].plot(t, df.cmd_throttle * 52.0, ls=":", lw=1, label="commanded (x 52 N)")
    ax[4].set_ylabel("thrust [N]")
    ax[4].set_xlabel("time [s]")
    ax[4].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# probability inside each ellipse (1, 2 and 3 sigma of a 1-D normal) and the seeds needed to draw them
ELLIPSE_PROBABILITIES = (0.6827, 0.9545, 0.9973)
MIN_SEEDS_FOR_ELLIPSES = 10


def mahalanobis_radius(probability: float) -> float:
    """Radius r of the ellipse (x - mu)^T S^-1 (x - mu) = r^2 that holds `probability` of a 2-D normal.

    The chi-square distribution with 2 degrees of freedom is exponential: P(d^2 <= r^2) = 1 - exp(-r^2 / 2).
    """
    return math.sqrt(-2.0 * math.log(1.0 - probability))


def ellipse_curve(mean: np.ndarray, cov: np.ndarray, radius: float, points: int = 181) -> np.ndarray:
    """(points, 2) boundary of {x: (x - mean)^T cov^-1 (x - mean) = radius^2}."""
    w, v = np.linalg.eigh(np.asarray(cov, float))
    t = np.linspace(0.0, 2.0 * np.pi, points)
    circle = np.stack([np.cos(t), np.sin(t)])
    return (np.asarray(mean, float)[:, None] + radius * v @ (np.sqrt(np.clip(w, 0.0, None))[:, None] * circle)).T


def landing_points(run) -> dict:
    """East/north landing points of a run's seeds relative to the target, and what they are.

    Touchdown points (first contact, from the metrics) where the core reports them, else each
    trajectory's end point against the reference's end point, as the paper's eq. 18 takes it.
    """
    df = run.metrics
    trajectories = getattr(run, "trajectories", {}) or {}
    if {"touchdown_n_m", "touchdown_e_m"} <= set(df.columns):
        north = pd.to_numeric(df["touchdown_n_m"], errors="coerce").to_numpy(float)
        east = pd.to_numeric(df["touchdown_e_m"], errors="coerce").to_numpy(float)
        if np.isfinite(north).any():
            any_traj = next(iter(trajectories.values()), None)
            target = (0.0, 0.0) if any_traj is None else (any_traj.iloc[-1].ref_n_m, any_traj.iloc[-1].ref_e_m)
            ok = np.isfinite(north) & np.isfinite(east)
            return {"east": east[ok] - target[1], "north": north[ok] - target[0],
                    "seeds": [int(k) for k in df["seed"][ok]], "without": [int(k) for k in df["seed"][~ok]],
                    "what": "touchdown (CG at first contact)"}
    east, north, seeds = [], [], []
    for seed, traj in trajectories.items():
        last = traj.iloc[-1]
        east.append(last.pos_e_m - last.ref_e_m)
        north.append(last.pos_n_m - last.ref_n_m)
        seeds.append(int(seed))
    return {"east": np.array(east, float), "north": np.array(north, float), "seeds": seeds, "without": [],
            "what": "CG at t_end"}


def dispersion_ellipses(east, north) -> list[dict]:
    """The fitted 2-D normal's ellipses (ELLIPSE_PROBABILITIES), each with the share of points inside."""
    pts = np.column_stack([east, north])
    mean = pts.mean(axis=0)
    cov = np.cov(pts, rowvar=False)
    d2 = np.einsum("ij,jk,ik->i", pts - mean, np.linalg.pinv(cov), pts - mean)
    return [{"probability": p, "radius": mahalanobis_radius(p), "mean": mean, "cov": cov,
             "inside": int(np.count_nonzero(d2 <= mahalanobis_radius(p) ** 2)), "of": len(pts)}
            for p in ELLIPSE_PROBABILITIES]


def dispersion_plan(run) -> dict:
    """What the dispersion figure draws: the points, the ellipses (from MIN_SEEDS_FOR_ELLIPSES seeds), notes."""
    lp = landing_points(run)
    enough = len(lp["east"]) >= MIN_SEEDS_FOR_ELLIPSES
    notes = [] if enough else [f"{len(lp['east'])} seeds: points only, the ellipses need {MIN_SEEDS_FOR_ELLIPSES}"]
    if lp["without"]:
        notes.append(f"no touchdown on seed(s) {', '.join(map(str, lp['without']))}")
    return {"points": lp, "ellipses": dispersion_ellipses(lp["east"], lp["north"]) if enough else [],
            "notes": notes}


def dispersion_figure(run, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    plan = dispersion_plan(run)
    lp = plan["points"]
    xs, ys = lp["east"], lp["north"]
    ax.scatter(xs, ys, s=18, color="C0", zorder=3, label=f"{lp['what']}, {len(xs)} seeds")
    extent = [0.05] + ([1.2 * float(np.max(np.hypot(xs, ys)))] if len(xs) else [])
    for e, c in zip(plan["ellipses"], ["C2", "C1", "C3"]):
        curve = ellipse_curve(e["mean"], e["cov"], e["radius"])
        ax.plot(curve[:, 0], curve[:, 1], color=c, lw=1.2,
                label=f"{100 * e['probability']:.2f} % (r = {e['radius']:.2f}): {e['inside']}/{e['of']} inside")
        extent.append(1.1 * float(np.max(np.abs(curve))))
    if plan["ellipses"]:
        ax.plot(*plan["ellipses"][0]["mean"], marker="+", color="k", ms=10, ls="none", label="fitted mean")
    r = max(extent)
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_aspect("equal")
    when = "at first contact" if lp["what"].startswith("touchdown") else "at t_end"
    ax.set_xlabel(f"east of the target {when} [m]")
    ax.set_ylabel(f"north of the target {when} [m]")
    modes = sorted({str(v) for v in run.metrics["landing_mode"].dropna()}) if "landing_mode" in run.metrics else []
    ax.set_title(f"Scenario {run.scenario}: landing dispersion, {len(xs)} seeds"
                 + (f" ({' / '.join(modes)} mode)" if modes else ""))
    ax.legend(fontsize=8, loc="best")
    if plan["notes"]:
        ax.text(0.02, 0.02, "; ".join(plan["notes"]), transform=ax.transAxes, fontsize=8, va="bottom")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
