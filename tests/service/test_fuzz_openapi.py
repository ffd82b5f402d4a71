"""Schemathesis against /openapi.json: at least 500 generated requests, never a 5xx.

The app runs on a temporary SQLite file holding a finished, a cancelled and a
pending study, so generated ids also reach real studies. Hypothesis drives
the generation; every response is checked (status < 500) and counted.
"""
import sys
import tempfile
from pathlib import Path

import schemathesis
from hypothesis import HealthCheck, settings

sys.path.insert(0, str(Path(__file__).resolve().parent))
from service_helpers import run_worker_inline, study  # noqa: E402

from vtvl.service.config import ServiceConfig  # noqa: E402
from vtvl.service.main import create_app  # noqa: E402
from vtvl.study.runner import create_study  # noqa: E402
from vtvl.study.store import Store  # noqa: E402

DB = str(Path(tempfile.mkdtemp(prefix="vtvl-fuzz-")) / "studies.db")
_store = Store(DB)
for name in ("finished", "cancelled", "pending"):
    sid, _ = create_study(_store, study(name))
    _store._conn().execute("UPDATE studies SET owner = 'local' WHERE study_id = ?", (sid,))
    if name == "finished":
        run_worker_inline(DB)
    elif name == "cancelled":
        _store.cancel_study(sid)

APP = create_app(ServiceConfig(db=DB, sse_max_stream_s=0.5, sse_poll_s=0.1, max_queued_per_token=1000,
                               report_trajectories=False))
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)
COUNT = {"requests": 0, "by_status": {}}


@schema.parametrize()
@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck), database=None)
def test_no_5xx(case):
    response = case.call()
    COUNT["requests"] += 1
    COUNT["by_status"][response.status_code] = COUNT["by_status"].get(response.status_code, 0) + 1
    assert response.status_code < 500, (case.method, case.path, response.status_code, response.text[:500])


def test_zz_enough_requests_were_generated():
    print(COUNT)
    assert COUNT["requests"] >= 500, COUNT
    assert any(400 <= s < 500 for s in COUNT["by_status"]) and any(s < 300 for s in COUNT["by_status"])
