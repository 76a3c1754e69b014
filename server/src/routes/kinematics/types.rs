//! The request and response bodies of `/kinematics/*`. A request type is the schema of what
//! its handler reads with `Fields` (every optional field may be null: absent); the fields of a
//! response type are in alphabetical order, the order in which they have always been sent.

#![allow(dead_code)] // the request types are schemas: the handlers read bodies with `Fields`

use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::Value;
use utoipa::ToSchema;

use crate::routes::schema;

/// The rows of the whole arm's Jacobian: linear then angular velocity.
pub const ARM_JACOBIAN_ROWS: [&str; 6] = ["vx", "vy", "vz", "wx", "wy", "wz"];

// ---- requests ----

/// A 3RRP task pose.
#[derive(Debug, ToSchema)]
pub struct Rrp3Pose {
    pub x_m: f64,
    pub z_m: f64,
    pub theta_rad: f64,
    #[schema(schema_with = schema::rrp3_geometry)]
    pub geometry: Option<Value>,
}

#[derive(Debug, ToSchema)]
pub struct Rrp3ForwardRequest {
    #[schema(schema_with = schema::vec3)]
    pub q_rad: [f64; 3],
    #[schema(schema_with = schema::rrp3_geometry)]
    pub geometry: Option<Value>,
}

#[derive(Debug, ToSchema)]
pub struct Rrp3WorkspaceRequest {
    /// default 0
    pub theta_rad: Option<f64>,
    /// grid points per axis (default 41)
    #[schema(minimum = 3, maximum = 201)]
    pub grid_n: Option<i64>,
    #[schema(schema_with = schema::rrp3_geometry)]
    pub geometry: Option<Value>,
}

#[derive(Debug, ToSchema)]
pub struct SchmidtRequest {
    #[schema(schema_with = schema::vec2)]
    pub sigma_rad: [f64; 2],
    pub alpha3_rad: f64,
    #[schema(schema_with = schema::schmidt_geometry)]
    pub geometry: Option<Value>,
}

#[derive(Debug, ToSchema)]
pub struct WristRequest {
    #[schema(schema_with = schema::vec3)]
    pub gamma_rad: [f64; 3],
}

#[derive(Debug, ToSchema)]
pub struct ArmJointsRequest {
    #[schema(schema_with = schema::arm_joints)]
    pub joints: BTreeMap<String, f64>,
    #[schema(schema_with = schema::arm_geometry)]
    pub geometry: Option<Value>,
}

#[derive(Debug, ToSchema)]
pub struct ArmInverseRequest {
    #[schema(schema_with = schema::vec3)]
    pub position_m: [f64; 3],
    /// a rotation matrix (orthonormal, determinant +1, to 1e-6), row by row
    #[schema(schema_with = schema::matrix3)]
    pub rotation: Vec<Vec<f64>>,
    #[schema(schema_with = schema::arm_seed)]
    pub seed: Option<BTreeMap<String, f64>>,
    #[schema(schema_with = schema::arm_geometry)]
    pub geometry: Option<Value>,
}

#[derive(Debug, ToSchema)]
pub struct ArmWorkspaceRequest {
    /// default 2000
    #[schema(minimum = 1, maximum = 20000)]
    pub samples: Option<i64>,
    /// of the sampling (default 1)
    #[schema(minimum = 0, maximum = 9_000_000_000_000_000_i64)]
    pub seed: Option<i64>,
    #[schema(schema_with = schema::arm_geometry)]
    pub geometry: Option<Value>,
}

#[derive(Debug, ToSchema)]
pub struct Oc5Request {
    pub upper: Oc5UpperPose,
    pub lower: Oc5LowerPose,
    #[schema(schema_with = schema::oc5_geometry)]
    pub geometry: Option<Value>,
}

#[derive(Debug, ToSchema)]
pub struct Oc5UpperPose {
    pub zeta_rad: f64,
    pub psi_rad: f64,
    pub xi_rad: f64,
}

#[derive(Debug, ToSchema)]
pub struct Oc5LowerPose {
    pub varphi_rad: f64,
    pub sigma_rad: f64,
}

