//! Progress and reports (issue 7): `GET /patients/{id}/progress` and
//! `GET /patients/{id}/report` in its four forms, on sessions stored by the demo seeding code
//! path (headless simulator on a recovering simulated patient, the telemetry recorder).

use std::collections::HashMap;

use exoarm_server::demo::{DemoPatient, PATIENTS};
use exoarm_server::domain::Role;
use reqwest::StatusCode;
use serde_json::{Value, json};

use crate::helpers::{Client, TestApp, body, problem, spawn_app_with};

/// Telemetry is stored as f32 (`telemetry::codec`): 6e-8 relative, so values of a few rad
/// or a fraction of a metre are exact to 1e-6; the metrics are computed from the f64 samples.
const TOLERANCE: f64 = 1e-5;

/// An app without devices (reports need none), a therapist, and a patient with `sessions`
/// weekly demo sessions of the severely hemiparetic demo patient.
async fn seeded(sessions: u32) -> (TestApp, Client, String) {
    let app = spawn_app_with("assiston_arm=0,overconstrained_5dof=0").await;
    let therapist = app.therapist().await;
    let patient = therapist.new_patient().await;
    let seeded = app.seed_demo_sessions(&patient, 0, sessions).await;
    assert_eq!(seeded.sessions, sessions);
    (app, therapist, patient)
}

/// `PATCH /patients/{id}` with `b`.
async fn patch_patient(client: &Client, id: &str, b: &Value) -> reqwest::Response {
    let mut rb = client
        .http
        .patch(format!("{}/api/v1/patients/{id}", client.base))
        .json(b);
    if let Some(c) = &client.cookie {
        rb = rb.header(reqwest::header::COOKIE, c);
    }
    rb.send().await.expect("request sent")
}

fn content_type(r: &reqwest::Response) -> String {
    r.headers()["content-type"].to_str().unwrap().to_owned()
}

/// A CSV document as rows of named fields (no quoted commas in these documents).
fn csv_rows(text: &str) -> Vec<HashMap<String, String>> {
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(str::to_owned)
        .collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            assert_eq!(cells.len(), header.len(), "row width: {l}");
            header
                .iter()
                .cloned()
                .zip(cells.iter().map(|c| (*c).to_owned()))
                .collect()
        })
        .collect()
}

