//! Rigid-body dynamics of the 5-DoF mechanism (001 Ch. 3: eqs. 3.1, 3.10–3.14, 3.22–3.24).
//!
//! **Generalized coordinates**: the five movement angles `q = (shoulder_flexion,
//! shoulder_abduction, ie_rotation, elbow, pronation)` of [`super::movements`] (device DoF
//! order). Every body's motion follows from `q` through the closed-form inverse kinematics, so
//! `q` is a set of independent coordinates (away from singularities and from the
//! `shoulder_flexion = ±90°` gimbal of eq. 2.12).
//!
//! **Bodies** (13, all with diagonal central inertia as in eq. 3.12; values in
//! [`Oc5Inertia`]): per leg `i` the bottom link between `p_i` and `q_i` (angular velocity
//! `phi1' p`), the bottom link between `q_i` and `r_i` (`phi1' p + phi2' q`), the long middle
//! link (`Rb_o Rz(theta1_i)`, carrying `r_i` at the shoulder and `v_i` at the elbow; the two
//! halves split by the imaginary joint are one body), the upper link between `v_i` and `w_i`;
//! and the forearm platform (`Rb_o R_o`, eq. 3.4). Bottom links and middle links turn about the
//! shoulder `S` (origin); the upper links and the platform about the elbow
//! `E = shoulder_elbow_m · Rb_o t`, which moves.
//!
//! **Gravity**: `gravity_m_per_s2`, default `(−9.81, 0, 0)` (`+X` points to the head, 001
//! §4.2); `V = −sum m g · c`.
//!
//! **Equations of motion.** The thesis writes Lagrange's equations with multipliers (eq. 3.1)
//! in redundant coordinates: first in the output coordinates with the constraint Jacobian
//! `J_x` to find the multipliers (eqs. 3.13, 3.23), then in the actuated coordinates with
//! `J_q` (eqs. 3.14, 3.24). Eliminating the multipliers gives the same actuator torques as
//! Lagrange's equations in the independent coordinates `q` combined with virtual work:
//!
//! ```text
//! M(q) q'' + M'(q, q') q' − ½ ∂(q'^T M q')/∂q + ∂V/∂q = Q = J_a(q)^T tau
//! ```
//!
//! with `J_a = ∂q_act/∂q` the map from movement rates to the actuated joint rates
//! `q_act = (phi1_0, phi1_1, phi2_1, phi1_2, phi2_2)` (eq. 3.24, via the Jacobians of
//! [`super::upper`] and [`super::lower`]). `M` is assembled analytically from the body
//! velocity Jacobians; its derivatives are central finite differences (step 1e-5 rad,
//! truncation ~1e-10 relative). The model is frictionless, so `tau · q_act' = d(T + V)/dt`.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::lower::{LowerPose, LowerSolution, lower_inverse, lower_rotation};
use super::upper::{
    UpperPose, UpperSolution, theta2_rates, upper_euler_rate_matrix, upper_inverse,
    upper_inverse_jacobian_at,
};
use super::{KinematicsError, Movements, Oc5Geometry, T, U, movements_to_poses};

