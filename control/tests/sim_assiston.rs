//! The all-DoF AssistOn-Arm simulator: energy, friction, backlash, body coupling, sensors,
//! gravity compensation, e-stop, determinism and inertia.

#![allow(clippy::needless_range_loop)] // DoF and axis indices run over several arrays

use exoarm_control::MAX_DOFS;
use exoarm_control::device::{DeviceModel, assiston};
use exoarm_control::hardware::{ActuatorCommand, Hardware, SensorFrame};
use exoarm_control::kinematics::rrp3::{self, TaskPose};
use exoarm_control::sim::{
    AssistOnArmParams, AssistOnArmSim, Body, BodyState, GravityParams, gravity_compensation_share,
};
use nalgebra::Vector3;

const H: f64 = 1e-3;

/// What force channel `channel` reports for `value`: whole steps of its resolution.
fn reported(channel: usize, value: f64) -> f64 {
    let spec = DeviceModel::AssistOnArm.force_channels()[channel];
    exoarm_control::sim::adc::quantise(value, spec.resolution)
}

/// Constant generalized forces plus optional springs toward targets.
#[derive(Clone, Copy)]
struct TestBody {
    force: [f64; MAX_DOFS],
    spring: [(f64, f64, f64); MAX_DOFS], // (stiffness, damping, target), 0 stiffness = none
    inertia: [f64; MAX_DOFS],
}

impl TestBody {
    fn new() -> Self {
        Self {
            force: [0.0; MAX_DOFS],
            spring: [(0.0, 0.0, 0.0); MAX_DOFS],
            inertia: [0.0; MAX_DOFS],
        }
    }
}

impl Body for TestBody {
    fn generalized_force(&mut self, state: &BodyState, force: &mut [f64; MAX_DOFS]) {
        for i in 0..MAX_DOFS {
            force[i] = self.force[i];
            let (k, d, target) = self.spring[i];
            if k != 0.0 {
                force[i] += k * (target - state.position[i]) - d * state.velocity[i];
            }
        }
    }
    fn added_inertia(&self, _position: &[f64; MAX_DOFS], inertia: &mut [f64; MAX_DOFS]) {
        *inertia = self.inertia;
    }
    fn observe_target(&mut self, _t_s: f64, _target: &[f64; MAX_DOFS]) {}
}

fn enabled(torques: &[(usize, f64)]) -> ActuatorCommand {
    let mut c = ActuatorCommand {
        enabled: true,
        ..ActuatorCommand::DISABLED
    };
    for &(i, t) in torques {
        c.motor_torque_nm[i] = t;
    }
    c
}

/// Runs `seconds` of reads at 1 ms after `t0`; returns the end time.
fn run(sim: &mut AssistOnArmSim, t0: f64, seconds: f64, frame: &mut SensorFrame) -> f64 {
    let n = (seconds / H).round() as usize;
    let mut t = t0;
    for _ in 0..n {
        t += H;
        sim.read(t, frame);
    }
    t
}

fn started(sim: &mut AssistOnArmSim) -> SensorFrame {
    let mut f = SensorFrame::default();
    sim.read(0.0, &mut f);
    f
}

fn no_gravity(mut p: AssistOnArmParams) -> AssistOnArmParams {
    p.rrp3.gravity_mass_kg = 0.0;
    p.gravity = GravityParams {
        device_upper_kg: 0.0,
        device_forearm_kg: 0.0,
        ..GravityParams::default()
    };
    p
}

#[test]
fn frictionless_unpowered_device_conserves_energy() {
    let p = AssistOnArmParams::default().frictionless();
    let mut sim = AssistOnArmSim::with_device_params(p, 1);
    sim.set_state(
        TaskPose {
            x_m: 0.01,
            z_m: -0.02,
            theta_rad: 0.3,
        },
        Vector3::new(0.05, 0.04, 0.6),
    )
    .unwrap();
    sim.set_joint(assiston::ABDUCTION, -0.3, 0.5);
    sim.set_joint(assiston::IE_ROTATION, 0.1, -0.8);
    sim.set_joint(assiston::ELBOW, 1.2, 0.7);
    sim.set_joint(assiston::SLIDER, 0.0, 0.02);
    sim.set_joint(assiston::PRONATION, 0.0, 0.5);
    let mut f = started(&mut sim);
    let e0 = sim.energy_j();
    run(&mut sim, 0.0, 1.0, &mut f);
    let e1 = sim.energy_j();
    assert!(f.valid);
    assert!(
        ((e1 - e0) / e0).abs() < 0.01,
        "energy {e0} J -> {e1} J (tolerance 1 %)"
    );
    assert!((sim.joint_position(assiston::ABDUCTION) - (-0.3 + 0.5)).abs() < 1e-6);
}

