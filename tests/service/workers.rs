//! Worker processes on one store: `collide serve --workers 0` serves the API alone and three
//! `collide worker` processes run the jobs on its SQLite file, or on one PostgreSQL database
//! (as they would from several machines). A worker SIGKILLed while it holds two jobs loses them
//! to the others once their leases expire, and restarted under the same name it writes over
//! nothing.

use crate::support::*;
use serde_json::json;
use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::time::Duration;

/// A stand-in worker named `name` with `slots` jobs at once and 2 s leases.
fn stand_in_worker(db: &Path, name: &str, slots: usize) -> WorkerProcess {
    let slots = slots.to_string();
    let args = ["--threads-per-job", "1", "--lease-seconds", "2", "--name", name, "--workers", &slots];
    WorkerProcess::start(db, Runner::StandIn, &args)
}

/// (id, status, attempts, worker, results stored) of every job, and the results' (job, created_at).
type Rows = (Vec<(String, String, i64, Option<String>, i64)>, Vec<(String, i64)>);

async fn rows(store: &TestStore) -> Rows {
    let pool = store.pool().await;
    let rows = collide::with_pool!(&pool, p => {
        let jobs = sqlx::query_as(
            "SELECT j.id, j.status, j.attempts, j.worker, count(r.job_id) FROM jobs j
             LEFT JOIN results r ON r.job_id = j.id GROUP BY j.id, j.status, j.attempts, j.worker ORDER BY j.id",
        )
        .fetch_all(p)
        .await
        .unwrap();
        let results = sqlx::query_as("SELECT job_id, created_at FROM results ORDER BY job_id")
            .fetch_all(p)
            .await
            .unwrap();
        (jobs, results)
    });
    pool.close().await;
    rows
}

/// Some(()) once `/metrics` shows `processes` live worker processes with `slots` slots on `host`.
async fn live_on_host(
    c: &reqwest::Client,
    server: &Server,
    host: &str,
    processes: usize,
    slots: usize,
) -> Option<()> {
    let m = c.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    let shown = |line: String| m.lines().any(|l| l == line);
    (shown(format!("collide_workers{{host=\"{host}\"}} {processes}"))
        && shown(format!("collide_worker_slots{{host=\"{host}\"}} {slots}")))
    .then_some(())
}

#[tokio::test]
async fn three_worker_processes_share_the_queue_and_a_killed_one_loses_its_jobs_to_the_others() {
    let dir = scratch();
    three_workers_and_a_kill(&TestStore::sqlite(&dir)).await;
}

/// The same on one PostgreSQL database, where claims race through `FOR UPDATE SKIP LOCKED`.
#[tokio::test]
async fn three_worker_processes_on_postgresql_share_the_queue_and_a_killed_one_loses_its_jobs() {
    if let Some(store) = TestStore::postgres("three_worker_processes_on_postgresql").await {
        three_workers_and_a_kill(&store).await;
    }
}

