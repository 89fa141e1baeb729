//! `collide serve`: the HTTP job service. Prints `{"listening": "ADDR"}` on stdout once it
//! accepts requests (so scripts and tests can bind port 0 and read the port), logs to stderr,
//! and on SIGTERM or Ctrl-C stops gracefully, putting running jobs back in the queue.

use crate::config::{Partial, Settings};
use crate::startup::Application;
use crate::worker::encounter::EncounterRunner;
use crate::worker::runner::JobRunner;
use crate::worker::stand_in::StandInRunner;
use clap::{Args, ValueEnum};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

/// Which science answers the jobs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum RunnerArg {
    /// The coupling: SPH runs and the scaling law (`collide encounter`'s answers).
    #[default]
    Encounter,
    /// For the service's own tests only: a fake run of chosen length with injectable faults
    /// (`src/worker/stand_in.rs`). Its results are not physics.
    StandIn,
}

/// The flags `collide serve` and `collide worker` share: the store, the workers and their jobs.
/// Each is also read from its `COLLIDE_*` environment variable; unset ones come from the
/// `--config` file, then the defaults of `config.rs`.
#[derive(Args, Debug)]
pub struct JobFlags {
    /// A TOML file with any of the settings below (snake_case keys).
    #[arg(long, env = "COLLIDE_CONFIG")]
    pub config: Option<PathBuf>,
    /// The store: an SQLite database file, created if missing, or a PostgreSQL URL
    /// (`postgres://user@host/db`) that workers on other machines share [default: ./collide.db].
    #[arg(long, env = "COLLIDE_DB")]
    pub db: Option<PathBuf>,
    /// Jobs run at once [default: 1]; `collide serve --workers 0` serves the API alone, leaving
    /// the jobs to `collide worker` processes on the same store.
    #[arg(long, env = "COLLIDE_WORKERS")]
    pub workers: Option<usize>,
    /// Threads of each job's rayon pool [default: all cores].
    #[arg(long, env = "COLLIDE_THREADS_PER_JOB")]
    pub threads_per_job: Option<usize>,
    /// Most particles one job may ask for [default: 2000000].
    #[arg(long, env = "COLLIDE_MAX_PARTICLES_PER_JOB")]
    pub max_particles_per_job: Option<u64>,
    /// Seconds a running job's lease lasts without renewal [default: 15].
    #[arg(long, env = "COLLIDE_LEASE_SECONDS")]
    pub lease_seconds: Option<f64>,
    /// Crashes (panics or lost leases) before a job fails; graceful restarts do not count
    /// [default: 3].
    #[arg(long, env = "COLLIDE_MAX_ATTEMPTS")]
    pub max_attempts: Option<u32>,
    /// Folder of the running jobs' checkpoints [default: the database's path + `.checkpoints`].
    #[arg(long, env = "COLLIDE_CHECKPOINT_DIR")]
    pub checkpoint_dir: Option<PathBuf>,
    /// Seconds between two checkpoints of a running SPH job [default: 300].
    #[arg(long, env = "COLLIDE_CHECKPOINT_SECONDS")]
    pub checkpoint_seconds: Option<f64>,
    /// Folder of the outputs kept by jobs with `run.keep_outputs` [default: the database's
    /// path + `.outputs`].
    #[arg(long, env = "COLLIDE_OUTPUTS_DIR")]
    pub outputs_dir: Option<PathBuf>,
    /// Test hook, hidden from --help: `stand-in` swaps the coupling for the stand-in runner
    /// the service tests drive. Not a setting (no variable, no config key), so that no
    /// deployment can pick it by accident.
    #[arg(long, value_enum, default_value_t = RunnerArg::Encounter, hide = true)]
    pub runner: RunnerArg,
    /// Log filter, e.g. `debug` or `info,collide::worker=debug` [default: info,sqlx=warn].
    #[arg(long, env = "COLLIDE_LOG")]
    pub log: Option<String>,
}

impl JobFlags {
    fn partial(&self) -> Partial {
        Partial {
            db: self.db.clone(),
            workers: self.workers,
            threads_per_job: self.threads_per_job,
            max_particles_per_job: self.max_particles_per_job,
            lease_seconds: self.lease_seconds,
            max_attempts: self.max_attempts,
            checkpoint_dir: self.checkpoint_dir.clone(),
            checkpoint_seconds: self.checkpoint_seconds,
            outputs_dir: self.outputs_dir.clone(),
            ..Partial::default()
        }
    }

    /// Starts the log and resolves the settings: `own` (the command's other flags) and these
    /// flags over the `--config` file over the defaults.
    pub(super) fn settings(&self, own: Partial) -> anyhow::Result<Settings> {
        crate::telemetry::init(self.log.as_deref())?;
        let file = match &self.config {
            Some(path) => Partial::from_file(path)?,
            None => Partial::default(),
        };
        own.or(self.partial()).or(file).resolve()
    }

