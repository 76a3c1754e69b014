//! Backdrivability of the assembled device (000 Table 4.8): the force or torque a person
//! must apply to move each actuated DoF with the motors off.
//!
//! Procedure (one fresh twin per DoF and direction): drives disabled, the springs hooked up,
//! 0.3 s to settle, then a test body ([`ForceBody`]) applies a slowly increasing generalized
//! force `±rate · t` on that DoF alone — on the 3RRP through its end effector (`gh_x`,
//! `gh_z`, `flexion`), on the joints at the joint side (the elbow through its link, so the
//! Bowden backlash is crossed before the motor side follows). Breakaway is the applied load
//! when the encoder-measured position (3RRP: forward kinematics of the motor encoders, elbow:
//! the motor encoder — the sensors the thesis had) has left its starting value by more than
//! the detection threshold.
//!
//! What the thesis measured: "the forces-torques that a human subject needs to implement to
//! drive the system passively ... under passive gravity compensation". A constant load on a
//! DoF (the uncompensated 0.7 kg of the 3RRP end effector on `gh_z`, the spring residual on
//! `flexion` and on the elbow at 90°) makes the two directions differ by twice that load;
//! their mean is the friction a person feels with the weight carried, which is what the table
//! reports. `direction` = `positive` or `negative` reports one direction instead (lifting the
//! end effector then needs friction + weight).

use super::rig::{self, ForceBody, Rig, RigCommand};
use super::{ExperimentData, ExperimentError, ExperimentParams, ExperimentResult, Row, number};
use crate::device::assiston;
use crate::sample::MAX_DOFS;
use crate::sim::AssistOnArmSim;
use crate::sim::assiston_plant::AssistOnArmParams;

/// One row of Table 4.8: (name, DoF, thesis value, unit, translational).
const ROWS: [(&str, usize, f64, &str, bool); 6] = [
    (
        "abduction joint backdrive torque",
        assiston::ABDUCTION,
        5.58,
        "N·m",
        false,
    ),
    (
        "3RRP horizontal backdrive force",
        assiston::GH_X,
        10.67,
        "N",
        true,
    ),
    (
        "3RRP vertical backdrive force",
        assiston::GH_Z,
        10.02,
        "N",
        true,
    ),
    (
        "3RRP rotation backdrive torque",
        assiston::FLEXION,
        2.56,
        "N·m",
        false,
    ),
    (
        "internal/external rotation backdrive torque",
        assiston::IE_ROTATION,
        0.43,
        "N·m",
        false,
    ),
    (
        "elbow backdrive torque",
        assiston::ELBOW,
        3.32,
        "N·m",
        false,
    ),
];

const KEYS: [&str; 9] = [
    "guided",
    "ramp_rate_n_per_s",
    "ramp_rate_nm_per_s",
    "detect_m",
    "detect_rad",
    "direction",
    "springs",
    "assembled",
    "seed",
];

/// Settling time before the ramp starts, s.
const SETTLE_S: f64 = 0.3;

/// One ramp: the breakaway load (N or N·m) and the load–displacement curve.
struct Ramp {
    breakaway: f64,
    load: Vec<f64>,
    displacement: Vec<f64>,
}

/// Guide of the 3RRP task DoFs not under test (a hand on the end effector moving it along one
/// DoF): stiffness N/m, damping N·s/m; N·m/rad, N·m·s/rad for the rotation. Stiff enough that
/// the guided DoFs stay within 0.1 mm / 0.01° under the ~10 N of friction reaction (and
/// critically damped on the assembled inertia), soft enough for the 1 ms integration.
const GUIDE_N_PER_M: f64 = 2.0e5;
const GUIDE_N_S_PER_M: f64 = 2.0e3;
const GUIDE_NM_PER_RAD: f64 = 2.0e3;
const GUIDE_NM_S_PER_RAD: f64 = 100.0;

/// One ramp's set-up.
#[derive(Debug, Clone, Copy)]
struct RampSpec {
    dof: usize,
    sign: f64,
    rate: f64,
    threshold: f64,
    max_load: f64,
    guided: bool,
}

