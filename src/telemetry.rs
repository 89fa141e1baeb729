//! Logs and metrics. Logs go to stderr through `tracing` (filter: `--log` / `COLLIDE_LOG`,
//! else `info,sqlx=warn`); there is a line per request and one per job state change, with the
//! job id. `/metrics` renders [`Metrics`] and the store's counts in Prometheus text.

use crate::job::JobStatus;
use axum::extract::{MatchedPath, Request};
use axum::middleware::Next;
use axum::response::Response;
use std::fmt::Write;
use std::sync::Mutex;
use std::time::Instant;
use tracing_subscriber::EnvFilter;

/// The filter when none is given: every service event, and only sqlx's warnings (it logs each
/// statement at info).
pub const DEFAULT_LOG: &str = "info,sqlx=warn";

/// Installs the global subscriber with `filter` (`tracing_subscriber` directives).
///
/// Logging never decides a response: lines go to [`Stderr`], which drops a line it cannot write
/// (a full disk, a closed pipe) and counts it, and the subscriber's own report of a failed write
/// is off, since it is an `eprintln!` to the same stderr, which panics when that write fails
/// too, and the panic would drop the request's response after its work was done.
pub fn init(filter: Option<&str>) -> anyhow::Result<()> {
    let filter =
        EnvFilter::try_new(filter.unwrap_or(DEFAULT_LOG)).map_err(|e| anyhow::anyhow!("--log: {e}"))?;
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(|| Stderr)
        .with_ansi(ansi)
        .log_internal_errors(false)
        .try_init()
        .map_err(|e| anyhow::anyhow!("installing the log subscriber: {e}"))
}

/// Log lines that could not be written, since the start of the process (`/metrics`:
/// `collide_log_lines_dropped_total`). A process-wide count because the log is process-wide.
pub static LOG_LINES_DROPPED: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// The log's writer: stderr, where a line that cannot be written is dropped and counted
/// instead of failing (the subscriber writes each event in one `write_all`).
pub struct Stderr;

impl std::io::Write for Stderr {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if std::io::stderr().write_all(buf).is_err() {
            LOG_LINES_DROPPED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        let _ = std::io::stderr().flush();
        Ok(())
    }
}

/// One log line per request: method, route (not the raw path, which holds ids only as the
/// route's parameters), status and latency.
pub async fn log_request(req: Request, next: Next) -> Response {
    let method = req.method().clone();
    let uri = req.uri().path().to_owned();
    let route = req.extensions().get::<MatchedPath>().map(|m| m.as_str().to_owned());
    let started = Instant::now();
    let response = next.run(req).await;
    tracing::info!(
        %method,
        path = %uri,
        route = route.as_deref().unwrap_or("-"),
        status = response.status().as_u16(),
        ms = started.elapsed().as_secs_f64() * 1e3,
        "request"
    );
    response
}

/// Upper bounds (s) of the job-duration histogram: a second to eight hours, as runs range from
/// stand-in seconds to full-resolution SPH.
pub const DURATION_BUCKETS: [f64; 14] =
    [1.0, 5.0, 15.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1800.0, 3600.0, 7200.0, 14400.0, 21600.0, 28800.0];

/// The job durations this process observed (jobs that ended done or failed).
#[derive(Debug, Default)]
pub struct Metrics {
    durations: Mutex<Histogram>,
}

#[derive(Debug, Default)]
struct Histogram {
    counts: [u64; DURATION_BUCKETS.len()],
    count: u64,
    sum: f64,
}

impl Metrics {
    pub fn observe_job(&self, seconds: f64) {
        let mut h = self.durations.lock().expect("no code panics holding this lock");
        for (k, upper) in DURATION_BUCKETS.iter().enumerate() {
            if seconds <= *upper {
                h.counts[k] += 1;
            }
        }
        h.count += 1;
        h.sum += seconds;
    }

    /// The Prometheus text for the store's job counts by status and the duration histogram.
    /// `counts`: jobs by status; `by_worker`: running jobs by worker process (every process on
    /// the store, `collide worker`s included); `hosts`: the live worker processes by host.
    pub fn render(
        &self,
        counts: &[(JobStatus, i64)],
        by_worker: &[(String, i64)],
        hosts: &[crate::db::workers::HostWorkers],
    ) -> String {
        let of = |s: JobStatus| counts.iter().find(|(k, _)| *k == s).map_or(0, |(_, n)| *n);
        let mut out = String::new();
        let mut gauge = |name: &str, help: &str, value: i64| {
            let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {value}");
        };
        gauge("collide_queue_depth", "Jobs waiting for a worker.", of(JobStatus::Queued));
        gauge("collide_jobs_running", "Jobs running now.", of(JobStatus::Running));
        gauge("collide_jobs_done", "Jobs done (stored).", of(JobStatus::Done));
        gauge("collide_jobs_failed", "Jobs failed (stored).", of(JobStatus::Failed));
        gauge("collide_jobs_canceled", "Jobs canceled (stored).", of(JobStatus::Canceled));
        gauge("collide_jobs_no_contact", "Records answered as misses (stored).", of(JobStatus::NoContact));
        // Labelled gauges: one sample per label value (Prometheus's escapes in the value).
        let mut labelled =
            |name: &str, help: &str, label: &str, samples: &mut dyn Iterator<Item = (&str, i64)>| {
                let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} gauge");
                for (value, n) in samples {
                    let value = value.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n");
                    let _ = writeln!(out, "{name}{{{label}=\"{value}\"}} {n}");
                }
            };
        labelled(
            "collide_worker_jobs_running",
            "Jobs running now, by the worker process holding them (host:pid or its --name).",
            "worker",
            &mut by_worker.iter().map(|(w, n)| (w.as_str(), *n)),
        );
        labelled(
            "collide_workers",
            "Worker processes on the store now (renewing their presence), by host.",
            "host",
            &mut hosts.iter().map(|h| (h.host.as_str(), h.processes)),
        );
        labelled(
            "collide_worker_slots",
            "Jobs the worker processes on the store can run at once, by host.",
            "host",
            &mut hosts.iter().map(|h| (h.host.as_str(), h.slots)),
        );
        let h = self.durations.lock().expect("no code panics holding this lock");
        let name = "collide_job_duration_seconds";
        let _ = writeln!(out, "# HELP {name} Wall time of jobs that ended done or failed in this process.");
        let _ = writeln!(out, "# TYPE {name} histogram");
        for (k, upper) in DURATION_BUCKETS.iter().enumerate() {
            let _ = writeln!(out, "{name}_bucket{{le=\"{upper}\"}} {}", h.counts[k]);
        }
        let _ = writeln!(out, "{name}_bucket{{le=\"+Inf\"}} {}", h.count);
        let _ = writeln!(out, "{name}_sum {}", h.sum);
        let _ = writeln!(out, "{name}_count {}", h.count);
        let name = "collide_log_lines_dropped_total";
        let dropped = LOG_LINES_DROPPED.load(std::sync::atomic::Ordering::Relaxed);
        let _ =
            writeln!(out, "# HELP {name} Log lines that could not be written (a full disk, a closed pipe).");
        let _ = writeln!(out, "# TYPE {name} counter\n{name} {dropped}");
        out
    }
}
