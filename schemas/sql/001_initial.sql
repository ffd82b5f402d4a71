-- vtvl study store, version 1: studies, their tasks (the work queue), evaluations, Pareto points.
-- Applied by vtvl/study/store.py inside one BEGIN IMMEDIATE transaction, which then sets
-- PRAGMA user_version = 1. Values that may be non-finite are JSON with explicit tags
-- ({"__float__": "inf" | "-inf" | "nan"}), never SQLite REAL (NaN would read back as NULL).

CREATE TABLE studies (
    study_id      INTEGER PRIMARY KEY,
    name          TEXT    NOT NULL,
    study_hash    TEXT    NOT NULL UNIQUE,          -- sha256 of the resolved study document
    spec_json     TEXT    NOT NULL,                 -- the resolved study (base documents inline)
    state         TEXT    NOT NULL DEFAULT 'pending'
                  CHECK (state IN ('pending', 'running', 'complete', 'failed')),
    code_version  TEXT    NOT NULL,                 -- vtvl.__version__ + core git commit at creation
    created_at    REAL    NOT NULL,                 -- unix time [s]
    updated_at    REAL    NOT NULL
);

CREATE TABLE tasks (
    task_id           INTEGER PRIMARY KEY,
    study_id          INTEGER NOT NULL REFERENCES studies (study_id) ON DELETE CASCADE,
    task_key          TEXT    NOT NULL,             -- e.g. 'engines.count=3|ws[0.5,0.5]'; unique in a study
    spec_json         TEXT    NOT NULL,             -- fixed integer values and the Pareto point
    state             TEXT    NOT NULL DEFAULT 'pending'
                      CHECK (state IN ('pending', 'running', 'complete', 'failed')),
    attempts          INTEGER NOT NULL DEFAULT 0,   -- claims so far
    lease_owner       TEXT,                         -- worker id holding the lease (state running)
    lease_expires_at  REAL,                         -- unix time [s]; an expired lease may be claimed again
    heartbeat_at      REAL,                         -- last heartbeat, unix time [s]
    result_json       TEXT,                         -- the optimizer's result (state complete)
    error             TEXT,                         -- last failure message
    created_at        REAL    NOT NULL,
    started_at        REAL,
    finished_at       REAL,
    UNIQUE (study_id, task_key)
);
CREATE INDEX tasks_by_state ON tasks (state, lease_expires_at);
CREATE INDEX tasks_by_study ON tasks (study_id, state);

CREATE TABLE evaluations (
    eval_key      TEXT    PRIMARY KEY,              -- sha256 of (case: design documents and settings, seed, code version)
    study_id      INTEGER REFERENCES studies (study_id) ON DELETE SET NULL,  -- the study that computed it first
    task_id       INTEGER REFERENCES tasks (task_id) ON DELETE SET NULL,
    design_json   TEXT    NOT NULL,                 -- variable name -> physical value
    seed          INTEGER NOT NULL,
    code_version  TEXT    NOT NULL,
    status        TEXT    NOT NULL CHECK (status IN ('ok', 'failed', 'diverged')),
    metrics_json  TEXT,                             -- per-seed metrics (tagged non-finite values)
    error         TEXT,
    wall_time_s   REAL,                             -- measured; reported, never used where results must repeat
    worker        TEXT,                             -- host:pid that computed it
    created_at    REAL    NOT NULL
);
CREATE INDEX evaluations_by_study ON evaluations (study_id);

CREATE TABLE pareto_points (
    point_id          INTEGER PRIMARY KEY,
    study_id          INTEGER NOT NULL REFERENCES studies (study_id) ON DELETE CASCADE,
    task_id           INTEGER NOT NULL UNIQUE REFERENCES tasks (task_id) ON DELETE CASCADE,
    design_json       TEXT    NOT NULL,             -- variable name -> physical value (integers included)
    objectives_json   TEXT    NOT NULL,             -- objective metric -> Monte Carlo statistic
    constraints_json  TEXT    NOT NULL,             -- constraint label -> {value, lower, upper, ok}
    reported_json     TEXT    NOT NULL,             -- beside the objectives: solve times, T/W, ...
    feasible          INTEGER NOT NULL,
    dominated         INTEGER NOT NULL DEFAULT 0,   -- 1 when another feasible point of the study dominates it
    created_at        REAL    NOT NULL
);
CREATE INDEX pareto_by_study ON pareto_points (study_id, feasible, dominated);
