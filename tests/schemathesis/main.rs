//! Schemathesis against the OpenAPI document: the real server on a random port with a fresh
//! database (`spawn_app` of the API tests), seeded with a little data, then `st run
//! <base>/api/v1/openapi.json --checks all` — every check, including `ignored_auth` — with a
//! bounded number of examples per operation and a fixed seed. Each run must exit 0: no 5xx, no
//! response outside the documented status codes, content types and schemas, no schema-violating
//! request accepted, no schema-valid request refused (with the exceptions below), no operation
//! that answers without its login.
//!
//! `st` is `EXOARM_SCHEMATHESIS`, else `target/st-venv/bin/st` (the virtualenv `.ci/run`
//! creates: `python3 -m venv target/st-venv && target/st-venv/bin/pip install
//! schemathesis==4.32.5`), else `st` on `PATH`. Without it the test fails when `CI` is set and
//! is skipped, loudly, otherwise. Everything a run leaves (the configuration, the seeded ids,
//! JUnit reports) is in `target/schemathesis/`; the command lines are printed, so a failure can
//! be replayed against a server of one's own.
//!
//! **Configuration** (`tests/schemathesis/schemathesis.toml`, copied into the run directory):
//! seed 1, no example database, the login as the document's `session` cookie scheme (so the
//! coverage phase can leave it out, and `ignored_auth` can remove it: every operation that
//! answers 2xx with the cookie is called again without it and with a wrong one, and must refuse
//! with 401). Path parameters draw the seeded ids with probability 0.7 (else a generated id,
//! which exercises the 404s), so that every operation also answers 2xx and `ignored_auth`
//! probes it — except `GET /devices/{id}/telemetry`, which only answers 2xx (101) to a
//! WebSocket handshake, which Schemathesis does not make (its plain GET is a documented 426;
//! its login is checked by the API tests' access matrix).
//!
//! **No operation is excluded.** What keeps the run meaningful while it e-stops devices,
//! closes sessions, disables users and resets passwords:
//! - The fuzzing account is an admin (admins may call every operation). `hooks.py` sends the
//!   changes of *its own* account (`PATCH /users/{id}`, `POST /users/{id}/password` with its
//!   id) to a second admin, the decoy, instead: otherwise the first disable, demotion or
//!   password reset of itself ends the login and every later request is a 401.
//! - `POST /auth/logout` is public (`security: []`): Schemathesis sends it no cookie, so it
//!   does not end the fuzzing login (a logout with the cookie is tested in the API tests).
//! - Two runs: first only the operations under `/sessions/{id}/exercises` (start, pause,
//!   resume, stop, telemetry CSV), while the seeded exercise runs; then every operation
//!   (the e-stops and session closes of the second run would otherwise end that exercise
//!   before its controls are tried).
//! - A third device without a session lets `POST /sessions` succeed.
//!
//! **Schema-valid requests answered 422** ("well-formed but invalid": a rule JSON Schema
//! cannot state) are accepted by `positive_data_acceptance` for these operations only:
//! kinematics (unreachable or singular poses, rotation matrices, geometry values;
//! `/devices/{id}/kinematics/*`: which DoF names and ranges apply depends on the device in the
//! path), `POST /simulations` and `POST /sessions/{id}/exercises` (the plan's cross-field rules:
//! repetitions or duration, a duration of whole cycles, speed and range limits, the type's
//! availability on the device model, the patient's prescription), `POST /sessions` (ids of
//! patients and devices that do not exist), `PATCH /patients/{id}` (a prescription's minimum
//! below its maximum), `POST /characterization/{experiment}` (which parameters apply depends
//! on the experiment in the path), `GET /patients/{id}/progress|report` (`to` before `from`),
//! `GET /devices/{id}/exercises` (a `patient_id` naming no patient: 422 naming the field).
//! A plain GET of the telemetry WebSocket may be answered 426.
//!
//! **Bounded time.** 20 examples per operation: about a minute on two cores. The slow
//! operations stay included: a characterization experiment runs for about a second, the report
//! of all of them once per process (cached), a simulation at most 300 s of simulated time
//! (seconds of wall time); the server answers within 60 s or 503, Schemathesis waits 70 s.

