//! The server's own runner, the coupling, end to end: a tiny real batch (a head-on collision of
//! two small planetesimals in SPH at a few hundred particles for one collision time, its
//! duplicate seen from the other body, and a flyby) from POST to done. Mass and water are
//! summed here from the result's bodies and debris, and each stored result is compared with
//! what `collide encounter` prints for the same records and settings.

use crate::support::*;
use serde_json::{json, Value};
use std::process::Command;
use std::time::{Duration, Instant};

/// The same pair 2000 km apart, passing at 2 km/s 80° off the line of centres: no contact.
fn flyby() -> Value {
    json!({"record_type": "encounter", "t": 5, "units": {"length": "m", "time": "s", "mass": "kg"},
        "bodies": [
            {"name": "a", "m": 3.4e19, "r": 150e3, "x": [0, 0, 0], "v": [0, 0, 0]},
            {"name": "b", "m": 9.5e18, "r": 100e3, "x": [2e6, 0, 0], "v": [-347.3, 1969.6, 0]}]})
}

const PARTICLES: u64 = 300;
const END_TIME_FACTOR: f64 = 1.0;
const THREADS: &str = "2";

/// What `collide encounter` prints for `records` at the tests' resolution, one value per line.
fn cli_lines(dir: &tempfile::TempDir, records: &[Value]) -> Vec<Value> {
    cli_lines_at(dir, records, PARTICLES, END_TIME_FACTOR)
}

