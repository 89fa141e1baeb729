//! The `batches` table, and the submission transaction that writes a batch with its jobs.

use super::jobs::JobStatus;
use super::{now_ms, with_pool, BeginWrite, Dialect, Pool};
use crate::job::RunSettings;
use uuid::Uuid;

/// A batch about to be stored.
#[derive(Clone, Debug)]
pub struct NewBatch {
    pub id: Uuid,
    /// The caller that sent it (`api::auth::Caller::owner`); its Idempotency-Keys are its own.
    pub owner: String,
    pub name: Option<String>,
    pub campaign: Option<String>,
    pub run: RunSettings,
    pub idempotency_key: Option<String>,
    pub body_sha256: String,
    pub warnings: Vec<String>,
}

/// One job of a new batch: queued, or answered at submission with its result. Record and
/// result are held as the text they are stored as, not as JSON trees (several times larger):
/// a batch of 10,000 answered records holds this many until its transaction.
#[derive(Clone, Debug)]
pub struct NewJob {
    pub id: Uuid,
    pub encounter_id: String,
    pub record: String,
    pub status: JobStatus,
    pub result: Option<NewResult>,
}

/// A result as stored: its text, and its summary row (`result_summaries`) when it has one.
#[derive(Clone, Debug)]
pub struct NewResult {
    pub text: String,
    pub model: Option<String>,
    pub summary: Option<super::results::SummaryRow>,
}

impl NewResult {
    pub fn of(result: &serde_json::Value) -> Self {
        Self {
            text: result.to_string(),
            model: result.get("model").and_then(|m| m.as_str()).map(str::to_owned),
            summary: super::results::SummaryRow::of(result),
        }
    }
}

/// What became of a submission.
#[derive(Clone, Debug, PartialEq)]
pub enum Submission {
    Created,
    /// The Idempotency-Key was seen before with the same body: this is its batch.
    Replayed(Uuid),
    /// The Idempotency-Key was seen before with another body.
    KeyConflict(Uuid),
    /// Storing the batch would queue more than the limit allows.
    QueueFull {
        queued: i64,
    },
}

/// A stored batch.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct BatchRow {
    pub id: String,
    pub owner: String,
    pub name: Option<String>,
    pub campaign: Option<String>,
    pub run: String,
    pub warnings: String,
    pub created_at: i64,
}

