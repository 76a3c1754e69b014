//! Experiments 7 and 8, computed from the twin's kinematics (no dynamics): `workspace`
//! (000 Fig. 4.1a), `manipulability` (Figs. 4.2/4.3, 000 §4.2) and `rom` (Tables 4.1/4.2).
//!
//! The 3RRP geometry is the device description's (`DeviceDescription::for_model(AssistOnArm)`,
//! [`Rrp3Geometry`] defaults: arms 0.20 m, usable disc of radius 0.12 m, rotation ±150°) with
//! the request's overrides `arm_lengths_m` (one length for all three arms, or three) and
//! `workspace_radius_m`. The usable workspace is where [`rrp3::inverse`] succeeds (inside the
//! configured disc and rotation range, and every arm reaching its prong with a positive
//! slider); the kinematic reach is where [`rrp3::inverse_reachable`] succeeds. Boundaries are
//! found by bisection along rays from the base centre (`RAYS` directions), areas by integrating
//! the boundary radius, manipulability `|det J|` from the analytic Jacobian [`rrp3::jacobian`].
//!
//! Thesis figures: the 240 mm diameter disc and the 300° rotation range (000 §3.1.1), the
//! normalised manipulability staying within 25 % of its maximum over that disc at every
//! rotation (000 §4.2, Figs. 4.2/4.3; `kinematics.md` §1), and the range-of-motion tables
//! (000 Tables 4.1/4.2, digest in `device-facts.md`). The thesis prints no absolute
//! manipulability (it normalises by the maximum): those rows have no thesis figure.

use core::f64::consts::PI;

use super::{
    ExperimentData, ExperimentError, ExperimentParams, ExperimentResult, Plot, Row, Series, number,
    numbers, record,
};
use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::kinematics::rrp3::{self, Rrp3Geometry, TaskPose};
use crate::sim::AssistOnArmParams;

/// Directions of the boundary rays (1° apart).
const RAYS: usize = 360;
/// Published diameter of the translational workspace, mm (000 §3.1.1).
const THESIS_DISC_DIAMETER_MM: f64 = 240.0;
/// Published rotation range of the 3RRP end effector, degrees (000 §3.1.1).
const THESIS_ROTATION_RANGE_DEG: f64 = 300.0;
/// Normalised manipulability the thesis reports over the whole disc ("its variation stays
/// within 25 % of its maximum", 000 §4.2).
const THESIS_MIN_MANIPULABILITY_RATIO: f64 = 0.75;
/// Contour levels of the manipulability plot (`|det J| / max`).
const CONTOUR_LEVELS: [f64; 5] = [0.95, 0.9, 0.85, 0.8, 0.75];
/// Level drawn at every rotation in the Fig. 4.3 plot.
const ROTATION_CONTOUR_LEVEL: f64 = 0.9;
/// The rotations of 000 Fig. 4.3, degrees.
const DEFAULT_THETA_DEG: [f64; 5] = [0.0, 30.0, 60.0, 90.0, 120.0];

/// Reads a whole number `key` (default `default`) within `range`.
fn integer(
    params: &ExperimentParams,
    key: &str,
    default: usize,
    range: (usize, usize),
) -> Result<usize, ExperimentError> {
    let v = number(
        params,
        key,
        default as f64,
        (range.0 as f64, range.1 as f64),
    )?;
    if v.fract() != 0.0 {
        return Err(ExperimentError::Param(
            key.to_string(),
            format!("must be a whole number (got {v})"),
        ));
    }
    Ok(v as usize)
}

/// The twin's 3RRP geometry with the request's overrides.
fn geometry(params: &ExperimentParams) -> Result<Rrp3Geometry, ExperimentError> {
    let mut g = DeviceDescription::for_model(DeviceModel::AssistOnArm)
        .geometry
        .rrp3
        .unwrap_or_default();
    let lengths = numbers(params, "arm_lengths_m", &g.arm_lengths_m, (0.05, 1.0), 3)?;
    g.arm_lengths_m = match lengths.as_slice() {
        [l] => [*l; 3],
        [a, b, c] => [*a, *b, *c],
        _ => {
            return Err(ExperimentError::Param(
                "arm_lengths_m".into(),
                "must have 1 entry (all arms) or 3 entries".into(),
            ));
        }
    };
    g.workspace_radius_m = number(
        params,
        "workspace_radius_m",
        g.workspace_radius_m,
        (0.001, 1.0),
    )?;
    Ok(g)
}

