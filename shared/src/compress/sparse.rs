//! Sparsifiers: Top-k (the paper's C1) and rand-k.
//!
//! Format v1 (both): `k` floats, the kept values in increasing index order,
//! then the `k` indices, strictly increasing, packed with `⌈log₂ d⌉` bits
//! each (see [`super::bits`]); unused bits of the last byte are zero.

use super::bits::{BitReader, BitWriter, index_bits, packed_len};
use super::{
    CodecId, Compressor, Contraction, DecodeError, EncodeError, NOMINAL_FLOAT_BITS, WireFloat,
    check_decode_args, check_encode_args,
};
use crate::rng::Rng;
use rand::RngExt as _;

/// Shared layout of the two sparse formats.
#[derive(Debug, Clone)]
struct SparseFormat {
    d: usize,
    k: usize,
    wire: WireFloat,
    index_bits: u32,
}

impl SparseFormat {
    fn new(d: usize, k: usize, wire: WireFloat) -> Self {
        Self {
            d,
            k,
            wire,
            index_bits: index_bits(d),
        }
    }

    fn payload_len(&self) -> usize {
        self.k * self.wire.width() + packed_len(self.k, self.index_bits)
    }

    fn nominal_bits(&self) -> u64 {
        self.k as u64 * (NOMINAL_FLOAT_BITS + self.index_bits as u64)
    }

    /// Writes `x[idx]` for ascending `idx`.
    fn write(&self, x: &[f64], idx: &[u32], out: &mut [u8]) -> Result<(), EncodeError> {
        let w = self.wire.width();
        let (vals, packed) = out.split_at_mut(self.k * w);
        for (j, &i) in idx.iter().enumerate() {
            if !self.wire.write(x[i as usize], &mut vals[j * w..]) {
                return Err(EncodeError::NonFinite {
                    coordinate: i as usize,
                });
            }
        }
        let mut bw = BitWriter::new(packed);
        if self.index_bits > 0 {
            for &i in idx {
                bw.put(i, self.index_bits);
            }
        }
        bw.finish();
        Ok(())
    }

    fn read(&self, bytes: &[u8], out: &mut [f64]) -> Result<(), DecodeError> {
        let w = self.wire.width();
        let (vals, packed) = bytes.split_at(self.k * w);
        out.fill(0.0);
        let mut br = BitReader::new(packed);
        let mut prev: Option<u32> = None;
        let result = (|| {
            for j in 0..self.k {
                let i = if self.index_bits > 0 {
                    br.get(self.index_bits)
                } else {
                    0
                };
                if i as usize >= self.d {
                    return Err(DecodeError::IndexOutOfRange {
                        index: i,
                        position: j,
                        dim: self.d,
                    });
                }
                if prev.is_some_and(|p| i <= p) {
                    return Err(DecodeError::IndicesNotIncreasing { position: j });
                }
                prev = Some(i);
                let v = self.wire.read(&vals[j * w..]);
                if !v.is_finite() {
                    return Err(DecodeError::NonFinite { position: j });
                }
                out[i as usize] = v;
            }
            if !br.rest_is_zero() {
                return Err(DecodeError::NonZeroPadding);
            }
            Ok(())
        })();
        if result.is_err() {
            out.fill(0.0);
        }
        result
    }
}

/// The [`Compressor`] methods both sparsifiers answer from their format
/// `self.fmt`: its shape, `(r, φ) = (1, k/d)`, and decoding.
macro_rules! sparse_format_answers {
    () => {
        fn dim(&self) -> usize {
            self.fmt.d
        }
        fn wire_float(&self) -> WireFloat {
            self.fmt.wire
        }
        fn payload_len(&self) -> usize {
            self.fmt.payload_len()
        }
        fn nominal_bits(&self) -> u64 {
            self.fmt.nominal_bits()
        }
        fn contraction(&self) -> Contraction {
            Contraction {
                r: 1.0,
                phi: self.fmt.k as f64 / self.fmt.d as f64,
            }
        }
        fn decode(&self, bytes: &[u8], out: &mut [f64]) -> Result<(), DecodeError> {
            check_decode_args(self, bytes, out)?;
            self.fmt.read(bytes, out)
        }
    };
}

/// Top-k: keeps the `k` coordinates of largest magnitude; ties go to the
/// lower index. `(r, φ) = (1, k/d)`.
///
/// Selection is O(d): a radix histogram of the magnitudes' top bits finds
/// the bucket holding the k-th largest, and only that bucket is selected
/// exactly. Small inputs use a plain selection.
#[derive(Debug, Clone)]
pub struct TopK {
    fmt: SparseFormat,
    idx: Vec<u32>,
    above: Vec<u32>,
    cands: Vec<(u64, u32)>,
    hist: Vec<u32>,
    nonfinite: bool,
}

