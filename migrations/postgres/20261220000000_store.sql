-- The job service's store on PostgreSQL (src/db), the same tables as SQLite's migrations end
-- with (migrations/sqlite), in one step: this store starts at the schema SQLite reached in
-- seven. Times are milliseconds since the Unix epoch (UTC); ids are UUID v7 text, so they sort
-- by creation; figures are DOUBLE PRECISION (PostgreSQL's REAL is single precision).

CREATE TABLE batches (
    seq                    BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    id                     TEXT NOT NULL UNIQUE,
    -- The caller that sent it ('' on a server without tokens); its Idempotency-Keys are its own.
    owner                  TEXT NOT NULL DEFAULT '',
    name                   TEXT,
    campaign               TEXT,
    -- The run settings (JSON) every job of the batch shares, and their model for filtering.
    run                    TEXT NOT NULL,
    model                  TEXT NOT NULL,
    -- Idempotency-Key and the SHA-256 of the request body it was first sent with.
    caller_idempotency_key TEXT,
    body_sha256            TEXT,
    warnings               TEXT NOT NULL,
    created_at             BIGINT NOT NULL,
    -- The turn of the last claim that took one of its jobs (from `claim_turns`): the claim
    -- serves the batch whose turn is longest past.
    last_claim             BIGINT
);

CREATE INDEX batches_by_campaign ON batches (campaign);
CREATE INDEX batches_by_turn ON batches (last_claim, seq);
CREATE UNIQUE INDEX batches_by_idempotency_key ON batches (owner, caller_idempotency_key);
CREATE INDEX batches_by_owner ON batches (owner, seq);

-- Claims are numbered by a sequence: claims in several processes at once each get their own
-- turn (SQLite, one writer at a time, counts with max + 1).
CREATE SEQUENCE claim_turns;

CREATE TABLE jobs (
    seq              BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    id               TEXT NOT NULL UNIQUE,
    batch_id         TEXT NOT NULL REFERENCES batches (id) ON DELETE CASCADE,
    encounter_id     TEXT NOT NULL,
    -- The validated record, as the runner reads it back.
    record           TEXT NOT NULL,
    status           TEXT NOT NULL
        CHECK (status IN ('queued', 'running', 'done', 'failed', 'canceled', 'no_contact')),
    progress         DOUBLE PRECISION NOT NULL DEFAULT 0,
    -- Claims so far; a worker's writes carry the number of its claim and are refused once the
    -- job has been claimed again.
    attempts         BIGINT NOT NULL DEFAULT 0,
    -- Graceful requeues (a shutdown put the running job back): claims that did not crash.
    requeues         BIGINT NOT NULL DEFAULT 0,
    lease_expires_at BIGINT,
    error            TEXT,
    created_at       BIGINT NOT NULL,
    started_at       BIGINT,
    finished_at      BIGINT,
    updated_at       BIGINT NOT NULL,
    -- Which worker holds (or last held) the job: `host:pid/index`, or `NAME/index`.
    worker           TEXT,
    UNIQUE (batch_id, encounter_id)
);

CREATE INDEX jobs_by_batch_status ON jobs (batch_id, status, seq);
CREATE INDEX jobs_by_batch ON jobs (batch_id, seq);
CREATE INDEX jobs_by_status ON jobs (status, seq);
CREATE INDEX jobs_by_lease ON jobs (status, lease_expires_at);

-- Exactly one result per job: the primary key is the job.
CREATE TABLE results (
    job_id     TEXT PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
    result     TEXT NOT NULL,
    created_at BIGINT NOT NULL
);

-- The job that answers each record of a batch, in the batch's record order.
CREATE TABLE batch_records (
    batch_id TEXT NOT NULL REFERENCES batches (id) ON DELETE CASCADE,
    idx      BIGINT NOT NULL,
    job_id   TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    PRIMARY KEY (batch_id, idx)
);

-- The figures `/v1/statistics` aggregates, one row per done job's result, written in the same
-- transaction as the result. `/v1/statistics` reads `packed`; the numeric columns are for queries
-- by hand.
CREATE TABLE result_summaries (
    job_id                TEXT PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
    model                 TEXT,
    outcome_class         TEXT NOT NULL,
    v_over_v_esc          DOUBLE PRECISION NOT NULL,
    impact_angle_deg      DOUBLE PRECISION NOT NULL,
    water_retention       DOUBLE PRECISION,
    largest_fraction      DOUBLE PRECISION NOT NULL,
    q_r_over_q_star_rd    DOUBLE PRECISION,
    ls12_largest_fraction DOUBLE PRECISION,
    fragments             BIGINT NOT NULL,
    -- The figures as one fixed-width binary record, which the statistics read
    -- (`SummaryRow::packed`).
    packed                BYTEA NOT NULL
);

-- A running SPH job's saved state, one row per job, written only by the attempt that holds the
-- job, removed when the job ends. PostgreSQL keeps a large `bytea` out of line (TOAST), so the
-- table's pages stay small.
CREATE TABLE checkpoints (
    job_id   TEXT PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
    attempt  BIGINT NOT NULL,
    state    BYTEA NOT NULL,
    bytes    BIGINT NOT NULL,
    saved_at BIGINT NOT NULL
);

-- The worker processes on the store, each renewing its row while it runs: `/metrics` counts
-- the live ones by host; a row past `expires_at` belongs to a process that died or stalled.
CREATE TABLE worker_processes (
    name            TEXT PRIMARY KEY,
    host            TEXT NOT NULL,
    slots           BIGINT NOT NULL,
    threads_per_job BIGINT NOT NULL,
    started_at      BIGINT NOT NULL,
    expires_at      BIGINT NOT NULL
);

-- `/healthz` writes a row here and rolls it back: whether the store takes writes now.
CREATE TABLE health_probe (x INTEGER);
