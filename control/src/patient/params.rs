//! Parameters of the simulated patient ([`PatientParams`]), its presets and validation.
//!
//! Every field states its unit, a typical range and its source: "device-facts" =
//! `docs/device-facts.md` (figures from the AssistOn-Arm thesis 000), a literature reference,
//! or "assumed" (a plausible value chosen here, not printed anywhere we rely on).
//!
//! **JSON overrides.** Every struct is `Deserialize` with `#[serde(default)]` and
//! `deny_unknown_fields`: the server serialises a preset, merges the client's JSON object into
//! it by shape and deserialises the result back; a misspelt field is a deserialisation error,
//! a missing one keeps the healthy default. [`PatientParams::validate`] then checks ranges.
//!
//! **Anatomical joint coordinates** ([`JointValues`]) are device-independent (the
//! [`super`] docs give the map to each device's DoFs):
//! * `shoulder_flexion`: humeral elevation in the sagittal plane, 0 = arm hanging down,
//!   + = forwards/upwards (flexion), − = extension.
//! * `shoulder_abduction`: horizontal abduction (+) / adduction (−) of the plane of elevation,
//!   0 = sagittal plane.
//! * `ie_rotation`: humeral rotation about the upper-arm axis, + = external (assumed for both
//!   devices; the 5-DoF device documents + = external for a right arm).
//! * `elbow`: flexion, 0 = straight.
//! * `pronation`: + = pronation, − = supination.
//! * `wrist_flexion`: + = flexion, − = extension.
//! * `wrist_deviation`: + = ulnar, − = radial deviation.

use core::f64::consts::PI;

const fn deg(d: f64) -> f64 {
    d * PI / 180.0
}

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_M_PER_S2: f64 = 9.81;

/// Longest reaction delay the fixed-size target buffer can represent, s.
pub const MAX_REACTION_DELAY_S: f64 = 0.5;

/// One value per anatomical joint (convention in the module docs); the unit is given by the
/// field that holds it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointValues {
    /// Shoulder flexion/extension (sagittal elevation from hanging).
    pub shoulder_flexion: f64,
    /// Shoulder horizontal abduction/adduction (from the sagittal plane).
    pub shoulder_abduction: f64,
    /// Shoulder internal/external rotation.
    pub ie_rotation: f64,
    /// Elbow flexion/extension.
    pub elbow: f64,
    /// Forearm pronation/supination.
    pub pronation: f64,
    /// Wrist flexion/extension.
    pub wrist_flexion: f64,
    /// Wrist ulnar/radial deviation.
    pub wrist_deviation: f64,
}

impl Default for JointValues {
    fn default() -> Self {
        Self::splat(0.0)
    }
}

/// Names of the [`JointValues`] fields, in [`JointValues::to_array`] order.
pub const JOINT_NAMES: [&str; 7] = [
    "shoulder_flexion",
    "shoulder_abduction",
    "ie_rotation",
    "elbow",
    "pronation",
    "wrist_flexion",
    "wrist_deviation",
];

impl JointValues {
    /// The same value for every joint.
    pub const fn splat(v: f64) -> Self {
        Self {
            shoulder_flexion: v,
            shoulder_abduction: v,
            ie_rotation: v,
            elbow: v,
            pronation: v,
            wrist_flexion: v,
            wrist_deviation: v,
        }
    }

    /// In [`JOINT_NAMES`] order.
    pub const fn to_array(&self) -> [f64; 7] {
        [
            self.shoulder_flexion,
            self.shoulder_abduction,
            self.ie_rotation,
            self.elbow,
            self.pronation,
            self.wrist_flexion,
            self.wrist_deviation,
        ]
    }

    /// Inverse of [`JointValues::to_array`].
    pub const fn from_array(a: [f64; 7]) -> Self {
        Self {
            shoulder_flexion: a[0],
            shoulder_abduction: a[1],
            ie_rotation: a[2],
            elbow: a[3],
            pronation: a[4],
            wrist_flexion: a[5],
            wrist_deviation: a[6],
        }
    }

    fn scaled(&self, f: f64) -> Self {
        let mut a = self.to_array();
        for v in &mut a {
            *v *= f;
        }
        Self::from_array(a)
    }
}

