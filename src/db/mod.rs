//! The store: [`Store`] is what the API and the workers call (typed rows, no connection pool
//! outside this module); behind it SQLite (the embedded default) or PostgreSQL (shared by
//! workers on several machines), one module per table, each query written once for both
//! ([`with_pool!`]). Queries are checked at run time (no database is needed to build); each
//! backend's schema lives in its folder of `migrations/`, applied at start-up. The job types
//! shared with the API and the workers are in [`crate::job`].

pub mod batches;
pub mod checkpoints;
pub mod jobs;
pub mod results;
mod store;
pub mod workers;

pub use store::{BatchJob, Expired, StatusCount, Store};

use sqlx::postgres::{PgConnectOptions, PgPool, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{ConnectOptions, Postgres, Sqlite, SqlitePool, Transaction};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Where the store is: an SQLite file (the embedded default, created when missing) or a
/// PostgreSQL database (`postgres://user@host/db`), which workers on several machines share.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Location {
    Sqlite(PathBuf),
    Postgres(String),
}

impl Location {
    /// A `postgres://` or `postgresql://` URL names a PostgreSQL database; anything else is the
    /// path of an SQLite file.
    pub fn parse(given: &std::ffi::OsStr) -> Self {
        match given.to_str() {
            Some(url) if url.starts_with("postgres://") || url.starts_with("postgresql://") => {
                Location::Postgres(url.to_owned())
            }
            _ => Location::Sqlite(PathBuf::from(given)),
        }
    }

    /// For logs: the file, or the URL without its password.
    pub fn display(&self) -> String {
        match self {
            Location::Sqlite(path) => path.display().to_string(),
            Location::Postgres(url) => match url::Url::parse(url) {
                Ok(mut u) if u.password().is_some() => {
                    let _ = u.set_password(Some("***"));
                    u.to_string()
                }
                Ok(u) => u.to_string(),
                Err(_) => "postgres://(unparsable URL)".to_owned(),
            },
        }
    }

    /// The folder a process keeps its own files in by default (checkpoint files, kept outputs)
    /// with `suffix`: beside an SQLite file (`collide.db` → `collide.db.checkpoints`), or in the
    /// working directory for PostgreSQL (`collide.checkpoints`).
    pub fn sibling(&self, suffix: &str) -> PathBuf {
        let db = match self {
            Location::Sqlite(path) => path.clone(),
            Location::Postgres(_) => PathBuf::from("collide"),
        };
        let mut name = db.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "collide.db".into());
        name.push(suffix);
        db.with_file_name(name)
    }
}

/// The store's connections: SQLite's or PostgreSQL's. The tables' modules write each query
/// once, with `$n` placeholders both dialects read, and run it on either through [`with_pool!`].
#[derive(Clone, Debug)]
pub enum Pool {
    Sqlite(SqlitePool),
    Postgres(PgPool),
}

/// `with_pool!(pool, p => body)`: `body` with `p` bound to the backend's own pool, written once
/// and compiled for each backend (sqlx's queries are generic over the database). Exported for
/// the tests, which read the store's tables on either backend.
#[macro_export]
macro_rules! with_pool {
    ($pool:expr, $p:ident => $body:expr) => {
        match $pool {
            $crate::db::Pool::Sqlite($p) => $body,
            $crate::db::Pool::Postgres($p) => $body,
        }
    };
}
pub use crate::with_pool;

impl Pool {
    pub fn dialect(&self) -> Dialect {
        match self {
            Pool::Sqlite(_) => Dialect::Sqlite,
            Pool::Postgres(_) => Dialect::Postgres,
        }
    }

    pub async fn close(&self) {
        with_pool!(self, p => p.close().await)
    }
}

/// Which SQL the store speaks, where the two differ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dialect {
    Sqlite,
    Postgres,
}

impl Dialect {
    /// Appended to a `SELECT` in a write transaction that reads rows it then changes: SQLite's
    /// write transaction already holds the whole database (`BEGIN IMMEDIATE`); PostgreSQL locks
    /// the rows read.
    pub fn for_update(self) -> &'static str {
        match self {
            Dialect::Sqlite => "",
            Dialect::Postgres => " FOR UPDATE",
        }
    }
}

/// A write transaction: on SQLite one that takes the write lock at once (`BEGIN IMMEDIATE`), so
/// a read-then-write transaction never fails to upgrade its lock halfway; on PostgreSQL a plain
/// one (rows are locked as they are written, or read `FOR UPDATE`).
pub trait BeginWrite {
    type Db: sqlx::Database;
    fn begin_write(
        &self,
    ) -> impl std::future::Future<Output = sqlx::Result<Transaction<'static, Self::Db>>> + Send;
}

