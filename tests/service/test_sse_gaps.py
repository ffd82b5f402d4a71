"""Issue 19, finding 2: an SSE stream loses no stored event after a burst.

The gap fill used to read one page of 500 stored events and then jump to the
live event's id. Here a real uvicorn server (no LCM, the store's poll timer
set far beyond the test) holds a follow stream open; 5,000 events land in the
store at once and then the cancel wakes the stream with its live event: the
client must receive every one of the 5,001, in order. (The slow client whose
relay queue overflows is the LCM case in tests/e2e/netns_cases.py.)
"""
from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import httpx

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "e2e")]

from e2e_helpers import Cluster, wait_for  # noqa: E402
from service_helpers import study  # noqa: E402

from vtvl.study.client import iter_events  # noqa: E402
from vtvl.study.plan import create_study  # noqa: E402
from vtvl.study.store import Store  # noqa: E402

BURST = 5000


def test_a_burst_of_5000_stored_events_reaches_a_live_stream_whole(tmp_path):
    c = Cluster(tmp_path, lcm_url=None)
    store = Store(c.db)
    sid, _ = create_study(store, study("burst"))
    store._conn().execute("UPDATE studies SET owner = 'local'")
    events: list[dict] = []
    try:
        c.start_service(config={"sse_poll_s": 3600.0, "sse_keepalive_s": 3600.0})
        reader = threading.Thread(target=lambda: events.extend(iter_events(c.url, sid)), daemon=True)
        reader.start()
        wait_for(lambda: httpx.get(f"{c.url}/v1/health").json()["sse_clients"] == 1, what="the SSE client")
        time.sleep(0.5)  # let the stream finish its first catch-up and wait on its relay queue
        with store.transaction() as conn:  # the burst: one commit, no live copy of any of it
            for i in range(BURST):
                store._event(conn, sid, None, "progress", {"n": i})
        assert httpx.post(f"{c.url}/v1/studies/{sid}/cancel").status_code == 200  # the live event
        reader.join(120)
        assert not reader.is_alive(), "the stream ends with the study's terminal event"
    finally:
        c.close()
    ids = [e["id"] for e in events]
    stored = [e["event_id"] for e in store.events(sid, 0, 100000)]
    assert len(stored) == BURST + 1
    assert ids == stored, f"received {len(ids)} of {len(stored)} events"
    assert [e["data"]["n"] for e in events[:-1]] == list(range(BURST))
    assert events[-1]["event"] == "study_cancelled"
