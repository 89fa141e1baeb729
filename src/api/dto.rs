//! The request and response bodies of the API (the OpenAPI schemas are derived from them).

use crate::db::jobs::{JobRow, JobStatus};
use crate::worker::runner::{AnsweredBy, RunSettings};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};
use uuid::Uuid;

/// `POST /v1/batches`.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BatchRequest {
    pub name: Option<String>,
    /// Groups batches for `/v1/statistics?campaign=`.
    pub campaign: Option<String>,
    /// The collision records (the runner's `EncounterRecord`s).
    #[schema(value_type = Vec<Object>)]
    pub encounters: Vec<serde_json::Value>,
    pub run: Option<RunSettings>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct JobRef {
    pub job_id: Uuid,
    pub encounter_id: String,
    pub status: JobStatus,
}

/// The answer to `POST /v1/batches` (202).
#[derive(Debug, Serialize, ToSchema)]
pub struct BatchCreated {
    pub batch_id: Uuid,
    /// One per job, in creation order; a record that duplicates an earlier one has no job.
    pub jobs: Vec<JobRef>,
    /// The job that answers each record, in the order the records were sent (a duplicate
    /// names its first's job).
    pub record_jobs: Vec<Uuid>,
    pub warnings: Vec<String>,
}

/// Jobs per status.
#[derive(Debug, Default, Serialize, ToSchema)]
pub struct StatusCounts {
    pub queued: i64,
    pub running: i64,
    pub done: i64,
    pub failed: i64,
    pub canceled: i64,
    pub no_contact: i64,
}

impl StatusCounts {
    pub fn add(&mut self, status: JobStatus, n: i64) {
        *match status {
            JobStatus::Queued => &mut self.queued,
            JobStatus::Running => &mut self.running,
            JobStatus::Done => &mut self.done,
            JobStatus::Failed => &mut self.failed,
            JobStatus::Canceled => &mut self.canceled,
            JobStatus::NoContact => &mut self.no_contact,
        } += n;
    }
}

/// `GET /v1/batches/{id}`.
#[derive(Debug, Serialize, ToSchema)]
pub struct BatchView {
    pub batch_id: Uuid,
    pub name: Option<String>,
    pub campaign: Option<String>,
    pub run: RunSettings,
    pub created_at: String,
    pub jobs: i64,
    pub counts: StatusCounts,
    /// Finished jobs count 1, running ones their progress.
    pub progress: f64,
    pub warnings: Vec<String>,
}

/// `GET /v1/jobs/{id}`; times are RFC 3339 (UTC).
#[derive(Debug, Serialize, ToSchema)]
pub struct JobView {
    pub job_id: String,
    pub batch_id: String,
    pub encounter_id: String,
    pub status: JobStatus,
    /// 0–1, from the run's simulated time.
    pub progress: f64,
    /// Claims so far (1 for a job that ran once).
    pub attempts: i64,
    /// Claims that ended in a graceful requeue (a server shutdown put the job back): they do
    /// not count towards `max_attempts`, which counts crashes (`attempts − requeues`).
    pub requeues: i64,
    pub created_at: String,
    pub started_at: Option<String>,
    pub finished_at: Option<String>,
    pub updated_at: String,
    /// Why the job failed.
    pub error: Option<String>,
}

pub fn rfc3339(ms: i64) -> String {
    let t = std::time::UNIX_EPOCH + std::time::Duration::from_millis(ms.max(0) as u64);
    humantime::format_rfc3339_millis(t).to_string()
}

impl From<JobRow> for JobView {
    fn from(r: JobRow) -> Self {
        Self {
            status: r.status(),
            job_id: r.id,
            batch_id: r.batch_id,
            encounter_id: r.encounter_id,
            progress: r.progress,
            attempts: r.attempts,
            requeues: r.requeues,
            created_at: rfc3339(r.created_at),
            started_at: r.started_at.map(rfc3339),
            finished_at: r.finished_at.map(rfc3339),
            updated_at: rfc3339(r.updated_at),
            error: r.error,
        }
    }
}

/// `GET /v1/jobs`.
#[derive(Debug, Serialize, ToSchema)]
pub struct JobList {
    pub jobs: Vec<JobView>,
    /// Pass as `cursor` for the next page; null on the last.
    pub next_cursor: Option<String>,
}

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct JobListQuery {
    pub batch: Option<Uuid>,
    pub status: Option<JobStatus>,
    /// 1–1000, default 100.
    pub limit: Option<u32>,
    pub cursor: Option<Uuid>,
}

/// `DELETE /v1/jobs/{id}` (202).
#[derive(Debug, Serialize, ToSchema)]
pub struct JobCanceled {
    pub job_id: Uuid,
    pub status: JobStatus,
    /// What it was: queued (it never starts) or running (it stops within a few steps).
    pub was: JobStatus,
}

/// `DELETE /v1/batches/{id}` (202).
#[derive(Debug, Serialize, ToSchema)]
pub struct BatchCanceled {
    pub batch_id: Uuid,
    /// Jobs that were queued or running and are now canceled.
    pub canceled: usize,
}

/// `POST /v1/evaluate`.
#[derive(Debug, Serialize, ToSchema)]
pub struct Evaluated {
    /// done or no_contact.
    pub status: JobStatus,
    #[schema(value_type = Object)]
    pub result: serde_json::Value,
}

/// `POST /v1/evaluate`'s settings: those of a batch's `run` that the scaling law reads.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct EvaluateQuery {
    /// The debris as this many bodies (2–1000) that conserve the record's mass, momentum and
    /// water, instead of one lump (0, the default).
    pub debris_bodies: Option<u32>,
    /// Targets of this radius (m) or larger get LS12's strengthless threshold (default
    /// 100 km).
    pub strengthless_radius_m: Option<f64>,
}

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct StatisticsQuery {
    pub batch: Option<Uuid>,
    pub campaign: Option<String>,
    /// The model that answered each record (`sph`, `scaling-law`, or `none` for flybys), not
    /// the one the batch asked for: an SPH batch's records the scaling law answered are not
    /// SPH figures.
    pub model: Option<AnsweredBy>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Health {
    /// `ok`, or `degraded` when the store does not take writes (then the answer is 503).
    pub status: &'static str,
    /// Whether a write to the store succeeds now (a probe, rolled back).
    pub writable: bool,
    /// Why not, when it does not.
    pub write_error: Option<String>,
    /// The store: `sqlite` or `postgres`.
    pub store: &'static str,
    /// The server's own connection settings, read back from the store (SQLite's pragmas, or the
    /// PostgreSQL server's version and limits).
    pub database: crate::db::Connection,
}