#[test]
fn with_friction_energy_never_grows() {
    let mut sim = AssistOnArmSim::new(2);
    sim.set_state(
        TaskPose {
            x_m: 0.0,
            z_m: 0.0,
            theta_rad: 0.2,
        },
        Vector3::new(0.08, 0.05, 0.8),
    )
    .unwrap();
    sim.set_joint(assiston::ABDUCTION, 0.0, 1.0);
    sim.set_joint(assiston::IE_ROTATION, 0.0, 1.0);
    sim.set_joint(assiston::ELBOW, 1.5, 1.0);
    sim.set_joint(assiston::WRIST_FLEXION, 0.0, 1.0);
    let mut f = started(&mut sim);
    let e0 = sim.energy_j();
    let mut prev = e0;
    let mut t = 0.0;
    for _ in 0..2000 {
        t += H;
        sim.read(t, &mut f);
        let e = sim.energy_j();
        // 1 mJ: the explicit treatment of the stiff 3RRP end stop (as in runtime.rs).
        assert!(e <= prev + 1e-3, "energy grew {prev} -> {e} at {t} s");
        prev = e;
    }
    assert!(prev < e0 - 0.05, "friction dissipates: {e0} -> {prev}");
}

#[test]
fn backlash_lets_the_motor_move_without_the_joint() {
    let mut sim = AssistOnArmSim::new(3);
    let band = sim.device_params().elbow.backlash_rad;
    let home = sim.joint_position(assiston::ELBOW);
    let mut f = started(&mut sim);
    // 1.5 N·m breaks the motor side away (1.12 N·m) but cannot move the joint through slack.
    sim.write(0.0, &enabled(&[(assiston::ELBOW, 1.5)]));
    let mut t = 0.0;
    let mut moved_in_band = 0.0f64;
    while sim.elbow_motor_rad() - home < 0.45 * band {
        t += H;
        sim.read(t, &mut f);
        assert_eq!(
            sim.joint_position(assiston::ELBOW),
            home,
            "joint moved at {t} s"
        );
        moved_in_band = sim.elbow_motor_rad() - home;
        assert!(t < 1.0, "motor never crossed the band");
    }
    assert!(moved_in_band > 0.4 * band);
    // The encoder (motor side) saw the motion; the joint did not.
    assert!(f.position[assiston::ELBOW] - home > 0.3 * band);
    // A torque well above the 3.32 N·m breakaway takes up the slack and moves the joint.
    sim.write(t, &enabled(&[(assiston::ELBOW, 8.0)]));
    t = run(&mut sim, t, 0.2, &mut f);
    let joint = sim.joint_position(assiston::ELBOW) - home;
    assert!(joint > 0.01, "joint {joint}");
    let lag = sim.elbow_motor_rad() - sim.joint_position(assiston::ELBOW);
    assert!(
        lag > 0.5 * band,
        "motor leads by the slack: {lag} vs {band}"
    );
    let _ = t;
}

#[test]
fn abduction_sticks_below_breakaway_and_slips_above() {
    let mut sim = AssistOnArmSim::new(4);
    let breakaway = sim.device_params().abduction.friction.static_nm;
    let mut f = started(&mut sim);
    sim.write(0.0, &enabled(&[(assiston::ABDUCTION, 0.98 * breakaway)]));
    let t = run(&mut sim, 0.0, 0.5, &mut f);
    assert_eq!(sim.joint_position(assiston::ABDUCTION), 0.0);
    assert_eq!(f.position[assiston::ABDUCTION], 0.0);
    sim.write(t, &enabled(&[(assiston::ABDUCTION, 1.05 * breakaway)]));
    run(&mut sim, t, 0.5, &mut f);
    // Once sliding, the kinetic level (4 N·m) leaves ~1.9 N·m to accelerate 0.5 kg·m².
    let q = sim.joint_position(assiston::ABDUCTION);
    assert!(q > 0.2, "moved {q} rad");
    assert!(f.position[assiston::ABDUCTION] > 0.2);
}

