//! The boundary between the control loop and a device backend (simulated now, EtherCAT later).
//!
//! Channel convention: hardware channel `c` is DoF `c` of the device's
//! [`DeviceDescription::dofs`](crate::device::DeviceDescription::dofs). Channels of DoFs the runtime derives
//! by kinematics (see [`DeviceDescription::is_derived`](crate::device::DeviceDescription::is_derived))
//! carry nothing: a backend writes 0 there and the runtime ignores them. Motor torque channels are
//! the joint-side torques of the actuated joint-level DoFs (`Limits::actuators`); the others are
//! ignored by the backend. Force channels follow `DeviceDescription::force_channels`.

use crate::sample::MAX_FORCES;

/// Number of hardware position / torque channels.
pub const MAX_CHANNELS: usize = 16;

/// One read of every sensor.
#[derive(Debug, Clone, Copy)]
pub struct SensorFrame {
    /// Per channel, SI (rad or m), encoder-quantised.
    pub position: [f64; MAX_CHANNELS],
    /// Per force channel, N or N·m.
    pub force: [f64; MAX_FORCES],
    /// False if the backend knows the frame is bad (bus error, stale data).
    pub valid: bool,
    /// Counter of fresh sensor frames, if the backend has one (a fieldbus frame counter):
    /// the same value twice means the data did not refresh. `None`: not reported.
    pub sequence: Option<u64>,
    /// How many actuator commands the drives have acknowledged (applied) so far, if the
    /// backend reports it: falling behind the commands written means a drive is not
    /// responding. `None`: not reported.
    pub actuator_writes: Option<u64>,
}

impl Default for SensorFrame {
    fn default() -> Self {
        Self {
            position: [0.0; MAX_CHANNELS],
            force: [0.0; MAX_FORCES],
            valid: false,
            sequence: None,
            actuator_writes: None,
        }
    }
}

/// One write to every actuator.
#[derive(Debug, Clone, Copy)]
pub struct ActuatorCommand {
    /// Joint-side motor torque per channel, N·m.
    pub motor_torque_nm: [f64; MAX_CHANNELS],
    /// False disables the drives (zero torque, motors free).
    pub enabled: bool,
}

impl ActuatorCommand {
    /// Drives disabled, zero torque.
    pub const DISABLED: ActuatorCommand = ActuatorCommand {
        motor_torque_nm: [0.0; MAX_CHANNELS],
        enabled: false,
    };
}

impl Default for ActuatorCommand {
    fn default() -> Self {
        Self::DISABLED
    }
}

/// A device backend. Both calls happen inside the control tick: no allocation, no blocking.
pub trait Hardware {
    /// Fills `frame` with the sensor state at `now_s` (device time, s). A simulator integrates
    /// its physics up to `now_s` here, using the last command written.
    fn read(&mut self, now_s: f64, frame: &mut SensorFrame);
    /// Applies `command` from `now_s` on.
    fn write(&mut self, now_s: f64, command: &ActuatorCommand);
    /// The reference of this tick (index = DoF, NaN where none). Simulation hook: a simulated
    /// patient's voluntary effort follows the exercise's visual target. Real hardware ignores it.
    fn observe_reference(&mut self, _now_s: f64, _reference: &[f64; crate::sample::MAX_DOFS]) {}
    /// What the patient has been asked to do from `now_s` on. Simulation hook (a simulated
    /// patient relaxes in passive mode); real hardware ignores it.
    fn observe_instruction(&mut self, _now_s: f64, _instruction: crate::body::Instruction) {}
}

impl<H: Hardware + ?Sized> Hardware for Box<H> {
    fn read(&mut self, now_s: f64, frame: &mut SensorFrame) {
        (**self).read(now_s, frame);
    }

    fn write(&mut self, now_s: f64, command: &ActuatorCommand) {
        (**self).write(now_s, command);
    }

    fn observe_reference(&mut self, now_s: f64, reference: &[f64; crate::sample::MAX_DOFS]) {
        (**self).observe_reference(now_s, reference);
    }

    fn observe_instruction(&mut self, now_s: f64, instruction: crate::body::Instruction) {
        (**self).observe_instruction(now_s, instruction);
    }
}
