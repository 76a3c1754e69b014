//! Experiment 6, `gravity_compensation` (000 §2.5, §3.2, Fig. 3.16): the share of the
//! gravitational effect of device + arm that the spring compensator cancels, against elbow
//! flexion over the device's whole elbow range. Thesis: more than 70 % over 27°–149° (the
//! elbow range of daily living) with k1 = 3 N/mm, k2 = 2 N/mm and a 3.5 kg arm.
//!
//! The figure is the twin's own gravity model ([`GravityParams`] of the simulated device,
//! `sim::gravity` module docs): the compensated share `1 − |ρ| / |μ|` of the first-moment
//! vectors in the upper-arm frame, `μ(φ) = a + b e^{iφ}` the load's and `ρ = μ(φ) − s μ_Z` what
//! the springs leave, with `μ_Z` the design load (device + nominal arm) frozen at the balanced
//! elbow angle and `s` the share of that design load the springs carry.
//!
//! **Spring constants.** Eq. (50) sizes the zero-length springs so that the pair carries the
//! design load exactly (`s = 1`) at the built `k1`, `k2`; the spring potential of eq. (49) is
//! linear in each `k_i`, so each spring carries `k_i / k_i,design` of its part of the load.
//! Fig. 3.13's attachment distances are not in the text: with equal `b1 = b3` the two parts are
//! in the ratio of the design constants (3 : 2) and the load-weighted fraction is
//! `s = (k1 + k2) / (k1,design + k2,design)` (exact when both springs are scaled alike).
//! Softer springs leave part of the weight (`s < 1`), stiffer ones push the arm up (`s > 1`):
//! either way the share drops; the share is negative where the springs add more moment than
//! they remove. A lighter or heavier arm (`arm_mass_kg`) changes `μ` but not `μ_Z`.
//!
//! **Rows.** The minimum share over 27°–149° against the thesis's 70 %; the ends of the
//! longest elbow range where the share exceeds 70 % (crossings refined by bisection, or the
//! sweep's ends 0° / 170° where the share stays above) against 27° and 149°; its width, the
//! mean over 27°–149° and the share at full extension (no thesis figure). The thesis's 27° and
//! 149° are the daily-living elbow range [69] over which it states the 70 %, not crossings of
//! its curve: a twin whose share stays above 70 % below 27° (as the default mass model does,
//! down to full extension) reports a lower end far below 27° although it agrees with the
//! thesis's statement. A rerun with other springs or arm has no thesis figures.
//!
//! Parameters: `step_deg` (sweep step, default 1°), `k1_n_per_mm`, `k2_n_per_mm` (default the
//! twin's springs, 3 and 2 N/mm), `arm_mass_kg` (default the twin's nominal arm, 3.5 kg).

use super::{
    ExperimentData, ExperimentError, ExperimentParams, ExperimentResult, Plot, Row, Series, number,
    record,
};
use crate::sim::{AssistOnArmParams, GravityParams};

/// Threshold of the thesis's statement, fraction.
const THRESHOLD: f64 = 0.70;
/// Elbow range of daily living (000 §3.2, after [69]), degrees.
const ADL_RANGE_DEG: (f64, f64) = (27.0, 149.0);

/// The compensator as the experiment runs it: the twin's mass model, the arm strapped in and
/// the spring constants fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compensator {
    /// The twin's mass distribution and built springs (`k1_n_per_m`, `k2_n_per_m` overridden).
    pub params: GravityParams,
    /// The built (design) spring constants eq. (50) balances, N/m.
    pub design_k_n_per_m: (f64, f64),
    /// Mass of the arm strapped in, kg.
    pub arm_mass_kg: f64,
}

impl Compensator {
    /// The twin's compensator with its built springs and nominal arm.
    pub fn twin() -> Self {
        let params = AssistOnArmParams::default().gravity;
        Self {
            params,
            design_k_n_per_m: (params.k1_n_per_m, params.k2_n_per_m),
            arm_mass_kg: params.arm_upper_kg + params.arm_forearm_kg,
        }
    }

