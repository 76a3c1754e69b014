//! Joint-space impedance tracking of sines on the three joint-level actuated DoFs (000 §5.1,
//! Figs. 5.1, 5.3, 5.4): abduction 60° at 1/6 Hz and 50 N·m/rad (thesis RMS 5.18°, stick–slip
//! of the polymer bearing), internal/external rotation 90° at 1.33 Hz and 100 N·m/rad (0.85°),
//! elbow 60° at 0.5 Hz and 85 N·m/rad (1.62°, Bowden backlash).
//!
//! **Amplitude** is read as the zero-to-peak amplitude `A` of `c + A sin(ω t)` — the usual
//! meaning of "a sinusoidal reference with 60° amplitude" (000 §5.1 and device-facts say
//! "amplitude"; the flexion experiment's "100° magnitude" is a range, see [`super::sh_flexion`]).
//! Centres: the middle of the abduction range (35°), 0° for internal/external rotation, 75°
//! for the elbow (15°…135°, inside its 0°…146° range).
//!
//! Procedure (one fresh twin per joint, the assembled device): the other actuated DoFs held
//! at home (3RRP at the runtime's idle stiffness, the other joints at 50 N·m/rad); the
//! amplitude rises smoothly over the first period (discarded), then `cycles` periods are
//! measured. The error is `r − q` with `q` the joint's encoder, as the thesis measured it. On
//! the elbow that encoder sits on the motor, before the Bowden cable: the error of the joint
//! side itself — where the backlash shows and what the patient's elbow follows — is reported
//! beside it.
//!
//! **Thesis controller**: `τ = k (r − q) + d (ṙ − q̇)` ([`control_law::joint_impedance_torque`])
//! with the runtime's damping `2·0.8·√(k I_nominal)`.
//!
//! **Improved controller** (same `k`, `d`): feed-forward of the reference dynamics
//! `I r̈ + b ṙ` with the calibrated joint inertia and viscous friction, Coulomb feed-forward
//! `friction_compensation · f_kinetic · sgn_w(ṙ)` (smooth sign), on the elbow the gravity
//! moment of the forearm module and backlash compensation: the motor is driven half the
//! dead band (and the cable's stretch under the feed-forward torque) ahead in the direction of
//! the reference velocity, so the cable is taken up before the joint has to move.

use super::rig::{self, Rig, RigCommand, Sine};
use super::{ExperimentData, ExperimentError, ExperimentParams, ExperimentResult, Row, number};
use crate::control_law;
use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::sample::MAX_DOFS;
use crate::sim::AssistOnArmSim;
use crate::sim::assiston_plant::AssistOnArmParams;
use nalgebra::Vector3;

/// Width of the smooth sign of the friction and backlash feed-forward, rad/s. Typical
/// 0.02–0.2: narrower switches harder at reversals (chatter), wider under-compensates slow
/// motion.
pub const SIGN_WIDTH_RAD_PER_S: f64 = 0.05;

/// Default share of the calibrated kinetic friction fed forward, dimensionless. Typical
/// 0.7–1.0 (over-compensation drives the joint through its stiction and makes it hunt).
pub const FRICTION_COMPENSATION: f64 = 0.9;

/// Hold stiffness of the joints not under test, N·m/rad.
const HOLD_NM_PER_RAD: f64 = 50.0;

/// One joint experiment as the thesis set it up.
#[derive(Debug, Clone, Copy)]
struct JointSpec {
    key: &'static str,
    label: &'static str,
    dof: usize,
    amplitude_deg: f64,
    frequency_hz: f64,
    stiffness: f64,
    center_deg: f64,
    thesis_rms_deg: f64,
}

const JOINTS: [JointSpec; 3] = [
    JointSpec {
        key: "abduction",
        label: "abduction",
        dof: assiston::ABDUCTION,
        amplitude_deg: 60.0,
        frequency_hz: 1.0 / 6.0,
        stiffness: 50.0,
        center_deg: 35.0,
        thesis_rms_deg: 5.18,
    },
    JointSpec {
        key: "ie_rotation",
        label: "internal/external rotation",
        dof: assiston::IE_ROTATION,
        amplitude_deg: 90.0,
        frequency_hz: 1.33,
        stiffness: 100.0,
        center_deg: 0.0,
        thesis_rms_deg: 0.85,
    },
    JointSpec {
        key: "elbow",
        label: "elbow",
        dof: assiston::ELBOW,
        amplitude_deg: 60.0,
        frequency_hz: 0.5,
        stiffness: 85.0,
        center_deg: 75.0,
        thesis_rms_deg: 1.62,
    },
];