/// The rotations to evaluate (`theta_deg`, default 000 Fig. 4.3's).
fn thetas(params: &ExperimentParams) -> Result<Vec<f64>, ExperimentError> {
    numbers(params, "theta_deg", &DEFAULT_THETA_DEG, (-180.0, 180.0), 12)
}

fn record_geometry(data: &mut ExperimentData, g: &Rrp3Geometry) {
    record(data, "arm_lengths_m", g.arm_lengths_m);
    record(data, "workspace_radius_m", g.workspace_radius_m);
    record(data, "theta_min_rad", g.theta_min_rad);
    record(data, "theta_max_rad", g.theta_max_rad);
}

fn pose(r_m: f64, dir_rad: f64, theta_rad: f64) -> TaskPose {
    TaskPose {
        x_m: r_m * dir_rad.cos(),
        z_m: r_m * dir_rad.sin(),
        theta_rad,
    }
}

fn usable(g: &Rrp3Geometry, p: &TaskPose) -> bool {
    rrp3::inverse(g, p).is_ok()
}

fn reachable(g: &Rrp3Geometry, p: &TaskPose) -> bool {
    rrp3::inverse_reachable(g, p).is_ok()
}

/// Longest arm, m: nothing beyond it is reachable (every arm tip lies within `l_i` of O).
fn l_max(g: &Rrp3Geometry) -> f64 {
    g.arm_lengths_m.iter().fold(0.0_f64, |m, l| m.max(*l))
}

