//! Every exercise type runs headless against a simulated patient, through the live runtime.
//! Prints the table of RMS tracking error and peak interaction force per type, mode and
//! preset (`cargo test -p exoarm-control --release --test exercises -- --nocapture`).

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::{
    ExercisePlan, ExerciseType, Mode, ParamList, ParamValue, plan_exercise,
};
use exoarm_control::metrics::ExerciseMetrics;
use exoarm_control::patient::PatientParams;
use exoarm_control::runtime::ExerciseOutcome;
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_control::simulation::{SimulationResult, run_exercise};

use ParamValue::{Number as N, Text as T};

/// A representative prescription per type (two or three repetitions).
fn params(model: DeviceModel, ty: ExerciseType) -> Vec<(&'static str, ParamValue<'static>)> {
    use ExerciseType as E;
    let joint = |center: f64, amplitude: f64| {
        vec![
            ("center_rad", N(center)),
            ("amplitude_rad", N(amplitude)),
            ("frequency_hz", N(0.25)),
            ("repetitions", N(2.0)),
        ]
    };
    match (model, ty) {
        (_, E::GhMobilisation) => vec![
            ("pattern", T("circle")),
            ("amplitude_m", N(0.015)),
            ("frequency_hz", N(0.5)),
            ("repetitions", N(3.0)),
        ],
        (_, E::ScapularStabilisation) => vec![
            ("target_x_m", N(0.005)),
            ("target_z_m", N(-0.005)),
            ("stiffness_n_per_m", N(5000.0)),
            ("perturbation_n", N(10.0)),
            ("arm_amplitude_rad", N(0.5)),
            ("frequency_hz", N(0.25)),
            ("repetitions", N(2.0)),
        ],
        (_, E::ShRhythm) => vec![
            ("movement", T("flexion")),
            ("form", T("guided")),
            ("amplitude_rad", N(1.2)),
            ("frequency_hz", N(0.2)),
            ("repetitions", N(2.0)),
        ],
        (DeviceModel::AssistOnArm, E::ShoulderFlexionExtension) => joint(0.6, 0.4),
        (DeviceModel::AssistOnArm, E::ShoulderAbductionAdduction) => joint(0.6, 0.4),
        (DeviceModel::AssistOnArm, E::InternalExternalRotation) => joint(0.0, 0.4),
        (DeviceModel::AssistOnArm, E::ElbowFlexionExtension) => joint(1.3, 0.4),
        (DeviceModel::AssistOnArm, E::PronationSupination) => joint(0.0, 0.4),
        (DeviceModel::Overconstrained5Dof, E::ShoulderFlexionExtension) => joint(0.4, 0.25),
        (DeviceModel::Overconstrained5Dof, E::ShoulderAbductionAdduction) => joint(0.2, 0.3),
        (DeviceModel::Overconstrained5Dof, E::InternalExternalRotation) => joint(0.0, 0.3),
        (DeviceModel::Overconstrained5Dof, E::ElbowFlexionExtension) => joint(1.9, 0.3),
        (DeviceModel::Overconstrained5Dof, E::PronationSupination) => joint(-0.4, 0.3),
    }
}

fn plan(d: &DeviceDescription, ty: ExerciseType, mode: Mode) -> ExercisePlan {
    let p = params(d.model, ty);
    plan_exercise(d, ty, mode, &ParamList(&p))
        .unwrap_or_else(|e| panic!("{} {}: {e:?}", ty.as_str(), mode.as_str()))
}

fn run(model: DeviceModel, ty: ExerciseType, mode: Mode, preset: &str) -> SimulationResult {
    let d = DeviceDescription::for_model(model);
    let p = plan(&d, ty, mode);
    let patient = PatientParams::preset(preset).expect("preset");
    let hardware = simulated_patient_hardware(&d, patient, 7);
    run_exercise(d, hardware, p, &mut |_| {}).expect("simulation runs")
}

/// Largest RMS error over the exercise's controlled DoFs (in their unit).
fn worst_rms(m: &ExerciseMetrics) -> (String, f64) {
    m.rms_error
        .iter()
        .map(|(k, v)| (k.clone(), *v))
        .fold((String::new(), 0.0), |a, b| if b.1 > a.1 { b } else { a })
}