async fn three_workers_and_a_kill(store: &TestStore) {
    let db = store.db.clone();
    let started = std::time::Instant::now();
    let server = Server::start(&db, &["--workers", "0", "--lease-seconds", "2"]);
    let mut a = stand_in_worker(&db, "wa", 2);
    let _b = stand_in_worker(&db, "wb", 2);
    let _c = stand_in_worker(&db, "wc", 2);
    let c = client();
    // /metrics lists the live worker processes by host: three here, two slots each (the API
    // process, with no workers, is none of them).
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap().trim().to_owned();
    wait_for(Duration::from_secs(10), "three live worker processes", || {
        live_on_host(&c, &server, &host, 3, 6)
    })
    .await;
    let health = get_json(&c, &server.url("/healthz")).await;
    assert_eq!((&health["status"], &health["store"]), (&json!("ok"), &json!(store.backend)), "{health}");
    // Twelve stand-in jobs of ~3 s of one core each (six at once on this machine's cores).
    let records: Vec<_> = (0..12).map(record).collect();
    let (status, created) =
        post_batch(&c, &server, &json!({"encounters": records, "run": {"particles": 3000}})).await;
    assert_eq!(status, 202, "{created}");
    let ids = job_ids(&created);
    assert_eq!(ids.len(), 12);
    let held_by_wa = |jobs: &[(String, String, i64, Option<String>, i64)]| -> HashSet<String> {
        jobs.iter()
            .filter(|(_, status, _, worker, _)| {
                status == "running" && worker.as_deref().is_some_and(|w| w.starts_with("wa/"))
            })
            .map(|(id, ..)| id.clone())
            .collect()
    };
    wait_for(Duration::from_secs(60), "worker wa holding two jobs", || async {
        (held_by_wa(&rows(store).await.0).len() == 2).then_some(())
    })
    .await;
    a.kill();
    // What the killed process held, as the store has it (its leases still run for 2 s).
    let held = held_by_wa(&rows(store).await.0);
    assert_eq!(held.len(), 2, "wa held two jobs at the kill");
    // /metrics counts the running jobs by worker process, every process on the store.
    let metrics = c.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    assert!(metrics.contains("collide_worker_jobs_running{worker=\"wa\"} 2"), "{metrics}");
    wait_for(Duration::from_secs(180), "every job done", || async {
        let page = get_json(&c, &server.url("/v1/jobs?status=done")).await;
        (page["jobs"].as_array().unwrap().len() == ids.len()).then_some(())
    })
    .await;
    // The killed process's presence lapsed with its leases, and a reaper removed it.
    wait_for(Duration::from_secs(10), "two live worker processes", || live_on_host(&c, &server, &host, 2, 4))
        .await;
    let (jobs, results) = rows(store).await;
    assert_eq!(jobs.len(), 12);
    let by_id: HashMap<_, _> =
        jobs.iter().map(|(id, s, n, w, r)| (id.clone(), (s, *n, w.clone(), *r))).collect();
    for (id, (status, attempts, worker, stored)) in &by_id {
        assert_eq!((status.as_str(), *stored), ("done", 1), "{id}: one result per job");
        let worker = worker.as_deref().unwrap_or_default();
        assert!(
            ["wa/", "wb/", "wc/"].iter().any(|p| worker.starts_with(p)),
            "{id} ran on {worker:?}: the API runs none"
        );
        if held.contains(id) {
            assert_eq!(*attempts, 2, "{id} was held by the killed worker: its second attempt finished it");
            assert!(!worker.starts_with("wa/"), "{id} finished on {worker}, another worker");
        } else {
            assert_eq!(*attempts, 1, "{id} ran once");
        }
    }
    // The killed worker, restarted under its name, finds nothing to claim and writes nothing.
    let mut again = stand_in_worker(&db, "wa", 2);
    tokio::time::sleep(Duration::from_secs(3)).await;
    again.terminate(Duration::from_secs(20));
    let attempts: i64 = jobs.iter().map(|j| j.2).sum();
    let jobs_count = jobs.len();
    assert_eq!(rows(store).await, (jobs, results), "the restarted worker changed no job and no result");
    println!(
        "{}: {} jobs, {attempts} attempts ({} retried after the kill), {:.1} s from start to the restarted worker's stop",
        store.backend,
        jobs_count,
        held.len(),
        started.elapsed().as_secs_f64()
    );
}

/// `deploy/slurm/collide-worker.sbatch`, run as Slurm would run one array task (its `#SBATCH`
/// lines are comments to bash): the worker is named after the array job and task, runs
/// `COLLIDE_WORKERS` jobs at once on the task's CPUs shared out, shows in `/metrics` by host
/// with its slots, and at SIGTERM (Slurm's warning before the time limit) leaves cleanly, taking
/// its presence with it. On PostgreSQL where a server is given, else on SQLite.
#[tokio::test]
async fn the_slurm_script_starts_a_worker_named_after_its_array_task() {
    let dir = scratch();
    let store = match TestStore::postgres("the_slurm_script").await {
        Some(pg) => pg,
        None => TestStore::sqlite(&dir),
    };
    let server = Server::start(&store.db, &["--workers", "0", "--lease-seconds", "2"]);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/slurm/collide-worker.sbatch");
    let mut task = std::process::Command::new("bash")
        .arg(&script)
        .env("COLLIDE_DB", &store.db)
        .env("COLLIDE_BIN", env!("CARGO_BIN_EXE_collide"))
        .env("COLLIDE_WORKERS", "2")
        .env("COLLIDE_LEASE_SECONDS", "2")
        .env("COLLIDE_LOG", "warn")
        .env("SLURM_ARRAY_JOB_ID", "4242")
        .env("SLURM_ARRAY_TASK_ID", "7")
        .env("SLURM_CPUS_PER_TASK", "4")
        .env("TMPDIR", dir.path())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(task.stdout.take().unwrap()), &mut line)
        .unwrap();
    let ready: serde_json::Value = serde_json::from_str(&line).unwrap_or_else(|_| panic!("{line:?}"));
    assert_eq!(ready, json!({"working": "collide-4242_7", "workers": 2}));
    assert!(
        dir.path().join("collide-4242_7").join("checkpoints").is_dir(),
        "checkpoints on the task's scratch"
    );
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap().trim().to_owned();
    let c = client();
    wait_for(Duration::from_secs(10), "the task's worker in /metrics", || {
        live_on_host(&c, &server, &host, 1, 2)
    })
    .await;
    // SAFETY: kill(2) on our own child's pid, which we have not yet reaped.
    assert_eq!(unsafe { libc::kill(task.id() as i32, libc::SIGTERM) }, 0);
    let status = task.wait().unwrap();
    assert!(status.success(), "the worker left with {status}");
    let m = c.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    assert!(!m.contains(&format!("collide_workers{{host=\"{host}\"}}")), "it took its presence with it: {m}");
}
