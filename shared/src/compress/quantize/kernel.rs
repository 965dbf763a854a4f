//! The quantizer's loops: `‖x‖`, then codes and packing fused block by
//! block (encode), and unpacking, checking and expanding fused likewise
//! (decode), so no code array of length `d` is written and read back.
//!
//! A block of [`BLOCK`] coordinates (a multiple of 8, so its codes fill
//! whole bytes) is computed into codes on the stack, then packed. Codes of
//! width `w <= 8` are bytes, packed by squeezing: eight codes read as one
//! `u64` (code `j` in byte `j`) become the `8w`-bit group of the format in
//! three shift-and-mask steps, each a plain loop over the block's groups
//! that the compiler vectorizes. Wider codes go through `u32`s.
//!
//! Every copy (AVX-512, AVX2, generic) runs the same integer and IEEE
//! operations in the same order, so all give the same bytes, and the same
//! bytes as the straightforward code-then-pack loop these replaced (tested).

use super::super::DecodeError;
use super::super::bits::{BitReader, BitWriter, packed_len};

#[cfg(target_arch = "x86_64")]
mod avx512;

/// Coordinates per block.
pub(super) const BLOCK: usize = 512;

/// Eight-code groups per block.
const GROUPS: usize = BLOCK / 8;

/// The instruction sets a copy of the loops is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Isa {
    /// Any CPU.
    Generic,
    /// x86-64 with AVX2.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// x86-64 with AVX-512 F, BW, DQ and VL.
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    /// The best this CPU runs (detected once).
    pub(super) fn detect() -> Self {
        static BEST: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *BEST.get_or_init(|| Self::available().pop().unwrap_or(Isa::Generic))
    }

    /// Every copy this CPU can run, best last.
    pub(super) fn available() -> Vec<Self> {
        #[allow(unused_mut)]
        let mut v = vec![Isa::Generic];
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") {
                v.push(Isa::Avx2);
            }
            if std::is_x86_feature_detected!("avx512f")
                && std::is_x86_feature_detected!("avx512bw")
                && std::is_x86_feature_detected!("avx512dq")
                && std::is_x86_feature_detected!("avx512vl")
            {
                v.push(Isa::Avx512);
            }
        }
        v
    }
}

