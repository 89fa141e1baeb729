//! The server's settings: one typed [`Settings`], resolved once at start-up from command-line
//! flags, `COLLIDE_*` environment variables (clap reads both) and an optional TOML file, in that
//! order of precedence, over documented defaults. Nothing is looked up by name later.

use anyhow::{bail, Context};
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Every setting of `collide serve`.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub bind: SocketAddr,
    /// The store: an SQLite file (created when missing) or a PostgreSQL URL.
    pub db: crate::db::Location,
    /// Jobs run at once, each on its own rayon pool.
    pub workers: usize,
    pub threads_per_job: usize,
    /// Who may call, read from the token file or the tokens file at start-up; none: the server
    /// is open (loopback, or `--insecure`).
    pub callers: Vec<Caller>,
    /// With callers configured, GETs without a token are answered too, and see every batch.
    pub public_reads: bool,
    /// Allows a non-loopback bind without a token.
    pub insecure: bool,
    pub limits: Limits,
    pub queue: QueueSettings,
    pub checkpoints: CheckpointSettings,
    /// The outputs of jobs that keep them (`run.keep_outputs`): one folder per job, named by
    /// its id, served by `GET /v1/jobs/{id}/files`.
    pub outputs_dir: PathBuf,
}

/// One caller of the service: a name (what owns its batches), its bearer token and what the
/// token may do. Several tokens may share a name (a write token for the N-body run, a
/// read-only one for a dashboard): they see and own the same batches.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Caller {
    pub name: String,
    pub token: String,
    #[serde(default)]
    pub access: Access,
}

/// What a token may do.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Access {
    /// GET its caller's batches, jobs, results and statistics.
    Read,
    /// Read, submit batches, and cancel its caller's batches and jobs.
    #[default]
    Write,
    /// Write, and read and cancel every caller's.
    Admin,
}

/// The name of the one caller of `--token-file`, an admin (a single-user server).
pub const TOKEN_FILE_CALLER: &str = "default";

/// The tokens file: `[[callers]]` tables of `name`, `token` and `access`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TokensFile {
    callers: Vec<Caller>,
}

/// Reads and checks the tokens file: names of 1 to 64 letters, digits, `.`, `_` or `-`,
/// tokens of at least 16 characters (a guessable token is no protection), no token twice.
pub fn read_tokens_file(path: &Path) -> anyhow::Result<Vec<Caller>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("tokens file {} cannot be read", path.display()))?;
    let file: TokensFile =
        toml::from_str(&text).with_context(|| format!("tokens file {}", path.display()))?;
    if file.callers.is_empty() {
        bail!("tokens file {}: no [[callers]]", path.display());
    }
    for (i, c) in file.callers.iter().enumerate() {
        let name_ok = !c.name.is_empty()
            && c.name.len() <= 64
            && c.name.chars().all(|ch| ch.is_ascii_alphanumeric() || matches!(ch, '.' | '_' | '-'));
        if !name_ok {
            bail!(
                "tokens file {}: callers[{i}].name {:?} must be 1 to 64 letters, digits, '.', '_' or '-'",
                path.display(),
                c.name
            );
        }
        if c.token.trim() != c.token || c.token.chars().count() < 16 || c.token.contains(char::is_whitespace)
        {
            bail!(
                "tokens file {}: callers[{i}].token (of {:?}) must be at least 16 characters without spaces",
                path.display(),
                c.name
            );
        }
        if file.callers[..i].iter().any(|o| o.token == c.token) {
            bail!("tokens file {}: callers[{i}].token (of {:?}) is given twice", path.display(), c.name);
        }
    }
    Ok(file.callers)
}

/// Where and how often running SPH jobs save their state, so that a job put back in the queue
/// (a shutdown, a crash, a lost lease) resumes where it was instead of starting over.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckpointSettings {
    /// One file per running job, `<job id>.ckpt`, removed when the job ends.
    pub dir: PathBuf,
    /// Wall time between two saves of a running job; a stopped job (shutdown) saves at once.
    pub every: Duration,
}

