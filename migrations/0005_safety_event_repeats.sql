-- Repeated identical safety events are merged into one row with a count (issue 14).
ALTER TABLE safety_events ADD COLUMN count INTEGER NOT NULL DEFAULT 1;
ALTER TABLE safety_events ADD COLUMN last_at TEXT;
