-- The worker processes on the store, each renewing its row while it runs (with the jobs'
-- heartbeat): `/metrics` counts the live ones by host. `name` is the process's (`host:pid`, or
-- `collide worker --name`); a row past `expires_at` belongs to a process that died or stalled,
-- and the reapers remove it.
CREATE TABLE worker_processes (
    name            TEXT PRIMARY KEY,
    host            TEXT NOT NULL,
    slots           INTEGER NOT NULL,
    threads_per_job INTEGER NOT NULL,
    started_at      INTEGER NOT NULL,
    expires_at      INTEGER NOT NULL
);