#[test]
fn abduction_stick_slip_under_a_soft_spring() {
    // Dragging through a soft spring gives stick–slip: the joint alternates between stuck
    // (zero velocity for several ms) and slipping.
    let mut sim = AssistOnArmSim::new(5);
    let mut f = started(&mut sim);
    let mut t = 0.0;
    let (mut stuck_runs, mut was_stuck, mut moving_seen) = (0, true, false);
    for k in 0..4000 {
        let target = 0.2 * (k as f64 * H);
        let q = sim.joint_position(assiston::ABDUCTION);
        sim.write(t, &enabled(&[(assiston::ABDUCTION, 30.0 * (target - q))]));
        t += H;
        sim.read(t, &mut f);
        let stuck = sim.joint_velocity(assiston::ABDUCTION) == 0.0;
        if stuck && !was_stuck {
            stuck_runs += 1;
        }
        moving_seen |= !stuck;
        was_stuck = stuck;
    }
    assert!(moving_seen);
    assert!(stuck_runs >= 2, "stick phases: {stuck_runs}");
}

#[test]
fn measured_dofs_follow_a_pushing_body_and_rest_without_one() {
    // Without a body: nothing moves them, whatever the motors do.
    let mut sim = AssistOnArmSim::new(6);
    let mut f = started(&mut sim);
    sim.write(
        0.0,
        &enabled(&[
            (assiston::ABDUCTION, 20.0),
            (assiston::IE_ROTATION, 5.0),
            (assiston::ELBOW, 6.0),
        ]),
    );
    run(&mut sim, 0.0, 0.5, &mut f);
    for i in exoarm_control::sim::assiston_plant::MEASURED {
        assert_eq!(sim.joint_position(i), 0.0, "DoF {i}");
        assert_eq!(f.position[i], 0.0, "DoF {i}");
    }

    // A body holding each measured DoF on a spring toward a target: they follow to within
    // static friction / stiffness.
    let targets = [
        (assiston::SLIDER, 0.02, 200.0),
        (assiston::ELBOW_Y, 0.01, 200.0),
        (assiston::ELBOW_Z, -0.01, 200.0),
        (assiston::PRONATION, 0.5, 2.0),
        (assiston::WRIST_FLEXION, -0.4, 2.0),
        (assiston::WRIST_DEVIATION, 0.3, 2.0),
    ];
    let mut body = TestBody::new();
    for (i, target, k) in targets {
        body.spring[i] = (k, 0.2 * k.sqrt(), target);
    }
    let mut sim = AssistOnArmSim::new(6).with_body(Box::new(body));
    let mut f = started(&mut sim);
    run(&mut sim, 0.0, 3.0, &mut f);
    for (k, (i, target, stiffness)) in targets.into_iter().enumerate() {
        let p = sim.device_params().measured[k];
        let tol = p.friction.static_nm / stiffness + p.resolution;
        assert!(
            (f.position[i] - target).abs() <= tol,
            "DoF {i}: {} vs {target} (tolerance {tol})",
            f.position[i]
        );
    }
}

