"""The QP solver on the 34 small Maros-Meszaros problems and against SciPy.

Residuals are recomputed here from the raw .mat data (never taken from the
solver): primal residual max(0, Ax - u, l - Ax) over finite sides, dual
residual ||Px + q + A'y||_inf, duality gap |x'Px + q'x + u'y+ - l'y-|.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io as sio
import scipy.optimize as so
import scipy.sparse as sp

from vtvl.qp import qp_solve

MM_DIR = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "maros-meszaros"
MM_FILES = sorted(MM_DIR.glob("*.mat"))
INF = 1e19
TOL = 1e-6


def load(path: Path):
    d = sio.loadmat(str(path))
    P = sp.csc_matrix(d["P"], dtype=float)
    A = sp.csc_matrix(d["A"], dtype=float)
    q = np.asarray(d["q"], dtype=float).ravel()
    l = np.asarray(d["l"], dtype=float).ravel()
    u = np.asarray(d["u"], dtype=float).ravel()
    return P, q, A, l, u


def residuals(P, q, A, l, u, x, y):
    Ax = A @ x
    fl, fu = l > -INF, u < INF
    pres = max(0.0, float(np.max(np.where(fu, Ax - u, 0.0), initial=0.0)),
               float(np.max(np.where(fl, l - Ax, 0.0), initial=0.0)))
    dres = float(np.max(np.abs(P @ x + q + A.T @ y), initial=0.0))
    yp, ym = np.maximum(y, 0.0), np.minimum(y, 0.0)
    # A multiplier on an infinite side is an error, not a free term.
    assert np.all(yp[~fu] == 0.0) and np.all(ym[~fl] == 0.0)
    gap = abs(float(x @ (P @ x) + q @ x + np.sum(u[fu] * yp[fu]) + np.sum(l[fl] * ym[fl])))
    return pres, dres, gap


@pytest.fixture(scope="module")
def mm_results():
    if len(MM_FILES) == 0:
        pytest.skip(f"no Maros-Meszaros data in {MM_DIR}")
    out = {}
    for f in MM_FILES:
        P, q, A, l, u = load(f)
        r = qp_solve(P, q, A, l, u, eps=TOL)
        out[f.stem] = (r, residuals(P, q, A, l, u, r["x"], r["y"]))
    return out


def test_maros_meszaros_solved_count(mm_results):
    solved = [k for k, (_, res) in mm_results.items() if max(res) <= TOL]
    failed = sorted(set(mm_results) - set(solved))
    print(f"\nMaros-Meszaros: {len(solved)}/{len(mm_results)} solved at {TOL:g}; failed: {failed}")
    assert len(mm_results) == 34
    assert len(solved) >= 28, failed


def test_maros_meszaros_status_matches_residuals(mm_results):
    for name, (r, res) in mm_results.items():
        assert r["status"] in {"solved", "max_iter", "numerical_error"}, name
        for key in ("primal_residual", "dual_residual", "duality_gap", "objective"):
            assert np.isfinite(r[key]), (name, key)
        if r["status"] == "solved":
            # The solver's own figures agree with the recomputed ones.
            assert max(res) <= 1.01 * TOL + 1e-12, (name, res)


@pytest.mark.parametrize("name", ["HS21", "HS35", "HS76", "QPTEST", "ZECEVIC2", "GENHS28", "HS118"])
def test_small_problems_match_scipy(name):
    """Objective and x against SciPy's trust-constr on the small problems."""
    path = MM_DIR / f"{name}.mat"
    if not path.exists():
        pytest.skip("data missing")
    P, q, A, l, u = load(path)
    r = qp_solve(P, q, A, l, u, eps=1e-9)
    assert r["status"] == "solved"
    Pd, Ad = P.toarray(), A.toarray()
    lo = np.where(l > -INF, l, -np.inf)
    hi = np.where(u < INF, u, np.inf)
    ref = so.minimize(lambda x: 0.5 * x @ Pd @ x + q @ x, np.zeros(q.size), jac=lambda x: Pd @ x + q,
                      hess=lambda x: Pd, method="trust-constr",
                      constraints=[so.LinearConstraint(Ad, lo, hi)],
                      options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 5000})
    f_ref = 0.5 * ref.x @ Pd @ ref.x + q @ ref.x
    assert r["objective"] == pytest.approx(f_ref, rel=1e-4, abs=1e-4)  # trust-constr is the looser one
    assert r["objective"] <= f_ref + 1e-6 * (1 + abs(f_ref))  # never worse than the reference