impl BeginWrite for SqlitePool {
    type Db = Sqlite;
    async fn begin_write(&self) -> sqlx::Result<Transaction<'static, Sqlite>> {
        self.begin_with("BEGIN IMMEDIATE").await
    }
}

impl BeginWrite for PgPool {
    type Db = Postgres;
    async fn begin_write(&self) -> sqlx::Result<Transaction<'static, Postgres>> {
        self.begin().await
    }
}

/// How long a connection waits for another's write lock before giving up: writes are short
/// (one claim, one progress row, one batch), so five seconds means something is wrong.
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// Opens the store at `location` for the API and applies its migrations (each backend has its
/// own, `migrations/sqlite` and `migrations/postgres`; sqlx takes a lock while it migrates, so
/// processes starting at once on one PostgreSQL database migrate it once).
pub async fn open(location: &Location) -> anyhow::Result<Pool> {
    match location {
        Location::Sqlite(path) => {
            let pool = Pool::Sqlite(open_sqlite(path).await?);
            let packed = results::pack_missing(&pool).await?;
            if packed > 0 {
                tracing::info!(
                    rows = packed,
                    "wrote the statistics' records of summaries stored before them"
                );
            }
            Ok(pool)
        }
        Location::Postgres(url) => {
            let pool = PgPoolOptions::new()
                .max_connections(API_CONNECTIONS)
                .acquire_timeout(API_ACQUIRE_TIMEOUT)
                .connect_with(pg_options(url)?)
                .await
                .map_err(|e| anyhow::anyhow!("database {}: {e}", location.display()))?;
            sqlx::migrate!("./migrations/postgres").run(&pool).await?;
            Ok(Pool::Postgres(pool))
        }
    }
}

/// Opens (creating if missing) the database file with WAL (readers never block the writer),
/// `synchronous=NORMAL` (durable at every checkpoint, no fsync per commit, safe under WAL),
/// foreign keys and a busy timeout, checks it, and applies the migrations.
pub async fn open_sqlite(path: &Path) -> anyhow::Result<SqlitePool> {
    let pool = SqlitePoolOptions::new()
        .max_connections(API_CONNECTIONS)
        .acquire_timeout(API_ACQUIRE_TIMEOUT)
        .connect_with(connect_options(path))
        .await?;
    check_integrity(&pool, path).await?;
    sqlx::migrate!("./migrations/sqlite").run(&pool).await?;
    Ok(pool)
}

/// Connections of the API's pool: the requests a reader can have running in the database at
/// once (SQLite's WAL lets them all read while one writes).
pub const API_CONNECTIONS: u32 = 8;
/// How long an API request waits for a connection before it is answered 503: with the API's
/// admission limit (`api::MAX_CONCURRENT_REQUESTS`) in front, a wait this long means the
/// database itself is stuck.
pub const API_ACQUIRE_TIMEOUT: Duration = Duration::from_secs(10);

fn connect_options(path: &Path) -> SqliteConnectOptions {
    SqliteConnectOptions::new()
        .filename(path)
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Normal)
        .foreign_keys(true)
        .busy_timeout(BUSY_TIMEOUT)
}

/// PostgreSQL's connection settings from the URL (libpq's: `sslmode`, `application_name`, …),
/// with statements logged at debug level only: the workers' claims and heartbeats would
/// otherwise fill the log.
fn pg_options(url: &str) -> anyhow::Result<PgConnectOptions> {
    let options = PgConnectOptions::from_str(url).map_err(|e| {
        anyhow::anyhow!("--db {}: not a PostgreSQL URL: {e}", Location::Postgres(url.into()).display())
    })?;
    Ok(options.log_statements(tracing::log::LevelFilter::Debug))
}

/// The workers' own pool on the same store (opened after [`open`] has migrated it): claims,
/// heartbeats and results never wait behind API reads for a connection, so no flood of reads
/// can make a running job miss its lease. One connection per worker, plus one for the reaper.
pub async fn open_for_workers(location: &Location, workers: usize) -> anyhow::Result<Pool> {
    let connections = u32::try_from(workers).unwrap_or(u32::MAX).saturating_add(1);
    Ok(match location {
        Location::Sqlite(path) => Pool::Sqlite(
            SqlitePoolOptions::new().max_connections(connections).connect_with(connect_options(path)).await?,
        ),
        Location::Postgres(url) => Pool::Postgres(
            PgPoolOptions::new().max_connections(connections).connect_with(pg_options(url)?).await?,
        ),
    })
}

