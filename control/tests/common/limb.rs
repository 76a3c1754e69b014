//! What a stop does to the limb, measured on the samples the runtime produced.

use exoarm_control::Sample;
use exoarm_control::device::{DeviceDescription, DeviceModel, DofKind, assiston};

/// Control period of the benches, s.
const DT_S: f64 = 1e-3;
/// Speeds are measured over this window (encoder quantisation and the Bowden backlash make
/// single-tick differences noisy), s.
const SPEED_WINDOW_S: f64 = 0.01;

/// The joints of the limb each device moves: (DoF index, display name, is an angle).
fn limb_joints(model: DeviceModel) -> Vec<(usize, &'static str, bool)> {
    let d = DeviceDescription::for_model(model);
    d.dofs
        .iter()
        .enumerate()
        .filter(|(i, spec)| {
            // The 3RRP's arm angles are motor angles, not the limb's.
            !(model == DeviceModel::AssistOnArm
                && [assiston::Q1, assiston::Q2, assiston::Q3].contains(i))
                && (spec.kind == DofKind::Actuated || d.is_derived(*i))
        })
        .map(|(i, spec)| (i, spec.name, spec.unit == "rad"))
        .collect()
}

/// Per limb joint: (name, peak speed in °/s or mm/s, largest displacement from the first
/// sample in ° or mm). Samples without a reading (a sensor fault) are skipped.
pub fn limb_motion(model: DeviceModel, samples: &[Sample]) -> Vec<(&'static str, f64, f64)> {
    limb_motion_from(model, &samples[0], samples)
}

/// [`limb_motion`] with the displacement measured from `origin` (e.g. the last sample before
/// a fault), the speeds from `samples` (one control period apart).
pub fn limb_motion_from(
    model: DeviceModel,
    origin: &Sample,
    samples: &[Sample],
) -> Vec<(&'static str, f64, f64)> {
    let w = (SPEED_WINDOW_S / DT_S).round() as usize;
    limb_joints(model)
        .into_iter()
        .map(|(i, name, angle)| {
            let scale = if angle {
                180.0 / std::f64::consts::PI
            } else {
                1000.0
            };
            let p: Vec<f64> = samples
                .iter()
                .map(|s| s.position[i] * scale)
                .filter(|x| x.is_finite())
                .collect();
            if p.is_empty() {
                return (name, f64::NAN, f64::NAN);
            }
            let peak_speed = p
                .windows(w + 1)
                .map(|x| (x[w] - x[0]).abs() / SPEED_WINDOW_S)
                .fold(0.0, f64::max);
            let from = origin.position[i] * scale;
            let from = if from.is_finite() { from } else { p[0] };
            let displacement = p.iter().map(|x| (x - from).abs()).fold(0.0, f64::max);
            (name, peak_speed, displacement)
        })
        .collect()
}

/// The fastest and the farthest-moved joint: (name, °/s or mm/s, name, ° or mm).
pub fn worst(motion: &[(&'static str, f64, f64)]) -> (String, f64, String, f64) {
    let s = motion.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    let d = motion.iter().max_by(|a, b| a.2.total_cmp(&b.2)).unwrap();
    (s.0.to_string(), s.1, d.0.to_string(), d.2)
}
