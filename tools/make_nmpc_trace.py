#!/usr/bin/env python3
"""Make the fixed closed-loop trace of the `nmpc_trace` regression job.

    .venv/bin/python tools/make_nmpc_trace.py [--scenario I] [--duration 30] [--out jobs/regression/traces/scenario-I-30s.json]

The NMPC (SQP, the paper's controller, no wall-time cap) flies the vehicle
model (flat Earth, Dormand-Prince, a steady 1 m/s wind from the west that
the controller does not model) along the scenario's reference; each
controller step stores the state it was given, its previous command, the
time, the mass it believed in and the command it returned (see
`vtvl.regress.make_nmpc_trace`). The trace is committed: the regression job
replays it, so its iteration counts do not drift with the closed loop. Make
it again only when the trace format or the meaning of a step changes, and
update the job's baselines in the same commit (`vtvl regress JOB
--update-baseline --reason ...`).
"""
import argparse
import sys
from pathlib import Path

from vtvl.regress import JOBS_SUBDIR, make_nmpc_trace, repo_root


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="I")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--repo", default=None, help="the checkout (default: the one vtvl runs from)")
    ap.add_argument("--out", default=None, help="default: REPO/jobs/regression/traces/scenario-I-30s.json")
    args = ap.parse_args()
    repo = repo_root(args.repo)
    args.out = args.out or str(repo / JOBS_SUBDIR / "traces" / "scenario-I-30s.json")
    doc = make_nmpc_trace(Path(args.out), args.scenario, args.duration, repo=repo)
    print(f"{args.out}: {len(doc['steps']['t_s'])} controller steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
