use axum::extract::{Path, State};
use axum::routing::{get, post};
use axum::{Json, Router};
use exoarm_control::runtime::{Command, CommandError, DeviceState, ProtectiveStopStatus};
use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::Value;
use utoipa::{IntoParams, ToSchema};

use super::exercise_catalog::{DeviceExercises, exercises_of, narrow_to_prescription};
use super::kinematics::kin_error;
use crate::auth::CurrentUser;
use crate::error::{ApiError, ApiResult};
use crate::json::{Fields, JsonObject, QueryParams};
use crate::realtime::DeviceHandle;
use crate::realtime::device::SendError;
use crate::routes::schema;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/devices", get(list))
        .route("/devices/{id}", get(get_one))
        .route("/devices/{id}/estop", post(estop))
        .route("/devices/{id}/reset", post(reset))
        .route("/devices/{id}/lower_to_rest", post(lower_to_rest))
        .route("/devices/{id}/release", post(release))
        .route("/devices/{id}/loop", get(loop_stats))
        .route("/devices/{id}/exercises", get(exercises))
        .route("/devices/{id}/kinematics/inverse", post(kinematics_inverse))
        .route("/devices/{id}/kinematics/forward", post(kinematics_forward))
}

// The fields of the response types are in alphabetical order: the order in which they have
// always been sent.

/// A hosted device: its state and DoFs; with `GET /devices/{id}` also its geometry, limits,
/// force channels and power-off braking.
#[derive(Debug, Serialize, ToSchema)]
pub struct Device {
    pub dofs: Vec<Dof>,
    /// The exercise it runs, if any.
    #[schema(required = true)]
    pub exercise_id: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_channels: Option<Vec<ForceChannel>>,
    /// Every kinematic parameter in use (e.g. `"rrp3": {"arm_lengths_m": [..3]}`).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Object)]
    pub geometry: Option<Value>,
    pub id: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Object)]
    pub limits: Option<Value>,
    #[schema(schema_with = schema::device_model)]
    pub model: &'static str,
    /// What holds each motor's axis while its drive is off (e-stop, faults, release).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub power_off_braking: Option<Vec<PowerOffBraking>>,
    /// The protective stop in progress, or null.
    #[schema(required = true)]
    pub protective_stop: Option<ProtectiveStop>,
    /// The open session on it, if any.
    #[schema(required = true)]
    pub session_id: Option<String>,
    #[schema(schema_with = schema::device_state)]
    pub state: &'static str,
}

/// One degree of freedom of a device.
#[derive(Debug, Serialize, ToSchema)]
pub struct Dof {
    #[schema(schema_with = schema::dof_kind)]
    pub kind: &'static str,
    pub max: f64,
    pub min: f64,
    pub name: &'static str,
    pub unit: &'static str,
}

/// A force/torque channel of a device.
#[derive(Debug, Serialize, ToSchema)]
pub struct ForceChannel {
    /// magnitude at which the channel saturates, in `unit`
    #[schema(exclusive_minimum = 0)]
    pub full_scale: f64,
    pub name: &'static str,
    /// a reading's step, in `unit`
    #[schema(exclusive_minimum = 0)]
    pub resolution: f64,
    pub unit: &'static str,
}

/// What holds one motor's axis while its drive is off.
#[derive(Debug, Serialize, ToSchema)]
pub struct PowerOffBraking {
    pub brake_engage_s: f64,
    pub dof: &'static str,
    pub dynamic_braking: bool,
    pub dynamic_braking_nm_s_per_rad: f64,
    pub holding_brake: bool,
    pub holding_brake_nm: f64,
}

/// A protective stop in progress (IEC 60204-1 category 2: the limb decelerated, then held
/// with power on) and what the therapist may do about it.
#[derive(Debug, Serialize, ToSchema)]
pub struct ProtectiveStop {
    #[schema(schema_with = schema::protective_stop_actions)]
    pub actions: Vec<&'static str>,
    /// the arm has come to rest and is held (false while it is being caught)
    pub held: bool,
    pub kind: &'static str,
    /// a deadman stop: the exercise is kept and its therapist may resume it
    pub resumable: bool,
    /// IEC 60204-1 stop category: 2, decelerated and held with power on
    #[schema(minimum = 2, maximum = 2)]
    pub stop_category: u8,
}

impl From<&ProtectiveStopStatus> for ProtectiveStop {
    fn from(stop: &ProtectiveStopStatus) -> Self {
        let mut actions = Vec::new();
        if stop.held {
            if stop.resumable {
                actions.push("resume");
            }
            actions.push("lower_to_rest");
        }
        actions.push("release");
        Self {
            actions,
            held: stop.held,
            kind: stop.kind.as_str(),
            resumable: stop.resumable,
            stop_category: stop.category.number(),
        }
    }
}

