//! A few hundred concurrent GETs while jobs keep both cores busy: all answered, none 5xx.

use crate::support::*;
use serde_json::json;
use std::time::{Duration, Instant};

const CLIENTS: usize = 300;
const REQUESTS_PER_CLIENT: usize = 10;

#[tokio::test]
async fn concurrent_reads_while_jobs_saturate_the_cpu_all_succeed() {
    let dir = scratch();
    let server = Server::start_with(&db_path(&dir), &["--workers", "2", "--threads-per-job", "1"], "warn");
    let c = client();
    let records: Vec<_> = (0..4).map(record).collect();
    let (_, created) =
        post_batch(&c, &server, &json!({"encounters": records, "run": {"particles": 8000}})).await;
    let ids = job_ids(&created);
    wait_for(Duration::from_secs(10), "both workers busy", || async {
        let page = get_json(&c, &server.url("/v1/jobs?status=running")).await;
        (page["jobs"].as_array().unwrap().len() == 2).then_some(())
    })
    .await;

    let started = Instant::now();
    let mut tasks = Vec::with_capacity(CLIENTS);
    for k in 0..CLIENTS {
        let (c, url) = (c.clone(), server.url(&format!("/v1/jobs/{}", ids[k % ids.len()])));
        tasks.push(tokio::spawn(async move {
            let mut out = Vec::with_capacity(REQUESTS_PER_CLIENT);
            for _ in 0..REQUESTS_PER_CLIENT {
                let t = Instant::now();
                let status = c.get(&url).send().await.map(|r| r.status().as_u16()).unwrap_or(0);
                out.push((status, t.elapsed()));
            }
            out
        }));
    }
    let mut latencies = Vec::new();
    let mut failures = Vec::new();
    for t in tasks {
        for (status, latency) in t.await.unwrap() {
            if status != 200 {
                failures.push(status);
            }
            latencies.push(latency);
        }
    }
    let wall = started.elapsed();
    assert!(
        failures.is_empty(),
        "{} requests failed: {:?}",
        failures.len(),
        &failures[..failures.len().min(10)]
    );
    let running = get_json(&c, &server.url("/v1/jobs?status=running")).await;
    assert_eq!(running["jobs"].as_array().unwrap().len(), 2, "the jobs ran throughout");
    latencies.sort();
    let q = |p: f64| latencies[((latencies.len() - 1) as f64 * p) as usize].as_secs_f64() * 1e3;
    println!(
        "load: {} GET /v1/jobs/{{id}} from {CLIENTS} concurrent clients while 2 jobs use both cores: \
         {:.0} requests/s, p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms",
        latencies.len(),
        latencies.len() as f64 / wall.as_secs_f64(),
        q(0.5),
        q(0.99),
        q(1.0)
    );
}