/// What `collide encounter` prints for `records` with these settings, one value per line.
fn cli_lines_at(
    dir: &tempfile::TempDir,
    records: &[Value],
    particles: u64,
    end_time_factor: f64,
) -> Vec<Value> {
    let file = dir.path().join("records.json");
    std::fs::write(&file, serde_json::to_string(records).unwrap()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_collide"))
        .arg("encounter")
        .arg(&file)
        .args(["--particles", &particles.to_string(), "--end-time-factor", &end_time_factor.to_string()])
        .args(["--model", "sph", "--threads", THREADS])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn sum(values: impl Iterator<Item = f64>) -> f64 {
    values.sum()
}

/// Mass and water of the bodies and debris against the record's (in kg: these records are in
/// SI).
fn assert_conserves(record: &Value, result: &Value) {
    let input = record["bodies"].as_array().unwrap();
    let m_in = sum(input.iter().map(|b| b["m"].as_f64().unwrap()));
    let w_in = sum(input.iter().map(|b| {
        b["m"].as_f64().unwrap() * b.get("water_mass_fraction").map_or(0.0, |w| w.as_f64().unwrap())
    }));
    let bodies = result["bodies"].as_array().unwrap();
    let debris = &result["debris"];
    let m_out = sum(bodies.iter().map(|b| b["m_SI"].as_f64().unwrap())) + debris["m_SI"].as_f64().unwrap();
    assert!((m_out / m_in - 1.0).abs() < 1e-14, "mass {m_in:e} -> {m_out:e}");
    let w_out = sum(bodies.iter().map(|b| b["water_m_SI"].as_f64().unwrap()))
        + debris["water_m_SI"].as_f64().unwrap();
    assert!((w_out - w_in).abs() <= 1e-14 * w_in, "water {w_in:e} -> {w_out:e}");
}

/// `POST /v1/evaluate` + `query` of the tiny collision, answered.
async fn evaluate(c: &reqwest::Client, server: &Server, query: &str) -> Value {
    let r = c.post(server.url(&format!("/v1/evaluate{query}"))).json(&tiny_collision()).send().await.unwrap();
    r.json().await.unwrap()
}

/// A server with the real runner and one worker, so that jobs run one after another.
fn one_worker_encounter_server(dir: &tempfile::TempDir) -> Server {
    Server::start_runner(
        &db_path(dir),
        Runner::Encounter,
        &["--workers", "1", "--threads-per-job", THREADS],
        "info,sqlx=warn",
    )
}

#[tokio::test]
async fn a_tiny_real_batch_runs_in_sph_and_stores_what_collide_encounter_prints() {
    let dir = scratch();
    let server = one_worker_encounter_server(&dir);
    let c = client();
    let mut duplicate = tiny_collision();
    duplicate["bodies"].as_array_mut().unwrap().reverse();
    let records = vec![tiny_collision(), duplicate, flyby()];
    let run = json!({"particles": PARTICLES, "model": "sph", "end_time_factor": END_TIME_FACTOR});
    let posted = Instant::now();
    let (status, created) =
        post_batch(&c, &server, &json!({"name": "real", "encounters": records, "run": run})).await;
    assert_eq!(status, 202, "{created}");
    let jobs = job_ids(&created);
    assert_eq!(jobs.len(), 2, "the duplicate runs once: {created}");
    assert_eq!(created["jobs"][0]["status"], "queued");
    assert_eq!(created["jobs"][0]["encounter_id"], "a+b#0", "the coupling's id for a record without a time");
    assert_eq!(created["jobs"][1]["status"], "no_contact", "the flyby is answered at submission");
    assert_eq!(created["jobs"][1]["encounter_id"], "a+b@5");
    let warnings: Vec<&str> =
        created["warnings"].as_array().unwrap().iter().map(|w| w.as_str().unwrap()).collect();
    assert!(warnings.contains(&"encounters[0] /note: unknown key, ignored"), "{warnings:?}");
    assert!(warnings.contains(&"encounters[1] /note: unknown key, ignored"), "{warnings:?}");
    assert!(warnings.contains(&"encounters[1] duplicates encounters[0]: it runs once"), "{warnings:?}");

    let progress_seen = std::cell::RefCell::new(Vec::new());
    let done = wait_for(Duration::from_secs(600), "the SPH job done", || {
        let (c, server, id, seen) = (&c, &server, &jobs[0], &progress_seen);
        async move {
            let j = job(c, server, id).await;
            seen.borrow_mut().push(j["progress"].as_f64().unwrap());
            match j["status"].as_str().unwrap() {
                "done" => Some(j),
                "queued" | "running" => None,
                other => panic!("the job ended {other}: {j}"),
            }
        }
    })
    .await;
    let elapsed = posted.elapsed().as_secs_f64();
    println!(
        "POST -> done for one SPH job of {PARTICLES} particles, {END_TIME_FACTOR} collision time, \
         {THREADS} threads: {elapsed:.2} s"
    );
    assert_eq!((done["attempts"].as_i64(), done["progress"].as_f64()), (Some(1), Some(1.0)));
    let progress_seen = progress_seen.into_inner();
    assert!(progress_seen.windows(2).all(|w| w[0] <= w[1]), "progress only grows: {progress_seen:?}");

    let result = get_json(&c, &server.url(&format!("/v1/jobs/{}/result", jobs[0]))).await;
    let flyby = c.get(server.url(&format!("/v1/jobs/{}/result", jobs[1]))).send().await.unwrap();
    assert_eq!(flyby.status(), 409, "a flyby has no result: its bodies go on unchanged");
    assert_eq!(result["model"], "sph");
    assert_conserves(&records[0], &result);

    // The summary `/v1/statistics` reads comes from the result itself.
    let summary = result["summary"].clone();
    assert_eq!(summary["outcome_class"], result["outcome"]["class"]);
    assert_eq!(summary["fragments"], result["bodies"].as_array().unwrap().len());
    assert_eq!(summary["largest_fraction"], result["statistics"]["largest_fraction"]);
    assert_eq!(summary["v_over_v_esc"], result["geometry"]["physical"]["v_imp_over_v_esc"]);

    // The same records through `collide encounter` (line 1 is the duplicate's note).
    let lines = cli_lines(&dir, &records);
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[1]["duplicate_of"], 0);
    let mut stored = result.clone();
    stored.as_object_mut().unwrap().remove("summary");
    assert_eq!(stored, lines[0], "the job's result is what collide encounter prints");
    assert_eq!(lines[2]["model"], "none", "collide encounter answers the flyby without a run");

    let batch = created["batch_id"].as_str().unwrap();
    let stats = get_json(&c, &server.url(&format!("/v1/statistics?batch={batch}"))).await;
    let class = result["outcome"]["class"].as_str().unwrap();
    assert_eq!(stats["results"], 1);
    assert_eq!(stats["outcomes"], json!({class: 1, "no_contact": 1}));
    assert_eq!(stats["water_retained_in_largest"]["overall"]["count"], 1);
    let sph = get_json(&c, &server.url(&format!("/v1/statistics?batch={batch}&model=sph"))).await;
    assert_eq!((sph["results"].clone(), sph["outcomes"].clone()), (json!(1), json!({class: 1})));
    let none = get_json(&c, &server.url(&format!("/v1/statistics?batch={batch}&model=none"))).await;
    assert_eq!((none["results"].clone(), none["outcomes"].clone()), (json!(0), json!({"no_contact": 1})));

    // The scaling law answers at once, here and in /v1/evaluate.
    let evaluated = evaluate(&c, &server, "").await;
    assert_eq!(
        (evaluated["status"].as_str(), evaluated["result"]["model"].as_str()),
        (Some("done"), Some("scaling-law"))
    );
    assert_eq!(evaluated["result"]["outcome"]["class"], "partial_accretion");
    assert!(evaluated["result"]["summary"]["q_r_over_q_star_rd"].is_f64());
    // With `debris_bodies` the debris comes as bodies that sum to the lump; 1 is refused by
    // name, and nothing else changes.
    let with_bodies = evaluate(&c, &server, "?debris_bodies=5").await;
    let debris = &with_bodies["result"]["debris"];
    let parts = debris["bodies"].as_array().expect("debris bodies");
    assert_eq!(parts.len(), 5, "{debris}");
    let sum: f64 = parts.iter().map(|b| b["m_SI"].as_f64().unwrap()).sum();
    let lump = debris["m_SI"].as_f64().unwrap();
    assert!(lump > 0.0 && (sum / lump - 1.0).abs() < 1e-12, "{sum} vs {lump}");
    assert_eq!(with_bodies["result"]["bodies"], evaluated["result"]["bodies"]);
    let refused =
        c.post(server.url("/v1/evaluate?debris_bodies=1")).json(&tiny_collision()).send().await.unwrap();
    assert_eq!(refused.status(), 400);
    let e: Value = refused.json().await.unwrap();
    assert!(e["detail"].as_str().unwrap().starts_with("debris_bodies: "), "{e}");
}

#[tokio::test]
async fn the_coupling_refuses_invalid_records_and_settings_with_their_paths() {
    let dir = scratch();
    let db = db_path(&dir);
    let server = Server::start_runner(&db, Runner::Encounter, &["--workers", "1"], "warn");
    let c = client();
    let mut bad = tiny_collision();
    bad["bodies"][0].as_object_mut().unwrap().remove("m");
    bad["bodies"][1]["x"] = json!([1.0, "two", 3.0]);
    let before = row_counts(&db).await;
    let (status, e) = post_batch(&c, &server, &json!({"encounters": [flyby(), bad]})).await;
    assert_eq!((status, e["error"].as_str()), (422, Some("invalid_records")), "{e}");
    let errors: Vec<(u64, &str)> = e["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| (x["index"].as_u64().unwrap(), x["path"].as_str().unwrap()))
        .collect();
    assert!(errors.contains(&(1, "/bodies/0/m")), "{e}");
    assert!(errors.iter().any(|&(i, p)| i == 1 && p.starts_with("/bodies/1/x")), "{e}");
    assert!(errors.iter().all(|&(i, _)| i == 1), "{e}");
    let (status, e) =
        post_batch(&c, &server, &json!({"encounters": [tiny_collision()], "run": {"particles": 20}})).await;
    assert_eq!((status, e["error"].as_str()), (422, Some("invalid_body")), "{e}");
    assert!(e["detail"].as_str().unwrap().starts_with("/run/particles"), "{e}");
    // A valid record whose geometry the coupling rejects names the bodies.
    // Overlapping and at rest relative to each other: their bound orbit never brings them
    // apart, so there is no contact to start from.
    let mut buried = tiny_collision();
    buried["bodies"][1]["x"] = json!([100e3, 0, 0]);
    buried["bodies"][1]["v"] = json!([0, 0, 0]);
    let (status, e) = post_batch(&c, &server, &json!({"encounters": [buried]})).await;
    assert_eq!((status, e["error"].as_str()), (422, Some("invalid_records")), "{e}");
    assert_eq!(e["errors"][0]["path"], "/bodies", "{e}");
    assert_eq!(row_counts(&db).await, before, "nothing stored");
}

/// Cancelling a running SPH job stops it within a few steps (the observer's `Break`) and frees
/// the worker: with `--workers 1`, the next queued job starts.
#[tokio::test]
async fn cancelling_a_running_sph_job_stops_it_and_the_next_one_starts() {
    let dir = scratch();
    let server = one_worker_encounter_server(&dir);
    let c = client();
    let mut later = tiny_collision();
    later["t"] = json!(100.0);
    // Long enough (20 collision times at 2000 particles) that neither ends by itself here.
    let run = json!({"particles": 2000, "model": "sph", "end_time_factor": 20.0});
    let (status, created) =
        post_batch(&c, &server, &json!({"encounters": [tiny_collision(), later], "run": run})).await;
    assert_eq!(status, 202, "{created}");
    let jobs = job_ids(&created);
    wait_for(Duration::from_secs(120), "the first job stepping", || async {
        let j = job(&c, &server, &jobs[0]).await;
        (j["status"] == "running" && j["progress"].as_f64().unwrap() > 0.0).then_some(())
    })
    .await;
    let canceled = Instant::now();
    let r = c.delete(server.url(&format!("/v1/jobs/{}", jobs[0]))).send().await.unwrap();
    assert_eq!(r.status(), 202);
    wait_for(Duration::from_secs(30), "the next job running", || async {
        (status_of(&c, &server, &jobs[1]).await == "running").then_some(())
    })
    .await;
    println!("cancel -> next SPH job running: {:.2} s", canceled.elapsed().as_secs_f64());
    assert_eq!(status_of(&c, &server, &jobs[0]).await, "canceled");
    let r = c.delete(server.url(&format!("/v1/batches/{}", created["batch_id"].as_str().unwrap()))).send();
    assert_eq!(r.await.unwrap().status(), 202);
}

/// Some(progress) once job `id` runs in attempt `attempt` with progress above `at_least`;
/// panics if it has ended.
async fn progress_over(
    c: &reqwest::Client,
    server: &Server,
    id: &str,
    attempt: i64,
    at_least: f64,
) -> Option<f64> {
    let j = job(c, server, id).await;
    assert!(matches!(j["status"].as_str(), Some("queued" | "running")), "the job ended early: {j}");
    let p = j["progress"].as_f64().unwrap();
    (j["status"] == "running" && j["attempts"] == attempt && p > at_least).then_some(p)
}

/// The resumed jobs' size. A job must still be running when a test has seen it pass two thirds
/// after a restart (progress is saved with each checkpoint, every 0.5 s): at 12 collision times
/// the solver of session 9 finished the rest of the run in 1.1 s, before that. At 48 the whole
/// job takes ~10 s of computing.
const RESUMED_PARTICLES: u64 = 400;
const RESUMED_END_TIME_FACTOR: f64 = 48.0;

/// The done job `id`'s stored result (without the service's `summary`) against what
/// `collide encounter` prints for the tiny collision in one uninterrupted run at the resumed
/// jobs' size.
async fn assert_result_is_the_uninterrupted_runs(
    c: &reqwest::Client,
    server: &Server,
    dir: &tempfile::TempDir,
    id: &str,
    what: &str,
) {
    let mut stored = get_json(c, &server.url(&format!("/v1/jobs/{id}/result"))).await;
    stored.as_object_mut().unwrap().remove("summary");
    let line = cli_lines_at(dir, &[tiny_collision()], RESUMED_PARTICLES, RESUMED_END_TIME_FACTOR).remove(0);
    assert_eq!(stored, line, "{what}: the result is the uninterrupted run's");
}

/// A real SPH job survives both ways a server can go away, and resumes each time from its
/// checkpoint rather than starting over: SIGTERM saves its state and puts it back in the
/// queue; SIGKILL leaves the last periodic save (every 0.5 s here), and the job comes back
/// when its lease expires. After both, its result is exactly what `collide encounter` prints
/// for the record in one uninterrupted run (runs are deterministic, so a resumed run that
/// lost or repeated anything would differ), and its checkpoint file is gone.
#[tokio::test]
async fn a_real_job_resumes_from_its_checkpoint_after_sigterm_and_sigkill() {
    let dir = scratch();
    let db = db_path(&dir);
    let args = [
        "--workers",
        "1",
        "--threads-per-job",
        THREADS,
        "--lease-seconds",
        "3",
        "--max-attempts",
        "5",
        "--checkpoint-seconds",
        "0.5",
    ];
    let start =
        || Server::start_runner(&db, Runner::Encounter, &args, "info,sqlx=warn,collide::telemetry=warn");
    let c = client();
    let mut server = start();
    let run =
        json!({"particles": RESUMED_PARTICLES, "model": "sph", "end_time_factor": RESUMED_END_TIME_FACTOR});
    let (status, created) =
        post_batch(&c, &server, &json!({"encounters": [tiny_collision()], "run": run})).await;
    assert_eq!(status, 202, "{created}");
    let id = job_ids(&created)[0].clone();
    let checkpoint = dir.path().join("collide.db.checkpoints").join(format!("{id}.ckpt"));

    let before_term =
        wait_for(Duration::from_secs(120), "a quarter done", || progress_over(&c, &server, &id, 1, 0.25))
            .await;
    assert!(server.terminate(Duration::from_secs(20)).success());
    assert!(checkpoint.exists(), "SIGTERM saves the running job's state");
    let server = start();
    let resumed = wait_for(Duration::from_secs(60), "progress after the restart", || {
        progress_over(&c, &server, &id, 2, 0.0)
    })
    .await;
    assert!(
        resumed >= before_term,
        "resumed at {resumed}, not from the start (was {before_term} at SIGTERM)"
    );

    let mut server = server;
    let before_kill = wait_for(Duration::from_secs(120), "two thirds done", || {
        progress_over(&c, &server, &id, 2, resumed.max(0.6))
    })
    .await;
    server.kill();
    let server = start();
    let resumed = wait_for(Duration::from_secs(60), "progress after the lease expired", || {
        progress_over(&c, &server, &id, 3, 0.0)
    })
    .await;
    assert!(resumed > 0.6 * before_kill, "resumed at {resumed} after a kill at {before_kill}");
    let done = wait_for(Duration::from_secs(120), "the job done", || async {
        let j = job(&c, &server, &id).await;
        (j["status"] == "done").then_some(j)
    })
    .await;
    assert_eq!(done["attempts"], 3, "one attempt per start: {done}");
    assert!(!checkpoint.exists(), "the checkpoint of a finished job is removed");
    assert_result_is_the_uninterrupted_runs(&c, &server, &dir, &id, "the twice-resumed job").await;
    println!("resumed at {resumed:.3} after SIGKILL at {before_kill:.3}; after SIGTERM at {before_term:.3}");
}

/// `run.keep_outputs`: an SPH job keeps what `collide run` writes (snapshots, pictures, the
/// `.pvd` index) and its result in the outputs folder, listed and served by
/// `/v1/jobs/{id}/files`; names that could leave the job's folder are refused, a job that kept
/// nothing lists nothing, and an unknown job is a 404.
#[tokio::test]
async fn a_job_that_keeps_its_outputs_serves_its_snapshots_pictures_and_result() {
    let dir = scratch();
    let server = one_worker_encounter_server(&dir);
    let c = client();
    let run = json!({"particles": PARTICLES, "end_time_factor": END_TIME_FACTOR, "keep_outputs": true});
    let (status, kept) =
        post_batch(&c, &server, &json!({"encounters": [tiny_collision()], "run": run})).await;
    assert_eq!(status, 202, "{kept}");
    let mut plain_record = tiny_collision();
    plain_record["t"] = json!(50.0);
    let plain_run = json!({"particles": PARTICLES, "end_time_factor": END_TIME_FACTOR});
    let (_, plain) = post_batch(&c, &server, &json!({"encounters": [plain_record], "run": plain_run})).await;
    let (kept_job, plain_job) = (job_ids(&kept).remove(0), job_ids(&plain).remove(0));
    for id in [&kept_job, &plain_job] {
        wait_for(Duration::from_secs(120), "the job done", || async {
            (status_of(&c, &server, id).await == "done").then_some(())
        })
        .await;
    }
    let listing = get_json(&c, &server.url(&format!("/v1/jobs/{kept_job}/files"))).await;
    let names: Vec<&str> =
        listing["files"].as_array().unwrap().iter().map(|f| f["name"].as_str().unwrap()).collect();
    let snapshots = names.iter().filter(|n| n.starts_with("snapshot_") && n.ends_with(".vtu")).count();
    let pictures = names.iter().filter(|n| n.starts_with("damage_") && n.ends_with(".png")).count();
    assert!(snapshots >= 1 && pictures == snapshots, "{names:?}");
    assert!(names.contains(&"snapshots.pvd") && names.contains(&"result.json"), "{names:?}");
    let file = |name: &str| c.get(server.url(&format!("/v1/jobs/{kept_job}/files/{name}"))).send();
    let result = file("result.json").await.unwrap();
    assert_eq!(result.headers()["content-type"], "application/json");
    let kept_result: Value = result.json().await.unwrap();
    let stored = get_json(&c, &server.url(&format!("/v1/jobs/{kept_job}/result"))).await;
    assert_eq!(kept_result, stored, "result.json is the job's result");
    let png = file("damage_000.png").await.unwrap();
    assert_eq!(png.headers()["content-type"], "image/png");
    let bytes = png.bytes().await.unwrap();
    let listed = listing["files"].as_array().unwrap().iter().find(|f| f["name"] == "damage_000.png").unwrap();
    assert_eq!(bytes.len() as u64, listed["bytes"].as_u64().unwrap());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let vtu =
        String::from_utf8(file("snapshot_000.vtu").await.unwrap().bytes().await.unwrap().to_vec()).unwrap();
    assert!(vtu.contains("<VTKFile") && vtu.contains("UnstructuredGrid"));
    for label in ["Name=\"TimeValue\"", "Name=\"material:basalt\"", "Name=\"fragment\"", "Name=\"aggregate\""]
    {
        assert!(vtu.contains(label), "the snapshot has {label}");
    }

    for bad in ["..%2F..%2Fcollide.db", ".hidden", "a%2Fb", "...", "x%20y"] {
        let r = file(bad).await.unwrap();
        assert_eq!(r.status(), 400, "{bad}");
        let e: Value = r.json().await.unwrap();
        assert_eq!(e["error"], "bad_request", "{bad}: {e}");
    }
    assert_eq!(file("snapshot_999.vtu").await.unwrap().status(), 404);
    let nothing = get_json(&c, &server.url(&format!("/v1/jobs/{plain_job}/files"))).await;
    assert_eq!(nothing["files"], json!([]), "a job that kept nothing lists nothing");
    let unknown = uuid::Uuid::now_v7();
    for path in [format!("/v1/jobs/{unknown}/files"), format!("/v1/jobs/{unknown}/files/result.json")] {
        assert_eq!(c.get(server.url(&path)).send().await.unwrap().status(), 404, "{path}");
    }
}

/// One record cannot break the statistics for everyone: a finite but unphysical record
/// (1e160 m/s) is refused at its path, and a done job whose summary cannot be aggregated (a
/// figure nulled, as a result stored before the checks could hold, and so no summary row) is
/// left out and counted, the statistics answering 200 for the campaign and globally.
#[tokio::test]
async fn an_unphysical_record_is_refused_and_an_unreadable_summary_does_not_break_statistics() {
    let dir = scratch();
    let db = db_path(&dir);
    let server = one_worker_encounter_server(&dir);
    let c = client();
    let mut wild = tiny_collision();
    wild["bodies"][1]["v"] = json!([-1e160, 0, 0]);
    let (status, e) =
        post_batch(&c, &server, &json!({"encounters": [wild], "run": {"model": "scaling-law"}})).await;
    assert_eq!((status, e["error"].as_str()), (422, Some("invalid_records")), "{e}");
    assert_eq!(e["errors"][0]["path"], "/bodies/1/v", "{e}");
    assert!(e["errors"][0]["reason"].as_str().unwrap().contains("outside the physical range"), "{e}");

    let body = json!({"campaign": "c", "encounters": [tiny_collision()], "run": {"model": "scaling-law"}});
    let (status, created) = post_batch(&c, &server, &body).await;
    assert_eq!(status, 202, "{created}");
    let stats = get_json(&c, &server.url("/v1/statistics?campaign=c")).await;
    assert_eq!((stats["results"].as_u64(), stats["unreadable"].as_u64()), (Some(1), Some(0)), "{stats}");
    let pool = sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db))
        .await
        .unwrap();
    // A done job whose summary row is missing: a result stored before the summary table
    // whose summary had a hole (the migration copies only summaries whose figures are numbers).
    sqlx::query("UPDATE results SET result = json_set(result, '$.summary.v_over_v_esc', NULL)")
        .execute(&pool)
        .await
        .unwrap();
    sqlx::query("DELETE FROM result_summaries").execute(&pool).await.unwrap();
    for url in ["/v1/statistics?campaign=c", "/v1/statistics"] {
        let r = c.get(server.url(url)).send().await.unwrap();
        assert_eq!(r.status(), 200, "{url}");
        let stats: Value = r.json().await.unwrap();
        assert_eq!(
            (stats["results"].as_u64(), stats["unreadable"].as_u64()),
            (Some(0), Some(1)),
            "{url}: {stats}"
        );
    }
}

