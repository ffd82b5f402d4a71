"""End to end, for real, inside a network namespace of its own.

The cases (netns_cases.py) start uvicorn, worker processes and lcm-logger
talking LCM multicast; this test runs them under ``unshare -n`` with only
the loopback interface up, multicast on it and 224.0.0.0/4 routed to it, so
no packet can reach any other address. (It needs root, which the test
machines have; the namespace is the only isolation used.)
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from e2e_helpers import run_cases_in_netns  # noqa: E402


def test_end_to_end_cases_in_a_network_namespace():
    run_cases_in_netns(Path(__file__).with_name("netns_cases.py"), "VTVL_E2E_NETNS", 1200, "end-to-end cases")
