//! The dynamic characterization experiments on the calibrated twin (000 Tables 4.5–4.8,
//! Ch. 5): each runs with the thesis's set-up and lands within ±20 % of the thesis (or inside
//! its documented exception), our controllers halve the thesis's tracking errors within the
//! actuator limits, reruns with other parameters move the figures the physical way, bad
//! parameters are refused by name.
//!
//! Print the tables: `cargo test -p exoarm-control --test characterization_dynamics --
//! --nocapture`.

use exoarm_control::MAX_DOFS;
use exoarm_control::characterization::rig::{self, ForceBody, Rig, RigCommand};
use exoarm_control::characterization::{
    self, ExperimentError, ExperimentParams, ExperimentResult, Row,
};
use exoarm_control::device::assiston;
use exoarm_control::sim::AssistOnArmSim;
use nalgebra::Vector3;

fn params(json: &str) -> ExperimentParams {
    serde_json::from_str(json).expect("valid JSON object")
}

fn run(name: &str, json: &str) -> ExperimentResult {
    let r = characterization::run(name, &params(json)).unwrap_or_else(|e| panic!("{name}: {e}"));
    println!("== {name} {json}");
    for row in &r.rows {
        println!(
            "{:70} {:>6} thesis {:>8} twin {:9.4} ratio {:>6} improved {}",
            row.name,
            row.unit,
            row.thesis.map_or("-".to_string(), |t| format!("{t}")),
            row.twin,
            row.ratio.map_or("-".to_string(), |t| format!("{t:.3}")),
            row.improved.map_or("-".to_string(), |t| format!("{t:.4}")),
        );
    }
    r
}

fn row<'a>(r: &'a ExperimentResult, name: &str) -> &'a Row {
    r.rows
        .iter()
        .find(|row| row.name == name)
        .unwrap_or_else(|| panic!("no row {name:?} in {}", r.experiment))
}

/// The twin's figure is within `tolerance` (relative) of the thesis's.
fn assert_matches(r: &Row, tolerance: f64) {
    let thesis = r
        .thesis
        .unwrap_or_else(|| panic!("{}: no thesis value", r.name));
    let ratio = r.ratio.expect("ratio");
    assert!(
        (ratio - 1.0).abs() <= tolerance,
        "{}: twin {} vs thesis {thesis} (ratio {ratio:.3}, tolerance ±{tolerance})",
        r.name,
        r.twin
    );
    assert!((ratio - r.twin / thesis).abs() < 1e-12);
}

/// Our controller's figure is at most half the thesis's.
fn assert_halved(r: &Row) {
    let thesis = r.thesis.expect("thesis value");
    let improved = r
        .improved
        .unwrap_or_else(|| panic!("{}: no improved value", r.name));
    assert!(
        improved <= 0.5 * thesis,
        "{}: improved {improved} vs thesis {thesis}",
        r.name
    );
}

/// No torque above the continuous limits (by construction) and none had to be limited.
fn assert_within_limits(r: &ExperimentResult) {
    for row in r
        .rows
        .iter()
        .filter(|row| row.name.ends_with("/ continuous limit"))
    {
        assert!(row.twin <= 1.0 + 1e-12, "{}: {}", row.name, row.twin);
        if let Some(i) = row.improved {
            assert!(i <= 1.0 + 1e-12, "{}: {i}", row.name);
        }
    }
    for row in r
        .rows
        .iter()
        .filter(|row| row.name.ends_with("ticks at a torque limit"))
    {
        assert_eq!(row.twin, 0.0, "{}", row.name);
        assert_eq!(row.improved.unwrap_or(0.0), 0.0, "{}", row.name);
    }
}

fn param_error(name: &str, json: &str, key: &str) {
    match characterization::run(name, &params(json)) {
        Err(ExperimentError::Param(k, message)) => {
            assert_eq!(k, key, "{name} {json}: {message}");
            assert!(!message.is_empty());
        }
        Err(other) => panic!("{name} {json}: expected a Param error on {key}, got {other:?}"),
        Ok(_) => panic!("{name} {json}: expected a Param error on {key}, it ran"),
    }
}