def test_analytic_projection():
    """min 0.5|x - c|^2 s.t. 0 <= x <= 1 is the clipped c; y = c_clip - c."""
    rng = np.random.default_rng(1)
    n = 20
    c = 2.0 * rng.standard_normal(n)
    P = sp.eye(n, format="csc")
    A = sp.eye(n, format="csc")
    for kkt in ("sparse", "dense"):
        r = qp_solve(P, -c, A, np.zeros(n), np.ones(n), eps=1e-10, kkt=kkt)
        assert r["status"] == "solved"
        xs = np.clip(c, 0.0, 1.0)
        np.testing.assert_allclose(r["x"], xs, atol=1e-8)
        np.testing.assert_allclose(r["y"], c - xs, atol=1e-8)


def test_full_and_upper_triangle_P_and_infinite_bounds():
    rng = np.random.default_rng(2)
    n, m = 8, 5
    M = rng.standard_normal((n, n))
    Pf = sp.csc_matrix(M @ M.T + np.eye(n))
    A = sp.csc_matrix(rng.standard_normal((m, n)))
    q = rng.standard_normal(n)
    l = np.array([-np.inf, -1e20, -1.0, 0.0, -0.5])
    u = np.array([1.0, 0.5, np.inf, 1e20, 0.5])
    r1 = qp_solve(Pf, q, A, l, u, eps=1e-10)
    r2 = qp_solve(sp.triu(Pf), q, A, l, u, eps=1e-10)
    assert r1["status"] == r2["status"] == "solved"
    np.testing.assert_allclose(r1["x"], r2["x"], atol=1e-10)
    pres, dres, gap = residuals(Pf, q, A, np.where(np.isinf(l), -1e20, l), np.where(np.isinf(u), 1e20, u),
                                r1["x"], r1["y"])
    assert max(pres, dres, gap) <= 1e-9
    # SciPy SLSQP reference on the same strictly convex problem.
    Pd, Ad = Pf.toarray(), A.toarray()
    cons = []
    for i in range(m):
        if np.isfinite(u[i]) and u[i] < 1e19:
            cons.append({"type": "ineq", "fun": lambda x, i=i: u[i] - Ad[i] @ x, "jac": lambda x, i=i: -Ad[i]})
        if np.isfinite(l[i]) and l[i] > -1e19:
            cons.append({"type": "ineq", "fun": lambda x, i=i: Ad[i] @ x - l[i], "jac": lambda x, i=i: Ad[i]})
    ref = so.minimize(lambda x: 0.5 * x @ Pd @ x + q @ x, np.zeros(n), jac=lambda x: Pd @ x + q,
                      method="SLSQP", constraints=cons, options={"ftol": 1e-14, "maxiter": 500})
    np.testing.assert_allclose(r1["x"], ref.x, atol=1e-6)


def test_infeasibility_statuses():
    P = sp.eye(2, format="csc")
    A = sp.csc_matrix(np.array([[1.0, 0.0], [1.0, 0.0]]))
    r = qp_solve(P, np.ones(2), A, np.array([1.0, -np.inf]), np.array([np.inf, 0.0]))
    assert r["status"] == "primal_infeasible"
    assert np.all(np.isfinite(r["x"])) and np.all(np.isfinite(r["y"]))
    P0 = sp.csc_matrix((2, 2))
    A2 = sp.csc_matrix(np.array([[1.0, 0.0], [0.0, 1.0]]))
    r = qp_solve(P0, np.array([-1.0, 0.0]), A2, np.zeros(2), np.array([1e20, 1.0]))
    assert r["status"] == "dual_infeasible"


def test_bad_input_raises():
    with pytest.raises(ValueError):
        qp_solve(sp.eye(2), np.zeros(2), sp.eye(2), np.ones(2), np.zeros(2))  # l > u
    with pytest.raises(ValueError):
        qp_solve(sp.eye(2), np.zeros(2), sp.eye(2), np.zeros(2), np.ones(2), kkt="cholesky")
