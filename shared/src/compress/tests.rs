use super::*;
use crate::rng::{self, Purpose, Rng};
use proptest::prelude::*;

fn spec(codec: CodecId, value: u64) -> CompressorSpec {
    CompressorSpec::new(codec, value)
}

fn all_specs(d: usize) -> Vec<CompressorSpec> {
    let k = (d as u64).div_ceil(3);
    vec![
        CompressorSpec::identity(),
        spec(CodecId::TopK, k),
        spec(CodecId::RandK, k),
        spec(CodecId::BBit, 1),
        spec(CodecId::BBit, 2),
        spec(CodecId::BBit, 8),
        spec(CodecId::BBit, 16),
        spec(CodecId::Qsgd, 4),
        spec(CodecId::Sign, 0),
    ]
}

fn gaussian(d: usize, seed: u64) -> Vec<f64> {
    use rand_distr::{Distribution, StandardNormal};
    let mut r = rng::stream(seed, 0, Purpose::Data);
    (0..d).map(|_| StandardNormal.sample(&mut r)).collect()
}

fn compress(c: &mut dyn Compressor, x: &[f64], r: &mut Rng) -> Vec<f64> {
    let mut buf = vec![0u8; c.payload_len()];
    c.encode(x, r, &mut buf).unwrap();
    let mut y = vec![0.0; x.len()];
    c.decode(&buf, &mut y).unwrap();
    y
}

fn naive_top_k(x: &[f64], k: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[b].abs().total_cmp(&x[a].abs()).then(a.cmp(&b)));
    let mut top = idx[..k].to_vec();
    top.sort_unstable();
    top
}

#[test]
fn top_k_keeps_the_k_largest_with_ties_to_lower_index() {
    let x = [0.5, -3.0, 3.0, 1.0, -3.0, 0.0];
    let mut c = TopK::new(6, 2, WireFloat::F64);
    let y = compress(&mut c, &x, &mut rng::stream(0, 0, Purpose::Compressor));
    assert_eq!(y, vec![0.0, -3.0, 3.0, 0.0, 0.0, 0.0]);
}

#[test]
fn top_k_radix_path_matches_naive_selection() {
    // d above the small-input threshold, with many exact ties
    for (d, k, seed) in [(10_000, 100, 1), (20_000, 1, 2), (5_000, 4_999, 3)] {
        let mut x = gaussian(d, seed);
        for i in (0..d).step_by(7) {
            x[i] = 1.25 * if i % 2 == 0 { 1.0 } else { -1.0 };
        }
        let mut c = TopK::new(d, k, WireFloat::F64);
        let y = compress(&mut c, &x, &mut rng::stream(0, 0, Purpose::Compressor));
        let want = naive_top_k(&x, k);
        let got: Vec<usize> = (0..d).filter(|&i| y[i] != 0.0).collect();
        assert_eq!(got, want, "d={d} k={k}");
    }
}

#[test]
fn b_bit_is_unbiased_up_to_xi() {
    // E[C2(x)] = x / ξ: check every coordinate within 5 standard errors
    let d = 10;
    let x = gaussian(d, 11);
    let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
    for b in [1u32, 2, 4] {
        let mut c = Quantizer::paper_b_bit(d, b, WireFloat::F64);
        let mut r = rng::stream(5, 0, Purpose::Compressor);
        let trials = 40_000;
        let mut mean = vec![0.0; d];
        for _ in 0..trials {
            let y = compress(&mut c, &x, &mut r);
            for (m, v) in mean.iter_mut().zip(&y) {
                *m += v / trials as f64;
            }
        }
        let step = norm / c.xi() / (1u64 << (b - 1)) as f64;
        // one level step is the largest possible spread of a coordinate
        let se = step / (trials as f64).sqrt();
        for s in 0..d {
            let want = x[s] / c.xi();
            assert!(
                (mean[s] - want).abs() < 5.0 * se,
                "b={b} s={s}: {} vs {}",
                mean[s],
                want
            );
        }
    }
}