#[test]
fn backdrivability_reproduces_table_4_8() {
    let r = run("backdrivability", "{}");
    for name in [
        "abduction joint backdrive torque",
        "3RRP horizontal backdrive force",
        "3RRP vertical backdrive force",
        "3RRP rotation backdrive torque",
        "internal/external rotation backdrive torque",
        "elbow backdrive torque",
    ] {
        // Achieved: within 9 % on every row (vertical +8.5 %, the 3RRP's symmetry).
        assert_matches(row(&r, name), 0.10);
    }
    // The residual loads make the two directions differ: lifting the end effector needs its
    // 0.7 kg weight on top of the friction, lowering it that much less.
    let up = row(&r, "3RRP vertical backdrive force, positive direction").twin;
    let down = row(&r, "3RRP vertical backdrive force, negative direction").twin;
    assert!(up - down > 2.0 * 0.7 * 9.81 * 0.8, "up {up} down {down}");
    // The elbow: the forearm module's weight (≈ 1 N·m at 90°) helps one way.
    let flex = row(&r, "elbow backdrive torque, positive direction").twin;
    let extend = row(&r, "elbow backdrive torque, negative direction").twin;
    assert!(flex - extend > 1.5, "flex {flex} extend {extend}");
    assert_eq!(r.data.plots.len(), 6);
}

