-- vtvl study store, version 5: flights on demand (the dashboard's trajectory of one evaluated design).
-- Applied by vtvl/study/store.py inside one BEGIN IMMEDIATE transaction, then PRAGMA user_version = 5.
-- (Numbered 5: version 4 is the held-out validation of issue 17, built beside this one.)
--
-- Trajectories are not stored with the evaluations (a flight is 6,000 rows); a user who selects a
-- design asks for one flight of it on one of the study's seeds. The request is a job here - a small
-- queue of its own beside the tasks, leased like them - that a worker (`vtvl worker`) runs, never the
-- service's request handler; its result (the decimated trajectory and the flight's metrics) stays
-- here, so the same design and seed is flown once.

CREATE TABLE flight_jobs (
    job_id            INTEGER PRIMARY KEY,
    study_id          INTEGER NOT NULL REFERENCES studies (study_id) ON DELETE CASCADE,
    design_key        TEXT    NOT NULL,             -- the design map's key: sha256 of (code version, design)[:16]
    seed              INTEGER NOT NULL,             -- one of the study's Monte Carlo seeds
    design_json       TEXT    NOT NULL,             -- variable name -> physical value
    state             TEXT    NOT NULL DEFAULT 'pending'
                      CHECK (state IN ('pending', 'running', 'complete', 'failed')),
    attempts          INTEGER NOT NULL DEFAULT 0,   -- claims so far
    lease_owner       TEXT,                         -- worker id holding the lease (state running)
    lease_expires_at  REAL,                         -- unix time [s]
    result_json       TEXT,                         -- {columns: {name: [values]}, metrics, ...} (state complete)
    error             TEXT,                         -- why it failed (state failed)
    requested_by      TEXT,                         -- the API token's name that asked first
    created_at        REAL    NOT NULL,
    finished_at       REAL,
    UNIQUE (study_id, design_key, seed)
);
CREATE INDEX flight_jobs_by_state ON flight_jobs (state, lease_expires_at);