#[test]
fn every_compressor_meets_its_declared_contraction() {
    // E‖C(x)/r − x‖² ≤ (1 − φ)‖x‖², Monte Carlo with a 3% margin for sampling error
    for d in [1usize, 2, 10, 100] {
        for sp in all_specs(d) {
            let mut c = sp.build(d, WireFloat::F64).unwrap();
            let Contraction { r, phi } = c.contraction();
            assert!(r > 0.0 && phi > 0.0 && phi <= 1.0, "{sp:?}");
            let mut rr = rng::stream(9, 0, Purpose::Compressor);
            for seed in 0..3 {
                let x = gaussian(d, 100 + seed);
                let nx: f64 = x.iter().map(|v| v * v).sum();
                let trials = 2_000;
                let mut err = 0.0;
                for _ in 0..trials {
                    let y = compress(c.as_mut(), &x, &mut rr);
                    err += y
                        .iter()
                        .zip(&x)
                        .map(|(a, b)| (a / r - b).powi(2))
                        .sum::<f64>();
                }
                err /= trials as f64;
                assert!(
                    err <= (1.0 - phi) * nx * 1.03 + 1e-12,
                    "{} d={d}: {err} > {}",
                    sp.label(),
                    (1.0 - phi) * nx
                );
            }
        }
    }
}

#[test]
fn compressing_zero_gives_zero() {
    for sp in all_specs(8) {
        let mut c = sp.build(8, WireFloat::F32).unwrap();
        let y = compress(
            c.as_mut(),
            &[0.0; 8],
            &mut rng::stream(1, 1, Purpose::Compressor),
        );
        assert!(y.iter().all(|&v| v == 0.0), "{}", sp.label());
    }
}

#[test]
fn payload_sizes_and_nominal_bits() {
    let d = 10;
    let w = WireFloat::F32;
    let top2 = spec(CodecId::TopK, 2).build(d, w).unwrap();
    assert_eq!(top2.nominal_bits(), 2 * (32 + 4));
    assert_eq!(top2.payload_len(), 2 * 4 + 1);
    let b2 = spec(CodecId::BBit, 2).build(d, w).unwrap();
    assert_eq!(b2.nominal_bits(), 32 + 2 * 10);
    assert_eq!(b2.payload_len(), 4 + 4); // 10 codes of 3 bits
    let id = CompressorSpec::identity().build(d, WireFloat::F64).unwrap();
    assert_eq!(id.payload_len(), 80);
    assert_eq!(id.nominal_bits(), 320);
}

#[test]
fn spec_validation_names_the_key() {
    let e = spec(CodecId::TopK, 0).validate(10).unwrap_err();
    assert!(e.starts_with("k:"), "{e}");
    let e = spec(CodecId::TopK, 11).validate(10).unwrap_err();
    assert!(e.starts_with("k:"), "{e}");
    let e = spec(CodecId::BBit, 0).validate(10).unwrap_err();
    assert!(e.starts_with("bits:"), "{e}");
    let e = spec(CodecId::BBit, 17).validate(10).unwrap_err();
    assert!(e.starts_with("bits:"), "{e}");
}

#[test]
fn truncated_and_corrupted_payloads_are_rejected() {
    let d = 10;
    let x = gaussian(d, 3);
    for sp in all_specs(d) {
        let mut c = sp.build(d, WireFloat::F32).unwrap();
        let mut buf = vec![0u8; c.payload_len()];
        c.encode(&x, &mut rng::stream(1, 0, Purpose::Compressor), &mut buf)
            .unwrap();
        let mut out = vec![0.0; d];
        for cut in 0..buf.len() {
            assert!(matches!(
                c.decode(&buf[..cut], &mut out),
                Err(DecodeError::Length { .. })
            ));
        }
        let mut long = buf.clone();
        long.push(0);
        assert!(matches!(
            c.decode(&long, &mut out),
            Err(DecodeError::Length { .. })
        ));
        // a NaN where the first float is
        {
            let mut bad = buf.clone();
            bad[..4].copy_from_slice(&f32::NAN.to_le_bytes());
            assert!(
                c.decode(&bad, &mut out).is_err(),
                "{}: NaN accepted",
                sp.label()
            );
        }
        // all bits set in the code/index section
        if let Some(v) = sp.value() {
            let mut bad = buf.clone();
            let start = match sp.codec() {
                CodecId::TopK | CodecId::RandK => v as usize * 4,
                _ => 4,
            };
            bad[start..].fill(0xFF);
            assert!(
                c.decode(&bad, &mut out).is_err(),
                "{}: bad codes accepted",
                sp.label()
            );
        }
    }
}

