//! Bad commands: whatever sequence of commands arrives, at whatever ticks, with whatever
//! exercise parameters (most of them invalid), the runtime never asks a motor for a torque
//! above its drive's continuous limit (or any torque of a channel without a drive) and never
//! references a DoF outside its range. On the 5-DoF device the channels carry the
//! movement-space torque `Q` and the motors receive `J_a^{-T} Q`: the limit is checked there. Proptest over command sequences and parameters, on
//! both simulated devices.

use exoarm_control::MAX_DOFS;
use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::{Number as N, Text as T};
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::hardware::{ActuatorCommand, Hardware, MAX_CHANNELS, SensorFrame};
use exoarm_control::patient::PatientParams;
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_control::{Command, DeviceRuntime, DeviceState};
use proptest::prelude::*;
use proptest::strategy::ValueTree;

/// The simulated device, checking every write against the drive limits.
struct Checked {
    inner: Box<dyn Hardware + Send>,
    limit_nm: [f64; MAX_CHANNELS],
    worst: Option<String>,
    /// The 5-DoF geometry (its motor map), on that device.
    oc5: Option<exoarm_control::kinematics::oc5::Oc5Geometry>,
    /// The positions of the last read (what the runtime computed its command at).
    position: [f64; MAX_CHANNELS],
}

impl Checked {
    /// The torque each motor is asked for: the channels, or `J_a^{-T} Q` on the 5-DoF device.
    fn motor_torques(&self, command: &ActuatorCommand) -> [f64; MAX_CHANNELS] {
        let Some(g) = &self.oc5 else {
            return command.motor_torque_nm;
        };
        let mut out = [f64::NAN; MAX_CHANNELS];
        let q: [f64; 5] = self.position[..5].try_into().unwrap();
        let generalized = nalgebra::SVector::<f64, 5>::from_fn(|i, _| command.motor_torque_nm[i]);
        if let Some(tau) = exoarm_control::kinematics::oc5::actuated_rate_jacobian(g, &q)
            .ok()
            .and_then(|ja| ja.transpose().lu().solve(&generalized))
        {
            out[..5].copy_from_slice(tau.as_slice());
            out[5..].copy_from_slice(&command.motor_torque_nm[5..]);
        }
        out
    }
}

impl Hardware for Checked {
    fn read(&mut self, now_s: f64, frame: &mut SensorFrame) {
        self.inner.read(now_s, frame);
        self.position = frame.position;
    }

    fn write(&mut self, now_s: f64, command: &ActuatorCommand) {
        let motors = if command.enabled {
            self.motor_torques(command)
        } else {
            command.motor_torque_nm
        };
        for (c, (&tau, &limit)) in motors.iter().zip(&self.limit_nm).enumerate() {
            let ok = tau.is_finite() && tau.abs() <= limit * (1.0 + 1e-9) + 1e-9;
            if !ok && self.worst.is_none() {
                self.worst = Some(format!(
                    "t {now_s:.3} s channel {c}: {tau} N·m, limit {limit}"
                ));
            }
        }
        self.inner.write(now_s, command);
    }
}

/// Starts accepted over all cases (printed, so a run shows the property was exercised).
static ACCEPTED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

#[derive(Debug, Clone)]
enum Step {
    Tick(u16),
    Start {
        ty: ExerciseType,
        mode: Mode,
        center: f64,
        amplitude: f64,
        frequency: f64,
        amplitude_m: f64,
    },
    Pause,
    Resume,
    Stop,
    Estop,
    Reset,
    Heartbeat,
}

fn step() -> impl Strategy<Value = Step> {
    prop_oneof![
        4 => (1u16..600).prop_map(Step::Tick),
        3 => (
            prop::sample::select(ExerciseType::ALL.to_vec()),
            prop::sample::select(Mode::ALL.to_vec()),
            -3.5f64..3.5,
            -0.5f64..3.5,
            -0.5f64..3.0,
            -0.05f64..0.2,
        )
            .prop_map(|(ty, mode, center, amplitude, frequency, amplitude_m)| Step::Start {
                ty,
                mode,
                center,
                amplitude,
                frequency,
                amplitude_m,
            }),
        1 => Just(Step::Pause),
        1 => Just(Step::Resume),
        1 => Just(Step::Stop),
        1 => Just(Step::Estop),
        1 => Just(Step::Reset),
        1 => Just(Step::Heartbeat),
    ]
}

