//! The `exoarm` command: `serve` (the default), `user add`, `demo seed`, `characterize`,
//! `backup`, `restore`.

use std::io::Read;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use exoarm_server::configuration::{Settings, SimDevicesSpec, SimPatient, TlsMode};
use exoarm_server::domain::{Password, Role, Username};
use exoarm_server::{Application, db};

#[derive(Debug, Parser)]
#[command(
    name = "exoarm",
    version,
    about = "Therapy-session server for upper-limb rehabilitation exoskeletons"
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// `exoarm` alone serves, with the same options as `exoarm serve`.
    #[command(flatten)]
    serve: ServeArgs,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Serve the API, the dashboard and the device loops (the default).
    Serve(ServeArgs),
    /// Manage user accounts.
    User {
        #[command(subcommand)]
        command: UserCmd,
    },
    /// Demo data: users, patients and weeks of simulated therapy sessions.
    Demo {
        #[command(subcommand)]
        command: DemoCmd,
    },
    /// Run a digital-twin characterization experiment and print its JSON result, or `all`:
    /// write the HTML report to `--out` and print the table.
    Characterize {
        /// Experiment name, or `all`.
        #[arg(value_name = "EXPERIMENT|all", value_parser = experiment_names())]
        experiment: String,
        /// Where `all` writes the HTML report.
        #[arg(long, default_value = "characterization.html")]
        out: PathBuf,
        /// Parameters as a JSON object (missing keys take the thesis's values); with `all`,
        /// every experiment reads its own keys.
        #[arg(long, value_name = "JSON")]
        params: Option<String>,
    },
    /// Copy the database to FILE, also while the server runs (SQLite's online backup: one
    /// consistent snapshot), then check the copy and print what it holds.
    Backup {
        #[arg(long, env = "EXOARM_DATABASE", default_value = Settings::DEFAULT_DATABASE)]
        database: PathBuf,
        /// The backup file to write (refused if it exists, unless --force).
        #[arg(long, value_name = "FILE")]
        to: PathBuf,
        /// Replace FILE if it exists.
        #[arg(long)]
        force: bool,
    },
    /// Run load scenarios against a real server in process; print a JSON summary and a table.
    ///
    /// The JSON goes to stdout (or --json PATH) and the table to stderr (or stdout with
    /// --json). Scenarios: `devices` (N devices at
    /// 1 kHz, WebSocket clients, recording), `fanout` (M WebSocket clients on one device),
    /// `recording` (SQLite telemetry throughput and size), `api` (concurrent REST reads),
    /// `simulate` (headless speed-up), `attacks` (issue 21's red team: slow connections, a
    /// login flood, a simulation flood, a full disk), or `all`. Defaults reproduce BENCHMARKS.md's targets
    /// (`devices`: 10 minutes); --quick runs each in seconds (the CI smoke test).
    Bench {
        #[arg(value_name = "SCENARIO|all", default_value = "all",
              value_parser = ["devices", "fanout", "fan-out", "recording", "api", "simulate", "attacks", "all"])]
        scenario: String,
        /// Simulated devices (`devices`: 16, `recording`: 16).
        #[arg(long)]
        devices: Option<usize>,
        /// WebSocket clients (`devices`: 64, `fanout`: 100) or HTTP clients (`api`: 32).
        #[arg(long)]
        clients: Option<usize>,
        /// Measurement window of each scenario, s (`devices`: 600, `fanout`: 60,
        /// `recording`: 60 live + 60 replay, `api`: 30).
        #[arg(long)]
        seconds: Option<f64>,
        /// Seconds, not minutes: a few devices and clients, 2 s windows.
        #[arg(long)]
        quick: bool,
        /// Write the JSON summary here (the table then goes to stdout).
        #[arg(long, value_name = "PATH")]
        json: Option<PathBuf>,
        /// Use this database (kept) instead of a fresh temporary one per scenario.
        #[arg(long, value_name = "PATH")]
        database: Option<PathBuf>,
        /// Offered rate of the `recording` scenario's synthetic replay (default 100000).
        #[arg(long, value_name = "SAMPLES_PER_S")]
        replay_rate: Option<f64>,
        /// Loop threads on SCHED_FIFO at this priority, as `serve --rt-priority`.
        #[arg(long, value_name = "1-99", value_parser = clap::value_parser!(u8).range(1..=99))]
        rt_priority: Option<u8>,
        /// Pin device loop n to core n mod cores, as `serve --pin-cores`.
        #[arg(long)]
        pin_cores: bool,
    },
    /// Put a backup back as the database. The server must be stopped; the backup is checked
    /// first, and the database's current content is kept as `DATABASE.before-restore`.
    Restore {
        /// The backup file (written by `exoarm backup`).
        #[arg(long, value_name = "FILE")]
        from: PathBuf,
        #[arg(long, env = "EXOARM_DATABASE")]
        database: PathBuf,
        /// Replace an existing `DATABASE.before-restore`.
        #[arg(long)]
        force: bool,
    },
}

