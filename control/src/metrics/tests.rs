use super::*;
use crate::device::{DeviceModel, assiston, oc5};
use crate::exercise::ParamValue::{Number as N, Text as T};
use crate::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
use crate::patient::{Patient, PatientParams};
use crate::sample::{MAX_FORCES, Phase};
use approx::assert_abs_diff_eq;

const DT_S: f64 = 1e-3;

fn sample(token: u64, t_s: f64, x_ref: f64, x: f64, rep: u32) -> Sample {
    let mut s = blank(token, t_s);
    s.rep = rep;
    s.reference[assiston::GH_X] = x_ref;
    s.position[assiston::GH_X] = x;
    s.force[assiston::EE_FX] = 3.0;
    s.force[assiston::EE_FZ] = 4.0;
    s
}

/// A running exercise sample at `t_s` (the exercise's time too): every position 0, no
/// reference, zero forces and effort.
fn blank(token: u64, t_s: f64) -> Sample {
    Sample {
        t_s,
        exercise_t_s: t_s,
        phase: Phase::Steady,
        position: [0.0; MAX_DOFS],
        force: [0.0; MAX_FORCES],
        ..Sample::running(token)
    }
}

fn arm() -> DeviceDescription {
    DeviceDescription::for_model(DeviceModel::AssistOnArm)
}

fn gh_plan(d: &DeviceDescription) -> ExercisePlan {
    plan_exercise(
        d,
        ExerciseType::GhMobilisation,
        Mode::Passive,
        &ParamList(&[
            ("pattern", T("protraction")),
            ("amplitude_m", N(0.02)),
            ("frequency_hz", N(0.5)),
            ("repetitions", N(2.0)),
        ]),
    )
    .unwrap()
}

/// Minimum-jerk point-to-point movement of `amplitude` in `duration_s` (Flash & Hogan 1985):
/// position `A (10 τ³ − 15 τ⁴ + 6 τ⁵)` and velocity `A/T · 30 τ² (1 − τ)²`, held outside.
fn minimum_jerk(amplitude: f64, duration_s: f64, t_s: f64) -> (f64, f64) {
    let tau = (t_s / duration_s).clamp(0.0, 1.0);
    let p = amplitude * tau.powi(3) * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    let v = if (0.0..=duration_s).contains(&t_s) {
        amplitude / duration_s * 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau)
    } else {
        0.0
    };
    (p, v)
}

/// SPARC of `gh_x_m` moved by `position(t)` for `duration_s` at 1 kHz, through the accumulator.
fn sparc_of(duration_s: f64, position: impl Fn(f64) -> f64) -> f64 {
    let d = arm();
    let mut m = MetricsAccumulator::new(&d, &gh_plan(&d));
    let n = (duration_s / DT_S).round() as usize;
    for k in 0..=n {
        let t = k as f64 * DT_S;
        let mut s = blank(1, 100.0 + t);
        s.position[assiston::GH_X] = position(t);
        m.push(&s);
    }
    m.finish().smoothness_sparc["gh_x_m"]
}

