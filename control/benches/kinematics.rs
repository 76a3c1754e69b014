//! AssistOn-Arm chain kinematics: the whole-arm forward map and Jacobian (tick budget < 1 µs),
//! the Schmidt coupling, the wrist module and the numeric inverse.
//!
//! `cargo bench -p exoarm-control --bench kinematics -- --quick`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exoarm_control::kinematics::arm::{self, ArmGeometry, ArmInverseOptions, joint};
use exoarm_control::kinematics::rrp3::{self, Rrp3Geometry, TaskPose};
use exoarm_control::kinematics::schmidt::{self, SchmidtGeometry, SchmidtPose};
use exoarm_control::kinematics::wrist;

fn bench(c: &mut Criterion) {
    let g = ArmGeometry::default();
    let mut q = arm::home(&g);
    q[joint::ABDUCTION] = -0.4;
    q[joint::GH_X] = 0.01;
    q[joint::GH_Z] = -0.02;
    q[joint::FLEXION] = 0.9;
    q[joint::IE_ROTATION] = 0.3;
    q[joint::ELBOW] = 1.2;
    q[joint::ELBOW_Y] = 0.005;
    q[joint::ELBOW_Z] = -0.004;
    q[joint::PRONATION] = 0.2;
    q[joint::WRIST_FLEXION] = -0.3;
    q[joint::WRIST_DEVIATION] = 0.1;

    c.bench_function("arm_forward", |b| {
        b.iter(|| black_box(arm::forward(&g, black_box(&q)).unwrap()))
    });
    c.bench_function("arm_jacobian", |b| {
        b.iter(|| black_box(arm::jacobian(&g, black_box(&q)).unwrap()))
    });
    c.bench_function("arm_forward_plus_jacobian (two calls)", |b| {
        b.iter(|| {
            let p = arm::forward(&g, black_box(&q)).unwrap();
            let j = arm::jacobian(&g, black_box(&q)).unwrap();
            black_box((p, j))
        })
    });
    c.bench_function("arm_forward_and_jacobian (one pass)", |b| {
        b.iter(|| black_box(arm::forward_and_jacobian(&g, black_box(&q)).unwrap()))
    });

    let target = arm::forward(&g, &q).unwrap();
    let mut seed = q;
    for (i, v) in seed.iter_mut().enumerate() {
        let (lo, hi) = g.joint_limits[i];
        *v += 0.05 * (hi - lo);
    }
    arm::project_to_limits(&g, &mut seed);
    let options = ArmInverseOptions::default();
    c.bench_function("arm_inverse (perturbed seed)", |b| {
        b.iter(|| black_box(arm::inverse(&g, black_box(&target), &seed, &options).unwrap()))
    });
    let home = arm::home(&g);
    c.bench_function("arm_inverse (from home)", |b| {
        b.iter(|| black_box(arm::inverse(&g, black_box(&target), &home, &options).unwrap()))
    });

    let sg = SchmidtGeometry::default();
    let pose = SchmidtPose {
        y_m: 0.01,
        z_m: -0.012,
        alpha3_rad: 1.0,
    };
    c.bench_function("schmidt_inverse_forward_jacobian", |b| {
        b.iter(|| {
            let s = schmidt::inverse(&sg, black_box(&pose)).unwrap();
            let p = schmidt::forward(&sg, s, pose.alpha3_rad).unwrap();
            black_box((p, schmidt::jacobian(&sg, s, pose.alpha3_rad).unwrap()))
        })
    });

    let gamma = [0.2, -0.3, 0.1];
    c.bench_function("wrist_rotation_euler_jacobian", |b| {
        b.iter(|| {
            let r = wrist::rotation(black_box(gamma)).unwrap();
            let e = wrist::euler_zyx(&r);
            black_box((e, wrist::angular_velocity_jacobian(gamma).unwrap()))
        })
    });

    let rg = Rrp3Geometry::default();
    let tp = TaskPose {
        x_m: 0.03,
        z_m: -0.02,
        theta_rad: 0.4,
    };
    c.bench_function("rrp3_singularity_distance", |b| {
        b.iter(|| black_box(rrp3::singularity_distance(&rg, black_box(&tp)).unwrap()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
