//! Telemetry CSV: `t_s`, then `ref.<dof>` and `pos.<dof>` for each recorded DoF,
//! `force.<name>` per force channel, then `phase` and `rep` (contract + two extras), then
//! `effort.<dof>` and `interaction.<dof>` for each recorded DoF and `support`.
//!
//! The unit of a column is that of its name's last part, as in the rest of the API: a
//! DoF's `ref`/`pos` in its own unit (`_m`, `_rad`), a channel's force in its (`_n`, `_nm`),
//! and `effort`/`interaction` in the generalized force of the DoF — N on `_m`, N·m on `_rad`
//! DoFs (as the report's `peak_interaction.<dof>`). An empty field is a value there is not.
//!
//! - `effort.<dof>`: the generalized force the device commands on the DoF
//!   (`Sample::commanded_effort`: where the DoF has a reference and the device drives it;
//!   empty elsewhere, and in exercises recorded before codec version 3), to 1 mN / 1 mN·m.
//! - `interaction.<dof>`: the limb's generalized force on the device along the DoF, where it
//!   has a reference — the one mapping the exercise metrics use
//!   (`exoarm_control::metrics::power::interaction_of`): the DoF's interface F/T channel
//!   relative to its first reading of the exercise where the device has one (`ee_fx_n`,
//!   `ee_fz_n`, `ee_ty_nm` on `gh_x_m`, `gh_z_m`, `flexion_rad`; the handle's torques), else
//!   minus what the drives applied beyond the modelled loads (the effort less its part spent
//!   on the device's own dynamics and on the nominal relaxed arm it carries, stored since
//!   codec version 3): the limb's resistance net of its weight.
//! - `support`: the assist-as-needed support level, 0..1 (`Sample::assistance`: 1 in passive
//!   mode; empty before codec version 3).

use std::fmt::Write;

use exoarm_control::metrics::power::{DofLoad, ForceSource, Tare, interaction_of};
use exoarm_control::runtime::{MAX_DOFS, MAX_FORCES};
use serde::{Deserialize, Serialize};

use super::codec::{DecodeError, DecodedChunk, phase_name};

/// The column layout fixed when an exercise starts (stored as `exercises.channels`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelLayout {
    pub dofs: Vec<String>,
    pub forces: Vec<String>,
}

impl ChannelLayout {
    /// The layout a plan records on `description`: its recorded DoFs (by name, in the plan's
    /// order) and every force channel of the device.
    pub fn for_plan(
        description: &exoarm_control::device::DeviceDescription,
        plan: &exoarm_control::exercise::ExercisePlan,
    ) -> Self {
        Self {
            dofs: plan
                .recorded_dofs()
                .iter()
                .map(|&i| description.dofs[i].name.to_owned())
                .collect(),
            forces: description
                .force_channels
                .iter()
                .map(|c| c.name.to_owned())
                .collect(),
        }
    }

    pub fn header(&self) -> String {
        let mut h = String::from("t_s");
        for d in &self.dofs {
            let _ = write!(h, ",ref.{d},pos.{d}");
        }
        for f in &self.forces {
            let _ = write!(h, ",force.{f}");
        }
        h.push_str(",phase,rep");
        for d in &self.dofs {
            let _ = write!(h, ",effort.{d},interaction.{d}");
        }
        h.push_str(",support\n");
        h
    }

    /// Where each DoF column's interaction comes from (force channel = column of `forces`).
    fn force_sources(&self) -> Vec<ForceSource> {
        self.dofs
            .iter()
            .map(|d| ForceSource::of_dof(d, |c| self.forces.iter().position(|f| f == c)))
            .collect()
    }
}

fn push_value(out: &mut String, v: f32) {
    out.push(',');
    if v.is_finite() {
        let _ = write!(out, "{v}");
    }
}

/// Writes the rows of an exercise's chunks, in order: the interaction's tare is the first
/// reading of the exercise, so one writer sees all of them.
#[derive(Debug)]
pub struct RowWriter {
    sources: Vec<ForceSource>,
    tare: Tare,
}

impl RowWriter {
    pub fn new(layout: &ChannelLayout) -> Self {
        Self {
            sources: layout.force_sources(),
            tare: Tare::default(),
        }
    }

    /// Appends the rows of the exercise's next chunk.
    pub fn write_rows(&mut self, out: &mut String, chunk: &DecodedChunk) {
        let mut force = [f64::NAN; MAX_FORCES];
        for i in 0..chunk.len() {
            let _ = write!(out, "{:.6}", chunk.t_s[i]);
            for d in 0..chunk.reference.len() {
                push_value(out, chunk.reference[d][i]);
                push_value(out, chunk.position[d][i]);
            }
            for (f, column) in chunk.force.iter().enumerate() {
                if let Some(f) = force.get_mut(f) {
                    *f = f64::from(column[i]);
                }
                push_value(out, column[i]);
            }
            let mut limb_model = [f64::NAN; MAX_DOFS];
            for (d, l) in limb_model.iter_mut().enumerate() {
                if let Some(column) = chunk.limb_model_effort.get(d) {
                    *l = f64::from(column[i]);
                }
            }
            self.tare.observe(
                chunk.t_s[i],
                &force[..chunk.force.len().min(MAX_FORCES)],
                &limb_model,
            );
            let _ = write!(out, ",{},{}", phase_name(chunk.phase[i]), chunk.rep[i]);
            for d in 0..chunk.reference.len() {
                let effort = chunk.effort.get(d).map_or(f32::NAN, |e| e[i]);
                // The effort beyond the modelled loads (none recorded before version 3).
                let modelled = chunk.modelled_effort.get(d).map_or(0.0, |e| e[i]);
                let modelled = if modelled.is_finite() { modelled } else { 0.0 };
                let interaction = match self.sources.get(d) {
                    Some(&source) if chunk.reference[d][i].is_finite() => {
                        let load = DofLoad {
                            dof: d,
                            effort_beyond_model: f64::from(effort) - f64::from(modelled),
                            limb_model: limb_model.get(d).copied().unwrap_or(f64::NAN),
                        };
                        interaction_of(source, load, &force, &self.tare) as f32
                    }
                    _ => f32::NAN,
                };
                push_value(out, effort);
                push_value(out, interaction);
            }
            push_value(out, chunk.assistance.get(i).copied().unwrap_or(f32::NAN));
            out.push('\n');
        }
    }
}

/// The whole CSV document from an exercise's stored chunk blobs, in order.
pub fn render<'a>(
    layout: &ChannelLayout,
    chunks: impl IntoIterator<Item = &'a [u8]>,
) -> Result<String, DecodeError> {
    let mut out = layout.header();
    let mut rows = RowWriter::new(layout);
    for bytes in chunks {
        rows.write_rows(&mut out, &super::codec::decode(bytes)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
