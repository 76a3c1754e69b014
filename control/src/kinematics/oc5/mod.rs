//! Overconstrained 5-DoF double-spherical manipulator (001 Ch. 2–4, kinematics.md §5).

/// Thesis geometry of the overconstrained 5-DoF manipulator (kinematics.md §5, 001 §4).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Oc5Geometry {
    /// Upper 3-RRR legs, first link angle, rad (85°).
    pub upper_alpha1_rad: f64,
    /// Upper 3-RRR legs, second link angle, rad (95°).
    pub upper_alpha2_rad: f64,
    /// Bottom 3-RRRR legs, link angles gamma1..3, rad (85°, 95°, 35°).
    pub bottom_gamma_rad: [f64; 3],
    /// Bottom base angles kappa, rad (120°, 110°, 220°).
    pub bottom_kappa_rad: [f64; 3],
    /// Bottom base angles epsilon, rad (−180°, −160°, −200°).
    pub bottom_epsilon_rad: [f64; 3],
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

impl Default for Oc5Geometry {
    /// The thesis geometry (001 §4).
    fn default() -> Self {
        Self {
            upper_alpha1_rad: deg(85.0),
            upper_alpha2_rad: deg(95.0),
            bottom_gamma_rad: [deg(85.0), deg(95.0), deg(35.0)],
            bottom_kappa_rad: [deg(120.0), deg(110.0), deg(220.0)],
            bottom_epsilon_rad: [deg(-180.0), deg(-160.0), deg(-200.0)],
        }
    }
}
