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
over cannot overwrite the new owner's result; :meth:`complete_task` stores
the task's Pareto point in its own transaction, so an optimizer whose lease
was lost leaves no point either. A task holds no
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

*Service additions (migration 002).* A study may carry its ``owner`` (the
API token's name) and be cancelled (:meth:`cancel_study`): ``cancelled_at``
is set, its pending tasks end at once as ``failed`` with the error
``cancelled``, running ones at their worker's next check
(:meth:`should_stop`), and no task of it is claimed again; the public state
(:func:`public_state`) is then ``cancelled``. A task whose lease expired
after ``max_attempts`` claims (its workers died) is marked ``failed`` by the
next claim instead of staying ``running`` for ever, and so is a cancelled
study's task whose lease expired (error ``cancelled``, event
``task_cancelled``: no claim would ever take it over); :meth:`release_task`
gives a task back without spending an attempt (a worker shutting down), or
resets the lease of an owner known to be gone, its attempt spent (a killed
local run), with the event ``task_released`` either way.

*Events.* ``study_events`` holds a study's progress, ids increasing (the
SSE ids). The store writes the lifecycle events in the transaction that
makes the change (``task_start`` on a claim, ``task_done``,
``task_retry`` / ``task_failed`` / ``task_cancelled``, ``task_released``,
``study_done`` when the study's last task ends, ``study_cancelled``); workers add their own (``iteration``,
``progress``) through :meth:`add_event`.

*Held-out validation and convergence (migration 004).* A Pareto point
carries its task's held-out validation record (``heldout``) and convergence
record (``convergence``), NULL for points stored before version 4.

*Flights on demand (migration 005).* ``flight_jobs`` is a small queue of
its own: one closed-loop flight of one evaluated design (its design-map key)
on one of the study's seeds, asked for by the dashboard
(:meth:`request_flight`, idempotent on study, key and seed), claimed and
leased by a worker like a task (:meth:`claim_flight`: pending jobs and
running ones whose lease expired; one whose lease expired on its last
attempt fails), finished by its owner only (:meth:`complete_flight`,
:meth:`fail_flight`). A finished job is the cached result: the same design
and seed is flown once.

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

from vtvl import resources
from vtvl.study import pareto as pareto_math

SQL_DIR = resources.migrations_dir()
TASK_STATES = ("pending", "running", "complete", "failed")
STUDY_STATES = ("pending", "running", "complete", "failed", "cancelled")  # public: cancelled from cancelled_at
TERMINAL_EVENTS = ("study_done", "study_cancelled")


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