fn number(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

#[tokio::test]
async fn a_patient_without_sessions_gets_an_empty_report_in_every_form() {
    let app = spawn_app_with("assiston_arm=0,overconstrained_5dof=0").await;
    let therapist = app.therapist().await;
    let patient = therapist.new_patient().await;

    let r = therapist.report(&patient, "").await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(content_type(&r).starts_with("text/html"));
    let html = r.text().await.unwrap();
    assert!(
        html.contains("Test Patient") && html.contains("No sessions"),
        "{html}"
    );
    assert!(html.contains("nothing to report yet"));

    let r = therapist.report(&patient, "format=pdf").await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(content_type(&r), "application/pdf");
    assert!(r.bytes().await.unwrap().starts_with(b"%PDF-"));

    let r = therapist.report(&patient, "format=csv").await;
    assert_eq!(r.status(), StatusCode::OK);
    let csv = r.text().await.unwrap();
    assert_eq!(csv.lines().count(), 1, "a header and no rows: {csv}");
    assert!(csv.starts_with("session_id,session_started_at,"));

    let r = therapist.report(&patient, "format=fhir").await;
    assert_eq!(r.status(), StatusCode::OK);
    let bundle = body(r).await;
    assert_eq!(bundle["resourceType"], "Bundle");
    let entries = bundle["entry"].as_array().unwrap();
    assert_eq!(entries.len(), 1, "only the Patient");
    assert_eq!(entries[0]["resource"]["resourceType"], "Patient");

    let progress = therapist.progress(&patient, "").await;
    assert_eq!(progress["dose"]["sessions"], 0);
    assert_eq!(progress["series"].as_array().unwrap().len(), 0);
    assert!(progress["period"]["first_session_at"].is_null());
}

#[tokio::test]
async fn clinicians_and_therapists_read_reports_and_anonymous_clients_get_401() {
    let app = spawn_app_with("assiston_arm=0,overconstrained_5dof=0").await;
    let therapist = app.therapist().await;
    let clinician = app.logged_in(Role::Clinician).await;
    let patient = therapist.new_patient().await;
    for client in [&therapist, &clinician] {
        for query in ["", "format=pdf", "format=csv", "format=fhir"] {
            let r = client.report(&patient, query).await;
            assert_eq!(r.status(), StatusCode::OK, "{query}");
        }
        client.progress(&patient, "").await;
    }
    let anonymous = app.anonymous();
    problem(
        anonymous.report(&patient, "").await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
    problem(
        anonymous.report(&patient, "format=pdf").await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
    problem(
        anonymous
            .get(&format!("/api/v1/patients/{patient}/progress"))
            .await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
    problem(
        clinician.report("pat_nobody", "").await,
        StatusCode::NOT_FOUND,
    )
    .await;
    problem(
        clinician.get("/api/v1/patients/pat_nobody/progress").await,
        StatusCode::NOT_FOUND,
    )
    .await;
    let v = problem(
        clinician.report(&patient, "format=docx").await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(v["errors"][0]["field"], "format");
    let v = problem(
        clinician
            .get(&format!(
                "/api/v1/patients/{patient}/progress?from=last-week"
            ))
            .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(v["errors"][0]["field"], "from");
}

#[tokio::test]
async fn report_metrics_equal_those_recomputed_from_the_stored_telemetry() {
    let (_app, therapist, patient) = seeded(2).await;
    let r = therapist.report(&patient, "format=csv").await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(content_type(&r).starts_with("text/csv"));
    let rows = csv_rows(&r.text().await.unwrap());
    assert_eq!(rows.len(), 2 * 3, "one row per exercise");
    let mut compared = 0;
    for row in &rows {
        let telemetry = therapist
            .telemetry_csv(&row["session_id"], &row["exercise_id"])
            .await;
        assert_eq!(telemetry.status(), StatusCode::OK);
        let samples = csv_rows(&telemetry.text().await.unwrap());
        assert_eq!(
            samples.len().to_string(),
            row["samples"],
            "every sample was stored"
        );
        for (column, value) in row {
            let Some(reported) = number(value) else {
                continue;
            };
            if let Some(dof) = column.strip_prefix("range_of_motion.") {
                // Over the steady phase (every demo exercise has one): not the approach from
                // home nor the return.
                let positions: Vec<f64> = samples
                    .iter()
                    .filter(|s| s["phase"] == "steady")
                    .filter_map(|s| s.get(&format!("pos.{dof}")).and_then(|v| number(v)))
                    .collect();
                assert!(!positions.is_empty(), "{} has a steady phase", row["type"]);
                let max = positions.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let min = positions.iter().copied().fold(f64::INFINITY, f64::min);
                let recomputed = max - min;
                assert!(
                    (recomputed - reported).abs() <= TOLERANCE,
                    "{} range of motion of {dof}: report {reported}, telemetry {recomputed}",
                    row["type"]
                );
                compared += 1;
            }
            if let Some(dof) = column.strip_prefix("rms_error.") {
                let errors: Vec<f64> = samples
                    .iter()
                    .filter_map(|s| {
                        let r = number(s.get(&format!("ref.{dof}"))?)?;
                        let p = number(s.get(&format!("pos.{dof}"))?)?;
                        Some(r - p)
                    })
                    .collect();
                assert!(!errors.is_empty(), "{dof} has a reference");
                let recomputed =
                    (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
                assert!(
                    (recomputed - reported).abs() <= TOLERANCE,
                    "{} RMS error of {dof}: report {reported}, telemetry {recomputed}",
                    row["type"]
                );
                compared += 1;
            }
            if let Some(dof) = column.strip_prefix("peak_interaction.") {
                // The telemetry's interaction column maps force and effort as the metrics do
                // (`metrics::power::interaction_of`); the effort is stored to 1 mN·m.
                let recomputed = samples
                    .iter()
                    .filter_map(|s| number(s.get(&format!("interaction.{dof}"))?))
                    .fold(0.0f64, |m, f| m.max(f.abs()));
                assert!(
                    (recomputed - reported).abs() <= 1e-3,
                    "{} peak interaction of {dof}: report {reported}, telemetry {recomputed}",
                    row["type"]
                );
                compared += 1;
            }
        }
    }
    assert!(compared >= 12, "{compared} metrics compared");

    // The same figures reach the progress JSON and the HTML report.
    let progress = therapist.progress(&patient, "").await;
    let series = progress["series"].as_array().unwrap();
    let rom = series
        .iter()
        .find(|s| {
            s["metric"] == "range_of_motion" && s["mode"] == "active" && s["dof"] == "flexion_rad"
        })
        .expect("active range of motion of shoulder flexion");
    let from_csv: Vec<f64> = rows
        .iter()
        .filter(|r| r["mode"] == "active")
        .map(|r| number(&r["range_of_motion.flexion_rad"]).unwrap())
        .collect();
    let from_json: Vec<f64> = rom["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["value"].as_f64().unwrap())
        .collect();
    assert_eq!(from_csv, from_json);
}

#[tokio::test]
async fn progress_has_first_latest_and_slope_for_several_simulated_sessions() {
    let (_app, therapist, patient) = seeded(3).await;
    let progress = therapist.progress(&patient, "").await;
    assert_eq!(progress["dose"]["sessions"], 3);
    assert_eq!(progress["dose"]["exercises"], 9);
    assert!(progress["dose"]["exercise_minutes"].as_f64().unwrap() > 1.0);
    let series = progress["series"].as_array().unwrap();
    let find = |metric: &str, mode: &str, dof: Option<&str>| -> &Value {
        series
            .iter()
            .find(|s| {
                s["metric"] == metric && s["mode"] == mode && dof.is_none_or(|d| s["dof"] == d)
            })
            .unwrap_or_else(|| panic!("a {metric} series in {mode}"))
    };
    // Active range of motion grows as the simulated patient recovers.
    let rom = find("range_of_motion", "active", Some("flexion_rad"));
    assert_eq!(rom["unit"], "rad");
    assert_eq!(rom["direction"], "higher");
    assert_eq!(rom["points"].as_array().unwrap().len(), 3);
    let t = &rom["trend"];
    assert_eq!(t["n"], 3);
    let (first, latest) = (
        t["first"]["value"].as_f64().unwrap(),
        t["latest"]["value"].as_f64().unwrap(),
    );
    assert!((t["change"].as_f64().unwrap() - (latest - first)).abs() < 1e-12);
    let slope = t["slope_per_week"]
        .as_f64()
        .expect("a slope over three weeks");
    assert!(latest > first && slope > 0.0, "{t}");
    assert_eq!(t["best"]["value"].as_f64().unwrap(), latest);
    assert!(rom["points"][0]["prescribed"].as_f64().unwrap() > 0.5);
    // SH ratio against the 2:1 norm.
    let sh = find("sh_ratio", "passive", None);
    assert_eq!(sh["target"], 2.0);
    assert_eq!(sh["direction"], "target");
    assert!(sh["trend"]["slope_per_week"].is_number());
    assert_eq!(progress["sh_ratio"]["norm"], 2.0);
    assert!(progress["sh_ratio"]["series"][0]["latest_deviation"].is_number());
    // Assist-as-needed support over time.
    let assistance = progress["assistance"]["points"].as_array().unwrap();
    assert_eq!(assistance.len(), 3);
    assert!(
        assistance
            .iter()
            .all(|p| (0.0..=1.0).contains(&p["mean"].as_f64().unwrap()))
    );
    // Range of motion against the human normative range (flexion 180° / extension 50°).
    let summary = progress["range_of_motion"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["mode"] == "active" && r["dof"] == "flexion_rad")
        .unwrap();
    let normative = summary["normative"]["range"].as_f64().unwrap();
    assert!((normative.to_degrees() - 230.0).abs() < 1e-9);
    assert!((summary["latest_of_normative"].as_f64().unwrap() - latest / normative).abs() < 1e-12);
    // The exercise's reference range under its old and its explicit name.
    assert_eq!(
        summary["latest_prescribed"],
        summary["latest_exercise_reference_range"]
    );
    assert_eq!(
        rom["points"][0]["prescribed"],
        rom["points"][0]["exercise_reference_range"]
    );
    // No patient prescription: no prescription fields anywhere, no error.
    assert!(progress["patient"].get("prescription").is_none());
    for s in series
        .iter()
        .chain(progress["range_of_motion"].as_array().unwrap())
    {
        assert!(s.get("prescription").is_none(), "{s}");
        assert!(s.get("latest_of_prescription").is_none());
        assert!(s["trend"].get("latest_of_prescription").is_none());
    }

    // A period keeps only the sessions that start in it.
    let later = therapist.progress(&patient, "from=2026-01-12").await;
    assert_eq!(later["dose"]["sessions"], 2);
    let only = therapist
        .progress(&patient, "from=2026-01-12&to=2026-01-12")
        .await;
    assert_eq!(only["dose"]["sessions"], 1);

    // The HTML report shows the same with inline SVG charts, printable on A4.
    let r = therapist.report(&patient, "format=html").await;
    let html = r.text().await.unwrap();
    assert!(html.contains("size: A4") && html.contains("@media print"));
    assert!(html.matches("<svg").count() >= 6, "charts as inline SVG");
    assert!(!html.contains("<script") && !html.contains("NaN"));
    assert!(html.contains("none recorded") && !html.contains("patient prescription: "));
    for section in [
        "Therapy dose",
        "Range of motion",
        "Tracking error and assistance",
        "Scapulohumeral rhythm and GH translation",
        "Smoothness",
        "Peak interaction forces",
        "Safety events",
        "Sessions",
    ] {
        assert!(html.contains(section), "{section}");
    }
}

#[tokio::test]
async fn the_pdf_is_a_pdf_that_renders() {
    let (_app, therapist, patient) = seeded(2).await;
    let r = therapist.report(&patient, "format=pdf").await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(content_type(&r), "application/pdf");
    let pdf = r.bytes().await.unwrap();
    assert!(pdf.starts_with(b"%PDF-"));
    assert!(pdf.ends_with(b"%%EOF\n") || pdf.ends_with(b"%%EOF"));
    let has_pdftoppm = std::process::Command::new("pdftoppm")
        .arg("-v")
        .output()
        .is_ok();
    if !has_pdftoppm {
        assert!(
            std::env::var_os("CI").is_none(),
            "pdftoppm (poppler-utils) is required in CI: .ci/run installs it"
        );
        eprintln!("pdftoppm not installed: skipped rendering the PDF");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("report.pdf");
    std::fs::write(&file, &pdf).unwrap();
    let out = std::process::Command::new("pdftoppm")
        .args(["-r", "30", "-png"])
        .arg(&file)
        .arg(dir.path().join("page"))
        .output()
        .expect("pdftoppm runs");
    assert!(
        out.status.success(),
        "pdftoppm: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let pages: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().ends_with(".png"))
        .collect();
    assert!(pages.len() >= 2, "{} pages rendered", pages.len());
    for page in pages {
        let png = std::fs::read(page.path()).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 1000);
    }
    assert!(
        out.stderr.is_empty(),
        "pdftoppm warns: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[tokio::test]
async fn the_fhir_bundle_has_the_required_fields_and_ucum_codes() {
    let (_app, therapist, patient) = seeded(1).await;
    let r = therapist.report(&patient, "format=fhir").await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(content_type(&r), "application/fhir+json");
    let bundle = body(r).await;
    assert_eq!(bundle["resourceType"], "Bundle");
    assert_eq!(bundle["type"], "collection");
    assert!(bundle["timestamp"].as_str().is_some());
    let fhir_id = |s: &str| {
        !s.is_empty()
            && s.len() <= 64
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '.')
    };
    let entries = bundle["entry"].as_array().unwrap();
    let patient_resource = &entries[0]["resource"];
    assert_eq!(patient_resource["resourceType"], "Patient");
    let patient_ref = format!("Patient/{}", patient_resource["id"].as_str().unwrap());
    assert!(fhir_id(patient_resource["id"].as_str().unwrap()));
    assert_eq!(patient_resource["identifier"][0]["value"], patient.as_str());
    let ucum = ["deg", "mm", "s", "N", "N.m", "J", "1", "{count}"];
    let mut codes = std::collections::BTreeSet::new();
    let observations: Vec<&Value> = entries[1..].iter().map(|e| &e["resource"]).collect();
    assert!(
        observations.len() > 20,
        "{} observations",
        observations.len()
    );
    for (e, o) in entries[1..].iter().zip(&observations) {
        assert!(
            e["fullUrl"]
                .as_str()
                .unwrap()
                .ends_with(o["id"].as_str().unwrap())
        );
        assert_eq!(o["resourceType"], "Observation");
        assert!(fhir_id(o["id"].as_str().unwrap()), "{}", o["id"]);
        assert_eq!(o["status"], "final");
        let coding = &o["code"]["coding"][0];
        for field in ["system", "code", "display"] {
            assert!(
                coding[field].as_str().is_some_and(|s| !s.is_empty()),
                "{field}"
            );
        }
        assert_eq!(o["subject"]["reference"], patient_ref.as_str());
        assert!(
            exoarm_server::time_fmt::parse_rfc3339(o["effectiveDateTime"].as_str().unwrap())
                .is_some()
        );
        let q = &o["valueQuantity"];
        assert!(q["value"].as_f64().is_some_and(f64::is_finite));
        assert_eq!(q["system"], "http://unitsofmeasure.org");
        let code = q["code"].as_str().unwrap();
        assert!(ucum.contains(&code), "UCUM code {code}");
        assert!(q["unit"].as_str().is_some());
        codes.insert((coding["code"].as_str().unwrap().to_owned(), code.to_owned()));
    }
    // Exercise duration with its LOINC code in seconds; angles in degrees, translations in mm.
    assert!(codes.contains(&("101691-4".to_owned(), "s".to_owned())));
    assert!(codes.contains(&("range-of-motion".to_owned(), "deg".to_owned())));
    assert!(codes.contains(&("range-of-motion".to_owned(), "mm".to_owned())));
    assert!(codes.contains(&("sh-ratio".to_owned(), "1".to_owned())));
    // The limb's resistance per joint, N·m on the shoulder's rotation.
    assert!(
        codes.contains(&("rms-interaction-per-joint".to_owned(), "N.m".to_owned())),
        "{codes:?}"
    );
    let loinc = observations
        .iter()
        .find(|o| o["code"]["coding"][0]["code"] == "101691-4")
        .unwrap();
    assert_eq!(loinc["code"]["coding"][0]["system"], "http://loinc.org");
    let rom = observations
        .iter()
        .find(|o| o["code"]["coding"][0]["code"] == "range-of-motion")
        .unwrap();
    assert!(rom["bodySite"]["coding"][0]["code"].as_str().is_some());
}

/// The demo's severely hemiparetic patient and her prescription (shoulder flexion −10°..100°,
/// elbow 20°..120°), set through `PATCH /patients/{id}`.
#[tokio::test]
async fn the_patient_prescription_reaches_the_progress_and_the_report() {
    let app = spawn_app_with("assiston_arm=0,overconstrained_5dof=0").await;
    let therapist = app.therapist().await;
    let patient = therapist.new_patient().await;
    let demo = &PATIENTS[0];
    let r = patch_patient(
        &therapist,
        &patient,
        &json!({"prescription": demo.prescription_json()}),
    )
    .await;
    assert_eq!(r.status(), StatusCode::OK, "{}", r.text().await.unwrap());
    app.seed_demo_sessions(&patient, 0, 2).await;
    let (min, max) = ((-10f64).to_radians(), 100f64.to_radians());

    let progress = therapist.progress(&patient, "").await;
    let stored = &progress["patient"]["prescription"];
    assert!(
        (stored["shoulder_flexion_extension"]["max_rad"]
            .as_f64()
            .unwrap()
            - max)
            .abs()
            < 1e-12
    );
    assert!(
        (stored["elbow_flexion_extension"]["min_rad"]
            .as_f64()
            .unwrap()
            - 20f64.to_radians())
        .abs()
            < 1e-12
    );
    let series = progress["series"].as_array().unwrap();
    let rom = |kind: &str, mode: &str, dof: &str| -> &Value {
        series
            .iter()
            .find(|s| {
                s["metric"] == "range_of_motion"
                    && s["exercise_type"] == kind
                    && s["mode"] == mode
                    && s["dof"] == dof
            })
            .unwrap_or_else(|| panic!("{kind} {mode} range of motion of {dof}"))
    };
    // The moved movement of the joint exercise and the SH-rhythm elevation carry it, on the
    // AssistOn-Arm's flexion_rad (anatomical already: 0 = arm hanging).
    for (kind, mode) in [
        ("shoulder_flexion_extension", "active"),
        ("shoulder_flexion_extension", "active_assisted"),
        ("sh_rhythm", "passive"),
    ] {
        let s = rom(kind, mode, "flexion_rad");
        let p = &s["prescription"];
        assert_eq!(p["movement"], "shoulder_flexion_extension", "{kind} {mode}");
        assert_eq!(p["unit"], "rad");
        assert!((p["min"].as_f64().unwrap() - min).abs() < 1e-12);
        assert!((p["max"].as_f64().unwrap() - max).abs() < 1e-12);
        assert!((p["range"].as_f64().unwrap() - (max - min)).abs() < 1e-12);
        assert_eq!(p["anatomical"]["min_rad"], p["min"]);
        let latest = s["trend"]["latest"]["value"].as_f64().unwrap();
        let share = s["trend"]["latest_of_prescription"].as_f64().unwrap();
        assert!((share - latest / (max - min)).abs() < 1e-12);
        // Next to the exercise's own reference range, which stays where it was.
        assert!(s["points"][0]["prescribed"].as_f64().unwrap() > 0.5);
    }
    // DoFs that measure no prescribed movement carry none.
    let gh = rom("sh_rhythm", "passive", "gh_z_m");
    assert!(gh.get("prescription").is_none());
    for s in series.iter().filter(|s| s["metric"] != "range_of_motion") {
        assert!(s.get("prescription").is_none(), "{}", s["metric"]);
    }
    // The summary: latest as a share of the human range, of the prescription, of the reference.
    let summary = progress["range_of_motion"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["mode"] == "active" && r["dof"] == "flexion_rad")
        .unwrap();
    let latest = summary["latest"].as_f64().unwrap();
    assert_eq!(
        summary["prescription"]["movement"],
        "shoulder_flexion_extension"
    );
    assert!(
        (summary["latest_of_prescription"].as_f64().unwrap() - latest / (max - min)).abs() < 1e-12
    );
    assert!(
        summary["latest_of_normative"].is_number() && summary["latest_of_prescribed"].is_number()
    );

    // The HTML report: the header's prescription, the table's column, the chart's line.
    let html = therapist
        .report(&patient, "format=html")
        .await
        .text()
        .await
        .unwrap();
    for needle in [
        "shoulder flexion/extension −10° to 100°",
        "elbow flexion/extension 20° to 120°",
        "Patient prescription",
        "110° (−10° to 100°)",
        "patient prescription: shoulder flexion/extension 110°",
        "Exercise reference",
    ] {
        assert!(html.contains(needle), "{needle}");
    }
    assert!(!html.contains("NaN"));
    let r = therapist.report(&patient, "format=pdf").await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(r.bytes().await.unwrap().starts_with(b"%PDF-"));

    // Cleared again: the fields go away.
    let r = patch_patient(&therapist, &patient, &json!({"prescription": null})).await;
    assert_eq!(r.status(), StatusCode::OK);
    let progress = therapist.progress(&patient, "").await;
    assert!(progress["patient"].get("prescription").is_none());
    assert!(
        progress["range_of_motion"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r.get("prescription").is_none())
    );
}

/// Assist-as-needed support in the demo data follows the simulated recovery: the demo carries
/// each session's final support level into the next session, so over four weekly sessions the
/// recovering patient's support falls well below where it starts, and below that of the same
/// patient without recovery (the support also fades for them, by the forgetting factor, until
/// their tracking error holds it up).
#[tokio::test]
async fn assist_as_needed_support_falls_as_the_demo_patient_recovers() {
    let app = spawn_app_with("assiston_arm=0,overconstrained_5dof=0").await;
    let therapist = app.therapist().await;
    let recovering = therapist.new_patient().await;
    let stalled = therapist.new_patient().await;
    let demo = PATIENTS[0];
    let no_recovery = DemoPatient {
        recovery: 0.0,
        ..demo
    };
    app.seed_sessions_of(&recovering, &demo, 4).await;
    app.seed_sessions_of(&stalled, &no_recovery, 4).await;
    let support = |progress: &Value, key: &str| -> Vec<f64> {
        progress["assistance"]["points"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p[key].as_f64().unwrap())
            .collect()
    };
    let progress = therapist.progress(&recovering, "").await;
    let (mean, last) = (support(&progress, "mean"), support(&progress, "final"));
    let control = therapist.progress(&stalled, "").await;
    let control_last = support(&control, "final");
    assert_eq!((mean.len(), control_last.len()), (4, 4));
    // Week 1 starts at full support; by week 4 the mean support is at least 0.3 lower.
    assert!(mean[0] > 0.65, "{mean:?}");
    assert!(mean[3] < mean[0] - 0.3, "mean support per week {mean:?}");
    assert!(
        mean.windows(2).all(|w| w[1] < w[0] + 0.02),
        "no rise: {mean:?}"
    );
    // Recovery, not only forgetting: the stalled patient ends well above.
    assert!(
        last[3] < control_last[3] - 0.15,
        "final support {last:?}, without recovery {control_last:?}"
    );
    let trend = &progress["assistance"]["trends"][0]["trend"];
    assert!(trend["slope_per_week"].as_f64().unwrap() < -0.05, "{trend}");
}

/// Runs a poppler tool (`pdftotext`, `pdffonts`) as `tool ARGS FILE AFTER` on `pdf`; `None`
/// where poppler is not installed (CI installs it: `.ci/run`).
fn poppler(tool: &str, args: &[&str], pdf: &[u8], after: &[&str]) -> Option<String> {
    if std::process::Command::new(tool).arg("-v").output().is_err() {
        assert!(
            std::env::var_os("CI").is_none(),
            "{tool} (poppler-utils) is required in CI: .ci/run installs it"
        );
        eprintln!("{tool} not installed: skipped");
        return None;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("report.pdf");
    std::fs::write(&file, pdf).unwrap();
    let out = std::process::Command::new(tool)
        .args(args)
        .arg(&file)
        .args(after)
        .output()
        .expect("the poppler tool runs");
    assert!(
        out.status.success() && out.stderr.is_empty(),
        "{tool}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(String::from_utf8(out.stdout).expect("UTF-8 output"))
}

/// Names in any script print (the red-team finding: Cyrillic, Arabic and CJK names came out as
/// `????`, Ł as L): the PDF embeds subset Unicode fonts, and its text, as `pdftotext` reads it
/// back through the ToUnicode maps, has each name as it was entered.
#[tokio::test]
async fn a_name_in_any_script_comes_back_out_of_the_pdf() {
    let app = spawn_app_with("assiston_arm=0,overconstrained_5dof=0").await;
    let therapist = app.therapist().await;
    for name in [
        "Łucja Wiśniewska",
        "Анна Петрова",
        "Ελένη Παπαδοπούλου",
        "محمد عبد الله",
        "שרה לוי",
        "李小龍",
        "김민준",
        "山田 はなこ",
    ] {
        let r = therapist
            .create_patient(&json!({"display_name": name, "affected_side": "left"}))
            .await;
        assert_eq!(r.status(), StatusCode::CREATED);
        let patient = body(r).await["id"].as_str().unwrap().to_owned();
        let r = therapist.report(&patient, "format=pdf").await;
        assert_eq!(r.status(), StatusCode::OK);
        let pdf = r.bytes().await.unwrap();

        let Some(text) = poppler("pdftotext", &["-enc", "UTF-8"], &pdf, &["-"]) else {
            return;
        };
        assert!(!text.contains('?'), "{name}: a ? in {text}");
        assert!(
            !text.contains('\u{FFFD}'),
            "{name}: a replacement in {text}"
        );
        // The facts line ("Patient <name>") and the footer have it.
        let lines: Vec<&str> = text.lines().filter(|l| l.contains(name)).collect();
        assert!(lines.len() >= 2, "{name} not found twice in:\n{text}");

        let Some(fonts) = poppler("pdffonts", &[], &pdf, &[]) else {
            return;
        };
        // name  type  encoding  emb sub uni  object ID: every font embedded, subset, mapped.
        let rows: Vec<&str> = fonts.lines().skip(2).collect();
        assert!(!rows.is_empty(), "{fonts}");
        for row in &rows {
            let cols: Vec<&str> = row.split_whitespace().collect();
            assert!(cols.len() >= 8, "{row}");
            let flags = &cols[cols.len() - 5..cols.len() - 2];
            assert_eq!(flags, ["yes", "yes", "yes"], "emb sub uni: {row}");
            assert!(
                row.contains("CID TrueType") && row.contains("Identity-H"),
                "{row}"
            );
            assert!(cols[0].len() > 7 && cols[0].as_bytes()[6] == b'+', "{row}");
        }
        let cjk = name.chars().any(|c| ('\u{3040}'..='\u{D7A3}').contains(&c));
        assert_eq!(fonts.contains("WenQuanYiMicroHei"), cjk, "{name}: {fonts}");
    }
}