fn types_for(model: DeviceModel) -> Vec<ExerciseType> {
    ExerciseType::ALL
        .into_iter()
        .filter(|t| {
            model == DeviceModel::AssistOnArm
                || !matches!(
                    t,
                    ExerciseType::GhMobilisation
                        | ExerciseType::ScapularStabilisation
                        | ExerciseType::ShRhythm
                )
        })
        .collect()
}

#[test]
fn every_type_and_mode_completes_on_both_devices_with_a_healthy_patient() {
    for model in DeviceModel::ALL {
        for ty in types_for(model) {
            for mode in Mode::ALL {
                if model == DeviceModel::AssistOnArm
                    && ty == ExerciseType::PronationSupination
                    && mode != Mode::Active
                {
                    continue;
                }
                let r = run(model, ty, mode, "healthy");
                let (dof, rms) = worst_rms(&r.metrics);
                println!(
                    "{:<20} {:<30} {:<16} rms {dof} {rms:.4}  peak {:?} events {:?}",
                    model.as_str(),
                    ty.as_str(),
                    mode.as_str(),
                    r.metrics.peak_interaction_force_n,
                    r.events.iter().map(|e| e.kind.as_str()).collect::<Vec<_>>()
                );
                assert_eq!(
                    r.outcome,
                    Some(ExerciseOutcome::Completed),
                    "{} {} {}: {:?}",
                    model.as_str(),
                    ty.as_str(),
                    mode.as_str(),
                    r.events
                );
            }
        }
    }
}

/// Runs `plan` on a patient with the given preset and returns every sample.
fn samples(
    model: DeviceModel,
    plan: ExercisePlan,
    preset: &str,
) -> (SimulationResult, Vec<exoarm_control::runtime::Sample>) {
    let d = DeviceDescription::for_model(model);
    let hardware = simulated_patient_hardware(&d, PatientParams::preset(preset).unwrap(), 7);
    let mut out = Vec::new();
    let r = run_exercise(d, hardware, plan, &mut |s| out.push(*s)).unwrap();
    (r, out)
}

fn with(
    model: DeviceModel,
    ty: ExerciseType,
    mode: Mode,
    extra: &[(&'static str, ParamValue<'static>)],
) -> ExercisePlan {
    let d = DeviceDescription::for_model(model);
    let mut p = params(model, ty);
    for (k, v) in extra {
        p.retain(|(key, _)| key != k);
        p.push((k, *v));
    }
    plan_exercise(&d, ty, mode, &ParamList(&p)).unwrap()
}

fn run_with_patient(
    model: DeviceModel,
    plan: ExercisePlan,
    patient: PatientParams,
) -> (SimulationResult, Vec<exoarm_control::runtime::Sample>) {
    let d = DeviceDescription::for_model(model);
    let hardware = simulated_patient_hardware(&d, patient, 7);
    let mut out = Vec::new();
    let r = run_exercise(d, hardware, plan, &mut |s| out.push(*s)).unwrap();
    (r, out)
}

#[test]
fn passive_exercises_on_a_healthy_patient_track_within_the_stated_rms() {
    use exoarm_control::device::{assiston, oc5};
    // GH circle, 15 mm at 0.5 Hz, 20 N/mm: under 1.5 mm on each axis.
    let (r, _) = samples(
        DeviceModel::AssistOnArm,
        plan(
            &DeviceDescription::for_model(DeviceModel::AssistOnArm),
            ExerciseType::GhMobilisation,
            Mode::Passive,
        ),
        "healthy",
    );
    for dof in ["gh_x_m", "gh_z_m"] {
        let rms = r.metrics.rms_error[dof];
        assert!(rms < 1.5e-3, "{dof}: {rms}");
    }
    // Elbow, 0.4 rad at 0.25 Hz, 85 N·m/rad: under 0.06 rad (3.4°) on AssistOn-Arm (Bowden
    // backlash), under 0.05 rad on the 5-DoF device (its motors held to their continuous
    // 20 N·m each: near home the elbow needs up to 39 N·m at a motor per N·m; issue 14).
    let cases = [
        (DeviceModel::AssistOnArm, assiston::ELBOW, 0.06),
        (DeviceModel::Overconstrained5Dof, oc5::ELBOW, 0.05),
    ];
    for (model, dof, bound) in cases {
        let d = DeviceDescription::for_model(model);
        let (r, _) = samples(
            model,
            plan(&d, ExerciseType::ElbowFlexionExtension, Mode::Passive),
            "healthy",
        );
        let rms = r.metrics.rms_error[d.dofs[dof].name];
        assert!(rms < bound, "{}: {rms}", model.as_str());
        assert!(rms > 1e-4, "a real plant never tracks perfectly: {rms}");
    }
}