#[test]
fn only_the_exercise_counts_and_json_is_flat() {
    let d = arm();
    let plan = gh_plan(&d);
    let mut m = MetricsAccumulator::for_token(&d, &plan, 7);
    m.push(&sample(0, 0.0, 1.0, 0.0, 0));
    m.push(&sample(7, 1.0, 0.003, 0.0, 0));
    m.push(&sample(8, 1.5, 100.0, 0.0, 9));
    // The limb's resting load (3, 4) N is the reference: a push to (6, 8) N is a 5 N change.
    let mut pushed = sample(7, 2.0, -0.004, 0.0, 1);
    pushed.force[assiston::EE_FX] = 6.0;
    pushed.force[assiston::EE_FZ] = 8.0;
    m.push(&pushed);
    m.push(&sample(7, 3.0, 0.0, 0.01, 2));
    let r = m.finish();
    assert_eq!(r.samples, 3);
    assert_eq!(r.repetitions, 2);
    assert_abs_diff_eq!(r.duration_s, 2.0, epsilon = 1e-12);
    let rms = ((0.003f64.powi(2) + 0.004f64.powi(2) + 0.01f64.powi(2)) / 3.0).sqrt();
    assert_abs_diff_eq!(r.rms_error["gh_x_m"], rms, epsilon = 1e-15);
    assert_abs_diff_eq!(r.max_abs_error["gh_x_m"], 0.01, epsilon = 1e-15);
    assert_abs_diff_eq!(r.range_of_motion["gh_x_m"], 0.01, epsilon = 1e-15);
    assert_eq!(r.peak_interaction_force_n, Some(5.0));
    // Per DoF, from its interface channel relative to the tare (the reading once it settled,
    // the second sample's here; none before it): 0, 3, 0 N along x and 0, 4, 0 N along z.
    assert_abs_diff_eq!(r.peak_interaction["gh_x_m"], 3.0, epsilon = 1e-12);
    assert_abs_diff_eq!(r.rms_interaction["gh_x_m"], 3.0f64.sqrt(), epsilon = 1e-12);
    assert_abs_diff_eq!(r.peak_interaction["gh_z_m"], 4.0, epsilon = 1e-12);
    assert_abs_diff_eq!(
        r.rms_interaction["gh_z_m"],
        (16.0f64 / 3.0).sqrt(),
        epsilon = 1e-12
    );
    // The flat JSON object a clinician reads.
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["samples"], 3);
    assert_eq!(json["repetitions"], 2);
    assert!(json["rms_error"]["gh_x_m"].is_number());
    assert!(json["range_of_motion"]["gh_x_m"].is_number());
    assert_eq!(json["peak_interaction_force_n"], 5.0);
    // The extended metrics, with their JSON names.
    assert!(json["smoothness_sparc"].is_object());
    assert_eq!(json["gh_translation_range_m"]["x"], 0.01);
    assert_eq!(json["gh_translation_range_m"]["z"], 0.0);
    assert!(json["gh_translation_range_m"]["path"].is_number());
    assert!(json["sh_ratio"].is_null());
    assert!(json["sh_ratio_note"].is_null());
    // The last step moved gh_x 10 mm under the mean of 3 N and 0 N above the resting load.
    assert_eq!(json["active_contribution"], 1.0);
    assert_abs_diff_eq!(r.patient_work_j, 0.015, epsilon = 1e-15);
    assert_eq!(json["device_work_j"], 0.0);
    assert!(json["mean_assistance"].is_null());
    assert!(json["final_assistance"].is_null());
    assert_eq!(json["safety_events"], 0);
    assert_eq!(json["safety_event_kinds"], serde_json::json!({}));
}

#[test]
fn sparc_of_a_minimum_jerk_reach_is_the_literature_value() {
    // Balasubramanian et al. 2015 (reference implementation, fc 10 Hz, threshold 0.05,
    // padlevel 4) give −1.41 for a minimum-jerk speed profile; here it goes through the
    // whole chain: 1 kHz positions, 10 ms bins, central differences, smoothing. Rest before
    // and after the 1 s reach does not change it.
    let s = sparc_of(2.0, |t| minimum_jerk(0.05, 1.0, t - 0.5).0);
    println!("SPARC minimum-jerk reach: {s:.4}");
    assert_abs_diff_eq!(s, -1.41, epsilon = 0.1);
    // Independent of amplitude and duration.
    let slow = sparc_of(4.0, |t| minimum_jerk(0.01, 3.0, t - 0.5).0);
    assert_abs_diff_eq!(slow, s, epsilon = 0.02);
}

#[test]
fn ripple_inside_the_band_lowers_sparc_and_above_10_hz_it_does_not() {
    let smooth = sparc_of(2.0, |t| minimum_jerk(0.05, 1.0, t - 0.5).0);
    // 10 % of the peak speed (1.875 A/T) as a velocity ripple during the reach.
    let rippled = |f_hz: f64| {
        move |t: f64| {
            let (p, _) = minimum_jerk(0.05, 1.0, t - 0.5);
            let w = 2.0 * core::f64::consts::PI * f_hz;
            let tm = (t - 0.5).clamp(0.0, 1.0);
            p + 0.1 * 1.875 * 0.05 * (1.0 - (w * tm).cos()) / w
        }
    };
    let at_5_hz = sparc_of(2.0, rippled(5.0));
    let at_20_hz = sparc_of(2.0, rippled(20.0));
    println!("SPARC smooth {smooth:.4}, 5 Hz ripple {at_5_hz:.4}, 20 Hz ripple {at_20_hz:.4}");
    assert!(at_5_hz < smooth - 0.2, "{at_5_hz} vs {smooth}");
    // SPARC looks at the spectrum up to 10 Hz only (Balasubramanian 2015: robust to
    // high-frequency noise): a 20 Hz ripple barely changes it.
    assert_abs_diff_eq!(at_20_hz, smooth, epsilon = 0.02);
}

