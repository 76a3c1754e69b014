//! Task-space impedance tracking of a circle with the 3RRP (000 §5.1, Fig. 5.2): 75 mm radius
//! at 0.5 Hz, 33 N/mm on the translations, the rotation held at 50 N·m/rad; thesis RMS
//! 2.1 mm, all modules connected.
//!
//! Procedure (the assembled device): from rest at home the reference moves to the circle's
//! start `(r, 0)` along a quintic in 1 s, then goes round, its speed raised smoothly over
//! the first period (discarded) and the RMS of the position error `|X_r − X|` (and of the
//! radial error `|X| − r`) is taken over the remaining `cycles` turns, from the encoders and
//! forward kinematics.
//!
//! **Thesis controller**: the runtime's task impedance at `stiffness_n_per_m`
//! ([`rig::runtime_task_gains`]: damping `2·0.8·√(k m_nominal)` on the velocity error, gravity
//! feed-forward of the nominal end-effector weight), rotation at
//! `rotation_stiffness_nm_per_rad`.
//!
//! **Why the twin errs less than the thesis.** At 33 N/mm, 2.1 mm RMS needs about 70 N of
//! disturbance. The assembled device's Coulomb friction (≈ 11 N, Table 4.8, calibrated) and
//! inertia (≤ 6.5 kg × 0.74 m/s² ≈ 5 N, §4.3) supply at most ~16 N: the twin gives ≈ 0.4 mm
//! with the thesis's stated controller, and no friction or inertia consistent with those
//! tables can give 2.1 mm. A damper acting on the measured velocity rather than on the
//! velocity error — a phase lag of `D v / K` — is the one mechanism that can: with the
//! runtime's damping (ζ = 0.8 on the assembled device's nominal inertia) it gives 5.3 mm
//! (reported as an extra row), with `ζ ≈ 0.3` about 2 mm.
//! The thesis states neither its damping nor its form, so the twin keeps the runtime's law.
//!
//! **Improved controller** (same stiffness and damping, i.e. the same rendered impedance):
//! feed-forward of the reference dynamics `M(X_r) Ẍ_r` with the calibrated task inertia of the
//! assembled device; Coulomb feed-forward of the six 3RRP friction elements along the
//! reference velocity ([`rig::rrp3_friction_feedforward`], `friction_compensation` × the
//! calibrated levels, smooth sign); the springs' residual moment on the rotation.

use nalgebra::Vector3;

use super::rig::{self, Rig, RigCommand};
use super::{ExperimentData, ExperimentError, ExperimentParams, ExperimentResult, Row, number};
use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::kinematics::rrp3::{self, TaskPose};
use crate::sim::AssistOnArmSim;
use crate::sim::assiston_plant::AssistOnArmParams;

const KEYS: [&str; 9] = [
    "radius_m",
    "frequency_hz",
    "stiffness_n_per_m",
    "rotation_stiffness_nm_per_rad",
    "cycles",
    "friction_compensation",
    "assembled",
    "seed",
    "improved",
];

/// Thesis RMS error, mm (000 §5.1).
pub const THESIS_RMS_MM: f64 = 2.1;

/// Width of the smooth sign of the friction feed-forward, rad/s of arm-joint speed (≈ 10 mm/s
/// of end-effector speed). Typical 0.01–0.1: narrower switches harder at reversals, wider
/// under-compensates slow motion.
pub const FRICTION_SIGN_WIDTH_RAD_PER_S: f64 = 0.05;

/// Default share of the calibrated Coulomb level fed forward, dimensionless. Typical 0.7–1.0:
/// more than the real friction would push the limb and make the device hunt around rest.
pub const FRICTION_COMPENSATION: f64 = 0.9;

const APPROACH_S: f64 = 1.0;

/// The reference: quintic approach from home to `(r, 0)` in [`APPROACH_S`], then the circle,
/// its angular rate raised smoothly from 0 to `ω` over the first period `T` (smoothstep), then
/// constant.
fn reference(t: f64, r: f64, w: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    if t < APPROACH_S {
        let s = t / APPROACH_S;
        let p = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let dp = 30.0 * s * s * (1.0 - s) * (1.0 - s) / APPROACH_S;
        let ddp = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (APPROACH_S * APPROACH_S);
        return (
            Vector3::new(r * p, 0.0, 0.0),
            Vector3::new(r * dp, 0.0, 0.0),
            Vector3::new(r * ddp, 0.0, 0.0),
        );
    }
    let period = 2.0 * core::f64::consts::PI / w;
    let tau = t - APPROACH_S;
    let (phi, dphi, ddphi) = if tau < period {
        let u = tau / period;
        (
            w * period * (u * u * u - 0.5 * u * u * u * u),
            w * (3.0 * u * u - 2.0 * u * u * u),
            w * 6.0 * u * (1.0 - u) / period,
        )
    } else {
        (w * (0.5 * period + tau - period), w, 0.0)
    };
    let (s, c) = phi.sin_cos();
    (
        Vector3::new(r * c, r * s, 0.0),
        Vector3::new(-r * dphi * s, r * dphi * c, 0.0),
        Vector3::new(
            -r * ddphi * s - r * dphi * dphi * c,
            r * ddphi * c - r * dphi * dphi * s,
            0.0,
        ),
    )
}

