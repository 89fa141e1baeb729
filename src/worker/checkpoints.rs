//! The running jobs' saved states: one file per job in the checkpoint folder, in the format of
//! `collide run`'s restart checkpoint (`src/output/checkpoint.rs`: exact f64, written to a
//! temporary file and renamed, so a crash mid-write leaves the previous state whole).
//!
//! A file lives while its job may still run: the runner writes it, a requeued job resumes
//! from it, and the worker removes it when the job ends. Start-up removes the files of jobs
//! that ended while no worker of this process held them (cancelled while queued, or by
//! another process).

use crate::output::checkpoint::{self, RunState};
use impact::coupling::SavedRun;
use sqlx::SqlitePool;
use std::path::{Path, PathBuf};

const EXTENSION: &str = "ckpt";

/// The checkpoint file of job `id`.
pub fn path(dir: &Path, id: &str) -> PathBuf {
    dir.join(format!("{id}.{EXTENSION}"))
}

/// Removes job `id`'s checkpoint, if it has one.
pub fn remove(dir: &Path, id: &str) {
    match std::fs::remove_file(path(dir, id)) {
        Ok(()) => tracing::debug!(job_id = %id, "checkpoint removed"),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => tracing::warn!(job_id = %id, error = %e, "removing the checkpoint failed"),
    }
}

/// Creates the folder, and removes the checkpoints of jobs that are no longer queued or
/// running (or unknown to the database).
pub async fn prepare(pool: &SqlitePool, dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("checkpoint folder {}: {e}", dir.display()))?;
    for entry in std::fs::read_dir(dir)? {
        let file = entry?.path();
        if file.extension().and_then(|e| e.to_str()) != Some(EXTENSION) {
            continue;
        }
        let Some(id) = file.file_stem().and_then(|s| s.to_str()).map(str::to_owned) else { continue };
        let live = match uuid::Uuid::parse_str(&id) {
            Ok(uuid) => crate::db::jobs::get(pool, uuid).await?.is_some_and(|j| !j.status().is_final()),
            Err(_) => false,
        };
        if !live {
            remove(dir, &id);
        }
    }
    Ok(())
}

/// Saves a run's state; a failure is logged and the run goes on (a checkpoint only saves time).
pub fn save(file: &Path, saved: SavedRun) {
    let state = RunState {
        next_output: saved.next_output,
        checkpoint: saved.checkpoint,
        peak_energy: saved.peak_energy,
    };
    match checkpoint::write(file, &state) {
        Ok(()) => tracing::debug!(file = %file.display(), time = state.checkpoint.time, "checkpoint saved"),
        Err(e) => tracing::warn!(file = %file.display(), error = %e, "saving the checkpoint failed"),
    }
}

/// The saved state in `file`, if there is one that reads; an unreadable file is logged and
/// ignored (the run starts over).
pub fn load(file: &Path) -> Option<SavedRun> {
    if !file.exists() {
        return None;
    }
    match checkpoint::read(file) {
        Ok(state) => Some(SavedRun {
            checkpoint: state.checkpoint,
            peak_energy: state.peak_energy,
            next_output: state.next_output,
        }),
        Err(e) => {
            tracing::warn!(file = %file.display(), error = %e, "the checkpoint does not read: starting over");
            None
        }
    }
}
