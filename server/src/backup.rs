//! `exoarm backup` and `exoarm restore`: a consistent copy of the database taken while the
//! server runs, and its checked return.
//!
//! **Backup** uses SQLite's online backup API (`sqlite3_backup_*`, through the SQLite that
//! sqlx bundles) on its own connection to the live file. That connection first opens a read
//! transaction, so every step copies pages of one snapshot: in WAL mode the server's writers
//! go on appending to the WAL meanwhile (a reader never blocks them), and the backup is never
//! restarted by their commits (it would be, step after step, without the snapshot). It copies
//! [`BackupOptions::pages_per_step`] pages a step, pausing between steps and backing off on
//! `SQLITE_BUSY`/`SQLITE_LOCKED`. The copy is written to a temporary file next to the target,
//! switched to a self-contained rollback-journal file, synced, checked ([`inspect`]:
//! `PRAGMA integrity_check`, the schema migrations, what it holds) and only then renamed to
//! the target name; an existing target is refused unless `force`.
//!
//! **Restore** checks the backup first (integrity, and that its migrations are this binary's
//! first ones, so the server can migrate it forward), then opens the database in exclusive
//! locking mode and leaves WAL mode: SQLite refuses that while any other connection has the
//! database open, which is how a running server is detected, and from then on the lock keeps
//! a server from starting until the restore is done. The current content is copied to
//! `DATABASE.before-restore` (kept: the way back), then the backup is copied in with the
//! backup API as one write transaction (a failure or a crash rolls back to the old content),
//! checked in place, and re-inspected.
//!
//! The FFI lives in the private `ffi` module below, the one place in the server that allows
//! `unsafe`; everything else is safe code.

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sqlx::ConnectOptions;
use sqlx::sqlite::SqliteConnectOptions;

/// How a backup copies.
#[derive(Debug, Clone)]
pub struct BackupOptions {
    /// Replace the target file if it exists.
    pub force: bool,
    /// Pages copied per backup step (one step holds the source's read lock only briefly).
    pub pages_per_step: u32,
    /// Pause after each step, leaving the disk to the running server.
    pub pause_between_steps: Duration,
}

impl Default for BackupOptions {
    fn default() -> Self {
        Self {
            force: false,
            pages_per_step: 256,
            pause_between_steps: Duration::from_millis(2),
        }
    }
}

/// How a restore proceeds.
#[derive(Debug, Clone, Default)]
pub struct RestoreOptions {
    /// Replace an existing `DATABASE.before-restore` (the copy of the database kept by an
    /// earlier restore).
    pub force: bool,
}

/// Why a backup or a restore was refused or failed. Nothing under a final name is changed
/// by a failed one (see each operation).
#[derive(Debug, thiserror::Error)]
pub enum BackupError {
    #[error("{0} already exists; pass --force to replace it")]
    Exists(PathBuf),
    #[error(
        "{0} is not a regular file (a device, a folder or a pipe); --force replaces only files"
    )]
    NotAFile(PathBuf),
    #[error("{0} does not exist")]
    Missing(PathBuf),
    #[error("{0} and {1} are the same file")]
    SameFile(PathBuf, PathBuf),
    #[error(
        "the database {0} is in use by another process (is `exoarm serve` running on it?); stop it first"
    )]
    InUse(PathBuf),
    #[error("{path} is damaged: {detail}")]
    Damaged { path: PathBuf, detail: String },
    #[error("{path} cannot be restored by this exoarm: {detail}")]
    Incompatible { path: PathBuf, detail: String },
    #[error("{path}: {message}")]
    Sqlite { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> BackupError + '_ {
    move |source| BackupError::Io {
        path: path.to_owned(),
        source,
    }
}

fn sqlite_error(path: &Path) -> impl FnOnce(ffi::Error) -> BackupError + '_ {
    move |e| BackupError::Sqlite {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// What a database file holds, as [`inspect`] reads it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Contents {
    pub page_count: u64,
    pub page_size: u64,
    pub users: u64,
    pub patients: u64,
    pub sessions: u64,
    pub exercises: u64,
    pub telemetry_chunks: u64,
    /// `SUM(n_samples)` over the telemetry chunks.
    pub telemetry_samples: u64,
    /// Versions of the applied schema migrations, in order.
    pub migrations: Vec<i64>,
}

impl Contents {
    pub fn bytes(&self) -> u64 {
        self.page_count * self.page_size
    }
}

impl fmt::Display for Contents {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let migrations: Vec<String> = self.migrations.iter().map(i64::to_string).collect();
        write!(
            f,
            "{} users, {} patients, {} sessions, {} exercises, {} telemetry chunks ({} samples); \
             schema migrations {}",
            self.users,
            self.patients,
            self.sessions,
            self.exercises,
            self.telemetry_chunks,
            self.telemetry_samples,
            migrations.join(", ")
        )
    }
}