#[test]
fn ft_sensor_reads_the_body_force() {
    let mut body = TestBody::new();
    body.force[assiston::GH_X] = 8.0;
    body.force[assiston::GH_Z] = -5.0;
    body.force[assiston::FLEXION] = 0.4;
    body.force[assiston::PRONATION] = 0.03; // below the wrist breakaway: handle only
    let mut sim = AssistOnArmSim::new(7).with_body(Box::new(body));
    let mut f = started(&mut sim);
    let n = 4000;
    let mut sum = [0.0; 3];
    let mut handle_sum = 0.0;
    let mut t = 0.0;
    // Drives hold the 3RRP near home so it stays in its workspace.
    for _ in 0..n {
        t += H;
        sim.read(t, &mut f);
        for k in 0..3 {
            sum[k] += f.force[k];
        }
        handle_sum += f.force[assiston::HANDLE_PRONATION];
        let pose = sim.pose();
        let v = sim.velocity();
        let wrench = Vector3::new(
            -2000.0 * pose.x_m - 100.0 * v[0],
            -2000.0 * pose.z_m - 100.0 * v[1],
            -30.0 * pose.theta_rad - 3.0 * v[2],
        );
        let g = *sim.params();
        let joints = rrp3::inverse_reachable(&g.geometry, &pose).unwrap();
        let j = rrp3::jacobian_at(&g.geometry, &pose, &joints).unwrap();
        let tau = j.transpose() * wrench;
        sim.write(
            t,
            &enabled(&[
                (assiston::Q1, tau[0]),
                (assiston::Q2, tau[1]),
                (assiston::Q3, tau[2]),
            ]),
        );
    }
    let expected = [8.0, -5.0, 0.4];
    let sigma = [0.1, 0.1, 0.00265];
    for k in 0..3 {
        let mean = sum[k] / n as f64;
        let tol = 3.0 * sigma[k] / (n as f64).sqrt();
        assert!(
            (mean - expected[k]).abs() <= tol,
            "channel {k}: mean {mean} vs {} (±{tol})",
            expected[k]
        );
    }
    assert_eq!(sim.handle_generalized_force()[0], 0.03);
    // The handle torque sensor reads the hand's torque about the forearm axis, with its noise.
    let mean = handle_sum / n as f64;
    let tol = 3.0 * sim.device_params().handle_torque_noise_nm / (n as f64).sqrt();
    assert!((mean - 0.03).abs() <= tol, "handle: {mean} (±{tol})");
}

#[test]
fn compensation_share_exceeds_70_percent_over_daily_living_range() {
    for deg in 27..=149 {
        let s = gravity_compensation_share((deg as f64).to_radians());
        assert!(s > 0.70 && s <= 1.0, "{deg}°: {s}");
    }
    // Depends on the elbow only, is complete at the balanced angle, and degrades away from it.
    let p = GravityParams::default();
    assert!((p.share(p.balanced_elbow_rad) - 1.0).abs() < 1e-12);
    assert!(gravity_compensation_share(0.0) < gravity_compensation_share(1.5));
    assert!(gravity_compensation_share(0.0) < 0.72);
}

#[test]
fn springs_hold_the_arm_when_the_drives_are_off() {
    let fall = |springs: bool| {
        // The bare prototype: no brakes, windings open (they would hold it either way).
        let mut p = AssistOnArmParams::default().without_power_off_braking();
        p.gravity.springs = springs;
        // Without the 0.7 kg end-effector weight, which drops the 3RRP onto its end stop.
        p.rrp3.gravity_mass_kg = 0.0;
        let mut sim = AssistOnArmSim::with_device_params(p, 8);
        sim.set_state(
            TaskPose {
                x_m: 0.0,
                z_m: 0.0,
                theta_rad: 0.6,
            },
            Vector3::zeros(),
        )
        .unwrap();
        // Elbow at the balanced angle: the springs cancel the flexion moment completely.
        sim.set_joint(assiston::ELBOW, p.gravity.balanced_elbow_rad, 0.0);
        let mut f = started(&mut sim);
        sim.write(0.0, &ActuatorCommand::DISABLED);
        run(&mut sim, 0.0, 1.0, &mut f);
        (sim.pose().theta_rad - 0.6).abs()
    };
    let with = fall(true);
    let without = fall(false);
    assert!(with < 0.01, "with springs flexion moved {with} rad");
    assert!(without > 0.3, "without springs it falls: {without} rad");
}