/// SPARC of `gh_x_m` along `position(t)` sampled at 1 kHz for `duration_s` (repetition
/// counter `rep(t)`), through the accumulator.
fn sparc_with_reps(
    duration_s: f64,
    position: impl Fn(f64) -> f64,
    rep: impl Fn(f64) -> u32,
) -> MetricsAccumulator {
    let d = arm();
    let mut m = MetricsAccumulator::new(&d, &gh_plan(&d));
    for k in 0..=(duration_s / DT_S).round() as usize {
        let t = k as f64 * DT_S;
        let mut s = blank(1, t);
        s.rep = rep(t);
        s.position[assiston::GH_X] = position(t);
        m.push(&s);
    }
    m
}

#[test]
fn sparc_is_averaged_over_single_movements() {
    // Three steps of 20 mm, each minimum-jerk in 1 s with 0.5 s of rest between them, then
    // half a fourth step (cut by the end: left out). Each movement ≈ −1.4.
    let step = |t: f64| minimum_jerk(0.02, 1.0, t - 0.25).0;
    let steps = |t: f64| {
        let rep = (t / 1.5).floor();
        0.02 * rep + step(t - 1.5 * rep)
    };
    let m = sparc_with_reps(5.25, steps, |t| (t / 1.5).floor() as u32);
    let per_movement = m.finish().smoothness_sparc["gh_x_m"];
    // The same steps one after the other (the speed drops to 0 between them for less than a
    // dwell): one intermittent movement, far less smooth.
    let arrested = |t: f64| {
        let rep = ((t - 0.3) / 1.0).floor().clamp(0.0, 2.0);
        0.02 * rep + minimum_jerk(0.02, 1.0, t - 0.3 - rep).0
    };
    let intermittent = sparc_with_reps(3.6, arrested, |_| 0)
        .finish()
        .smoothness_sparc["gh_x_m"];
    println!("SPARC per movement {per_movement:.4}, with arrests {intermittent:.4}");
    assert_abs_diff_eq!(per_movement, -1.41, epsilon = 0.1);
    assert!(intermittent < per_movement - 0.5, "{intermittent}");
    // The DoFs that did not move have no SPARC.
    let r = m.finish();
    assert!(!r.smoothness_sparc.contains_key("gh_z_m"));
    assert!(!r.smoothness_sparc.contains_key("flexion_rad"));
}

#[test]
fn a_back_and_forth_cycle_scores_like_its_movements_not_their_mixture() {
    // Out in 1 s and back in 1 s (minimum jerk each), with and without a 0.4 s dwell at the
    // far end, at 20 mm and at 5 mm: every variant is two smooth movements, ≈ −1.4. Over the
    // whole cycle SPARC would read about −2.6 (issue 16).
    for amplitude in [0.02, 0.005] {
        for dwell in [0.0, 0.4] {
            let cycle = move |t: f64| {
                let out = minimum_jerk(amplitude, 1.0, t - 0.3).0;
                let back = minimum_jerk(amplitude, 1.0, t - 1.3 - dwell).0;
                out - back
            };
            let s = sparc_with_reps(2.6 + dwell + 0.3, cycle, |_| 0)
                .finish()
                .smoothness_sparc["gh_x_m"];
            println!("SPARC out-and-back {amplitude} m, dwell {dwell} s: {s:.4}");
            assert_abs_diff_eq!(s, -1.41, epsilon = 0.1);
        }
    }
}

