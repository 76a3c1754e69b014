-- Headless simulations (POST /api/v1/simulations): the request, the outcome and every
-- simulated control-loop sample, in the same chunk encoding as session telemetry.

CREATE TABLE simulations (
    id           TEXT PRIMARY KEY,
    created_by   TEXT NOT NULL REFERENCES users (id),
    created_at   TEXT NOT NULL,
    device_model TEXT NOT NULL,
    request      TEXT NOT NULL,
    channels     TEXT NOT NULL,
    outcome      TEXT,
    metrics      TEXT NOT NULL,
    samples      INTEGER NOT NULL,
    sim_time_s   REAL NOT NULL,
    wall_time_s  REAL NOT NULL
);

CREATE TABLE simulation_chunks (
    simulation_id TEXT NOT NULL REFERENCES simulations (id) ON DELETE CASCADE,
    chunk_seq     INTEGER NOT NULL,
    n_samples     INTEGER NOT NULL,
    data          BLOB NOT NULL,
    PRIMARY KEY (simulation_id, chunk_seq)
) WITHOUT ROWID;
