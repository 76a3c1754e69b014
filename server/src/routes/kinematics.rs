//! `/kinematics/*`: the control core's kinematics for researchers and the dashboard.
//!
//! Every endpoint takes JSON in SI units and an optional `geometry` object whose
//! keys override the device defaults (unknown keys and wrong shapes are 422).
//! Unreachable, singular or non-finite input is 422 with the reason; a response
//! never contains NaN.

use axum::routing::post;
use axum::{Json, Router};
use exoarm_control::kinematics::{KinematicsError, arm, oc5, rrp3, schmidt, wrist};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};

use crate::auth::CurrentUser;
use crate::error::{ApiError, ApiResult, FieldProblem};
use crate::json::{Fields, JsonObject, merge_overrides};
use crate::routes::schema;
use crate::state::AppState;

mod types;
pub use types::*;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/kinematics/rrp3/inverse", post(rrp3_inverse))
        .route("/kinematics/rrp3/forward", post(rrp3_forward))
        .route("/kinematics/rrp3/jacobian", post(rrp3_jacobian))
        .route("/kinematics/rrp3/workspace", post(rrp3_workspace))
        .route("/kinematics/schmidt/forward", post(schmidt_forward))
        .route("/kinematics/wrist/forward", post(wrist_forward))
        .route("/kinematics/arm/forward", post(arm_forward))
        .route("/kinematics/arm/inverse", post(arm_inverse))
        .route("/kinematics/arm/jacobian", post(arm_jacobian))
        .route("/kinematics/arm/workspace", post(arm_workspace))
        .route("/kinematics/oc5/inverse", post(oc5_inverse))
        .route("/kinematics/oc5/workspace", post(oc5_workspace))
}

/// A kinematic failure as the API reports it: 422 naming the input where there is one.
pub(super) fn kin_error(e: KinematicsError) -> ApiError {
    match e {
        KinematicsError::NonFinite { field } => ApiError::field(field, e.to_string()),
        KinematicsError::InvalidGeometry { field } => {
            ApiError::field(format!("geometry.{field}"), e.to_string())
        }
        other => ApiError::Unprocessable(other.to_string()),
    }
}

/// Refuses to answer with a non-finite number (defence in depth: JSON has no NaN).
fn finite(values: impl IntoIterator<Item = f64>) -> ApiResult<()> {
    if values.into_iter().all(f64::is_finite) {
        Ok(())
    } else {
        Err(ApiError::Unprocessable(
            "the result is not finite here (numerically singular)".into(),
        ))
    }
}

/// The default geometry of a mechanism with the request's `geometry` overrides applied.
fn geometry<T: Serialize + DeserializeOwned>(
    default: T,
    body: &Map<String, Value>,
) -> ApiResult<T> {
    let Some(overrides) = body.get("geometry").filter(|v| !v.is_null()) else {
        return Ok(default);
    };
    let Value::Object(overrides) = overrides else {
        return Err(ApiError::field("geometry", "must be an object"));
    };
    let mut value = serde_json::to_value(&default).map_err(|e| ApiError::Internal(e.into()))?;
    let mut problems = Vec::new();
    merge_overrides(&mut value, overrides, "geometry", &mut problems);
    if !problems.is_empty() {
        return Err(ApiError::Validation(problems));
    }
    serde_json::from_value(value).map_err(|e| ApiError::field("geometry", e.to_string()))
}

fn matrix_rows<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R)
        .map(|i| (0..C).map(|j| m[(i, j)]).collect())
        .collect()
}

fn pose_fields(f: &mut Fields<'_>) -> Option<rrp3::TaskPose> {
    let x = f.required_f64("x_m");
    let z = f.required_f64("z_m");
    let theta = f.required_f64("theta_rad");
    Some(rrp3::TaskPose {
        x_m: x?,
        z_m: z?,
        theta_rad: theta?,
    })
}

/// 3RRP inverse kinematics (closed form)
#[utoipa::path(post, path = "/kinematics/rrp3/inverse", request_body(content = inline(Rrp3Pose), example = json!(schema::kinematics_example("rrp3/inverse"))),
    responses((status = 200, description = "OK", body = Rrp3Joints), (status = 401)))]
