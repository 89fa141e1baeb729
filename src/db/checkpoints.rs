//! The running jobs' saved states in the store (`checkpoints`): the bytes of the checkpoint
//! file a run writes (`src/output/checkpoint.rs`), so that another process — on another
//! machine once the store is shared — resumes the job from where it was
//! (`worker::checkpoints`). A state is written only under the attempt that holds the job, and is
//! at most [`MAX_CHECKPOINT_BYTES`].

use super::jobs::Lease;
use super::{now_ms, with_pool, Pool};

/// The largest state the store takes: 512 MiB, below SQLite's default 1e9-byte limit on a value
/// and PostgreSQL's 1 GB on a `bytea` (which also bounds a message to the server). A
/// 20,000-particle run saves a few MB; a state beyond the bound stays in the worker's own file
/// (it still resumes there) and is logged.
pub const MAX_CHECKPOINT_BYTES: usize = 512 << 20;

/// Stores `state` as the job's checkpoint; false (nothing stored) when the lease is stale.
pub async fn save(pool: &Pool, l: &Lease, state: &[u8]) -> sqlx::Result<bool> {
    let now = now_ms();
    let r = with_pool!(pool, p => {
        sqlx::query(
            "INSERT INTO checkpoints (job_id, attempt, state, bytes, saved_at)
             SELECT id, attempts, $1, $2, $3 FROM jobs WHERE id = $4 AND attempts = $5 AND status = 'running'
             ON CONFLICT (job_id) DO UPDATE SET
                 attempt = excluded.attempt, state = excluded.state, bytes = excluded.bytes, saved_at = excluded.saved_at",
        )
        .bind(state)
        .bind(state.len() as i64)
        .bind(now)
        .bind(&l.job)
        .bind(l.attempt)
        .execute(p)
        .await?
        .rows_affected()
    });
    Ok(r == 1)
}

/// The job's stored state, if it has one.
pub async fn load(pool: &Pool, job: &str) -> sqlx::Result<Option<Vec<u8>>> {
    with_pool!(pool, p => {
        sqlx::query_scalar("SELECT state FROM checkpoints WHERE job_id = $1").bind(job).fetch_optional(p).await
    })
}

/// Removes the job's stored state.
pub async fn remove(pool: &Pool, job: &str) -> sqlx::Result<()> {
    with_pool!(pool, p => {
        sqlx::query("DELETE FROM checkpoints WHERE job_id = $1").bind(job).execute(p).await.map(|_| ())
    })
}

/// Removes the states of jobs that are neither queued nor running (a process that died between
/// a job's final write and the removal leaves one).
pub async fn remove_ended(pool: &Pool) -> sqlx::Result<u64> {
    with_pool!(pool, p => {
        let r = sqlx::query(
            "DELETE FROM checkpoints WHERE job_id IN (SELECT id FROM jobs WHERE status NOT IN ('queued', 'running'))",
        )
        .execute(p)
        .await?;
        Ok(r.rows_affected())
    })
}
