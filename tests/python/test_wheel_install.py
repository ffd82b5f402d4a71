"""The wheel installs and runs without the checkout (make test-full: VTVL_TEST_FULL=1; it compiles the core).

Builds the wheel from this checkout into a temporary folder (its own CMake build
folder, so the editable install's is left alone), installs it with the
``service`` extra into a fresh venv outside the checkout, and from a folder
outside the checkout runs ``vtvl vehicle show``, one short ``vtvl simulate``,
opens a store, validates a study file, starts ``vtvl serve`` on a loopback port
for one health request, and checks the type stubs. Each result is compared with
the same call made here, in the editable install that reads the checkout.

``VTVL_WHEEL_BUILD_DIR`` (a folder outside the checkout) keeps the wheel's CMake
build between runs, so a second run recompiles only what changed.
"""
from __future__ import annotations

import json
import os
import socket
import sqlite3
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FULL = os.environ.get("VTVL_TEST_FULL") == "1"


def _run(cmd, cwd, env, check=True):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} -> {r.returncode}\nstdout:\n{r.stdout[-4000:]}\n"
                             f"stderr:\n{r.stderr[-4000:]}")
    return r


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv bin folder, site-packages/vtvl, a run folder outside the checkout, clean env, build seconds)."""
    tmp = tmp_path_factory.mktemp("wheel")
    assert REPO not in tmp.resolve().parents, "the install must live outside the checkout"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.setdefault("CMAKE_BUILD_PARALLEL_LEVEL", "2")
    t0 = time.perf_counter()
    build = Path(os.environ.get("VTVL_WHEEL_BUILD_DIR") or tmp / "build").resolve()
    assert REPO not in build.parents, "the wheel's build folder must be outside the checkout"
    _run([sys.executable, "-m", "pip", "wheel", REPO, "--no-deps", "--no-build-isolation", "-q",
          "-w", tmp / "dist", f"-Cbuild-dir={build}"], cwd=tmp, env=env)
    wheels = sorted((tmp / "dist").glob("vtvl-*.whl"))
    assert len(wheels) == 1, wheels
    _run([sys.executable, "-m", "venv", tmp / "venv"], cwd=tmp, env=env)
    bin_ = tmp / "venv" / "bin"
    _run([bin_ / "python", "-m", "pip", "install", "-q", f"{wheels[0]}[service]"], cwd=tmp, env=env)
    seconds = time.perf_counter() - t0
    pkg = Path(_run([bin_ / "python", "-c", "import vtvl, os; print(os.path.dirname(vtvl.__file__))"],
                    cwd=tmp, env=env).stdout.strip())
    run = tmp / "run"
    run.mkdir()
    print(f"wheel build + install: {seconds:.0f} s")
    return bin_, pkg, run, env, seconds


if FULL:
    def test_the_installed_package_is_outside_the_checkout_and_ships_its_data(installed):
        bin_, pkg, run, env, _ = installed
        assert REPO not in pkg.parents and pkg.parent.name == "site-packages", pkg
        r = _run([bin_ / "python", "-c", "from vtvl import resources as r; import json; print(json.dumps("
                  "[r.origin(), str(r.data_root()), r.checkout() is None]))"], cwd=run, env=env)
        origin, root, no_checkout = json.loads(r.stdout)
        assert (origin, Path(root), no_checkout) == ("package", pkg / "_data", True)
        from vtvl.resources import LAYOUT
        for rel in LAYOUT.values():  # the wheel's copy is the checkout's, file for file
            ours = sorted(p.relative_to(REPO / rel) for p in (REPO / rel).rglob("*") if p.is_file())
            theirs = sorted(p.relative_to(pkg / "_data" / rel) for p in (pkg / "_data" / rel).rglob("*")
                            if p.is_file())
            assert ours == theirs and ours, rel
            for p in ours:
                assert (pkg / "_data" / rel / p).read_bytes() == (REPO / rel / p).read_bytes(), p

    def test_vehicle_show_matches_the_checkout(installed):
        bin_, pkg, run, env, _ = installed
        theirs = json.loads(_run([bin_ / "vtvl", "vehicle", "show", "--json"], cwd=run, env=env).stdout)
        from vtvl.vehicle_summary import vehicle_summary
        ours = vehicle_summary(None, None)
        assert Path(theirs.pop("file")) == pkg / "_data" / "jobs" / "paper" / "vehicle.json"
        ours.pop("file")
        assert theirs == json.loads(json.dumps(ours))

    def test_one_short_simulation_matches_the_checkout(installed):
        bin_, pkg, run, env, _ = installed
        _run([bin_ / "vtvl", "simulate", "--scenario", "pid", "--estimator", "truth", "--threads", "1",
              "--no-figures", "--out", run / "sim"], cwd=run, env=env)
        theirs = json.loads((run / "sim" / "metrics.json").read_text())
        import vtvl
        ours = vtvl.simulate("pid", seeds=[0], estimator="truth", threads=1, keep_trajectories=False)
        assert len(theirs["runs"]) == 1 and "landing_error_xy_m" in theirs["runs"][0]
        # the same flight, bit for bit (the text form: NaN metrics compare equal too), except the
        # controller's measured solve times (wall clock)
        def flight(m):
            return json.dumps({k: v for k, v in m.items() if not k.startswith(("solve_time_", "wall"))},
                              sort_keys=True)
        assert flight(theirs["runs"][0]) == flight({"seed": 0, **ours.runs[0]["metrics"]})
        assert "touchdown_error_xy_m" in flight(theirs["runs"][0])

    def test_a_store_opens_with_every_migration(installed):
        bin_, pkg, run, env, _ = installed
        db = run / "store.db"
        _run([bin_ / "python", "-c", f"from vtvl.study import Store; Store({str(db)!r}).close()"], cwd=run, env=env)
        last = max(int(p.name[:3]) for p in (REPO / "schemas" / "sql").glob("[0-9][0-9][0-9]_*.sql"))
        with sqlite3.connect(db) as c:
            assert c.execute("PRAGMA user_version").fetchone()[0] == last
            assert c.execute("SELECT count(*) FROM sqlite_master WHERE type = 'table'").fetchone()[0] > 0

    def test_a_study_file_validates_and_a_broken_one_is_refused_by_field(installed):
        bin_, pkg, run, env, _ = installed
        study = pkg / "_data" / "jobs" / "studies" / "codesign.json"
        broken = json.loads(study.read_text())
        broken["optimizer"]["max_evaluations"] = "many"
        (run / "broken.json").write_text(json.dumps(broken))
        code = ("import sys; from vtvl.study import load_study, StudyFileError\n"
                "rs = load_study(sys.argv[1]); print(rs.name)\n"
                "try:\n    load_study(sys.argv[2], base_dir=sys.argv[3])\n"
                "except StudyFileError as e:\n    print('refused:', e)\n")
        r = _run([bin_ / "python", "-c", code, study, run / "broken.json", study.parent], cwd=run, env=env)
        lines = r.stdout.splitlines()
        assert lines[0] == json.loads((REPO / "jobs" / "studies" / "codesign.json").read_text())["name"]
        assert lines[1].startswith("refused:") and "optimizer.max_evaluations" in lines[1], r.stdout

    def test_serve_answers_one_health_request_on_loopback(installed):
        bin_, pkg, run, env, _ = installed
        port = _free_port()
        p = subprocess.Popen([str(bin_ / "vtvl"), "serve", "--db", str(run / "serve.db"), "--host", "127.0.0.1",
                              "--port", str(port), "--log-level", "warning"], cwd=run, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            body = None
            for _ in range(600):  # until it listens (or exits); the wait is not what the test checks
                if p.poll() is not None:
                    break
                try:
                    with urllib.request.urlopen(f"http://127.0.0.1:{port}/v1/health", timeout=5) as resp:
                        body = (resp.status, json.loads(resp.read()))
                    break
                except OSError:
                    time.sleep(0.2)
        finally:
            p.terminate()
            out = p.communicate(timeout=30)[0]
        assert body is not None, f"vtvl serve exited {p.returncode}:\n{out}"
        status, doc = body
        assert status == 200 and doc["status"] == "ok", doc
        last = max(int(f.name[:3]) for f in (REPO / "schemas" / "sql").glob("[0-9][0-9][0-9]_*.sql"))
        assert doc["schema_version"] == last

    def test_regress_says_it_needs_a_checkout(installed):
        bin_, pkg, run, env, _ = installed
        r = _run([bin_ / "vtvl", "regress", "--fast-only"], cwd=run, env=env, check=False)
        assert r.returncode == 2 and "development tool" in r.stderr and "--repo" in r.stderr, r.stderr

    def test_the_extension_ships_type_stubs(installed):
        bin_, pkg, run, env, _ = installed
        assert (pkg / "py.typed").is_file()
        stub = (pkg / "_core.pyi").read_text()
        r = _run([bin_ / "python", "-c", "import inspect, vtvl._core as c; "
                  "print(' '.join(n for n, v in vars(c).items() if inspect.isclass(v) and not n.startswith('_')))"],
                 cwd=run, env=env)
        classes = r.stdout.split()
        assert classes
        for name in classes:
            assert f"class {name}" in stub, name