/// Transports encode straight into loaned, uninitialised shared memory:
/// sound only if every encoder writes every byte of its payload. Encoding
/// into a buffer of 0x00 and one of 0xFF must give the same bytes, for
/// every compressor, both wire floats, and dimensions that leave partial
/// bytes of packed codes and indices (and Top-k above its small-d path).
#[test]
fn every_encoder_writes_every_byte_it_publishes() {
    for d in [1usize, 3, 10, 33, 4097, 5000] {
        let x = gaussian(d, d as u64);
        let mut specs = all_specs(d);
        specs.push(spec(CodecId::TopK, (d as u64 / 100).max(1)));
        specs.push(spec(CodecId::BBit, 3));
        specs.push(spec(CodecId::Qsgd, 7));
        for sp in specs {
            for wire in [WireFloat::F32, WireFloat::F64] {
                let mut bytes = [0x00u8, 0xFF].map(|fill| {
                    // a fresh compressor and the same random stream for
                    // both: identical choices (rand-k keeps its permutation)
                    let mut c = sp.build(d, wire).unwrap();
                    let mut buf = vec![fill; c.payload_len()];
                    let mut r = rng::stream(9, 0, Purpose::Compressor);
                    c.encode(&x, &mut r, &mut buf).unwrap();
                    buf
                });
                let high = bytes[1].split_off(0);
                assert_eq!(bytes[0], high, "{} d = {d} {wire:?}", sp.label());
            }
        }
    }
}

#[test]
fn sparse_decoder_rejects_bad_indices() {
    let c = TopK::new(10, 2, WireFloat::F32);
    let mut out = vec![0.0; 10];
    let mut bytes = vec![0u8; c.payload_len()];
    bytes[..4].copy_from_slice(&1.0f32.to_le_bytes());
    bytes[4..8].copy_from_slice(&2.0f32.to_le_bytes());
    // indices 3 then 3: not increasing
    bytes[8] = 3 | (3 << 4);
    assert_eq!(
        c.decode(&bytes, &mut out),
        Err(DecodeError::IndicesNotIncreasing { position: 1 })
    );
    // indices 3 then 12: out of range
    bytes[8] = 3 | (12 << 4);
    assert!(matches!(
        c.decode(&bytes, &mut out),
        Err(DecodeError::IndexOutOfRange { index: 12, .. })
    ));
    bytes[8] = 3 | (7 << 4);
    c.decode(&bytes, &mut out).unwrap();
    assert_eq!(out[3], 1.0);
    assert_eq!(out[7], 2.0);
}

#[test]
fn quantizer_rejects_padding_and_negative_norm() {
    let c = Quantizer::paper_b_bit(10, 2, WireFloat::F32);
    let mut out = vec![0.0; 10];
    let mut bytes = vec![0u8; c.payload_len()];
    bytes[..4].copy_from_slice(&1.0f32.to_le_bytes());
    // all codes = L = 2 (level 0): bit pattern 010 repeated
    {
        let mut w = bits::BitWriter::new(&mut bytes[4..]);
        for _ in 0..10 {
            w.put(2, 3);
        }
        w.finish();
    }
    c.decode(&bytes, &mut out).unwrap();
    let last = bytes.len() - 1;
    bytes[last] |= 0x80;
    assert_eq!(c.decode(&bytes, &mut out), Err(DecodeError::NonZeroPadding));
    bytes[last] &= 0x7F;
    bytes[..4].copy_from_slice(&(-1.0f32).to_le_bytes());
    assert!(matches!(
        c.decode(&bytes, &mut out),
        Err(DecodeError::NegativeScale(_))
    ));
}

