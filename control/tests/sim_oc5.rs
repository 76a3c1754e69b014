//! The 5-DoF simulator on the mechanism's Lagrange dynamics: energy, inertia, limp, body,
//! determinism.

use exoarm_control::MAX_DOFS;
use exoarm_control::hardware::{ActuatorCommand, Hardware, SensorFrame};
use exoarm_control::kinematics::oc5::energy;
use exoarm_control::sim::joint_plant::Oc5Params;
use exoarm_control::sim::{Body, BodyState, Oc5Sim};
use nalgebra::SVector;

const H: f64 = 1e-3;

fn frictionless(gravity_compensation: f64) -> Oc5Params {
    Oc5Params {
        viscous_nm_s_per_rad: 0.0,
        coulomb_nm: 0.0,
        stop_damping_nm_s_per_rad: 0.0,
        gravity_compensation,
        power_off: exoarm_control::device::PowerOffBraking::NONE,
        ..Oc5Params::default()
    }
}

fn run(sim: &mut Oc5Sim, t0: f64, seconds: f64, f: &mut SensorFrame) -> f64 {
    let mut t = t0;
    for _ in 0..(seconds / H).round() as usize {
        t += H;
        sim.read(t, f);
    }
    t
}

fn enabled(q: [f64; 5]) -> ActuatorCommand {
    let mut c = ActuatorCommand {
        enabled: true,
        ..ActuatorCommand::DISABLED
    };
    c.motor_torque_nm[..5].copy_from_slice(&q);
    c
}

#[test]
fn frictionless_unpowered_mechanism_conserves_energy_with_gravity() {
    let mut sim = Oc5Sim::with_params(frictionless(0.0), 1);
    let v0 = [0.3, -0.2, 0.4, 0.3, -0.5];
    for (j, v) in v0.iter().enumerate() {
        let q = sim.position_rad()[j];
        sim.set_joint(j, q, *v);
    }
    let mut f = SensorFrame::default();
    sim.read(0.0, &mut f);
    let e0 = sim.energy_j();
    let mut t = 0.0;
    let (mut lo, mut hi, mut kinetic_max) = (e0, e0, 0.0f64);
    for _ in 0..300 {
        t += H;
        sim.read(t, &mut f);
        let e = sim.energy_j();
        lo = lo.min(e);
        hi = hi.max(e);
        let p = sim.params();
        let (k, _) = energy(
            &p.geometry,
            &p.inertia,
            &sim.position_rad(),
            &sim.velocity_rad_per_s(),
        )
        .unwrap();
        kinetic_max = kinetic_max.max(k);
    }
    assert!(f.valid && !sim.is_broken());
    // Tolerance: 2 % of the largest kinetic energy (explicit Euler at 1 ms; the links fall
    // onto the shoulder-flexion end stop, whose stiff spring dominates the error).
    assert!(kinetic_max > 0.5, "gravity must do work: {kinetic_max} J");
    assert!(
        hi - lo < 0.02 * kinetic_max,
        "energy band {lo}..{hi} J, largest kinetic {kinetic_max} J"
    );
    // Gravity did work: the device moved away from its start.
    assert!((sim.position_rad()[0] - 30f64.to_radians()).abs() > 0.02);
}

#[test]
fn with_friction_energy_never_grows() {
    let mut sim = Oc5Sim::with_params(
        Oc5Params {
            gravity_compensation: 0.0,
            ..Oc5Params::default()
        },
        2,
    );
    for (j, v) in [0.4, 0.3, -0.4, 0.2, 0.6].iter().enumerate() {
        let q = sim.position_rad()[j];
        sim.set_joint(j, q, *v);
    }
    let mut f = SensorFrame::default();
    sim.read(0.0, &mut f);
    let e0 = sim.energy_j();
    let mut prev = e0;
    let mut t = 0.0;
    for _ in 0..400 {
        t += H;
        sim.read(t, &mut f);
        let e = sim.energy_j();
        assert!(e <= prev + 1e-5, "energy grew {prev} -> {e} at {t}");
        prev = e;
    }
    assert!(prev < e0);
}