#[test]
fn estop_zeroes_motor_torque_in_the_same_write_and_the_shorted_windings_brake_the_joints() {
    let mut sim = AssistOnArmSim::new(9);
    let mut f = started(&mut sim);
    let cmd = enabled(&[
        (assiston::ABDUCTION, 10.0),
        (assiston::Q1, 5.0),
        (assiston::IE_ROTATION, 3.0),
        (assiston::ELBOW, 6.0),
    ]);
    sim.write(0.0, &cmd);
    sim.read(0.01, &mut f);
    assert!(sim.motor_torque_nm()[assiston::ABDUCTION] == 10.0);
    assert_eq!(
        f.force[assiston::MOTOR_Q1],
        reported(assiston::MOTOR_Q1, 5.0)
    );
    sim.write(0.01, &ActuatorCommand::DISABLED);
    assert!(sim.motor_torque_nm().iter().all(|t| *t == 0.0));
    assert_eq!(sim.applied_torque_nm(), [0.0; 3]);
    sim.read(0.01, &mut f);
    assert!(
        f.force[assiston::MOTOR_Q1..assiston::MOTOR_Q1 + 3]
            .iter()
            .all(|t| *t == 0.0)
    );

    // Drives off, the brake not yet gripping: a spinning joint slows down at exactly the
    // friction's and the shorted windings' deceleration.
    let p = *sim.device_params();
    sim.set_joint(assiston::IE_ROTATION, 0.0, 1.0);
    sim.read(0.011, &mut f);
    let fr = &p.ie_rotation.friction;
    let windings = p.ie_rotation.power_off.dynamic_braking_nm_s_per_rad;
    assert!(windings > 1.0, "{windings}");
    let expected = 1.0
        - H * (fr.coulomb_level(1.0) + fr.viscous_nm_s_per_rad + windings)
            / p.ie_rotation.inertia_kgm2();
    assert!(
        (sim.joint_velocity(assiston::IE_ROTATION) - expected).abs() < 1e-12,
        "{} vs {expected}",
        sim.joint_velocity(assiston::IE_ROTATION)
    );
    assert!(sim.motor_torque_nm().iter().all(|t| *t == 0.0));
}

#[test]
fn same_seed_same_run() {
    let run = |seed| {
        let mut body = TestBody::new();
        body.force[assiston::GH_X] = 3.0;
        body.spring[assiston::PRONATION] = (1.0, 0.05, 0.3);
        let mut sim = AssistOnArmSim::new(seed).with_body(Box::new(body));
        let mut f = started(&mut sim);
        let mut out = Vec::new();
        for k in 1..300 {
            sim.write(k as f64 * H, &enabled(&[(assiston::ELBOW, 4.0)]));
            sim.read(k as f64 * H, &mut f);
            out.extend(f.position.iter().map(|x| x.to_bits()));
            out.extend(f.force.iter().map(|x| x.to_bits()));
        }
        out
    };
    assert_eq!(run(11), run(11));
    assert_ne!(run(11), run(12));
}