/// Under a read flood (300 clients asking for statistics over 2,000 stored results and for
/// job status, for 30 s) two real SPH jobs running on a 2 s lease keep it: the workers'
/// claims and heartbeats have their own connections. Both end with one attempt and no
/// requeue, and their results are exactly what `collide encounter` prints for the records.
#[tokio::test]
async fn two_sph_jobs_keep_their_leases_under_a_read_flood_and_match_collide_encounter() {
    const FLOOD: Duration = Duration::from_secs(30);
    const CLIENTS: usize = 300;
    const FLOOD_PARTICLES: u64 = 400;
    // About 20 s of computing per job on one thread, so both run through most of the flood.
    const FLOOD_END_TIME_FACTOR: f64 = 96.0;
    let dir = scratch();
    let server = Server::start_runner(
        &db_path(&dir),
        Runner::Encounter,
        &["--workers", "2", "--threads-per-job", "1", "--lease-seconds", "2"],
        "warn",
    );
    let c = client();
    let answered: Vec<Value> = (0..2000)
        .map(|i| {
            let mut r = tiny_collision();
            r["t"] = json!(1000.0 + i as f64);
            r
        })
        .collect();
    let (status, _) =
        post_batch(&c, &server, &json!({"encounters": answered, "run": {"model": "scaling-law"}})).await;
    assert_eq!(status, 202);
    let records: Vec<Value> = (1..=2)
        .map(|t| {
            let mut r = tiny_collision();
            r["t"] = json!(t as f64);
            r
        })
        .collect();
    let run = json!({"particles": FLOOD_PARTICLES, "model": "sph", "end_time_factor": FLOOD_END_TIME_FACTOR});
    let (status, created) = post_batch(&c, &server, &json!({"encounters": records, "run": run})).await;
    assert_eq!(status, 202, "{created}");
    let ids = job_ids(&created);
    wait_for(Duration::from_secs(20), "both jobs running", || async {
        let page = get_json(&c, &server.url("/v1/jobs?status=running")).await;
        (page["jobs"].as_array().unwrap().len() == 2).then_some(())
    })
    .await;
    let until = Instant::now() + FLOOD;
    let flood: Vec<_> = (0..CLIENTS)
        .map(|k| {
            let c = c.clone();
            let url = if k % 2 == 0 {
                server.url("/v1/statistics")
            } else {
                server.url(&format!("/v1/jobs/{}", ids[k % 2]))
            };
            tokio::spawn(async move {
                let mut seen = std::collections::BTreeMap::<u16, usize>::new();
                while Instant::now() < until {
                    let status = c.get(&url).send().await.map_or(0, |r| r.status().as_u16());
                    *seen.entry(status).or_default() += 1;
                }
                seen
            })
        })
        .collect();
    let mut seen = std::collections::BTreeMap::<u16, usize>::new();
    for f in flood {
        for (status, n) in f.await.unwrap() {
            *seen.entry(status).or_default() += n;
        }
    }
    let running_after: Vec<Value> = {
        let page = get_json(&c, &server.url("/v1/jobs?status=running")).await;
        page["jobs"].as_array().unwrap().clone()
    };
    println!(
        "{CLIENTS} clients for {} s: {seen:?}; still running after: {}",
        FLOOD.as_secs(),
        running_after.len()
    );
    assert!(seen.keys().all(|s| *s == 200 || *s == 503), "only answers or sheds: {seen:?}");
    assert!(seen.get(&200).copied().unwrap_or(0) > 1000, "the flood was answered: {seen:?}");
    let mut results = Vec::new();
    for id in &ids {
        let j = wait_for(Duration::from_secs(180), "the job done", || async {
            let j = job(&c, &server, id).await;
            matches!(j["status"].as_str(), Some("done" | "failed")).then_some(j)
        })
        .await;
        assert_eq!(
            (&j["status"], &j["attempts"], &j["requeues"]),
            (&json!("done"), &json!(1), &json!(0)),
            "{j}"
        );
        let mut stored = get_json(&c, &server.url(&format!("/v1/jobs/{id}/result"))).await;
        stored.as_object_mut().unwrap().remove("summary");
        results.push(stored);
    }
    let records: Vec<Value> = (1..=2)
        .map(|t| {
            let mut r = tiny_collision();
            r["t"] = json!(t as f64);
            r
        })
        .collect();
    let lines = cli_lines_at(&dir, &records, FLOOD_PARTICLES, FLOOD_END_TIME_FACTOR);
    assert_eq!(results, lines, "the flooded jobs' results are collide encounter's");
}