/// One run's results.
struct Run {
    rms_mm: f64,
    radial_rms_mm: f64,
    max_mm: f64,
    path: (Vec<f64>, Vec<f64>),
    error_t: Vec<f64>,
    error_mm: Vec<f64>,
    peaks: rig::Peaks,
}

#[derive(Debug, Clone, Copy)]
struct Setup {
    device: AssistOnArmParams,
    seed: u64,
    radius: f64,
    frequency: f64,
    k: f64,
    k_rot: f64,
    cycles: usize,
    improved: Option<f64>,
    damper_on_velocity: bool,
}

fn circle(s: Setup) -> Run {
    let gains = rig::runtime_task_gains(s.k, s.k_rot);
    let model = AssistOnArmSim::with_device_params(s.device, 0);
    let geometry = s.device.rrp3.geometry;
    let elbow = DeviceDescription::for_model(DeviceModel::AssistOnArm).home[assiston::ELBOW];
    let mut rig = Rig::new(AssistOnArmSim::with_device_params(s.device, s.seed));
    let w = 2.0 * core::f64::consts::PI * s.frequency;
    let period = 1.0 / s.frequency;
    let measure_from = APPROACH_S + period;
    let total = measure_from + s.cycles as f64 * period;
    let n = (total / rig::DT_S).round() as usize;
    let mut errors = Vec::new();
    let mut radial = Vec::new();
    let mut run = Run {
        rms_mm: 0.0,
        radial_rms_mm: 0.0,
        max_mm: 0.0,
        path: (Vec::new(), Vec::new()),
        error_t: Vec::new(),
        error_mm: Vec::new(),
        peaks: rig::Peaks::default(),
    };
    for k in 0..n {
        let t = rig.time_s();
        let (xr, vr, ar) = reference(t, s.radius, w);
        let sensed = *rig.sensed();
        let damped = if s.improved.is_none() && s.damper_on_velocity {
            Vector3::zeros()
        } else {
            vr
        };
        let mut wrench = rig::task_impedance(&gains, &xr, &damped, &sensed);
        if let Some(kappa) = s.improved {
            let m = model
                .mass_matrix(&xr)
                .unwrap_or_else(|_| nalgebra::Matrix3::zeros());
            wrench += m * ar;
            let p = &s.device.rrp3;
            wrench += rig::rrp3_friction_feedforward(
                &geometry,
                &xr,
                &vr,
                kappa * p.coulomb_nm,
                kappa * p.slider_coulomb_n,
                FRICTION_SIGN_WIDTH_RAD_PER_S,
            );
            // The springs' residual moment on the rotation at the held pose.
            let (_, g_theta, _) = s.device.gravity.residual(xr[2], elbow);
            wrench[2] -= g_theta;
        }
        let mut c = RigCommand::on();
        c.wrench = wrench;
        rig.step(&c);
        let t = rig.time_s();
        let x = rig.sensed().task();
        let (xr, _, _) = reference(t, s.radius, w);
        if t > measure_from {
            let e = (xr[0] - x[0]).hypot(xr[1] - x[1]);
            errors.push(e);
            radial.push(x[0].hypot(x[1]) - s.radius);
            run.max_mm = run.max_mm.max(e * 1e3);
            if k % 10 == 0 {
                run.path.0.push(x[0] * 1e3);
                run.path.1.push(x[1] * 1e3);
                run.error_t.push(t - measure_from);
                run.error_mm.push(e * 1e3);
            }
        }
    }
    run.rms_mm = rig::rms(&errors) * 1e3;
    run.radial_rms_mm = rig::rms(&radial) * 1e3;
    run.peaks = rig.peaks();
    run
}

