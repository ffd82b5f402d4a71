"""Issue 19, findings 4 and 5: crafted bodies are a 422 naming the field, never a 500.

Every body here gave a 500 (or was accepted and failed later in the worker)
before: JSON nested about 1,000 deep, a lone surrogate in a string, inline
base documents of the wrong shape, seeds beyond what SQLite and NLopt hold.
Each case is checked on one keep-alive client of a real uvicorn server: the
connection must survive the refusal, and nothing may have been stored.
"""
from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import httpx
import pytest

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "e2e")]

from e2e_helpers import Cluster  # noqa: E402
from service_helpers import REPO, study  # noqa: E402

from vtvl.study.store import Store  # noqa: E402

SCENARIO = json.loads((REPO / "jobs" / "paper" / "scenario.json").read_text())
VEHICLE = json.loads((REPO / "jobs" / "paper" / "vehicle.json").read_text())


def nested(depth: int) -> str:
    return "[" * depth + "]" * depth


def with_scenario(mutate) -> dict:
    doc = study("inline-scenario")
    scen = copy.deepcopy(SCENARIO)
    mutate(scen)
    doc["base"]["scenario"] = scen
    return doc


def _del_weights(s):
    del s["scenarios"]["pid"]["weights"]


def _set(path, value):
    def f(s):
        node = s
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    return f


# (raw body, the field path the 422 must name, a word its message must hold)
CASES = {
    "json nested 1000 deep": (nested(1000), "", "nested"),
    "seeds nested 100 deep": (json.dumps({**study("deep"), "seeds": json.loads(nested(100))}), "seeds[0][0]",
                              "nested"),
    "lone surrogate in name": (json.dumps(study("bad \ud800 name")), "name", "surrogate"),
    "lone surrogate in a key": (json.dumps({**study("k"), "no\udc00tes": "n"}), "", "surrogate"),
    "controller_file a number": (json.dumps(with_scenario(_set(["scenarios", "pid", "controller_file"], 3))),
                                 "base.scenario.scenarios.pid.controller_file", "string"),
    "controller_file a list": (json.dumps(with_scenario(_set(["scenarios", "pid", "controller_file"], ["a"]))),
                               "base.scenario.scenarios.pid.controller_file", "string"),
    "a case without weights": (json.dumps(with_scenario(_del_weights)), "base.scenario.scenarios.pid.weights",
                               "weights"),
    "a case that is a string": (json.dumps(with_scenario(_set(["scenarios", "pid"], "pid"))),
                                "base.scenario.scenarios.pid", "object"),
    "scenarios a list": (json.dumps(with_scenario(_set(["scenarios"], ["pid"]))), "base.scenario.scenarios", "object"),
    "nmpc_prediction_includes a number": (
        json.dumps(with_scenario(_set(["scenarios", "pid", "nmpc_prediction_includes"], 7))),
        "base.scenario.scenarios.pid.nmpc_prediction_includes", "array"),
    "inline vehicle nested 200 deep": (
        json.dumps({**study("v"), "base": {**study("v")["base"], "vehicle": json.loads(
            "{\"a\": " * 200 + "1" + "}" * 200)}}), "base.vehicle", "nested"),
    "inline vehicle with an unknown key": (
        json.dumps({**study("v"), "base": {**study("v")["base"], "vehicle": {**VEHICLE, "wings": 2}}}),
        "base.vehicle.wings", "unknown"),
    "inline controller of the wrong kind": (
        json.dumps({**study("c"), "base": {**study("c")["base"], "controller": {"schema": "vtvl.controller/1"}}}),
        "base.controller", "required"),
    "seed 2**64": (json.dumps({**study("s"), "seeds": [0, 2 ** 64]}), "seeds[1]", "maximum"),
    "optimizer seed 2**63": (json.dumps({**{k: v for k, v in study("s").items() if k != "seeds"},
                                         "optimizer": {"seeds": [2 ** 63]}}), "optimizer.seeds[0]", "maximum"),
    "random_seed 2**70": (json.dumps({**study("r"), "optimizer": {"random_seed": 2 ** 70}}),
                          "optimizer.random_seed", "maximum"),
    "integer values 2**40": (json.dumps({**study("i"), "variables": study("i")["variables"] + [
        {"name": "n", "type": "integer", "path": "vehicle.engines.count", "values": [2 ** 40]}]}),
        "variables[2].values[0]", "maximum"),
}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("crafted"), lcm_url=None)
    c.start_service()
    yield c
    c.close()


@pytest.fixture(scope="module")
def http(server):
    with httpx.Client(base_url=server.url, timeout=60) as h:
        yield h


@pytest.mark.parametrize("name", list(CASES))
def test_crafted_body_is_422_naming_the_field_and_keeps_the_connection(server, http, name):
    body, path, word = CASES[name]
    r = http.post("/v1/studies", content=body.encode("ascii"), headers={"content-type": "application/json"})
    assert r.status_code == 422, (name, r.status_code, r.text[:400])
    (d,) = r.json()["detail"]
    assert d["path"] == path or d["path"].startswith(path + "[") or d["path"].startswith(path + "."), (name, d)
    assert word in d["msg"].lower(), (name, d)
    assert str(REPO) not in r.text, "no absolute server path in a message"
    assert r.headers.get("connection", "keep-alive").lower() != "close"
    # the same connection still serves (a 500 used to drop it)
    assert http.get("/v1/health").status_code == 200
    assert Store(server.db).query_studies()[1] == 0, "nothing stored from a refused body"


def test_a_valid_inline_scenario_is_still_accepted(server, http):
    doc = with_scenario(lambda s: None)
    doc["name"] = "inline-ok"
    r = http.post("/v1/studies", json=doc)
    assert r.status_code == 201, r.text[:400]


def test_seed_at_the_bound_is_accepted_and_stored_exactly(server, http):
    doc = study("big-seed", seeds=[2 ** 63 - 1])
    r = http.post("/v1/studies", json=doc)
    assert r.status_code == 201, r.text[:400]
    spec = Store(server.db).get_study(r.json()["id"])["spec"]
    assert spec["seeds"] == [2 ** 63 - 1]
