//! `exoarm backup` / `exoarm restore`: a backup taken while the server runs and an exercise
//! records is one consistent snapshot, restores into a working server, and the refusals
//! (existing file, damaged backup, database in use) change nothing.

use std::path::{Path, PathBuf};
use std::time::Duration;

use exoarm_server::backup::{BackupError, BackupOptions, RestoreOptions, backup, restore};
use reqwest::StatusCode;
use sqlx::ConnectOptions;
use sqlx::sqlite::SqliteConnectOptions;

use crate::binary::{self, Server};
use crate::exercises::circle;
use crate::helpers::{Client, body, spawn_app_with};

/// The main database file behind a pool.
async fn database_file(pool: &sqlx::SqlitePool) -> PathBuf {
    let file: String =
        sqlx::query_scalar("SELECT file FROM pragma_database_list WHERE name = 'main'")
            .fetch_one(pool)
            .await
            .unwrap();
    PathBuf::from(file)
}

async fn live_samples(pool: &sqlx::SqlitePool, exercise_id: &str) -> i64 {
    exoarm_server::db::telemetry::sample_count(pool, exercise_id)
        .await
        .unwrap()
}

/// The telemetry CSV of an exercise, rendered from the chunks in a database file.
async fn csv_in_file(file: &Path, exercise_id: &str) -> String {
    use exoarm_server::telemetry::csv::{ChannelLayout, render};
    let mut conn = SqliteConnectOptions::new()
        .filename(file)
        .read_only(true)
        .connect()
        .await
        .unwrap();
    let channels: String = sqlx::query_scalar("SELECT channels FROM exercises WHERE id = ?")
        .bind(exercise_id.to_owned())
        .fetch_one(&mut conn)
        .await
        .unwrap();
    let layout: ChannelLayout = serde_json::from_str(&channels).unwrap();
    let chunks: Vec<Vec<u8>> = sqlx::query_scalar(
        "SELECT data FROM telemetry_chunks WHERE exercise_id = ? ORDER BY chunk_seq",
    )
    .bind(exercise_id.to_owned())
    .fetch_all(&mut conn)
    .await
    .unwrap();
    sqlx::Connection::close(conn).await.unwrap();
    render(&layout, chunks.iter().map(Vec::as_slice)).unwrap()
}

