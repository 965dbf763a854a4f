//! The fused loops against the quantizer as it was first written (code
//! array, then packing), kept here as the oracle: same bytes, same
//! dithering draws, same decoded values and errors, on every CPU copy.

use super::kernel::{self, Isa};
use super::*;
use crate::compress::bits::{BitReader, BitWriter};
use crate::rng::{self, Purpose, Rng};
use proptest::prelude::*;
use rand::Rng as _;

/// The first implementation, one straightforward pass per step, with its
/// packing as it was.
mod oracle {
    use super::*;

    /// Packs codes of `width <= 16` bits: 8 codes fill exactly `width` bytes.
    /// Same layout as [`BitWriter`].
    fn pack(codes: &[u32], width: u32, out: &mut [u8]) {
        let w = width as usize;
        if w <= 8 {
            return pack_narrow(codes, w, out);
        }
        let groups = codes.chunks_exact(8);
        let tail = groups.remainder();
        for (g, o) in groups.zip(out.chunks_exact_mut(w)) {
            let mut v: u128 = 0;
            for (j, &c) in g.iter().enumerate() {
                v |= (c as u128) << (j * w);
            }
            o.copy_from_slice(&v.to_le_bytes()[..w]);
        }
        if !tail.is_empty() {
            let mut v: u128 = 0;
            for (j, &c) in tail.iter().enumerate() {
                v |= (c as u128) << (j * w);
            }
            let start = (codes.len() / 8) * w;
            let n = out.len() - start;
            out[start..].copy_from_slice(&v.to_le_bytes()[..n]);
        }
    }

    /// [`pack`] for `width <= 8`: a group fits a `u64`. Each group is stored
    /// as a whole 8-byte word while there is room; its zero high bytes are
    /// overwritten by the next group.
    fn pack_narrow(codes: &[u32], w: usize, out: &mut [u8]) {
        let groups = codes.chunks_exact(8);
        let tail = groups.remainder();
        let fast = out.len().saturating_sub(8) / w;
        for (n, g) in groups.enumerate() {
            let mut v: u64 = 0;
            for (j, &c) in g.iter().enumerate() {
                v |= (c as u64) << (j * w);
            }
            let at = n * w;
            if n < fast {
                out[at..at + 8].copy_from_slice(&v.to_le_bytes());
            } else {
                out[at..at + w].copy_from_slice(&v.to_le_bytes()[..w]);
            }
        }
        if !tail.is_empty() {
            let mut v: u64 = 0;
            for (j, &c) in tail.iter().enumerate() {
                v |= (c as u64) << (j * w);
            }
            let start = (codes.len() / 8) * w;
            let n = out.len() - start;
            out[start..].copy_from_slice(&v.to_le_bytes()[..n]);
        }
    }

    /// Unpacks [`pack`]; false if a padding bit is set.
    fn unpack(bytes: &[u8], width: u32, codes: &mut [u32]) -> bool {
        let w = width as usize;
        let mask = (1u128 << w) - 1;
        let full = codes.len() / 8;
        for (g, b) in codes.chunks_exact_mut(8).zip(bytes.chunks_exact(w)) {
            let mut raw = [0u8; 16];
            raw[..w].copy_from_slice(b);
            let v = u128::from_le_bytes(raw);
            for (j, c) in g.iter_mut().enumerate() {
                *c = ((v >> (j * w)) & mask) as u32;
            }
        }
        let rem = codes.len() - full * 8;
        if rem > 0 {
            let mut raw = [0u8; 16];
            let tail = &bytes[full * w..];
            raw[..tail.len()].copy_from_slice(tail);
            let v = u128::from_le_bytes(raw);
            for (j, c) in codes[full * 8..].iter_mut().enumerate() {
                *c = ((v >> (j * w)) & mask) as u32;
            }
            if v >> (rem * w) != 0 {
                return false;
            }
        }
        true
    }

    fn dither(key: u32, i: usize) -> f64 {
        let mut h = (i as u32).wrapping_mul(0x9E37_79B9) ^ key;
        h ^= h >> 16;
        h = h.wrapping_mul(0x85EB_CA6B);
        h ^= h >> 13;
        h = h.wrapping_mul(0xC2B2_AE35);
        h ^= h >> 16;
        ((h >> 1) as i32) as f64 * (1.0 / 2_147_483_648.0)
    }