/// The resolved set-up of one joint.
#[derive(Debug, Clone, Copy)]
struct Setup {
    dof: usize,
    sine: Sine,
    stiffness: f64,
    cycles: usize,
    /// `Some(friction share)` for the improved controller.
    improved: Option<f64>,
}

/// One run's results.
struct Run {
    /// RMS of the error at the joint side (true link angle), rad.
    joint_rms: f64,
    /// RMS of the error at the encoder (the thesis's measurement), rad.
    encoder_rms: f64,
    t: Vec<f64>,
    reference: Vec<f64>,
    actual: Vec<f64>,
    peaks: rig::Peaks,
}

/// Reference with a smooth amplitude ramp over the first period.
fn reference(sine: &Sine, t: f64) -> (f64, f64, f64) {
    let period = 1.0 / sine.frequency_hz;
    let w = 2.0 * core::f64::consts::PI * sine.frequency_hz;
    let u = (t / period).clamp(0.0, 1.0);
    let (e, de, dde) = if t < period {
        (
            u * u * (3.0 - 2.0 * u),
            6.0 * u * (1.0 - u) / period,
            6.0 * (1.0 - 2.0 * u) / (period * period),
        )
    } else {
        (1.0, 0.0, 0.0)
    };
    let a = sine.amplitude;
    let (s, c) = (w * t).sin_cos();
    (
        sine.center + a * e * s,
        a * (de * s + e * w * c),
        a * (dde * s + 2.0 * de * w * c - e * w * w * s),
    )
}

