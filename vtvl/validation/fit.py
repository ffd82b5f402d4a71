"""Fitting a candidate effect and the stepwise search.

Each candidate's parameters are fitted on the fit samples (alternate 0.5 s
blocks) by bounded NLopt (LN_BOBYQA from the model's value and from the best
point of a coarse 3^k grid, in coordinates scaled to the bounds, logarithmic
for rates and frequencies), or by a grid refined twice where the cost is not
smooth (backlash width per axis, delay, rate limit). Candidates are ranked
by the drop of the held-out chi-square (BIC with the known sensor noise:
BIC = chi2 + k ln N; score = BIC(model) - BIC(model + candidate)). The best
is kept only if its held-out chi-square drop passes a likelihood-ratio test
against chi2(k) at alpha = 0.01 / (number of candidates tried) (Bonferroni)
and explains at least 10 % of the excess chi-square; then the search starts
again with it in the model, until nothing significant is left.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vtvl.validation.compare import Problem, chi2_per_channel, gap, significant_channels
from vtvl.validation.effects import LIBRARY, Candidate, candidates_for

ALPHA = 0.01
MIN_EXPLAINED_FRACTION = 0.10
# An effect that overrides a base value of the vehicle file (the servo's bandwidth, the spool-up constants) and
# comes out within this fraction of that value on every parameter is the model's own value, not an effect: it
# only soaks up what is left of a larger effect's fit.
NOMINAL_REL = 0.02
BASE_OVERRIDES = ("servo_dynamics", "throttle_dynamics")


def is_nominal(cand: Candidate, vehicle: dict, x: np.ndarray) -> bool:
    """Whether a fitted override of a base value (BASE_OVERRIDES) equals that base value within NOMINAL_REL."""
    if cand.name not in BASE_OVERRIDES:
        return False
    base = initial_for(cand, vehicle, {})
    return bool(np.all(np.abs(np.asarray(x, float) - base) <= NOMINAL_REL * np.abs(base)))


@dataclass
class FitResult:
    name: str
    effect: dict            # {param: value}
    cost_fit: float         # chi2 on the fit samples
    chi2_hold: float        # chi2 on the held-out samples
    n_hold: int
    evaluations: int
    score: float = 0.0      # BIC drop on held-out samples
    drop: float = 0.0       # held-out chi2 drop
    significant: bool = False
    explained_fraction: float = 0.0


def bobyqa_unit_box(f, z0, maxeval: int, xtol: float, ftol: float, step: float):
    """BOBYQA on the unit box from z0 (clipped into it): (z, f(z)), or None when NLopt gives up."""
    import nlopt
    k = len(z0)
    opt = nlopt.opt(nlopt.LN_BOBYQA, k)
    opt.set_lower_bounds(np.zeros(k))
    opt.set_upper_bounds(np.ones(k))
    opt.set_min_objective(lambda z, grad: f(z))
    opt.set_xtol_abs(xtol)
    opt.set_ftol_rel(ftol)
    opt.set_maxeval(maxeval)
    opt.set_initial_step(step)
    try:
        z = opt.optimize(np.clip(z0, 0, 1))
        return z, opt.last_optimum_value()
    except (nlopt.RoundoffLimited, RuntimeError, ValueError):
        return None


def total_chi2(problem: Problem, res: dict, which: str, channels=None) -> tuple[float, int]:
    per = chi2_per_channel(problem, res, which)
    if channels is not None:
        per = {k: v for k, v in per.items() if k in channels}
    return float(sum(c for c, _ in per.values())), int(sum(n for _, n in per.values()))


def initial_for(cand: Candidate, vehicle: dict, effects: dict) -> np.ndarray:
    """First guess: the value already in force in the model where the effect has a base value."""
    x = cand.initial()
    g = vehicle.get("gimbal", {})
    if cand.name in effects:
        return cand.from_effect(effects[cand.name])
    if cand.name == "servo_dynamics":
        s = g.get("servo", {}).get("pitch_y", {})
        x = np.array([s.get("natural_freq_hz", 10.0), s.get("damping_ratio", 0.7)])
    elif cand.name == "throttle_dynamics":
        th = vehicle["engines"]["throttle"]
        x = np.array([th["kc"], th["ke"]])
    elif cand.name == "aero_drag":
        x = np.asarray(vehicle.get("aero", {}).get("cda_body_m2", x), float)
    elif cand.name == "mount_compliance":
        mc = g.get("mount_compliance", {})
        x = np.array([mc.get("natural_freq_hz", 10.0), mc.get("damping_ratio", 0.3)])
    lo, hi = cand.bounds()
    return np.clip(x, lo, hi)


class _Scaled:
    """Map z in [0,1]^k to the bounds (log where asked)."""

    def __init__(self, cand: Candidate):
        self.lo, self.hi = cand.bounds()
        self.log = cand.log_mask()

    def to_x(self, z):
        z = np.clip(np.asarray(z, float), 0, 1)
        lin = self.lo + z * (self.hi - self.lo)
        out = lin.copy()
        m = self.log
        out[m] = np.exp(np.log(self.lo[m]) + z[m] * (np.log(self.hi[m]) - np.log(self.lo[m])))
        return out

    def to_z(self, x):
        x = np.clip(np.asarray(x, float), self.lo, self.hi)
        lin = (x - self.lo) / np.where(self.hi > self.lo, self.hi - self.lo, 1)
        out = lin.copy()
        m = self.log
        out[m] = (np.log(x[m]) - np.log(self.lo[m])) / (np.log(self.hi[m]) - np.log(self.lo[m]))
        return np.clip(out, 0, 1)


def fit_candidate(problem: Problem, cand: Candidate, effects: dict, maxeval: int = 50) -> FitResult:
    """Fit `cand` on the fit samples with `effects` in the model; evaluate on the held-out samples."""
    n0 = problem.evaluations

    def with_theta(x):
        e = dict(effects)
        e[cand.name] = cand.to_effect(x)
        return e

    def cost(x, channels=None):
        return total_chi2(problem, problem.residuals(with_theta(x)), "fit", channels)[0]

    if cand.method == "grid":
        x = _grid_fit(problem, cand, effects, cost)
    else:
        x = _nlopt_fit(problem, cand, effects, cost, maxeval)
    res = problem.residuals(with_theta(x))
    c_fit = total_chi2(problem, res, "fit")[0]
    c_hold, n_hold = total_chi2(problem, res, "hold")
    return FitResult(cand.name, cand.to_effect(x), c_fit, c_hold, n_hold, problem.evaluations - n0)


def _golden(f, a, b, n):
    """Golden-section search for the minimum of f on [a, b], n evaluations; the best point seen."""
    g = (math.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(max(0, n - 2)):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return float(c if fc <= fd else d)


def _refine_1d(f, lo, hi, n, log=False, rounds=2):
    """Grid on [lo, hi], then two finer grids around the best point."""
    best_x, best_f = None, math.inf
    a, b = lo, hi
    for r in range(rounds + 1):
        xs = np.exp(np.linspace(np.log(a), np.log(b), n)) if log else np.linspace(a, b, n)
        fs = [f(x) for x in xs]
        i = int(np.argmin(fs))
        if fs[i] < best_f:
            best_x, best_f = float(xs[i]), float(fs[i])
        j0, j1 = max(0, i - 1), min(n - 1, i + 1)
        a, b = float(xs[j0]), float(xs[j1])
        n = 9
    return best_x


def _grid_fit(problem, cand, effects, cost):
    lo, hi = cand.bounds()
    p = cand.params[0]
    if cand.separable_axes:
        enc = [c.name for c in problem.channels if c.name.startswith("meas_gimbal_")]
        if len(enc) == 3:
            # Axes are decoupled on the encoders: one run gives all three per-axis costs.
            def per_axis(w):
                res = problem.residuals({**effects, cand.name: cand.to_effect([w, w, w])})
                per = chi2_per_channel(problem, res, "fit")
                return np.array([per[f"meas_gimbal_{a}_rad"][0] for a in "xyz"])
            xs = np.linspace(lo[0], hi[0], 17)
            F = np.array([per_axis(w) for w in xs])
            best = xs[np.argmin(F, axis=0)]
            step = xs[1] - xs[0]
            for r in range(2):
                offs = np.linspace(-step, step, 7)
                cand_w = np.clip(best[None, :] + offs[:, None], lo[0], hi[0])
                F2 = np.array([[per_axis_one(problem, cand, effects, cand_w[k], a) for a in range(3)]
                               for k in range(len(offs))])
                best = cand_w[np.argmin(F2, axis=0), np.arange(3)]
                step = offs[1] - offs[0]
            if len(problem.channels) > 3:
                # A flight: the encoders place each half-width to a few noise widths; the body's rates see the
                # play more sharply (the trim axis's play drives the roll gyro). Golden-section on the total
                # cost, axis by axis, within the last grid's spacing of the encoders' best.
                for a in range(3):
                    def f(v, a=a):
                        y = best.copy()
                        y[a] = v
                        return cost(y)
                    best[a] = _golden(f, max(lo[a], best[a] - 2 * step), min(hi[a], best[a] + 2 * step), 10)
            return best
        # coordinate-wise grids on the total cost
        x = initial_for(cand, problem.vehicle, effects).copy()
        for _ in range(2):
            for k in range(len(x)):
                def f(v, k=k):
                    y = x.copy()
                    y[k] = v
                    return cost(y)
                x[k] = _refine_1d(f, lo[k], hi[k], 13)
        return x
    f = lambda v: cost(np.array([v]))
    x0 = _refine_1d(f, lo[0], hi[0], 17, log=p.log_scale)
    # the last grid's spacing is a few per cent: a golden-section polish within it (the rate of a limit that is
    # hit at every reversal is seen to a fraction of that)
    if p.log_scale:  # _refine_1d's last spacing: a ratio of (hi / lo)^(1/256)
        width = x0 * ((hi[0] / lo[0]) ** (1 / 256) - 1)
    else:
        width = (hi[0] - lo[0]) / 256
    a, b = max(lo[0], x0 - width), min(hi[0], x0 + width)
    x1 = _golden(f, a, b, 10)
    return np.array([x1 if f(x1) < f(x0) else x0])


def per_axis_one(problem, cand, effects, w3, axis):
    res = problem.residuals({**effects, cand.name: cand.to_effect(w3)})
    return chi2_per_channel(problem, res, "fit")[f"meas_gimbal_{'xyz'[axis]}_rad"][0]


def _nlopt_fit(problem, cand, effects, cost, maxeval):
    import itertools
    import nlopt
    sc = _Scaled(cand)
    k = cand.n_free
    fz = lambda z: cost(sc.to_x(z))
    starts = [sc.to_z(initial_for(cand, problem.vehicle, effects))]
    grid = [np.array(p) for p in itertools.product(*[(0.2, 0.5, 0.8)] * k)] if k <= 3 else []
    if grid:
        fg = [fz(z) for z in grid]
        starts.append(grid[int(np.argmin(fg))])
    best_z, best_f = starts[0], fz(starts[0])
    for z0 in starts:
        found = bobyqa_unit_box(fz, z0, maxeval, xtol=1e-4, ftol=1e-9, step=0.1)
        if found is None:
            continue
        z, f = found
        if f < best_f:
            best_z, best_f = z, f
    return sc.to_x(best_z)


@dataclass
class SearchStep:
    accepted: FitResult | None
    ranked: list[FitResult]
    threshold: float
    chi2_before: float
    n_hold: int


@dataclass
class SearchResult:
    effects: dict                  # base effects + accepted ones (with fitted parameters)
    accepted: list[FitResult]
    steps: list[SearchStep] = field(default_factory=list)
    candidates_tried: list[str] = field(default_factory=list)


def search(problem: Problem, max_effects: int = 4, progress=None, candidates=None) -> SearchResult:
    """Stepwise: fit every candidate the log kind can show, keep the best if significant, repeat."""
    from scipy.stats import chi2 as chi2_dist
    effects = dict(problem.base_effects)
    pool = [c for c in (candidates or candidates_for(problem.kind))]
    accepted: list[FitResult] = []
    steps: list[SearchStep] = []
    while len(accepted) < max_effects:
        res0 = problem.residuals(effects)
        if not significant_channels(problem, res0):
            break
        c0, n_hold = total_chi2(problem, res0, "hold")
        excess0 = max(c0 - n_hold, 1e-9)
        remaining = [c for c in pool if c.name not in {a.name for a in accepted}]
        if not remaining:
            break
        m = len(remaining)
        ranked = []
        for cand in remaining:
            fr = fit_candidate(problem, cand, effects)
            fr.drop = c0 - fr.chi2_hold
            fr.score = fr.drop - cand.n_free * math.log(max(n_hold, 2))
            fr.explained_fraction = fr.drop / excess0
            thr = float(chi2_dist.ppf(1 - ALPHA / m, cand.n_free))
            fr.significant = (fr.drop > thr and fr.explained_fraction >= MIN_EXPLAINED_FRACTION and fr.score > 0
                              and not is_nominal(cand, problem.vehicle, cand.from_effect(fr.effect)))
            ranked.append(fr)
            if progress:
                progress(f"  {cand.name:<20} drop {fr.drop:12.1f}  BIC score {fr.score:12.1f}  {fr.effect}")
        ranked.sort(key=lambda r: -r.score)
        best = ranked[0]
        thr = float(chi2_dist.ppf(1 - ALPHA / m, LIBRARY[best.name].n_free))
        if not best.significant:
            steps.append(SearchStep(None, ranked, thr, c0, n_hold))
            break
        steps.append(SearchStep(best, ranked, thr, c0, n_hold))
        accepted.append(best)
        effects[best.name] = best.effect
        if len(accepted) > 1:  # refit the earlier ones with the new one in the model
            for i, a in enumerate(accepted[:-1]):
                others = {k: v for k, v in effects.items() if k != a.name}
                fr = fit_candidate(problem, LIBRARY[a.name], others)
                fr.score, fr.drop, fr.significant, fr.explained_fraction = a.score, a.drop, True, a.explained_fraction
                accepted[i] = fr
                effects[a.name] = fr.effect
            refit_jointly(problem, accepted, effects)
    return SearchResult(effects, accepted, steps, [c.name for c in pool])


def refit_jointly(problem: Problem, accepted: list[FitResult], effects: dict, maxeval: int = 120) -> None:
    """All accepted candidates refitted together, from their current values.

    One refit of each in turn leaves correlated parameters where the other left them (a CG
    offset along x and a thrust scale both set the gimbal's moment arm times the thrust); a joint
    BOBYQA from that point moves them together. Updates `accepted` and `effects` in place."""
    import nlopt
    # every accepted effect, the grid-fitted ones too: once the grid has placed them, the cost is smooth
    # around them, and a play or a delay fitted before a second effect was in the model leaves a residual that
    # the gyros see and a spurious third candidate would absorb
    idx = list(range(len(accepted)))
    if len(idx) < 2:
        return
    cands = [LIBRARY[accepted[i].name] for i in idx]
    scaled = [_Scaled(c) for c in cands]
    sizes = [c.n_free for c in cands]
    cuts = np.cumsum([0] + sizes)

    def with_z(z):
        e = dict(effects)
        for c, sc, a, b in zip(cands, scaled, cuts[:-1], cuts[1:]):
            e[c.name] = c.to_effect(sc.to_x(z[a:b]))
        return e

    cost = lambda z: total_chi2(problem, problem.residuals(with_z(z)), "fit")[0]
    z0 = np.concatenate([sc.to_z(c.from_effect(effects[c.name])) for c, sc in zip(cands, scaled)])
    k = len(z0)
    f0 = cost(z0)
    found = bobyqa_unit_box(cost, z0, maxeval, xtol=1e-5, ftol=1e-10, step=0.01)
    if found is None:
        return
    z, f = found
    if not f < f0:
        return
    e = with_z(z)
    res = problem.residuals(e)
    c_hold, n_hold = total_chi2(problem, res, "hold")
    for i, c in zip(idx, cands):
        a = accepted[i]
        effects[c.name] = e[c.name]
        accepted[i] = FitResult(a.name, e[c.name], f, c_hold, n_hold, a.evaluations, a.score, a.drop, True,
                                a.explained_fraction)
