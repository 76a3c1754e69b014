//! Smooth profiles: no step in position, velocity or acceleration at their ends.

/// Quintic smoothstep `10u³ − 15u⁴ + 6u⁵` for `u` clamped to [0, 1]: value, first and second
/// derivative vanish at both ends except the value at 1.
pub fn quintic(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

/// Derivative of [`quintic`] with respect to `u` (0 outside [0, 1]).
pub fn quintic_derivative(u: f64) -> f64 {
    if !(0.0..=1.0).contains(&u) {
        return 0.0;
    }
    30.0 * u * u * (1.0 - u) * (1.0 - u)
}

/// Cubic smoothstep `3u² − 2u³` (C¹) for `u` clamped to [0, 1].
pub fn cubic(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn ends_and_derivative() {
        assert_abs_diff_eq!(quintic(0.0), 0.0, epsilon = 1e-15);
        assert_abs_diff_eq!(quintic(1.0), 1.0, epsilon = 1e-15);
        assert_abs_diff_eq!(quintic(0.5), 0.5, epsilon = 1e-15);
        assert_abs_diff_eq!(quintic_derivative(0.0), 0.0, epsilon = 1e-15);
        assert_abs_diff_eq!(quintic_derivative(1.0), 0.0, epsilon = 1e-15);
        // Peak slope 1.875 at u = 0.5.
        assert_abs_diff_eq!(quintic_derivative(0.5), 1.875, epsilon = 1e-12);
        for k in 1..100 {
            let u = k as f64 / 100.0;
            let h = 1e-6;
            let fd = (quintic(u + h) - quintic(u - h)) / (2.0 * h);
            assert_abs_diff_eq!(quintic_derivative(u), fd, epsilon = 1e-8);
        }
        assert_abs_diff_eq!(cubic(0.5), 0.5, epsilon = 1e-15);
    }
}