/// What [`backup`] wrote.
#[derive(Debug, Clone)]
pub struct BackupReport {
    pub database: PathBuf,
    pub file: PathBuf,
    /// What the backup holds (read back from the written file).
    pub contents: Contents,
    /// Backup steps taken (including retries after `SQLITE_BUSY`).
    pub steps: u32,
    /// Times the copy started over because the source changed under it (0: it held one
    /// snapshot throughout).
    pub restarts: u32,
    pub elapsed: Duration,
}

impl fmt::Display for BackupReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "backed up {} to {} in {:.2} s: {} pages of {} B ({} B), steps {}, restarts {}; integrity ok",
            self.database.display(),
            self.file.display(),
            self.elapsed.as_secs_f64(),
            self.contents.page_count,
            self.contents.page_size,
            self.contents.bytes(),
            self.steps,
            self.restarts,
        )?;
        write!(f, "  {}", self.contents)
    }
}

/// What [`restore`] did.
#[derive(Debug, Clone)]
pub struct RestoreReport {
    pub from: PathBuf,
    pub database: PathBuf,
    /// What the database holds now (read back after the restore; equal to the backup's).
    pub contents: Contents,
    /// Where the database's previous content is kept (none when there was none).
    pub before_restore: Option<PathBuf>,
    pub elapsed: Duration,
}

impl fmt::Display for RestoreReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "restored {} into {} in {:.2} s: {} pages of {} B ({} B); integrity ok",
            self.from.display(),
            self.database.display(),
            self.elapsed.as_secs_f64(),
            self.contents.page_count,
            self.contents.page_size,
            self.contents.bytes(),
        )?;
        writeln!(f, "  {}", self.contents)?;
        match &self.before_restore {
            Some(p) => write!(
                f,
                "  the previous database is kept as {} (delete it once the restore is checked)",
                p.display()
            ),
            None => write!(f, "  there was no previous database"),
        }
    }
}

/// Consecutive `SQLITE_BUSY`/`SQLITE_LOCKED` steps are retried this long before giving up.
const BUSY_LIMIT: Duration = Duration::from_secs(30);
/// Pause before retrying a busy step.
const BUSY_PAUSE: Duration = Duration::from_millis(20);

/// Takes a consistent copy of the database at `database` (which may be in use by a running
/// server) into `to`, checks it and reports what it holds. A failed backup leaves no file
/// under `to`'s name (an existing `to` is refused unless `options.force`).
pub async fn backup(
    database: &Path,
    to: &Path,
    options: &BackupOptions,
) -> Result<BackupReport, BackupError> {
    let started = Instant::now();
    if !database.is_file() {
        return Err(BackupError::Missing(database.to_owned()));
    }
    refuse_existing(database, to, options.force)?;
    if let Some(dir) = parent(to) {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    }
    let partial = partial_path(to);
    remove_database_files(&partial);
    let result = async {
        let stats = {
            let (database, partial) = (database.to_owned(), partial.clone());
            let (pages, pause) = (options.pages_per_step, options.pause_between_steps);
            tokio::task::spawn_blocking(move || copy_snapshot(&database, &partial, pages, pause))
                .await
                .map_err(|e| BackupError::Io {
                    path: to.to_owned(),
                    source: std::io::Error::other(e),
                })??
        };
        sync_file(&partial)?;
        let (contents, _) = read_contents(&partial).await?;
        refuse_existing(database, to, options.force)?;
        std::fs::rename(&partial, to).map_err(io_error(to))?;
        sync_parent(to)?;
        Ok::<_, BackupError>((stats, contents))
    }
    .await;
    // Whatever failed, no partial file stays behind.
    let (stats, contents) = result.inspect_err(|_| remove_database_files(&partial))?;
    Ok(BackupReport {
        database: database.to_owned(),
        file: to.to_owned(),
        contents,
        steps: stats.steps,
        restarts: stats.restarts,
        elapsed: started.elapsed(),
    })
}

/// Puts the backup `from` back as the database at `database`, which no process may have
/// open (a running server is detected and refused). The backup is checked first (integrity;
/// its migrations must be this binary's first ones); the database's current content is kept
/// as `DATABASE.before-restore`. A refused restore changes nothing; a failed copy rolls the
/// database back to its old content.
pub async fn restore(
    from: &Path,
    database: &Path,
    options: &RestoreOptions,
) -> Result<RestoreReport, BackupError> {
    let started = Instant::now();
    if !from.is_file() {
        return Err(BackupError::Missing(from.to_owned()));
    }
    if database.exists() && same_file(from, database) {
        return Err(BackupError::SameFile(from.to_owned(), database.to_owned()));
    }
    let before = suffixed(database, ".before-restore");
    if before.exists() && !options.force {
        return Err(BackupError::Exists(before));
    }
    let (contents, migrations) = read_contents(from).await?;
    check_migrations(from, &migrations)?;
    if let Some(dir) = parent(database) {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    }
    let existed = database.exists();
    let kept = {
        let (f, d, b) = (from.to_owned(), database.to_owned(), before.clone());
        tokio::task::spawn_blocking(move || restore_locked(&f, &d, &b))
            .await
            .map_err(|e| BackupError::Io {
                path: database.to_owned(),
                source: std::io::Error::other(e),
            })
            .and_then(|r| r)
    };
    // A database this restore created and could not fill is not left behind.
    let kept = kept.inspect_err(|_| {
        if !existed {
            remove_database_files(database);
        }
    })?;
    let (now, _) = read_contents(database).await?;
    if now != contents {
        return Err(BackupError::Damaged {
            path: database.to_owned(),
            detail: format!("after the restore it holds {now}, the backup {contents}"),
        });
    }
    Ok(RestoreReport {
        from: from.to_owned(),
        database: database.to_owned(),
        contents: now,
        before_restore: kept.then_some(before),
        elapsed: started.elapsed(),
    })
}

