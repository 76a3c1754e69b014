use std::f64::consts::PI;

use approx::assert_relative_eq;
use reqwest::StatusCode;
use serde_json::{Value, json};

use crate::helpers::{Client, body, problem, problem_fields, spawn_app};

async fn post_ok(client: &Client, path: &str, request: Value) -> Value {
    let r = client
        .post(&format!("/api/v1/kinematics/{path}"), &request)
        .await;
    let status = r.status();
    let v = body(r).await;
    assert_eq!(status, StatusCode::OK, "{path} {request}: {v}");
    v
}

async fn post_problem(client: &Client, path: &str, request: Value, status: StatusCode) -> Value {
    problem(
        client
            .post(&format!("/api/v1/kinematics/{path}"), &request)
            .await,
        status,
    )
    .await
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("a number, got {v}"))
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|row| row.as_array().unwrap().iter().map(f).collect())
        .collect()
}

#[tokio::test]
async fn rrp3_inverse_of_home_gives_the_home_angles_and_forward_returns() {
    let app = spawn_app().await;
    let c = app.therapist().await;

    let inv = post_ok(
        &c,
        "rrp3/inverse",
        json!({"x_m": 0.0, "z_m": 0.0, "theta_rad": 0.0}),
    )
    .await;

    let q: Vec<f64> = inv["q_rad"].as_array().unwrap().iter().map(f).collect();
    for (got, want) in q.iter().zip([PI / 3.0, PI, 5.0 * PI / 3.0]) {
        assert_relative_eq!(*got, want, epsilon = 1e-12);
    }
    for s in inv["s_m"].as_array().unwrap() {
        assert_relative_eq!(f(s), 0.20, epsilon = 1e-12);
    }
    let pose = json!({"x_m": 0.031, "z_m": -0.047, "theta_rad": 0.6});
    let inv = post_ok(&c, "rrp3/inverse", pose.clone()).await;
    let fwd = post_ok(&c, "rrp3/forward", json!({"q_rad": inv["q_rad"]})).await;
    for k in ["x_m", "z_m", "theta_rad"] {
        assert_relative_eq!(f(&fwd[k]), f(&pose[k]), epsilon = 1e-9);
    }
}

#[tokio::test]
async fn rrp3_jacobian_has_the_one_third_theta_row_at_home() {
    let app = spawn_app().await;
    let c = app.therapist().await;

    let v = post_ok(
        &c,
        "rrp3/jacobian",
        json!({"x_m": 0.0, "z_m": 0.0, "theta_rad": 0.0}),
    )
    .await;

    let j = matrix(&v["jacobian"]);
    assert_eq!(j.len(), 3);
    for x in &j[2] {
        assert_relative_eq!(*x, 1.0 / 3.0, epsilon = 1e-9);
    }
    let det = j[0][0] * (j[1][1] * j[2][2] - j[1][2] * j[2][1])
        - j[0][1] * (j[1][0] * j[2][2] - j[1][2] * j[2][0])
        + j[0][2] * (j[1][0] * j[2][1] - j[1][1] * j[2][0]);
    assert_relative_eq!(f(&v["manipulability"]), det.abs(), max_relative = 1e-9);
}

