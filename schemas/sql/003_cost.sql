-- vtvl study store, version 3: what a study costs and what it holds, kept on its row.
-- Applied by vtvl/study/store.py inside one BEGIN IMMEDIATE transaction, then PRAGMA user_version = 3.
--
-- `flight_seconds_planned` is the service's cost bound: planned flights (the planner's evaluations)
-- x simulated seconds per flight; the per-token bound sums it over an owner's queued studies.
-- `evaluations_stored` counts the study's evaluations as they are inserted (a trigger), so a read of one
-- study does not scan its evaluations.

ALTER TABLE studies ADD COLUMN flight_seconds_planned REAL;              -- NULL: not known (CLI, before v3)
ALTER TABLE studies ADD COLUMN evaluations_stored INTEGER NOT NULL DEFAULT 0;

UPDATE studies SET evaluations_stored = (SELECT COUNT(*) FROM evaluations e WHERE e.study_id = studies.study_id);

CREATE TRIGGER evaluations_count AFTER INSERT ON evaluations WHEN NEW.study_id IS NOT NULL
BEGIN
    UPDATE studies SET evaluations_stored = evaluations_stored + 1 WHERE study_id = NEW.study_id;
END;

-- the newest iteration/progress event of each running task (the study view) without a scan
CREATE INDEX study_events_by_task ON study_events (task_id, kind, event_id);