#[test]
fn backdrivability_follows_the_protocol() {
    // Lifting only: friction + weight.
    let up = run("backdrivability", r#"{"direction": "positive"}"#);
    let vertical = row(&up, "3RRP vertical backdrive force").twin;
    assert!(vertical > 1.5 * 10.02, "lifting: {vertical}");
    // Unguided, a push along x lets the mechanism rotate and slide the cheapest way: less
    // than half the force of a motion along x alone.
    let free = run("backdrivability", r#"{"guided": false}"#);
    let x = row(&free, "3RRP horizontal backdrive force").twin;
    assert!(x < 0.6 * 10.67, "unguided: {x}");
    // Joint rows do not depend on the 3RRP guide.
    assert!((row(&free, "abduction joint backdrive torque").twin - 5.58).abs() < 0.3);
}

#[test]
fn stiffness_rendering_fits_the_commanded_stiffness_and_identifies_the_inertias() {
    let r = run("stiffness_rendering", "{}");
    let fitted = row(&r, "fitted stiffness");
    // Achieved 5.34 N/mm (friction holds the light loads: the slope comes out above 5).
    assert_matches(fitted, 0.10);
    assert!(fitted.twin > 5.0);
    for (axis, unit) in [("x", "kg"), ("z", "kg"), ("theta", "kg·m²")] {
        for config in ["3RRP alone (Table 4.7)", "all modules (§4.3)"] {
            let inertia = row(&r, &format!("task inertia {axis}, {config}"));
            assert_eq!(inertia.unit, unit);
            // Achieved within 6 %.
            assert_matches(inertia, 0.10);
        }
    }
    assert_within_limits(&r);
    let plot = &r.data.plots[0];
    assert_eq!(plot.series.len(), 3);
    assert_eq!(plot.series[0].x.len(), 6);
}

#[test]
fn stiffness_rendering_at_2000_n_per_m_fits_about_2_n_per_mm() {
    let r = run(
        "stiffness_rendering",
        r#"{"stiffness_n_per_m": 2000, "identify_inertia": false}"#,
    );
    let fitted = row(&r, "fitted stiffness");
    assert!(
        fitted.thesis.is_none(),
        "no thesis figure for another set-up"
    );
    assert!((fitted.twin - 2.0).abs() < 0.3, "{}", fitted.twin);
    // Softer: the 5 kg load sinks further than under 5 N/mm.
    let deep = row(&r, "deflection under 5 kg").twin;
    assert!(deep > 15.0, "{deep} mm");
    assert_eq!(r.data.params["stiffness_n_per_m"], 2000.0);
}

#[test]
fn task_circle_thesis_controller_errs_less_than_the_thesis_and_ours_halves_it() {
    let r = run("task_circle", "{}");
    let rms = row(&r, "RMS tracking error");
    // Documented exception (module docs of `task_circle`): at 33 N/mm, 2.1 mm needs ~70 N of
    // disturbance; Table 4.8's friction and §4.3's inertia give ~16 N. Achieved 0.39 mm.
    let ratio = rms.ratio.unwrap();
    assert!((0.1..0.3).contains(&ratio), "ratio {ratio}");
    // The damper on the measured velocity brackets the thesis from above.
    let to_ground = row(
        &r,
        "RMS tracking error, damper on the measured velocity (alternative reading)",
    );
    // (5.3 mm with the runtime's ζ = 0.8 on the assembled device's nominal inertia.)
    assert!(
        to_ground.twin > 2.1 && to_ground.twin < 8.0,
        "{}",
        to_ground.twin
    );
    assert_halved(rms);
    // Achieved 0.06 mm.
    assert!(rms.improved.unwrap() < 0.15);
    assert_eq!(
        row(&r, "3RRP workspace radius (circle must fit)").twin,
        120.0
    );
    assert_within_limits(&r);
    assert_eq!(r.data.plots[0].kind, "xy");
    assert_eq!(r.data.plots[0].series.len(), 3);
}

#[test]
fn task_circle_softer_impedance_tracks_worse() {
    let soft = run(
        "task_circle",
        r#"{"stiffness_n_per_m": 10000, "improved": false}"#,
    );
    let stiff = run("task_circle", r#"{"improved": false}"#);
    let (s, k) = (
        row(&soft, "RMS tracking error"),
        row(&stiff, "RMS tracking error"),
    );
    assert!(s.thesis.is_none());
    assert!(s.improved.is_none());
    // Friction over a third of the stiffness: about three times the error.
    assert!(s.twin > 2.0 * k.twin, "soft {} stiff {}", s.twin, k.twin);
    // A smaller circle at the same speed scale errs less (inertia) but not below friction.
    let small = run("task_circle", r#"{"radius_m": 0.02, "improved": false}"#);
    assert!(row(&small, "RMS tracking error").twin <= k.twin * 1.05);
}

#[test]
fn joint_sines_reproduce_ch5_and_ours_halve_them() {
    let r = run("joint_sines", "{}");
    for name in [
        "abduction RMS tracking error",
        "internal/external rotation RMS tracking error",
        "elbow RMS tracking error",
    ] {
        let rms = row(&r, name);
        // Achieved: abduction −3 %, internal/external +1 %, elbow +17 % (motor encoder).
        assert_matches(rms, 0.20);
        assert_halved(rms);
    }
    // Behind the backlash the elbow errs more; backlash compensation fixes the joint side.
    let joint = row(
        &r,
        "elbow RMS error at the joint side (behind the backlash)",
    );
    assert!(joint.twin > row(&r, "elbow RMS tracking error").twin);
    assert!(joint.improved.unwrap() < 0.25 * joint.twin);
    assert_within_limits(&r);
    assert_eq!(r.data.plots.len(), 3);
    assert_eq!(r.data.params["amplitude_convention"], "zero-to-peak");
}

#[test]
fn joint_sines_follow_the_physics() {
    // Internal/external rotation is inertia-dominated: half the amplitude, about half the
    // error; half the stiffness, about twice.
    let base = run(
        "joint_sines",
        r#"{"joints": "ie_rotation", "improved": false}"#,
    );
    let half = run(
        "joint_sines",
        r#"{"joints": "ie_rotation", "improved": false, "ie_rotation_amplitude_rad": 0.785}"#,
    );
    let soft = run(
        "joint_sines",
        r#"{"joints": "ie_rotation", "improved": false, "ie_rotation_stiffness_nm_per_rad": 50}"#,
    );
    let name = "internal/external rotation RMS tracking error";
    let (b, h, s) = (row(&base, name), row(&half, name), row(&soft, name));
    assert_eq!(base.rows.len(), 3, "one joint only");
    assert!(h.thesis.is_none() && s.thesis.is_none());
    assert!(
        h.twin < 0.65 * b.twin,
        "half amplitude {} vs {}",
        h.twin,
        b.twin
    );
    assert!(
        s.twin > 1.6 * b.twin,
        "half stiffness {} vs {}",
        s.twin,
        b.twin
    );
    // The abduction's stick–slip error is friction over stiffness: stiffer, smaller.
    let stiff = run(
        "joint_sines",
        r#"{"joints": "abduction", "improved": false, "abduction_stiffness_nm_per_rad": 100, "cycles": 1}"#,
    );
    let a = row(&stiff, "abduction RMS tracking error").twin;
    assert!(a < 0.7 * 5.18, "{a}");
}

#[test]
fn sh_flexion_open_and_closed_loop_and_the_gh_loop() {
    let r = run("sh_flexion", "{}");
    let open = row(&r, "open-loop impedance RMS error");
    let closed = row(&r, "closed-loop impedance RMS error");
    // Documented exceptions (module docs of `sh_flexion`): open loop achieved +29 % (friction,
    // inertia and the springs' residual of the calibrated device with a relaxed arm); closed
    // loop the stated gain of 0.5 cannot shrink any error by the thesis's 1.94.
    assert_matches(open, 0.35);
    let closed_ratio = closed.ratio.unwrap();
    assert!(
        (1.5..2.6).contains(&closed_ratio),
        "closed ratio {closed_ratio}"
    );
    // The force loop helps, if less than in the thesis.
    assert!(closed.twin < open.twin);
    // Ours halves both thesis figures (achieved ≈ 0.6°).
    assert_halved(open);
    assert_halved(closed);
    assert_within_limits(&r);
    // Fig. 5.8: the GH centre moves by millimetres and traces different paths up and down.
    let gh = &r.data.plots[1];
    assert_eq!(gh.kind, "xy");
    assert_eq!(gh.series.len(), 2);
    for s in &gh.series {
        assert!(s.x.len() > 100, "{}", s.name);
    }
    let range_x = row(
        &r,
        "GH centre horizontal range during the movement (open loop)",
    )
    .twin;
    let range_z = row(
        &r,
        "GH centre vertical range during the movement (open loop)",
    )
    .twin;
    assert!(range_x > 3.0 && range_z > 3.0, "{range_x} {range_z}");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (up, down) = (&gh.series[0], &gh.series[1]);
    let gap = (mean(&up.x) - mean(&down.x)).hypot(mean(&up.y) - mean(&down.y));
    assert!(gap > 0.2, "flexion and extension paths coincide: {gap} mm");
}

#[test]
fn sh_flexion_stiffer_rotation_tracks_better() {
    let r = run(
        "sh_flexion",
        r#"{"rotation_stiffness_nm_per_rad": 150, "improved": false, "cycles": 2}"#,
    );
    let open = row(&r, "open-loop impedance RMS error");
    assert!(open.thesis.is_none());
    assert!(open.twin < 0.5 * 5.96, "{}", open.twin);
}

#[test]
fn bad_parameters_are_refused_by_name() {
    param_error(
        "backdrivability",
        r#"{"ramp_rate_n_per_s": -1}"#,
        "ramp_rate_n_per_s",
    );
    param_error(
        "backdrivability",
        r#"{"direction": "sideways"}"#,
        "direction",
    );
    param_error("backdrivability", r#"{"guided": 1}"#, "guided");
    param_error(
        "stiffness_rendering",
        r#"{"loads_kg": "heavy"}"#,
        "loads_kg",
    );
    param_error("stiffness_rendering", r#"{"loads_kg": [1.0]}"#, "loads_kg");
    param_error(
        "stiffness_rendering",
        r#"{"stiffness_n_per_m": 1e9}"#,
        "stiffness_n_per_m",
    );
    param_error(
        "stiffness_rendering",
        r#"{"stifness_n_per_m": 5000}"#,
        "stifness_n_per_m",
    );
    param_error("task_circle", r#"{"radius_m": 0.15}"#, "radius_m");
    param_error("task_circle", r#"{"frequency_hz": 0}"#, "frequency_hz");
    param_error(
        "joint_sines",
        r#"{"elbow_amplitude_rad": "big"}"#,
        "elbow_amplitude_rad",
    );
    param_error("joint_sines", r#"{"joints": "knee"}"#, "joints");
    param_error("sh_flexion", r#"{"force_gain": 10}"#, "force_gain");
    param_error(
        "sh_flexion",
        r#"{"amplitude_rad": 1.5, "center_rad": 1.5}"#,
        "amplitude_rad",
    );
    param_error("sh_flexion", r#"{"preset": "athlete"}"#, "preset");
}

#[test]
fn rig_saturates_at_the_continuous_limits_and_senses_like_the_runtime() {
    let mut rig = Rig::new(AssistOnArmSim::new(3));
    let mut c = RigCommand::on();
    c.wrench = Vector3::new(5000.0, 0.0, 0.0);
    c.joint_nm[assiston::ELBOW] = -100.0;
    rig.step(&c);
    let p = rig.peaks();
    assert!(
        (p.torque_fraction - 1.0).abs() < 1e-12,
        "{}",
        p.torque_fraction
    );
    assert_eq!(p.saturated_ticks, 1);
    assert_eq!(
        p.joint_torque_nm[assiston::ELBOW],
        rig.limit_nm(assiston::ELBOW)
    );
    assert_eq!(
        rig.sim().motor_torque_nm()[assiston::ELBOW],
        -rig.limit_nm(assiston::ELBOW)
    );
    // Uniform scaling keeps the wrench's direction: x only.
    assert!(p.task_force_n > 50.0);
    for _ in 0..20 {
        rig.step(&RigCommand::OFF);
    }
    // The sensed pose is the forward kinematics of the encoders: within a few counts.
    let sensed = rig.sensed().task();
    let truth = rig.sim().pose().to_vector();
    assert!((sensed - truth).norm() < 1e-4, "{sensed} vs {truth}");
    // A test body's push reaches the F/T sensor.
    let push = |_: &exoarm_control::sim::BodyState, out: &mut [f64; MAX_DOFS]| {
        out[assiston::GH_X] = 3.0;
    };
    let sim = AssistOnArmSim::new(4).with_body(Box::new(ForceBody::new(push, [0.0; MAX_DOFS])));
    let mut rig = Rig::new(sim);
    rig.step(&RigCommand::OFF);
    assert!((rig.sensed().sensed_wrench()[0] - 3.0).abs() < 0.5);
    // Repetitive feed-forward learns a constant error away.
    let mut learner = rig::RepetitiveFeedforward::new(0.1, 10.0, 0.0, 0.01, 5.0);
    for _ in 0..100 {
        learner.record(0.1);
    }
    assert!((learner.output() - 1.0).abs() < 1e-9);
}

#[test]
fn reruns_are_deterministic() {
    let a = characterization::run("task_circle", &params(r#"{"cycles": 1}"#)).unwrap();
    let b = characterization::run("task_circle", &params(r#"{"cycles": 1}"#)).unwrap();
    assert_eq!(a, b);
}

#[test]
fn friction_rows_are_the_joint_and_slider_rates() {
    use exoarm_control::kinematics::rrp3::{self, Rrp3Geometry, TaskPose};
    let g = Rrp3Geometry::default();
    let x = Vector3::new(0.03, -0.05, 0.4);
    let (rows, _) = rig::rrp3_friction_rows(&g, &x).expect("reachable");
    let at = |v: &Vector3<f64>| rrp3::inverse_reachable(&g, &TaskPose::from_vector(v)).unwrap();
    let h = 1e-6;
    for k in 0..3 {
        let mut dx = Vector3::zeros();
        dx[k] = h;
        let (p, m) = (at(&(x + dx)), at(&(x - dx)));
        for i in 0..3 {
            let dq = (p.q_rad[i] - m.q_rad[i]) / (2.0 * h);
            let ds = (p.s_m[i] - m.s_m[i]) / (2.0 * h);
            assert!((rows[i][k] - dq).abs() < 1e-6, "arm {i} axis {k}");
            assert!((rows[3 + i][k] - ds).abs() < 1e-6, "slider {i} axis {k}");
        }
    }
}
