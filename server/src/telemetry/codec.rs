//! Packed column-major encoding of a chunk of consecutive samples.
//!
//! A chunk stores, per sample: the exercise time (f64), the reference and the position of each
//! recorded DoF and every force channel (f32), the phase (u8) and the repetition (u32), and
//! since version 3 the commanded effort on each recorded DoF (quantised to 1 mN / 1 mN·m) and
//! the support level (f32). f32 keeps 0.1 µm on a 1 m range and 1e-7 rad, far below encoder
//! resolution; time stays f64 because an hour at 1 kHz needs sub-millisecond resolution.
//! [`encode`] writes version 3; [`decode`] reads all three, and versions 2 and 3 decode to
//! exactly the values (bit for bit, NaN payloads included) version 1 would have stored. A
//! version 1 or 2 chunk decodes with NaN effort and support level (not recorded).
//!
//! Version 1 (little endian): `u8 version = 1, u32 n, u16 n_dofs, u16 n_forces`, then
//! `t_s: f64 × n`, then for each recorded DoF `ref: f32 × n` and `pos: f32 × n`, then
//! `force: f32 × n` per channel, then `phase: u8 × n`, `rep: u32 × n` (≈ 101 B/sample for the
//! AssistOn-Arm's 6 DoFs and 9 channels).
//!
//! Version 2 (lossless, ≈ 9–15 B/sample; `v2.rs`, `range.rs`):
//! `u8 version = 2`, LEB128 varints `n, n_dofs, n_forces`, then one descriptor per column in
//! version 1's order (time, ref/pos per DoF, forces, phase, rep), then one range-coded body
//! holding the columns' streams in that order. Each value is first its ordered integer (the
//! float's bits, flipped so that integers order like floats; phase and rep as they are). A
//! descriptor is a tag byte — transform in bits 0–3, predictor in bits 4–6, bit 7 "exact" —
//! followed by the transform's parameters:
//! - `0` constant: a zigzag varint, the column's one ordered integer; no stream;
//! - `1` bits: the ordered integers;
//! - `2` lattice, `f64 lsb`: the stream of `k`, the value being `k · lsb` rounded to the column's
//!   type (a quantised sensor: the F/T channels report whole steps of their resolution), then,
//!   unless exact, a stream of residuals (stored minus lattice value, ordered integers);
//! - `3` step, `f64 lsb`: the stream of `m`, the value being the previous one + `m · lsb`
//!   rounded (an encoder's steps on an unknown offset), then the residuals unless exact;
//! - `4`/`5` timed: the difference from a linear/quadratic extrapolation through the last two or
//!   three values at their times (the live loop's ticks are not evenly spaced, and the
//!   references follow their measured time).
//!
//! Every transform but constant is followed by the predictor's zigzag varint bias (and, for the
//! grid predictor, its slope); the first stream of the column is the residual of that predictor:
//! order 0–3 (zero, previous, linear, quadratic extrapolation of the stream), 4 = grid
//! (`first + i · slope`, the live clock's nanoseconds), each plus the bias. Transform and
//! predictor are chosen per column and chunk by estimated cost. Streams are zigzagged and coded
//! by an adaptive binary range coder (zero flag, bit length, top mantissa bits, each in the
//! context of the previous value's bit length). Decoding reruns the same IEEE-754 arithmetic
//! (no fused operations; where a prediction is NaN, whose bits arithmetic does not fix, a fixed
//! value stands in), so it is exact on every platform. The body is not deflated: range-coded
//! bits do not compress further. A chunk of more than 65 536 samples is written as version 1.
//!
//! Version 3 (`v3.rs`; lossless but for the effort's quantisation, ≈ 10–15 B/sample: the
//! effort and support level add 1.5–3.4 B/sample to version 2 in the unit test's runs): version
//! 2's layout with `u8 version = 3` and, after the repetition's, `n_dofs + 1` more columns —
//! descriptors after version 2's, streams after its streams — coded the same way: the effort
//! of each recorded DoF in version 1's DoF order ([`Sample::commanded_effort`]: NaN where the
//! DoF has no reference or the device does not drive it; N on `_m`, N·m on `_rad` DoFs), stored
//! as the f32 nearest `k · 10⁻³` (the lattice transform with that lsb is always tried on it),
//! then the support level [`Sample::assistance`] (0..1, NaN without an exercise) as f32.

use exoarm_control::runtime::{MAX_DOFS, MAX_FORCES, Phase, Sample};

mod range;
mod v2;
mod v3;

