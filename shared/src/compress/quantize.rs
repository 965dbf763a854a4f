//! Stochastic quantizers: the paper's biased b-bit quantizer C2 and QSGD.
//!
//! Both quantize `x` to levels of `‖x‖ / L`:
//! `level_s = ⌊L |x_s| / ‖x‖ + u_s⌋ ∈ {0, …, L}` with dithering `u ~ U[0,1)^d`,
//! and reconstruct `sign(x_s) · level_s · ‖x‖ / (L ξ)`.
//! C2 (eq. compressor2) has `L = 2^(b−1)` and
//! `ξ = 1 + min(d / 2^(2(b−1)), √d / 2^(b−1))`; QSGD has `L = s`, `ξ = 1`
//! (unbiased). `C(0) = 0`.
//!
//! Format v1: the norm `‖x‖` as one float, then one code per coordinate,
//! `code = L + sign(x_s) · level_s ∈ 0..=2L`, packed with `⌈log₂(2L+1)⌉`
//! bits each (b+1 bits for C2: the 2^b+1 values `−L…L` do not fit in b).
//! Unused bits of the last byte are zero.

use super::bits::{BitReader, BitWriter, index_bits, packed_len};
use super::{
    CodecId, Compressor, Contraction, DecodeError, EncodeError, NOMINAL_FLOAT_BITS, WireFloat,
    check_decode_args, check_encode_args,
};
use crate::rng::Rng;
use rand::Rng as _;

/// A dithered quantizer, configured as C2 or as QSGD.
#[derive(Debug, Clone)]
pub struct Quantizer {
    id: CodecId,
    d: usize,
    levels: u32,
    xi: f64,
    width: u32,
    nominal_bits: u64,
    contraction: Contraction,
    wire: WireFloat,
    codes: Vec<u32>,
    scratch: std::cell::RefCell<Vec<u32>>,
}

/// `min(d / L², √d / L)`: the variance factor of QSGD with `L` levels.
fn tau(d: usize, levels: u32) -> f64 {
    let (d, l) = (d as f64, levels as f64);
    (d / (l * l)).min(d.sqrt() / l)
}

impl Quantizer {
    /// The paper's biased b-bit quantizer C2, `1 <= b <= 16`.
    pub fn paper_b_bit(d: usize, b: u32, wire: WireFloat) -> Self {
        let levels = 1u32 << (b - 1);
        let xi = 1.0 + tau(d, levels);
        Self {
            id: CodecId::BBit,
            d,
            levels,
            xi,
            width: index_bits(2 * levels as usize + 1),
            nominal_bits: NOMINAL_FLOAT_BITS + b as u64 * d as u64,
            contraction: Contraction {
                r: 1.0,
                phi: 1.0 / xi,
            },
            wire,
            codes: Vec::new(),
            scratch: Default::default(),
        }
    }

    /// Unbiased QSGD with `s` levels, `1 <= s <= 65535`.
    pub fn qsgd(d: usize, s: u32, wire: WireFloat) -> Self {
        let t = tau(d, s);
        Self {
            id: CodecId::Qsgd,
            d,
            levels: s,
            xi: 1.0,
            width: index_bits(2 * s as usize + 1),
            nominal_bits: NOMINAL_FLOAT_BITS + d as u64 * (1 + index_bits(s as usize + 1) as u64),
            contraction: Contraction {
                r: 1.0 + t,
                phi: 1.0 / (1.0 + t),
            },
            wire,
            codes: Vec::new(),
            scratch: Default::default(),
        }
    }

    /// The divisor ξ (1 for QSGD).
    pub fn xi(&self) -> f64 {
        self.xi
    }

    /// Bits per coordinate on the wire.
    pub fn code_width(&self) -> u32 {
        self.width
    }
}

/// Dithering `u_i ∈ [0, 1)` as a pure function of a per-message seed and
/// the coordinate: a counter-based hash, so the code loop has no serial
/// dependency and vectorizes. 31 random bits (`u` on the grid `k / 2^31`).
#[inline(always)]
fn dither(key: u32, i: usize) -> f64 {
    // murmur3's fmix32 of a Weyl sequence keyed per message
    let mut h = (i as u32).wrapping_mul(0x9E37_79B9) ^ key;
    h ^= h >> 16;
    h = h.wrapping_mul(0x85EB_CA6B);
    h ^= h >> 13;
    h = h.wrapping_mul(0xC2B2_AE35);
    h ^= h >> 16;
    ((h >> 1) as i32) as f64 * (1.0 / 2_147_483_648.0)
}

/// The 32-bit key of a message's dithering, from one 64-bit draw.
fn dither_key(seed: u64) -> u32 {
    (seed ^ (seed >> 32)) as u32
}

/// `‖x‖₂` with sixteen explicit accumulators (independent chains the
/// compiler keeps in vector registers), summed in a fixed order: the same
/// result on every CPU and every code path.
#[inline(always)]
fn norm_kernel(x: &[f64]) -> f64 {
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
    let mut s =
        ((half[0] + half[4]) + (half[2] + half[6])) + ((half[1] + half[5]) + (half[3] + half[7]));
    for v in tail {
        s += v * v;
    }
    s.sqrt()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn norm_avx2(x: &[f64]) -> f64 {
    norm_kernel(x)
}

fn norm(x: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { norm_avx2(x) };
    }
    norm_kernel(x)
}

