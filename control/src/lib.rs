//! exoarm control library: kinematics, device descriptions, hardware boundary, simulator,
//! impedance control laws, exercises, the real-time device runtime and exercise metrics.
//!
//! Pure library: no I/O, no threads, no clocks. Nothing allocates or locks inside
//! [`DeviceRuntime::tick`].

// Numeric code indexes several fixed-size arrays with one loop variable (arm i of q, s, tips,
// channels); iterator chains would obscure the equations.
#![allow(clippy::needless_range_loop)]
// The workspace denies unsafe code; the control core forbids it outright (no module may allow it).
#![forbid(unsafe_code)]

/// The kinematics crate (the bottom layer), under its old path.
pub use exoarm_kinematics as kinematics;

pub mod actuation;
pub mod body;
pub mod characterization;
pub mod clock;
pub mod control_law;
pub mod device;
pub mod device_gravity;
pub mod device_kinematics;
pub mod exercise;
pub mod hardware;
pub mod metrics;
pub mod patient;
pub mod runtime;
pub mod safety;
pub mod sample;
pub mod sim;
pub mod simulation;

pub use runtime::{Command, CommandError, DeviceRuntime, Event};
pub use safety::SafetyKind;
pub use sample::{DeviceState, ExerciseOutcome, MAX_DOFS, MAX_FORCES, Phase, Sample};
