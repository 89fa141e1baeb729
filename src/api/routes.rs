//! The handlers. Each documents its route for the OpenAPI document (`#[utoipa::path]`); CPU
//! work (validating and answering records) runs on the blocking pool, never on the runtime's
//! threads.

use super::auth::Caller;
use super::dto::*;
use super::error::{ApiError, ErrorBody};
use super::extract::{IdPath, JsonBody, Query};
use super::statistics::{self, Statistics};
use super::AppState;
use crate::db::batches::{self, NewBatch, NewJob, NewResult, Submission};
use crate::db::jobs::{self, Cancel, JobStatus, ListFilter};
use crate::db::results;
use crate::worker::runner::{Evaluation, Model, RecordError, ResultSummary, RunSettings, ValidatedRecord};
use axum::extract::State;
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use sha2::{Digest, Sha256};
use std::collections::{HashMap, HashSet};
use uuid::Uuid;

/// The SHA-256 of the body as canonical JSON (keys sorted, no whitespace: serde_json's `Value`
/// keeps objects in key order), so that a client's retry that re-serialises the same batch
/// with another key order or spacing still counts as the same body for its Idempotency-Key.
fn body_digest(bytes: &[u8]) -> String {
    let canonical = serde_json::from_slice::<serde_json::Value>(bytes)
        .map(|v| v.to_string().into_bytes())
        .unwrap_or_else(|_| bytes.to_vec());
    format!("{:x}", Sha256::digest(canonical))
}

/// The longest Idempotency-Key accepted.
use super::{DEFAULT_PAGE, MAX_IDEMPOTENCY_KEY, MAX_PAGE};

fn json_text(status: StatusCode, text: String) -> Response {
    (status, [(header::CONTENT_TYPE, "application/json")], text).into_response()
}

/// What a validated batch becomes: its jobs, the job that answers each record in record order
/// (a duplicate shares its first's), and its warnings.
struct Plan {
    jobs: Vec<NewJob>,
    record_jobs: Vec<Uuid>,
    warnings: Vec<String>,
}