/// Segment lengths, masses and inertias (Table 4.3 lengths, 3.5 kg arm split by Winter's
/// anthropometric fractions).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentParams {
    /// Upper arm length, GH centre to elbow axis, m. Typical 0.27–0.37; default 0.33 (humerus,
    /// male, device-facts Table 4.3: 330 ± 17.9 mm; female 304.3 mm).
    pub upper_arm_length_m: f64,
    /// Forearm length, elbow axis to wrist centre, m. Typical 0.22–0.29; default 0.262 (ulna,
    /// male, device-facts Table 4.3: 262.2 ± 14.0 mm; female 239.9 mm).
    pub forearm_length_m: f64,
    /// Upper arm mass, kg. Typical 1.4–2.6; default 1.96 = 3.5 kg × 0.028/0.050 (average arm
    /// 3.5 kg, device-facts; Winter 2009 fractions of body mass: upper arm 0.028, forearm
    /// 0.016, hand 0.006).
    pub upper_arm_mass_kg: f64,
    /// Forearm mass, kg. Typical 0.8–1.5; default 1.12 = 3.5 kg × 0.016/0.050 (Winter).
    pub forearm_mass_kg: f64,
    /// Hand mass, kg. Typical 0.3–0.6; default 0.42 = 3.5 kg × 0.006/0.050 (Winter).
    pub hand_mass_kg: f64,
    /// Upper arm centre of mass from the GH centre, fraction of its length. Typical 0.42–0.45;
    /// default 0.436 (Winter).
    pub upper_arm_com_fraction: f64,
    /// Forearm centre of mass from the elbow, fraction of its length. Typical 0.41–0.45;
    /// default 0.430 (Winter).
    pub forearm_com_fraction: f64,
    /// Hand centre of mass from the wrist centre (hand held straight, in line with the
    /// forearm), m. Typical 0.05–0.09; default 0.076 = 0.506 (Winter) × 0.15 m wrist-to-knuckle
    /// length (assumed).
    pub hand_com_from_wrist_m: f64,
    /// Upper arm radius of gyration about its centre of mass, transverse axes, fraction of its
    /// length. Typical 0.30–0.33; default 0.322 (Winter).
    pub upper_arm_gyration_fraction: f64,
    /// Forearm radius of gyration about its centre of mass, transverse axes, fraction of its
    /// length. Typical 0.29–0.31; default 0.303 (Winter).
    pub forearm_gyration_fraction: f64,
    /// Hand radius of gyration about its centre of mass, transverse axes, m. Typical
    /// 0.03–0.06; default 0.045 = 0.297 (Winter) × 0.15 m (assumed length).
    pub hand_gyration_m: f64,
    /// Upper arm radius of gyration about its long axis, m. Typical 0.03–0.05; default 0.04
    /// (assumed: a cylinder of ~55 mm radius).
    pub upper_arm_axial_gyration_m: f64,
    /// Forearm radius of gyration about its long axis, m. Typical 0.02–0.04; default 0.03
    /// (assumed).
    pub forearm_axial_gyration_m: f64,
    /// Hand radius of gyration about the forearm axis, m. Typical 0.02–0.04; default 0.03
    /// (assumed).
    pub hand_axial_gyration_m: f64,
    /// Gravitational acceleration, m/s². Default 9.81 (standard gravity); 0 disables weight.
    pub gravity_m_per_s2: f64,
}

impl Default for SegmentParams {
    fn default() -> Self {
        let arm_kg = 3.5;
        Self {
            upper_arm_length_m: 0.33,
            forearm_length_m: 0.262,
            upper_arm_mass_kg: arm_kg * 0.028 / 0.050,
            forearm_mass_kg: arm_kg * 0.016 / 0.050,
            hand_mass_kg: arm_kg * 0.006 / 0.050,
            upper_arm_com_fraction: 0.436,
            forearm_com_fraction: 0.430,
            hand_com_from_wrist_m: 0.076,
            upper_arm_gyration_fraction: 0.322,
            forearm_gyration_fraction: 0.303,
            hand_gyration_m: 0.045,
            upper_arm_axial_gyration_m: 0.04,
            forearm_axial_gyration_m: 0.03,
            hand_axial_gyration_m: 0.03,
            gravity_m_per_s2: STANDARD_GRAVITY_M_PER_S2,
        }
    }
}

impl SegmentParams {
    /// Whole-arm mass, kg.
    pub fn arm_mass_kg(&self) -> f64 {
        self.upper_arm_mass_kg + self.forearm_mass_kg + self.hand_mass_kg
    }
}

/// Passive tissue (muscle, tendon, capsule) about each joint: a linear spring about the rest
/// posture, viscous damping, and stiffening towards the ends of the range of motion.
///
/// Per joint: `tau = −k (q − q_rest) + e(q) − e(q_rest) − c q̇`, where the end-range term
/// `e(q) = −k_end (d_hi² − d_lo²) / (2 w)` with `d_hi = max(0, q − (q_max − w))`,
/// `d_lo = max(0, (q_min + w) − q)`: the stiffness rises linearly from `k` at `w` inside a
/// limit to `k + k_end` at the limit and keeps rising beyond it. The elastic part and the
/// damping part are each clamped to `±max_torque_nm` (clamping each keeps the first a
/// function of position and the second dissipative).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TissueParams {
    /// Rest posture (zero passive torque), anatomical coordinates, rad. Healthy default:
    /// shoulder 10° flexion, elbow 70° (assumed; mid-range where passive flexor and extensor
    /// torques balance); hemiparetic presets flex the elbow further (flexor synergy).
    pub rest_rad: JointValues,
    /// Mid-range passive stiffness, N·m/rad. Typical healthy 0.3–2, hemiparetic 2–8
    /// (assumed, order of magnitude of passive elbow stiffness reported for healthy and
    /// post-stroke subjects).
    pub stiffness_nm_per_rad: JointValues,
    /// Passive viscous damping, N·m·s/rad. Typical 0.05–0.5 (assumed).
    pub damping_nm_s_per_rad: JointValues,
    /// Lower end of the human range of motion, anatomical coordinates, rad (device-facts
    /// Tables 4.1/4.2: extension 50°, horizontal adduction 140° from the frontal plane = 50°
    /// from the sagittal plane, elbow 0°, supination 90°, wrist extension 60°, radial
    /// deviation 17°; internal rotation 90° assumed, not in the tables). Contractures shrink it.
    pub range_min_rad: JointValues,
    /// Upper end of the human range of motion, rad (device-facts: flexion 180°, horizontal
    /// abduction 30° from the frontal plane = 120° from the sagittal plane, elbow 146°,
    /// pronation 80°, wrist flexion 54°, ulnar deviation 40°; external rotation 90° assumed).
    pub range_max_rad: JointValues,
    /// Width of the end-range stiffening zone inside each limit, rad. Typical 0.2–0.5;
    /// default 0.35 (≈ 20°, assumed).
    pub end_range_margin_rad: f64,
    /// Extra stiffness reached at a range limit, N·m/rad. Typical 10–60 (assumed: a few N·m
    /// of passive torque at the end of range).
    pub end_range_stiffness_nm_per_rad: JointValues,
    /// Magnitude cap of the elastic and of the damping torque, N·m. Default 100 (assumed;
    /// only reached far outside the range, keeps the output finite).
    pub max_torque_nm: f64,
}