/// Magnitude key: for finite floats, the bit pattern without the sign bit
/// orders like `|x|`.
#[inline(always)]
fn key(v: f64) -> u64 {
    v.to_bits() & !(1u64 << 63)
}

/// Orders candidates: larger magnitude first, then lower index.
#[inline(always)]
fn rank(a: &(u64, u32), b: &(u64, u32)) -> std::cmp::Ordering {
    b.0.cmp(&a.0).then(a.1.cmp(&b.1))
}

const RADIX_SHIFT: u32 = 48;
const RADIX_BUCKETS: usize = 1 << (64 - RADIX_SHIFT - 1);
const SMALL_D: usize = 4096;
/// Up to this k, small inputs keep the k best in a sorted array.
const SMALL_K: usize = 8;

impl TopK {
    /// Top-k on `R^d`; `1 <= k <= d` (validated by the config).
    pub fn new(d: usize, k: usize, wire: WireFloat) -> Self {
        Self {
            fmt: SparseFormat::new(d, k, wire),
            idx: Vec::with_capacity(k),
            above: Vec::with_capacity(k),
            cands: Vec::new(),
            hist: Vec::new(),
            nonfinite: false,
        }
    }

    /// Indices of the `k` largest magnitudes, ascending, into `self.idx`.
    fn select(&mut self, x: &[f64]) {
        let k = self.fmt.k;
        self.idx.clear();
        if k == x.len() {
            self.idx.extend(0..x.len() as u32);
            return;
        }
        if x.len() > SMALL_D && k * 8 <= x.len() && self.select_sampled(x) {
            return;
        }
        if self.nonfinite {
            return;
        }
        self.idx.clear();
        if x.len() <= SMALL_D && k <= SMALL_K {
            return self.select_few(x);
        }
        if x.len() <= SMALL_D {
            self.cands.clear();
            self.cands
                .extend(x.iter().enumerate().map(|(i, &v)| (key(v), i as u32)));
            self.cands.select_nth_unstable_by(k - 1, rank);
            self.idx.extend(self.cands[..k].iter().map(|c| c.1));
            self.idx.sort_unstable();
            return;
        }
        // Pass 1: histogram of the top magnitude bits.
        self.hist.clear();
        self.hist.resize(RADIX_BUCKETS, 0);
        for &v in x {
            self.hist[(key(v) >> RADIX_SHIFT) as usize] += 1;
        }
        let mut above = 0usize;
        let mut bucket = RADIX_BUCKETS - 1;
        loop {
            let h = self.hist[bucket] as usize;
            if above + h >= k {
                break;
            }
            above += h;
            bucket -= 1;
        }
        let need = k - above;
        // Pass 2: everything in higher buckets is kept; the threshold bucket
        // is selected exactly.
        self.above.clear();
        self.above.reserve(x.len());
        self.cands.clear();
        for (i, &v) in x.iter().enumerate() {
            let kv = key(v);
            let b = (kv >> RADIX_SHIFT) as usize;
            if b > bucket {
                self.above.push(i as u32);
            } else if b == bucket {
                self.cands.push((kv, i as u32));
            }
        }
        if need < self.cands.len() {
            self.cands.select_nth_unstable_by(need - 1, rank);
        }
        let chosen = &mut self.cands[..need];
        chosen.sort_unstable_by_key(|c| c.1);
        // Merge two ascending lists.
        let (mut a, mut c) = (0, 0);
        while a < self.above.len() || c < chosen.len() {
            let take_above =
                c == chosen.len() || (a < self.above.len() && self.above[a] < chosen[c].1);
            if take_above {
                self.idx.push(self.above[a]);
                a += 1;
            } else {
                self.idx.push(chosen[c].1);
                c += 1;
            }
        }
    }
}

impl TopK {
    /// [`TopK::select`] for `k ≤ SMALL_K`: one scan keeping the `k` best
    /// so far in rank order (O(d) compares for typical inputs, no
    /// allocation); the same set as the general selection.
    fn select_few(&mut self, x: &[f64]) {
        let k = self.fmt.k;
        let mut best = [(0u64, 0u32); SMALL_K];
        let mut len = 0;
        for (i, &v) in x.iter().enumerate() {
            let kv = key(v);
            // a later index ranks below an equal key, so equal is not better
            if len == k && kv <= best[k - 1].0 {
                continue;
            }
            let mut p = len.min(k - 1);
            while p > 0 && best[p - 1].0 < kv {
                best[p] = best[p - 1];
                p -= 1;
            }
            best[p] = (kv, i as u32);
            len = (len + 1).min(k);
        }
        self.idx.extend(best[..k].iter().map(|c| c.1));
        self.idx.sort_unstable();
    }

