"""`vtvl demo`: the main job on the shipped defaults.

Until the closed loop lands this flies the paper's vehicle open loop through
a pitch-gimbal doublet from hover and plots the response: the worked signs of
DESIGN.md made visible (push south first, then the vehicle tips and goes north).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd


def run_demo(out: Path) -> int:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import vtvl
    from vtvl.cli import _print_vehicle_table, _vehicle_summary
    from vtvl.model import COMMAND_COLUMNS

    out.mkdir(parents=True, exist_ok=True)
    print("vtvl demo: the paper's vehicle (jobs/paper/vehicle.json)")
    _print_vehicle_table(_vehicle_summary(None, None))

    v = vtvl.load_vehicle()
    trim = vtvl.hover_trim(v)["throttle_ratio"]
    d = np.deg2rad(1.0)
    cmds = pd.DataFrame({"time_s": [0.0, 0.5, 1.0, 1.5],
                         COMMAND_COLUMNS[0]: 0.0, COMMAND_COLUMNS[1]: [0.0, d, -d, 0.0],
                         COMMAND_COLUMNS[2]: 0.0, COMMAND_COLUMNS[3]: trim})
    df = vtvl.simulate_open_loop(v, cmds, t_end=4.0, rtol=1e-6, atol=1e-9, output_dt_s=0.005)
    df.to_csv(out / "open_loop_doublet.csv", index=False)

    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].plot(df.time_s, np.rad2deg(df.gimbal_y_rad), label="pitch gimbal $\\delta_y$")
    ax[0].step(cmds.time_s, np.rad2deg(cmds.cmd_gimbal_y_rad), where="post", ls="--", label="command")
    ax[0].set_ylabel("deg")
    ax[0].legend()
    ax[1].plot(df.time_s, np.rad2deg(df.omega_y_rad_s), label="body rate $\\omega_y$")
    ax[1].set_ylabel("deg/s")
    ax[1].legend()
    ax[2].plot(df.time_s, df.vel_n_m_s, label="$v_n$ (north)")
    ax[2].plot(df.time_s, df.vel_e_m_s, label="$v_e$ (east)")
    ax[2].set_ylabel("m/s")
    ax[2].set_xlabel("time [s]")
    ax[2].legend()
    fig.suptitle("Open loop from hover: +1 deg / -1 deg pitch-gimbal doublet")
    fig.tight_layout()
    png = out / "open_loop_doublet.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    stats = df.attrs["stats"]
    print(f"\nopen-loop doublet: {len(df)} samples, {stats['steps_accepted']} DP54 steps, "
          f"{stats['rhs_evaluations']} f evaluations")
    print(f"figure: {png}")
    print(f"data:   {out / 'open_loop_doublet.csv'}")
    return 0
