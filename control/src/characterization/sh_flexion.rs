//! Shoulder flexion/extension with a volunteer (000 §5.2, Figs. 5.7–5.10): a sine on the 3RRP
//! rotation under open-loop impedance (thesis RMS 4.63°) and closed-loop impedance with the
//! end-effector F/T sensor and inner force gain 0.5 (thesis 2.39°); the GH centre's loop in
//! the sagittal plane (Fig. 5.8).
//!
//! Set-up (000 §5.2): rotation 50 N·m/rad, translations 12.5 N/m open-loop and 10 N/m
//! closed-loop ("very low stiffness ... translations due to SH rhythm are left to the
//! subject"), abduction held at 50 N·m/rad; a `healthy` simulated volunteer strapped into the
//! assembled device, the springs preloaded for the volunteer's arm; the internal/external
//! rotation and the elbow held at their home angles (100 and 85 N·m/rad, the thesis's joint
//! gains).
//!
//! **"100° magnitude"** is read as the range of the movement: `θ_r = 50° − 50° cos(ω t)`, from
//! the hanging arm (0°) to 100° of flexion and back. A ±100° sine about any centre would leave
//! the 3RRP's −50°…150° rotation range or the volunteer's 50° of extension.
//!
//! The volunteer ([`Patient`]) is relaxed by default (`effort` 0): the thesis imposes the
//! rotation on the subject and leaves only "the translations due to SH rhythm" to them, which
//! the girdle model produces passively (its SH-rhythm coupling and capsule), with the arm's
//! weight, inertia and passive tissue. A volunteer who tries to follow (`effort` > 0) tracks
//! the visual target with its 180 ms reaction delay and adds error (≈ 9° at the preset's 0.5).
//!
//! **Closed loop** (000 Fig. 5.9, as `DeviceRuntime::control`): `F = F_imp + K_f (F_imp + F_s)`
//! with `F_s` the sensor's reading of the limb's wrench on the device less its tare (taken at
//! rest before the movement) and `F_imp` without its gravity feed-forward; the net force on
//! the mechanism is then `(1 + K_f)(F_imp + F_s)`: the device's own friction and inertia are
//! divided by `1 + K_f`, the balance between the impedance and the limb is not.
//!
//! **Why the twin's figures exceed the thesis's.** Open loop the twin's error (≈ 6°) is the
//! calibrated rotation friction (2.56 N·m, Table 4.8: 2.9° at 50 N·m/rad), the inertia of
//! device and arm (1.3 kg·m², §4.3, plus ≈ 0.3 kg·m²), the springs' residual with the elbow at
//! 90° (> 70 % compensated, not 100 %) and the arm's tissue. Closed loop, a proportional inner
//! gain of 0.5 can divide at most the part of the error that acts inside the loop by 1.5; the
//! thesis's 4.63° → 2.39° (÷ 1.94) is more than any part can shrink, so the closed-loop figure
//! is out of reach of the stated law for any plant (the twin: ÷ 1.1, the limb's share — which
//! the loop amplifies with the impedance — being large).
//!
//! **Improved controller** (same impedance and force gain): feed-forward of the reference
//! dynamics — the assembled device's calibrated rotational inertia and the nominal arm's
//! (`patient::arm_added_inertia`) times `θ̈_r`, the springs' residual and the nominal arm's
//! weight (`patient::arm_weight_force`) at the reference pose, the 3RRP's Coulomb friction
//! along the reference velocity —, the limb's part multiplied by `1 + K_f` because the force
//! loop sees it; the damping on the matched reference velocity ([`rig::MatchedVelocity`]); and
//! a repetitive feed-forward ([`rig::RepetitiveFeedforward`]) that learns, over
//! `learning_cycles` periods, what repeats every cycle and no model knows (the arm's passive
//! tissue, the girdle's coupling torque). The feedback — the impedance against any new
//! deviation — is the thesis's.

use nalgebra::Vector3;

use super::rig::{self, Rig, RigCommand};
use super::{ExperimentData, ExperimentError, ExperimentParams, ExperimentResult, Row, number};
use crate::control_law;
use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::patient::{self, Patient, PatientParams};
use crate::sample::MAX_DOFS;
use crate::sim::AssistOnArmSim;
use crate::sim::assiston_plant::AssistOnArmParams;