#[test]
fn spasticity_raises_the_interaction_torque_of_a_passive_elevation() {
    use exoarm_control::device::assiston;
    // Fast shoulder flexion (0.4 rad at 0.5 Hz: 1.26 rad/s peak) stretches the adductors
    // while the device also lifts the arm's weight: both oppose the elevation. Measured at the
    // 3RRP force/torque sensor (theta torque), relative to its first exercise sample.
    let plan = with(
        DeviceModel::AssistOnArm,
        ExerciseType::ShoulderFlexionExtension,
        Mode::Passive,
        &[
            ("center_rad", N(0.5)),
            ("amplitude_rad", N(0.4)),
            ("frequency_hz", N(0.5)),
            ("repetitions", N(3.0)),
        ],
    );
    // The patient lets the device move the arm (no voluntary effort), so the difference is
    // the stretch reflex alone.
    let mut spastic = PatientParams::preset("spastic").unwrap();
    spastic.voluntary.effort = 0.0;
    let mut relaxed = spastic;
    relaxed.spasticity = Default::default();
    let torque = |p: PatientParams| {
        let (r, s) = run_with_patient(DeviceModel::AssistOnArm, plan, p);
        assert_eq!(
            r.outcome,
            Some(ExerciseOutcome::Completed),
            "{:?}",
            r.events
        );
        let t0 = s[0].force[assiston::EE_TY];
        // While the arm rises (the stretch of the adductors), N·m.
        let rising: Vec<f64> = s
            .windows(2)
            .filter(|w| w[1].position[assiston::FLEXION] > w[0].position[assiston::FLEXION] + 5e-4)
            .map(|w| (w[1].force[assiston::EE_TY] - t0).abs())
            .collect();
        let rms = (rising.iter().map(|e| e * e).sum::<f64>() / rising.len() as f64).sqrt();
        (rms, rising.iter().copied().fold(0.0, f64::max))
    };
    let (rms_spastic, peak_spastic) = torque(spastic);
    let (rms_relaxed, peak_relaxed) = torque(relaxed);
    println!(
        "interaction torque while rising: spastic rms {rms_spastic:.2} peak {peak_spastic:.2}, without spasticity rms {rms_relaxed:.2} peak {peak_relaxed:.2} N·m"
    );
    // Peaks are noisy (motor noise, encoder steps): the RMS carries the claim, the peak must
    // still be higher.
    assert!(
        peak_spastic > peak_relaxed + 0.3,
        "{peak_spastic} vs {peak_relaxed}"
    );
    assert!(
        rms_spastic > 1.2 * rms_relaxed,
        "{rms_spastic} vs {rms_relaxed}"
    );
}

fn final_assistance(s: &[exoarm_control::runtime::Sample]) -> f64 {
    s.iter()
        .rev()
        .map(|s| s.assistance)
        .find(|a| a.is_finite())
        .unwrap()
}

#[test]
fn assist_as_needed_withdraws_support_from_a_patient_who_tracks_and_keeps_it_for_one_who_cannot() {
    let plan = with(
        DeviceModel::AssistOnArm,
        ExerciseType::ElbowFlexionExtension,
        Mode::ActiveAssisted,
        &[("repetitions", N(8.0))],
    );
    let (_, healthy) = samples(DeviceModel::AssistOnArm, plan, "healthy");
    let (_, severe) = samples(DeviceModel::AssistOnArm, plan, "severe_hemiparesis");
    let (h, v) = (final_assistance(&healthy), final_assistance(&severe));
    println!("assistance after 8 repetitions: healthy {h:.3}, severe_hemiparesis {v:.3}");
    assert!(h < 0.9, "healthy kept {h}");
    assert!(v > h + 0.05, "severe {v} vs healthy {h}");
    // The level changes only at repetition boundaries and stays in the bounds.
    for s in &healthy {
        if s.assistance.is_finite() {
            assert!((0.2..=1.0).contains(&s.assistance), "{}", s.assistance);
        }
    }
}

