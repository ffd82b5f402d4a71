"""Software-in-the-loop cases, run by test_sil.py inside `unshare -n` (only loopback; LCM multicast on it).

Real processes: `vtvl plant` (the plant's side, core/sil/plant_link.cpp) and `vtvl fsw` (vtvl_fsw_lcm,
the C API's flight software), lcm-logger recording the flight. Each case has an LCM port of its own.
The independent references: the in-process closed loop (`_core.simulate_closed_loop`, the same seed) and
the discrepancy workflow's verdict on the recording.
"""
from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE)]

from e2e_helpers import PYTHON, REPO, Proc, wait_for  # noqa: E402

from vtvl import _core  # noqa: E402
from vtvl.files import default_path, read_json_source  # noqa: E402

FULL = os.environ.get("VTVL_TEST_FULL") == "1"


def url(port: int) -> str:
    return f"udpm://239.255.76.67:{port}?ttl=0"


@pytest.fixture(scope="module", autouse=True)
def only_loopback():
    assert os.environ.get("VTVL_SIL_NETNS") == "1", "run through tests/e2e/test_sil.py (unshare -n)"
    links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True, check=True).stdout.splitlines()
    assert len(links) == 1 and ": lo:" in links[0], links


def scenario_file(tmp: Path, duration_s: float, **changes) -> Path:
    _, _, doc = read_json_source(default_path("scenario"), "scenario")
    doc = copy.deepcopy(doc)
    doc["duration_s"] = float(duration_s)
    doc.update(changes)
    p = tmp / "scenario.json"
    p.write_text(json.dumps(doc))
    return p


def fsw(tmp: Path, port: int, scenario: str, sfile: Path, *extra: str, prefix: tuple = ()) -> Proc:
    return Proc(f"fsw-{port}", [*prefix, PYTHON, "-m", "vtvl.cli", "fsw", "--lcm", url(port), "--scenario", scenario,
                                "--scenario-file", str(sfile), *extra], tmp)


def plant(tmp: Path, port: int, scenario: str, sfile: Path, seed: int, *extra: str, prefix: tuple = ()) -> Proc:
    return Proc(f"plant-{port}", [*prefix, PYTHON, "-m", "vtvl.cli", "plant", "--lcm", url(port), "--scenario", scenario,
                                  "--scenario-file", str(sfile), "--seed", str(seed), "--out",
                                  str(tmp / "result.json"), *extra], tmp)


def finish(p: Proc, what: str, timeout_s: float = 900) -> int:
    try:
        return p.p.wait(timeout_s)  # a hang guard, not a measurement
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{what} hung: {p.text()[-3000:]}") from None


def in_process(sfile: Path, scenario: str, seed: int, **options) -> dict:
    vtext, _, _ = read_json_source(default_path("vehicle"), "vehicle")
    stext, _, _ = read_json_source(sfile, "scenario")
    ctext, _, _ = read_json_source(default_path("controller"), "controller")
    return _core.simulate_closed_loop(vtext, ctext, stext, "", "", "ekf", "", 0.01, False,
                                      options.pop("draw_cg_offset", True), [seed], 1, True,
                                      {"keep_sensors": True, **options}, scenario_case=scenario)[0]


WALL_CLOCK = {"solve_time_median_s", "solve_time_p99_s"}  # measured wall time: the only metrics that may differ


def same(a, b) -> bool:
    """Exactly equal, NaN equal to NaN (JSON writes NaN as null)."""
    if a is None or b is None:
        return (a is None or (isinstance(a, float) and np.isnan(a))) and \
               (b is None or (isinstance(b, float) and np.isnan(b)))
    if isinstance(a, float) or isinstance(b, float):
        return (np.isnan(a) and np.isnan(b)) if (np.isnan(a) or np.isnan(b)) else a == b
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def fly_lockstep(tmp: Path, port: int, duration_s: float, scenario: str = "II", seed: int = 3):
    sfile = scenario_file(tmp, duration_s)
    f = fsw(tmp, port, scenario, sfile)
    p = plant(tmp, port, scenario, sfile, seed)
    rc = finish(p, "the plant")
    assert rc == 0, p.text()[-3000:]
    assert finish(f, "the flight software", 60) == 0, f.text()[-3000:]
    sil = json.loads((tmp / "result.json").read_text())
    ref = in_process(sfile, scenario, seed)
    return sil, ref


def check_bit_identical(sil: dict, ref: dict) -> None:
    assert sil["aborted"] is False
    for k, v in ref["metrics"].items():
        if k not in WALL_CLOCK:
            assert same(sil["metrics"][k], v), (k, sil["metrics"][k], v)
    np.testing.assert_array_equal(np.asarray(sil["trajectory"]), ref["trajectory"])  # every row, every column
    for k in ("commands", "controller_commands"):  # every command applied, every controller command
        np.testing.assert_array_equal(np.asarray(sil[k]), ref[k])
    for k in ("qp_iterations", "sqp_iterations", "engine_on_times_s", "engine_on_states"):
        assert list(sil[k]) == list(ref[k]), k
    assert [tuple(e) for e in sil["mission_events"]] == [tuple(e) for e in ref["mission_events"]]
    for kind, arr in ref["sensors"].items():  # the samples the plant drew: the same noise, the same instants
        np.testing.assert_array_equal(np.asarray(sil["sensors"][kind]).reshape(arr.shape), arr)


def test_lockstep_flight_is_the_in_process_flight_bit_for_bit(tmp_path):
    sil, ref = fly_lockstep(tmp_path, 7681, 60.0 if FULL else 10.0)
    assert len(ref["commands"]) > 50 and ref["metrics"]["t_end_s"] >= (59.9 if FULL else 9.9)
    check_bit_identical(sil, ref)
    assert sil["timing"]["mode"] == "lockstep"