/// Plans the jobs of a validated batch; or the records that cannot be answered (ids that
/// clash, or records the runner cannot answer under these settings).
fn plan_jobs(
    validated: Vec<ValidatedRecord>,
    run: &RunSettings,
    runner: &dyn crate::worker::runner::JobRunner,
) -> Result<Plan, Vec<RecordError>> {
    let mut warnings = Vec::new();
    let mut errors = Vec::new();
    let mut unique: Vec<(usize, ValidatedRecord)> = Vec::new();
    // For each record, the index of the record whose job answers it (itself unless a duplicate).
    let mut answered_by = Vec::with_capacity(validated.len());
    for (index, mut v) in validated.into_iter().enumerate() {
        warnings.append(&mut v.warnings);
        if let Some(first) = v.duplicate_of {
            warnings.push(format!("encounters[{index}] duplicates encounters[{first}]: it runs once"));
            answered_by.push(first);
            continue;
        }
        answered_by.push(index);
        unique.push((index, v));
    }
    // Records' own ids first, so a derived id never takes a name a record asked for.
    let mut taken: HashMap<String, usize> = HashMap::new();
    for (index, v) in &unique {
        if let Some(id) = &v.id {
            if let Some(first) = taken.insert(id.clone(), *index) {
                errors.push(RecordError {
                    index: *index,
                    path: "/id".into(),
                    reason: format!("encounters[{first}] has the same id with different content"),
                });
            }
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let mut used: HashSet<String> = taken.into_keys().collect();
    let mut jobs = Vec::with_capacity(unique.len());
    let mut job_of: HashMap<usize, Uuid> = HashMap::with_capacity(unique.len());
    for (index, v) in unique {
        let encounter_id = match &v.id {
            Some(id) => id.clone(),
            None => {
                let mut candidate = v.derived_id.clone();
                let mut k = 2;
                while used.contains(&candidate) {
                    candidate = format!("{}#{k}", v.derived_id);
                    k += 1;
                }
                used.insert(candidate.clone());
                candidate
            }
        };
        let evaluated = runner.evaluate(&v, run).map(|(evaluation, mut own)| {
            warnings.append(&mut own);
            evaluation
        });
        let (status, result) = match evaluated {
            Ok(Evaluation::NoContact(r)) => (JobStatus::NoContact, Some(NewResult::of(&r))),
            Ok(Evaluation::Answered(r)) => (JobStatus::Done, Some(NewResult::of(&r))),
            Ok(Evaluation::NeedsRun) => (JobStatus::Queued, None),
            Err(r) => {
                // Every record is still evaluated, so the 422 lists every problem at once.
                errors.push(RecordError { index, path: r.path, reason: r.reason });
                continue;
            }
        };
        let id = Uuid::now_v7();
        job_of.insert(index, id);
        jobs.push(NewJob { id, encounter_id, record: v.record.to_string(), status, result });
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let record_jobs = answered_by.iter().map(|i| job_of[i]).collect();
    Ok(Plan { jobs, record_jobs, warnings })
}

fn check_run(
    run: &RunSettings,
    max_particles: u64,
    runner: &dyn crate::worker::runner::JobRunner,
) -> Result<(), ApiError> {
    if run.particles == 0 || run.particles > max_particles {
        return Err(ApiError::InvalidBody(format!(
            "/run/particles: must be between 1 and {max_particles} (got {})",
            run.particles
        )));
    }
    let most = impact::coupling::MAX_END_TIME_FACTOR;
    if !(run.end_time_factor.is_finite() && run.end_time_factor > 0.0 && run.end_time_factor <= most) {
        return Err(ApiError::InvalidBody(format!(
            "/run/end_time_factor: must be positive and at most {most} collision times (got {})",
            run.end_time_factor
        )));
    }
    check_scaling_law_settings(run, "/run/").map_err(ApiError::InvalidBody)?;
    runner.check_run(run).map_err(ApiError::InvalidBody)
}

/// The settings the scaling law reads, from a batch's `run` (`prefix` "/run/") or
/// `/v1/evaluate`'s query (no prefix).
fn check_scaling_law_settings(run: &RunSettings, prefix: &str) -> Result<(), String> {
    let most_debris = impact::coupling::debris::MAX_DEBRIS_BODIES;
    if run.debris_bodies == 1 || run.debris_bodies as usize > most_debris {
        return Err(format!(
            "{prefix}debris_bodies: must be 0 (one lump) or 2 to {most_debris} (got {})",
            run.debris_bodies
        ));
    }
    if !(run.strengthless_radius_m.is_finite() && run.strengthless_radius_m > 0.0) {
        return Err(format!(
            "{prefix}strengthless_radius_m: must be a positive radius in m (got {})",
            run.strengthless_radius_m
        ));
    }
    Ok(())
}

async fn batch_answer(
    state: &AppState,
    batch_id: Uuid,
    warnings: Vec<String>,
) -> Result<BatchCreated, ApiError> {
    let jobs = state
        .store
        .batch_jobs(batch_id)
        .await?
        .into_iter()
        .map(|j| JobRef { job_id: j.id, encounter_id: j.encounter_id, status: j.status })
        .collect();
    let record_jobs = state.store.record_jobs(batch_id).await?;
    Ok(BatchCreated { batch_id, jobs, record_jobs, warnings })
}

/// Submits a batch of encounter records.
#[utoipa::path(post, path = "/v1/batches", tag = "batches", security(("bearer" = [])),
    request_body = BatchRequest,
    params(("Idempotency-Key" = Option<String>, Header,
        description = "Makes retries safe: the same key and body return the original batch")),
    responses(
        (status = 202, description = "Stored; records that needed no run are already answered", body = BatchCreated),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 401, description = "Missing or wrong token", body = ErrorBody),
        (status = 409, description = "Idempotency-Key reused with another body", body = ErrorBody),
        (status = 413, description = "Body too large", body = ErrorBody),
        (status = 415, description = "Not JSON", body = ErrorBody),
        (status = 422, description = "Invalid records (nothing stored)", body = ErrorBody),
        (status = 503, description = "Queue full (see Retry-After)", body = ErrorBody)))]
