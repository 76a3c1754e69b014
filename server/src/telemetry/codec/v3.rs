//! Codec version 3: version 2's columns (same descriptors, same coder), then per recorded DoF
//! its commanded effort ([`Sample::commanded_effort`]) quantised to [`EFFORT_LSB`], then per
//! recorded DoF the part of it spent on modelled loads ([`Sample::modelled_effort`], where
//! the effort is commanded; same quantisation), then per recorded DoF that part's share for
//! the nominal limb ([`Sample::limb_model_effort`], likewise), then the support level
//! ([`Sample::assistance`], f32). The layout is in the module documentation of
//! [`super`].

use exoarm_control::runtime::{MAX_DOFS, Sample};

use super::v2::{self, Column};
use super::{DecodeError, DecodedChunk};

pub(super) const VERSION: u8 = 3;

/// Resolution of the stored effort: 1 mN on `_m` DoFs, 1 mN·m on `_rad` DoFs (a thousandth
/// of the F/T sensors' resolution step; the values are `k · EFFORT_LSB` rounded to f32).
pub const EFFORT_LSB: f64 = 1e-3;

/// `e` as stored: the nearest whole number of [`EFFORT_LSB`] as f32 (`+0` for a zero of
/// either sign), NaN for NaN; beyond 9·10¹² N the f32 of `e` (never: the lattice then stops).
pub(super) fn quantise_effort(e: f64) -> f32 {
    if e.is_nan() {
        return f32::NAN;
    }
    let k = (e / EFFORT_LSB).round() + 0.0;
    if k.abs() < 9.0e15 {
        (k * EFFORT_LSB) as f32
    } else {
        e as f32
    }
}

/// Columns after version 2's for `n_dofs` recorded DoFs.
fn extra_columns(n_dofs: usize) -> usize {
    3 * n_dofs + 1
}

/// The columns version 3 adds: the effort of each of `dofs`, then the support level.
pub(super) fn columns_of_samples(samples: &[Sample], dofs: &[usize]) -> Vec<Column> {
    let mut cols = Vec::with_capacity(extra_columns(dofs.len()));
    for &d in dofs {
        let effort = samples
            .iter()
            .map(|s| quantise_effort(s.commanded_effort(d)));
        cols.push(Column::quantised(effort, EFFORT_LSB));
    }
    fn modelled(s: &Sample) -> &[f64; MAX_DOFS] {
        &s.modelled_effort
    }
    fn limb_model(s: &Sample) -> &[f64; MAX_DOFS] {
        &s.limb_model_effort
    }
    for part in [modelled, limb_model] {
        for &d in dofs {
            let values = samples.iter().map(|s| {
                let commanded = s.commanded_effort(d).is_finite();
                let value = part(s).get(d).copied().unwrap_or(f64::NAN);
                quantise_effort(if commanded { value } else { f64::NAN })
            });
            cols.push(Column::quantised(values, EFFORT_LSB));
        }
    }
    cols.push(Column::f32s(samples.iter().map(|s| s.assistance as f32)));
    cols
}

/// Decodes a version 3 chunk (`bytes` from its version byte on).
pub(super) fn decode(bytes: &[u8]) -> Result<DecodedChunk, DecodeError> {
    let (mut chunk, mut extra) = v2::decode_columns(bytes, VERSION, extra_columns)?;
    if let Some(assistance) = extra.pop() {
        chunk.assistance = assistance;
        let n_dofs = extra.len() / 3;
        chunk.limb_model_effort = extra.split_off(2 * n_dofs);
        chunk.modelled_effort = extra.split_off(n_dofs);
        chunk.effort = extra;
    }
    Ok(chunk)
}
