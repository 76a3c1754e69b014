//! The real-time side: one dedicated OS thread per device runs the 1 kHz control
//! tick ([`loop_thread`]); the async side talks to it only through lock-free SPSC
//! queues, so the loop never waits on tokio, the database or a client.
//!
//! API boundary: [`DeviceHandle`] is all the HTTP layer sees of a device.

pub mod device;
pub mod loop_thread;
pub mod scheduling;
pub mod stats;

pub use device::{
    CurrentExercise, DeviceHandle, Devices, HubMessage, LoopOutput, RecordingSpec, SpawnOptions,
};
pub use loop_thread::LoopMessage;
pub use scheduling::RealtimeSettings;
