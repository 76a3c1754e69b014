//! Packed column-major encoding of a chunk of consecutive samples.
//!
//! A chunk stores, per sample: the exercise time (f64), the reference and the position of each
//! recorded DoF and every force channel (f32), the phase (u8) and the repetition (u32). f32
//! keeps 0.1 µm on a 1 m range and 1e-7 rad, far below encoder resolution; time stays f64
//! because an hour at 1 kHz needs sub-millisecond resolution. [`encode`] writes version 2;
//! [`decode`] reads both versions, and version 2 decodes to exactly the values (bit for bit,
//! NaN payloads included) version 1 would have stored.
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

use exoarm_control::runtime::{MAX_DOFS, MAX_FORCES, Phase, Sample};

mod range;
mod v2;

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
/// table) and the first `n_forces` force channels; time is the exercise time. Version 2, or
/// version 1 for a chunk too large for it (more than 65 536 samples or [`MAX_DOFS`] columns).
pub fn encode(samples: &[Sample], dofs: &[usize], n_forces: usize) -> Vec<u8> {
    if samples.len() > v2::MAX_SAMPLES || dofs.len() > MAX_DOFS || n_forces > MAX_FORCES {
        return encode_v1(samples, dofs, n_forces);
    }
    let cols = v2::columns_of_samples(samples, dofs, n_forces);
    v2::encode(samples.len(), dofs.len(), n_forces, &cols)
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
    use exoarm_control::runtime::DeviceState;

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
            device_effort: [0.0; MAX_DOFS],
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

    /// Every column bit for bit (`DecodedChunk`'s `==` fails on NaN).
    fn assert_same_bits(a: &DecodedChunk, b: &DecodedChunk, what: &str) {
        let bits32 = |c: &Vec<Vec<f32>>| -> Vec<Vec<u32>> {
            c.iter()
                .map(|v| v.iter().map(|f| f.to_bits()).collect())
                .collect()
        };
        let t = |c: &DecodedChunk| c.t_s.iter().map(|t| t.to_bits()).collect::<Vec<_>>();
        assert_eq!(t(a), t(b), "{what}: time");
        assert_eq!(
            bits32(&a.reference),
            bits32(&b.reference),
            "{what}: reference"
        );
        assert_eq!(bits32(&a.position), bits32(&b.position), "{what}: position");
        assert_eq!(bits32(&a.force), bits32(&b.force), "{what}: force");
        assert_eq!(a.phase, b.phase, "{what}: phase");
        assert_eq!(a.rep, b.rep, "{what}: rep");
    }

    #[test]
    fn version_1_chunks_still_decode() {
        // A version 1 chunk as databases before version 2 hold it: 2 samples, 1 DoF, 1 channel.
        let mut v1: Vec<u8> = vec![1, 2, 0, 0, 0, 1, 0, 1, 0];
        v1.extend(0.0f64.to_le_bytes());
        v1.extend(0.001f64.to_le_bytes());
        v1.extend([0x00, 0x00, 0xc0, 0x7f, 0x01, 0x00, 0xc0, 0x7f]); // ref: NaN, NaN (payload 1)
        v1.extend([0x00, 0x00, 0xc0, 0x3f, 0x00, 0x00, 0x80, 0xbe]); // pos: 1.5, -0.25
        v1.extend([0x00, 0x00, 0x40, 0x40, 0x00, 0x00, 0x00, 0x80]); // force: 3.0, -0.0
        v1.extend([1, 2]); // phase: ramp_in, steady
        v1.extend([0, 0, 0, 0, 1, 0, 0, 0]); // rep: 0, 1
        let c = decode(&v1).unwrap();
        assert_eq!(c.t_s, vec![0.0, 0.001]);
        assert_eq!(c.reference[0][0].to_bits(), 0x7fc0_0000);
        assert_eq!(c.reference[0][1].to_bits(), 0x7fc0_0001);
        assert_eq!(c.position, vec![vec![1.5, -0.25]]);
        assert_eq!(c.force[0][0], 3.0);
        assert_eq!(c.force[0][1].to_bits(), 0x8000_0000);
        assert_eq!(
            (phase_name(c.phase[0]), phase_name(c.phase[1])),
            ("ramp_in", "steady")
        );
        assert_eq!(c.rep, vec![0, 1]);
        // What the version 1 writer wrote is what it still writes.
        let samples: Vec<Sample> = (0..10).map(sample).collect();
        let bytes = encode_v1(&samples, &[2, 7], 1);
        assert_eq!(bytes[0], 1);
        assert_eq!(bytes.len(), V1_HEADER_BYTES + 10 * (8 + 2 * 8 + 4 + 5));
        assert_same_bits(
            &decode(&bytes).unwrap(),
            &decode(&encode(&samples, &[2, 7], 1)).unwrap(),
            "v1 = v2",
        );
    }

    #[test]
    fn version_2_truncated_or_corrupt_is_an_error_not_a_panic() {
        let samples: Vec<Sample> = (0..300).map(sample).collect();
        let bytes = encode(&samples, &[2, 7], 1);
        assert_eq!(bytes[0], 2);
        for cut in 0..bytes.len() {
            assert!(
                decode(&bytes[..cut]).is_err(),
                "cut at {cut} of {}",
                bytes.len()
            );
        }
        let mut x = 0x2545_f491_4f6c_dd1du64;
        for i in 0..2000 {
            let mut b = bytes.clone();
            for _ in 0..1 + i % 4 {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                let at = (x as usize) % b.len();
                b[at] ^= (x >> 32) as u8 | 1;
            }
            b[0] = 2;
            let _ = decode(&b); // any answer but a panic
        }
        assert_eq!(
            decode(&[2, 0x80, 0x80, 0x80, 0x80, 0x10, 0, 0]),
            Err(DecodeError::Corrupt("implausible chunk dimensions"))
        );
    }

    /// B/sample of a headless run stored as the pump stores it; checks every chunk against
    /// version 1 bit for bit.
    fn stored_bytes_per_sample(
        model: exoarm_control::device::DeviceModel,
        ty: exoarm_control::exercise::ExerciseType,
        mode: exoarm_control::exercise::Mode,
        params: &[(&str, exoarm_control::exercise::ParamValue)],
        patient: &str,
    ) -> (f64, f64) {
        use exoarm_control::device::DeviceDescription;
        use exoarm_control::exercise::{ParamList, plan_exercise};
        use exoarm_control::patient::PatientParams;
        let d = DeviceDescription::for_model(model);
        let plan = plan_exercise(&d, ty, mode, &ParamList(params)).unwrap();
        let hardware = exoarm_control::sim::simulated_patient_hardware(
            &d,
            PatientParams::preset(patient).unwrap(),
            3,
        );
        let mut samples = Vec::new();
        exoarm_control::simulation::run_exercise(d.clone(), hardware, plan, &mut |s| {
            samples.push(*s)
        })
        .unwrap();
        assert!(samples.len() > 5000, "{} samples", samples.len());
        let (dofs, n_forces) = (plan.recorded_dofs(), d.force_channels.len());
        let (mut v1, mut v2) = (0, 0);
        for chunk in samples.chunks(crate::telemetry::pump::CHUNK_SAMPLES) {
            let old = encode_v1(chunk, dofs, n_forces);
            let new = encode(chunk, dofs, n_forces);
            assert_same_bits(&decode(&old).unwrap(), &decode(&new).unwrap(), "simulated");
            (v1, v2) = (v1 + old.len(), v2 + new.len());
        }
        let n = samples.len() as f64;
        (v1 as f64 / n, v2 as f64 / n)
    }

    #[test]
    fn a_simulated_exercise_stores_under_20_bytes_a_sample() {
        use exoarm_control::device::DeviceModel::AssistOnArm;
        use exoarm_control::exercise::ParamValue::{Number as N, Text};
        use exoarm_control::exercise::{ExerciseType, Mode};
        let flexion = stored_bytes_per_sample(
            AssistOnArm,
            ExerciseType::ShoulderFlexionExtension,
            Mode::ActiveAssisted,
            &[
                ("center_rad", N(0.6)),
                ("amplitude_rad", N(0.4)),
                ("frequency_hz", N(0.2)),
                ("repetitions", N(3.0)),
            ],
            "mild_hemiparesis",
        );
        let circle = stored_bytes_per_sample(
            AssistOnArm,
            ExerciseType::GhMobilisation,
            Mode::Passive,
            &[
                ("pattern", Text("circle")),
                ("amplitude_m", N(0.02)),
                ("frequency_hz", N(0.5)),
                ("duration_s", N(12.0)),
            ],
            "healthy",
        );
        println!(
            "B/sample v1 → v2: shoulder flexion (active-assisted, mild hemiparesis) {:.1} → {:.2}, \
             GH circle (passive) {:.1} → {:.2}",
            flexion.0, flexion.1, circle.0, circle.1
        );
        // Measured 2026-12-20 (1000-sample chunks): 8.85 and 11.28 B/sample.
        assert!(
            flexion.1 < 11.0,
            "shoulder flexion: {:.2} B/sample",
            flexion.1
        );
        assert!(circle.1 < 14.0, "GH circle: {:.2} B/sample", circle.1);
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        /// How one column's values are made: structured (so that every transform is tried)
        /// with arbitrary bits mixed in.
        #[derive(Debug, Clone)]
        enum Gen {
            Bits,
            Special,
            Smooth { amplitude: f64, rate: f64 },
            Lattice { lsb: f64, noise: u32 },
            Steps { offset: f64, lsb: f64 },
            Constant(u64),
        }

        fn column_gen() -> impl Strategy<Value = Gen> {
            prop_oneof![
                Just(Gen::Bits),
                Just(Gen::Special),
                (1e-6f64..1e3, 1e-4f64..0.1)
                    .prop_map(|(amplitude, rate)| Gen::Smooth { amplitude, rate }),
                (
                    prop_oneof![
                        Just(0.1),
                        Just(0.00265),
                        Just(212.0 / 32768.0),
                        1e-9f64..10.0
                    ],
                    0u32..8
                )
                    .prop_map(|(lsb, noise)| Gen::Lattice { lsb, noise }),
                (-10.0f64..10.0, 1e-6f64..1e-2)
                    .prop_map(|(offset, lsb)| Gen::Steps { offset, lsb }),
                any::<u64>().prop_map(Gen::Constant),
            ]
        }

        const SPECIALS: [f64; 14] = [
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            1e-40, // an f32 denormal
            -1e-45,
            5e-324,   // an f64 denormal (f32 zero)
            f64::MAX, // beyond f32: infinity
            3.4028235e38,
            1e30,
            -7.5,
        ];

        struct Rng(u64);
        impl Rng {
            fn next(&mut self) -> u64 {
                self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
                let mut z = self.0;
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                z ^ (z >> 31)
            }
        }

        fn values(g: &Gen, n: usize, specials: u32, rng: &mut Rng) -> Vec<f64> {
            let mut k: i64 = (rng.next() % 2001) as i64 - 1000;
            let mut v: Vec<f64> = (0..n)
                .map(|i| match *g {
                    Gen::Bits => f64::from_bits(rng.next()),
                    Gen::Special => SPECIALS[(rng.next() % SPECIALS.len() as u64) as usize],
                    Gen::Smooth { amplitude, rate } => amplitude * (i as f64 * rate).sin(),
                    Gen::Lattice { lsb, noise } => {
                        k += (rng.next() % (2 * u64::from(noise) + 1)) as i64 - i64::from(noise);
                        (k as f64 / 1.0) * lsb
                    }
                    Gen::Steps { offset, lsb } => {
                        k += (rng.next() % 5) as i64 - 2;
                        offset + k as f64 * lsb
                    }
                    Gen::Constant(bits) => f64::from_bits(bits),
                })
                .collect();
            for _ in 0..specials {
                if n > 0 {
                    let at = (rng.next() % n as u64) as usize;
                    v[at] = SPECIALS[(rng.next() % SPECIALS.len() as u64) as usize];
                }
            }
            v
        }

        #[derive(Debug, Clone)]
        enum Clock {
            Even(f64),
            Live,
            Bits,
        }

        fn samples(
            n: usize,
            clock: &Clock,
            refs: &[Gen],
            poss: &[Gen],
            forces: &[Gen],
            specials: u32,
            seed: u64,
        ) -> (Vec<Sample>, Vec<usize>) {
            let mut rng = Rng(seed);
            let mut out: Vec<Sample> = (0..n).map(sample).collect();
            let mut t = 0.0;
            let start = 12.345_678_9f64;
            for (i, s) in out.iter_mut().enumerate() {
                s.exercise_t_s = match *clock {
                    Clock::Even(dt) => {
                        t += dt;
                        t
                    }
                    Clock::Live => {
                        let ns = 12_345_678_900 + i as u64 * 1_000_000 + rng.next() % 50_000;
                        std::time::Duration::from_nanos(ns).as_secs_f64() - start
                    }
                    Clock::Bits => f64::from_bits(rng.next()),
                };
                s.phase = PHASES[(rng.next() % 3 / 2 * (i as u64 % 8)) as usize];
                s.rep = (i / 300) as u32
                    + if rng.next().is_multiple_of(50) {
                        u32::MAX / 3
                    } else {
                        0
                    };
            }
            let dofs: Vec<usize> = (0..refs.len()).map(|d| (d * 5) % MAX_DOFS).collect();
            for (j, (&d, (r, p))) in dofs.iter().zip(refs.iter().zip(poss)).enumerate() {
                let rv = values(r, n, specials, &mut rng);
                let pv = values(p, n, specials, &mut rng);
                for (i, s) in out.iter_mut().enumerate() {
                    s.reference[d] = rv[i];
                    s.position[d] = pv[i] + j as f64;
                }
            }
            for (f, g) in forces.iter().enumerate() {
                let fv = values(g, n, specials, &mut rng);
                for (i, s) in out.iter_mut().enumerate() {
                    s.force[f] = fv[i];
                }
            }
            (out, dofs)
        }

        fn clock() -> impl Strategy<Value = Clock> {
            prop_oneof![
                prop_oneof![Just(0.001), Just(0.0), 1e-9f64..10.0].prop_map(Clock::Even),
                Just(Clock::Live),
                Just(Clock::Bits),
            ]
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(256))]

            #[test]
            fn version_2_decodes_to_version_1_bit_for_bit(
                n in prop_oneof![0usize..4, 0usize..1500],
                clock in clock(),
                dofs in 0usize..4,
                gens in proptest::collection::vec(column_gen(), 3 * 4),
                forces in proptest::collection::vec(column_gen(), 0..MAX_FORCES.min(5)),
                specials in prop_oneof![Just(0u32), 0u32..20],
                seed in any::<u64>(),
            ) {
                let (samples, dofs) = samples(
                    n, &clock, &gens[..dofs], &gens[4..4 + dofs], &forces, specials, seed,
                );
                let v1 = decode(&encode_v1(&samples, &dofs, forces.len())).unwrap();
                let bytes = encode(&samples, &dofs, forces.len());
                prop_assert_eq!(bytes[0], 2);
                let v2 = decode(&bytes).unwrap();
                assert_same_bits(&v1, &v2, "property");
            }
        }
    }
}