    /// The runner the flags ask for.
    pub(super) fn runner(&self, settings: &Settings) -> Arc<dyn JobRunner> {
        match self.runner {
            RunnerArg::Encounter => Arc::new(EncounterRunner::new(settings.limits.max_particles_per_job)),
            RunnerArg::StandIn => {
                tracing::warn!("running the stand-in runner: results are not physics (a test hook)");
                Arc::new(StandInRunner)
            }
        }
    }
}

/// `collide serve`'s flags: the shared ones and the API's, each also read from its
/// `COLLIDE_*` environment variable.
#[derive(Args, Debug)]
pub struct ServeArgs {
    #[command(flatten)]
    pub jobs: JobFlags,
    /// Address to listen on [default: 127.0.0.1:8080].
    #[arg(long, env = "COLLIDE_BIND")]
    pub bind: Option<SocketAddr>,
    /// File holding the one bearer token every request needs (an admin: a single-user server).
    #[arg(long, env = "COLLIDE_TOKEN_FILE")]
    pub token_file: Option<PathBuf>,
    /// TOML file of named callers, `[[callers]]` with `name`, `token`, `access` (`read`,
    /// `write` or `admin`): each caller sees and cancels only its own batches.
    #[arg(long, env = "COLLIDE_TOKENS_FILE")]
    pub tokens_file: Option<PathBuf>,
    /// With tokens, answer GETs without one too (every batch is then public).
    #[arg(long, env = "COLLIDE_PUBLIC_READS", num_args = 0..=1, default_missing_value = "true")]
    pub public_reads: Option<bool>,
    /// Allow a non-loopback --bind without a token.
    #[arg(long, env = "COLLIDE_INSECURE", num_args = 0..=1, default_missing_value = "true")]
    pub insecure: Option<bool>,
    /// Largest request body in bytes [default: 64 MiB].
    #[arg(long, env = "COLLIDE_MAX_BODY_BYTES")]
    pub max_body_bytes: Option<usize>,
    /// Most encounters in one batch [default: 10000].
    #[arg(long, env = "COLLIDE_MAX_ENCOUNTERS_PER_BATCH")]
    pub max_encounters_per_batch: Option<usize>,
    /// Most queued jobs; beyond, new batches get 503 [default: 100000].
    #[arg(long, env = "COLLIDE_MAX_QUEUE")]
    pub max_queue: Option<usize>,
    /// Seconds from a connection's start or its last response to the end of the next
    /// request's headers; idle and half-open connections close after it [default: 15].
    #[arg(long, env = "COLLIDE_HEADER_TIMEOUT_SECONDS")]
    pub header_timeout_seconds: Option<f64>,
    /// Seconds a request's body may take after its headers (408 after), and a response write
    /// may wait for the client [default: 120].
    #[arg(long, env = "COLLIDE_BODY_TIMEOUT_SECONDS")]
    pub body_timeout_seconds: Option<f64>,
    /// Connections served at once, capped below the open-file limit [default: 4096].
    #[arg(long, env = "COLLIDE_MAX_CONNECTIONS")]
    pub max_connections: Option<usize>,
    /// Batches read, checked and stored at once; more wait for a slot [default: 2].
    #[arg(long, env = "COLLIDE_MAX_CONCURRENT_BATCHES")]
    pub max_concurrent_batches: Option<usize>,
}

impl ServeArgs {
    /// The API's flags (the shared ones are [`JobFlags::partial`]).
    fn partial(&self) -> Partial {
        Partial {
            bind: self.bind,
            token_file: self.token_file.clone(),
            tokens_file: self.tokens_file.clone(),
            public_reads: self.public_reads,
            insecure: self.insecure,
            max_body_bytes: self.max_body_bytes,
            max_encounters_per_batch: self.max_encounters_per_batch,
            max_queue: self.max_queue,
            header_timeout_seconds: self.header_timeout_seconds,
            body_timeout_seconds: self.body_timeout_seconds,
            max_connections: self.max_connections,
            max_concurrent_batches: self.max_concurrent_batches,
            ..Partial::default()
        }
    }
}

pub fn run(args: &ServeArgs) -> anyhow::Result<()> {
    let settings = args.jobs.settings(args.partial())?;
    let runner = args.jobs.runner(&settings);
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    runtime.block_on(async {
        let app = Application::build(settings, runner).await?;
        println!("{}", serde_json::json!({"listening": app.local_addr()?.to_string()}));
        app.run(shutdown_signal()).await
    })
}

/// Resolves on SIGTERM (how Docker and systemd stop a service) or Ctrl-C.
pub(super) async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {}
        _ = term => {}
    }
    tracing::info!("shutdown signal received");
}
