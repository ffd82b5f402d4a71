"""The dashboard's REST routes: /designs (one payload), /tasks, /me, a design's flight (a job a worker
flies, cached) and its files; /ui serves the page and Plotly from the installed package."""
from __future__ import annotations

import json
import re

import pytest

from conftest import ALICE, BOB, READER
from service_helpers import REPO, TINY_FLOWN, run_worker_inline, study



def _done_study(client, doc, headers=None) -> int:
    r = client.post("/v1/studies", json=doc, headers=headers or {})
    assert r.status_code == 201, r.text
    run_worker_inline(client.app.state.config.db)
    return r.json()["id"]


def test_designs_is_one_columnar_payload_of_every_evaluated_design(client):
    from vtvl.study.design_map import design_map
    sid = _done_study(client, study("map"))
    r = client.get(f"/v1/studies/{sid}/designs")
    assert r.status_code == 200, r.text
    d = r.json()
    store = client.app.state.store
    ref = design_map(store, sid)  # the report's design map: the same designs, flags and objectives
    assert d["count"] == len(ref["designs"]) == len(d["columns"]["key"]) > 10
    assert d["objectives"] == ["f1", "f2"] and d["variables"] == ["x", "y"] and d["seeds"] == [0, 1]
    assert d["flown"] is False and d["color_by"] is None
    for k, row in enumerate(ref["designs"]):
        assert d["columns"]["design"]["x"][k] == row["design"]["x"]
        assert d["columns"]["objective"]["f1"][k] == row["objectives"]["f1"]
        assert d["columns"]["dominated"][k] == row["dominated"] and d["columns"]["feasible"][k] == row["feasible"]
    # per-seed metrics: the stored evaluations themselves
    evals = {(json.dumps(e["design"], sort_keys=True), e["seed"]): e for e in store.evaluations(sid)}
    for k in range(d["count"]):
        dz = {v: d["columns"]["design"][v][k] for v in d["variables"]}
        for i, seed in enumerate(d["seeds"]):
            e = evals[(json.dumps(dz, sort_keys=True), seed)]
            assert d["columns"]["seed_metric"]["f2"][k][i] == e["metrics"]["f2"]
            assert d["columns"]["seed_status"][k][i] == e["status"]
    # every task optimum is a design of the map, named in optima
    tids = sorted(t for o in d["optima"].values() for t in o["task_ids"])
    assert tids == sorted(p["task_id"] for p in store.pareto_points(sid, non_dominated_only=False))
    # the held-out figures of each optimum (the study's default validation seeds) are its Pareto point's record
    points = {p["task_id"]: p for p in store.pareto_points(sid, non_dominated_only=False)}
    for o in d["optima"].values():
        h = points[o["task_ids"][0]]["heldout"]["metrics"]
        assert h and o["figures"]["heldout_f1"] == h["f1"]["heldout"]
        assert o["figures"]["heldout_delta_f2_lo"] == h["f2"]["delta_lo"]
    # the ETag: unchanged study, 304
    again = client.get(f"/v1/studies/{sid}/designs", headers={"If-None-Match": r.headers["etag"]})
    assert again.status_code == 304 and again.content == b""


def test_heldout_figures_are_read_from_a_points_heldout_record():
    from vtvl.service.designs import heldout_figures
    p = {"objectives": {"f1": 1.0, "f2": 2.0},
         "heldout": {"metrics": {"f1": {"train": 1.0, "heldout": 1.25, "delta": -0.5, "delta_lo": -0.75,
                                        "delta_hi": -0.25}}}}
    assert heldout_figures(p, ["f1", "f2"]) == {"train_f1": 1.0, "heldout_f1": 1.25, "heldout_delta_f1": -0.5,
                                                "heldout_delta_f1_lo": -0.75, "heldout_delta_f1_hi": -0.25}
    assert heldout_figures({"objectives": {}}, ["f1"]) == {}


def test_tasks_route_lists_every_task_with_its_result(client):
    sid = _done_study(client, study("tasks"))
    items = client.get(f"/v1/studies/{sid}/tasks").json()["items"]
    stored = client.app.state.store.tasks(sid)
    assert [t["task_id"] for t in items] == [t["task_id"] for t in stored]
    for t, s in zip(items, stored):
        assert t["state"] == "complete" == s["state"] and t["attempts"] == s["attempts"] == 1
        assert t["requests"] == s["result"]["optimizer"]["requests"] > 0
        assert t["result"] == s["result"]["optimizer"]["result"] and t["objective"] == s["result"]["objective"]
        # vtvl's convergence record of the task (#17), as stored
        assert t["convergence"] == s["result"]["convergence"] and isinstance(t["convergence"]["converged"], bool)


def test_list_items_carry_objectives_and_progress(client):
    sid = _done_study(client, study("listed"))
    item = client.get("/v1/studies").json()["items"][0]
    assert item["id"] == sid and item["objectives"] == ["f1", "f2"]
    p = item["progress"]
    assert p["tasks_total"] == p["tasks_ended"] == 4 and p["fraction"] == 1.0
    assert p["evaluations_stored"] == client.app.state.store.count_evaluations(sid) > 0
    assert p["seconds_left"] is None


def test_me_tells_the_scope(auth_client, client):
    assert client.get("/v1/me").json() == {"name": "local", "scope": "submit", "can_submit": True,
                                           "sees_all": False, "local_mode": True}
    assert auth_client.get("/v1/me", headers=READER).json()["can_submit"] is False
    assert auth_client.get("/v1/me").status_code == 401


