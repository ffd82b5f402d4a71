"""A vehicle's summary: mass properties and hover trim at a fuel load, as a dict and as a table.

What `vtvl vehicle show` prints and `vtvl demo` opens with.
"""
from __future__ import annotations

import numpy as np


def vehicle_summary(path: str | None, fuel_kg: float | None) -> dict:
    """Mass properties and hover trim of a vehicle file (None: the paper's) at a fuel load (None: initial)."""
    import vtvl
    import vtvl.files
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


def print_vehicle_table(s: dict) -> None:
    """Print a :func:`vehicle_summary` as an aligned table (warns when the engines cannot hover it)."""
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
