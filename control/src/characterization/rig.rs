//! The 1 kHz bench rig of the characterization: the simulated AssistOn-Arm
//! ([`AssistOnArmSim`]) read, sensed and driven the way the runtime does it, with any
//! controller in the loop.
//!
//! Each tick ([`Rig::step`]): the controller's command (a 3RRP task wrench and joint torques)
//! is mapped to the arm joints by `τ = Jᵀ F` ([`control_law::joint_torques_for_wrench`]),
//! scaled uniformly to the continuous joint torque limits of
//! `DeviceDescription::limits.actuators` ([`control_law::saturate_uniform`]; single joints
//! clamped), written, the plant integrated over 1 ms, and the sensor frame read: encoder
//! positions, 3RRP forward kinematics ([`rrp3::forward`]) and Jacobian at the measured
//! configuration, velocities by the runtime's filtered finite differences
//! ([`VelocityEstimator`]), the force/torque channels. The rig records the peak torques and
//! forces it applied ([`Peaks`]) so "without exceeding any force or torque limit" can be
//! checked.
//!
//! A bench rig, not a therapy session: no supervisor (the thesis's ranges and speeds exceed
//! the human limits it enforces), but never more than the continuous actuator limits.
//!
//! Also here: the generalized-force test [`ForceBody`] (external loads, hung weights), the
//! reference [`Sine`], torque-step inertia identification ([`identify_inertia`]) and small
//! helpers for tables and plots.

use nalgebra::{Matrix3, Vector3};

use super::{ExperimentData, ExperimentError, ExperimentParams, Plot, Row, Series};
use crate::actuation::{Actuation, Demand};
// The runtime's own friction model: the rig's improved controllers and the patient's share it.
pub use crate::actuation::compensation::{
    rrp3_friction_feedforward, rrp3_friction_rows, smooth_sign,
};
use crate::control_law;
use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::hardware::{ActuatorCommand, Hardware, MAX_CHANNELS, SensorFrame};
use crate::kinematics::rrp3::TaskPose;
use crate::runtime::estimator::VelocityEstimator;
use crate::sample::{MAX_DOFS, MAX_FORCES};
use crate::sim::{AssistOnArmSim, Body, BodyState};

/// Control period of the rig, s (1 kHz, the runtime's rate).
pub const DT_S: f64 = 1e-3;

/// The joint-space actuated DoFs of AssistOn-Arm (the 3RRP is driven in task space).
pub const JOINT_DOFS: [usize; 3] = [assiston::ABDUCTION, assiston::IE_ROTATION, assiston::ELBOW];

const TASK: [usize; 3] = [assiston::GH_X, assiston::GH_Z, assiston::FLEXION];
const ARMS: [usize; 3] = [assiston::Q1, assiston::Q2, assiston::Q3];

/// A test body: a generalized force given by a closure of the body state (external pushes,
/// ramps, hung weights) and a constant added inertia.
pub struct ForceBody<F> {
    force: F,
    inertia: [f64; MAX_DOFS],
}

impl<F> ForceBody<F>
where
    F: FnMut(&BodyState, &mut [f64; MAX_DOFS]) + Send,
{
    /// A body applying `force(state, out)` (N on `_m` DoFs, N·m on `_rad` DoFs) and adding
    /// `inertia` (kg or kg·m² per DoF).
    pub fn new(force: F, inertia: [f64; MAX_DOFS]) -> Self {
        Self { force, inertia }
    }
}

impl<F> core::fmt::Debug for ForceBody<F> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ForceBody")
            .field("inertia", &self.inertia)
            .finish_non_exhaustive()
    }
}

impl<F> Body for ForceBody<F>
where
    F: FnMut(&BodyState, &mut [f64; MAX_DOFS]) + Send,
{
    fn generalized_force(&mut self, state: &BodyState, force: &mut [f64; MAX_DOFS]) {
        *force = [0.0; MAX_DOFS];
        (self.force)(state, force);
    }

    fn added_inertia(&self, _position: &[f64; MAX_DOFS], inertia: &mut [f64; MAX_DOFS]) {
        *inertia = self.inertia;
    }

    fn observe_target(&mut self, _t_s: f64, _target: &[f64; MAX_DOFS]) {}
}

