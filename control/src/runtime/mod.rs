//! The real-time device runtime: one [`DeviceRuntime`] per device, ticked by the loop host.
//!
//! State machine (events for every change):
//!
//! ```text
//!  Idle --Start--> Running --Pause--> Paused --Resume--> Running
//!  Running/Paused --Stop--> Stopping --(ramp done)--> Idle          ExerciseEnded Stopped
//!  Running --(last cycle done)--> Idle                                ExerciseEnded Completed
//!  any --Estop--> Estop (latched, limp in the same tick)              ExerciseEnded Aborted
//!  any enabled --limit/velocity/force/deadman--> Stopping (protective stop, category 2:
//!        decelerate, then hold with power on) --LowerToRest--> Stopping (lowering) --> Idle
//!                                                  --Release--> Fault (drives off, brakes)
//!                                                  --Resume (deadman only)--> Running
//!  any --non-finite sensors, encoder jump, bus, clock--> Fault (category 0: drives off)
//!  Estop/Fault --Reset (at rest)--> Idle (homing back to the home pose)
//! ```

mod command;
mod device_runtime;
pub mod estimator;
mod event;
mod exercise_run;
mod gains;
pub mod motion;
mod protective;
pub mod supervisor;
pub mod watchdog;

pub use crate::safety::{Measured, ProtectiveStopStatus, Quantity, SafetyKind, StopCategory};
pub use crate::sample::{DeviceState, ExerciseOutcome, MAX_DOFS, MAX_FORCES, Phase, Sample};
pub use command::{Command, CommandError};
pub use device_runtime::{
    DeviceRuntime, HOMING_SPEED_M_PER_S, HOMING_SPEED_RAD_PER_S, LOWER_TO_REST_SPEED_M_PER_S,
    LOWER_TO_REST_SPEED_RAD_PER_S, PAUSE_RAMP_S, START_TOLERANCE_M, START_TOLERANCE_RAD,
    STOP_DECEL_S, STOP_MAX_S, STOP_RETURN_MAX_S,
};
pub use event::Event;
pub use gains::GAIN_BLEND_S;
pub use protective::{
    PROTECTIVE_CATCH_S, PROTECTIVE_MAX_LEAD_M, PROTECTIVE_MAX_LEAD_RAD, PROTECTIVE_REST_S,
    PROTECTIVE_STIFFNESS_N_PER_M, PROTECTIVE_STIFFNESS_NM_PER_RAD, PROTECTIVE_TIMEOUT_S,
};
pub use watchdog::{
    DEADMAN_TIMEOUT_S, FORCE_TARE_TAU_S, LATE_TICK_PERIODS, MAX_UNACKED_WRITES,
    OVERRUN_STREAK_TICKS, STALE_FRAME_TICKS, STALE_SENSOR_TICKS,
};
