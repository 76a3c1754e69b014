//! Simulated overconstrained 5-DoF manipulator — **a stand-in**: five independent joint-space
//! plants (motor + gear + inertia + friction per actuated joint, gravity-free) until the
//! Lagrange dynamics of 001 (eqs. 3.1, 3.13, 3.14, 3.23, 3.24) land. The parameters are assumed
//! (001 prints no drive data): 200 W DC motor, 1:50 reduction, see [`OC5_JOINT_INERTIA_KGM2`].

use super::rng::SplitMix64;
use super::{friction, quantize_angle, substeps};
use crate::device::{DeviceDescription, DeviceModel, oc5};
use crate::hardware::{ActuatorCommand, Hardware, SensorFrame};

/// Rotor inertia of the stand-in motor, kg·m².
const ROTOR_INERTIA_KGM2: f64 = 1.4e-5;
/// Reduction of the stand-in transmission.
const GEAR_RATIO: f64 = 50.0;
/// Joint-side link inertia, kg·m² (assumed).
const LINK_INERTIA_KGM2: f64 = 0.015;
/// Joint-side inertia of each joint including the reflected rotor, kg·m² (= 0.05).
pub const OC5_JOINT_INERTIA_KGM2: f64 =
    GEAR_RATIO * GEAR_RATIO * ROTOR_INERTIA_KGM2 + LINK_INERTIA_KGM2;
/// Joint-side viscous friction, N·m·s/rad (assumed).
const VISCOUS_NM_S_PER_RAD: f64 = 0.05;
/// Joint-side Coulomb friction, N·m (assumed).
const COULOMB_NM: f64 = 0.3;
/// Coulomb smoothing velocity, rad/s.
const COULOMB_SMOOTHING_RAD_PER_S: f64 = 0.05;
/// Peak joint-side torque, N·m (as `Limits`).
const PEAK_TORQUE_NM: f64 = 60.0;
/// Encoder counts per joint revolution.
const COUNTS_PER_REV: f64 = 4.0 * 2000.0 * GEAR_RATIO;
/// End stops engage this far beyond the DoF range, rad.
const STOP_MARGIN_RAD: f64 = 0.1;
/// End-stop stiffness, N·m/rad, and damping, N·m·s/rad.
const STOP_STIFFNESS_NM_PER_RAD: f64 = 500.0;
const STOP_DAMPING_NM_S_PER_RAD: f64 = 5.0;

/// Simulated 5-DoF device (stand-in joint plants, see the module docs).
#[derive(Debug, Clone)]
pub struct Oc5Sim {
    position_rad: [f64; oc5::DOF_COUNT],
    velocity_rad_per_s: [f64; oc5::DOF_COUNT],
    stops: [(f64, f64); oc5::DOF_COUNT],
    t_s: Option<f64>,
    command: ActuatorCommand,
    applied_torque_nm: [f64; oc5::DOF_COUNT],
    /// Reserved for future sensor noise; encoders are noise-free apart from quantisation.
    _rng: SplitMix64,
}

impl Oc5Sim {
    /// Stand-in plant at home and at rest.
    pub fn new(seed: u64) -> Self {
        let d = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
        let mut position_rad = [0.0; oc5::DOF_COUNT];
        position_rad.copy_from_slice(d.home);
        let mut stops = [(0.0, 0.0); oc5::DOF_COUNT];
        for (s, spec) in stops.iter_mut().zip(d.dofs) {
            *s = (spec.min - STOP_MARGIN_RAD, spec.max + STOP_MARGIN_RAD);
        }
        Self {
            position_rad,
            velocity_rad_per_s: [0.0; oc5::DOF_COUNT],
            stops,
            t_s: None,
            command: ActuatorCommand::DISABLED,
            applied_torque_nm: [0.0; oc5::DOF_COUNT],
            _rng: SplitMix64::new(seed),
        }
    }

    /// True joint positions, rad.
    pub fn position_rad(&self) -> [f64; oc5::DOF_COUNT] {
        self.position_rad
    }

    /// Places joint `index` at `position_rad` moving at `velocity_rad_per_s`.
    pub fn set_joint(&mut self, index: usize, position_rad: f64, velocity_rad_per_s: f64) {
        self.position_rad[index] = position_rad;
        self.velocity_rad_per_s[index] = velocity_rad_per_s;
    }

    fn step(&mut self, h: f64) {
        for j in 0..oc5::DOF_COUNT {
            let motor = if self.command.enabled {
                let t = self.command.motor_torque_nm[j];
                if t.is_finite() {
                    t.clamp(-PEAK_TORQUE_NM, PEAK_TORQUE_NM)
                } else {
                    0.0
                }
            } else {
                0.0
            };
            self.applied_torque_nm[j] = motor;
            let (q, v) = (self.position_rad[j], self.velocity_rad_per_s[j]);
            let mut tau = motor
                + friction(
                    v,
                    VISCOUS_NM_S_PER_RAD,
                    COULOMB_NM,
                    COULOMB_SMOOTHING_RAD_PER_S,
                );
            let (lo, hi) = self.stops[j];
            if q < lo {
                tau +=
                    (STOP_STIFFNESS_NM_PER_RAD * (lo - q) - STOP_DAMPING_NM_S_PER_RAD * v).max(0.0);
            } else if q > hi {
                tau -=
                    (STOP_STIFFNESS_NM_PER_RAD * (q - hi) + STOP_DAMPING_NM_S_PER_RAD * v).max(0.0);
            }
            let v_next = v + h * tau / OC5_JOINT_INERTIA_KGM2;
            self.velocity_rad_per_s[j] = v_next;
            self.position_rad[j] = q + h * v_next;
        }
    }
}

impl Hardware for Oc5Sim {
    fn read(&mut self, now_s: f64, frame: &mut SensorFrame) {
        match self.t_s {
            None => self.t_s = Some(now_s),
            Some(t) => {
                let (n, h) = substeps(now_s - t);
                for _ in 0..n {
                    self.step(h);
                }
                if now_s > t {
                    self.t_s = Some(now_s);
                }
            }
        }
        frame.position = [0.0; crate::hardware::MAX_CHANNELS];
        frame.force = [0.0; crate::runtime::MAX_FORCES];
        for j in 0..oc5::DOF_COUNT {
            frame.position[j] = quantize_angle(self.position_rad[j], COUNTS_PER_REV);
            frame.force[j] = self.applied_torque_nm[j];
        }
        frame.valid = true;
    }

    fn write(&mut self, _now_s: f64, command: &ActuatorCommand) {
        self.command = *command;
        if !command.enabled {
            self.applied_torque_nm = [0.0; oc5::DOF_COUNT];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_torque_accelerates_as_inertia_says() {
        let mut sim = Oc5Sim::new(0);
        let mut frame = SensorFrame::default();
        sim.read(0.0, &mut frame);
        let mut cmd = ActuatorCommand {
            enabled: true,
            ..ActuatorCommand::DISABLED
        };
        // 1.3 N·m: 1 N·m net after Coulomb friction at speed.
        cmd.motor_torque_nm[oc5::IE_ROTATION] = 1.0 + COULOMB_NM;
        sim.write(0.0, &cmd);
        sim.read(0.2, &mut frame);
        let v = sim.velocity_rad_per_s[oc5::IE_ROTATION];
        // a ≈ 1 / 0.05 = 20 rad/s² (minus viscous and the friction ramp-up) ⇒ v ≈ 4 rad/s.
        assert!(v > 3.5 && v < 4.05, "{v}");
    }
}