/// What one request may ask for.
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    /// 64 MiB by default: a batch of 10 000 records of a few hundred bytes each with room to
    /// spare, where axum's default of 2 MB would cut real campaigns.
    pub max_body_bytes: usize,
    pub max_encounters_per_batch: usize,
    pub max_particles_per_job: u64,
    /// Queued jobs beyond which a new batch gets 503 with Retry-After.
    pub max_queue: usize,
    /// From a connection's start, or the end of its last response, to the end of the next
    /// request's headers: a half-open or idle keep-alive connection is closed after it.
    pub header_timeout: Duration,
    /// From the end of a request's headers to the end of its body (408 after it); also the
    /// longest a response write may wait for the client to read.
    pub body_timeout: Duration,
    /// Batches read, checked and stored at once; more wait for a slot (503 after
    /// `api::BATCH_SLOT_WAIT`). Each may hold up to 8 × its body + 48 KiB per record while it
    /// is handled (ARCHITECTURE.md, "Memory per request").
    pub max_concurrent_batches: usize,
    /// Connections served at once (fewer where the file-descriptor limit leaves less room,
    /// `api::server::connection_limit`); one more is answered 503 and closed.
    pub max_connections: usize,
}

/// How the queue treats running jobs.
#[derive(Clone, Debug, PartialEq)]
pub struct QueueSettings {
    /// A running job whose lease is not renewed within this time goes back to the queue.
    pub lease: Duration,
    /// Crashes (claims that ended in a lost lease or a panic) a job may have before it fails;
    /// graceful requeues at a shutdown do not count.
    pub max_attempts: u32,
}

impl QueueSettings {
    /// Progress is written, and so the lease renewed, every 2 s (users watch it), and at least
    /// five times per lease: a worker must miss four writes in a row to lose its job.
    pub fn heartbeat(&self) -> Duration {
        (self.lease / 5).min(MAX_HEARTBEAT)
    }
}

/// The longest time between two progress writes of a running job.
pub const MAX_HEARTBEAT: Duration = Duration::from_secs(2);

/// The defaults; `threads_per_job` takes every core, as one SPH run uses them all well.
pub const DEFAULT_BIND: &str = "127.0.0.1:8080";
pub const DEFAULT_DB: &str = "./collide.db";
pub const DEFAULT_WORKERS: usize = 1;
pub const DEFAULT_MAX_BODY_BYTES: usize = 64 * 1024 * 1024;
pub const DEFAULT_MAX_ENCOUNTERS_PER_BATCH: usize = 10_000;
pub const DEFAULT_MAX_PARTICLES_PER_JOB: u64 = 2_000_000;
pub const DEFAULT_MAX_QUEUE: usize = 100_000;
/// Long enough for a client that polls every few seconds to keep its connection, short enough
/// that a thousand idle or half-open connections are gone within a quarter of a minute.
pub const DEFAULT_HEADER_TIMEOUT_SECONDS: f64 = 15.0;
/// A 64 MiB batch (the body limit) at 5 Mbit/s takes 107 s.
pub const DEFAULT_BODY_TIMEOUT_SECONDS: f64 = 120.0;
/// Far above what the API's 512 request slots need, far below the usual hard limit on files.
pub const DEFAULT_MAX_CONNECTIONS: usize = 4096;
/// Checking a batch is CPU work on the blocking pool: two at once keep two cores busy, and at
/// the default limits bound what batches hold to about 2 GiB (ARCHITECTURE.md).
pub const DEFAULT_MAX_CONCURRENT_BATCHES: usize = 2;
/// Long enough that a busy machine never misses four heartbeats, short enough that a crashed
/// server's jobs restart within half a minute of the next start.
pub const DEFAULT_LEASE_SECONDS: f64 = 15.0;
pub const DEFAULT_MAX_ATTEMPTS: u32 = 3;
/// A save costs about one step's worth of writing (the particle state, tens of MB at the
/// largest runs); every five minutes a crash loses at most that much of a run of hours.
pub const DEFAULT_CHECKPOINT_SECONDS: f64 = 300.0;

/// The checkpoint folder beside the database: `collide.db` keeps its in `collide.db.checkpoints`
/// (with PostgreSQL, `./collide.checkpoints`). The store holds a copy of each; this folder is
/// the process's own.
pub fn default_checkpoint_dir(db: &crate::db::Location) -> PathBuf {
    db.sibling(".checkpoints")
}

/// The outputs folder beside the database: `collide.db` keeps its in `collide.db.outputs`
/// (with PostgreSQL, `./collide.outputs`). Workers on other machines write their jobs' kept
/// outputs to their own folder: for the API to serve them it must be one shared folder.
pub fn default_outputs_dir(db: &crate::db::Location) -> PathBuf {
    db.sibling(".outputs")
}

