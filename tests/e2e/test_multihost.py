"""A study across hosts, and one host lost mid-study (make test-full: VTVL_TEST_FULL=1; needs root).

Four network namespaces are four hosts as far as the network goes: the Dask
scheduler (10.77.0.1), two Dask worker hosts (.11, .12) and the store host
(.20: the SQLite file and its vtvl worker), each with its own loopback and one
veth into a fifth namespace holding the bridge (the switch); nothing is routed
anywhere else. Every role is started by deploy/cluster.sh as deploy/multihost.md
says, so the documented path is the tested one. A small closed-loop study (the
regression study pid-gain: PID flights, three Pareto points) runs on it; while a
flight is under way on the first Dask worker host, every process of that host is
killed (SIGKILL). The study must complete with every evaluation stored exactly
once (one row per design and seed, as many as the plan's optimizers asked for)
and its evaluations and task results equal, bit for bit, those of the same
study run by local worker processes.
"""
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from e2e_helpers import PYTHON, REPO, wait_for

from vtvl.study import LocalExecutor, Store, create_study, run_study
from vtvl.study.plan import evaluations_per_task

FULL = os.environ.get("VTVL_TEST_FULL") == "1"
CLUSTER = REPO / "deploy" / "cluster.sh"
PREFIX = "vtvlmh"  # namespaces: vtvlmh-<pid of the test process>-<host>
NET = "10.77.0"
HOSTS = {"sched": 1, "dw1": 11, "dw2": 12, "store": 20}
SCHEDULER = f"tcp://{NET}.1:8786"
STUDY = REPO / "jobs" / "regression" / "studies" / "pid-gain.json"