const KEYS: [&str; 14] = [
    "learning_cycles",
    "amplitude_rad",
    "center_rad",
    "frequency_hz",
    "rotation_stiffness_nm_per_rad",
    "translation_stiffness_open_n_per_m",
    "translation_stiffness_closed_n_per_m",
    "force_gain",
    "cycles",
    "preset",
    "effort",
    "friction_compensation",
    "improved",
    "seed",
];

/// Thesis RMS errors, degrees: open loop, closed loop (000 §5.2).
pub const THESIS_RMS_DEG: [f64; 2] = [4.63, 2.39];

/// Hold stiffness of the abduction in this experiment (000 §5.2), N·m/rad.
const ABDUCTION_HOLD_NM_PER_RAD: f64 = 50.0;
/// Hold stiffnesses of internal/external rotation and elbow (the thesis's joint gains).
const IE_HOLD_NM_PER_RAD: f64 = 100.0;
const ELBOW_HOLD_NM_PER_RAD: f64 = 85.0;

/// Settling time before the movement (the volunteer at rest, the sensor tared), s.
const SETTLE_S: f64 = 2.0;
/// The tare is the mean sensor reading over this last part of the settling, s.
const TARE_S: f64 = 0.2;

#[derive(Debug, Clone, Copy)]
struct Setup {
    device: AssistOnArmParams,
    patient: PatientParams,
    seed: u64,
    amplitude: f64,
    center: f64,
    frequency: f64,
    k_rot: f64,
    k_trans: f64,
    force_gain: f64,
    cycles: usize,
    improved: Option<f64>,
    /// Learning periods before the measured ones (improved controller only).
    learn_cycles: usize,
}

/// Learning gain of the repetitive feed-forward, N·m per rad of error per period (half the
/// thesis's 50 N·m/rad: the periodic error roughly halves each period). Typical 0.3–0.8 × k.
pub const LEARNING_GAIN_NM_PER_RAD: f64 = 25.0;
/// Phase lead of the learning update, s (the impedance answers a torque within ~20 ms).
pub const LEARNING_LEAD_S: f64 = 0.02;
/// Smoothing window of the learned profile, s (keeps sensor noise from accumulating).
pub const LEARNING_SMOOTHING_S: f64 = 0.1;
/// Bound of the learned torque, N·m (below a third of the healthy shoulder's 27 N·m).
pub const LEARNING_LIMIT_NM: f64 = 8.0;

struct Run {
    rms: f64,
    t: Vec<f64>,
    reference: Vec<f64>,
    actual: Vec<f64>,
    /// GH centre (x, z) in mm while flexing and while extending.
    flexing: (Vec<f64>, Vec<f64>),
    extending: (Vec<f64>, Vec<f64>),
    gh_range_mm: [f64; 2],
    peaks: rig::Peaks,
}

fn reference(s: &Setup, t: f64) -> (f64, f64, f64) {
    let w = 2.0 * core::f64::consts::PI * s.frequency;
    let (sn, c) = (w * t).sin_cos();
    (
        s.center - s.amplitude * c,
        s.amplitude * w * sn,
        s.amplitude * w * w * c,
    )
}

