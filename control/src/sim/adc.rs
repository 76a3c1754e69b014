//! What a real converter does to a reading: it reports whole steps of its resolution.
//!
//! The simulated force/torque channels go through [`quantise_forces`] at the resolution of
//! their [`ForceChannelSpec`] (encoders quantise angles with `quantize_angle`).

use crate::device::ForceChannelSpec;

/// `value` rounded to the nearest whole multiple of `lsb`, halves away from zero (a reading of
/// 0.15 at 0.1 is 0.2, −0.15 is −0.2): `k as f64 * lsb` computed as `(value / lsb).round() *
/// lsb`, so equal inputs give bit-equal outputs (the telemetry codec stores such readings as
/// their `k`). A count of zero reads +0, never −0 (a converter has no signed zero). NaN and ±∞
/// pass through, and so does everything when `lsb` is not a positive finite number (no
/// converter to model).
pub fn quantise(value: f64, lsb: f64) -> f64 {
    if !(lsb > 0.0 && lsb.is_finite() && value.is_finite()) {
        return value;
    }
    // `+ 0.0` turns −0 into +0 and changes nothing else.
    (value / lsb).round() * lsb + 0.0
}

/// Quantises `force[c]` at `channels[c].resolution` for every channel (no allocation).
pub fn quantise_forces(force: &mut [f64], channels: &[ForceChannelSpec]) {
    for (f, spec) in force.iter_mut().zip(channels) {
        *f = quantise(*f, spec.resolution);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_to_the_nearest_step_halves_away_from_zero() {
        assert_eq!(quantise(0.04, 0.1), 0.0);
        assert_eq!(quantise(0.06, 0.1), 0.1);
        assert_eq!(quantise(0.25, 0.5), 0.5);
        assert_eq!(quantise(-0.25, 0.5), -0.5);
        assert_eq!(quantise(12.34, 0.1), 123.0 * 0.1);
        assert_eq!(quantise(-0.004, 0.00265), -2.0 * 0.00265);
        assert_eq!(
            quantise(-0.001, 0.1).to_bits(),
            0.0f64.to_bits(),
            "+0, not −0"
        );
    }

    #[test]
    fn a_reading_on_the_grid_stays_put_and_non_finite_passes_through() {
        for k in -1000..1000 {
            let v = k as f64 * 0.00265;
            assert_eq!(quantise(v, 0.00265), v, "k = {k}");
        }
        assert!(quantise(f64::NAN, 0.1).is_nan());
        assert_eq!(quantise(f64::INFINITY, 0.1), f64::INFINITY);
        assert_eq!(quantise(0.123, 0.0), 0.123);
        assert_eq!(quantise(0.123, f64::NAN), 0.123);
    }

    #[test]
    fn every_channel_at_its_own_resolution() {
        let channels = crate::device::DeviceModel::AssistOnArm.force_channels();
        let mut force = [0.123_456; crate::sample::MAX_FORCES];
        quantise_forces(&mut force, channels);
        for (f, spec) in force.iter().zip(channels) {
            let k = f / spec.resolution;
            assert!((k - k.round()).abs() < 1e-9, "{}: {f}", spec.name);
            assert!((f - 0.123_456).abs() <= spec.resolution / 2.0 + 1e-12);
        }
        assert_eq!(
            force[channels.len()],
            0.123_456,
            "beyond the channels untouched"
        );
    }
}
