//! [`Store`]: the one interface the API and the workers talk to — batches, jobs, results,
//! checkpoints and statistics — with typed rows (statuses as [`JobStatus`], ids as UUIDs).
//! Behind it is SQLite's file or a PostgreSQL database ([`super::Location`]); the tables'
//! modules hold the SQL, written once for both. Nothing outside `db` sees a connection pool.

use super::batches::{self, BatchRow, NewBatch, NewJob, Submission};
use super::jobs::{self, Cancel, Claimed, JobRow, JobStatus, Lease, ListFilter};
use super::results::{self, Listing, RecordAnswer, Scope, Summaries};
use super::workers::{self, HostWorkers, Presence};
use super::{checkpoints, Connection, Location, Pool};
use std::time::Duration;
use uuid::Uuid;

/// The store (module docs). Cheap to clone: it shares its connections.
#[derive(Clone, Debug)]
pub struct Store {
    pool: Pool,
}

/// A batch's jobs in one status: how many, and their summed progress.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StatusCount {
    pub status: JobStatus,
    pub jobs: i64,
    pub progress: f64,
}

/// A batch's job, as the batch view lists it.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchJob {
    pub id: Uuid,
    pub encounter_id: String,
    pub status: JobStatus,
}

/// A job the reaper took back from an expired lease.
#[derive(Clone, Debug, PartialEq)]
pub struct Expired {
    pub id: String,
    /// `queued` again, or `failed` with no attempts left.
    pub status: JobStatus,
    pub attempts: i64,
}

fn status_of(s: &str) -> JobStatus {
    JobStatus::parse(s).expect("the schema's CHECK admits only known statuses")
}

impl Store {
    /// The API's store at `location`, created (an SQLite file) and migrated if needed
    /// ([`super::open`]).
    pub async fn open(location: &Location) -> anyhow::Result<Self> {
        Ok(Store { pool: super::open(location).await? })
    }

    /// The workers' store at the same place, with connections of their own
    /// ([`super::open_for_workers`]).
    pub async fn open_for_workers(location: &Location, workers: usize) -> anyhow::Result<Self> {
        Ok(Store { pool: super::open_for_workers(location, workers).await? })
    }

    pub async fn close(&self) {
        self.pool.close().await
    }

    /// The connection settings, for the start-up log and `/healthz`.
    pub async fn connection(&self) -> sqlx::Result<Connection> {
        super::connection(&self.pool).await
    }

