//! The AVX-512 copy's own loops: the norm with its sixteen accumulators as
//! two vectors, and codes of width `w <= 8` computed, narrowed to bytes and
//! squeezed in registers, 64 coordinates at a time, with no byte array in
//! between.
//!
//! Both give the bits of the portable loops: the same IEEE operations on
//! each coordinate in the same order, only laid out across lanes.
//! For a code, `v · (L/‖x‖) + copysign(u, v)` is `sign(v) · (|v| L/‖x‖ + u)`
//! exactly (rounding to nearest is symmetric), so truncating it gives
//! `sign(v) · ⌊|v| L/‖x‖ + u⌋`; the sign is folded in before the
//! conversion, and the clamp to `[−L, L]` and the offset `L` are applied
//! once per 64 bytes (narrowing saturates, which the clamp makes harmless).

use super::{EncodeArgs, Step, WEYL};
use std::arch::x86_64::*;

/// `‖x‖₂`, as [`super::norm_body`]: accumulators `0..8` in `lo`, `8..16`
/// in `hi`, then the same reduction and tail.
#[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl,avx2")]
pub(super) fn norm(x: &[f64]) -> f64 {
    let chunks = x.chunks_exact(16);
    let tail = chunks.remainder();
    let (mut lo, mut hi) = (_mm512_setzero_pd(), _mm512_setzero_pd());
    for c in chunks {
        // SAFETY: `c` holds 16 values.
        let (a, b) = unsafe {
            (
                _mm512_loadu_pd(c.as_ptr()),
                _mm512_loadu_pd(c.as_ptr().add(8)),
            )
        };
        lo = _mm512_add_pd(lo, _mm512_mul_pd(a, a));
        hi = _mm512_add_pd(hi, _mm512_mul_pd(b, b));
    }
    let mut half = [0.0f64; 8];
    // SAFETY: 8 lanes into 8 values.
    unsafe { _mm512_storeu_pd(half.as_mut_ptr(), _mm512_add_pd(lo, hi)) };
    let mut s =
        ((half[0] + half[4]) + (half[2] + half[6])) + ((half[1] + half[5]) + (half[3] + half[7]));
    for v in tail {
        s += v * v;
    }
    s.sqrt()
}

/// A squeeze [`Step`] as vectors.
#[derive(Clone, Copy)]
struct StepV {
    shift: __m512i,
    lo: __m512i,
    hi: __m512i,
}

#[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl,avx2")]
fn step(s: Step) -> StepV {
    StepV {
        shift: _mm512_set1_epi64((s.k - s.f) as i64),
        lo: _mm512_set1_epi64(s.lo as i64),
        hi: _mm512_set1_epi64((s.lo << s.f) as i64),
    }
}

/// Loads 16 `u32`s.
#[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl,avx2")]
fn load16(v: [u32; 16]) -> __m512i {
    // SAFETY: 64 bytes read from a 64-byte array.
    unsafe { _mm512_loadu_si512(v.as_ptr().cast()) }
}

/// The constants of the dithering hash.
#[derive(Clone, Copy)]
struct Dither {
    key: __m512i,
    c1: __m512i,
    c2: __m512i,
    step16: __m512i,
    grid: __m512d,
}

impl Dither {
    /// `u` of the 64 coordinates whose first Weyl terms are `weyl` (16
    /// lanes), as [`super::dither`]: 8 vectors of 8 coordinates, in order.
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl,avx2")]
    fn block(self, mut weyl: __m512i) -> [__m512d; 8] {
        let mut u = [_mm512_setzero_pd(); 8];
        for pair in u.chunks_exact_mut(2) {
            let mut h = _mm512_xor_si512(weyl, self.key);
            h = _mm512_xor_si512(h, _mm512_srli_epi32::<16>(h));
            h = _mm512_mullo_epi32(h, self.c1);
            h = _mm512_xor_si512(h, _mm512_srli_epi32::<13>(h));
            h = _mm512_mullo_epi32(h, self.c2);
            h = _mm512_xor_si512(h, _mm512_srli_epi32::<16>(h));
            let k = _mm512_srli_epi32::<1>(h);
            let lo = _mm512_cvtepi32_pd(_mm512_castsi512_si256(k));
            let hi = _mm512_cvtepi32_pd(_mm512_extracti64x4_epi64::<1>(k));
            pair[0] = _mm512_mul_pd(lo, self.grid);
            pair[1] = _mm512_mul_pd(hi, self.grid);
            weyl = _mm512_add_epi32(weyl, self.step16);
        }
        u
    }
}

