"""Real processes for the end-to-end tests: the service under uvicorn, workers, lcm-logger."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PYTHON = sys.executable
LCM_URL = "udpm://239.255.76.67:7667?ttl=0"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate, timeout_s: float = 60.0, every_s: float = 0.05, what: str = "condition"):
    """Poll until predicate() is truthy; the limit is a hang guard, not a measurement."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        v = predicate()
        if v:
            return v
        time.sleep(every_s)
    raise AssertionError(f"timed out waiting for {what}")


class Proc:
    def __init__(self, name: str, args: list[str], run_dir: Path, env: dict | None = None):
        self.name = name
        self.log_path = run_dir / f"{name}.log"
        self.log = open(self.log_path, "wb")
        self.p = subprocess.Popen(args, cwd=REPO, stdout=self.log, stderr=subprocess.STDOUT,
                                  env={**os.environ, **(env or {})})

    @property
    def pid(self) -> int:
        return self.p.pid

    def text(self) -> str:
        self.log.flush()
        return self.log_path.read_text(errors="replace")

    def kill9(self) -> None:
        os.kill(self.p.pid, signal.SIGKILL)
        self.p.wait(10)

    def term(self, timeout_s: float = 30.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
        return self.p.wait(timeout_s)

    def close(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait(10)
        self.log.close()


def _toml(v) -> str:
    import json
    return json.dumps(v)  # numbers, strings, booleans and lists of them read the same in TOML


class Cluster:
    """A service and its workers on one database, all on loopback; everything stopped at the end."""

    def __init__(self, run_dir: Path, lcm_url: str | None = LCM_URL):
        self.dir = run_dir
        self.db = str(run_dir / "studies.db")
        self.lcm_url = lcm_url
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.procs: list[Proc] = []
        self.service: Proc | None = None
        self.n = 0

    def start_service(self, config: dict | None = None, tokens: list | None = None) -> Proc:
        """uvicorn on this cluster's database; `config` ([service] settings) and `tokens` go to a TOML file."""
        self.n += 1
        args = [PYTHON, "-m", "vtvl.cli", "serve", "--db", self.db, "--port", str(self.port), "--log-level", "warning"]
        if config or tokens:
            path = self.dir / f"service-{self.n}.toml"
            lines = ["[service]"] + [f"{k} = {_toml(v)}" for k, v in (config or {}).items()]
            for t in tokens or []:
                lines += ["", "[[tokens]]"] + [f"{k} = {_toml(v)}" for k, v in t.items()]
            path.write_text("\n".join(lines) + "\n")
            args += ["--config", str(path)]
        if self.lcm_url:
            args += ["--lcm", self.lcm_url]
        self.service = Proc(f"service-{self.n}", args, self.dir)
        self.procs.append(self.service)
        import httpx

        def up():
            if self.service.p.poll() is not None:
                raise AssertionError(f"service exited: {self.service.text()}")
            try:
                return httpx.get(f"{self.url}/v1/health", timeout=1).json().get("status") == "ok"
            except httpx.TransportError:
                return False
        wait_for(up, what="the service's health")
        return self.service

    def start_worker(self, name: str, env: dict | None = None, lease_s: float = 2.0, extra=()) -> Proc:
        args = [PYTHON, "-m", "vtvl.cli", "worker", "--db", self.db, "--inline", "--lease", str(lease_s),
                "--heartbeat", "0.3", "--poll", "0.1", "--name", name, "--max-attempts", "5", *extra]
        if self.lcm_url:
            args += ["--lcm", self.lcm_url]
        w = Proc(name, args, self.dir, env)
        self.procs.append(w)
        return w

    def close(self) -> None:
        for p in reversed(self.procs):
            try:
                if p.p.poll() is None:
                    p.term(10)
            except subprocess.TimeoutExpired:
                pass
            p.close()


NETNS_SETUP = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo"


def run_cases_in_netns(cases_file: Path, marker_env: str, timeout_s: float, what: str) -> None:
    """Run a pytest file of cases under ``unshare -n`` (loopback up, multicast on it, 224.0.0.0/4 routed to it:
    no packet can reach another address); `marker_env`=1 tells the inner run it is inside. Asserts that every
    case passed (none failed, skipped or errored); the inner output is echoed."""
    cmd = ["unshare", "-n", "sh", "-c", f'{NETNS_SETUP} && exec "$0" -m pytest -q -p no:cacheprovider -rA "$1"',
           sys.executable, str(cases_file)]
    r = subprocess.run(cmd, cwd=REPO, env={**os.environ, marker_env: "1"}, capture_output=True, text=True,
                       timeout=timeout_s)
    sys.stdout.write(r.stdout[-20000:])
    sys.stderr.write(r.stderr[-5000:])
    assert r.returncode == 0, f"{what} failed (output above)"
    tail = r.stdout.strip().splitlines()[-1]
    assert "passed" in tail and "failed" not in tail and "skipped" not in tail and "error" not in tail, tail