/// Stores the batch and its jobs (and the results of those answered at submission) in one
/// write transaction, or nothing. `record_jobs` names the job that answers each record, in
/// record order. On PostgreSQL the submissions of all API processes take turns (a
/// transaction-scoped advisory lock), so that the queue bound and the Idempotency-Key check
/// hold across processes as SQLite's single writer makes them hold.
pub async fn submit(
    pool: &Pool,
    batch: &NewBatch,
    jobs: &[NewJob],
    record_jobs: &[Uuid],
    max_queue: usize,
) -> sqlx::Result<Submission> {
    let dialect = pool.dialect();
    let batch_id = batch.id.to_string();
    let now = now_ms();
    with_pool!(pool, p => {
        let mut tx = p.begin_write().await?;
        if dialect == Dialect::Postgres {
            sqlx::query("SELECT pg_advisory_xact_lock($1)").bind(SUBMISSION_LOCK).execute(&mut *tx).await?;
        }
        if let Some(key) = &batch.idempotency_key {
            let seen: Option<(String, Option<String>)> = sqlx::query_as(
                "SELECT id, body_sha256 FROM batches WHERE owner = $1 AND caller_idempotency_key = $2",
            )
            .bind(&batch.owner)
            .bind(key)
            .fetch_optional(&mut *tx)
            .await?;
            if let Some((id, sha)) = seen {
                let id = Uuid::parse_str(&id).expect("stored batch ids are UUIDs");
                return Ok(if sha.as_deref() == Some(batch.body_sha256.as_str()) {
                    Submission::Replayed(id)
                } else {
                    Submission::KeyConflict(id)
                });
            }
        }
        let new_queued = jobs.iter().filter(|j| j.status == JobStatus::Queued).count() as i64;
        if new_queued > 0 {
            let queued: i64 = sqlx::query_scalar("SELECT count(*) FROM jobs WHERE status = 'queued'")
                .fetch_one(&mut *tx)
                .await?;
            if queued + new_queued > max_queue as i64 {
                return Ok(Submission::QueueFull { queued });
            }
        }
        sqlx::query(
            "INSERT INTO batches (id, owner, name, campaign, run, model, caller_idempotency_key, body_sha256, warnings, created_at)
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10)",
        )
        .bind(&batch_id)
        .bind(&batch.owner)
        .bind(&batch.name)
        .bind(&batch.campaign)
        .bind(serde_json::to_string(&batch.run).expect("run settings serialise"))
        .bind(batch.run.model.as_str())
        .bind(&batch.idempotency_key)
        .bind(&batch.body_sha256)
        .bind(serde_json::to_string(&batch.warnings).expect("strings serialise"))
        .bind(now)
        .execute(&mut *tx)
        .await?;
        for job in jobs {
            let job_id = job.id.to_string();
            let finished = (job.status != JobStatus::Queued).then_some(now);
            sqlx::query(
                "INSERT INTO jobs (id, batch_id, encounter_id, record, status, progress, created_at, finished_at, updated_at)
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
            )
            .bind(&job_id)
            .bind(&batch_id)
            .bind(&job.encounter_id)
            .bind(&job.record)
            .bind(job.status.as_str())
            .bind(if finished.is_some() { 1.0 } else { 0.0 })
            .bind(now)
            .bind(finished)
            .bind(now)
            .execute(&mut *tx)
            .await?;
            if let Some(result) = &job.result {
                sqlx::query("INSERT INTO results (job_id, result, created_at) VALUES ($1, $2, $3)")
                    .bind(&job_id)
                    .bind(&result.text)
                    .bind(now)
                    .execute(&mut *tx)
                    .await?;
                if let (JobStatus::Done, Some(row)) = (job.status, &result.summary) {
                    super::results::insert_summary_row!(tx, job_id.as_str(), result.model.as_deref(), row)?;
                }
            }
        }
        for (index, job) in record_jobs.iter().enumerate() {
            sqlx::query("INSERT INTO batch_records (batch_id, idx, job_id) VALUES ($1, $2, $3)")
                .bind(&batch_id)
                .bind(index as i64)
                .bind(job.to_string())
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
        Ok(Submission::Created)
    })
}

/// The advisory lock PostgreSQL submissions take in turn: any fixed number, here "collide" in
/// ASCII.
const SUBMISSION_LOCK: i64 = 0x0063_6f6c_6c69_6465;

/// The job that answers each record of a batch, in record order.
pub async fn record_jobs(pool: &Pool, id: Uuid) -> sqlx::Result<Vec<Uuid>> {
    let rows: Vec<String> = with_pool!(pool, p => {
        sqlx::query_scalar("SELECT job_id FROM batch_records WHERE batch_id = $1 ORDER BY idx")
            .bind(id.to_string())
            .fetch_all(p)
            .await?
    });
    Ok(rows.iter().map(|j| Uuid::parse_str(j).expect("stored job ids are UUIDs")).collect())
}

pub async fn get(pool: &Pool, id: Uuid) -> sqlx::Result<Option<BatchRow>> {
    with_pool!(pool, p => {
        sqlx::query_as("SELECT id, owner, name, campaign, run, warnings, created_at FROM batches WHERE id = $1")
            .bind(id.to_string())
            .fetch_optional(p)
            .await
    })
}

/// Jobs of a batch by status, with the summed progress of each status.
pub async fn status_counts(pool: &Pool, id: Uuid) -> sqlx::Result<Vec<(String, i64, f64)>> {
    with_pool!(pool, p => {
        sqlx::query_as(
            "SELECT status, count(*), CAST(sum(progress) AS DOUBLE PRECISION) FROM jobs WHERE batch_id = $1 GROUP BY status",
        )
        .bind(id.to_string())
        .fetch_all(p)
        .await
    })
}
