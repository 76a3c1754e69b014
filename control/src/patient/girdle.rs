//! Scapulohumeral rhythm: the shoulder girdle's GH-centre set-point as a function of humeral
//! elevation (model in [`super::params::GirdleParams`]).

use super::params::GirdleParams;

/// Smooth ramp `w ln(1 + e^{x/w})` and its derivative (the logistic function).
fn softplus(x: f64, w: f64) -> (f64, f64) {
    let u = x / w;
    if u > 30.0 {
        (x, 1.0)
    } else {
        (w * u.exp().ln_1p(), 1.0 / (1.0 + (-u).exp()))
    }
}

/// Scapular upward rotation for humeral elevation `elevation_rad`, rad, and its derivative.
pub(crate) fn scapular_rotation(g: &GirdleParams, elevation_rad: f64) -> (f64, f64) {
    let (r, dr) = softplus(elevation_rad - g.setting_phase_rad, g.setting_smoothing_rad);
    let k = 1.0 / (1.0 + g.sh_ratio);
    (r * k, dr * k)
}

/// Girdle set-point `[x, z]` of the GH centre relative to its rest position (m; x anterior,
/// z up) at humeral elevation `elevation_rad`, and its derivative with respect to the
/// elevation (m/rad).
pub(crate) fn target(g: &GirdleParams, elevation_rad: f64) -> ([f64; 2], [f64; 2]) {
    let (beta, dbeta) = scapular_rotation(g, elevation_rad);
    let (se, ce) = (g.clavicle_elevation_per_rotation * beta).sin_cos();
    let (sp, cp) = (g.clavicle_protraction_per_rotation * beta).sin_cos();
    let r = g.clavicle_radius_m;
    let x = r * ce * sp;
    let z = r * se;
    let dx = r
        * (-se * g.clavicle_elevation_per_rotation * sp
            + ce * cp * g.clavicle_protraction_per_rotation)
        * dbeta;
    let dz = r * ce * g.clavicle_elevation_per_rotation * dbeta;
    ([x, z], [dx, dz])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_matches_finite_difference() {
        let g = GirdleParams::default();
        for e in [-0.5, 0.3, 0.52, 0.6, 1.5, 2.6] {
            let h = 1e-6;
            let (p1, _) = target(&g, e + h);
            let (p0, _) = target(&g, e - h);
            let (_, d) = target(&g, e);
            for k in 0..2 {
                approx::assert_abs_diff_eq!((p1[k] - p0[k]) / (2.0 * h), d[k], epsilon = 1e-7);
            }
        }
    }
}