/// Largest `r` in `[0, r_max]` along a ray with `inside(r)` (bisection; the sets are
/// star-shaped about the centre). 0 when the centre itself is outside.
fn extent(inside: &dyn Fn(f64) -> bool, r_max: f64) -> f64 {
    if !inside(0.0) {
        return 0.0;
    }
    if inside(r_max) {
        return r_max;
    }
    let (mut lo, mut hi) = (0.0, r_max);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if inside(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Boundary radius of the usable (or, with `reach_only`, reachable) set at rotation
/// `theta_rad` in each of the [`RAYS`] directions, m.
fn boundary(g: &Rrp3Geometry, theta_rad: f64, reach_only: bool) -> Vec<(f64, f64)> {
    let r_max = 1.01 * l_max(g);
    (0..RAYS)
        .map(|k| {
            let dir = 2.0 * PI * k as f64 / RAYS as f64;
            let inside = |r: f64| {
                let p = pose(r, dir, theta_rad);
                if reach_only {
                    reachable(g, &p)
                } else {
                    usable(g, &p)
                }
            };
            (dir, extent(&inside, r_max))
        })
        .collect()
}

/// Area enclosed by a star-shaped boundary `(direction, radius)`, m².
fn area(boundary: &[(f64, f64)]) -> f64 {
    let d = 2.0 * PI / boundary.len() as f64;
    boundary.iter().map(|(_, r)| 0.5 * r * r * d).sum()
}

/// The boundary as a closed path in mm.
fn path_mm(name: String, boundary: &[(f64, f64)]) -> Series {
    let closed = boundary.iter().chain(boundary.first());
    let (x, y) = closed
        .map(|(dir, r)| (1000.0 * r * dir.cos(), 1000.0 * r * dir.sin()))
        .unzip();
    Series {
        name,
        x_unit: "mm".into(),
        y_unit: "mm".into(),
        x,
        y,
    }
}

fn circle_mm(name: String, radius_mm: f64) -> Series {
    let (x, y) = (0..=RAYS)
        .map(|k| {
            let a = 2.0 * PI * k as f64 / RAYS as f64;
            (radius_mm * a.cos(), radius_mm * a.sin())
        })
        .unzip();
    Series {
        name,
        x_unit: "mm".into(),
        y_unit: "mm".into(),
        x,
        y,
    }
}

fn points_mm(name: &str, points: &[(f64, f64)]) -> Series {
    Series {
        name: name.into(),
        x_unit: "mm".into(),
        y_unit: "mm".into(),
        x: points.iter().map(|p| 1000.0 * p.0).collect(),
        y: points.iter().map(|p| 1000.0 * p.1).collect(),
    }
}

/// Ends of the rotation range at the centre, found by bisection on `theta`, rad.
fn rotation_range(g: &Rrp3Geometry) -> Option<(f64, f64)> {
    let ok = |theta: f64| usable(g, &pose(0.0, 0.0, theta));
    if !ok(0.0) {
        return None;
    }
    let end = |sign: f64| sign * extent(&|t: f64| ok(sign * t), PI);
    Some((end(-1.0), end(1.0)))
}

/// Experiment `workspace`: 000 Fig. 4.1a as data. Parameters: `theta_deg` (rotations, default
/// 0°, 30°, 60°, 90°, 120°), `grid_n` (points per axis of the scatter grid, default 41),
/// `arm_lengths_m`, `workspace_radius_m`.
pub fn workspace(params: &ExperimentParams) -> Result<ExperimentResult, ExperimentError> {
    let g = geometry(params)?;
    let thetas = thetas(params)?;
    let grid_n = integer(params, "grid_n", 41, (3, 201))?;
    let theta0 = thetas[0].to_radians();
    let thesis_radius_mm = THESIS_DISC_DIAMETER_MM / 2.0;

    let mut rows = Vec::new();
    let mut plot = Plot {
        title: "Translational workspace of the GH centre (000 Fig. 4.1a)".into(),
        kind: "xy".into(),
        series: Vec::new(),
    };
    let mut usable0 = Vec::new();
    for (k, theta_deg) in thetas.iter().enumerate() {
        let b = boundary(&g, theta_deg.to_radians(), false);
        let inscribed = b.iter().map(|(_, r)| *r).fold(f64::INFINITY, f64::min);
        rows.push(Row::new(
            &format!("usable workspace radius (inscribed disc) at θ = {theta_deg}°"),
            "mm",
            Some(thesis_radius_mm),
            1000.0 * inscribed,
        ));
        plot.series
            .push(path_mm(format!("usable boundary, θ = {theta_deg}°"), &b));
        if k == 0 {
            usable0 = b;
        }
    }
    let reach = boundary(&g, theta0, true);
    let reach_radius = reach.iter().map(|(_, r)| *r).fold(f64::INFINITY, f64::min);
    rows.push(Row::new(
        &format!(
            "kinematic reach radius (every arm reaches its prong) at θ = {}°",
            thetas[0]
        ),
        "mm",
        None,
        1000.0 * reach_radius,
    ));
    rows.push(Row::new(
        &format!(
            "usable workspace area at θ = {}° (thesis: disc of 240 mm diameter)",
            thetas[0]
        ),
        "cm²",
        Some(PI * (thesis_radius_mm / 10.0).powi(2)),
        1e4 * area(&usable0),
    ));
    if let Some((lo, hi)) = rotation_range(&g) {
        rows.push(Row::new(
            "end-effector rotation range at the centre",
            "°",
            Some(THESIS_ROTATION_RANGE_DEG),
            (hi - lo).to_degrees(),
        ));
    }
    plot.series.push(path_mm(
        format!("kinematic reach, θ = {}°", thetas[0]),
        &reach,
    ));
    plot.series.push(circle_mm(
        "thesis: 240 mm diameter disc".into(),
        thesis_radius_mm,
    ));

    // The grid of Fig. 4.1a (translational_workspace), split into usable and reach-only points.
    let grid = rrp3::translational_workspace(&g, theta0, grid_n);
    let mut inside = Vec::new();
    let mut outside = Vec::new();
    for p in grid.iter().filter(|p| p.reachable) {
        let at = TaskPose {
            x_m: p.x_m,
            z_m: p.z_m,
            theta_rad: theta0,
        };
        if rrp3::check_workspace(&g, &at).is_ok() {
            inside.push((p.x_m, p.z_m));
        } else {
            outside.push((p.x_m, p.z_m));
        }
    }
    let scatter = Plot {
        title: format!("Workspace grid at θ = {}°", thetas[0]),
        kind: "scatter".into(),
        series: vec![
            points_mm("usable", &inside),
            points_mm("reachable, outside the usable disc", &outside),
        ],
    };

    let mut data = ExperimentData::default();
    record_geometry(&mut data, &g);
    record(&mut data, "theta_deg", &thetas);
    record(&mut data, "grid_n", grid_n);
    data.plots.push(plot);
    data.plots.push(scatter);
    Ok(ExperimentResult {
        experiment: "workspace".into(),
        rows,
        data,
    })
}

/// `|det J|` at `p`, or `None` where the Jacobian cannot be formed.
fn det_j(g: &Rrp3Geometry, p: &TaskPose) -> Option<f64> {
    rrp3::jacobian(g, p).ok().map(|j| rrp3::manipulability(&j))
}

/// Manipulability over the usable set at one rotation.
struct ManipulabilityMap {
    /// `|det J|` at the centre.
    centre: f64,
    /// Minimum and maximum `|det J|` over the usable set (grid and boundary).
    min: f64,
    max: f64,
    /// Grid points of the usable set: `(x, z, |det J|)`.
    grid: Vec<(f64, f64, f64)>,
}

fn manipulability_map(g: &Rrp3Geometry, theta_rad: f64, grid_n: usize) -> ManipulabilityMap {
    let centre = det_j(g, &pose(0.0, 0.0, theta_rad)).unwrap_or(0.0);
    let mut grid = Vec::new();
    let (mut min, mut max) = (f64::INFINITY, 0.0_f64);
    if usable(g, &pose(0.0, 0.0, theta_rad)) {
        min = centre;
        max = centre;
    }
    for p in rrp3::translational_workspace(g, theta_rad, grid_n) {
        let at = TaskPose {
            x_m: p.x_m,
            z_m: p.z_m,
            theta_rad,
        };
        if let (true, Some(d)) = (usable(g, &at), det_j(g, &at)) {
            grid.push((p.x_m, p.z_m, d));
            min = min.min(d);
            max = max.max(d);
        }
    }
    // The minimum lies on the edge: sample the usable boundary too.
    for (dir, r) in boundary(g, theta_rad, false) {
        if let Some(d) = det_j(g, &pose(r, dir, theta_rad)) {
            min = min.min(d);
            max = max.max(d);
        }
    }
    if !min.is_finite() {
        min = 0.0;
    }
    ManipulabilityMap {
        centre,
        min,
        max,
        grid,
    }
}

/// The `level` contour of `|det J| / |det J(centre)|` at `theta_rad`: the radius where the
/// ratio falls to `level` along each ray (within the kinematic reach).
fn contour(g: &Rrp3Geometry, theta_rad: f64, level: f64) -> Vec<(f64, f64)> {
    let centre = det_j(g, &pose(0.0, 0.0, theta_rad)).unwrap_or(0.0);
    let r_max = 1.01 * l_max(g);
    (0..RAYS)
        .map(|k| {
            let dir = 2.0 * PI * k as f64 / RAYS as f64;
            let above = |r: f64| {
                det_j(g, &pose(r, dir, theta_rad))
                    .is_some_and(|d| centre > 0.0 && d / centre >= level)
            };
            (dir, extent(&above, r_max))
        })
        .collect()
}

/// Experiment `manipulability`: 000 Figs. 4.2/4.3 as data. Parameters as [`workspace`]
/// (`theta_deg`, `grid_n`, default 41, `arm_lengths_m`, `workspace_radius_m`).
pub fn manipulability(params: &ExperimentParams) -> Result<ExperimentResult, ExperimentError> {
    let g = geometry(params)?;
    let thetas = thetas(params)?;
    let grid_n = integer(params, "grid_n", 41, (3, 201))?;
    let theta0 = thetas[0].to_radians();

    let map0 = manipulability_map(&g, theta0, grid_n);
    let mut rows = vec![
        Row::new(
            &format!("|det J| at the centre (home) at θ = {}°", thetas[0]),
            "m²/rad²",
            None,
            map0.centre,
        ),
        Row::new(
            &format!(
                "maximum |det J| over the usable workspace at θ = {}°",
                thetas[0]
            ),
            "m²/rad²",
            None,
            map0.max,
        ),
        Row::new(
            &format!(
                "minimum |det J| over the usable workspace at θ = {}°",
                thetas[0]
            ),
            "m²/rad²",
            None,
            map0.min,
        ),
    ];
    let mut maps = vec![map0];
    for theta_deg in &thetas[1..] {
        maps.push(manipulability_map(&g, theta_deg.to_radians(), grid_n));
    }
    for (theta_deg, m) in thetas.iter().zip(&maps) {
        rows.push(Row::new(
            &format!(
                "minimum |det J| / maximum over the usable workspace at θ = {theta_deg}° (thesis: within 25 % of the maximum)"
            ),
            "1",
            Some(THESIS_MIN_MANIPULABILITY_RATIO),
            if m.max > 0.0 { m.min / m.max } else { 0.0 },
        ));
    }
    let c75 = contour(&g, theta0, THESIS_MIN_MANIPULABILITY_RATIO);
    rows.push(Row::new(
        &format!(
            "radius out to which |det J| / maximum ≥ 0.75 at θ = {}° (thesis: the whole 120 mm disc)",
            thetas[0]
        ),
        "mm",
        Some(THESIS_DISC_DIAMETER_MM / 2.0),
        1000.0 * c75.iter().map(|(_, r)| *r).fold(f64::INFINITY, f64::min),
    ));

    let usable0 = boundary(&g, theta0, false);
    let mut contours = Plot {
        title: format!(
            "Manipulability |det J| / maximum at θ = {}°, contours (000 Fig. 4.2)",
            thetas[0]
        ),
        kind: "xy".into(),
        series: CONTOUR_LEVELS
            .iter()
            .map(|level| {
                path_mm(
                    format!("|det J| / maximum = {level}"),
                    &contour(&g, theta0, *level),
                )
            })
            .collect(),
    };
    contours
        .series
        .push(path_mm("usable workspace boundary".into(), &usable0));
    let rotations = Plot {
        title: format!(
            "The {ROTATION_CONTOUR_LEVEL} contour of |det J| / maximum at each rotation (000 Fig. 4.3)"
        ),
        kind: "xy".into(),
        series: thetas
            .iter()
            .map(|t| {
                path_mm(
                    format!("θ = {t}°"),
                    &contour(&g, t.to_radians(), ROTATION_CONTOUR_LEVEL),
                )
            })
            .collect(),
    };
    // The grid, banded by the normalised value (a contour map as a scatter plot).
    let m0 = &maps[0];
    let bands: [(f64, f64, &str); 5] = [
        (0.95, f64::INFINITY, "≥ 0.95"),
        (0.9, 0.95, "0.90–0.95"),
        (0.85, 0.9, "0.85–0.90"),
        (0.75, 0.85, "0.75–0.85"),
        (f64::NEG_INFINITY, 0.75, "< 0.75"),
    ];
    let banded = Plot {
        title: format!(
            "|det J| / maximum over the usable grid at θ = {}°",
            thetas[0]
        ),
        kind: "scatter".into(),
        series: bands
            .iter()
            .map(|(lo, hi, name)| {
                let pts: Vec<(f64, f64)> = m0
                    .grid
                    .iter()
                    .filter(|(_, _, d)| {
                        let w = if m0.max > 0.0 { d / m0.max } else { 0.0 };
                        w >= *lo && w < *hi
                    })
                    .map(|(x, z, _)| (*x, *z))
                    .collect();
                points_mm(name, &pts)
            })
            .filter(|s| !s.x.is_empty())
            .collect(),
    };
    // Along the horizontal axis through the centre, across the usable disc.
    let r_edge = g.workspace_radius_m.min(l_max(&g));
    let profile = Plot {
        title: "|det J| / maximum along the horizontal axis (x)".into(),
        kind: "line".into(),
        series: thetas
            .iter()
            .map(|t| {
                let th = t.to_radians();
                let centre = det_j(&g, &pose(0.0, 0.0, th)).unwrap_or(0.0);
                let (x, y) = (0..=100)
                    .filter_map(|i| {
                        let x = -r_edge + 2.0 * r_edge * i as f64 / 100.0;
                        let p = pose(x, 0.0, th);
                        let d = det_j(&g, &p).filter(|_| usable(&g, &p) && centre > 0.0)?;
                        Some((1000.0 * x, d / centre))
                    })
                    .unzip();
                Series {
                    name: format!("θ = {t}°"),
                    x_unit: "mm".into(),
                    y_unit: "1".into(),
                    x,
                    y,
                }
            })
            .collect(),
    };

    let mut data = ExperimentData::default();
    record_geometry(&mut data, &g);
    record(&mut data, "theta_deg", &thetas);
    record(&mut data, "grid_n", grid_n);
    data.plots.extend([contours, rotations, banded, profile]);
    Ok(ExperimentResult {
        experiment: "manipulability".into(),
        rows,
        data,
    })
}

/// One line of 000 Tables 4.1/4.2: a movement and its two directions, human and device.
struct RomLine {
    movement: &'static str,
    directions: [&'static str; 2],
    unit: &'static str,
    human: [f64; 2],
    device: [f64; 2],
}

/// 000 Tables 4.1/4.2 (device-facts.md, "Human ranges of motion").
const ROM_TABLE: [RomLine; 9] = [
    RomLine {
        movement: "scapular",
        directions: ["protraction", "retraction"],
        unit: "mm",
        human: [25.0, 25.0],
        device: [120.0, 120.0],
    },
    RomLine {
        movement: "scapular",
        directions: ["elevation", "depression"],
        unit: "mm",
        human: [30.0, 50.0],
        device: [120.0, 120.0],
    },
    RomLine {
        movement: "horizontal",
        directions: ["abduction", "adduction"],
        unit: "°",
        human: [30.0, 140.0],
        device: [30.0, 140.0],
    },
    RomLine {
        movement: "sagittal",
        directions: ["flexion", "extension"],
        unit: "°",
        human: [180.0, 50.0],
        device: [170.0, 50.0],
    },
    RomLine {
        movement: "frontal",
        directions: ["abduction", "adduction"],
        unit: "°",
        human: [180.0, 30.0],
        device: [170.0, 30.0],
    },
    RomLine {
        movement: "elbow",
        directions: ["flexion", "extension"],
        unit: "°",
        human: [146.0, 0.0],
        device: [170.0, 0.0],
    },
    RomLine {
        movement: "forearm",
        directions: ["pronation", "supination"],
        unit: "°",
        human: [80.0, 90.0],
        device: [60.0, 60.0],
    },
    RomLine {
        movement: "wrist",
        directions: ["extension", "flexion"],
        unit: "°",
        human: [60.0, 54.0],
        device: [60.0, 60.0],
    },
    RomLine {
        movement: "wrist",
        directions: ["ulnar deviation", "radial deviation"],
        unit: "°",
        human: [40.0, 17.0],
        device: [60.0, 60.0],
    },
];

/// Experiment `rom`: 000 Tables 4.1/4.2, the twin's reachable range per movement and direction
/// next to the AssistOn-Arm column (`thesis`), the human figure in the row name.
///
/// The twin's ranges: GH translations from the usable 3RRP workspace at θ = 0 along ±x
/// (protraction/retraction) and ±z (elevation/depression); every rotation from the device
/// description's DoF range, which is where the simulator's end stops sit — except the elbow,
/// whose mechanical flexion limit is the plant's `elbow.flexion_limit_rad` (the DoF range stops
/// at the human 146° for exercises). Horizontal abduction/adduction is `abduction_rad` measured
/// from the frontal plane (`abduction_rad` = 90°); frontal abduction/adduction is the 3RRP
/// rotation with the mechanism turned into the frontal plane (`abduction_rad` = 90°, when the
/// abduction range reaches it), so it has the sagittal flexion/extension range. DoF ranges
/// that are the intersection of the human and the device range (device.rs) give the human
/// figure where it is the smaller. Parameters: `arm_lengths_m`, `workspace_radius_m`.
pub fn rom(params: &ExperimentParams) -> Result<ExperimentResult, ExperimentError> {
    let g = geometry(params)?;
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let dof = |i: usize| (d.dofs[i].min.to_degrees(), d.dofs[i].max.to_degrees());
    let along =
        |dir: f64| 1000.0 * extent(&|r: f64| usable(&g, &pose(r, dir, 0.0)), 1.01 * l_max(&g));
    let abduction = dof(assiston::ABDUCTION);
    let flexion = dof(assiston::FLEXION);
    // Flexion is bounded by the DoF range and by the 3RRP rotation range.
    let (rot_lo, rot_hi) = rotation_range(&g)
        .map(|(lo, hi)| (lo.to_degrees(), hi.to_degrees()))
        .unwrap_or((0.0, 0.0));
    let sagittal = [
        flexion.1.min(rot_hi).max(0.0),
        (0.0 - flexion.0.max(rot_lo)).max(0.0),
    ];
    let frontal = if abduction.0 <= 90.0 && 90.0 <= abduction.1 {
        sagittal
    } else {
        [0.0, 0.0]
    };
    let elbow = dof(assiston::ELBOW);
    let elbow_limit = AssistOnArmParams::default()
        .elbow
        .flexion_limit_rad
        .to_degrees()
        .max(elbow.1);
    let pronation = dof(assiston::PRONATION);
    let wrist = dof(assiston::WRIST_FLEXION);
    let deviation = dof(assiston::WRIST_DEVIATION);
    // `0.0 - x`, not `-x`: a zero lower bound reads 0, not −0.
    let neg = |x: f64| 0.0 - x;
    let twin: [[f64; 2]; 9] = [
        [along(0.0), along(PI)],
        [along(PI / 2.0), along(-PI / 2.0)],
        [abduction.1 - 90.0, 90.0 - abduction.0],
        sagittal,
        frontal,
        [elbow_limit, neg(elbow.0)],
        [pronation.1, neg(pronation.0)],
        [neg(wrist.0), wrist.1],
        [deviation.1, neg(deviation.0)],
    ];
    let fmt = |v: f64| {
        if v.fract() == 0.0 {
            format!("{v:.0}")
        } else {
            format!("{v}")
        }
    };
    let mut rows = Vec::new();
    for (line, twin) in ROM_TABLE.iter().zip(twin) {
        for k in 0..2 {
            rows.push(Row::new(
                &format!(
                    "{} {} (human {}{}{})",
                    line.movement,
                    line.directions[k],
                    fmt(line.human[k]),
                    if line.unit == "°" { "" } else { " " },
                    line.unit
                ),
                line.unit,
                Some(line.device[k]),
                twin[k],
            ));
        }
    }

    // GH translations: human range (rectangle), thesis disc, twin's usable boundary.
    let [(hp, hr), (he, hd)] = [
        (ROM_TABLE[0].human[0], ROM_TABLE[0].human[1]),
        (ROM_TABLE[1].human[0], ROM_TABLE[1].human[1]),
    ];
    let human = Series {
        name: "human range (000 Table 4.1)".into(),
        x_unit: "mm".into(),
        y_unit: "mm".into(),
        x: vec![-hr, hp, hp, -hr, -hr],
        y: vec![-hd, -hd, he, he, -hd],
    };
    let plot = Plot {
        title: "GH centre translations: protraction (+x) / retraction, elevation (+z) / depression"
            .into(),
        kind: "xy".into(),
        series: vec![
            human,
            circle_mm(
                "thesis: 120 mm each way (240 mm disc)".into(),
                ROM_TABLE[0].device[0],
            ),
            path_mm(
                "twin: usable workspace, θ = 0°".into(),
                &boundary(&g, 0.0, false),
            ),
        ],
    };

    let mut data = ExperimentData::default();
    record_geometry(&mut data, &g);
    record(&mut data, "elbow_flexion_limit_deg", elbow_limit);
    data.plots.push(plot);
    Ok(ExperimentResult {
        experiment: "rom".into(),
        rows,
        data,
    })
}
