//! Schmidt-coupling elbow of AssistOn-Arm (000 §2.3.2, kinematics.md §2).
//!
//! The coupling is a planar 3-DoF parallel mechanism between the input disk I (rotated by the
//! elbow motor through `alpha_3`) and the output body H: H rotates by the same `alpha_3` and
//! translates by `(y_e, z_e)` in the plane of the coupling. The two link groups (all links of
//! a group are parallel) have lengths `c3` and `c4` and point along the angles `sigma_1`,
//! `sigma_2`.
//!
//! # Equations (derived here; the PDF text of 000 is partly garbled)
//!
//! The loop equation (13) is `c1 i2 + c3 a2 + c4 b2 − c2 h2 − y_e l2 − z_e l3 = 0`, where
//! `c1 i2` and `c2 h2` are the fixed offsets of the points Ξ (on I) and E (on H). Because I and
//! H always have the same orientation, `i2 = h2`, so the loop gives
//!
//! ```text
//! y_e = c3 cos sigma_1 + c4 cos sigma_2 − y_c        (14)
//! z_e = c3 sin sigma_1 + c4 sin sigma_2              (15)
//! ```
//!
//! with the constant `y_c = c2 − c1`. The printed (14)–(15) take `c1 = c2` (`y_c = 0`); that
//! would put the folded singular configuration (`sigma_2 = sigma_1 + pi`, `y_e = z_e = 0` when
//! `c3 = c4`) at the *centre* of the working circle. Here `(y_e, z_e)` are measured from the
//! centre of the 48 mm working circle (as the `elbow_y_m` / `elbow_z_m` DoF ranges of the
//! device description, ±24 mm, assume) and the fixed points are placed so that this centre
//! is the middle of the reachable annulus: `y_c = max(c3, c4)` ([`centre_offset_m`]).
//!
//! The reachable set of `(y_e + y_c, z_e)` is the annulus `|c3 − c4| ≤ r ≤ c3 + c4`; its two
//! boundary circles are the singular configurations (`sin(sigma_2 − sigma_1) = 0`, links
//! folded or stretched). The working circle of radius `rho` centred at `y_c` lies inside the
//! annulus iff `rho ≤ min(c3, c4)`, touching the singular circles when equal.
//!
//! Jacobian (19) with the link lengths `c3`, `c4` (the print's `c1`, `c2` are a typo), rows
//! `(y_e, z_e, alpha_3)`, columns `(sigma_1, sigma_2, alpha_3)`:
//!
//! ```text
//! [ −c3 sin sigma_1   −c4 sin sigma_2   0 ]
//! [  c3 cos sigma_1    c4 cos sigma_2   0 ]
//! [  0                 0                1 ]
//! ```
//!
//! `det = c3 c4 sin(sigma_2 − sigma_1)`.
//!
//! # Default geometry
//!
//! `c3 = c4 = 25 mm`, working circle radius 24 mm (48 mm diameter, 000 §3.1.1): the annulus
//! is `0 ≤ r ≤ 50 mm`, so both singular circles (the point `r = 0` and the circle `r = 50 mm`)
//! lie 1 mm beyond the working circle, which the mechanical stops exclude (000 §2.2.2). Equal
//! lengths give the widest annulus for the given total length and the symmetric home
//! `sigma = (−60°, +60°)` at the centre.
//!
//! # Inverse branch
//!
//! The inverse returns the branch `sigma_2 − sigma_1 ∈ (0, pi)` (positive determinant), both
//! angles wrapped to `(−pi, pi]`.

use nalgebra::Matrix3;

use super::KinematicsError;
use super::rrp3::wrap_pi;

/// Geometry of the Schmidt coupling (000 §2.3.2, §3.1.1).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SchmidtGeometry {
    /// Length of the first link group (body A, angle `sigma_1`), m (default 0.025).
    pub c3_m: f64,
    /// Length of the second link group (body B, angle `sigma_2`), m (default 0.025).
    pub c4_m: f64,
    /// Radius of the working circle of `(y_e, z_e)` around its centre, m (default 0.024: the
    /// 48 mm diameter of 000 §3.1.1). Must not exceed `min(c3, c4)`.
    pub workspace_radius_m: f64,
}

