//! Packed column-major encoding of a chunk of consecutive samples.
//!
//! Layout (little endian), version 1:
//! `u8 version, u32 n, u16 n_dofs, u16 n_forces`, then `t_s: f64 × n`, then for
//! each recorded DoF `ref: f32 × n` and `pos: f32 × n`, then `force: f32 × n` per
//! channel, then `phase: u8 × n`, `rep: u32 × n`.
//! f32 keeps 0.1 µm on a 1 m range and 1e-7 rad, far below encoder resolution;
//! time stays f64 because an hour at 1 kHz needs sub-millisecond resolution.

use exoarm_control::runtime::{Phase, Sample};

const VERSION: u8 = 1;
const HEADER_BYTES: usize = 1 + 4 + 2 + 2;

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
/// table) and the first `n_forces` force channels; time is the exercise time.
pub fn encode(samples: &[Sample], dofs: &[usize], n_forces: usize) -> Vec<u8> {
    let n = samples.len();
    let mut out = Vec::with_capacity(HEADER_BYTES + n * (8 + 8 * dofs.len() + 4 * n_forces + 5));
    out.push(VERSION);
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

pub fn decode(bytes: &[u8]) -> Result<DecodedChunk, DecodeError> {
    let mut r = Reader { bytes };
    let version = r.array::<1>()?[0];
    if version != VERSION {
        return Err(DecodeError::Version(version));
    }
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
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use exoarm_control::runtime::{DeviceState, MAX_DOFS, MAX_FORCES};

    fn sample(i: usize) -> Sample {
        let t = i as f64 * 0.001;
        let mut reference = [f64::NAN; MAX_DOFS];
        let mut position = [f64::NAN; MAX_DOFS];
        let mut force = [f64::NAN; MAX_FORCES];
        reference[2] = 0.02 * t.sin();
        position[2] = 0.02 * t.sin() + 1e-5;
        position[7] = 5.0 + t;
        force[0] = -3.5 * t;
        Sample {
            t_s: 100.0 + t,
            exercise_t_s: t,
            exercise_token: 7,
            state: DeviceState::Running,
            phase: if i < 3 { Phase::RampIn } else { Phase::Steady },
            rep: (i / 4) as u32,
            reference,
            position,
            force,
            effort: [0.0; MAX_DOFS],
            assistance: f64::NAN,
        }
    }

    #[test]
    fn a_chunk_round_trips_with_f32_precision() {
        let samples: Vec<Sample> = (0..10).map(sample).collect();
        let bytes = encode(&samples, &[2, 7], 1);
        let chunk = decode(&bytes).unwrap();

        assert_eq!(chunk.len(), 10);
        assert_eq!(chunk.reference.len(), 2);
        for (i, s) in samples.iter().enumerate() {
            assert_eq!(chunk.t_s[i], s.exercise_t_s, "time is kept exactly");
            assert_relative_eq!(
                f64::from(chunk.reference[0][i]),
                s.reference[2],
                epsilon = 1e-7
            );
            assert_relative_eq!(
                f64::from(chunk.position[1][i]),
                s.position[7],
                max_relative = 1e-6
            );
            assert!(
                chunk.reference[1][i].is_nan(),
                "no reference stays no reference"
            );
            assert_relative_eq!(
                f64::from(chunk.force[0][i]),
                s.force[0],
                max_relative = 1e-6
            );
            assert_eq!(phase_name(chunk.phase[i]), s.phase.as_str());
            assert_eq!(chunk.rep[i], s.rep);
        }
    }

    #[test]
    fn truncated_or_unknown_chunks_are_errors_not_panics() {
        let bytes = encode(&[sample(0), sample(1)], &[2], 1);
        for cut in [0, 1, 8, bytes.len() - 1] {
            assert_eq!(
                decode(&bytes[..cut]),
                Err(DecodeError::Truncated),
                "cut at {cut}"
            );
        }
        let mut wrong = bytes.clone();
        wrong[0] = 99;
        assert_eq!(decode(&wrong), Err(DecodeError::Version(99)));
    }
}
