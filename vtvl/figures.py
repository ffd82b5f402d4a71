"""Figures like the paper's Figs. 5-8: outputs y(t) against the reference
(positions in ENU, as the paper plots them), gimbal angles and thrust; and the
landing dispersion of a Monte Carlo set."""
from __future__ import annotations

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


def dispersion_figure(run, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 6))
    xs, ys = [], []
    for seed, df in run.trajectories.items():
        last = df.iloc[-1]
        xs.append(last.pos_e_m - last.ref_e_m)
        ys.append(last.pos_n_m - last.ref_n_m)
    ax.scatter(xs, ys, s=18)
    r = max(0.05, 1.2 * max(np.hypot(xs, ys)))
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("east error at t_end [m]")
    ax.set_ylabel("north error at t_end [m]")
    ax.set_title(f"Scenario {run.scenario}: landing dispersion, {len(xs)} seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