fn session(s: Setup) -> Run {
    let description = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let mut device = s.device;
    device.gravity.preload_arm_mass_kg = s.patient.segments.arm_mass_kg();

    let model = AssistOnArmSim::with_device_params(device, 0);
    let body = Patient::new(&description, s.patient, s.seed);
    let mut sim = AssistOnArmSim::with_device_params(device, s.seed).with_body(Box::new(body));
    let (theta0, _, _) = reference(&s, 0.0);
    let _ = sim.set_state(
        crate::kinematics::rrp3::TaskPose {
            x_m: 0.0,
            z_m: 0.0,
            theta_rad: theta0,
        },
        Vector3::zeros(),
    );
    let mut rig = Rig::new(sim);
    let gains = rig::runtime_task_gains(s.k_trans, s.k_rot);
    let mut home = [0.0; MAX_DOFS];
    home[..description.home.len()].copy_from_slice(description.home);

    let geometry = device.rrp3.geometry;
    let holds = [
        (assiston::ABDUCTION, ABDUCTION_HOLD_NM_PER_RAD),
        (assiston::IE_ROTATION, IE_HOLD_NM_PER_RAD),
        (assiston::ELBOW, ELBOW_HOLD_NM_PER_RAD),
    ];
    let period = 1.0 / s.frequency;
    let settle = (SETTLE_S / rig::DT_S).round() as usize;
    let tare_from = ((SETTLE_S - TARE_S) / rig::DT_S).round() as usize;
    let learn = if s.improved.is_some() {
        s.learn_cycles
    } else {
        0
    };
    let moving = ((s.cycles + learn) as f64 * period / rig::DT_S).round() as usize;
    let measure_from = settle + (learn as f64 * period / rig::DT_S).round() as usize;
    let mut learner = rig::RepetitiveFeedforward::new(
        period,
        LEARNING_GAIN_NM_PER_RAD,
        LEARNING_LEAD_S,
        LEARNING_SMOOTHING_S,
        LEARNING_LIMIT_NM,
    );
    let mut tare = Vector3::zeros();
    let mut tare_count = 0.0;
    let mut matched = rig::MatchedVelocity::new();
    let mut errors = Vec::new();
    let mut out = Run {
        rms: 0.0,
        t: Vec::new(),
        reference: Vec::new(),
        actual: Vec::new(),
        flexing: (Vec::new(), Vec::new()),
        extending: (Vec::new(), Vec::new()),
        gh_range_mm: [0.0; 2],
        peaks: rig::Peaks::default(),
    };
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for k in 0..settle + moving {
        let t = (k as f64 - settle as f64) * rig::DT_S;
        let (r, dr, ddr) = if k < settle {
            (theta0, 0.0, 0.0)
        } else {
            reference(&s, t)
        };
        let mut target = [f64::NAN; MAX_DOFS];
        target[assiston::FLEXION] = r;
        rig.observe_reference(&target);
        let mut ref_array = [0.0; MAX_DOFS];
        ref_array[assiston::FLEXION] = r;
        let dr_matched = matched.update(&ref_array)[assiston::FLEXION];
        let sensed = *rig.sensed();
        let xr = Vector3::new(0.0, 0.0, r);
        let damped = if s.improved.is_some() { dr_matched } else { dr };
        let vr = Vector3::new(0.0, 0.0, damped);
        let mut wrench = rig::task_impedance(&gains, &xr, &vr, &sensed);
        if k >= tare_from && k < settle {
            tare += sensed.sensed_wrench();
            tare_count += 1.0;
        }
        if k == settle && tare_count > 0.0 {
            tare /= tare_count;
        }
        if s.force_gain > 0.0 && k >= settle {
            let limb = sensed.sensed_wrench() - tare;
            let mut desired = wrench;
            desired[1] -= gains.gravity_feedforward_n;
            wrench += s.force_gain * (desired + limb);
        }
        if let Some(kappa) = s.improved.filter(|_| k >= settle) {
            let pose = Vector3::new(0.0, 0.0, r);
            let mut q = sensed.position;
            q[assiston::FLEXION] = r;
            let mut arm_inertia = [0.0; MAX_DOFS];
            patient::arm_added_inertia(
                DeviceModel::AssistOnArm,
                &s.patient.segments,
                &q,
                &mut arm_inertia,
            );
            let mut arm_weight = [0.0; MAX_DOFS];
            patient::arm_weight_force(
                DeviceModel::AssistOnArm,
                &s.patient.segments,
                &q,
                &mut arm_weight,
            );
            let m_device = model
                .mass_matrix(&pose)
                .map_or(device.rrp3.platform_inertia[2], |m| m[(2, 2)]);
            let (_, residual, _) = device.gravity.residual(r, q[assiston::ELBOW]);
            // The springs' arm share is in `residual`, the arm's weight in `arm_weight`; the
            // loop sees the limb's part (1 + K_f) times.
            let friction = rig::rrp3_friction_feedforward(
                &geometry,
                &pose,
                &Vector3::new(0.0, 0.0, dr),
                kappa * device.rrp3.coulomb_nm,
                kappa * device.rrp3.slider_coulomb_n,
                super::task_circle::FRICTION_SIGN_WIDTH_RAD_PER_S,
            );
            let device_part = m_device * ddr + friction[2];
            let limb_part =
                arm_inertia[assiston::FLEXION] * ddr - (arm_weight[assiston::FLEXION] + residual);
            wrench[2] += device_part + (1.0 + s.force_gain) * limb_part + learner.output();
        }
        let mut c = RigCommand::on();
        c.wrench = wrench;
        for (dof, kj) in holds {
            c.joint_nm[dof] = control_law::joint_impedance_torque(
                kj,
                rig::runtime_joint_damping(dof, kj),
                home[dof],
                0.0,
                sensed.position[dof],
                sensed.velocity[dof],
            );
        }
        if k == settle {
            rig.reset_peaks();
        }
        rig.step(&c);
        if k >= settle {
            let t = t + rig::DT_S;
            let (r, _, _) = reference(&s, t);
            let x = rig.sensed().task();
            learner.record(r - x[2]);
        }
        if k >= measure_from {
            let t = t + rig::DT_S;
            let (r, dr, _) = reference(&s, t);
            let x = rig.sensed().task();
            errors.push(r - x[2]);
            for i in 0..2 {
                lo[i] = lo[i].min(x[i]);
                hi[i] = hi[i].max(x[i]);
            }
            if k % 10 == 0 {
                out.t.push(t);
                out.reference.push(r.to_degrees());
                out.actual.push(x[2].to_degrees());
                let path = if dr >= 0.0 {
                    &mut out.flexing
                } else {
                    &mut out.extending
                };
                path.0.push(x[0] * 1e3);
                path.1.push(x[1] * 1e3);
            }
        }
    }
    out.rms = rig::rms(&errors);
    out.gh_range_mm = [(hi[0] - lo[0]) * 1e3, (hi[1] - lo[1]) * 1e3];
    out.peaks = rig.peaks();
    out
}

