"""The study store: migrations, encoding, task state transitions, Pareto set and hypervolume."""
import itertools
import math
import random
import sqlite3
import threading
import time

import pytest

from vtvl.study.pareto import dominates, hypervolume, non_dominated
from vtvl.study.store import Store, decode, encode, migrations


def make_store(tmp_path, n_tasks=3):
    store = Store(tmp_path / "s.db")
    spec = {"objectives": [{"metric": "a"}, {"metric": "b"}]}
    sid = store.create_study("s", "hash-1", spec, "test", [(f"t{i}", {"i": i}) for i in range(n_tasks)])
    return store, sid


def test_migrations_and_wal(tmp_path):
    store = Store(tmp_path / "s.db")
    assert store.schema_version == max(n for n, _ in migrations()) >= 1
    conn = sqlite3.connect(tmp_path / "s.db")
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    assert {"studies", "tasks", "evaluations", "pareto_points"} <= tables
    cols = {r[1] for r in conn.execute("PRAGMA table_info(tasks)")}
    assert {"state", "attempts", "lease_owner", "lease_expires_at", "heartbeat_at"} <= cols
    Store(tmp_path / "s.db")  # re-opening migrates nothing


def test_non_finite_values_round_trip():
    value = {"a": math.inf, "b": [-math.inf, 1.5, 0.1 + 0.2], "c": math.nan, "d": None, "e": True}
    text = encode(value)
    assert "Infinity" not in text and "NaN" not in text
    back = decode(text)
    assert back["a"] == math.inf and back["b"][0] == -math.inf and math.isnan(back["c"])
    assert back["b"][2] == 0.1 + 0.2 and back["d"] is None and back["e"] is True


def test_create_study_is_idempotent(tmp_path):
    store, sid = make_store(tmp_path)
    again = store.create_study("s", "hash-1", {"objectives": []}, "test", [("other", {})])
    assert again == sid and len(store.tasks(sid)) == 3


def test_task_state_transitions_and_leases(tmp_path):
    store, sid = make_store(tmp_path)
    a = store.claim_task("w1", lease_s=60, study_id=sid)
    b = store.claim_task("w2", lease_s=0.05, study_id=sid)
    assert a["task_key"] == "t0" and b["task_key"] == "t1"
    assert a["state"] == "running" and a["attempts"] == 1 and a["lease_owner"] == "w1"
    assert store.get_study(sid)["state"] == "running"
    assert store.heartbeat(a["task_id"], "w1", 60) and not store.heartbeat(a["task_id"], "w2", 60)
    # w2's lease expires: the task is claimable again, and w2 can no longer complete it
    time.sleep(0.1)
    c = store.claim_task("w3", lease_s=60, study_id=sid)
    assert c["task_id"] == b["task_id"] and c["attempts"] == 2
    assert not store.complete_task(b["task_id"], "w2", {"x": 1})
    assert store.complete_task(b["task_id"], "w3", {"x": 3})
    assert store.get_task(b["task_id"])["result"] == {"x": 3}
    # failure with retry goes back to pending; without, to failed
    assert store.fail_task(a["task_id"], "w1", "boom", retry=True)
    assert store.get_task(a["task_id"])["state"] == "pending"
    a2 = store.claim_task("w1", task_id=a["task_id"])
    assert a2["attempts"] == 2
    assert store.fail_task(a2["task_id"], "w1", "boom", retry=False)
    assert store.get_task(a["task_id"])["state"] == "failed"
    last = store.claim_task("w1", study_id=sid)
    assert store.complete_task(last["task_id"], "w1", {})
    assert store.claim_task("w1", study_id=sid) is None
    assert store.get_study(sid)["state"] == "failed"  # one task failed for good


