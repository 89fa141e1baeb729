//! The `jobs` table: the queue. Every write of a worker names the job *and* the attempt it was
//! claimed under, and only applies while the job is still `running` under that attempt; a
//! worker that lost its lease (and so its claim) can no longer change the job.

use super::{now_ms, with_pool, BeginWrite, Dialect, Pool};
use sqlx::QueryBuilder;
use std::time::Duration;
use uuid::Uuid;

pub use crate::job::JobStatus;

/// A job as stored (without its record).
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct JobRow {
    pub seq: i64,
    pub id: String,
    pub batch_id: String,
    pub encounter_id: String,
    pub status: String,
    pub progress: f64,
    pub attempts: i64,
    pub requeues: i64,
    pub error: Option<String>,
    pub created_at: i64,
    pub started_at: Option<i64>,
    pub finished_at: Option<i64>,
    pub updated_at: i64,
    /// The caller whose batch holds the job (`batches.owner`).
    pub owner: String,
}

impl JobRow {
    pub fn status(&self) -> JobStatus {
        JobStatus::parse(&self.status).expect("the schema's CHECK admits only known statuses")
    }
}

/// A job's columns and its batch's owner, from [`FROM_JOBS`].
const COLUMNS: &str =
    "j.seq, j.id, j.batch_id, j.encounter_id, j.status, j.progress, j.attempts, j.requeues, \
     j.error, j.created_at, j.started_at, j.finished_at, j.updated_at, b.owner";
const FROM_JOBS: &str = "jobs j JOIN batches b ON b.id = j.batch_id";

/// A job a worker has claimed: its input, and the attempt its writes must carry.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct Claimed {
    pub id: String,
    pub batch_id: String,
    pub encounter_id: String,
    pub record: String,
    pub attempts: i64,
    pub run: String,
}

pub async fn get(pool: &Pool, id: Uuid) -> sqlx::Result<Option<JobRow>> {
    let sql = format!("SELECT {COLUMNS} FROM {FROM_JOBS} WHERE j.id = $1");
    with_pool!(pool, p => sqlx::query_as(&sql).bind(id.to_string()).fetch_optional(p).await)
}

/// Filters of a listing; `after` is the job the previous page ended with.
#[derive(Clone, Debug, Default)]
pub struct ListFilter {
    pub batch: Option<Uuid>,
    pub status: Option<JobStatus>,
    /// Only the jobs of this caller's batches (`Caller::scope`).
    pub owner: Option<String>,
    pub after: Option<Uuid>,
    pub limit: u32,
}

/// Jobs in creation order, one more than `limit` so the caller knows whether a page follows.
/// None when the cursor names no job.
pub async fn list(pool: &Pool, f: &ListFilter) -> sqlx::Result<Option<Vec<JobRow>>> {
    let after_seq = match f.after {
        None => 0,
        Some(id) => {
            let seq: Option<i64> = with_pool!(pool, p => {
                sqlx::query_scalar("SELECT seq FROM jobs WHERE id = $1").bind(id.to_string()).fetch_optional(p).await?
            });
            match seq {
                Some(seq) => seq,
                None => return Ok(None),
            }
        }
    };
    with_pool!(pool, p => {
        let mut q = QueryBuilder::new(format!("SELECT {COLUMNS} FROM {FROM_JOBS} WHERE j.seq > "));
        q.push_bind(after_seq);
        if let Some(batch) = f.batch {
            q.push(" AND j.batch_id = ").push_bind(batch.to_string());
        }
        if let Some(status) = f.status {
            q.push(" AND j.status = ").push_bind(status.as_str());
        }
        if let Some(owner) = &f.owner {
            q.push(" AND b.owner = ").push_bind(owner.clone());
        }
        q.push(" ORDER BY j.seq LIMIT ").push_bind(i64::from(f.limit) + 1);
        Ok(Some(q.build_query_as().fetch_all(p).await?))
    })
}

/// The ids, encounter ids and statuses of a batch's jobs, in creation order.
pub async fn of_batch(pool: &Pool, batch: Uuid) -> sqlx::Result<Vec<(String, String, String)>> {
    with_pool!(pool, p => {
        sqlx::query_as("SELECT id, encounter_id, status FROM jobs WHERE batch_id = $1 ORDER BY seq")
            .bind(batch.to_string())
            .fetch_all(p)
            .await
    })
}

