"""End-to-end cases run by test_e2e.py inside `unshare -n` (only loopback exists; LCM multicast on it).

Real uvicorn, real worker processes (`vtvl worker`), real LCM, real SQLite file; the
clients are plain HTTP over loopback.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from html.parser import HTMLParser
from pathlib import Path

import httpx
import pandas as pd
import pytest

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "service")]

from e2e_helpers import LCM_URL, PYTHON, REPO, Cluster, wait_for  # noqa: E402
from service_helpers import run_worker_inline, study  # noqa: E402

from vtvl.study.client import iter_events  # noqa: E402
from vtvl.study.store import Store  # noqa: E402

SLOW = {"VTVL_STUDY_ANALYTIC_SLEEP_S": "0.02"}


@pytest.fixture(scope="module", autouse=True)
def only_loopback():
    assert os.environ.get("VTVL_E2E_NETNS") == "1", "run through tests/e2e/test_e2e.py (unshare -n)"
    links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True, check=True).stdout.splitlines()
    assert len(links) == 1 and ": lo:" in links[0], links  # nothing but loopback in this namespace
    routes = subprocess.run(["ip", "route", "show", "table", "all"], capture_output=True, text=True).stdout
    assert "224.0.0.0/4 dev lo" in routes


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    yield c
    c.close()


def db_state(db: str, sid: int) -> dict:
    s = Store(db)
    c = s._conn()
    tasks = s.tasks(sid)
    n, distinct = c.execute("SELECT COUNT(*), COUNT(DISTINCT eval_key) FROM evaluations").fetchone()
    keys = {r[0] for r in c.execute("SELECT eval_key FROM evaluations")}
    front = sorted((t["task_key"], tuple(sorted(p["objectives"].items())))
                   for p in s.pareto_points(sid) for t in tasks if t["task_id"] == p["task_id"])
    out = {"tasks": tasks, "evaluations": n, "distinct": distinct, "keys": keys, "front": front,
           "events": [e["event_id"] for e in s.events(sid, 0, 100000)]}
    s.close()
    return out


def reference(tmp_path: Path, doc: dict) -> dict:
    """The same study, uninterrupted, in a database of its own (in this process)."""
    from vtvl.study.plan import create_study
    db = str(tmp_path / "reference.db")
    sid, _ = create_study(Store(db), doc)
    run_worker_inline(db)
    return db_state(db, sid)


class _Report(HTMLParser):
    def __init__(self):
        super().__init__()
        self.rows: set[int] = set()
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "tr" and "data-task-id" in a:
            self.rows.add(int(a["data-task-id"]))

    def handle_data(self, data):
        self.text.append(data)


def _logged_ids(log: Path, sid: int) -> set:
    """The event ids lcm-logger has written so far for the study (a record still being written is left out)."""
    import lcm
    from vtvl.progress_lcm import decode_event
    ids = set()
    if not log.exists():
        return ids
    try:
        for ev in lcm.EventLog(str(log), "r"):
            if ev.channel == f"VTVL_STUDY_{sid}":
                ids.add(decode_event(ev.data)["event_id"])
    except (IOError, ValueError):  # the file's last record may be incomplete while the logger runs
        pass
    return ids


def test_submit_follow_sse_download_csv_and_report(cluster, tmp_path):
    log = tmp_path / "progress.lcmlog"
    # a receive buffer of its own far above the default: on a loaded machine a burst of progress datagrams
    # (task_done, heldout, study_done together) overflowed the default and lcm-logger lost one
    logger_url = LCM_URL + ("&" if "?" in LCM_URL else "?") + "recv_buf_size=4194304"
    logger = subprocess.Popen(["lcm-logger", f"--lcm-url={logger_url}", "-c", "VTVL_STUDY_.*", "--flush-interval=20",
                               "-f", str(log)],
                              stdout=subprocess.DEVNULL, stderr=open(tmp_path / "lcm-logger.err", "w"))
    try:
        cluster.start_service()
        assert httpx.get(f"{cluster.url}/v1/health").json()["lcm_live"] is True
        r = httpx.post(f"{cluster.url}/v1/studies", json=study(divisions=3))
        assert r.status_code == 201
        sid = r.json()["id"]
        events = []
        reader = threading.Thread(target=lambda: events.extend(iter_events(cluster.url, sid)), daemon=True)
        reader.start()
        wait_for(lambda: httpx.get(f"{cluster.url}/v1/health").json()["sse_clients"] == 1,
                 what="the SSE client")  # subscribed before the workers start
        workers = [cluster.start_worker(f"w{i}", SLOW) for i in range(2)]
        reader.join(300)
        assert not reader.is_alive()
        # lcm-logger is a subscriber of its own: it may still be writing the last messages when the SSE stream
        # ends, so stop it only once every relayed event is in its file (a hang guard, not a measurement)
        relayed_ids = {e["id"] for e in events if isinstance(e["data"], dict) and e["data"].get("published_utime")}
        # lcm-logger flushes its file only when it writes a message after its flush interval: the study's
        # last event stays in its buffer while the channel is quiet. A message on a channel of its own (not
        # the study's; the service's relay counts it as foreign) makes it write the earlier ones out.
        import lcm
        nudge = lcm.LCM(LCM_URL)

        def written() -> bool:
            nudge.publish("VTVL_STUDY_FLUSH", b"")
            return relayed_ids <= _logged_ids(log, sid)
        try:
            wait_for(written, timeout_s=30, every_s=0.2,
                     what="lcm-logger to write every event the SSE stream relayed")
        except AssertionError:
            missing = sorted(relayed_ids - _logged_ids(log, sid))
            kinds = {e["id"]: e["event"] for e in events}
            raise AssertionError(f"lcm-logger's file lacks relayed events {[(i, kinds.get(i)) for i in missing]} "
                                 f"({log.stat().st_size if log.exists() else 0} bytes; lcm-logger said: "
                                 f"{(tmp_path / 'lcm-logger.err').read_text()[-500:]!r})") from None
    finally:
        logger.send_signal(2)
        logger.wait(10)

    ids = [e["id"] for e in events]
    assert ids == sorted(set(ids)), "SSE ids strictly increasing, none twice"
    st = db_state(cluster.db, sid)
    assert ids == st["events"], "every stored event reached the client, in order"
    assert events[-1]["event"] == "study_done" and events[-1]["data"]["state"] == "complete"
    relayed = [e for e in events if isinstance(e["data"], dict) and e["data"].get("published_utime")]
    assert relayed, "progress came live from the workers over LCM"
    assert {e["data"]["task_id"] for e in events if e["event"] == "task_done"} == {t["task_id"] for t in st["tasks"]}
    assert all(t["state"] == "complete" for t in st["tasks"])
    owners = {e["data"]["owner"] for e in events if e["event"] == "task_start"}
    assert owners <= {"w0", "w1"}

    # lcm-logger saw the same messages the workers published
    import lcm
    from vtvl.progress_lcm import decode_event
    logged = [decode_event(ev.data) for ev in lcm.EventLog(str(log), "r") if ev.channel == f"VTVL_STUDY_{sid}"]
    assert logged, "lcm-logger recorded the study's channel"
    logged_ids = {e["event_id"] for e in logged}
    assert {e["id"] for e in relayed} <= logged_ids <= set(st["events"])

    # the Pareto CSV and the report over HTTP
    csv = httpx.get(f"{cluster.url}/v1/studies/{sid}/pareto.csv")
    assert csv.status_code == 200
    import io
    df = pd.read_csv(io.StringIO(csv.text))
    points = json.loads(httpx.get(f"{cluster.url}/v1/studies/{sid}/pareto.json").text)["points"]
    assert sorted(df.task_id) == sorted(p["task_id"] for p in points) and len(points) >= 2
    out = tmp_path / "report.html"
    cli = subprocess.run([PYTHON, "-m", "vtvl.cli", "study", "report", str(sid), "-o", str(out), "--url",
                          cluster.url], cwd=REPO, capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    rep = _Report()
    rep.feed(out.read_text())
    assert rep.rows == {p["task_id"] for p in points}
    text = " ".join(rep.text)
    for p in points:
        assert f"task {p['task_id']}" in text
    status = subprocess.run([PYTHON, "-m", "vtvl.cli", "study", "status", str(sid), "--url", cluster.url],
                            cwd=REPO, capture_output=True, text=True)
    assert status.returncode == 0 and "complete" in status.stdout
    watch = subprocess.run([PYTHON, "-m", "vtvl.cli", "study", "watch", str(sid), "--url", cluster.url],
                           cwd=REPO, capture_output=True, text=True)
    assert watch.returncode == 0 and "4/4 tasks" in watch.stderr
    for w in workers:
        assert w.term() == 0


def test_kill9_workers_mid_study_and_right_after_a_claim(cluster, tmp_path):
    doc = study("kill-9", divisions=5)
    ref = reference(tmp_path, doc)
    cluster.start_service()
    sid = httpx.post(f"{cluster.url}/v1/studies", json=doc).json()["id"]

    # a worker that claims and is killed before its first heartbeat and before any evaluation
    early = cluster.start_worker("early", {**SLOW, "VTVL_WORKER_PAUSE_AFTER_CLAIM_S": "600"})
    wait_for(lambda: "claimed task" in early.text(), what="the early claim")
    early.kill9()
    s = Store(cluster.db)
    claimed = [t for t in s.tasks(sid) if t["lease_owner"] == "early"]
    assert len(claimed) == 1 and claimed[0]["state"] == "running" and claimed[0]["heartbeat_at"] is not None
    early_task = claimed[0]["task_id"]

    a = cluster.start_worker("a", SLOW)
    b = cluster.start_worker("b", SLOW)
    # kill -9 `a` mid-task: once it has stored evaluations of the task it holds
    def a_mid_task():
        held = [t for t in s.tasks(sid) if t["lease_owner"] == "a" and t["state"] == "running"]
        if not held:
            return None
        n = s._conn().execute("SELECT COUNT(*) FROM evaluations WHERE task_id = ?", (held[0]["task_id"],)).fetchone()[0]
        return held[0]["task_id"] if n >= 10 else None
    a_task = wait_for(a_mid_task, what="worker a mid-task")
    a.kill9()
    c = cluster.start_worker("c", SLOW)

    events = list(iter_events(cluster.url, sid))
    assert events[-1]["event"] == "study_done" and events[-1]["data"]["state"] == "complete"
    st = db_state(cluster.db, sid)
    assert all(t["state"] == "complete" for t in st["tasks"]), "no task stranded"
    by_id = {t["task_id"]: t for t in st["tasks"]}
    assert by_id[early_task]["attempts"] >= 2 and by_id[early_task]["lease_owner"] is None
    assert by_id[a_task]["attempts"] >= 2
    # nothing lost, nothing twice: the evaluations of an uninterrupted run, each once
    assert st["evaluations"] == st["distinct"] == ref["evaluations"]
    assert st["keys"] == ref["keys"]
    assert st["front"] == ref["front"], "the same Pareto set as the uninterrupted run"
    for w in (b, c):
        assert w.term() == 0


def test_restart_the_service_mid_study(cluster, tmp_path):
    doc = study("restart", divisions=5)
    cluster.start_service()
    sid = httpx.post(f"{cluster.url}/v1/studies", json=doc).json()["id"]
    got, reconnects = [], []
    reader = threading.Thread(target=lambda: got.extend(
        ev for ev in iter_events(cluster.url, sid, on_reconnect=reconnects.append)), daemon=True)
    workers = [cluster.start_worker(f"w{i}", SLOW) for i in range(2)]
    reader.start()
    s = Store(cluster.db)
    wait_for(lambda: sum(1 for e in s.events(sid, 0, 10000) if e["kind"] == "task_done") >= 1,
             what="a first task done")
    cluster.service.kill9()
    wait_for(lambda: reconnects, what="the client noticing")
    cluster.start_service()
    reader.join(300)
    assert not reader.is_alive()
    st = db_state(cluster.db, sid)
    ids = [e["id"] for e in got]
    assert ids == st["events"], "after the restart the client got exactly what it missed, once"
    assert got[-1]["event"] == "study_done" and all(t["state"] == "complete" for t in st["tasks"])
    assert httpx.get(f"{cluster.url}/v1/studies/{sid}").json()["state"] == "complete"
    for w in workers:
        assert w.term() == 0


def test_a_slow_client_whose_relay_queue_overflows_loses_no_event(cluster, tmp_path):
    """Issue 19, finding 2: 5,000 events published live on LCM while the client does not read; its relay
    queue (1,000) overflows and drops the live copies; the stream must still deliver all of them, in order."""
    from vtvl.progress_lcm import Publisher
    cluster.start_service(config={"sse_poll_s": 3600.0, "sse_keepalive_s": 3600.0})
    sid = httpx.post(f"{cluster.url}/v1/studies", json=study("slow-client")).json()["id"]
    got: list[dict] = []
    go = threading.Event()

    def slow_reader():
        from vtvl.study.client import parse_sse
        with httpx.stream("GET", f"{cluster.url}/v1/studies/{sid}/events",
                          timeout=httpx.Timeout(30.0, read=600.0)) as r:
            lines = r.iter_lines()
            next(lines)  # "retry: 1000": connected
            go.wait(600)  # then nothing read for a while: the server's send blocks, its queue fills
            for ev in parse_sse(lines):
                got.append(ev)
                if ev["event"] == "study_cancelled":
                    return

    reader = threading.Thread(target=slow_reader, daemon=True)
    reader.start()
    health = lambda: httpx.get(f"{cluster.url}/v1/health").json()  # noqa: E731
    wait_for(lambda: health()["sse_clients"] == 1, what="the SSE client")
    s = Store(cluster.db)
    pub = Publisher(LCM_URL, "burst")
    pad = "x" * 2000  # 10 MB in all: more than the sockets buffer
    for i in range(5000):
        data = {"n": i, "pad": pad}
        eid = s.add_event(sid, "progress", data)
        pub.publish({"event_id": eid, "study_id": sid, "task_id": None, "kind": "progress",
                     "data": {**data, "kind": "progress", "study_id": sid, "task_id": None}})
    wait_for(lambda: health()["sse_dropped"] > 0, timeout_s=120, what="the relay queue to overflow")
    assert httpx.post(f"{cluster.url}/v1/studies/{sid}/cancel").status_code == 200
    go.set()
    reader.join(600)
    assert not reader.is_alive()
    stored = [e["event_id"] for e in s.events(sid, 0, 100000)]
    ids = [e["id"] for e in got]
    assert ids == stored, f"received {len(ids)} of {len(stored)} events"
    assert [e["data"]["n"] for e in got if e["event"] == "progress"] == list(range(5000))


def test_restart_the_service_and_kill9_a_worker_of_a_cancelled_study(cluster, tmp_path):
    """Issue 19, finding 3, end to end: the service restarts and the only worker dies with a task leased;
    the study is cancelled meanwhile. The dead lease ends as cancelled (not `running` for ever, in the
    study and in /v1/health), and a follower of the events gets every stored event, ending with the cancel."""
    cluster.start_service()
    sid = httpx.post(f"{cluster.url}/v1/studies", json=study("cancel-restart", divisions=3)).json()["id"]
    got, reconnects = [], []
    reader = threading.Thread(target=lambda: got.extend(
        iter_events(cluster.url, sid, on_reconnect=reconnects.append)), daemon=True)
    reader.start()
    s = Store(cluster.db)
    w = cluster.start_worker("doomed", SLOW)
    wait_for(lambda: any(t["state"] == "running" for t in s.tasks(sid)) and s.count_evaluations(sid) >= 5,
             what="a task under way")
    cluster.service.kill9()
    w.kill9()
    wait_for(lambda: reconnects, what="the client noticing")
    cluster.start_service()
    assert httpx.post(f"{cluster.url}/v1/studies/{sid}/cancel").status_code == 200
    assert any(t["state"] == "running" for t in s.tasks(sid)), "the dead worker's lease is still held"
    survivor = cluster.start_worker("survivor", SLOW)
    wait_for(lambda: all(t["state"] != "running" for t in s.tasks(sid)), timeout_s=120, what="the dead lease to end")
    reader.join(120)
    assert not reader.is_alive()
    st = db_state(cluster.db, sid)
    assert [e["id"] for e in got] == st["events"][:len(got)] and got[-1]["event"] == "study_cancelled"
    assert all(t["state"] in ("complete", "failed") for t in st["tasks"])
    assert [t["error"] for t in st["tasks"] if t["state"] == "failed"] and all(
        t["error"] == "cancelled" for t in st["tasks"] if t["state"] == "failed")
    assert s.events(sid, 0, 1000, kinds=("task_cancelled",)), "the dead lease's end is an event"
    assert httpx.get(f"{cluster.url}/v1/studies/{sid}").json()["tasks"]["running"] == 0
    assert httpx.get(f"{cluster.url}/v1/health").json()["tasks"]["running"] == 0
    assert "claimed task" not in survivor.text()
    assert survivor.term() == 0
