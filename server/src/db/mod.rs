//! SQLite: the pool, the embedded migrations, and one module of queries per table group.
//!
//! Queries are checked at run time (`query_as` + `FromRow`), so building needs no database.

pub mod audit;
pub mod auth_sessions;
pub mod patients;
pub mod retention;
pub mod safety_events;
pub mod sessions;
pub mod settings;
pub mod simulations;
pub mod telemetry;
pub mod users;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use anyhow::Context;
use sqlx::SqlitePool;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};

/// Whether `e` says the database could not grow: SQLite's `SQLITE_FULL` (13, the disk or
/// the `max_page_count` quota is full) or an I/O error while writing (`SQLITE_IOERR`, 10).
pub fn is_storage_full(e: &sqlx::Error) -> bool {
    match e {
        sqlx::Error::Database(d) => d
            .code()
            .and_then(|c| c.parse::<i32>().ok())
            .is_some_and(|c| c & 0xff == 13 || c & 0xff == 10),
        _ => false,
    }
}

/// The migrations in `/migrations`, embedded in the binary.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../migrations");

/// Opens (creating if missing) and migrates the database: WAL journal, foreign
/// keys on, `synchronous=FULL` so a committed session record survives power loss.
/// Connections in the pool.
pub const MAX_CONNECTIONS: u32 = 8;

pub async fn connect(path: &Path) -> anyhow::Result<SqlitePool> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the database folder {}", dir.display()))?;
    }
    let options = SqliteConnectOptions::from_str("sqlite:")?
        .filename(path)
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Full)
        .foreign_keys(true)
        .busy_timeout(Duration::from_secs(5));
    let pool = SqlitePoolOptions::new()
        .max_connections(MAX_CONNECTIONS)
        .connect_with(options)
        .await
        .with_context(|| format!("opening the database {}", path.display()))?;
    MIGRATOR
        .run(&pool)
        .await
        .with_context(|| format!("migrating the database {}", path.display()))?;
    Ok(pool)
}

/// Sets SQLite's `max_page_count` on every connection of `pool` ([`MAX_CONNECTIONS`] of
/// them): the quota a full disk imposes, a few pages above the file's size, and back. For the
/// full-disk test and the `attacks` bench scenario; never called by the server itself.
pub async fn set_page_quota(pool: &SqlitePool, pages: i64) -> sqlx::Result<()> {
    let mut held = Vec::new();
    for _ in 0..MAX_CONNECTIONS {
        let mut c = pool.acquire().await?;
        // `pages` is an integer: nothing to inject.
        let sql = sqlx::AssertSqlSafe(format!("PRAGMA max_page_count = {pages}"));
        let _: (i64,) = sqlx::query_as(sql).fetch_one(&mut *c).await?;
        held.push(c);
    }
    Ok(())
}

/// The database's size in pages.
pub async fn page_count(pool: &SqlitePool) -> sqlx::Result<i64> {
    sqlx::query_scalar("PRAGMA page_count")
        .fetch_one(pool)
        .await
}