pub async fn create_batch(
    State(state): State<AppState>,
    caller: Caller,
    headers: HeaderMap,
    body: JsonBody<BatchRequest>,
) -> Result<Response, ApiError> {
    let JsonBody { value: req, bytes } = body;
    let limits = &state.settings.limits;
    let key = match headers.get("idempotency-key") {
        None => None,
        Some(v) => match v.to_str() {
            Ok(k) if !k.is_empty() && k.len() <= MAX_IDEMPOTENCY_KEY => Some(k.to_owned()),
            _ => {
                return Err(ApiError::BadRequest(format!(
                    "Idempotency-Key must be 1 to {MAX_IDEMPOTENCY_KEY} visible ASCII characters"
                )))
            }
        },
    };
    if req.encounters.is_empty() {
        return Err(ApiError::InvalidBody("/encounters: at least one record is needed".into()));
    }
    if req.encounters.len() > limits.max_encounters_per_batch {
        return Err(ApiError::InvalidBody(format!(
            "/encounters: this server takes at most {} records per batch (got {})",
            limits.max_encounters_per_batch,
            req.encounters.len()
        )));
    }
    let run = req.run.unwrap_or_default();
    check_run(&run, limits.max_particles_per_job, state.runner.as_ref())?;
    let runner = state.runner.clone();
    let encounters = req.encounters;
    let planned_run = run.clone();
    // The body and the parsed records go as soon as they are used: what a batch holds while
    // it is planned and stored is its jobs' text (ARCHITECTURE.md, "Memory per request").
    let body_sha256 = body_digest(&bytes);
    drop(bytes);
    let planned = tokio::task::spawn_blocking(move || {
        let validated = runner.validate(&encounters)?;
        drop(encounters);
        plan_jobs(validated, &planned_run, runner.as_ref())
    })
    .await
    .map_err(|e| ApiError::Internal(anyhow::anyhow!("validating the batch panicked: {e}")))?;
    let Plan { jobs: new_jobs, record_jobs, warnings } = planned.map_err(ApiError::InvalidRecords)?;
    let batch = NewBatch {
        id: Uuid::now_v7(),
        owner: caller.owner().to_owned(),
        name: req.name,
        campaign: req.campaign,
        run,
        idempotency_key: key,
        body_sha256,
        warnings: warnings.clone(),
    };
    match state.store.submit(&batch, &new_jobs, &record_jobs, limits.max_queue).await? {
        Submission::Created => {
            let queued = new_jobs.iter().filter(|j| j.status == JobStatus::Queued).count();
            for j in &new_jobs {
                tracing::info!(job_id = %j.id, batch_id = %batch.id, status = j.status.as_str(), "job created");
            }
            if queued > 0 {
                state.wake.notify_waiters();
            }
            let answer = BatchCreated {
                batch_id: batch.id,
                jobs: new_jobs
                    .into_iter()
                    .map(|j| JobRef { job_id: j.id, encounter_id: j.encounter_id, status: j.status })
                    .collect(),
                record_jobs,
                warnings,
            };
            Ok((StatusCode::ACCEPTED, Json(answer)).into_response())
        }
        Submission::Replayed(id) => {
            let stored = state.store.batch(id).await?.map(|b| b.warnings);
            let warnings = stored.and_then(|w| serde_json::from_str(&w).ok()).unwrap_or_default();
            Ok((StatusCode::ACCEPTED, Json(batch_answer(&state, id, warnings).await?)).into_response())
        }
        Submission::KeyConflict(id) => Err(ApiError::Conflict {
            code: "idempotency_key_reused",
            detail: format!("this Idempotency-Key created batch {id} with a different body"),
        }),
        Submission::QueueFull { queued } => Err(ApiError::QueueFull { queued, limit: limits.max_queue }),
    }
}

/// A batch: its settings, jobs per status and overall progress.
#[utoipa::path(get, path = "/v1/batches/{id}", tag = "batches",
    params(("id" = Uuid, Path, description = "Batch id")),
    responses((status = 200, body = BatchView), (status = 404, body = ErrorBody)))]
pub async fn get_batch(
    State(state): State<AppState>,
    caller: Caller,
    IdPath(id): IdPath,
) -> Result<Json<BatchView>, ApiError> {
    let b = visible_batch(&state, &caller, id).await?;
    let mut counts = StatusCounts::default();
    let (mut total, mut done) = (0, 0.0);
    for c in state.store.status_counts(id).await? {
        counts.add(c.status, c.jobs);
        total += c.jobs;
        done += if c.status.is_final() { c.jobs as f64 } else { c.progress };
    }
    Ok(Json(BatchView {
        batch_id: id,
        name: b.name,
        campaign: b.campaign,
        run: serde_json::from_str(&b.run).map_err(anyhow::Error::from)?,
        created_at: rfc3339(b.created_at),
        jobs: total,
        counts,
        progress: if total > 0 { done / total as f64 } else { 1.0 },
        warnings: serde_json::from_str(&b.warnings).map_err(anyhow::Error::from)?,
    }))
}

