//! The watchdog: every check of one tick in one place, and the stop it calls for — one
//! [`Verdict`] per tick. The [`Supervisor`] holds the device's limit tables (stateless); the
//! watchdog adds what needs memory across ticks: the clock, the sensor frame counter, the
//! drives' acknowledgements, a frozen interaction sensor, late ticks, the operator's
//! heartbeat, and the force tare the interaction is supervised against.

use super::supervisor::{Supervisor, Violation};
use crate::hardware::SensorFrame;
use crate::safety::{Measured, Quantity, SafetyKind};
use crate::sample::{MAX_DOFS, MAX_FORCES};

/// An interaction force sensor that repeats exactly the same reading for this many ticks is
/// stale (a live strain-gauge reading always carries noise: the AssistOn-Arm sensor's is
/// 0.1 N), ticks. Typical 20–100.
pub const STALE_SENSOR_TICKS: u32 = 50;
/// A tick counts as late when it comes more than this many nominal periods after the
/// previous one (dimensionless; 5 = the loop ran below 200 Hz for that tick).
pub const LATE_TICK_PERIODS: f64 = 5.0;
/// This many late ticks in a row during an exercise trigger a protective stop: the
/// controller can no longer guarantee its impedance (typical 5–20).
pub const OVERRUN_STREAK_TICKS: u32 = 10;
/// Time constant with which the force/torque tare follows the sensor while the device is
/// idle at home, s: slow enough that a push is not tared away, fast enough to follow a limb
/// settling into the cuffs (typical 0.5–2).
pub const FORCE_TARE_TAU_S: f64 = 1.0;
/// Ticks in a row with the same sensor frame counter that make a sensor fault (one late
/// frame is tolerated).
pub const STALE_FRAME_TICKS: u32 = 2;
/// Commands the drives may be behind before the actuator counts as not responding: the read
/// of a tick reports every write up to the previous tick, so a healthy bus is never behind.
pub const MAX_UNACKED_WRITES: u64 = 1;
/// Deadman: once the operator's client has sent a heartbeat during an exercise, a gap longer
/// than this ends the exercise in a protective stop, s (issue 8: 500 ms; the dashboard beats
/// every 200 ms, so two lost beats are tolerated).
pub const DEADMAN_TIMEOUT_S: f64 = 0.5;

/// What the watchdog decided for this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Nothing to stop for.
    Continue,
    /// Category 0: the drives off at once (position data, the clock or the drives can no
    /// longer be trusted for a controlled ramp).
    Fault(Violation),
    /// Category 2: catch the limb and hold it with power on.
    ProtectiveStop(Violation),
}

/// How the device is supervised this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Supervision {
    /// Drives off (Estop, Fault): nothing to check but the clock's pace.
    Disabled,
    /// A protective stop holds the limb: only its sensors are checked.
    Holding,
    /// Moving home or to rest: each controlled DoF must follow the move.
    Tracking,
    /// About to start a move home from where the limb is: no range or lag check this tick.
    Rehoming,
    /// Everything else: the DoF ranges.
    Ranges,
}