/// Checks a database file and reads what it holds: `PRAGMA integrity_check` must be `ok`,
/// and it must be an exoarm database (sqlx's `_sqlx_migrations` and the tables of the
/// schema). Opens it read-only.
pub async fn inspect(path: &Path) -> Result<Contents, BackupError> {
    Ok(read_contents(path).await?.0)
}

/// One row of `_sqlx_migrations`.
#[derive(Debug, Clone, sqlx::FromRow)]
struct AppliedMigration {
    version: i64,
    description: String,
    checksum: Vec<u8>,
    success: bool,
}

async fn read_contents(path: &Path) -> Result<(Contents, Vec<AppliedMigration>), BackupError> {
    if !path.is_file() {
        return Err(BackupError::Missing(path.to_owned()));
    }
    let damaged_or_sqlite = |e: sqlx::Error| {
        // SQLITE_CORRUPT (11) and SQLITE_NOTADB (26), with or without an extended code.
        let primary = e
            .as_database_error()
            .and_then(|d| d.code())
            .and_then(|c| c.parse::<i32>().ok())
            .map(|c| c & 0xff);
        if matches!(primary, Some(11 | 26)) {
            BackupError::Damaged {
                path: path.to_owned(),
                detail: e.to_string(),
            }
        } else {
            BackupError::Sqlite {
                path: path.to_owned(),
                message: e.to_string(),
            }
        }
    };
    let mut conn = SqliteConnectOptions::new()
        .filename(path)
        .read_only(true)
        .connect()
        .await
        .map_err(damaged_or_sqlite)?;
    let result = async {
        let problems: Vec<String> = sqlx::query_scalar("PRAGMA integrity_check")
            .fetch_all(&mut conn)
            .await
            .map_err(damaged_or_sqlite)?;
        if problems != ["ok"] {
            let shown: Vec<&str> = problems.iter().take(5).map(String::as_str).collect();
            return Err(BackupError::Damaged {
                path: path.to_owned(),
                detail: format!(
                    "integrity check: {}{}",
                    shown.join("; "),
                    if problems.len() > 5 { "; …" } else { "" }
                ),
            });
        }
        let tables: Vec<String> =
            sqlx::query_scalar("SELECT name FROM sqlite_schema WHERE type = 'table'")
                .fetch_all(&mut conn)
                .await
                .map_err(damaged_or_sqlite)?;
        let missing: Vec<&str> = [
            "_sqlx_migrations",
            "users",
            "patients",
            "sessions",
            "exercises",
            "telemetry_chunks",
        ]
        .into_iter()
        .filter(|t| !tables.iter().any(|n| n == t))
        .collect();
        if !missing.is_empty() {
            return Err(BackupError::Incompatible {
                path: path.to_owned(),
                detail: format!(
                    "not an exoarm database (no table {})",
                    missing.join(", no table ")
                ),
            });
        }
        let page_count: i64 = sqlx::query_scalar("PRAGMA page_count")
            .fetch_one(&mut conn)
            .await
            .map_err(damaged_or_sqlite)?;
        let page_size: i64 = sqlx::query_scalar("PRAGMA page_size")
            .fetch_one(&mut conn)
            .await
            .map_err(damaged_or_sqlite)?;
        let counts: (i64, i64, i64, i64, i64, i64) = sqlx::query_as(
            "SELECT (SELECT COUNT(*) FROM users), (SELECT COUNT(*) FROM patients), \
             (SELECT COUNT(*) FROM sessions), (SELECT COUNT(*) FROM exercises), \
             (SELECT COUNT(*) FROM telemetry_chunks), \
             (SELECT COALESCE(SUM(n_samples), 0) FROM telemetry_chunks)",
        )
        .fetch_one(&mut conn)
        .await
        .map_err(damaged_or_sqlite)?;
        let migrations: Vec<AppliedMigration> = sqlx::query_as(
            "SELECT version, description, checksum, success FROM _sqlx_migrations ORDER BY version",
        )
        .fetch_all(&mut conn)
        .await
        .map_err(damaged_or_sqlite)?;
        let n = |v: i64| u64::try_from(v).unwrap_or(0);
        let contents = Contents {
            page_count: n(page_count),
            page_size: n(page_size),
            users: n(counts.0),
            patients: n(counts.1),
            sessions: n(counts.2),
            exercises: n(counts.3),
            telemetry_chunks: n(counts.4),
            telemetry_samples: n(counts.5),
            migrations: migrations.iter().map(|m| m.version).collect(),
        };
        Ok((contents, migrations))
    }
    .await;
    let _ = sqlx::Connection::close(conn).await;
    result
}

