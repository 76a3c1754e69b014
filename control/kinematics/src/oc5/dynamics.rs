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
//! velocity Jacobians. The velocity-product terms `M' q' − ½ ∂(q'^T M q')/∂q` are those of the
//! same Lagrangian written body by body — each body's Newton–Euler inertia force projected on
//! its velocity Jacobian (Kane's form; for rigid bodies with independent coordinates it is
//! Lagrange's), at `q'' = 0`:
//!
//! ```text
//! h_v(q, q') = sum_k J_v,k^T m_k (J_v,k' q') + J_w,k^T (I_k (J_w,k' q') + w_k × I_k w_k)
//! ```
//!
//! with `w_k` body `k`'s angular velocity, `I_k` its inertia tensor in the shoulder frame and
//! `J_k' q'` — its acceleration at `q'' = 0` — a central finite difference of the body
//! velocities along the path, `(J_k(q + H q') − J_k(q − H q')) q' / 2H` (H = 1e-5): two more
//! configurations, where differentiating `M` itself took twelve. Both are differences of the
//! same exact terms; they agree to ~1e-7 relative (a test keeps the former as the reference).
//! The model is frictionless, so `tau · q_act' = d(T + V)/dt`.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::lower::LowerSolution;
use super::model::Oc5Model;
use super::upper::{
    UpperSolution, euler_rate_matrix, theta2_rate_factors, upper_inverse_jacobian_at,
};
use super::{
    KinematicsError, Movements, Oc5Geometry, Report, T, U, movements_to_poses, rx_of, ry_of, rz_of,
};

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
    /// The rate-independent factors of [`velocities`] (an error where a leg is singular).
    rates: Result<RateMap, KinematicsError>,
}

/// The factors of the (linear) map from movement rates to body velocities that depend only on
/// the configuration: worked out once per configuration instead of in every call of
/// [`velocities`] (the mass matrix alone calls it five times), with the same arithmetic, so
/// the velocities are the same bit for bit.
#[derive(Clone, Copy)]
struct RateMap {
    /// `Rx(varphi) e_y`: `omega_b = varphi' e_x + sigma' Rx(varphi) e_y`.
    sigma_axis: Vector3<f64>,
    /// `T = Rb_o t`, the imaginary joints' axis.
    axis_t: Vector3<f64>,
    /// `upper::upper_euler_rate_matrix`: platform angular velocity for the Z-Y-Z rates.
    euler: Matrix3<f64>,
    /// [`upper_inverse_jacobian_at`]: `theta1'` for the platform angular velocity.
    theta1: Matrix3<f64>,
    /// Per upper leg `(m_i, d_i)`: `theta2_i' = −omega · m_i / d_i`
    /// ([`theta2_rate_factors`]).
    theta2: [(Vector3<f64>, f64); 3],
    /// Per bottom leg `(q_i × r_i, p_i × r_i, D_i = p_i · (q_i × r_i))` (lower module docs).
    legs: [(Vector3<f64>, Vector3<f64>, f64); 3],
}

fn rate_map(
    trig: &PoseTrig,
    rx_varphi: &Matrix3<f64>,
    upper: &UpperSolution,
    lower: &LowerSolution,
    rb: &Matrix3<f64>,
) -> Result<RateMap, KinematicsError> {
    let theta1 = upper_inverse_jacobian_at(upper)?;
    let theta2 = theta2_rate_factors(upper).ok_or(KinematicsError::Singular)?;
    let mut legs = [(Vector3::zeros(), Vector3::zeros(), 0.0); 3];
    for i in 0..3 {
        let p = Vector3::from(lower.p[i]);
        let qa = Vector3::from(lower.q[i]);
        let r = Vector3::from(lower.r[i]);
        let q_r = qa.cross(&r);
        let d = p.dot(&q_r);
        if d.abs() < 1e-12 {
            return Err(KinematicsError::Singular);
        }
        legs[i] = (q_r, p.cross(&r), d);
    }
    Ok(RateMap {
        sigma_axis: rx_varphi * Vector3::y(),
        axis_t: rb * T,
        euler: euler_rate_matrix(trig.zeta, trig.psi),
        theta1,
        theta2,
        legs,
    })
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
    // The same error order as solving with the free functions: the pose, then the geometry.
    check_q(q, &Q_NAMES)?;
    configure_with(&Oc5Model::new(g)?, inertia, q)
}

/// `(sin, cos)` of the five pose angles of one configuration, each evaluated once: the
/// upper platform's `R_o = Rz(zeta) Ry(psi) Rz(xi)`, the upper arm's `Rb_o = Rx(varphi)
/// Ry(sigma)` and the Euler-rate matrix all need them, and used to evaluate them separately
/// (thirteen `sin_cos` where five do; the same values, so the same results).
struct PoseTrig {
    zeta: (f64, f64),
    psi: (f64, f64),
    xi: (f64, f64),
    varphi: (f64, f64),
    sigma: (f64, f64),
}