/// One tick as the watchdog sees it.
#[derive(Debug, Clone, Copy)]
pub struct TickView<'a> {
    /// Device time, s.
    pub now_s: f64,
    /// Time since the previous tick, s (0 on the first or when time did not advance).
    pub dt_s: f64,
    /// Device time went backwards since the previous tick.
    pub clock_went_back: bool,
    /// The runtime's first tick (no previous position to compare).
    pub first_tick: bool,
    /// Nominal control period, s.
    pub period_s: f64,
    /// The sensor frame read this tick.
    pub frame: &'a SensorFrame,
    /// The frame was usable and the derived DoFs solved.
    pub measured_ok: bool,
    /// Position per DoF at the previous tick (SI).
    pub previous: &'a [f64; MAX_DOFS],
    /// Position per DoF at this tick (SI).
    pub position: &'a [f64; MAX_DOFS],
    /// Estimated velocity per DoF (SI per second).
    pub velocity: &'a [f64; MAX_DOFS],
    /// Force/torque per channel (N, N·m).
    pub force: &'a [f64; MAX_FORCES],
    /// The reference of the previous tick (what a tracked move asked for).
    pub reference: &'a [f64; MAX_DOFS],
    /// The DoFs the device drives (tracked while homing or lowering).
    pub controlled: &'a [usize],
    /// What is checked besides the sensors.
    pub supervision: Supervision,
    /// An exercise is running, pausing or stopping (late ticks matter).
    pub exercise_in_motion: bool,
    /// An exercise is kept (running or held resumable).
    pub exercise_kept: bool,
    /// The device idles at home: the force tare follows the resting load.
    pub tare_follows: bool,
    /// What the weight of the arm the device carries explains of each force channel's
    /// reading at this pose (N, N·m; 0 where it carries none): supervision acts on the change
    /// beyond it, so lifting a relaxed arm is not taken for a push.
    pub carried_weight: &'a [f64; MAX_FORCES],
    /// The running exercise's prescribed interaction force limit, N (only lowers the device's).
    pub prescribed_force_limit_n: Option<f64>,
}

/// The watchdog of one device (see the module docs).
#[derive(Debug, Clone, Copy)]
pub struct Watchdog {
    limits: Supervisor,
    /// Consecutive late ticks (see [`LATE_TICK_PERIODS`]).
    late_streak: u32,
    /// Time of the operator's last heartbeat during this exercise; `None` = deadman not armed.
    deadman_beat_s: Option<f64>,
    /// The last sensor frame counter seen, and how many ticks in a row it did not advance.
    last_sequence: Option<u64>,
    stale_frames: u32,
    /// Actuator commands written to the hardware so far.
    writes_sent: u64,
    /// Consecutive ticks with the same interaction force reading, and that reading.
    stale_ticks: u32,
    last_interaction: [f64; 2],
    /// The force channels' reading with the limb at rest (its weight in the cuffs), followed
    /// while idle and frozen during an exercise; supervision acts on the change.
    force_tare: [f64; MAX_FORCES],
    /// [`TickView::carried_weight`] on the first tick the tare was frozen, per channel (the
    /// device carries nothing while the tare follows; it starts carrying where it froze).
    weight_tare: [f64; MAX_FORCES],
    /// `weight_tare` is taken for the current freeze.
    weight_tared: bool,
    /// Readings the force tare has followed (its running-mean start).
    tare_readings: u32,
    force_count: usize,
}

impl Watchdog {
    /// A watchdog over `limits` for a device with `force_count` force channels.
    pub fn new(limits: Supervisor, force_count: usize) -> Self {
        Self {
            limits,
            late_streak: 0,
            deadman_beat_s: None,
            last_sequence: None,
            stale_frames: 0,
            writes_sent: 0,
            stale_ticks: 0,
            last_interaction: [f64::NAN; 2],
            force_tare: [f64::NAN; MAX_FORCES],
            weight_tare: [0.0; MAX_FORCES],
            weight_tared: false,
            tare_readings: 0,
            force_count,
        }
    }

    /// The device's limit tables.
    pub fn limits(&self) -> &Supervisor {
        &self.limits
    }

    /// A command went to the drives (they must acknowledge it by the next read).
    pub fn wrote(&mut self) {
        self.writes_sent += 1;
    }

    /// The operator's client is alive: arms or refreshes the deadman.
    pub fn heartbeat(&mut self, now_s: f64) {
        self.deadman_beat_s = Some(now_s);
    }

    /// No deadman until the next heartbeat (the exercise ended, or a stop holds it).
    pub fn disarm_deadman(&mut self) {
        self.deadman_beat_s = None;
    }

