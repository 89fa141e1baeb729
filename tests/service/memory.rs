//! Memory per request: concurrent maximum-size batches cost the server at most
//! `max_concurrent_batches` × (8 × the body + 48 KiB per record) above its idle footprint
//! (ARCHITECTURE.md, "Memory per request", derives the bound); the others wait for a slot
//! holding only their connections. Unknown keys are not stored.

use crate::support::*;
use serde_json::{json, Value};

/// The peak resident memory of process `pid` (VmHWM), in bytes.
fn peak_memory(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("Linux's /proc");
    let line = status.lines().find(|l| l.starts_with("VmHWM:")).expect("VmHWM in /proc/PID/status");
    line.split_whitespace().nth(1).and_then(|kb| kb.parse::<u64>().ok()).expect("VmHWM in kB") * 1024
}

#[tokio::test]
async fn concurrent_maximum_size_batches_stay_within_the_derived_bound_and_unknown_keys_are_not_stored() {
    const BODY: usize = 4 << 20;
    const RECORDS: usize = 1000;
    const SLOTS: u64 = 2;
    const CONCURRENT: usize = 6;
    let dir = scratch();
    let db = db_path(&dir);
    let server = Server::start_runner(
        &db,
        Runner::Encounter,
        &[
            "--workers",
            "1",
            "--max-body-bytes",
            &BODY.to_string(),
            "--max-encounters-per-batch",
            &RECORDS.to_string(),
            "--max-concurrent-batches",
            &SLOTS.to_string(),
        ],
        "warn",
    );
    // Records padded with an unknown key to fill the body limit, answered at submission by
    // the scaling law (the most a batch stores: a result per record).
    let record = |i: usize, pad: usize| {
        let mut r = tiny_collision();
        r["t"] = json!(i as f64);
        r["note"] = json!("x".repeat(pad));
        r
    };
    let body_of = |pad: usize| json!({"encounters": (0..RECORDS).map(|i| record(i, pad)).collect::<Vec<_>>(), "run": {"model": "scaling-law"}});
    let unpadded = serde_json::to_vec(&body_of(0)).unwrap().len();
    let pad = (BODY - unpadded - 1000) / RECORDS;
    let body = serde_json::to_vec(&body_of(pad)).unwrap();
    assert!(body.len() <= BODY && body.len() > BODY * 9 / 10, "{}", body.len());
    let idle = peak_memory(server.pid());
    let c = client();
    let posts: Vec<_> = (0..CONCURRENT)
        .map(|_| {
            let (c, url, body) = (c.clone(), server.url("/v1/batches"), body.clone());
            tokio::spawn(async move {
                let r =
                    c.post(url).header("content-type", "application/json").body(body).send().await.unwrap();
                (r.status().as_u16(), r.json::<Value>().await.unwrap())
            })
        })
        .collect();
    for post in posts {
        let (status, answer) = post.await.unwrap();
        assert_eq!(status, 202, "{answer}");
        assert!(answer["warnings"].to_string().contains("/note: unknown key, ignored"));
    }
    let peak = peak_memory(server.pid());
    let bound = SLOTS * (8 * body.len() as u64 + 48 * 1024 * RECORDS as u64);
    let mib = |b: u64| b as f64 / (1 << 20) as f64;
    println!(
        "{CONCURRENT} batches of {:.1} MiB and {RECORDS} records at once: peak {:.0} MiB above the idle {:.0} MiB; bound {:.0} MiB",
        mib(body.len() as u64),
        mib(peak - idle),
        mib(idle),
        mib(bound)
    );
    assert!(
        peak - idle <= bound,
        "peak {:.0} MiB above idle exceeds the bound {:.0} MiB",
        mib(peak - idle),
        mib(bound)
    );

    let pool = sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db))
        .await
        .unwrap();
    let (jobs, with_note): (i64, i64) =
        sqlx::query_as("SELECT count(*), count(*) FILTER (WHERE record LIKE '%xxxxxxxxxx%') FROM jobs")
            .fetch_one(&pool)
            .await
            .unwrap();
    assert_eq!(
        (jobs, with_note),
        ((CONCURRENT * RECORDS) as i64, 0),
        "no stored record keeps the unknown key"
    );
}