#[test]
fn movements_split_at_reversals_and_dwells_and_drop_cut_ones() {
    let fs = 100.0;
    // +, rest 0.1 s, + (one movement), reversal, −, rest 0.5 s, − (two), moving at the end.
    let mut v = vec![0.0; 10];
    v.extend(vec![1.0; 50]);
    v.extend(vec![0.0; 10]);
    v.extend(vec![1.0; 50]);
    v.extend(vec![-1.0; 50]);
    v.extend(vec![0.0; 50]);
    v.extend(vec![-1.0; 50]);
    v.extend(vec![0.0; 30]);
    v.extend(vec![1.0; 20]);
    let m = sparc::movements(&v, 0.5, fs);
    assert_eq!(m, vec![(0, 120), (120, 195), (195, 285)]);
}

/// An sh_rhythm exercise of `cycles` cycles of 10 s (the first ramp-in, the last ramp-out,
/// the others steady): humeral elevation swept 0.2 → `peak` → 0.2 rad, the GH centre at the
/// girdle set-point of a patient with GH:ST ratio `ratio`, sagging 5 mm, pushed through an
/// accumulator.
fn sh_rhythm_of(ratio: f64, peak: f64, cycles: u32) -> ExerciseMetrics {
    sh_rhythm_loaded(ratio, peak, cycles, |_, _| 0.0, true)
}

/// [`sh_rhythm_of`] with the limb's vertical load on the device `load(θ, θ̇)` (N, on top of
/// its 30 N resting weight) displacing the GH centre through a girdle of 1000 N/m, the load
/// read by the interface sensor if `sensed` (else the channel reads the resting weight).
fn sh_rhythm_loaded(
    ratio: f64,
    peak: f64,
    cycles: u32,
    load: impl Fn(f64, f64) -> f64,
    sensed: bool,
) -> ExerciseMetrics {
    let d = arm();
    let mut params = PatientParams::default();
    params.girdle.sh_ratio = ratio;
    let patient = Patient::new(&d, params, 1);
    static CONTROLLED: [usize; 1] = [assiston::FLEXION];
    static RECORDED: [usize; 3] = [assiston::FLEXION, assiston::GH_X, assiston::GH_Z];
    let mut m = MetricsAccumulator::build(&d, ExerciseType::ShRhythm, &CONTROLLED, &RECORDED);
    for k in 0..=10_000 * cycles {
        let t = k as f64 * DT_S;
        let w = 2.0 * core::f64::consts::PI / 10.0;
        let theta = 0.2 + (peak - 0.2) * 0.5 * (1.0 - (w * t).cos());
        let theta_dot = (peak - 0.2) * 0.5 * w * (w * t).sin();
        let gh = patient.girdle_target_m(theta);
        let f = load(theta, theta_dot);
        let mut s = blank(1, t);
        s.rep = (k / 10_000).min(cycles);
        s.phase = if k < 10_000 {
            Phase::RampIn
        } else if k <= 10_000 * (cycles - 1) {
            Phase::Steady
        } else {
            Phase::RampOut
        };
        s.position[assiston::FLEXION] = theta;
        s.position[assiston::GH_X] = gh[0];
        // The limb presses down on the device: the load is negative on `ee_fz_n`, and a
        // harder press (more negative) lets the GH centre sink.
        s.position[assiston::GH_Z] = gh[1] - 0.005 + f / 1000.0;
        s.force[assiston::EE_FZ] = -30.0 + if sensed { f } else { 0.0 };
        m.push(&s);
    }
    m.finish()
}

#[test]
fn sh_ratio_is_compensated_for_the_devices_force_on_the_gh_centre() {
    // Friction that flips with the direction of elevation (3 N) and a cuff that carries
    // less of the arm as it rises (1.5 N/rad): the GH centre sits off the rhythm by the
    // load over the girdle's stiffness, and by an amount that grows with the elevation.
    let load = |theta: f64, theta_dot: f64| -3.0 * theta_dot.signum() - 1.5 * theta;
    let compensated = sh_rhythm_loaded(2.0, 2.4, 4, load, true).sh_ratio.unwrap();
    let uncompensated = sh_rhythm_loaded(2.0, 2.4, 4, load, false).sh_ratio.unwrap();
    println!("sh_ratio with the load sensed {compensated:.4}, not sensed {uncompensated:.4}");
    assert_abs_diff_eq!(compensated, 2.0, epsilon = 0.05);
    assert!((uncompensated - 2.0).abs() > 0.3, "{uncompensated}");
}