/// Jobs per status over the whole store.
pub async fn counts(pool: &Pool) -> sqlx::Result<Vec<(String, i64)>> {
    with_pool!(pool, p => sqlx::query_as("SELECT status, count(*) FROM jobs GROUP BY status").fetch_all(p).await)
}

/// Running jobs per worker process (the part of `jobs.worker` before its `/index`), in the
/// processes' order.
pub async fn running_by_worker(pool: &Pool) -> sqlx::Result<Vec<(String, i64)>> {
    let slots: Vec<(Option<String>, i64)> = with_pool!(pool, p => {
        sqlx::query_as("SELECT worker, count(*) FROM jobs WHERE status = 'running' GROUP BY worker")
            .fetch_all(p)
            .await?
    });
    let mut processes = std::collections::BTreeMap::<String, i64>::new();
    for (worker, n) in slots {
        let worker = worker.unwrap_or_default();
        let process = worker.split_once('/').map_or(worker.as_str(), |(process, _)| process);
        *processes.entry(process.to_owned()).or_default() += n;
    }
    Ok(processes.into_iter().collect())
}

/// Claims the next queued job, fair across batches: the batch whose last turn is longest past
/// (batches never served first, oldest of them first), and within it the oldest queued job.
/// So N batches share the workers round-robin, and a new small batch is not stuck behind a
/// large old one. The job itself changes state in one `UPDATE … RETURNING`; the batch's turn
/// (a claim counter, not a clock, so claims in the same millisecond still rotate) is stamped in
/// the same transaction.
///
/// On PostgreSQL, where workers in several processes claim at once, the job is picked with
/// `FOR UPDATE SKIP LOCKED`: a job another claim has locked is passed over for the next in the
/// same order, so claims never wait on each other and never take one job twice. `worker`
/// names the claimer (stored in `jobs.worker`).
pub async fn claim(pool: &Pool, lease: Duration, worker: &str) -> sqlx::Result<Option<Claimed>> {
    let now = now_ms();
    let (pick, next_turn) = match pool.dialect() {
        Dialect::Sqlite => (
            "SELECT j.seq FROM jobs j
             WHERE j.status = 'queued' AND j.batch_id = (
                 SELECT b.id FROM batches b
                 WHERE EXISTS (SELECT 1 FROM jobs q WHERE q.batch_id = b.id AND q.status = 'queued')
                 ORDER BY b.last_claim ASC NULLS FIRST, b.seq ASC LIMIT 1)
             ORDER BY j.seq LIMIT 1",
            "(SELECT coalesce(max(last_claim), 0) + 1 FROM batches)",
        ),
        Dialect::Postgres => (
            "SELECT j.seq FROM jobs j JOIN batches b ON b.id = j.batch_id
             WHERE j.status = 'queued'
             ORDER BY b.last_claim ASC NULLS FIRST, b.seq ASC, j.seq ASC
             LIMIT 1 FOR UPDATE OF j SKIP LOCKED",
            "nextval('claim_turns')",
        ),
    };
    let take = format!(
        "UPDATE jobs
         SET status = 'running', attempts = attempts + 1, progress = 0, lease_expires_at = $1,
             started_at = coalesce(started_at, $2), updated_at = $2, worker = $3
         WHERE seq = ({pick}) AND status = 'queued'
         RETURNING id, batch_id, encounter_id, record, attempts,
             (SELECT run FROM batches WHERE batches.id = jobs.batch_id) AS run"
    );
    let stamp = format!("UPDATE batches SET last_claim = {next_turn} WHERE id = $1");
    with_pool!(pool, p => {
        let mut tx = p.begin_write().await?;
        let claimed: Option<Claimed> = sqlx::query_as(&take)
            .bind(now + lease.as_millis() as i64)
            .bind(now)
            .bind(worker)
            .fetch_optional(&mut *tx)
            .await?;
        if let Some(c) = &claimed {
            sqlx::query(&stamp).bind(&c.batch_id).execute(&mut *tx).await?;
        }
        tx.commit().await?;
        Ok(claimed)
    })
}

/// The claim a worker's writes carry.
#[derive(Clone, Debug)]
pub struct Lease {
    pub job: String,
    pub attempt: i64,
}

