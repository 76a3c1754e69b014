//! Stiffness rendering of the 3RRP (000 §5.1, Fig. 5.5): loads hung at the end effector under
//! task-space impedance; least-squares stiffness of load against deflection (thesis:
//! 5.05 N/mm at 5 N/mm).
//!
//! Procedure (a fresh twin per load, the assembled device): the runtime's task impedance at
//! `stiffness_n_per_m` on both translations and `rotation_stiffness_nm_per_rad` on the
//! rotation, holding home; after 1 s a load of `m` kg is hung at the end effector — a test body
//! whose weight `m g` is lowered onto it over 0.5 s (a hand letting go gently) and whose mass
//! adds `m` to the translational inertia — and held `hold_s`. As in the thesis the load is
//! what the end-effector F/T sensor reads and the deflection what the motor encoders give
//! through the forward kinematics, both averaged over the last 0.5 s. The fitted stiffness is
//! the slope of the least-squares line of load against deflection (with intercept).
//!
//! The 3RRP's Coulomb friction (≈ 11 N vertically, Table 4.8) holds part of each load, so the
//! lightest loads barely move the end effector and the fitted slope comes out a little above
//! the commanded stiffness — as the thesis's 5.05 N/mm does.
//!
//! Also identified here, from torque steps ([`rig::identify_inertia`]): the task-space inertia
//! at home of the 3RRP alone (000 Table 4.7) and of the assembled device (000 §4.3).

use nalgebra::Vector3;

use super::rig::{self, Axis, ForceBody, Rig, RigCommand};
use super::{
    ExperimentData, ExperimentError, ExperimentParams, ExperimentResult, Row, number, numbers,
};
use crate::device::assiston;
use crate::sample::MAX_DOFS;
use crate::sim::AssistOnArmSim;
use crate::sim::assiston_plant::AssistOnArmParams;
use crate::sim::rrp3_plant::GRAVITY_M_PER_S2;

const KEYS: [&str; 7] = [
    "loads_kg",
    "stiffness_n_per_m",
    "rotation_stiffness_nm_per_rad",
    "hold_s",
    "assembled",
    "identify_inertia",
    "seed",
];

/// The thesis's loads, kg: "from 425 grams to 5000 grams" (000 §5.1; the intermediate loads
/// are not printed: whole kilograms assumed).
pub const THESIS_LOADS_KG: [f64; 6] = [0.425, 1.0, 2.0, 3.0, 4.0, 5.0];

/// The thesis's commanded stiffness, N/m.
pub const THESIS_STIFFNESS_N_PER_M: f64 = 5000.0;

/// The fitted stiffness the thesis reports, N/mm.
pub const THESIS_FITTED_N_PER_MM: f64 = 5.05;

const SETTLE_S: f64 = 1.0;
const LOWER_S: f64 = 0.5;
const AVERAGE_S: f64 = 0.5;

/// Steady state under one load: (load from the sensor N, deflection m, peaks).
fn hang(
    device: AssistOnArmParams,
    seed: u64,
    mass_kg: f64,
    gains: &crate::control_law::TaskImpedanceGains,
    hold_s: f64,
) -> (f64, f64, rig::Peaks) {
    let weight = mass_kg * GRAVITY_M_PER_S2;
    let load = move |state: &crate::sim::BodyState, out: &mut [f64; MAX_DOFS]| {
        let s = ((state.t_s - SETTLE_S) / LOWER_S).clamp(0.0, 1.0);
        out[assiston::GH_Z] = -weight * s * s * (3.0 - 2.0 * s);
    };
    let mut inertia = [0.0; MAX_DOFS];
    inertia[assiston::GH_X] = mass_kg;
    inertia[assiston::GH_Z] = mass_kg;
    let sim = AssistOnArmSim::with_device_params(device, seed)
        .with_body(Box::new(ForceBody::new(load, inertia)));
    let mut rig = Rig::new(sim);
    let total = SETTLE_S + LOWER_S + hold_s;
    let n = (total / rig::DT_S).round() as usize;
    let average_from = ((total - AVERAGE_S) / rig::DT_S).round() as usize;
    let (mut sum_f, mut sum_d, mut count) = (0.0, 0.0, 0.0);
    let zero = Vector3::zeros();
    for k in 0..n {
        let s = *rig.sensed();
        let mut c = RigCommand::on();
        c.wrench = rig::task_impedance(gains, &zero, &zero, &s);
        rig.step(&c);
        if k >= average_from {
            let s = rig.sensed();
            sum_f += -s.sensed_wrench()[1];
            sum_d += -s.task()[1];
            count += 1.0;
        }
    }
    (sum_f / count, sum_d / count, rig.peaks())
}