    fn norm(x: &[f64]) -> f64 {
        let mut acc = [0.0f64; 16];
        let chunks = x.chunks_exact(16);
        let tail = chunks.remainder();
        for c in chunks {
            for l in 0..16 {
                acc[l] += c[l] * c[l];
            }
        }
        let mut half = [0.0f64; 8];
        for l in 0..8 {
            half[l] = acc[l] + acc[l + 8];
        }
        let mut s = ((half[0] + half[4]) + (half[2] + half[6]))
            + ((half[1] + half[5]) + (half[3] + half[7]));
        for v in tail {
            s += v * v;
        }
        s.sqrt()
    }

    pub(super) fn encode(
        q: &Quantizer,
        x: &[f64],
        rng: &mut Rng,
        out: &mut [u8],
    ) -> Result<(), EncodeError> {
        let norm = norm(x);
        if !norm.is_finite() {
            let coordinate = x.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(EncodeError::NonFinite { coordinate });
        }
        let (head, packed) = out.split_at_mut(q.wire.width());
        if !q.wire.write(norm, head) {
            return Err(EncodeError::NonFinite { coordinate: 0 });
        }
        let l = q.levels;
        let seed = rng.next_u64();
        let key = (seed ^ (seed >> 32)) as u32;
        let codes: Vec<u32> = if norm == 0.0 {
            vec![l; x.len()]
        } else {
            let scale = l as f64 / norm;
            x.iter()
                .enumerate()
                .map(|(i, &v)| {
                    let a = v.abs() * scale + dither(key, i);
                    let level = (a.floor() as i32).min(l as i32);
                    (if v < 0.0 {
                        l as i32 - level
                    } else {
                        l as i32 + level
                    }) as u32
                })
                .collect()
        };
        if q.width <= 16 {
            pack(&codes, q.width, packed);
        } else {
            let mut bw = BitWriter::new(packed);
            for &c in &codes {
                bw.put(c, q.width);
            }
            bw.finish();
        }
        Ok(())
    }

    pub(super) fn decode(q: &Quantizer, bytes: &[u8], out: &mut [f64]) -> Result<(), DecodeError> {
        let (head, packed) = bytes.split_at(q.wire.width());
        let norm = q.wire.read(head);
        if !norm.is_finite() {
            return Err(DecodeError::NonFinite { position: 0 });
        }
        if norm < 0.0 {
            return Err(DecodeError::NegativeScale(norm));
        }
        let l = q.levels;
        let max = 2 * l;
        let step = norm / q.xi / l as f64;
        if !(l as f64 * step).is_finite() {
            return Err(DecodeError::NonFinite { position: 0 });
        }
        let mut codes = vec![0u32; out.len()];
        let padding_ok = if q.width <= 16 {
            unpack(packed, q.width, &mut codes)
        } else {
            let mut br = BitReader::new(packed);
            for c in codes.iter_mut() {
                *c = br.get(q.width);
            }
            br.rest_is_zero()
        };
        let result = if !padding_ok {
            Err(DecodeError::NonZeroPadding)
        } else if let Some(position) = codes.iter().position(|&c| c > max) {
            Err(DecodeError::CodeOutOfRange {
                code: codes[position],
                position,
                max,
            })
        } else {
            for (o, &c) in out.iter_mut().zip(&codes) {
                *o = (c as i32 - l as i32) as f64 * step;
            }
            Ok(())
        };
        if result.is_err() {
            out.fill(0.0);
        }
        result
    }
}

/// Every configuration worth comparing: C2 at every b, QSGD at level
/// counts around powers of two.
fn quantizers(d: usize, wire: WireFloat) -> Vec<Quantizer> {
    let mut v: Vec<Quantizer> = (1..=16)
        .map(|b| Quantizer::paper_b_bit(d, b, wire))
        .collect();
    for s in [1, 2, 3, 4, 7, 8, 100, 127, 128, 255, 256, 4095, 65535] {
        v.push(Quantizer::qsgd(d, s, wire));
    }
    v
}