/// What the controller sees at one tick (all from the sensors, as on the real device).
#[derive(Debug, Clone, Copy)]
pub struct Sensed {
    /// Time of the reading, s.
    pub t_s: f64,
    /// Encoder positions per DoF, the 3RRP pose by forward kinematics (SI).
    pub position: [f64; MAX_DOFS],
    /// Filtered finite-difference velocities.
    pub velocity: [f64; MAX_DOFS],
    /// Force/torque channels (`DeviceDescription::force_channels`).
    pub force: [f64; MAX_FORCES],
    /// 3RRP Jacobian `d(x, z, theta)/dq` at the measured configuration.
    pub jacobian: Matrix3<f64>,
}

impl Sensed {
    /// Measured 3RRP pose `(x m, z m, theta rad)`.
    pub fn task(&self) -> Vector3<f64> {
        Vector3::new(
            self.position[TASK[0]],
            self.position[TASK[1]],
            self.position[TASK[2]],
        )
    }

    /// Estimated 3RRP task velocity.
    pub fn task_velocity(&self) -> Vector3<f64> {
        Vector3::new(
            self.velocity[TASK[0]],
            self.velocity[TASK[1]],
            self.velocity[TASK[2]],
        )
    }

    /// The end-effector F/T sensor: the limb's (or load's) wrench on the device `(N, N, N·m)`.
    pub fn sensed_wrench(&self) -> Vector3<f64> {
        Vector3::new(
            self.force[assiston::EE_FX],
            self.force[assiston::EE_FZ],
            self.force[assiston::EE_TY],
        )
    }
}

/// One tick's command.
#[derive(Debug, Clone, Copy)]
pub struct RigCommand {
    /// Drives enabled (false: motors off, back-drivable).
    pub enabled: bool,
    /// 3RRP task wrench `(F_x N, F_z N, T_theta N·m)`.
    pub wrench: Vector3<f64>,
    /// Joint torque per DoF index (only [`JOINT_DOFS`] are used), N·m.
    pub joint_nm: [f64; MAX_DOFS],
}

impl RigCommand {
    /// Drives disabled.
    pub const OFF: RigCommand = RigCommand {
        enabled: false,
        wrench: Vector3::new(0.0, 0.0, 0.0),
        joint_nm: [0.0; MAX_DOFS],
    };

    /// Drives enabled, no torque yet.
    pub fn on() -> Self {
        Self {
            enabled: true,
            ..Self::OFF
        }
    }
}

/// Peak actuation and interaction over a run (after saturation: what the device applied).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peaks {
    /// Largest `|τ| / continuous limit` over every actuator (≤ 1 by construction).
    pub torque_fraction: f64,
    /// Largest `|τ|` per actuated DoF, N·m (3RRP arms at `Q1..Q3`).
    pub joint_torque_nm: [f64; MAX_DOFS],
    /// Largest translational task force `|(F_x, F_z)|` the 3RRP applied, N.
    pub task_force_n: f64,
    /// Largest rotational task torque `|T_theta|`, N·m.
    pub task_torque_nm: f64,
    /// Largest interaction force `|(f_x, f_z)|` at the end-effector sensor, N.
    pub interaction_force_n: f64,
    /// Largest interaction torque `|t_y|` at the end-effector sensor, N·m.
    pub interaction_torque_nm: f64,
    /// Ticks on which a command had to be limited.
    pub saturated_ticks: usize,
    /// Ticks counted.
    pub ticks: usize,
}

impl Default for Peaks {
    fn default() -> Self {
        Self {
            torque_fraction: 0.0,
            joint_torque_nm: [0.0; MAX_DOFS],
            task_force_n: 0.0,
            task_torque_nm: 0.0,
            interaction_force_n: 0.0,
            interaction_torque_nm: 0.0,
            saturated_ticks: 0,
            ticks: 0,
        }
    }
}