#[test]
fn sh_ratio_recovers_the_girdle_model_ratio() {
    let healthy = sh_rhythm_of(2.0, 2.4, 4).sh_ratio.unwrap();
    let dyskinetic = sh_rhythm_of(1.2, 2.4, 4).sh_ratio.unwrap();
    println!("sh_ratio: 2.0 → {healthy:.4}, 1.2 → {dyskinetic:.4}");
    assert_abs_diff_eq!(healthy, 2.0, epsilon = 0.1);
    assert_abs_diff_eq!(dyskinetic, 1.2, epsilon = 0.1);
}

#[test]
fn sh_ratio_needs_two_steady_cycles_and_says_why_not() {
    // 3 cycles: one steady. No ratio, and the note says so.
    let m = sh_rhythm_of(2.0, 2.4, 3);
    assert_eq!(m.sh_ratio, None);
    let note = m.sh_ratio_note.clone().unwrap();
    assert!(
        note.contains("1 complete cycle") && note.contains("4 repetitions"),
        "{note}"
    );
    let json = serde_json::to_value(&m).unwrap();
    assert!(json["sh_ratio"].is_null());
    assert_eq!(json["sh_ratio_note"], note.as_str());
    // With the two: a ratio and no note.
    let m = sh_rhythm_of(2.0, 2.4, 4);
    assert!(m.sh_ratio.is_some() && m.sh_ratio_note.is_none());
    // Below the setting phase (+0.1 rad) nothing is counted.
    let low = sh_rhythm_of(2.0, 0.5, 4);
    assert_eq!(low.sh_ratio, None);
    assert!(low.sh_ratio_note.unwrap().contains("too little elevation"));
}

#[test]
fn a_pause_drops_the_cycle_it_interrupts() {
    // Four steady cycles, the second paused in its middle: three count (ratio still read),
    // and with only three steady cycles, one paused, one is too few.
    let d = arm();
    static CONTROLLED: [usize; 1] = [assiston::FLEXION];
    let run = |cycles: u32| {
        let mut m = MetricsAccumulator::build(&d, ExerciseType::ShRhythm, &CONTROLLED, &CONTROLLED);
        for k in 0..=1000 * cycles {
            let mut s = blank(1, k as f64 * DT_S);
            s.rep = (k / 1000).min(cycles);
            s.phase = match k {
                _ if k < 1000 => Phase::RampIn,
                1500..=1600 => Phase::Paused,
                _ if k <= 1000 * (cycles - 1) => Phase::Steady,
                _ => Phase::RampOut,
            };
            let theta = 1.0 + 0.5 * (k as f64 * 2.0 * core::f64::consts::PI / 1000.0).sin();
            s.position[assiston::FLEXION] = theta;
            s.position[assiston::GH_Z] = 0.01 * theta;
            m.push(&s);
        }
        m.finish()
    };
    assert!(run(6).sh_ratio.is_some());
    let three = run(4);
    assert_eq!(three.sh_ratio, None);
    assert!(three.sh_ratio_note.unwrap().contains("1 complete cycle"));
}

#[test]
fn sh_ratio_is_only_for_sh_rhythm_exercises() {
    let d = arm();
    // A GH mobilisation never has one, nor a note.
    let mut m = MetricsAccumulator::new(&d, &gh_plan(&d));
    for k in 0..1000 {
        let mut s = blank(1, k as f64 * DT_S);
        s.position[assiston::FLEXION] = 1.5;
        m.push(&s);
    }
    let r = m.finish();
    assert_eq!(r.sh_ratio, None);
    assert_eq!(r.sh_ratio_note, None);
}

