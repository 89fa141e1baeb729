//! Never lost, never run twice: a SIGKILLed server's running jobs are requeued once their
//! leases expire (real SPH jobs, the server's own runner), and a SIGTERMed server puts them back
//! in the queue itself (the stand-in; `encounter.rs` SIGTERMs and SIGKILLs a real job and checks
//! that it resumes from its checkpoint to the uninterrupted run's result).

use crate::support::*;
use serde_json::json;
use std::collections::HashSet;
use std::time::{Duration, Instant};

async fn running_in_file(db: &std::path::Path) -> HashSet<String> {
    let pool =
        sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(db)).await.unwrap();
    let ids: Vec<String> =
        sqlx::query_scalar("SELECT id FROM jobs WHERE status = 'running'").fetch_all(&pool).await.unwrap();
    pool.close().await;
    ids.into_iter().collect()
}

async fn results_per_job(db: &std::path::Path) -> Vec<(String, i64)> {
    let pool =
        sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(db)).await.unwrap();
    let rows = sqlx::query_as(
        "SELECT j.id, count(r.job_id) FROM jobs j LEFT JOIN results r ON r.job_id = j.id GROUP BY j.id",
    )
    .fetch_all(&pool)
    .await
    .unwrap();
    pool.close().await;
    rows
}

#[tokio::test]
async fn after_a_sigkill_every_job_finishes_once_and_only_the_running_ones_ran_twice() {
    let dir = scratch();
    let db = db_path(&dir);
    let args =
        ["--workers", "2", "--threads-per-job", "1", "--lease-seconds", "2", "--checkpoint-seconds", "1"];
    let start =
        || Server::start_runner(&db, Runner::Encounter, &args, "info,sqlx=warn,collide::telemetry=warn");
    let mut server = start();
    let c = client();
    // Four real SPH jobs of a few seconds each on one thread (the same pair at four times).
    // At 2 collision times session 9's solver ran a job's SPH part in a fraction of a second
    // (its set-up, at progress 0, is most of it), and under CI's load the test once never saw
    // two jobs past progress 0 at the same time: at 32 the SPH part takes seconds.
    let records: Vec<_> = (0..4)
        .map(|i| {
            let mut r = tiny_collision();
            r["t"] = json!(i);
            r
        })
        .collect();
    let run = json!({"particles": 400, "model": "sph", "end_time_factor": 32.0});
    let (status, created) = post_batch(&c, &server, &json!({"encounters": records, "run": run})).await;
    assert_eq!(status, 202, "{created}");
    let ids = job_ids(&created);
    wait_for(Duration::from_secs(60), "two jobs under way", || async {
        let page = get_json(&c, &server.url("/v1/jobs?status=running")).await;
        let under_way =
            page["jobs"].as_array().unwrap().iter().filter(|j| j["progress"].as_f64().unwrap() > 0.0).count();
        (under_way == 2).then_some(())
    })
    .await;
    server.kill();
    let running = running_in_file(&db).await;
    // Two, unless the kill fell between one job's end and the next claim.
    assert!(!running.is_empty() && running.len() <= 2, "jobs running at the kill: {running:?}");

    let restarted = Instant::now();
    let server = start();
    wait_for(Duration::from_secs(180), "every job done after the restart", || async {
        let page = get_json(&c, &server.url("/v1/jobs?status=done")).await;
        (page["jobs"].as_array().unwrap().len() == ids.len()).then_some(())
    })
    .await;
    println!(
        "crash recovery: {} jobs, {} running at SIGKILL, all done {:.2} s after the restart (lease 2 s)",
        ids.len(),
        running.len(),
        restarted.elapsed().as_secs_f64()
    );
    for id in &ids {
        let j = job(&c, &server, id).await;
        let want = if running.contains(id) { 2 } else { 1 };
        assert_eq!(j["attempts"], want, "job {id}: {j}");
        let r = c.get(server.url(&format!("/v1/jobs/{id}/result"))).send().await.unwrap();
        assert_eq!(r.status(), 200);
    }
    drop(server);
    let per_job = results_per_job(&db).await;
    assert_eq!(per_job.len(), ids.len());
    assert!(per_job.iter().all(|(_, n)| *n == 1), "exactly one result per job: {per_job:?}");
    let left = std::fs::read_dir(dir.path().join("collide.db.checkpoints")).unwrap().count();
    assert_eq!(left, 0, "every finished job's checkpoint is removed");
}

