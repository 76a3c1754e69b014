//! Fault injection for the simulated hardware: a [`FaultyHardware`] wraps any [`Hardware`]
//! and, while its shared [`FaultSwitch`] says so, corrupts what the runtime reads or drops
//! what it writes. Tests (and the server's test hooks) flip the switch from another thread:
//! one atomic byte, read once per tick, no lock.
//!
//! Two faults are not the hardware's but the loop host's — the clock going backwards and a
//! streak of overruns. The switch carries them too; the host reads [`FaultSwitch::get`] and
//! acts on them (see `server::realtime::loop_thread`), and tests that drive the runtime
//! directly apply them to the clock they pass in.

use core::sync::atomic::{AtomicU8, Ordering::Relaxed};
use std::sync::Arc;

use crate::device::DeviceDescription;
use crate::hardware::{ActuatorCommand, Hardware, SensorFrame};
use crate::sample::MAX_DOFS;

/// One injectable fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Fault {
    /// No fault.
    None = 0,
    /// The bus delivers no data: the frame is marked invalid, positions missing (NaN).
    SensorDropout = 1,
    /// The whole sensor frame freezes: every value and the frame counter stop changing.
    FrozenValue = 2,
    /// One encoder reads NaN.
    Nan = 3,
    /// One encoder's reading jumps by 0.2 rad (a lost count, a glitch on the line).
    EncoderJump = 4,
    /// The interaction force/torque sensor reads its full scale.
    ForceSaturation = 5,
    /// The drives stop applying (and acknowledging) commands; the motors go free.
    ActuatorNotResponding = 6,
    /// The loop host runs late, tick after tick (host fault).
    LoopOverrun = 7,
    /// The clock the loop host passes goes backwards by 50 ms (host fault).
    ClockBackwards = 8,
}

impl Fault {
    /// Every fault but `None`.
    pub const ALL: [Fault; 8] = [
        Fault::SensorDropout,
        Fault::FrozenValue,
        Fault::Nan,
        Fault::EncoderJump,
        Fault::ForceSaturation,
        Fault::ActuatorNotResponding,
        Fault::LoopOverrun,
        Fault::ClockBackwards,
    ];

    /// snake_case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Fault::None => "none",
            Fault::SensorDropout => "sensor_dropout",
            Fault::FrozenValue => "frozen_value",
            Fault::Nan => "nan",
            Fault::EncoderJump => "encoder_jump",
            Fault::ForceSaturation => "force_saturation",
            Fault::ActuatorNotResponding => "actuator_not_responding",
            Fault::LoopOverrun => "loop_overrun",
            Fault::ClockBackwards => "clock_backwards",
        }
    }

    /// The fault named `s`.
    pub fn parse(s: &str) -> Option<Self> {
        core::iter::once(Fault::None)
            .chain(Fault::ALL)
            .find(|f| f.as_str() == s)
    }

    fn from_u8(v: u8) -> Self {
        core::iter::once(Fault::None)
            .chain(Fault::ALL)
            .find(|f| *f as u8 == v)
            .unwrap_or(Fault::None)
    }

    /// Whether the loop host, not the hardware, must apply it.
    pub fn is_host_fault(self) -> bool {
        matches!(self, Fault::LoopOverrun | Fault::ClockBackwards)
    }
}

/// The shared switch: which fault is active now.
#[derive(Debug, Default)]
pub struct FaultSwitch(AtomicU8);

impl FaultSwitch {
    /// Activates `fault` (or clears with [`Fault::None`]).
    pub fn set(&self, fault: Fault) {
        self.0.store(fault as u8, Relaxed);
    }

    /// The active fault.
    pub fn get(&self) -> Fault {
        Fault::from_u8(self.0.load(Relaxed))
    }
}

/// How far [`Fault::EncoderJump`] moves the reading, rad.
pub const ENCODER_JUMP_RAD: f64 = 0.2;
/// How far back [`Fault::ClockBackwards`] sets the clock, s.
pub const CLOCK_BACKWARDS_S: f64 = 0.05;

/// Any hardware with faults injected on demand.
pub struct FaultyHardware<H> {
    inner: H,
    switch: Arc<FaultSwitch>,
    /// The last frame delivered before [`Fault::FrozenValue`] began (and, without the
    /// fault, the last frame read: what a frozen bus would go on delivering).
    frozen: Option<SensorFrame>,
    last: SensorFrame,
    /// The first actuated channel (the one the encoder faults hit).
    encoder_channel: usize,
    /// The interaction channel the saturation hits and its full scale.
    saturated_channel: (usize, f64),
    /// Commands that reached the drives.
    acknowledged: u64,
}

impl<H> core::fmt::Debug for FaultyHardware<H> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("FaultyHardware")
            .field("fault", &self.switch.get())
            .finish_non_exhaustive()
    }
}

impl<H: Hardware> FaultyHardware<H> {
    /// Wraps `inner` (a device described by `description`); `switch` is shared with whoever
    /// injects.
    pub fn new(inner: H, description: &DeviceDescription, switch: Arc<FaultSwitch>) -> Self {
        let encoder_channel = description
            .dofs
            .iter()
            .position(|d| matches!(d.kind, crate::device::DofKind::Actuated))
            .unwrap_or(0);
        let saturated_channel = description
            .force_channels
            .first()
            .map_or((0, f64::INFINITY), |c| (0, c.full_scale));
        Self {
            inner,
            switch,
            frozen: None,
            last: SensorFrame::default(),
            encoder_channel,
            saturated_channel,
            acknowledged: 0,
        }
    }
}

impl<H: Hardware> Hardware for FaultyHardware<H> {
    fn read(&mut self, now_s: f64, frame: &mut SensorFrame) {
        let fault = self.switch.get();
        if fault != Fault::FrozenValue {
            self.frozen = None;
        }
        self.inner.read(now_s, frame);
        let previous = core::mem::replace(&mut self.last, *frame);
        match fault {
            Fault::SensorDropout => {
                frame.valid = false;
                frame.position = [f64::NAN; crate::hardware::MAX_CHANNELS];
            }
            Fault::FrozenValue => {
                // The bus keeps delivering the frame it had when the fault began.
                let held = *self.frozen.get_or_insert(previous);
                frame.position = held.position;
                frame.force = held.force;
                frame.sequence = held.sequence;
            }
            Fault::Nan => frame.position[self.encoder_channel] = f64::NAN,
            Fault::EncoderJump => frame.position[self.encoder_channel] += ENCODER_JUMP_RAD,
            Fault::ForceSaturation => {
                let (c, full) = self.saturated_channel;
                frame.force[c] = full;
            }
            Fault::None
            | Fault::ActuatorNotResponding
            | Fault::LoopOverrun
            | Fault::ClockBackwards => {}
        }
        // The drives acknowledge only the commands that reached them.
        frame.actuator_writes = frame.actuator_writes.map(|_| self.acknowledged);
    }

    fn write(&mut self, now_s: f64, command: &ActuatorCommand) {
        if self.switch.get() == Fault::ActuatorNotResponding {
            // The command never reaches the drives; their communication watchdog has
            // switched them off, so the motors are free (and acknowledge nothing).
            self.inner.write(now_s, &ActuatorCommand::DISABLED);
            return;
        }
        self.acknowledged += 1;
        self.inner.write(now_s, command);
    }

    fn observe_reference(&mut self, now_s: f64, reference: &[f64; MAX_DOFS]) {
        self.inner.observe_reference(now_s, reference);
    }

    fn observe_instruction(&mut self, now_s: f64, instruction: crate::body::Instruction) {
        self.inner.observe_instruction(now_s, instruction);
    }
}