/// The bench rig (see the module docs).
pub struct Rig {
    sim: AssistOnArmSim,
    /// The runtime's own actuation step (forward kinematics, `τ = Jᵀ F`, the limits).
    actuation: Actuation,
    estimator: VelocityEstimator,
    frame: SensorFrame,
    sensed: Sensed,
    /// Continuous joint-side torque limit per DoF index (∞ where no actuator).
    limits: [f64; MAX_DOFS],
    peaks: Peaks,
    t_s: f64,
}

impl core::fmt::Debug for Rig {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Rig")
            .field("t_s", &self.t_s)
            .field("sim", &self.sim)
            .field("peaks", &self.peaks)
            .finish_non_exhaustive()
    }
}

impl Rig {
    /// A rig around `sim`, read once at t = 0.
    pub fn new(sim: AssistOnArmSim) -> Self {
        let description = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let mut limits = [f64::INFINITY; MAX_DOFS];
        for a in description.limits.actuators {
            limits[a.dof_index] = a.continuous_torque_nm;
        }
        let mut angular = [false; MAX_DOFS];
        for (i, d) in description.dofs.iter().enumerate() {
            angular[i] = d.unit == "rad";
        }
        let mut rig = Self {
            sim,
            actuation: Actuation::for_device(&description),
            estimator: VelocityEstimator::new(description.dofs.len(), angular),
            frame: SensorFrame::default(),
            sensed: Sensed {
                t_s: 0.0,
                position: [0.0; MAX_DOFS],
                velocity: [0.0; MAX_DOFS],
                force: [0.0; MAX_FORCES],
                jacobian: Matrix3::identity(),
            },
            limits,
            peaks: Peaks::default(),
            t_s: 0.0,
        };
        rig.sense();
        rig
    }

    /// The plant (true state, parameters).
    pub fn sim(&self) -> &AssistOnArmSim {
        &self.sim
    }

    /// The plant, mutably (initial conditions).
    pub fn sim_mut(&mut self) -> &mut AssistOnArmSim {
        &mut self.sim
    }

    /// The latest sensor reading.
    pub fn sensed(&self) -> &Sensed {
        &self.sensed
    }

    /// Rig time, s.
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// Continuous torque limit of the actuator on DoF `dof`, N·m.
    pub fn limit_nm(&self, dof: usize) -> f64 {
        self.limits[dof]
    }

    /// Peaks since the start or the last [`Rig::reset_peaks`].
    pub fn peaks(&self) -> Peaks {
        self.peaks
    }

    /// Starts counting peaks afresh (e.g. after a settling phase).
    pub fn reset_peaks(&mut self) {
        self.peaks = Peaks::default();
    }

    /// Hands the exercise's reference (the patient's visual target) to the body.
    pub fn observe_reference(&mut self, reference: &[f64; MAX_DOFS]) {
        self.sim.observe_reference(self.t_s, reference);
    }