fn run_joint(device: AssistOnArmParams, seed: u64, s: Setup) -> Run {
    let description = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let mut sim = AssistOnArmSim::with_device_params(device, seed);
    let home = description.home;
    let start = s.sine.center;
    sim.set_joint(s.dof, start, 0.0);
    let mut rig = Rig::new(sim);
    let hold = rig::runtime_task_gains(
        control_law::presets::IDLE_STIFFNESS_N_PER_M,
        control_law::presets::IDLE_STIFFNESS_NM_PER_RAD,
    );
    let d = rig::runtime_joint_damping(s.dof, s.stiffness);
    let period = 1.0 / s.sine.frequency_hz;
    let total = (1 + s.cycles) as f64 * period;
    let n = (total / rig::DT_S).round() as usize;
    let el = &device.elbow;
    // The controller's model of the joint (the calibrated twin's parameters).
    let (inertia, kinetic, viscous) = match s.dof {
        assiston::ABDUCTION => (
            device.abduction.inertia_kgm2(),
            device.abduction.friction.kinetic_nm,
            device.abduction.friction.viscous_nm_s_per_rad,
        ),
        assiston::IE_ROTATION => (
            device.ie_rotation.inertia_kgm2(),
            device.ie_rotation.friction.kinetic_nm,
            device.ie_rotation.friction.viscous_nm_s_per_rad,
        ),
        _ => (
            el.motor_inertia_kgm2() + el.link_inertia_kgm2,
            el.motor_friction.kinetic_nm + el.joint_friction.kinetic_nm,
            el.motor_friction.viscous_nm_s_per_rad + el.joint_friction.viscous_nm_s_per_rad,
        ),
    };
    let mut errors = Vec::new();
    let mut encoder_errors = Vec::new();
    let mut out = Run {
        joint_rms: 0.0,
        encoder_rms: 0.0,
        t: Vec::new(),
        reference: Vec::new(),
        actual: Vec::new(),
        peaks: rig::Peaks::default(),
    };
    let mut matched = rig::MatchedVelocity::new();
    for k in 0..n {
        let t = rig.time_s();
        let (r, dr, ddr) = reference(&s.sine, t);
        let sensed = *rig.sensed();
        let mut reference_array = [0.0; MAX_DOFS];
        reference_array[s.dof] = r;
        let dr_matched = matched.update(&reference_array)[s.dof];
        let mut c = RigCommand::on();
        c.wrench = rig::task_impedance(&hold, &Vector3::zeros(), &Vector3::zeros(), &sensed);
        for &j in &rig::JOINT_DOFS {
            if j != s.dof {
                let dj = rig::runtime_joint_damping(j, HOLD_NM_PER_RAD);
                c.joint_nm[j] = control_law::joint_impedance_torque(
                    HOLD_NM_PER_RAD,
                    dj,
                    home[j],
                    0.0,
                    sensed.position[j],
                    sensed.velocity[j],
                );
            }
        }
        let mut target = r;
        let mut damping_reference = dr;
        let mut ff = 0.0;
        if let Some(kappa) = s.improved {
            damping_reference = dr_matched;
            let sgn = rig::smooth_sign(dr, SIGN_WIDTH_RAD_PER_S);
            ff = inertia * ddr + viscous * dr + kappa * kinetic * sgn;
            if s.dof == assiston::ELBOW {
                // Forearm module's weight on the elbow (the springs do not help it).
                let (_, _, g_elbow) = device
                    .gravity
                    .residual(sensed.position[assiston::FLEXION], r);
                ff -= g_elbow;
                // Backlash and cable stretch: drive the motor ahead by half the dead band
                // and by the stretch the joint-side torque needs.
                let joint_side = el.link_inertia_kgm2 * ddr
                    + el.joint_friction.kinetic_nm * kappa * sgn
                    - g_elbow;
                target += 0.5 * el.backlash_rad * sgn + joint_side / el.cable_stiffness_nm_per_rad;
            }
        }
        c.joint_nm[s.dof] = control_law::joint_impedance_torque(
            s.stiffness,
            d,
            target,
            damping_reference,
            sensed.position[s.dof],
            sensed.velocity[s.dof],
        ) + ff;
        rig.step(&c);
        let t = rig.time_s();
        let (r, _, _) = reference(&s.sine, t);
        let encoder = rig.sensed().position[s.dof];
        let joint = rig.sim().joint_position(s.dof);
        if t > period {
            errors.push(r - joint);
            encoder_errors.push(r - encoder);
            if k % 10 == 0 {
                out.t.push(t - period);
                out.reference.push(r.to_degrees());
                out.actual.push(joint.to_degrees());
            }
        }
    }
    out.joint_rms = rig::rms(&errors);
    out.encoder_rms = rig::rms(&encoder_errors);
    out.peaks = rig.peaks();
    out
}

