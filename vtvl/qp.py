"""Sparse convex QP solver (the NMPC's interior-point method) for SciPy data.

    minimize 0.5 x'Px + q'x   subject to   l <= A x <= u

``qp_solve`` accepts SciPy sparse (or dense array) ``P`` given in full
symmetric form or as its upper triangle (only the upper triangle is used) and
``A``; infinite bounds may be +-inf or +-1e20. Multipliers follow OSQP:
``y = y_upper - y_lower`` so that ``P x + q + A' y = 0`` at the solution.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["qp_solve"]

_INF = 1e19


def _csc(M, shape, name):
    if M is None:
        return sp.csc_matrix(shape)
    M = sp.csc_matrix(M, dtype=np.float64)
    if M.shape != shape:
        raise ValueError(f"{name} has shape {M.shape}, expected {shape}")
    M.sum_duplicates()
    M.sort_indices()
    return M


def qp_solve(P, q, A=None, l=None, u=None, eps: float = 1e-6, **kw) -> dict:
    """Solve the QP; returns {x, y, status, iterations, primal_residual,
    dual_residual, duality_gap, objective} (residuals unscaled, inf-norms).

    Keywords: max_iter (200), kkt ("sparse" or "dense"), eps_rel (0.0),
    refine_steps (4), scaling_iter (15), verbose (False).
    """
    from vtvl import _core

    q = np.ascontiguousarray(np.asarray(q, dtype=np.float64).ravel())
    n = q.shape[0]
    P = sp.triu(_csc(P, (n, n), "P"), format="csc")
    P.sort_indices()
    m = 0 if A is None else A.shape[0]
    A = _csc(A, (m, n), "A")
    l = np.full(m, -np.inf) if l is None else np.asarray(l, dtype=np.float64).ravel()
    u = np.full(m, np.inf) if u is None else np.asarray(u, dtype=np.float64).ravel()
    if l.shape[0] != m or u.shape[0] != m:
        raise ValueError("l and u must have one entry per row of A")
    l = np.ascontiguousarray(np.where(l <= -_INF, -np.inf, l))
    u = np.ascontiguousarray(np.where(u >= _INF, np.inf, u))

    def arrs(M):
        return (np.ascontiguousarray(M.indptr, dtype=np.int32), np.ascontiguousarray(M.indices, dtype=np.int32),
                np.ascontiguousarray(M.data, dtype=np.float64))

    Pp, Pi, Px = arrs(P)
    Ap, Ai, Ax = arrs(A)
    return _core.qp_solve(n, Pp, Pi, Px, q, m, Ap, Ai, Ax, l, u, eps=eps, **kw)