#[derive(Debug, Args)]
struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "EXOARM_BIND", default_value = Settings::DEFAULT_BIND)]
    bind: SocketAddr,
    /// SQLite database file (created and migrated if missing).
    #[arg(long, env = "EXOARM_DATABASE", default_value = Settings::DEFAULT_DATABASE)]
    database: PathBuf,
    /// Simulated devices: `assiston_arm=N,overconstrained_5dof=M`.
    #[arg(long, default_value = "assiston_arm=1,overconstrained_5dof=1")]
    sim_devices: SimDevicesSpec,
    /// Simulated patient strapped into every simulated device: a preset (`healthy`,
    /// `mild_hemiparesis`, `severe_hemiparesis`, `spastic`) or `none` for empty devices.
    #[arg(long, env = "EXOARM_SIM_PATIENT", default_value = Settings::DEFAULT_SIM_PATIENT, value_name = "PRESET|none")]
    sim_patient: SimPatient,
    /// An origin (`https://host[:port]`) besides the server's own that may send
    /// state-changing requests and open telemetry WebSockets; repeat for several.
    #[arg(long = "allowed-origin", value_name = "ORIGIN")]
    allowed_origins: Vec<exoarm_server::origin::Origin>,
    /// Run each device loop thread on SCHED_FIFO at this priority (1-99) when the process is
    /// permitted (CAP_SYS_NICE or an rtprio limit); refused, it runs at normal priority.
    #[arg(long, value_name = "1-99", value_parser = clap::value_parser!(u8).range(1..=99))]
    rt_priority: Option<u8>,
    /// Pin device loop n to core n mod cores.
    #[arg(long)]
    pin_cores: bool,
    /// Serve HTTPS with this PEM certificate chain (leaf first); needs `--tls-key`. Without
    /// it, a bind address other than loopback gets a self-signed certificate generated once
    /// and kept beside the database (its fingerprint is printed at start).
    #[arg(long, env = "EXOARM_TLS_CERT", value_name = "PEM")]
    tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM: PKCS#8, PKCS#1 or SEC1).
    #[arg(long, env = "EXOARM_TLS_KEY", value_name = "PEM")]
    tls_key: Option<PathBuf>,
    /// Plain HTTP on a non-loopback address: only behind a reverse proxy that terminates
    /// TLS on a network you trust (see the README); add `--secure-cookies`.
    #[arg(long, env = "EXOARM_PLAIN_HTTP")]
    plain_http: bool,
    /// Mark the session cookie `Secure` under plain HTTP (behind an HTTPS reverse proxy).
    #[arg(long, env = "EXOARM_SECURE_COOKIES")]
    secure_cookies: bool,
}

#[derive(Debug, Subcommand)]
enum UserCmd {
    /// Create a user; the password is read from standard input.
    Add {
        #[arg(long, env = "EXOARM_DATABASE", default_value = Settings::DEFAULT_DATABASE)]
        database: PathBuf,
        #[arg(long)]
        username: String,
        #[arg(long, value_parser = ["therapist", "clinician", "admin"])]
        role: String,
        /// Read the password from standard input (required: never on the command line).
        #[arg(long, required = true)]
        password_stdin: bool,
    },
}

#[derive(Debug, Subcommand)]
enum DemoCmd {
    /// Create a therapist and a clinician (passwords printed once) and three demo patients,
    /// and store weeks of their sessions run through the headless simulator on a recovering
    /// simulated patient: real telemetry and metrics, so reports show trends from data.
    Seed {
        #[arg(long, env = "EXOARM_DATABASE", default_value = Settings::DEFAULT_DATABASE)]
        database: PathBuf,
        /// Weeks of therapy, ending this week.
        #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=104))]
        weeks: u32,
        /// Sessions per week.
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=7))]
        sessions_per_week: u32,
    },
}

