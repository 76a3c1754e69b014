//! Simulated patient (`control::patient`): weight, passivity, spasticity, voluntary effort,
//! SH rhythm, subluxation, determinism, validation, serde, robustness.

use approx::assert_abs_diff_eq;
use exoarm_control::MAX_DOFS;
use exoarm_control::device::{DeviceDescription, DeviceModel, assiston, oc5};
use exoarm_control::patient::{
    ForceComponents, Patient, PatientParams, girdle_stiffness, subluxation_m,
};
use exoarm_control::sim::body::{Body, BodyState, Instruction};
use proptest::prelude::*;

// ---- helpers ----

const DEG: f64 = core::f64::consts::PI / 180.0;
const G: f64 = 9.81;

fn desc(model: DeviceModel) -> DeviceDescription {
    DeviceDescription::for_model(model)
}

fn preset(name: &str) -> PatientParams {
    PatientParams::preset(name).unwrap()
}

fn relaxed(mut p: PatientParams) -> PatientParams {
    p.voluntary.effort = 0.0;
    p
}

fn state(t_s: f64, position: [f64; MAX_DOFS], velocity: [f64; MAX_DOFS]) -> BodyState {
    BodyState {
        t_s,
        position,
        velocity,
    }
}

/// A patient asked to follow the target (the runtime's instruction in an active exercise):
/// its voluntary effort is its preset's.
fn following_patient(d: &DeviceDescription, params: PatientParams, seed: u64) -> Patient {
    let mut p = Patient::new(d, params, seed);
    p.observe_instruction(0.0, Instruction::Follow);
    p
}

fn components(p: &mut Patient, s: &BodyState) -> ForceComponents {
    let mut c = ForceComponents::default();
    p.components(s, &mut c);
    c
}

/// AssistOn-Arm position: everything at home except the given DoFs.
fn assiston_at(values: &[(usize, f64)]) -> [f64; MAX_DOFS] {
    let d = desc(DeviceModel::AssistOnArm);
    let mut q = [f64::NAN; MAX_DOFS];
    q[..d.home.len()].copy_from_slice(d.home);
    for &(i, v) in values {
        q[i] = v;
    }
    q
}

fn oc5_at(values: &[(usize, f64)]) -> [f64; MAX_DOFS] {
    let d = desc(DeviceModel::Overconstrained5Dof);
    let mut q = [f64::NAN; MAX_DOFS];
    q[..d.home.len()].copy_from_slice(d.home);
    for &(i, v) in values {
        q[i] = v;
    }
    q
}

fn zeros() -> [f64; MAX_DOFS] {
    [0.0; MAX_DOFS]
}

// ---- gravity ----

/// First moments about the GH centre of the straight arm, by hand from the segment parameters.
fn straight_arm_moment(p: &PatientParams) -> (f64, f64) {
    let s = &p.segments;
    let forearm_about_elbow = s.forearm_mass_kg * s.forearm_com_fraction * s.forearm_length_m
        + s.hand_mass_kg * (s.forearm_length_m + s.hand_com_from_wrist_m);
    let about_shoulder = s.upper_arm_mass_kg * s.upper_arm_com_fraction * s.upper_arm_length_m
        + (s.forearm_mass_kg + s.hand_mass_kg) * s.upper_arm_length_m
        + forearm_about_elbow;
    (about_shoulder, forearm_about_elbow)
}

#[test]
fn gravity_torque_of_the_horizontal_straight_arm_assiston() {
    let params = relaxed(preset("healthy"));
    let (m_shoulder, m_elbow) = straight_arm_moment(&params);
    // 1.96 kg × 0.436 × 0.33 + 1.54 kg × 0.33 + 1.12 × 0.43 × 0.262 + 0.42 × 0.338 = 1.0583 kg·m.
    assert_abs_diff_eq!(m_shoulder, 1.058_344, epsilon = 1e-9);
    let mut patient = following_patient(&desc(DeviceModel::AssistOnArm), params, 1);

    // 90° flexion, elbow straight: the arm horizontal in front.
    let q = assiston_at(&[(assiston::FLEXION, 90.0 * DEG), (assiston::ELBOW, 0.0)]);
    let c = components(&mut patient, &state(0.0, q, zeros()));
    assert_abs_diff_eq!(
        c.gravity[assiston::FLEXION],
        -G * m_shoulder,
        epsilon = 1e-9
    );
    assert_abs_diff_eq!(c.gravity[assiston::ELBOW], -G * m_elbow, epsilon = 1e-9);
    assert_abs_diff_eq!(c.gravity[assiston::ABDUCTION], 0.0, epsilon = 1e-12);
    assert_abs_diff_eq!(
        c.gravity[assiston::GH_Z],
        -G * params.segments.arm_mass_kg(),
        epsilon = 1e-9
    );
    assert_eq!(c.gravity[assiston::GH_X], 0.0);
    for i in [assiston::SLIDER, assiston::Q1, assiston::ELBOW_Y] {
        assert_eq!(c.gravity[i], 0.0);
    }

    // 90° flexion, elbow 90°: the forearm points up, no elbow torque.
    let q = assiston_at(&[
        (assiston::FLEXION, 90.0 * DEG),
        (assiston::ELBOW, 90.0 * DEG),
    ]);
    let c = components(&mut patient, &state(0.0, q, zeros()));
    let s = &params.segments;
    let upper = s.upper_arm_mass_kg * s.upper_arm_com_fraction * s.upper_arm_length_m
        + (s.forearm_mass_kg + s.hand_mass_kg) * s.upper_arm_length_m;
    assert_abs_diff_eq!(c.gravity[assiston::FLEXION], -G * upper, epsilon = 1e-9);
    assert_abs_diff_eq!(c.gravity[assiston::ELBOW], 0.0, epsilon = 1e-9);

    // Hanging straight: zero.
    let q = assiston_at(&[(assiston::FLEXION, 0.0), (assiston::ELBOW, 0.0)]);
    let c = components(&mut patient, &state(0.0, q, zeros()));
    assert_abs_diff_eq!(c.gravity[assiston::FLEXION], 0.0, epsilon = 1e-12);
    assert_abs_diff_eq!(c.gravity[assiston::ELBOW], 0.0, epsilon = 1e-12);
}

