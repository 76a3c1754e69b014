//! Inverse kinematics and Jacobians of both halves of the overconstrained 5-DoF manipulator.
//!
//! `cargo bench -p exoarm-control --bench oc5 -- --quick`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exoarm_control::kinematics::oc5::{
    NEUTRAL_MOVEMENTS, Oc5Geometry, lower_inverse, lower_jacobian_at, movements_to_poses,
    upper_inverse, upper_jacobian_at,
};

fn bench(c: &mut Criterion) {
    let g = Oc5Geometry::default();
    let (pu, pl) = movements_to_poses(&NEUTRAL_MOVEMENTS);
    c.bench_function("oc5 upper+lower inverse and both Jacobians", |b| {
        b.iter(|| {
            let u = upper_inverse(black_box(&g), black_box(&pu)).unwrap();
            let l = lower_inverse(&g, black_box(&pl), &u.theta1_rad).unwrap();
            let ju = upper_jacobian_at(&u).unwrap();
            let jl = lower_jacobian_at(&pl, &l).unwrap();
            black_box((u, l, ju, jl))
        })
    });
    c.bench_function("oc5 upper_inverse", |b| {
        b.iter(|| upper_inverse(black_box(&g), black_box(&pu)).unwrap())
    });
    let theta1 = upper_inverse(&g, &pu).unwrap().theta1_rad;
    c.bench_function("oc5 lower_inverse", |b| {
        b.iter(|| lower_inverse(black_box(&g), black_box(&pl), black_box(&theta1)).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches, probes);

fn probe(c: &mut Criterion) {
    use nalgebra::SMatrix;
    let g = Oc5Geometry::default();
    let (pu, pl) = movements_to_poses(&NEUTRAL_MOVEMENTS);
    let u = upper_inverse(&g, &pu).unwrap();
    let l = lower_inverse(&g, &pl, &u.theta1_rad).unwrap();
    c.bench_function("probe upper_jacobian_at", |b| {
        b.iter(|| upper_jacobian_at(black_box(&u)).unwrap())
    });
    c.bench_function("probe lower_jacobian_at", |b| {
        b.iter(|| lower_jacobian_at(black_box(&pl), black_box(&l)).unwrap())
    });
    c.bench_function("probe validate", |b| {
        b.iter(|| black_box(&g).validate().unwrap())
    });
    c.bench_function("probe 10 sin_cos", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for k in 0..10 {
                let (a, bb) = (black_box(0.3) + k as f64).sin_cos();
                s += a + bb;
            }
            s
        })
    });
    c.bench_function("probe 10 atan2", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for k in 0..10 {
                s += (black_box(0.3) + k as f64).atan2(black_box(0.7));
            }
            s
        })
    });
    c.bench_function("probe 10 hypot", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for k in 0..10 {
                s += (black_box(0.3) + k as f64).hypot(black_box(0.7));
            }
            s
        })
    });
    let m = SMatrix::<f64, 5, 5>::from_fn(|i, j| {
        ((i * 7 + j * 3) % 11) as f64 + if i == j { 5.0 } else { 0.0 }
    });
    c.bench_function("probe det5", |b| b.iter(|| black_box(m).determinant()));
    c.bench_function("probe inv5", |b| {
        b.iter(|| black_box(m).try_inverse().unwrap())
    });
}
criterion_group!(probes, probe);