/// Assumed mass properties (001 gives none; every link is "a part of a hollow cylinder",
/// eq. 3.12). All bodies except the platform have isotropic central inertia `m k^2`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Oc5Inertia {
    /// Shoulder–elbow distance, m (0.33 m, male humerus, 000 Table 4.3).
    pub shoulder_elbow_m: f64,
    /// Radius of the bottom links' arcs around the shoulder, m (0.15 m).
    pub bottom_radius_m: f64,
    /// Radius of the upper links' arcs around the elbow, m (0.10 m).
    pub upper_radius_m: f64,
    /// Mass of each bottom link `p–q`, kg (0.30 kg; carries a motor's output).
    pub bottom_first_link_kg: f64,
    /// Mass of each bottom link `q–r`, kg (0.25 kg).
    pub bottom_second_link_kg: f64,
    /// Mass of each long middle link `r–v`, kg (0.40 kg).
    pub middle_link_kg: f64,
    /// Mass of each upper link `v–w`, kg (0.15 kg).
    pub upper_link_kg: f64,
    /// Radius of gyration of the links about their centres of mass, m (0.03 m).
    pub link_gyration_radius_m: f64,
    /// Mass of the forearm platform (cuff + forearm support), kg (0.50 kg).
    pub platform_kg: f64,
    /// Distance of the platform's centre of mass from the elbow along the forearm, m (0.10 m).
    pub platform_com_m: f64,
    /// Central inertia of the platform in its own frame (`z` along the platform axis
    /// `R_o^T O_r = u`), kg·m² (2.5e-3, 2.5e-3, 0.5e-3).
    pub platform_inertia_kgm2: [f64; 3],
    /// Gravitational acceleration in the shoulder frame, m/s² ((−9.81, 0, 0)).
    pub gravity_m_per_s2: [f64; 3],
}

impl Default for Oc5Inertia {
    fn default() -> Self {
        Self {
            shoulder_elbow_m: 0.33,
            bottom_radius_m: 0.15,
            upper_radius_m: 0.10,
            bottom_first_link_kg: 0.30,
            bottom_second_link_kg: 0.25,
            middle_link_kg: 0.40,
            upper_link_kg: 0.15,
            link_gyration_radius_m: 0.03,
            platform_kg: 0.50,
            platform_com_m: 0.10,
            platform_inertia_kgm2: [2.5e-3, 2.5e-3, 0.5e-3],
            gravity_m_per_s2: [-9.81, 0.0, 0.0],
        }
    }
}

const BODIES: usize = 13;

/// `(v_com, omega)` of every body.
type Twists = [(Vector3<f64>, Vector3<f64>); BODIES];
/// `(M, dV/dq, J_a)`.
type MassGravity = (SMatrix<f64, 5, 5>, SVector<f64, 5>, SMatrix<f64, 5, 5>);

/// Everything about one configuration that the velocities need.
struct Config {
    pu: UpperPose,
    pl: LowerPose,
    upper: UpperSolution,
    lower: LowerSolution,
    rb: Matrix3<f64>,
    elbow: Vector3<f64>,
    /// Centres of mass (shoulder frame), masses, world inertia tensors.
    com: [Vector3<f64>; BODIES],
    mass: [f64; BODIES],
    inertia: [Matrix3<f64>; BODIES],
    /// Bodies turning about the elbow (their velocity includes `E'`).
    about_elbow: [bool; BODIES],
}

fn unit_mid(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let s = a + b;
    let n = s.norm();
    if n > 1e-12 { s / n } else { *a }
}