/// `‖x‖₂` with sixteen explicit accumulators (independent chains the
/// compiler keeps in vector registers), summed in a fixed order: the same
/// result on every CPU and every copy.
#[inline(always)]
fn norm_body(x: &[f64]) -> f64 {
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

/// A code as stored in a block: `u8` for widths up to 8, else `u32`.
trait Code: Copy + Default {
    fn of(c: u32) -> Self;
    fn get(self) -> u32;
}

impl Code for u8 {
    #[inline(always)]
    fn of(c: u32) -> Self {
        c as u8
    }
    #[inline(always)]
    fn get(self) -> u32 {
        self as u32
    }
}

impl Code for u32 {
    #[inline(always)]
    fn of(c: u32) -> Self {
        c
    }
    #[inline(always)]
    fn get(self) -> u32 {
        self
    }
}

/// The step of the Weyl sequence the dithering hashes.
const WEYL: u32 = 0x9E37_79B9;

/// Dithering `u_i ∈ [0, 1)` of coordinate `i`, given its Weyl term
/// `i · WEYL`: a pure function of a per-message key and the coordinate (a
/// counter-based hash, murmur3's fmix32 of the keyed Weyl sequence), so
/// the code loop has no serial dependency and vectorizes. 31 random bits
/// (`u` on the grid `k / 2^31`).
#[inline(always)]
fn dither(key: u32, weyl: u32) -> f64 {
    let mut h = weyl ^ key;
    h ^= h >> 16;
    h = h.wrapping_mul(0x85EB_CA6B);
    h ^= h >> 13;
    h = h.wrapping_mul(0xC2B2_AE35);
    h ^= h >> 16;
    ((h >> 1) as i32) as f64 * (1.0 / 2_147_483_648.0)
}

/// The code of one coordinate `v` with dithering `u`.
#[inline(always)]
fn code_of(v: f64, u: f64, scale: f64, l: i32) -> u32 {
    let a = v.abs() * scale + u;
    // SAFETY: the caller passes finite `x` and a finite `scale = L/‖x‖`,
    // so `0 <= a < L + 2 <= 2^16 + 2`: finite and in range of i32. The
    // sum is non-negative, so truncation is the floor.
    let level = unsafe { a.to_int_unchecked::<i32>() }.min(l);
    (if v < 0.0 { l - level } else { l + level }) as u32
}

/// Codes of the coordinates `first..first + x.len()`:
/// `L + sign · min(⌊|x| L/‖x‖ + u⌋, L)`, or `L` for every one when `x = 0`
/// (`scale` is `None`). One flat loop whose Weyl term is a linear
/// induction, the shape the compiler turns into full-width vector code
/// (an explicit 8-wide inner loop was vectorized across its iterations
/// instead, with strided loads).
#[inline(always)]
fn code_block<T: Code>(
    x: &[f64],
    first: usize,
    scale: Option<f64>,
    levels: u32,
    key: u32,
    codes: &mut [T],
) {
    let l = levels as i32;
    let Some(scale) = scale else {
        codes.fill(T::of(levels));
        return;
    };
    let mut weyl = (first as u32).wrapping_mul(WEYL);
    for (&v, c) in x.iter().zip(codes.iter_mut()) {
        *c = T::of(code_of(v, dither(key, weyl), scale, l));
        weyl = weyl.wrapping_add(WEYL);
    }
}

/// The masks of one squeeze step: fields of `f` bits at the bottom of each
/// lane of `2k` bits (`lo`), and at bit `k` of each lane (`hi`).
#[derive(Debug, Clone, Copy)]
struct Step {
    k: u32,
    f: u32,
    lo: u64,
    hi: u64,
}

impl Step {
    fn new(k: u32, f: u32) -> Self {
        // one bit at the bottom of every lane of 2k bits
        let ones = match k {
            8 => 0x0001_0001_0001_0001u64,
            16 => 0x0000_0001_0000_0001,
            _ => 1,
        };
        let field = if f >= 64 { u64::MAX } else { (1u64 << f) - 1 };
        Self {
            k,
            f,
            lo: field.wrapping_mul(ones),
            hi: (field << k).wrapping_mul(ones),
        }
    }

    /// Two `f`-bit fields at bits 0 and `k` of a lane become one `2f`-bit
    /// field at bit 0.
    #[inline(always)]
    fn join(self, v: u64) -> u64 {
        (v & self.lo) | ((v >> (self.k - self.f)) & (self.lo << self.f))
    }

    /// The inverse of [`Step::join`].
    #[inline(always)]
    fn split(self, v: u64) -> u64 {
        (v & self.lo) | ((v << (self.k - self.f)) & self.hi)
    }
}

/// The three steps between eight byte codes of width `w <= 8` and one
/// `8w`-bit group.
#[derive(Debug, Clone, Copy)]
struct Squeeze {
    steps: [Step; 3],
}

impl Squeeze {
    fn new(w: u32) -> Self {
        Self {
            steps: [Step::new(8, w), Step::new(16, 2 * w), Step::new(32, 4 * w)],
        }
    }
}

/// Packs a block's byte codes (`codes.len()` a multiple of 8, zero past
/// the block's last coordinate) at byte `at` of `packed`.
#[inline(always)]
fn pack_bytes(codes: &[u8], sq: Squeeze, w: usize, packed: &mut [u8], at: usize) {
    let mut words = [0u64; GROUPS];
    let words = &mut words[..codes.len() / 8];
    for (o, g) in words.iter_mut().zip(codes.chunks_exact(8)) {
        *o = u64::from_le_bytes([g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7]]);
    }
    for s in sq.steps {
        for o in words.iter_mut() {
            *o = s.join(*o);
        }
    }
    // Each group is stored as a whole word while there is room; its zero
    // high bytes are overwritten by the next group.
    for (g, o) in words.iter().enumerate() {
        let p = at + g * w;
        if let Some(dst) = packed.get_mut(p..p + 8) {
            dst.copy_from_slice(&o.to_le_bytes());
        } else {
            let n = packed.len() - p;
            packed[p..].copy_from_slice(&o.to_le_bytes()[..n]);
        }
    }
}

/// Unpacks `codes.len()` (a multiple of 8) byte codes from byte `at` of
/// `packed`; codes past the end of `packed` come out as zero.
#[inline(always)]
fn unpack_bytes(packed: &[u8], sq: Squeeze, w: usize, at: usize, codes: &mut [u8]) {
    let mut words = [0u64; GROUPS];
    let words = &mut words[..codes.len() / 8];
    let group_mask = if w == 8 {
        u64::MAX
    } else {
        (1u64 << (8 * w)) - 1
    };
    for (g, o) in words.iter_mut().enumerate() {
        let p = at + g * w;
        let raw = match packed.get(p..p + 8) {
            Some(src) => u64::from_le_bytes([
                src[0], src[1], src[2], src[3], src[4], src[5], src[6], src[7],
            ]),
            None => {
                let mut raw = [0u8; 8];
                let n = packed.len().saturating_sub(p);
                raw[..n].copy_from_slice(&packed[p.min(packed.len())..]);
                u64::from_le_bytes(raw)
            }
        };
        *o = raw & group_mask;
    }
    for s in sq.steps.iter().rev() {
        for o in words.iter_mut() {
            *o = s.split(*o);
        }
    }
    for (g, o) in codes.chunks_exact_mut(8).zip(words.iter()) {
        g.copy_from_slice(&o.to_le_bytes());
    }
}