pub(super) async fn rrp3_inverse(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Rrp3Joints>> {
    let g = geometry(rrp3::Rrp3Geometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let pose = pose_fields(&mut f);
    let pose = f.finish(pose)?;
    let j = rrp3::inverse(&g, &pose).map_err(kin_error)?;
    finite(j.q_rad.iter().chain(&j.s_m).copied())?;
    Ok(Json(Rrp3Joints {
        q_rad: j.q_rad,
        s_m: j.s_m,
    }))
}

/// 3RRP forward kinematics (closed form)
#[utoipa::path(post, path = "/kinematics/rrp3/forward", request_body(content = inline(Rrp3ForwardRequest), example = json!(schema::kinematics_example("rrp3/forward"))),
    responses((status = 200, description = "OK", body = Rrp3Forward), (status = 401)))]
pub(super) async fn rrp3_forward(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Rrp3Forward>> {
    let g = geometry(rrp3::Rrp3Geometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let q = f.required_f64_array::<3>("q_rad");
    let q = f.finish(q)?;
    let (pose, s) = rrp3::forward(&g, q).map_err(kin_error)?;
    finite([pose.x_m, pose.z_m, pose.theta_rad].into_iter().chain(s))?;
    Ok(Json(Rrp3Forward {
        s_m: s,
        theta_rad: pose.theta_rad,
        x_m: pose.x_m,
        z_m: pose.z_m,
    }))
}

/// 3RRP Jacobian d(x,z,theta)/d(q1..q3), |det J| and singularity distance
#[utoipa::path(post, path = "/kinematics/rrp3/jacobian", request_body(content = inline(Rrp3Pose), example = json!(schema::kinematics_example("rrp3/jacobian"))),
    responses((status = 200, description = "OK", body = Rrp3Jacobian), (status = 401)))]
pub(super) async fn rrp3_jacobian(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Rrp3Jacobian>> {
    let g = geometry(rrp3::Rrp3Geometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let pose = pose_fields(&mut f);
    let pose = f.finish(pose)?;
    rrp3::check_workspace(&g, &pose).map_err(kin_error)?;
    let jac = rrp3::jacobian(&g, &pose).map_err(kin_error)?;
    let manipulability = rrp3::manipulability(&jac);
    let distance = rrp3::singularity_distance(&g, &pose).map_err(kin_error)?;
    finite(jac.iter().copied().chain([manipulability, distance]))?;
    Ok(Json(Rrp3Jacobian {
        jacobian: matrix_rows(&jac),
        manipulability,
        singularity_distance: distance,
    }))
}

/// 3RRP translational workspace and manipulability ratio on a grid (Fig. 4.1a, 4.2)
#[utoipa::path(post, path = "/kinematics/rrp3/workspace", request_body(content = inline(Rrp3WorkspaceRequest)),
    responses((status = 200, description = "OK", body = Rrp3Workspace), (status = 401)))]
pub(super) async fn rrp3_workspace(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Rrp3Workspace>> {
    let g = geometry(rrp3::Rrp3Geometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let theta = f.optional_f64("theta_rad").unwrap_or(0.0);
    let grid_n = f.optional_f64("grid_n").unwrap_or(41.0);
    if !(3.0..=201.0).contains(&grid_n) || grid_n.fract() != 0.0 {
        f.problem("grid_n", "must be a whole number from 3 to 201");
    }
    f.finish(Some(()))?;
    let points = rrp3::translational_workspace(&g, theta, grid_n as usize);
    Ok(Json(Rrp3Workspace {
        grid_n: grid_n as usize,
        points: as_json(points)?,
        theta_rad: theta,
    }))
}

/// Schmidt coupling: elbow translation and its Jacobian
#[utoipa::path(post, path = "/kinematics/schmidt/forward", request_body(content = inline(SchmidtRequest), example = json!(schema::kinematics_example("schmidt/forward"))),
    responses((status = 200, description = "OK", body = SchmidtForward), (status = 401)))]