fn run(model: DeviceModel, steps: &[Step]) -> Result<(), TestCaseError> {
    let d = DeviceDescription::for_model(model);
    let mut limit_nm = [0.0; MAX_CHANNELS];
    for a in d.limits.actuators {
        limit_nm[a.dof_index] = a.continuous_torque_nm;
    }
    let hw = Checked {
        // A weak, heavy arm strapped in: the controller has something to push against.
        inner: simulated_patient_hardware(
            &d,
            PatientParams::preset("severe_hemiparesis").unwrap(),
            11,
        ),
        limit_nm,
        worst: None,
        oc5: d.geometry.oc5,
        position: [0.0; MAX_CHANNELS],
    };
    let mut rt = DeviceRuntime::new(d.clone(), hw);
    let mut t = 0.0;
    let mut token = 1;
    let mut accepted = 0;
    // Per DoF, how far beyond its range the limb has been since the last exercise ran.
    let mut limb_beyond = [0.0f64; MAX_DOFS];
    let mut tick = |rt: &mut DeviceRuntime<Checked>, t: &mut f64| -> Result<(), TestCaseError> {
        *t += 1e-3;
        let s = rt.tick(*t, &mut |_| {});
        for (i, dof) in d.dofs.iter().enumerate().take(MAX_DOFS) {
            let r = s.reference[i];
            if r.is_nan()
                || d.is_derived(i) && !matches!(dof.name, "gh_x_m" | "gh_z_m" | "flexion_rad")
            {
                continue;
            }
            // The reference may lie beyond the range only as far as the limb has been since
            // the last exercise (a limp arm that fell there, brought back by homing; a
            // protective hold where the limb came to rest, up to its 5 mm / 0.05 rad lead).
            let beyond = |x: f64| (dof.min - x).max(x - dof.max).max(0.0);
            let p = s.position[i];
            if s.state == DeviceState::Running {
                limb_beyond[i] = 0.0;
            }
            if p.is_finite() {
                limb_beyond[i] = limb_beyond[i].max(beyond(p));
            }
            let allowed = limb_beyond[i]
                + if matches!(s.state, DeviceState::Stopping) {
                    0.051
                } else {
                    1e-9
                };
            prop_assert!(
                beyond(r) <= allowed,
                "t {:.3}: {} reference {r} outside {} .. {} ({:?})",
                *t,
                dof.name,
                dof.min,
                dof.max,
                s.state
            );
        }
        Ok(())
    };
    for _ in 0..600 {
        tick(&mut rt, &mut t)?;
    }
    for step in steps {
        match step {
            Step::Tick(n) => {
                for _ in 0..*n {
                    tick(&mut rt, &mut t)?;
                }
            }
            Step::Start {
                ty,
                mode,
                center,
                amplitude,
                frequency,
                amplitude_m,
            } => {
                // Draws with `center` ≥ −1.5 are mapped into valid ranges (the moved DoF's
                // allowed range, GH amplitudes of 5-30 mm, 0.1-1 Hz), so many starts are
                // accepted; the others are taken as drawn (mostly refused).
                let biased = *center >= -1.5;
                let frac = (center + 1.5) / 5.0;
                let (center, amplitude) =
                    match exoarm_control::exercise::joint::allowed_range(&d, *ty) {
                        Some((lo, hi)) if biased => {
                            let c = lo + (hi - lo) * (0.2 + 0.6 * frac);
                            let room = (c - lo).min(hi - c);
                            (
                                c,
                                (room * amplitude.abs() / 3.5).clamp(0.02, room.max(0.02)),
                            )
                        }
                        _ if biased => (0.0, 0.2 + 0.8 * amplitude.abs() / 3.5),
                        _ => (*center, *amplitude),
                    };
                let (frequency, amplitude_m) = if biased {
                    (
                        0.1 + 0.9 * frequency.abs() / 3.0,
                        0.005 + 0.025 * amplitude_m.abs() / 0.2,
                    )
                } else {
                    (*frequency, *amplitude_m)
                };
                let params = [
                    ("center_rad", N(center)),
                    ("amplitude_rad", N(amplitude)),
                    ("amplitude_m", N(amplitude_m)),
                    ("frequency_hz", N(frequency)),
                    ("pattern", T("circle")),
                    ("movement", T("flexion")),
                    ("form", T("guided")),
                    ("target_x_m", N(amplitude_m * 0.1)),
                    ("target_z_m", N(-amplitude_m * 0.1)),
                    ("arm_amplitude_rad", N(0.3)),
                    ("stiffness_n_per_m", N(2000.0)),
                    ("repetitions", N(1.0)),
                ];
                if let Ok(plan) = plan_exercise(&d, *ty, *mode, &ParamList(&params)) {
                    accepted += 1;
                    token += 1;
                    rt.command(token, Command::Start { token, plan }, &mut |_| {});
                }
            }
            Step::Pause => rt.command(0, Command::Pause, &mut |_| {}),
            Step::Resume => rt.command(0, Command::Resume, &mut |_| {}),
            Step::Stop => rt.command(0, Command::Stop, &mut |_| {}),
            Step::Estop => rt.command(0, Command::Estop, &mut |_| {}),
            Step::Reset => rt.command(0, Command::Reset, &mut |_| {}),
            Step::Heartbeat => rt.command(0, Command::Heartbeat, &mut |_| {}),
        }
    }
    for _ in 0..300 {
        tick(&mut rt, &mut t)?;
    }
    ACCEPTED.fetch_add(accepted, std::sync::atomic::Ordering::Relaxed);
    let worst = rt.hardware().worst.clone();
    prop_assert!(worst.is_none(), "{}", worst.unwrap_or_default());
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn no_command_sequence_drives_the_assiston_arm_beyond_its_limits(
        steps in prop::collection::vec(step(), 1..24)
    ) {
        run(DeviceModel::AssistOnArm, &steps)?;
    }

    #[test]
    fn no_command_sequence_drives_the_5dof_device_beyond_its_limits(
        steps in prop::collection::vec(step(), 1..24)
    ) {
        run(DeviceModel::Overconstrained5Dof, &steps)?;
    }
}

#[test]
fn the_command_fuzz_starts_exercises() {
    // Its own run of the strategy: enough starts are accepted for the property to mean
    // something.
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let before = ACCEPTED.load(std::sync::atomic::Ordering::Relaxed);
    for _ in 0..8 {
        let steps = prop::collection::vec(step(), 12..24)
            .new_tree(&mut runner)
            .unwrap()
            .current();
        run(DeviceModel::AssistOnArm, &steps).unwrap();
    }
    let accepted = ACCEPTED.load(std::sync::atomic::Ordering::Relaxed) - before;
    assert!(
        accepted >= 8,
        "only {accepted} starts accepted in 8 sequences"
    );
}