/// One 2 s stroke out and back from rest, `gh_x_m = 10 mm (1 − cos πt)`, after 0.5 s at rest
/// (the tare settles), with the sensor reading the limb's resting load plus `force(t, v)` on
/// `ee_fx_n` (`t` from the stroke's start).
fn gh_work(force: impl Fn(f64, f64) -> f64) -> ExerciseMetrics {
    let d = arm();
    let mut m = MetricsAccumulator::new(&d, &gh_plan(&d));
    let w = core::f64::consts::PI;
    let rest = 500;
    for k in 0..=2000 + rest {
        let t = (k as f64 - rest as f64).max(0.0) * DT_S;
        let mut s = blank(1, k as f64 * DT_S);
        s.position[assiston::GH_X] = 0.01 * (1.0 - (w * t).cos());
        // The limb's resting weight on the sensor is no work.
        s.force[assiston::EE_FX] = 2.0;
        s.force[assiston::EE_FZ] = -30.0;
        s.force[assiston::EE_TY] = 1.5;
        s.force[assiston::EE_FX] += force(t, 0.01 * w * (w * t).sin());
        m.push(&s);
    }
    m.finish()
}

#[test]
fn active_contribution_tells_who_moved_whom() {
    let c = 200.0; // N·s/m
    // The device drives a passive limb: the limb's force on the device opposes the motion.
    let passive = gh_work(|_, v| -c * v);
    println!(
        "passive: patient {} J, device {} J",
        passive.patient_work_j, passive.device_work_j
    );
    assert_abs_diff_eq!(passive.active_contribution.unwrap(), 0.0, epsilon = 1e-9);
    // ∫ c v² dt over one period, v = A ω sin ωt, A = 10 mm, ω = π: c A² ω² T / 2.
    let expected_j = c * 0.01f64.powi(2) * core::f64::consts::PI.powi(2);
    assert_abs_diff_eq!(
        passive.device_work_j,
        expected_j,
        epsilon = 1e-3 * expected_j
    );
    // The limb pushes a resisting device.
    let active = gh_work(|_, v| c * v);
    assert_abs_diff_eq!(active.active_contribution.unwrap(), 1.0, epsilon = 1e-9);
    assert_abs_diff_eq!(
        active.patient_work_j,
        expected_j,
        epsilon = 1e-3 * expected_j
    );
    // The limb drives the stroke out and the device brings it back against the same force:
    // within one period of a closed path that is what a spring does (stores, gives back), so
    // neither is credited with work — energy given back is not the patient's.
    let returned = gh_work(|t, v| if t < 1.0 { c * v } else { -c * v });
    assert!(
        returned.patient_work_j < 1e-9,
        "{}",
        returned.patient_work_j
    );
    // Driving a third more than it takes back: the surplus is the patient's.
    let surplus = gh_work(|t, v| if t < 1.0 { 1.5 * c * v } else { -c * v });
    let expected_surplus_j = 0.25 * expected_j;
    assert_abs_diff_eq!(
        surplus.patient_work_j,
        expected_surplus_j,
        epsilon = 2e-3 * expected_j
    );
    assert_abs_diff_eq!(surplus.active_contribution.unwrap(), 1.0, epsilon = 1e-6);
    // No movement, no share.
    let d = arm();
    let mut still = MetricsAccumulator::new(&d, &gh_plan(&d));
    for k in 0..100 {
        let mut s = blank(1, k as f64 * DT_S);
        s.force[assiston::EE_FX] = 10.0 * k as f64;
        still.push(&s);
    }
    assert_eq!(still.finish().active_contribution, None);
}

#[test]
fn energy_a_passive_limb_gives_back_is_not_the_patients_work() {
    // A stiff, damped limb moved out 20 mm and back: its spring returns what it took.
    let (k, c) = (2_000.0, 200.0); // N/m, N·s/m
    let spring = |t: f64, v: f64| {
        let x = 0.01 * (1.0 - (core::f64::consts::PI * t).cos());
        -k * x - c * v
    };
    let m = gh_work(spring);
    assert_abs_diff_eq!(m.active_contribution.unwrap(), 0.0, epsilon = 1e-9);
    // The device's net work is what the damper dissipated.
    let dissipated_j = c * 0.01f64.powi(2) * core::f64::consts::PI.powi(2);
    assert_abs_diff_eq!(m.device_work_j, dissipated_j, epsilon = 2e-3 * dissipated_j);
    // Without the spring's return the patient would have been credited ½ k (20 mm)² = 0.4 J.
    assert!(m.patient_work_j < 1e-9, "{}", m.patient_work_j);
}