/// Packs codes of `9 <= width <= 16` bits: 8 codes fill exactly `width`
/// bytes. Same layout as [`BitWriter`].
#[inline(always)]
fn pack_wide(codes: &[u32], w: usize, out: &mut [u8]) {
    for (g, o) in codes.chunks(8).zip(out.chunks_mut(w)) {
        let mut v: u128 = 0;
        for (j, &c) in g.iter().enumerate() {
            v |= (c as u128) << (j * w);
        }
        let n = o.len();
        o.copy_from_slice(&v.to_le_bytes()[..n]);
    }
}

/// Unpacks [`pack_wide`].
#[inline(always)]
fn unpack_wide(bytes: &[u8], w: usize, codes: &mut [u32]) {
    let mask = (1u128 << w) - 1;
    for (g, b) in codes.chunks_mut(8).zip(bytes.chunks(w)) {
        let mut raw = [0u8; 16];
        raw[..b.len()].copy_from_slice(b);
        let v = u128::from_le_bytes(raw);
        for (j, c) in g.iter_mut().enumerate() {
            *c = ((v >> (j * w)) & mask) as u32;
        }
    }
}

/// What encode needs besides `x`.
#[derive(Debug, Clone, Copy)]
pub(super) struct EncodeArgs {
    /// `L / ‖x‖`, or `None` when `x = 0`.
    pub scale: Option<f64>,
    /// `L`.
    pub levels: u32,
    /// The message's dithering key.
    pub key: u32,
    /// Bits per code.
    pub width: u32,
}

/// Encodes coordinates `from..` of `x` (`from` a multiple of 8, and 0
/// for widths above 8: the earlier codes are already in `packed`).
#[inline(always)]
fn encode_body(x: &[f64], a: EncodeArgs, packed: &mut [u8], from: usize) {
    let w = a.width as usize;
    let first = |b: usize| from + b * BLOCK;
    if w <= 8 {
        let sq = Squeeze::new(a.width);
        let mut codes = [0u8; BLOCK];
        for (b, xb) in x[from..].chunks(BLOCK).enumerate() {
            let n = xb.len();
            let codes = &mut codes[..n.div_ceil(8) * 8];
            code_block(xb, first(b), a.scale, a.levels, a.key, &mut codes[..n]);
            codes[n..].fill(0);
            pack_bytes(codes, sq, w, packed, first(b) / 8 * w);
        }
    } else if w <= 16 {
        debug_assert_eq!(from, 0);
        let mut codes = [0u32; BLOCK];
        for (b, xb) in x.chunks(BLOCK).enumerate() {
            let n = xb.len();
            code_block(xb, b * BLOCK, a.scale, a.levels, a.key, &mut codes[..n]);
            let at = b * BLOCK / 8 * w;
            pack_wide(&codes[..n], w, &mut packed[at..at + packed_len(n, a.width)]);
        }
    } else {
        debug_assert_eq!(from, 0);
        let mut codes = [0u32; BLOCK];
        let mut bw = BitWriter::new(packed);
        for (b, xb) in x.chunks(BLOCK).enumerate() {
            let n = xb.len();
            code_block(xb, b * BLOCK, a.scale, a.levels, a.key, &mut codes[..n]);
            for &c in &codes[..n] {
                bw.put(c, a.width);
            }
        }
        bw.finish();
    }
}

/// The portable encode: every coordinate through [`encode_body`].
#[inline(always)]
fn encode_all(x: &[f64], a: EncodeArgs, packed: &mut [u8]) {
    encode_body(x, a, packed, 0)
}

/// The AVX-512 encode: the vector loop for what it takes, then the
/// portable loop for the rest.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn encode_avx512(x: &[f64], a: EncodeArgs, packed: &mut [u8]) {
    // SAFETY: only called from the copy compiled with AVX-512 enabled,
    // which runs only on a CPU that has it.
    let done = unsafe { avx512::encode_prefix(x, a, packed) };
    encode_body(x, a, packed, done)
}

/// The AVX-512 norm.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn norm_avx512(x: &[f64]) -> f64 {
    // SAFETY: as in `encode_avx512`.
    unsafe { avx512::norm(x) }
}