#[derive(Debug, ToSchema)]
pub struct Oc5WorkspaceRequest {
    /// default 1
    #[schema(minimum = 0.1, maximum = 10)]
    pub step_deg: Option<f64>,
    #[schema(schema_with = schema::oc5_geometry)]
    pub geometry: Option<Value>,
}

// ---- responses ----

/// The 3RRP joint values of a pose.
#[derive(Debug, Serialize, ToSchema)]
pub struct Rrp3Joints {
    #[schema(schema_with = schema::vec3)]
    pub q_rad: [f64; 3],
    #[schema(schema_with = schema::vec3)]
    pub s_m: [f64; 3],
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Rrp3Forward {
    #[schema(schema_with = schema::vec3)]
    pub s_m: [f64; 3],
    pub theta_rad: f64,
    pub x_m: f64,
    pub z_m: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Rrp3Jacobian {
    /// rows x, z, theta; columns q1..q3
    #[schema(schema_with = schema::matrix3)]
    pub jacobian: Vec<Vec<f64>>,
    /// |det J|
    pub manipulability: f64,
    pub singularity_distance: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Rrp3Workspace {
    pub grid_n: usize,
    #[schema(value_type = Vec<Object>)]
    pub points: Value,
    pub theta_rad: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct SchmidtForward {
    pub alpha3_rad: f64,
    #[schema(schema_with = schema::matrix3)]
    pub jacobian: Vec<Vec<f64>>,
    pub y_m: f64,
    pub z_m: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct WristForward {
    #[schema(schema_with = schema::matrix3)]
    pub angular_velocity_jacobian: Vec<Vec<f64>>,
    pub euler_zyx_rad: EulerZyx,
    #[schema(schema_with = schema::matrix3)]
    pub rotation: Vec<Vec<f64>>,
}

/// Z-Y-X Euler angles.
#[derive(Debug, Serialize, ToSchema)]
pub struct EulerZyx {
    pub epsilon: f64,
    pub omega: f64,
    pub phi: f64,
}

/// The hand's position and orientation.
#[derive(Debug, Serialize, ToSchema)]
#[schema(as = ArmPose)]
pub struct ArmPoseView {
    #[schema(schema_with = schema::vec3)]
    pub position_m: [f64; 3],
    #[schema(schema_with = schema::matrix3)]
    pub rotation: Vec<Vec<f64>>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ArmJacobian {
    pub columns: Vec<&'static str>,
    #[schema(schema_with = schema::arm_jacobian)]
    pub jacobian: Vec<Vec<f64>>,
    pub rows: Vec<&'static str>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ArmInverse {
    pub iterations: usize,
    #[schema(schema_with = schema::number_map)]
    pub joints: BTreeMap<&'static str, f64>,
    pub residual: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ArmWorkspace {
    #[schema(value_type = Vec<Vec<f64>>)]
    pub points_m: Vec<[f64; 3]>,
    pub samples: usize,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Oc5Inverse {
    pub lower: Oc5Lower,
    pub singular: bool,
    pub upper: Oc5Upper,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Oc5Upper {
    pub jacobian_det: f64,
    #[schema(schema_with = schema::vec3)]
    pub theta1_rad: [f64; 3],
    #[schema(schema_with = schema::vec3)]
    pub theta2_rad: [f64; 3],
    #[schema(schema_with = schema::matrix3)]
    pub v: [[f64; 3]; 3],
    #[schema(schema_with = schema::matrix3)]
    pub w: [[f64; 3]; 3],
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Oc5Lower {
    pub jacobian_det: f64,
    #[schema(schema_with = schema::matrix3)]
    pub p: [[f64; 3]; 3],
    #[schema(schema_with = schema::vec3)]
    pub phi1_rad: [f64; 3],
    #[schema(schema_with = schema::vec3)]
    pub phi2_rad: [f64; 3],
    #[schema(schema_with = schema::matrix3)]
    pub r: [[f64; 3]; 3],
}

/// The reachable range of each exercise movement.
#[derive(Debug, Serialize, ToSchema)]
#[schema(value_type = Object)]
pub struct Oc5Workspace(pub Value);