#[test]
fn active_contribution_uses_the_commanded_effort_without_a_sensor() {
    // The 5-DoF device has no interface sensor: the limb's torque on the device is −effort.
    let d = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
    static CONTROLLED: [usize; 1] = [oc5::ELBOW];
    let run = |sign: f64| {
        let mut m = MetricsAccumulator::build(
            &d,
            ExerciseType::ElbowFlexionExtension,
            &CONTROLLED,
            &CONTROLLED,
        );
        for k in 0..=2000 {
            let t = k as f64 * DT_S;
            let w = core::f64::consts::PI;
            let mut s = blank(1, t);
            s.position[oc5::ELBOW] = 1.5 + 0.3 * (w * t).sin();
            s.effort[oc5::ELBOW] = sign * 5.0 * 0.3 * w * (w * t).cos();
            m.push(&s);
        }
        m.finish()
    };
    // The device's torque along the motion: it moves the limb.
    let driving = run(1.0);
    assert_abs_diff_eq!(driving.active_contribution.unwrap(), 0.0, epsilon = 1e-9);
    assert!(driving.device_work_j > 0.1);
    // The device's torque against the motion: the limb moves the device.
    assert_abs_diff_eq!(run(-1.0).active_contribution.unwrap(), 1.0, epsilon = 1e-9);
    // No GH DoFs on this device.
    assert_eq!(driving.gh_translation_range_m, None);
    assert!(driving.peak_interaction_force_n.is_none());
}

#[test]
fn gh_translation_range_is_the_synthetic_range() {
    // Two turns of a 15 mm circle off home, with ±1 µm encoder jitter at 1 kHz that must not
    // lengthen the path (sample to sample it would add 4000 × 2.8 µm = 11 mm, 6 %).
    let d = arm();
    let mut m = MetricsAccumulator::new(&d, &gh_plan(&d));
    let (r, w) = (0.015, core::f64::consts::PI);
    for k in 0..=4000 {
        let t = k as f64 * DT_S;
        let jitter = if k % 2 == 0 { 1e-6 } else { -1e-6 };
        let mut s = blank(1, t);
        s.position[assiston::GH_X] = 0.003 + r * (w * t).cos() + jitter;
        s.position[assiston::GH_Z] = -0.002 + r * (w * t).sin() - jitter;
        m.push(&s);
    }
    let g = m.finish().gh_translation_range_m.unwrap();
    println!("GH range x {} z {} path {}", g.x, g.z, g.path);
    assert_abs_diff_eq!(g.x, 2.0 * r + 2e-6, epsilon = 1e-6);
    assert_abs_diff_eq!(g.z, 2.0 * r + 2e-6, epsilon = 1e-5);
    // The first 10 ms bin's mean sits half a bin into the path: 0.1 % short.
    let turns = 2.0 * 2.0 * core::f64::consts::PI * r;
    assert_abs_diff_eq!(g.path, turns, epsilon = 2e-3 * turns);
}

#[test]
fn safety_events_count_the_pushes() {
    let d = arm();
    let mut m = MetricsAccumulator::new(&d, &gh_plan(&d));
    m.push(&blank(1, 0.0));
    m.push_event(SafetyKind::ForceLimit);
    m.push_event(SafetyKind::ForceLimit);
    m.push_event(SafetyKind::ProtectiveStop);
    let r = m.finish();
    assert_eq!(r.safety_events, 3);
    assert_eq!(r.safety_event_kinds.len(), 2);
    assert_eq!(r.safety_event_kinds["force_limit"], 2);
    assert_eq!(r.safety_event_kinds["protective_stop"], 1);
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["safety_event_kinds"]["force_limit"], 2);
}

#[test]
fn assistance_mean_and_final_value() {
    let d = arm();
    let mut m = MetricsAccumulator::new(&d, &gh_plan(&d));
    for (k, a) in [f64::NAN, 1.0, 0.8, 0.6, f64::NAN].into_iter().enumerate() {
        let mut s = blank(1, k as f64 * DT_S);
        s.assistance = a;
        m.push(&s);
    }
    let r = m.finish();
    assert_abs_diff_eq!(r.mean_assistance.unwrap(), 0.8, epsilon = 1e-12);
    assert_abs_diff_eq!(r.final_assistance.unwrap(), 0.6, epsilon = 1e-12);
}