#[allow(dead_code)]
#[path = "../api/helpers.rs"]
mod helpers;

use exoarm_tests::{repo_root, target_dir};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use exoarm_server::db;
use exoarm_server::domain::Role;
use reqwest::StatusCode;
use serde_json::json;
use tokio::io::{AsyncBufReadExt, BufReader};

/// The version `.ci/run` installs; the configuration is written for Schemathesis 4.
const SCHEMATHESIS_VERSION: &str = "4.32.5";
/// Test cases per operation and phase.
const MAX_EXAMPLES: u32 = 20;
/// The therapist's run repeats the admin's with another role (403 on user administration).
const THERAPIST_MAX_EXAMPLES: u32 = 10;
/// One `st run` at most (the whole-API run takes about a minute).
const RUN_TIMEOUT: Duration = Duration::from_secs(600);
/// Longer than the server's response timeout (60 s, then 503).
const REQUEST_TIMEOUT_S: u32 = 70;

/// The `st` executable and its `--version` line, or why there is none.
fn find_schemathesis() -> Result<(PathBuf, String), String> {
    let candidates: Vec<PathBuf> = match std::env::var_os("EXOARM_SCHEMATHESIS") {
        Some(p) => vec![PathBuf::from(p)],
        None => vec![target_dir().join("st-venv/bin/st"), PathBuf::from("st")],
    };
    for st in &candidates {
        if let Ok(out) = std::process::Command::new(st).arg("--version").output()
            && out.status.success()
        {
            let version = String::from_utf8_lossy(&out.stdout).trim().to_owned();
            return Ok((st.clone(), version));
        }
    }
    Err(format!(
        "Schemathesis (`st`) not found at {} (set EXOARM_SCHEMATHESIS, or run `python3 -m venv \
         target/st-venv && target/st-venv/bin/pip install schemathesis=={SCHEMATHESIS_VERSION}`; \
         `.ci/run` does)",
        candidates
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    ))
}

/// Straight to stderr: the test harness captures `eprintln!` of a passing test.
fn loud(msg: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{msg}");
}

/// Writes a Schemathesis dictionary file (libFuzzer format: one quoted entry a line).
fn write_dictionary(dir: &Path, name: &str, values: &[&str]) {
    let text: String = values.iter().map(|v| format!("\"{v}\"\n")).collect();
    std::fs::write(dir.join(format!("{name}.dict")), text).expect("a dictionary file");
}

/// A login a run fuzzes with.
struct Login {
    cookie: String,
    user_id: String,
}

/// What the runs work on, besides what they create themselves.
struct Seeded {
    admin: Login,
    therapist: Login,
    decoy_id: String,
}

async fn login(app: &helpers::TestApp, username: &str, role: Role) -> Login {
    app.create_user(username, role).await;
    let mut client = app.anonymous();
    let r = client.login(username, helpers::PASSWORD).await;
    assert_eq!(r.status(), StatusCode::OK, "{username} logs in");
    Login {
        cookie: client.cookie.expect("a session cookie"),
        user_id: user_id(app, username).await,
    }
}

async fn user_id(app: &helpers::TestApp, username: &str) -> String {
    db::users::by_username(&app.pool, username)
        .await
        .unwrap()
        .expect("the user exists")
        .id
}