pub use v3::EFFORT_LSB;

const V1: u8 = 1;
const V1_HEADER_BYTES: usize = 1 + 4 + 2 + 2;

/// One decoded chunk, columns in the order of the exercise's channel layout.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedChunk {
    pub t_s: Vec<f64>,
    /// `reference[d][i]`: DoF column `d`, sample `i` (NaN where there is no reference).
    pub reference: Vec<Vec<f32>>,
    pub position: Vec<Vec<f32>>,
    pub force: Vec<Vec<f32>>,
    pub phase: Vec<u8>,
    pub rep: Vec<u32>,
    /// `effort[d][i]`: the commanded effort on DoF column `d` (N or N·m, to [`EFFORT_LSB`];
    /// NaN where the device commands none, and in chunks before version 3).
    pub effort: Vec<Vec<f32>>,
    /// `modelled_effort[d][i]`: the part of the effort spent on the device's own modelled
    /// dynamics (`Sample::modelled_effort`; NaN where no effort, and before version 3).
    pub modelled_effort: Vec<Vec<f32>>,
    /// `limb_model_effort[d][i]`: its part for the nominal limb the device carries
    /// (`Sample::limb_model_effort`; NaN where no effort, and before version 3).
    pub limb_model_effort: Vec<Vec<f32>>,
    /// The support level per sample, 0..1 (NaN without an exercise, and before version 3).
    pub assistance: Vec<f32>,
}

impl DecodedChunk {
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

/// Encodes `samples` keeping DoF columns `dofs` (indices into the device's DoF
/// table) and the first `n_forces` force channels; time is the exercise time. Version 3, or
/// version 1 for a chunk too large for it (more than 65 536 samples or [`MAX_DOFS`] columns).
pub fn encode(samples: &[Sample], dofs: &[usize], n_forces: usize) -> Vec<u8> {
    if samples.len() > v2::MAX_SAMPLES || dofs.len() > MAX_DOFS || n_forces > MAX_FORCES {
        return encode_v1(samples, dofs, n_forces);
    }
    let mut cols = v2::columns_of_samples(samples, dofs, n_forces);
    cols.extend(v3::columns_of_samples(samples, dofs));
    v2::encode(v3::VERSION, samples.len(), dofs.len(), n_forces, &cols)
}

/// The version 2 layout of [`encode`] (what databases before version 3 hold): no effort nor
/// support level.
pub fn encode_v2(samples: &[Sample], dofs: &[usize], n_forces: usize) -> Vec<u8> {
    if samples.len() > v2::MAX_SAMPLES || dofs.len() > MAX_DOFS || n_forces > MAX_FORCES {
        return encode_v1(samples, dofs, n_forces);
    }
    let cols = v2::columns_of_samples(samples, dofs, n_forces);
    v2::encode(v2::VERSION, samples.len(), dofs.len(), n_forces, &cols)
}

/// The version 1 layout of [`encode`] (what databases before version 2 hold).
pub fn encode_v1(samples: &[Sample], dofs: &[usize], n_forces: usize) -> Vec<u8> {
    let n = samples.len();
    let mut out = Vec::with_capacity(V1_HEADER_BYTES + n * (8 + 8 * dofs.len() + 4 * n_forces + 5));
    out.push(V1);
    out.extend_from_slice(&(n as u32).to_le_bytes());
    out.extend_from_slice(&(dofs.len() as u16).to_le_bytes());
    out.extend_from_slice(&(n_forces as u16).to_le_bytes());
    for s in samples {
        out.extend_from_slice(&s.exercise_t_s.to_le_bytes());
    }
    for &d in dofs {
        for s in samples {
            out.extend_from_slice(&(s.reference[d] as f32).to_le_bytes());
        }
        for s in samples {
            out.extend_from_slice(&(s.position[d] as f32).to_le_bytes());
        }
    }
    for f in 0..n_forces {
        for s in samples {
            out.extend_from_slice(&(s.force[f] as f32).to_le_bytes());
        }
    }
    out.extend(samples.iter().map(|s| phase_code(s.phase)));
    for s in samples {
        out.extend_from_slice(&s.rep.to_le_bytes());
    }
    out
}

/// One encoded chunk and what `telemetry_chunks` stores beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct EncodedChunk {
    /// Exercise time of its first sample, s.
    pub t0_s: f64,
    pub n_samples: i64,
    pub data: Vec<u8>,
}

