"""Issue 15's landing acceptance, flight-test mode: every seed touches down, detects it within 0.2 s, cuts the
engines, ends landed without an abort or a tip-over, touchdown v_down <= 0.5 m/s, no body rate above 20 deg/s
after the cut. Prints one line per seed and the take-off excursion; exits 1 if any seed fails.

    .venv/bin/python tools/landing_acceptance.py [SCENARIO] [SEEDS]   # default: II, seeds 0-19 and 100-119
    .venv/bin/python tools/landing_acceptance.py II 200,201,...        # held-out seeds
"""
import math
import sys

from vtvl.simulate import simulate

scenario = sys.argv[1] if len(sys.argv) > 1 else "II"
seeds = [int(s) for s in sys.argv[2].split(",")] if len(sys.argv) > 2 else list(range(20)) + list(range(100, 120))
bad = 0
runs = simulate(scenario, seeds=seeds, keep_trajectories=False).runs
for run in runs:
    m = run["metrics"]
    f = {k: math.nan if m.get(k) is None else float(m[k]) for k in (
        "touchdown_time_s", "detection_delay_s", "touchdown_v_down_m_s", "max_body_rate_after_cut_deg_s",
        "takeoff_excursion_xy_m", "touchdown_error_xy_m", "touchdown_body_rate_deg_s")}
    ok = (not m.get("abort_reason") and math.isfinite(f["touchdown_time_s"]) and f["detection_delay_s"] <= 0.2
          and m["final_phase"] == "landed" and not m["tipped"] and f["touchdown_v_down_m_s"] <= 0.5
          and f["max_body_rate_after_cut_deg_s"] <= 20)
    bad += not ok
    print(run["seed"], "OK " if ok else "BAD", " ".join(f"{k}={v:.3f}" for k, v in f.items()),
          f"final_phase={m['final_phase']}", f"abort={m.get('abort_reason') or '-'}")
print("max takeoff_excursion_xy_m", max(r["metrics"]["takeoff_excursion_xy_m"] for r in runs))
print(f"{len(runs) - bad} of {len(runs)} seeds pass")
sys.exit(1 if bad else 0)
