//! How the report writes numbers: thousands separators, scientific and
//! fixed notation, a dash for what is not a number.

/// `1234567` as `1,234,567`.
pub fn thousands(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// `v` as `1.234e-1`; `—` for NaN.
pub fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3e}")
    } else if v.is_nan() {
        "—".to_string()
    } else {
        format!("{v}")
    }
}

/// `v` with `decimals` decimals; `—` when not finite.
pub fn fixed(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "—".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_plainly() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(115_344), "115,344");
        assert_eq!(thousands(1_234_567), "1,234,567");
        assert_eq!(sci(f64::NAN), "—");
        assert_eq!(sci(0.2234), "2.234e-1");
        assert_eq!(fixed(f64::INFINITY, 1), "—");
    }
}
