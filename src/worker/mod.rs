//! The workers: N tasks that each claim one job at a time and run it on their own rayon pool
//! (the run itself happens on `spawn_blocking`, never on the async runtime's threads), plus a
//! reaper that puts jobs with expired leases back in the queue and keeps the process's row in
//! the store's list of worker processes (`db::workers`) alive.

pub mod cancel;
pub mod checkpoints;
pub mod encounter;
mod run;
pub mod runner;
pub mod stand_in;

use crate::config::{CheckpointSettings, QueueSettings};
use crate::telemetry::Metrics;
use cancel::Controls;
use runner::JobRunner;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{watch, Notify};
use tokio::task::JoinHandle;

/// An idle worker looks at the queue this often even without a wake-up (another process may
/// have queued or requeued a job).
const IDLE_POLL: Duration = Duration::from_millis(500);
/// After a database error a worker waits this long before trying again.
const ERROR_BACKOFF: Duration = Duration::from_secs(1);

/// What every worker shares.
pub struct WorkerContext {
    pub store: crate::db::Store,
    pub runner: Arc<dyn JobRunner>,
    pub controls: Arc<Controls>,
    pub metrics: Arc<Metrics>,
    pub queue: QueueSettings,
    pub checkpoints: CheckpointSettings,
    /// Where jobs with `run.keep_outputs` write their outputs, one folder per job.
    pub outputs_dir: std::path::PathBuf,
    pub threads_per_job: usize,
    /// Notified when jobs are queued, so an idle worker starts at once.
    pub wake: Arc<Notify>,
    /// This process's name among the store's workers (`jobs.worker` is it plus `/index`).
    pub name: String,
}

/// A process's default worker name: `host:pid`, the host from the kernel (Linux) or
/// `$HOSTNAME`.
pub fn default_name() -> String {
    format!("{}:{}", hostname(), std::process::id())
}

/// This machine's name, from the kernel (Linux) or `$HOSTNAME`.
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| h.trim().to_owned())
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "localhost".to_owned())
}

/// The running workers and reaper.
pub struct Workers {
    handles: Vec<JoinHandle<()>>,
    shutdown: watch::Sender<bool>,
}

impl Workers {
    /// Starts `n` workers, each with a rayon pool of `ctx.threads_per_job` threads, and the
    /// reaper (which also requeues, at once, the jobs a crashed predecessor left behind once
    /// their leases expire). A process with workers is listed among the store's worker
    /// processes while it runs.
    pub fn spawn(ctx: Arc<WorkerContext>, n: usize) -> anyhow::Result<Self> {
        let (shutdown, rx) = watch::channel(false);
        let mut handles = Vec::with_capacity(n + 1);
        for index in 0..n {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(ctx.threads_per_job)
                .thread_name(move |t| format!("job-{index}-{t}"))
                .build()?;
            handles.push(tokio::spawn(work(index, ctx.clone(), Arc::new(pool), rx.clone())));
        }
        handles.push(tokio::spawn(reap(ctx, n, rx)));
        Ok(Self { handles, shutdown })
    }

    /// Stops claiming, stops the running jobs and puts them back in the queue, and waits for
    /// every worker to finish.
    pub async fn shutdown(self) {
        let _ = self.shutdown.send(true);
        for h in self.handles {
            let _ = h.await;
        }
    }
}

async fn work(
    index: usize,
    ctx: Arc<WorkerContext>,
    pool: Arc<rayon::ThreadPool>,
    mut shutdown: watch::Receiver<bool>,
) {
    let name = format!("{}/{index}", ctx.name);
    while !*shutdown.borrow() {
        match ctx.store.claim(ctx.queue.lease, &name).await {
            Ok(Some(job)) => run::run_job(&ctx, &pool, index, job, &mut shutdown).await,
            Ok(None) => {
                tokio::select! {
                    _ = ctx.wake.notified() => {}
                    _ = tokio::time::sleep(IDLE_POLL) => {}
                    _ = shutdown.changed() => {}
                }
            }
            Err(e) => {
                tracing::error!(worker = index, error = %e, "claiming a job failed");
                tokio::time::sleep(ERROR_BACKOFF).await;
            }
        }
    }
}

async fn reap(ctx: Arc<WorkerContext>, slots: usize, mut shutdown: watch::Receiver<bool>) {
    let presence = (slots > 0).then(|| crate::db::workers::Presence {
        name: ctx.name.clone(),
        host: hostname(),
        slots: slots as i64,
        threads_per_job: ctx.threads_per_job as i64,
    });
    let started = crate::db::now_ms();
    let mut tick = tokio::time::interval(ctx.queue.heartbeat());
    while !*shutdown.borrow() {
        tokio::select! {
            _ = tick.tick() => {}
            _ = shutdown.changed() => break,
        }
        // Live for a lease from now: renewed every heartbeat, so it lapses only when the
        // process dies or stalls as long as a job's lease would.
        if let Some(p) = &presence {
            if let Err(e) = ctx.store.announce(p, started, ctx.queue.lease).await {
                tracing::error!(error = %e, "renewing this worker process's presence failed");
            }
        }
        match ctx.store.remove_expired_workers().await {
            Ok(gone) => {
                for name in &gone {
                    tracing::warn!(worker = %name, "a worker process stopped renewing its presence");
                }
            }
            Err(e) => tracing::error!(error = %e, "removing expired worker processes failed"),
        }
        match ctx.store.requeue_expired(ctx.queue.max_attempts).await {
            Ok(jobs) => {
                for e in &jobs {
                    tracing::warn!(job_id = %e.id, status = e.status.as_str(), attempts = e.attempts, "lease expired");
                }
                if !jobs.is_empty() {
                    ctx.wake.notify_waiters();
                }
            }
            Err(e) => tracing::error!(error = %e, "requeueing expired leases failed"),
        }
    }
    if presence.is_some() {
        if let Err(e) = ctx.store.leave(&ctx.name).await {
            tracing::warn!(error = %e, "removing this worker process from the store's list failed");
        }
    }
}
