-- The job that answers each record of a batch, in the batch's record order: a record that
-- duplicates an earlier one of its batch shares that record's job. `GET /v1/results` lists a
-- batch's answers in the order its records were sent.

CREATE TABLE batch_records (
    batch_id TEXT NOT NULL REFERENCES batches (id) ON DELETE CASCADE,
    idx      INTEGER NOT NULL,
    job_id   TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    PRIMARY KEY (batch_id, idx)
);

-- Batches stored before this table kept no record order beyond their jobs': each job stands
-- for one record, in creation order (their duplicates were not kept).
INSERT INTO batch_records (batch_id, idx, job_id)
SELECT batch_id, row_number() OVER (PARTITION BY batch_id ORDER BY seq) - 1, id FROM jobs;