#[test]
fn total_force_is_the_weight_when_everything_else_is_off() {
    let mut params = relaxed(preset("healthy"));
    params.tissue.stiffness_nm_per_rad = Default::default();
    params.tissue.damping_nm_s_per_rad = Default::default();
    let (m_shoulder, _) = straight_arm_moment(&params);
    let mut patient = following_patient(&desc(DeviceModel::AssistOnArm), params, 1);
    let gh = patient.girdle_target_m(90.0 * DEG);
    let q = assiston_at(&[
        (assiston::FLEXION, 90.0 * DEG),
        (assiston::ELBOW, 0.0),
        (assiston::GH_X, gh[0]),
        (assiston::GH_Z, gh[1]),
    ]);
    let mut f = zeros();
    patient.generalized_force(&state(0.0, q, zeros()), &mut f);
    assert_abs_diff_eq!(f[assiston::FLEXION], -G * m_shoulder, epsilon = 1e-9);
    assert_abs_diff_eq!(
        f[assiston::GH_Z],
        -G * params.segments.arm_mass_kg(),
        epsilon = 1e-9
    );
}

#[test]
fn gravity_torque_oc5_uses_its_own_zero() {
    // The 5-DoF device measures shoulder flexion from the transverse plane: 0 = horizontal.
    let params = relaxed(preset("healthy"));
    let (m_shoulder, m_elbow) = straight_arm_moment(&params);
    let mut patient = following_patient(&desc(DeviceModel::Overconstrained5Dof), params, 1);
    let q = oc5_at(&[(oc5::SHOULDER_FLEXION, 0.0), (oc5::ELBOW, 0.0)]);
    let c = components(&mut patient, &state(0.0, q, zeros()));
    assert_abs_diff_eq!(
        c.gravity[oc5::SHOULDER_FLEXION],
        -G * m_shoulder,
        epsilon = 1e-9
    );
    // Its zero internal/external rotation flexes the forearm towards the upper arm's −x side
    // (downwards with the arm forwards), so the weight of the straight forearm *flexes* it.
    assert_abs_diff_eq!(c.gravity[oc5::ELBOW], G * m_elbow, epsilon = 1e-9);
    assert_abs_diff_eq!(c.gravity[oc5::SHOULDER_ABDUCTION], 0.0, epsilon = 1e-12);
    // Elbow 90° with the arm horizontal: the forearm hangs down (zeta = 0 flexes towards −x).
    let q = oc5_at(&[(oc5::SHOULDER_FLEXION, 0.0), (oc5::ELBOW, 90.0 * DEG)]);
    let c = components(&mut patient, &state(0.0, q, zeros()));
    assert_abs_diff_eq!(c.gravity[oc5::ELBOW], 0.0, epsilon = 1e-9);
    // Hanging (−90° here): zero.
    let q = oc5_at(&[(oc5::SHOULDER_FLEXION, -90.0 * DEG), (oc5::ELBOW, 0.0)]);
    let c = components(&mut patient, &state(0.0, q, zeros()));
    assert_abs_diff_eq!(c.gravity[oc5::SHOULDER_FLEXION], 0.0, epsilon = 1e-12);
    assert_abs_diff_eq!(c.gravity[oc5::ELBOW], 0.0, epsilon = 1e-12);
}

#[test]
fn added_inertia_of_the_horizontal_straight_arm() {
    let params = preset("healthy");
    let s = params.segments;
    let patient = following_patient(&desc(DeviceModel::AssistOnArm), params, 1);
    let q = assiston_at(&[(assiston::FLEXION, 90.0 * DEG), (assiston::ELBOW, 0.0)]);
    let mut inertia = [f64::NAN; MAX_DOFS];
    patient.added_inertia(&q, &mut inertia);
    let (lu, lf) = (s.upper_arm_length_m, s.forearm_length_m);
    let r_u = s.upper_arm_com_fraction * lu;
    let r_f = lu + s.forearm_com_fraction * lf;
    let r_h = lu + lf + s.hand_com_from_wrist_m;
    let flexion = s.upper_arm_mass_kg
        * (r_u.powi(2) + (s.upper_arm_gyration_fraction * lu).powi(2))
        + s.forearm_mass_kg * (r_f.powi(2) + (s.forearm_gyration_fraction * lf).powi(2))
        + s.hand_mass_kg * (r_h.powi(2) + s.hand_gyration_m.powi(2));
    assert_abs_diff_eq!(inertia[assiston::FLEXION], flexion, epsilon = 1e-9);
    // About the vertical through the GH centre the horizontal arm has the same inertia.
    assert_abs_diff_eq!(inertia[assiston::ABDUCTION], flexion, epsilon = 1e-9);
    assert_abs_diff_eq!(inertia[assiston::GH_X], s.arm_mass_kg(), epsilon = 1e-12);
    assert!(inertia[assiston::ELBOW] > 0.0 && inertia[assiston::ELBOW] < flexion);
    for i in [
        assiston::SLIDER,
        assiston::Q1,
        assiston::Q2,
        assiston::Q3,
        assiston::ELBOW_Z,
    ] {
        assert_eq!(inertia[i], 0.0);
    }
    assert_eq!(inertia[15], 0.0);
}

// ---- passivity ----

