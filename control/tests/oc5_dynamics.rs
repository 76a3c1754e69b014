//! Dynamics of the overconstrained 5-DoF mechanism (001 Ch. 3): energy balance of the
//! frictionless model and static gravity torques.

use std::f64::consts::PI;

use exoarm_control::kinematics::oc5::{
    NEUTRAL_MOVEMENTS, Oc5Geometry, Oc5Inertia, actuated_rate_jacobian, energy, generalized_forces,
    inverse_dynamics,
};
use nalgebra::SVector;

/// A smooth trajectory around the neutral pose: q(t) = q0 + a sin(2 pi f t + phase).
fn trajectory(t: f64) -> ([f64; 5], [f64; 5], [f64; 5]) {
    let q0 = NEUTRAL_MOVEMENTS.to_array();
    let amp = [0.35, 0.3, 0.6, 0.25, 0.4];
    let freq = [0.5, 0.7, 0.4, 0.9, 0.6];
    let phase = [0.0, 1.0, 2.0, 0.5, -1.0];
    let (mut q, mut qd, mut qdd) = ([0.0; 5], [0.0; 5], [0.0; 5]);
    for i in 0..5 {
        let w = 2.0 * PI * freq[i];
        let s = (w * t + phase[i]).sin();
        let c = (w * t + phase[i]).cos();
        q[i] = q0[i] + amp[i] * s;
        qd[i] = amp[i] * w * c;
        qdd[i] = -amp[i] * w * w * s;
    }
    (q, qd, qdd)
}

#[test]
fn actuator_work_equals_energy_change() {
    let g = Oc5Geometry::default();
    let inertia = Oc5Inertia::default();
    let (t_end, n) = (1.0, 400); // Simpson, n even
    let h = t_end / n as f64;
    let mut work = 0.0;
    let mut abs_work = 0.0;
    for k in 0..=n {
        let t = k as f64 * h;
        let (q, qd, qdd) = trajectory(t);
        let tau = inverse_dynamics(&g, &inertia, &q, &qd, &qdd).unwrap();
        let ja = actuated_rate_jacobian(&g, &q).unwrap();
        let q_act_dot = ja * SVector::<f64, 5>::from(qd);
        let power: f64 = (0..5).map(|i| tau[i] * q_act_dot[i]).sum();
        let wgt = if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        work += wgt * power * h / 3.0;
        abs_work += wgt * power.abs() * h / 3.0;
    }
    let e = |t: f64| {
        let (q, qd, _) = trajectory(t);
        let (kin, pot) = energy(&g, &inertia, &q, &qd).unwrap();
        kin + pot
    };
    let delta = e(t_end) - e(0.0);
    println!("work {work:.9} J, delta(T+V) {delta:.9} J, |work| {abs_work:.6} J");
    assert!(abs_work > 0.1, "the test trajectory must exchange energy");
    assert!(
        (work - delta).abs() < 1e-6 * abs_work,
        "work {work} vs delta {delta}"
    );
}

#[test]
fn static_torques_are_the_gradient_of_the_potential() {
    let g = Oc5Geometry::default();
    let inertia = Oc5Inertia::default();
    for t in [0.0, 0.3, 0.77] {
        let (q, _, _) = trajectory(t);
        let tau = inverse_dynamics(&g, &inertia, &q, &[0.0; 5], &[0.0; 5]).unwrap();
        let ja = actuated_rate_jacobian(&g, &q).unwrap();
        // Generalized gravity forces from the actuator torques: Q = J_a^T tau.
        let q_gen = ja.transpose() * SVector::<f64, 5>::from(tau);
        const H: f64 = 1e-6;
        let mut grad = [0.0; 5];
        for j in 0..5 {
            let (mut a, mut b) = (q, q);
            a[j] += H;
            b[j] -= H;
            grad[j] = (energy(&g, &inertia, &a, &[0.0; 5]).unwrap().1
                - energy(&g, &inertia, &b, &[0.0; 5]).unwrap().1)
                / (2.0 * H);
        }
        let scale = grad.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(scale > 0.1, "gravity must load the joints");
        for j in 0..5 {
            assert!(
                (q_gen[j] - grad[j]).abs() < 1e-6 * scale,
                "dV/dq[{j}]: {} vs {}",
                q_gen[j],
                grad[j]
            );
        }
        let direct = generalized_forces(&g, &inertia, &q, &[0.0; 5], &[0.0; 5]).unwrap();
        for j in 0..5 {
            assert!((direct[j] - grad[j]).abs() < 1e-6 * scale);
        }
    }
}

#[test]
fn no_gravity_and_rest_means_no_torque() {
    let g = Oc5Geometry::default();
    let inertia = Oc5Inertia {
        gravity_m_per_s2: [0.0; 3],
        ..Oc5Inertia::default()
    };
    let (q, _, _) = trajectory(0.2);
    let tau = inverse_dynamics(&g, &inertia, &q, &[0.0; 5], &[0.0; 5]).unwrap();
    for t in tau {
        assert!(t.abs() < 1e-12);
    }
    let (kin, _) = energy(&g, &inertia, &q, &[0.0; 5]).unwrap();
    assert_eq!(kin, 0.0);
}

#[test]
fn kinetic_energy_is_positive_and_quadratic() {
    let g = Oc5Geometry::default();
    let inertia = Oc5Inertia::default();
    let (q, qd, _) = trajectory(0.4);
    let (t1, _) = energy(&g, &inertia, &q, &qd).unwrap();
    let qd2 = qd.map(|x| 2.0 * x);
    let (t2, _) = energy(&g, &inertia, &q, &qd2).unwrap();
    assert!(t1 > 0.0);
    assert!((t2 - 4.0 * t1).abs() < 1e-12 * t2);
}

#[test]
fn non_finite_rates_are_named() {
    let g = Oc5Geometry::default();
    let inertia = Oc5Inertia::default();
    let q = NEUTRAL_MOVEMENTS.to_array();
    let e = inverse_dynamics(&g, &inertia, &q, &[0.0, f64::NAN, 0.0, 0.0, 0.0], &[0.0; 5]);
    assert_eq!(
        e.unwrap_err(),
        exoarm_control::kinematics::KinematicsError::NonFinite { field: "q_dot[1]" }
    );
}
