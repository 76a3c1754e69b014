-- Server settings an admin changes at run time (issue 21: the retention policy), one JSON
-- value per key, with who changed it last.
CREATE TABLE settings (
    key        TEXT PRIMARY KEY,
    value      TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    updated_by TEXT REFERENCES users (id)
);

-- When an exercise's full-rate telemetry was removed under the retention policy (its row,
-- metrics and safety events stay: the clinical record keeps what was done and measured).
ALTER TABLE exercises ADD COLUMN telemetry_pruned_at TEXT;
CREATE INDEX exercises_ended ON exercises (ended_at);
CREATE INDEX simulations_created ON simulations (created_at);
