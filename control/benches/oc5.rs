//! Inverse kinematics and Jacobians of both halves of the overconstrained 5-DoF manipulator.
//!
//! `cargo bench -p exoarm-control --bench oc5 -- --quick`
//!
//! The budget (< 1 µs) is the `Oc5Model` case: IK of both halves and both Jacobians from those
//! solutions, with the geometry prepared once. The free-function cases (the geometry validated
//! and its trigonometry recomputed per call) are kept for comparison.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exoarm_control::kinematics::oc5::{
    NEUTRAL_MOVEMENTS, Oc5Geometry, Oc5Model, lower_inverse, lower_jacobian, lower_jacobian_at,
    movements_to_poses, upper_inverse, upper_jacobian, upper_jacobian_at,
};

fn bench(c: &mut Criterion) {
    let g = Oc5Geometry::default();
    let model = Oc5Model::new(&g).unwrap();
    let (pu, pl) = movements_to_poses(&NEUTRAL_MOVEMENTS);
    c.bench_function(
        "oc5 model: upper+lower inverse and both Jacobians at the solutions",
        |b| {
            b.iter(|| {
                let m = black_box(&model);
                let s = m.inverse(black_box(&pu), black_box(&pl)).unwrap();
                let (ju, jl) = m.jacobians_at(&pl, &s).unwrap();
                black_box((s, ju, jl))
            })
        },
    );
    c.bench_function("oc5 upper+lower inverse and both Jacobians", |b| {
        b.iter(|| {
            let u = upper_inverse(black_box(&g), black_box(&pu)).unwrap();
            let l = lower_inverse(&g, black_box(&pl), &u.theta1_rad).unwrap();
            let ju = upper_jacobian_at(&u).unwrap();
            let jl = lower_jacobian_at(&pl, &l).unwrap();
            black_box((u, l, ju, jl))
        })
    });
    c.bench_function(
        "oc5 free functions: upper_inverse+lower_inverse+upper_jacobian+lower_jacobian",
        |b| {
            b.iter(|| {
                let g = black_box(&g);
                let u = upper_inverse(g, black_box(&pu)).unwrap();
                let l = lower_inverse(g, black_box(&pl), &u.theta1_rad).unwrap();
                let ju = upper_jacobian(g, black_box(&pu)).unwrap();
                let jl = lower_jacobian(g, black_box(&pl), &u.theta1_rad).unwrap();
                black_box((u, l, ju, jl))
            })
        },
    );
    c.bench_function("oc5 upper_inverse", |b| {
        b.iter(|| upper_inverse(black_box(&g), black_box(&pu)).unwrap())
    });
    let theta1 = upper_inverse(&g, &pu).unwrap().theta1_rad;
    c.bench_function("oc5 lower_inverse", |b| {
        b.iter(|| lower_inverse(black_box(&g), black_box(&pl), black_box(&theta1)).unwrap())
    });
    c.bench_function("oc5 model upper_inverse", |b| {
        b.iter(|| black_box(&model).upper_inverse(black_box(&pu)).unwrap())
    });
    c.bench_function("oc5 model lower_inverse", |b| {
        b.iter(|| {
            black_box(&model)
                .lower_inverse(black_box(&pl), black_box(&theta1))
                .unwrap()
        })
    });
    let s = model.inverse(&pu, &pl).unwrap();
    c.bench_function("oc5 upper_jacobian_at", |b| {
        b.iter(|| upper_jacobian_at(black_box(&s.upper)).unwrap())
    });
    c.bench_function("oc5 lower_jacobian_at", |b| {
        b.iter(|| lower_jacobian_at(black_box(&pl), black_box(&s.lower)).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