    /// Share of the design load the springs carry (module docs).
    pub fn load_fraction(&self) -> f64 {
        let design = self.design_k_n_per_m.0 + self.design_k_n_per_m.1;
        if design > 0.0 {
            (self.params.k1_n_per_m + self.params.k2_n_per_m) / design
        } else {
            0.0
        }
    }

    /// Compensated share at elbow flexion `elbow_rad` (module docs); equals
    /// [`GravityParams::share`] with the design springs and the nominal arm.
    pub fn share(&self, elbow_rad: f64) -> f64 {
        let p = &self.params;
        let (ad, bd) = p.device_moments();
        let nominal = p.arm_upper_kg + p.arm_forearm_kg;
        let (aa, ba) = p.arm_moments(self.arm_mass_kg);
        let (an, bn) = p.arm_moments(nominal);
        // Load: device + this arm at the current elbow angle.
        let (s, c) = elbow_rad.sin_cos();
        let (mu_x, mu_y) = (ad + aa + (bd + ba) * c, (bd + ba) * s);
        // Springs: s × (device + nominal arm) frozen at the balanced angle.
        let f = self.load_fraction();
        let (sz, cz) = p.balanced_elbow_rad.sin_cos();
        let (z_x, z_y) = (f * (ad + an + (bd + bn) * cz), f * (bd + bn) * sz);
        let mu = mu_x.hypot(mu_y);
        let rho = (mu_x - z_x).hypot(mu_y - z_y);
        if mu > 0.0 { 1.0 - rho / mu } else { 1.0 }
    }
}

