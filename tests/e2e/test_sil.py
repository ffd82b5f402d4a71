"""Software in the loop for real: the plant and the flight software as two processes on LCM multicast,
inside a network namespace of its own (as test_e2e.py runs the service's cases: ``unshare -n``, only
loopback up, 224.0.0.0/4 routed to it). The cases are sil_cases.py.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from e2e_helpers import run_cases_in_netns  # noqa: E402


def test_sil_cases_in_a_network_namespace():
    run_cases_in_netns(Path(__file__).with_name("sil_cases.py"), "VTVL_SIL_NETNS", 1800, "software-in-the-loop cases")
