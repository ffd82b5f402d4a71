"""Every REST route, its success and its errors, each test on its own temporary SQLite database."""
from __future__ import annotations

import io
import json
from html.parser import HTMLParser

import pandas as pd
import pytest

from conftest import ALICE, BOB, OPS, READER
from service_helpers import run_worker_inline, study

ROUTES_OF_A_STUDY = ["/v1/studies/{id}", "/v1/studies/{id}/events?follow=false", "/v1/studies/{id}/pareto.csv",
                     "/v1/studies/{id}/pareto.parquet", "/v1/studies/{id}/pareto.json", "/v1/studies/{id}/report"]


def submit(c, doc, headers=None):
    return c.post("/v1/studies", json=doc, headers=headers or {})


def sse(text: str) -> list[dict]:
    from vtvl.study.client import parse_sse
    return list(parse_sse(iter(text.splitlines())))


# ---------------------------------------------------------------------------------------------- health, docs

def test_health_and_openapi(client):
    r = client.get("/v1/health")
    assert r.status_code == 200
    h = r.json()
    from vtvl.study.store import migrations
    assert h["status"] == "ok" and h["schema_version"] == max(n for n, _ in migrations()) and h["local_mode"] is True
    spec = client.get("/openapi.json").json()
    paths = set(spec["paths"])
    for p in ("/v1/studies", "/v1/studies/{study_id}", "/v1/studies/{study_id}/cancel",
              "/v1/studies/{study_id}/events", "/v1/studies/{study_id}/pareto.csv",
              "/v1/studies/{study_id}/pareto.parquet", "/v1/studies/{study_id}/pareto.json",
              "/v1/studies/{study_id}/report", "/v1/health"):
        assert p in paths
    assert client.get("/docs").status_code == 200


def test_local_mode_is_said_loudly_at_start_up(make_client, capfd):
    make_client()
    err = capfd.readouterr().err
    assert "LOCAL SINGLE-USER MODE" in err
    make_client(tokens=[{"name": "a", "token": "a" * 20}])
    assert "LOCAL SINGLE-USER MODE" not in capfd.readouterr().err


# ---------------------------------------------------------------------------------------------- submit

def test_submit_returns_id_and_location_and_is_idempotent(client, doc):
    r = submit(client, doc)
    assert r.status_code == 201
    body = r.json()
    assert r.headers["location"] == f"/v1/studies/{body['id']}" == body["location"]
    assert body["tasks"] == 4 and body["state"] == "pending" and body["existing"] is False
    again = submit(client, doc)
    assert again.status_code == 200 and again.json()["id"] == body["id"] and again.json()["existing"] is True
    s = client.get(body["location"]).json()
    assert s["name"] == "two-quadratics" and s["state"] == "pending" and s["tasks"]["pending"] == 4
    assert s["owner"] == "local" and s["progress"]["tasks_total"] == 4 and s["progress"]["fraction"] == 0.0


@pytest.mark.parametrize("mutate, path", [
    (lambda d: d.update(bogus=1), ""),
    (lambda d: d["variables"][0].update(path="controller.nmpc.weights.nope[0]"), "variables[0].path"),
    (lambda d: d["variables"][1].update(lower=1.0, upper=1.0), "variables[1].upper"),
    (lambda d: d["pareto"]["weighted_sum"].update(divisions="three"), "pareto.weighted_sum.divisions"),
    (lambda d: d.update(evaluator="os:system"), "evaluator"),
    (lambda d: d["base"].update(vehicle="/etc/passwd"), "base.vehicle"),
    (lambda d: d["base"].update(controller="../../../../etc/hosts"), "base.controller"),
    (lambda d: d["optimizer"].update(max_evaluations=10 ** 6), "optimizer.max_evaluations"),
    (lambda d: d["pareto"]["weighted_sum"].update(divisions=10 ** 6), "pareto.weighted_sum.divisions"),
    # issue 17: the planner's seed rules and the held-out seeds, with their field
    (lambda d: d["objectives"][0].update(statistic="p90"), "objectives[0].statistic"),
    (lambda d: d.update(validation_seeds=[0, 5]), "validation_seeds[0]"),
    (lambda d: d.update(constraints=[{"quantity": "stable", "statistic": "probability", "lower": 0.95}]),
     "constraints[0].statistic"),
])
def test_submit_refuses_bad_studies_with_the_field_path(client, doc, mutate, path):
    mutate(doc)
    r = submit(client, doc)
    assert r.status_code == 422, r.text
    d = r.json()["detail"][0]
    if path:
        assert d["path"] == path, d
        assert d["loc"][0] == "body"
    assert d["msg"]
    assert client.get("/v1/studies").json()["total"] == 0  # nothing half-written


