//! The `results` table: exactly one result per job (its primary key is the job), written in
//! the same transaction that marks the job done.

use sqlx::SqlitePool;
use uuid::Uuid;

/// The stored result JSON of a job, as text.
pub async fn get(pool: &SqlitePool, job: Uuid) -> sqlx::Result<Option<String>> {
    sqlx::query_scalar("SELECT result FROM results WHERE job_id = ?")
        .bind(job.to_string())
        .fetch_optional(pool)
        .await
}

pub async fn count(pool: &SqlitePool) -> sqlx::Result<i64> {
    sqlx::query_scalar("SELECT count(*) FROM results").fetch_one(pool).await
}

/// Which results `/v1/statistics` aggregates.
#[derive(Clone, Debug, Default)]
pub struct Scope {
    pub batch: Option<Uuid>,
    pub campaign: Option<String>,
    /// The model that answered (the result's `/model`).
    pub answered_by: Option<String>,
}

/// The `summary` of every done job in scope (as JSON text), and the number of `no_contact`
/// jobs in scope.
pub async fn summaries(pool: &SqlitePool, scope: &Scope) -> sqlx::Result<(Vec<String>, i64)> {
    let mut q = sqlx::QueryBuilder::<sqlx::Sqlite>::new(
        "SELECT j.status, json_extract(r.result, '$.summary') FROM jobs j
         JOIN batches b ON b.id = j.batch_id
         LEFT JOIN results r ON r.job_id = j.id
         WHERE j.status IN ('done', 'no_contact')",
    );
    if let Some(batch) = scope.batch {
        q.push(" AND b.id = ").push_bind(batch.to_string());
    }
    if let Some(campaign) = &scope.campaign {
        q.push(" AND b.campaign = ").push_bind(campaign.clone());
    }
    if let Some(model) = &scope.answered_by {
        q.push(" AND json_extract(r.result, '$.model') = ").push_bind(model.clone());
    }
    let rows: Vec<(String, Option<String>)> = q.build_query_as().fetch_all(pool).await?;
    let mut summaries = Vec::new();
    let mut no_contact = 0;
    for (status, summary) in rows {
        match (status.as_str(), summary) {
            ("no_contact", _) => no_contact += 1,
            (_, Some(s)) => summaries.push(s),
            (_, None) => {}
        }
    }
    Ok((summaries, no_contact))
}

/// One record's answer, for `GET /v1/results`: the batch's record at `idx`, the job that
/// answers it and that job's result (None until done).
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct RecordAnswer {
    pub batch_seq: i64,
    pub batch_id: String,
    pub idx: i64,
    pub job_id: String,
    pub encounter_id: String,
    pub status: String,
    pub error: Option<String>,
    pub result: Option<String>,
}

/// Which records `GET /v1/results` lists: one batch's, a campaign's, or all.
#[derive(Clone, Debug, Default)]
pub struct Listing {
    pub batch: Option<Uuid>,
    pub campaign: Option<String>,
}

/// Up to `limit` answers in scope after `after` (a batch's sequence number and a record
/// index), in batch order and then record order.
pub async fn answers(
    pool: &SqlitePool,
    scope: &Listing,
    after: Option<(i64, i64)>,
    limit: u32,
) -> sqlx::Result<Vec<RecordAnswer>> {
    let mut q = sqlx::QueryBuilder::<sqlx::Sqlite>::new(
        "SELECT b.seq AS batch_seq, b.id AS batch_id, br.idx, j.id AS job_id, j.encounter_id, j.status,
                j.error, r.result
         FROM batch_records br
         JOIN batches b ON b.id = br.batch_id
         JOIN jobs j ON j.id = br.job_id
         LEFT JOIN results r ON r.job_id = j.id
         WHERE 1 = 1",
    );
    if let Some(batch) = scope.batch {
        q.push(" AND b.id = ").push_bind(batch.to_string());
    }
    if let Some(campaign) = &scope.campaign {
        q.push(" AND b.campaign = ").push_bind(campaign.clone());
    }
    if let Some((seq, idx)) = after {
        q.push(" AND (b.seq > ").push_bind(seq);
        q.push(" OR (b.seq = ").push_bind(seq).push(" AND br.idx > ").push_bind(idx).push("))");
    }
    q.push(" ORDER BY b.seq, br.idx LIMIT ").push_bind(i64::from(limit));
    q.build_query_as().fetch_all(pool).await
}