/// Writes progress and renews the lease; false when the claim is no longer the job's (it was
/// cancelled, or its lease expired and it was claimed again).
pub async fn heartbeat(pool: &Pool, l: &Lease, progress: f64, lease: Duration) -> sqlx::Result<bool> {
    let now = now_ms();
    let r = with_pool!(pool, p => {
        sqlx::query(
            "UPDATE jobs SET progress = $1, lease_expires_at = $2, updated_at = $3
             WHERE id = $4 AND attempts = $5 AND status = 'running'",
        )
        .bind(progress.clamp(0.0, 1.0))
        .bind(now + lease.as_millis() as i64)
        .bind(now)
        .bind(&l.job)
        .bind(l.attempt)
        .execute(p)
        .await?
        .rows_affected()
    });
    Ok(r == 1)
}

/// Stores the result and marks the job done, in one transaction; false (and nothing stored)
/// when the claim is stale.
pub async fn complete(pool: &Pool, l: &Lease, result: &serde_json::Value) -> sqlx::Result<bool> {
    let now = now_ms();
    let summary = super::results::SummaryRow::of(result);
    let model = result.get("model").and_then(|m| m.as_str());
    with_pool!(pool, p => {
        let mut tx = p.begin_write().await?;
        let r = sqlx::query(
            "UPDATE jobs SET status = 'done', progress = 1, lease_expires_at = NULL, finished_at = $1, updated_at = $1
             WHERE id = $2 AND attempts = $3 AND status = 'running'",
        )
        .bind(now)
        .bind(&l.job)
        .bind(l.attempt)
        .execute(&mut *tx)
        .await?;
        if r.rows_affected() != 1 {
            return Ok(false);
        }
        sqlx::query("INSERT INTO results (job_id, result, created_at) VALUES ($1, $2, $3)")
            .bind(&l.job)
            .bind(result.to_string())
            .bind(now)
            .execute(&mut *tx)
            .await?;
        if let Some(row) = &summary {
            super::results::insert_summary_row!(tx, l.job.as_str(), model, row)?;
        }
        tx.commit().await?;
        Ok(true)
    })
}

/// Marks the job failed with `reason`; false when the claim is stale.
pub async fn fail(pool: &Pool, l: &Lease, reason: &str) -> sqlx::Result<bool> {
    let now = now_ms();
    let r = with_pool!(pool, p => {
        sqlx::query(
            "UPDATE jobs SET status = 'failed', error = $1, lease_expires_at = NULL, finished_at = $2, updated_at = $2
             WHERE id = $3 AND attempts = $4 AND status = 'running'",
        )
        .bind(reason)
        .bind(now)
        .bind(&l.job)
        .bind(l.attempt)
        .execute(p)
        .await?
        .rows_affected()
    });
    Ok(r == 1)
}

/// An attempt that died (a panic): the job goes back to the queue, or fails with `reason`
/// once it has had `max_attempts`. Returns the new status, None when the claim is stale.
pub async fn attempt_lost(
    pool: &Pool,
    l: &Lease,
    reason: &str,
    max_attempts: u32,
) -> sqlx::Result<Option<JobStatus>> {
    let now = now_ms();
    let status: Option<String> = with_pool!(pool, p => {
        sqlx::query_scalar(
            "UPDATE jobs SET
                 status = CASE WHEN attempts - requeues >= $1 THEN 'failed' ELSE 'queued' END,
                 error = CASE WHEN attempts - requeues >= $1 THEN $2 ELSE NULL END,
                 finished_at = CASE WHEN attempts - requeues >= $1 THEN $3 ELSE NULL END,
                 progress = CASE WHEN attempts - requeues >= $1 THEN progress ELSE 0 END,
                 lease_expires_at = NULL, updated_at = $3
             WHERE id = $4 AND attempts = $5 AND status = 'running'
             RETURNING status",
        )
        .bind(i64::from(max_attempts))
        .bind(format!("{reason} (in each of {max_attempts} attempts)"))
        .bind(now)
        .bind(&l.job)
        .bind(l.attempt)
        .fetch_optional(p)
        .await?
    });
    Ok(status.as_deref().and_then(JobStatus::parse))
}