/// The backup's applied migrations must be this binary's first ones, each complete and
/// with the same checksum: the server then migrates the restored database forward.
fn check_migrations(path: &Path, applied: &[AppliedMigration]) -> Result<(), BackupError> {
    let ours: Vec<&sqlx::migrate::Migration> = crate::db::MIGRATOR
        .iter()
        .filter(|m| !m.migration_type.is_down_migration())
        .collect();
    let incompatible = |detail: String| BackupError::Incompatible {
        path: path.to_owned(),
        detail,
    };
    if applied.is_empty() {
        return Err(incompatible(
            "not an exoarm database (no schema migration applied)".into(),
        ));
    }
    for (i, a) in applied.iter().enumerate() {
        let Some(m) = ours.get(i) else {
            return Err(incompatible(format!(
                "it has migration {} ({}), which this exoarm does not know (made by a newer version?)",
                a.version, a.description
            )));
        };
        if m.version != a.version {
            return Err(incompatible(format!(
                "its migration {} ({}) is not this exoarm's migration {} ({})",
                a.version, a.description, m.version, m.description
            )));
        }
        if m.checksum.as_ref() != a.checksum.as_slice() {
            return Err(incompatible(format!(
                "its migration {} ({}) differs from this exoarm's",
                a.version, a.description
            )));
        }
        if !a.success {
            return Err(incompatible(format!(
                "its migration {} ({}) did not complete",
                a.version, a.description
            )));
        }
    }
    Ok(())
}

#[derive(Debug)]
struct CopyStats {
    steps: u32,
    restarts: u32,
}

/// The backup proper (blocking): one read snapshot of `source`, copied page by page into a
/// new file `dest`, which is then made a self-contained rollback-journal database.
fn copy_snapshot(
    source: &Path,
    dest: &Path,
    pages_per_step: u32,
    pause: Duration,
) -> Result<CopyStats, BackupError> {
    // Read-write so that a WAL database opens whether or not its -shm exists; only read.
    let src =
        ffi::Connection::open(source, ffi::OPEN_READ_WRITE, 5_000).map_err(sqlite_error(source))?;
    // The snapshot: a read transaction, started by the first read after BEGIN.
    src.execute("BEGIN").map_err(sqlite_error(source))?;
    src.query_column("SELECT COUNT(*) FROM sqlite_schema")
        .map_err(sqlite_error(source))?;
    let mut out = ffi::Connection::open(dest, ffi::OPEN_READ_WRITE | ffi::OPEN_CREATE, 5_000)
        .map_err(sqlite_error(dest))?;
    let pages = i32::try_from(pages_per_step.max(1)).unwrap_or(i32::MAX);
    let stats = {
        let backup = ffi::Backup::new(&mut out, &src).map_err(sqlite_error(dest))?;
        let mut stats = CopyStats {
            steps: 0,
            restarts: 0,
        };
        let mut remaining: Option<i32> = None;
        let mut busy_since: Option<Instant> = None;
        loop {
            let step = backup.step(pages);
            stats.steps += 1;
            match step {
                ffi::Step::Done => break,
                ffi::Step::More => {
                    busy_since = None;
                    let now = backup.remaining();
                    if remaining.is_some_and(|r| now > r) {
                        stats.restarts += 1;
                    }
                    remaining = Some(now);
                    if !pause.is_zero() {
                        std::thread::sleep(pause);
                    }
                }
                ffi::Step::Busy => {
                    if busy_since.get_or_insert_with(Instant::now).elapsed() > BUSY_LIMIT {
                        return Err(BackupError::Sqlite {
                            path: source.to_owned(),
                            message: format!("still locked after {} s", BUSY_LIMIT.as_secs()),
                        });
                    }
                    std::thread::sleep(BUSY_PAUSE);
                }
                ffi::Step::Failed(e) => return Err(sqlite_error(dest)(e)),
            }
        }
        backup.finish().map_err(sqlite_error(dest))?;
        stats
    };
    src.execute("COMMIT").map_err(sqlite_error(source))?;
    drop(src);
    // The copied header says WAL, like the source; one file is a better backup.
    let mode = out
        .query_column("PRAGMA journal_mode = DELETE")
        .map_err(sqlite_error(dest))?;
    if mode != ["delete"] {
        return Err(BackupError::Sqlite {
            path: dest.to_owned(),
            message: format!("journal mode stays {mode:?}"),
        });
    }
    Ok(stats)
}