/// Control-loop timing.
#[derive(Debug, Serialize, ToSchema)]
pub struct LoopReport {
    pub dropped_messages: u64,
    /// wall-clock time of the loop's epoch, ns since the Unix epoch: a sample's wall time is epoch_unix_ns + t_s·10⁹
    pub epoch_unix_ns: u64,
    pub overruns: u64,
    pub period_error_us: Percentiles,
    pub rate_hz: u64,
    pub tick_compute_us: Percentiles,
    pub ticks: u64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Percentiles {
    pub max: f64,
    pub p50: f64,
    pub p99: f64,
}

impl From<crate::realtime::stats::PercentilesUs> for Percentiles {
    fn from(p: crate::realtime::stats::PercentilesUs) -> Self {
        Self {
            max: p.max,
            p50: p.p50,
            p99: p.p99,
        }
    }
}

impl From<crate::realtime::stats::LoopReport> for LoopReport {
    fn from(r: crate::realtime::stats::LoopReport) -> Self {
        Self {
            dropped_messages: r.dropped_messages,
            epoch_unix_ns: r.epoch_unix_ns,
            overruns: r.overruns,
            period_error_us: r.period_error_us.into(),
            rate_hz: r.rate_hz,
            tick_compute_us: r.tick_compute_us.into(),
            ticks: r.ticks,
        }
    }
}

pub fn summary(d: &DeviceHandle) -> Device {
    let dofs = d
        .description
        .dofs
        .iter()
        .map(|s| Dof {
            kind: s.kind.as_str(),
            max: s.max,
            min: s.min,
            name: s.name,
            unit: s.unit,
        })
        .collect();
    let current = d.current.lock().unwrap().clone();
    let stop = *d.protective_stop.lock().unwrap();
    Device {
        dofs,
        exercise_id: current.map(|c| c.exercise_id),
        force_channels: None,
        geometry: None,
        id: d.id.clone(),
        limits: None,
        model: d.description.model.as_str(),
        power_off_braking: None,
        protective_stop: stop.as_ref().map(ProtectiveStop::from),
        session_id: d.session.lock().unwrap().clone(),
        state: d.state().as_str(),
    }
}

/// A protective stop in progress ([`ProtectiveStop`]); `null` without one.
pub fn protective_stop_json(stop: Option<&ProtectiveStopStatus>) -> Value {
    serde_json::to_value(stop.map(ProtectiveStop::from)).unwrap_or_default()
}

fn detail(d: &DeviceHandle) -> Device {
    let mut v = summary(d);
    let description = &d.description;
    v.force_channels = Some(
        description
            .force_channels
            .iter()
            .map(|f| ForceChannel {
                full_scale: f.full_scale,
                name: f.name,
                resolution: f.resolution,
                unit: f.unit,
            })
            .collect(),
    );
    // As JSON values: their keys in alphabetical order, as they have always been sent.
    v.geometry = Some(serde_json::to_value(description.geometry).unwrap_or_default());
    v.limits = Some(serde_json::to_value(description.limits).unwrap_or_default());
    v.power_off_braking = Some(
        description
            .limits
            .actuators
            .iter()
            .map(|a| PowerOffBraking {
                brake_engage_s: a.power_off.brake_engage_s,
                dof: a.dof,
                dynamic_braking: a.power_off.dynamic_braking_nm_s_per_rad > 0.0,
                dynamic_braking_nm_s_per_rad: a.power_off.dynamic_braking_nm_s_per_rad,
                holding_brake: a.power_off.has_holding_brake(),
                holding_brake_nm: a.power_off.holding_brake_nm,
            })
            .collect(),
    );
    v
}

/// `{"<name>": value}`, in alphabetical order of the names.
#[derive(Debug, Serialize, ToSchema)]
pub struct Actuators {
    /// actuator positions by name
    pub actuators: BTreeMap<&'static str, f64>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Dofs {
    /// DoF values by name
    pub dofs: BTreeMap<&'static str, f64>,
}

/// The query of `GET /devices/{id}/exercises`.
#[derive(Debug, IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)] // the schema of what `exercises` reads from `QueryParams`
pub struct CatalogueQuery {
    /// narrow each joint exercise's center_rad (and amplitude_rad maximum) to this patient's prescription, converted to the device's DoF; the parameter then also carries `prescribed: {min_rad, max_rad}` (anatomical). 422 on patient_id if there is no such patient.
    pub patient_id: Option<String>,
}

/// A DoF pose of the device.
#[derive(Debug, ToSchema)]
#[allow(dead_code)] // the schema of what `kinematics_inverse` reads with `Fields`
pub struct DevicePose {
    #[schema(schema_with = schema::device_dofs)]
    pub dofs: BTreeMap<String, f64>,
}

/// Actuator positions of the device, and a DoF pose near the answer.
#[derive(Debug, ToSchema)]
#[allow(dead_code)] // the schema of what `kinematics_forward` reads with `Fields`
pub struct DeviceActuators {
    #[schema(schema_with = schema::device_actuators)]
    pub actuators: BTreeMap<String, f64>,
    #[schema(schema_with = schema::device_seed)]
    pub seed: Option<BTreeMap<String, f64>>,
}

pub fn device<'a>(state: &'a AppState, id: &str) -> ApiResult<&'a std::sync::Arc<DeviceHandle>> {
    state
        .devices
        .get(id)
        .ok_or_else(|| ApiError::not_found("device", id))
}

