"""The study store: SQLite (WAL) holding studies, tasks, evaluations, Pareto points.

Storage contract
----------------
*Connections and safety.* A :class:`Store` is a handle on one database file.
It opens one SQLite connection per thread (``threading.local``), so one
``Store`` may be shared by the threads of a process; separate processes
open their own ``Store`` on the same file. The database runs in WAL mode
(readers never block the writer) with a busy timeout (default 30 s), and
every write goes through :meth:`Store.transaction`, which starts with
``BEGIN IMMEDIATE``: the write lock is taken at the start, so two writers
serialise there instead of failing with "database is locked" on a lock
upgrade in the middle. A transaction either commits whole or rolls back.
Reads outside a transaction see the last committed state.

*Schema.* Migrations are ``schemas/sql/NNN_*.sql``, applied in order by
``PRAGMA user_version`` inside one ``BEGIN IMMEDIATE`` transaction each, so
concurrent openers migrate once.

*Studies.* :meth:`create_study` is idempotent: a study is identified by the
sha256 of its resolved document (base documents inline); creating it again
returns the existing id and adds no tasks. Study states: ``pending ->
running -> complete | failed`` (a study is ``complete`` when all its tasks
are, ``failed`` when none can run any more and one failed).

*Tasks* (the queue). One task = one optimizer run (one engine count, one
Pareto point). States and transitions, each one atomic statement::

    pending --claim--> running --complete--> complete
                         |  \\--fail(retry)--> pending   (attempts < max_attempts)
                         |   \\-fail-------> failed
                         \\--lease expires--> claimable again (attempts + 1)

:meth:`claim_task` is one ``UPDATE ... RETURNING`` over pending tasks and
running tasks whose lease expired; it sets ``lease_owner``,
``lease_expires_at`` and increments ``attempts``. :meth:`heartbeat` extends
a lease only for its owner; :meth:`complete_task` and :meth:`fail_task`
only act on a task its caller still owns, so a worker whose lease was taken
over cannot overwrite the new owner's result. A task holds no
evaluations: those are keyed by content, so a task re-run after a crash
replays its optimizer from cached evaluations.

*Evaluations.* Keyed by ``eval_key = sha256(case, seed, code version)``
where the case is the full design (vehicle, controller, scenario documents,
settings) and the code version is ``vtvl.__version__ + core git commit``.
:meth:`put_evaluation` is ``INSERT OR IGNORE``: a key is written once, by
whoever finishes first; nothing is ever computed into the store twice and
a killed study resumes from what is there. Failed and diverged evaluations
are stored too (``status``), so they are not retried either.

*Pareto points.* :meth:`add_pareto_point` inserts a task's result and
recomputes the ``dominated`` flags of the whole study in the same
transaction, so the non-dominated set is always consistent with the points.

*Encoding.* JSON columns carry non-finite floats explicitly as
``{"__float__": "inf" | "-inf" | "nan"}`` (:func:`encode` / :func:`decode`).
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import socket
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional

from vtvl.study import pareto as pareto_math

SQL_DIR = Path(__file__).resolve().parents[2] / "schemas" / "sql"
TASK_STATES = ("pending", "running", "complete", "failed")


# ---------------------------------------------------------------------------------------------- encoding

def _enc(obj: Any) -> Any:
    if isinstance(obj, float):
        if math.isnan(obj):
            return {"__float__": "nan"}
        if math.isinf(obj):
            return {"__float__": "inf" if obj > 0 else "-inf"}
        return obj
    if isinstance(obj, dict):
        return {str(k): _enc(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_enc(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # numpy scalars
        return _enc(obj.item())
    return obj


def _dec(obj: Any) -> Any:
    if isinstance(obj, dict):
        if len(obj) == 1 and "__float__" in obj:
            return float(obj["__float__"])
        return {k: _dec(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_dec(v) for v in obj]
    return obj


def encode(obj: Any) -> str:
    """JSON text with non-finite floats tagged (exact round trip of every float)."""
    return json.dumps(_enc(obj), allow_nan=False, sort_keys=True)


def decode(text: Optional[str]) -> Any:
    return None if text is None else _dec(json.loads(text))


def worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


# ---------------------------------------------------------------------------------------------- store

def _statements(sql: str) -> Iterator[str]:
    buf = ""
    for line in sql.splitlines(keepends=True):
        buf += line
        if sqlite3.complete_statement(buf):
            if buf.strip():
                yield buf
            buf = ""
    if buf.strip() and not all(l.strip().startswith("--") or not l.strip() for l in buf.splitlines()):
        raise ValueError(f"incomplete SQL statement at the end of a migration: {buf[:80]!r}")


def migrations() -> list[tuple[int, Path]]:
    out = []
    for p in sorted(SQL_DIR.glob("[0-9][0-9][0-9]_*.sql")):
        out.append((int(p.name[:3]), p))
    return out


class Store:
    """SQLite store of studies, tasks, evaluations and Pareto points (contract: module docstring)."""

    def __init__(self, path: str | os.PathLike, timeout_s: float = 30.0):
        self.path = str(path)
        self.timeout_s = float(timeout_s)
        self._local = threading.local()
        self._migrate()

    # -- connections and transactions
    def _conn(self) -> sqlite3.Connection:
        conn = getattr(self._local, "conn", None)
        if conn is None:
            conn = sqlite3.connect(self.path, timeout=self.timeout_s, isolation_level=None,
                                   check_same_thread=True)
            conn.row_factory = sqlite3.Row
            conn.execute(f"PRAGMA busy_timeout = {int(self.timeout_s * 1000)}")
            conn.execute("PRAGMA journal_mode = WAL")
            conn.execute("PRAGMA synchronous = NORMAL")
            conn.execute("PRAGMA foreign_keys = ON")
            self._local.conn = conn
        return conn

    @contextlib.contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """The one write path: BEGIN IMMEDIATE ... COMMIT (ROLLBACK on any exception)."""
        conn = self._conn()
        if conn.in_transaction:  # nested use joins the open transaction
            yield conn
            return
        conn.execute("BEGIN IMMEDIATE")
        try:
            yield conn
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        else:
            conn.execute("COMMIT")

    def close(self) -> None:
        conn = getattr(self._local, "conn", None)
        if conn is not None:
            conn.close()
            self._local.conn = None

    def _migrate(self) -> None:
        with self.transaction() as c:
            version = c.execute("PRAGMA user_version").fetchone()[0]
            for n, path in migrations():
                if n <= version:
                    continue
                for stmt in _statements(path.read_text()):
                    c.execute(stmt)
                c.execute(f"PRAGMA user_version = {n}")

    @property
    def schema_version(self) -> int:
        return self._conn().execute("PRAGMA user_version").fetchone()[0]

    # -- studies
    def create_study(self, name: str, study_hash: str, spec: dict, code_version: str,
                     tasks: Iterable[tuple[str, dict]]) -> int:
        """Insert a study and its tasks, or return the id of the study with this hash."""
        now = time.time()
        with self.transaction() as c:
            row = c.execute("SELECT study_id FROM studies WHERE study_hash = ?", (study_hash,)).fetchone()
            if row is not None:
                return int(row[0])
            sid = c.execute("INSERT INTO studies (name, study_hash, spec_json, code_version, created_at, updated_at)"
                            " VALUES (?, ?, ?, ?, ?, ?)", (name, study_hash, encode(spec), code_version, now, now)
                            ).lastrowid
            c.executemany("INSERT INTO tasks (study_id, task_key, spec_json, created_at) VALUES (?, ?, ?, ?)",
                          [(sid, key, encode(tspec), now) for key, tspec in tasks])
            return int(sid)

    def find_study(self, study_hash: str) -> Optional[int]:
        row = self._conn().execute("SELECT study_id FROM studies WHERE study_hash = ?", (study_hash,)).fetchone()
        return None if row is None else int(row[0])

    def get_study(self, study_id: int) -> dict:
        row = self._conn().execute("SELECT * FROM studies WHERE study_id = ?", (int(study_id),)).fetchone()
        if row is None:
            raise KeyError(f"no study {study_id} in {self.path}")
        d = dict(row)
        d["spec"] = decode(d.pop("spec_json"))
        return d

    def list_studies(self) -> list[dict]:
        rows = self._conn().execute(
            "SELECT s.study_id, s.name, s.state, s.created_at, "
            "(SELECT COUNT(*) FROM tasks t WHERE t.study_id = s.study_id) AS tasks, "
            "(SELECT COUNT(*) FROM tasks t WHERE t.study_id = s.study_id AND t.state = 'complete') AS complete "
            "FROM studies s ORDER BY s.study_id").fetchall()
        return [dict(r) for r in rows]

    def _refresh_study_state(self, c: sqlite3.Connection, study_id: int) -> None:
        counts = dict(c.execute("SELECT state, COUNT(*) FROM tasks WHERE study_id = ? GROUP BY state",
                                (study_id,)).fetchall())
        if counts.get("pending", 0) or counts.get("running", 0):
            state = "running" if (counts.get("running", 0) or counts.get("complete", 0) or counts.get("failed", 0)) \
                else "pending"
        elif counts.get("failed", 0):
            state = "failed"
        else:
            state = "complete"
        c.execute("UPDATE studies SET state = ?, updated_at = ? WHERE study_id = ?", (state, time.time(), study_id))

    # -- tasks
    @staticmethod
    def _task(row: sqlite3.Row | None) -> Optional[dict]:
        if row is None:
            return None
        d = dict(row)
        d["spec"] = decode(d.pop("spec_json"))
        d["result"] = decode(d.pop("result_json"))
        return d

    def tasks(self, study_id: int) -> list[dict]:
        rows = self._conn().execute("SELECT * FROM tasks WHERE study_id = ? ORDER BY task_id", (int(study_id),))
        return [self._task(r) for r in rows.fetchall()]

    def get_task(self, task_id: int) -> dict:
        t = self._task(self._conn().execute("SELECT * FROM tasks WHERE task_id = ?", (int(task_id),)).fetchone())
        if t is None:
            raise KeyError(f"no task {task_id} in {self.path}")
        return t

    def claim_task(self, owner: str, lease_s: float = 600.0, study_id: Optional[int] = None,
                   task_id: Optional[int] = None, max_attempts: int = 3) -> Optional[dict]:
        """Atomically lease one claimable task (pending, or running with an expired lease); None if none."""
        now = time.time()
        where = ["(state = 'pending' OR (state = 'running' AND lease_expires_at < :now))", "attempts < :max_attempts"]
        if study_id is not None:
            where.append("study_id = :study_id")
        if task_id is not None:
            where.append("task_id = :task_id")
        sql = (f"UPDATE tasks SET state = 'running', lease_owner = :owner, lease_expires_at = :expires, "
               f"heartbeat_at = :now, attempts = attempts + 1, started_at = COALESCE(started_at, :now) "
               f"WHERE task_id = (SELECT task_id FROM tasks WHERE {' AND '.join(where)} ORDER BY task_id LIMIT 1) "
               f"RETURNING *")
        with self.transaction() as c:
            row = c.execute(sql, {"owner": owner, "expires": now + lease_s, "now": now, "study_id": study_id,
                                  "task_id": task_id, "max_attempts": max_attempts}).fetchone()
            task = self._task(row)
            if task is not None:
                self._refresh_study_state(c, task["study_id"])
        return task

    def heartbeat(self, task_id: int, owner: str, lease_s: float = 600.0) -> bool:
        """Extend the lease of a task the caller owns; False if it lost the lease."""
        now = time.time()
        with self.transaction() as c:
            n = c.execute("UPDATE tasks SET lease_expires_at = ?, heartbeat_at = ? "
                          "WHERE task_id = ? AND lease_owner = ? AND state = 'running'",
                          (now + lease_s, now, int(task_id), owner)).rowcount
        return n == 1

    def complete_task(self, task_id: int, owner: str, result: dict) -> bool:
        with self.transaction() as c:
            row = c.execute("UPDATE tasks SET state = 'complete', result_json = ?, finished_at = ?, "
                            "lease_owner = NULL, lease_expires_at = NULL, error = NULL "
                            "WHERE task_id = ? AND lease_owner = ? AND state = 'running' RETURNING study_id",
                            (encode(result), time.time(), int(task_id), owner)).fetchone()
            if row is not None:
                self._refresh_study_state(c, row[0])
        return row is not None

    def fail_task(self, task_id: int, owner: str, error: str, retry: bool = True, max_attempts: int = 3) -> bool:
        with self.transaction() as c:
            row = c.execute("UPDATE tasks SET state = CASE WHEN ? AND attempts < ? THEN 'pending' ELSE 'failed' END, "
                            "error = ?, finished_at = ?, lease_owner = NULL, lease_expires_at = NULL "
                            "WHERE task_id = ? AND lease_owner = ? AND state = 'running' RETURNING study_id",
                            (1 if retry else 0, max_attempts, error, time.time(), int(task_id), owner)).fetchone()
            if row is not None:
                self._refresh_study_state(c, row[0])
        return row is not None

    # -- evaluations
    def get_evaluations(self, keys: Iterable[str]) -> dict[str, dict]:
        keys = list(dict.fromkeys(keys))
        out: dict[str, dict] = {}
        conn = self._conn()
        for i in range(0, len(keys), 500):
            part = keys[i:i + 500]
            rows = conn.execute(f"SELECT * FROM evaluations WHERE eval_key IN ({','.join('?' * len(part))})", part)
            for r in rows.fetchall():
                d = dict(r)
                d["design"] = decode(d.pop("design_json"))
                d["metrics"] = decode(d.pop("metrics_json"))
                out[d["eval_key"]] = d
        return out

    def put_evaluation(self, eval_key: str, *, study_id: Optional[int], task_id: Optional[int], design: dict,
                       seed: int, code_version: str, status: str, metrics: Optional[dict], error: Optional[str],
                       wall_time_s: Optional[float], worker: Optional[str]) -> bool:
        """Insert one evaluation unless its key is stored; True if this call inserted it."""
        with self.transaction() as c:
            n = c.execute("INSERT OR IGNORE INTO evaluations (eval_key, study_id, task_id, design_json, seed, "
                          "code_version, status, metrics_json, error, wall_time_s, worker, created_at) "
                          "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                          (eval_key, study_id, task_id, encode(design), int(seed), code_version, status,
                           None if metrics is None else encode(metrics), error, wall_time_s, worker,
                           time.time())).rowcount
        return n == 1

    def count_evaluations(self, study_id: Optional[int] = None) -> int:
        if study_id is None:
            return self._conn().execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
        return self._conn().execute("SELECT COUNT(*) FROM evaluations WHERE study_id = ?",
                                    (int(study_id),)).fetchone()[0]

    def evaluations(self, study_id: int) -> list[dict]:
        rows = self._conn().execute("SELECT * FROM evaluations WHERE study_id = ? ORDER BY rowid", (int(study_id),))
        out = []
        for r in rows.fetchall():
            d = dict(r)
            d["design"] = decode(d.pop("design_json"))
            d["metrics"] = decode(d.pop("metrics_json"))
            out.append(d)
        return out

    # -- Pareto points
    def add_pareto_point(self, study_id: int, task_id: int, design: dict, objectives: dict, constraints: dict,
                         reported: dict, feasible: bool) -> None:
        """Insert (or replace) a task's point and recompute the study's dominated flags, in one transaction."""
        with self.transaction() as c:
            c.execute("INSERT INTO pareto_points (study_id, task_id, design_json, objectives_json, constraints_json, "
                      "reported_json, feasible, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?) "
                      "ON CONFLICT (task_id) DO UPDATE SET design_json = excluded.design_json, "
                      "objectives_json = excluded.objectives_json, constraints_json = excluded.constraints_json, "
                      "reported_json = excluded.reported_json, feasible = excluded.feasible",
                      (int(study_id), int(task_id), encode(design), encode(objectives), encode(constraints),
                       encode(reported), 1 if feasible else 0, time.time()))
            self._refresh_dominance(c, int(study_id))

    def _refresh_dominance(self, c: sqlite3.Connection, study_id: int) -> None:
        spec = decode(c.execute("SELECT spec_json FROM studies WHERE study_id = ?", (study_id,)).fetchone()[0])
        names = [o["metric"] for o in spec["objectives"]]
        rows = c.execute("SELECT point_id, objectives_json, feasible FROM pareto_points WHERE study_id = ? "
                         "ORDER BY point_id", (study_id,)).fetchall()
        feas = [(r[0], [decode(r[1])[m] for m in names]) for r in rows if r[2]]
        keep = {feas[i][0] for i in pareto_math.non_dominated([v for _, v in feas])}
        c.executemany("UPDATE pareto_points SET dominated = ? WHERE point_id = ?",
                      [(0 if r[0] in keep else 1, r[0]) for r in rows])

    def pareto_points(self, study_id: int, non_dominated_only: bool = True) -> list[dict]:
        sql = "SELECT * FROM pareto_points WHERE study_id = ?"
        if non_dominated_only:
            sql += " AND feasible = 1 AND dominated = 0"
        rows = self._conn().execute(sql + " ORDER BY task_id", (int(study_id),)).fetchall()
        out = []
        for r in rows:
            d = dict(r)
            for k in ("design", "objectives", "constraints", "reported"):
                d[k] = decode(d.pop(f"{k}_json"))
            d["feasible"], d["dominated"] = bool(d["feasible"]), bool(d["dominated"])
            out.append(d)
        return out

    def hypervolume(self, study_id: int, reference: Optional[list[float]] = None) -> tuple[float, list[float]]:
        """(hypervolume of the non-dominated set, reference point used)."""
        spec = self.get_study(study_id)["spec"]
        names = [o["metric"] for o in spec["objectives"]]
        pts = [[p["objectives"][m] for m in names] for p in self.pareto_points(study_id)]
        ref = reference or (spec.get("pareto") or {}).get("reference_point") or pareto_math.default_reference(pts)
        return (pareto_math.hypervolume(pts, ref) if ref else 0.0), list(ref)