/// The restore proper (blocking). Returns whether the old content was kept in `before`.
fn restore_locked(from: &Path, database: &Path, before: &Path) -> Result<bool, BackupError> {
    let mut target =
        ffi::Connection::open(database, ffi::OPEN_READ_WRITE | ffi::OPEN_CREATE, 1_000)
            .map_err(sqlite_error(database))?;
    // Exclusive locking mode keeps every lock taken until the connection closes. Leaving WAL
    // mode needs the database to be open nowhere else: it fails with SQLITE_BUSY while a
    // server (or anything) has it open, and checkpoints the WAL into the file otherwise.
    let in_use = |e: ffi::Error| {
        if e.is_busy() {
            BackupError::InUse(database.to_owned())
        } else {
            sqlite_error(database)(e)
        }
    };
    target
        .execute("PRAGMA locking_mode = EXCLUSIVE")
        .map_err(in_use)?;
    let mode = target
        .query_column("PRAGMA journal_mode = DELETE")
        .map_err(in_use)?;
    if mode != ["delete"] {
        return Err(BackupError::InUse(database.to_owned()));
    }
    // Takes the exclusive lock (kept until close) even when there was no WAL to leave.
    target.execute("BEGIN EXCLUSIVE").map_err(in_use)?;
    target.execute("COMMIT").map_err(in_use)?;

    // A new (or empty) database has nothing worth keeping.
    let objects: Vec<String> = target
        .query_column("SELECT COUNT(*) FROM sqlite_schema")
        .map_err(sqlite_error(database))?;
    let has_content = objects.first().is_some_and(|n| n != "0");
    if has_content {
        let partial = suffixed(before, ".partial");
        remove_database_files(&partial);
        let kept = (|| {
            let mut keep =
                ffi::Connection::open(&partial, ffi::OPEN_READ_WRITE | ffi::OPEN_CREATE, 5_000)
                    .map_err(sqlite_error(&partial))?;
            ffi::copy_all(&mut keep, &target).map_err(sqlite_error(&partial))?;
            drop(keep);
            sync_file(&partial)?;
            std::fs::rename(&partial, before).map_err(io_error(before))?;
            sync_parent(before)
        })();
        if let Err(e) = kept {
            remove_database_files(&partial);
            return Err(e);
        }
    }

    let source =
        ffi::Connection::open(from, ffi::OPEN_READ_ONLY, 5_000).map_err(sqlite_error(from))?;
    // One write transaction on the target: on failure it keeps its old content.
    ffi::copy_all(&mut target, &source).map_err(sqlite_error(database))?;
    drop(source);
    let problems = target
        .query_column("PRAGMA integrity_check")
        .map_err(sqlite_error(database))?;
    if problems != ["ok"] {
        // Unreachable with a checked backup unless the disk fails: put the old content back.
        if has_content {
            let old = ffi::Connection::open(before, ffi::OPEN_READ_ONLY, 5_000)
                .map_err(sqlite_error(before))?;
            ffi::copy_all(&mut target, &old).map_err(sqlite_error(database))?;
        }
        return Err(BackupError::Damaged {
            path: database.to_owned(),
            detail: format!(
                "after copying: integrity check: {}; the old content is back",
                problems.join("; ")
            ),
        });
    }
    drop(target);
    sync_file(database)?;
    Ok(has_content)
}

/// Refuses `to` if it exists (unless `force`), and always if it is the database itself.
fn refuse_existing(database: &Path, to: &Path, force: bool) -> Result<(), BackupError> {
    if !to.exists() {
        return Ok(());
    }
    if same_file(database, to) {
        return Err(BackupError::SameFile(database.to_owned(), to.to_owned()));
    }
    if !force {
        return Err(BackupError::Exists(to.to_owned()));
    }
    // `--force` replaces a backup, never a device node such as `/dev/full`, a folder or a
    // pipe (the rename would put a database where the system expects something else).
    if !std::fs::symlink_metadata(to).is_ok_and(|m| m.file_type().is_file()) {
        return Err(BackupError::NotAFile(to.to_owned()));
    }
    Ok(())
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

fn parent(p: &Path) -> Option<&Path> {
    p.parent().filter(|d| !d.as_os_str().is_empty())
}

/// `path` with `suffix` appended to its file name.
fn suffixed(path: &Path, suffix: &str) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// The temporary file a backup to `to` is written to: hidden, next to `to`.
fn partial_path(to: &Path) -> PathBuf {
    let name = to
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "backup".into());
    let name = format!(".{name}.partial-{}", std::process::id());
    match parent(to) {
        Some(dir) => dir.join(name),
        None => PathBuf::from(name),
    }
}

/// Removes a database file and its journal, WAL and shared-memory files, if present.
fn remove_database_files(path: &Path) {
    for suffix in ["", "-journal", "-wal", "-shm"] {
        let _ = std::fs::remove_file(suffixed(path, suffix));
    }
}

