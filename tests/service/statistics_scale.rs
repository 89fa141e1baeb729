//! A report, not a check: `/v1/statistics` over 100,000 stored results, on SQLite and (where
//! `COLLIDE_TEST_POSTGRES` names a server) on PostgreSQL. Run it with
//! `cargo nextest run --release --test service --run-ignored only statistics_scale --no-capture`.
//! It builds each store once through the server (schema and migrations), fills it with
//! synthetic done jobs, results and summary rows in one transaction (then analyses it, and on
//! PostgreSQL vacuums it, as autovacuum would soon after), restarts the server on it
//! and times global and campaign statistics, and a job lookup beside them for scale.

use crate::support::*;
use serde_json::json;
use std::time::{Duration, Instant};

const RESULTS: usize = 100_000;

fn percentile(mut xs: Vec<f64>, p: f64) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[((xs.len() - 1) as f64 * p).round() as usize]
}

#[tokio::test]
#[ignore = "a report, not a check: prints timings"]
async fn statistics_over_a_hundred_thousand_results() {
    let dir = scratch();
    for store in TestStore::both(&dir, "statistics_scale").await {
        report(&store).await;
    }
}

async fn report(store: &TestStore) {
    let db = &store.db;
    let mut server = Server::start(db, &["--workers", "1"]);
    server.terminate(Duration::from_secs(30));
    let built = Instant::now();
    let pool = store.pool().await;
    collide::with_pool!(&pool, p => {
    let mut tx = p.begin().await.unwrap();
    // A result of realistic size: the summary and a few kB standing for bodies and fragments.
    let padding = "x".repeat(4000);
    for b in 0..100 {
        let batch = format!("00000000-0000-7000-8000-{b:012}");
        sqlx::query(
            "INSERT INTO batches (id, owner, campaign, run, model, warnings, created_at) VALUES ($1, '', $2, '{}', 'sph', '[]', 0)",
        )
        .bind(&batch)
        .bind(format!("c{}", b % 10))
        .execute(&mut *tx)
        .await
        .unwrap();
        for k in 0..RESULTS / 100 {
            let i = b * (RESULTS / 100) + k;
            let job = format!("00000000-0000-7000-9000-{i:012}");
            let x = i as f64 / RESULTS as f64;
            let class = ["merger", "partial_accretion", "hit_and_run", "erosion"][i % 4];
            let summary = json!({
                "outcome_class": class,
                "v_over_v_esc": 1.0 + 3.0 * x, "impact_angle_deg": 90.0 * x,
                "water_retained_in_largest": 1.0 - x, "largest_fraction": 1.0 - 0.5 * x,
                "q_r_over_q_star_rd": 0.1 + 2.0 * x, "ls12_largest_fraction": 1.0 - 0.5 * x,
                "fragments": i % 7});
            let result = json!({"model": "sph", "summary": summary, "bodies": padding});
            sqlx::query(
                "INSERT INTO jobs (id, batch_id, encounter_id, record, status, progress, created_at, updated_at)
                 VALUES ($1, $2, $3, '{}', 'done', 1, 0, 0)",
            )
            .bind(&job)
            .bind(&batch)
            .bind(format!("e{i}"))
            .execute(&mut *tx)
            .await
            .unwrap();
            sqlx::query("INSERT INTO results (job_id, result, created_at) VALUES ($1, $2, 0)")
                .bind(&job)
                .bind(result.to_string())
                .execute(&mut *tx)
                .await
                .unwrap();
            let row = collide::db::results::SummaryRow::of(&result).expect("a whole summary");
            collide::db::results::insert_summary_row!(tx, job.as_str(), Some("sph"), &row).unwrap();
        }
    }
    tx.commit().await.unwrap();
    // The planner's statistics and (PostgreSQL) the visibility map a store that has been
    // running has from autovacuum, which a table loaded a moment ago has not yet.
    let maintenance = if store.backend == "postgres" { "VACUUM ANALYZE" } else { "ANALYZE" };
    sqlx::query(maintenance).execute(p).await.unwrap();
    });
    pool.close().await;
    println!("{}: built {RESULTS} results in {:.1} s", store.backend, built.elapsed().as_secs_f64());

    let server = Server::start(db, &["--workers", "1"]);
    let c = client();
    for (what, url) in [
        ("global", "/v1/statistics"),
        ("one campaign (10 %)", "/v1/statistics?campaign=c3"),
        ("job lookup", "/v1/jobs/00000000-0000-7000-9000-000000054321"),
    ] {
        let mut ms = Vec::new();
        for _ in 0..20 {
            let t = Instant::now();
            let r = c.get(server.url(url)).send().await.unwrap();
            assert_eq!(r.status(), 200, "{url}");
            let body: serde_json::Value = r.json().await.unwrap();
            ms.push(t.elapsed().as_secs_f64() * 1e3);
            if url == "/v1/statistics" {
                assert_eq!(body["results"], RESULTS, "{body}");
            }
        }
        println!(
            "{:>8} {what:>20}: p50 {:.1} ms, p90 {:.1} ms (20 requests)",
            store.backend,
            percentile(ms.clone(), 0.5),
            percentile(ms, 0.9)
        );
    }
}
