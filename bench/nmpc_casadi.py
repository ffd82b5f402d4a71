"""NMPC step time: our SQP/RTI against CasADi on the same OCP in one run.

The OCP of core/include/vtvl/nmpc.hpp, written independently in CasADi
(tests/python/test_nmpc_ipopt.py), solved by
  - IPOPT (full solve),
  - CasADi sqpmethod + qrqp with a Gauss-Newton Hessian, to convergence and
    with one iteration (RTI-like),
and by our C++ SQP and RTI, along the states of a closed-loop run on the
prediction model (the paper's scenario, first 10 s), each warm-started from
its previous solution. Prints median and p99 per step. Never fails on time.

    .venv/bin/python bench/nmpc_casadi.py [--steps 100]
"""
from __future__ import annotations

import argparse
import importlib.util
import time
from pathlib import Path

import casadi as ca
import numpy as np

import vtvl
from vtvl import _core
from vtvl.files import default_path, read_json_source
from vtvl.nmpc import Nmpc

ROOT = Path(__file__).resolve().parents[1]


def _problem_class():
    spec = importlib.util.spec_from_file_location("nmpc_ocp", ROOT / "tests" / "python" / "test_nmpc_ipopt.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.Problem


def references(scenario_text, t, N, Ts):
    """(N, 9) output references at t + k Ts: zero rates, p_r, v_r = d p_r / dt (forward slope)."""
    tk = [t + k * Ts for k in range(1, N + 1)]
    p = np.asarray(_core.reference_position(scenario_text, tk))
    p2 = np.asarray(_core.reference_position(scenario_text, [x + 1e-6 for x in tk]))
    ref = np.zeros((N, 9))
    ref[:, 3:6] = p
    ref[:, 6:9] = np.round((p2 - p) / 1e-6, 6)
    return ref


def stats(name, times_s, extra="", quiet=False):
    a = 1e3 * np.asarray(times_s)
    if not quiet:
        print(f"{name:<34s} median {np.median(a):8.3f} ms   p99 {np.percentile(a, 99):8.3f} ms   n={len(a)} {extra}")
    return {"median_s": float(np.median(a)) / 1e3, "p99_s": float(np.percentile(a, 99)) / 1e3, "steps": len(a)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=100)
    args = ap.parse_args()
    results = compare(args.steps)
    print()
    for k, v in results["ratios"].items():
        print(f"ratio {k} (median): {v:.1f}")


def compare(steps: int = 100, quiet: bool = False) -> dict:
    """Per-step times {solver: {median_s, p99_s, steps}} and the median ratios, all from this one run."""

    vpath, cpath, spath = default_path("vehicle"), default_path("controller"), default_path("scenario")
    scen_text, _, _ = read_json_source(spath, "scenario")
    v = vtvl.load_vehicle(vpath)
    mass = v.mass_properties(v.fuel_initial_kg)["mass_kg"]
    P = _problem_class()(mass)
    N, Ts = P.N, P.Ts

    # Closed loop with our SQP on the prediction model (CasADi's RK4 = ours).
    ours = Nmpc(vpath, cpath, None, max_solve_time_s=0.0)
    x = np.asarray(v.hover_state(mass), float)
    u = np.array([0, 0, 0, P.u_hover])
    run = []
    for k in range(steps + 1):
        ref = references(scen_text, k * Ts, N, Ts)
        run.append((x.copy(), u.copy(), ref))
        un, rep = ours.solve_with_reference(x, ref, u, mass)
        u = un
        x = np.asarray(P.F(x, u)).ravel()

    results = {}
    for method in ("sqp", "rti"):
        n = Nmpc(vpath, cpath, None, method=method, max_solve_time_s=0.0)
        times, its = [], []
        for i, (x0, up, ref) in enumerate(run):
            _, rep = n.solve_with_reference(x0, ref, up, mass)
            if i > 0:  # skip the cold first step
                times.append(rep["solve_time_s"])
                its.append(rep["sqp_iterations"])
        results[f"ours_{method}"] = stats(f"ours {method.upper()} (C++ internal timer)", times,
                                          f"SQP it/step {np.mean(its):.2f}", quiet)

    # CasADi: one parametric NLP, warm-started along the run.
    x0s = ca.SX.sym("x0", 21)
    refs = ca.SX.sym("ref", 9, N)
    ups = ca.SX.sym("u_prev", 4)
    nlp, bounds = P.nlp(x0s, [refs[:, k] for k in range(N)], ups, p=ca.vertcat(x0s, ca.vec(refs), ups))

    def param(x0, ref, up):
        # ca.vec of the (9, N) symbol is column-major: r_1, r_2, ... = ref.ravel() of the (N, 9) array.
        return np.concatenate([x0, ref.ravel(), up])

    solvers = {
        "casadi IPOPT": ca.nlpsol("ip", "ipopt", nlp, {"ipopt.tol": 1e-6, "ipopt.print_level": 0, "print_time": False,
                                                        "ipopt.warm_start_init_point": "yes"}),
    }
    # Gauss-Newton: sqpmethod knows only "exact" and "limited-memory" (any other string falls back to a
    # dense BFGS matrix), so the GN Hessian is given as hess_lag. The OCP's cost is a sum of squares of
    # outputs and inputs that are linear in (x, u, eps), so GN = the objective's (constant) Hessian, the
    # constraints' curvature dropped - exactly what our SQP uses.
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", nlp["g"].shape[0])
    hess_f, _ = ca.hessian(nlp["f"], nlp["x"])
    gn_hess = ca.Function("nlp_hess_l", [nlp["x"], nlp["p"], lam_f, lam_g], [lam_f * hess_f],
                          ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    sqp_opts = {"qpsol": "qrqp", "hess_lag": gn_hess, "print_time": False,
                "print_iteration": False, "print_header": False, "print_status": False, "tol_du": 1e-6,
                "tol_pr": 1e-6, "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False}}
    solvers["casadi sqpmethod+qrqp GN full"] = ca.nlpsol("sqp", "sqpmethod", nlp, dict(sqp_opts, max_iter=50))
    solvers["casadi sqpmethod+qrqp GN 1 it"] = ca.nlpsol("rti", "sqpmethod", nlp, dict(sqp_opts, max_iter=1))
    for name, solver in solvers.items():
        z = P.initial_guess(run[0][0])
        lam_g = None
        times, u0_err = [], []
        n_ours = Nmpc(vpath, cpath, None, max_solve_time_s=0.0)
        for i, (x0, up, ref) in enumerate(run):
            kw = dict(bounds, x0=z, p=param(x0, ref, up))
            if lam_g is not None:
                kw["lam_g0"] = lam_g
            t0 = time.perf_counter()
            sol = solver(**kw)
            dt = time.perf_counter() - t0
            z = np.asarray(sol["x"]).ravel()
            lam_g = sol["lam_g"]
            u_ours, _ = n_ours.solve_with_reference(x0, ref, up, mass)
            if i > 0:
                times.append(solver.stats().get("t_wall_total", dt))
                u0_err.append(np.max(np.abs(z[21 * (N + 1):21 * (N + 1) + 4] - u_ours)))
        results[name] = stats(name, times, f"max |u0 - ours SQP| {np.max(u0_err):.1e}", quiet)
        results[name]["max_u0_difference"] = float(np.max(u0_err))

    med = {k: v["median_s"] for k, v in results.items()}
    ratios = {"casadi IPOPT / ours SQP": med["casadi IPOPT"] / med["ours_sqp"],
              "casadi sqpmethod+qrqp GN full / ours SQP": med["casadi sqpmethod+qrqp GN full"] / med["ours_sqp"],
              "casadi sqpmethod+qrqp GN 1 it / ours RTI": med["casadi sqpmethod+qrqp GN 1 it"] / med["ours_rti"]}
    return {"solvers": results, "ratios": ratios, "casadi_version": ca.__version__}


if __name__ == "__main__":
    main()