/// Runs the experiment. Keys per joint (`abduction`, `ie_rotation`, `elbow`):
/// `{joint}_amplitude_rad`, `{joint}_frequency_hz`, `{joint}_stiffness_nm_per_rad`,
/// `{joint}_center_rad` (thesis set-up by default); common: `cycles` 2 (measured periods after
/// the ramp-in), `friction_compensation` 0.9, `joints` (all by default; `"abduction"`,
/// `"ie_rotation"` or `"elbow"` runs one), `improved` true, `assembled` true, `seed` 1.
pub fn run(params: &ExperimentParams) -> Result<ExperimentResult, ExperimentError> {
    let mut keys: Vec<String> = [
        "cycles",
        "friction_compensation",
        "joints",
        "improved",
        "assembled",
        "seed",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for j in &JOINTS {
        for suffix in [
            "amplitude_rad",
            "frequency_hz",
            "stiffness_nm_per_rad",
            "center_rad",
        ] {
            keys.push(format!("{}_{suffix}", j.key));
        }
    }
    let key_refs: Vec<&str> = keys.iter().map(String::as_str).collect();
    rig::known_keys(params, &key_refs)?;
    let cycles = number(params, "cycles", 2.0, (1.0, 20.0))?.round() as usize;
    let kappa = number(
        params,
        "friction_compensation",
        FRICTION_COMPENSATION,
        (0.0, 1.5),
    )?;
    let only = rig::choice(
        params,
        "joints",
        "all",
        &["all", "abduction", "ie_rotation", "elbow"],
    )?;
    let with_improved = rig::flag(params, "improved", true)?;
    let device = if rig::flag(params, "assembled", true)? {
        AssistOnArmParams::assembled()
    } else {
        AssistOnArmParams::rrp3_alone()
    };
    let seed = number(params, "seed", 1.0, (0.0, 1e9))? as u64;
    let description = DeviceDescription::for_model(DeviceModel::AssistOnArm);

    let mut data = ExperimentData::default();
    rig::record_all(
        &mut data,
        &[
            ("cycles", (cycles as f64).into()),
            ("friction_compensation", kappa.into()),
            ("joints", only.into()),
            ("improved", with_improved.into()),
            ("assembled", (device.distal_task_inertia != [0.0; 3]).into()),
            ("seed", (seed as f64).into()),
            ("amplitude_convention", "zero-to-peak".into()),
        ],
    );
    let mut rows = Vec::new();
    for j in &JOINTS {
        if only != "all" && only != j.key {
            continue;
        }
        let spec = description.dofs[j.dof];
        let amplitude = number(
            params,
            &format!("{}_amplitude_rad", j.key),
            j.amplitude_deg.to_radians(),
            (0.0, 2.0),
        )?;
        let frequency = number(
            params,
            &format!("{}_frequency_hz", j.key),
            j.frequency_hz,
            (0.02, 3.0),
        )?;
        let stiffness = number(
            params,
            &format!("{}_stiffness_nm_per_rad", j.key),
            j.stiffness,
            (1.0, 1000.0),
        )?;
        let center = number(
            params,
            &format!("{}_center_rad", j.key),
            j.center_deg.to_radians(),
            (spec.min, spec.max),
        )?;
        for (key, v) in [
            ("amplitude_rad", amplitude),
            ("frequency_hz", frequency),
            ("stiffness_nm_per_rad", stiffness),
            ("center_rad", center),
        ] {
            super::record(&mut data, &format!("{}_{key}", j.key), v);
        }
        let setup = Setup {
            dof: j.dof,
            sine: Sine {
                center,
                amplitude,
                frequency_hz: frequency,
                phase_rad: 0.0,
            },
            stiffness,
            cycles,
            improved: None,
        };
        let twin = run_joint(device, seed, setup);
        let better = with_improved.then(|| {
            run_joint(
                device,
                seed,
                Setup {
                    improved: Some(kappa),
                    ..setup
                },
            )
        });
        let thesis_setup = (amplitude - j.amplitude_deg.to_radians()).abs() < 1e-9
            && (frequency - j.frequency_hz).abs() < 1e-9
            && (stiffness - j.stiffness).abs() < 1e-9;
        let mut row = Row::new(
            &format!("{} RMS tracking error", j.label),
            "°",
            thesis_setup.then_some(j.thesis_rms_deg),
            twin.encoder_rms.to_degrees(),
        );
        if let Some(b) = &better {
            row = row.with_improved(b.encoder_rms.to_degrees());
        }
        rows.push(row);
        if j.dof == assiston::ELBOW {
            let mut row = Row::new(
                "elbow RMS error at the joint side (behind the backlash)",
                "°",
                None,
                twin.joint_rms.to_degrees(),
            );
            if let Some(b) = &better {
                row = row.with_improved(b.joint_rms.to_degrees());
            }
            rows.push(row);
        }
        rows.extend(rig::peak_rows(
            j.label,
            &twin.peaks,
            better.as_ref().map(|b| &b.peaks),
        ));
        let mut series = vec![
            rig::series(
                "reference",
                "s",
                "°",
                twin.t.clone(),
                twin.reference.clone(),
            ),
            rig::series("twin (thesis controller)", "s", "°", twin.t, twin.actual),
        ];
        if let Some(b) = better {
            series.push(rig::series("improved", "s", "°", b.t, b.actual));
        }
        data.plots.push(rig::plot(
            &format!("{}: reference and actual joint angle", j.label),
            "line",
            series,
        ));
    }
    Ok(ExperimentResult {
        experiment: "joint_sines".to_string(),
        rows,
        data,
    })
}
