//! Segment poses of the arm in each device's DoF coordinates: the limb's weight as generalized
//! forces and its diagonal added inertia.
//!
//! Three rigid segments (upper arm, forearm, hand held straight in line with the forearm). A
//! rotational DoF is a joint axis `a` through a pivot `p`, moving every segment from
//! `first_segment` on; positive DoF motion turns those segments right-handedly about `a`.
//! Then the weight's generalized force is `a · Σ (c_s − p) × (−m_s g up)` (= `−∂V/∂q`, so the
//! weight is conservative), and the added inertia is
//! `Σ m_s |(c_s − p)⊥a|² + I_t,s (1 − (a·d_s)²) + I_l,s (a·d_s)²` (diagonal of the mass matrix).
//! Axes and their signs follow `kinematics::arm` (AssistOn-Arm) and
//! `kinematics::oc5::movements` (5-DoF device); see the [`super`] docs.

use nalgebra::{Matrix3, Vector3};

use super::params::SegmentParams;
use crate::device::{DeviceModel, assiston, oc5};
use crate::sample::MAX_DOFS;

type V3 = Vector3<f64>;

#[derive(Debug, Clone, Copy)]
struct Segment {
    mass_kg: f64,
    com_m: V3,
    dir: V3,
    transverse_inertia_kgm2: f64,
    axial_inertia_kgm2: f64,
}

#[derive(Debug, Clone, Copy)]
struct Axis {
    dof: usize,
    axis: V3,
    pivot_m: V3,
    first_segment: usize,
}

/// The arm's segments and joint axes at one configuration.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pose {
    up: V3,
    segments: [Segment; 3],
    axes: [Axis; 5],
}

fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

impl Pose {
    /// Pose of the arm for `model` at DoF positions `q` (already sanitised: finite).
    pub(crate) fn new(model: DeviceModel, s: &SegmentParams, q: &[f64; MAX_DOFS]) -> Self {
        // Segment directions, the elbow, the up direction and the five joint axes.
        let (up, d_u, d_f, axes_dirs, dofs) = match model {
            DeviceModel::AssistOnArm => {
                // Base frame of kinematics::arm: x anterior, y left, z up (right arm).
                // P = Rz(alpha_1), U = P Ry(−theta), L = U Rz(alpha_2); the humerus runs along
                // −u_z from the GH centre, the forearm along L (sin a3, 0, −cos a3).
                let rp = rot_z(q[assiston::ABDUCTION]);
                let u = rp * rot_y(-q[assiston::FLEXION]);
                let l = u * rot_z(q[assiston::IE_ROTATION]);
                let (s3, c3) = q[assiston::ELBOW].sin_cos();
                let d_u: V3 = -u.column(2).into_owned();
                let d_f: V3 = l * V3::new(s3, 0.0, -c3);
                let axes = [
                    V3::z(),
                    -rp.column(1).into_owned(),
                    u.column(2).into_owned(),
                    -l.column(1).into_owned(),
                    d_f,
                ];
                let dofs = [
                    assiston::ABDUCTION,
                    assiston::FLEXION,
                    assiston::IE_ROTATION,
                    assiston::ELBOW,
                    assiston::PRONATION,
                ];
                (V3::z(), d_u, d_f, axes, dofs)
            }
            DeviceModel::Overconstrained5Dof => {
                // kinematics::oc5 frames: +X up, +Z forwards, +Y lateral; flexion 0 = upper arm
                // horizontal; zeta = 0 flexes the forearm towards the upper arm's −x side.
                let (ss, cs) = q[oc5::SHOULDER_FLEXION].sin_cos();
                let (sa, ca) = q[oc5::SHOULDER_ABDUCTION].sin_cos();
                let (sz, cz) = q[oc5::IE_ROTATION].sin_cos();
                let (se, ce) = q[oc5::ELBOW].sin_cos();
                let d_u = V3::new(ss, cs * sa, cs * ca);
                let n0 = V3::new(-cs, ss * sa, ss * ca);
                let n = n0 * cz + d_u.cross(&n0) * sz;
                let d_f = d_u * ce + n * se;
                let axes = [
                    V3::new(0.0, ca, -sa),
                    V3::new(-1.0, 0.0, 0.0),
                    d_u,
                    d_u.cross(&n),
                    d_f,
                ];
                let dofs = [
                    oc5::SHOULDER_FLEXION,
                    oc5::SHOULDER_ABDUCTION,
                    oc5::IE_ROTATION,
                    oc5::ELBOW,
                    oc5::PRONATION,
                ];
                (V3::x(), d_u, d_f, axes, dofs)
            }
        };
        let elbow = d_u * s.upper_arm_length_m;
        let segments = [
            Segment {
                mass_kg: s.upper_arm_mass_kg,
                com_m: d_u * (s.upper_arm_com_fraction * s.upper_arm_length_m),
                dir: d_u,
                transverse_inertia_kgm2: s.upper_arm_mass_kg
                    * (s.upper_arm_gyration_fraction * s.upper_arm_length_m).powi(2),
                axial_inertia_kgm2: s.upper_arm_mass_kg * s.upper_arm_axial_gyration_m.powi(2),
            },
            Segment {
                mass_kg: s.forearm_mass_kg,
                com_m: elbow + d_f * (s.forearm_com_fraction * s.forearm_length_m),
                dir: d_f,
                transverse_inertia_kgm2: s.forearm_mass_kg
                    * (s.forearm_gyration_fraction * s.forearm_length_m).powi(2),
                axial_inertia_kgm2: s.forearm_mass_kg * s.forearm_axial_gyration_m.powi(2),
            },
            Segment {
                mass_kg: s.hand_mass_kg,
                com_m: elbow + d_f * (s.forearm_length_m + s.hand_com_from_wrist_m),
                dir: d_f,
                transverse_inertia_kgm2: s.hand_mass_kg * s.hand_gyration_m.powi(2),
                axial_inertia_kgm2: s.hand_mass_kg * s.hand_axial_gyration_m.powi(2),
            },
        ];
        let pivots = [V3::zeros(), V3::zeros(), V3::zeros(), elbow, elbow];
        let first = [0, 0, 0, 1, 1];
        let mut axes = [Axis {
            dof: 0,
            axis: V3::zeros(),
            pivot_m: V3::zeros(),
            first_segment: 0,
        }; 5];
        for i in 0..5 {
            axes[i] = Axis {
                dof: dofs[i],
                axis: axes_dirs[i],
                pivot_m: pivots[i],
                first_segment: first[i],
            };
        }
        Self { up, segments, axes }
    }

