"""Software in the loop for real: the plant and the flight software as two processes on LCM multicast,
inside a network namespace of its own (as test_e2e.py runs the service's cases: ``unshare -n``, only
loopback up, 224.0.0.0/4 routed to it). The cases are sil_cases.py.
"""
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SETUP = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo"


def test_sil_cases_in_a_network_namespace():
    cmd = ["unshare", "-n", "sh", "-c", f'{SETUP} && exec "$0" -m pytest -q -p no:cacheprovider -rA "$1"',
           sys.executable, str(Path(__file__).with_name("sil_cases.py"))]
    r = subprocess.run(cmd, cwd=REPO, env={**os.environ, "VTVL_SIL_NETNS": "1"}, capture_output=True, text=True,
                       timeout=1800)
    sys.stdout.write(r.stdout[-20000:])
    sys.stderr.write(r.stderr[-5000:])
    assert r.returncode == 0, "software-in-the-loop cases failed (output above)"
    tail = r.stdout.strip().splitlines()[-1]
    assert "passed" in tail and "failed" not in tail and "skipped" not in tail and "error" not in tail, tail