/// Where `f` crosses `level` between `lo` (f(lo) on one side) and `hi`, by bisection.
fn crossing(f: &dyn Fn(f64) -> f64, level: f64, mut lo: f64, mut hi: f64) -> f64 {
    let below_lo = f(lo) <= level;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if (f(mid) <= level) == below_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Runs the experiment (module docs).
pub fn run(params: &ExperimentParams) -> Result<ExperimentResult, ExperimentError> {
    let mut comp = Compensator::twin();
    let step_deg = number(params, "step_deg", 1.0, (0.05, 10.0))?;
    let k1 = number(
        params,
        "k1_n_per_mm",
        comp.params.k1_n_per_m / 1000.0,
        (0.0, 30.0),
    )?;
    let k2 = number(
        params,
        "k2_n_per_mm",
        comp.params.k2_n_per_m / 1000.0,
        (0.0, 30.0),
    )?;
    let arm_mass_kg = number(params, "arm_mass_kg", comp.arm_mass_kg, (0.0, 10.0))?;
    let twin = comp;
    comp.params.k1_n_per_m = k1 * 1000.0;
    comp.params.k2_n_per_m = k2 * 1000.0;
    comp.arm_mass_kg = arm_mass_kg;
    let is_thesis_setup = comp == twin;

    // Sweep 0° to the device's mechanical elbow limit (170°, 000 Table 4.2).
    let elbow_max_deg = AssistOnArmParams::default()
        .elbow
        .flexion_limit_rad
        .to_degrees();
    let n = (elbow_max_deg / step_deg).ceil() as usize;
    let angles: Vec<f64> = (0..=n)
        .map(|i| (i as f64 * step_deg).min(elbow_max_deg))
        .collect();
    let share_deg = |deg: f64| comp.share(deg.to_radians());
    let shares: Vec<f64> = angles.iter().map(|a| share_deg(*a)).collect();

    // Over the daily-living range: the sweep's samples there plus both ends.
    let adl: Vec<f64> = std::iter::once(ADL_RANGE_DEG.0)
        .chain(
            angles
                .iter()
                .copied()
                .filter(|a| *a > ADL_RANGE_DEG.0 && *a < ADL_RANGE_DEG.1),
        )
        .chain(std::iter::once(ADL_RANGE_DEG.1))
        .collect();
    let adl_shares: Vec<f64> = adl.iter().map(|a| share_deg(*a)).collect();
    let min_adl = adl_shares.iter().copied().fold(f64::INFINITY, f64::min);
    // Mean by the trapezoidal rule over the (non-uniform at the ends) samples.
    let mut integral = 0.0;
    for k in 1..adl.len() {
        integral += 0.5 * (adl_shares[k] + adl_shares[k - 1]) * (adl[k] - adl[k - 1]);
    }
    let mean_adl = integral / (ADL_RANGE_DEG.1 - ADL_RANGE_DEG.0);

    // The longest run of samples above the threshold, its ends refined by bisection.
    let mut best: Option<(usize, usize)> = None;
    let mut start: Option<usize> = None;
    for (i, s) in shares.iter().enumerate() {
        if *s > THRESHOLD {
            let st = *start.get_or_insert(i);
            if best.is_none_or(|(a, b)| i - st > b - a) {
                best = Some((st, i));
            }
        } else {
            start = None;
        }
    }
    let range = best.map(|(a, b)| {
        let lo = if a == 0 {
            angles[0]
        } else {
            crossing(&share_deg, THRESHOLD, angles[a - 1], angles[a])
        };
        let hi = if b + 1 == angles.len() {
            angles[b]
        } else {
            crossing(&share_deg, THRESHOLD, angles[b], angles[b + 1])
        };
        (lo, hi)
    });

    let thesis = |v: f64| is_thesis_setup.then_some(v);
    let mut rows = vec![Row::new(
        "minimum compensated share over elbow flexion 27°–149° (thesis: above 70 %)",
        "%",
        thesis(THRESHOLD * 100.0),
        min_adl * 100.0,
    )];
    // The thesis quotes the daily-living range over which its curve stays above 70 %, not
    // where the curve crosses 70 %: the comparable figure is the minimum above. The twin's
    // own crossing points are reported without a thesis value.
    if let Some((lo, hi)) = range {
        rows.push(Row::new(
            "elbow flexion where the share exceeds 70 %: lower end (thesis quotes 27°–149° inside it)",
            "°",
            None,
            lo,
        ));
        rows.push(Row::new(
            "elbow flexion where the share exceeds 70 %: upper end",
            "°",
            None,
            hi,
        ));
    }
    rows.push(Row::new(
        "mean compensated share over elbow flexion 27°–149°",
        "%",
        None,
        mean_adl * 100.0,
    ));
    rows.push(Row::new(
        "compensated share at full extension (0°)",
        "%",
        None,
        share_deg(0.0) * 100.0,
    ));

    let mut series = vec![Series {
        name: format!(
            "twin: k1 = {k1} N/mm, k2 = {k2} N/mm, arm {arm_mass_kg} kg (load fraction {:.2})",
            comp.load_fraction()
        ),
        x_unit: "°".into(),
        y_unit: "%".into(),
        x: angles.clone(),
        y: shares.iter().map(|s| s * 100.0).collect(),
    }];
    if !is_thesis_setup {
        series.push(Series {
            name: "twin with the built springs and the 3.5 kg arm".into(),
            x_unit: "°".into(),
            y_unit: "%".into(),
            x: angles.clone(),
            y: angles
                .iter()
                .map(|a| twin.share(a.to_radians()) * 100.0)
                .collect(),
        });
    }
    series.push(Series {
        name: "thesis: above 70 % over 27°–149°".into(),
        x_unit: "°".into(),
        y_unit: "%".into(),
        x: vec![ADL_RANGE_DEG.0, ADL_RANGE_DEG.1],
        y: vec![THRESHOLD * 100.0, THRESHOLD * 100.0],
    });

    let mut data = ExperimentData::default();
    record(&mut data, "step_deg", step_deg);
    record(&mut data, "k1_n_per_mm", k1);
    record(&mut data, "k2_n_per_mm", k2);
    record(&mut data, "arm_mass_kg", arm_mass_kg);
    record(&mut data, "load_fraction", comp.load_fraction());
    record(
        &mut data,
        "balanced_elbow_deg",
        comp.params.balanced_elbow_rad.to_degrees(),
    );
    data.plots.push(Plot {
        title: "Compensated share of gravity against elbow flexion (000 Fig. 3.16)".into(),
        kind: "line".into(),
        series,
    });
    Ok(ExperimentResult {
        experiment: "gravity_compensation".into(),
        rows,
        data,
    })
}