    /// One pass for sparse selections: a strided sample estimates a
    /// threshold that about 1.3 k magnitudes exceed; a branch-free pass
    /// collects those candidates, and only they are selected exactly. If
    /// the estimate was too high (fewer than k candidates) it returns false
    /// and the caller falls back to the radix path; the result is exact
    /// either way.
    fn select_sampled(&mut self, x: &[f64]) -> bool {
        let (d, k) = (x.len(), self.fmt.k);
        const SAMPLE: usize = 4096;
        let step = d / SAMPLE;
        self.cands.clear();
        self.cands
            .extend((0..SAMPLE).map(|j| (key(x[j * step]), j as u32)));
        // rank in the sample of the threshold, with a 30 % margin
        let want =
            ((k as f64 * 1.3 * SAMPLE as f64 / d as f64).ceil() as usize + 8).min(SAMPLE - 1);
        self.cands.select_nth_unstable_by(want, rank);
        let tau = self.cands[want].0;
        // candidates: every index whose key reaches tau, written branch-free
        if self.above.len() != d + 1 {
            self.above.clear();
            self.above.resize(d + 1, 0);
        }
        let mut n = 0usize;
        let mut bad = false;
        let above = self.above.as_mut_ptr();
        const EXP: u64 = 0x7FF0_0000_0000_0000;
        for (i, &v) in x.iter().enumerate() {
            // SAFETY: n <= i < d, and `above` holds d + 1 entries.
            unsafe { *above.add(n) = i as u32 };
            let kv = key(v);
            bad |= kv & EXP == EXP;
            n += (kv >= tau) as usize;
        }
        self.nonfinite = bad;
        if bad || n < k {
            return false;
        }
        self.cands.clear();
        self.cands
            .extend(self.above[..n].iter().map(|&i| (key(x[i as usize]), i)));
        if k < n {
            self.cands.select_nth_unstable_by(k - 1, rank);
        }
        self.idx.clear();
        self.idx.extend(self.cands[..k].iter().map(|c| c.1));
        self.idx.sort_unstable();
        true
    }
}

impl Compressor for TopK {
    fn id(&self) -> CodecId {
        CodecId::TopK
    }
    sparse_format_answers!();

    fn encode(&mut self, x: &[f64], _rng: &mut Rng, out: &mut [u8]) -> Result<(), EncodeError> {
        check_encode_args(self, x, out)?;
        let sampled = x.len() > SMALL_D && self.fmt.k * 8 <= x.len() && self.fmt.k < x.len();
        if !sampled {
            super::check_finite(x)?;
        }
        self.nonfinite = false;
        self.select(x);
        if self.nonfinite {
            // the one-pass selection saw it; nothing was written
            return super::check_finite(x);
        }
        self.fmt.write(x, &self.idx, out)
    }
}

/// rand-k: keeps `k` coordinates drawn uniformly without replacement,
/// unscaled (biased, contractive). `(r, φ) = (1, k/d)`.
#[derive(Debug, Clone)]
pub struct RandK {
    fmt: SparseFormat,
    perm: Vec<u32>,
    idx: Vec<u32>,
}

impl RandK {
    /// rand-k on `R^d`; `1 <= k <= d`.
    pub fn new(d: usize, k: usize, wire: WireFloat) -> Self {
        Self {
            fmt: SparseFormat::new(d, k, wire),
            perm: (0..d as u32).collect(),
            idx: Vec::with_capacity(k),
        }
    }
}

impl Compressor for RandK {
    fn id(&self) -> CodecId {
        CodecId::RandK
    }
    sparse_format_answers!();

    fn encode(&mut self, x: &[f64], rng: &mut Rng, out: &mut [u8]) -> Result<(), EncodeError> {
        check_encode_args(self, x, out)?;
        let d = self.fmt.d;
        // Partial Fisher–Yates on a persistent permutation: O(k) per call,
        // and the permutation stays valid from one call to the next.
        for j in 0..self.fmt.k {
            let r = rng.random_range(j..d);
            self.perm.swap(j, r);
        }
        self.idx.clear();
        self.idx.extend_from_slice(&self.perm[..self.fmt.k]);
        self.idx.sort_unstable();
        self.fmt.write(x, &self.idx, out)
    }
}
