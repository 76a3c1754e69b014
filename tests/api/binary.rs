//! The real `exoarm` binary, for tests that run it as a child process (`crash`, `backup`).
//!
//! Cargo gives a test no `CARGO_BIN_EXE_*` of another package's binary, so it is found next
//! to this test executable (`target/<profile>/deps/api-…` → `target/<profile>/exoarm`),
//! after one `cargo build -p exoarm-server --bin exoarm --locked` per test process: quick
//! when the binary is up to date, and it keeps a stale one (the tests build only the
//! library) from being tested. `EXOARM_BIN` names a binary to use instead. [`Server`] runs
//! `exoarm serve` as a child process.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use anyhow::{Context, bail, ensure};
use tokio::io::{AsyncBufReadExt, BufReader};

/// The path of an up-to-date `exoarm` binary (built on first use).
pub fn exoarm() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(find_or_build)
}

fn find_or_build() -> PathBuf {
    if let Some(bin) = std::env::var_os("EXOARM_BIN") {
        return PathBuf::from(bin);
    }
    let exe = std::env::current_exe().expect("the test executable's path");
    let mut profile_dir = exe.parent().expect("the test executable's folder");
    if profile_dir.file_name().is_some_and(|n| n == "deps") {
        profile_dir = profile_dir.parent().expect("target/<profile>");
    }
    let bin = profile_dir.join(format!("exoarm{}", std::env::consts::EXE_SUFFIX));
    let target_dir = profile_dir.parent().expect("the target folder");
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace folder");
    let mut cargo = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    cargo
        .current_dir(workspace)
        .args([
            "build",
            "-p",
            "exoarm-server",
            "--bin",
            "exoarm",
            "--locked",
        ])
        .arg("--target-dir")
        .arg(target_dir);
    match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") | None => {}
        Some("release") => {
            cargo.arg("--release");
        }
        Some(profile) => {
            cargo.args(["--profile", profile]);
        }
    }
    match cargo.status() {
        Ok(status) if status.success() => {}
        Ok(status) => panic!("`cargo build -p exoarm-server --bin exoarm` failed: {status}"),
        // No cargo here (the test binary run by hand): an existing binary must do.
        Err(e) if bin.exists() => {
            eprintln!(
                "cannot run cargo ({e}); testing the existing {}",
                bin.display()
            );
        }
        Err(e) => panic!("cannot run cargo to build {}: {e}", bin.display()),
    }
    assert!(bin.is_file(), "{} was not built", bin.display());
    bin
}

/// A running `exoarm serve` child process.
pub struct Server {
    child: tokio::process::Child,
    /// `http://127.0.0.1:PORT`, as the server printed it.
    pub base: String,
    /// When the process was spawned.
    pub started: Instant,
    /// What it printed on standard output before listening.
    pub printed: Vec<String>,
}

impl Server {
    /// `exoarm serve` on `database` (port 0, one AssistOn-Arm), its log appended to `log`;
    /// returns once it listens.
    pub async fn start(database: &Path, log: &Path) -> anyhow::Result<Self> {
        Self::start_with(database, log, &["--bind", "127.0.0.1:0"]).await
    }

    /// As [`Self::start`], with `args` (which must include `--bind`) instead of the loopback
    /// bind.
    pub async fn start_with(database: &Path, log: &Path, args: &[&str]) -> anyhow::Result<Self> {
        let started = Instant::now();
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)?;
        let mut child = tokio::process::Command::new(exoarm())
            .arg("serve")
            .args(args)
            .args(["--sim-devices", "assiston_arm=1"])
            .arg("--database")
            .arg(database)
            .env("RUST_LOG", "warn")
            .env_remove("EXOARM_DATABASE")
            .env_remove("EXOARM_BIND")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(log)
            .kill_on_drop(true)
            .spawn()
            .context("spawning exoarm serve")?;
        let mut lines = BufReader::new(child.stdout.take().expect("piped stdout")).lines();
        let mut printed = Vec::new();
        let address = tokio::time::timeout(Duration::from_secs(30), async {
            while let Some(line) = lines.next_line().await? {
                if let Some(address) = line.strip_prefix("listening on ") {
                    return Ok(address.to_owned());
                }
                printed.push(line);
            }
            bail!("exoarm serve exited before listening")
        })
        .await
        .context("exoarm serve did not listen within 30 s")??;
        // Keep reading so that the server never blocks on a full pipe.
        tokio::spawn(async move { while let Ok(Some(_)) = lines.next_line().await {} });
        Ok(Self {
            child,
            base: address,
            started,
            printed,
        })
    }

    /// SIGKILL (what `Child::kill` sends on Unix), and reap it.
    pub async fn kill(mut self) -> anyhow::Result<()> {
        self.child.kill().await?;
        Ok(())
    }

    /// SIGTERM: the graceful shutdown (devices to rest, telemetry drained, database closed).
    pub async fn terminate(mut self) -> anyhow::Result<()> {
        let pid = self.child.id().context("the server is running")?;
        let status = std::process::Command::new("kill")
            .args(["-TERM", &pid.to_string()])
            .status()?;
        ensure!(status.success(), "kill -TERM {pid}: {status}");
        let exit = tokio::time::timeout(Duration::from_secs(20), self.child.wait())
            .await
            .context("exoarm serve did not stop within 20 s of SIGTERM")??;
        ensure!(exit.success(), "exoarm serve exited with {exit}");
        Ok(())
    }
}
