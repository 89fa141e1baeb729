//! Cancelling: a running job stops and frees its worker for the next; a queued one never runs.

use crate::support::*;
use serde_json::json;
use std::time::{Duration, Instant};

#[tokio::test]
async fn cancelling_the_running_job_starts_the_next_and_a_cancelled_queued_job_never_runs() {
    let dir = scratch();
    let server = Server::start(&db_path(&dir), &["--workers", "1", "--threads-per-job", "1"]);
    let c = client();
    // About 5 s each: long enough that only a cancel explains a quick start of the next.
    let body = json!({"encounters": [record(0), record(1), record(2)], "run": {"particles": 5000}});
    let (status, created) = post_batch(&c, &server, &body).await;
    assert_eq!(status, 202);
    let ids = job_ids(&created);
    wait_for(Duration::from_secs(10), "the first job running", || async {
        (status_of(&c, &server, &ids[0]).await == "running").then_some(())
    })
    .await;

    let r = c.delete(server.url(&format!("/v1/jobs/{}", ids[2]))).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let answer: serde_json::Value = r.json().await.unwrap();
    assert_eq!((answer["status"].as_str(), answer["was"].as_str()), (Some("canceled"), Some("queued")));

    let cancelled_at = Instant::now();
    let r = c.delete(server.url(&format!("/v1/jobs/{}", ids[0]))).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let answer: serde_json::Value = r.json().await.unwrap();
    assert_eq!(answer["was"], "running");
    wait_for(Duration::from_secs(3), "the second job running after the cancel", || async {
        (status_of(&c, &server, &ids[1]).await == "running").then_some(())
    })
    .await;
    println!("cancel -> next job running: {:.3} s", cancelled_at.elapsed().as_secs_f64());
    let first = job(&c, &server, &ids[0]).await;
    assert_eq!(first["status"], "canceled");
    assert!(first["progress"].as_f64().unwrap() < 1.0);

    // The finished ones refuse a cancel, and have no result.
    let r = c.delete(server.url(&format!("/v1/jobs/{}", ids[0]))).send().await.unwrap();
    assert_eq!(r.status(), 409);
    let r = c.get(server.url(&format!("/v1/jobs/{}/result", ids[0]))).send().await.unwrap();
    assert_eq!(r.status(), 409);
    let e: serde_json::Value = r.json().await.unwrap();
    assert!(e["detail"].as_str().unwrap().contains("canceled"), "{e}");

    // Cancel the rest through the batch; the queued-then-cancelled job never started.
    let batch = created["batch_id"].as_str().unwrap();
    let r = c.delete(server.url(&format!("/v1/batches/{batch}"))).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let answer: serde_json::Value = r.json().await.unwrap();
    assert_eq!(answer["canceled"], 1, "only the running second job was still open");
    tokio::time::sleep(Duration::from_secs(1)).await;
    let third = job(&c, &server, &ids[2]).await;
    assert_eq!(third["status"], "canceled");
    assert_eq!(third["attempts"], 0, "never claimed");
    assert!(third["started_at"].is_null(), "never started");
    let counts = get_json(&c, &server.url(&format!("/v1/batches/{batch}"))).await;
    assert_eq!(counts["counts"]["canceled"], 3);
    let metrics = c.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    assert!(metrics.lines().any(|l| l == "collide_jobs_running 0"), "{metrics}");
}
