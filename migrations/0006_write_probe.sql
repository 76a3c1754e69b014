-- Rows the telemetry writer writes (and removes) to find out whether the database takes
-- writes again after a failure such as a full disk (issue 21): `room` makes the probe need
-- fresh pages, as a telemetry chunk does.
CREATE TABLE write_probe (
    id INTEGER PRIMARY KEY,
    at TEXT NOT NULL,
    room BLOB
);
