//! A job that panics on every attempt fails after max_attempts; one that fails numerically
//! fails at once with its reason; the server and the other jobs carry on.

use crate::support::*;
use serde_json::json;
use std::time::Duration;

#[tokio::test]
async fn a_poison_job_fails_after_max_attempts_and_the_server_stays_up() {
    let dir = scratch();
    let server =
        Server::start(&db_path(&dir), &["--workers", "1", "--threads-per-job", "1", "--max-attempts", "3"]);
    let c = client();
    let mut poison = record(0);
    poison["stand_in_fault"] = json!("panic");
    let mut numerical = record(1);
    numerical["stand_in_fault"] = json!("fail");
    let body = json!({"encounters": [poison, numerical, record(2)], "run": {"particles": 200}});
    let (status, created) = post_batch(&c, &server, &body).await;
    assert_eq!(status, 202);
    let ids = job_ids(&created);
    for id in &ids {
        wait_for(Duration::from_secs(30), "a final state", || async {
            let s = status_of(&c, &server, id).await;
            (s == "done" || s == "failed").then_some(())
        })
        .await;
    }
    let p = job(&c, &server, &ids[0]).await;
    assert_eq!((p["status"].as_str(), p["attempts"].as_u64()), (Some("failed"), Some(3)), "{p}");
    let reason = p["error"].as_str().unwrap();
    assert!(reason.contains("panicked") && reason.contains("3 attempts"), "{reason}");
    let n = job(&c, &server, &ids[1]).await;
    assert_eq!((n["status"].as_str(), n["attempts"].as_u64()), (Some("failed"), Some(1)), "not retried: {n}");
    assert!(n["error"].as_str().unwrap().contains("non-finite"), "{n}");
    assert_eq!(status_of(&c, &server, &ids[2]).await, "done");
    assert_eq!(get_json(&c, &server.url("/healthz")).await["status"], "ok");
    let r = c.get(server.url(&format!("/v1/jobs/{}/result", ids[0]))).send().await.unwrap();
    assert_eq!(r.status(), 409);
}
