use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::get;
use axum::{Json, Router};
use exoarm_control::exercise::check_prescription;
use exoarm_control::runtime::{Command, SafetyKind};
use utoipa::ToSchema;
use utoipa::openapi::RefOr;
use utoipa::openapi::schema::{ObjectBuilder, Schema};

use crate::auth::CurrentUser;
use crate::db::{
    self,
    patients::{PatientRow, SessionSummaryRow},
};
use crate::domain::{NewPatient, PatientPatch};
use crate::error::{ApiError, ApiResult};
use crate::json::JsonObject;
use crate::routes::schema::{self, PrescriptionSchema};
use crate::state::AppState;

/// A new patient: display name and affected side, optional anthropometrics (plausible for an
/// adult: ranges from 000 Table 4.3 with margin).
#[derive(Debug, ToSchema)]
#[schema(as = NewPatient)]
#[allow(dead_code)] // the schema of what `NewPatient::parse` reads
pub struct NewPatientBody {
    #[schema(schema_with = schema::display_name)]
    pub display_name: String,
    #[schema(schema_with = schema::affected_side)]
    pub affected_side: String,
    #[schema(minimum = 1900, maximum = 2026)]
    pub birth_year: Option<i64>,
    #[schema(schema_with = schema::sex_or_null)]
    pub sex: Option<String>,
    #[schema(minimum = 1.0, maximum = 2.3)]
    pub height_m: Option<f64>,
    #[schema(minimum = 25, maximum = 250)]
    pub mass_kg: Option<f64>,
    #[schema(minimum = 0.155, maximum = 0.465)]
    pub upper_arm_length_m: Option<f64>,
    #[schema(minimum = 0.2, maximum = 0.31)]
    pub forearm_length_m: Option<f64>,
    #[schema(max_length = 2000)]
    pub notes: Option<String>,
}

/// Any subset of the patient's editable fields, each with the rules of NewPatient (null
/// clears an optional one), and the prescription; id, created_at and updated_at are
/// read-only and ignored; other keys are a 422. Its schema is NewPatient's with nothing
/// required and the prescription added, so the two cannot drift apart.
pub struct PatientPatchBody;

impl utoipa::PartialSchema for PatientPatchBody {
    fn schema() -> RefOr<Schema> {
        let RefOr::T(Schema::Object(mut object)) =
            <NewPatientBody as utoipa::PartialSchema>::schema()
        else {
            unreachable!("NewPatient derives an object schema");
        };
        object.required.clear();
        object.description = Some(
            "Any subset of the patient's editable fields, each with the rules of NewPatient \
             (null clears an optional one); id, created_at and updated_at are read-only and \
             ignored; other keys are a 422."
                .into(),
        );
        let prescription = ObjectBuilder::new()
            .description(Some(
                "replaces the whole prescription; null or {} removes every limit",
            ))
            .build();
        let nullable_prescription = utoipa::openapi::schema::OneOfBuilder::new()
            .item(RefOr::Ref(utoipa::openapi::Ref::from_schema_name(
                <PrescriptionSchema as ToSchema>::name(),
            )))
            .item(
                ObjectBuilder::new()
                    .schema_type(utoipa::openapi::schema::Type::Null)
                    .build(),
            )
            .description(prescription.description)
            .build();
        object.properties.insert(
            "prescription".into(),
            Schema::OneOf(nullable_prescription).into(),
        );
        Schema::Object(object).into()
    }
}

impl ToSchema for PatientPatchBody {
    fn name() -> std::borrow::Cow<'static, str> {
        "PatientPatch".into()
    }

    fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
        <NewPatientBody as ToSchema>::schemas(schemas);
        schemas.push((
            <PrescriptionSchema as ToSchema>::name().into(),
            <PrescriptionSchema as utoipa::PartialSchema>::schema(),
        ));
    }
}

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients", get(list).post(create))
        .route("/patients/{id}", get(get_one).patch(update))
        .route("/patients/{id}/sessions", get(sessions))
}

/// Create a patient
#[utoipa::path(post, path = "/patients", request_body = NewPatientBody,
    responses((status = 201, description = "OK", body = PatientRow), (status = 401), (status = 403)))]