#[tokio::test]
async fn rrp3_geometry_overrides_apply_and_bad_ones_are_named() {
    let app = spawn_app().await;
    let c = app.therapist().await;

    let v = post_ok(
        &c,
        "rrp3/inverse",
        json!({"x_m": 0.0, "z_m": 0.0, "theta_rad": 0.0, "geometry": {"arm_lengths_m": [0.25, 0.25, 0.25]}}),
    )
    .await;
    assert_relative_eq!(f(&v["s_m"][0]), 0.25, epsilon = 1e-12);

    let p = post_problem(
        &c,
        "rrp3/inverse",
        json!({"x_m": 0.0, "z_m": 0.0, "theta_rad": 0.0, "geometry": {"arm_length": 0.3}}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["geometry.arm_length"]);
    let p = post_problem(
        &c,
        "rrp3/inverse",
        json!({"x_m": 0.0, "z_m": 0.0, "theta_rad": 0.0, "geometry": {"arm_lengths_m": [0.2, 0.2]}}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["geometry.arm_lengths_m"]);
}

#[tokio::test]
async fn rrp3_unreachable_or_missing_input_is_422_with_a_reason() {
    let app = spawn_app().await;
    let c = app.therapist().await;

    // The translational workspace is a disc of 120 mm radius.
    let p = post_problem(
        &c,
        "rrp3/inverse",
        json!({"x_m": 0.13, "z_m": 0.0, "theta_rad": 0.0}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert!(p["detail"].as_str().unwrap().contains("workspace"), "{p}");
    let p = post_problem(
        &c,
        "rrp3/inverse",
        json!({"x_m": 1e300, "z_m": 0.0, "theta_rad": 0.0}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert!(!p["detail"].as_str().unwrap().contains("NaN"));
    let p = post_problem(
        &c,
        "rrp3/jacobian",
        json!({"z_m": 0.0, "theta_rad": 0.0}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["x_m"]);
    let p = post_problem(
        &c,
        "rrp3/forward",
        json!({"q_rad": [1.0, "two", 3.0]}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["q_rad"]);
    // Arms that cannot close the loop.
    post_problem(
        &c,
        "rrp3/forward",
        json!({"q_rad": [0.0, 0.0, 0.0]}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
}

#[tokio::test]
async fn rrp3_workspace_is_data_a_client_can_plot() {
    let app = spawn_app().await;
    let c = app.therapist().await;

    let v = post_ok(
        &c,
        "rrp3/workspace",
        json!({"theta_rad": 0.5, "grid_n": 21}),
    )
    .await;

    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 21 * 21);
    let in_disc: Vec<&Value> = points
        .iter()
        .filter(|p| f(&p["x_m"]).hypot(f(&p["z_m"])) <= 0.12)
        .collect();
    assert!(
        in_disc.len() > 100,
        "{} grid points in the 120 mm disc",
        in_disc.len()
    );
    for p in in_disc {
        assert_eq!(p["reachable"], true, "the whole disc is reachable ({p})");
        let ratio = f(&p["manipulability_ratio"]);
        assert!(
            (0.75..=1.0 + 1e-9).contains(&ratio),
            "thesis: within 25 % of the maximum ({p})"
        );
    }
    post_problem(
        &c,
        "rrp3/workspace",
        json!({"grid_n": 100000}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
}

#[tokio::test]
async fn kinematics_need_a_login_and_a_json_body() {
    let app = spawn_app().await;
    let anon = app.anonymous();
    let r = anon
        .post(
            "/api/v1/kinematics/rrp3/inverse",
            &json!({"x_m": 0.0, "z_m": 0.0, "theta_rad": 0.0}),
        )
        .await;
    problem(r, StatusCode::UNAUTHORIZED).await;
    let c = app.therapist().await;
    let r = c.post_empty("/api/v1/kinematics/rrp3/inverse").await;
    problem(r, StatusCode::BAD_REQUEST).await;
}

/// R · Rᵀ = I and det R = 1, to `eps`.
fn assert_rotation(r: &[Vec<f64>], eps: f64) {
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
            assert_relative_eq!(dot, if i == j { 1.0 } else { 0.0 }, epsilon = eps);
        }
    }
}

fn rot_zyx(omega: f64, epsilon: f64, phi: f64) -> [[f64; 3]; 3] {
    let (so, co) = omega.sin_cos();
    let (se, ce) = epsilon.sin_cos();
    let (sp, cp) = phi.sin_cos();
    [
        [co * ce, co * se * sp - so * cp, co * se * cp + so * sp],
        [so * ce, so * se * sp + co * cp, so * se * cp - co * sp],
        [-se, ce * sp, ce * cp],
    ]
}

#[tokio::test]
async fn schmidt_forward_follows_eqs_14_15_with_the_device_link_lengths() {
    let app = spawn_app().await;
    let c = app.therapist().await;
    let device = c.device(&c.device_of("assiston_arm").await).await;
    let c3 = f(&device["geometry"]["schmidt"]["c3_m"]);
    let c4 = f(&device["geometry"]["schmidt"]["c4_m"]);
    // (y, z) are measured from the centre of the 48 mm working circle, which sits at
    // max(c3, c4) along y from the links' origin (the offsets of eq. 13).
    let centre = c3.max(c4);
    let (s1, s2) = (0.5_f64, -1.2_f64);
    let (y, z) = (
        c3 * s1.cos() + c4 * s2.cos() - centre,
        c3 * s1.sin() + c4 * s2.sin(),
    );
    assert!(
        (y * y + z * z).sqrt() < 0.024,
        "test pose inside the workspace"
    );

    let v = post_ok(
        &c,
        "schmidt/forward",
        json!({"sigma_rad": [s1, s2], "alpha3_rad": 0.4}),
    )
    .await;

    assert_relative_eq!(f(&v["y_m"]), y, epsilon = 1e-12);
    assert_relative_eq!(f(&v["z_m"]), z, epsilon = 1e-12);
    assert_relative_eq!(f(&v["alpha3_rad"]), 0.4, epsilon = 1e-12);
    let j = matrix(&v["jacobian"]);
    assert_relative_eq!(j[0][0], -c3 * s1.sin(), epsilon = 1e-12);
    assert_relative_eq!(j[1][1], c4 * s2.cos(), epsilon = 1e-12);
    assert_eq!(j[2], [0.0, 0.0, 1.0]);
    // Fully stretched links put the elbow far outside the 48 mm circle.
    post_problem(
        &c,
        "schmidt/forward",
        json!({"sigma_rad": [0.0, 0.0], "alpha3_rad": 0.0}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
}

#[tokio::test]
async fn wrist_forward_returns_a_rotation_and_consistent_euler_angles() {
    let app = spawn_app().await;
    let c = app.therapist().await;

    let v = post_ok(&c, "wrist/forward", json!({"gamma_rad": [0.3, -0.4, 0.2]})).await;

    let r = matrix(&v["rotation"]);
    assert_rotation(&r, 1e-12);
    let e = &v["euler_zyx_rad"];
    let rebuilt = rot_zyx(f(&e["omega"]), f(&e["epsilon"]), f(&e["phi"]));
    for i in 0..3 {
        for j in 0..3 {
            assert_relative_eq!(rebuilt[i][j], r[i][j], epsilon = 1e-9);
        }
    }
    // H_R_J = Rx(g1) Ry(g2 + pi/2) Rx(g3): at zero it is Ry(pi/2).
    let v = post_ok(&c, "wrist/forward", json!({"gamma_rad": [0.0, 0.0, 0.0]})).await;
    let r = matrix(&v["rotation"]);
    let expected = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]];
    for i in 0..3 {
        for j in 0..3 {
            assert_relative_eq!(r[i][j], expected[i][j], epsilon = 1e-12);
        }
    }
    let p = post_problem(
        &c,
        "wrist/forward",
        json!({"gamma_rad": [0.0, 0.0]}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["gamma_rad"]);
}

#[tokio::test]
async fn arm_forward_inverse_and_jacobian_agree() {
    let app = spawn_app().await;
    let c = app.therapist().await;
    let joints = json!({"abduction_rad": 0.3, "flexion_rad": 0.5, "elbow_rad": 1.1, "gh_x_m": 0.01, "pronation_rad": 0.2});

    let pose = post_ok(&c, "arm/forward", json!({"joints": joints})).await;
    assert_rotation(&matrix(&pose["rotation"]), 1e-12);
    let jac = post_ok(&c, "arm/jacobian", json!({"joints": joints})).await;
    let j = matrix(&jac["jacobian"]);
    assert_eq!(j.len(), 6);
    assert!(j.iter().all(|row| row.len() == 11));

    let seed =
        json!({"abduction_rad": 0.25, "flexion_rad": 0.45, "elbow_rad": 1.0, "pronation_rad": 0.1});
    let inv = post_ok(
        &c,
        "arm/inverse",
        json!({"position_m": pose["position_m"], "rotation": pose["rotation"], "seed": seed}),
    )
    .await;
    assert!(f(&inv["residual"]) < 1e-8, "{inv}");
    assert!(inv["iterations"].as_u64().unwrap() >= 1);
    let again = post_ok(&c, "arm/forward", json!({"joints": inv["joints"]})).await;
    for k in 0..3 {
        assert_relative_eq!(
            f(&again["position_m"][k]),
            f(&pose["position_m"][k]),
            epsilon = 1e-8
        );
    }

    let p = post_problem(
        &c,
        "arm/forward",
        json!({"joints": {"knee_rad": 0.1}}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["joints.knee_rad"]);
    let p = post_problem(
        &c,
        "arm/forward",
        json!({"joints": {"elbow_rad": 9.0}}),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["joints.elbow_rad"]);
    let bad_rotation = json!({"position_m": [0.1, 0.2, 0.3], "rotation": [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]]});
    let p = post_problem(
        &c,
        "arm/inverse",
        bad_rotation,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["rotation"]);
    // Far out of reach: no solution, a reason, no NaN.
    let far = json!({"position_m": [5.0, 5.0, 5.0], "rotation": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]});
    post_problem(&c, "arm/inverse", far, StatusCode::UNPROCESSABLE_ENTITY).await;
}

#[tokio::test]
async fn oc5_inverse_closes_every_leg_at_the_neutral_pose() {
    let app = spawn_app().await;
    let c = app.therapist().await;
    // Neutral: shoulder flexion 30°, elbow 90° (psi = pi - elbow), nothing else.
    let request = json!({"upper": {"zeta_rad": 0.0, "psi_rad": PI / 2.0, "xi_rad": 0.0},
                         "lower": {"varphi_rad": 0.0, "sigma_rad": PI / 6.0}});

    let v = post_ok(&c, "oc5/inverse", request).await;

    assert_eq!(v["singular"], false);
    for side in ["upper", "lower"] {
        assert!(f(&v[side]["jacobian_det"]).abs() > 0.0);
    }
    for key in [
        ("upper", "v"),
        ("upper", "w"),
        ("lower", "p"),
        ("lower", "r"),
    ] {
        for vector in v[key.0][key.1].as_array().unwrap() {
            let n: f64 = vector
                .as_array()
                .unwrap()
                .iter()
                .map(|x| f(x).powi(2))
                .sum::<f64>()
                .sqrt();
            assert_relative_eq!(n, 1.0, epsilon = 1e-9);
        }
    }
    assert_eq!(v["upper"]["theta1_rad"].as_array().unwrap().len(), 3);
    assert_eq!(v["lower"]["phi2_rad"].as_array().unwrap().len(), 3);
    let p = post_problem(&c, "oc5/inverse", json!({"upper": {"zeta_rad": 0.0, "xi_rad": 0.0}, "lower": {"varphi_rad": 0.0, "sigma_rad": 0.5}}), StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(problem_fields(&p), ["upper.psi_rad"]);
}

#[tokio::test]
async fn oc5_workspace_reproduces_the_thesis_claims() {
    let app = spawn_app().await;
    let c = app.therapist().await;

    let v = post_ok(&c, "oc5/workspace", json!({"step_deg": 1.0})).await;

    let range = |name: &str| {
        let m = v["movements"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["name"] == name)
            .unwrap_or_else(|| panic!("{name} in {v}"));
        (f(&m["min_rad"]).to_degrees(), f(&m["max_rad"]).to_degrees())
    };
    let (_, elbow_max) = range("elbow_rad");
    assert!(
        elbow_max >= 150.0,
        "elbow flexion up to 150° (001 §4): {elbow_max}"
    );
    let (ie_min, ie_max) = range("ie_rotation_rad");
    assert!(
        ie_max - ie_min >= 90.0,
        "internal/external rotation 90°: {ie_min}..{ie_max}"
    );
    let (fl_min, fl_max) = range("shoulder_flexion_rad");
    assert!(
        fl_min <= 0.0 && fl_max >= 90.0,
        "shoulder flexion 0..90°: {fl_min}..{fl_max}"
    );
}

#[tokio::test]
async fn both_devices_map_dofs_to_actuators_and_back_through_one_endpoint() {
    let app = spawn_app().await;
    let c = app.therapist().await;
    for (model, dofs) in [
        (
            "assiston_arm",
            json!({"gh_x_m": 0.02, "gh_z_m": -0.01, "flexion_rad": 0.3}),
        ),
        (
            "overconstrained_5dof",
            json!({"shoulder_flexion_rad": 0.55, "elbow_rad": 1.6, "ie_rotation_rad": -0.1}),
        ),
    ] {
        let id = c.device_of(model).await;
        let r = c
            .post(
                &format!("/api/v1/devices/{id}/kinematics/inverse"),
                &json!({"dofs": dofs}),
            )
            .await;
        assert_eq!(r.status(), StatusCode::OK, "{model}");
        let actuators = body(r).await["actuators"].clone();
        assert!(
            actuators.as_object().unwrap().len() >= 5,
            "{model}: {actuators}"
        );
        let r = c
            .post(
                &format!("/api/v1/devices/{id}/kinematics/forward"),
                &json!({"actuators": actuators, "seed": dofs}),
            )
            .await;
        assert_eq!(r.status(), StatusCode::OK, "{model}");
        let back = body(r).await["dofs"].clone();
        for (name, value) in dofs.as_object().unwrap() {
            assert_relative_eq!(f(&back[name]), f(value), epsilon = 1e-8);
        }
    }
    let id = c.device_of("assiston_arm").await;
    let p = problem(
        c.post(
            &format!("/api/v1/devices/{id}/kinematics/inverse"),
            &json!({"dofs": {"gh_x_m": 0.5}}),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["dofs.gh_x_m"]);
    let id = c.device_of("overconstrained_5dof").await;
    let p = problem(
        c.post(
            &format!("/api/v1/devices/{id}/kinematics/inverse"),
            &json!({"dofs": {"knee_rad": 0.1}}),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["dofs.knee_rad"]);
}

/// A value the document gives as a bound is accepted at the bound: JSON numbers are read
/// exactly (serde_json's `float_roundtrip`), not one ulp off.
#[tokio::test]
async fn a_joint_at_its_documented_limit_is_accepted() {
    let app = spawn_app().await;
    let c = app.therapist().await;
    let doc = body(app.anonymous().get("/api/v1/openapi.json").await).await;
    let joints = &doc["paths"]["/kinematics/arm/forward"]["post"]["requestBody"]["content"]["application/json"]
        ["schema"]["properties"]["joints"]["properties"];
    let max = &joints["wrist_flexion_rad"]["maximum"];
    assert!(max.is_number(), "{joints}");
    // Sent as the document's own text, e.g. 0.9424777960769379.
    let request = format!(r#"{{"joints": {{"wrist_flexion_rad": {max}}}}}"#);
    let r = c
        .http
        .post(format!("{}/api/v1/kinematics/arm/forward", c.base))
        .header("cookie", c.cookie.clone().unwrap())
        .header("content-type", "application/json")
        .body(request)
        .send()
        .await
        .unwrap();
    let status = r.status();
    assert_eq!(status, StatusCode::OK, "{}", r.text().await.unwrap());
}
