//! Building and running the server. [`Application::build`] binds the listener first (so a test
//! can ask for port 0 and read the port back), then opens the database and applies the
//! migrations; [`Application::run`] serves until the shutdown future resolves, then stops the
//! workers, which put their running jobs back in the queue.

use crate::api::{self, AppState};
use crate::config::Settings;
use crate::db::Store;
use crate::telemetry::Metrics;
use crate::worker::cancel::Controls;
use crate::worker::runner::JobRunner;
use crate::worker::{WorkerContext, Workers};
use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use tokio::net::TcpListener;
use tokio::sync::Notify;

pub struct Application {
    listener: TcpListener,
    state: AppState,
    /// The workers' own connections (`Store::open_for_workers`).
    worker_store: Store,
    /// Connections served at once (`api::server::connection_limit`).
    connections: usize,
}

/// How long a shutdown waits for open connections to finish their requests before it closes
/// them and stops the workers (which save their runs' state and requeue them).
pub const SHUTDOWN_GRACE: std::time::Duration = std::time::Duration::from_secs(10);

impl Application {
    pub async fn build(settings: Settings, runner: Arc<dyn JobRunner>) -> anyhow::Result<Self> {
        let listener = TcpListener::bind(settings.bind).await?;
        let fds = api::server::raise_fd_limit();
        let connections = api::server::connection_limit(settings.limits.max_connections, fds);
        if connections < settings.limits.max_connections {
            tracing::warn!(
                open_files = fds,
                max_connections = connections,
                "the open-file limit leaves room for fewer connections than max_connections"
            );
        }
        let store = Store::open(&settings.db).await?;
        let connection = store.connection().await?;
        tracing::info!(db = %settings.db.display(), ?connection, "database open");
        crate::worker::checkpoints::prepare(&store, &settings.checkpoints.dir).await?;
        let worker_store = Store::open_for_workers(&settings.db, settings.workers).await?;
        let batch_slots = settings.limits.max_concurrent_batches;
        let state = AppState {
            store,
            runner,
            controls: Arc::new(Controls::default()),
            metrics: Arc::new(Metrics::default()),
            settings: Arc::new(settings),
            wake: Arc::new(Notify::new()),
            admission: Arc::new(tokio::sync::Semaphore::new(api::MAX_CONCURRENT_REQUESTS)),
            statistics_admission: Arc::new(tokio::sync::Semaphore::new(api::MAX_CONCURRENT_STATISTICS)),
            batch_admission: Arc::new(tokio::sync::Semaphore::new(batch_slots)),
        };
        Ok(Self { listener, state, worker_store, connections })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Serves and works until `shutdown` resolves; then stops the runs (they go back to the
    /// queue) while requests in flight finish (for at most [`SHUTDOWN_GRACE`]), and closes the
    /// database.
    pub async fn run(self, shutdown: impl Future<Output = ()> + Send + 'static) -> anyhow::Result<()> {
        let s = &self.state.settings;
        let ctx = Arc::new(WorkerContext {
            store: self.worker_store.clone(),
            runner: self.state.runner.clone(),
            controls: self.state.controls.clone(),
            metrics: self.state.metrics.clone(),
            queue: s.queue.clone(),
            checkpoints: s.checkpoints.clone(),
            outputs_dir: s.outputs_dir.clone(),
            threads_per_job: s.threads_per_job,
            wake: self.state.wake.clone(),
            name: crate::worker::default_name(),
        });
        let workers = Workers::spawn(ctx, s.workers)?;
        tracing::info!(
            addr = %self.listener.local_addr()?,
            workers = s.workers,
            threads_per_job = s.threads_per_job,
            "listening"
        );
        let store = self.state.store.clone();
        // At the signal the workers stop their runs (each saves its state and goes back to the
        // queue) while the HTTP server drains; the drain lasts at most SHUTDOWN_GRACE, so a
        // client holding a half-sent request or an idle keep-alive connection cannot keep the
        // server from stopping: after it the remaining connections are dropped.
        let (signal, signalled) = tokio::sync::watch::channel(false);
        tokio::spawn(async move {
            shutdown.await;
            let _ = signal.send(true);
        });
        let limits = api::server::ConnectionLimits {
            header_timeout: s.limits.header_timeout,
            body_timeout: s.limits.body_timeout,
            max_connections: self.connections,
        };
        let server = api::server::serve(
            self.listener,
            api::router(self.state.clone()),
            limits,
            signalled.clone(),
            SHUTDOWN_GRACE,
        );
        let mut stop_on = signalled;
        let stopping = async {
            let _ = stop_on.wait_for(|s| *s).await;
            tracing::info!("shutting down: requeueing running jobs");
            workers.shutdown().await;
        };
        tokio::join!(server, stopping);
        store.close().await;
        self.worker_store.close().await;
        tracing::info!("stopped");
        Ok(())
    }
}

/// `collide worker`: the workers and the reaper alone, on the store of `settings.db` (migrated
/// first), until `shutdown` resolves; then the running jobs go back to the queue, as a
/// server's do. Prints `{"working": NAME, "workers": N}` on stdout once it claims. The API
/// process (`collide serve --workers 0`, or any server) queues the jobs; a worker learns of them
/// by polling (`worker::IDLE_POLL`), and of a cancel through its heartbeat, which then fails.
pub async fn run_workers(
    settings: Settings,
    runner: Arc<dyn JobRunner>,
    name: String,
    shutdown: impl Future<Output = ()>,
) -> anyhow::Result<()> {
    let store = Store::open(&settings.db).await?;
    crate::worker::checkpoints::prepare(&store, &settings.checkpoints.dir).await?;
    let worker_store = Store::open_for_workers(&settings.db, settings.workers).await?;
    let ctx = Arc::new(WorkerContext {
        store: worker_store.clone(),
        runner,
        controls: Arc::new(Controls::default()),
        metrics: Arc::new(Metrics::default()),
        queue: settings.queue.clone(),
        checkpoints: settings.checkpoints.clone(),
        outputs_dir: settings.outputs_dir.clone(),
        threads_per_job: settings.threads_per_job,
        wake: Arc::new(Notify::new()),
        name: name.clone(),
    });
    let workers = Workers::spawn(ctx, settings.workers)?;
    tracing::info!(db = %settings.db.display(), worker = %name, workers = settings.workers, "working");
    println!("{}", serde_json::json!({"working": name, "workers": settings.workers}));
    shutdown.await;
    tracing::info!("shutting down: requeueing running jobs");
    workers.shutdown().await;
    store.close().await;
    worker_store.close().await;
    tracing::info!("stopped");
    Ok(())
}