/// Cancels every queued or running job of a batch.
#[utoipa::path(delete, path = "/v1/batches/{id}", tag = "batches", security(("bearer" = [])),
    params(("id" = Uuid, Path, description = "Batch id")),
    responses((status = 202, body = BatchCanceled), (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn cancel_batch(
    State(state): State<AppState>,
    caller: Caller,
    IdPath(id): IdPath,
) -> Result<Response, ApiError> {
    let b = visible_batch(&state, &caller, id).await?;
    if !caller.may_cancel(&b.owner) {
        return Err(ApiError::Forbidden(format!("batch {id} is not this caller's to cancel")));
    }
    let canceled = state.store.cancel_batch(id).await?;
    for (job, was) in &canceled {
        if *was == JobStatus::Running {
            state.controls.stop(job);
        }
        tracing::info!(job_id = %job, was = was.as_str(), "job canceled");
    }
    Ok((StatusCode::ACCEPTED, Json(BatchCanceled { batch_id: id, canceled: canceled.len() })).into_response())
}

/// Jobs in creation order, a page at a time.
#[utoipa::path(get, path = "/v1/jobs", tag = "jobs", params(JobListQuery),
    responses((status = 200, body = JobList), (status = 400, body = ErrorBody)))]
pub async fn list_jobs(
    State(state): State<AppState>,
    caller: Caller,
    Query(q): Query<JobListQuery>,
) -> Result<Json<JobList>, ApiError> {
    let limit = q.limit.unwrap_or(DEFAULT_PAGE);
    if !(1..=MAX_PAGE).contains(&limit) {
        return Err(ApiError::BadRequest(format!("limit must be between 1 and {MAX_PAGE} (got {limit})")));
    }
    let filter = ListFilter {
        batch: q.batch,
        status: q.status,
        owner: caller.scope().map(str::to_owned),
        after: q.cursor,
        limit,
    };
    let mut rows =
        state.store.jobs(&filter).await?.ok_or_else(|| ApiError::BadRequest("cursor names no job".into()))?;
    let more = rows.len() > limit as usize;
    rows.truncate(limit as usize);
    let next_cursor = if more { rows.last().map(|r| r.id.clone()) } else { None };
    Ok(Json(JobList { jobs: rows.into_iter().map(JobView::from).collect(), next_cursor }))
}

/// One job's status, progress, attempts, times and error.
#[utoipa::path(get, path = "/v1/jobs/{id}", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id")),
    responses((status = 200, body = JobView), (status = 404, body = ErrorBody)))]
pub async fn get_job(
    State(state): State<AppState>,
    caller: Caller,
    IdPath(id): IdPath,
) -> Result<Json<JobView>, ApiError> {
    Ok(Json(visible_job(&state, &caller, id).await?.into()))
}

/// The batch `id` if it exists and `caller` sees it; 404 alike otherwise, so that another
/// caller's ids are not revealed.
async fn visible_batch(state: &AppState, caller: &Caller, id: Uuid) -> Result<batches::BatchRow, ApiError> {
    state
        .store
        .batch(id)
        .await?
        .filter(|b| caller.sees(&b.owner))
        .ok_or_else(|| ApiError::NotFound(format!("no batch {id}")))
}

/// The job `id` if it exists and `caller` sees its batch; 404 alike otherwise.
pub async fn visible_job(state: &AppState, caller: &Caller, id: Uuid) -> Result<jobs::JobRow, ApiError> {
    state
        .store
        .job(id)
        .await?
        .filter(|j| caller.sees(&j.owner))
        .ok_or_else(|| ApiError::NotFound(format!("no job {id}")))
}

/// Cancels a queued job (it never starts) or a running one (it stops within a few steps).
#[utoipa::path(delete, path = "/v1/jobs/{id}", tag = "jobs", security(("bearer" = [])),
    params(("id" = Uuid, Path, description = "Job id")),
    responses((status = 202, body = JobCanceled), (status = 401, body = ErrorBody),
        (status = 404, body = ErrorBody), (status = 409, description = "Already finished", body = ErrorBody)))]
pub async fn cancel_job(
    State(state): State<AppState>,
    caller: Caller,
    IdPath(id): IdPath,
) -> Result<Response, ApiError> {
    let job = visible_job(&state, &caller, id).await?;
    if !caller.may_cancel(&job.owner) {
        return Err(ApiError::Forbidden(format!("job {id} is not this caller's to cancel")));
    }
    match state.store.cancel(id).await? {
        Cancel::Canceled { was } => {
            if was == JobStatus::Running {
                state.controls.stop(&id.to_string());
            }
            tracing::info!(job_id = %id, was = was.as_str(), "job canceled");
            let answer = JobCanceled { job_id: id, status: JobStatus::Canceled, was };
            Ok((StatusCode::ACCEPTED, Json(answer)).into_response())
        }
        Cancel::Finished(s) => Err(ApiError::Conflict {
            code: "job_finished",
            detail: format!("job {id} is already {}", s.as_str()),
        }),
        Cancel::NotFound => Err(ApiError::NotFound(format!("no job {id}"))),
    }
}