/// Maps a loop's answer to the contract's status codes.
pub fn command_error(e: SendError) -> ApiError {
    match e {
        SendError::Refused(CommandError::NotSafe { reason }) => {
            ApiError::Conflict(format!("not safe: {reason}"))
        }
        SendError::Refused(e) => ApiError::Conflict(e.to_string()),
        SendError::Timeout | SendError::QueueFull => ApiError::Unavailable(e.to_string()),
    }
}

/// Sends `command`, then waits (briefly) until the published state is `state`, so the
/// response shows the state the command led to.
async fn command_and_await(
    d: &DeviceHandle,
    command: Command,
    state: DeviceState,
) -> ApiResult<Json<Device>> {
    d.send(command).await.map_err(command_error)?;
    let mut state_rx = d.watch_state();
    let _ = tokio::time::timeout(
        std::time::Duration::from_millis(500),
        state_rx.wait_for(|s| *s == state),
    )
    .await;
    Ok(Json(summary(d)))
}

/// Hosted devices
#[utoipa::path(get, path = "/devices",
    responses((status = 200, description = "OK", body = Vec<Device>), (status = 401)))]
pub(super) async fn list(_user: CurrentUser, State(state): State<AppState>) -> Json<Vec<Device>> {
    Json(state.devices.all().iter().map(|d| summary(d)).collect())
}

/// One device with its geometry and limits
#[utoipa::path(get, path = "/devices/{id}", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = Device), (status = 401), (status = 404)))]
pub(super) async fn get_one(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Device>> {
    Ok(Json(detail(device(&state, &id)?)))
}

/// Emergency stop: actuators limp at once, latched
///
/// The e-stop is never refused to an operator: it latches whatever the state.
#[utoipa::path(post, path = "/devices/{id}/estop", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = Device), (status = 401), (status = 403), (status = 404), (status = 503)))]
pub(super) async fn estop(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Device>> {
    user.require_operator("trigger an e-stop")?;
    let d = device(&state, &id)?;
    tracing::warn!(device = %d.id, user = %user.username, "e-stop requested");
    command_and_await(d, Command::Estop, DeviceState::Estop).await
}

/// Leave e-stop or fault back to idle
#[utoipa::path(post, path = "/devices/{id}/reset", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = Device), (status = 401), (status = 403), (status = 404), (status = 409), (status = 503)))]
pub(super) async fn reset(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Device>> {
    user.require_operator("reset a device")?;
    let d = device(&state, &id)?;
    command_and_await(d, Command::Reset, DeviceState::Idle).await
}

/// After a protective stop, with the arm held: move it slowly (at most 10°/s and 10 mm/s) to the rest pose, then idle there
///
/// After a protective stop, with the limb held: move it slowly (≤ 10°/s, ≤ 10 mm/s) to the
/// rest pose, then idle there. 409 without a held protective stop.
#[utoipa::path(post, path = "/devices/{id}/lower_to_rest", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = Device), (status = 401), (status = 403), (status = 404), (status = 409), (status = 503)))]
pub(super) async fn lower_to_rest(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Device>> {
    user.require_operator("lower the arm to rest")?;
    let d = device(&state, &id)?;
    d.send(Command::LowerToRest).await.map_err(command_error)?;
    Ok(Json(summary(d)))
}

/// After a protective stop: drives off, the brakes hold the arm; a reset is needed after
///
/// After a protective stop: drives off, the brakes hold the arm (a reset is needed after).
#[utoipa::path(post, path = "/devices/{id}/release", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = Device), (status = 401), (status = 403), (status = 404), (status = 409), (status = 503)))]
pub(super) async fn release(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Device>> {
    user.require_operator("release the arm")?;
    let d = device(&state, &id)?;
    command_and_await(d, Command::Release, DeviceState::Fault).await
}

/// Control-loop timing
#[utoipa::path(get, path = "/devices/{id}/loop", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = LoopReport), (status = 401), (status = 404)))]
pub(super) async fn loop_stats(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<LoopReport>> {
    let d = device(&state, &id)?;
    Ok(Json(d.stats.report().into()))
}

/// Every exercise type × mode of this device's model: the parameters (unit, range, default) of each available combination, or why it is not available
///
/// The dashboard builds its forms from it. `?patient_id=` narrows the joint exercises'
/// `center_rad` and `amplitude_rad` ranges to that patient's prescription (422 on `patient_id`
/// if there is no such patient).
#[utoipa::path(get, path = "/devices/{id}/exercises", params(("id" = String, Path), CatalogueQuery),
    responses((status = 200, description = "OK", body = DeviceExercises), (status = 401), (status = 404), (status = 422)))]
pub(super) async fn exercises(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: QueryParams,
) -> ApiResult<Json<DeviceExercises>> {
    let d = device(&state, &id)?;
    let mut v = exercises_of(&d.description);
    if let Some(patient_id) = query.get("patient_id") {
        let patient = crate::db::patients::by_id(&state.pool, patient_id)
            .await?
            .ok_or_else(|| {
                ApiError::field("patient_id", format!("no patient with id `{patient_id}`"))
            })?;
        let limits = patient.prescription_limits()?;
        narrow_to_prescription(&mut v, &d.description, limits.prescription());
        v.patient_id = Some(patient_id.to_owned());
    }
    v.device_id = Some(d.id.clone());
    Ok(Json(v))
}

/// `{"name": value}` over `names` → a vector starting from `defaults`; unknown names and
/// non-numbers are problems on `key.name`.
fn named_values(
    f: &mut Fields<'_>,
    key: &str,
    names: &[&str],
    defaults: &[f64],
    required: bool,
) -> Option<Vec<f64>> {
    let mut out = defaults.to_vec();
    let Some(map) = f.optional_object(key) else {
        if required {
            f.problem(key, "is required");
            return None;
        }
        return Some(out);
    };
    let mut ok = true;
    for (name, value) in map {
        let field = format!("{key}.{name}");
        match (
            names.iter().position(|n| n == name),
            value.as_f64().filter(|v| v.is_finite()),
        ) {
            (Some(i), Some(v)) => out[i] = v,
            (None, _) => {
                f.problem(&field, format!("unknown name; one of {}", names.join(", ")));
                ok = false;
            }
            (Some(_), None) => {
                f.problem(&field, "must be a finite number");
                ok = false;
            }
        }
    }
    ok.then_some(out)
}

fn named<'a>(names: &[&'a str], values: &[f64]) -> BTreeMap<&'a str, f64> {
    names.iter().copied().zip(values.iter().copied()).collect()
}

/// Actuator positions for a DoF pose of this device (DoFs not given keep their home value)
///
/// 422 outside the workspace, unreachable or near a singularity.
#[utoipa::path(post, path = "/devices/{id}/kinematics/inverse", params(("id" = String, Path)), request_body = DevicePose,
    responses((status = 200, description = "OK", body = Actuators), (status = 401), (status = 404)))]
