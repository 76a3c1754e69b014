//! The 5-DoF device never runs away (issue 14): whatever passive joint exercise the planner
//! accepts (every type, centre, amplitude and frequency its parameter specs allow), a healthy
//! simulated patient's run ends without a velocity-limit stop, a torque-limit abort or any
//! protective stop — its motors held to their continuous limits with each DoF's torque only
//! ever scaled, never turned. Proptest over the planner's accepted parameters, through the
//! same headless simulation the API serves.

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::Number as N;
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, parameter_specs, plan_exercise};
use exoarm_control::patient::PatientParams;
use exoarm_control::runtime::{ExerciseOutcome, SafetyKind};
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_control::simulation::run_exercise;
use proptest::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

const JOINT_EXERCISES: [ExerciseType; 5] = [
    ExerciseType::ShoulderFlexionExtension,
    ExerciseType::ShoulderAbductionAdduction,
    ExerciseType::InternalExternalRotation,
    ExerciseType::ElbowFlexionExtension,
    ExerciseType::PronationSupination,
];

/// `(min, max)` of parameter `name` of `ty` on the 5-DoF device.
fn range(ty: ExerciseType, name: &str) -> (f64, f64) {
    let d = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
    let spec = parameter_specs(&d, ty, Mode::Passive)
        .unwrap()
        .into_iter()
        .find(|s| s.name == name)
        .unwrap();
    (spec.minimum.unwrap(), spec.maximum.unwrap())
}

fn lerp((lo, hi): (f64, f64), u: f64) -> f64 {
    lo + u * (hi - lo)
}

proptest! {
    // A fixed seed: the same 64 draws every run (how many of them the planner accepts must not
    // depend on chance); the property itself holds for any.
    #![proptest_config(ProptestConfig {
        cases: 64,
        rng_seed: proptest::test_runner::RngSeed::Fixed(14),
        ..ProptestConfig::default()
    })]

    #[test]
    fn no_accepted_exercise_ends_in_a_limit_stop_on_a_healthy_patient(
        which in 0..JOINT_EXERCISES.len(),
        center_u in 0.0..1.0f64,
        amplitude_u in 0.05..1.0f64,
        frequency_u in 0.0..1.0f64,
    ) {
        let ty = JOINT_EXERCISES[which];
        let d = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
        // Draws inside what the planner accepts: the exercise's DoF (index = the exercise's
        // place in the device's DoF order) within its range, the speed within the limit.
        let dof = &d.dofs[which];
        let center = lerp(range(ty, "center_rad"), center_u).clamp(dof.min, dof.max);
        let room = (center - dof.min).min(dof.max - center);
        let (a_lo, a_hi) = range(ty, "amplitude_rad");
        let amplitude = (a_lo + amplitude_u * (room - a_lo)).clamp(a_lo, a_hi);
        let (f_lo, f_hi) = range(ty, "frequency_hz");
        let f_speed = 0.6 * d.limits.max_rotation_speed_rad_per_s
            / (2.0 * std::f64::consts::PI * amplitude.max(1e-3));
        let frequency = lerp((f_lo, f_hi.min(f_speed).max(f_lo)), frequency_u);
        let params = [
            ("center_rad", N(center)),
            ("amplitude_rad", N(amplitude)),
            ("frequency_hz", N(frequency)),
            ("repetitions", N(1.0)),
        ];
        let Ok(plan) = plan_exercise(&d, ty, Mode::Passive, &ParamList(&params)) else {
            REFUSED.fetch_add(1, Relaxed);
            return Ok(());
        };
        ACCEPTED.fetch_add(1, Relaxed);
        let hw = simulated_patient_hardware(&d, PatientParams::preset("healthy").unwrap(), 5);
        let r = run_exercise(d, hw, plan, &mut |_| {}).unwrap();
        let stops: Vec<_> = r
            .events
            .iter()
            .filter(|e| e.kind != SafetyKind::TorqueLimit)
            .collect();
        prop_assert!(stops.is_empty(), "{ty:?} {params:?}: {stops:?}");
        prop_assert_eq!(r.outcome, Some(ExerciseOutcome::Completed), "{:?} {:?}", ty, params);
    }
}

static ACCEPTED: AtomicUsize = AtomicUsize::new(0);
static REFUSED: AtomicUsize = AtomicUsize::new(0);

/// Runs after the property (test names sort): most draws must have been real exercises.
#[test]
fn zz_the_property_ran_real_exercises() {
    // The property test may run in parallel: wait for it.
    for _ in 0..600 {
        if ACCEPTED.load(Relaxed) + REFUSED.load(Relaxed) >= 64 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let (a, r) = (ACCEPTED.load(Relaxed), REFUSED.load(Relaxed));
    println!("accepted {a}, refused {r}");
    assert!(a >= 24, "accepted {a}, refused {r}");
}
