//! The static characterization experiments (no dynamics): `gravity_compensation`,
//! `workspace`, `manipulability`, `rom` — through the dispatcher, with their defaults (the
//! thesis's set-up) and with other parameters (the figures follow the physics).

use approx::assert_abs_diff_eq;
use exoarm_control::characterization::{
    EXPERIMENTS, ExperimentError, ExperimentParams, ExperimentResult, Row, gravity, run,
};
use exoarm_control::sim::GravityParams;
use serde_json::json;

fn params(v: serde_json::Value) -> ExperimentParams {
    v.as_object().expect("an object").clone()
}

fn run_ok(name: &str, p: serde_json::Value) -> ExperimentResult {
    run(name, &params(p)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The first row whose name starts with `prefix`.
fn row<'a>(r: &'a ExperimentResult, prefix: &str) -> &'a Row {
    r.rows
        .iter()
        .find(|row| row.name.starts_with(prefix))
        .unwrap_or_else(|| {
            let names: Vec<&str> = r.rows.iter().map(|row| row.name.as_str()).collect();
            panic!("{}: no row `{prefix}…` in {names:?}", r.experiment)
        })
}

fn assert_param_error(name: &str, p: serde_json::Value, key: &str) {
    match run(name, &params(p.clone())) {
        Err(ExperimentError::Param(field, message)) => {
            assert_eq!(field, key, "{name} {p}: {message}");
            assert!(!message.is_empty());
        }
        other => panic!("{name} {p}: expected a parameter error on {key}, got {other:?}"),
    }
}

/// Every row is finite and its ratio is twin / thesis.
fn assert_consistent(r: &ExperimentResult) {
    assert!(!r.rows.is_empty(), "{}: rows", r.experiment);
    for row in &r.rows {
        assert!(row.twin.is_finite(), "{}: {row:?}", r.experiment);
        match (row.thesis, row.ratio) {
            (Some(t), Some(ratio)) => assert_abs_diff_eq!(ratio, row.twin / t, epsilon = 1e-12),
            (Some(t), None) => assert_eq!(t, 0.0, "{row:?}"),
            (None, ratio) => assert_eq!(ratio, None, "{row:?}"),
        }
    }
    for plot in &r.data.plots {
        assert!(["line", "xy", "scatter"].contains(&plot.kind.as_str()));
        assert!(!plot.series.is_empty(), "{}: {}", r.experiment, plot.title);
        for s in &plot.series {
            assert_eq!(s.x.len(), s.y.len(), "{}", s.name);
            assert!(s.x.iter().chain(&s.y).all(|v| v.is_finite()), "{}", s.name);
        }
    }
}

#[test]
fn the_static_experiments_are_dispatched_and_serialise_to_the_contract_shape() {
    for name in ["gravity_compensation", "workspace", "manipulability", "rom"] {
        assert!(EXPERIMENTS.contains(&name));
        let r = run_ok(name, json!({}));
        assert_eq!(r.experiment, name);
        assert_consistent(&r);
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v["experiment"], name);
        let first = &v["rows"][0];
        for key in ["name", "unit", "thesis", "twin", "ratio"] {
            assert!(first.get(key).is_some(), "{name}: row key {key}");
        }
        assert!(v["data"]["plots"].as_array().is_some_and(|p| !p.is_empty()));
        assert!(v["data"]["params"].is_object());
    }
    assert!(matches!(
        run("no_such_experiment", &ExperimentParams::new()),
        Err(ExperimentError::Unknown(_))
    ));
}

#[test]
fn gravity_share_exceeds_70_percent_over_the_daily_living_range() {
    let r = run_ok("gravity_compensation", json!({}));
    let min = row(&r, "minimum compensated share");
    assert_eq!(min.thesis, Some(70.0));
    assert!(min.twin > 70.0 && min.twin <= 100.0, "{min:?}");
    assert!((0.8..=1.2).contains(&min.ratio.unwrap()), "{min:?}");

    // The plotted curve: above 70 % at every sample from 27° to 149°, 100 % at the balance.
    let curve = &r.data.plots[0].series[0];
    for (x, y) in curve.x.iter().zip(&curve.y) {
        if (27.0..=149.0).contains(x) {
            assert!(*y > 70.0, "{x}°: {y} %");
        }
        assert!(*y <= 100.0 + 1e-9);
    }
    assert_eq!(
        *curve.x.last().unwrap(),
        170.0,
        "the sweep ends at the device's 170°"
    );
    // The curve is the simulator's model (sim::gravity) with the built springs.
    let p = GravityParams::default();
    for (x, y) in curve.x.iter().zip(&curve.y).step_by(10) {
        assert_abs_diff_eq!(*y, 100.0 * p.share(x.to_radians()), epsilon = 1e-9);
    }
    assert_abs_diff_eq!(
        gravity::Compensator::twin().share(1.0),
        p.share(1.0),
        epsilon = 1e-12
    );

    // The range above 70 % contains the thesis's 27°–149° (a daily-living range the thesis
    // quotes, not a crossing of its curve, so these rows carry no thesis value): the twin
    // stays above 70 % down to full extension (0°).
    let lower = row(&r, "elbow flexion where the share exceeds 70 %: lower end");
    let upper = row(&r, "elbow flexion where the share exceeds 70 %: upper end");
    assert_eq!((lower.thesis, upper.thesis), (None, None));
    assert!(lower.twin <= 27.0, "{lower:?}");
    assert!(upper.twin >= 149.0, "{upper:?}");
    assert!(lower.twin >= 0.0 && upper.twin <= 170.0);
}