/// [`configure`] with the geometry prepared once.
fn configure_with(
    model: &Oc5Model,
    inertia: &Oc5Inertia,
    q: &[f64; 5],
) -> Result<Config, KinematicsError> {
    check_q(q, &Q_NAMES)?;
    let (pu, pl) = movements_to_poses(&Movements::from_array(*q));
    let trig = PoseTrig {
        zeta: pu.zeta_rad.sin_cos(),
        psi: pu.psi_rad.sin_cos(),
        xi: pu.xi_rad.sin_cos(),
        varphi: pl.varphi_rad.sin_cos(),
        sigma: pl.sigma_rad.sin_cos(),
    };
    // `UpperPose::rotation` and `lower_rotation`, from the same sines and cosines. The poses
    // are finite (q is), as the solvers' own checks would find.
    let r_o = rz_of(trig.zeta) * ry_of(trig.psi) * rz_of(trig.xi);
    let rx_varphi = rx_of(trig.varphi);
    let rb = rx_varphi * ry_of(trig.sigma);
    let upper = model.upper().solve(&r_o, Report::AxesOnly)?;
    let lower = model
        .lower()
        .solve(&rb, &upper.theta1_rad, Report::AxesOnly)?;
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
    let rf = rb * r_o;
    com[12] = elbow + inertia.platform_com_m * (rf * U);
    mass[12] = inertia.platform_kg;
    let ip = inertia.platform_inertia_kgm2;
    inert[12] = rf * Matrix3::from_diagonal(&Vector3::new(ip[0], ip[1], ip[2])) * rf.transpose();
    about_elbow[12] = true;
    let rates = rate_map(&trig, &rx_varphi, &upper, &lower, &rb);
    Ok(Config {
        upper,
        lower,
        rb,
        elbow,
        com,
        mass,
        inertia: inert,
        about_elbow,
        rates,
    })
}

/// Body velocities `(v_com, omega)` and the actuated joint rates for movement rates `qd`
/// (linear in `qd`).
/// Writes the velocities into `out` (a buffer of the caller's: several are kept at once).
fn velocities(c: &Config, qd: &[f64; 5], out: &mut Twists) -> Result<[f64; 5], KinematicsError> {
    let map = c.rates.as_ref().map_err(|e| *e)?;
    let sigma_d = qd[0];
    let varphi_d = -qd[1];
    let euler_d = Vector3::new(qd[2], -qd[3], qd[4]);
    let omega_b = varphi_d * Vector3::x() + sigma_d * map.sigma_axis;
    let axis_t = map.axis_t;
    let omega_rel = map.euler * euler_d;
    let theta1_d = map.theta1 * omega_rel;
    let mut theta2_d = [0.0; 3];
    for i in 0..3 {
        let (m, d) = map.theta2[i];
        theta2_d[i] = -omega_rel.dot(&m) / d;
    }
    let elbow_d = omega_b.cross(&c.elbow);
    let mut phi1_d = [0.0; 3];
    let mut phi2_d = [0.0; 3];
    for i in 0..3 {
        let p = Vector3::from(c.lower.p[i]);
        let qa = Vector3::from(c.lower.q[i]);
        let (q_r, p_r, d) = map.legs[i];
        let omega_mid = omega_b + theta1_d[i] * axis_t;
        phi1_d[i] = q_r.dot(&omega_mid) / d;
        phi2_d[i] = -p_r.dot(&omega_mid) / d;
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
    Ok([phi1_d[0], phi1_d[1], phi2_d[1], phi1_d[2], phi2_d[2]])
}

/// Velocities of no body (a buffer for [`velocities`]).
const NO_TWISTS: Twists = [(Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.0)); BODIES];

fn basis(j: usize) -> [f64; 5] {
    let mut e = [0.0; 5];
    e[j] = 1.0;
    e
}

/// Mass matrix, gravity vector `∂V/∂q` and `J_a` at a configuration.
fn mass_gravity(c: &Config, inertia: &Oc5Inertia) -> Result<MassGravity, KinematicsError> {
    mass_gravity_columns(c, inertia, &mut [NO_TWISTS; 5])
}

