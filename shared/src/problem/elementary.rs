//! `exp` and `ln` for the loss kernels: branch-free, so the compiler
//! vectorizes `exp` across a block of samples, and built only from IEEE
//! operations (add, multiply, fused multiply-add, division, bit moves), so
//! they give the same bits on every CPU and every code path, unlike the
//! platform's libm, which picks an implementation by CPU at load time.
//! Both are within one ulp of the exact value (tested against libm).

/// `ln 2` split so that `n · LN2_HI` needs no rounding inside a fused
/// multiply-add and `LN2_HI + LN2_LO` is `ln 2` to 2^-106.
const LN2_HI: f64 = std::f64::consts::LN_2;
const LN2_LO: f64 = 2.319_046_813_846_299_6e-17;
/// `1.5 · 2^52`: adding it rounds a float of magnitude below 2^51 to an
/// integer, which then sits in the low mantissa bits.
const ROUND_SHIFT: f64 = 6_755_399_441_055_744.0;

/// `1/k!` for `k = 0..=13`: Taylor's series of `e^r`, `|r| ≤ ln2/2`, to
/// below 2^-57 relative.
const EXP_TAYLOR: [f64; 14] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5_040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
];

/// `e^x` for `x ≤ 0` (NaN stays NaN): all the logistic loss needs, as
/// `e^{−|t|}`. Subnormal results are rounded once, like libm's; below
/// about −745.1 the result is 0.
#[inline(always)]
pub(super) fn exp_nonpositive(x: f64) -> f64 {
    let mut v = [x];
    exp_nonpositive_lanes(&mut v, 1);
    v[0]
}

/// [`exp_nonpositive`] of `x[..n]`, in place. Each step runs over all `n`
/// lanes before the next, so the vectors' dependency chains (the
/// polynomial is 13 multiply-adds deep) overlap; every lane goes through
/// the same operations as the scalar function, so gives the same bits.
#[inline(always)]
pub(super) fn exp_nonpositive_lanes<const N: usize>(x: &mut [f64; N], n: usize) {
    // −746 · log₂e rounds to −1076: every result below it is 0 anyway
    for v in &mut x[..n] {
        *v = if *v < -746.0 { -746.0 } else { *v };
    }
    // k = round(x / ln 2), r = x − k ln 2 with |r| ≤ ln2/2
    let mut shifted = [0.0; N];
    for (s, &v) in shifted[..n].iter_mut().zip(&x[..n]) {
        *s = v.mul_add(std::f64::consts::LOG2_E, ROUND_SHIFT);
    }
    let mut r = [0.0; N];
    for ((r, &s), &v) in r[..n].iter_mut().zip(&shifted[..n]).zip(&x[..n]) {
        let k = s - ROUND_SHIFT;
        *r = (-k).mul_add(LN2_HI, v);
        *r = (-k).mul_add(LN2_LO, *r);
    }
    let mut p = [EXP_TAYLOR[13]; N];
    for &c in EXP_TAYLOR[..13].iter().rev() {
        for (p, &r) in p[..n].iter_mut().zip(&r[..n]) {
            *p = p.mul_add(r, c);
        }
    }
    // 2^k as two normal halves, so a subnormal result is rounded only once
    let pow2 = |e: i64| f64::from_bits(((e + 1023) as u64) << 52);
    for ((v, &p), &s) in x[..n].iter_mut().zip(&p[..n]).zip(&shifted[..n]) {
        let k = s.to_bits() as i64 - ROUND_SHIFT.to_bits() as i64;
        let k1 = k >> 1;
        *v = p * pow2(k1) * pow2(k - k1);
    }
}

/// `ln x` for normal, finite `x > 0`.
#[cfg(test)]
pub(super) fn ln(x: f64) -> f64 {
    ln_scaled(x, 0)
}

/// `ln(x · 2^scale)` for normal, finite `x > 0`, without forming the
/// product (which may overflow).
#[inline(always)]
pub(super) fn ln_scaled(x: f64, scale: i64) -> f64 {
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023 + scale;
    let mut m = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    // ln(1 + f) = 2 atanh(s), s = f / (2 + f), |s| ≤ 0.1716: the series
    // 2s + s·R(s²) to below 2^-60, in the rounding-friendly form
    // f − (f²/2 − s (f²/2 + R))
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let mut r: f64 = 2.0 / 23.0;
    for k in (1..=10).rev() {
        r = r.mul_add(z, 2.0 / (2 * k + 1) as f64);
    }
    let r = r * z;
    let hfsq = 0.5 * f * f;
    let ln_m = f - s.mul_add(-(hfsq + r), hfsq);
    let e = e as f64;
    e.mul_add(LN2_HI, e.mul_add(LN2_LO, ln_m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{self, Purpose};

    /// Distance in units in the last place.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn exp_is_within_one_ulp_of_libm() {
        let mut r = rng::stream(1, 0, Purpose::Data);
        let mut worst = 0;
        for i in 0..200_000 {
            let x = match i % 3 {
                0 => -rng::uniform01(&mut r) * 40.0,
                1 => -rng::uniform01(&mut r) * 745.0,
                _ => -rng::uniform01(&mut r) * 1e-6,
            };
            let (a, b) = (exp_nonpositive(x), x.exp());
            worst = worst.max(ulps(a, b));
            assert!(ulps(a, b) <= 1, "exp({x:e}) = {a:e}, libm {b:e}");
        }
        // libm is not always correctly rounded either; both within an ulp
        assert!(worst <= 1);
    }

    #[test]
    fn exp_edges() {
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert_eq!(exp_nonpositive(-0.0), 1.0);
        assert_eq!(exp_nonpositive(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp_nonpositive(-746.0), 0.0);
        assert_eq!(exp_nonpositive(-1e300), 0.0);
        assert!(exp_nonpositive(f64::NAN).is_nan());
        // the subnormal range, rounded once
        for x in [-708.5, -720.0, -740.0, -745.0, -745.13] {
            assert!(ulps(exp_nonpositive(x), x.exp()) <= 1, "{x}");
        }
        assert_eq!(exp_nonpositive(-1.0), std::f64::consts::E.recip());
    }

    #[test]
    fn ln_is_within_one_ulp_of_libm() {
        let mut r = rng::stream(2, 0, Purpose::Data);
        for i in 0..200_000 {
            let x = match i % 4 {
                0 => 1.0 + rng::uniform01(&mut r),
                1 => 0.5 + rng::uniform01(&mut r),
                2 => (rng::uniform01(&mut r) * 1400.0 - 700.0).exp(),
                _ => 1.0 + rng::uniform01(&mut r) * 1e-9,
            };
            let (a, b) = (ln(x), x.ln());
            assert!(ulps(a, b) <= 1, "ln({x:e}) = {a:e}, libm {b:e}");
        }
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(2.0), std::f64::consts::LN_2);
        assert!(ulps(ln(f64::MAX), f64::MAX.ln()) <= 1);
        assert!(ulps(ln(f64::MIN_POSITIVE), f64::MIN_POSITIVE.ln()) <= 1);
        // beyond f64's range: ln(1.5 · 2^3000)
        let want = 1.5f64.ln() + 3000.0 * std::f64::consts::LN_2;
        assert!(ulps(ln_scaled(1.5, 3000), want) <= 1);
    }
}
