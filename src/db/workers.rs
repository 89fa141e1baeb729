//! The `worker_processes` table: which worker processes are on the store now. Each process
//! with workers writes its row at start, renews it with every round of its reaper (as often as
//! the jobs' heartbeats) and removes it when it stops; a row whose process died expires and the
//! next reaper, in any process, removes it. `/metrics` reads the live rows by host.

use super::{now_ms, with_pool, Pool};
use std::time::Duration;

/// A worker process as it announces itself.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Presence {
    /// `host:pid`, or the `--name` of a `collide worker`.
    pub name: String,
    pub host: String,
    /// Jobs it runs at once (`--workers`).
    pub slots: i64,
    pub threads_per_job: i64,
}

/// The live worker processes of one host.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostWorkers {
    pub host: String,
    pub processes: i64,
    pub slots: i64,
}

/// Writes (or renews) the process's row, live for `lease` from now; `started` is when the
/// process started, kept across renewals.
pub async fn announce(pool: &Pool, p: &Presence, started: i64, lease: Duration) -> sqlx::Result<()> {
    let expires = now_ms() + lease.as_millis() as i64;
    with_pool!(pool, db => {
        sqlx::query(
            "INSERT INTO worker_processes (name, host, slots, threads_per_job, started_at, expires_at)
             VALUES ($1, $2, $3, $4, $5, $6)
             ON CONFLICT (name) DO UPDATE SET host = excluded.host, slots = excluded.slots,
                 threads_per_job = excluded.threads_per_job, started_at = excluded.started_at,
                 expires_at = excluded.expires_at",
        )
        .bind(&p.name)
        .bind(&p.host)
        .bind(p.slots)
        .bind(p.threads_per_job)
        .bind(started)
        .bind(expires)
        .execute(db)
        .await
        .map(|_| ())
    })
}

/// Removes the process's row (it stops).
pub async fn leave(pool: &Pool, name: &str) -> sqlx::Result<()> {
    with_pool!(pool, db => {
        sqlx::query("DELETE FROM worker_processes WHERE name = $1").bind(name).execute(db).await.map(|_| ())
    })
}

/// Removes the rows of processes that stopped renewing them; returns their names.
pub async fn remove_expired(pool: &Pool) -> sqlx::Result<Vec<String>> {
    with_pool!(pool, db => {
        sqlx::query_scalar("DELETE FROM worker_processes WHERE expires_at < $1 RETURNING name")
            .bind(now_ms())
            .fetch_all(db)
            .await
    })
}

/// The live processes and their slots, by host, in the hosts' order.
pub async fn by_host(pool: &Pool) -> sqlx::Result<Vec<HostWorkers>> {
    let rows: Vec<(String, i64, i64)> = with_pool!(pool, db => {
        sqlx::query_as(
            "SELECT host, count(*), CAST(sum(slots) AS BIGINT) FROM worker_processes
             WHERE expires_at >= $1 GROUP BY host ORDER BY host",
        )
        .bind(now_ms())
        .fetch_all(db)
        .await?
    });
    Ok(rows.into_iter().map(|(host, processes, slots)| HostWorkers { host, processes, slots }).collect())
}