/// The result of a done job; 409 naming the status otherwise. A `no_contact` job has no
/// result to feed back: the bodies miss and go on unchanged, as the job's status says.
#[utoipa::path(get, path = "/v1/jobs/{id}/result", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id")),
    responses((status = 200, description = "The result JSON", body = Object),
        (status = 404, body = ErrorBody), (status = 409, description = "Not done", body = ErrorBody)))]
pub async fn get_result(
    State(state): State<AppState>,
    caller: Caller,
    IdPath(id): IdPath,
) -> Result<Response, ApiError> {
    let row = visible_job(&state, &caller, id).await?;
    let status = row.status();
    if status != JobStatus::Done {
        let why = match status {
            JobStatus::NoContact => ": the bodies miss and go on unchanged, so there is no result",
            JobStatus::Failed | JobStatus::Canceled => ", so there is no result",
            _ => ": no result yet",
        };
        return Err(ApiError::Conflict {
            code: "not_done",
            detail: format!("job {id} is {}{why}", status.as_str()),
        });
    }
    let result = state.store.result(id).await?.ok_or_else(|| {
        ApiError::Internal(anyhow::anyhow!("job {id} is {} without a result", status.as_str()))
    })?;
    Ok(json_text(StatusCode::OK, result))
}

/// One record answered at once by the scaling law (or as a miss): for REBOUND's
/// `collision_resolve` callback. The body is the record itself; the query takes the
/// scaling law's settings of a batch's `run` (`debris_bodies`, `strengthless_radius_m`).
#[utoipa::path(post, path = "/v1/evaluate", tag = "evaluate", security(("bearer" = [])), params(EvaluateQuery),
    request_body(content = Object, description = "One encounter record"),
    responses((status = 200, body = Evaluated), (status = 400, body = ErrorBody), (status = 401, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn evaluate(
    State(state): State<AppState>,
    Query(q): Query<EvaluateQuery>,
    body: JsonBody<serde_json::Value>,
) -> Result<Json<Evaluated>, ApiError> {
    let runner = state.runner.clone();
    let record = body.value;
    let defaults = RunSettings::default();
    let run = RunSettings {
        model: Model::ScalingLaw,
        debris_bodies: q.debris_bodies.unwrap_or(defaults.debris_bodies),
        strengthless_radius_m: q.strengthless_radius_m.unwrap_or(defaults.strengthless_radius_m),
        ..defaults
    };
    check_scaling_law_settings(&run, "").map_err(ApiError::BadRequest)?;
    let answer = tokio::task::spawn_blocking(move || {
        let v = runner.validate(std::slice::from_ref(&record))?.remove(0);
        // The runner's warnings are inside the result as well.
        runner
            .evaluate(&v, &run)
            .map(|(evaluation, _)| evaluation)
            .map_err(|r| vec![RecordError { index: 0, path: r.path, reason: r.reason }])
    })
    .await
    .map_err(|e| ApiError::Internal(anyhow::anyhow!("evaluating panicked: {e}")))?
    .map_err(ApiError::InvalidRecords)?;
    match answer {
        Evaluation::NoContact(result) => Ok(Json(Evaluated { status: JobStatus::NoContact, result })),
        Evaluation::Answered(result) => Ok(Json(Evaluated { status: JobStatus::Done, result })),
        Evaluation::NeedsRun => {
            Err(ApiError::Internal(anyhow::anyhow!("the runner asked for a run under the scaling-law model")))
        }
    }
}

/// Aggregated outcomes, water retention, M_lr/M_tot against LS12, fragments.
#[utoipa::path(get, path = "/v1/statistics", tag = "statistics", params(StatisticsQuery),
    responses((status = 200, body = Statistics), (status = 400, body = ErrorBody),
        (status = 503, description = "Too many statistics being computed (see Retry-After)", body = ErrorBody)))]
