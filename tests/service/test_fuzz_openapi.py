"""Schemathesis against /openapi.json, with and without a token: never a 5xx.

Two apps on temporary SQLite files, each holding a finished, a cancelled and
a pending study, so generated ids also reach real studies: one in local
single-user mode, one with tokens (every generated request is sent twice,
once without a token and once with a valid one). The request body of
``POST /v1/studies`` is the study JSON Schema, so generated studies reach
the loaders, not only the first type check. Every response is checked
(status < 500) and counted.

``make test`` runs a representative part (15 examples an operation and mode,
about 1,500 requests); ``VTVL_TEST_FULL=1`` (``make test-full``) 160, over
2,000 requests in each of the with-token and without-token modes.
"""
import os
import sys
import tempfile
from pathlib import Path

import schemathesis
from hypothesis import HealthCheck, settings

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conftest import TOKENS  # noqa: E402
from service_helpers import run_worker_inline, study  # noqa: E402

from vtvl.service.config import ServiceConfig  # noqa: E402
from vtvl.service.main import create_app  # noqa: E402
from vtvl.study.plan import create_study  # noqa: E402
from vtvl.study.store import Store  # noqa: E402

FULL = os.environ.get("VTVL_TEST_FULL") == "1"
EXAMPLES = 160 if FULL else 15
MIN_REQUESTS = {"without_token": 2000 if FULL else 300, "with_token": 2000 if FULL else 300}
ALICE = {"Authorization": f"Bearer {TOKENS[0]['token']}"}


def _app(owner: str, tokens: list):
    db = str(Path(tempfile.mkdtemp(prefix="vtvl-fuzz-")) / "studies.db")
    store = Store(db)
    for name in ("finished", "cancelled", "pending"):
        sid, _ = create_study(store, study(name))
        store._conn().execute("UPDATE studies SET owner = ? WHERE study_id = ?", (owner, sid))
        if name == "finished":
            run_worker_inline(db)
        elif name == "cancelled":
            store.cancel_study(sid)
    return create_app(ServiceConfig(db=db, sse_max_stream_s=0.5, sse_poll_s=0.1, max_queued_per_token=100000,
                                    max_flight_seconds_per_token=1e15, report_trajectories=False, tokens=tokens))


LOCAL = _app("local", [])
TOKEN = _app("alice", TOKENS)
local_schema = schemathesis.openapi.from_asgi("/openapi.json", LOCAL)
token_schema = schemathesis.openapi.from_asgi("/openapi.json", TOKEN)
COUNT = {"without_token": 0, "with_token": 0, "by_status": {}}
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), database=None)


def _check(case, response, mode: str) -> None:
    COUNT[mode] += 1
    COUNT["by_status"][response.status_code] = COUNT["by_status"].get(response.status_code, 0) + 1
    assert response.status_code < 500, (mode, case.method, case.path, response.status_code, response.text[:500])


@local_schema.parametrize()
@FUZZ
def test_no_5xx_in_local_mode(case):
    _check(case, case.call(), "without_token")


@token_schema.parametrize()
@FUZZ
def test_no_5xx_with_and_without_a_token(case):
    headers = dict(case.headers or {})
    headers.pop("Authorization", None)
    case.headers = headers
    _check(case, case.call(), "without_token")
    _check(case, case.call(headers=ALICE), "with_token")


def test_zz_enough_requests_were_generated():
    print(COUNT)
    for mode, n in MIN_REQUESTS.items():
        assert COUNT[mode] >= n, COUNT
    assert any(400 <= s < 500 for s in COUNT["by_status"]) and any(s < 300 for s in COUNT["by_status"])
    assert COUNT["by_status"].get(401, 0) > 0, "the token mode refused the requests without one"