pub(super) async fn create(
    user: CurrentUser,
    State(state): State<AppState>,
    JsonObject(body): JsonObject,
) -> ApiResult<(StatusCode, Json<PatientRow>)> {
    user.require_operator("create patients")?;
    let patient = NewPatient::parse(&body)?;
    let row = db::patients::insert(&state.pool, &patient, &user.id).await?;
    Ok((StatusCode::CREATED, Json(row)))
}

/// Patients
#[utoipa::path(get, path = "/patients",
    responses((status = 200, description = "OK", body = Vec<PatientRow>), (status = 401)))]
pub(super) async fn list(
    _user: CurrentUser,
    State(state): State<AppState>,
) -> ApiResult<Json<Vec<PatientRow>>> {
    Ok(Json(db::patients::list(&state.pool).await?))
}

/// One patient
#[utoipa::path(get, path = "/patients/{id}", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = PatientRow), (status = 401), (status = 404)))]
pub(super) async fn get_one(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<PatientRow>> {
    db::patients::by_id(&state.pool, &id)
        .await?
        .map(Json)
        .ok_or_else(|| ApiError::not_found("patient", id))
}

/// Edit a patient: a partial update of display_name, affected_side, birth_year, sex, height_m, mass_kg, upper_arm_length_m, forearm_length_m, notes and prescription (which replaces the whole object). Absent fields are kept; null clears an optional field (display_name and affected_side cannot be cleared; a null or {} prescription removes every limit). The rules are those of the create; any invalid field is a 422 naming it (e.g. prescription.elbow_flexion_extension.max_rad) and nothing changes. Therapists and admins only. Returns the updated patient.
#[utoipa::path(patch, path = "/patients/{id}", params(("id" = String, Path)), request_body = PatientPatchBody,
    responses((status = 200, description = "OK", body = PatientRow), (status = 401), (status = 403), (status = 404)))]
pub(super) async fn update(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<PatientRow>> {
    user.require_operator("edit patients")?;
    if db::patients::by_id(&state.pool, &id).await?.is_none() {
        return Err(ApiError::not_found("patient", id));
    }
    let patch = PatientPatch::parse(&body)?;
    let row = db::patients::update(&state.pool, &id, &patch)
        .await?
        .ok_or_else(|| ApiError::not_found("patient", &id))?;
    tracing::info!(patient = %id, by = %user.id, "patient updated");
    stop_exercises_outside(&state, &row).await?;
    Ok(Json(row))
}

/// A prescription changed during an exercise applies at once: a running exercise of the
/// patient that now leaves the prescribed range ends in a protective stop (held, with an
/// event the operator sees).
async fn stop_exercises_outside(state: &AppState, patient: &PatientRow) -> ApiResult<()> {
    let limits = patient.prescription_limits()?;
    for device in state.devices.all() {
        let Some(current) = device.current.lock().unwrap().clone() else {
            continue;
        };
        let Some(session) = db::sessions::by_id(&state.pool, &current.session_id).await? else {
            continue;
        };
        if session.patient_id == patient.id
            && check_prescription(&current.plan, limits.prescription()).is_err()
        {
            tracing::warn!(device = %device.id, patient = %patient.id, "prescription narrowed during an exercise: stopping it");
            device.fire(Command::HostFault {
                kind: SafetyKind::PositionLimit,
                detail: "the patient's prescription was narrowed during the exercise and its movement now leaves the prescribed range; the arm is held",
            });
        }
    }
    Ok(())
}

/// A patient's sessions, newest first, each with its number of exercises, their distinct types (in the order first run) and the exercise minutes (sum of the exercises' metrics.duration_s, as the report's therapy dose; a running exercise counts 0). Any role.
#[utoipa::path(get, path = "/patients/{id}/sessions", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = Vec<SessionSummaryRow>), (status = 401), (status = 404)))]
pub(super) async fn sessions(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Vec<SessionSummaryRow>>> {
    if db::patients::by_id(&state.pool, &id).await?.is_none() {
        return Err(ApiError::not_found("patient", id));
    }
    Ok(Json(db::patients::session_history(&state.pool, &id).await?))
}
