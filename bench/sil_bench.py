"""Software in the loop on the wall clock, for `make bench` (vtvl/bench.py, part `sil`).

A real-time flight of scenario II (`vtvl plant --realtime` against `vtvl fsw`, the NMPC's wall-time cap
on) inside `unshare -n` (multicast kept in a namespace, as the service's LCM bench): the command latency
(the control instant's sensors published -> its command received by the plant) p50 / p99 and the deadline
misses. Prints one line `SIL_RESULT <json>`; {"skipped": why} where `unshare -n` is not available.

    python bench/sil_bench.py [--duration S]
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

RESULT = "SIL_RESULT "
URL = "udpm://239.255.76.67:7691?ttl=0"
SETUP = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo"


def bench_sil(duration_s: float) -> dict:
    if os.environ.get("VTVL_BENCH_NETNS") != "1":
        if shutil.which("unshare") is None:
            return {"skipped": "`unshare` is not installed (util-linux), so multicast cannot be kept in a namespace"}
        if os.geteuid() != 0:
            return {"skipped": "needs root for `unshare -n`, so that multicast stays in a namespace"}
        r = subprocess.run(["unshare", "-n", "sh", "-c", f'{SETUP} && exec "$0" "$1" --duration "$2"',
                            sys.executable, __file__, str(duration_s)], env={**os.environ, "VTVL_BENCH_NETNS": "1"},
                           check=False, capture_output=True, text=True)
        for line in r.stdout.splitlines():
            if line.startswith(RESULT):
                return json.loads(line[len(RESULT):])
        return {"skipped": f"`unshare -n` run failed (exit {r.returncode}): "
                           f"{(r.stderr.strip().splitlines() or ['?'])[-1]}"}
    from vtvl.files import default_path, read_json_source
    _, _, doc = read_json_source(default_path("scenario"), "scenario")
    doc = copy.deepcopy(doc)
    doc["duration_s"] = float(duration_s)
    with tempfile.TemporaryDirectory() as d:
        sfile = Path(d) / "scenario.json"
        sfile.write_text(json.dumps(doc))
        out = Path(d) / "result.json"
        base = [sys.executable, "-m", "vtvl.cli"]
        common = ["--lcm", URL, "--scenario", "II", "--scenario-file", str(sfile)]
        fsw = subprocess.Popen(base + ["fsw", *common, "--max-solve-time", "0.05"], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
        try:
            p = subprocess.run(base + ["plant", *common, "--seed", "1", "--realtime", "--out", str(out)],
                               capture_output=True, text=True, timeout=duration_s * 5 + 120)
        finally:
            try:
                fsw.wait(30)
            except subprocess.TimeoutExpired:
                fsw.kill()
                fsw.wait()
        if p.returncode != 0:
            return {"skipped": f"the SIL flight failed (exit {p.returncode}): {p.stderr.strip()[-200:]}"}
        r = json.loads(out.read_text())
        return {**r["timing_summary"], "stable": r["metrics"]["stable"], "duration_s": duration_s}


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    a = ap.parse_args()
    print(RESULT + json.dumps(bench_sil(a.duration)))
