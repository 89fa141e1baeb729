-- A running SPH job's saved state, in the store, so that a job whose worker process (or
-- machine) died resumes wherever it is claimed next. One row per job, the latest state; written
-- only by the attempt that holds the job, removed when the job ends.
CREATE TABLE checkpoints (
    job_id TEXT PRIMARY KEY REFERENCES jobs(id) ON DELETE CASCADE,
    attempt INTEGER NOT NULL,
    state BLOB NOT NULL,
    bytes INTEGER NOT NULL,
    saved_at INTEGER NOT NULL
);