/// The passive (and weight) forces vanish at the rest posture.
#[test]
fn passive_force_is_zero_at_rest() {
    for model in DeviceModel::ALL {
        for name in PatientParams::PRESETS {
            let mut patient = following_patient(&desc(model), relaxed(preset(name)), 3);
            let q = patient.rest_position();
            let c = components(&mut patient, &state(0.0, q, zeros()));
            for (i, f) in c.passive.iter().enumerate() {
                assert_abs_diff_eq!(*f, 0.0, epsilon = 1e-12);
                assert!(f.is_finite(), "{model:?} {name} dof {i}");
            }
            assert!(c.spastic.iter().all(|f| *f == 0.0));
            assert!(c.voluntary.iter().all(|f| *f == 0.0));
        }
    }
}

/// Work done by the body on the device over one closed loop `q(s) = c + Σ a_k sin(2πks) +
/// b_k cos(2πks)` traversed in `period_s` (midpoint rule): `(static, full, scale)` where
/// `static` uses the forces at zero velocity (the conservative part alone), `full` the forces
/// along the motion, and `scale` is the sum of |F·dq| (for the discretisation tolerance).
fn loop_work(
    patient: &mut Patient,
    centre: &[f64; MAX_DOFS],
    a: &[[f64; 2]; MAX_DOFS],
    b: &[[f64; 2]; MAX_DOFS],
    dofs: usize,
    period_s: f64,
) -> (f64, f64, f64) {
    let steps = 4000;
    let q_at = |s: f64| {
        let mut q = *centre;
        let mut v = zeros();
        for i in 0..dofs {
            for k in 0..2 {
                let w = 2.0 * core::f64::consts::PI * (k + 1) as f64;
                q[i] += a[i][k] * (w * s).sin() + b[i][k] * (w * s).cos();
                v[i] += (a[i][k] * w * (w * s).cos() - b[i][k] * w * (w * s).sin()) / period_s;
            }
        }
        (q, v)
    };
    let (mut work_static, mut work, mut scale) = (0.0, 0.0, 0.0);
    let (mut force, mut force_static) = (zeros(), zeros());
    for n in 0..steps {
        let s0 = n as f64 / steps as f64;
        let s1 = (n + 1) as f64 / steps as f64;
        let (q0, _) = q_at(s0);
        let (q1, _) = q_at(s1);
        let (qm, vm) = q_at(0.5 * (s0 + s1));
        let t = 0.5 * (s0 + s1) * period_s;
        patient.generalized_force(&state(t, qm, vm), &mut force);
        patient.generalized_force(&state(t, qm, zeros()), &mut force_static);
        for i in 0..dofs {
            let dq = q1[i] - q0[i];
            work += force[i] * dq;
            work_static += force_static[i] * dq;
            scale += (force_static[i] * dq).abs();
        }
    }
    (work_static, work, scale)
}

