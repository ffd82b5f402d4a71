"""Rough objectives: ECnoise's estimate, the finite-difference step chosen from it, SLSQP on
f(z) = 100 |z - z*|^2 + A r(z) (vtvl.study.noise, vtvl.study.analytic.rough_bowl), and the convergence verdict.

r is a fixed, deterministic sum of 24 high-frequency sines of root mean square 1 (unit amplitude), so A is
the roughness's standard deviation: what ECnoise estimates. One study holds the three amplitudes (an
integer design variable noise_exponent = -6, -4, -2, one task each); its optimum z* = (0.35, 0.6).
"""
import copy
import math

import numpy as np
import pytest

from vtvl.study import noise
from vtvl.study.analytic import _ROUGH_Z_STAR, roughness
from vtvl.study.plan import create_study
from vtvl.study.runner import run_study
from vtvl.study.store import Store

from study_helpers import rosenbrock

ROUGH = {
    "schema": "vtvl.study/1", "name": "rough-bowl",
    "base": {"scenario_label": "pid", "estimator": "truth"},
    "evaluator": "vtvl.study.analytic:rough_bowl",
    "seeds": [0], "validation_seeds": [1, 2],
    "variables": [
        {"name": "noise_exponent", "type": "integer", "path": "vehicle.engines.count", "values": [-6, -4, -2]},
        {"name": "x", "path": "controller.nmpc.weights.output.position[0]", "lower": 0.0, "upper": 1.0,
         "initial": 0.8},
        {"name": "y", "path": "controller.nmpc.weights.output.position[1]", "lower": 0.0, "upper": 1.0,
         "initial": 0.2}],
    "objectives": [{"metric": "f"}],
    "optimizer": {"max_evaluations": 60, "ftol_rel": 1e-4, "xtol_rel": 1e-4},
}


@pytest.fixture(scope="module")
def local():
    from vtvl.study import LocalExecutor
    with LocalExecutor(workers=2) as ex:
        yield ex


def _results(tmp_path, doc, name, executor):
    store = Store(tmp_path / f"{name}.db")
    sid, _ = create_study(store, doc)
    run_study(store, sid, executor)
    out = {}
    for t in store.tasks(sid):
        assert t["state"] == "complete", t["error"]
        out[t["result"]["fixed"]["noise_exponent"]] = t["result"]
    return out


def _distance(result) -> float:
    return float(np.linalg.norm(np.array(result["z"]) - np.array(_ROUGH_Z_STAR)))


def test_roughness_has_unit_amplitude():
    z = np.random.default_rng(3).uniform(0, 1, (4000, 2))
    r = np.array([roughness(p) for p in z])
    assert abs(r.mean()) < 0.05 and np.sqrt(np.mean(r * r)) == pytest.approx(1.0, abs=0.05)


def test_ecnoise_on_white_noise_and_its_gamma():
    # gamma_k = (k!)^2 / (2k)!: a difference table of white noise of sd 1e-3 on a smooth function
    rng = np.random.default_rng(11)
    x = 0.3 + 1e-2 * np.arange(9)
    f = 2.0 + np.sin(x) + 1e-3 * rng.standard_normal(9)
    est, levels, inform = noise.ecnoise(f)
    assert inform == 1 and 0.5e-3 <= est <= 2e-3
    assert noise.ecnoise([1.0] * 9)[2] == 2                 # constant: noise not detected (h too small)
    assert noise.ecnoise(np.linspace(1.0, 2.0, 9))[2] == 3   # a 100 % spread: h too large