    /// Adds the limb's weight as generalized forces to `force` (N·m on the joint axes, N on the
    /// AssistOn-Arm GH translations).
    pub(crate) fn add_gravity(
        &self,
        model: DeviceModel,
        s: &SegmentParams,
        force: &mut [f64; MAX_DOFS],
    ) {
        let g = s.gravity_m_per_s2;
        for ax in &self.axes {
            let mut torque = V3::zeros();
            for seg in &self.segments[ax.first_segment..] {
                let weight = self.up * (-seg.mass_kg * g);
                torque += (seg.com_m - ax.pivot_m).cross(&weight);
            }
            force[ax.dof] += ax.axis.dot(&torque);
        }
        if model == DeviceModel::AssistOnArm {
            // The whole arm translates with the GH centre: its weight pulls gh_z down.
            force[assiston::GH_Z] -= s.arm_mass_kg() * g;
        }
    }

    /// Writes the diagonal added inertia (kg·m² on the joint axes, kg on the GH translations).
    pub(crate) fn inertia(
        &self,
        model: DeviceModel,
        s: &SegmentParams,
        inertia: &mut [f64; MAX_DOFS],
    ) {
        for ax in &self.axes {
            let mut total = 0.0;
            for seg in &self.segments[ax.first_segment..] {
                let r = seg.com_m - ax.pivot_m;
                let perp = r - ax.axis * r.dot(&ax.axis);
                let cos2 = ax.axis.dot(&seg.dir).powi(2).min(1.0);
                total += seg.mass_kg * perp.norm_squared()
                    + seg.transverse_inertia_kgm2 * (1.0 - cos2)
                    + seg.axial_inertia_kgm2 * cos2;
            }
            inertia[ax.dof] = total;
        }
        if model == DeviceModel::AssistOnArm {
            let m = s.arm_mass_kg();
            inertia[assiston::GH_X] = m;
            inertia[assiston::GH_Z] = m;
            // Hand about the wrist centre (both wrist axes transverse to the hand).
            let hand =
                s.hand_mass_kg * (s.hand_com_from_wrist_m.powi(2) + s.hand_gyration_m.powi(2));
            inertia[assiston::WRIST_FLEXION] = hand;
            inertia[assiston::WRIST_DEVIATION] = hand;
        }
    }
}