fn loop_strategy() -> impl Strategy<Value = (usize, usize, Vec<f64>, Vec<f64>, f64)> {
    (
        0usize..2,
        0usize..4,
        proptest::collection::vec(-1.0f64..1.0, MAX_DOFS),
        proptest::collection::vec(-1.0f64..1.0, 4 * MAX_DOFS),
        0.3f64..5.0,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Zero effort, zero spasticity: weight + tissue + girdle are conservative, the dampers
    /// dissipate, so the body never does net positive work on the device over a closed loop.
    #[test]
    fn relaxed_body_does_no_net_work_over_a_loop(
        (model_i, preset_i, c, h, period) in loop_strategy()
    ) {
        let model = DeviceModel::ALL[model_i];
        let d = desc(model);
        let mut params = relaxed(preset(PatientParams::PRESETS[preset_i]));
        params.spasticity.gain_nm_s_per_rad = Default::default();
        let mut patient = following_patient(&d, params, 9);
        let rest = patient.rest_position();
        let n = d.dofs.len();
        let mut centre = rest;
        let mut a = [[0.0; 2]; MAX_DOFS];
        let mut b = [[0.0; 2]; MAX_DOFS];
        for i in 0..n {
            // Translations: ±30 mm around rest, loops of ±20 mm; rotations: ±60°, ±50°
            // (reaching into the end-of-range zones).
            let (centre_span, loop_span) = if d.dofs[i].unit == "m" {
                (0.03, 0.02)
            } else {
                (60.0 * DEG, 50.0 * DEG)
            };
            centre[i] += centre_span * c[i];
            for k in 0..2 {
                a[i][k] = loop_span * h[4 * i + 2 * k] / (k + 1) as f64;
                b[i][k] = loop_span * h[4 * i + 2 * k + 1] / (k + 1) as f64;
            }
        }
        let (work_static, work, scale) = loop_work(&mut patient, &centre, &a, &b, n, period);
        let tolerance = 1e-6 * scale + 1e-9;
        prop_assert!(
            work_static.abs() <= tolerance,
            "conservative part does {work_static} J over the loop (scale {scale} J)"
        );
        prop_assert!(work <= tolerance, "body does {work} J over the loop (scale {scale} J)");
    }
}

/// The criterion can fail: a body whose voluntary effort follows a target that leads the
/// motion pumps energy into the device over each cycle.
#[test]
fn an_active_body_does_positive_work_over_a_loop() {
    let d = desc(DeviceModel::AssistOnArm);
    let mut params = preset("healthy");
    params.voluntary.effort = 1.0;
    params.voluntary.motor_noise_fraction = 0.0;
    let delay = params.voluntary.reaction_delay_s;
    let mut patient = following_patient(&d, params, 9);
    let rest = patient.rest_position();
    let w = 2.0 * core::f64::consts::PI; // 1 Hz loop of the elbow
    let (mut force, mut work, dt) = (zeros(), 0.0, 1e-3);
    for k in 0..3000 {
        let t = k as f64 * dt;
        // The target leads the motion by a quarter period once delayed.
        let mut target = rest;
        target[assiston::ELBOW] += 0.5 * (w * (t + 0.25 + delay)).sin();
        patient.observe_target(t, &target);
        let (mut q, mut v) = (rest, zeros());
        q[assiston::ELBOW] += 0.5 * (w * t).sin();
        v[assiston::ELBOW] = 0.5 * w * (w * t).cos();
        patient.generalized_force(&state(t, q, v), &mut force);
        if t >= 1.0 {
            work += force[assiston::ELBOW] * v[assiston::ELBOW] * dt;
        }
    }
    assert!(work > 1.0, "an active body does positive work: {work} J");
}

// ---- spasticity ----

/// Velocity-dependent resistance to an elbow stretch (extension) at `speed` rad/s, N·m.
fn elbow_stretch_resistance(name: &str, speed: f64) -> f64 {
    let mut patient = following_patient(&desc(DeviceModel::AssistOnArm), relaxed(preset(name)), 1);
    let q = assiston_at(&[
        (assiston::FLEXION, 20.0 * DEG),
        (assiston::ELBOW, 80.0 * DEG),
    ]);
    let mut v = zeros();
    v[assiston::ELBOW] = -speed;
    let mut still = zeros();
    let mut moving = zeros();
    patient.generalized_force(&state(0.0, q, zeros()), &mut still);
    patient.generalized_force(&state(0.0, q, v), &mut moving);
    // Resistance opposes the (negative) motion: positive torque.
    moving[assiston::ELBOW] - still[assiston::ELBOW]
}

#[test]
fn spastic_elbow_catches_a_fast_stretch() {
    let (slow, fast) = (0.2, 3.0); // Tardieu-like slow and fast stretches, rad/s; ratio 15
    let spastic = (
        elbow_stretch_resistance("spastic", slow),
        elbow_stretch_resistance("spastic", fast),
    );
    let healthy = (
        elbow_stretch_resistance("healthy", slow),
        elbow_stretch_resistance("healthy", fast),
    );
    // Spastic: 0.3 N·m·s/rad damping + 4 N·m·s/rad above the threshold, 0.3 rad/s lowered
    // by 60 % of the flexors' length across the range (at 80° of 0°..146°: 0.452, so
    // 0.219 rad/s) ⇒ 0.06 vs 12.03 N·m.
    let threshold = 0.3 * (1.0 - 0.6 * (146.0 - 80.0) / 146.0);
    assert_abs_diff_eq!(spastic.0, 0.3 * slow, epsilon = 1e-9);
    assert_abs_diff_eq!(
        spastic.1,
        0.3 * fast + 4.0 * (fast - threshold),
        epsilon = 1e-9
    );
    assert!(
        spastic.1 / spastic.0 >= 100.0,
        "ratio {}",
        spastic.1 / spastic.0
    );
    // Healthy: linear damping only, ratio = velocity ratio, under 1 N·m even when fast.
    assert_abs_diff_eq!(healthy.1 / healthy.0, fast / slow, epsilon = 1e-9);
    assert!(healthy.1 < 1.0);
    assert!(spastic.1 > 10.0 * healthy.1);
    // Shortening the flexors (flexion) does not trigger the reflex.
    let mut patient = following_patient(
        &desc(DeviceModel::AssistOnArm),
        relaxed(preset("spastic")),
        1,
    );
    let q = assiston_at(&[(assiston::ELBOW, 80.0 * DEG)]);
    let mut v = zeros();
    v[assiston::ELBOW] = fast;
    assert_eq!(
        components(&mut patient, &state(0.0, q, v)).spastic[assiston::ELBOW],
        0.0
    );
}

// ---- voluntary effort ----

/// Runs 1 ms ticks of a hanging, straight arm held still while the target of `dof` steps by
/// `step` at `t_step`; returns the voluntary force on `dof` at each tick.
fn step_response(params: PatientParams, dof: usize, step: f64, t_step: f64) -> Vec<(f64, f64)> {
    let mut patient = following_patient(&desc(DeviceModel::AssistOnArm), params, 5);
    let q = assiston_at(&[(assiston::FLEXION, 0.0), (assiston::ELBOW, 0.0)]);
    let mut out = Vec::new();
    for k in 0..1500 {
        let t = k as f64 * 1e-3;
        let mut target = q;
        if t >= t_step - 1e-9 {
            target[dof] += step;
        }
        patient.observe_target(t, &target);
        out.push((
            t,
            components(&mut patient, &state(t, q, zeros())).voluntary[dof],
        ));
    }
    out
}

#[test]
fn voluntary_force_starts_after_the_reaction_delay_and_points_to_the_target() {
    let mut params = preset("healthy");
    params.voluntary.effort = 1.0;
    let delay = params.voluntary.reaction_delay_s;
    let t_step = 1.0;
    for (dof, step) in [
        (assiston::FLEXION, 0.3),
        (assiston::ELBOW, 0.3),
        (assiston::FLEXION, -0.2),
    ] {
        let response = step_response(params, dof, step, t_step);
        let first = response
            .iter()
            .find(|(_, f)| f.abs() > 1e-9)
            .expect("the patient reacts");
        assert!(
            (first.0 - (t_step + delay)).abs() <= 1e-3 + 1e-9,
            "reaction at {} s, expected {} s",
            first.0,
            t_step + delay
        );
        for (t, f) in &response {
            if *t < t_step + delay - 1e-3 {
                assert_eq!(*f, 0.0, "no force before the delay (t = {t})");
            } else if *t > t_step + delay + 1e-3 {
                assert!(
                    f.signum() == step.signum(),
                    "towards the target at t = {t}: {f}"
                );
            }
        }
    }
}

#[test]
fn voluntary_force_saturates_at_the_strength_fraction_of_table_4_4() {
    for name in PatientParams::PRESETS {
        let mut params = preset(name);
        params.voluntary.effort = 1.0;
        let strength = params.voluntary.strength_fraction;
        for (dof, healthy_max) in [(assiston::FLEXION, 27.0), (assiston::ELBOW, 72.5)] {
            for step in [3.0, -3.0] {
                let response = step_response(params, dof, step, 0.5);
                let (_, last) = *response.last().unwrap();
                assert_abs_diff_eq!(last, step.signum() * strength * healthy_max, epsilon = 1e-9);
                assert!(
                    response
                        .iter()
                        .all(|(_, f)| f.abs() <= strength * healthy_max + 1e-12),
                    "{name}"
                );
            }
        }
        // GH elevation: 115 N, protraction 134 N. The girdle's series stiffness is soft
        // (≈ 1.4 kN/m): a target far enough away that the intent exceeds the strength.
        for (dof, healthy_max) in [(assiston::GH_Z, 115.0), (assiston::GH_X, 134.0)] {
            let response = step_response(params, dof, 0.2, 0.5);
            assert_abs_diff_eq!(
                response.last().unwrap().1,
                strength * healthy_max,
                epsilon = 1e-9
            );
        }
    }
    // Half the effort, half the ceiling; zero effort, nothing.
    let mut params = preset("mild_hemiparesis");
    params.voluntary.effort = 0.5;
    let response = step_response(params, assiston::ELBOW, 3.0, 0.5);
    assert_abs_diff_eq!(response.last().unwrap().1, 0.5 * 0.5 * 72.5, epsilon = 1e-9);
    params.voluntary.effort = 0.0;
    let response = step_response(params, assiston::ELBOW, 3.0, 0.5);
    assert!(response.iter().all(|(_, f)| *f == 0.0));
}

#[test]
fn the_effort_scales_the_intent_below_its_ceiling() {
    // A 0.05 rad elbow step, far below the strength ceiling, on a hanging straight arm (no
    // weight on the elbow), no motor noise: the settled intent is (e / 0.5) Kp · 0.05.
    let settled = |effort: f64| {
        let mut params = preset("healthy");
        params.voluntary.effort = effort;
        params.voluntary.motor_noise_fraction = 0.0;
        step_response(params, assiston::ELBOW, 0.05, 0.5)
            .last()
            .unwrap()
            .1
    };
    let kp = preset("healthy").voluntary.stiffness_nm_per_rad.elbow;
    let (half, full) = (settled(0.5), settled(1.0));
    println!("elbow intent at effort 0.5: {half:.3} N·m, at 1.0: {full:.3} N·m");
    assert_abs_diff_eq!(half, kp * 0.05, epsilon = 1e-9);
    assert_abs_diff_eq!(full, 2.0 * kp * 0.05, epsilon = 1e-9);
}

#[test]
fn asked_to_relax_the_patient_lets_go_and_takes_up_the_effort_again() {
    let mut params = preset("healthy");
    params.voluntary.motor_noise_fraction = 0.0;
    let mut patient = following_patient(&desc(DeviceModel::AssistOnArm), params, 5);
    let q = assiston_at(&[(assiston::FLEXION, 0.0), (assiston::ELBOW, 0.0)]);
    let mut target = q;
    target[assiston::ELBOW] += 3.0; // far: the intent saturates at the strength ceiling
    let force_at = |patient: &mut Patient, from_s: f64, to_s: f64| {
        let mut f = 0.0;
        let mut t = from_s;
        while t < to_s - 1e-9 {
            patient.observe_target(t, &target);
            f = components(patient, &state(t, q, zeros())).voluntary[assiston::ELBOW];
            t += 1e-3;
        }
        f
    };
    let holding = force_at(&mut patient, 0.0, 1.0);
    // The preset's effort (0.5) of the elbow's 72.5 N·m (taken up within the first second).
    assert_abs_diff_eq!(holding, 0.5 * 72.5, epsilon = 0.01);
    patient.observe_instruction(1.0, Instruction::Relax);
    // Relaxation time 50 ms: a third left after 50 ms, next to nothing after 0.5 s.
    let after_50_ms = force_at(&mut patient, 1.0, 1.051);
    assert_abs_diff_eq!(after_50_ms / holding, (-1.0f64).exp(), epsilon = 0.03);
    assert!(force_at(&mut patient, 1.051, 1.6).abs() < 1e-3);
    patient.observe_instruction(1.6, Instruction::Follow);
    // Activation time 100 ms.
    let after_100_ms = force_at(&mut patient, 1.6, 1.701);
    assert_abs_diff_eq!(
        after_100_ms / holding,
        1.0 - (-1.0f64).exp(),
        epsilon = 0.03
    );
    assert_abs_diff_eq!(force_at(&mut patient, 1.701, 3.0), holding, epsilon = 0.01);
}

#[test]
fn following_the_target_at_its_own_pace_is_not_resisted() {
    // The limb moves exactly as the target did one reaction delay ago: the intent is damped
    // on the velocity error, so it asks for (almost) nothing; damped on the absolute
    // velocity, as before, it would have braked with Kp · T_d · q̇.
    let mut params = preset("healthy");
    params.voluntary.motor_noise_fraction = 0.0;
    params.voluntary.gravity_compensation = 0.0;
    params.voluntary.effort = 1.0;
    let (kp, td, delay) = (
        params.voluntary.stiffness_nm_per_rad.elbow,
        params.voluntary.damping_time_s,
        params.voluntary.reaction_delay_s,
    );
    let mut patient = following_patient(&desc(DeviceModel::AssistOnArm), params, 5);
    let path = |t: f64| (0.8 + 0.4 * t.sin(), 0.4 * t.cos());
    let (mut largest, mut fastest) = (0.0f64, 0.0f64);
    for k in 0..4000 {
        let t = k as f64 * 1e-3;
        let mut target = assiston_at(&[(assiston::FLEXION, 0.0)]);
        target[assiston::ELBOW] = path(t).0;
        patient.observe_target(t, &target);
        let (q_e, v_e) = path(t - delay);
        let q = assiston_at(&[(assiston::FLEXION, 0.0), (assiston::ELBOW, q_e)]);
        let mut v = zeros();
        v[assiston::ELBOW] = v_e;
        let f = components(&mut patient, &state(t, q, v)).voluntary[assiston::ELBOW];
        if t > 1.0 {
            largest = largest.max(f.abs());
            fastest = fastest.max(v_e.abs());
        }
    }
    let braking = 2.0 * kp * td * fastest;
    println!("intent while following: {largest:.4} N·m (absolute damping: {braking:.3} N·m)");
    assert!(largest < 0.02 * braking, "{largest} vs {braking}");
}

// ---- SH rhythm and subluxation ----

/// Equilibrium of the GH centre with flexion held at `elevation_rad`, the device applying
/// `support_n` upwards on `gh_z` and nothing on `gh_x` (Newton on the body's own forces).
fn gh_equilibrium(params: PatientParams, elevation_rad: f64, support_n: f64) -> [f64; 2] {
    let mut patient = following_patient(&desc(DeviceModel::AssistOnArm), relaxed(params), 1);
    let mut q = patient.rest_position();
    q[assiston::FLEXION] = elevation_rad;
    let residual = |patient: &mut Patient, x: f64, z: f64| {
        let mut qq = q;
        qq[assiston::GH_X] = x;
        qq[assiston::GH_Z] = z;
        let mut f = zeros();
        patient.generalized_force(&state(0.0, qq, zeros()), &mut f);
        [f[assiston::GH_X], f[assiston::GH_Z] + support_n]
    };
    let (mut x, mut z) = (0.0, 0.0);
    for _ in 0..50 {
        let r = residual(&mut patient, x, z);
        let h = 1e-7;
        let rx = residual(&mut patient, x + h, z);
        let rz = residual(&mut patient, x, z + h);
        let (a, b) = ((rx[0] - r[0]) / h, (rz[0] - r[0]) / h);
        let (c, d) = ((rx[1] - r[1]) / h, (rz[1] - r[1]) / h);
        let det = a * d - b * c;
        x -= (d * r[0] - b * r[1]) / det;
        z -= (-c * r[0] + a * r[1]) / det;
    }
    let r = residual(&mut patient, x, z);
    assert!(r[0].abs() < 1e-6 && r[1].abs() < 1e-6, "converged: {r:?}");
    [x, z]
}

/// GH:scapulothoracic ratio implied by a GH-centre position: invert the girdle geometry
/// (GH on a sphere of radius R about the SC joint, clavicle elevation kappa_e · beta and
/// protraction kappa_p · beta); the rotation is read from the elevation and, when
/// `check_protraction`, confirmed from the protraction.
fn implied_ratio(
    params: &PatientParams,
    elevation_rad: f64,
    gh: [f64; 2],
    check_protraction: bool,
) -> f64 {
    let g = &params.girdle;
    let clavicle_elevation = (gh[1] / g.clavicle_radius_m).asin();
    let beta = clavicle_elevation / g.clavicle_elevation_per_rotation;
    if check_protraction {
        let protraction = (gh[0] / (g.clavicle_radius_m * clavicle_elevation.cos())).asin();
        assert_abs_diff_eq!(
            protraction / g.clavicle_protraction_per_rotation,
            beta,
            epsilon = 1e-4
        );
    }
    let past_setting = elevation_rad - g.setting_phase_rad;
    (past_setting - beta) / beta
}

#[test]
fn healthy_sh_rhythm_is_two_to_one_and_dyskinesia_changes_it() {
    let healthy = preset("healthy");
    let severe = preset("severe_hemiparesis");
    let support = |p: &PatientParams| p.segments.arm_mass_kg() * G; // arm weight carried
    let mut healthy_z = Vec::new();
    for e_deg in [90.0, 120.0, 150.0] {
        let e = e_deg * DEG;
        let gh = gh_equilibrium(healthy, e, support(&healthy));
        let ratio = implied_ratio(&healthy, e, gh, true);
        assert_abs_diff_eq!(ratio, 2.0, epsilon = 0.1);
        assert!(
            gh[1] > 0.0 && gh[1] < healthy.girdle.elevation_range_m,
            "{gh:?}"
        );
        healthy_z.push(gh[1]);
        let gh_d = gh_equilibrium(severe, e, support(&severe));
        // At 150° the dyskinetic set-point (28 mm up) enters the end-of-range zone of the
        // 30 mm elevation range, which holds the GH centre lower than the rhythm asks.
        let free = e_deg < 140.0;
        let ratio_d = implied_ratio(&severe, e, gh_d, free);
        if free {
            assert_abs_diff_eq!(ratio_d, severe.girdle.sh_ratio, epsilon = 0.1);
        }
        assert!((ratio_d - ratio).abs() > 0.5, "{ratio_d} vs {ratio}");
        assert!(gh_d[1] > gh[1], "more scapular elevation with dyskinesia");
    }
    // The GH centre rises monotonically with elevation.
    assert!(healthy_z[0] < healthy_z[1] && healthy_z[1] < healthy_z[2]);
    // Below the setting phase the girdle does not move (the smoothed knee leaves < 10 µm at
    // 15° of elevation).
    for e_deg in [0.0, 15.0] {
        let gh = gh_equilibrium(healthy, e_deg * DEG, support(&healthy));
        assert_abs_diff_eq!(gh[0], 0.0, epsilon = 1e-5);
        assert_abs_diff_eq!(gh[1], 0.0, epsilon = 1e-5);
    }
}

#[test]
fn unsupported_arm_subluxes_more_when_hemiparetic() {
    // Arm hanging, no device force on the GH centre: the sag below the girdle set-point.
    let sag = |name: &str| {
        let p = preset(name);
        let patient = following_patient(&desc(DeviceModel::AssistOnArm), p, 1);
        let set_point = patient.girdle_target_m(p.tissue.rest_rad.shoulder_flexion);
        let gh = gh_equilibrium(p, p.tissue.rest_rad.shoulder_flexion, 0.0);
        set_point[1] - gh[1]
    };
    // The GH centre drops by the weight over the series stiffness (girdle + capsule)...
    for name in PatientParams::PRESETS {
        let p = preset(name);
        let (_, kz) = girdle_stiffness(&p.girdle);
        assert_abs_diff_eq!(sag(name), p.segments.arm_mass_kg() * G / kz, epsilon = 1e-9);
    }
    // ...of which the capsule's stretch is the subluxation.
    let sublux = |name: &str| {
        let p = preset(name);
        subluxation_m(&p.girdle, p.segments.arm_mass_kg() * G)
    };
    let healthy = sublux("healthy");
    assert!(
        healthy > 0.0 && healthy < 0.002,
        "healthy subluxation {healthy}"
    );
    let mild = sublux("mild_hemiparesis");
    assert!((0.003..=0.008).contains(&mild), "mild subluxation {mild}");
    let severe = sublux("severe_hemiparesis");
    assert!(
        (0.008..=0.015).contains(&severe),
        "severe subluxation {severe}"
    );
    let spastic = sublux("spastic");
    assert!(
        (0.005..=0.010).contains(&spastic),
        "spastic subluxation {spastic}"
    );
}

// ---- determinism ----

fn run(seed: u64, model: DeviceModel) -> Vec<u64> {
    let d = desc(model);
    let mut params = preset("mild_hemiparesis");
    params.voluntary.effort = 0.8;
    let mut patient = following_patient(&d, params, seed);
    let rest = patient.rest_position();
    let mut bits = Vec::new();
    let mut force = zeros();
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        let mut target = rest;
        let mut q = rest;
        let mut v = zeros();
        for i in 0..d.dofs.len() {
            target[i] += 0.2 * (t + i as f64).sin();
            q[i] += 0.1 * (1.3 * t + i as f64).sin();
            v[i] = 0.13 * (1.3 * t + i as f64).cos();
        }
        patient.observe_target(t, &target);
        // Two evaluations per substep (as an RK2 integrator would) give the same force.
        for half in [0.0, 0.5e-3] {
            patient.generalized_force(&state(t + half, q, v), &mut force);
            bits.extend(force.iter().map(|f| f.to_bits()));
        }
        let mut again = zeros();
        patient.generalized_force(&state(t + 0.5e-3, q, v), &mut again);
        assert_eq!(again.map(f64::to_bits), force.map(f64::to_bits));
    }
    bits
}

