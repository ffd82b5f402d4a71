"""deploy/cluster.sh (the roles of deploy/multihost.md): bad invocations say what is missing; `check` fails on
an address with no scheduler and passes on a real loopback cluster the script started itself. (The roles
across hosts, with a host lost mid-study: tests/e2e/test_multihost.py, make test-full.)"""
import os
import socket
import subprocess
import time

import pytest

from study_helpers import PYTHON, REPO

pytest.importorskip("dask.distributed")

CLUSTER = str(REPO / "deploy" / "cluster.sh")
ENV = {**os.environ, "VTVL_PYTHON": PYTHON}


def cluster_sh(*args, timeout=120):
    return subprocess.run(["bash", CLUSTER, *args], cwd=REPO, env=ENV, capture_output=True, text=True,
                          timeout=timeout)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("args, message", [
    ([], "ROLE [options]"),
    (["scheduler"], "scheduler: --host is required"),
    (["dask-worker", "--host", "127.0.0.1"], "dask-worker: --scheduler is required"),
    (["vtvl-worker", "--scheduler", "tcp://127.0.0.1:1"], "vtvl-worker: --db is required"),
    (["scheduler", "--host", "127.0.0.1", "--bogus"], "unknown option --bogus"),
])
def test_bad_invocations_name_what_is_missing(args, message):
    r = cluster_sh(*args)
    assert r.returncode == 2 and message in r.stderr, r.stderr


def test_check_fails_on_an_address_without_a_scheduler():
    address = f"tcp://127.0.0.1:{free_port()}"
    r = cluster_sh("check", "--scheduler", address, "--timeout", "2")
    assert r.returncode != 0 and f"no scheduler with 1 worker(s) at {address}" in r.stderr, r.stderr


def test_check_passes_on_a_loopback_cluster_of_the_roles(tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        for name, args in (("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", str(port)]),
                           ("worker", ["dask-worker", "--scheduler", address, "--host", "127.0.0.1", "--procs", "1"])):
            procs.append(subprocess.Popen(["bash", CLUSTER, *args], cwd=REPO, env=ENV, stdout=subprocess.DEVNULL,
                                          stderr=open(tmp_path / f"{name}.log", "w")))
            time.sleep(0.5 if name == "scheduler" else 0)
        r = cluster_sh("check", "--scheduler", address, "--workers", "1", "--timeout", "90", timeout=180)
        logs = {p.name: p.read_text() for p in tmp_path.glob("*.log")}
        assert r.returncode == 0, (r.stdout, r.stderr, logs)
        from vtvl.study.plan import code_version
        assert f"1 Dask worker(s) at {address}, all on vtvl {code_version()}" in r.stdout
        assert all(p.poll() is None for p in procs)  # the roles run in the foreground, each its own process
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