pub(super) async fn schmidt_forward(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<SchmidtForward>> {
    let g = geometry(schmidt::SchmidtGeometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let sigma = f.required_f64_array::<2>("sigma_rad");
    let alpha3 = f.required_f64("alpha3_rad");
    let (sigma, alpha3) = f.finish(sigma.zip(alpha3))?;
    let pose = schmidt::forward(&g, sigma, alpha3).map_err(kin_error)?;
    let jac = schmidt::jacobian(&g, sigma, alpha3).map_err(kin_error)?;
    finite(
        [pose.y_m, pose.z_m, pose.alpha3_rad]
            .into_iter()
            .chain(jac.iter().copied()),
    )?;
    Ok(Json(SchmidtForward {
        alpha3_rad: pose.alpha3_rad,
        jacobian: matrix_rows(&jac),
        y_m: pose.y_m,
        z_m: pose.z_m,
    }))
}

/// Forearm–wrist module orientation and Z-Y-X Euler angles
#[utoipa::path(post, path = "/kinematics/wrist/forward", request_body(content = inline(WristRequest)),
    responses((status = 200, description = "OK", body = WristForward), (status = 401)))]
pub(super) async fn wrist_forward(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<WristForward>> {
    let mut f = Fields::new(&body);
    let gamma = f.required_f64_array::<3>("gamma_rad");
    let gamma = f.finish(gamma)?;
    let r = wrist::rotation(gamma).map_err(kin_error)?;
    let e = wrist::euler_zyx(&r);
    let jw = wrist::angular_velocity_jacobian(gamma).map_err(kin_error)?;
    finite(
        r.iter()
            .chain(jw.iter())
            .copied()
            .chain([e.omega, e.epsilon, e.phi]),
    )?;
    Ok(Json(WristForward {
        angular_velocity_jacobian: matrix_rows(&jw),
        euler_zyx_rad: EulerZyx {
            epsilon: e.epsilon,
            omega: e.omega,
            phi: e.phi,
        },
        rotation: matrix_rows(&r),
    }))
}

/// `{"dof": value}` → the arm's joint vector; missing joints take the home value.
fn arm_joints(
    f: &mut Fields<'_>,
    key: &str,
    g: &arm::ArmGeometry,
    required: bool,
) -> Option<[f64; arm::ARM_JOINTS]> {
    let mut q = arm::home(g);
    let Some(map) = f.optional_object(key) else {
        if required {
            f.problem(key, "is required");
            return None;
        }
        return Some(q);
    };
    let limits = arm::joint_limits(g);
    let mut ok = true;
    for (name, value) in map {
        let field = format!("{key}.{name}");
        let Some(i) = arm::ARM_JOINT_NAMES.iter().position(|n| n == name) else {
            f.problem(
                &field,
                format!("unknown joint; one of {}", arm::ARM_JOINT_NAMES.join(", ")),
            );
            ok = false;
            continue;
        };
        match value.as_f64().filter(|v| v.is_finite()) {
            Some(v) if (limits[i].0..=limits[i].1).contains(&v) => q[i] = v,
            Some(_) => {
                f.problem(
                    &field,
                    format!("must be within {} .. {}", limits[i].0, limits[i].1),
                );
                ok = false;
            }
            None => {
                f.problem(&field, "must be a finite number");
                ok = false;
            }
        }
    }
    ok.then_some(q)
}

fn joints_by_name(q: &[f64; arm::ARM_JOINTS]) -> std::collections::BTreeMap<&'static str, f64> {
    arm::ARM_JOINT_NAMES
        .iter()
        .copied()
        .zip(q.iter().copied())
        .collect()
}

/// A serialized value of the control core, its keys in alphabetical order (as always sent).
fn as_json(value: impl Serialize) -> ApiResult<Value> {
    serde_json::to_value(value).map_err(|e| ApiError::Internal(e.into()))
}

/// Whole AssistOn-Arm chain: hand position and orientation
#[utoipa::path(post, path = "/kinematics/arm/forward", request_body(content = inline(ArmJointsRequest)),
    responses((status = 200, description = "OK", body = ArmPoseView), (status = 401)))]
pub(super) async fn arm_forward(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<ArmPoseView>> {
    let g = geometry(arm::ArmGeometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let q = arm_joints(&mut f, "joints", &g, true);
    let q = f.finish(q)?;
    let pose = arm::forward(&g, &q).map_err(kin_error)?;
    finite(pose.position_m.iter().chain(pose.rotation.iter()).copied())?;
    Ok(Json(ArmPoseView {
        position_m: [pose.position_m.x, pose.position_m.y, pose.position_m.z],
        rotation: matrix_rows(&pose.rotation),
    }))
}

/// Whole-arm 6×11 Jacobian (rows vx vy vz wx wy wz)
#[utoipa::path(post, path = "/kinematics/arm/jacobian", request_body(content = inline(ArmJointsRequest)),
    responses((status = 200, description = "OK", body = ArmJacobian), (status = 401)))]