/// Inputs that reach the corners of the code: Gaussian, exact multiples
/// of a level (so `|x| L/‖x‖ + u` lands near integers), signed zeros,
/// values whose squares underflow, huge values, one non-zero, all zero,
/// a NaN and an infinity (rejected, naming the coordinate).
fn inputs(d: usize, seed: u64) -> Vec<Vec<f64>> {
    use rand_distr::{Distribution, StandardNormal};
    let mut r = rng::stream(seed, 0, Purpose::Data);
    let gauss: Vec<f64> = (0..d).map(|_| StandardNormal.sample(&mut r)).collect();
    let integers: Vec<f64> = (0..d).map(|i| ((i * 7) % 5) as f64 - 2.0).collect();
    let zeros: Vec<f64> = (0..d)
        .map(|i| match i % 4 {
            0 => 0.0,
            1 => -0.0,
            2 => gauss[i],
            _ => -gauss[i].abs(),
        })
        .collect();
    let tiny: Vec<f64> = gauss.iter().map(|v| v * 1e-160).collect();
    let huge: Vec<f64> = gauss.iter().map(|v| v * 1e150).collect();
    let mut single = vec![0.0; d];
    single[d / 2] = -3.5;
    let mut nan = gauss.clone();
    nan[d - 1] = f64::NAN;
    let mut inf = gauss.clone();
    inf[d / 3] = f64::NEG_INFINITY;
    vec![
        gauss,
        integers,
        zeros,
        tiny,
        huge,
        single,
        vec![0.0; d],
        nan,
        inf,
    ]
}

/// Dimensions around the block and group boundaries.
const DIMS: [usize; 12] = [1, 2, 7, 8, 9, 63, 511, 512, 513, 1024, 1031, 4099];

fn with_isa(mut q: Quantizer, isa: Isa) -> Quantizer {
    q.isa = isa;
    q
}

#[test]
fn encode_matches_the_first_implementation_byte_for_byte() {
    for isa in Isa::available() {
        for d in DIMS {
            for wire in [WireFloat::F32, WireFloat::F64] {
                for (n, x) in inputs(d, d as u64).iter().enumerate() {
                    for q in quantizers(d, wire) {
                        let mut q = with_isa(q, isa);
                        let mut ours = rng::stream(n as u64, d as u64, Purpose::Compressor);
                        let mut theirs = ours.clone();
                        let (mut a, mut b) =
                            (vec![0u8; q.payload_len()], vec![0u8; q.payload_len()]);
                        // several messages from one stream: the draws stay in step
                        for message in 0..3 {
                            a.fill(0xA5); // every byte must be written
                            let ra = q.encode(x, &mut ours, &mut a);
                            let rb = oracle::encode(&q, x, &mut theirs, &mut b);
                            assert_eq!(ra, rb, "{isa:?} d={d} {wire:?} input {n}");
                            if ra.is_err() {
                                break; // non-finite input or a norm beyond f32: nothing was sent
                            }
                            assert_eq!(
                                a, b,
                                "{isa:?} d={d} {wire:?} input {n} L={} width={} message {message}",
                                q.levels, q.width
                            );
                        }
                        assert_eq!(
                            ours, theirs,
                            "{isa:?} d={d}: the dithering stream moved on differently"
                        );
                    }
                }
            }
        }
    }
}

/// The vector copy codes whole 64-coordinate blocks while their group
/// stores fit and leaves the rest to the portable loop: every split of a
/// dimension between the two, for every width up to 8.
#[test]
fn encode_matches_around_the_64_coordinate_blocks() {
    for isa in Isa::available() {
        for d in [64, 65, 72, 120, 127, 128, 129, 136, 191, 192, 200, 257] {
            for (n, x) in inputs(d, 100 + d as u64).iter().enumerate() {
                for q in quantizers(d, WireFloat::F32) {
                    if q.width > 8 {
                        continue;
                    }
                    let mut q = with_isa(q, isa);
                    let mut ours = rng::stream(n as u64, 1, Purpose::Compressor);
                    let mut theirs = ours.clone();
                    let (mut a, mut b) =
                        (vec![0xA5u8; q.payload_len()], vec![0u8; q.payload_len()]);
                    let ra = q.encode(x, &mut ours, &mut a);
                    assert_eq!(ra, oracle::encode(&q, x, &mut theirs, &mut b));
                    if ra.is_ok() {
                        let (l, w) = (q.levels, q.width);
                        assert_eq!(a, b, "{isa:?} d={d} input {n} L={l} width={w}");
                    }
                }
            }
        }
    }
}

#[test]
fn two_bit_encode_matches_at_a_million_coordinates() {
    let d = 1_000_003;
    let x = &inputs(d, 7)[0];
    for isa in Isa::available() {
        let mut q = with_isa(Quantizer::paper_b_bit(d, 2, WireFloat::F32), isa);
        let mut ours = rng::stream(11, 0, Purpose::Compressor);
        let mut theirs = ours.clone();
        let (mut a, mut b) = (vec![0u8; q.payload_len()], vec![0u8; q.payload_len()]);
        for _ in 0..2 {
            q.encode(x, &mut ours, &mut a).unwrap();
            oracle::encode(&q, x, &mut theirs, &mut b).unwrap();
            assert!(a == b, "{isa:?}: bytes differ at d = {d}");
        }
    }
}