/// What decode needs besides the bytes.
#[derive(Debug, Clone, Copy)]
pub(super) struct DecodeArgs {
    /// `L`.
    pub levels: u32,
    /// Bits per code.
    pub width: u32,
    /// `‖x‖ / (ξ L)`: the value of one level.
    pub step: f64,
}

/// Checks a block's codes, then writes their values; the first code out
/// of range is an error (its position counted from `first`).
#[inline(always)]
fn expand_block<T: Code>(
    codes: &[T],
    first: usize,
    a: DecodeArgs,
    out: &mut [f64],
) -> Result<(), DecodeError> {
    let max = 2 * a.levels;
    let bad = codes.iter().fold(false, |acc, &c| acc | (c.get() > max));
    if bad {
        let j = codes.iter().position(|&c| c.get() > max).unwrap_or(0);
        return Err(DecodeError::CodeOutOfRange {
            code: codes[j].get(),
            position: first + j,
            max,
        });
    }
    let l = a.levels as i32;
    for (o, &c) in out.iter_mut().zip(codes) {
        *o = (c.get() as i32 - l) as f64 * a.step;
    }
    Ok(())
}

#[inline(always)]
fn decode_body(packed: &[u8], a: DecodeArgs, out: &mut [f64]) -> Result<(), DecodeError> {
    let w = a.width as usize;
    // padding first: only the last byte has any
    let used = (out.len() * w % 8) as u32;
    if used != 0 && packed.last().is_some_and(|&b| b >> used != 0) {
        return Err(DecodeError::NonZeroPadding);
    }
    if w <= 8 {
        let sq = Squeeze::new(a.width);
        let mut codes = [0u8; BLOCK];
        for (b, ob) in out.chunks_mut(BLOCK).enumerate() {
            let n = ob.len();
            unpack_bytes(
                packed,
                sq,
                w,
                b * BLOCK / 8 * w,
                &mut codes[..n.div_ceil(8) * 8],
            );
            expand_block(&codes[..n], b * BLOCK, a, ob)?;
        }
    } else if w <= 16 {
        let mut codes = [0u32; BLOCK];
        for (b, ob) in out.chunks_mut(BLOCK).enumerate() {
            let n = ob.len();
            let at = b * BLOCK / 8 * w;
            unpack_wide(&packed[at..at + packed_len(n, a.width)], w, &mut codes[..n]);
            expand_block(&codes[..n], b * BLOCK, a, ob)?;
        }
    } else {
        let mut codes = [0u32; BLOCK];
        let mut br = BitReader::new(packed);
        for (b, ob) in out.chunks_mut(BLOCK).enumerate() {
            let n = ob.len();
            for c in &mut codes[..n] {
                *c = br.get(a.width);
            }
            expand_block(&codes[..n], b * BLOCK, a, ob)?;
        }
    }
    Ok(())
}

/// One function compiled for every [`Isa`]: `$name(isa, args…)` runs the
/// copy for `isa` (which the caller has checked the CPU has).
macro_rules! per_isa {
    ($(#[$m:meta])* fn $name:ident($($arg:ident: $ty:ty),*) -> $ret:ty = $body:ident) => {
        per_isa! { $(#[$m])* fn $name($($arg: $ty),*) -> $ret = $body, avx512: $body }
    };
    ($(#[$m:meta])* fn $name:ident($($arg:ident: $ty:ty),*) -> $ret:ty = $body:ident, avx512: $body512:ident) => {
        $(#[$m])*
        pub(super) fn $name(isa: Isa, $($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            fn avx2($($arg: $ty),*) -> $ret {
                $body($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl,avx2")]
            fn avx512($($arg: $ty),*) -> $ret {
                $body512($($arg),*)
            }
            match isa {
                Isa::Generic => $body($($arg),*),
                // SAFETY: an `Isa` other than Generic comes from
                // `Isa::available`, which checked the CPU has it.
                #[cfg(target_arch = "x86_64")]
                Isa::Avx2 => unsafe { avx2($($arg),*) },
                #[cfg(target_arch = "x86_64")]
                Isa::Avx512 => unsafe { avx512($($arg),*) },
            }
        }
    };
}

per_isa! {
    /// `‖x‖₂`.
    fn norm(x: &[f64]) -> f64 = norm_body, avx512: norm_avx512
}

per_isa! {
    /// Codes of every coordinate of `x`, packed into `packed` (exactly
    /// `packed_len(d, width)` bytes).
    fn encode(x: &[f64], args: EncodeArgs, packed: &mut [u8]) -> () = encode_all, avx512: encode_avx512
}

per_isa! {
    /// Unpacks, checks and expands `packed` into `out`; on an error `out`
    /// is partly written.
    fn decode(packed: &[u8], args: DecodeArgs, out: &mut [f64]) -> Result<(), DecodeError> = decode_body
}
