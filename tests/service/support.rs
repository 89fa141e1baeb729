//! A real `collide serve` child process on 127.0.0.1:0 with a temporary database, and helpers
//! to talk to it.

use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub struct Server {
    child: Option<Child>,
    pub base: String,
}

/// A temporary folder with the database (and token files) of one test.
pub fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("collide-service-").tempdir().expect("a temporary folder")
}

/// The runner behind a test server.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Runner {
    /// `--runner stand-in`: jobs whose length follows `run.particles` and faults a record can
    /// inject, for the tests of the service's machinery.
    StandIn,
    /// The server's default, the coupling: real SPH runs.
    Encounter,
}

impl Server {
    /// Starts `collide serve` with `runner` on the database `db` with extra flags (and
    /// `COLLIDE_LOG` = `log`), and waits for its `{"listening": ADDR}` line.
    pub fn start_runner(db: &Path, runner: Runner, args: &[&str], log: &str) -> Server {
        Self::spawn(Self::command(db, runner, args, log))
    }

    /// `collide serve` as [`Server::start_runner`] starts it, not yet spawned.
    pub fn command(db: &Path, runner: Runner, args: &[&str], log: &str) -> Command {
        let runner_args: &[&str] = match runner {
            Runner::StandIn => &["--runner", "stand-in"],
            Runner::Encounter => &[],
        };
        let mut command = Command::new(env!("CARGO_BIN_EXE_collide"));
        command
            .current_dir(working_dir(db))
            .arg("serve")
            .args(["--bind", "127.0.0.1:0", "--db"])
            .arg(db)
            .args(runner_args)
            .args(args)
            .env("COLLIDE_LOG", log);
        command
    }

    /// Spawns `command` and waits for its `{"listening": ADDR}` line (stderr is the test's
    /// unless the command redirects it).
    pub fn spawn(mut command: Command) -> Server {
        let mut child = command.stdout(Stdio::piped()).spawn().expect("the collide binary starts");
        let mut line = String::new();
        BufReader::new(child.stdout.take().expect("stdout is piped"))
            .read_line(&mut line)
            .expect("stdout is readable");
        let ready: Value = serde_json::from_str(&line)
            .unwrap_or_else(|_| panic!("expected the listening line, got {line:?} (did the server fail?)"));
        let addr = ready["listening"].as_str().expect("listening holds the address").to_owned();
        Server { child: Some(child), base: format!("http://{addr}") }
    }

    /// Starts a stand-in server (see [`Server::start_runner`]).
    pub fn start_with(db: &Path, args: &[&str], log: &str) -> Server {
        Self::start_runner(db, Runner::StandIn, args, log)
    }

    pub fn start(db: &Path, args: &[&str]) -> Server {
        Self::start_with(db, args, "info,sqlx=warn")
    }