fn check_q(q: &[f64; 5], names: &[&'static str; 5]) -> Result<(), KinematicsError> {
    for i in 0..5 {
        if !q[i].is_finite() {
            return Err(KinematicsError::NonFinite { field: names[i] });
        }
    }
    Ok(())
}

const Q_NAMES: [&str; 5] = ["q[0]", "q[1]", "q[2]", "q[3]", "q[4]"];
const QD_NAMES: [&str; 5] = ["q_dot[0]", "q_dot[1]", "q_dot[2]", "q_dot[3]", "q_dot[4]"];
const QDD_NAMES: [&str; 5] = [
    "q_ddot[0]",
    "q_ddot[1]",
    "q_ddot[2]",
    "q_ddot[3]",
    "q_ddot[4]",
];

fn configure(
    g: &Oc5Geometry,
    inertia: &Oc5Inertia,
    q: &[f64; 5],
) -> Result<Config, KinematicsError> {
    check_q(q, &Q_NAMES)?;
    let (pu, pl) = movements_to_poses(&Movements::from_array(*q));
    let upper = upper_inverse(g, &pu)?;
    let lower = lower_inverse(g, &pl, &upper.theta1_rad)?;
    let rb = lower_rotation(&pl);
    let elbow = inertia.shoulder_elbow_m * (rb * T);
    let k2 = inertia.link_gyration_radius_m * inertia.link_gyration_radius_m;
    let iso = |m: f64| Matrix3::from_diagonal_element(m * k2);
    let mut com = [Vector3::zeros(); BODIES];
    let mut mass = [0.0; BODIES];
    let mut inert = [Matrix3::zeros(); BODIES];
    let mut about_elbow = [false; BODIES];
    for i in 0..3 {
        let p = Vector3::from(lower.p[i]);
        let qa = Vector3::from(lower.q[i]);
        let r = Vector3::from(lower.r[i]);
        let v = rb * Vector3::from(upper.v[i]);
        let w = rb * Vector3::from(upper.w[i]);
        let b = 4 * i;
        com[b] = inertia.bottom_radius_m * unit_mid(&p, &qa);
        mass[b] = inertia.bottom_first_link_kg;
        com[b + 1] = inertia.bottom_radius_m * unit_mid(&qa, &r);
        mass[b + 1] = inertia.bottom_second_link_kg;
        com[b + 2] = 0.5 * (inertia.bottom_radius_m * r + elbow + inertia.upper_radius_m * v);
        mass[b + 2] = inertia.middle_link_kg;
        com[b + 3] = elbow + inertia.upper_radius_m * unit_mid(&v, &w);
        mass[b + 3] = inertia.upper_link_kg;
        about_elbow[b + 3] = true;
        for k in 0..4 {
            inert[b + k] = iso(mass[b + k]);
        }
    }
    let rf = rb * pu.rotation();
    com[12] = elbow + inertia.platform_com_m * (rf * U);
    mass[12] = inertia.platform_kg;
    let ip = inertia.platform_inertia_kgm2;
    inert[12] = rf * Matrix3::from_diagonal(&Vector3::new(ip[0], ip[1], ip[2])) * rf.transpose();
    about_elbow[12] = true;
    Ok(Config {
        pu,
        pl,
        upper,
        lower,
        rb,
        elbow,
        com,
        mass,
        inertia: inert,
        about_elbow,
    })
}

/// Body velocities `(v_com, omega)` and the actuated joint rates for movement rates `qd`
/// (linear in `qd`).
fn velocities(c: &Config, qd: &[f64; 5]) -> Result<(Twists, [f64; 5]), KinematicsError> {
    let sigma_d = qd[0];
    let varphi_d = -qd[1];
    let euler_d = Vector3::new(qd[2], -qd[3], qd[4]);
    let omega_b = varphi_d * Vector3::x() + sigma_d * (super::rx(c.pl.varphi_rad) * Vector3::y());
    let axis_t = c.rb * T;
    let omega_rel = upper_euler_rate_matrix(&c.pu) * euler_d;
    let theta1_d = upper_inverse_jacobian_at(&c.upper)? * omega_rel;
    let theta2_d = theta2_rates(&c.upper, &omega_rel).ok_or(KinematicsError::Singular)?;
    let elbow_d = omega_b.cross(&c.elbow);
    let mut out = [(Vector3::zeros(), Vector3::zeros()); BODIES];
    let mut phi1_d = [0.0; 3];
    let mut phi2_d = [0.0; 3];
    for i in 0..3 {
        let p = Vector3::from(c.lower.p[i]);
        let qa = Vector3::from(c.lower.q[i]);
        let r = Vector3::from(c.lower.r[i]);
        let d = p.dot(&qa.cross(&r));
        if d.abs() < 1e-12 {
            return Err(KinematicsError::Singular);
        }
        let omega_mid = omega_b + theta1_d[i] * axis_t;
        phi1_d[i] = qa.cross(&r).dot(&omega_mid) / d;
        phi2_d[i] = -p.cross(&r).dot(&omega_mid) / d;
        let w_a = phi1_d[i] * p;
        let w_b = w_a + phi2_d[i] * qa;
        let v_up = Vector3::from(c.upper.v[i]);
        let w_up = omega_b + c.rb * (theta1_d[i] * T - theta2_d[i] * v_up);
        let b = 4 * i;
        out[b] = (w_a.cross(&c.com[b]), w_a);
        out[b + 1] = (w_b.cross(&c.com[b + 1]), w_b);
        out[b + 2] = (omega_mid.cross(&c.com[b + 2]), omega_mid);
        out[b + 3] = (elbow_d + w_up.cross(&(c.com[b + 3] - c.elbow)), w_up);
    }
    let w_p = omega_b + c.rb * omega_rel;
    out[12] = (elbow_d + w_p.cross(&(c.com[12] - c.elbow)), w_p);
    debug_assert!(c.about_elbow[12] && c.about_elbow[3]);
    let act = [phi1_d[0], phi1_d[1], phi2_d[1], phi1_d[2], phi2_d[2]];
    Ok((out, act))
}

fn basis(j: usize) -> [f64; 5] {
    let mut e = [0.0; 5];
    e[j] = 1.0;
    e
}

/// Mass matrix, gravity vector `∂V/∂q` and `J_a` at a configuration.
fn mass_gravity(c: &Config, inertia: &Oc5Inertia) -> Result<MassGravity, KinematicsError> {
    let gvec = Vector3::from(inertia.gravity_m_per_s2);
    let mut cols = [[(Vector3::zeros(), Vector3::zeros()); BODIES]; 5];
    let mut ja = SMatrix::<f64, 5, 5>::zeros();
    for j in 0..5 {
        let (v, act) = velocities(c, &basis(j))?;
        cols[j] = v;
        for k in 0..5 {
            ja[(k, j)] = act[k];
        }
    }
    let mut m = SMatrix::<f64, 5, 5>::zeros();
    let mut grav = SVector::<f64, 5>::zeros();
    for a in 0..5 {
        for b in a..5 {
            let mut s = 0.0;
            for k in 0..BODIES {
                let (va, wa) = cols[a][k];
                let (vb, wb) = cols[b][k];
                s += c.mass[k] * va.dot(&vb) + wa.dot(&(c.inertia[k] * wb));
            }
            m[(a, b)] = s;
            m[(b, a)] = s;
        }
        // dV/dq_a = −sum m g · dc/dq_a
        grav[a] = -(0..BODIES)
            .map(|k| c.mass[k] * gvec.dot(&cols[a][k].0))
            .sum::<f64>();
    }
    Ok((m, grav, ja))
}

fn mass_at(
    g: &Oc5Geometry,
    inertia: &Oc5Inertia,
    q: &[f64; 5],
) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
    let c = configure(g, inertia, q)?;
    Ok(mass_gravity(&c, inertia)?.0)
}