pub async fn statistics(
    State(state): State<AppState>,
    caller: Caller,
    Query(q): Query<StatisticsQuery>,
) -> Result<Json<Statistics>, ApiError> {
    let Ok(_computing) = state.statistics_admission.clone().try_acquire_owned() else {
        return Err(ApiError::Overloaded);
    };
    let scope = results::Scope {
        batch: q.batch,
        campaign: q.campaign,
        answered_by: q.model.map(|m| m.as_str().to_owned()),
        owner: caller.scope().map(str::to_owned),
    };
    let found = state.store.summaries(&scope).await?;
    let stats = tokio::task::spawn_blocking(move || {
        let parsed: Vec<Option<ResultSummary>> = found.rows.into_iter().map(summary_of).collect();
        let unreadable = found.unreadable as usize + parsed.iter().filter(|s| s.is_none()).count();
        if unreadable > 0 {
            tracing::warn!(unreadable, "stored summaries that cannot be aggregated were left out");
        }
        let summaries: Vec<ResultSummary> = parsed.into_iter().flatten().collect();
        Statistics { unreadable, ..statistics::aggregate(&summaries, found.no_contact as usize) }
    })
    .await
    .map_err(|e| ApiError::Internal(anyhow::anyhow!("aggregating panicked: {e}")))?;
    Ok(Json(stats))
}

/// A stored summary row as the statistics read it; None for an outcome class this server
/// does not know.
fn summary_of(row: results::SummaryRow) -> Option<ResultSummary> {
    Some(ResultSummary {
        outcome_class: serde::Deserialize::deserialize(
            serde::de::IntoDeserializer::<serde::de::value::Error>::into_deserializer(
                row.outcome_class.as_str(),
            ),
        )
        .ok()?,
        v_over_v_esc: row.v_over_v_esc,
        impact_angle_deg: row.impact_angle_deg,
        water_retained_in_largest: row.water_retention,
        largest_fraction: row.largest_fraction,
        q_r_over_q_star_rd: row.q_r_over_q_star_rd,
        ls12_largest_fraction: row.ls12_largest_fraction,
        fragments: u64::try_from(row.fragments).ok()?,
    })
}

/// Liveness and readiness: the database answers (with its connection settings) and takes
/// writes; 503 with `writable: false` when it does not (a full disk, a read-only file).
#[utoipa::path(get, path = "/healthz", tag = "operations",
    responses((status = 200, body = Health), (status = 503, description = "The store takes no writes", body = Health)))]
pub async fn healthz(State(state): State<AppState>) -> Result<Response, ApiError> {
    let database = state.store.connection().await?;
    let write_error = state.store.writable().await.err();
    let writable = write_error.is_none();
    let store = state.store.backend();
    let health =
        Health { status: if writable { "ok" } else { "degraded" }, writable, write_error, store, database };
    let status = if writable { StatusCode::OK } else { StatusCode::SERVICE_UNAVAILABLE };
    Ok((status, Json(health)).into_response())
}

/// Prometheus text: queue depth, running, done, failed, job durations.
#[utoipa::path(get, path = "/metrics", tag = "operations",
    responses((status = 200, description = "Prometheus text format", body = String, content_type = "text/plain")))]
pub async fn metrics(State(state): State<AppState>) -> Result<Response, ApiError> {
    let counts = state.store.job_counts().await?;
    let by_worker = state.store.running_by_worker().await?;
    let hosts = state.store.workers_by_host().await?;
    let text = state.metrics.render(&counts, &by_worker, &hosts);
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text).into_response())
}

/// This document.
#[utoipa::path(get, path = "/v1/openapi.json", tag = "operations",
    responses((status = 200, description = "The OpenAPI 3.1 document", body = Object)))]
pub async fn openapi(State(state): State<AppState>) -> Response {
    json_text(StatusCode::OK, super::openapi::document(&state.settings))
}

pub async fn no_route(uri: axum::http::Uri) -> ApiError {
    ApiError::NoRoute(uri.path().to_owned())
}

pub async fn method_not_allowed() -> ApiError {
    ApiError::MethodNotAllowed
}

#[cfg(test)]
mod tests {
    use super::body_digest;

    #[test]
    fn the_idempotency_digest_ignores_key_order_and_spacing_but_not_values() {
        let a = body_digest(br#"{"encounters": [{"t": 1, "bodies": []}], "name": "x"}"#);
        let b = body_digest(br#"{"name":"x","encounters":[{"bodies":[],"t":1}]}"#);
        let c = body_digest(br#"{"name":"x","encounters":[{"bodies":[],"t":2}]}"#);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
