//! Workspace sweep of the overconstrained 5-DoF mechanism vs the thesis claims (001 §4.1,
//! §4.2, kinematics.md §5).

use exoarm_control::kinematics::oc5::{MovementRange, Oc5Geometry, workspace_sweep};

fn by_name<'a>(w: &'a [MovementRange], name: &str) -> &'a MovementRange {
    w.iter().find(|r| r.name == name).unwrap()
}

#[test]
fn sweep_reproduces_the_thesis_claims() {
    let g = Oc5Geometry::default();
    let w = workspace_sweep(&g, 0.5f64.to_radians()).movements;
    for r in &w {
        println!(
            "{:24} {:8.1}° .. {:8.1}°  fraction {:.3}",
            r.name,
            r.min_rad.to_degrees(),
            r.max_rad.to_degrees(),
            r.reachable_fraction
        );
        assert!(r.neutral_usable, "{}", r.name);
        assert!(r.min_rad.is_finite() && r.max_rad.is_finite());
    }
    // "elbow flexion up to 150°" (001 §4.1)
    let elbow = by_name(&w, "elbow_rad");
    assert!(
        elbow.max_rad.to_degrees() >= 150.0,
        "elbow max {}",
        elbow.max_rad.to_degrees()
    );
    // ... and not much more: the upper platform's direct singularity bounds it (near 153°).
    assert!(elbow.max_rad.to_degrees() < 156.0);
    // "shoulder internal/external rotation of 90°" (001 §4.1)
    let ie = by_name(&w, "ie_rotation_rad");
    assert!((ie.max_rad - ie.min_rad).to_degrees() >= 90.0);
    // "shoulder flexion/extension in the sagittal plane from 0° to 90° above the transverse
    // plane" (001 §4.2)
    let flex = by_name(&w, "shoulder_flexion_rad");
    assert!(flex.min_rad <= 0.0 && flex.max_rad.to_degrees() >= 90.0);
}

#[test]
fn sweep_figures_are_pinned() {
    // Our figures with the default geometry (step 1°); a change of a convention shows up here.
    // Discrepancies with the thesis are explained in workspace.rs.
    let w = workspace_sweep(&Oc5Geometry::default(), 1f64.to_radians()).movements;
    let range = |n: &str| {
        let r = by_name(&w, n);
        (
            r.min_rad.to_degrees().round(),
            r.max_rad.to_degrees().round(),
        )
    };
    assert_eq!(range("elbow_rad"), (76.0, 153.0));
    assert_eq!(range("ie_rotation_rad"), (-180.0, 180.0));
    let (lo, hi) = range("shoulder_flexion_rad");
    assert!(lo <= -30.0 && hi >= 140.0, "{lo} {hi}");
    let (lo, hi) = range("pronation_rad");
    assert!(lo <= -150.0 && (25.0..=30.0).contains(&hi), "{lo} {hi}");
}

#[test]
fn sweep_serialises() {
    let w = workspace_sweep(&Oc5Geometry::default(), 5f64.to_radians());
    let v = serde_json::to_value(&w).unwrap();
    assert_eq!(v["movements"].as_array().unwrap().len(), 5);
    assert!(v["movements"][3]["max_rad"].is_number());
}

/// The 5-DoF device's DoF limits must lie inside what its mechanism can reach (with the
/// other DoFs neutral) for the default geometry: a geometry or limit change that breaks
/// this fails here.
#[test]
fn device_dof_limits_lie_inside_the_mechanism_workspace() {
    use exoarm_control::device::{DeviceDescription, DeviceModel};
    let d = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
    let sweep = workspace_sweep(&Oc5Geometry::default(), 1f64.to_radians());
    for spec in d.dofs {
        let range = sweep
            .movements
            .iter()
            .find(|m| m.name == spec.name)
            .expect(spec.name);
        assert!(
            range.min_rad <= spec.min + 1e-9 && spec.max <= range.max_rad + 1e-9,
            "{}: device {:.1}°..{:.1}° but reachable {:.1}°..{:.1}°",
            spec.name,
            spec.min.to_degrees(),
            spec.max.to_degrees(),
            range.min_rad.to_degrees(),
            range.max_rad.to_degrees()
        );
    }
}
