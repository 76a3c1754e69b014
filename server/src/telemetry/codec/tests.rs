use super::*;
use approx::assert_relative_eq;
use exoarm_control::kinematics::rng::SplitMix64;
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
    let mut effort = [f64::NAN; MAX_DOFS];
    effort[2] = 12.345_678 * t.cos() - 0.25;
    effort[7] = 1.0; // no reference there: not stored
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
        effort,
        modelled_effort: {
            let mut d = [0.0; MAX_DOFS];
            d[2] = 0.5 * t.sin();
            d
        },
        limb_model_effort: {
            let mut d = [0.0; MAX_DOFS];
            d[2] = -2.25 + t;
            d
        },
        assistance: if i < 5 { 1.0 } else { 0.75 - t },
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
        // The effort to its resolution where the DoF has a reference; none where it has not.
        assert_relative_eq!(
            f64::from(chunk.effort[0][i]),
            s.effort[2],
            epsilon = EFFORT_LSB / 2.0 + 1e-6
        );
        assert!(chunk.effort[1][i].is_nan(), "no reference, no effort");
        assert_relative_eq!(
            f64::from(chunk.modelled_effort[0][i]),
            s.modelled_effort[2],
            epsilon = 1e-3
        );
        assert!(
            chunk.modelled_effort[1][i].is_nan(),
            "no effort, no modelled part"
        );
        assert_relative_eq!(
            f64::from(chunk.limb_model_effort[0][i]),
            s.limb_model_effort[2],
            epsilon = 1e-3
        );
        assert!(
            chunk.limb_model_effort[1][i].is_nan(),
            "no effort, no limb part"
        );
        assert_eq!(chunk.assistance[i], s.assistance as f32);
    }
    // Version 2 has neither.
    let old = decode(&encode_v2(&samples, &[2, 7], 1)).unwrap();
    assert_eq!(old.effort.len(), 2);
    assert!(old.effort.iter().flatten().all(|e| e.is_nan()));
    assert!(old.assistance.iter().all(|a| a.is_nan()) && old.assistance.len() == 10);
}

#[test]
fn effort_is_stored_to_the_nearest_millinewton() {
    for (e, stored) in [
        (1.23449, 1.234f32),
        (-1.2346, -1.235),
        (-0.0004, 0.0),
        (0.0005, 0.001),
        (-40.0, -40.0),
    ] {
        let q = v3::quantise_effort(e);
        assert_eq!(q, stored, "{e}");
        assert_eq!(q.to_bits(), stored.to_bits(), "{e}: no negative zero");
    }
    assert!(v3::quantise_effort(f64::NAN).is_nan());
    assert_eq!(v3::quantise_effort(f64::INFINITY), f32::INFINITY);
    assert_eq!(v3::quantise_effort(1e300), f32::INFINITY);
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

/// Every column version 1 has, bit for bit (`DecodedChunk`'s `==` fails on NaN).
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

/// The effort and support level of `samples` on `dofs` decoded bit for bit as stored.
fn assert_effort_stored(c: &DecodedChunk, samples: &[Sample], dofs: &[usize], what: &str) {
    assert_eq!(c.effort.len(), dofs.len(), "{what}: effort columns");
    for (col, &d) in c.effort.iter().zip(dofs) {
        let want: Vec<u32> = samples
            .iter()
            .map(|s| v3::quantise_effort(s.commanded_effort(d)).to_bits())
            .collect();
        let got: Vec<u32> = col.iter().map(|e| e.to_bits()).collect();
        assert_eq!(got, want, "{what}: effort of DoF {d}");
    }
    let want: Vec<u32> = samples
        .iter()
        .map(|s| (s.assistance as f32).to_bits())
        .collect();
    let got: Vec<u32> = c.assistance.iter().map(|a| a.to_bits()).collect();
    assert_eq!(got, want, "{what}: support level");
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
        &decode(&encode_v2(&samples, &[2, 7], 1)).unwrap(),
        "v1 = v2",
    );
    assert_same_bits(
        &decode(&bytes).unwrap(),
        &decode(&encode(&samples, &[2, 7], 1)).unwrap(),
        "v1 = v3",
    );
}