#[test]
fn softer_springs_lower_the_share_and_the_figures_follow_the_springs() {
    let built = run_ok("gravity_compensation", json!({}));
    let soft = run_ok(
        "gravity_compensation",
        json!({"k1_n_per_mm": 1.5, "k2_n_per_mm": 1.0}),
    );
    let min = |r: &ExperimentResult| row(r, "minimum compensated share").twin;
    assert!(
        min(&soft) < min(&built) - 10.0,
        "{} vs {}",
        min(&soft),
        min(&built)
    );
    // Half the springs carry half the load: the share cannot exceed about 50 %.
    assert!(min(&soft) < 55.0, "{}", min(&soft));
    let built_curve = &built.data.plots[0].series[0];
    let soft_curve = &soft.data.plots[0].series[0];
    for (b, s) in built_curve.y.iter().zip(&soft_curve.y) {
        assert!(s < b, "{s} ≥ {b}");
    }
    // A rerun with other springs has no thesis figure, and says what it used.
    assert_eq!(row(&soft, "minimum compensated share").thesis, None);
    assert_eq!(soft.data.params["k1_n_per_mm"], json!(1.5));
    assert_abs_diff_eq!(
        soft.data.params["load_fraction"].as_f64().unwrap(),
        0.5,
        epsilon = 1e-12
    );
    // No springs at all: nothing is compensated.
    let none = run_ok(
        "gravity_compensation",
        json!({"k1_n_per_mm": 0.0, "k2_n_per_mm": 0.0}),
    );
    assert_abs_diff_eq!(min(&none), 0.0, epsilon = 1e-9);
    // Stiffer springs overcompensate: also worse than the built ones.
    let stiff = run_ok(
        "gravity_compensation",
        json!({"k1_n_per_mm": 4.5, "k2_n_per_mm": 3.0}),
    );
    assert!(min(&stiff) < min(&built));
    // A finer sweep gives the same range ends (they are refined by bisection).
    let fine = run_ok("gravity_compensation", json!({"step_deg": 0.25}));
    assert_eq!(fine.data.plots[0].series[0].x.len(), 681);
    for end in ["lower end", "upper end"] {
        let name = format!("elbow flexion where the share exceeds 70 %: {end}");
        assert_abs_diff_eq!(
            row(&fine, &name).twin,
            row(&built, &name).twin,
            epsilon = 1e-6
        );
    }
}

#[test]
fn workspace_radius_matches_the_240_mm_disc_and_follows_the_geometry() {
    let r = run_ok("workspace", json!({}));
    for theta in [0, 30, 60, 90, 120] {
        let radius = row(
            &r,
            &format!("usable workspace radius (inscribed disc) at θ = {theta}°"),
        );
        assert_eq!(radius.thesis, Some(120.0));
        assert_abs_diff_eq!(radius.twin, 120.0, epsilon = 0.01);
    }
    assert_abs_diff_eq!(
        row(&r, "kinematic reach radius").twin,
        200.0,
        epsilon = 0.01
    );
    let area = row(&r, "usable workspace area");
    assert_abs_diff_eq!(area.ratio.unwrap(), 1.0, epsilon = 1e-3);
    let rotation = row(&r, "end-effector rotation range");
    assert_abs_diff_eq!(rotation.twin, 300.0, epsilon = 1e-6);
    // Fig. 4.1a as data: the usable grid points lie in the disc.
    let grid = &r.data.plots[1].series[0];
    assert!(grid.x.len() > 100);
    for (x, z) in grid.x.iter().zip(&grid.y) {
        assert!(x.hypot(*z) <= 120.0 + 1e-9);
    }

    // Shorter arms: the reach shrinks below the configured disc and bounds the usable radius.
    let short = run_ok(
        "workspace",
        json!({"arm_lengths_m": [0.1], "theta_deg": [0]}),
    );
    assert_abs_diff_eq!(
        row(&short, "usable workspace radius").twin,
        100.0,
        epsilon = 0.01
    );
    assert_abs_diff_eq!(
        row(&short, "kinematic reach radius").twin,
        100.0,
        epsilon = 0.01
    );
    let wide = run_ok(
        "workspace",
        json!({"workspace_radius_m": 0.15, "theta_deg": [45]}),
    );
    let radius = row(&wide, "usable workspace radius (inscribed disc) at θ = 45°");
    assert_abs_diff_eq!(radius.ratio.unwrap(), 1.25, epsilon = 1e-3);
}