/// Kinetic and potential energy `(T, V)` in J at `(q, q_dot)` (module docs).
///
/// Fails like the inverse kinematics where the pose cannot be solved or is singular.
pub fn energy(
    g: &Oc5Geometry,
    inertia: &Oc5Inertia,
    q: &[f64; 5],
    q_dot: &[f64; 5],
) -> Result<(f64, f64), KinematicsError> {
    check_q(q_dot, &QD_NAMES)?;
    let c = configure(g, inertia, q)?;
    let (vel, _) = velocities(&c, q_dot)?;
    let gvec = Vector3::from(inertia.gravity_m_per_s2);
    let mut t = 0.0;
    let mut v = 0.0;
    for k in 0..BODIES {
        let (lin, ang) = vel[k];
        t += 0.5 * c.mass[k] * lin.norm_squared() + 0.5 * ang.dot(&(c.inertia[k] * ang));
        v -= c.mass[k] * gvec.dot(&c.com[k]);
    }
    Ok((t, v))
}

/// `J_a = ∂q_act/∂q` (5×5): actuated joint rates `(phi1_0, phi1_1, phi2_1, phi1_2, phi2_2)'`
/// for movement rates `q'`.
pub fn actuated_rate_jacobian(
    g: &Oc5Geometry,
    q: &[f64; 5],
) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
    let c = configure(g, &Oc5Inertia::default(), q)?;
    let mut ja = SMatrix::<f64, 5, 5>::zeros();
    for j in 0..5 {
        let (_, act) = velocities(&c, &basis(j))?;
        for k in 0..5 {
            ja[(k, j)] = act[k];
        }
    }
    Ok(ja)
}

