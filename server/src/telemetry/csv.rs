//! Telemetry CSV: `t_s`, then `ref.<dof>` and `pos.<dof>` for each recorded DoF,
//! `force.<name>` per force channel, then `phase` and `rep` (contract + two extras).

use std::fmt::Write;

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
        h.push_str(",phase,rep\n");
        h
    }
}

fn push_value(out: &mut String, v: f32) {
    out.push(',');
    if v.is_finite() {
        let _ = write!(out, "{v}");
    }
}

/// Appends the rows of one chunk.
pub fn write_rows(out: &mut String, chunk: &DecodedChunk) {
    for i in 0..chunk.len() {
        let _ = write!(out, "{:.6}", chunk.t_s[i]);
        for d in 0..chunk.reference.len() {
            push_value(out, chunk.reference[d][i]);
            push_value(out, chunk.position[d][i]);
        }
        for f in &chunk.force {
            push_value(out, f[i]);
        }
        let _ = writeln!(out, ",{},{}", phase_name(chunk.phase[i]), chunk.rep[i]);
    }
}

/// The whole CSV document from stored chunk blobs.
pub fn render<'a>(
    layout: &ChannelLayout,
    chunks: impl IntoIterator<Item = &'a [u8]>,
) -> Result<String, DecodeError> {
    let mut out = layout.header();
    for bytes in chunks {
        write_rows(&mut out, &super::codec::decode(bytes)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_follows_the_contract_and_empty_references_stay_empty() {
        let layout = ChannelLayout {
            dofs: vec!["gh_x_m".into()],
            forces: vec!["ee_fx_n".into()],
        };
        assert_eq!(
            layout.header(),
            "t_s,ref.gh_x_m,pos.gh_x_m,force.ee_fx_n,phase,rep\n"
        );
        let chunk = DecodedChunk {
            t_s: vec![0.0, 0.001],
            reference: vec![vec![f32::NAN, 0.5]],
            position: vec![vec![0.25, 0.5]],
            force: vec![vec![1.5, -2.0]],
            phase: vec![1, 2],
            rep: vec![0, 1],
        };
        let mut out = String::new();
        write_rows(&mut out, &chunk);
        assert_eq!(
            out,
            "0.000000,,0.25,1.5,ramp_in,0\n0.001000,0.5,0.5,-2,steady,1\n"
        );
    }
}