#[test]
fn manipulability_is_positive_at_home_and_within_25_percent_over_the_disc() {
    let r = run_ok("manipulability", json!({}));
    let home = row(&r, "|det J| at the centre");
    assert!(home.twin > 0.0, "{home:?}");
    assert_eq!(home.thesis, None);
    let max = row(&r, "maximum |det J|").twin;
    let min = row(&r, "minimum |det J|").twin;
    assert!(0.0 < min && min < max);
    assert_abs_diff_eq!(max, home.twin, epsilon = 1e-12);
    for theta in [0, 30, 60, 90, 120] {
        let ratio = row(
            &r,
            &format!("minimum |det J| / maximum over the usable workspace at θ = {theta}°"),
        );
        assert_eq!(ratio.thesis, Some(0.75));
        assert!(ratio.twin >= 0.75 && ratio.twin < 1.0, "{ratio:?}");
    }
    assert!(row(&r, "radius out to which").twin > 120.0);
    // A contour plot at every level, each contour inside the reach.
    let contours = &r.data.plots[0];
    assert_eq!(contours.kind, "xy");
    assert!(contours.series.len() >= 5);

    // A wider disc reaches closer to the singular edge: the minimum ratio drops.
    let wide = run_ok(
        "manipulability",
        json!({"workspace_radius_m": 0.18, "theta_deg": [0]}),
    );
    let w = row(&wide, "minimum |det J| / maximum").twin;
    assert!(w < 0.75, "{w}");
}

#[test]
fn rom_has_a_row_for_every_movement_of_tables_4_1_and_4_2() {
    let r = run_ok("rom", json!({}));
    let expect = [
        ("scapular protraction", 120.0, 120.0),
        ("scapular retraction", 120.0, 120.0),
        ("scapular elevation", 120.0, 120.0),
        ("scapular depression", 120.0, 120.0),
        ("horizontal abduction", 30.0, 30.0),
        ("horizontal adduction", 140.0, 140.0),
        ("sagittal flexion", 170.0, 150.0),
        ("sagittal extension", 50.0, 50.0),
        ("frontal abduction", 170.0, 150.0),
        ("frontal adduction", 30.0, 50.0),
        ("elbow flexion", 170.0, 170.0),
        ("elbow extension", 0.0, 0.0),
        ("forearm pronation", 60.0, 60.0),
        ("forearm supination", 60.0, 60.0),
        ("wrist extension", 60.0, 60.0),
        ("wrist flexion", 60.0, 54.0),
        ("wrist ulnar deviation", 60.0, 40.0),
        ("wrist radial deviation", 60.0, 17.0),
    ];
    assert_eq!(r.rows.len(), expect.len());
    for (name, thesis, twin) in expect {
        let row = row(&r, &format!("{name} (human "));
        assert_eq!(row.thesis, Some(thesis), "{name}");
        assert_abs_diff_eq!(row.twin, twin, epsilon = 0.01);
    }
    assert!(row(&r, "elbow flexion").name.contains("human 146°"));
    assert!(row(&r, "scapular depression").name.contains("human 50 mm"));
    // The GH translations follow the 3RRP geometry.
    let narrow = run_ok("rom", json!({"workspace_radius_m": 0.06}));
    assert_abs_diff_eq!(
        row(&narrow, "scapular elevation").twin,
        60.0,
        epsilon = 0.01
    );
    assert_abs_diff_eq!(
        row(&narrow, "scapular elevation").ratio.unwrap(),
        0.5,
        epsilon = 1e-4
    );
}

#[test]
fn bad_parameters_are_refused_naming_the_key() {
    assert_param_error("gravity_compensation", json!({"step_deg": 0}), "step_deg");
    assert_param_error("gravity_compensation", json!({"step_deg": "1"}), "step_deg");
    assert_param_error(
        "gravity_compensation",
        json!({"k1_n_per_mm": -1}),
        "k1_n_per_mm",
    );
    assert_param_error(
        "gravity_compensation",
        json!({"k2_n_per_mm": 1000}),
        "k2_n_per_mm",
    );
    assert_param_error(
        "gravity_compensation",
        json!({"arm_mass_kg": 50}),
        "arm_mass_kg",
    );
    assert_param_error("workspace", json!({"grid_n": 10.5}), "grid_n");
    assert_param_error("workspace", json!({"grid_n": 100000}), "grid_n");
    assert_param_error("workspace", json!({"theta_deg": []}), "theta_deg");
    assert_param_error("workspace", json!({"theta_deg": [0, 400]}), "theta_deg");
    assert_param_error(
        "manipulability",
        json!({"arm_lengths_m": [0.2, 0.2]}),
        "arm_lengths_m",
    );
    assert_param_error(
        "manipulability",
        json!({"arm_lengths_m": 0.2}),
        "arm_lengths_m",
    );
    assert_param_error(
        "rom",
        json!({"workspace_radius_m": 0}),
        "workspace_radius_m",
    );
    // Null means the default.
    let r = run_ok("gravity_compensation", json!({"step_deg": null}));
    assert_eq!(r.data.params["step_deg"], json!(1.0));
}
