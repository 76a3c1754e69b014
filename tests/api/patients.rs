use exoarm_server::domain::Role;
use reqwest::StatusCode;
use serde_json::json;

use crate::helpers::{body, problem, problem_fields, spawn_app};

#[tokio::test]
async fn a_therapist_creates_and_reads_a_patient() {
    let app = spawn_app().await;
    let client = app.therapist().await;

    let r = client
        .create_patient(&json!({"display_name": "M. Yilmaz", "affected_side": "right", "upper_arm_length_m": 0.31}))
        .await;

    assert_eq!(r.status(), StatusCode::CREATED);
    let created = body(r).await;
    let id = created["id"].as_str().unwrap();
    assert_eq!(created["affected_side"], "right");
    let fetched = body(client.get(&format!("/api/v1/patients/{id}")).await).await;
    assert_eq!(fetched["display_name"], "M. Yilmaz");
    assert_eq!(fetched["upper_arm_length_m"], 0.31);
    let list = body(client.get("/api/v1/patients").await).await;
    assert_eq!(list.as_array().unwrap().len(), 1);
}

#[tokio::test]
async fn a_patient_without_affected_side_is_422_naming_the_field() {
    let app = spawn_app().await;
    let client = app.therapist().await;

    let r = client
        .create_patient(&json!({"display_name": "No Side"}))
        .await;

    let v = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(problem_fields(&v), ["affected_side"]);
    // Nothing was created.
    let list = body(client.get("/api/v1/patients").await).await;
    assert!(list.as_array().unwrap().is_empty());
}

#[tokio::test]
async fn malformed_json_is_400() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let r = client
        .http
        .post(format!("{}/api/v1/patients", client.base))
        .header("cookie", client.cookie.clone().unwrap())
        .header("content-type", "application/json")
        .body("{\"display_name\": ")
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::BAD_REQUEST).await;
}

#[tokio::test]
async fn clinicians_read_patients_but_cannot_create_them() {
    let app = spawn_app().await;
    let clinician = app.logged_in(Role::Clinician).await;
    let r = clinician
        .create_patient(&json!({"display_name": "X", "affected_side": "left"}))
        .await;
    problem(r, StatusCode::FORBIDDEN).await;
    assert_eq!(
        clinician.get("/api/v1/patients").await.status(),
        StatusCode::OK
    );
}

#[tokio::test]
async fn an_unknown_patient_is_404() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    problem(
        client.get("/api/v1/patients/pat_nope").await,
        StatusCode::NOT_FOUND,
    )
    .await;
}

/// JSON has one number type: a birth year of `1970.0` is the whole year 1970 (as JSON Schema's
/// `integer` says); an optional field given as null is absent (as the document says).
#[tokio::test]
async fn a_whole_birth_year_with_a_fraction_part_of_zero_and_null_optionals_are_accepted() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let r = client
        .create_patient(&json!({"display_name": "Ida", "affected_side": "right",
                                "birth_year": 1970.0, "height_m": null, "notes": null}))
        .await;
    assert_eq!(r.status(), StatusCode::CREATED);
    let v = body(r).await;
    assert_eq!(v["birth_year"], 1970);
    assert!(v["height_m"].is_null() && v["notes"].is_null(), "{v}");
    let p = problem(
        client
            .create_patient(
                &json!({"display_name": "Ida", "affected_side": "right", "birth_year": 1970.5}),
            )
            .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["birth_year"]);
    let p = problem(
        client
            .create_patient(&json!({"display_name": " \u{3000} ", "affected_side": "right"}))
            .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["display_name"]);
}
