-- Batches, jobs and results of the HTTP job service (src/db). Times are milliseconds since the
-- Unix epoch (UTC); ids are UUID v7 text, so they sort by creation.

CREATE TABLE batches (
    seq             INTEGER PRIMARY KEY AUTOINCREMENT,
    id              TEXT NOT NULL UNIQUE,
    name            TEXT,
    campaign        TEXT,
    -- The run settings (JSON) every job of the batch shares, and their model for filtering.
    run             TEXT NOT NULL,
    model           TEXT NOT NULL,
    -- Idempotency-Key and the SHA-256 of the request body it was first sent with.
    idempotency_key TEXT UNIQUE,
    body_sha256     TEXT,
    warnings        TEXT NOT NULL,
    created_at      INTEGER NOT NULL,
    -- The number of the last claim that took one of its jobs (claims are numbered 1, 2, …
    -- across batches): the claim serves the batch whose turn is longest past.
    last_claim      INTEGER
);

CREATE INDEX batches_by_campaign ON batches (campaign);
-- The claim: the batch whose turn is longest past, and the next turn number.
CREATE INDEX batches_by_turn ON batches (last_claim, seq);

CREATE TABLE jobs (
    seq              INTEGER PRIMARY KEY AUTOINCREMENT,
    id               TEXT NOT NULL UNIQUE,
    batch_id         TEXT NOT NULL REFERENCES batches (id) ON DELETE CASCADE,
    encounter_id     TEXT NOT NULL,
    -- The validated record, as the runner reads it back.
    record           TEXT NOT NULL,
    status           TEXT NOT NULL
        CHECK (status IN ('queued', 'running', 'done', 'failed', 'canceled', 'no_contact')),
    progress         REAL NOT NULL DEFAULT 0,
    -- Claims so far; a worker's writes carry the number of its claim and are refused once the
    -- job has been claimed again.
    attempts         INTEGER NOT NULL DEFAULT 0,
    lease_expires_at INTEGER,
    error            TEXT,
    created_at       INTEGER NOT NULL,
    started_at       INTEGER,
    finished_at      INTEGER,
    updated_at       INTEGER NOT NULL,
    UNIQUE (batch_id, encounter_id)
);

-- The claim: the first queued job of a batch.
CREATE INDEX jobs_by_batch_status ON jobs (batch_id, status, seq);
-- Listing a batch in creation order.
CREATE INDEX jobs_by_batch ON jobs (batch_id, seq);
-- Listing by status, counting the queue, and finding expired leases.
CREATE INDEX jobs_by_status ON jobs (status, seq);
CREATE INDEX jobs_by_lease ON jobs (status, lease_expires_at);

-- Exactly one result per job: the primary key is the job.
CREATE TABLE results (
    job_id     TEXT PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
    result     TEXT NOT NULL,
    created_at INTEGER NOT NULL
);
