//! Patient report rendering for 100 sessions (issue 7 target: under 1 s).
//!
//! Setup seeds one demo patient with 100 sessions (3 exercises each) through the demo code
//! path — headless simulations stored with their telemetry — in a temporary database, once.
//! Then each form is timed from the database read to the finished document:
//! `cargo bench -p exoarm-server --bench report`.

use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use exoarm_server::db;
use exoarm_server::demo::{DemoPlan, PATIENTS, seed_sessions};
use exoarm_server::domain::{NewPatient, Password, Role, Username};
use exoarm_server::patient_report::{self, Period, progress::Progress};
use exoarm_server::routes::reports::{Format, render};
use exoarm_server::telemetry::recorder::Recorder;

const SESSIONS: u32 = 100;

fn bench(c: &mut Criterion) {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (pool, patient_id) = rt.block_on(async {
        let pool = db::connect(&dir.path().join("bench.db")).await.unwrap();
        let user = db::users::create(
            &pool,
            &Username::parse("bench").unwrap(),
            Role::Therapist,
            &exoarm_server::auth::password::hash(
                &Password::parse("a long enough bench password").unwrap(),
            )
            .unwrap(),
        )
        .await
        .unwrap();
        let mut body = serde_json::Map::new();
        body.insert("display_name".into(), "Bench Patient".into());
        body.insert("affected_side".into(), "right".into());
        let patient = db::patients::insert(&pool, &NewPatient::parse(&body).unwrap(), &user.id)
            .await
            .unwrap();
        let started = Instant::now();
        let (recorder, writer) = Recorder::spawn(pool.clone());
        let plan = DemoPlan::ending_now(SESSIONS / 2, 2);
        let seeded = seed_sessions(
            &pool,
            &recorder,
            &patient.id,
            &user.id,
            &PATIENTS[0],
            &plan,
            0,
        )
        .await
        .unwrap();
        drop(recorder);
        writer.await.unwrap();
        eprintln!(
            "seeded {} sessions, {} exercises, {} samples in {:.1} s",
            seeded.sessions,
            seeded.exercises,
            seeded.samples,
            started.elapsed().as_secs_f64()
        );
        (pool, patient.id)
    });
    let load = || {
        rt.block_on(patient_report::load(&pool, &patient_id, Period::default()))
            .unwrap()
    };
    let data = load();
    assert_eq!(data.sessions.len(), SESSIONS as usize);
    let pdf = render(&data, Format::Pdf);
    eprintln!(
        "PDF: {} pages, {} bytes; HTML {} bytes",
        pdf.pages.unwrap_or(0),
        pdf.body.len(),
        render(&data, Format::Html).body.len()
    );

    let mut group = c.benchmark_group("report_100_sessions");
    group.sample_size(10);
    group.bench_function("load", |b| b.iter(load));
    for (name, format) in [
        ("html", Format::Html),
        ("pdf", Format::Pdf),
        ("csv", Format::Csv),
        ("fhir", Format::Fhir),
    ] {
        group.bench_function(name, |b| b.iter(|| render(&load(), format).body.len()));
    }
    group.bench_function("progress_json", |b| {
        b.iter(|| {
            let data = load();
            let progress = Progress::compute(&data);
            serde_json::to_string(&exoarm_server::routes::reports::progress::body(
                &progress, &data,
            ))
            .map(|s| s.len())
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