#[test]
fn qsgd_rejects_a_norm_whose_top_level_overflows() {
    // Regression (found reviewing the fuzz target decode_qsgd): with f64 on
    // the wire, ‖x‖ = f64::MAX and s = 3 levels, 3 · (MAX / 3) rounds to
    // infinity, and code 0 (level −3) decoded to −inf.
    let c = Quantizer::qsgd(1, 3, WireFloat::F64);
    let mut bytes = f64::MAX.to_le_bytes().to_vec();
    bytes.push(0); // one 3-bit code: 0 = level -3
    let mut out = vec![0.0; 1];
    assert_eq!(
        c.decode(&bytes, &mut out),
        Err(DecodeError::NonFinite { position: 0 })
    );
    // a norm whose levels stay finite still decodes
    bytes[..8].copy_from_slice(&(f64::MAX / 2.0).to_le_bytes());
    c.decode(&bytes, &mut out).unwrap();
    assert!(out[0].is_finite() && out[0] < 0.0);
    // every level count near the top of the range: never a non-finite Ok
    for s in [1u32, 2, 3, 5, 7, 255, 65535] {
        for b in [1u32, 2, 8, 16] {
            for c in [
                Quantizer::qsgd(3, s, WireFloat::F64),
                Quantizer::paper_b_bit(3, b, WireFloat::F64),
            ] {
                let mut bytes = vec![0u8; c.payload_len()];
                bytes[..8].copy_from_slice(&f64::MAX.to_le_bytes());
                let mut out = vec![0.0; 3];
                if c.decode(&bytes, &mut out).is_ok() {
                    assert!(out.iter().all(|v| v.is_finite()), "s={s} b={b}: {out:?}");
                }
            }
        }
    }
}

fn arb_vec() -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(
        prop_oneof![
            4 => -1e6f64..1e6,
            1 => Just(0.0),
            1 => -1e-30f64..1e-30,
        ],
        1..300,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn codecs_round_trip(x in arb_vec(), kfrac in 0.0f64..1.0, b in 1u64..=16, s in 1u64..100, seed in any::<u64>(), f64wire in any::<bool>()) {
        let d = x.len();
        let wire = if f64wire { WireFloat::F64 } else { WireFloat::F32 };
        let round = |v: f64| if f64wire { v } else { v as f32 as f64 };
        let k = ((kfrac * d as f64) as u64).clamp(1, d as u64);
        let mut r = rng::stream(seed, 0, Purpose::Compressor);
        let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();

        let y = compress(spec(CodecId::Identity, 0).build(d, wire).unwrap().as_mut(), &x, &mut r);
        prop_assert!(y.iter().zip(&x).all(|(a, b)| *a == round(*b)));

        let y = compress(spec(CodecId::TopK, k).build(d, wire).unwrap().as_mut(), &x, &mut r);
        let top = naive_top_k(&x, k as usize);
        for i in 0..d {
            let want = if top.binary_search(&i).is_ok() { round(x[i]) } else { 0.0 };
            prop_assert_eq!(y[i], want);
        }

        let y = compress(spec(CodecId::RandK, k).build(d, wire).unwrap().as_mut(), &x, &mut r);
        prop_assert!(y.iter().zip(&x).all(|(a, b)| *a == 0.0 || *a == round(*b)));

        for (c, l, xi) in [
            (Quantizer::paper_b_bit(d, b as u32, wire), 1u64 << (b - 1), Quantizer::paper_b_bit(d, b as u32, wire).xi()),
            (Quantizer::qsgd(d, s as u32, wire), s, 1.0),
        ] {
            let mut c = c;
            let y = compress(&mut c, &x, &mut r);
            let nw = round(norm);
            for i in 0..d {
                if norm == 0.0 { prop_assert_eq!(y[i], 0.0); continue; }
                let level = y[i].abs() * xi * l as f64 / nw;
                let a = l as f64 * x[i].abs() / norm;
                prop_assert!((level - level.round()).abs() < 1e-6, "level {} not integral", level);
                prop_assert!(level.round() >= a.floor() - 1e-9 && level.round() <= a.floor() + 1.0 + 1e-9);
                prop_assert!(y[i] == 0.0 || y[i].signum() == x[i].signum());
            }
        }

        let y = compress(spec(CodecId::Sign, 0).build(d, wire).unwrap().as_mut(), &x, &mut r);
        let scale = round(x.iter().map(|v| v.abs()).sum::<f64>() / d as f64);
        prop_assert!(y.iter().all(|v| v.abs() == scale));
    }

    #[test]
    fn arbitrary_bytes_never_panic_and_never_yield_non_finite(d in 1usize..40, bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        for sp in all_specs(d) {
            for wire in [WireFloat::F32, WireFloat::F64] {
                let c = sp.build(d, wire).unwrap();
                let mut out = vec![0.0; d];
                let n = c.payload_len();
                // both the raw bytes and the bytes cut to the right length
                for input in [&bytes[..], &bytes[..n.min(bytes.len())]] {
                    if c.decode(input, &mut out).is_ok() {
                        prop_assert!(out.iter().all(|v| v.is_finite()));
                    }
                }
            }
        }
    }
}
