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
