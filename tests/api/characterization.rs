//! `/characterization`: the digital-twin experiments and their report. The API is tested with
//! the static experiments (milliseconds); the report runs every experiment once per app.

use exoarm_control::characterization::EXPERIMENTS;
use reqwest::StatusCode;
use serde_json::{Value, json};

use crate::helpers::{Client, body, problem, problem_fields, spawn_app};

async fn run(client: &Client, experiment: &str, params: Value) -> reqwest::Response {
    client
        .post(&format!("/api/v1/characterization/{experiment}"), &params)
        .await
}

fn number(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("a number, got {v}"))
}

fn content_type(r: &reqwest::Response) -> String {
    r.headers()["content-type"].to_str().unwrap().to_owned()
}

#[tokio::test]
async fn gravity_compensation_returns_thesis_twin_ratio_rows_and_a_plot() {
    let app = spawn_app().await;
    let c = app.therapist().await;

    let r = run(&c, "gravity_compensation", json!({})).await;
    assert_eq!(r.status(), StatusCode::OK);
    let v = body(r).await;
    assert_eq!(v["experiment"], "gravity_compensation");
    let rows = v["rows"].as_array().unwrap();
    let with_thesis: Vec<&Value> = rows.iter().filter(|r| !r["thesis"].is_null()).collect();
    assert!(!with_thesis.is_empty());
    for row in &with_thesis {
        assert!(row["name"].as_str().is_some_and(|n| !n.is_empty()));
        assert!(row["unit"].is_string());
        let (thesis, twin, ratio) = (number(&row["thesis"]), number(&row["twin"]), &row["ratio"]);
        if thesis != 0.0 {
            approx::assert_relative_eq!(number(ratio), twin / thesis, epsilon = 1e-9);
        }
    }
    let min = rows
        .iter()
        .find(|r| {
            r["name"]
                .as_str()
                .unwrap()
                .starts_with("minimum compensated share")
        })
        .expect("the thesis's row");
    assert_eq!(min["thesis"], 70.0);
    assert!(number(&min["twin"]) > 70.0);
    let plot = &v["data"]["plots"][0];
    assert_eq!(plot["kind"], "line");
    let series = &plot["series"][0];
    assert!(series["x"].as_array().unwrap().len() > 100);
    assert_eq!(
        series["x"].as_array().unwrap().len(),
        series["y"].as_array().unwrap().len()
    );
    assert_eq!(v["data"]["params"]["k1_n_per_mm"], 3.0);

    // An empty body means the defaults; parameters change the figures.
    let r = c
        .post_empty("/api/v1/characterization/gravity_compensation")
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(body(r).await["rows"], v["rows"]);
    let soft = body(
        run(
            &c,
            "gravity_compensation",
            json!({"k1_n_per_mm": 1.5, "k2_n_per_mm": 1.0}),
        )
        .await,
    )
    .await;
    assert!(number(&soft["rows"][0]["twin"]) < number(&min["twin"]) - 10.0);

    // The kinematic experiments answer in the same shape.
    for name in ["workspace", "manipulability", "rom"] {
        let r = run(&c, name, json!({})).await;
        assert_eq!(r.status(), StatusCode::OK, "{name}");
        let v = body(r).await;
        assert_eq!(v["experiment"], name);
        assert!(v["rows"].as_array().is_some_and(|r| !r.is_empty()));
        assert!(v["data"]["plots"].as_array().is_some_and(|p| !p.is_empty()));
    }
}

#[tokio::test]
async fn unknown_experiments_bad_params_and_bodies_are_problems() {
    let app = spawn_app().await;
    let c = app.therapist().await;

    let p = problem(
        run(&c, "no_such_experiment", json!({})).await,
        StatusCode::NOT_FOUND,
    )
    .await;
    assert!(p["detail"].as_str().unwrap().contains("no_such_experiment"));

    let p = problem(
        run(&c, "gravity_compensation", json!({"step_deg": -1})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["step_deg"]);
    assert!(p["detail"].as_str().unwrap().contains("step_deg"));
    let p = problem(
        run(&c, "workspace", json!({"theta_deg": "zero"})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["theta_deg"]);

    problem(run(&c, "rom", json!([1, 2])).await, StatusCode::BAD_REQUEST).await;
    let r = c
        .http
        .post(format!("{}/api/v1/characterization/rom", c.base))
        .header("cookie", c.cookie.clone().unwrap())
        .header("content-type", "application/json")
        .body("{not json")
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::BAD_REQUEST).await;
    // Parameters of another media type are a 415; the report's format may be given once.
    let r = c
        .http
        .post(format!("{}/api/v1/characterization/rom", c.base))
        .header("cookie", c.cookie.clone().unwrap())
        .header("content-type", "text/plain")
        .body("step_deg=2")
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::UNSUPPORTED_MEDIA_TYPE).await;
    let p = problem(
        c.get("/api/v1/characterization/report?format=csv&format=html")
            .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["format"]);
}

#[tokio::test]
async fn characterization_requires_a_login() {
    let app = spawn_app().await;
    let anon = app.anonymous();
    problem(
        run(&anon, "gravity_compensation", json!({})).await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
    problem(
        anon.get("/api/v1/characterization/report").await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
    problem(
        anon.get("/api/v1/characterization/report?format=csv").await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
    // Both endpoints are described.
    let doc = body(anon.get("/api/v1/openapi.json").await).await;
    for path in ["/characterization/{experiment}", "/characterization/report"] {
        assert!(doc["paths"].get(path).is_some(), "{path} is described");
    }
    assert!(doc["components"]["schemas"]["CharacterizationResult"].is_object());
}

#[tokio::test]
async fn the_report_is_html_with_svg_plots_and_csv_with_one_line_per_row() {
    let app = spawn_app().await;
    let c = app.logged_in(exoarm_server::domain::Role::Clinician).await;

    let r = c.get("/api/v1/characterization/report").await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(content_type(&r).starts_with("text/html"));
    let html = r.text().await.unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<svg"));
    assert!(!html.contains("<script"));
    for name in EXPERIMENTS {
        assert!(html.contains(&format!("<section id=\"{name}\">")), "{name}");
    }

    let r = c.get("/api/v1/characterization/report?format=csv").await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(content_type(&r).starts_with("text/csv"));
    let csv = r.text().await.unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("experiment,name,unit,thesis,twin,ratio,improved")
    );
    let lines: Vec<&str> = lines.collect();
    for line in &lines {
        let experiment = line.split(',').next().unwrap();
        assert!(EXPERIMENTS.contains(&experiment), "{line}");
    }
    // One line per row of each experiment's own table.
    for name in ["gravity_compensation", "workspace", "manipulability", "rom"] {
        let v = body(run(&c, name, json!({})).await).await;
        let rows = v["rows"].as_array().unwrap().len();
        let prefix = format!("{name},");
        assert_eq!(
            lines.iter().filter(|l| l.starts_with(&prefix)).count(),
            rows,
            "{name}"
        );
    }

    // Cached: the second request is the same page.
    let again = c
        .get("/api/v1/characterization/report")
        .await
        .text()
        .await
        .unwrap();
    assert_eq!(again, html);
    problem(
        c.get("/api/v1/characterization/report?format=pdf").await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
}