    /// One control period: saturates and writes `command`, integrates 1 ms, reads.
    pub fn step(&mut self, command: &RigCommand) {
        let mut out = ActuatorCommand {
            motor_torque_nm: [0.0; MAX_CHANNELS],
            enabled: command.enabled,
        };
        if command.enabled {
            // The same step as the runtime's: what the twin proves is what the patient gets.
            let demand = Demand {
                wrench: command.wrench,
                joint_nm: command.joint_nm,
            };
            let mut effort = [0.0; MAX_DOFS];
            let saturated = match self.actuation.actuate(
                &self.sensed.position,
                &demand,
                &mut out.motor_torque_nm,
                &mut effort,
            ) {
                Ok(saturated) => saturated,
                Err(_) => {
                    out.motor_torque_nm = [0.0; MAX_CHANNELS];
                    true
                }
            };
            let tau = ARMS.map(|a| out.motor_torque_nm[a]);
            // The wrench the device really applied: F = J⁻ᵀ τ.
            let applied = self
                .sensed
                .jacobian
                .transpose()
                .try_inverse()
                .map_or(Vector3::zeros(), |jt| jt * Vector3::from(tau));
            let p = &mut self.peaks;
            p.saturated_ticks += usize::from(saturated);
            p.task_force_n = p.task_force_n.max(applied[0].hypot(applied[1]));
            p.task_torque_nm = p.task_torque_nm.max(applied[2].abs());
            for &i in ARMS.iter().chain(JOINT_DOFS.iter()) {
                let t = out.motor_torque_nm[i].abs();
                p.joint_torque_nm[i] = p.joint_torque_nm[i].max(t);
                p.torque_fraction = p.torque_fraction.max(t / self.limits[i]);
            }
        }
        self.sim.write(self.t_s, &out);
        self.t_s += DT_S;
        self.sense();
        let f = self.sensed.sensed_wrench();
        let p = &mut self.peaks;
        p.ticks += 1;
        p.interaction_force_n = p.interaction_force_n.max(f[0].hypot(f[1]));
        p.interaction_torque_nm = p.interaction_torque_nm.max(f[2].abs());
    }

    fn sense(&mut self) {
        self.sim.read(self.t_s, &mut self.frame);
        let mut position = [0.0; MAX_DOFS];
        position[..MAX_CHANNELS.min(MAX_DOFS)]
            .copy_from_slice(&self.frame.position[..MAX_CHANNELS.min(MAX_DOFS)]);
        // A failed forward kinematics (never inside the end stops) keeps the last pose.
        if self.actuation.sense(&mut position).is_ok() {
            if let Ok(j) = self.actuation.task_jacobian(&position) {
                self.sensed.jacobian = j;
            }
        } else {
            for k in TASK {
                position[k] = self.sensed.position[k];
            }
        }
        let velocity = *self.estimator.update(&position, DT_S);
        self.sensed.t_s = self.t_s;
        self.sensed.position = position;
        self.sensed.velocity = velocity;
        self.sensed.force = self.frame.force;
    }
}

/// A sinusoidal reference `c + A sin(ω t + φ)` with its derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sine {
    /// Centre, rad or m.
    pub center: f64,
    /// Amplitude (peak, zero-to-peak), rad or m.
    pub amplitude: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Phase at t = 0, rad.
    pub phase_rad: f64,
}

impl Sine {
    fn omega(&self) -> f64 {
        2.0 * core::f64::consts::PI * self.frequency_hz
    }

    /// Position, velocity, acceleration at `t_s`.
    pub fn at(&self, t_s: f64) -> (f64, f64, f64) {
        let w = self.omega();
        let (s, c) = (w * t_s + self.phase_rad).sin_cos();
        (
            self.center + self.amplitude * s,
            self.amplitude * w * c,
            -self.amplitude * w * w * s,
        )
    }
}

