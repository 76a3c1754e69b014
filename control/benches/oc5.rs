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
criterion_main!(benches);
