-- The figures `/v1/statistics` aggregates, one row per done job's result, written in the same
-- transaction as the result: the statistics read these numbers instead of parsing every
-- stored result's JSON (12,000 results took 5 s a request that way). `model` is the model
-- that answered (`sph`, `scaling-law`, `none`), the result's `/model`.
CREATE TABLE result_summaries (
    job_id                TEXT PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
    model                 TEXT,
    outcome_class         TEXT NOT NULL,
    v_over_v_esc          REAL NOT NULL,
    impact_angle_deg      REAL NOT NULL,
    water_retention       REAL,
    largest_fraction      REAL NOT NULL,
    q_r_over_q_star_rd    REAL,
    ls12_largest_fraction REAL,
    fragments             INTEGER NOT NULL
);

-- The results stored before this table: every summary whose figures are numbers (a summary
-- with holes gets no row and is counted `unreadable` by the statistics).
INSERT INTO result_summaries
SELECT r.job_id,
       json_extract(r.result, '$.model'),
       json_extract(r.result, '$.summary.outcome_class'),
       json_extract(r.result, '$.summary.v_over_v_esc'),
       json_extract(r.result, '$.summary.impact_angle_deg'),
       json_extract(r.result, '$.summary.water_retention'),
       json_extract(r.result, '$.summary.largest_fraction'),
       json_extract(r.result, '$.summary.q_r_over_q_star_rd'),
       json_extract(r.result, '$.summary.ls12_largest_fraction'),
       json_extract(r.result, '$.summary.fragments')
FROM results r JOIN jobs j ON j.id = r.job_id
WHERE j.status = 'done'
  AND json_type(r.result, '$.summary.outcome_class') = 'text'
  AND json_type(r.result, '$.summary.v_over_v_esc') IN ('real', 'integer')
  AND json_type(r.result, '$.summary.impact_angle_deg') IN ('real', 'integer')
  AND json_type(r.result, '$.summary.largest_fraction') IN ('real', 'integer')
  AND json_type(r.result, '$.summary.fragments') = 'integer'
  AND coalesce(json_type(r.result, '$.summary.water_retention'), 'null') IN ('real', 'integer', 'null')
  AND coalesce(json_type(r.result, '$.summary.q_r_over_q_star_rd'), 'null') IN ('real', 'integer', 'null')
  AND coalesce(json_type(r.result, '$.summary.ls12_largest_fraction'), 'null') IN ('real', 'integer', 'null');