/// `PRAGMA quick_check` at start-up: a database with corrupt pages is refused, with SQLite's
/// first complaint, instead of serving (and answering `/healthz` ok) until a query trips on
/// it. It reads every page once: a second or so per GB.
async fn check_integrity(pool: &SqlitePool, path: &Path) -> anyhow::Result<()> {
    let lines: Vec<String> = sqlx::query_scalar("PRAGMA quick_check")
        .fetch_all(pool)
        .await
        .map_err(|e| anyhow::anyhow!("database {}: {e}", path.display()))?;
    if lines.len() == 1 && lines[0] == "ok" {
        return Ok(());
    }
    anyhow::bail!(
        "database {} is corrupt (PRAGMA quick_check: {}); restore it from a backup or move it away",
        path.display(),
        lines.first().map_or("no answer", String::as_str)
    )
}

/// Whether the store takes writes now: a write to a scratch table, rolled back (a read-only
/// file, a full disk or a lost directory fail it; on PostgreSQL a read-only server or
/// transaction, a full disk or a lost connection). For `/healthz`.
pub async fn writable(pool: &Pool) -> Result<(), String> {
    let attempt = async {
        with_pool!(pool, p => {
            let mut tx = p.begin().await?;
            if pool.dialect() == Dialect::Sqlite {
                sqlx::query("CREATE TABLE IF NOT EXISTS main.health_probe (x INTEGER)").execute(&mut *tx).await?;
            }
            sqlx::query("INSERT INTO health_probe (x) VALUES (1)").execute(&mut *tx).await?;
            tx.rollback().await
        })
    };
    attempt.await.map_err(|e: sqlx::Error| e.to_string())
}

/// What a failed write says about the storage: the disk is full, or the database cannot be
/// written. From SQLite's result code (SQLITE_FULL; SQLITE_READONLY and its extended codes) or
/// PostgreSQL's SQLSTATE (53100 disk_full; 25006 read_only_sql_transaction, a standby or a
/// read-only database).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StorageFault {
    Full,
    ReadOnly,
}

impl StorageFault {
    pub fn of(e: &sqlx::Error) -> Option<Self> {
        let db = e.as_database_error()?;
        let code = db.code()?;
        if db.try_downcast_ref::<sqlx::postgres::PgDatabaseError>().is_some() {
            return match code.as_ref() {
                "53100" => Some(StorageFault::Full),
                "25006" => Some(StorageFault::ReadOnly),
                _ => None,
            };
        }
        match code.parse::<i64>().ok()? & 0xff {
            13 => Some(StorageFault::Full),
            8 => Some(StorageFault::ReadOnly),
            _ => None,
        }
    }
}

/// Milliseconds since the Unix epoch: the unit of every stored time.
pub fn now_ms() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_millis() as i64)
}

/// The connection settings as the store reports them, for the start-up log and `/healthz`:
/// SQLite's pragmas, or the PostgreSQL server's version and limits.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum Connection {
    Sqlite(Pragmas),
    Postgres(ServerInfo),
}

/// SQLite's connection settings.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct Pragmas {
    pub journal_mode: String,
    /// 1 = NORMAL.
    pub synchronous: i64,
    pub foreign_keys: i64,
    pub busy_timeout: i64,
}

/// The PostgreSQL server's.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct ServerInfo {
    /// `server_version`, e.g. `15.18`.
    pub server_version: String,
    /// The database the store is in.
    pub database: String,
    /// The server's `max_connections`: every API and worker process holds a pool of its own.
    pub max_connections: i64,
    /// `on` when the server takes no writes (a standby, or `default_transaction_read_only`).
    pub transaction_read_only: String,
}

pub async fn connection(pool: &Pool) -> sqlx::Result<Connection> {
    match pool {
        Pool::Sqlite(p) => Ok(Connection::Sqlite(pragmas(p).await?)),
        Pool::Postgres(p) => {
            let (server_version, database, max_connections, transaction_read_only) = sqlx::query_as(
                "SELECT current_setting('server_version'), current_database()::text,
                        current_setting('max_connections')::bigint, current_setting('transaction_read_only')",
            )
            .fetch_one(p)
            .await?;
            Ok(Connection::Postgres(ServerInfo {
                server_version,
                database,
                max_connections,
                transaction_read_only,
            }))
        }
    }
}

pub async fn pragmas(pool: &SqlitePool) -> sqlx::Result<Pragmas> {
    let mut c = pool.acquire().await?;
    Ok(Pragmas {
        journal_mode: sqlx::query_scalar("PRAGMA journal_mode").fetch_one(&mut *c).await?,
        synchronous: sqlx::query_scalar("PRAGMA synchronous").fetch_one(&mut *c).await?,
        foreign_keys: sqlx::query_scalar("PRAGMA foreign_keys").fetch_one(&mut *c).await?,
        busy_timeout: sqlx::query_scalar("PRAGMA busy_timeout").fetch_one(&mut *c).await?,
    })
}
