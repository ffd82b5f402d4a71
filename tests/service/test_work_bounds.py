"""Issue 19, finding 1 (submission side): work per study and per token is bounded.

The cost of a study is its planned flights (the planner's evaluations: per
optimizer request (1 + variables) x seeds for SLSQP, times the requests; the
roughness estimate, at most 1 + variables x (9 x 4 + 4) points x seeds; the
convergence test's gradient, variables x seeds; the held-out validation,
design and baseline on each of the 20 validation seeds (issue 17); times the
tasks) times the simulated seconds of one flight. Above the
service's bounds the submission is a 422 that names the numbers; so is a
flight longer than the service flies. The numbers are recomputed here from
the study itself (an independent count), not read back from the service.
"""
from __future__ import annotations

import re

from service_helpers import study

from vtvl.study.store import Store


def wide(n_vars: int, n_seeds: int, max_evals: int, name: str = "wide") -> dict:
    doc = study(name, divisions=1)  # two tasks
    doc["variables"] = [{"name": f"x{i}", "path": f"controller.nmpc.weights.output.position[{i % 3}]",
                         "lower": -1.0, "upper": 2.0} for i in range(n_vars)]
    doc["seeds"] = list(range(n_seeds))
    doc["optimizer"] = {"max_evaluations": max_evals}
    return doc


def planned(n_vars: int, n_seeds: int, max_evals: int, tasks: int = 2, validation: int = 20) -> int:
    """The flights a study may ask for, counted from the rule in the module docstring."""
    optimizer = max_evals * (1 + n_vars) * n_seeds
    roughness = (1 + n_vars * (9 * 4 + 4)) * n_seeds
    return tasks * (optimizer + roughness + n_vars * n_seeds + 2 * validation)


def numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"\d+(?:\.\d+)?(?:e[+-]?\d+)?", text)]


def test_a_study_over_the_flight_second_bound_is_422_naming_the_numbers(make_client):
    c = make_client(max_flight_seconds_per_study=1e6)
    # the study at a smaller size: 300 variables, 64 seeds, 500 requests, 2 tasks
    r = c.post("/v1/studies", json=wide(300, 64, 500))
    assert r.status_code == 422, r.text
    (d,) = r.json()["detail"]
    flights = planned(300, 64, 500)
    cost = flights * 60.0  # the paper scenario's 60 s
    assert d["path"] == "optimizer.max_evaluations" and d["type"] == "cost_limit"
    nums = numbers(d["msg"])
    assert flights in nums and 60 in nums and 1e6 in nums and 40 in nums, d["msg"]  # 40: held-out flights
    assert any(abs(x - cost) / cost < 1e-3 for x in nums), (cost, d["msg"])
    assert Store(c.app.state.config.db).query_studies()[1] == 0
    # the same study made small enough passes
    ok = c.post("/v1/studies", json=wide(2, 2, 10, "narrow"))
    assert ok.status_code == 201, ok.text


def test_the_per_token_bound_sums_the_queued_studies(make_client):
    one = planned(2, 2, 10) * 60.0  # the cost of wide(2, 2, 10)
    c = make_client(max_flight_seconds_per_token=2.5 * one, max_flight_seconds_per_study=10 * one)
    assert c.post("/v1/studies", json=wide(2, 2, 10, "a")).status_code == 201
    assert c.post("/v1/studies", json=wide(2, 2, 10, "b")).status_code == 201
    r = c.post("/v1/studies", json=wide(2, 2, 10, "c"))
    assert r.status_code == 422, r.text
    msg = r.json()["detail"][0]["msg"]
    assert "queued" in msg and any(abs(x - 2 * one) < 1 for x in numbers(msg)), msg
    # cancelling one frees its share
    sid = c.get("/v1/studies").json()["items"][0]["id"]
    assert c.post(f"/v1/studies/{sid}/cancel").status_code == 200
    assert c.post("/v1/studies", json=wide(2, 2, 10, "c")).status_code == 201


def test_a_flight_longer_than_the_service_flies_is_422(make_client):
    c = make_client(max_flight_duration_s=120)
    doc = study("long")
    doc["base"]["duration_s"] = 1000.0
    r = c.post("/v1/studies", json=doc)
    assert r.status_code == 422
    d = r.json()["detail"][0]
    assert d["path"] == "base.duration_s" and "1000" in d["msg"] and "120" in d["msg"], d
    doc["base"]["duration_s"] = 1e7  # beyond any service: the schema's maximum
    r = c.post("/v1/studies", json=doc)
    assert r.status_code == 422 and r.json()["detail"][0]["path"] == "base.duration_s", r.text
    doc["base"]["duration_s"] = 100.0
    assert c.post("/v1/studies", json=doc).status_code == 201


def test_the_test_only_evaluator_is_not_allowed_by_default(make_client):
    c = make_client()
    doc = study("failing", evaluator="vtvl.study.analytic:rosenbrock_failing")
    r = c.post("/v1/studies", json=doc)
    assert r.status_code == 422 and r.json()["detail"][0]["path"] == "evaluator", r.text
    allowed = make_client(allowed_evaluators=["vtvl.study.analytic:rosenbrock_failing"],
                          db=c.app.state.config.db + ".2")
    assert allowed.post("/v1/studies", json=doc).status_code == 201