mod parameter_space {
    //! No accepted prescription commands a DoF outside its range or faster than the
    //! supervisor allows (proptest over the whole parameter space, valid or not).
    use super::*;
    use exoarm_control::MAX_DOFS;
    use proptest::prelude::*;

    /// Checks the plan if it is accepted; returns whether it was.
    fn check(
        model: DeviceModel,
        ty: ExerciseType,
        mode: Mode,
        p: &[(&str, ParamValue<'_>)],
    ) -> bool {
        let d = DeviceDescription::for_model(model);
        let Ok(plan) = plan_exercise(&d, ty, mode, &ParamList(p)) else {
            return false;
        };
        let mut home = [f64::NAN; MAX_DOFS];
        home[..d.home.len()].copy_from_slice(d.home);
        let total = plan.expected_duration_s();
        let steps = 2000;
        for k in 0..=steps {
            let tau = total * k as f64 / steps as f64;
            for anchor in [false, true] {
                let (mut pos, mut vel) = (home, [0.0; MAX_DOFS]);
                if anchor {
                    plan.anchor(tau, &home, &mut pos, &mut vel);
                } else {
                    plan.target(tau, &home, &mut pos, &mut vel);
                }
                for (i, dof) in d.dofs.iter().enumerate() {
                    if d.is_derived(i) && !matches!(dof.name, "gh_x_m" | "gh_z_m" | "flexion_rad") {
                        continue;
                    }
                    if pos[i].is_nan() {
                        continue;
                    }
                    prop_assert_in(pos[i], dof.min - 1e-9, dof.max + 1e-9, dof.name, ty, tau);
                    let speed_limit = if dof.unit == "rad" {
                        d.limits.max_rotation_speed_rad_per_s
                    } else {
                        d.limits
                            .max_translation_speed_m_per_s
                            .unwrap_or(f64::INFINITY)
                    };
                    prop_assert_in(vel[i], -speed_limit, speed_limit, dof.name, ty, tau);
                }
            }
        }
        true
    }

    /// The property tests draw mostly invalid prescriptions; this grid makes sure many
    /// accepted ones are checked too.
    #[test]
    fn a_grid_of_joint_prescriptions_stays_in_range() {
        let mut accepted = 0;
        let mut total = 0;
        for model in DeviceModel::ALL {
            for ty in [
                ExerciseType::ShoulderFlexionExtension,
                ExerciseType::ShoulderAbductionAdduction,
                ExerciseType::InternalExternalRotation,
                ExerciseType::ElbowFlexionExtension,
                ExerciseType::PronationSupination,
            ] {
                for mode in Mode::ALL {
                    for c in 0..8 {
                        for a in 1..5 {
                            for f in [0.1, 0.25, 0.5] {
                                let center = -1.0 + 0.4 * c as f64;
                                let p = [
                                    ("center_rad", N(center)),
                                    ("amplitude_rad", N(0.1 * a as f64)),
                                    ("frequency_hz", N(f)),
                                    ("repetitions", N(2.0)),
                                ];
                                total += 1;
                                accepted += usize::from(check(model, ty, mode, &p));
                            }
                        }
                    }
                }
            }
        }
        println!("{accepted} of {total} grid prescriptions accepted and checked");
        assert!(accepted > total / 5, "{accepted} of {total}");
    }

    fn prop_assert_in(v: f64, lo: f64, hi: f64, name: &str, ty: ExerciseType, tau: f64) {
        assert!(
            v.is_finite() && (lo..=hi).contains(&v),
            "{} at tau {tau:.3} s: {name} = {v} outside {lo} .. {hi}",
            ty.as_str()
        );
    }

    fn mode() -> impl Strategy<Value = Mode> {
        prop::sample::select(Mode::ALL.to_vec())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]

        #[test]
        fn joint_exercises_stay_in_range(
            model in prop::sample::select(DeviceModel::ALL.to_vec()),
            ty in prop::sample::select(vec![
                ExerciseType::ShoulderFlexionExtension,
                ExerciseType::ShoulderAbductionAdduction,
                ExerciseType::InternalExternalRotation,
                ExerciseType::ElbowFlexionExtension,
                ExerciseType::PronationSupination,
            ]),
            mode in mode(),
            center in -3.5f64..3.5,
            amplitude in -0.2f64..3.0,
            frequency in 0.0f64..2.0,
            reps in 0.0f64..6.0,
        ) {
            let p = [
                ("center_rad", N(center)),
                ("amplitude_rad", N(amplitude)),
                ("frequency_hz", N(frequency)),
                ("repetitions", N(reps.round())),
            ];
            check(model, ty, mode, &p);
        }

        #[test]
        fn shoulder_girdle_exercises_stay_in_range(
            mode in mode(),
            x in -0.1f64..0.1,
            z in -0.1f64..0.1,
            k in 0.0f64..50_000.0,
            push in 0.0f64..40.0,
            arm in 0.0f64..2.0,
            amplitude in 0.0f64..3.0,
            frequency in 0.0f64..1.2,
            ratio in 0.0f64..6.0,
            abduction in any::<bool>(),
            guided in any::<bool>(),
            pattern in prop::sample::select(vec!["elevation", "protraction", "circle", "figure_eight"]),
            duration in 0.5f64..12.0,
        ) {
            let scapular = [
                ("target_x_m", N(x)),
                ("target_z_m", N(z)),
                ("stiffness_n_per_m", N(k)),
                ("perturbation_n", N(push)),
                ("arm_amplitude_rad", N(arm)),
                ("frequency_hz", N(frequency)),
                ("duration_s", N(duration)),
            ];
            check(DeviceModel::AssistOnArm, ExerciseType::ScapularStabilisation, mode, &scapular);
            let sh = [
                ("movement", T(if abduction { "abduction" } else { "flexion" })),
                ("form", T(if guided { "guided" } else { "diagnostic" })),
                ("amplitude_rad", N(amplitude)),
                ("frequency_hz", N(frequency)),
                ("ratio", N(ratio)),
                ("duration_s", N(duration)),
            ];
            check(DeviceModel::AssistOnArm, ExerciseType::ShRhythm, mode, &sh);
            let gh = [
                ("pattern", T(pattern)),
                ("amplitude_m", N(x.abs())),
                ("frequency_hz", N(frequency)),
                ("duration_s", N(duration)),
            ];
            check(DeviceModel::AssistOnArm, ExerciseType::GhMobilisation, mode, &gh);
        }
    }
}

mod protective_stop {
    //! A limit violation during an exercise ends in a controlled ramp to standstill within
    //! 200 ms — whatever the mode did to the impedance — and then the drives go limp.
    use super::*;
    use exoarm_control::device::assiston;
    use exoarm_control::patient::Patient;
    use exoarm_control::runtime::{Command, DeviceRuntime, DeviceState, Event, SafetyKind};
    use exoarm_control::sim::{AssistOnArmParams, AssistOnArmSim};
    use nalgebra::Vector3;