/// Encodes the longest prefix of `x` made of whole 64-coordinate blocks
/// whose eight 8-byte group stores fit in `packed`; returns its length.
/// Only codes of width `<= 8` and a non-zero `x`; otherwise returns 0.
#[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl,avx2")]
pub(super) fn encode_prefix(x: &[f64], a: EncodeArgs, packed: &mut [u8]) -> usize {
    let w = a.width as usize;
    let Some(scale) = a.scale else { return 0 };
    if w > 8 {
        return 0;
    }
    let steps = super::Squeeze::new(a.width).steps.map(|s| step(s));
    let scale = _mm512_set1_pd(scale);
    let sign = _mm512_set1_pd(-0.0);
    let grid = _mm512_set1_pd(1.0 / 2_147_483_648.0);
    let key = _mm512_set1_epi32(a.key as i32);
    let (c1, c2) = (
        _mm512_set1_epi32(0x85EB_CA6Bu32 as i32),
        _mm512_set1_epi32(0xC2B2_AE35u32 as i32),
    );
    // levels <= 127 for a width <= 8
    let l = a.levels as i8;
    let (pos, neg) = (_mm512_set1_epi8(l), _mm512_set1_epi8(-l));
    let lanes = load16(std::array::from_fn(|j| (j as u32).wrapping_mul(WEYL)));
    let step16 = _mm512_set1_epi32(16u32.wrapping_mul(WEYL) as i32);
    let step64 = _mm512_set1_epi32(64u32.wrapping_mul(WEYL) as i32);
    // After the two packs, dword `4l + q` of the bytes holds coordinates
    // `16q + 4l ..+ 4`: this puts dword `N` (coordinates `4N ..+ 4`) back.
    let order = load16(std::array::from_fn(|n| (4 * (n % 4) + n / 4) as u32));
    let dither = Dither {
        key,
        c1,
        c2,
        step16,
        grid,
    };
    // The dithering of the next block is computed while this one is coded:
    // the hash's chain of multiplies is then off the critical path.
    let mut weyl = lanes;
    let mut u = dither.block(weyl);
    let mut i = 0;
    while i + 64 <= x.len() {
        let at = i / 8 * w;
        let Some(dst) = packed.get_mut(at..at + 7 * w + 8) else {
            break;
        };
        weyl = _mm512_add_epi32(weyl, step64);
        let u_next = dither.block(weyl);
        let mut z = [_mm512_setzero_si512(); 4];
        for (m, zm) in z.iter_mut().enumerate() {
            let mut t = [_mm256_setzero_si256(); 2];
            for (half, th) in t.iter_mut().enumerate() {
                // SAFETY: i + 16m + 8·half + 8 <= i + 64 <= x.len().
                let v = unsafe { _mm512_loadu_pd(x.as_ptr().add(i + 16 * m + 8 * half)) };
                let us = _mm512_or_pd(u[2 * m + half], _mm512_and_pd(v, sign));
                *th = _mm512_cvttpd_epi32(_mm512_add_pd(_mm512_mul_pd(v, scale), us));
            }
            *zm = _mm512_inserti64x4::<1>(_mm512_castsi256_si512(t[0]), t[1]);
        }
        u = u_next;
        let bytes = _mm512_packs_epi16(
            _mm512_packs_epi32(z[0], z[1]),
            _mm512_packs_epi32(z[2], z[3]),
        );
        let mut b = _mm512_permutexvar_epi32(order, bytes);
        b = _mm512_add_epi8(_mm512_max_epi8(_mm512_min_epi8(b, pos), neg), pos);
        for s in steps {
            let shifted = _mm512_and_si512(_mm512_srlv_epi64(b, s.shift), s.hi);
            b = _mm512_or_si512(_mm512_and_si512(b, s.lo), shifted);
        }
        let mut words = [0u64; 8];
        // SAFETY: 64 bytes into a 64-byte array.
        unsafe { _mm512_storeu_si512(words.as_mut_ptr().cast(), b) };
        // each group stored whole; its zero high bytes are overwritten next
        for (g, word) in words.iter().enumerate() {
            dst[g * w..g * w + 8].copy_from_slice(&word.to_le_bytes());
        }
        i += 64;
    }
    i
}
