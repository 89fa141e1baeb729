//! Building and running the server. [`Application::build`] binds the listener first (so a test
//! can ask for port 0 and read the port back), then opens the database and applies the
//! migrations; [`Application::run`] serves until the shutdown future resolves, then stops the
//! workers, which put their running jobs back in the queue.

use crate::api::{self, AppState};
use crate::config::Settings;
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
}

impl Application {
    pub async fn build(settings: Settings, runner: Arc<dyn JobRunner>) -> anyhow::Result<Self> {
        let listener = TcpListener::bind(settings.bind).await?;
        let pool = crate::db::open(&settings.db).await?;
        let pragmas = crate::db::pragmas(&pool).await?;
        tracing::info!(db = %settings.db.display(), ?pragmas, "database open");
        crate::worker::checkpoints::prepare(&pool, &settings.checkpoints.dir).await?;
        let state = AppState {
            pool,
            runner,
            controls: Arc::new(Controls::default()),
            metrics: Arc::new(Metrics::default()),
            settings: Arc::new(settings),
            wake: Arc::new(Notify::new()),
        };
        Ok(Self { listener, state })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Serves and works until `shutdown` resolves; then lets requests in flight finish, stops
    /// the runs (they go back to the queue) and closes the database.
    pub async fn run(self, shutdown: impl Future<Output = ()> + Send + 'static) -> anyhow::Result<()> {
        let s = &self.state.settings;
        let ctx = Arc::new(WorkerContext {
            pool: self.state.pool.clone(),
            runner: self.state.runner.clone(),
            controls: self.state.controls.clone(),
            metrics: self.state.metrics.clone(),
            queue: s.queue.clone(),
            checkpoints: s.checkpoints.clone(),
            outputs_dir: s.outputs_dir.clone(),
            threads_per_job: s.threads_per_job,
            wake: self.state.wake.clone(),
        });
        let workers = Workers::spawn(ctx, s.workers)?;
        tracing::info!(
            addr = %self.listener.local_addr()?,
            workers = s.workers,
            threads_per_job = s.threads_per_job,
            "listening"
        );
        let pool = self.state.pool.clone();
        axum::serve(self.listener, api::router(self.state)).with_graceful_shutdown(shutdown).await?;
        tracing::info!("shutting down: requeueing running jobs");
        workers.shutdown().await;
        pool.close().await;
        tracing::info!("stopped");
        Ok(())
    }
}