impl Default for TissueParams {
    fn default() -> Self {
        Self {
            rest_rad: JointValues {
                shoulder_flexion: deg(10.0),
                shoulder_abduction: 0.0,
                ie_rotation: 0.0,
                elbow: deg(70.0),
                pronation: 0.0,
                wrist_flexion: 0.0,
                wrist_deviation: 0.0,
            },
            stiffness_nm_per_rad: JointValues {
                shoulder_flexion: 1.5,
                shoulder_abduction: 1.5,
                ie_rotation: 0.8,
                elbow: 1.0,
                pronation: 0.3,
                wrist_flexion: 0.5,
                wrist_deviation: 0.5,
            },
            damping_nm_s_per_rad: JointValues {
                shoulder_flexion: 0.3,
                shoulder_abduction: 0.3,
                ie_rotation: 0.1,
                elbow: 0.15,
                pronation: 0.05,
                wrist_flexion: 0.05,
                wrist_deviation: 0.05,
            },
            range_min_rad: JointValues {
                shoulder_flexion: deg(-50.0),
                shoulder_abduction: deg(-50.0),
                ie_rotation: deg(-90.0),
                elbow: 0.0,
                pronation: deg(-90.0),
                wrist_flexion: deg(-60.0),
                wrist_deviation: deg(-17.0),
            },
            range_max_rad: JointValues {
                shoulder_flexion: deg(180.0),
                shoulder_abduction: deg(120.0),
                ie_rotation: deg(90.0),
                elbow: deg(146.0),
                pronation: deg(80.0),
                wrist_flexion: deg(54.0),
                wrist_deviation: deg(40.0),
            },
            end_range_margin_rad: 0.35,
            end_range_stiffness_nm_per_rad: JointValues {
                shoulder_flexion: 30.0,
                shoulder_abduction: 30.0,
                ie_rotation: 20.0,
                elbow: 20.0,
                pronation: 10.0,
                wrist_flexion: 10.0,
                wrist_deviation: 10.0,
            },
            max_torque_nm: 100.0,
        }
    }
}

/// Spasticity: velocity-dependent resistance to stretch (Lance 1980: "a velocity-dependent
/// increase in tonic stretch reflexes"), a catch above a stretch-velocity threshold (the
/// Tardieu "angle of catch").
///
/// Per joint: stretch velocity `v_s = s · q̇` with the fixed stretch direction `s` of the
/// typically spastic group (see [`super::STRETCH_DIRECTION`]: elevation, horizontal abduction
/// and external rotation stretch the shoulder adductors/internal rotators; elbow extension,
/// supination and wrist extension stretch the flexors/pronators), and
/// `tau = −s · min(G · max(0, v_s(t − L) − v_th(ℓ)), max_torque)` with the reflex latency `L`
/// and a threshold that falls as the muscle lengthens, `v_th(ℓ) = v_th (1 − λ ℓ)` (ℓ = 0 with
/// the muscle shortest, 1 longest across the joint's range): the faster the stretch, the
/// earlier in the range the reflex catches — Tardieu's velocity-dependent angle of catch, and
/// the Modified Ashworth "catch" at a point of the range (Bohannon & Smith 1987; the length
/// dependence of the stretch-reflex threshold: Levin & Feldman 1994). It always opposes the
/// stretch, so it only dissipates.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpasticityParams {
    /// Reflex gain above the threshold, N·m·s/rad. 0 healthy; typical spastic 1–6 (assumed,
    /// order of magnitude of the velocity-dependent torque measured at the spastic elbow).
    pub gain_nm_s_per_rad: JointValues,
    /// Stretch-velocity threshold of the catch, rad/s. Typical 0.2–2 (assumed; Tardieu's
    /// "fast" stretch is ≳ 2 rad/s, "slow" ≲ 0.2 rad/s).
    pub threshold_rad_per_s: f64,
    /// Cap of the reflex torque per joint, N·m. Typical 5–30 (assumed).
    pub max_torque_nm: f64,
    /// Stretch-reflex latency, s. Typical 0.03–0.05 (short-latency stretch reflex of the arm).
    pub reflex_latency_s: f64,
    /// Fall of the threshold with muscle length `λ`, 0..1: 0 length-independent; typical
    /// 0.3–0.8 (assumed; the threshold angle of Levin & Feldman falls with stretch velocity).
    pub length_sensitivity: f64,
}