/// Root mean square of `values` (0 for none).
pub fn rms(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

/// Least-squares line `y = a + b x`: `(a, b)`.
pub fn fit_line(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len().min(y.len()) as f64;
    if n < 2.0 {
        return (f64::NAN, f64::NAN);
    }
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let b = sxy / sxx;
    (my - b * mx, b)
}

/// Least-squares parabola `y = c₀ + c₁ x + c₂ x²`: `[c₀, c₁, c₂]` (NaN if degenerate).
pub fn fit_quadratic(x: &[f64], y: &[f64]) -> [f64; 3] {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for (xi, yi) in x.iter().zip(y) {
        let phi = Vector3::new(1.0, *xi, xi * xi);
        a += phi * phi.transpose();
        b += phi * *yi;
    }
    match a.try_inverse() {
        Some(inv) => {
            let c = inv * b;
            [c[0], c[1], c[2]]
        }
        None => [f64::NAN; 3],
    }
}

/// A series for a plot.
pub fn series(name: &str, x_unit: &str, y_unit: &str, x: Vec<f64>, y: Vec<f64>) -> Series {
    Series {
        name: name.to_string(),
        x_unit: x_unit.to_string(),
        y_unit: y_unit.to_string(),
        x,
        y,
    }
}

/// A plot.
pub fn plot(title: &str, kind: &str, series: Vec<Series>) -> Plot {
    Plot {
        title: title.to_string(),
        kind: kind.to_string(),
        series,
    }
}

/// Reads a boolean `key` (default `default`).
pub fn flag(params: &ExperimentParams, key: &str, default: bool) -> Result<bool, ExperimentError> {
    match params.get(key) {
        None | Some(serde_json::Value::Null) => Ok(default),
        Some(serde_json::Value::Bool(b)) => Ok(*b),
        Some(_) => Err(ExperimentError::Param(
            key.to_string(),
            "must be true or false".to_string(),
        )),
    }
}

/// Reads a text `key` (default `default`) that must be one of `allowed`.
pub fn choice<'a>(
    params: &ExperimentParams,
    key: &str,
    default: &'a str,
    allowed: &[&'a str],
) -> Result<&'a str, ExperimentError> {
    let bad = || {
        ExperimentError::Param(
            key.to_string(),
            format!("must be one of {}", allowed.join(", ")),
        )
    };
    match params.get(key) {
        None | Some(serde_json::Value::Null) => Ok(default),
        Some(serde_json::Value::String(s)) => allowed
            .iter()
            .find(|a| **a == s.as_str())
            .copied()
            .ok_or_else(bad),
        Some(_) => Err(bad()),
    }
}

/// Refuses keys the experiment does not know (a typo must not silently run the defaults).
pub fn known_keys(params: &ExperimentParams, keys: &[&str]) -> Result<(), ExperimentError> {
    match params.keys().find(|k| !keys.contains(&k.as_str())) {
        Some(k) => Err(ExperimentError::Param(
            k.clone(),
            format!("unknown parameter (expected one of {})", keys.join(", ")),
        )),
        None => Ok(()),
    }
}

/// Rows for the peak actuation of a run with the thesis's controller and with ours: the
/// largest torque as a fraction of the continuous limit and the number of limited ticks.
pub fn peak_rows(what: &str, twin: &Peaks, improved: Option<&Peaks>) -> Vec<Row> {
    let mut fraction = Row::new(
        &format!("{what}: peak joint torque / continuous limit"),
        "",
        None,
        twin.torque_fraction,
    );
    let mut limited = Row::new(
        &format!("{what}: ticks at a torque limit"),
        "ticks",
        None,
        twin.saturated_ticks as f64,
    );
    if let Some(p) = improved {
        fraction = fraction.with_improved(p.torque_fraction);
        limited = limited.with_improved(p.saturated_ticks as f64);
    }
    vec![fraction, limited]
}

/// Hold of the task axes not under identification, N/m and N·m/rad.
const IDENTIFY_HOLD_N_PER_M: f64 = 20_000.0;
const IDENTIFY_HOLD_NM_PER_RAD: f64 = 200.0;

/// What a torque-step identification found on one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Identified {
    /// Inertia, kg or kg·m².
    pub inertia: f64,
    /// Opposing load while moving (Coulomb friction ± a constant load), N or N·m.
    pub friction: f64,
}

/// Which axis an identification excites.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// 3RRP task axis 0 (x), 1 (z) or 2 (theta), through the task wrench.
    Task(usize),
    /// A joint-space DoF (abduction, internal/external rotation, elbow).
    Joint(usize),
}

