"""Whether a task's optimizer converged, decided by vtvl (NLopt reports neither iterations nor a KKT residual).

The record (:func:`assess`) of a task's reported point z (unit box):

- ``projected_gradient``: the norm of the KKT residual from the finite-
  difference gradient at z. Components of the objective's gradient that
  point out of an active bound (z_i = 0 with a positive component, z_i = 1
  with a negative one) are zeroed; with active constraints (g_j > -1e-3,
  normalised) their gradients enter with the least-squares multipliers
  ``lambda >= 0`` (non-negative least squares over the free components) and
  the residual ``grad f + J^T lambda`` is projected the same way. Without
  active constraints it is the projected-gradient norm.
- ``tolerance``: ``max(gtol max(1, |f|), 2 |e|)``, with ``gtol`` the study's
  ``optimizer.gtol`` and ``e`` the error the finite-difference step leaves in
  each gradient component (:func:`vtvl.study.noise.gradient_error`): a
  gradient no larger than twice its own error is zero as far as the flights
  can tell, and asking for less would chase noise.
- ``gradients`` (finite-difference gradients the task computed), ``requests``
  (objective requests), ``last_step`` (unit-box distance between the last two
  distinct points the optimizer asked for) and NLopt's own result.

``converged`` is true only for a feasible point whose residual is within
the tolerance; NLopt's ``FTOL_REACHED`` / ``XTOL_REACHED`` say only that the
steps got small, which they also do when a line search stalls on rough
values. ``reason`` says which test decided, with the numbers.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

BOUND_TOL = 1e-9      # a coordinate this close to 0 or 1 is on its bound
ACTIVE_G = -1e-3      # a normalised constraint above this is active


def _project(v: np.ndarray, z: np.ndarray) -> np.ndarray:
    out = v.copy()
    out[(z <= BOUND_TOL) & (out > 0)] = 0.0
    out[(z >= 1.0 - BOUND_TOL) & (out < 0)] = 0.0
    return out


def kkt_residual(grad_f: Sequence[float], z: Sequence[float], g: Sequence[float] = (),
                 grad_g: Optional[np.ndarray] = None) -> tuple[float, list[float]]:
    """(norm of the projected KKT residual, the multipliers of the active constraints)."""
    gf = np.asarray(grad_f, float)
    z = np.asarray(z, float)
    g = np.asarray(g, float)
    active = [j for j in range(len(g)) if g[j] > ACTIVE_G] if grad_g is not None and len(g) else []
    if not active:
        return float(np.linalg.norm(_project(gf, z))), []
    J = np.asarray(grad_g, float)[active]           # active x n
    free = ~((z <= BOUND_TOL) | (z >= 1.0 - BOUND_TOL))
    lam = np.zeros(len(active))
    if free.any():
        from scipy.optimize import nnls
        lam, _ = nnls(J[:, free].T, -gf[free])
    r = gf + J.T @ lam
    return float(np.linalg.norm(_project(r, z))), [float(x) for x in lam]


def assess(z: Sequence[float], f: float, grad_f: Optional[Sequence[float]], g: Sequence[float],
           grad_g: Optional[np.ndarray], feasible: bool, gradient_errors: Sequence[float], gtol: float,
           gradients: int, requests: int, last_step: Optional[float], nlopt_result: str) -> dict:
    """The convergence record of a task's reported point (module docstring)."""
    err = float(np.linalg.norm(np.asarray(gradient_errors, float))) if len(gradient_errors) else 0.0
    tol = max(gtol * max(1.0, abs(f) if math.isfinite(f) else 1.0), 2.0 * err)
    rec = {"converged": False, "projected_gradient": None, "tolerance": tol, "gradient_error": err,
           "gradients": int(gradients), "requests": int(requests), "last_step": last_step,
           "nlopt_result": nlopt_result, "multipliers": []}
    tail = f"{gradients} gradients, {requests} requests, last step " + \
        (f"{last_step:.3g}" if last_step is not None else "none") + f", NLopt {nlopt_result}"
    if grad_f is None or not all(math.isfinite(x) for x in grad_f):
        rec["reason"] = f"no finite gradient at the reported point ({tail})"
        return rec
    pg, lam = kkt_residual(grad_f, z, g, grad_g)
    rec.update(projected_gradient=pg, multipliers=lam)
    if not feasible:
        rec["reason"] = f"the reported point is infeasible (projected gradient {pg:.3g}; {tail})"
    elif not pg <= tol:
        budget = " (the budget ran out)" if nlopt_result == "MAXEVAL_REACHED" else ""
        rec["reason"] = f"projected gradient {pg:.3g} > tolerance {tol:.3g}{budget} ({tail})"
    else:
        rec.update(converged=True, reason=f"projected gradient {pg:.3g} <= tolerance {tol:.3g} ({tail})")
    return rec


def verdict(rec: Optional[dict]) -> str:
    """'converged' / 'not converged: <reason>' / 'unknown' (a task stored before vtvl judged convergence)."""
    if not rec:
        return "unknown (no convergence record)"
    return "converged" if rec.get("converged") else f"not converged: {rec.get('reason')}"
