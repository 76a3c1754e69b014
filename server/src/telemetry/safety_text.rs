//! Safety events in words a therapist reads: what happened, to which joint (its anatomical
//! name), the measured value and the limit, in the units of the dashboard (degrees, mm, N,
//! N·m, ms) — built from the loop's event (its static detail and [`Measured`]) outside the
//! loop thread.

use exoarm_control::device::DeviceDescription;
use exoarm_control::runtime::{Measured, Quantity, SafetyKind};

/// The anatomical (or, for the mechanism's own joints, the device's) name of a DoF.
pub fn joint_name(dof: &str) -> &str {
    joint_label(dof).unwrap_or(dof)
}

/// The anatomical name of a DoF the devices have, if it is one.
fn joint_label(dof: &str) -> Option<&'static str> {
    Some(match dof {
        "abduction_rad" | "shoulder_abduction_rad" => "shoulder horizontal abduction/adduction",
        "flexion_rad" | "shoulder_flexion_rad" => "shoulder flexion/extension",
        "gh_x_m" => "scapular protraction/retraction",
        "gh_z_m" => "scapular elevation/depression",
        "slider_m" => "the abduction slider",
        "rrp_q1_rad" => "shoulder mechanism arm 1",
        "rrp_q2_rad" => "shoulder mechanism arm 2",
        "rrp_q3_rad" => "shoulder mechanism arm 3",
        "ie_rotation_rad" => "shoulder internal/external rotation",
        "elbow_rad" => "elbow flexion/extension",
        "elbow_y_m" => "elbow alignment (forward/back)",
        "elbow_z_m" => "elbow alignment (up/down)",
        "pronation_rad" => "forearm pronation/supination",
        "wrist_flexion_rad" => "wrist flexion/extension",
        "wrist_deviation_rad" => "wrist radial/ulnar deviation",
        _ => return None,
    })
}

/// The event's headline, as the dashboard shows it.
pub fn kind_name(kind: SafetyKind) -> &'static str {
    match kind {
        SafetyKind::PositionLimit => "Range limit",
        SafetyKind::VelocityLimit => "Speed limit",
        SafetyKind::TorqueLimit => "Motor torque limit",
        SafetyKind::ForceLimit => "Force limit",
        SafetyKind::SensorFault => "Sensor fault",
        SafetyKind::Estop => "Emergency stop",
        SafetyKind::ProtectiveStop => "Protective stop",
        SafetyKind::LoopOverrun => "Control loop late",
        SafetyKind::Deadman => "Tablet connection lost",
        SafetyKind::ActuatorFault => "Drive fault",
        SafetyKind::RecordingFailed => "Recording failed",
    }
}

/// An SI value in the dashboard's unit: degrees for angles, mm for lengths.
fn shown(value: f64, angle: bool) -> String {
    if angle {
        format!("{:.1}°", value.to_degrees())
    } else {
        format!("{:.1} mm", value * 1000.0)
    }
}

fn speed(value: f64, angle: bool) -> String {
    if angle {
        format!("{:.0}°/s", value.to_degrees())
    } else {
        format!("{:.0} mm/s", value * 1000.0)
    }
}