/// Identifies inertia and moving friction of `axis` on a fresh twin made by `make` from two
/// torque steps `efforts` (N or N·m) held for `duration_s` from rest: the measured position
/// is fitted with `c₀ + c₁ t + ½ a t²` (least squares after the first 20 ms), and
/// `a_i = (u_i − f)/m` for both steps gives `m = (u₂ − u₁)/(a₂ − a₁)`, `f = u₁ − m a₁`
/// (friction and any constant load cancel in the difference). The encoder-measured position
/// is used, as on the real device.
pub fn identify_inertia(
    make: &dyn Fn() -> AssistOnArmSim,
    axis: Axis,
    efforts: [f64; 2],
    duration_s: f64,
) -> Identified {
    let mut accel = [0.0; 2];
    for (k, u) in efforts.iter().enumerate() {
        let mut rig = Rig::new(make());
        // Settle with the drives on at zero torque (the springs and friction hold it).
        for _ in 0..50 {
            rig.step(&RigCommand::on());
        }
        let read = |s: &Sensed| match axis {
            Axis::Task(i) => s.task()[i],
            Axis::Joint(j) => s.position[j],
        };
        let x0 = read(rig.sensed());
        let hold = rig.sensed().task();
        let t0 = rig.time_s();
        let mut ts = Vec::new();
        let mut xs = Vec::new();
        let n = (duration_s / DT_S).round() as usize;
        // The other task axes are held stiffly so the step moves along one axis only (the
        // friction of the six 3RRP elements then opposes both steps alike).
        let mut holding = runtime_task_gains(IDENTIFY_HOLD_N_PER_M, IDENTIFY_HOLD_NM_PER_RAD);
        holding.gravity_feedforward_n = 0.0;
        for _ in 0..n {
            let mut c = RigCommand::on();
            match axis {
                Axis::Task(i) => {
                    let s = rig.sensed();
                    let w = task_impedance(&holding, &hold, &Vector3::zeros(), s);
                    c.wrench = w;
                    c.wrench[i] = *u;
                }
                Axis::Joint(j) => c.joint_nm[j] = *u,
            }
            rig.step(&c);
            let t = rig.time_s() - t0;
            if t > 0.02 {
                ts.push(t);
                xs.push(read(rig.sensed()) - x0);
            }
        }
        accel[k] = 2.0 * fit_quadratic(&ts, &xs)[2];
    }
    let m = (efforts[1] - efforts[0]) / (accel[1] - accel[0]);
    Identified {
        inertia: m,
        friction: efforts[0] - m * accel[0],
    }
}

/// Fills `data.params` with `(key, value)` pairs.
pub fn record_all(data: &mut ExperimentData, values: &[(&str, serde_json::Value)]) {
    for (k, v) in values {
        data.params.insert((*k).to_string(), v.clone());
    }
}

/// The 3RRP pose as a `TaskPose`.
pub fn pose_of(v: &Vector3<f64>) -> TaskPose {
    TaskPose::from_vector(v)
}

/// The runtime's task-space gains for translational stiffness `k_n_per_m` and rotational
/// `k_nm_per_rad`: damping `2 ζ √(k m)` with the runtime's damping ratio
/// ([`control_law::presets::DAMPING_RATIO`]) and the nominal task inertia of the device
/// description, gravity feed-forward of the nominal end-effector weight — what the runtime
/// applies for an exercise at that stiffness (the thesis states stiffnesses only).
pub fn runtime_task_gains(k_n_per_m: f64, k_nm_per_rad: f64) -> control_law::TaskImpedanceGains {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    control_law::TaskImpedanceGains::with_damping_ratio(
        k_n_per_m,
        k_nm_per_rad,
        d.dynamics.rrp3_task_inertia.unwrap_or([2.0, 1.8, 0.1]),
        control_law::presets::DAMPING_RATIO,
        d.dynamics.rrp3_gravity_load_n.unwrap_or(0.0),
    )
}

/// The runtime's joint damping for stiffness `k` on `dof`: `2 ζ √(k I)` with the nominal
/// joint inertia of the device description, N·m·s/rad.
pub fn runtime_joint_damping(dof: usize, k: f64) -> f64 {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    2.0 * control_law::presets::DAMPING_RATIO
        * (k.max(0.0) * d.dynamics.joint_inertia_kgm2[dof]).sqrt()
}

