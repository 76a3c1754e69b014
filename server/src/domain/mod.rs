//! Parse-don't-validate newtypes for what clients send us.

mod ids;
mod patient;
mod user;

pub use ids::new_id;
pub use patient::{AffectedSide, DisplayName, NewPatient, PatientPatch, PrescriptionLimits, SEXES};
pub use user::{Password, PasswordHash, Role, Username};