#[test]
fn version_2_truncated_or_corrupt_is_an_error_not_a_panic() {
    let samples: Vec<Sample> = (0..300).map(sample).collect();
    truncated_or_corrupt_is_an_error_not_a_panic(&encode_v2(&samples, &[2, 7], 1), 2);
}

#[test]
fn version_3_truncated_or_corrupt_is_an_error_not_a_panic() {
    let samples: Vec<Sample> = (0..300).map(sample).collect();
    truncated_or_corrupt_is_an_error_not_a_panic(&encode(&samples, &[2, 7], 1), 3);
}

fn truncated_or_corrupt_is_an_error_not_a_panic(bytes: &[u8], version: u8) {
    assert_eq!(bytes[0], version);
    for cut in 0..bytes.len() {
        assert!(
            decode(&bytes[..cut]).is_err(),
            "cut at {cut} of {}",
            bytes.len()
        );
    }
    let mut x = 0x2545_f491_4f6c_dd1du64;
    for i in 0..2000 {
        let mut b = bytes.to_vec();
        for _ in 0..1 + i % 4 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let at = (x as usize) % b.len();
            b[at] ^= (x >> 32) as u8 | 1;
        }
        b[0] = version;
        let _ = decode(&b); // any answer but a panic
    }
    assert_eq!(
        decode(&[version, 0x80, 0x80, 0x80, 0x80, 0x10, 0, 0]),
        Err(DecodeError::Corrupt("implausible chunk dimensions"))
    );
}