    /// `sqlite` or `postgres`.
    pub fn backend(&self) -> &'static str {
        match self.pool.dialect() {
            super::Dialect::Sqlite => "sqlite",
            super::Dialect::Postgres => "postgres",
        }
    }

    /// Whether the store takes writes now (`/healthz`).
    pub async fn writable(&self) -> Result<(), String> {
        super::writable(&self.pool).await
    }

    // Batches.

    pub async fn submit(
        &self,
        batch: &NewBatch,
        jobs: &[NewJob],
        record_jobs: &[Uuid],
        max_queue: usize,
    ) -> sqlx::Result<Submission> {
        batches::submit(&self.pool, batch, jobs, record_jobs, max_queue).await
    }

    pub async fn batch(&self, id: Uuid) -> sqlx::Result<Option<BatchRow>> {
        batches::get(&self.pool, id).await
    }

    pub async fn record_jobs(&self, batch: Uuid) -> sqlx::Result<Vec<Uuid>> {
        batches::record_jobs(&self.pool, batch).await
    }

    pub async fn status_counts(&self, batch: Uuid) -> sqlx::Result<Vec<StatusCount>> {
        Ok(batches::status_counts(&self.pool, batch)
            .await?
            .into_iter()
            .map(|(status, jobs, progress)| StatusCount { status: status_of(&status), jobs, progress })
            .collect())
    }

    pub async fn batch_jobs(&self, batch: Uuid) -> sqlx::Result<Vec<BatchJob>> {
        Ok(jobs::of_batch(&self.pool, batch)
            .await?
            .into_iter()
            .map(|(id, encounter_id, status)| BatchJob {
                id: Uuid::parse_str(&id).expect("stored job ids are UUIDs"),
                encounter_id,
                status: status_of(&status),
            })
            .collect())
    }

    // Jobs.

    pub async fn job(&self, id: Uuid) -> sqlx::Result<Option<JobRow>> {
        jobs::get(&self.pool, id).await
    }

    pub async fn jobs(&self, filter: &ListFilter) -> sqlx::Result<Option<Vec<JobRow>>> {
        jobs::list(&self.pool, filter).await
    }

    /// Jobs by status, every status present.
    pub async fn job_counts(&self) -> sqlx::Result<Vec<(JobStatus, i64)>> {
        Ok(jobs::counts(&self.pool).await?.into_iter().map(|(s, n)| (status_of(&s), n)).collect())
    }

    /// Running jobs per worker process.
    pub async fn running_by_worker(&self) -> sqlx::Result<Vec<(String, i64)>> {
        jobs::running_by_worker(&self.pool).await
    }

    pub async fn cancel(&self, id: Uuid) -> sqlx::Result<Cancel> {
        jobs::cancel(&self.pool, id).await
    }

    pub async fn cancel_batch(&self, batch: Uuid) -> sqlx::Result<Vec<(String, JobStatus)>> {
        jobs::cancel_batch(&self.pool, batch).await
    }

    // The workers' side: claims and writes fenced by the lease.

    pub async fn claim(&self, lease: Duration, worker: &str) -> sqlx::Result<Option<Claimed>> {
        jobs::claim(&self.pool, lease, worker).await
    }

    pub async fn heartbeat(&self, l: &Lease, progress: f64, lease: Duration) -> sqlx::Result<bool> {
        jobs::heartbeat(&self.pool, l, progress, lease).await
    }

    pub async fn complete(&self, l: &Lease, result: &serde_json::Value) -> sqlx::Result<bool> {
        jobs::complete(&self.pool, l, result).await
    }

    pub async fn fail(&self, l: &Lease, reason: &str) -> sqlx::Result<bool> {
        jobs::fail(&self.pool, l, reason).await
    }

    pub async fn attempt_lost(
        &self,
        l: &Lease,
        reason: &str,
        max_attempts: u32,
    ) -> sqlx::Result<Option<JobStatus>> {
        jobs::attempt_lost(&self.pool, l, reason, max_attempts).await
    }

    pub async fn requeue(&self, l: &Lease) -> sqlx::Result<bool> {
        jobs::requeue(&self.pool, l).await
    }

    pub async fn requeue_expired(&self, max_attempts: u32) -> sqlx::Result<Vec<Expired>> {
        Ok(jobs::requeue_expired(&self.pool, max_attempts)
            .await?
            .into_iter()
            .map(|(id, status, attempts)| Expired { id, status: status_of(&status), attempts })
            .collect())
    }

    // The worker processes on the store.

    pub async fn announce(&self, p: &Presence, started: i64, lease: Duration) -> sqlx::Result<()> {
        workers::announce(&self.pool, p, started, lease).await
    }

    pub async fn leave(&self, name: &str) -> sqlx::Result<()> {
        workers::leave(&self.pool, name).await
    }

    pub async fn remove_expired_workers(&self) -> sqlx::Result<Vec<String>> {
        workers::remove_expired(&self.pool).await
    }

    pub async fn workers_by_host(&self) -> sqlx::Result<Vec<HostWorkers>> {
        workers::by_host(&self.pool).await
    }

    // Checkpoints.

    pub async fn save_checkpoint(&self, l: &Lease, state: &[u8]) -> sqlx::Result<bool> {
        checkpoints::save(&self.pool, l, state).await
    }

    pub async fn checkpoint(&self, job: &str) -> sqlx::Result<Option<Vec<u8>>> {
        checkpoints::load(&self.pool, job).await
    }

    pub async fn remove_checkpoint(&self, job: &str) -> sqlx::Result<()> {
        checkpoints::remove(&self.pool, job).await
    }

    pub async fn remove_ended_checkpoints(&self) -> sqlx::Result<u64> {
        checkpoints::remove_ended(&self.pool).await
    }

    // Results and statistics.

    pub async fn result(&self, job: Uuid) -> sqlx::Result<Option<String>> {
        results::get(&self.pool, job).await
    }

    pub async fn summaries(&self, scope: &Scope) -> sqlx::Result<Summaries> {
        results::summaries(&self.pool, scope).await
    }

    pub async fn answers(
        &self,
        scope: &Listing,
        after: Option<(i64, i64)>,
        limit: u32,
    ) -> sqlx::Result<Vec<RecordAnswer>> {
        results::answers(&self.pool, scope, after, limit).await
    }
}