    /// Runs `p` on AssistOn-Arm with a patient who does not react (the test is about what
    /// the device does; a reacting patient moves the limb again after its 0.18 s reaction
    /// delay); at tick 2000 of the exercise applies `disturb`. Returns (time from the first
    /// `kind` event to standstill of the GH centre and the 3RRP rotation, s; final state).
    fn stop_after(
        p: ExercisePlan,
        kind: SafetyKind,
        disturb: impl Fn(&mut AssistOnArmSim),
    ) -> (f64, DeviceState) {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let mut patient = PatientParams::preset("healthy").unwrap();
        patient.voluntary.effort = 0.0;
        let mut device = AssistOnArmParams::default();
        device.gravity.preload_arm_mass_kg = patient.segments.arm_mass_kg();
        let sim = AssistOnArmSim::with_device_params(device, 3)
            .with_body(Box::new(Patient::new(&d, patient, 3)));
        let mut rt = DeviceRuntime::new(d, sim);
        let mut t = 0.0;
        for _ in 0..600 {
            rt.tick(t, &mut |_| {});
            t += 1e-3;
        }
        rt.command(1, Command::Start { token: 1, plan: p }, &mut |_| {});
        let mut violation_at = None;
        let mut rest_at = None;
        let mut still_since: Option<f64> = None;
        let mut previous = [f64::NAN; 3];
        for k in 0..4000 {
            if k == 2000 {
                disturb(rt.hardware_mut());
            }
            let s = rt.tick(t, &mut |e| {
                if let Event::Safety { kind: seen, .. } = e
                    && seen == kind
                {
                    violation_at.get_or_insert(t);
                }
            });
            let now = [
                s.position[assiston::GH_X],
                s.position[assiston::GH_Z],
                s.position[assiston::FLEXION],
            ];
            let speed = (now[0] - previous[0]).hypot(now[1] - previous[1]) / 1e-3;
            let turn = (now[2] - previous[2]).abs() / 1e-3;
            previous = now;
            // At rest: below 10 mm/s and 0.05 rad/s, and staying there for 20 ms.
            let still = speed < 0.01 && turn < 0.05;
            if violation_at.is_some_and(|v| t > v) && rest_at.is_none() {
                if !still {
                    still_since = None;
                } else if still_since.is_none() {
                    still_since = Some(t);
                } else if rest_at.is_none() && still_since.is_some_and(|s| t - s >= 0.02) {
                    rest_at = still_since;
                }
            }
            t += 1e-3;
        }
        let v = violation_at.unwrap_or_else(|| panic!("no {} event", kind.as_str()));
        (rest_at.expect("came to rest") - v, rt.state())
    }