pub(super) async fn kinematics_inverse(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Actuators>> {
    let d = &device(&state, &id)?.description;
    let names: Vec<&str> = d.dofs.iter().map(|s| s.name).collect();
    let mut f = Fields::new(&body);
    let dofs = named_values(&mut f, "dofs", &names, d.home, true);
    let dofs = f.finish(dofs)?;
    for (spec, v) in d.dofs.iter().zip(&dofs) {
        if !(spec.min..=spec.max).contains(v) {
            return Err(ApiError::field(
                format!("dofs.{}", spec.name),
                format!("must be within {} .. {} {}", spec.min, spec.max, spec.unit),
            ));
        }
    }
    let actuators = d.dofs_to_actuators(&dofs).map_err(kin_error)?;
    let n = d.actuator_names().len();
    Ok(Json(Actuators {
        actuators: named(d.actuator_names(), &actuators[..n]),
    }))
}

/// The DoF pose for actuator positions (seed: a pose near the answer)
///
/// `seed` defaults to the home pose.
#[utoipa::path(post, path = "/devices/{id}/kinematics/forward", params(("id" = String, Path)), request_body = DeviceActuators,
    responses((status = 200, description = "OK", body = Dofs), (status = 401), (status = 404)))]
pub(super) async fn kinematics_forward(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Dofs>> {
    let d = &device(&state, &id)?.description;
    let names: Vec<&str> = d.dofs.iter().map(|s| s.name).collect();
    let mut f = Fields::new(&body);
    let home_actuators = d.dofs_to_actuators(d.home).map_err(kin_error)?;
    let n = d.actuator_names().len();
    let actuators = named_values(
        &mut f,
        "actuators",
        d.actuator_names(),
        &home_actuators[..n],
        true,
    );
    let seed = named_values(&mut f, "seed", &names, d.home, false);
    let (actuators, seed) = f.finish(actuators.zip(seed))?;
    let dofs = d.actuators_to_dofs(&actuators, &seed).map_err(kin_error)?;
    Ok(Json(Dofs {
        dofs: named(&names, &dofs[..names.len()]),
    }))
}
