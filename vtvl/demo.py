"""`vtvl demo` (what `make demo` runs): the paper's main job on the shipped defaults.

Prints the vehicle's mass properties and hover trim, then flies scenarios I
(ideal plant) and II (mismatch plant: backlash and mount compliance, the
backlash known to the EKF only) with the NMPC + EKF stack over a few seeds,
prints the metrics beside the paper's Table 4, and writes metrics.json,
trajectories and figures like the paper's Figs. 5-6. Opens nothing.
"""
from __future__ import annotations

import json
from pathlib import Path


def run_demo(out: Path, seeds=(0, 1)) -> int:
    from vtvl.files import PAPER_DIR
    from vtvl.simulate import print_table, progress_bar, simulate, write_outputs
    from vtvl.vehicle_summary import print_vehicle_table, vehicle_summary

    out.mkdir(parents=True, exist_ok=True)
    print("vtvl demo: the paper's vehicle (jobs/paper/vehicle.json)")
    print_vehicle_table(vehicle_summary(None, None))
    paper = json.loads((PAPER_DIR / "results.json").read_text())["scenarios"]
    written = {}
    for label in ("I", "II"):
        print()
        run = simulate(label, seeds=list(seeds), progress=progress_bar)
        print_table(run)
        p = paper[label]
        print(f"  paper (Table 4, one seed): landing {p['landing_error_xy_m']:.4e} m, fuel {p['fuel_used_kg']:.4e} kg, "
              f"RMS {p['rms_position_error_m']:.4f} m")
        written[label] = write_outputs(run, out / label)
    print("\nfigures and data:")
    for label, paths in written.items():
        for k, p in paths.items():
            print(f"  scenario {label} {k}: {p}")
    return 0