def test_concurrent_claims_hand_out_each_task_once(tmp_path):
    store, sid = make_store(tmp_path, n_tasks=40)
    got, lock = [], threading.Lock()

    def worker(name):
        s = Store(tmp_path / "s.db")
        while True:
            t = s.claim_task(name, study_id=sid)
            if t is None:
                return
            with lock:
                got.append(t["task_id"])

    threads = [threading.Thread(target=worker, args=(f"w{i}",)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(got) == [t["task_id"] for t in store.tasks(sid)]


def test_evaluations_are_written_once(tmp_path):
    store, sid = make_store(tmp_path)
    kw = dict(study_id=sid, task_id=None, design={"x": 1.0}, seed=0, code_version="c", status="ok",
              metrics={"f": math.inf}, error=None, wall_time_s=0.1, worker="w")
    assert store.put_evaluation("k1", **kw)
    assert not store.put_evaluation("k1", **{**kw, "metrics": {"f": 2.0}})
    assert store.get_evaluations(["k1", "k2"])["k1"]["metrics"]["f"] == math.inf
    assert store.count_evaluations(sid) == 1


def test_pareto_points_keep_the_non_dominated_set(tmp_path):
    store, sid = make_store(tmp_path, n_tasks=4)
    pts = [(1.0, 4.0), (2.0, 2.0), (3.0, 3.0), (4.0, 1.0)]
    for t, (a, b) in zip(store.tasks(sid), pts):
        store.add_pareto_point(sid, t["task_id"], {"x": a}, {"a": a, "b": b}, {}, {}, True)
    front = store.pareto_points(sid)
    assert [(p["objectives"]["a"], p["objectives"]["b"]) for p in front] == [(1, 4), (2, 2), (4, 1)]
    hv, ref = store.hypervolume(sid, [5.0, 5.0])
    assert hv == pytest.approx(4 * 1 + 3 * 2 + 1 * 1)  # staircase area
    # an infeasible point never enters the front
    t = store.tasks(sid)[2]
    store.add_pareto_point(sid, t["task_id"], {}, {"a": 0.0, "b": 0.0}, {}, {}, False)
    assert len(store.pareto_points(sid)) == 3


def _hv_by_grid(points, ref, n=60):
    """Independent check: count grid cells dominated by some point."""
    lows = [min(p[k] for p in points) for k in range(3)]
    steps = [(ref[k] - lows[k]) / n for k in range(3)]
    count = 0
    for idx in itertools.product(range(n), repeat=3):
        c = [lows[k] + (idx[k] + 0.5) * steps[k] for k in range(3)]
        if any(all(p[k] <= c[k] for k in range(3)) for p in points):
            count += 1
    return count * steps[0] * steps[1] * steps[2]


def test_hypervolume_exact_in_2d_and_3d():
    assert hypervolume([(0.0, 0.0)], (1.0, 2.0)) == 2.0
    assert hypervolume([(0.5, 0.5, 0.5)], (1, 1, 1)) == pytest.approx(0.125)
    # two boxes overlapping: inclusion-exclusion
    a, b = (0.0, 0.5, 0.5), (0.5, 0.0, 0.0)
    exact = 1 * 0.5 * 0.5 + 0.5 * 1 * 1 - 0.5 * 0.5 * 0.5
    assert hypervolume([a, b], (1, 1, 1)) == pytest.approx(exact)
    rng = random.Random(3)
    pts = [tuple(rng.random() for _ in range(3)) for _ in range(8)]
    front = [pts[i] for i in non_dominated(pts)]
    assert hypervolume(front, (1.1, 1.1, 1.1)) == pytest.approx(hypervolume(pts, (1.1, 1.1, 1.1)))
    assert hypervolume(pts, (1.1, 1.1, 1.1)) == pytest.approx(_hv_by_grid(pts, (1.1, 1.1, 1.1)), rel=0.03)
    for p in front:
        assert not any(dominates(q, p) for q in pts)


def test_a_store_of_version_3_migrates_to_held_out_columns(tmp_path):
    """A store file written before issue 17 (migrations 001-003 only, a Pareto point in it) opens at the newest
    version; its point reads back with no held-out or convergence record, and its tables and CLI say so."""
    import sqlite3

    from study_helpers import rosenbrock
    from vtvl.study.model import load_study
    from vtvl.study.plan import code_version, plan_tasks
    from vtvl.study.store import _statements
    path = tmp_path / "old.db"
    conn = sqlite3.connect(path, isolation_level=None)
    for n, p in migrations():
        if n <= 3:
            for stmt in _statements(p.read_text()):
                conn.execute(stmt)
            conn.execute(f"PRAGMA user_version = {n}")
    rs = load_study(rosenbrock())
    conn.execute("INSERT INTO studies (name, study_hash, spec_json, code_version, created_at, updated_at) "
                 "VALUES (?, ?, ?, ?, 0, 0)", (rs.name, rs.hash, encode(rs.resolved_doc), code_version()))
    key, spec = plan_tasks(rs)[0]
    conn.execute("INSERT INTO tasks (study_id, task_key, spec_json, created_at, state) VALUES (1, ?, ?, 0, "
                 "'complete')", (key, encode(spec)))
    conn.execute("INSERT INTO pareto_points (study_id, task_id, design_json, objectives_json, constraints_json, "
                 "reported_json, feasible, created_at) VALUES (1, 1, ?, ?, '{}', '{}', 1, 0)",
                 (encode({"x": 0.5, "y": 0.2}), encode({"f": 1.25})))
    conn.close()
    store = Store(path)
    assert store.schema_version == max(n for n, _ in migrations()) >= 4
    (p,) = store.pareto_points(1)
    assert p["heldout"] is None and p["convergence"] is None and p["objectives"] == {"f": 1.25}
    from vtvl.study.tables import pareto_frame
    row = pareto_frame(store, 1).iloc[0]
    assert row["train_f"] == 1.25 and math.isnan(row["heldout_f"]) and row["convergence"].startswith("unknown")
    from vtvl.study.export import ExportRefused, export_design
    with pytest.raises(ExportRefused, match="no held-out validation"):
        export_design(store, 1, controller_file=tmp_path / "c.json")