/// `"<headline>: <what was measured>"`; without a measurement, the loop's own detail.
pub fn describe(
    description: &DeviceDescription,
    kind: SafetyKind,
    detail: &str,
    measured: Option<&Measured>,
) -> String {
    let Some(m) = measured else {
        return format!("{}: {detail}", kind_name(kind));
    };
    let dof = |i: u8| description.dofs.get(i as usize);
    let what = match m.quantity {
        Quantity::Position(i)
        | Quantity::Tracking(i)
        | Quantity::EncoderStep(i)
        | Quantity::Speed(i)
            if dof(i).is_none() =>
        {
            detail.to_owned()
        }
        Quantity::Position(i) => {
            let spec = dof(i).unwrap();
            let angle = spec.unit == "rad";
            format!(
                "{} reached {}, beyond its allowed range ({} .. {}; stopped at {})",
                capitalised(joint_name(spec.name)),
                shown(m.value, angle),
                shown(spec.min, angle),
                shown(spec.max, angle),
                shown(m.limit, angle),
            )
        }
        Quantity::Tracking(i) => {
            let spec = dof(i).unwrap();
            let angle = spec.unit == "rad";
            format!(
                "{} lagged {} behind the device's movement (limit {})",
                capitalised(joint_name(spec.name)),
                shown(m.value, angle),
                shown(m.limit, angle),
            )
        }
        Quantity::EncoderStep(i) => {
            let spec = dof(i).unwrap();
            let angle = spec.unit == "rad";
            format!(
                "the {} position reading jumped {} in one control cycle (at most {} is possible)",
                joint_name(spec.name),
                shown(m.value, angle),
                shown(m.limit, angle),
            )
        }
        Quantity::Speed(i) => {
            let spec = dof(i).unwrap();
            let angle = spec.unit == "rad";
            format!(
                "{} moved at {}; the limit is {}",
                capitalised(joint_name(spec.name)),
                speed(m.value, angle),
                speed(m.limit, angle),
            )
        }
        Quantity::GhSpeed => format!(
            "the shoulder (GH) centre moved at {}; the limit is {}",
            speed(m.value, false),
            speed(m.limit, false),
        ),
        Quantity::InteractionForce => format!(
            "the force between arm and device at the shoulder reached {:.0} N; the limit is {:.0} N",
            m.value, m.limit
        ),
        Quantity::InteractionTorque => format!(
            "the torque between arm and device at the shoulder reached {:.1} N·m; the limit is {:.1} N·m",
            m.value, m.limit
        ),
        Quantity::ForceChannel(c) => match description.force_channels.get(c as usize) {
            Some(ch) => format!(
                "the {} reading is at its full scale ({:.1} {}): the force on the arm can no longer be measured",
                force_channel_name(ch.name),
                m.limit,
                if ch.unit == "n" { "N" } else { "N·m" },
            ),
            None => detail.to_owned(),
        },
        Quantity::HeartbeatGap => format!(
            "no signal from the therapist's tablet for {:.0} ms (the limit is {:.0} ms); the arm is held",
            m.value * 1000.0,
            m.limit * 1000.0
        ),
        Quantity::LateTicks => format!(
            "the control loop ran late {:.0} cycles in a row (the limit is {:.0})",
            m.value, m.limit
        ),
    };
    format!("{}: {what}", kind_name(kind))
}

fn force_channel_name(channel: &str) -> String {
    match channel {
        "ee_fx_n" => "shoulder force sensor (forward/back)".into(),
        "ee_fz_n" => "shoulder force sensor (up/down)".into(),
        "ee_ty_nm" => "shoulder torque sensor".into(),
        "handle_pronation_nm" => "handle torque sensor (pronation/supination)".into(),
        "handle_wrist_flexion_nm" => "handle torque sensor (wrist flexion/extension)".into(),
        "handle_wrist_deviation_nm" => "handle torque sensor (wrist deviation)".into(),
        // `motor_<dof>_nm`: a drive's torque reading, named by the joint it moves.
        other => match other
            .strip_prefix("motor_")
            .and_then(|d| d.strip_suffix("_nm"))
        {
            Some(q) if q.starts_with('q') => {
                format!("shoulder mechanism motor {} torque reading", &q[1..])
            }
            Some(dof) => match joint_label(&format!("{dof}_rad")) {
                Some(joint) => format!("{joint} motor torque reading"),
                None => "motor torque reading".into(),
            },
            None => "force/torque".into(),
        },
    }
}

fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map_or_else(String::new, |f| f.to_uppercase().chain(c).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use exoarm_control::device::{DeviceModel, assiston};

    #[test]
    fn a_speed_limit_names_the_joint_and_both_figures_in_degrees() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let m = Measured {
            quantity: Quantity::Speed(assiston::ELBOW as u8),
            value: 100f64.to_radians(),
            limit: 86f64.to_radians(),
        };
        assert_eq!(
            describe(
                &d,
                SafetyKind::VelocityLimit,
                "elbow_rad moves faster",
                Some(&m)
            ),
            "Speed limit: Elbow flexion/extension moved at 100°/s; the limit is 86°/s"
        );
    }

    #[test]
    fn a_position_limit_shows_the_range_in_mm_and_a_deadman_in_ms() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let m = Measured {
            quantity: Quantity::Position(assiston::GH_Z as u8),
            value: -0.0562,
            limit: -0.055,
        };
        assert_eq!(
            describe(&d, SafetyKind::PositionLimit, "", Some(&m)),
            "Range limit: Scapular elevation/depression reached -56.2 mm, beyond its allowed range (-50.0 mm .. 30.0 mm; stopped at -55.0 mm)"
        );
        let m = Measured {
            quantity: Quantity::HeartbeatGap,
            value: 0.501,
            limit: 0.5,
        };
        let text = describe(&d, SafetyKind::Deadman, "", Some(&m));
        assert_eq!(
            text,
            "Tablet connection lost: no signal from the therapist's tablet for 501 ms (the limit is 500 ms); the arm is held"
        );
        // No code names on screen.
        assert!(!text.contains('_'), "{text}");
    }
}