/// Codes of every coordinate: `L + sign · min(⌊|x| L/‖x‖ + u⌋, L)`.
#[inline(always)]
fn codes_kernel(x: &[f64], scale: f64, levels: u32, key: u32, codes: &mut [u32]) {
    let l = levels as i32;
    for (i, (&v, c)) in x.iter().zip(codes.iter_mut()).enumerate() {
        let a = v.abs() * scale + dither(key, i);
        // SAFETY: the caller passes finite `x` and a finite `scale = L/‖x‖`,
        // so `0 <= a < L + 2 <= 2^16 + 2`: finite and in range of i32. The
        // sum is non-negative, so truncation is the floor.
        let level = unsafe { a.to_int_unchecked::<i32>() }.min(l);
        *c = if v < 0.0 { l - level } else { l + level } as u32;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn codes_avx2(x: &[f64], scale: f64, levels: u32, key: u32, codes: &mut [u32]) {
    codes_kernel(x, scale, levels, key, codes)
}

/// The code loop, compiled for AVX2 where the CPU has it. Integer and
/// IEEE operations only, so every path gives the same codes.
fn codes_of(x: &[f64], scale: f64, levels: u32, key: u32, codes: &mut [u32]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { codes_avx2(x, scale, levels, key, codes) };
    }
    codes_kernel(x, scale, levels, key, codes)
}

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

impl Compressor for Quantizer {
    fn id(&self) -> CodecId {
        self.id
    }
    fn dim(&self) -> usize {
        self.d
    }
    fn wire_float(&self) -> WireFloat {
        self.wire
    }
    fn payload_len(&self) -> usize {
        self.wire.width() + packed_len(self.d, self.width)
    }
    fn nominal_bits(&self) -> u64 {
        self.nominal_bits
    }
    fn contraction(&self) -> Contraction {
        self.contraction
    }

    fn encode(&mut self, x: &[f64], rng: &mut Rng, out: &mut [u8]) -> Result<(), EncodeError> {
        check_encode_args(self, x, out)?;
        let norm = norm(x);
        if !norm.is_finite() {
            let coordinate = x.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(EncodeError::NonFinite { coordinate });
        }
        let (head, packed) = out.split_at_mut(self.wire.width());
        if !self.wire.write(norm, head) {
            return Err(EncodeError::NonFinite { coordinate: 0 });
        }
        let l = self.levels;
        // one draw per message keys the dithering of every coordinate
        let seed = rng.next_u64();
        self.codes.resize(self.d, 0);
        if norm == 0.0 {
            self.codes.fill(l);
        } else {
            codes_of(x, l as f64 / norm, l, dither_key(seed), &mut self.codes);
        }
        if self.width <= 16 {
            pack(&self.codes, self.width, packed);
        } else {
            let mut bw = BitWriter::new(packed);
            for &c in &self.codes {
                bw.put(c, self.width);
            }
            bw.finish();
        }
        Ok(())
    }

    fn decode(&self, bytes: &[u8], out: &mut [f64]) -> Result<(), DecodeError> {
        check_decode_args(self, bytes, out)?;
        let (head, packed) = bytes.split_at(self.wire.width());
        let norm = self.wire.read(head);
        if !norm.is_finite() {
            return Err(DecodeError::NonFinite { position: 0 });
        }
        if norm < 0.0 {
            return Err(DecodeError::NegativeScale(norm));
        }
        let l = self.levels;
        let max = 2 * l;
        let step = norm / self.xi / l as f64;
        // The largest output is `L · step`, about `‖x‖ / ξ`; for a norm near
        // the top of f64's range it can round up to infinity (QSGD, ξ = 1).
        // Rounding is monotonic, so if it is finite every output is.
        if !(l as f64 * step).is_finite() {
            return Err(DecodeError::NonFinite { position: 0 });
        }
        let mut codes = std::mem::take(&mut *self.scratch.borrow_mut());
        codes.resize(self.d, 0);
        let result = (|| {
            if self.width <= 16 {
                if !unpack(packed, self.width, &mut codes) {
                    return Err(DecodeError::NonZeroPadding);
                }
            } else {
                let mut br = BitReader::new(packed);
                for c in codes.iter_mut() {
                    *c = br.get(self.width);
                }
                if !br.rest_is_zero() {
                    return Err(DecodeError::NonZeroPadding);
                }
            }
            let bad = codes.iter().fold(false, |acc, &c| acc | (c > max));
            if bad {
                let position = codes.iter().position(|&c| c > max).unwrap_or(0);
                return Err(DecodeError::CodeOutOfRange {
                    code: codes[position],
                    position,
                    max,
                });
            }
            for (o, &c) in out.iter_mut().zip(&codes) {
                *o = (c as i32 - l as i32) as f64 * step;
            }
            Ok(())
        })();
        *self.scratch.borrow_mut() = codes;
        if result.is_err() {
            out.fill(0.0);
        }
        result
    }
}