impl Default for SpasticityParams {
    fn default() -> Self {
        Self {
            gain_nm_s_per_rad: JointValues::splat(0.0),
            threshold_rad_per_s: 1.0,
            max_torque_nm: 20.0,
            reflex_latency_s: 0.04,
            length_sensitivity: 0.6,
        }
    }
}

/// The effort at which the intent gains are the preset's (`VoluntaryParams::stiffness_nm_per_rad`).
pub const REFERENCE_EFFORT: f64 = 0.5;

/// Voluntary effort: a delayed PD-like intent towards the exercise's visual target, its gains
/// scaled by the effort (the preset's at [`REFERENCE_EFFORT`]) and limited to
/// `effort · strength_fraction` of the healthy maxima.
///
/// Rotational DoF with a delayed target `r`: `tau = clamp((e/e₀ · Kp ((r − q) + T_d (ṙ − q̇))
/// − g_c · tau_gravity) · (1 + n), ±e · strength · tau_max)`, where `e` is the effort (the
/// [`Self::relaxed_effort`] when the patient has been asked to relax), `n` the motor noise
/// and `tau_gravity` the limb's own weight on that DoF (internal-model compensation); the
/// damping acts on the velocity error, so following a moving target is not resisted.
/// GH translations: the patient moves the GH centre from where its own girdle puts it (the
/// SH-rhythm set-point `p(θ)`) towards the target: `F = clamp(e/e₀ · k_girdle (r − p(θ))
/// (1 + n), ±e · strength · F_max)` — relative to the set-point, so a target on the SH rhythm
/// asks for no force on top of the girdle's own pull.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VoluntaryParams {
    /// How hard the patient tries, 0 (relaxed) .. 1 (maximal). Default 0.5 (assumed).
    pub effort: f64,
    /// How hard the patient still tries when asked to relax (passive mode), 0..1. Default 0:
    /// a patient asked to relax does (assumed); more models one who cannot (guarding).
    pub relaxed_effort: f64,
    /// Maximal voluntary force as a fraction of the healthy maxima, 0..1. Healthy 1; after
    /// stroke typically 0.1–0.6 (assumed).
    pub strength_fraction: f64,
    /// Visual reaction delay between the target and the intent, s. Typical 0.15–0.25
    /// (simple visual reaction time; longer after stroke). At most [`MAX_REACTION_DELAY_S`].
    pub reaction_delay_s: f64,
    /// Intent stiffness towards the delayed target, N·m/rad. Typical 10–60 (assumed; order of
    /// magnitude of postural joint stiffness of the arm).
    pub stiffness_nm_per_rad: JointValues,
    /// Intent damping as a time constant, s: `Kd = Kp · damping_time_s`. Typical 0.05–0.2
    /// (assumed).
    pub damping_time_s: f64,
    /// Fraction of the limb's own weight the intent compensates on DoFs with a target, 0..1.
    /// Healthy 1 (assumed); less after stroke.
    pub gravity_compensation: f64,
    /// Healthy maximal torque per joint, N·m (device-facts Table 4.4: shoulder
    /// flexion/extension 27, internal/external rotation 30, elbow 72.5; horizontal abduction
    /// assumed equal to flexion, 27; pronation 7, wrist flexion 10, deviation 8 assumed,
    /// literature order of magnitude).
    pub max_torque_nm: JointValues,
    /// Healthy maximal scapular elevation/depression force, N (device-facts Table 4.4: 115).
    pub max_elevation_force_n: f64,
    /// Healthy maximal scapular protraction/retraction force, N (device-facts Table 4.4: 134).
    pub max_protraction_force_n: f64,
    /// Signal-dependent motor noise: standard deviation of the multiplicative noise `n`
    /// (coefficient of variation of the command). Typical 0.02–0.2 (Harris & Wolpert 1998;
    /// larger after stroke, assumed).
    pub motor_noise_fraction: f64,
    /// Correlation time of the motor noise (first-order Gauss–Markov, sampled every 1 ms), s.
    /// Typical 0.02–0.1 (assumed).
    pub motor_noise_time_constant_s: f64,
}

impl VoluntaryParams {
    /// The effort the patient puts in when asked `instruction`: [`Self::relaxed_effort`] when
    /// asked to relax, [`Self::effort`] otherwise.
    pub fn instructed_effort(&self, instruction: crate::body::Instruction) -> f64 {
        match instruction {
            crate::body::Instruction::Relax => self.relaxed_effort,
            crate::body::Instruction::Hold | crate::body::Instruction::Follow => self.effort,
        }
    }
}

impl Default for VoluntaryParams {
    fn default() -> Self {
        Self {
            effort: REFERENCE_EFFORT,
            relaxed_effort: 0.0,
            strength_fraction: 1.0,
            reaction_delay_s: 0.18,
            stiffness_nm_per_rad: JointValues {
                shoulder_flexion: 40.0,
                shoulder_abduction: 40.0,
                ie_rotation: 20.0,
                elbow: 30.0,
                pronation: 5.0,
                wrist_flexion: 5.0,
                wrist_deviation: 5.0,
            },
            damping_time_s: 0.1,
            gravity_compensation: 1.0,
            max_torque_nm: JointValues {
                shoulder_flexion: 27.0,
                shoulder_abduction: 27.0,
                ie_rotation: 30.0,
                elbow: 72.5,
                pronation: 7.0,
                wrist_flexion: 10.0,
                wrist_deviation: 8.0,
            },
            max_elevation_force_n: 115.0,
            max_protraction_force_n: 134.0,
            motor_noise_fraction: 0.05,
            motor_noise_time_constant_s: 0.05,
        }
    }
}