def public_state(row: dict) -> str:
    """A study row's state as the service shows it: ``cancelled`` once a cancel was requested."""
    return "cancelled" if row.get("cancelled_at") is not None else row["state"]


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
                     tasks: Iterable[tuple[str, dict]], owner: Optional[str] = None,
                     evaluations_total: Optional[int] = None, flight_seconds_planned: Optional[float] = None) -> int:
        """Insert a study and its tasks, or return the id of the study with this hash."""
        now = time.time()
        with self.transaction() as c:
            row = c.execute("SELECT study_id FROM studies WHERE study_hash = ?", (study_hash,)).fetchone()
            if row is not None:
                return int(row[0])
            sid = c.execute("INSERT INTO studies (name, study_hash, spec_json, code_version, created_at, updated_at, "
                            "owner, evaluations_total, flight_seconds_planned) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                            (name, study_hash, encode(spec), code_version, now, now, owner, evaluations_total,
                             flight_seconds_planned)).lastrowid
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

    _ROW_COLUMNS = ("study_id, name, study_hash, state, code_version, created_at, updated_at, owner, cancelled_at, "
                    "evaluations_total, flight_seconds_planned, evaluations_stored")

    def study_row(self, study_id: int) -> dict:
        """A study's row without its document (cheap: what a status read needs)."""
        row = self._conn().execute(f"SELECT {self._ROW_COLUMNS} FROM studies WHERE study_id = ?",
                                   (int(study_id),)).fetchone()
        if row is None:
            raise KeyError(f"no study {study_id} in {self.path}")
        return dict(row)

    def study_spec(self, study_id: int) -> dict:
        """A study's resolved document, decoded once per Store (it never changes once stored)."""
        cache = self.__dict__.setdefault("_specs", {})
        spec = cache.get(int(study_id))
        if spec is None:
            row = self._conn().execute("SELECT spec_json FROM studies WHERE study_id = ?", (int(study_id),)).fetchone()
            if row is None:
                raise KeyError(f"no study {study_id} in {self.path}")
            spec = decode(row[0])
            if len(cache) > 256:
                cache.clear()
            cache[int(study_id)] = spec
        return spec

    def task_states(self, study_id: int) -> list[dict]:
        """The study's tasks without their documents and results: id, key, state, attempts, lease, error."""
        rows = self._conn().execute("SELECT task_id, task_key, state, attempts, lease_owner, error FROM tasks "
                                    "WHERE study_id = ? ORDER BY task_id", (int(study_id),)).fetchall()
        return [dict(r) for r in rows]

    def newest_task_event(self, task_id: int, kinds: Iterable[str]) -> Optional[dict]:
        """The newest event of these kinds about one task (an index lookup per kind)."""
        best = None
        for kind in kinds:
            r = self._conn().execute("SELECT event_id, data_json FROM study_events WHERE task_id = ? AND kind = ? "
                                     "ORDER BY event_id DESC LIMIT 1", (int(task_id), kind)).fetchone()
            if r is not None and (best is None or r[0] > best[0]):
                best = (r[0], r[1])
        return None if best is None else {"event_id": best[0], "data": decode(best[1])}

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
        before = c.execute("SELECT state, cancelled_at FROM studies WHERE study_id = ?", (study_id,)).fetchone()
        if counts.get("pending", 0) or counts.get("running", 0):
            state = "running" if (counts.get("running", 0) or counts.get("complete", 0) or counts.get("failed", 0)) \
                else "pending"
        elif counts.get("failed", 0):
            state = "failed"
        else:
            state = "complete"
        c.execute("UPDATE studies SET state = ?, updated_at = ? WHERE study_id = ?", (state, time.time(), study_id))
        if state in ("complete", "failed") and before[0] not in ("complete", "failed") and before[1] is None:
            self._event(c, study_id, None, "study_done", {"state": state, "tasks": {
                k: int(counts.get(k, 0)) for k in TASK_STATES}})

    # -- events
    @staticmethod
    def _event(c: sqlite3.Connection, study_id: int, task_id: Optional[int], kind: str, data: dict) -> int:
        data = {**data, "kind": kind, "study_id": int(study_id), "task_id": task_id}
        return int(c.execute("INSERT INTO study_events (study_id, task_id, kind, data_json, created_at) "
                             "VALUES (?, ?, ?, ?, ?)", (int(study_id), task_id, kind, encode(data), time.time())
                             ).lastrowid)

    def add_event(self, study_id: int, kind: str, data: dict, task_id: Optional[int] = None) -> int:
        """Store one progress event; returns its id (increasing: the SSE id)."""
        with self.transaction() as c:
            return self._event(c, study_id, task_id, kind, data)

    def events(self, study_id: int, after_id: int = 0, limit: int = 1000, kinds: Optional[Iterable[str]] = None,
               task_id: Optional[int] = None, newest: bool = False) -> list[dict]:
        """The study's stored events with id > after_id, oldest first (newest first if `newest`)."""
        sql = "SELECT * FROM study_events WHERE study_id = ? AND event_id > ?"
        args: list[Any] = [int(study_id), int(after_id)]
        if kinds is not None:
            kinds = list(kinds)
            sql += f" AND kind IN ({','.join('?' * len(kinds))})"
            args += kinds
        if task_id is not None:
            sql += " AND task_id = ?"
            args.append(int(task_id))
        order = "DESC" if newest else "ASC"
        rows = self._conn().execute(sql + f" ORDER BY event_id {order} LIMIT ?", (*args, int(limit))).fetchall()
        out = []
        for r in rows:
            d = dict(r)
            d["data"] = decode(d.pop("data_json"))
            out.append(d)
        return out

    def last_event_id(self, study_id: Optional[int] = None) -> int:
        """The newest event id of a study (of the whole store if None); 0 if none."""
        if study_id is None:
            row = self._conn().execute("SELECT MAX(event_id) FROM study_events").fetchone()
        else:
            row = self._conn().execute("SELECT MAX(event_id) FROM study_events WHERE study_id = ?",
                                       (int(study_id),)).fetchone()
        return int(row[0] or 0)

    # -- the service's view of studies
    def query_studies(self, owner: Optional[str] = None, state: Optional[str] = None, limit: int = 50,
                      offset: int = 0) -> tuple[list[dict], int]:
        """(a page of studies, newest first, with task counts; the total matching), filtered by owner / state."""
        where, args = [], []
        if owner is not None:
            where.append("s.owner = ?")
            args.append(owner)
        if state == "cancelled":
            where.append("s.cancelled_at IS NOT NULL")
        elif state is not None:
            where.append("s.state = ? AND s.cancelled_at IS NULL")
            args.append(state)
        w = (" WHERE " + " AND ".join(where)) if where else ""
        conn = self._conn()
        total = conn.execute(f"SELECT COUNT(*) FROM studies s{w}", args).fetchone()[0]
        rows = conn.execute(
            "SELECT s.study_id, s.name, s.state, s.owner, s.cancelled_at, s.created_at, s.updated_at, "
            "s.evaluations_total, s.evaluations_stored, "
            + ", ".join(f"(SELECT COUNT(*) FROM tasks t WHERE t.study_id = s.study_id AND t.state = '{k}') AS {k}"
                        for k in TASK_STATES)
            + f" FROM studies s{w} ORDER BY s.study_id DESC LIMIT ? OFFSET ?", (*args, int(limit), int(offset))
        ).fetchall()
        return [dict(r) for r in rows], int(total)

    def count_queued(self, owner: Optional[str]) -> int:
        """Studies of this owner still to finish (pending or running, not cancelled)."""
        return self._conn().execute(
            "SELECT COUNT(*) FROM studies WHERE owner IS ? AND state IN ('pending', 'running') "
            "AND cancelled_at IS NULL", (owner,)).fetchone()[0]

    def flight_seconds_queued(self, owner: Optional[str]) -> float:
        """The planned flight seconds of an owner's pending and running studies (the per-token cost bound)."""
        return float(self._conn().execute(
            "SELECT COALESCE(SUM(flight_seconds_planned), 0) FROM studies WHERE owner IS ? "
            "AND state IN ('pending', 'running') AND cancelled_at IS NULL", (owner,)).fetchone()[0])

    def queue_counts(self) -> dict:
        """Tasks of the whole store by state."""
        counts = dict(self._conn().execute("SELECT state, COUNT(*) FROM tasks GROUP BY state").fetchall())
        return {k: int(counts.get(k, 0)) for k in TASK_STATES}

    def task_counts(self, study_id: int) -> dict:
        counts = dict(self._conn().execute("SELECT state, COUNT(*) FROM tasks WHERE study_id = ? GROUP BY state",
                                           (int(study_id),)).fetchall())
        return {k: int(counts.get(k, 0)) for k in TASK_STATES}

    def cancel_study(self, study_id: int) -> Optional[str]:
        """Cancel a study that has not finished: returns None if cancelled now, else its (final) public state.

        Pending tasks end at once; running ones when their worker next checks :meth:`should_stop`."""
        now = time.time()
        with self.transaction() as c:
            row = c.execute("SELECT state, cancelled_at FROM studies WHERE study_id = ?", (int(study_id),)).fetchone()
            if row is None:
                raise KeyError(f"no study {study_id} in {self.path}")
            if row[1] is not None or row[0] in ("complete", "failed"):
                return public_state(dict(row))
            c.execute("UPDATE studies SET cancelled_at = ?, updated_at = ? WHERE study_id = ?",
                      (now, now, int(study_id)))
            n = c.execute("UPDATE tasks SET state = 'failed', error = 'cancelled', finished_at = ? "
                          "WHERE study_id = ? AND state = 'pending'", (now, int(study_id))).rowcount
            running = c.execute("SELECT COUNT(*) FROM tasks WHERE study_id = ? AND state = 'running'",
                                (int(study_id),)).fetchone()[0]
            self._event(c, int(study_id), None, "study_cancelled", {"state": "cancelled", "tasks_cancelled": n,
                                                                     "tasks_running": int(running)})
            self._refresh_study_state(c, int(study_id))
        return None

    def is_cancelled(self, study_id: int) -> bool:
        row = self._conn().execute("SELECT cancelled_at FROM studies WHERE study_id = ?", (int(study_id),)).fetchone()
        return row is not None and row[0] is not None

    def should_stop(self, task_id: int, owner: str) -> Optional[str]:
        """Why a worker should stop its task now ('cancelled', 'lease lost'), or None to go on."""
        row = self._conn().execute(
            "SELECT t.state, t.lease_owner, s.cancelled_at FROM tasks t JOIN studies s USING (study_id) "
            "WHERE t.task_id = ?", (int(task_id),)).fetchone()
        if row is None:
            return "task gone"
        if row[2] is not None:
            return "cancelled"
        if row[0] != "running" or row[1] != owner:
            return "lease lost"
        return None

    def release_task(self, task_id: int, owner: str, refund_attempt: bool = True,
                     reason: Optional[str] = None) -> bool:
        """Give a task `owner` holds back to the queue, with a ``task_released`` event; False if it does not
        hold it. By default without spending an attempt (a worker shutting down); ``refund_attempt=False``
        resets the lease of an owner that is gone (its attempt spent), `reason` saying why."""
        data = {"owner": owner} if reason is None else {"owner": owner, "reason": reason}
        with self.transaction() as c:
            row = c.execute("UPDATE tasks SET state = 'pending', lease_owner = NULL, lease_expires_at = NULL, "
                            "attempts = CASE WHEN ? THEN MAX(attempts - 1, 0) ELSE attempts END "
                            "WHERE task_id = ? AND lease_owner = ? AND state = 'running' RETURNING study_id",
                            (1 if refund_attempt else 0, int(task_id), owner)).fetchone()
            if row is not None:
                self._event(c, row[0], int(task_id), "task_released", data)
                self._refresh_study_state(c, row[0])
        return row is not None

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
        where = ["(state = 'pending' OR (state = 'running' AND lease_expires_at < :now))", "attempts < :max_attempts",
                 "study_id IN (SELECT study_id FROM studies WHERE cancelled_at IS NULL)"]
        if study_id is not None:
            where.append("study_id = :study_id")
        if task_id is not None:
            where.append("task_id = :task_id")
        sql = (f"UPDATE tasks SET state = 'running', lease_owner = :owner, lease_expires_at = :expires, "
               f"heartbeat_at = :now, attempts = attempts + 1, started_at = COALESCE(started_at, :now) "
               f"WHERE task_id = (SELECT task_id FROM tasks WHERE {' AND '.join(where)} ORDER BY task_id LIMIT 1) "
               f"RETURNING *")
        with self.transaction() as c:
            self._end_expired_leases(c, now, max_attempts)
            row = c.execute(sql, {"owner": owner, "expires": now + lease_s, "now": now, "study_id": study_id,
                                  "task_id": task_id, "max_attempts": max_attempts}).fetchone()
            task = self._task(row)
            if task is not None:
                self._event(c, task["study_id"], task["task_id"], "task_start",
                            {"task_key": task["task_key"], "attempt": task["attempts"], "owner": owner})
                self._refresh_study_state(c, task["study_id"])
        return task

    def _end_expired_leases(self, c: sqlite3.Connection, now: float, max_attempts: int) -> int:
        """End the running tasks no worker holds any more and none will claim: their study was cancelled
        (the claim skips cancelled studies), or their lease expired on the last attempt. Returns how many."""
        n_ended = 0
        # a cancelled study's task whose worker died: it ends as cancelled, like its pending siblings did
        for tid, sid in c.execute(
                "UPDATE tasks SET state = 'failed', finished_at = :now, lease_owner = NULL, lease_expires_at = NULL, "
                "error = 'cancelled' WHERE state = 'running' AND lease_expires_at < :now AND study_id IN "
                "(SELECT study_id FROM studies WHERE cancelled_at IS NOT NULL) RETURNING task_id, study_id",
                {"now": now}).fetchall():
            self._event(c, sid, tid, "task_cancelled", {"error": "cancelled", "reason": "lease expired (worker lost) "
                                                        "after the study was cancelled"})
            self._refresh_study_state(c, sid)
            n_ended += 1
        # a lease that expired on its last attempt: its workers died; the task ends here, not stranded
        for tid, sid, n in c.execute(
                "UPDATE tasks SET state = 'failed', finished_at = :now, lease_owner = NULL, "
                "lease_expires_at = NULL, error = 'lease expired on attempt ' || attempts || ' of ' || "
                ":max_attempts || ' (worker lost)' WHERE state = 'running' AND lease_expires_at < :now "
                "AND attempts >= :max_attempts RETURNING task_id, study_id, attempts",
                {"now": now, "max_attempts": max_attempts}).fetchall():
            self._event(c, sid, tid, "task_failed", {"error": f"lease expired on attempt {n} (worker lost)"})
            self._refresh_study_state(c, sid)
            n_ended += 1
        return n_ended

    def end_expired_leases(self, max_attempts: int = 3) -> int:
        """The sweep every claim runs (:meth:`claim_task`), on its own: for a reader such as the service."""
        with self.transaction() as c:
            return self._end_expired_leases(c, time.time(), max_attempts)

    def heartbeat(self, task_id: int, owner: str, lease_s: float = 600.0) -> bool:
        """Extend the lease of a task the caller owns; False if it lost the lease."""
        now = time.time()
        with self.transaction() as c:
            n = c.execute("UPDATE tasks SET lease_expires_at = ?, heartbeat_at = ? "
                          "WHERE task_id = ? AND lease_owner = ? AND state = 'running'",
                          (now + lease_s, now, int(task_id), owner)).rowcount
        return n == 1

    def complete_task(self, task_id: int, owner: str, result: dict, point: Optional[dict] = None) -> bool:
        """Store a task's result - and its Pareto point (:meth:`add_pareto_point`'s arguments but the ids),
        in the same transaction - if `owner` still holds the task; False (nothing stored) if it does not."""
        with self.transaction() as c:
            row = c.execute("UPDATE tasks SET state = 'complete', result_json = ?, finished_at = ?, "
                            "lease_owner = NULL, lease_expires_at = NULL, error = NULL "
                            "WHERE task_id = ? AND lease_owner = ? AND state = 'running' RETURNING study_id, task_key",
                            (encode(result), time.time(), int(task_id), owner)).fetchone()
            if row is not None:
                if point is not None:
                    self.add_pareto_point(row[0], int(task_id), **point)  # joins this transaction
                self._event(c, row[0], int(task_id), "task_done", {
                    "task_key": row[1], "objective": result.get("objective"), "feasible": result.get("feasible"),
                    "objectives": result.get("objectives"), "evaluations": result.get("evaluations"),
                    "requests": (result.get("optimizer") or {}).get("requests"),
                    "converged": (result.get("convergence") or {}).get("converged"),
                    "convergence_reason": (result.get("convergence") or {}).get("reason")})
                self._refresh_study_state(c, row[0])
        return row is not None

    def fail_task(self, task_id: int, owner: str, error: str, retry: bool = True, max_attempts: int = 3) -> bool:
        with self.transaction() as c:
            row = c.execute("UPDATE tasks SET state = CASE WHEN ? AND attempts < ? AND (SELECT cancelled_at FROM "
                            "studies s WHERE s.study_id = tasks.study_id) IS NULL THEN 'pending' ELSE 'failed' END, "
                            "error = ?, finished_at = ?, lease_owner = NULL, lease_expires_at = NULL "
                            "WHERE task_id = ? AND lease_owner = ? AND state = 'running' RETURNING study_id, state",
                            (1 if retry else 0, max_attempts, error, time.time(), int(task_id), owner)).fetchone()
            if row is not None:
                self._event(c, row[0], int(task_id), "task_retry" if row[1] == "pending" else "task_failed",
                            {"error": error})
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
                         reported: dict, feasible: bool, heldout: Optional[dict] = None,
                         convergence: Optional[dict] = None) -> None:
        """Insert (or replace) a task's point and recompute the study's dominated flags, in one transaction.
        `heldout` and `convergence` are the task's validation and convergence records (migration 004)."""
        with self.transaction() as c:
            c.execute("INSERT INTO pareto_points (study_id, task_id, design_json, objectives_json, constraints_json, "
                      "reported_json, feasible, created_at, heldout_json, convergence_json) "
                      "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
                      "ON CONFLICT (task_id) DO UPDATE SET design_json = excluded.design_json, "
                      "objectives_json = excluded.objectives_json, constraints_json = excluded.constraints_json, "
                      "reported_json = excluded.reported_json, feasible = excluded.feasible, "
                      "heldout_json = excluded.heldout_json, convergence_json = excluded.convergence_json",
                      (int(study_id), int(task_id), encode(design), encode(objectives), encode(constraints),
                       encode(reported), 1 if feasible else 0, time.time(),
                       None if heldout is None else encode(heldout),
                       None if convergence is None else encode(convergence)))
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
            for k in ("design", "objectives", "constraints", "reported", "heldout", "convergence"):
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

    # -- flights on demand (migration 005)
    @staticmethod
    def _flight(row: sqlite3.Row | None) -> Optional[dict]:
        if row is None:
            return None
        d = dict(row)
        d["design"] = decode(d.pop("design_json"))
        d["result"] = decode(d.pop("result_json"))
        return d

    def request_flight(self, study_id: int, design_key: str, seed: int, design: dict,
                       requested_by: Optional[str] = None, max_jobs: Optional[int] = None) -> tuple[Optional[dict], bool]:
        """(the flight job of this design and seed, True if this call queued it); an existing job, in any
        state, is returned as it is (its result is the cache). A new job is not queued when the study already
        has `max_jobs`: (None, False)."""
        sql = "SELECT * FROM flight_jobs WHERE study_id = ? AND design_key = ? AND seed = ?"
        args = (int(study_id), design_key, int(seed))
        with self.transaction() as c:
            row = c.execute(sql, args).fetchone()
            if row is not None:
                return self._flight(row), False
            if max_jobs is not None and c.execute("SELECT COUNT(*) FROM flight_jobs WHERE study_id = ?",
                                                  (int(study_id),)).fetchone()[0] >= max_jobs:
                return None, False
            c.execute("INSERT INTO flight_jobs (study_id, design_key, seed, design_json, requested_by, created_at) "
                      "VALUES (?, ?, ?, ?, ?, ?)", (*args, encode(design), requested_by, time.time()))
            return self._flight(c.execute(sql, args).fetchone()), True

    def flight_job(self, job_id: int) -> dict:
        job = self._flight(self._conn().execute("SELECT * FROM flight_jobs WHERE job_id = ?",
                                                (int(job_id),)).fetchone())
        if job is None:
            raise KeyError(f"no flight job {job_id} in {self.path}")
        return job

    def flight_state(self, job_id: int) -> str:
        """A flight job's state alone (what a waiting request reads)."""
        row = self._conn().execute("SELECT state FROM flight_jobs WHERE job_id = ?", (int(job_id),)).fetchone()
        if row is None:
            raise KeyError(f"no flight job {job_id} in {self.path}")
        return row[0]

    def count_flight_jobs(self, study_id: int) -> int:
        return self._conn().execute("SELECT COUNT(*) FROM flight_jobs WHERE study_id = ?",
                                    (int(study_id),)).fetchone()[0]

    def claim_flight(self, owner: str, lease_s: float = 120.0, max_attempts: int = 2) -> Optional[dict]:
        """Atomically lease one flight job (pending, or running with an expired lease); None if none. A job
        whose lease expired on its last attempt fails here (its workers died)."""
        now = time.time()
        with self.transaction() as c:
            c.execute("UPDATE flight_jobs SET state = 'failed', finished_at = :now, lease_owner = NULL, "
                      "lease_expires_at = NULL, error = 'lease expired on attempt ' || attempts || ' (worker lost)' "
                      "WHERE state = 'running' AND lease_expires_at < :now AND attempts >= :max",
                      {"now": now, "max": max_attempts})
            row = c.execute(
                "UPDATE flight_jobs SET state = 'running', lease_owner = :owner, lease_expires_at = :expires, "
                "attempts = attempts + 1 WHERE job_id = (SELECT job_id FROM flight_jobs WHERE (state = 'pending' OR "
                "(state = 'running' AND lease_expires_at < :now)) AND attempts < :max ORDER BY job_id LIMIT 1) "
                "RETURNING *", {"owner": owner, "expires": now + lease_s, "now": now, "max": max_attempts}).fetchone()
        return self._flight(row)

    def complete_flight(self, job_id: int, owner: str, result: dict) -> bool:
        """Store a flight's result if `owner` still holds the job; False (nothing stored) if it does not."""
        with self.transaction() as c:
            n = c.execute("UPDATE flight_jobs SET state = 'complete', result_json = ?, finished_at = ?, "
                          "lease_owner = NULL, lease_expires_at = NULL, error = NULL "
                          "WHERE job_id = ? AND lease_owner = ? AND state = 'running'",
                          (encode(result), time.time(), int(job_id), owner)).rowcount
        return n == 1

    def fail_flight(self, job_id: int, owner: str, error: str) -> bool:
        with self.transaction() as c:
            n = c.execute("UPDATE flight_jobs SET state = 'failed', error = ?, finished_at = ?, lease_owner = NULL, "
                          "lease_expires_at = NULL WHERE job_id = ? AND lease_owner = ? AND state = 'running'",
                          (error, time.time(), int(job_id), owner)).rowcount
        return n == 1

    def release_flight(self, job_id: int, owner: str) -> bool:
        """Give a flight job back to the queue without spending an attempt (its worker is shutting down)."""
        with self.transaction() as c:
            n = c.execute("UPDATE flight_jobs SET state = 'pending', lease_owner = NULL, lease_expires_at = NULL, "
                          "attempts = MAX(attempts - 1, 0) WHERE job_id = ? AND lease_owner = ? AND state = 'running'",
                          (int(job_id), owner)).rowcount
        return n == 1