/// [`mass_gravity`], writing the body velocities per unit rate into `cols` (`cols[j][k]`: body
/// `k` at `q' = e_j`, i.e. the columns of its velocity Jacobian).
fn mass_gravity_columns(
    c: &Config,
    inertia: &Oc5Inertia,
    cols: &mut [Twists; 5],
) -> Result<MassGravity, KinematicsError> {
    let gvec = Vector3::from(inertia.gravity_m_per_s2);
    let mut ja = SMatrix::<f64, 5, 5>::zeros();
    for j in 0..5 {
        let act = velocities(c, &basis(j), &mut cols[j])?;
        for k in 0..5 {
            ja[(k, j)] = act[k];
        }
    }
    // I_k w_k per column, formed once for all the pairs it appears in.
    let mut i_w = [[Vector3::zeros(); BODIES]; 5];
    for b in 0..5 {
        for k in 0..BODIES {
            i_w[b][k] = c.inertia[k] * cols[b][k].1;
        }
    }
    let mut m = SMatrix::<f64, 5, 5>::zeros();
    let mut grav = SVector::<f64, 5>::zeros();
    for a in 0..5 {
        for b in a..5 {
            let mut s = 0.0;
            for k in 0..BODIES {
                let (va, wa) = cols[a][k];
                let vb = cols[b][k].0;
                s += c.mass[k] * va.dot(&vb) + wa.dot(&i_w[b][k]);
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

/// Step of the central differences along the path, rad (module docs).
const PATH_STEP: f64 = 1e-5;

/// The velocity-product terms `h_v = M' q' − ½ ∂(q'^T M q')/∂q` at `c` (the configuration at
/// `q`) for rates `q_dot`, body by body (module docs); `cols` are `c`'s velocity Jacobians.
fn velocity_product(
    model: &Oc5Model,
    inertia: &Oc5Inertia,
    c: &Config,
    cols: &[Twists; 5],
    q: &[f64; 5],
    q_dot: &[f64; 5],
) -> Result<SVector<f64, 5>, KinematicsError> {
    let along = |s: f64, out: &mut Twists| -> Result<(), KinematicsError> {
        let mut x = *q;
        for i in 0..5 {
            x[i] += s * q_dot[i];
        }
        velocities(&configure_with(model, inertia, &x)?, q_dot, out).map(|_| ())
    };
    let (mut plus, mut minus, mut now) = (NO_TWISTS, NO_TWISTS, NO_TWISTS);
    along(PATH_STEP, &mut plus)?;
    along(-PATH_STEP, &mut minus)?;
    velocities(c, q_dot, &mut now)?;
    let mut h = SVector::<f64, 5>::zeros();
    for k in 0..BODIES {
        // Acceleration of the centre of mass and angular acceleration at q'' = 0.
        let a = (plus[k].0 - minus[k].0) / (2.0 * PATH_STEP);
        let alpha = (plus[k].1 - minus[k].1) / (2.0 * PATH_STEP);
        let w = now[k].1;
        let linear = c.mass[k] * a;
        let angular = c.inertia[k] * alpha + w.cross(&(c.inertia[k] * w));
        for j in 0..5 {
            h[j] += cols[j][k].0.dot(&linear) + cols[j][k].1.dot(&angular);
        }
    }
    Ok(h)
}

/// The terms of the equations of motion at one state `(q, q')` (module docs).
#[derive(Debug, Clone, Copy)]
pub struct RigidBodyTerms {
    /// The links' mass matrix `M(q)`.
    pub mass: SMatrix<f64, 5, 5>,
    /// `∂V/∂q`, N·m.
    pub gravity: SVector<f64, 5>,
    /// `J_a = ∂q_act/∂q`.
    pub ja: SMatrix<f64, 5, 5>,
    /// `h_v = M' q' − ½ ∂(q'^T M q')/∂q`, N·m (zero when not asked for).
    pub velocity_product: SVector<f64, 5>,
}

/// What a simulator integrating the equations of motion needs at `(q, q')`, from one
/// configuration at `q` (plus two for the velocity products, skipped when `moving` is false)
/// with the geometry prepared once.
pub fn rigid_body_terms(
    model: &Oc5Model,
    inertia: &Oc5Inertia,
    q: &[f64; 5],
    q_dot: &[f64; 5],
    moving: bool,
) -> Result<RigidBodyTerms, KinematicsError> {
    check_q(q_dot, &QD_NAMES)?;
    let c = configure_with(model, inertia, q)?;
    let mut cols = [NO_TWISTS; 5];
    let (mass, gravity, ja) = mass_gravity_columns(&c, inertia, &mut cols)?;
    let velocity_product = if moving {
        velocity_product(model, inertia, &c, &cols, q, q_dot)?
    } else {
        SVector::zeros()
    };
    Ok(RigidBodyTerms {
        mass,
        gravity,
        ja,
        velocity_product,
    })
}

/// Mass matrix of the links at `q` (geometry prepared once).
pub fn mass_at(
    model: &Oc5Model,
    inertia: &Oc5Inertia,
    q: &[f64; 5],
) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
    let c = configure_with(model, inertia, q)?;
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
    let mut vel = NO_TWISTS;
    velocities(&c, q_dot, &mut vel)?;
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
    // The same error order as solving with the free functions: the pose, then the geometry.
    check_q(q, &Q_NAMES)?;
    actuated_rate_jacobian_with(&Oc5Model::new(g)?, q)
}

/// [`actuated_rate_jacobian`] with the geometry prepared once (allocation-free: the control
/// tick maps its movement-space torques to the motors with it).
pub fn actuated_rate_jacobian_with(
    model: &Oc5Model,
    q: &[f64; 5],
) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
    let c = configure_with(model, &Oc5Inertia::default(), q)?;
    let mut ja = SMatrix::<f64, 5, 5>::zeros();
    let mut vel = NO_TWISTS;
    for j in 0..5 {
        let act = velocities(&c, &basis(j), &mut vel)?;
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
    // The same error order as solving with the free functions: the pose, then the geometry.
    check_q(q, &Q_NAMES)?;
    let model = Oc5Model::new(g)?;
    let qd = SVector::<f64, 5>::from(*q_dot);
    let qdd = SVector::<f64, 5>::from(*q_ddot);
    let t = rigid_body_terms(&model, inertia, q, q_dot, qd.norm() > 0.0)?;
    Ok((t.mass * qdd + t.velocity_product + t.gravity, t.ja))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::oc5::NEUTRAL_MOVEMENTS;
    use crate::oc5::upper::upper_inverse;

    /// `M' q' − ½ ∂(q'^T M q')/∂q` by central differences of the mass matrix (the former
    /// implementation: twelve configurations).
    fn velocity_product_by_differences(
        model: &Oc5Model,
        inertia: &Oc5Inertia,
        q: &[f64; 5],
        q_dot: &[f64; 5],
    ) -> SVector<f64, 5> {
        const H: f64 = 1e-5;
        let qd = SVector::<f64, 5>::from(*q_dot);
        let shifted = |dir: &[f64; 5], s: f64| {
            let mut x = *q;
            for i in 0..5 {
                x[i] += s * dir[i];
            }
            x
        };
        let m = |x: &[f64; 5]| mass_at(model, inertia, x).unwrap();
        let mut h = (m(&shifted(q_dot, H)) - m(&shifted(q_dot, -H))) / (2.0 * H) * qd;
        for j in 0..5 {
            let e = basis(j);
            let dm = (m(&shifted(&e, H)) - m(&shifted(&e, -H))) / (2.0 * H);
            h[j] -= 0.5 * qd.dot(&(dm * qd));
        }
        h
    }

    #[test]
    fn body_by_body_velocity_products_are_those_of_the_lagrangian() {
        let model = Oc5Model::new(&Oc5Geometry::default()).unwrap();
        let inertia = Oc5Inertia::default();
        let q0 = NEUTRAL_MOVEMENTS.to_array();
        for (dq, q_dot) in [
            ([0.0; 5], [0.8, -0.5, 1.2, 0.9, -1.5]),
            ([0.2, -0.1, 0.3, -0.2, 0.4], [-1.0, 0.3, 0.5, -2.0, 0.7]),
            ([-0.3, 0.2, -0.4, 0.25, -0.3], [0.1, 0.0, 0.0, 3.0, 0.0]),
        ] {
            let mut q = q0;
            for i in 0..5 {
                q[i] += dq[i];
            }
            let h = rigid_body_terms(&model, &inertia, &q, &q_dot, true)
                .unwrap()
                .velocity_product;
            let reference = velocity_product_by_differences(&model, &inertia, &q, &q_dot);
            let scale = reference.amax();
            assert!(scale > 1e-3, "the test motion must load the joints");
            assert!(
                (h - reference).amax() < 1e-6 * scale,
                "at {q:?}, rates {q_dot:?}: {h:?} vs {reference:?}"
            );
        }
    }

    #[test]
    fn a_configuration_solves_the_same_axes_as_the_free_functions() {
        let g = Oc5Geometry::default();
        let model = Oc5Model::new(&g).unwrap();
        let mut q = NEUTRAL_MOVEMENTS.to_array();
        q[0] += 0.3;
        q[3] -= 0.2;
        let c = configure_with(&model, &Oc5Inertia::default(), &q).unwrap();
        let (pu, pl) = movements_to_poses(&Movements::from_array(q));
        let upper = upper_inverse(&g, &pu).unwrap();
        let lower = super::super::lower_inverse(&g, &pl, &upper.theta1_rad).unwrap();
        assert_eq!(c.upper.theta1_rad, upper.theta1_rad);
        assert_eq!(c.upper.v, upper.v);
        assert_eq!(c.upper.w, upper.w);
        assert_eq!(c.lower.p, lower.p);
        assert_eq!(c.lower.q, lower.q);
        assert_eq!(c.lower.r, lower.r);
        assert_eq!(c.rb, super::super::lower_rotation(&pl));
        assert!(c.upper.theta2_rad[0].is_nan() && c.lower.jx_det.is_nan());
    }
}