/// A job resumes on another machine, simulated by a second worker process with its own
/// checkpoint folder: an API process serves (`--workers 0`), worker A runs a real SPH job and
/// copies each saved state into the store, and is SIGKILLed mid-run; its folder is deleted.
/// Worker B, with an empty folder of its own, claims the job once the lease expires, resumes
/// from the stored state (not from the start), and its result is exactly what
/// `collide encounter` prints for the record in one uninterrupted run. The stored state is gone
/// once the job is done.
#[tokio::test]
async fn a_real_job_resumes_on_another_worker_process_from_the_checkpoint_in_the_store() {
    let dir = scratch();
    resume_on_another_worker(&dir, &TestStore::sqlite(&dir)).await;
}

/// The same with the state in a PostgreSQL database (a `bytea`), as between two machines.
#[tokio::test]
async fn a_real_job_resumes_on_another_worker_process_from_the_checkpoint_in_postgresql() {
    let dir = scratch();
    if let Some(store) = TestStore::postgres("a_real_job_resumes_in_postgresql").await {
        resume_on_another_worker(&dir, &store).await;
    }
}

async fn resume_on_another_worker(dir: &tempfile::TempDir, store: &TestStore) {
    let db = store.db.clone();
    let server = Server::start_runner(
        &db,
        Runner::Encounter,
        &["--workers", "0", "--lease-seconds", "2"],
        "info,sqlx=warn,collide::telemetry=warn",
    );
    let worker = |name: &str, folder: &std::path::Path| {
        let folder = folder.to_str().unwrap().to_owned();
        let args = [
            "--workers",
            "1",
            "--threads-per-job",
            THREADS,
            "--lease-seconds",
            "2",
            "--checkpoint-seconds",
            "0.5",
            "--checkpoint-dir",
            &folder,
            "--name",
            name,
        ];
        WorkerProcess::start(&db, Runner::Encounter, &args)
    };
    let (folder_a, folder_b) = (dir.path().join("machine-a"), dir.path().join("machine-b"));
    let mut a = worker("wa", &folder_a);
    let c = client();
    let run =
        json!({"particles": RESUMED_PARTICLES, "model": "sph", "end_time_factor": RESUMED_END_TIME_FACTOR});
    let (status, created) =
        post_batch(&c, &server, &json!({"encounters": [tiny_collision()], "run": run})).await;
    assert_eq!(status, 202, "{created}");
    let id = job_ids(&created)[0].clone();
    let stored = || async {
        let pool = store.pool().await;
        let row: Option<(i64, i64)> = collide::with_pool!(&pool, p => {
            sqlx::query_as("SELECT attempt, bytes FROM checkpoints WHERE job_id = $1")
                .bind(&id)
                .fetch_optional(p)
                .await
                .unwrap()
        });
        pool.close().await;
        row
    };
    let before_kill = wait_for(Duration::from_secs(120), "a third done, with a stored state", || async {
        let p = progress_over(&c, &server, &id, 1, 0.33).await?;
        stored().await.map(|_| p)
    })
    .await;
    // Let the store catch up with the latest save before the kill (a save every 0.5 s, stored
    // at the next heartbeat), then lose the machine: the process and its folder.
    tokio::time::sleep(Duration::from_millis(600)).await;
    a.kill();
    let (attempt, bytes) = stored().await.expect("the store holds the killed run's state");
    assert_eq!(attempt, 1);
    assert!(bytes > 0);
    std::fs::remove_dir_all(&folder_a).unwrap();
    let _b = worker("wb", &folder_b);
    let resumed =
        wait_for(Duration::from_secs(60), "progress on worker B", || progress_over(&c, &server, &id, 2, 0.0))
            .await;
    assert!(
        resumed > 0.5 * before_kill,
        "resumed at {resumed} after a kill at {before_kill}: not from the start"
    );
    let done = wait_for(Duration::from_secs(180), "the job done", || async {
        let j = job(&c, &server, &id).await;
        (j["status"] == "done").then_some(j)
    })
    .await;
    assert_eq!(done["attempts"], 2, "{done}");
    assert!(stored().await.is_none(), "the stored state of a finished job is removed");
    assert_result_is_the_uninterrupted_runs(&c, &server, dir, &id, "the job resumed elsewhere").await;
    println!("resumed on worker B at {resumed:.3} after SIGKILL of A at {before_kill:.3} ({bytes} B stored)");
}
