//! The `exoarm` command: `serve` (the default), `user add`.

use std::io::Read;
use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use exoarm_server::configuration::{Settings, SimDevicesSpec, SimPatient};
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

fn init_tracing() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new("info,tower_http=warn,sqlx=warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        if let Ok(mut s) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        {
            s.recv().await;
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! { _ = ctrl_c => {}, _ = term => {} }
    tracing::info!("shutting down: bringing devices to rest");
}

async fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let settings = Settings {
        bind: args.bind,
        database_path: args.database,
        sim_devices: args.sim_devices,
        sim_patient: args.sim_patient,
    };
    let app = Application::build(settings).await?;
    if let Some(password) = app.admin_password() {
        println!("created user `admin` with password: {password}");
        println!("(shown once; change it after your first login)");
    }
    println!("listening on http://{}", app.local_addr());
    app.run_until_stopped(shutdown_signal()).await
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
    let user = db::users::create(&pool, &username, role, &password).await?;
    println!(
        "created user `{}` ({}) with id {}",
        user.username, user.role, user.id
    );
    pool.close().await;
    Ok(())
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
    }
}