    /// Shoves the GH centre at 1.5 m/s (the limit is 0.3 m/s; the limb and the impedance
    /// brake it within milliseconds) 2 s into a GH circle.
    fn shove(mode: Mode) -> (f64, DeviceState) {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        stop_after(
            plan(&d, ExerciseType::GhMobilisation, mode),
            SafetyKind::VelocityLimit,
            |sim| {
                let pose = sim.pose();
                sim.set_state(pose, Vector3::new(1.5, 0.0, 0.0)).unwrap();
            },
        )
    }

    #[test]
    fn exceeding_the_prescribed_force_limit_stops_within_200_ms() {
        // A 15 mm GH circle at 20 N/mm peaks near 19 N; the therapist allowed 12 N.
        let p = with(
            DeviceModel::AssistOnArm,
            ExerciseType::GhMobilisation,
            Mode::Passive,
            &[
                ("max_interaction_force_n", N(12.0)),
                ("repetitions", N(5.0)),
            ],
        );
        let (to_rest_s, state) = stop_after(p, SafetyKind::ForceLimit, |_| {});
        println!(
            "force limit: at rest {:.0} ms after the violation",
            1e3 * to_rest_s
        );
        assert!(to_rest_s <= 0.2, "{to_rest_s} s");
        // Category 2: held with power on until the therapist decides.
        assert_eq!(state, DeviceState::Stopping);
    }