def test_submit_refuses_unknown_key_naming_it(client, doc):
    doc["optimizer"]["max_evals"] = 3
    d = submit(client, doc).json()["detail"][0]
    assert "max_evals" in d["msg"] or d["path"].startswith("optimizer")


@pytest.mark.parametrize("body", [b"{not json", b"[1, 2]", b"\xff\xfe", b'{"a": NaN}', b""])
def test_submit_refuses_non_study_bodies(client, body):
    r = client.post("/v1/studies", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422
    assert r.json()["detail"][0]["msg"]


def test_body_over_the_limit_is_413(make_client, doc):
    c = make_client(max_body_bytes=2048)
    doc["notes"] = "x" * 5000
    r = submit(c, doc)
    assert r.status_code == 413 and "limit" in r.json()["detail"]

    def chunks():  # no Content-Length: the streamed size is what counts
        yield b'{"notes": "'
        for _ in range(10):
            yield b"y" * 1000
        yield b'"}'
    r = c.post("/v1/studies", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413
    assert c.get("/v1/studies").json()["total"] == 0


def test_queue_limit_per_token_is_429(make_client):
    from conftest import TOKENS
    c = make_client(tokens=TOKENS, max_queued_per_token=2)
    assert submit(c, study("a"), ALICE).status_code == 201
    assert submit(c, study("b"), ALICE).status_code == 201
    r = submit(c, study("c"), ALICE)
    assert r.status_code == 429 and "2" in r.json()["detail"]
    assert submit(c, study("c"), BOB).status_code == 201  # per token
    sid = c.get("/v1/studies", headers=ALICE).json()["items"][0]["id"]
    assert c.post(f"/v1/studies/{sid}/cancel", headers=ALICE).status_code == 200
    assert submit(c, study("c"), ALICE).status_code == 201  # a cancelled study no longer counts


# ---------------------------------------------------------------------------------------------- auth

def test_tokens_401_403_and_ownership(auth_client, doc):
    c = auth_client
    for headers in ({}, {"Authorization": "Bearer nope-nope-nope-nope"}, {"Authorization": "Basic abc"}):
        r = c.get("/v1/studies", headers=headers)
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        assert submit(c, doc, headers).status_code == 401
    assert c.get("/v1/health").status_code == 200  # no token needed
    r = submit(c, doc, READER)
    assert r.status_code == 403 and "read-only" in r.json()["detail"]
    sid = submit(c, doc, ALICE).json()["id"]
    assert c.get(f"/v1/studies/{sid}", headers=ALICE).status_code == 200
    for path in ROUTES_OF_A_STUDY:  # another owner's study does not exist for bob
        assert c.get(path.format(id=sid), headers=BOB).status_code == 404
    assert c.post(f"/v1/studies/{sid}/cancel", headers=BOB).status_code == 404
    assert c.post(f"/v1/studies/{sid}/cancel", headers=READER).status_code == 403
    assert c.get("/v1/studies", headers=BOB).json()["total"] == 0
    assert c.get("/v1/studies", headers=OPS).json()["total"] == 1  # admin sees all
    assert c.get(f"/v1/studies/{sid}", headers=OPS).json()["owner"] == "alice"
    # the same study by bob is bob's own study
    bob_sid = submit(c, doc, BOB).json()["id"]
    assert bob_sid != sid
    assert c.post(f"/v1/studies/{sid}/cancel", headers=OPS).status_code == 200


def test_config_file_tokens(tmp_path):
    from vtvl.service.config import load_config
    p = tmp_path / "c.toml"
    p.write_text('[service]\ndb = "x.db"\nmax_queued_per_token = 3\n\n[[tokens]]\nname = "a"\nscope = "read"\n'
                 'token = "0123456789abcdef"\n')
    cfg = load_config(p)
    assert cfg.db == str(tmp_path / "x.db") and cfg.tokens[0].scope == "read" and not cfg.local_mode
    p.write_text('[[tokens]]\nname = "a"\ntoken = "short"\n')
    with pytest.raises(ValueError):
        load_config(p)
    p.write_text('[servic]\n')
    with pytest.raises(ValueError, match="unknown table"):
        load_config(p)


# ---------------------------------------------------------------------------------------------- 404, 422 on params

@pytest.mark.parametrize("path", ROUTES_OF_A_STUDY)
def test_unknown_study_is_404(client, path):
    r = client.get(path.format(id=12345))
    assert r.status_code == 404 and "12345" in r.json()["detail"]


def test_cancel_unknown_is_404(client):
    assert client.post("/v1/studies/999/cancel").status_code == 404


@pytest.mark.parametrize("url", ["/v1/studies/0", "/v1/studies/abc", f"/v1/studies/{2 ** 64}",
                                 "/v1/studies?state=bogus", "/v1/studies?limit=0", "/v1/studies?offset=-1",
                                 "/v1/studies/1/events?after=x"])
def test_bad_parameters_are_422_with_their_location(client, url):
    r = client.get(url)
    assert r.status_code == 422
    d = r.json()["detail"][0]
    assert d["loc"][0] in ("path", "query") and d["msg"]


def test_bad_last_event_id_is_422(client, doc):
    sid = submit(client, doc).json()["id"]
    r = client.get(f"/v1/studies/{sid}/events", headers={"Last-Event-ID": "abc"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["header", "Last-Event-ID"]


# ---------------------------------------------------------------------------------------------- list

def test_list_filters_by_state_and_paginates(client):
    ids = [submit(client, study(f"s{i}")).json()["id"] for i in range(5)]
    client.post(f"/v1/studies/{ids[1]}/cancel")
    page = client.get("/v1/studies?limit=2").json()
    assert page["total"] == 5 and [s["id"] for s in page["items"]] == [ids[4], ids[3]]
    assert page["next"] == "/v1/studies?limit=2&offset=2"
    last = client.get("/v1/studies?limit=2&offset=4").json()
    assert [s["id"] for s in last["items"]] == [ids[0]] and last["next"] is None
    assert [s["id"] for s in client.get("/v1/studies?state=cancelled").json()["items"]] == [ids[1]]
    assert client.get("/v1/studies?state=pending").json()["total"] == 4
    assert client.get("/v1/studies?state=complete").json()["total"] == 0


# ---------------------------------------------------------------------------------------------- a study run

@pytest.fixture
def finished(client, doc, tmp_path):
    sid = submit(client, doc).json()["id"]
    assert run_worker_inline(str(tmp_path / "studies.db")) == 4
    return sid


def test_finished_study_state_progress_best(client, finished):
    from vtvl.study.store import Store
    s = client.get(f"/v1/studies/{finished}").json()
    assert s["state"] == "complete" and s["tasks"]["complete"] == 4
    p = s["progress"]
    assert p["tasks_ended"] == 4 and p["fraction"] == 1.0 and p["running"] == []
    store = Store(client.app.state.config.db)
    assert p["evaluations_stored"] == store.count_evaluations(finished) > 0
    front = store.pareto_points(finished)
    assert s["pareto"]["points"] == len(front) and s["pareto"]["hypervolume"] > 0
    by = {b["metric"]: b for b in s["best"]}
    assert by["f1"]["value"] == min(p["objectives"]["f1"] for p in front)
    assert by["f2"]["value"] == min(p["objectives"]["f2"] for p in front)
    # the analytic front: y = 0, x in [0, 1]
    for p in front:
        assert abs(p["design"]["y"]) < 1e-2 and -1e-2 < p["design"]["x"] < 1 + 1e-2


def test_cancel_finished_is_409(client, finished):
    r = client.post(f"/v1/studies/{finished}/cancel")
    assert r.status_code == 409 and "complete" in r.json()["detail"]
    assert client.get(f"/v1/studies/{finished}").json()["state"] == "complete"


def test_cancel_then_cancel_again_is_409_and_no_task_runs(client, doc, tmp_path):
    sid = submit(client, doc).json()["id"]
    r = client.post(f"/v1/studies/{sid}/cancel")
    assert r.status_code == 200 and r.json()["state"] == "cancelled" and r.json()["tasks"]["failed"] == 4
    assert client.post(f"/v1/studies/{sid}/cancel").status_code == 409
    assert run_worker_inline(str(tmp_path / "studies.db")) == 0
    evs = sse(client.get(f"/v1/studies/{sid}/events").text)
    assert [e["event"] for e in evs] == ["study_cancelled"]


def test_events_replay_and_resume_from_last_event_id(client, finished):
    from vtvl.study.store import Store
    text = client.get(f"/v1/studies/{finished}/events").text
    assert text.startswith("retry: 1000")
    evs = sse(text)
    stored = Store(client.app.state.config.db).events(finished)
    assert [e["id"] for e in evs] == [e["event_id"] for e in stored]
    assert evs[-1]["event"] == "study_done" and evs[-1]["data"]["state"] == "complete"
    kinds = [e["event"] for e in evs]
    assert kinds.count("task_start") == 4 and kinds.count("task_done") == 4 and "iteration" in kinds
    # issue 17: progress says the time left (at the measured rate, once an evaluation was computed), and a
    # finished task its convergence verdict
    its = [e["data"] for e in evs if e["event"] == "iteration"]
    assert all("seconds_left" in d for d in its) and any(isinstance(d["seconds_left"], float) for d in its)
    assert all(isinstance(e["data"]["converged"], bool) and e["data"]["convergence_reason"]
               for e in evs if e["event"] == "task_done")
    cut = evs[len(evs) // 2]["id"]
    rest = sse(client.get(f"/v1/studies/{finished}/events", headers={"Last-Event-ID": str(cut)}).text)
    assert [e["id"] for e in rest] == [e["id"] for e in evs if e["id"] > cut]
    assert [e["id"] for e in sse(client.get(f"/v1/studies/{finished}/events?after={cut}").text)] == \
        [e["id"] for e in rest]
    assert sse(client.get(f"/v1/studies/{finished}/events",
                          headers={"Last-Event-ID": str(evs[-1]["id"])}).text) == []


def test_pareto_downloads_agree_with_the_store(client, finished):
    from vtvl.study.store import Store
    front = Store(client.app.state.config.db).pareto_points(finished)
    r = client.get(f"/v1/studies/{finished}/pareto.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    df = pd.read_csv(io.StringIO(r.text))
    assert sorted(df.task_id) == sorted(p["task_id"] for p in front)
    for p in front:
        row = df[df.task_id == p["task_id"]].iloc[0]
        assert row["objective.f1"] == pytest.approx(p["objectives"]["f1"], rel=1e-12)
        assert row["design.x"] == pytest.approx(p["design"]["x"], rel=1e-12)
    pq = pd.read_parquet(io.BytesIO(client.get(f"/v1/studies/{finished}/pareto.parquet").content))
    assert list(pq.task_id) == list(df.task_id) and list(pq.columns) == list(df.columns)
    js = json.loads(client.get(f"/v1/studies/{finished}/pareto.json").text)
    assert js["objectives"] == ["f1", "f2"] and [p["task_id"] for p in js["points"]] == [p["task_id"] for p in front]
    every = json.loads(client.get(f"/v1/studies/{finished}/pareto.json?all=true").text)
    assert len(every["points"]) == 4
    # issue 17: the held-out columns and the convergence verdict, in the CSV, the Parquet and the JSON
    for p, jp in zip(front, js["points"]):
        row = df[df.task_id == p["task_id"]].iloc[0]
        for m in ("f1", "f2"):
            h = p["heldout"]["metrics"][m]
            assert row[f"train_{m}"] == pytest.approx(h["train"], rel=1e-12)
            assert row[f"heldout_{m}"] == pytest.approx(h["heldout"], rel=1e-12)
            for suffix, key in (("", "delta"), ("_lo", "delta_lo"), ("_hi", "delta_hi")):
                assert row[f"heldout_delta_{m}{suffix}"] == pytest.approx(h[key], rel=1e-12, abs=1e-15)
                assert jp["heldout_columns"][f"heldout_delta_{m}{suffix}"] == pytest.approx(h[key], rel=1e-12,
                                                                                              abs=1e-15)
        assert jp["heldout"]["seeds"] == p["heldout"]["seeds"] and jp["convergence"] == p["convergence"]
        assert str(row["converged"]) == str(p["convergence"]["converged"])
    assert {"heldout_f1", "heldout_delta_f2_hi", "convergence"} <= set(pq.columns)
    assert {t["task_id"] for t in js["tasks"]} >= {p["task_id"] for p in front}
    assert all(t["verdict"].startswith(("converged", "not converged")) for t in js["tasks"] if t["state"] == "complete")
    assert js["export_verdict"]["reason"]


class _Rows(HTMLParser):
    def __init__(self):
        super().__init__()
        self.point_rows, self.images, self.text = {}, 0, []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "tr" and "data-task-id" in a:
            self.point_rows[int(a["data-task-id"])] = a["id"]
        if tag == "img" and (a.get("src") or "").startswith("data:image/png;base64,"):
            self.images += 1

    def handle_data(self, data):
        self.text.append(data)


def test_report_is_self_contained_and_names_every_pareto_point(client, finished):
    from vtvl.study.store import Store
    r = client.get(f"/v1/studies/{finished}/report")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    parser = _Rows()
    parser.feed(r.text)
    front = Store(client.app.state.config.db).pareto_points(finished)
    assert set(parser.point_rows) == {p["task_id"] for p in front}
    text = " ".join(parser.text)
    for p in front:
        assert f"task {p['task_id']}" in text
    assert parser.images >= 2  # the Pareto pair and the convergence figure, inline
    assert "src='http" not in r.text and 'src="http' not in r.text
    assert "analytic" in text  # no flight for an analytic evaluator, said so