/// Puts a running job back in the queue (a graceful shutdown), counting the requeue so that
/// the claim does not count as a crash; false when the claim is stale.
pub async fn requeue(pool: &Pool, l: &Lease) -> sqlx::Result<bool> {
    let r = with_pool!(pool, p => {
        sqlx::query(
            "UPDATE jobs SET status = 'queued', progress = 0, lease_expires_at = NULL, requeues = requeues + 1,
                 updated_at = $1
             WHERE id = $2 AND attempts = $3 AND status = 'running'",
        )
        .bind(now_ms())
        .bind(&l.job)
        .bind(l.attempt)
        .execute(p)
        .await?
        .rows_affected()
    });
    Ok(r == 1)
}

/// Jobs whose lease ran out (their worker died or stalled): back to the queue, or failed once
/// they have had `max_attempts`. Returns (id, new status, attempts) of each. Reapers in several
/// processes may run at once: each expired job is taken back by exactly one (the second
/// `UPDATE` finds it no longer running).
pub async fn requeue_expired(pool: &Pool, max_attempts: u32) -> sqlx::Result<Vec<(String, String, i64)>> {
    let now = now_ms();
    with_pool!(pool, p => {
        sqlx::query_as(
            "UPDATE jobs SET
                 status = CASE WHEN attempts - requeues >= $1 THEN 'failed' ELSE 'queued' END,
                 error = CASE WHEN attempts - requeues >= $1
                     THEN 'the worker stopped renewing its lease in each of ' || (attempts - requeues) || ' attempts (it died or stalled)'
                     ELSE NULL END,
                 finished_at = CASE WHEN attempts - requeues >= $1 THEN $2 ELSE NULL END,
                 progress = CASE WHEN attempts - requeues >= $1 THEN progress ELSE 0 END,
                 lease_expires_at = NULL, updated_at = $2
             WHERE status = 'running' AND lease_expires_at < $2
             RETURNING id, status, attempts",
        )
        .bind(i64::from(max_attempts))
        .bind(now)
        .fetch_all(p)
        .await
    })
}

/// What a cancel request found.
#[derive(Clone, Debug, PartialEq)]
pub enum Cancel {
    /// It was queued or running, and is now canceled.
    Canceled {
        was: JobStatus,
    },
    Finished(JobStatus),
    NotFound,
}

pub async fn cancel(pool: &Pool, id: Uuid) -> sqlx::Result<Cancel> {
    let find = format!("SELECT status FROM jobs WHERE id = $1{}", pool.dialect().for_update());
    let now = now_ms();
    with_pool!(pool, p => {
        let mut tx = p.begin_write().await?;
        let status: Option<String> =
            sqlx::query_scalar(&find).bind(id.to_string()).fetch_optional(&mut *tx).await?;
        let Some(status) = status.as_deref().and_then(JobStatus::parse) else {
            return Ok(Cancel::NotFound);
        };
        if status.is_final() {
            return Ok(Cancel::Finished(status));
        }
        sqlx::query(
            "UPDATE jobs SET status = 'canceled', lease_expires_at = NULL, finished_at = $1, updated_at = $1 WHERE id = $2",
        )
        .bind(now)
        .bind(id.to_string())
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(Cancel::Canceled { was: status })
    })
}

/// Cancels every queued or running job of a batch; returns (id, previous status) of each.
pub async fn cancel_batch(pool: &Pool, batch: Uuid) -> sqlx::Result<Vec<(String, JobStatus)>> {
    let find = format!(
        "SELECT id, status FROM jobs WHERE batch_id = $1 AND status IN ('queued', 'running'){}",
        pool.dialect().for_update()
    );
    let now = now_ms();
    let open: Vec<(String, String)> = with_pool!(pool, p => {
        let mut tx = p.begin_write().await?;
        let open = sqlx::query_as(&find).bind(batch.to_string()).fetch_all(&mut *tx).await?;
        sqlx::query(
            "UPDATE jobs SET status = 'canceled', lease_expires_at = NULL, finished_at = $1, updated_at = $1
             WHERE batch_id = $2 AND status IN ('queued', 'running')",
        )
        .bind(now)
        .bind(batch.to_string())
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        open
    });
    Ok(open
        .into_iter()
        .map(|(id, s)| (id, JobStatus::parse(&s).expect("the schema's CHECK admits only known statuses")))
        .collect())
}