    /// The force tare per channel (NaN before the first reading).
    pub fn force_tare(&self) -> &[f64; MAX_FORCES] {
        &self.force_tare
    }

    /// `force` less its tare per channel (a channel without a tare yet counts from 0).
    pub fn force_change(&self, force: &[f64; MAX_FORCES]) -> [f64; MAX_FORCES] {
        let mut change = [0.0; MAX_FORCES];
        for (c, (f, t)) in change.iter_mut().zip(force.iter().zip(&self.force_tare)) {
            *c = f - if t.is_finite() { *t } else { 0.0 };
        }
        change
    }

    /// [`Self::force_change`] less the change of the carried weight's part since the tare:
    /// what supervision limits.
    fn supervised_change(
        &self,
        force: &[f64; MAX_FORCES],
        carried_weight: &[f64; MAX_FORCES],
    ) -> [f64; MAX_FORCES] {
        let mut change = self.force_change(force);
        for (c, (w, w0)) in change
            .iter_mut()
            .zip(carried_weight.iter().zip(&self.weight_tare))
        {
            let weight = w - w0;
            if weight.is_finite() {
                *c -= weight;
            }
        }
        change
    }

    /// Every check of the tick, in order of severity: faults (category 0) first, then the
    /// first protective stop (category 2) called for. Allocation-free.
    pub fn verdict(&mut self, t: &TickView) -> Verdict {
        self.late_streak = if t.dt_s > LATE_TICK_PERIODS * t.period_s {
            self.late_streak.saturating_add(1)
        } else {
            0
        };
        let enabled = t.supervision != Supervision::Disabled;
        if enabled && let Some(v) = self.fault(t) {
            return Verdict::Fault(v);
        }
        if t.measured_ok {
            self.follow_tare(t.force, t.carried_weight, t.dt_s, t.tare_follows);
        }
        let holding = t.supervision == Supervision::Holding;
        if self.late_streak >= OVERRUN_STREAK_TICKS && !holding && t.exercise_in_motion {
            return Verdict::ProtectiveStop(Violation {
                kind: SafetyKind::LoopOverrun,
                detail: "the control loop ran late for 10 ticks in a row",
                measured: Some(Measured {
                    quantity: Quantity::LateTicks,
                    value: f64::from(self.late_streak),
                    limit: f64::from(OVERRUN_STREAK_TICKS),
                }),
            });
        }
        if t.measured_ok
            && enabled
            && !holding
            && let Some(v) = self.limits.saturation(t.force)
        {
            return Verdict::ProtectiveStop(v);
        }
        if let Some(beat_s) = self.deadman_beat_s
            && t.now_s - beat_s > DEADMAN_TIMEOUT_S
        {
            self.deadman_beat_s = None;
            if t.exercise_kept && !holding {
                return Verdict::ProtectiveStop(Violation {
                    kind: SafetyKind::Deadman,
                    detail: "no heartbeat from the operator's client for 500 ms",
                    measured: Some(Measured {
                        quantity: Quantity::HeartbeatGap,
                        value: t.now_s - beat_s,
                        limit: DEADMAN_TIMEOUT_S,
                    }),
                });
            }
        }
        if !enabled || holding {
            return Verdict::Continue;
        }
        let range = match t.supervision {
            Supervision::Tracking => self.limits.tracking(t.position, t.reference, t.controlled),
            Supervision::Ranges => self.limits.position(t.position),
            _ => None,
        };
        range
            .or_else(|| self.limits.velocity(t.velocity))
            .or_else(|| {
                self.limits.force(
                    &self.supervised_change(t.force, t.carried_weight),
                    t.prescribed_force_limit_n,
                )
            })
            .map_or(Verdict::Continue, Verdict::ProtectiveStop)
    }