/// Shoulder girdle (AssistOn-Arm GH translations `gh_x_m`, `gh_z_m`): SH rhythm and
/// subluxation.
///
/// **SH rhythm.** Scapular upward rotation `beta(e) = softplus_w(e − e_0) / (1 + rho)` for
/// humeral elevation `e` (= anatomical shoulder flexion): nothing during the setting phase
/// (`e < e_0`), then the humerus moves `rho` times as much relative to the scapula as the
/// scapula moves on the thorax (GH:scapulothoracic ratio `rho`, Inman 1944: 2). The GH centre
/// sits on a sphere of radius `R` about the sternoclavicular joint; the clavicle elevates by
/// `kappa_e · beta` and protracts by `kappa_p · beta`, so the girdle's set-point is
/// `x_t = R cos(kappa_e beta) sin(kappa_p beta)`, `z_t = R sin(kappa_e beta)` (relative to the
/// GH rest position, x anterior, z up).
///
/// **Coupling.** Potential `½ k_x (x − x_t)² + ½ k_z (z − z_t)²`: forces `−k (p − p_t)` on the
/// GH DoFs and the reaction torque `k_x (x − x_t) x_t' + k_z (z − z_t) z_t'` on shoulder
/// flexion (conservative), plus damping and end-of-range stiffening on the GH DoFs.
///
/// **Subluxation.** The arm's weight acts on `gh_z`; unsupported, the GH centre sags by
/// `m_arm g / k_z` below the set-point (capsule and rotator-cuff tone; 000 §2.1: subluxation is
/// the gravitational pull stretching the capsule once the shoulder muscles are weakened).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GirdleParams {
    /// GH:scapulothoracic ratio beyond the setting phase, dimensionless. Healthy 2 (Inman 1944,
    /// device-facts; bone pins 2.3 raising / 2.7 lowering, Braman et al. 2009). Scapular
    /// dyskinesia after stroke typically lowers it (more scapular, compensatory motion; assumed
    /// 1.2–1.7). Range 0.5–5.
    pub sh_ratio: f64,
    /// End of the setting phase, humeral elevation, rad. Typical 0.4–0.6; default 30°
    /// (device-facts, Inman).
    pub setting_phase_rad: f64,
    /// Smoothing width of the setting-phase knee (softplus), rad. Default 0.05 (≈ 3°,
    /// assumed); its effect is below 1e-8 rad beyond 30° past the knee.
    pub setting_smoothing_rad: f64,
    /// GH centre distance from the sternoclavicular joint (clavicle length), m. Typical
    /// 0.13–0.17; default 0.15 (assumed from adult clavicle length).
    pub clavicle_radius_m: f64,
    /// Clavicle elevation per unit scapular upward rotation, dimensionless. Default 0.2
    /// (assumed; gives 21 mm of GH elevation at 150° of flexion, inside the 30 mm human
    /// elevation range of device-facts Table 4.1).
    pub clavicle_elevation_per_rotation: f64,
    /// Clavicle protraction per unit scapular upward rotation during sagittal flexion,
    /// dimensionless. Default 0.15 (assumed; ≈ 15 mm protraction at 150°, inside the 25 mm range).
    pub clavicle_protraction_per_rotation: f64,
    /// Vertical capsular stiffness (capsule + rotator-cuff tone) between the humeral head and
    /// the glenoid, N/m. Healthy 25 000 (subluxation 1.4 mm under the 3.5 kg arm); hemiparetic
    /// 2 500–7 000 (5–14 mm; assumed so that it matches clinically reported subluxation of
    /// 5–15 mm). In series with [`Self::scapular_vertical_stiffness_n_per_m`].
    pub vertical_stiffness_n_per_m: f64,
    /// Horizontal (protraction/retraction) capsular stiffness, N/m. Default 20 000 (assumed).
    pub horizontal_stiffness_n_per_m: f64,
    /// Vertical stiffness of the relaxed scapulothoracic tissue that lets the whole girdle
    /// (scapula and clavicle) follow a device that moves the GH centre, N/m. Typical
    /// 1 000–3 000 (assumed: a relaxed shoulder is elevated or depressed 20 mm by a therapist
    /// with some 20–60 N). The GH centre sees it in series with the capsule.
    pub scapular_vertical_stiffness_n_per_m: f64,
    /// Same for protraction/retraction, N/m. Typical 1 000–3 000 (assumed).
    pub scapular_horizontal_stiffness_n_per_m: f64,
    /// Viscous damping of the GH translations, N·s/m. Typical 50–300; default 150 (assumed).
    pub damping_n_s_per_m: f64,
    /// Human protraction range from rest, m (device-facts Table 4.1: 25 mm).
    pub protraction_range_m: f64,
    /// Human retraction range from rest, m (device-facts Table 4.1: 25 mm).
    pub retraction_range_m: f64,
    /// Human elevation range from rest, m (device-facts Table 4.1: 30 mm).
    pub elevation_range_m: f64,
    /// Human depression range from rest, m (device-facts Table 4.1: 50 mm).
    pub depression_range_m: f64,
    /// Width of the end-range stiffening zone inside each GH limit, m. Default 0.005 (assumed).
    pub end_range_margin_m: f64,
    /// Extra stiffness reached at a GH range limit, N/m. Default 20 000 (assumed).
    pub end_range_stiffness_n_per_m: f64,
}