fn sync_file(path: &Path) -> Result<(), BackupError> {
    std::fs::File::open(path)
        .and_then(|f| f.sync_all())
        .map_err(io_error(path))
}

/// Makes a rename in `path`'s folder durable (on Unix, where folders can be synced).
fn sync_parent(path: &Path) -> Result<(), BackupError> {
    #[cfg(unix)]
    {
        let dir = parent(path).unwrap_or(Path::new("."));
        std::fs::File::open(dir)
            .and_then(|f| f.sync_all())
            .map_err(io_error(dir))?;
    }
    #[cfg(not(unix))]
    let _ = path;
    Ok(())
}

/// The raw SQLite calls: owned connections and backups over the library sqlx links.
#[allow(unsafe_code)]
mod ffi {
    use std::ffi::{CStr, CString, c_char, c_int};
    use std::fmt;
    use std::marker::PhantomData;
    use std::mem::ManuallyDrop;
    use std::path::Path;
    use std::ptr::{self, NonNull};

    use libsqlite3_sys as sys;

    pub const OPEN_READ_ONLY: c_int = sys::SQLITE_OPEN_READONLY;
    pub const OPEN_READ_WRITE: c_int = sys::SQLITE_OPEN_READWRITE;
    pub const OPEN_CREATE: c_int = sys::SQLITE_OPEN_CREATE;

    /// An SQLite result code and its message.
    #[derive(Debug, Clone, PartialEq, Eq)]
    pub struct Error {
        pub code: c_int,
        pub message: String,
    }

    impl Error {
        fn from_code(code: c_int) -> Self {
            Self {
                code,
                message: errstr(code),
            }
        }

        fn misuse(message: &str) -> Self {
            Self {
                code: sys::SQLITE_MISUSE,
                message: message.to_owned(),
            }
        }

        /// `SQLITE_BUSY` or `SQLITE_LOCKED` (or one of their extended codes).
        pub fn is_busy(&self) -> bool {
            is_busy(self.code)
        }
    }