    /// The server's process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().expect("the server runs").id()
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// SIGKILL: the process dies at once, mid-write if it was writing.
    pub fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// SIGTERM, then waits up to `within` for the process to exit.
    pub fn terminate(&mut self, within: Duration) -> ExitStatus {
        let mut c = self.child.take().expect("the server runs");
        // SAFETY: kill(2) on our own child's pid, which we have not yet reaped.
        assert_eq!(unsafe { libc::kill(c.id() as i32, libc::SIGTERM) }, 0);
        let deadline = Instant::now() + within;
        loop {
            if let Some(status) = c.try_wait().expect("the child can be waited for") {
                return status;
            }
            if Instant::now() > deadline {
                let _ = c.kill();
                panic!("the server did not exit within {within:?} of SIGTERM");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.kill();
    }
}

/// A `collide worker` child process (SIGKILLed when dropped).
pub struct WorkerProcess {
    child: Option<Child>,
}

impl WorkerProcess {
    /// Starts `collide worker` with `runner` on the database `db` with `args` (and
    /// `COLLIDE_LOG=warn`), and waits for its `{"working": NAME}` line.
    pub fn start(db: &Path, runner: Runner, args: &[&str]) -> Self {
        let runner_args: &[&str] = match runner {
            Runner::StandIn => &["--runner", "stand-in"],
            Runner::Encounter => &[],
        };
        let mut child = Command::new(env!("CARGO_BIN_EXE_collide"))
            .current_dir(working_dir(db))
            .arg("worker")
            .arg("--db")
            .arg(db)
            .args(runner_args)
            .args(args)
            .env("COLLIDE_LOG", "warn")
            .stdout(Stdio::piped())
            .spawn()
            .expect("the collide binary starts");
        let mut line = String::new();
        BufReader::new(child.stdout.take().expect("stdout is piped")).read_line(&mut line).unwrap();
        let ready: Value = serde_json::from_str(&line)
            .unwrap_or_else(|_| panic!("expected the working line, got {line:?} (did the worker fail?)"));
        assert!(ready["working"].is_string(), "{ready}");
        WorkerProcess { child: Some(child) }
    }

    /// SIGKILL.
    pub fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// SIGTERM; the process must exit cleanly within `within`.
    pub fn terminate(&mut self, within: Duration) {
        let mut c = self.child.take().expect("the worker runs");
        // SAFETY: kill(2) on our own child's pid, which we have not yet reaped.
        assert_eq!(unsafe { libc::kill(c.id() as i32, libc::SIGTERM) }, 0);
        let deadline = Instant::now() + within;
        loop {
            if let Some(status) = c.try_wait().expect("the child can be waited for") {
                assert!(status.success(), "the worker exited with {status}");
                return;
            }
            assert!(Instant::now() < deadline, "the worker did not exit within {within:?} of SIGTERM");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for WorkerProcess {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Runs `collide serve` expecting it to refuse to start; returns its stderr.
pub fn refused(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_collide"))
        .arg("serve")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the collide binary starts");
    assert!(!out.status.success(), "the server should have refused to start");
    assert!(out.stdout.is_empty(), "no listening line when start-up fails");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The folder a test's `collide` process runs in: the SQLite file's, or for a PostgreSQL
/// store one named after its database under the temporary folder, where the processes keep
/// their default checkpoint and outputs folders (`./collide.checkpoints`) instead of the
/// checkout's.
fn working_dir(db: &Path) -> PathBuf {
    match db.to_str().and_then(|url| url::Url::parse(url).ok()).filter(|u| u.scheme().starts_with("postgres"))
    {
        Some(url) => {
            let dir = std::env::temp_dir().join(format!("collide-service{}", url.path().replace('/', "-")));
            std::fs::create_dir_all(&dir).expect("a temporary folder");
            dir
        }
        None => db
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
    }
}

pub fn db_path(dir: &tempfile::TempDir) -> PathBuf {
    dir.path().join("collide.db")
}

/// A contact record: a target and a projectile 1 % beyond touching, closing at 300 m/s with
/// an offset of a sixth of the radii; `i` shifts the projectile so every record differs.
pub fn record(i: usize) -> Value {
    json!({
        "t": i as f64,
        "bodies": [
            {"id": format!("t{i}"), "m": 1.0e20, "r": 2.0e5, "x": [0.0, 0.0, 0.0], "v": [0.0, 0.0, 0.0],
             "water_fraction": 0.1},
            {"id": format!("p{i}"), "m": 1.0e19, "r": 1.0e5, "x": [3.0e5 + 10.0 * i as f64, 0.5e5, 0.0],
             "v": [-300.0, 10.0, 0.0]},
        ],
    })
}

/// Two planetesimals (3.4e19 kg, 30 % water, and 9.5e18 kg) touching head-on at 300 m/s, in
/// SI, with a key the schema does not know (a warning, not an error): a record for the
/// server's own runner, the coupling. The same pair as `tests/cli_encounter.rs`.
pub fn tiny_collision() -> Value {
    json!({"record_type": "collision", "units": {"length": "m", "time": "s", "mass": "kg"},
        "note": "tiny",
        "bodies": [
            {"name": "a", "m": 3.4e19, "r": 150e3, "x": [0, 0, 0], "v": [0, 0, 0],
             "water_mass_fraction": 0.3},
            {"name": "b", "m": 9.5e18, "r": 100e3, "x": [249e3, 0, 0], "v": [-300, 0, 0]}]})
}

/// Two bodies flying apart: answered `no_contact` at submission.
pub fn miss() -> Value {
    json!({
        "bodies": [
            {"m": 1.0e20, "r": 2.0e5, "x": [0.0, 0.0, 0.0], "v": [0.0, 0.0, 0.0]},
            {"m": 1.0e19, "r": 1.0e5, "x": [5.0e5, 0.0, 0.0], "v": [300.0, 0.0, 0.0]},
        ],
    })
}

pub fn client() -> reqwest::Client {
    reqwest::Client::builder().timeout(Duration::from_secs(30)).build().expect("a client")
}

pub async fn get_json(c: &reqwest::Client, url: &str) -> Value {
    let r = c.get(url).send().await.expect("the server answers");
    assert!(r.status().is_success(), "GET {url}: {}", r.status());
    r.json().await.expect("a JSON body")
}

/// Posts a batch; returns the status and the body.
pub async fn post_batch(c: &reqwest::Client, s: &Server, body: &Value) -> (u16, Value) {
    let r = c.post(s.url("/v1/batches")).json(body).send().await.expect("the server answers");
    (r.status().as_u16(), r.json().await.expect("a JSON body"))
}

pub fn job_ids(created: &Value) -> Vec<String> {
    created["jobs"]
        .as_array()
        .expect("jobs")
        .iter()
        .map(|j| j["job_id"].as_str().unwrap().to_owned())
        .collect()
}

/// Polls `check` every 50 ms until it answers Some, or panics after `timeout`.
pub async fn wait_for<T, F, Fut>(timeout: Duration, what: &str, mut check: F) -> T
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Option<T>>,
{
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(t) = check().await {
            return t;
        }
        assert!(Instant::now() < deadline, "timed out after {timeout:?} waiting for {what}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

pub async fn job(c: &reqwest::Client, s: &Server, id: &str) -> Value {
    get_json(c, &s.url(&format!("/v1/jobs/{id}"))).await
}

pub async fn status_of(c: &reqwest::Client, s: &Server, id: &str) -> String {
    job(c, s, id).await["status"].as_str().expect("status").to_owned()
}

/// Row counts of the three tables, read from the file directly.
pub async fn row_counts(db: &Path) -> (i64, i64, i64) {
    let pool = sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(db))
        .await
        .expect("the database opens");
    let count = |t: &'static str| {
        let pool = pool.clone();
        async move {
            sqlx::query_scalar::<_, i64>(&format!("SELECT count(*) FROM {t}")).fetch_one(&pool).await.unwrap()
        }
    };
    let counts = (count("batches").await, count("jobs").await, count("results").await);
    pool.close().await;
    counts
}

/// A store a test runs on: an SQLite file in the test's scratch folder, or a fresh PostgreSQL
/// database of its own on the server `COLLIDE_TEST_POSTGRES` names.
pub struct TestStore {
    /// What `--db` is given.
    pub db: PathBuf,
    pub backend: &'static str,
}

impl TestStore {
    pub fn sqlite(dir: &tempfile::TempDir) -> Self {
        TestStore { db: db_path(dir), backend: "sqlite" }
    }

    /// A new, empty database on the PostgreSQL server of `COLLIDE_TEST_POSTGRES` (a URL whose
    /// role may create databases; `.ci/run` starts such a server), or None when it is unset: the
    /// PostgreSQL half of a test is then skipped, with a line saying so.
    pub async fn postgres(test: &str) -> Option<Self> {
        let Ok(admin) = std::env::var("COLLIDE_TEST_POSTGRES") else {
            println!("{test}: PostgreSQL half skipped (COLLIDE_TEST_POSTGRES is unset; .ci/run sets it)");
            return None;
        };
        let name = format!("collide_test_{}", uuid::Uuid::now_v7().simple());
        let pool =
            sqlx::PgPool::connect(&admin).await.expect("COLLIDE_TEST_POSTGRES names a reachable server");
        sqlx::query(&format!("CREATE DATABASE {name}"))
            .execute(&pool)
            .await
            .expect("the role may create databases");
        pool.close().await;
        let mut url = url::Url::parse(&admin).expect("COLLIDE_TEST_POSTGRES is a URL");
        url.set_path(&name);
        Some(TestStore { db: PathBuf::from(url.to_string()), backend: "postgres" })
    }

    /// SQLite's always, and PostgreSQL's where the server is given.
    pub async fn both(dir: &tempfile::TempDir, test: &str) -> Vec<Self> {
        let mut stores = vec![Self::sqlite(dir)];
        stores.extend(Self::postgres(test).await);
        stores
    }

    /// The store's connections (migrated), for reading its tables.
    pub async fn pool(&self) -> collide::db::Pool {
        collide::db::open(&collide::db::Location::parse(self.db.as_os_str())).await.expect("the store opens")
    }
}