#[test]
fn same_seed_same_forces_bit_for_bit() {
    for model in DeviceModel::ALL {
        let a = run(42, model);
        assert_eq!(a, run(42, model));
        assert_ne!(a, run(43, model), "the seed drives the motor noise");
    }
}

// ---- validation and serde ----

#[test]
fn presets_validate_and_unknown_names_are_none() {
    assert_eq!(PatientParams::PRESETS.len(), 4);
    for name in PatientParams::PRESETS {
        assert_eq!(preset(name).validate(), Ok(()), "{name}");
    }
    assert_eq!(PatientParams::default(), preset("healthy"));
    assert!(PatientParams::preset("zombie").is_none());
}

#[test]
fn validate_names_every_bad_field() {
    let mut p = preset("healthy");
    p.segments.upper_arm_mass_kg = -1.0;
    p.tissue.stiffness_nm_per_rad.elbow = f64::NAN;
    p.tissue.range_min_rad.pronation = 1.0;
    p.tissue.range_max_rad.pronation = 0.5;
    p.voluntary.effort = 1.5;
    p.voluntary.reaction_delay_s = 0.8;
    p.girdle.vertical_stiffness_n_per_m = f64::INFINITY;
    p.spasticity.threshold_rad_per_s = -0.1;
    let errors = p.validate().unwrap_err();
    let fields: Vec<&str> = errors.iter().map(|(f, _)| f.as_str()).collect();
    for expected in [
        "segments.upper_arm_mass_kg",
        "tissue.stiffness_nm_per_rad.elbow",
        "tissue.range_max_rad.pronation",
        "voluntary.effort",
        "voluntary.reaction_delay_s",
        "girdle.vertical_stiffness_n_per_m",
        "spasticity.threshold_rad_per_s",
    ] {
        assert!(
            fields.contains(&expected),
            "{expected} missing from {fields:?}"
        );
    }
    assert_eq!(fields.len(), 7, "{errors:?}");
    assert!(errors.iter().all(|(_, m)| !m.is_empty()));
}