    #[test]
    fn a_shove_is_stopped_within_200_ms_in_passive_and_transparent_modes() {
        for mode in [Mode::Passive, Mode::Active, Mode::Resistive] {
            let (to_rest_s, state) = shove(mode);
            println!(
                "{}: at rest {:.0} ms after the violation",
                mode.as_str(),
                1e3 * to_rest_s
            );
            assert!(to_rest_s <= 0.2, "{}: {to_rest_s} s", mode.as_str());
            // Category 2: held with power on until the therapist decides.
            assert_eq!(state, DeviceState::Stopping, "{}", mode.as_str());
        }
    }
}

/// The closing table: RMS error and peak interaction force (3RRP sensor) and peak device
/// torque on the moved DoF, per type, passive mode, healthy and severe hemiparesis.
#[test]
fn passive_table_for_healthy_and_severe_hemiparesis() {
    println!(
        "| device | type | preset | RMS error per controlled DoF | peak interaction force N | peak device effort on the moved DoF (N·m; N for gh_mobilisation) |"
    );
    println!("| --- | --- | --- | --- | --- | --- |");
    for model in DeviceModel::ALL {
        for ty in types_for(model) {
            let mode =
                if model == DeviceModel::AssistOnArm && ty == ExerciseType::PronationSupination {
                    Mode::Active
                } else {
                    Mode::Passive
                };
            for preset in ["healthy", "severe_hemiparesis"] {
                if model == DeviceModel::Overconstrained5Dof && preset == "severe_hemiparesis" {
                    // The 5-DoF device's home is 120° of anatomical shoulder flexion; a severe
                    // arm's weight and contracture need more than the assumed 20 N·m
                    // continuous there, so it sags out of the start tolerance (see
                    // a_severe_arm_sags_out_of_the_5dof_home below).
                    continue;
                }
                let d = DeviceDescription::for_model(model);
                let p = plan(&d, ty, mode);
                let primary = p.primary_dofs()[0];
                let (r, s) = samples(model, p, preset);
                assert_eq!(
                    r.outcome,
                    Some(ExerciseOutcome::Completed),
                    "{} {} {preset}: {:?}",
                    model.as_str(),
                    ty.as_str(),
                    r.events
                );
                let rms: Vec<String> = r
                    .metrics
                    .rms_error
                    .iter()
                    .map(|(dof, v)| {
                        if dof.ends_with("_m") {
                            format!("{dof} {:.2} mm", v * 1e3)
                        } else {
                            format!("{dof} {:.2}°", v.to_degrees())
                        }
                    })
                    .collect();
                let peak_torque = s
                    .iter()
                    .map(|s| s.effort[primary].abs())
                    .fold(0.0, f64::max);
                println!(
                    "| {} | {}{} | {preset} | {} | {} | {peak_torque:.1} |",
                    model.as_str(),
                    ty.as_str(),
                    if mode == Mode::Active {
                        " (active)"
                    } else {
                        ""
                    },
                    rms.join(", "),
                    r.metrics
                        .peak_interaction_force_n
                        .map_or("—".to_string(), |f| format!("{f:.1}")),
                );
            }
        }
    }
}

/// The limitation the table skips, pinned so it is noticed when it changes.
#[test]
fn a_severe_arm_sags_out_of_the_5dof_home() {
    let d = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
    let p = plan(&d, ExerciseType::ElbowFlexionExtension, Mode::Passive);
    let hw =
        simulated_patient_hardware(&d, PatientParams::preset("severe_hemiparesis").unwrap(), 7);
    let r = run_exercise(d, hw, p, &mut |_| {});
    assert!(
        matches!(&r, Err(e) if e.to_string().contains("not at its home pose")),
        "{r:?}"
    );
}

#[test]
fn closed_loop_impedance_tracks_the_shoulder_better_than_open_loop() {
    // 000 Ch. 5, Fig. 5.7: theta sine with a volunteer, 50 N·m/rad, translations compliant;
    // the thesis measured 4.63° open loop and 2.39° with an inner force gain of 0.5.
    let run_with_gain = |gain: f64| {
        let p = with(
            DeviceModel::AssistOnArm,
            ExerciseType::ShoulderFlexionExtension,
            Mode::Passive,
            &[
                ("center_rad", N(0.8)),
                ("amplitude_rad", N(0.8)),
                ("frequency_hz", N(0.25)),
                ("repetitions", N(3.0)),
                ("force_feedback_gain", N(gain)),
            ],
        );
        let (r, _) = samples(DeviceModel::AssistOnArm, p, "healthy");
        assert_eq!(
            r.outcome,
            Some(ExerciseOutcome::Completed),
            "{:?}",
            r.events
        );
        r.metrics.rms_error["flexion_rad"].to_degrees()
    };
    let open = run_with_gain(0.0);
    let closed = run_with_gain(0.5);
    println!(
        "shoulder flexion RMS: open loop {open:.2}°, closed loop (K_f 0.5) {closed:.2}° (thesis 4.63° / 2.39°)"
    );
    // The inner loop cancels what lies between the motors and the limb (friction, the
    // mechanism's inertia), not the compliance of the impedance itself, so the gain is
    // modest until the twin is calibrated to Table 4.7's full-assembly inertia (issue 5).
    assert!(closed < 0.97 * open, "closed {closed}° vs open {open}°");
}