impl Default for GirdleParams {
    fn default() -> Self {
        Self {
            sh_ratio: 2.0,
            setting_phase_rad: deg(30.0),
            setting_smoothing_rad: 0.05,
            clavicle_radius_m: 0.15,
            clavicle_elevation_per_rotation: 0.2,
            clavicle_protraction_per_rotation: 0.15,
            vertical_stiffness_n_per_m: 25_000.0,
            horizontal_stiffness_n_per_m: 20_000.0,
            scapular_vertical_stiffness_n_per_m: 1_500.0,
            scapular_horizontal_stiffness_n_per_m: 1_500.0,
            damping_n_s_per_m: 150.0,
            protraction_range_m: 0.025,
            retraction_range_m: 0.025,
            elevation_range_m: 0.030,
            depression_range_m: 0.050,
            end_range_margin_m: 0.005,
            end_range_stiffness_n_per_m: 20_000.0,
        }
    }
}

/// Everything about one simulated patient. `Default` is the `healthy` preset.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PatientParams {
    /// Segment geometry and mass.
    pub segments: SegmentParams,
    /// Passive joint tissue.
    pub tissue: TissueParams,
    /// Spastic stretch reflex.
    pub spasticity: SpasticityParams,
    /// Voluntary effort.
    pub voluntary: VoluntaryParams,
    /// Shoulder girdle: SH rhythm and subluxation (AssistOn-Arm only).
    pub girdle: GirdleParams,
}

impl PatientParams {
    /// Names accepted by [`PatientParams::preset`].
    pub const PRESETS: [&'static str; 4] = [
        "healthy",
        "mild_hemiparesis",
        "severe_hemiparesis",
        "spastic",
    ];

    /// The preset called `name` (see [`PatientParams::PRESETS`]); key values:
    ///
    /// | preset | strength | delay | tissue k (sh/elbow) | spasticity G elbow, threshold | SH ratio | sag |
    /// | --- | --- | --- | --- | --- | --- | --- |
    /// | healthy | 1.0 | 180 ms | 1.5 / 1.0 N·m/rad | 0 | 2.0 | 1.4 mm |
    /// | mild_hemiparesis | 0.5 | 210 ms | 3 / 2 | 0.5 N·m·s/rad, 1.0 rad/s | 1.7 | 5.7 mm |
    /// | severe_hemiparesis | 0.15 | 250 ms | 4.5 / 3 | 1.5, 0.6 | 1.2 | 12.3 mm |
    /// | spastic | 0.3 | 230 ms | 6 / 4 | 4.0, 0.3 | 1.4 | 7.6 mm |
    pub fn preset(name: &str) -> Option<Self> {
        let healthy = Self::default();
        match name {
            "healthy" => Some(healthy),
            "mild_hemiparesis" => {
                let mut p = healthy;
                p.tissue.rest_rad.elbow = deg(80.0);
                p.tissue.stiffness_nm_per_rad = healthy.tissue.stiffness_nm_per_rad.scaled(2.0);
                p.tissue.damping_nm_s_per_rad = healthy.tissue.damping_nm_s_per_rad.scaled(1.5);
                p.spasticity.gain_nm_s_per_rad = JointValues {
                    shoulder_flexion: 0.3,
                    shoulder_abduction: 0.3,
                    ie_rotation: 0.1,
                    elbow: 0.5,
                    pronation: 0.1,
                    wrist_flexion: 0.2,
                    wrist_deviation: 0.0,
                };
                p.spasticity.threshold_rad_per_s = 1.0;
                p.voluntary.strength_fraction = 0.5;
                p.voluntary.reaction_delay_s = 0.21;
                p.voluntary.gravity_compensation = 0.8;
                p.voluntary.motor_noise_fraction = 0.1;
                p.girdle.sh_ratio = 1.7;
                p.girdle.vertical_stiffness_n_per_m = 6_000.0;
                p.girdle.horizontal_stiffness_n_per_m = 8_000.0;
                Some(p)
            }
            "severe_hemiparesis" => {
                let mut p = healthy;
                p.tissue.rest_rad.shoulder_flexion = 0.0;
                p.tissue.rest_rad.elbow = deg(90.0);
                p.tissue.rest_rad.pronation = deg(30.0);
                p.tissue.stiffness_nm_per_rad = healthy.tissue.stiffness_nm_per_rad.scaled(3.0);
                p.tissue.damping_nm_s_per_rad = healthy.tissue.damping_nm_s_per_rad.scaled(2.0);
                p.spasticity.gain_nm_s_per_rad = JointValues {
                    shoulder_flexion: 1.0,
                    shoulder_abduction: 1.0,
                    ie_rotation: 0.5,
                    elbow: 1.5,
                    pronation: 0.3,
                    wrist_flexion: 0.5,
                    wrist_deviation: 0.0,
                };
                p.spasticity.threshold_rad_per_s = 0.6;
                p.voluntary.strength_fraction = 0.15;
                p.voluntary.reaction_delay_s = 0.25;
                p.voluntary.gravity_compensation = 0.4;
                p.voluntary.motor_noise_fraction = 0.15;
                p.girdle.sh_ratio = 1.2;
                p.girdle.vertical_stiffness_n_per_m = 2_800.0;
                p.girdle.horizontal_stiffness_n_per_m = 5_000.0;
                Some(p)
            }
            "spastic" => {
                let mut p = healthy;
                p.tissue.rest_rad.shoulder_flexion = 0.0;
                p.tissue.rest_rad.elbow = deg(95.0);
                p.tissue.rest_rad.pronation = deg(30.0);
                p.tissue.rest_rad.wrist_flexion = deg(20.0);
                p.tissue.stiffness_nm_per_rad = healthy.tissue.stiffness_nm_per_rad.scaled(4.0);
                p.tissue.damping_nm_s_per_rad = healthy.tissue.damping_nm_s_per_rad.scaled(2.0);
                p.spasticity.gain_nm_s_per_rad = JointValues {
                    shoulder_flexion: 3.0,
                    shoulder_abduction: 3.0,
                    ie_rotation: 1.5,
                    elbow: 4.0,
                    pronation: 1.0,
                    wrist_flexion: 1.5,
                    wrist_deviation: 0.0,
                };
                p.spasticity.threshold_rad_per_s = 0.3;
                p.voluntary.strength_fraction = 0.3;
                p.voluntary.reaction_delay_s = 0.23;
                p.voluntary.gravity_compensation = 0.5;
                p.voluntary.motor_noise_fraction = 0.12;
                p.girdle.sh_ratio = 1.4;
                p.girdle.vertical_stiffness_n_per_m = 4_500.0;
                p.girdle.horizontal_stiffness_n_per_m = 7_000.0;
                Some(p)
            }
            _ => None,
        }
    }