def test_designs_and_files_respect_the_owner(auth_client):
    sid = _done_study(auth_client, study("alices"), ALICE)
    key = auth_client.get(f"/v1/studies/{sid}/designs", headers=ALICE).json()["columns"]["key"][0]
    for path in (f"/v1/studies/{sid}/designs", f"/v1/studies/{sid}/designs/{key}/files",
                 f"/v1/studies/{sid}/tasks"):
        assert auth_client.get(path, headers=BOB).status_code == 404
        assert auth_client.get(path).status_code == 401
    assert auth_client.post(f"/v1/studies/{sid}/designs/{key}/flight", headers=BOB).status_code == 404


def test_files_are_the_base_files_with_the_designs_values(client):
    sid = _done_study(client, study("files"))
    d = client.get(f"/v1/studies/{sid}/designs").json()
    k = 3
    key = d["columns"]["key"][k]
    f = client.get(f"/v1/studies/{sid}/designs/{key}/files").json()
    assert f["design"] == {v: d["columns"]["design"][v][k] for v in d["variables"]}
    pos = f["controller"]["nmpc"]["weights"]["output"]["position"]
    assert pos[0] == f["design"]["x"] and pos[1] == f["design"]["y"]  # the study's paths, set
    base = json.loads((REPO / "jobs" / "paper" / "controller.json").read_text())
    assert pos[2] == base["nmpc"]["weights"]["output"]["position"][2]
    one = client.get(f"/v1/studies/{sid}/designs/{key}/files?part=controller")
    assert one.json() == f["controller"] and "attachment" in one.headers["content-disposition"]
    assert client.get(f"/v1/studies/{sid}/designs/0123456789abcdef/files").status_code == 404
    assert client.get(f"/v1/studies/{sid}/designs/not-a-key/files").status_code == 422


def test_an_analytic_study_has_no_flight(client):
    sid = _done_study(client, study("analytic"))
    key = client.get(f"/v1/studies/{sid}/designs").json()["columns"]["key"][0]
    r = client.post(f"/v1/studies/{sid}/designs/{key}/flight")
    assert r.status_code == 409 and "analytic" in r.json()["detail"]


def test_a_flight_is_flown_by_a_worker_and_cached(client):
    """The request queues a job; the handler does not fly it (202 until a worker has); the worker's flight
    has the metrics of the stored evaluation of the same design and seed (the study's own evaluator flew
    that one), and asking again returns the stored result."""
    from vtvl.study.executors import InlineExecutor
    from vtvl.worker import Worker
    import os
    sid = _done_study(client, TINY_FLOWN)
    d = client.get(f"/v1/studies/{sid}/designs").json()
    assert d["flown"] is True and d["count"] >= 1
    key = d["columns"]["key"][0]
    url = f"/v1/studies/{sid}/designs/{key}/flight"
    r = client.post(url, params={"seed": 1})
    assert r.status_code == 202 and r.json()["state"] == "pending" and r.json()["result"] is None
    assert client.post(url, params={"seed": 1, "wait_s": 0.3}).status_code == 202  # nobody flies it here
    assert client.post(url, params={"seed": 7}).status_code == 422
    store = client.app.state.store
    w = Worker(store, InlineExecutor(), out=open(os.devnull, "w"))
    assert w.fly_one() is True and w.fly_one() is False
    r = client.post(url, params={"seed": 1})
    assert r.status_code == 200, r.text
    job = r.json()
    assert job["state"] == "complete" and job["seed"] == 1
    res = job["result"]
    design = {v: d["columns"]["design"][v][0] for v in d["variables"]}
    stored = [e for e in store.evaluations(sid) if e["design"] == design and e["seed"] == 1]
    assert len(stored) == 1
    for m in ("rms_position_error_m", "fuel_used_kg", "landing_error_xy_m"):
        assert res["metrics"][m] == stored[0]["metrics"][m], m  # deterministic: the same flight
    cols = res["columns"]
    assert len(cols["time_s"]) == res["rows"] <= 1500 and cols["time_s"][0] == 0.0
    assert abs(cols["time_s"][-1] - 4.0) < 0.01
    assert set(cols) >= {"pos_e_m", "ref_u_m", "omega_x_deg_s", "gimbal_y_deg", "thrust_N"}
    assert client.post(url, params={"seed": 1}).json() == job  # cached
    assert store.count_flight_jobs(sid) == 1


def test_the_flight_budget_of_a_study_is_bounded(make_client):
    c = make_client(max_flights_per_study=1)
    sid = _done_study(c, TINY_FLOWN)
    keys = c.get(f"/v1/studies/{sid}/designs").json()["columns"]["key"]
    assert c.post(f"/v1/studies/{sid}/designs/{keys[0]}/flight").status_code == 202
    r = c.post(f"/v1/studies/{sid}/designs/{keys[0]}/flight", params={"seed": 1})
    assert r.status_code == 429 and "1 flights" in r.json()["detail"]
    assert c.post(f"/v1/studies/{sid}/designs/{keys[0]}/flight").status_code == 202  # the one asked for


def test_ui_serves_the_page_and_plotly_from_the_installed_package(client):
    import plotly
    from pathlib import Path
    page = client.get("/ui")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    assert "default-src 'self'" in page.headers["content-security-policy"]
    js = client.get("/ui/static/plotly.min.js")
    bundled = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    assert js.status_code == 200 and js.content == bundled.read_bytes()
    ui = REPO / "vtvl" / "service" / "ui"
    for f in sorted(ui.iterdir()):
        text = f.read_text()
        assert not re.search(r"https?://", text.replace("http://www.w3.org", "")), f"{f.name} names a host"
        if f.suffix != ".html":
            assert client.get(f"/ui/static/{f.name}").content == f.read_bytes()
    for bad in ("../main.py", ".hidden.js", "nope.js", "index.py"):
        assert client.get(f"/ui/static/{bad}").status_code == 404
    assert "/ui" not in json.dumps(client.get("/openapi.json").json()["paths"])