    /// Category-0 faults: the clock and the bus, data missing, an encoder jump, a frozen
    /// interaction sensor.
    fn fault(&mut self, t: &TickView) -> Option<Violation> {
        if let Some(v) = self.bus_fault(t.clock_went_back, t.frame) {
            return Some(v);
        }
        if !t.measured_ok {
            return Some(Violation::unmeasured(
                SafetyKind::SensorFault,
                "sensor data missing or not finite",
            ));
        }
        if !t.first_tick
            && let Some(v) = self.limits.encoder_jump(t.previous, t.position, t.dt_s)
        {
            return Some(v);
        }
        if self.interaction_sensor_stale(t.force) {
            return Some(Violation::unmeasured(
                SafetyKind::SensorFault,
                "interaction force sensor reading is frozen (stale data)",
            ));
        }
        None
    }

    /// Faults of the clock and the bus, checked right after the read: device time going
    /// backwards, a sensor frame counter that stopped advancing for [`STALE_FRAME_TICKS`]
    /// ticks, drives more than [`MAX_UNACKED_WRITES`] commands behind.
    fn bus_fault(&mut self, clock_went_back: bool, frame: &SensorFrame) -> Option<Violation> {
        if clock_went_back {
            return Some(Violation::unmeasured(
                SafetyKind::SensorFault,
                "the control clock went backwards",
            ));
        }
        if let Some(seq) = frame.sequence {
            self.stale_frames = if self.last_sequence == Some(seq) {
                self.stale_frames.saturating_add(1)
            } else {
                0
            };
            self.last_sequence = Some(seq);
            if self.stale_frames >= STALE_FRAME_TICKS {
                return Some(Violation::unmeasured(
                    SafetyKind::SensorFault,
                    "sensor data stopped refreshing (frozen frame counter)",
                ));
            }
        }
        if let Some(acked) = frame.actuator_writes
            && self.writes_sent.saturating_sub(acked) >= MAX_UNACKED_WRITES
        {
            return Some(Violation::unmeasured(
                SafetyKind::ActuatorFault,
                "an actuator is not responding (commands not acknowledged)",
            ));
        }
        None
    }

    /// Counts ticks with a bit-identical interaction force reading; true once the streak
    /// reaches [`STALE_SENSOR_TICKS`].
    fn interaction_sensor_stale(&mut self, force: &[f64; MAX_FORCES]) -> bool {
        let Some((x, z)) = self.limits.interaction_channels() else {
            return false;
        };
        let reading = [force[x], force[z]];
        self.stale_ticks = if reading == self.last_interaction {
            self.stale_ticks.saturating_add(1)
        } else {
            0
        };
        self.last_interaction = reading;
        self.stale_ticks >= STALE_SENSOR_TICKS
    }

    /// Follows the force sensors with [`FORCE_TARE_TAU_S`] while `follow`, starting as the
    /// running mean of the readings so far (an average seeded by one reading would keep that
    /// reading's error for seconds: a simulated plant's first frame, before it has stepped,
    /// reads no load). Frozen otherwise (an exercise is supervised against the limb's resting
    /// load).
    fn follow_tare(
        &mut self,
        force: &[f64; MAX_FORCES],
        carried_weight: &[f64; MAX_FORCES],
        dt_s: f64,
        follow: bool,
    ) {
        let mean = 1.0 / (f64::from(self.tare_readings) + 1.0);
        let alpha = (dt_s / FORCE_TARE_TAU_S).max(mean).clamp(0.0, 1.0);
        let n = self.force_count;
        for (t, f) in self.force_tare[..n].iter_mut().zip(&force[..n]) {
            if !t.is_finite() {
                *t = *f;
            } else if follow {
                *t += alpha * (f - *t);
            }
        }
        if follow {
            self.tare_readings = self.tare_readings.saturating_add(1);
        }
        if follow {
            self.weight_tared = false;
        } else if !self.weight_tared {
            self.weight_tared = true;
            for (w0, w) in self.weight_tare.iter_mut().zip(carried_weight) {
                *w0 = if w.is_finite() { *w } else { 0.0 };
            }
        }
    }
}
