"""Roughness of a study's objective and the finite-difference steps chosen from it.

With common random numbers a task's objective is a deterministic function of
the design, but a rough one: adaptive integrator steps, contact events and SQP
iteration counts make it jump by small amounts from one design to the next.
A finite-difference step too small for that roughness returns gradients of
the noise; one too large, of the curvature. vtvl measures both, per variable,
at the task's start point z0 (unit-box coordinates), and chooses the step:

1. Roughness ``eps_f`` (:func:`ecnoise`, Moré and Wild 2011, "Estimating
   computational noise", their ECnoise, faithfully): ``m + 1 = 9`` equally
   spaced values along the variable (spacing ``h`` = 1e-2 in the unit box,
   the stencil shifted inside the box), their difference table to level
   ``m``, the levels ``sigma_k = sqrt(gamma_k mean(Delta^k f)^2)`` with
   ``gamma_k = (k!)^2 / (2k)!``; accepted at the first k whose three levels
   ``k .. k+2`` lie within a factor 4 and whose k-th differences change sign.
   A spread of f over the stencil above 10 % ("h too large") retries at
   1e-3, then 1e-4; half the first differences zero ("noise not detected")
   retries at 1e-1. A value below the rounding floor ``2.2e-16 max(|f|, 1)``
   is raised to it.
2. Curvature ``|f''|`` (after Moré and Wild 2012, "Estimating derivatives of
   noisy simulations"): the second difference at ``h_a = eps_f^(1/4)``, then
   at ``h_b = (eps_f / |mu_a|)^(1/4)`` (both within [1e-6, 0.2], one-sided at
   the box edges). A difference counts when ``|Delta| >= 100 eps_f`` (mu_b
   also within half of mu_a); mu_b before mu_a. If neither counts the noise
   hides the curvature at h_a, and ``100 eps_f / h_a^2`` bounds it. (Their
   relative-change test is left out: near an optimum at f = 0 any stencil
   changes f by more than 10 %.) For central differences the third
   derivative likewise, from ``f(z+2h) - 2f(z+h) + 2f(z-h) - f(z-2h) =
   2 h^3 f'''`` at ``h = eps_f^(1/5)`` (bounded by ``100 eps_f / (2 h^3)``
   when the noise hides it).
3. The step (:func:`fd_step`): forward ``h = 2 sqrt(eps_f / |f''|)``, central
   ``h = (3 eps_f / |f'''|)^(1/3)``, each within [1e-8, 0.1] of the unit box.
   At a box edge a forward step goes backward, and a central difference that
   would leave the box is one-sided with the forward step.

When the start point itself failed on a seed there is nothing to measure:
the step is then ``FALLBACK_STEP`` (1e-2, the old fixed default) and the
record says why. Each round of the estimate is one batch of evaluations (every variable's
points at once, times the training seeds); the estimate costs about
``(9 + 4) n`` points per task, and the same at every replay (the
evaluations are cached). :func:`gradient_error` is the error the chosen step
leaves in a gradient component (``2 eps_f / h + |f''| h / 2`` forward,
``eps_f / h + |f'''| h^2 / 6`` central): the convergence test does not ask a
gradient to be smaller than that.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

M_POINTS = 8                       # ECnoise: m + 1 = 9 values per variable
ECNOISE_STEPS = (1e-2, 1e-3, 1e-4)  # spacing in the unit box, tried in this order ("h too large")
ECNOISE_WIDER = 1e-1               # the retry when no noise was detected ("h too small")
TAU = 100.0                        # a difference counts when it is this many times the noise
H_CURVATURE = (1e-6, 0.2)
H_STEP = (1e-8, 0.1)
ROUNDING = 2.2e-16
FALLBACK_STEP = 1e-2               # when the start point failed and nothing could be measured

Batch = Callable[[list[np.ndarray]], list[float]]


def ecnoise(fvals: Sequence[float]) -> tuple[float, list[float], int]:
    """Moré and Wild's ECnoise on equally spaced values: (noise, levels, inform).

    inform 1: noise detected; 2: noise not detected (h too small); 3: no consistent level (h too large)."""
    f = np.asarray(fvals, float).copy()
    nf = len(f)
    level = np.zeros(nf - 1)
    dsgn = np.zeros(nf - 1, bool)
    gamma = 1.0
    fmin, fmax = float(np.min(f)), float(np.max(f))
    scale = max(abs(fmax), abs(fmin))
    if scale > 0 and (fmax - fmin) / scale > 0.1:
        return 0.0, [], 3
    for j in range(1, nf):
        f[: nf - j] = f[1: nf - j + 1] - f[: nf - j]
        if j == 1 and np.count_nonzero(f[: nf - 1] == 0.0) >= nf / 2:
            return 0.0, [], 2
        gamma *= 0.5 * (j / (2.0 * j - 1.0))
        d = f[: nf - j]
        level[j - 1] = math.sqrt(gamma * float(np.mean(d * d)))
        dsgn[j - 1] = float(np.min(d)) * float(np.max(d)) < 0.0
    for k in range(nf - 3):
        lo, hi = float(np.min(level[k:k + 3])), float(np.max(level[k:k + 3]))
        if hi <= 4.0 * lo and dsgn[k]:
            return float(level[k]), level.tolist(), 1
    return 0.0, level.tolist(), 3


def _stencil(z0: float, h: float, m: int = M_POINTS) -> list[float]:
    start = min(max(z0 - 0.5 * m * h, 0.0), 1.0 - m * h)
    return [start + j * h for j in range(m + 1)]


def _clamp(x: float, lo_hi: tuple[float, float]) -> float:
    return min(max(x, lo_hi[0]), lo_hi[1])


def _second_points(z0: float, h: float) -> list[float]:
    """Points of a second difference at z0 (f(z0) known): centred, or one-sided at an edge."""
    if z0 - h >= 0.0 and z0 + h <= 1.0:
        return [z0 - h, z0 + h]
    sign = 1.0 if z0 + 2 * h <= 1.0 else -1.0
    return [z0 + sign * h, z0 + sign * 2 * h]


def _second_difference(z0: float, h: float, f0: float, fs: list[float]) -> float:
    if z0 - h >= 0.0 and z0 + h <= 1.0:
        return fs[0] - 2.0 * f0 + fs[1]
    return f0 - 2.0 * fs[0] + fs[1]


def _third_points(z0: float, h: float) -> list[float]:
    if z0 - 2 * h >= 0.0 and z0 + 2 * h <= 1.0:
        return [z0 + 2 * h, z0 + h, z0 - h, z0 - 2 * h]
    sign = 1.0 if z0 + 3 * h <= 1.0 else -1.0
    return [z0 + sign * h, z0 + sign * 2 * h, z0 + sign * 3 * h]


def _third_derivative(z0: float, h: float, f0: float, fs: list[float]) -> tuple[float, float]:
    """(f''' estimate, the difference it came from)."""
    if len(fs) == 4:
        d = fs[0] - 2.0 * fs[1] + 2.0 * fs[2] - fs[3]
        return d / (2.0 * h ** 3), d
    d = fs[2] - 3.0 * fs[1] + 3.0 * fs[0] - f0
    sign = 1.0 if z0 + 3 * h <= 1.0 else -1.0
    return sign * d / h ** 3, d


def fd_step(eps_f: float, f2: float, f3: float = math.nan, difference: str = "forward") -> float:
    """The rule: forward 2 sqrt(eps_f / |f''|), central (3 eps_f / |f'''|)^(1/3), within H_STEP."""
    if difference == "central":
        h = (3.0 * eps_f / abs(f3)) ** (1.0 / 3.0) if f3 and math.isfinite(f3) else H_STEP[1]
    else:
        h = 2.0 * math.sqrt(eps_f / abs(f2)) if f2 and math.isfinite(f2) else H_STEP[1]
    return _clamp(h, H_STEP)


def gradient_error(info: dict, h: float, difference: str = "forward") -> float:
    """The error a step h leaves in one gradient component: noise over the step plus truncation."""
    eps = info["eps_f"]
    if difference == "central":
        return eps / h + abs(info.get("f3") or 0.0) * h * h / 6.0
    return 2.0 * eps / h + abs(info["f2"]) * h / 2.0


def _points(z0: np.ndarray, i: int, coords: list[float]) -> list[np.ndarray]:
    out = []
    for c in coords:
        z = z0.copy()
        z[i] = min(max(c, 0.0), 1.0)
        out.append(z)
    return out


def estimate(batch: Batch, z0: np.ndarray, f0: float, difference: str = "forward") -> list[dict]:
    """Per variable of z0: {eps_f, ecnoise_h, ecnoise_inform, levels, f2, f2_source, f3, h}; `batch` evaluates
    a list of unit-box points in one batch and returns the objective at each."""
    z0 = np.asarray(z0, float)
    n = len(z0)
    floor = ROUNDING * max(abs(f0), 1.0) if math.isfinite(f0) else ROUNDING
    info = [{"ecnoise_h": None, "ecnoise_inform": None, "levels": [], "eps_f": None} for _ in range(n)]
    tries = [list(ECNOISE_STEPS) for _ in range(n)]
    wider_tried = [False] * n

    def run(requests: list[tuple[int, list[float]]]) -> list[list[float]]:
        pts, spans = [], []
        for i, coords in requests:
            ps = _points(z0, i, coords)
            spans.append((len(pts), len(ps)))
            pts += ps
        vals = batch(pts) if pts else []
        return [list(vals[a:a + k]) for a, k in spans]

    # 1. ECnoise, in rounds over the variables still without an estimate
    pending = list(range(n))
    h_now = {i: tries[i].pop(0) for i in pending}
    while pending:
        reqs = [(i, _stencil(float(z0[i]), h_now[i])) for i in pending]
        results = run(reqs)
        nxt = []
        for (i, _), vals in zip(reqs, results):
            if not all(math.isfinite(v) for v in vals):
                inform, noise, levels = 3, 0.0, []
            else:
                noise, levels, inform = ecnoise(vals)
            info[i].update(ecnoise_h=h_now[i], ecnoise_inform=inform, levels=levels)
            if inform == 1:
                info[i]["eps_f"] = noise
            elif inform == 3 and tries[i]:
                h_now[i] = tries[i].pop(0)
                nxt.append(i)
            elif inform == 2 and not wider_tried[i]:
                wider_tried[i] = True
                h_now[i] = ECNOISE_WIDER
                tries[i] = []
                nxt.append(i)
            else:
                info[i]["eps_f"] = 0.0
        pending = nxt
    for d in info:
        d["eps_f"] = max(float(d["eps_f"] or 0.0), floor)

    # 2. curvature: second differences at h_a, then h_b
    ha = [_clamp(d["eps_f"] ** 0.25, H_CURVATURE) for d in info]
    res_a = run([(i, _second_points(float(z0[i]), ha[i])) for i in range(n)])
    mu_a, ok_a = [], []
    for i in range(n):
        delta = _second_difference(float(z0[i]), ha[i], f0, res_a[i])
        mu_a.append(delta / ha[i] ** 2 if math.isfinite(delta) else math.nan)
        ok_a.append(math.isfinite(delta) and abs(delta) >= TAU * info[i]["eps_f"])
    hb = [_clamp((info[i]["eps_f"] / abs(mu_a[i])) ** 0.25, H_CURVATURE) if ok_a[i] and mu_a[i] else None
          for i in range(n)]
    todo = [i for i in range(n) if hb[i] is not None]
    res_b = dict(zip(todo, run([(i, _second_points(float(z0[i]), hb[i])) for i in todo])))
    for i in range(n):
        d = info[i]
        d.update(h_a=ha[i], mu_a=mu_a[i], h_b=hb[i], mu_b=None)
        if i in res_b:
            delta = _second_difference(float(z0[i]), hb[i], f0, res_b[i])
            mu_b = delta / hb[i] ** 2 if math.isfinite(delta) else math.nan
            d["mu_b"] = mu_b
            if math.isfinite(delta) and abs(delta) >= TAU * d["eps_f"] and abs(mu_a[i] - mu_b) <= 0.5 * abs(mu_b):
                d.update(f2=abs(mu_b), f2_source="h_b")
                continue
        if ok_a[i]:
            d.update(f2=abs(mu_a[i]), f2_source="h_a")
        else:
            d.update(f2=TAU * d["eps_f"] / ha[i] ** 2, f2_source="bound")

    # 3. third derivative (central differences only)
    if difference == "central":
        h3 = [_clamp(d["eps_f"] ** 0.2, (H_CURVATURE[0], 0.15)) for d in info]
        res3 = run([(i, _third_points(float(z0[i]), h3[i])) for i in range(n)])
        for i in range(n):
            f3, delta = _third_derivative(float(z0[i]), h3[i], f0, res3[i])
            if math.isfinite(delta) and abs(delta) >= TAU * info[i]["eps_f"]:
                info[i].update(f3=abs(f3), f3_source="h3")
            else:
                info[i].update(f3=TAU * info[i]["eps_f"] / (2.0 * h3[i] ** 3), f3_source="bound")
    for d in info:
        d["h"] = fd_step(d["eps_f"], d["f2"], d.get("f3", math.nan), difference)
        d["gradient_error"] = gradient_error(d, d["h"], difference)
    return info