/// B/sample of a headless run stored as the pump stores it, in versions 1, 2 and 3; checks
/// every chunk against version 1 bit for bit, and version 3's effort and support level.
fn stored_bytes_per_sample(
    model: exoarm_control::device::DeviceModel,
    ty: exoarm_control::exercise::ExerciseType,
    mode: exoarm_control::exercise::Mode,
    params: &[(&str, exoarm_control::exercise::ParamValue)],
    patient: &str,
) -> [f64; 3] {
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
    exoarm_control::simulation::run_exercise(d.clone(), hardware, plan, &mut |s| samples.push(*s))
        .unwrap();
    assert!(samples.len() > 5000, "{} samples", samples.len());
    let (dofs, n_forces) = (plan.recorded_dofs(), d.force_channels.len());
    let mut bytes = [0usize; 3];
    for chunk in samples.chunks(crate::telemetry::pump::CHUNK_SAMPLES) {
        let v1 = encode_v1(chunk, dofs, n_forces);
        let v1_decoded = decode(&v1).unwrap();
        let v2 = encode_v2(chunk, dofs, n_forces);
        assert_same_bits(&v1_decoded, &decode(&v2).unwrap(), "simulated v2");
        let v3 = encode(chunk, dofs, n_forces);
        let v3_decoded = decode(&v3).unwrap();
        assert_same_bits(&v1_decoded, &v3_decoded, "simulated v3");
        assert_effort_stored(&v3_decoded, chunk, dofs, "simulated v3");
        for (total, b) in bytes.iter_mut().zip([&v1, &v2, &v3]) {
            *total += b.len();
        }
    }
    let n = samples.len() as f64;
    bytes.map(|b| b as f64 / n)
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
        "B/sample v1 → v2 → v3: shoulder flexion (active-assisted, mild hemiparesis) {:.1} → \
         {:.2} → {:.2}, GH circle (passive) {:.1} → {:.2} → {:.2}",
        flexion[0], flexion[1], flexion[2], circle[0], circle[1], circle[2]
    );
    // Measured 2026-12-20 (1000-sample chunks): 8.85 and 11.28 B/sample in version 2.
    assert!(
        flexion[1] < 11.0,
        "shoulder flexion: {:.2} B/sample",
        flexion[1]
    );
    assert!(circle[1] < 14.0, "GH circle: {:.2} B/sample", circle[1]);
    // Version 3 adds the effort of each driven DoF and the support level. Measured
    // (1000-sample chunks): 10.35 and 14.63 B/sample.
    assert!(
        flexion[2] < 12.0,
        "shoulder flexion v3: {:.2} B/sample",
        flexion[2]
    );
    assert!(circle[2] < 16.5, "GH circle v3: {:.2} B/sample", circle[2]);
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
            (-10.0f64..10.0, 1e-6f64..1e-2).prop_map(|(offset, lsb)| Gen::Steps { offset, lsb }),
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

    fn values(g: &Gen, n: usize, specials: u32, rng: &mut SplitMix64) -> Vec<f64> {
        let mut k: i64 = (rng.next_u64() % 2001) as i64 - 1000;
        let mut v: Vec<f64> = (0..n)
            .map(|i| match *g {
                Gen::Bits => f64::from_bits(rng.next_u64()),
                Gen::Special => SPECIALS[(rng.next_u64() % SPECIALS.len() as u64) as usize],
                Gen::Smooth { amplitude, rate } => amplitude * (i as f64 * rate).sin(),
                Gen::Lattice { lsb, noise } => {
                    k += (rng.next_u64() % (2 * u64::from(noise) + 1)) as i64 - i64::from(noise);
                    (k as f64 / 1.0) * lsb
                }
                Gen::Steps { offset, lsb } => {
                    k += (rng.next_u64() % 5) as i64 - 2;
                    offset + k as f64 * lsb
                }
                Gen::Constant(bits) => f64::from_bits(bits),
            })
            .collect();
        for _ in 0..specials {
            if n > 0 {
                let at = (rng.next_u64() % n as u64) as usize;
                v[at] = SPECIALS[(rng.next_u64() % SPECIALS.len() as u64) as usize];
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
        let mut rng = SplitMix64::new(seed);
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
                    let ns = 12_345_678_900 + i as u64 * 1_000_000 + rng.next_u64() % 50_000;
                    std::time::Duration::from_nanos(ns).as_secs_f64() - start
                }
                Clock::Bits => f64::from_bits(rng.next_u64()),
            };
            s.phase = PHASES[(rng.next_u64() % 3 / 2 * (i as u64 % 8)) as usize];
            s.rep = (i / 300) as u32
                + if rng.next_u64().is_multiple_of(50) {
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

    /// Sets the effort of `dofs` (one generator each) and the support level of `samples`.
    fn with_effort(
        samples: &mut [Sample],
        dofs: &[usize],
        efforts: &[Gen],
        support: &Gen,
        specials: u32,
        seed: u64,
    ) {
        let mut rng = SplitMix64::new(seed ^ 0x5eed);
        let n = samples.len();
        for (&d, g) in dofs.iter().zip(efforts) {
            let ev = values(g, n, specials, &mut rng);
            for (s, e) in samples.iter_mut().zip(ev) {
                s.effort[d] = e;
            }
        }
        let av = values(support, n, specials, &mut rng);
        for (s, a) in samples.iter_mut().zip(av) {
            s.assistance = a;
        }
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
            let bytes = encode_v2(&samples, &dofs, forces.len());
            prop_assert_eq!(bytes[0], 2);
            let v2 = decode(&bytes).unwrap();
            assert_same_bits(&v1, &v2, "property");
        }

        /// Version 3 keeps version 1's columns bit for bit, and the effort (quantised) and
        /// the support level as stored.
        #[test]
        fn version_3_round_trips_effort_and_support(
            n in prop_oneof![0usize..4, 0usize..1500],
            clock in clock(),
            dofs in 0usize..4,
            gens in proptest::collection::vec(column_gen(), 3 * 4 + 1),
            forces in proptest::collection::vec(column_gen(), 0..MAX_FORCES.min(4)),
            specials in prop_oneof![Just(0u32), 0u32..20],
            seed in any::<u64>(),
        ) {
            let (mut samples, dofs) = samples(
                n, &clock, &gens[..dofs], &gens[4..4 + dofs], &forces, specials, seed,
            );
            with_effort(&mut samples, &dofs, &gens[8..8 + dofs.len()], &gens[12], specials, seed);
            let v1 = decode(&encode_v1(&samples, &dofs, forces.len())).unwrap();
            let bytes = encode(&samples, &dofs, forces.len());
            prop_assert_eq!(bytes[0], 3);
            let v3 = decode(&bytes).unwrap();
            assert_same_bits(&v1, &v3, "property v3");
            assert_effort_stored(&v3, &samples, &dofs, "property v3");
        }
    }
}
