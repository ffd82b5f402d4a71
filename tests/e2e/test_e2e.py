"""End to end, for real, inside a network namespace of its own.

The cases (netns_cases.py) start uvicorn, worker processes and lcm-logger
talking LCM multicast; this test runs them under ``unshare -n`` with only
the loopback interface up, multicast on it and 224.0.0.0/4 routed to it, so
no packet can reach any other address. (It needs root, which the test
machines have; the namespace is the only isolation used.)
"""
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SETUP = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo"


def test_end_to_end_cases_in_a_network_namespace():
    cmd = ["unshare", "-n", "sh", "-c", f'{SETUP} && exec "$0" -m pytest -q -p no:cacheprovider -rA "$1"',
           sys.executable, str(Path(__file__).with_name("netns_cases.py"))]
    r = subprocess.run(cmd, cwd=REPO, env={**os.environ, "VTVL_E2E_NETNS": "1"}, capture_output=True, text=True,
                       timeout=1200)
    sys.stdout.write(r.stdout[-20000:])
    sys.stderr.write(r.stderr[-5000:])
    assert r.returncode == 0, "end-to-end cases failed (output above)"
    tail = r.stdout.strip().splitlines()[-1]
    assert "passed" in tail and "failed" not in tail and "skipped" not in tail and "error" not in tail, tail