#[test]
fn decode_matches_the_first_implementation_on_valid_and_broken_bytes() {
    for isa in Isa::available() {
        for d in DIMS {
            for wire in [WireFloat::F32, WireFloat::F64] {
                let x = &inputs(d, 3)[0];
                for q in quantizers(d, wire) {
                    let mut q = with_isa(q, isa);
                    let mut r = rng::stream(1, 2, Purpose::Compressor);
                    let mut bytes = vec![0u8; q.payload_len()];
                    q.encode(x, &mut r, &mut bytes).unwrap();
                    let mut flip = rng::stream(d as u64, q.levels as u64, Purpose::Data);
                    // the valid message, then ever more bits flipped in the codes
                    for round in 0..6 {
                        let (mut a, mut b) = (vec![1.5; d], vec![1.5; d]);
                        let ra = q.decode(&bytes, &mut a);
                        let rb = oracle::decode(&q, &bytes, &mut b);
                        assert_eq!(ra, rb, "{isa:?} d={d} L={} round {round}", q.levels);
                        assert_eq!(a, b, "{isa:?} d={d} L={} round {round}", q.levels);
                        for _ in 0..1 + round * 3 {
                            let bit =
                                (flip.next_u64() as usize) % ((bytes.len() - wire.width()) * 8);
                            bytes[wire.width() + bit / 8] ^= 1 << (bit % 8);
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn every_cpu_copy_gives_the_same_norm() {
    for d in DIMS {
        for x in inputs(d, 5) {
            let want = kernel::norm(Isa::Generic, &x);
            for isa in Isa::available() {
                assert_eq!(
                    kernel::norm(isa, &x).to_bits(),
                    want.to_bits(),
                    "{isa:?} d={d}"
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn arbitrary_input_encodes_and_decodes_as_the_first_implementation(
        x in proptest::collection::vec(prop_oneof![
            4 => -1e3f64..1e3,
            1 => Just(0.0),
            1 => Just(-0.0),
            1 => (-4i32..=4).prop_map(f64::from),
        ], 1..1200),
        b in 1u32..=16,
        s in 1u32..=300,
        seed in any::<u64>(),
        f64wire in any::<bool>(),
    ) {
        let d = x.len();
        let wire = if f64wire { WireFloat::F64 } else { WireFloat::F32 };
        for isa in Isa::available() {
            for q in [Quantizer::paper_b_bit(d, b, wire), Quantizer::qsgd(d, s, wire)] {
                let mut q = with_isa(q, isa);
                let mut ours = rng::stream(seed, 0, Purpose::Compressor);
                let mut theirs = ours.clone();
                let (mut a, mut b) = (vec![0u8; q.payload_len()], vec![0u8; q.payload_len()]);
                q.encode(&x, &mut ours, &mut a).unwrap();
                oracle::encode(&q, &x, &mut theirs, &mut b).unwrap();
                prop_assert_eq!(&a, &b);
                let (mut ya, mut yb) = (vec![0.0; d], vec![0.0; d]);
                q.decode(&a, &mut ya).unwrap();
                oracle::decode(&q, &b, &mut yb).unwrap();
                prop_assert_eq!(ya, yb);
            }
        }
    }

    #[test]
    fn arbitrary_bytes_decode_as_the_first_implementation(
        d in 1usize..100,
        width_choice in 0usize..4,
        bytes in proptest::collection::vec(any::<u8>(), 0..300),
        f64wire in any::<bool>(),
    ) {
        let wire = if f64wire { WireFloat::F64 } else { WireFloat::F32 };
        let q = match width_choice {
            0 => Quantizer::paper_b_bit(d, 2, wire),
            1 => Quantizer::paper_b_bit(d, 5, wire),
            2 => Quantizer::qsgd(d, 300, wire),
            _ => Quantizer::paper_b_bit(d, 16, wire),
        };
        let mut input = bytes.clone();
        input.resize(q.payload_len(), 0);
        for isa in Isa::available() {
            let q = with_isa(q.clone(), isa);
            let (mut a, mut b) = (vec![1.5; d], vec![1.5; d]);
            prop_assert_eq!(q.decode(&input, &mut a), oracle::decode(&q, &input, &mut b));
            prop_assert_eq!(a, b);
        }
    }
}
