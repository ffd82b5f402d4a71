-- vtvl study store, version 2: what the service adds - who submitted a study, its cancellation,
-- and the stored progress events (the Server-Sent Events' history; their ids are the SSE ids).
-- Applied by vtvl/study/store.py inside one BEGIN IMMEDIATE transaction, then PRAGMA user_version = 2.
--
-- A cancelled study keeps the state column's four values (a CHECK of version 1, which SQLite cannot
-- alter without rebuilding the table): `cancelled_at` set means cancelled, whatever the column says;
-- its unfinished tasks end as 'failed' with the error 'cancelled'.

ALTER TABLE studies ADD COLUMN owner TEXT;              -- the API token's name that submitted it (NULL: CLI)
ALTER TABLE studies ADD COLUMN cancelled_at REAL;       -- unix time [s] of the cancel request; NULL if not
ALTER TABLE studies ADD COLUMN evaluations_total INTEGER; -- planned evaluations (budget x batch x tasks)
CREATE INDEX studies_by_owner ON studies (owner, state);

CREATE TABLE study_events (
    event_id    INTEGER PRIMARY KEY AUTOINCREMENT,     -- increasing, never reused: the SSE event id
    study_id    INTEGER NOT NULL REFERENCES studies (study_id) ON DELETE CASCADE,
    task_id     INTEGER,                               -- the task it is about (NULL: the whole study)
    kind        TEXT    NOT NULL,                      -- task_start, iteration, task_done, task_failed,
                                                       -- task_retry, study_done, study_cancelled, ...
    data_json   TEXT    NOT NULL,                      -- the event (tagged non-finite floats)
    created_at  REAL    NOT NULL                       -- unix time [s]
);
CREATE INDEX study_events_by_study ON study_events (study_id, event_id);