impl Default for SchmidtGeometry {
    fn default() -> Self {
        Self {
            c3_m: 0.025,
            c4_m: 0.025,
            workspace_radius_m: 0.024,
        }
    }
}

/// Output of the coupling: translation of H relative to I (from the working-circle centre)
/// and the common rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SchmidtPose {
    /// Translation along `l_2`, m.
    pub y_m: f64,
    /// Translation along `l_3`, m.
    pub z_m: f64,
    /// Rotation of I and H (elbow flexion), rad.
    pub alpha3_rad: f64,
}

/// Offset `y_c` of the working-circle centre from the link origin along `l_2`, m:
/// `max(c3, c4)`, the middle of the reachable annulus (see the module docs).
pub fn centre_offset_m(g: &SchmidtGeometry) -> f64 {
    g.c3_m.max(g.c4_m)
}

/// Checks the geometry: finite, positive link lengths, and a working circle that fits in the
/// non-singular annulus (`0 < workspace_radius_m ≤ min(c3, c4)`).
pub fn check_geometry(g: &SchmidtGeometry) -> Result<(), KinematicsError> {
    for (value, field) in [
        (g.c3_m, "c3_m"),
        (g.c4_m, "c4_m"),
        (g.workspace_radius_m, "workspace_radius_m"),
    ] {
        if !value.is_finite() {
            return Err(KinematicsError::NonFinite { field });
        }
        if value <= 0.0 {
            return Err(KinematicsError::InvalidGeometry { field });
        }
    }
    if g.workspace_radius_m > g.c3_m.min(g.c4_m) {
        return Err(KinematicsError::InvalidGeometry {
            field: "workspace_radius_m",
        });
    }
    Ok(())
}

fn check_sigma(sigma_rad: [f64; 2], alpha3_rad: f64) -> Result<(), KinematicsError> {
    if !sigma_rad[0].is_finite() {
        return Err(KinematicsError::NonFinite {
            field: "sigma_rad[0]",
        });
    }
    if !sigma_rad[1].is_finite() {
        return Err(KinematicsError::NonFinite {
            field: "sigma_rad[1]",
        });
    }
    if !alpha3_rad.is_finite() {
        return Err(KinematicsError::NonFinite {
            field: "alpha3_rad",
        });
    }
    Ok(())
}

/// Checks that `(y, z)` lies in the working circle.
pub fn check_workspace(g: &SchmidtGeometry, y_m: f64, z_m: f64) -> Result<(), KinematicsError> {
    if !y_m.is_finite() {
        return Err(KinematicsError::NonFinite { field: "y_m" });
    }
    if !z_m.is_finite() {
        return Err(KinematicsError::NonFinite { field: "z_m" });
    }
    let r = y_m.hypot(z_m);
    if r > g.workspace_radius_m {
        return Err(KinematicsError::OutsideWorkspace {
            quantity: "Schmidt coupling translation from the working-circle centre",
            value: r,
            min: 0.0,
            max: g.workspace_radius_m,
            unit: "m",
        });
    }
    Ok(())
}

/// Forward kinematics, eqs. (14)–(15) with the centre offset (module docs).
///
/// Fails with [`KinematicsError::OutsideWorkspace`] when `(y, z)` leaves the working circle
/// and [`KinematicsError::NonFinite`] for NaN/infinite input. Allocation-free.
pub fn forward(
    g: &SchmidtGeometry,
    sigma_rad: [f64; 2],
    alpha3_rad: f64,
) -> Result<SchmidtPose, KinematicsError> {
    check_geometry(g)?;
    check_sigma(sigma_rad, alpha3_rad)?;
    let (s1, c1) = sigma_rad[0].sin_cos();
    let (s2, c2) = sigma_rad[1].sin_cos();
    let y_m = g.c3_m * c1 + g.c4_m * c2 - centre_offset_m(g);
    let z_m = g.c3_m * s1 + g.c4_m * s2;
    check_workspace(g, y_m, z_m)?;
    Ok(SchmidtPose {
        y_m,
        z_m,
        alpha3_rad,
    })
}