/// Cuts a stream of samples into encoded chunks of `size` samples (the last one shorter), as
/// the pump stores a live exercise; headless runs use it to store theirs the same way.
#[derive(Debug)]
pub struct Chunker {
    dofs: Vec<usize>,
    n_forces: usize,
    size: usize,
    buffer: Vec<Sample>,
}

impl Chunker {
    pub fn new(dofs: Vec<usize>, n_forces: usize, size: usize) -> Self {
        let size = size.max(1);
        Self {
            dofs,
            n_forces,
            size,
            buffer: Vec::with_capacity(size),
        }
    }

    /// Adds a sample; returns a chunk once `size` samples have gathered.
    pub fn push(&mut self, sample: &Sample) -> Option<EncodedChunk> {
        self.buffer.push(*sample);
        (self.buffer.len() >= self.size)
            .then(|| self.flush())
            .flatten()
    }

    /// The samples gathered so far as a chunk (`None` if there are none).
    pub fn flush(&mut self) -> Option<EncodedChunk> {
        let first = self.buffer.first()?;
        let chunk = EncodedChunk {
            t0_s: first.exercise_t_s,
            n_samples: self.buffer.len() as i64,
            data: encode(&self.buffer, &self.dofs, self.n_forces),
        };
        self.buffer.clear();
        Some(chunk)
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DecodeError {
    #[error("telemetry chunk version {0} is not known")]
    Version(u8),
    #[error("telemetry chunk is truncated")]
    Truncated,
    #[error("telemetry chunk is corrupt: {0}")]
    Corrupt(&'static str),
}

struct Reader<'a> {
    bytes: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.bytes.len() < n {
            return Err(DecodeError::Truncated);
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }

    fn f32s(&mut self, n: usize) -> Result<Vec<f32>, DecodeError> {
        (0..n)
            .map(|_| self.array::<4>().map(f32::from_le_bytes))
            .collect()
    }
}

/// Decodes a chunk of either version.
pub fn decode(bytes: &[u8]) -> Result<DecodedChunk, DecodeError> {
    match bytes.first() {
        None => Err(DecodeError::Truncated),
        Some(&V1) => decode_v1(bytes),
        Some(&v2::VERSION) => v2::decode(bytes),
        Some(&v3::VERSION) => v3::decode(bytes),
        Some(&version) => Err(DecodeError::Version(version)),
    }
}

fn decode_v1(bytes: &[u8]) -> Result<DecodedChunk, DecodeError> {
    let mut r = Reader { bytes };
    let _version = r.array::<1>()?[0];
    let n = u32::from_le_bytes(r.array()?) as usize;
    let n_dofs = u16::from_le_bytes(r.array()?) as usize;
    let n_forces = u16::from_le_bytes(r.array()?) as usize;
    let t_s = (0..n)
        .map(|_| r.array::<8>().map(f64::from_le_bytes))
        .collect::<Result<_, _>>()?;
    let mut reference = Vec::with_capacity(n_dofs);
    let mut position = Vec::with_capacity(n_dofs);
    for _ in 0..n_dofs {
        reference.push(r.f32s(n)?);
        position.push(r.f32s(n)?);
    }
    let force = (0..n_forces).map(|_| r.f32s(n)).collect::<Result<_, _>>()?;
    let phase = r.take(n)?.to_vec();
    let rep = (0..n)
        .map(|_| r.array::<4>().map(u32::from_le_bytes))
        .collect::<Result<_, _>>()?;
    Ok(DecodedChunk {
        t_s,
        reference,
        position,
        force,
        phase,
        rep,
        effort: vec![vec![f32::NAN; n]; n_dofs],
        modelled_effort: vec![vec![f32::NAN; n]; n_dofs],
        limb_model_effort: vec![vec![f32::NAN; n]; n_dofs],
        assistance: vec![f32::NAN; n],
    })
}

/// Stored phase codes: append only, never reorder (stored chunks keep their codes).
const PHASES: [Phase; 8] = [
    Phase::Idle,
    Phase::RampIn,
    Phase::Steady,
    Phase::RampOut,
    Phase::Paused,
    Phase::Stopping,
    Phase::Holding,
    Phase::Homing,
];

fn phase_code(p: Phase) -> u8 {
    PHASES.iter().position(|&q| q == p).unwrap_or(0) as u8
}

pub fn phase_name(code: u8) -> &'static str {
    PHASES
        .get(code as usize)
        .copied()
        .unwrap_or(Phase::Idle)
        .as_str()
}

#[cfg(test)]
mod tests;
