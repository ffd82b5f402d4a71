import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from service_helpers import study  # noqa: E402

TOKENS = [
    {"name": "alice", "scope": "submit", "token": "alice-token-0123456789"},
    {"name": "bob", "scope": "submit", "token": "bob-token-0123456789ab"},
    {"name": "reader", "scope": "read", "token": "reader-token-012345678"},
    {"name": "ops", "scope": "admin", "token_sha256": __import__("hashlib").sha256(b"ops-token-0123456789abc").hexdigest()},
]
ALICE = {"Authorization": "Bearer alice-token-0123456789"}
BOB = {"Authorization": "Bearer bob-token-0123456789ab"}
READER = {"Authorization": "Bearer reader-token-012345678"}
OPS = {"Authorization": "Bearer ops-token-0123456789abc"}


@pytest.fixture
def make_client(tmp_path):
    """make_client(**config) -> a TestClient on a fresh app over a temporary SQLite file."""
    from fastapi.testclient import TestClient
    from vtvl.service.config import ServiceConfig
    from vtvl.service.main import create_app
    clients = []

    def make(**cfg):
        cfg.setdefault("db", str(tmp_path / "studies.db"))
        app = create_app(ServiceConfig.model_validate(cfg))
        c = TestClient(app)
        c.__enter__()
        clients.append(c)
        return c

    yield make
    for c in clients:
        c.__exit__(None, None, None)


@pytest.fixture
def client(make_client):
    """Local single-user mode."""
    return make_client()


@pytest.fixture
def auth_client(make_client):
    return make_client(tokens=TOKENS)


@pytest.fixture
def doc():
    return study()