fn init_tracing() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new("info,tower_http=warn,sqlx=warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}

/// Completes on Ctrl-C or SIGTERM. The handlers are installed when this is called, not when
/// the future is first polled: a SIGTERM right after "listening on" is a graceful shutdown,
/// not the default action (death without bringing the devices to rest).
fn shutdown_signal() -> impl std::future::Future<Output = ()> {
    #[cfg(unix)]
    let term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
    let ctrl_c = tokio::signal::ctrl_c();
    async move {
        #[cfg(unix)]
        let term = async {
            match term {
                Some(mut s) => {
                    s.recv().await;
                }
                None => std::future::pending::<()>().await,
            }
        };
        #[cfg(not(unix))]
        let term = std::future::pending::<()>();
        tokio::select! { _ = ctrl_c => {}, _ = term => {} }
        tracing::info!("shutting down: bringing devices to rest");
    }
}

async fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let settings = Settings {
        bind: args.bind,
        database_path: args.database,
        sim_devices: args.sim_devices,
        sim_patient: args.sim_patient,
        allowed_origins: args.allowed_origins,
        realtime: exoarm_server::realtime::RealtimeSettings {
            fifo_priority: args.rt_priority.and_then(std::num::NonZeroU8::new),
            pin_cores: args.pin_cores,
        },
        tls: TlsMode::for_bind(args.bind, args.tls_cert, args.tls_key, args.plain_http)
            .map_err(anyhow::Error::msg)?,
        secure_cookies: args.secure_cookies,
    };
    if settings.tls == TlsMode::Off && !settings.bind.ip().is_loopback() {
        tracing::warn!(
            bind = %settings.bind,
            "plain HTTP on a network address: run it only behind a reverse proxy that \
             terminates TLS"
        );
    }
    let app = Application::build(settings).await?;
    let stop = shutdown_signal();
    if let Some(password) = app.admin_password() {
        println!("created user `admin` with password: {password}");
        println!("(shown once; change it after your first login)");
    }
    if let Some(certificate) = app.certificate() {
        use exoarm_server::net::certificate::CertificateSource;
        match &certificate.source {
            CertificateSource::Files { cert } => {
                println!("TLS certificate: {}", cert.display());
            }
            CertificateSource::SelfSigned { cert, created } => println!(
                "TLS: {} self-signed certificate {} (browsers will ask to trust it once; \
                 compare the fingerprint)",
                if *created { "generated a" } else { "the" },
                cert.display()
            ),
        }
        println!(
            "TLS certificate SHA-256 fingerprint: {}",
            certificate.fingerprint_sha256()
        );
    }
    println!("listening on {}://{}", app.scheme(), app.local_addr());
    app.run_until_stopped(stop).await
}

async fn add_user(database: PathBuf, username: String, role: String) -> anyhow::Result<()> {
    let username = Username::parse(&username).map_err(|e| anyhow::anyhow!("--username: {e}"))?;
    let role = Role::parse(&role).context("--role: therapist, clinician or admin")?;
    let mut input = String::new();
    std::io::stdin()
        .read_to_string(&mut input)
        .context("reading the password from stdin")?;
    let line = input.lines().next().unwrap_or("");
    let password = Password::parse(line).map_err(|e| anyhow::anyhow!("password: {e}"))?;
    let pool = db::connect(&database).await?;
    let hash = exoarm_server::auth::password::hash(&password)?;
    let user = db::users::create(&pool, &username, role, &hash).await?;
    println!(
        "created user `{}` ({}) with id {}",
        user.username, user.role, user.id
    );
    pool.close().await;
    Ok(())
}

async fn demo_seed(database: PathBuf, weeks: u32, sessions_per_week: u32) -> anyhow::Result<()> {
    use exoarm_server::demo::{DemoPlan, seed};
    use exoarm_server::patient_report::{self, Period, progress::Progress};
    let pool = db::connect(&database).await?;
    let plan = DemoPlan::ending_now(weeks, sessions_per_week);
    let seeded = seed(&pool, &plan).await?;
    for u in &seeded.users {
        println!(
            "created user `{}` ({}) with password: {}",
            u.username,
            u.role.as_str(),
            u.password
        );
    }
    println!("(shown once)");
    for p in &seeded.patients {
        println!(
            "patient `{}` ({}, starting as {}): {} sessions, {} exercises, {} samples, {} safety events",
            p.display_name, p.id, p.preset, p.sessions, p.exercises, p.samples, p.safety_events
        );
        let data = patient_report::load(&pool, &p.id, Period::default())
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let progress = Progress::compute(&data);
        for s in progress.series.iter().filter(|s| s.primary) {
            let wanted = matches!(
                (s.metric.name, s.mode.as_str()),
                ("range_of_motion", "active")
                    | ("rms_error", "active")
                    | ("sh_ratio", _)
                    | ("mean_assistance", "active_assisted")
                    | ("smoothness_sparc", "active")
            );
            let Some(t) = s.trend.as_ref().filter(|_| wanted) else {
                continue;
            };
            let scale = if s.unit() == "rad" {
                180.0 / std::f64::consts::PI
            } else {
                1.0
            };
            let unit = if s.unit() == "rad" { "°" } else { "" };
            println!(
                "  {:<17} {:<26} {:<16} first {:>7.3}{unit}  latest {:>7.3}{unit}  slope {:>+7.3}{unit}/week",
                s.metric.name,
                s.exercise_type,
                s.mode,
                t.first.1 * scale,
                t.latest.1 * scale,
                t.slope_per_week.unwrap_or(f64::NAN) * scale,
            );
        }
    }
    println!(
        "seeded {} in {:.1} s",
        database.display(),
        seeded.wall_time_s
    );
    pool.close().await;
    Ok(())
}