/// The fuzzing admin and therapist (logged in), the decoy admin, a patient, an open session on
/// `assiston-arm-1` running a long exercise, an open session on the idle 5-DoF device, a
/// stored simulation; their ids go into the dictionaries in `dict_dir`.
async fn seed(app: &helpers::TestApp, dict_dir: &Path) -> Seeded {
    let admin = login(app, "fuzzer", Role::Admin).await;
    let therapist = login(app, "fuzzer.therapist", Role::Therapist).await;
    app.create_user("decoy", Role::Admin).await;
    let mut client = app.anonymous();
    client.cookie = Some(admin.cookie.clone());

    let patient = client.new_patient().await;
    let devices: Vec<String> = client
        .devices()
        .await
        .iter()
        .map(|d| d["id"].as_str().unwrap().to_owned())
        .collect();
    let open = |device: &'static str| {
        let client = client.clone();
        let patient = patient.clone();
        async move {
            let r = client.open_session(&patient, device).await;
            assert_eq!(r.status(), StatusCode::CREATED, "a session on {device}");
            helpers::body(r).await["id"].as_str().unwrap().to_owned()
        }
    };
    let running = open("assiston-arm-1").await;
    let idle = open("overconstrained-5dof-1").await;
    let r = client
        .start_exercise(
            &running,
            &json!({"type": "gh_mobilisation", "mode": "passive",
                    "params": {"pattern": "circle", "amplitude_m": 0.02, "frequency_hz": 0.5, "duration_s": 600}}),
        )
        .await;
    assert_eq!(
        r.status(),
        StatusCode::CREATED,
        "the seeded exercise starts"
    );
    let exercise = helpers::body(r).await["id"].as_str().unwrap().to_owned();
    let r = client
        .post(
            "/api/v1/simulations",
            &json!({"device_model": "assiston_arm", "patient": {"preset": "healthy"},
                    "exercise": {"type": "gh_mobilisation", "mode": "passive",
                                 "params": {"pattern": "circle", "amplitude_m": 0.02, "frequency_hz": 0.5, "repetitions": 1}}}),
        )
        .await;
    assert_eq!(r.status(), StatusCode::OK, "the seeded simulation runs");
    let simulation = helpers::body(r).await["id"].as_str().unwrap().to_owned();

    let decoy_id = user_id(app, "decoy").await;
    std::fs::create_dir_all(dict_dir).expect("the dictionary folder");
    let device_refs: Vec<&str> = devices.iter().map(String::as_str).collect();
    write_dictionary(dict_dir, "patients", &[&patient]);
    write_dictionary(dict_dir, "sessions", &[&running, &idle]);
    write_dictionary(dict_dir, "idle_sessions", &[&idle]);
    write_dictionary(dict_dir, "exercises", &[&exercise]);
    write_dictionary(dict_dir, "simulations", &[&simulation]);
    write_dictionary(dict_dir, "devices", &device_refs);
    write_dictionary(dict_dir, "users", &[&decoy_id]);
    Seeded {
        admin,
        therapist,
        decoy_id,
    }
}

/// One `st run` of the test.
struct Run<'a> {
    name: &'static str,
    login: &'a Login,
    max_examples: u32,
    extra: &'a [&'a str],
}