pub(super) async fn arm_jacobian(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<ArmJacobian>> {
    let g = geometry(arm::ArmGeometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let q = arm_joints(&mut f, "joints", &g, true);
    let q = f.finish(q)?;
    let jac = arm::jacobian(&g, &q).map_err(kin_error)?;
    finite(jac.iter().copied())?;
    Ok(Json(ArmJacobian {
        columns: arm::ARM_JOINT_NAMES.to_vec(),
        jacobian: matrix_rows(&jac),
        rows: ARM_JACOBIAN_ROWS.to_vec(),
    }))
}

/// A rotation matrix given by a client: orthonormal with determinant +1 (to 1e-6).
fn rotation_field(f: &mut Fields<'_>, key: &str) -> Option<Matrix3<f64>> {
    let rows = f.required_matrix::<3, 3>(key)?;
    let r = Matrix3::from_fn(|i, j| rows[i][j]);
    let orthonormal = (r.transpose() * r - Matrix3::identity()).amax() < 1e-6;
    if !orthonormal || (r.determinant() - 1.0).abs() > 1e-6 {
        f.problem(
            key,
            "must be a rotation matrix (orthonormal, determinant +1, to 1e-6)",
        );
        return None;
    }
    Some(r)
}

/// Whole-arm numeric inverse (damped least squares, joint limits respected)
#[utoipa::path(post, path = "/kinematics/arm/inverse", request_body(content = inline(ArmInverseRequest), example = json!(schema::kinematics_example("arm/inverse"))),
    responses((status = 200, description = "OK", body = ArmInverse), (status = 401)))]
pub(super) async fn arm_inverse(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<ArmInverse>> {
    let g = geometry(arm::ArmGeometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let position = f.required_f64_array::<3>("position_m");
    let rotation = rotation_field(&mut f, "rotation");
    let seed = arm_joints(&mut f, "seed", &g, false);
    let (target, seed) = f.finish(position.zip(rotation).zip(seed).map(|((p, r), s)| {
        (
            arm::ArmPose {
                position_m: Vector3::from(p),
                rotation: r,
            },
            s,
        )
    }))?;
    let options = arm::ArmInverseOptions::default();
    // Up to a few hundred damped least-squares iterations: keep them off the async workers.
    let solved = tokio::task::spawn_blocking(move || arm::inverse(&g, &target, &seed, &options))
        .await
        .map_err(|e| ApiError::Internal(e.into()))?
        .map_err(kin_error)?;
    finite(solved.joints.iter().copied().chain([solved.residual]))?;
    Ok(Json(ArmInverse {
        iterations: solved.iterations,
        joints: joints_by_name(&solved.joints),
        residual: solved.residual,
    }))
}

/// Hand workspace by sampling joint space
#[utoipa::path(post, path = "/kinematics/arm/workspace", request_body(content = inline(ArmWorkspaceRequest)),
    responses((status = 200, description = "OK", body = ArmWorkspace), (status = 401)))]
pub(super) async fn arm_workspace(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<ArmWorkspace>> {
    let g = geometry(arm::ArmGeometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let samples = f.optional_f64("samples").unwrap_or(2000.0);
    if !(1.0..=20000.0).contains(&samples) || samples.fract() != 0.0 {
        f.problem("samples", "must be a whole number from 1 to 20000");
    }
    let seed = f.optional_f64("seed").unwrap_or(1.0);
    if !(0.0..=9.0e15).contains(&seed) || seed.fract() != 0.0 {
        f.problem("seed", "must be a whole number from 0 to 9e15");
    }
    f.finish(Some(()))?;
    let points =
        tokio::task::spawn_blocking(move || arm::hand_workspace(&g, samples as usize, seed as u64))
            .await
            .map_err(|e| ApiError::Internal(e.into()))?;
    Ok(Json(ArmWorkspace {
        samples: points.len(),
        points_m: points,
    }))
}

/// Overconstrained 5-DoF manipulator: inverse kinematics of both spherical manipulators
#[utoipa::path(post, path = "/kinematics/oc5/inverse", request_body(content = inline(Oc5Request)),
    responses((status = 200, description = "OK", body = Oc5Inverse), (status = 401)))]