/// Runs the experiment (keys: `loads_kg` [0.425, 1, 2, 3, 4, 5], `stiffness_n_per_m` 5000,
/// `rotation_stiffness_nm_per_rad` 50, `hold_s` 1.5, `assembled` true, `identify_inertia`
/// true, `seed` 1).
pub fn run(params: &ExperimentParams) -> Result<ExperimentResult, ExperimentError> {
    rig::known_keys(params, &KEYS)?;
    let loads = numbers(params, "loads_kg", &THESIS_LOADS_KG, (0.0, 10.0), 20)?;
    let k = number(
        params,
        "stiffness_n_per_m",
        THESIS_STIFFNESS_N_PER_M,
        (200.0, 40_000.0),
    )?;
    let k_rot = number(params, "rotation_stiffness_nm_per_rad", 50.0, (1.0, 500.0))?;
    let hold_s = number(params, "hold_s", 1.5, (0.5, 10.0))?;
    let assembled = rig::flag(params, "assembled", true)?;
    let identify = rig::flag(params, "identify_inertia", true)?;
    let seed = number(params, "seed", 1.0, (0.0, 1e9))? as u64;
    if loads.len() < 2 {
        return Err(ExperimentError::Param(
            "loads_kg".to_string(),
            "needs at least two loads to fit a line".to_string(),
        ));
    }

    let device = if assembled {
        AssistOnArmParams::assembled()
    } else {
        AssistOnArmParams::rrp3_alone()
    };
    let gains = rig::runtime_task_gains(k, k_rot);

    let mut data = ExperimentData::default();
    rig::record_all(
        &mut data,
        &[
            ("loads_kg", loads.clone().into()),
            ("stiffness_n_per_m", k.into()),
            ("rotation_stiffness_nm_per_rad", k_rot.into()),
            ("hold_s", hold_s.into()),
            ("assembled", assembled.into()),
            ("identify_inertia", identify.into()),
            ("seed", (seed as f64).into()),
        ],
    );

    let mut forces = Vec::new();
    let mut deflections = Vec::new();
    let mut peaks = rig::Peaks::default();
    let mut rows = Vec::new();
    for &m in &loads {
        let (f, d, p) = hang(device, seed, m, &gains, hold_s);
        forces.push(f);
        deflections.push(d);
        peaks.torque_fraction = peaks.torque_fraction.max(p.torque_fraction);
        peaks.saturated_ticks += p.saturated_ticks;
        rows.push(Row::new(
            &format!("deflection under {m} kg"),
            "mm",
            None,
            d * 1e3,
        ));
    }
    let d_mm: Vec<f64> = deflections.iter().map(|d| d * 1e3).collect();
    let (intercept, slope) = rig::fit_line(&d_mm, &forces);
    let thesis = ((k - THESIS_STIFFNESS_N_PER_M).abs() < 1e-9 && loads == THESIS_LOADS_KG)
        .then_some(THESIS_FITTED_N_PER_MM);
    rows.insert(0, Row::new("fitted stiffness", "N/mm", thesis, slope));
    rows.insert(1, Row::new("commanded stiffness", "N/mm", None, k * 1e-3));
    rows.insert(
        2,
        Row::new(
            "fit intercept (load held by friction)",
            "N",
            None,
            intercept,
        ),
    );
    rows.extend(rig::peak_rows("stiffness rendering", &peaks, None));

    if identify {
        rows.extend(inertia_rows(seed));
    }

    let d_max = d_mm.iter().fold(0.0_f64, |a, b| a.max(*b)).max(1e-3);
    data.plots.push(rig::plot(
        "stiffness rendering: load against deflection",
        "scatter",
        vec![
            rig::series("twin", "mm", "N", d_mm.clone(), forces.clone()),
            rig::series(
                "least-squares fit",
                "mm",
                "N",
                vec![0.0, d_max],
                vec![intercept, intercept + slope * d_max],
            ),
            rig::series(
                "commanded stiffness",
                "mm",
                "N",
                vec![0.0, d_max],
                vec![0.0, k * 1e-3 * d_max],
            ),
        ],
    ));
    Ok(ExperimentResult {
        experiment: "stiffness_rendering".to_string(),
        rows,
        data,
    })
}

/// Task inertia at home from torque steps, 3RRP alone and assembled, against 000 Table 4.7
/// and §4.3.
fn inertia_rows(seed: u64) -> Vec<Row> {
    let cases: [(&str, AssistOnArmParams, [f64; 3]); 2] = [
        (
            "3RRP alone (Table 4.7)",
            AssistOnArmParams::rrp3_alone(),
            [2.0, 1.8, 0.1],
        ),
        (
            "all modules (§4.3)",
            AssistOnArmParams::assembled(),
            [4.8, 6.5, 1.3],
        ),
    ];
    let axes = [
        ("x", "kg", 20.0),
        ("z", "kg", 20.0),
        ("theta", "kg·m²", 4.0),
    ];
    let mut rows = Vec::new();
    for (label, device, thesis) in cases {
        for (i, (axis, unit, effort)) in axes.iter().enumerate() {
            let make = move || AssistOnArmSim::with_device_params(device, seed);
            let id = rig::identify_inertia(&make, Axis::Task(i), [*effort, 2.0 * effort], 0.05);
            rows.push(Row::new(
                &format!("task inertia {axis}, {label}"),
                unit,
                Some(thesis[i]),
                id.inertia,
            ));
        }
    }
    rows
}