/// Generalized forces `Q` (N·m, conjugate to the movement angles `q`) needed for the
/// trajectory point `(q, q', q'')`: left-hand side of the equations of motion (module docs).
pub fn generalized_forces(
    g: &Oc5Geometry,
    inertia: &Oc5Inertia,
    q: &[f64; 5],
    q_dot: &[f64; 5],
    q_ddot: &[f64; 5],
) -> Result<[f64; 5], KinematicsError> {
    Ok(dynamics_terms(g, inertia, q, q_dot, q_ddot)?.0.into())
}

#[allow(clippy::type_complexity)]
fn dynamics_terms(
    g: &Oc5Geometry,
    inertia: &Oc5Inertia,
    q: &[f64; 5],
    q_dot: &[f64; 5],
    q_ddot: &[f64; 5],
) -> Result<(SVector<f64, 5>, SMatrix<f64, 5, 5>), KinematicsError> {
    check_q(q_dot, &QD_NAMES)?;
    check_q(q_ddot, &QDD_NAMES)?;
    const H: f64 = 1e-5;
    let c = configure(g, inertia, q)?;
    let (m, grav, ja) = mass_gravity(&c, inertia)?;
    let qd = SVector::<f64, 5>::from(*q_dot);
    let qdd = SVector::<f64, 5>::from(*q_ddot);
    let shifted = |dir: &[f64; 5], s: f64| {
        let mut x = *q;
        for i in 0..5 {
            x[i] += s * dir[i];
        }
        x
    };
    // M' q' along the path, and ½ q'^T (∂M/∂q_j) q'.
    let mut coriolis = SVector::<f64, 5>::zeros();
    if qd.norm() > 0.0 {
        let m_plus = mass_at(g, inertia, &shifted(q_dot, H))?;
        let m_minus = mass_at(g, inertia, &shifted(q_dot, -H))?;
        coriolis += (m_plus - m_minus) / (2.0 * H) * qd;
        for j in 0..5 {
            let e = basis(j);
            let dm = (mass_at(g, inertia, &shifted(&e, H))?
                - mass_at(g, inertia, &shifted(&e, -H))?)
                / (2.0 * H);
            coriolis[j] -= 0.5 * qd.dot(&(dm * qd));
        }
    }
    Ok((m * qdd + coriolis + grav, ja))
}

/// Actuated joint torques `tau` (N·m) at `(phi1_0, phi1_1, phi2_1, phi1_2, phi2_2)` (eq. 3.24
/// order, 0-based legs) for the trajectory point `(q, q', q'')` of the movement angles:
/// `J_a^T tau = Q` (module docs). Frictionless; gravity per [`Oc5Inertia`].
///
/// Errors: those of the inverse kinematics; [`KinematicsError::Singular`] where the actuated
/// joints do not determine the motion (`J_a` not invertible) or a leg is singular.
pub fn inverse_dynamics(
    g: &Oc5Geometry,
    inertia: &Oc5Inertia,
    q: &[f64; 5],
    q_dot: &[f64; 5],
    q_ddot: &[f64; 5],
) -> Result<[f64; 5], KinematicsError> {
    let (forces, ja) = dynamics_terms(g, inertia, q, q_dot, q_ddot)?;
    let lu = ja.transpose().lu();
    let tau = lu.solve(&forces).ok_or(KinematicsError::Singular)?;
    if tau.iter().any(|x| !x.is_finite()) {
        return Err(KinematicsError::Singular);
    }
    Ok(tau.into())
}
