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
