use super::ParamValue::{Number as N, Text as T};
use super::*;
use crate::device::{DeviceDescription, DeviceModel};
use crate::sample::Phase;
use approx::assert_abs_diff_eq;
use proptest::prelude::*;

fn arm() -> DeviceDescription {
    DeviceDescription::for_model(DeviceModel::AssistOnArm)
}

fn gh(params: &[(&str, ParamValue<'_>)]) -> Result<ExercisePlan, Vec<FieldError>> {
    plan_exercise(
        &arm(),
        ExerciseType::GhMobilisation,
        Mode::Passive,
        &ParamList(params),
    )
}

fn fields(errors: &[FieldError]) -> Vec<&str> {
    errors.iter().map(|e| e.field.as_str()).collect()
}

fn gh_plan(plan: &ExercisePlan) -> GhMobilisationPlan {
    match plan.detail() {
        PlanDetail::GhMobilisation(p, _) => *p,
        other => panic!("not a GH plan: {other:?}"),
    }
}

#[test]
fn names_round_trip() {
    for t in ExerciseType::ALL {
        assert_eq!(ExerciseType::parse(t.as_str()), Some(t));
    }
    for m in Mode::ALL {
        assert_eq!(Mode::parse(m.as_str()), Some(m));
    }
    for p in GhPattern::ALL {
        assert_eq!(GhPattern::parse(p.as_str()), Some(p));
    }
    assert_eq!(Mode::parse("Passive"), None);
}

#[test]
fn a_valid_circle_is_accepted() {
    let plan = gh(&[
        ("pattern", T("circle")),
        ("amplitude_m", N(0.02)),
        ("frequency_hz", N(0.5)),
        ("repetitions", N(5.0)),
    ])
    .unwrap();
    assert_eq!(plan.exercise_type(), ExerciseType::GhMobilisation);
    assert_eq!(plan.mode(), Mode::Passive);
    assert_abs_diff_eq!(plan.expected_duration_s(), 10.0, epsilon = 1e-12);
    assert_eq!(plan.expected_repetitions(), 5);
    assert_abs_diff_eq!(gh_plan(&plan).stiffness_n_per_m, 20_000.0, epsilon = 1e-12);
    assert!(plan.recorded_dofs().contains(&assiston::GH_X));
}

#[test]
fn amplitude_beyond_human_range_names_the_field() {
    let errors = gh(&[
        ("pattern", T("elevation")),
        ("amplitude_m", N(0.035)),
        ("frequency_hz", N(0.2)),
        ("repetitions", N(3.0)),
    ])
    .unwrap_err();
    assert_eq!(fields(&errors), ["params.amplitude_m"]);
    assert!(
        errors[0].message.contains("35.0 mm"),
        "{}",
        errors[0].message
    );
    assert!(
        errors[0].message.contains("30.0 mm"),
        "{}",
        errors[0].message
    );
    // 30 mm is allowed for elevation but not for protraction (25 mm).
    assert!(
        gh(&[
            ("pattern", T("elevation")),
            ("amplitude_m", N(0.030)),
            ("frequency_hz", N(0.2)),
            ("repetitions", N(3.0))
        ])
        .is_ok()
    );
    let errors = gh(&[
        ("pattern", T("protraction")),
        ("amplitude_m", N(0.030)),
        ("frequency_hz", N(0.2)),
        ("repetitions", N(3.0)),
    ])
    .unwrap_err();
    assert_eq!(fields(&errors), ["params.amplitude_m"]);
    let errors = gh(&[
        ("pattern", T("circle")),
        ("amplitude_m", N(0.026)),
        ("frequency_hz", N(0.2)),
        ("repetitions", N(3.0)),
    ])
    .unwrap_err();
    assert_eq!(fields(&errors), ["params.amplitude_m"]);
}

#[test]
fn missing_pattern_names_params_pattern() {
    let errors = gh(&[
        ("amplitude_m", N(0.02)),
        ("frequency_hz", N(0.5)),
        ("repetitions", N(3.0)),
    ])
    .unwrap_err();
    assert_eq!(fields(&errors), ["params.pattern"]);
}

#[test]
fn both_repetitions_and_duration_is_an_error() {
    let errors = gh(&[
        ("pattern", T("circle")),
        ("amplitude_m", N(0.02)),
        ("frequency_hz", N(0.5)),
        ("repetitions", N(3.0)),
        ("duration_s", N(10.0)),
    ])
    .unwrap_err();
    assert_eq!(fields(&errors), ["params.duration_s"]);
    let errors = gh(&[
        ("pattern", T("circle")),
        ("amplitude_m", N(0.02)),
        ("frequency_hz", N(0.5)),
    ])
    .unwrap_err();
    assert_eq!(fields(&errors), ["params.repetitions"]);
}

#[test]
fn every_error_is_collected() {
    let errors = gh(&[
        ("pattern", T("zigzag")),
        ("amplitude_m", N(-1.0)),
        ("frequency_hz", N(3.0)),
        ("repetitions", N(2.5)),
        ("stiffness_n_per_m", N(1e6)),
    ])
    .unwrap_err();
    assert_eq!(
        fields(&errors),
        [
            "params.pattern",
            "params.amplitude_m",
            "params.frequency_hz",
            "params.repetitions",
            "params.stiffness_n_per_m"
        ]
    );
    for e in &errors {
        assert!(!e.message.is_empty());
    }
}

#[test]
fn wrong_types_and_speed_cap() {
    let errors = gh(&[
        ("pattern", N(1.0)),
        ("amplitude_m", T("big")),
        ("frequency_hz", N(0.5)),
        ("repetitions", N(3.0)),
    ])
    .unwrap_err();
    assert_eq!(fields(&errors), ["params.pattern", "params.amplitude_m"]);
    // 2π · 1.0 Hz · 25 mm = 157 mm/s > 100 mm/s.
    let errors = gh(&[
        ("pattern", T("protraction")),
        ("amplitude_m", N(0.025)),
        ("frequency_hz", N(1.0)),
        ("repetitions", N(3.0)),
    ])
    .unwrap_err();
    assert_eq!(fields(&errors), ["params.frequency_hz"]);
    assert!(
        errors[0].message.contains("157.1 mm/s"),
        "{}",
        errors[0].message
    );
}

#[test]
fn duration_bounds() {
    let base = [
        ("pattern", T("circle")),
        ("amplitude_m", N(0.02)),
        ("frequency_hz", N(0.5)),
    ];
    let with = |d: f64| {
        let mut v = base.to_vec();
        v.push(("duration_s", N(d)));
        gh(&v)
    };
    assert!(with(10.0).is_ok());
    assert_eq!(fields(&with(1.0).unwrap_err()), ["params.duration_s"]);
    assert_eq!(fields(&with(4000.0).unwrap_err()), ["params.duration_s"]);
    assert_eq!(with(9.5).unwrap().expected_repetitions(), 4);
}

#[test]
fn gh_types_are_refused_on_the_5dof_device_and_pronation_needs_active_on_assiston() {
    let p = ParamList(&[]);
    let oc5 = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
    for ty in [
        ExerciseType::GhMobilisation,
        ExerciseType::ScapularStabilisation,
        ExerciseType::ShRhythm,
    ] {
        let e = plan_exercise(&oc5, ty, Mode::Passive, &p).unwrap_err();
        assert_eq!(fields(&e), ["type"]);
        assert!(
            e[0].message.contains("overconstrained_5dof"),
            "{}",
            e[0].message
        );
    }
    let e =
        plan_exercise(&arm(), ExerciseType::PronationSupination, Mode::Passive, &p).unwrap_err();
    assert_eq!(fields(&e), ["mode"]);
    assert!(e[0].message.contains("measured"), "{}", e[0].message);
}

#[test]
fn mode_defaults_and_override() {
    let params = [
        ("pattern", T("circle")),
        ("amplitude_m", N(0.02)),
        ("frequency_hz", N(0.5)),
        ("repetitions", N(3.0)),
    ];
    let k = |mode| {
        let plan = plan_exercise(
            &arm(),
            ExerciseType::GhMobilisation,
            mode,
            &ParamList(&params),
        )
        .unwrap();
        gh_plan(&plan).stiffness_n_per_m
    };
    assert!(k(Mode::Passive) > k(Mode::ActiveAssisted));
    assert!(k(Mode::ActiveAssisted) > k(Mode::Active));
    let mut custom = params.to_vec();
    custom.push(("stiffness_n_per_m", N(1234.0)));
    assert_abs_diff_eq!(
        gh_plan(&gh(&custom).unwrap()).stiffness_n_per_m,
        1234.0,
        epsilon = 1e-12
    );
}

fn plan_of(pattern: &str, a: f64, f: f64, reps: f64) -> GhMobilisationPlan {
    gh_plan(
        &gh(&[
            ("pattern", T(pattern)),
            ("amplitude_m", N(a)),
            ("frequency_hz", N(f)),
            ("repetitions", N(reps)),
        ])
        .unwrap(),
    )
}

#[test]
fn reference_is_continuous_and_starts_and_ends_at_home() {
    for pattern in GhPattern::ALL {
        let p = plan_of(pattern.as_str(), 0.02, 0.5, 3.0);
        let total = p.total_duration_s();
        for tau in [0.0, total] {
            let r = p.reference(tau);
            for i in 0..2 {
                assert_abs_diff_eq!(r.position_m[i], 0.0, epsilon = 1e-15);
                assert_abs_diff_eq!(r.velocity_m_per_s[i], 0.0, epsilon = 1e-15);
            }
        }
        // Just inside the ends: position and velocity are small (continuity, not a step).
        let h = 1e-4;
        for tau in [h, total - h] {
            let r = p.reference(tau);
            for i in 0..2 {
                assert!(
                    r.position_m[i].abs() < 1e-9,
                    "{pattern:?} pos {}",
                    r.position_m[i]
                );
                assert!(
                    r.velocity_m_per_s[i].abs() < 1e-5,
                    "{pattern:?} vel {}",
                    r.velocity_m_per_s[i]
                );
            }
        }
        // Velocity is the derivative of position everywhere (central differences).
        let n = 3000;
        for k in 1..n {
            let tau = total * k as f64 / n as f64;
            let (rp, rm, r) = (p.reference(tau + h), p.reference(tau - h), p.reference(tau));
            for i in 0..2 {
                let fd = (rp.position_m[i] - rm.position_m[i]) / (2.0 * h);
                assert_abs_diff_eq!(r.velocity_m_per_s[i], fd, epsilon = 1e-6);
            }
        }
        // No jump of the velocity between neighbouring instants (max acceleration bounded).
        let dt = 1e-3;
        let mut prev = p.reference(0.0).velocity_m_per_s;
        let mut k = 1;
        while k as f64 * dt <= total {
            let v = p.reference(k as f64 * dt).velocity_m_per_s;
            for i in 0..2 {
                assert!(
                    (v[i] - prev[i]).abs() < 1.0 * dt,
                    "{pattern:?} acceleration above 1 m/s² at {}",
                    k as f64 * dt
                );
            }
            prev = v;
            k += 1;
        }
    }
}

#[test]
fn reps_phases_and_amplitude() {
    let p = plan_of("circle", 0.02, 0.5, 4.0);
    assert_eq!(p.reference(0.1).phase, Phase::RampIn);
    assert_eq!(p.reference(3.0).phase, Phase::Steady);
    assert_eq!(p.reference(7.5).phase, Phase::RampOut);
    assert_eq!(p.reference(0.0).rep, 0);
    assert_eq!(p.reference(1.99).rep, 0);
    assert_eq!(p.reference(2.01).rep, 1);
    assert_eq!(p.reference(7.99).rep, 3);
    assert_eq!(p.reference(8.0).rep, 4);
    assert!(p.reference(8.0).finished);
    assert!(!p.reference(7.9).finished);
    // Steady circle has radius A.
    let r = p.reference(3.3);
    assert_abs_diff_eq!(
        r.position_m[0].hypot(r.position_m[1]),
        0.02,
        epsilon = 1e-12
    );
}

fn accepted_plan() -> impl Strategy<Value = (String, f64, f64, f64, f64)> {
    (
        prop::sample::select(vec!["elevation", "protraction", "circle", "figure_eight"]),
        0.0..0.04f64,
        0.0..1.2f64,
        1.0..6.0f64,
        0.0..1.0f64,
    )
        .prop_map(|(p, a, f, reps, tau)| (p.to_string(), a, f, reps.floor(), tau))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn accepted_plans_stay_within_limits((pattern, a, f, reps, u) in accepted_plan()) {
        let d = arm();
        let Ok(plan) = gh(&[("pattern", T(&pattern)), ("amplitude_m", N(a)), ("frequency_hz", N(f)), ("repetitions", N(reps))]) else {
            return Ok(());
        };
        let p = gh_plan(&plan);
        let r = p.reference(u * p.total_duration_s());
        let x = r.position_m[0];
        let z = r.position_m[1];
        // Within amplitude.
        prop_assert!(x.abs() <= a + 1e-12 && z.abs() <= a + 1e-12);
        // Within the DoF limits (human ∩ device) and the human ranges of 000 Table 4.1.
        let (sx, sz) = (&d.dofs[assiston::GH_X], &d.dofs[assiston::GH_Z]);
        prop_assert!(sx.min - 1e-12 <= x && x <= sx.max + 1e-12);
        prop_assert!(sz.min - 1e-12 <= z && z <= sz.max + 1e-12);
        prop_assert!((-0.025 - 1e-12..=0.025 + 1e-12).contains(&x));
        prop_assert!((-0.050 - 1e-12..=0.030 + 1e-12).contains(&z));
        // Inside the workspace disc, so the inverse kinematics accepts it.
        let g = d.geometry.rrp3.unwrap();
        let pose = crate::kinematics::rrp3::TaskPose { x_m: x, z_m: z, theta_rad: 0.0 };
        prop_assert!(crate::kinematics::rrp3::inverse(&g, &pose).is_ok());
        // Steady-state speed cap (the envelope adds at most 1.875 f A on top).
        let speed = r.velocity_m_per_s[0].hypot(r.velocity_m_per_s[1]);
        prop_assert!(speed <= MAX_PEAK_SPEED_M_PER_S + 1.875 * f * a + 1e-9);
    }
}

use gh_mobilisation::MAX_PEAK_SPEED_M_PER_S;

mod joint_and_girdle_types {
    use super::*;

    fn oc5() -> DeviceDescription {
        DeviceDescription::for_model(DeviceModel::Overconstrained5Dof)
    }

    fn elbow(extra: &[(&str, ParamValue<'static>)]) -> Result<ExercisePlan, Vec<FieldError>> {
        let mut p = vec![
            ("center_rad", N(1.3)),
            ("amplitude_rad", N(0.3)),
            ("frequency_hz", N(0.25)),
            ("repetitions", N(2.0)),
        ];
        for (k, v) in extra {
            p.retain(|(key, _)| key != k);
            p.push((k, *v));
        }
        plan_exercise(
            &arm(),
            ExerciseType::ElbowFlexionExtension,
            Mode::Passive,
            &ParamList(&p),
        )
    }

    #[test]
    fn a_valid_elbow_exercise_starts_and_ends_at_home() {
        let plan = elbow(&[("repetitions", N(4.0))]).unwrap();
        let d = arm();
        let mut home = [f64::NAN; crate::sample::MAX_DOFS];
        home[..d.home.len()].copy_from_slice(d.home);
        for tau in [0.0, plan.expected_duration_s()] {
            let (mut p, mut v) = (home, [0.0; crate::sample::MAX_DOFS]);
            plan.target(tau, &home, &mut p, &mut v);
            assert_abs_diff_eq!(p[assiston::ELBOW], home[assiston::ELBOW], epsilon = 1e-12);
            assert_abs_diff_eq!(v[assiston::ELBOW], 0.0, epsilon = 1e-12);
        }
        // Mid-exercise (after the one-cycle ramp) the sine runs about the centre with the
        // prescribed amplitude: at 5 s, 2π·0.25·5 = 2.5π, sin = 1.
        let (mut p, mut v) = (home, [0.0; crate::sample::MAX_DOFS]);
        plan.target(5.0, &home, &mut p, &mut v);
        assert_abs_diff_eq!(p[assiston::ELBOW], 1.3 + 0.3, epsilon = 1e-9);
        assert_eq!(plan.primary_dofs(), [assiston::ELBOW]);
        assert_eq!(plan.expected_repetitions(), 4);
    }

    #[test]
    fn range_speed_and_mode_problems_name_their_fields() {
        let e = elbow(&[("center_rad", N(2.4))]).unwrap_err();
        assert_eq!(fields(&e), ["params.amplitude_rad"]);
        assert!(e[0].message.contains("allowed range"), "{}", e[0].message);
        let e = elbow(&[("center_rad", N(3.0))]).unwrap_err();
        assert!(fields(&e).contains(&"params.center_rad"), "{e:?}");
        let e = elbow(&[("amplitude_rad", N(0.6)), ("frequency_hz", N(1.0))]).unwrap_err();
        assert!(
            fields(&e).iter().all(|f| *f == "params.frequency_hz"),
            "{e:?}"
        );
        let e = elbow(&[("stiffness_nm_per_rad", N(500.0))]).unwrap_err();
        assert_eq!(fields(&e), ["params.stiffness_nm_per_rad"]);
        let e = elbow(&[("force_feedback_gain", N(0.5))]).unwrap_err();
        assert_eq!(fields(&e), ["params.force_feedback_gain"]);
        let p = [
            ("center_rad", N(1.9)),
            ("amplitude_rad", N(0.2)),
            ("frequency_hz", N(0.25)),
            ("repetitions", N(2.0)),
            ("max_interaction_force_n", N(20.0)),
        ];
        let e = plan_exercise(
            &oc5(),
            ExerciseType::ElbowFlexionExtension,
            Mode::Passive,
            &ParamList(&p),
        )
        .unwrap_err();
        assert_eq!(fields(&e), ["params.max_interaction_force_n"]);
    }

    #[test]
    fn mode_parameters_are_validated() {
        let aan = |extra: &[(&str, ParamValue<'static>)]| {
            let mut p = vec![
                ("center_rad", N(1.3)),
                ("amplitude_rad", N(0.3)),
                ("frequency_hz", N(0.25)),
                ("repetitions", N(2.0)),
            ];
            p.extend_from_slice(extra);
            plan_exercise(
                &arm(),
                ExerciseType::ElbowFlexionExtension,
                Mode::ActiveAssisted,
                &ParamList(&p),
            )
        };
        let plan = aan(&[]).unwrap();
        match plan.control().law {
            ModeLaw::AssistAsNeeded(a) => {
                assert_eq!((a.min_level, a.max_level, a.initial_level), (0.2, 1.0, 1.0));
            }
            other => panic!("{other:?}"),
        }
        let e = aan(&[("min_assistance", N(0.8)), ("max_assistance", N(0.5))]).unwrap_err();
        assert_eq!(fields(&e), ["params.max_assistance"]);
        let e = aan(&[("initial_assistance", N(0.1))]).unwrap_err();
        assert_eq!(fields(&e), ["params.initial_assistance"]);
        let p = [
            ("center_rad", N(1.3)),
            ("amplitude_rad", N(0.3)),
            ("frequency_hz", N(0.25)),
            ("repetitions", N(2.0)),
            ("resistance_stiffness_nm_per_rad", N(40.0)),
        ];
        let e = plan_exercise(
            &arm(),
            ExerciseType::ElbowFlexionExtension,
            Mode::Resistive,
            &ParamList(&p),
        )
        .unwrap_err();
        assert_eq!(fields(&e), ["params.resistance_stiffness_nm_per_rad"]);
    }

    #[test]
    fn sh_rhythm_and_scapular_rules() {
        let sh = |mode, form: &'static str| {
            let p = [
                ("movement", T("abduction")),
                ("form", T(form)),
                ("amplitude_rad", N(1.0)),
                ("frequency_hz", N(0.2)),
                ("repetitions", N(2.0)),
            ];
            plan_exercise(&arm(), ExerciseType::ShRhythm, mode, &ParamList(&p))
        };
        assert!(sh(Mode::Active, "guided").is_ok());
        assert!(sh(Mode::Passive, "diagnostic").is_ok());
        assert_eq!(
            fields(&sh(Mode::Active, "diagnostic").unwrap_err()),
            ["mode"]
        );
        let e = sh(Mode::Passive, "sideways").unwrap_err();
        assert_eq!(fields(&e), ["params.form"]);

        let scapular = |push: f64, k: f64| {
            let p = [
                ("target_x_m", N(0.005)),
                ("target_z_m", N(-0.005)),
                ("stiffness_n_per_m", N(k)),
                ("perturbation_n", N(push)),
                ("repetitions", N(2.0)),
            ];
            plan_exercise(
                &arm(),
                ExerciseType::ScapularStabilisation,
                Mode::Active,
                &ParamList(&p),
            )
        };
        assert!(scapular(20.0, 5000.0).is_ok());
        assert_eq!(
            fields(&scapular(20.0, 1000.0).unwrap_err()),
            ["params.perturbation_n"]
        );
        let p = [
            ("target_x_m", N(0.1)),
            ("target_z_m", N(0.0)),
            ("stiffness_n_per_m", N(5000.0)),
            ("repetitions", N(2.0)),
        ];
        let e = plan_exercise(
            &arm(),
            ExerciseType::ScapularStabilisation,
            Mode::Passive,
            &ParamList(&p),
        )
        .unwrap_err();
        assert_eq!(fields(&e), ["params.target_x_m"]);
    }

    #[test]
    fn every_available_combination_publishes_its_parameters() {
        for model in DeviceModel::ALL {
            let d = DeviceDescription::for_model(model);
            let mut available = 0;
            for ty in ExerciseType::ALL {
                for mode in Mode::ALL {
                    match parameter_specs(&d, ty, mode) {
                        Ok(specs) => {
                            available += 1;
                            assert!(specs.iter().any(|s| s.name == "repetitions"));
                            for s in &specs {
                                if let (Some(lo), Some(hi)) = (s.minimum, s.maximum) {
                                    assert!(lo <= hi, "{} {}", ty.as_str(), s.name);
                                }
                            }
                        }
                        Err(e) => assert!(e.field == "type" || e.field == "mode"),
                    }
                }
            }
            // AssistOn-Arm: 7 types × 4 modes + pronation in active; 5-DoF: 5 × 4.
            let expected = if model == DeviceModel::AssistOnArm {
                29
            } else {
                20
            };
            assert_eq!(available, expected, "{}", model.as_str());
        }
    }
}
