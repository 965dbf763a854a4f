//! The percentile axis of HdrHistogram's plots: a quantile `q` sits at
//! `log10(1 / (1 − q))`, so 0%, 90%, 99%, 99.9%, 99.99% are evenly spaced
//! ("nines"). Half a nine beyond 99.99% the axis ends at the maximum, so
//! the largest value recorded is on the plot too.

use hdrhistogram::Histogram;

/// Nines shown: the axis ends at 99.99%.
pub const MAX_NINES: u32 = 4;

/// Axis position of the maximum.
pub const MAX_X: f64 = MAX_NINES as f64 + 0.5;

/// Points per nine on a curve.
const STEPS_PER_NINE: u32 = 100;

/// Axis position of quantile `q`, clamped to `[0, MAX_NINES]`.
pub fn x_of_quantile(q: f64) -> f64 {
    if q.is_nan() || q <= 0.0 {
        return 0.0;
    }
    let x = -(1.0 - q).log10();
    if x.is_finite() {
        x.clamp(0.0, f64::from(MAX_NINES))
    } else {
        f64::from(MAX_NINES)
    }
}

/// Quantile at axis position `x`.
pub fn quantile_of_x(x: f64) -> f64 {
    1.0 - 10f64.powf(-x)
}

/// Label of the tick at `nines`: 0%, 90%, 99%, 99.9%, 99.99%.
pub fn tick_label(nines: u32) -> String {
    if nines == 0 {
        return "0%".to_string();
    }
    let decimals = nines.saturating_sub(2) as usize;
    format!("{:.*}%", decimals, 100.0 * quantile_of_x(f64::from(nines)))
}

/// Label of an axis position: the tick label at whole nines, else empty.
pub fn label_of_x(x: f64) -> String {
    if (x - MAX_X).abs() < 1e-9 {
        return "max".to_string();
    }
    let r = x.round();
    if (x - r).abs() < 1e-9 && (0.0..=f64::from(MAX_NINES)).contains(&r) {
        tick_label(r as u32)
    } else {
        String::new()
    }
}

/// The tick positions 0, 1, …, MAX_NINES and the maximum's.
pub fn ticks() -> Vec<f64> {
    let mut t: Vec<f64> = (0..=MAX_NINES).map(f64::from).collect();
    t.push(MAX_X);
    t
}

/// The percentile distribution of a histogram of nanoseconds: points
/// `(axis position, µs)` from 0% to 99.99%, then the maximum; empty for an
/// empty histogram.
pub fn curve(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    if h.is_empty() {
        return Vec::new();
    }
    let n = MAX_NINES * STEPS_PER_NINE;
    (0..=n)
        .map(|i| {
            let q = quantile_of_x(f64::from(i) / f64::from(STEPS_PER_NINE));
            (x_of_quantile(q), h.value_at_quantile(q) as f64 / 1000.0)
        })
        .chain([(MAX_X, h.max() as f64 / 1000.0)])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_map_to_nines() {
        assert_eq!(x_of_quantile(0.0), 0.0);
        assert!((x_of_quantile(0.9) - 1.0).abs() < 1e-12);
        assert!((x_of_quantile(0.99) - 2.0).abs() < 1e-12);
        assert!((x_of_quantile(0.999) - 3.0).abs() < 1e-9);
        assert!((x_of_quantile(0.9999) - 4.0).abs() < 1e-9);
        assert_eq!(x_of_quantile(1.0), 4.0, "clamped");
        assert_eq!(x_of_quantile(0.999_999_9), 4.0, "clamped");
        assert_eq!(x_of_quantile(-1.0), 0.0);
        assert_eq!(x_of_quantile(f64::NAN), 0.0);
        for x in [0.0, 0.5, 1.0, 2.5, 4.0] {
            assert!((x_of_quantile(quantile_of_x(x)) - x).abs() < 1e-9, "{x}");
        }
    }

    #[test]
    fn ticks_are_labelled_as_percentiles() {
        let labels: Vec<String> = ticks().into_iter().map(label_of_x).collect();
        assert_eq!(labels, ["0%", "90%", "99%", "99.9%", "99.99%", "max"]);
        assert_eq!(label_of_x(0.5), "");
        assert_eq!(label_of_x(5.0), "");
    }

    #[test]
    fn curves_are_monotone_and_in_microseconds() {
        let mut h = Histogram::<u64>::new(3).unwrap();
        for v in 1..=10_000u64 {
            h.record(v * 1000).unwrap();
        }
        let c = curve(&h);
        assert_eq!(c.len(), 402);
        assert_eq!(c[401], (MAX_X, h.max() as f64 / 1000.0));
        assert!((9_990.0..10_020.0).contains(&c[401].1), "{:?}", c[401]);
        assert_eq!(c[0].0, 0.0);
        assert!((c[400].0 - 4.0).abs() < 1e-9);
        assert!(c.windows(2).all(|w| w[0].1 <= w[1].1));
        let median = c[(std::f64::consts::LOG10_2 * 100.0) as usize].1; // q = 0.5
        assert!((4_900.0..5_100.0).contains(&median), "{median}");
        assert!(curve(&Histogram::<u64>::new(3).unwrap()).is_empty());
    }
}