fn merge(base: &mut serde_json::Value, overrides: &serde_json::Value) {
    match (base, overrides) {
        (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (slot, v) => *slot = v.clone(),
    }
}

#[test]
fn presets_round_trip_and_take_json_overrides() {
    for name in PatientParams::PRESETS {
        let p = preset(name);
        let json = serde_json::to_value(p).unwrap();
        let back: PatientParams = serde_json::from_value(json.clone()).unwrap();
        assert_eq!(back, p, "{name}");
        // Every field is present in the serialised form.
        assert!(json["voluntary"]["max_torque_nm"]["elbow"].is_number());
        assert!(json["girdle"]["sh_ratio"].is_number());

        // The server's way: preset → merge overrides by shape → deserialise → validate.
        let mut merged = json;
        merge(
            &mut merged,
            &serde_json::json!({
                "voluntary": {"effort": 0.9},
                "tissue": {"stiffness_nm_per_rad": {"elbow": 7.5}}
            }),
        );
        let over: PatientParams = serde_json::from_value(merged).unwrap();
        assert_eq!(over.voluntary.effort, 0.9);
        assert_eq!(over.tissue.stiffness_nm_per_rad.elbow, 7.5);
        let mut expected = p;
        expected.voluntary.effort = 0.9;
        expected.tissue.stiffness_nm_per_rad.elbow = 7.5;
        assert_eq!(over, expected);
        assert_eq!(over.validate(), Ok(()));
    }
    // A partial document keeps the healthy defaults; a misspelt field is rejected.
    let partial: PatientParams =
        serde_json::from_value(serde_json::json!({"girdle": {"sh_ratio": 1.5}})).unwrap();
    let mut expected = preset("healthy");
    expected.girdle.sh_ratio = 1.5;
    assert_eq!(partial, expected);
    assert!(
        serde_json::from_value::<PatientParams>(serde_json::json!({"voluntary": {"efort": 1}}))
            .is_err()
    );
    // Out-of-range values deserialise; validate catches them.
    let bad: PatientParams =
        serde_json::from_value(serde_json::json!({"voluntary": {"effort": 2.0}})).unwrap();
    assert!(bad.validate().is_err());
}

#[test]
fn set_effort_clamps() {
    let mut p = following_patient(&desc(DeviceModel::AssistOnArm), preset("healthy"), 1);
    p.set_effort(3.0);
    assert_eq!(p.params().voluntary.effort, 1.0);
    p.set_effort(f64::NAN);
    assert_eq!(p.params().voluntary.effort, 0.0);
}

// ---- robustness and real-time rules ----

fn any_finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        -10.0f64..10.0,
        -1e6f64..1e6,
        proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL | proptest::num::f64::ZERO,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn finite_inputs_give_finite_outputs(
        model_i in 0usize..2,
        preset_i in 0usize..4,
        pos in proptest::collection::vec(any_finite(), MAX_DOFS),
        vel in proptest::collection::vec(any_finite(), MAX_DOFS),
        target in proptest::collection::vec(any_finite(), MAX_DOFS),
        times in proptest::collection::vec(any_finite(), 3),
        seed in any::<u64>(),
    ) {
        let d = desc(DeviceModel::ALL[model_i]);
        let mut params = preset(PatientParams::PRESETS[preset_i]);
        params.voluntary.effort = 1.0;
        params.voluntary.reaction_delay_s = 0.0;
        let mut patient = following_patient(&d, params, seed);
        let mut p = [0.0; MAX_DOFS];
        let mut v = [0.0; MAX_DOFS];
        let mut r = [0.0; MAX_DOFS];
        p.copy_from_slice(&pos);
        v.copy_from_slice(&vel);
        r.copy_from_slice(&target);
        let mut force = zeros();
        for &t in &times {
            patient.observe_target(t, &r);
            patient.generalized_force(&state(t, p, v), &mut force);
            prop_assert!(force.iter().all(|f| f.is_finite()), "{force:?}");
        }
        let mut inertia = zeros();
        patient.added_inertia(&p, &mut inertia);
        prop_assert!(inertia.iter().all(|m| m.is_finite() && *m >= 0.0), "{inertia:?}");
        // NaN positions (a sensor fault) still give finite forces.
        p[0] = f64::NAN;
        patient.generalized_force(&state(0.0, p, v), &mut force);
        prop_assert!(force.iter().all(|f| f.is_finite()));
    }
}