/// Runs the experiment (keys: `radius_m` 0.075, `frequency_hz` 0.5, `stiffness_n_per_m`
/// 33000, `rotation_stiffness_nm_per_rad` 50, `cycles` 3, `friction_compensation` 0.9,
/// `assembled` true, `improved` true, `seed` 1).
pub fn run(params: &ExperimentParams) -> Result<ExperimentResult, ExperimentError> {
    rig::known_keys(params, &KEYS)?;
    let device = if rig::flag(params, "assembled", true)? {
        AssistOnArmParams::assembled()
    } else {
        AssistOnArmParams::rrp3_alone()
    };
    let geometry = device.rrp3.geometry;
    let radius = number(params, "radius_m", 0.075, (0.001, 0.2))?;
    // The circle must lie in the 3RRP's usable translational workspace (a disc of
    // `workspace_radius_m`, 120 mm: 000 §3.1.1).
    for k in 0..36 {
        let a = k as f64 * core::f64::consts::PI / 18.0;
        let pose = TaskPose {
            x_m: radius * a.cos(),
            z_m: radius * a.sin(),
            theta_rad: 0.0,
        };
        if rrp3::check_workspace(&geometry, &pose).is_err() {
            return Err(ExperimentError::Param(
                "radius_m".to_string(),
                format!(
                    "a circle of {radius} m leaves the 3RRP workspace (disc of {} m)",
                    geometry.workspace_radius_m
                ),
            ));
        }
    }
    let frequency = number(params, "frequency_hz", 0.5, (0.05, 3.0))?;
    let k = number(params, "stiffness_n_per_m", 33_000.0, (500.0, 60_000.0))?;
    let k_rot = number(params, "rotation_stiffness_nm_per_rad", 50.0, (1.0, 500.0))?;
    let cycles = number(params, "cycles", 3.0, (1.0, 20.0))?.round() as usize;
    let kappa = number(
        params,
        "friction_compensation",
        FRICTION_COMPENSATION,
        (0.0, 1.5),
    )?;
    let with_improved = rig::flag(params, "improved", true)?;
    let seed = number(params, "seed", 1.0, (0.0, 1e9))? as u64;

    let mut data = ExperimentData::default();
    rig::record_all(
        &mut data,
        &[
            ("radius_m", radius.into()),
            ("frequency_hz", frequency.into()),
            ("stiffness_n_per_m", k.into()),
            ("rotation_stiffness_nm_per_rad", k_rot.into()),
            ("cycles", (cycles as f64).into()),
            ("friction_compensation", kappa.into()),
            ("assembled", (device.distal_task_inertia != [0.0; 3]).into()),
            ("improved", with_improved.into()),
            ("seed", (seed as f64).into()),
        ],
    );
    let setup = Setup {
        device,
        seed,
        radius,
        frequency,
        k,
        k_rot,
        cycles,
        improved: None,
        damper_on_velocity: false,
    };
    let twin = circle(setup);
    // The alternative reading of the thesis's open-loop impedance (Fig. 5.6): the damper on
    // the measured velocity ("damping to ground") instead of the velocity error.
    let to_ground = circle(Setup {
        damper_on_velocity: true,
        ..setup
    });
    let better = with_improved.then(|| {
        circle(Setup {
            improved: Some(kappa),
            ..setup
        })
    });
    let thesis_setup = (radius - 0.075).abs() < 1e-12
        && (frequency - 0.5).abs() < 1e-12
        && (k - 33_000.0).abs() < 1e-9
        && (k_rot - 50.0).abs() < 1e-9;
    let thesis = thesis_setup.then_some(THESIS_RMS_MM);
    let with = |row: Row, v: Option<f64>| match v {
        Some(v) => row.with_improved(v),
        None => row,
    };
    let mut rows = vec![
        with(
            Row::new("RMS tracking error", "mm", thesis, twin.rms_mm),
            better.as_ref().map(|b| b.rms_mm),
        ),
        Row::new(
            "RMS tracking error, damper on the measured velocity (alternative reading)",
            "mm",
            None,
            to_ground.rms_mm,
        ),
        with(
            Row::new("RMS radial error", "mm", None, twin.radial_rms_mm),
            better.as_ref().map(|b| b.radial_rms_mm),
        ),
        with(
            Row::new("maximum tracking error", "mm", None, twin.max_mm),
            better.as_ref().map(|b| b.max_mm),
        ),
        Row::new(
            "3RRP workspace radius (circle must fit)",
            "mm",
            Some(120.0),
            geometry.workspace_radius_m * 1e3,
        ),
        with(
            Row::new(
                "peak task force applied",
                "N",
                None,
                twin.peaks.task_force_n,
            ),
            better.as_ref().map(|b| b.peaks.task_force_n),
        ),
    ];
    rows.extend(rig::peak_rows(
        "circle",
        &twin.peaks,
        better.as_ref().map(|b| &b.peaks),
    ));

    // Plots: the paths in the sagittal plane and the error over time.
    let m = 200;
    let ref_x: Vec<f64> = (0..=m)
        .map(|i| radius * 1e3 * (i as f64 / m as f64 * 2.0 * core::f64::consts::PI).cos())
        .collect();
    let ref_z: Vec<f64> = (0..=m)
        .map(|i| radius * 1e3 * (i as f64 / m as f64 * 2.0 * core::f64::consts::PI).sin())
        .collect();
    let mut paths = vec![
        rig::series("reference", "mm", "mm", ref_x, ref_z),
        rig::series(
            "twin (thesis controller)",
            "mm",
            "mm",
            twin.path.0,
            twin.path.1,
        ),
    ];
    let mut errors = vec![rig::series(
        "twin (thesis controller)",
        "s",
        "mm",
        twin.error_t,
        twin.error_mm,
    )];
    if let Some(b) = better {
        paths.push(rig::series("improved", "mm", "mm", b.path.0, b.path.1));
        errors.push(rig::series("improved", "s", "mm", b.error_t, b.error_mm));
    }
    data.plots.push(rig::plot(
        "3RRP circle: reference and actual end-effector paths (x, z)",
        "xy",
        paths,
    ));
    data.plots
        .push(rig::plot("3RRP circle: tracking error", "line", errors));
    Ok(ExperimentResult {
        experiment: "task_circle".to_string(),
        rows,
        data,
    })
}
