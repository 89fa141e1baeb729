//! `GET /v1/jobs/{id}/files` and `GET /v1/jobs/{id}/files/{name}`: the outputs a job kept
//! (`run.keep_outputs`: snapshots, damage pictures, `snapshots.pvd`, `result.json`), from the
//! job's own folder in the outputs folder. A name is one plain file name — letters, digits,
//! `.`, `_` and `-`, not starting with a dot — so no request reaches outside that folder.

use super::auth::Caller;
use super::error::ApiError;
use super::extract::IdPath;
use super::AppState;
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;
use utoipa::ToSchema;
use uuid::Uuid;

/// One kept file.
#[derive(Debug, Serialize, ToSchema)]
pub struct JobFile {
    pub name: String,
    pub bytes: u64,
}

/// `GET /v1/jobs/{id}/files`.
#[derive(Debug, Serialize, ToSchema)]
pub struct JobFiles {
    pub job_id: Uuid,
    /// By name; empty when the job kept no outputs (or has not written any yet).
    pub files: Vec<JobFile>,
}

/// Why `name` is not a file name this route serves, if it is not.
fn refuse_name(name: &str) -> Option<&'static str> {
    if name.is_empty() || name.len() > 255 {
        Some("a file name has 1 to 255 characters")
    } else if name.starts_with('.') {
        Some("a file name does not start with a dot")
    } else if !name.chars().all(|c| c.is_ascii_alphanumeric() || "._-".contains(c)) {
        Some("a file name holds only letters, digits, '.', '_' and '-' (no '/')")
    } else {
        None
    }
}

fn content_type(name: &str) -> &'static str {
    match name.rsplit('.').next() {
        Some("png") => "image/png",
        Some("json") => "application/json",
        Some("vtu") | Some("pvd") => "application/xml",
        _ => "application/octet-stream",
    }
}

async fn job_folder(state: &AppState, caller: &Caller, id: Uuid) -> Result<std::path::PathBuf, ApiError> {
    super::routes::visible_job(state, caller, id).await?;
    Ok(state.settings.outputs_dir.join(id.to_string()))
}

/// The files a job kept.
#[utoipa::path(get, path = "/v1/jobs/{id}/files", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id")),
    responses((status = 200, body = JobFiles), (status = 404, body = super::error::ErrorBody)))]
pub async fn list_files(
    State(state): State<AppState>,
    caller: Caller,
    IdPath(id): IdPath,
) -> Result<Json<JobFiles>, ApiError> {
    let dir = job_folder(&state, &caller, id).await?;
    let files = tokio::task::spawn_blocking(move || -> std::io::Result<Vec<JobFile>> {
        let entries = match std::fs::read_dir(&dir) {
            Ok(entries) => entries,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(e),
        };
        let mut files = Vec::new();
        for entry in entries {
            let entry = entry?;
            let meta = entry.metadata()?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if meta.is_file() && refuse_name(&name).is_none() {
                files.push(JobFile { name, bytes: meta.len() });
            }
        }
        files.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(files)
    })
    .await
    .map_err(|e| ApiError::Internal(anyhow::anyhow!("listing the outputs panicked: {e}")))?
    .map_err(|e| ApiError::Internal(anyhow::anyhow!("listing the outputs: {e}")))?;
    Ok(Json(JobFiles { job_id: id, files }))
}

/// One file a job kept.
#[utoipa::path(get, path = "/v1/jobs/{id}/files/{name}", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id"), ("name" = String, Path, description = "A name from the job's file list")),
    responses((status = 200, description = "The file", body = Vec<u8>, content_type = "application/octet-stream"),
        (status = 400, description = "Not a plain file name", body = super::error::ErrorBody),
        (status = 404, body = super::error::ErrorBody)))]
pub async fn get_file(
    State(state): State<AppState>,
    caller: Caller,
    Path((raw_id, name)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let id = Uuid::parse_str(&raw_id).map_err(|_| ApiError::NotFound(format!("no such id: {raw_id}")))?;
    if let Some(reason) = refuse_name(&name) {
        return Err(ApiError::BadRequest(format!("file name {name:?}: {reason}")));
    }
    let path = job_folder(&state, &caller, id).await?.join(&name);
    let bytes = tokio::task::spawn_blocking(move || std::fs::read(path))
        .await
        .map_err(|e| ApiError::Internal(anyhow::anyhow!("reading an output panicked: {e}")))?;
    match bytes {
        Ok(bytes) => Ok(([(header::CONTENT_TYPE, content_type(&name))], bytes).into_response()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(ApiError::NotFound(format!("job {id} has no file {name}")))
        }
        Err(e) => Err(ApiError::Internal(anyhow::anyhow!("reading {name} of job {id}: {e}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::refuse_name;

    #[test]
    fn only_plain_file_names_are_served() {
        for ok in ["snapshot_000.vtu", "damage_001.png", "result.json", "snapshots.pvd"] {
            assert_eq!(refuse_name(ok), None, "{ok}");
        }
        for bad in ["", "..", "../collide.db", "a/b", ".hidden", "a\\b", "x%2Fy", "ü.png"] {
            assert!(refuse_name(bad).is_some(), "{bad:?}");
        }
    }
}