/// Runs the `exoarm` binary; (success, stdout, stderr).
fn run_exoarm(args: &[&std::ffi::OsStr]) -> (bool, String, String) {
    let out = std::process::Command::new(binary::exoarm())
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .env_remove("EXOARM_DATABASE")
        .output()
        .expect("exoarm runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Tramples the b-tree page headers of pages 2.. (what a torn or bit-rotten copy looks like).
fn corrupt(from: &Path, to: &Path) {
    let mut bytes = std::fs::read(from).unwrap();
    let page = 4096;
    for p in 1..(bytes.len() / page).min(12) {
        bytes[p * page..p * page + 8].fill(0xa5);
    }
    std::fs::write(to, bytes).unwrap();
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[tokio::test]
async fn a_backup_taken_while_an_exercise_records_restores_into_a_working_server() {
    let mut app = spawn_app_with("assiston_arm=1").await;
    let client = app.therapist().await;
    let (session, _) = client.new_session().await;
    let patient_id = client.session(&session).await["patient_id"]
        .as_str()
        .unwrap()
        .to_owned();
    let patient = body(client.get(&format!("/api/v1/patients/{patient_id}")).await).await;
    let r = client.start_exercise(&session, &circle(0.01, 6.0)).await;
    assert_eq!(r.status(), StatusCode::CREATED);
    let eid = body(r).await["id"].as_str().unwrap().to_owned();
    // Until the first chunk (a second of samples) is stored.
    let waited = std::time::Instant::now();
    while live_samples(&app.pool, &eid).await == 0 && waited.elapsed() < Duration::from_secs(5) {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }

    // The backup, while the exercise records: a few pages a step with pauses, longer in all
    // than a chunk, so the recorder commits chunks between the steps.
    let live = database_file(&app.pool).await;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("clinic-backup.db");
    let samples_before = live_samples(&app.pool, &eid).await;
    let options = BackupOptions {
        pages_per_step: 2,
        pause_between_steps: Duration::from_millis(100),
        ..BackupOptions::default()
    };
    let report = backup(&live, &file, &options).await.expect("the backup");
    let samples_after = live_samples(&app.pool, &eid).await;
    println!("{report}");
    println!("live samples: {samples_before} before the backup, {samples_after} after");
    let contents = &report.contents;
    assert!(report.steps > 1, "{report}");
    assert_eq!(report.restarts, 0, "one snapshot throughout: {report}");
    // The snapshot is taken when the backup starts; the recorder went on committing while
    // it ran (and the copy did not start over).
    let backed_up = contents.telemetry_samples as i64;
    assert!(samples_before <= backed_up, "{report}");
    assert!(
        samples_after > backed_up,
        "the recorder committed while the backup ran: {report}"
    );
    assert_eq!(
        (contents.patients, contents.sessions, contents.exercises),
        (1, 1, 1)
    );
    assert_eq!(contents.bytes(), std::fs::metadata(&file).unwrap().len());
    assert_eq!(
        client.session(&session).await["exercises"][0]["state"],
        "running"
    );
    assert_eq!(files_in(dir.path()), ["clinic-backup.db"]);

    // An existing file is refused and left as it is.
    let before = std::fs::read(&file).unwrap();
    let e = backup(&live, &file, &BackupOptions::default())
        .await
        .unwrap_err();
    assert!(matches!(&e, BackupError::Exists(p) if *p == file), "{e}");
    assert_eq!(std::fs::read(&file).unwrap(), before);
    assert_eq!(files_in(dir.path()), ["clinic-backup.db"]);

    // The exercise ends as usual on the live server; the backup holds the start of it.
    client
        .wait_exercise_ended(&session, &eid, Duration::from_secs(15))
        .await;
    let full_csv = client
        .telemetry_csv(&session, &eid)
        .await
        .text()
        .await
        .unwrap();
    app.stop().await;
    let backed_up_csv = csv_in_file(&file, &eid).await;
    assert_eq!(
        backed_up_csv.lines().count() as u64 - 1,
        contents.telemetry_samples
    );
    assert!(
        full_csv.starts_with(&backed_up_csv) && full_csv.len() > backed_up_csv.len(),
        "the backup holds a prefix of the exercise's telemetry"
    );

    // Restore into a fresh path and serve it.
    let restored = dir.path().join("restored").join("exoarm.db");
    let restore_report = restore(&file, &restored, &RestoreOptions::default())
        .await
        .expect("the restore");
    println!("{restore_report}");
    assert_eq!(&restore_report.contents, contents);
    assert!(restore_report.before_restore.is_none());
    let log = dir.path().join("server.log");
    let server = Server::start(&restored, &log)
        .await
        .expect("exoarm serve starts on the restored database");
    // Server-side login sessions are data too: the cookie still works.
    let client = Client {
        base: server.base.clone(),
        settled: None,
        ..client
    };
    let p = body(client.get(&format!("/api/v1/patients/{patient_id}")).await).await;
    for key in ["id", "display_name", "affected_side"] {
        assert_eq!(p[key], patient[key], "{key}");
    }
    let s = client.session(&session).await;
    assert_eq!(s["patient_id"], patient_id.as_str());
    assert_eq!(s["state"], "interrupted", "open when backed up: {s}");
    assert_eq!(s["exercises"][0]["id"], eid.as_str());
    assert_eq!(s["exercises"][0]["state"], "interrupted", "{s}");
    let r = client.telemetry_csv(&session, &eid).await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(r.text().await.unwrap(), backed_up_csv);

    // The binary: a backup of the running server's database, then the refusals.
    let file2 = dir.path().join("second.db");
    let (ok, out, err) = run_exoarm(&[
        "backup".as_ref(),
        "--database".as_ref(),
        restored.as_os_str(),
        "--to".as_ref(),
        file2.as_os_str(),
    ]);
    assert!(ok, "{err}");
    println!("{out}");
    assert!(
        out.contains("integrity ok") && out.contains("1 sessions"),
        "{out}"
    );
    let second = std::fs::read(&file2).unwrap();
    let (ok, _, err) = run_exoarm(&[
        "backup".as_ref(),
        "--database".as_ref(),
        restored.as_os_str(),
        "--to".as_ref(),
        file2.as_os_str(),
    ]);
    assert!(!ok && err.contains("already exists"), "{err}");
    assert_eq!(std::fs::read(&file2).unwrap(), second);
    let restore_args = [
        "restore".as_ref(),
        "--from".as_ref(),
        file2.as_os_str(),
        "--database".as_ref(),
        restored.as_os_str(),
    ];
    let (ok, _, err) = run_exoarm(&restore_args);
    assert!(!ok && err.contains("in use"), "{err}");
    let e = restore(&file, &restored, &RestoreOptions::default())
        .await
        .unwrap_err();
    assert!(matches!(&e, BackupError::InUse(_)), "{e}");
    server.terminate().await.expect("a graceful stop");

    // A damaged backup is refused, naming the problem; the database is not touched.
    let kept = PathBuf::from(format!("{}.before-restore", restored.display()));
    let database_before = std::fs::read(&restored).unwrap();
    let damaged = dir.path().join("damaged.db");
    corrupt(&file, &damaged);
    let e = restore(&damaged, &restored, &RestoreOptions::default())
        .await
        .unwrap_err();
    println!("{e}");
    assert!(
        matches!(&e, BackupError::Damaged { path, detail } if *path == damaged && !detail.is_empty()),
        "{e}"
    );
    let not_a_database = dir.path().join("notes.txt");
    std::fs::write(
        &not_a_database,
        "these are not the pages you are looking for\n".repeat(200),
    )
    .unwrap();
    let e = restore(&not_a_database, &restored, &RestoreOptions::default())
        .await
        .unwrap_err();
    println!("{e}");
    assert!(
        matches!(&e, BackupError::Damaged { detail, .. } if detail.contains("not a database")),
        "{e}"
    );
    assert_eq!(std::fs::read(&restored).unwrap(), database_before);
    assert!(!kept.exists());

    // The binary restores (the server stopped), keeping the old content.
    let (ok, out, err) = run_exoarm(&restore_args);
    assert!(ok, "{err}");
    println!("{out}");
    assert!(
        out.contains("restored") && out.contains("before-restore"),
        "{out}"
    );
    let counts = |c: &exoarm_server::backup::Contents| {
        (
            c.patients,
            c.sessions,
            c.exercises,
            c.telemetry_chunks,
            c.telemetry_samples,
        )
    };
    assert_eq!(
        counts(&exoarm_server::backup::inspect(&kept).await.unwrap()),
        counts(&restore_report.contents),
        "the kept copy is the database as it was"
    );
    // A second restore would overwrite that copy: refused without --force.
    let e = restore(&file, &restored, &RestoreOptions::default())
        .await
        .unwrap_err();
    assert!(matches!(&e, BackupError::Exists(p) if *p == kept), "{e}");
}