/// The elbow angle at which a constant-speed extension of the spastic elbow from 140° first
/// meets a reflex torque above 1 N·m (ticks of 1 ms); NaN if it never does.
fn catch_angle_deg(speed_rad_per_s: f64) -> f64 {
    let mut patient = following_patient(
        &desc(DeviceModel::AssistOnArm),
        relaxed(preset("spastic")),
        1,
    );
    let mut q = assiston_at(&[(assiston::ELBOW, 140.0 * DEG)]);
    let mut v = zeros();
    v[assiston::ELBOW] = -speed_rad_per_s;
    for k in 0..20_000 {
        let t = k as f64 * 1e-3;
        let c = components(&mut patient, &state(t, q, v));
        if c.spastic[assiston::ELBOW].abs() > 1.0 {
            return q[assiston::ELBOW] / DEG;
        }
        q[assiston::ELBOW] -= speed_rad_per_s * 1e-3;
        if q[assiston::ELBOW] < 0.0 {
            break;
        }
    }
    f64::NAN
}

#[test]
fn a_faster_stretch_catches_the_spastic_elbow_earlier_in_its_range() {
    // Tardieu's angle of catch: the faster the stretch, the sooner (the more flexed) it
    // catches. Threshold 0.3 rad/s × (1 − 0.6 ℓ); the torque passes 1 N·m once 4 N·m·s/rad ×
    // (v − threshold) does, 40 ms (the reflex latency) after the velocity got there.
    let (slow, medium, fast) = (
        catch_angle_deg(0.2),
        catch_angle_deg(0.5),
        catch_angle_deg(3.0),
    );
    println!("catch at 0.5 rad/s: {medium:.1}°, at 3 rad/s: {fast:.1}°");
    // Slow (Tardieu V1): no catch through the whole range.
    assert!(slow.is_nan(), "{slow}");
    // Fast (V3, 172°/s): at once (the stretch starts at 140°).
    assert_abs_diff_eq!(fast, 140.0, epsilon = 0.5);
    // 0.5 rad/s: once the threshold has fallen to 0.25 rad/s (ℓ = 0.278, 105.4°; the latency
    // delays the velocity the reflex sees, constant here).
    assert_abs_diff_eq!(medium, 105.4, epsilon = 0.3);
}
