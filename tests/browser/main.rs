//! Browser tests of the dashboard: the real server on a random port with a fresh database
//! (`spawn_app` of the API tests), then `node tests/browser/run.mjs` drives headless Chromium
//! through it (playwright-core). The script's output is printed; it must exit 0.
//!
//! Needs `node`, `/usr/bin/chromium` (or `EXOARM_CHROMIUM`) and `npm ci` in `tests/browser`
//! (`.ci/run` installs all three). Without them the test fails when `CI` is set and is skipped,
//! loudly, otherwise. Screenshots land in `target/browser-screenshots/`.
//!
//! The script asks for the server to be stopped (`@@exoarm:stop-server` on its stdout, answered
//! with `stopped` on its stdin) to check that the page shows the lost connection.

#[allow(dead_code)]
#[path = "../api/helpers.rs"]
mod helpers;

use exoarm_tests::{repo_root, target_dir};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use exoarm_server::domain::Role;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};

const STOP_SERVER: &str = "@@exoarm:stop-server";
/// The whole browser run (it takes about a minute).
const RUN_TIMEOUT: Duration = Duration::from_secs(300);

/// Runs `npm ci` in `browser_dir` when its packages are missing and npm is there, so the
/// README's one test command also runs the browser tests on a fresh machine.
fn install_node_packages(browser_dir: &Path) {
    if browser_dir.join("node_modules/playwright-core").is_dir() {
        return;
    }
    let status = std::process::Command::new("npm")
        .args(["ci", "--no-audit", "--no-fund"])
        .current_dir(browser_dir)
        .status();
    if !status.is_ok_and(|s| s.success()) {
        eprintln!("`npm ci` in {} did not succeed", browser_dir.display());
    }
}

/// What is missing to run the browser tests, if anything.
fn missing_prerequisites(browser_dir: &Path) -> Vec<String> {
    let mut missing = Vec::new();
    let node = std::process::Command::new("node").arg("--version").output();
    if !node.is_ok_and(|o| o.status.success()) {
        missing.push("`node` (Debian packages nodejs and npm)".to_owned());
    }
    let chromium = std::env::var_os("EXOARM_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    if !chromium.exists() {
        missing.push(format!("{} (Debian package chromium)", chromium.display()));
    }
    if !browser_dir.join("node_modules/playwright-core").is_dir() {
        missing.push(format!(
            "{}/node_modules (run `npm ci` there)",
            browser_dir.display()
        ));
    }
    missing
}

/// The server embeds `web/` at compile time (include_dir does not track the files), so after an
/// edit of `web/` a build may serve the old copy: the test would check the wrong page.
async fn assert_served_assets_match(app: &helpers::TestApp, web: &Path) {
    fn files(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).expect("web/ is readable") {
            let path = entry.expect("a directory entry").path();
            if path.is_dir() {
                files(&path, out);
            } else {
                out.push(path);
            }
        }
    }
    let mut all = Vec::new();
    files(web, &mut all);
    let http = reqwest::Client::new();
    let mut stale = Vec::new();
    for path in all {
        let rel = path
            .strip_prefix(web)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let served = http
            .get(format!("{}/{rel}", app.address))
            .send()
            .await
            .expect("request sent")
            .bytes()
            .await
            .expect("a body");
        if served.as_ref() != std::fs::read(&path).expect("a web file").as_slice() {
            stale.push(rel);
        }
    }
    assert!(
        stale.is_empty(),
        "the server binary embeds an outdated copy of web/ ({}): include_dir does not notice \
         edits of web/, so run `touch server/src/web_assets.rs` and test again",
        stale.join(", ")
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_dashboard_works_in_headless_chromium() {
    let root = repo_root();
    let browser_dir = root.join("tests/browser");
    install_node_packages(&browser_dir);
    let missing = missing_prerequisites(&browser_dir);
    if !missing.is_empty() {
        let msg = format!(
            "browser tests need: {}. `.ci/run` installs them.",
            missing.join("; ")
        );
        if std::env::var_os("CI").is_some_and(|v| !v.is_empty()) {
            panic!("{msg}");
        }
        // Straight to stderr: the test harness captures `eprintln!` of a passing test.
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "\n!!!!!!!! SKIPPED the browser tests: {msg} !!!!!!!!\n"
        );
        return;
    }

    let mut app = helpers::spawn_app().await;
    assert_served_assets_match(&app, &root.join("web")).await;
    app.create_user("therapist", Role::Therapist).await;
    app.create_user("clinician", Role::Clinician).await;

    let shots = target_dir().join("browser-screenshots");
    let _ = std::fs::remove_dir_all(&shots);
    std::fs::create_dir_all(&shots).expect("the screenshot folder");

    let mut child = tokio::process::Command::new("node")
        .arg(browser_dir.join("run.mjs"))
        .arg("--base-url")
        .arg(&app.address)
        .current_dir(&browser_dir)
        .env("EXOARM_HARNESS", "1")
        .env("EXOARM_THERAPIST_USER", "therapist")
        .env("EXOARM_THERAPIST_PASSWORD", helpers::PASSWORD)
        .env("EXOARM_CLINICIAN_USER", "clinician")
        .env("EXOARM_CLINICIAN_PASSWORD", helpers::PASSWORD)
        .env("EXOARM_SCREENSHOT_DIR", &shots)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .kill_on_drop(true)
        .spawn()
        .expect("node starts");
    let mut stdin = child.stdin.take().expect("the script's stdin");
    let mut lines = BufReader::new(child.stdout.take().expect("the script's stdout")).lines();

    let run = async {
        let mut server_stopped = false;
        while let Some(line) = lines.next_line().await.expect("the script's output") {
            println!("{line}");
            if line.trim() == STOP_SERVER {
                app.stop().await;
                server_stopped = true;
                stdin
                    .write_all(b"stopped\n")
                    .await
                    .expect("the script reads its stdin");
                stdin.flush().await.expect("flushed");
            }
        }
        let status = child.wait().await.expect("node ran");
        (status, server_stopped)
    };
    let (status, server_stopped) = tokio::time::timeout(RUN_TIMEOUT, run)
        .await
        .unwrap_or_else(|_| panic!("the browser tests did not finish within {RUN_TIMEOUT:?}"));
    if !server_stopped {
        app.stop().await;
    }
    println!("screenshots: {}", shots.display());
    assert!(
        status.success(),
        "the browser tests failed ({status}): see their output above"
    );
}
