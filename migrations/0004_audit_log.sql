-- The audit log (OWASP ASVS 7.1): logins and their failures, access denials, reads and writes
-- of patient data, user administration and every device command, with who, when and what.
-- Rows are only ever inserted. Passwords and session tokens are never written here: the
-- server records the request path and an outcome, never a body or a header.

CREATE TABLE audit_log (
    id        INTEGER PRIMARY KEY AUTOINCREMENT,
    at        TEXT NOT NULL,
    -- The authenticated user, if any (a failed login records the name it tried in `username`).
    user_id   TEXT,
    username  TEXT,
    role      TEXT,
    -- `auth.login`, `auth.login_failed`, `auth.login_throttled`, `auth.logout`,
    -- `access.denied`, `patient.read`, `patient.write`, `device.command`, `user.admin`, ...
    action    TEXT NOT NULL,
    -- HTTP method and path of the request (ids included, query string excluded).
    method    TEXT NOT NULL,
    target    TEXT NOT NULL,
    status    INTEGER NOT NULL,
    client    TEXT,
    detail    TEXT
);
CREATE INDEX audit_log_at ON audit_log (at);
CREATE INDEX audit_log_user ON audit_log (user_id, at);