/// The accepted `characterize` arguments: the control crate's experiments and `all`.
fn experiment_names() -> clap::builder::PossibleValuesParser {
    use exoarm_control::characterization::EXPERIMENTS;
    clap::builder::PossibleValuesParser::new(EXPERIMENTS.iter().copied().chain(["all"]))
}

/// Writes `text` to stdout; a closed pipe (`| head`) is not an error.
fn print_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

fn characterize(experiment: &str, out: &Path, params: Option<&str>) -> anyhow::Result<()> {
    use exoarm_control::characterization::{self, EXPERIMENTS, ExperimentError};
    use exoarm_server::characterization_report::{Report, render_html, render_text};
    let params = match params {
        None => serde_json::Map::new(),
        Some(text) => match serde_json::from_str::<serde_json::Value>(text) {
            Ok(serde_json::Value::Object(map)) => map,
            Ok(_) => anyhow::bail!("--params: must be a JSON object"),
            Err(e) => anyhow::bail!("--params: not valid JSON: {e}"),
        },
    };
    if experiment == "all" {
        let report = Report::compute(&params);
        std::fs::write(out, render_html(&report))
            .with_context(|| format!("writing {}", out.display()))?;
        print_stdout(&render_text(&report))?;
        eprintln!("wrote {}", out.display());
        return Ok(());
    }
    if !EXPERIMENTS.contains(&experiment) {
        anyhow::bail!(
            "unknown experiment `{experiment}`; one of: {}, all",
            EXPERIMENTS.join(", ")
        );
    }
    match characterization::run(experiment, &params) {
        Ok(result) => print_stdout(&format!("{}\n", serde_json::to_string_pretty(&result)?)),
        Err(ExperimentError::Param(field, message)) => {
            anyhow::bail!("--params: {field}: {message}")
        }
        Err(e @ ExperimentError::Unknown(_)) => anyhow::bail!("{experiment}: {e}"),
    }
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    init_tracing();
    let cli = Cli::parse();
    match cli.command {
        Some(Cmd::Serve(args)) => serve(args).await,
        None => serve(cli.serve).await,
        Some(Cmd::User {
            command:
                UserCmd::Add {
                    database,
                    username,
                    role,
                    password_stdin: _,
                },
        }) => add_user(database, username, role).await,
        Some(Cmd::Demo {
            command:
                DemoCmd::Seed {
                    database,
                    weeks,
                    sessions_per_week,
                },
        }) => demo_seed(database, weeks, sessions_per_week).await,
        Some(Cmd::Characterize {
            experiment,
            out,
            params,
        }) => characterize(&experiment, &out, params.as_deref()),
        Some(Cmd::Backup {
            database,
            to,
            force,
        }) => {
            use exoarm_server::backup::{BackupOptions, backup};
            let options = BackupOptions {
                force,
                ..BackupOptions::default()
            };
            print_stdout(&format!("{}\n", backup(&database, &to, &options).await?))
        }
        Some(Cmd::Bench {
            scenario,
            devices,
            clients,
            seconds,
            quick,
            json,
            database,
            replay_rate,
            rt_priority,
            pin_cores,
        }) => {
            use exoarm_server::bench::{Options, Scenario, run};
            let scenarios = match scenario.as_str() {
                "all" => Vec::new(),
                name => vec![
                    Scenario::parse(name)
                        .with_context(|| format!("unknown bench scenario `{name}`"))?,
                ],
            };
            let options = Options {
                scenarios,
                devices,
                clients,
                seconds,
                quick,
                database,
                replay_samples_per_s: replay_rate,
                realtime: exoarm_server::realtime::RealtimeSettings {
                    fifo_priority: rt_priority.and_then(std::num::NonZeroU8::new),
                    pin_cores,
                },
            };
            let report = run(options).await?;
            let text = format!("{}\n", serde_json::to_string_pretty(&report.to_json())?);
            match json {
                Some(path) => {
                    std::fs::write(&path, text)
                        .with_context(|| format!("writing {}", path.display()))?;
                    print_stdout(&report.table())?;
                    eprintln!("wrote {}", path.display());
                    Ok(())
                }
                None => {
                    eprint!("{}", report.table());
                    print_stdout(&text)
                }
            }
        }
        Some(Cmd::Restore {
            from,
            database,
            force,
        }) => {
            use exoarm_server::backup::{RestoreOptions, restore};
            let report = restore(&from, &database, &RestoreOptions { force }).await?;
            print_stdout(&format!("{report}\n"))
        }
    }
}
