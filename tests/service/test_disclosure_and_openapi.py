"""Issue 19, findings 7 and 8: what health tells whom, paths in messages, the OpenAPI body, Last-Event-ID: null,
the Allow header of a 405."""
from __future__ import annotations

import json

from conftest import OPS, READER
from service_helpers import REPO, study


def test_health_without_a_token_says_up_and_the_schema_only(auth_client):
    from vtvl.study.store import migrations
    r = auth_client.get("/v1/health")
    assert r.status_code == 200
    assert r.json() == {"status": "ok", "schema_version": max(n for n, _ in migrations())}
    bad = auth_client.get("/v1/health", headers={"Authorization": "Bearer not-a-token-at-all"})
    assert set(bad.json()) == {"status", "schema_version"}
    reader = auth_client.get("/v1/health", headers=READER).json()
    assert "tasks" not in reader and "lcm" not in reader and reader["local_mode"] is False
    admin = auth_client.get("/v1/health", headers=OPS).json()
    assert set(admin["tasks"]) == {"pending", "running", "complete", "failed"} and "sse_clients" in admin


def test_health_in_local_mode_tells_everything(client):
    h = client.get("/v1/health").json()
    assert h["local_mode"] is True and "tasks" in h and "sse_dropped" in h


def test_messages_name_paths_relative_to_the_files_root(client):
    doc = study("missing-file")
    doc["base"]["vehicle"] = "../paper/no-such-vehicle.json"
    r = client.post("/v1/studies", json=doc)
    assert r.status_code == 422
    d = r.json()["detail"][0]
    assert d["path"] == "base.vehicle" and "no-such-vehicle.json" in d["msg"]
    assert str(REPO) not in r.text and "/work/" not in r.text, r.text
    outside = study("outside")
    outside["base"]["vehicle"] = "../../../etc/passwd"
    r = client.post("/v1/studies", json=outside)
    assert r.status_code == 422 and str(REPO) not in r.text, r.text


def test_the_openapi_request_body_is_the_study_schema(client):
    spec = client.get("/openapi.json").json()
    body = spec["paths"]["/v1/studies"]["post"]["requestBody"]["content"]["application/json"]["schema"]
    schema = json.loads((REPO / "schemas" / "json" / "study.schema.json").read_text())
    assert body["required"] == schema["required"]
    assert set(body["properties"]) == set(schema["properties"])
    assert body["properties"]["seeds"] == schema["properties"]["seeds"]
    assert body["additionalProperties"] is False
    assert "$ref" not in json.dumps(body), "the schema's own $defs are inlined"
    assert body["properties"]["base"]["properties"]["vehicle"]["type"] == ["string", "object"]


def test_last_event_id_null_or_empty_means_none(client, doc):
    sid = client.post("/v1/studies", json=doc).json()["id"]
    for value in ("null", "", " "):
        r = client.get(f"/v1/studies/{sid}/events?follow=false", headers={"Last-Event-ID": value})
        assert r.status_code == 200, (value, r.text)
    r = client.get(f"/v1/studies/{sid}/events?follow=false", headers={"Last-Event-ID": "-1"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["header", "Last-Event-ID"]


def test_405_lists_every_method_of_the_path(client):
    r = client.delete("/v1/studies")
    assert r.status_code == 405
    assert {m.strip() for m in r.headers["allow"].split(",")} == {"GET", "HEAD", "POST"}
    r = client.put("/v1/studies/1")
    assert r.status_code == 405 and {m.strip() for m in r.headers["allow"].split(",")} == {"GET", "HEAD"}