/// Runs the experiment (keys: `amplitude_rad` 50°, `center_rad` 50° — a 0°…100° movement —,
/// `frequency_hz` 0.25, `rotation_stiffness_nm_per_rad` 50, `translation_stiffness_open_n_per_m`
/// 12.5, `translation_stiffness_closed_n_per_m` 10, `force_gain` 0.5, `cycles` 3, `preset`
/// `healthy`, `effort` 0 (relaxed), `friction_compensation` 0.9, `learning_cycles` 3 (periods
/// the improved controller's repetitive feed-forward learns before the measured ones),
/// `improved` true, `seed` 1).
pub fn run(params: &ExperimentParams) -> Result<ExperimentResult, ExperimentError> {
    rig::known_keys(params, &KEYS)?;
    let amplitude = number(params, "amplitude_rad", 50f64.to_radians(), (0.0, 1.5))?;
    let center = number(params, "center_rad", 50f64.to_radians(), (-0.8, 2.5))?;
    let frequency = number(params, "frequency_hz", 0.25, (0.02, 1.5))?;
    let k_rot = number(params, "rotation_stiffness_nm_per_rad", 50.0, (1.0, 500.0))?;
    let k_open = number(
        params,
        "translation_stiffness_open_n_per_m",
        12.5,
        (0.0, 40_000.0),
    )?;
    let k_closed = number(
        params,
        "translation_stiffness_closed_n_per_m",
        10.0,
        (0.0, 40_000.0),
    )?;
    let force_gain = number(params, "force_gain", 0.5, (0.0, 5.0))?;
    let cycles = number(params, "cycles", 3.0, (1.0, 20.0))?.round() as usize;
    let preset = rig::choice(params, "preset", "healthy", &PatientParams::PRESETS)?;
    let mut patient = PatientParams::preset(preset).ok_or_else(|| {
        ExperimentError::Param("preset".to_string(), "unknown preset".to_string())
    })?;
    let effort = number(params, "effort", 0.0, (0.0, 1.0))?;
    patient.voluntary.effort = effort;
    let kappa = number(params, "friction_compensation", 0.9, (0.0, 1.5))?;
    let learn_cycles = number(params, "learning_cycles", 3.0, (0.0, 20.0))?.round() as usize;
    let with_improved = rig::flag(params, "improved", true)?;
    let seed = number(params, "seed", 1.0, (0.0, 1e9))? as u64;
    let lo = center - amplitude;
    let hi = center + amplitude;
    let g = crate::kinematics::rrp3::Rrp3Geometry::default();
    if lo < g.theta_min_rad || hi > g.theta_max_rad {
        return Err(ExperimentError::Param(
            "amplitude_rad".to_string(),
            format!(
                "the movement {:.0}°…{:.0}° leaves the 3RRP rotation range ±150°",
                lo.to_degrees(),
                hi.to_degrees()
            ),
        ));
    }

    let mut data = ExperimentData::default();
    rig::record_all(
        &mut data,
        &[
            ("amplitude_rad", amplitude.into()),
            ("center_rad", center.into()),
            ("frequency_hz", frequency.into()),
            ("rotation_stiffness_nm_per_rad", k_rot.into()),
            ("translation_stiffness_open_n_per_m", k_open.into()),
            ("translation_stiffness_closed_n_per_m", k_closed.into()),
            ("force_gain", force_gain.into()),
            ("cycles", (cycles as f64).into()),
            ("preset", preset.into()),
            ("effort", effort.into()),
            ("friction_compensation", kappa.into()),
            ("improved", with_improved.into()),
            ("seed", (seed as f64).into()),
        ],
    );
    let base = Setup {
        device: AssistOnArmParams::assembled(),
        patient,
        seed,
        amplitude,
        center,
        frequency,
        k_rot,
        k_trans: k_open,
        force_gain: 0.0,
        cycles,
        improved: None,
        learn_cycles,
    };
    let closed = Setup {
        k_trans: k_closed,
        force_gain,
        ..base
    };
    let open_twin = session(base);
    let closed_twin = session(closed);
    let improved = with_improved.then(|| {
        session(Setup {
            improved: Some(kappa),
            ..closed
        })
    });
    let thesis_setup = (amplitude - 50f64.to_radians()).abs() < 1e-9
        && (center - 50f64.to_radians()).abs() < 1e-9
        && (frequency - 0.25).abs() < 1e-12
        && (k_rot - 50.0).abs() < 1e-9
        && preset == "healthy";
    let thesis = |i: usize| thesis_setup.then_some(THESIS_RMS_DEG[i]);
    let mut rows = vec![
        {
            let row = Row::new(
                "open-loop impedance RMS error",
                "°",
                thesis(0),
                open_twin.rms.to_degrees(),
            );
            match &improved {
                Some(b) => row.with_improved(b.rms.to_degrees()),
                None => row,
            }
        },
        {
            let row = Row::new(
                "closed-loop impedance RMS error",
                "°",
                (thesis_setup && (force_gain - 0.5).abs() < 1e-12).then_some(THESIS_RMS_DEG[1]),
                closed_twin.rms.to_degrees(),
            );
            match &improved {
                Some(b) => row.with_improved(b.rms.to_degrees()),
                None => row,
            }
        },
        Row::new(
            "GH centre horizontal range during the movement (open loop)",
            "mm",
            None,
            open_twin.gh_range_mm[0],
        ),
        Row::new(
            "GH centre vertical range during the movement (open loop)",
            "mm",
            None,
            open_twin.gh_range_mm[1],
        ),
    ];
    rows.extend(rig::peak_rows("open loop", &open_twin.peaks, None));
    rows.extend(rig::peak_rows(
        "closed loop",
        &closed_twin.peaks,
        improved.as_ref().map(|b| &b.peaks),
    ));
    let mut series = vec![
        rig::series(
            "reference",
            "s",
            "°",
            open_twin.t.clone(),
            open_twin.reference.clone(),
        ),
        rig::series(
            "twin, open-loop impedance",
            "s",
            "°",
            open_twin.t.clone(),
            open_twin.actual.clone(),
        ),
        rig::series(
            "twin, closed-loop impedance",
            "s",
            "°",
            closed_twin.t.clone(),
            closed_twin.actual.clone(),
        ),
    ];
    if let Some(b) = &improved {
        series.push(rig::series(
            "improved",
            "s",
            "°",
            b.t.clone(),
            b.actual.clone(),
        ));
    }
    data.plots.push(rig::plot(
        "shoulder flexion/extension: reference and actual 3RRP rotation",
        "line",
        series,
    ));
    data.plots.push(rig::plot(
        "GH centre in the sagittal plane during flexion/extension (Fig. 5.8)",
        "xy",
        vec![
            rig::series(
                "flexion",
                "mm",
                "mm",
                open_twin.flexing.0,
                open_twin.flexing.1,
            ),
            rig::series(
                "extension",
                "mm",
                "mm",
                open_twin.extending.0,
                open_twin.extending.1,
            ),
        ],
    ));
    Ok(ExperimentResult {
        experiment: "sh_flexion".to_string(),
        rows,
        data,
    })
}