fn ramp(device: AssistOnArmParams, seed: u64, spec: RampSpec) -> Ramp {
    let RampSpec {
        dof,
        sign,
        rate,
        threshold,
        max_load,
        guided,
    } = spec;
    let task = [assiston::GH_X, assiston::GH_Z, assiston::FLEXION];
    let guide_dofs = task.contains(&dof) && guided;
    let push = move |state: &crate::sim::BodyState, out: &mut [f64; MAX_DOFS]| {
        out[dof] = sign * rate * (state.t_s - SETTLE_S).max(0.0);
        if guide_dofs {
            for &g in &task {
                if g == dof {
                    continue;
                }
                let (k, d) = if g == assiston::FLEXION {
                    (GUIDE_NM_PER_RAD, GUIDE_NM_S_PER_RAD)
                } else {
                    (GUIDE_N_PER_M, GUIDE_N_S_PER_M)
                };
                out[g] = -k * state.position[g] - d * state.velocity[g];
            }
        }
    };
    let body = ForceBody::new(push, [0.0; MAX_DOFS]);
    let sim = AssistOnArmSim::with_device_params(device, seed).with_body(Box::new(body));
    let mut rig = Rig::new(sim);
    let settle = (SETTLE_S / rig::DT_S).round() as usize;
    for _ in 0..settle {
        rig.step(&RigCommand::OFF);
    }
    let x0 = rig.sensed().position[dof];
    let t0 = rig.time_s();
    let mut out = Ramp {
        breakaway: max_load,
        load: Vec::new(),
        displacement: Vec::new(),
    };
    let n = (max_load / rate / rig::DT_S).ceil() as usize;
    for k in 0..n {
        rig.step(&RigCommand::OFF);
        let load = rate * (rig.time_s() - t0);
        let moved = sign * (rig.sensed().position[dof] - x0);
        if k % 20 == 0 {
            out.load.push(load);
            out.displacement.push(moved);
        }
        if moved.abs() > threshold {
            out.breakaway = load;
            out.load.push(load);
            out.displacement.push(moved);
            break;
        }
    }
    out
}

/// Runs the experiment (keys: `ramp_rate_n_per_s` 1, `ramp_rate_nm_per_s` 0.2, `detect_m`
/// 0.2 mm, `detect_rad` 0.5°, `direction` `both`|`positive`|`negative`, `springs` true,
/// `assembled` true — every module's inertia on the 3RRP —, `guided` true — the 3RRP task
/// DoFs not under test held by a stiff guide, as a hand moving the end effector along one
/// DoF; false lets the mechanism choose the cheapest motion —, `seed` 1).
pub fn run(params: &ExperimentParams) -> Result<ExperimentResult, ExperimentError> {
    rig::known_keys(params, &KEYS)?;
    let rate_n = number(params, "ramp_rate_n_per_s", 1.0, (0.05, 50.0))?;
    let rate_nm = number(params, "ramp_rate_nm_per_s", 0.2, (0.02, 20.0))?;
    let detect_m = number(params, "detect_m", 2e-4, (1e-5, 0.01))?;
    let detect_rad = number(params, "detect_rad", 0.5f64.to_radians(), (1e-4, 0.1))?;
    let direction = rig::choice(
        params,
        "direction",
        "both",
        &["both", "positive", "negative"],
    )?;
    let springs = rig::flag(params, "springs", true)?;
    let assembled = rig::flag(params, "assembled", true)?;
    let guided = rig::flag(params, "guided", true)?;
    let seed = number(params, "seed", 1.0, (0.0, 1e9))? as u64;

    // The thesis's prototype had no brakes and left the windings open with the motors off
    // (what a person back-drives is friction and inertia).
    let mut device = if assembled {
        AssistOnArmParams::assembled()
    } else {
        AssistOnArmParams::rrp3_alone()
    }
    .without_power_off_braking();
    device.gravity.springs = springs;

    let mut data = ExperimentData::default();
    rig::record_all(
        &mut data,
        &[
            ("ramp_rate_n_per_s", rate_n.into()),
            ("ramp_rate_nm_per_s", rate_nm.into()),
            ("detect_m", detect_m.into()),
            ("detect_rad", detect_rad.into()),
            ("direction", direction.into()),
            ("springs", springs.into()),
            ("assembled", assembled.into()),
            ("guided", guided.into()),
            ("seed", (seed as f64).into()),
        ],
    );
    let signs: &[f64] = match direction {
        "positive" => &[1.0],
        "negative" => &[-1.0],
        _ => &[1.0, -1.0],
    };
    let mut rows = Vec::new();
    for (name, dof, thesis, unit, translational) in ROWS {
        let (rate, threshold, max_load) = if translational {
            (rate_n, detect_m, 60.0)
        } else {
            (rate_nm, detect_rad, 20.0)
        };
        let mut loads = Vec::new();
        let mut curves = Vec::new();
        for &sign in signs {
            let spec = RampSpec {
                dof,
                sign,
                rate,
                threshold,
                max_load,
                guided,
            };
            let r = ramp(device, seed, spec);
            loads.push(r.breakaway);
            let label = if sign > 0.0 { "positive" } else { "negative" };
            let y_unit = if translational { "mm" } else { "°" };
            let scale = if translational {
                1e3
            } else {
                1.0_f64.to_degrees()
            };
            curves.push(rig::series(
                label,
                unit,
                y_unit,
                r.load,
                r.displacement.iter().map(|d| d * scale).collect(),
            ));
        }
        let twin = loads.iter().sum::<f64>() / loads.len() as f64;
        rows.push(Row::new(name, unit, Some(thesis), twin));
        if signs.len() == 2 {
            rows.push(Row::new(
                &format!("{name}, positive direction"),
                unit,
                None,
                loads[0],
            ));
            rows.push(Row::new(
                &format!("{name}, negative direction"),
                unit,
                None,
                loads[1],
            ));
        }
        data.plots.push(rig::plot(
            &format!("{name}: displacement against applied load"),
            "line",
            curves,
        ));
    }
    Ok(ExperimentResult {
        experiment: "backdrivability".to_string(),
        rows,
        data,
    })
}