#[tokio::test]
async fn sigterm_puts_running_jobs_back_in_the_queue_and_they_finish_after_a_restart() {
    let dir = scratch();
    let db = db_path(&dir);
    // A long lease: only the graceful requeue, not an expiry, can explain a quick restart.
    let args = ["--workers", "1", "--threads-per-job", "1", "--lease-seconds", "60"];
    let mut server = Server::start(&db, &args);
    let c = client();
    let (_, created) =
        post_batch(&c, &server, &json!({"encounters": [record(0), record(1)], "run": {"particles": 1500}}))
            .await;
    let ids = job_ids(&created);
    wait_for(Duration::from_secs(10), "the first job under way", || async {
        (status_of(&c, &server, &ids[0]).await == "running").then_some(())
    })
    .await;
    let status = server.terminate(Duration::from_secs(10));
    assert!(status.success(), "a graceful exit: {status:?}");
    assert!(running_in_file(&db).await.is_empty(), "nothing left running");

    let restarted = Instant::now();
    let server = Server::start(&db, &args);
    for id in &ids {
        wait_for(Duration::from_secs(20), "the job done after the restart", || async {
            (status_of(&c, &server, id).await == "done").then_some(())
        })
        .await;
    }
    assert!(restarted.elapsed() < Duration::from_secs(30), "no lease had to expire");
    assert_eq!(job(&c, &server, &ids[0]).await["attempts"], 2, "run once before, once after");
    assert_eq!(job(&c, &server, &ids[1]).await["attempts"], 1);
}

/// Graceful restarts do not use up a job's crash allowance: with `--max-attempts 3`, two
/// SIGTERMs and one SIGKILL (four claims, one crash) leave the job done, not failed, and the
/// job says how many of its claims were requeues.
#[tokio::test]
async fn two_sigterms_and_a_sigkill_leave_a_healthy_job_done() {
    let dir = scratch();
    let db = db_path(&dir);
    let args = ["--workers", "1", "--threads-per-job", "1", "--lease-seconds", "1", "--max-attempts", "3"];
    let mut server = Server::start(&db, &args);
    let c = client();
    let (_, created) =
        post_batch(&c, &server, &json!({"encounters": [record(0)], "run": {"particles": 2500}})).await;
    let id = job_ids(&created).remove(0);
    for round in 0..3 {
        wait_for(Duration::from_secs(20), "the job running", || async {
            (status_of(&c, &server, &id).await == "running").then_some(())
        })
        .await;
        if round < 2 {
            assert!(server.terminate(Duration::from_secs(10)).success(), "a graceful exit");
        } else {
            server.kill();
        }
        server = Server::start(&db, &args);
    }
    let done = wait_for(Duration::from_secs(40), "the job final", || async {
        let j = job(&c, &server, &id).await;
        (j["status"] != "running" && j["status"] != "queued").then_some(j)
    })
    .await;
    assert_eq!(done["status"], "done", "{done}");
    assert_eq!(done["attempts"], 4, "{done}");
    assert_eq!(done["requeues"], 2, "{done}");
}

/// SIGTERM with a client holding a half-sent request (a whole head, part of the body): the
/// workers stop at once, the server drains for its grace
/// (`startup::SHUTDOWN_GRACE`), then closes the connection, requeues its running job and
/// exits cleanly; the job finishes after a restart.
#[tokio::test]
async fn sigterm_with_a_half_open_connection_exits_within_the_grace() {
    use std::io::Write;
    let dir = scratch();
    let db = db_path(&dir);
    let args = ["--workers", "1", "--threads-per-job", "1", "--lease-seconds", "60"];
    let mut server = Server::start(&db, &args);
    let c = client();
    let (_, created) =
        post_batch(&c, &server, &json!({"encounters": [record(0)], "run": {"particles": 3000}})).await;
    let id = job_ids(&created).remove(0);
    wait_for(Duration::from_secs(10), "the job running", || async {
        (status_of(&c, &server, &id).await == "running").then_some(())
    })
    .await;
    let mut half = std::net::TcpStream::connect(server.base.trim_start_matches("http://")).unwrap();
    // The head complete, the body not: the request is in flight, its handler waiting for it.
    half.write_all(b"POST /v1/batches HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n{\"enc").unwrap();
    // Time for the server to read the head, so that the request is in flight at the signal.
    std::thread::sleep(Duration::from_millis(300));
    let stopped = Instant::now();
    let grace = collide::startup::SHUTDOWN_GRACE;
    let status = server.terminate(grace + Duration::from_secs(10));
    assert!(status.success(), "a clean exit: {status:?}");
    let took = stopped.elapsed();
    println!("SIGTERM with a half-open connection: exited after {:.1} s", took.as_secs_f64());
    assert!(took >= grace - Duration::from_millis(500), "the request in flight had its grace: {took:?}");
    drop(half);
    let server = Server::start(&db, &args);
    let j = wait_for(Duration::from_secs(30), "the job done after the restart", || async {
        let j = job(&c, &server, &id).await;
        (j["status"] == "done").then_some(j)
    })
    .await;
    assert_eq!(j["requeues"], 1, "the shutdown requeued it: {j}");
}
