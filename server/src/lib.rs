//! exoarm server: the axum application around the `exoarm_control` core.
//!
//! Code map: [`startup`] builds the [`Application`]; [`configuration`] holds typed
//! settings; [`routes`] has one `Router` per resource; [`realtime`] hosts one
//! control-loop thread per device; [`telemetry`] moves samples from the loops to
//! WebSocket clients and SQLite; [`db`] owns the pool and the queries; [`audit`] and
//! [`origin`] are the audit trail and the same-origin check every request passes.

// The OpenAPI document is one large `serde_json::json!` literal.
#![recursion_limit = "256"]

pub mod audit;
pub mod auth;
pub mod backup;
pub mod bench;
pub mod characterization_report;
pub mod configuration;
pub mod db;
pub mod demo;
pub mod domain;
pub mod error;
pub mod json;
pub mod net;
pub mod origin;
pub mod patient_report;
pub mod plot;
pub mod pool;
pub mod realtime;
pub mod retention;
pub mod routes;
pub mod safety_settings;
pub mod startup;
pub mod state;
pub mod telemetry;
pub mod time_fmt;
pub mod web_assets;

pub use configuration::{Settings, SimDevicesSpec, SimPatient};
pub use startup::Application;
