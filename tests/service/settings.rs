//! Settings from the environment and a config file reach the server.

use crate::support::*;
use serde_json::json;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

/// Kills the server when the test ends, passed or not.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[tokio::test]
async fn the_environment_and_a_config_file_configure_the_server() {
    let dir = scratch();
    let db = dir.path().join("from-env.db");
    let config = dir.path().join("serve.toml");
    std::fs::write(&config, "max_encounters_per_batch = 1\n").unwrap();
    let mut child = Killed(
        Command::new(env!("CARGO_BIN_EXE_collide"))
            .arg("serve")
            .env("COLLIDE_BIND", "127.0.0.1:0")
            .env("COLLIDE_DB", &db)
            .env("COLLIDE_CONFIG", &config)
            .env("COLLIDE_INSECURE", "true")
            .env("COLLIDE_LOG", "warn")
            .stdout(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut line = String::new();
    BufReader::new(child.0.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let ready: serde_json::Value = serde_json::from_str(&line).expect("the listening line");
    let base = format!("http://{}", ready["listening"].as_str().unwrap());
    let c = client();
    let body = serde_json::json!({"encounters": [record(0), record(1)]});
    let r = c.post(format!("{base}/v1/batches")).json(&body).send().await.unwrap();
    assert_eq!(r.status(), 422, "the file's limit of one encounter applies");
    let e: serde_json::Value = r.json().await.unwrap();
    assert_eq!(e["path"], "/encounters", "{e}");
    assert!(db.exists(), "the database is where COLLIDE_DB says");
}

/// A database with corrupt pages is refused at start-up with SQLite's complaint, instead of
/// serving and answering `/healthz` ok; a sound one answers `/healthz` writable.
#[tokio::test]
async fn a_corrupt_database_is_refused_at_start_and_a_sound_one_reports_it_takes_writes() {
    let dir = scratch();
    let db = db_path(&dir);
    let mut server = Server::start(&db, &[]);
    let c = client();
    let body = serde_json::json!({"encounters": (0..40).map(record).collect::<Vec<_>>(), "run": {"model": "scaling-law"}});
    assert_eq!(post_batch(&c, &server, &body).await.0, 202);
    let health = get_json(&c, &server.url("/healthz")).await;
    assert_eq!(
        (health["status"].as_str(), health["writable"].as_bool()),
        (Some("ok"), Some(true)),
        "{health}"
    );
    assert!(server.terminate(std::time::Duration::from_secs(10)).success());
    // The writes may still sit in the write-ahead log (under the load of the whole suite the
    // main file was once a single page after the server stopped): fold them into the file,
    // so that the pages corrupted below hold the data.
    let pool = sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db))
        .await
        .unwrap();
    sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)").execute(&pool).await.unwrap();
    pool.close().await;
    // Overwrite the middle of the file (past the header page) with garbage.
    let mut bytes = std::fs::read(&db).unwrap();
    assert!(bytes.len() > 4 * 4096, "the database has several pages ({} bytes)", bytes.len());
    for b in &mut bytes[2 * 4096..3 * 4096] {
        *b = 0xA5;
    }
    std::fs::write(&db, &bytes).unwrap();
    let err = refused(&["--bind", "127.0.0.1:0", "--db", db.to_str().unwrap()]);
    assert!(err.contains("is corrupt (PRAGMA quick_check:"), "{err}");
}

/// Logging never decides a response: with stderr on a full device (/dev/full: every write
/// fails with ENOSPC) a batch is answered 202 and stored once, reads answer, and the lost log
/// lines are counted in /metrics.
#[tokio::test]
async fn a_log_that_cannot_be_written_drops_lines_and_every_request_is_answered() {
    let dir = scratch();
    let mut command = Server::command(&db_path(&dir), Runner::StandIn, &["--workers", "1"], "info");
    command.stderr(std::fs::OpenOptions::new().write(true).open("/dev/full").expect("Linux's /dev/full"));
    let server = Server::spawn(command);
    let c = client();
    let body = json!({"encounters": [record(0)], "run": {"model": "scaling-law"}});
    let (status, created) = post_batch(&c, &server, &body).await;
    assert_eq!(status, 202, "{created}");
    let id = job_ids(&created).remove(0);
    assert_eq!(status_of(&c, &server, &id).await, "done");
    let jobs = get_json(&c, &server.url("/v1/jobs")).await;
    assert_eq!(jobs["jobs"].as_array().map(Vec::len), Some(1), "stored once: {jobs}");
    let metrics = c.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    let dropped: u64 = metrics
        .lines()
        .find_map(|l| l.strip_prefix("collide_log_lines_dropped_total "))
        .and_then(|n| n.parse().ok())
        .expect("the counter in /metrics");
    assert!(dropped >= 3, "the start-up and request lines were dropped and counted: {dropped}");
}