/// One substep from rest under a torque step: `v = a h` with `a` from the documented inertia.
#[test]
fn torque_steps_give_the_documented_accelerations() {
    // The 3RRP alone (Table 4.7's set-up); the assembled inertia is checked below.
    let p = no_gravity(AssistOnArmParams::rrp3_alone().frictionless());
    let accel = |cmd: ActuatorCommand, read: &dyn Fn(&AssistOnArmSim) -> f64| {
        let mut sim = AssistOnArmSim::with_device_params(p, 1);
        let mut f = started(&mut sim);
        sim.write(0.0, &cmd);
        sim.read(H, &mut f);
        read(&sim) / H
    };
    let close = |a: f64, expected: f64, what: &str| {
        assert!(
            ((a - expected) / expected).abs() < 0.01,
            "{what}: {a} vs {expected}"
        );
    };
    // Abduction: 0.5 kg·m² in total.
    let a = accel(enabled(&[(assiston::ABDUCTION, 2.0)]), &|s| {
        s.joint_velocity(assiston::ABDUCTION)
    });
    close(a, 2.0 / p.abduction.inertia_kgm2(), "abduction");
    close(a, 2.0 / 0.5, "abduction vs 0.5 kg·m²");
    // Internal/external rotation: 0.032 kg·m² (two motors; calibrated to the 0.85° RMS of
    // 000 Fig. 5.3, see the plant's defaults).
    let a = accel(enabled(&[(assiston::IE_ROTATION, 1.0)]), &|s| {
        s.joint_velocity(assiston::IE_ROTATION)
    });
    close(a, 1.0 / p.ie_rotation.inertia_kgm2(), "ie rotation");
    close(a, 1.0 / 0.0321, "ie rotation vs 0.032 kg·m²");
    // Elbow inside the backlash: only the motor side (50² × 1.4e-5 = 0.035 kg·m²) accelerates.
    let mut sim = AssistOnArmSim::with_device_params(p, 1);
    let mut f = started(&mut sim);
    sim.write(0.0, &enabled(&[(assiston::ELBOW, 0.7)]));
    let before = sim.elbow_motor_rad();
    sim.read(H, &mut f);
    let moved = sim.elbow_motor_rad() - before;
    close(moved / (H * H), 0.7 / 0.035, "elbow motor side");
    assert_eq!(sim.joint_velocity(assiston::ELBOW), 0.0);
    // 3RRP: theta from the sum of the arm torques (0.1 kg·m²), x from J^T F (2 kg).
    let a = accel(
        enabled(&[
            (assiston::Q1, 0.1),
            (assiston::Q2, 0.1),
            (assiston::Q3, 0.1),
        ]),
        &|s| s.velocity()[2],
    );
    close(a, 0.3 / 0.1, "3RRP theta");
    let g = p.rrp3.geometry;
    let joints = rrp3::inverse_reachable(&g, &TaskPose::HOME).unwrap();
    let j = rrp3::jacobian_at(&g, &TaskPose::HOME, &joints).unwrap();
    let tau = j.transpose() * Vector3::new(4.0, 0.0, 0.0);
    let a = accel(
        enabled(&[
            (assiston::Q1, tau[0]),
            (assiston::Q2, tau[1]),
            (assiston::Q3, tau[2]),
        ]),
        &|s| s.velocity()[0],
    );
    close(a, 4.0 / 2.0, "3RRP x");
    // Assembled (000 §4.3): the distal modules add their task inertia, 4.8 kg in x.
    let assembled = no_gravity(AssistOnArmParams::assembled().frictionless());
    let mut sim = AssistOnArmSim::with_device_params(assembled, 1);
    let mut f = started(&mut sim);
    sim.write(
        0.0,
        &enabled(&[
            (assiston::Q1, tau[0]),
            (assiston::Q2, tau[1]),
            (assiston::Q3, tau[2]),
        ]),
    );
    sim.read(H, &mut f);
    close(sim.velocity()[0] / H, 4.0 / 4.8, "assembled 3RRP x");
    // A body's added inertia adds to the joint's: 0.5 + 0.5 kg·m².
    let mut body = TestBody::new();
    body.inertia[assiston::ABDUCTION] = 0.5;
    let mut sim = AssistOnArmSim::with_device_params(p, 1).with_body(Box::new(body));
    let mut f = started(&mut sim);
    sim.write(0.0, &enabled(&[(assiston::ABDUCTION, 2.0)]));
    sim.read(H, &mut f);
    close(
        sim.joint_velocity(assiston::ABDUCTION) / H,
        2.0 / 1.0,
        "abduction + body",
    );
}

#[test]
fn peak_torque_saturates() {
    let mut sim = AssistOnArmSim::new(3);
    let mut f = started(&mut sim);
    sim.write(
        0.0,
        &enabled(&[
            (assiston::Q1, 1e6),
            (assiston::Q2, -1.0),
            (assiston::ABDUCTION, -1e6),
            (assiston::IE_ROTATION, 1e6),
            (assiston::ELBOW, f64::NAN),
        ]),
    );
    sim.read(H, &mut f);
    assert!((f.force[assiston::MOTOR_Q1] - 638.0 / 3.0).abs() < 1e-9);
    assert_eq!(
        f.force[assiston::MOTOR_Q1 + 1],
        reported(assiston::MOTOR_Q1 + 1, -1.0)
    );
    let m = sim.motor_torque_nm();
    assert_eq!(m[assiston::ABDUCTION], -338.0);
    assert_eq!(m[assiston::IE_ROTATION], 100.0);
    assert_eq!(m[assiston::ELBOW], 0.0);
    assert!(f.valid);
}