def test_kill_9_of_the_flight_software_aborts_the_flight(tmp_path):
    """The flight software dies mid-flight: the plant marks the flight aborted after its command timeout."""
    import lcm
    from vtvl.lcmtypes import sil as types
    sfile = scenario_file(tmp_path, 60.0)
    port = 7682
    seen = {"t": 0.0}
    lc = lcm.LCM(url(port))
    lc.subscribe("VTVL_SIL_TICK", lambda ch, data: seen.__setitem__("t", types.tick_t.decode(data).t_s))
    stop = threading.Event()
    th = threading.Thread(target=lambda: [lc.handle_timeout(50) for _ in iter(stop.is_set, True)], daemon=True)
    th.start()
    f = fsw(tmp_path, port, "II", sfile)
    p = plant(tmp_path, port, "II", sfile, 0, "--timeout", "1.5")
    try:
        wait_for(lambda: seen["t"] > 3.0 or p.p.poll() is not None, 300, what="the flight to pass 3 s")
        assert p.p.poll() is None, p.text()[-3000:]
        f.kill9()
        rc = finish(p, "the plant after the flight software died", 120)
    finally:
        stop.set()
        th.join(5)
        f.close()
    assert rc == 3, p.text()[-3000:]
    r = json.loads((tmp_path / "result.json").read_text())
    assert r["aborted"] is True
    assert "flight software lost" in r["reason"] and "1.5" in r["reason"], r["reason"]
    assert 3.0 <= r["t_s"] < 60.0
    assert "flight aborted" in p.text()


def test_recorded_clean_flight_gives_no_significant_discrepancy(tmp_path):
    """Scenario I, no wind, no CG offset (as vtvl synth-log makes a clean flight), recorded by lcm-logger. In
    lock-step the plant publishes as fast as it can integrate; on a loaded machine the logger fell behind and lost
    sensor datagrams (UDP), so it runs at a higher priority than the flight (nice -10 against 10; the tests run as
    root) with a large receive buffer. The recording must hold every command the plant applied (checked)."""
    port = 7683
    sfile = scenario_file(tmp_path, 12.0)
    log = tmp_path / "flight.lcmlog"
    logger = Proc("logger", ["nice", "-n", "-10", "lcm-logger", f"--lcm-url={url(port)}&recv_buf_size=4194304",
                             "-c", "VTVL_SIL_.*", str(log)], tmp_path)
    wait_for(lambda: log.exists(), 30, what="lcm-logger's file")
    low = ("nice", "-n", "10")  # the flight's two processes yield to the logger
    f = fsw(tmp_path, port, "I", sfile, "--landing-mode", "paper_compat", prefix=low)
    p = plant(tmp_path, port, "I", sfile, 7, "--no-wind", "--no-cg-offset", "--landing-mode", "paper_compat",
              prefix=low)
    assert finish(p, "the plant") == 0, p.text()[-3000:]
    assert finish(f, "the flight software", 60) == 0
    size = log.stat().st_size
    wait_for(lambda: log.stat().st_size == size and size > 0, 10, 0.5, what="the logger to drain")
    logger.p.send_signal(signal.SIGINT)
    logger.p.wait(30)
    logger.close()
    out = tmp_path / "disc"
    r = subprocess.run([PYTHON, "-m", "vtvl.cli", "discrepancy", str(log), "--out", str(out)], cwd=REPO,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    rep = json.loads((out / "report.json").read_text())
    assert rep["verdict"] == "no significant discrepancy", (rep["gap_before"], r.stdout)
    # the converted log is the flight the plant flew: its commands are the plant's, sample for sample
    from vtvl.validation.logs import read_log
    ml = read_log(out / "flight.csv")
    res = json.loads((tmp_path / "result.json").read_text())
    cmds = np.asarray(res["commands"])
    t = ml.data["time_s"].to_numpy()
    idx = np.clip(np.searchsorted(cmds[:, 0], t + 1e-9, side="right") - 1, 0, len(cmds) - 1)
    np.testing.assert_allclose(ml.data["cmd_throttle"].to_numpy(), cmds[idx, 4], rtol=0, atol=1e-8)


def realtime_flight_reports_latency_and_deadline_misses(tmp_path):
    port = 7684
    sfile = scenario_file(tmp_path, 60.0)
    f = fsw(tmp_path, port, "II", sfile, "--max-solve-time", "0.05")
    p = plant(tmp_path, port, "II", sfile, 1, "--realtime")
    assert finish(p, "the plant") == 0, p.text()[-3000:]
    finish(f, "the flight software", 60)
    r = json.loads((tmp_path / "result.json").read_text())
    ts = r["timing_summary"]
    assert ts["mode"] == "realtime" and ts["control_instants"] >= 590
    assert 0 < ts["latency_p50_ms"] <= ts["latency_p99_ms"]
    assert 0 <= ts["deadline_misses"] <= ts["control_instants"]
    assert r["metrics"]["t_end_s"] >= 59.9
    print(f"real-time SIL, scenario II 60 s: latency p50 {ts['latency_p50_ms']:.2f} ms, p99 "
          f"{ts['latency_p99_ms']:.2f} ms, deadline misses {ts['deadline_misses']} of {ts['control_instants']}")


if FULL:  # a 60 s flight on the wall clock: defined only under VTVL_TEST_FULL=1 (make test-full), never skipped
    test_realtime_flight_reports_latency_and_deadline_misses = realtime_flight_reports_latency_and_deadline_misses