/// One `st run`: its output is printed as it comes (and its summary to stderr); `Ok` with the
/// output if it exits 0.
async fn st_run(
    st: &Path,
    run_dir: &Path,
    base: &str,
    decoy_id: &str,
    run: &Run<'_>,
) -> Result<Vec<String>, String> {
    let name = run.name;
    let token = run
        .login
        .cookie
        .strip_prefix("exoarm_session=")
        .expect("the session cookie");
    let mut args: Vec<String> = vec![
        "--config-file".into(),
        run_dir.join("schemathesis.toml").display().to_string(),
        "run".into(),
        format!("{base}/api/v1/openapi.json"),
        "--checks".into(),
        "all".into(),
        "--max-examples".into(),
        run.max_examples.to_string(),
        "--seed".into(),
        "1".into(),
        "--request-timeout".into(),
        REQUEST_TIMEOUT_S.to_string(),
        "--no-color".into(),
        "--report".into(),
        "junit".into(),
        "--report-dir".into(),
        run_dir.join("reports").join(name).display().to_string(),
    ];
    args.extend(run.extra.iter().map(|s| (*s).to_owned()));
    let hooks = repo_root().join("tests/schemathesis/hooks.py");
    loud(&format!(
        "schemathesis run `{name}`: SCHEMATHESIS_HOOKS={} EXOARM_ST_SESSION=… {} {}",
        hooks.display(),
        st.display(),
        args.join(" ")
    ));
    let started = Instant::now();
    let mut child = tokio::process::Command::new(st)
        .args(&args)
        .current_dir(run_dir)
        .env("SCHEMATHESIS_HOOKS", &hooks)
        .env("EXOARM_ST_SESSION", token)
        .env("EXOARM_ST_USER_ID", &run.login.user_id)
        .env("EXOARM_ST_DECOY_ID", decoy_id)
        .env("NO_COLOR", "1")
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .kill_on_drop(true)
        .spawn()
        .expect("st starts");
    let mut lines = BufReader::new(child.stdout.take().expect("st's stdout")).lines();
    let run_to_end = async {
        let mut output = Vec::new();
        while let Some(line) = lines.next_line().await.expect("st's output") {
            println!("{line}");
            output.push(line);
        }
        (child.wait().await.expect("st ran"), output)
    };
    let (status, output) = tokio::time::timeout(RUN_TIMEOUT, run_to_end)
        .await
        .unwrap_or_else(|_| {
            panic!("schemathesis run `{name}` did not finish within {RUN_TIMEOUT:?}")
        });
    let summary = output
        .iter()
        .skip_while(|l| !l.contains("= SUMMARY ="))
        .filter(|l| !l.trim().is_empty())
        .cloned()
        .collect::<Vec<_>>()
        .join("\n");
    loud(&format!(
        "{summary}\nschemathesis run `{name}`: {status} after {:.0} s",
        started.elapsed().as_secs_f64()
    ));
    if status.success() {
        Ok(output)
    } else {
        Err(format!(
            "schemathesis run `{name}` failed ({status}): see its report above (JUnit in {})",
            run_dir.join("reports").join(name).display()
        ))
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_api_holds_against_schemathesis() {
    let (st, version) = match find_schemathesis() {
        Ok(found) => found,
        Err(msg) => {
            if std::env::var_os("CI").is_some_and(|v| !v.is_empty()) {
                panic!("{msg}");
            }
            loud(&format!(
                "\n!!!!!!!! SKIPPED the schemathesis test: {msg} !!!!!!!!\n"
            ));
            return;
        }
    };
    assert!(
        version.contains(" 4."),
        "{} is `{version}`; the configuration is written for Schemathesis 4 \
         ({SCHEMATHESIS_VERSION})",
        st.display()
    );
    loud(&format!("schemathesis: {} ({version})", st.display()));

    let run_dir = target_dir().join("schemathesis");
    let _ = std::fs::remove_dir_all(&run_dir);
    std::fs::create_dir_all(&run_dir).expect("the run folder");
    std::fs::copy(
        repo_root().join("tests/schemathesis/schemathesis.toml"),
        run_dir.join("schemathesis.toml"),
    )
    .expect("the configuration is copied");

    // Two AssistOn-Arms: the second has no session, so that `POST /sessions` can succeed.
    let mut app = helpers::spawn_app_with("assiston_arm=2,overconstrained_5dof=1").await;
    let seeded = seed(&app, &run_dir.join("dict")).await;

    let runs = [
        Run {
            name: "exercise-controls",
            login: &seeded.admin,
            max_examples: MAX_EXAMPLES,
            extra: &["--include-path-regex", r"^/sessions/\{id\}/exercises"],
        },
        Run {
            name: "all-operations",
            login: &seeded.admin,
            max_examples: MAX_EXAMPLES,
            extra: &[],
        },
        Run {
            name: "all-operations-as-therapist",
            login: &seeded.therapist,
            max_examples: THERAPIST_MAX_EXAMPLES,
            extra: &[],
        },
    ];
    let mut failures = Vec::new();
    for run in &runs {
        let name = run.name;
        match st_run(&st, &run_dir, &app.address, &seeded.decoy_id, run).await {
            // Every request a 401 would pass every check: the login must have lasted. (Only
            // 403s are expected of the therapist's calls to user administration.)
            Ok(output) if output.iter().any(|l| l.starts_with("401 Unauthorized (")) => failures
                .push(format!(
                    "schemathesis run `{name}`: operations answered only 401 (see its warnings)"
                )),
            Ok(_) => {}
            Err(e) => failures.push(e),
        }
        let mut me = app.anonymous();
        me.cookie = Some(run.login.cookie.clone());
        assert_eq!(
            me.get("/api/v1/auth/me").await.status(),
            StatusCode::OK,
            "the fuzzing login still works after the run `{name}`"
        );
    }
    app.stop().await;
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