/// Jacobian `d(y, z, alpha3)/d(sigma1, sigma2, alpha3)`, eq. (19) with `c3`, `c4`.
///
/// No workspace check (the matrix exists everywhere; it is singular where
/// `sin(sigma_2 − sigma_1) = 0`, outside the working circle). Allocation-free.
pub fn jacobian(
    g: &SchmidtGeometry,
    sigma_rad: [f64; 2],
    alpha3_rad: f64,
) -> Result<Matrix3<f64>, KinematicsError> {
    check_geometry(g)?;
    check_sigma(sigma_rad, alpha3_rad)?;
    let (s1, c1) = sigma_rad[0].sin_cos();
    let (s2, c2) = sigma_rad[1].sin_cos();
    Ok(Matrix3::new(
        -g.c3_m * s1,
        -g.c4_m * s2,
        0.0,
        g.c3_m * c1,
        g.c4_m * c2,
        0.0,
        0.0,
        0.0,
        1.0,
    ))
}

/// Distance from the singular configurations, dimensionless in `[0, 1]`:
/// `|sin(sigma_2 − sigma_1)| = |det J| / (c3 c4)` (1 with the links perpendicular, 0 folded or
/// stretched).
pub fn singularity_distance(sigma_rad: [f64; 2]) -> f64 {
    (sigma_rad[1] - sigma_rad[0]).sin().abs()
}

/// Inverse kinematics: link angles for a translation inside the working circle.
///
/// Branch `sigma_2 − sigma_1 ∈ (0, pi)`, angles in `(−pi, pi]` (module docs). With
/// `p = (y + y_c, z)` and `r = |p|`, the law of cosines gives
/// `cos(sigma_2 − sigma_1) = (r² − c3² − c4²) / (2 c3 c4)`, then
/// `sigma_1 = atan2(p) − atan2(c4 sin beta, c3 + c4 cos beta)`, `sigma_2 = sigma_1 + beta`.
pub fn inverse(g: &SchmidtGeometry, pose: &SchmidtPose) -> Result<[f64; 2], KinematicsError> {
    check_geometry(g)?;
    check_workspace(g, pose.y_m, pose.z_m)?;
    if !pose.alpha3_rad.is_finite() {
        return Err(KinematicsError::NonFinite {
            field: "alpha3_rad",
        });
    }
    let (c3, c4) = (g.c3_m, g.c4_m);
    let py = pose.y_m + centre_offset_m(g);
    let pz = pose.z_m;
    let r2 = py * py + pz * pz;
    let cos_beta = (r2 - c3 * c3 - c4 * c4) / (2.0 * c3 * c4);
    // Inside the working circle |cos beta| ≤ 1 holds analytically; clamp rounding only.
    if !(-1.0 - 1e-12..=1.0 + 1e-12).contains(&cos_beta) {
        return Err(KinematicsError::NoSolution {
            what: "the Schmidt links cannot reach this translation",
        });
    }
    let cos_beta = cos_beta.clamp(-1.0, 1.0);
    let sin_beta = (1.0 - cos_beta * cos_beta).sqrt();
    let sigma1 = pz.atan2(py) - (c4 * sin_beta).atan2(c3 + c4 * cos_beta);
    let beta = sin_beta.atan2(cos_beta);
    Ok([wrap_pi(sigma1), wrap_pi(sigma1 + beta)])
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn centre_is_the_symmetric_home() {
        let g = SchmidtGeometry::default();
        let s = inverse(
            &g,
            &SchmidtPose {
                y_m: 0.0,
                z_m: 0.0,
                alpha3_rad: 0.0,
            },
        )
        .unwrap();
        assert_abs_diff_eq!(s[0], -60f64.to_radians(), epsilon = 1e-12);
        assert_abs_diff_eq!(s[1], 60f64.to_radians(), epsilon = 1e-12);
    }

    #[test]
    fn default_geometry_is_valid_and_singularities_are_beyond_the_circle() {
        let g = SchmidtGeometry::default();
        check_geometry(&g).unwrap();
        let yc = centre_offset_m(&g);
        // Inner singular point r = |c3 − c4| and outer circle r = c3 + c4, seen from the centre.
        let inner = ((g.c3_m - g.c4_m).abs() - yc).abs();
        let outer = g.c3_m + g.c4_m - yc;
        assert!(inner > g.workspace_radius_m && outer > g.workspace_radius_m);
    }
}