def ip(*args: str) -> str:
    r = subprocess.run(["ip", *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")
    return r.stdout


def ns_pids(ns: str) -> list[int]:
    try:
        return [int(p) for p in ip("netns", "pids", ns).split()]
    except RuntimeError:
        return []


def kill_namespace(ns: str, sig: int = signal.SIGKILL) -> list[int]:
    """Send `sig` to every process of a namespace (a host going down); the pids it reached."""
    pids = ns_pids(ns)
    for pid in pids:
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass
    return pids


def remove_namespace(ns: str) -> None:
    for _ in range(50):
        if not kill_namespace(ns):
            break
        time.sleep(0.1)
    subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def remove_stale_namespaces() -> None:
    """Namespaces of an earlier run of this test whose process is gone (a run killed before its cleanup)."""
    for line in ip("netns", "list").splitlines():
        name = line.split()[0] if line.split() else ""
        parts = name.split("-")
        if len(parts) == 3 and parts[0] == PREFIX and parts[1].isdigit() and not Path(f"/proc/{parts[1]}").exists():
            remove_namespace(name)


class Hosts:
    """The namespaces, the bridge and the veth pairs; `close` removes them and ends every process in them."""

    def __init__(self):
        remove_stale_namespaces()
        self.tag = f"{PREFIX}-{os.getpid()}"
        self.switch = f"{self.tag}-switch"
        self.made: list[str] = []
        try:
            self._add(self.switch)
            ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
            ip("-n", self.switch, "link", "set", "br0", "up")
            for host, n in HOSTS.items():
                ns = self.ns(host)
                self._add(ns)
                # both ends are created inside their namespaces: nothing ever appears on this machine's own network
                ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", f"port-{host}",
                   "netns", self.switch)
                ip("-n", self.switch, "link", "set", f"port-{host}", "master", "br0", "up")
                ip("-n", ns, "addr", "add", f"{NET}.{n}/24", "dev", "eth0")
                ip("-n", ns, "link", "set", "eth0", "up")
        except BaseException:
            self.close()
            raise

    def _add(self, ns: str) -> None:
        ip("netns", "add", ns)
        self.made.append(ns)
        ip("-n", ns, "link", "set", "lo", "up")

    def ns(self, host: str) -> str:
        return f"{self.tag}-{host}"

    def start(self, host: str, name: str, args: list[str], run_dir: Path, env: dict | None = None):
        log = open(run_dir / f"{name}.log", "wb")
        p = subprocess.Popen(["ip", "netns", "exec", self.ns(host), "bash", str(CLUSTER), *args], cwd=REPO,
                             stdout=log, stderr=subprocess.STDOUT,
                             env={**os.environ, "VTVL_PYTHON": PYTHON, **(env or {})})
        p.log_path = run_dir / f"{name}.log"
        return p

    def close(self) -> None:
        for ns in reversed(self.made):
            remove_namespace(ns)
        self.made = []


def listening(hosts: Hosts, host: str) -> str:
    """The host's listening TCP sockets (ss, inside its namespace)."""
    return subprocess.run(["ip", "netns", "exec", hosts.ns(host), "ss", "-ltnH"], capture_output=True,
                          text=True).stdout


def study_doc() -> dict:
    doc = json.loads(STUDY.read_text())
    doc["name"] = "multihost-pid-gain"
    doc["seeds"] = [0, 1]  # a request is 2 points x 2 seeds = 4 flights: both Dask worker hosts busy
    doc["base"]["duration_s"] = 40.0  # about 0.2 s of computing per flight: long enough to be caught under way
    return doc


def rows(db: Path, sid: int) -> dict:
    s = Store(db)
    c = s._conn()
    out = {
        "evaluations": {e["eval_key"]: e for e in s.evaluations(sid)},
        "per_design_seed": c.execute("SELECT design_json, seed, COUNT(*) FROM evaluations WHERE study_id = ? "
                                     "GROUP BY design_json, seed", (sid,)).fetchall(),
        "stored_counter": c.execute("SELECT evaluations_stored FROM studies WHERE study_id = ?", (sid,)).fetchone()[0],
        "tasks": s.tasks(sid),
        "state": s.get_study(sid)["state"],
    }
    s.close()
    return out


def flights(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if not k.startswith("solve_time")}  # measured, not computed


def started_by(call_log: Path, pids: set[int]) -> list[tuple[str, int]]:
    if not call_log.exists():
        return []
    out = []
    for line in call_log.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:  # a line being written
            continue
        if rec["pid"] in pids:
            out.append((json.dumps(rec["design"], sort_keys=True), rec["seed"]))
    return out


def design_seed(e: dict) -> tuple[str, int]:
    return json.dumps(e["design"], sort_keys=True), e["seed"]


def worker_pid(e: dict) -> int:
    return int(e["worker"].rpartition(":")[2])


if FULL:  # defined only under VTVL_TEST_FULL=1 (make test-full), so the normal run neither runs nor skips it
    def test_study_across_namespace_hosts_survives_a_lost_dask_worker(tmp_path):
        doc = study_doc()
        # the reference: the same study on local worker processes (what the cluster must reproduce, bit for bit)
        local_db = tmp_path / "local.db"
        local = Store(local_db)
        lsid, _ = create_study(local, doc, base_dir=STUDY.parent)
        with LocalExecutor(workers=2) as ex:
            run_study(local, lsid, ex)
        local.close()
        ref = rows(local_db, lsid)
        total = len(ref["evaluations"])
        db = tmp_path / "store" / "studies.db"
        db.parent.mkdir()
        sid, rs = create_study(Store(db), doc, base_dir=STUDY.parent)
        call_log = tmp_path / "flights.jsonl"  # every flight as it starts: design, seed, pid (the evaluator's hook)
        hosts = Hosts()
        procs = []
        try:
            for host in HOSTS:  # each host: its loopback and its own address, no route beyond the /24
                addrs = ip("-n", hosts.ns(host), "-o", "-4", "addr").split("\n")
                assert sorted(a.split()[3] for a in addrs if a) == sorted(["127.0.0.1/8", f"{NET}.{HOSTS[host]}/24"])
                assert ip("-n", hosts.ns(host), "route").split() == \
                    f"{NET}.0/24 dev eth0 proto kernel scope link src {NET}.{HOSTS[host]}".split()
            procs.append(hosts.start("sched", "scheduler", ["scheduler", "--host", f"{NET}.1"], tmp_path))
            wait_for(lambda: f"{NET}.1:8786" in listening(hosts, "sched"), timeout_s=120,
                     what="the scheduler listening on its namespace address")
            for host in ("dw1", "dw2"):
                procs.append(hosts.start(host, host, ["dask-worker", "--scheduler", SCHEDULER, "--host",
                                                      f"{NET}.{HOSTS[host]}", "--procs", "1", "--name", host],
                                         tmp_path, {"VTVL_STUDY_CALL_LOG": str(call_log)}))
            check = hosts.start("store", "check", ["check", "--scheduler", SCHEDULER, "--workers", "2",
                                                   "--timeout", "180"], tmp_path)
            assert check.wait(240) == 0, check.log_path.read_text()
            assert "2 Dask worker(s)" in check.log_path.read_text()
            for host in HOSTS:  # every listening socket of the cluster is on its host's own address
                for sock in listening(hosts, host).split("\n"):
                    if sock and not sock.split()[3].startswith("127.0.0.1:"):
                        assert sock.split()[3].startswith(f"{NET}.{HOSTS[host]}:"), (host, sock)

            worker = hosts.start("store", "vtvl-worker", ["vtvl-worker", "--scheduler", SCHEDULER, "--db", str(db),
                                                          "--name", "store-host", "--", "--exit-when-idle",
                                                          "--poll", "0.2"], tmp_path)
            procs.append(worker)

            # the first Dask worker host: its processes (nanny and worker) and the pid its flights report
            dw1 = set(ns_pids(hosts.ns("dw1")))
            dw2 = set(ns_pids(hosts.ns("dw2")))

            def dw1_flight_under_way():
                if worker.poll() is not None:
                    raise AssertionError(f"the vtvl worker ended before the kill:\n{worker.log_path.read_text()}")
                evs = rows(db, sid)["evaluations"].values()
                stored = {design_seed(e) for e in evs if worker_pid(e) in dw1}
                return len(evs) >= total // 3 and set(started_by(call_log, dw1)) - stored

            # freeze the host once a flight runs on it, then take what it started and did not store, then kill it
            cut = set()
            while not cut:
                wait_for(dw1_flight_under_way, timeout_s=600, every_s=0.02, what="a flight under way on dw1")
                kill_namespace(hosts.ns("dw1"), signal.SIGSTOP)
                time.sleep(0.5)  # a result that reached the vtvl worker before the stop is stored by now
                before = rows(db, sid)
                stored_dw1 = {design_seed(e) for e in before["evaluations"].values() if worker_pid(e) in dw1}
                cut = set(started_by(call_log, dw1)) - stored_dw1
                if not cut:  # the flight finished and was stored in between: let the host go on and try again
                    kill_namespace(hosts.ns("dw1"), signal.SIGCONT)
            kill_namespace(hosts.ns("dw1"), signal.SIGKILL)
            assert before["state"] != "complete"
            wait_for(lambda: not ns_pids(hosts.ns("dw1")), timeout_s=30, what="the dw1 host's processes to end")

            assert worker.wait(900) == 0, worker.log_path.read_text()
        finally:
            for p in procs:
                if p.poll() is None:
                    p.terminate()
            hosts.close()
            for p in procs:
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()

        after = rows(db, sid)
        assert after["state"] == "complete", after["tasks"]
        assert all(t["state"] == "complete" and t["attempts"] == 1 for t in after["tasks"]), after["tasks"]
        # exactly once: one row per (design, seed); the study's counter agrees with the rows
        assert all(n == 1 for _, _, n in after["per_design_seed"])
        assert after["stored_counter"] == len(after["evaluations"]) == len(after["per_design_seed"])
        assert len(after["evaluations"]) <= evaluations_per_task(rs.study) * len(after["tasks"])
        # the flights the lost host had under way were stored once each, computed on the other host
        by_design_seed = {design_seed(e): e for e in after["evaluations"].values()}
        for k in cut:
            assert worker_pid(by_design_seed[k]) not in dw1, k
        new = set(after["evaluations"]) - set(before["evaluations"])
        assert new and all(worker_pid(after["evaluations"][k]) not in dw1 for k in new)
        assert {worker_pid(e) for e in after["evaluations"].values()} <= dw1 | dw2
        per_host = {h: sum(worker_pid(e) in pids for e in after["evaluations"].values())
                    for h, pids in (("dw1", dw1), ("dw2", dw2))}
        print(f"multihost: {len(after['evaluations'])} evaluations ({per_host}), {len(before['evaluations'])} "
              f"stored before the kill, {len(cut)} flight(s) under way on dw1 recomputed on dw2")
        assert all(e["status"] == "ok" for e in after["evaluations"].values())

        # the same evaluations and results as the local run, bit for bit
        assert set(after["evaluations"]) == set(ref["evaluations"])
        for k, e in after["evaluations"].items():
            r = ref["evaluations"][k]
            assert (e["design"], e["seed"], e["status"]) == (r["design"], r["seed"], r["status"])
            assert flights(e["metrics"]) == flights(r["metrics"]), k
        result = lambda ts: [(t["task_key"], t["result"]["design"], t["result"]["objective"],  # noqa: E731
                              t["result"]["history"]) for t in ts]
        assert result(after["tasks"]) == result(ref["tasks"])