/// The settings as given (flags and environment, or a file), each optional.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Partial {
    pub bind: Option<SocketAddr>,
    pub db: Option<PathBuf>,
    pub workers: Option<usize>,
    pub threads_per_job: Option<usize>,
    pub token_file: Option<PathBuf>,
    pub tokens_file: Option<PathBuf>,
    pub public_reads: Option<bool>,
    pub insecure: Option<bool>,
    pub max_body_bytes: Option<usize>,
    pub max_encounters_per_batch: Option<usize>,
    pub max_particles_per_job: Option<u64>,
    pub max_queue: Option<usize>,
    pub header_timeout_seconds: Option<f64>,
    pub body_timeout_seconds: Option<f64>,
    pub max_connections: Option<usize>,
    pub max_concurrent_batches: Option<usize>,
    pub lease_seconds: Option<f64>,
    pub max_attempts: Option<u32>,
    pub checkpoint_dir: Option<PathBuf>,
    pub checkpoint_seconds: Option<f64>,
    pub outputs_dir: Option<PathBuf>,
}

impl Partial {
    /// Reads a TOML settings file with the same keys as the flags (snake_case).
    pub fn from_file(path: &Path) -> anyhow::Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("config file {}", path.display()))?;
        toml::from_str(&text).with_context(|| format!("config file {}", path.display()))
    }

    /// `self` where given, else `other`.
    pub fn or(self, other: Partial) -> Partial {
        Partial {
            bind: self.bind.or(other.bind),
            db: self.db.or(other.db),
            workers: self.workers.or(other.workers),
            threads_per_job: self.threads_per_job.or(other.threads_per_job),
            token_file: self.token_file.or(other.token_file),
            tokens_file: self.tokens_file.or(other.tokens_file),
            public_reads: self.public_reads.or(other.public_reads),
            insecure: self.insecure.or(other.insecure),
            max_body_bytes: self.max_body_bytes.or(other.max_body_bytes),
            max_encounters_per_batch: self.max_encounters_per_batch.or(other.max_encounters_per_batch),
            max_particles_per_job: self.max_particles_per_job.or(other.max_particles_per_job),
            max_queue: self.max_queue.or(other.max_queue),
            header_timeout_seconds: self.header_timeout_seconds.or(other.header_timeout_seconds),
            body_timeout_seconds: self.body_timeout_seconds.or(other.body_timeout_seconds),
            max_connections: self.max_connections.or(other.max_connections),
            max_concurrent_batches: self.max_concurrent_batches.or(other.max_concurrent_batches),
            lease_seconds: self.lease_seconds.or(other.lease_seconds),
            max_attempts: self.max_attempts.or(other.max_attempts),
            checkpoint_dir: self.checkpoint_dir.or(other.checkpoint_dir),
            checkpoint_seconds: self.checkpoint_seconds.or(other.checkpoint_seconds),
            outputs_dir: self.outputs_dir.or(other.outputs_dir),
        }
    }

    /// Fills in the defaults, reads the token file and checks the combination.
    pub fn resolve(self) -> anyhow::Result<Settings> {
        let bind = self.bind.unwrap_or_else(|| DEFAULT_BIND.parse().expect("the default address parses"));
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let callers = match (&self.token_file, &self.tokens_file) {
            (Some(_), Some(_)) => {
                bail!("give token_file (one token) or tokens_file (named callers), not both")
            }
            (None, None) => Vec::new(),
            (None, Some(path)) => read_tokens_file(path)?,
            (Some(path), None) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("token file {} cannot be read", path.display()))?;
                let token = text.trim().to_owned();
                if token.is_empty() {
                    bail!("token file {} is empty", path.display());
                }
                vec![Caller { name: TOKEN_FILE_CALLER.into(), token, access: Access::Admin }]
            }
        };
        let public_reads = self.public_reads.unwrap_or(false);
        if public_reads && callers.is_empty() {
            bail!("public_reads needs a token_file or tokens_file (without tokens every request is open)");
        }
        let insecure = self.insecure.unwrap_or(false);
        if callers.is_empty() && !bind.ip().is_loopback() && !insecure {
            bail!(
                "refusing to listen on {bind} without a token: anyone who reaches it could submit and \
                 cancel jobs. Give --token-file, bind to 127.0.0.1, or pass --insecure"
            );
        }
        let lease_seconds = self.lease_seconds.unwrap_or(DEFAULT_LEASE_SECONDS);
        if !(lease_seconds.is_finite() && lease_seconds > 0.0) {
            bail!("lease_seconds must be positive (got {lease_seconds})");
        }
        let checkpoint_seconds = self.checkpoint_seconds.unwrap_or(DEFAULT_CHECKPOINT_SECONDS);
        if !(checkpoint_seconds.is_finite() && checkpoint_seconds > 0.0) {
            bail!("checkpoint_seconds must be positive (got {checkpoint_seconds})");
        }
        let seconds = |name: &str, given: Option<f64>, default: f64| {
            let s = given.unwrap_or(default);
            if !(s.is_finite() && s > 0.0 && s <= 86_400.0) {
                bail!("{name} must be between 0 and 86400 seconds (got {s})");
            }
            Ok(Duration::from_secs_f64(s))
        };
        let header_timeout =
            seconds("header_timeout_seconds", self.header_timeout_seconds, DEFAULT_HEADER_TIMEOUT_SECONDS)?;
        let body_timeout =
            seconds("body_timeout_seconds", self.body_timeout_seconds, DEFAULT_BODY_TIMEOUT_SECONDS)?;
        let db = crate::db::Location::parse(self.db.as_deref().unwrap_or(Path::new(DEFAULT_DB)).as_os_str());
        let positive = |name: &str, n: usize| {
            if n == 0 {
                bail!("{name} must be at least 1");
            }
            Ok(n)
        };
        Ok(Settings {
            bind,
            checkpoints: CheckpointSettings {
                dir: self.checkpoint_dir.unwrap_or_else(|| default_checkpoint_dir(&db)),
                every: Duration::from_secs_f64(checkpoint_seconds),
            },
            outputs_dir: self.outputs_dir.unwrap_or_else(|| default_outputs_dir(&db)),
            db,
            // 0: `collide serve --workers 0` serves the API alone, `collide worker`s run the jobs.
            workers: self.workers.unwrap_or(DEFAULT_WORKERS),
            threads_per_job: positive("threads_per_job", self.threads_per_job.unwrap_or(cores))?,
            callers,
            public_reads,
            insecure,
            limits: Limits {
                max_body_bytes: self.max_body_bytes.unwrap_or(DEFAULT_MAX_BODY_BYTES),
                max_encounters_per_batch: positive(
                    "max_encounters_per_batch",
                    self.max_encounters_per_batch.unwrap_or(DEFAULT_MAX_ENCOUNTERS_PER_BATCH),
                )?,
                max_particles_per_job: self.max_particles_per_job.unwrap_or(DEFAULT_MAX_PARTICLES_PER_JOB),
                max_queue: self.max_queue.unwrap_or(DEFAULT_MAX_QUEUE),
                header_timeout,
                body_timeout,
                max_connections: positive(
                    "max_connections",
                    self.max_connections.unwrap_or(DEFAULT_MAX_CONNECTIONS),
                )?,
                max_concurrent_batches: positive(
                    "max_concurrent_batches",
                    self.max_concurrent_batches.unwrap_or(DEFAULT_MAX_CONCURRENT_BATCHES),
                )?,
            },
            queue: QueueSettings {
                lease: Duration::from_secs_f64(lease_seconds),
                max_attempts: self.max_attempts.unwrap_or(DEFAULT_MAX_ATTEMPTS).max(1),
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_win_over_the_file_and_the_file_over_the_defaults() {
        let dir = std::env::temp_dir().join(format!("collide-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("serve.toml");
        std::fs::write(&file, "workers = 3\nmax_queue = 7\nlease_seconds = 4.5\n").unwrap();
        let flags = Partial { workers: Some(2), ..Partial::default() };
        let s = flags.or(Partial::from_file(&file).unwrap()).resolve().unwrap();
        assert_eq!(s.workers, 2);
        assert_eq!(s.limits.max_queue, 7);
        assert_eq!(s.queue.lease, Duration::from_secs_f64(4.5));
        assert_eq!(s.limits.max_body_bytes, DEFAULT_MAX_BODY_BYTES);
        assert_eq!(s.bind.to_string(), DEFAULT_BIND);
        assert_eq!(s.checkpoints.dir, PathBuf::from("./collide.db.checkpoints"));
        assert_eq!(s.checkpoints.every, Duration::from_secs_f64(DEFAULT_CHECKPOINT_SECONDS));
        std::fs::write(&file, "wokers = 3\n").unwrap();
        assert!(format!("{:#}", Partial::from_file(&file).unwrap_err()).contains("unknown field"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_open_address_needs_a_token_or_insecure() {
        let open = Partial { bind: Some("0.0.0.0:8080".parse().unwrap()), ..Partial::default() };
        assert!(format!("{:#}", open.clone().resolve().unwrap_err()).contains("--insecure"));
        let insecure = Partial { insecure: Some(true), ..open };
        assert!(insecure.resolve().unwrap().insecure);
    }

    #[test]
    fn progress_is_written_at_least_every_two_seconds_and_five_times_a_lease() {
        let q = |s: f64| QueueSettings { lease: Duration::from_secs_f64(s), max_attempts: 3 }.heartbeat();
        assert_eq!(q(60.0), MAX_HEARTBEAT);
        assert_eq!(q(2.0), Duration::from_millis(400));
    }
}