    impl fmt::Display for Error {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "{} (SQLite code {})", self.message, self.code)
        }
    }

    fn is_busy(code: c_int) -> bool {
        matches!(code & 0xff, sys::SQLITE_BUSY | sys::SQLITE_LOCKED)
    }

    /// SQLite's English text for a result code.
    fn errstr(code: c_int) -> String {
        // SAFETY: sqlite3_errstr accepts any code and returns null or a pointer to a static
        // NUL-terminated string.
        let p = unsafe { sys::sqlite3_errstr(code) };
        if p.is_null() {
            return format!("error {code}");
        }
        // SAFETY: non-null, NUL-terminated and static (above).
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }

    /// One database connection, closed on drop. Neither `Send` nor `Sync` (it holds a raw
    /// pointer): one thread uses it, which is what `SQLITE_OPEN_NOMUTEX` requires.
    pub struct Connection {
        db: NonNull<sys::sqlite3>,
    }

    impl Connection {
        pub fn open(path: &Path, flags: c_int, busy_timeout_ms: c_int) -> Result<Self, Error> {
            let path = path
                .to_str()
                .ok_or_else(|| Error::misuse("the path is not valid UTF-8"))?;
            let path = CString::new(path).map_err(|_| Error::misuse("a NUL byte in the path"))?;
            let mut db: *mut sys::sqlite3 = ptr::null_mut();
            // SAFETY: `path` is NUL-terminated and outlives the call; `db` is a valid place
            // for the handle; a null VFS name selects the default VFS. NOMUTEX: see the type.
            let rc = unsafe {
                sys::sqlite3_open_v2(
                    path.as_ptr(),
                    &mut db,
                    flags | sys::SQLITE_OPEN_NOMUTEX,
                    ptr::null(),
                )
            };
            // SQLite returns a handle even on most failures; it must be closed (by `Drop`).
            let Some(db) = NonNull::new(db) else {
                return Err(Error::from_code(rc));
            };
            let conn = Self { db };
            if rc != sys::SQLITE_OK {
                return Err(conn.error(rc));
            }
            // SAFETY: `conn.db` is an open handle used by this thread only.
            unsafe {
                sys::sqlite3_extended_result_codes(conn.db.as_ptr(), 1);
                sys::sqlite3_busy_timeout(conn.db.as_ptr(), busy_timeout_ms);
            }
            Ok(conn)
        }

        /// `code` with the connection's message for its last failed call.
        fn error(&self, code: c_int) -> Error {
            // SAFETY: the handle is open; sqlite3_errmsg returns a NUL-terminated string
            // owned by the connection, valid until its next call: copied at once.
            let message = unsafe { CStr::from_ptr(sys::sqlite3_errmsg(self.db.as_ptr())) }
                .to_string_lossy()
                .into_owned();
            Error { code, message }
        }

        /// The connection's last error (after a call that reports failure by a null result).
        fn last_error(&self) -> Error {
            // SAFETY: the handle is open.
            let code = unsafe { sys::sqlite3_extended_errcode(self.db.as_ptr()) };
            self.error(code)
        }

        /// Runs SQL statements, discarding any rows.
        pub fn execute(&self, sql: &str) -> Result<(), Error> {
            let sql = CString::new(sql).map_err(|_| Error::misuse("a NUL byte in the SQL"))?;
            // SAFETY: the handle is open; `sql` is NUL-terminated and outlives the call; with
            // no callback the callback argument may be null, and a null error-message
            // pointer asks for no allocated message (sqlite3_errmsg gives it instead).
            let rc = unsafe {
                sys::sqlite3_exec(
                    self.db.as_ptr(),
                    sql.as_ptr(),
                    None,
                    ptr::null_mut(),
                    ptr::null_mut(),
                )
            };
            if rc == sys::SQLITE_OK {
                Ok(())
            } else {
                Err(self.error(rc))
            }
        }

        /// The first column of every row of one statement, as text (NULL as "").
        pub fn query_column(&self, sql: &str) -> Result<Vec<String>, Error> {
            let sql = CString::new(sql).map_err(|_| Error::misuse("a NUL byte in the SQL"))?;
            let mut stmt: *mut sys::sqlite3_stmt = ptr::null_mut();
            // SAFETY: the handle is open; `sql` is NUL-terminated (length -1: up to the NUL)
            // and outlives the call; `stmt` is a valid place; the tail is not wanted.
            let rc = unsafe {
                sys::sqlite3_prepare_v2(
                    self.db.as_ptr(),
                    sql.as_ptr(),
                    -1,
                    &mut stmt,
                    ptr::null_mut(),
                )
            };
            if rc != sys::SQLITE_OK {
                return Err(self.error(rc));
            }
            // Null for SQL without a statement (only whitespace or comments).
            let Some(stmt) = NonNull::new(stmt) else {
                return Ok(Vec::new());
            };
            // SAFETY: `stmt` is a prepared statement of this connection.
            let columns = unsafe { sys::sqlite3_column_count(stmt.as_ptr()) };
            let mut rows = Vec::new();
            let result = loop {
                // SAFETY: `stmt` is a live prepared statement of this connection.
                match unsafe { sys::sqlite3_step(stmt.as_ptr()) } {
                    sys::SQLITE_ROW if columns > 0 => {
                        // SAFETY: the statement is on a row and column 0 exists (checked).
                        let text = unsafe { sys::sqlite3_column_text(stmt.as_ptr(), 0) };
                        rows.push(if text.is_null() {
                            String::new()
                        } else {
                            // SAFETY: sqlite3_column_text returns a NUL-terminated string
                            // valid until the next step or finalize: copied at once.
                            unsafe { CStr::from_ptr(text.cast::<c_char>()) }
                                .to_string_lossy()
                                .into_owned()
                        });
                    }
                    sys::SQLITE_ROW => {}
                    sys::SQLITE_DONE => break Ok(rows),
                    rc => break Err(self.error(rc)),
                }
            };
            // SAFETY: finalized exactly once, never used after.
            unsafe { sys::sqlite3_finalize(stmt.as_ptr()) };
            result
        }
    }

    impl Drop for Connection {
        fn drop(&mut self) {
            // SAFETY: the handle is open and never used after this. sqlite3_close needs no
            // statement or backup left on it: every statement is finalized where it was
            // prepared, and a `Backup` borrows its connections, so it is finished first.
            unsafe { sys::sqlite3_close(self.db.as_ptr()) };
        }
    }

    /// One backup step's outcome.
    #[derive(Debug)]
    pub enum Step {
        /// Pages remain.
        More,
        Done,
        /// The source or the destination was locked: try again later.
        Busy,
        Failed(Error),
    }

    /// A running `sqlite3_backup` from `source` into `dest`'s main database. It borrows both
    /// connections (so neither closes first) and `dest` exclusively (SQLite requires that
    /// the destination is not used while the backup runs); finished on drop.
    pub struct Backup<'a> {
        backup: NonNull<sys::sqlite3_backup>,
        dest: &'a Connection,
        _source: PhantomData<&'a Connection>,
    }

    impl<'a> Backup<'a> {
        pub fn new(dest: &'a mut Connection, source: &'a Connection) -> Result<Self, Error> {
            let dest: &'a Connection = dest;
            // SAFETY: both handles are open and outlive the backup ('a); they are distinct
            // (one is borrowed mutably); "main" is a NUL-terminated static name.
            let backup = unsafe {
                sys::sqlite3_backup_init(
                    dest.db.as_ptr(),
                    c"main".as_ptr(),
                    source.db.as_ptr(),
                    c"main".as_ptr(),
                )
            };
            match NonNull::new(backup) {
                Some(backup) => Ok(Self {
                    backup,
                    dest,
                    _source: PhantomData,
                }),
                // On failure the error is left on the destination connection.
                None => Err(dest.last_error()),
            }
        }

        /// Copies up to `pages` pages (negative: all that remain).
        pub fn step(&self, pages: c_int) -> Step {
            // SAFETY: the backup is live (not finished) and its connections are open.
            match unsafe { sys::sqlite3_backup_step(self.backup.as_ptr(), pages) } {
                sys::SQLITE_OK => Step::More,
                sys::SQLITE_DONE => Step::Done,
                rc if is_busy(rc) => Step::Busy,
                rc => Step::Failed(Error::from_code(rc)),
            }
        }

        /// Pages still to copy after the last step.
        pub fn remaining(&self) -> i32 {
            // SAFETY: the backup is live.
            unsafe { sys::sqlite3_backup_remaining(self.backup.as_ptr()) }
        }

        /// Ends the backup; its error, if any step failed.
        pub fn finish(self) -> Result<(), Error> {
            let this = ManuallyDrop::new(self);
            // SAFETY: the backup is live and, `Drop` being skipped, finished exactly once.
            let rc = unsafe { sys::sqlite3_backup_finish(this.backup.as_ptr()) };
            if rc == sys::SQLITE_OK {
                Ok(())
            } else {
                Err(this.dest.error(rc))
            }
        }
    }

    impl Drop for Backup<'_> {
        fn drop(&mut self) {
            // SAFETY: the backup is live and finished exactly once (here; `finish` skips it).
            unsafe { sys::sqlite3_backup_finish(self.backup.as_ptr()) };
        }
    }

    /// Copies the whole of `source` into `dest` in one step: one write transaction on
    /// `dest`, rolled back if it fails.
    pub fn copy_all(dest: &mut Connection, source: &Connection) -> Result<(), Error> {
        let backup = Backup::new(dest, source)?;
        let deadline = std::time::Instant::now() + super::BUSY_LIMIT;
        loop {
            match backup.step(-1) {
                Step::Done => break,
                Step::More => {}
                Step::Busy if std::time::Instant::now() < deadline => {
                    std::thread::sleep(super::BUSY_PAUSE)
                }
                Step::Busy => return Err(Error::from_code(sys::SQLITE_BUSY)),
                Step::Failed(e) => return Err(e),
            }
        }
        backup.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_replaces_a_file_but_never_a_device_or_a_folder() {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("exoarm.db");
        std::fs::write(&db, b"x").unwrap();
        let old = dir.path().join("old.db");
        std::fs::write(&old, b"y").unwrap();
        assert!(matches!(
            refuse_existing(&db, &old, false),
            Err(BackupError::Exists(_))
        ));
        assert!(refuse_existing(&db, &old, true).is_ok());
        for target in [Path::new("/dev/full"), Path::new("/dev/null"), dir.path()] {
            assert!(
                matches!(
                    refuse_existing(&db, target, true),
                    Err(BackupError::NotAFile(_))
                ),
                "{}",
                target.display()
            );
        }
    }

    fn ours() -> Vec<AppliedMigration> {
        crate::db::MIGRATOR
            .iter()
            .filter(|m| !m.migration_type.is_down_migration())
            .map(|m| AppliedMigration {
                version: m.version,
                description: m.description.to_string(),
                checksum: m.checksum.to_vec(),
                success: true,
            })
            .collect()
    }

    fn check(applied: &[AppliedMigration]) -> Result<(), String> {
        check_migrations(Path::new("b.db"), applied).map_err(|e| e.to_string())
    }

    #[test]
    fn a_prefix_of_this_binarys_migrations_is_accepted() {
        let all = ours();
        assert!(all.len() >= 2);
        check(&all).unwrap();
        check(&all[..1]).unwrap();
    }

    #[test]
    fn unknown_changed_failed_or_no_migrations_are_refused() {
        let mut newer = ours();
        newer.push(AppliedMigration {
            version: 9_999,
            description: "from the future".into(),
            checksum: vec![1],
            success: true,
        });
        assert!(check(&newer).unwrap_err().contains("does not know"));
        let mut changed = ours();
        changed[0].checksum[0] ^= 1;
        assert!(check(&changed).unwrap_err().contains("differs"));
        let mut failed = ours();
        failed.last_mut().unwrap().success = false;
        assert!(check(&failed).unwrap_err().contains("did not complete"));
        let gap: Vec<AppliedMigration> = ours().into_iter().skip(1).collect();
        assert!(check(&gap).unwrap_err().contains("is not this exoarm's"));
        assert!(check(&[]).unwrap_err().contains("no schema migration"));
    }

    #[test]
    fn partial_and_kept_files_sit_next_to_their_targets() {
        let p = partial_path(Path::new("/b/clinic.db"));
        assert_eq!(p.parent(), Some(Path::new("/b")));
        assert!(
            p.file_name()
                .unwrap()
                .to_str()
                .unwrap()
                .starts_with(".clinic.db.partial-")
        );
        assert_eq!(
            suffixed(Path::new("x/exo.db"), ".before-restore"),
            Path::new("x/exo.db.before-restore")
        );
    }
}