pub(super) async fn oc5_inverse(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Oc5Inverse>> {
    let g = geometry(oc5::Oc5Geometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let empty = Map::new();
    let upper = f.optional_object("upper");
    let lower = f.optional_object("lower");
    if upper.is_none() {
        f.problem("upper", "is required");
    }
    if lower.is_none() {
        f.problem("lower", "is required");
    }
    let mut uf = Fields::new(upper.unwrap_or(&empty));
    let zeta = uf.required_f64("zeta_rad");
    let psi = uf.required_f64("psi_rad");
    let xi = uf.required_f64("xi_rad");
    let mut lf = Fields::new(lower.unwrap_or(&empty));
    let varphi = lf.required_f64("varphi_rad");
    let sigma = lf.required_f64("sigma_rad");
    let mut problems = f.into_problems();
    if upper.is_some() {
        problems.extend(
            uf.into_problems()
                .into_iter()
                .map(|p| FieldProblem::new(format!("upper.{}", p.field), p.message)),
        );
    }
    if lower.is_some() {
        problems.extend(
            lf.into_problems()
                .into_iter()
                .map(|p| FieldProblem::new(format!("lower.{}", p.field), p.message)),
        );
    }
    let (Some(zeta_rad), Some(psi_rad), Some(xi_rad), Some(varphi_rad), Some(sigma_rad)) =
        (zeta, psi, xi, varphi, sigma)
    else {
        return Err(ApiError::Validation(problems));
    };
    if !problems.is_empty() {
        return Err(ApiError::Validation(problems));
    }
    let up = oc5::UpperPose {
        zeta_rad,
        psi_rad,
        xi_rad,
    };
    let lp = oc5::LowerPose {
        varphi_rad,
        sigma_rad,
    };
    let u = oc5::upper_inverse(&g, &up).map_err(kin_error)?;
    let l = oc5::lower_inverse(&g, &lp, &u.theta1_rad).map_err(kin_error)?;
    let flat = |m: &[[f64; 3]; 3]| m.iter().flatten().copied().collect::<Vec<_>>();
    finite(
        u.theta1_rad
            .iter()
            .chain(&u.theta2_rad)
            .chain(&l.phi1_rad)
            .chain(&l.phi2_rad)
            .copied()
            .chain(flat(&u.v))
            .chain(flat(&u.w))
            .chain(flat(&l.p))
            .chain(flat(&l.r))
            .chain([u.jacobian_det, l.jacobian_det]),
    )?;
    Ok(Json(Oc5Inverse {
        lower: Oc5Lower {
            jacobian_det: l.jacobian_det,
            p: l.p,
            phi1_rad: l.phi1_rad,
            phi2_rad: l.phi2_rad,
            r: l.r,
        },
        singular: oc5::is_singular(&g, u.jacobian_det, l.jacobian_det),
        upper: Oc5Upper {
            jacobian_det: u.jacobian_det,
            theta1_rad: u.theta1_rad,
            theta2_rad: u.theta2_rad,
            v: u.v,
            w: u.w,
        },
    }))
}

/// Overconstrained 5-DoF manipulator: reachable range of each exercise movement
#[utoipa::path(post, path = "/kinematics/oc5/workspace", request_body(content = inline(Oc5WorkspaceRequest)),
    responses((status = 200, description = "OK", body = Oc5Workspace), (status = 401)))]
pub(super) async fn oc5_workspace(
    _u: CurrentUser,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Oc5Workspace>> {
    let g = geometry(oc5::Oc5Geometry::default(), &body)?;
    let mut f = Fields::new(&body);
    let step_deg = f.optional_f64("step_deg").unwrap_or(1.0);
    if !(0.1..=10.0).contains(&step_deg) {
        f.problem("step_deg", "must be between 0.1 and 10 degrees");
    }
    f.finish(Some(()))?;
    let sweep =
        tokio::task::spawn_blocking(move || oc5::workspace_sweep(&g, step_deg.to_radians()))
            .await
            .map_err(|e| ApiError::Internal(e.into()))?;
    Ok(Json(Oc5Workspace(as_json(sweep)?)))
}