def test_step_from_roughness_slsqp_reaches_the_optimum_and_the_fixed_step_does_not(tmp_path, local):
    res = _results(tmp_path, ROUGH, "noise", local)
    steps = {}
    for e, r in res.items():
        amp = 10.0 ** e
        for d in r["noise"]:
            # ECnoise's estimate of the roughness within a factor 2 of A
            assert amp / 2 <= d["eps_f"] <= 2 * amp, (e, d)
            # the curvature 200 seen through the noise, and the step the rule gives (not a constant)
            assert d["f2"] == pytest.approx(200.0, rel=0.1) and not d["fixed"]
            assert d["h_used"] == pytest.approx(2 * math.sqrt(d["eps_f"] / d["f2"]), rel=1e-12)
        steps[e] = [d["h_used"] for d in r["noise"]]
        assert _distance(r) < 0.02, (e, r["z"])
        assert r["convergence"]["converged"], r["convergence"]["reason"]
    # the step follows the roughness: about 10x per 100x of A
    assert all(10 * steps[-6][i] < steps[-2][i] for i in range(2))

    # today's fixed-step rule with the step the analytic studies fix (fd_step 1e-6): fine while the roughness
    # is far below the step's reach, lost at A = 1e-2 (the gradients are the noise's, 1e-2 / 1e-6)
    fixed = copy.deepcopy(ROUGH)
    fixed["optimizer"]["fd_step"] = 1e-6
    res_fixed = _results(tmp_path, fixed, "fixed", local)
    assert _distance(res_fixed[-6]) < 0.02
    assert _distance(res_fixed[-2]) > 0.02
    assert all(d["fixed"] and d["h_used"] == 1e-6 for d in res_fixed[-2]["noise"])

    # the fixed step studies had by default before the rule (fd_step 1e-2): its truncation error
    # (h |f''| / 2 = 1 in the gradient) keeps it 0.004-0.007 from z* at every A - inside 0.02, but at
    # A = 1e-6 and 1e-4 at least twice as far as the rule's step, and never converged by vtvl's test
    old = copy.deepcopy(ROUGH)
    old["optimizer"]["fd_step"] = 1e-2
    res_old = _results(tmp_path, old, "old-default", local)
    for e in (-6, -4):
        assert _distance(res_old[e]) > 2 * _distance(res[e]), (e, res_old[e]["z"], res[e]["z"])
    assert not any(r["convergence"]["converged"] for r in res_old.values())


def test_a_budget_starved_task_is_not_converged(tmp_path, local):
    doc = rosenbrock(validation_seeds=[5, 6], constraints=[])
    doc["optimizer"] = {"max_evaluations": 3}  # the steps chosen from the roughness; three requests
    store = Store(tmp_path / "b.db")
    sid, _ = create_study(store, doc)
    run_study(store, sid, local)
    (t,) = store.tasks(sid)
    c = t["result"]["convergence"]
    assert t["state"] == "complete" and not c["converged"] and not t["result"]["optimizer"]["converged"]
    assert c["nlopt_result"] == "MAXEVAL_REACHED" and "budget ran out" in c["reason"]
    assert c["projected_gradient"] > c["tolerance"] and c["gradients"] <= 4
    # everywhere results appear: the store's point, the CLI's summary
    (p,) = store.pareto_points(sid, non_dominated_only=False)
    assert p["convergence"] == c
    from vtvl.study.runner import study_summary
    assert study_summary(store, sid)["convergence"][t["task_key"]].startswith("not converged: projected gradient")


def test_central_differences_take_the_cube_root_rule_and_reach_the_optimum(tmp_path, local):
    """The bowl's third derivative is zero: the noise hides it, its bound 100 eps_f / (2 h^3) gives the
    step, and a central-difference SLSQP still ends at z*."""
    doc = copy.deepcopy(ROUGH)
    doc["variables"][0]["values"] = [-4]
    doc["optimizer"]["fd_difference"] = "central"
    (r,) = _results(tmp_path, doc, "central", local).values()
    for d in r["noise"]:
        assert 1e-4 / 2 <= d["eps_f"] <= 2e-4 and d["f3_source"] == "bound"
        assert d["h_used"] == pytest.approx(min(0.1, (3 * d["eps_f"] / d["f3"]) ** (1 / 3)), rel=1e-12)
    assert _distance(r) < 0.02 and r["convergence"]["converged"]
    assert "f" in r["objective_se"]  # each objective's standard error beside it
