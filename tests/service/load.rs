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

/// A read flood cannot starve the workers: 300 clients asking for statistics (over 2000
/// stored results) and job status for 8 s while two jobs run on a 2 s lease. The workers'
/// heartbeats have their own connections, so both jobs keep their leases (attempts stay 1);
/// the API answers 200, or sheds with 503 `overloaded` and Retry-After, never 500.
#[tokio::test]
async fn a_read_flood_sheds_with_503_and_the_running_jobs_keep_their_leases() {
    let dir = scratch();
    let args = ["--workers", "2", "--threads-per-job", "1", "--lease-seconds", "2"];
    let server = Server::start_with(&db_path(&dir), &args, "warn");
    let c = client();
    let answered: Vec<_> = (0..2000).map(|i| record(100 + i)).collect();
    let (status, _) =
        post_batch(&c, &server, &json!({"encounters": answered, "run": {"model": "scaling-law"}})).await;
    assert_eq!(status, 202);
    let (_, created) =
        post_batch(&c, &server, &json!({"encounters": [record(0), record(1)], "run": {"particles": 12000}}))
            .await;
    let ids = job_ids(&created);
    wait_for(Duration::from_secs(10), "both workers busy", || async {
        let page = get_json(&c, &server.url("/v1/jobs?status=running")).await;
        (page["jobs"].as_array().unwrap().len() == 2).then_some(())
    })
    .await;
    let until = Instant::now() + Duration::from_secs(8);
    let mut tasks = Vec::with_capacity(CLIENTS);
    for k in 0..CLIENTS {
        let c = c.clone();
        let url = if k % 2 == 0 {
            server.url("/v1/statistics")
        } else {
            server.url(&format!("/v1/jobs/{}", ids[k % ids.len()]))
        };
        tasks.push(tokio::spawn(async move {
            let mut out = Vec::new();
            while Instant::now() < until {
                match c.get(&url).send().await {
                    Ok(r) => {
                        let status = r.status().as_u16();
                        let retry = r.headers().get("retry-after").is_some();
                        let code = r
                            .json::<serde_json::Value>()
                            .await
                            .ok()
                            .and_then(|v| v["error"].as_str().map(str::to_owned));
                        out.push((k % 2 == 0, status, retry, code));
                    }
                    Err(_) => out.push((k % 2 == 0, 0, false, None)),
                }
            }
            out
        }));
    }
    let mut seen = std::collections::BTreeMap::new();
    for t in tasks {
        for (statistics, status, retry, code) in t.await.unwrap() {
            assert!(status == 200 || status == 503, "status {status} ({code:?})");
            if status == 503 {
                assert!(retry && code.as_deref() == Some("overloaded"), "{code:?}");
            }
            *seen.entry((if statistics { "statistics" } else { "job" }, status)).or_insert(0) += 1;
        }
    }
    println!("read flood, {CLIENTS} clients for 8 s over 2000 results: {seen:?}");
    assert!(seen.get(&("statistics", 200)).copied().unwrap_or(0) > 0, "statistics were answered: {seen:?}");
    assert!(seen.get(&("job", 200)).copied().unwrap_or(0) > 0, "job lookups were answered: {seen:?}");
    for id in &ids {
        let j = wait_for(Duration::from_secs(60), "the job done", || async {
            let j = job(&c, &server, id).await;
            (j["status"] == "done" || j["status"] == "failed").then_some(j)
        })
        .await;
        assert_eq!(
            (j["status"].as_str(), j["attempts"].as_i64()),
            (Some("done"), Some(1)),
            "kept its lease: {j}"
        );
    }
}
