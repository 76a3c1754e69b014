-- exoarm schema, version 1.
-- Timestamps are RFC 3339 UTC text; ids are opaque text; JSON columns hold objects written by the server.

CREATE TABLE users (
    id            TEXT PRIMARY KEY,
    username      TEXT NOT NULL UNIQUE,
    role          TEXT NOT NULL CHECK (role IN ('therapist', 'clinician', 'admin')),
    password_hash TEXT NOT NULL,
    disabled      INTEGER NOT NULL DEFAULT 0,
    created_at    TEXT NOT NULL
);

-- Server-side login sessions. Only a SHA-256 of the cookie token is stored.
CREATE TABLE auth_sessions (
    token_hash   TEXT PRIMARY KEY,
    user_id      TEXT NOT NULL REFERENCES users (id) ON DELETE CASCADE,
    created_at   TEXT NOT NULL,
    last_seen_at TEXT NOT NULL,
    expires_at   TEXT NOT NULL
);
CREATE INDEX auth_sessions_user ON auth_sessions (user_id);

CREATE TABLE patients (
    id                 TEXT PRIMARY KEY,
    display_name       TEXT NOT NULL,
    affected_side      TEXT NOT NULL CHECK (affected_side IN ('left', 'right')),
    birth_year         INTEGER,
    sex                TEXT CHECK (sex IN ('female', 'male', 'other')),
    height_m           REAL,
    mass_kg            REAL,
    upper_arm_length_m REAL,
    forearm_length_m   REAL,
    notes              TEXT,
    created_at         TEXT NOT NULL,
    created_by         TEXT NOT NULL REFERENCES users (id)
);

-- A therapy session: one patient on one device. `interrupted` marks sessions the
-- server found open at start-up (crash or shutdown while in use).
CREATE TABLE sessions (
    id           TEXT PRIMARY KEY,
    patient_id   TEXT NOT NULL REFERENCES patients (id),
    device_id    TEXT NOT NULL,
    device_model TEXT NOT NULL,
    state        TEXT NOT NULL CHECK (state IN ('open', 'closed', 'interrupted')),
    created_by   TEXT NOT NULL REFERENCES users (id),
    started_at   TEXT NOT NULL,
    ended_at     TEXT
);
CREATE INDEX sessions_patient ON sessions (patient_id, started_at);

CREATE TABLE exercises (
    id           TEXT PRIMARY KEY,
    session_id   TEXT NOT NULL REFERENCES sessions (id),
    seq          INTEGER NOT NULL,
    type         TEXT NOT NULL,
    mode         TEXT NOT NULL,
    params       TEXT NOT NULL,
    state        TEXT NOT NULL CHECK (state IN ('running', 'paused', 'stopping', 'completed', 'stopped', 'aborted', 'interrupted')),
    -- Telemetry column layout: {"dofs": [...], "forces": [...]}, fixed when the exercise starts.
    channels     TEXT NOT NULL,
    started_at   TEXT NOT NULL,
    ended_at     TEXT,
    metrics      TEXT,
    UNIQUE (session_id, seq)
);

-- Full-rate telemetry, one row per chunk of consecutive samples in a packed
-- column-major encoding (see server/src/telemetry/codec.rs).
CREATE TABLE telemetry_chunks (
    exercise_id TEXT NOT NULL REFERENCES exercises (id),
    chunk_seq   INTEGER NOT NULL,
    t0_s        REAL NOT NULL,
    n_samples   INTEGER NOT NULL,
    data        BLOB NOT NULL,
    PRIMARY KEY (exercise_id, chunk_seq)
) WITHOUT ROWID;

CREATE TABLE safety_events (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    device_id   TEXT NOT NULL,
    session_id  TEXT REFERENCES sessions (id),
    exercise_id TEXT REFERENCES exercises (id),
    kind        TEXT NOT NULL,
    detail      TEXT NOT NULL,
    at          TEXT NOT NULL
);
CREATE INDEX safety_events_session ON safety_events (session_id);