/// The thesis's task-space impedance at the measured state: `F = K (X_r − X) + D (Ẋ_r − Ẋ)
/// + G` ([`control_law::task_impedance_wrench`]).
pub fn task_impedance(
    gains: &control_law::TaskImpedanceGains,
    reference: &Vector3<f64>,
    reference_velocity: &Vector3<f64>,
    s: &Sensed,
) -> Vector3<f64> {
    control_law::task_impedance_wrench(
        gains,
        reference,
        reference_velocity,
        &s.task(),
        &s.task_velocity(),
    )
}

/// The reference velocity as the velocity estimator would see it: the same backward
/// difference and low-pass ([`VelocityEstimator`]) applied to the reference positions. Used
/// in the damping term of our controllers, `d (ṙ_f − q̇_f)`, so the estimator's lag (≈ 3 ms at
/// 50 Hz) cancels instead of acting as a spurious torque `d τ q̈` on fast motions.
#[derive(Debug, Clone, Copy)]
pub struct MatchedVelocity {
    estimator: VelocityEstimator,
}

impl Default for MatchedVelocity {
    fn default() -> Self {
        Self::new()
    }
}

impl MatchedVelocity {
    /// A filter for every DoF (angles wrapped like the estimator's).
    pub fn new() -> Self {
        let description = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let mut angular = [false; MAX_DOFS];
        for (i, d) in description.dofs.iter().enumerate() {
            angular[i] = d.unit == "rad";
        }
        Self {
            estimator: VelocityEstimator::new(description.dofs.len(), angular),
        }
    }

    /// Feeds the reference positions of this tick; returns their filtered velocities.
    pub fn update(&mut self, reference: &[f64; MAX_DOFS]) -> [f64; MAX_DOFS] {
        *self.estimator.update(reference, DT_S)
    }
}

/// Repetitive (iterative-learning) feed-forward for a periodic reference: a torque profile
/// over one period, updated at the end of each period by `u(t) ← Q[u(t) + g · e(t + lead)]`
/// with `e` the tracking error of that period, `g` the learning gain and `Q` a circular moving
/// average. It learns whatever repeats every cycle (passive tissue, the girdle's coupling,
/// what the model-based feed-forward misses) and leaves the feedback — the impedance the
/// limb feels against any new deviation — unchanged. Bounded by `limit`.
#[derive(Debug, Clone)]
pub struct RepetitiveFeedforward {
    u: Vec<f64>,
    e: Vec<f64>,
    gain: f64,
    lead: usize,
    smoothing: usize,
    limit: f64,
    index: usize,
}

impl RepetitiveFeedforward {
    /// A learner for a reference of `period_s`, learning gain `gain` (N·m per rad of error per
    /// period; about half the impedance stiffness halves the error each period), phase lead
    /// `lead_s`, smoothing window `smoothing_s`, output bound `limit` (N·m).
    pub fn new(period_s: f64, gain: f64, lead_s: f64, smoothing_s: f64, limit: f64) -> Self {
        let n = ((period_s / DT_S).round() as usize).max(1);
        Self {
            u: vec![0.0; n],
            e: vec![0.0; n],
            gain,
            lead: (lead_s / DT_S).round() as usize,
            smoothing: ((smoothing_s / DT_S).round() as usize).max(1),
            limit,
            index: 0,
        }
    }

    /// The feed-forward for this tick.
    pub fn output(&self) -> f64 {
        self.u[self.index]
    }

    /// Records this tick's error (rad) and advances; learns at the end of each period.
    pub fn record(&mut self, error: f64) {
        let n = self.u.len();
        self.e[self.index] = if error.is_finite() { error } else { 0.0 };
        self.index += 1;
        if self.index < n {
            return;
        }
        self.index = 0;
        let raw: Vec<f64> = (0..n)
            .map(|i| self.u[i] + self.gain * self.e[(i + self.lead) % n])
            .collect();
        let w = self.smoothing.min(n);
        let half = w / 2;
        let mut sum: f64 = (0..w).map(|j| raw[(j + n - half) % n]).sum();
        for i in 0..n {
            self.u[i] = (sum / w as f64).clamp(-self.limit, self.limit);
            sum += raw[(i + w - half) % n] - raw[(i + n - half) % n];
        }
    }
}