#[test]
fn torque_step_gives_the_acceleration_of_the_mass_matrix() {
    let p = frictionless(1.0);
    let home = Oc5Sim::new(0).position_rad();
    let m = Oc5Sim::with_params(p, 0).mass_matrix(&home).unwrap();
    // M against the kinetic energy computed independently (links) + the rotor term.
    let qd = [0.2, -0.1, 0.3, 0.1, 0.2];
    let w = SVector::<f64, 5>::from(qd);
    let (t_links, _) = energy(&p.geometry, &p.inertia, &home, &qd).unwrap();
    let sim = Oc5Sim::with_params(p, 0);
    let rotor = sim.mass_matrix(&home).unwrap() - {
        let mut s = Oc5Sim::with_params(
            Oc5Params {
                rotor_inertia_kgm2: 0.0,
                ..p
            },
            0,
        );
        s.set_joint(0, home[0], 0.0);
        s.mass_matrix(&home).unwrap()
    };
    let t_total = 0.5 * w.dot(&(m * w));
    let t_rotor = 0.5 * w.dot(&(rotor * w));
    assert!(
        ((t_total - t_rotor - t_links) / t_links).abs() < 1e-6,
        "{t_total} - {t_rotor} vs {t_links}"
    );
    let m_inv = m.try_inverse().unwrap();
    for j in 0..5 {
        let mut q = [0.0; 5];
        q[j] = 1.0;
        let mut sim = Oc5Sim::with_params(p, 0);
        let mut f = SensorFrame::default();
        sim.read(0.0, &mut f);
        sim.write(0.0, &enabled(q));
        sim.read(H, &mut f);
        let a = sim.velocity_rad_per_s()[j] / H;
        let expected = m_inv[(j, j)];
        assert!(
            ((a - expected) / expected).abs() < 0.01,
            "DoF {j}: {a} vs {expected} rad/s²"
        );
        // The drive reports the applied 1 N·m in whole steps of its resolution.
        let lsb =
            exoarm_control::device::DeviceModel::Overconstrained5Dof.force_channels()[j].resolution;
        assert_eq!(
            f.force[j],
            exoarm_control::sim::adc::quantise(1.0, lsb),
            "applied {}",
            f.force[j]
        );
    }
    // Every DoF has a positive, bounded inertia.
    for j in 0..5 {
        // (Pronation moves the actuated joints little: its inertia is ~3e-3 kg·m².)
        assert!(
            m[(j, j)] > 1e-3 && m[(j, j)] < 1.0,
            "M[{j}{j}] = {}",
            m[(j, j)]
        );
    }
}

#[test]
fn disable_is_limp_at_once() {
    let mut sim = Oc5Sim::new(3);
    let mut f = SensorFrame::default();
    sim.read(0.0, &mut f);
    sim.write(0.0, &enabled([2.0, 1.0, 0.5, 1.0, 0.3]));
    sim.read(0.05, &mut f);
    assert!(f.force[..5].iter().any(|t| *t != 0.0));
    sim.write(0.05, &ActuatorCommand::DISABLED);
    assert!(sim.applied_torque_nm().iter().all(|t| *t == 0.0));
    assert!(sim.motor_torque_nm().iter().all(|t| *t == 0.0));
    sim.read(0.05, &mut f);
    assert!(f.force[..5].iter().all(|t| *t == 0.0));
    // Still moving after the cut, slowed by friction only.
    let v = sim.velocity_rad_per_s();
    run(&mut sim, 0.05, 0.01, &mut f);
    assert!(v[0].abs() > 0.0 && sim.velocity_rad_per_s()[0].abs() < v[0].abs());
}

struct Spring {
    index: usize,
    target: f64,
}

impl Body for Spring {
    fn generalized_force(&mut self, state: &BodyState, force: &mut [f64; MAX_DOFS]) {
        force[self.index] =
            5.0 * (self.target - state.position[self.index]) - 1.0 * state.velocity[self.index];
    }
    fn added_inertia(&self, _p: &[f64; MAX_DOFS], inertia: &mut [f64; MAX_DOFS]) {
        inertia[self.index] = 0.05;
    }
    fn observe_target(&mut self, _t_s: f64, _target: &[f64; MAX_DOFS]) {}
}

#[test]
fn a_body_moves_the_limp_device_without_brakes_and_not_with_them() {
    let home = Oc5Sim::new(0).position_rad();
    let target = home[3] + 0.2;
    // With the brakes gripping, the 1 N·m body does not move the locked mechanism.
    let mut braked = Oc5Sim::new(4).with_body(Box::new(Spring { index: 3, target }));
    let mut f = SensorFrame::default();
    braked.read(0.0, &mut f);
    run(&mut braked, 0.0, 1.0, &mut f);
    assert!(
        (f.position[3] - home[3]).abs() < 1e-3,
        "{} vs {}",
        f.position[3],
        home[3]
    );
    // The bare mechanism (no brakes, windings open) follows the body.
    let bare = Oc5Params {
        power_off: exoarm_control::device::PowerOffBraking::NONE,
        ..Oc5Params::default()
    };
    let mut sim = Oc5Sim::with_params(bare, 4).with_body(Box::new(Spring { index: 3, target }));
    let mut f = SensorFrame::default();
    sim.read(0.0, &mut f);
    run(&mut sim, 0.0, 3.0, &mut f);
    // Friction (0.3 N·m per motor, through J_a) against 5 N·m/rad: within 0.1 rad.
    assert!(
        (f.position[3] - target).abs() < 0.1,
        "{} vs {target}",
        f.position[3]
    );
    assert!((f.position[3] - home[3]).abs() > 0.1);
}

#[test]
fn same_seed_same_run() {
    let run = || {
        let mut sim = Oc5Sim::new(5);
        let mut f = SensorFrame::default();
        let mut out = Vec::new();
        for k in 0..200 {
            sim.write(k as f64 * H, &enabled([0.5, -0.3, 0.2, 0.4, 0.1]));
            sim.read(k as f64 * H, &mut f);
            out.extend(f.position[..5].iter().map(|x| x.to_bits()));
        }
        out
    };
    assert_eq!(run(), run());
}