    /// Checks every field: finite, non-negative where physical, fractions in 0..1, ranges
    /// ordered, delay within [`MAX_REACTION_DELAY_S`]. Errors are `(field path, message)`,
    /// the path in the JSON shape (e.g. `"tissue.stiffness_nm_per_rad.elbow"`).
    pub fn validate(&self) -> Result<(), Vec<(String, String)>> {
        let mut v = Validator::default();
        let s = &self.segments;
        v.range(
            "segments.upper_arm_length_m",
            s.upper_arm_length_m,
            0.1,
            0.6,
        );
        v.range("segments.forearm_length_m", s.forearm_length_m, 0.1, 0.5);
        v.range("segments.upper_arm_mass_kg", s.upper_arm_mass_kg, 0.0, 10.0);
        v.range("segments.forearm_mass_kg", s.forearm_mass_kg, 0.0, 10.0);
        v.range("segments.hand_mass_kg", s.hand_mass_kg, 0.0, 5.0);
        v.range(
            "segments.upper_arm_com_fraction",
            s.upper_arm_com_fraction,
            0.0,
            1.0,
        );
        v.range(
            "segments.forearm_com_fraction",
            s.forearm_com_fraction,
            0.0,
            1.0,
        );
        v.range(
            "segments.hand_com_from_wrist_m",
            s.hand_com_from_wrist_m,
            0.0,
            0.3,
        );
        v.range(
            "segments.upper_arm_gyration_fraction",
            s.upper_arm_gyration_fraction,
            0.0,
            1.0,
        );
        v.range(
            "segments.forearm_gyration_fraction",
            s.forearm_gyration_fraction,
            0.0,
            1.0,
        );
        v.range("segments.hand_gyration_m", s.hand_gyration_m, 0.0, 0.2);
        v.range(
            "segments.upper_arm_axial_gyration_m",
            s.upper_arm_axial_gyration_m,
            0.0,
            0.2,
        );
        v.range(
            "segments.forearm_axial_gyration_m",
            s.forearm_axial_gyration_m,
            0.0,
            0.2,
        );
        v.range(
            "segments.hand_axial_gyration_m",
            s.hand_axial_gyration_m,
            0.0,
            0.2,
        );
        v.range("segments.gravity_m_per_s2", s.gravity_m_per_s2, 0.0, 20.0);

        let t = &self.tissue;
        v.joints("tissue.rest_rad", &t.rest_rad, -2.0 * PI, 2.0 * PI);
        v.joints(
            "tissue.stiffness_nm_per_rad",
            &t.stiffness_nm_per_rad,
            0.0,
            1e3,
        );
        v.joints(
            "tissue.damping_nm_s_per_rad",
            &t.damping_nm_s_per_rad,
            0.0,
            1e2,
        );
        v.joints(
            "tissue.range_min_rad",
            &t.range_min_rad,
            -2.0 * PI,
            2.0 * PI,
        );
        v.joints(
            "tissue.range_max_rad",
            &t.range_max_rad,
            -2.0 * PI,
            2.0 * PI,
        );
        let (lo, hi) = (t.range_min_rad.to_array(), t.range_max_rad.to_array());
        for j in 0..JOINT_NAMES.len() {
            if lo[j].is_finite() && hi[j].is_finite() && lo[j] >= hi[j] {
                v.push(
                    format!("tissue.range_max_rad.{}", JOINT_NAMES[j]),
                    "must be greater than range_min_rad".into(),
                );
            }
        }
        v.range(
            "tissue.end_range_margin_rad",
            t.end_range_margin_rad,
            1e-3,
            1.5,
        );
        v.joints(
            "tissue.end_range_stiffness_nm_per_rad",
            &t.end_range_stiffness_nm_per_rad,
            0.0,
            1e4,
        );
        v.range("tissue.max_torque_nm", t.max_torque_nm, 0.0, 1e4);

        let sp = &self.spasticity;
        v.joints(
            "spasticity.gain_nm_s_per_rad",
            &sp.gain_nm_s_per_rad,
            0.0,
            1e3,
        );
        v.range(
            "spasticity.threshold_rad_per_s",
            sp.threshold_rad_per_s,
            0.0,
            100.0,
        );
        v.range("spasticity.max_torque_nm", sp.max_torque_nm, 0.0, 1e3);

        let vo = &self.voluntary;
        v.range("voluntary.effort", vo.effort, 0.0, 1.0);
        v.range("voluntary.relaxed_effort", vo.relaxed_effort, 0.0, 1.0);
        v.range(
            "spasticity.reflex_latency_s",
            sp.reflex_latency_s,
            0.0,
            MAX_REACTION_DELAY_S,
        );
        v.range(
            "spasticity.length_sensitivity",
            sp.length_sensitivity,
            0.0,
            1.0,
        );
        v.range(
            "voluntary.strength_fraction",
            vo.strength_fraction,
            0.0,
            1.0,
        );
        v.range(
            "voluntary.reaction_delay_s",
            vo.reaction_delay_s,
            0.0,
            MAX_REACTION_DELAY_S,
        );
        v.joints(
            "voluntary.stiffness_nm_per_rad",
            &vo.stiffness_nm_per_rad,
            0.0,
            1e4,
        );
        v.range("voluntary.damping_time_s", vo.damping_time_s, 0.0, 10.0);
        v.range(
            "voluntary.gravity_compensation",
            vo.gravity_compensation,
            0.0,
            1.0,
        );
        v.joints("voluntary.max_torque_nm", &vo.max_torque_nm, 0.0, 1e3);
        v.range(
            "voluntary.max_elevation_force_n",
            vo.max_elevation_force_n,
            0.0,
            1e4,
        );
        v.range(
            "voluntary.max_protraction_force_n",
            vo.max_protraction_force_n,
            0.0,
            1e4,
        );
        v.range(
            "voluntary.motor_noise_fraction",
            vo.motor_noise_fraction,
            0.0,
            1.0,
        );
        v.range(
            "voluntary.motor_noise_time_constant_s",
            vo.motor_noise_time_constant_s,
            1e-3,
            10.0,
        );

        let g = &self.girdle;
        v.range("girdle.sh_ratio", g.sh_ratio, 0.5, 5.0);
        v.range("girdle.setting_phase_rad", g.setting_phase_rad, 0.0, PI);
        v.range(
            "girdle.setting_smoothing_rad",
            g.setting_smoothing_rad,
            1e-3,
            0.5,
        );
        v.range("girdle.clavicle_radius_m", g.clavicle_radius_m, 0.0, 0.3);
        v.range(
            "girdle.clavicle_elevation_per_rotation",
            g.clavicle_elevation_per_rotation,
            -1.0,
            1.0,
        );
        v.range(
            "girdle.clavicle_protraction_per_rotation",
            g.clavicle_protraction_per_rotation,
            -1.0,
            1.0,
        );
        v.range(
            "girdle.vertical_stiffness_n_per_m",
            g.vertical_stiffness_n_per_m,
            100.0,
            1e6,
        );
        v.range(
            "girdle.horizontal_stiffness_n_per_m",
            g.horizontal_stiffness_n_per_m,
            100.0,
            1e6,
        );
        v.range(
            "girdle.scapular_vertical_stiffness_n_per_m",
            g.scapular_vertical_stiffness_n_per_m,
            100.0,
            1e6,
        );
        v.range(
            "girdle.scapular_horizontal_stiffness_n_per_m",
            g.scapular_horizontal_stiffness_n_per_m,
            100.0,
            1e6,
        );
        v.range("girdle.damping_n_s_per_m", g.damping_n_s_per_m, 0.0, 1e4);
        v.range(
            "girdle.protraction_range_m",
            g.protraction_range_m,
            0.0,
            0.2,
        );
        v.range("girdle.retraction_range_m", g.retraction_range_m, 0.0, 0.2);
        v.range("girdle.elevation_range_m", g.elevation_range_m, 0.0, 0.2);
        v.range("girdle.depression_range_m", g.depression_range_m, 0.0, 0.2);
        v.range(
            "girdle.end_range_margin_m",
            g.end_range_margin_m,
            1e-4,
            0.05,
        );
        v.range(
            "girdle.end_range_stiffness_n_per_m",
            g.end_range_stiffness_n_per_m,
            0.0,
            1e7,
        );

        if v.errors.is_empty() {
            Ok(())
        } else {
            Err(v.errors)
        }
    }
}

#[derive(Default)]
struct Validator {
    errors: Vec<(String, String)>,
}

impl Validator {
    fn push(&mut self, field: String, message: String) {
        self.errors.push((field, message));
    }

    fn range(&mut self, field: &str, value: f64, lo: f64, hi: f64) {
        if !value.is_finite() {
            self.push(field.into(), "must be a finite number".into());
        } else if value < lo || value > hi {
            self.push(field.into(), format!("{value} is outside {lo}..={hi}"));
        }
    }

    fn joints(&mut self, field: &str, values: &JointValues, lo: f64, hi: f64) {
        for (name, value) in JOINT_NAMES.iter().zip(values.to_array()) {
            self.range(&format!("{field}.{name}"), value, lo, hi);
        }
    }
}
