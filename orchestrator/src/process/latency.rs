//! Latency figures: HdrHistogram interval logs (`.hlog`) and percentiles.

use anyhow::{Context as _, Result};
use hdrhistogram::Histogram;
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use serde::{Deserialize, Serialize};
use std::io::Write as _;
use std::path::Path;
use std::time::Duration;

/// Percentiles of one histogram, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Percentiles {
    /// From a histogram of nanoseconds.
    pub fn of(h: &Histogram<u64>) -> Self {
        let us = |q: f64| h.value_at_quantile(q) as f64 / 1000.0;
        Self {
            count: h.len(),
            p50_us: us(0.5),
            p90_us: us(0.9),
            p99_us: us(0.99),
            p999_us: us(0.999),
            max_us: h.max() as f64 / 1000.0,
        }
    }
}

/// Writes histograms of nanoseconds as one HdrHistogram V2 interval log,
/// one interval per entry, tagged.
pub fn write_hlog(
    path: &Path,
    what: &str,
    entries: &[(String, &Histogram<u64>, Duration)],
) -> Result<()> {
    let mut buf = Vec::new();
    {
        let mut ser = V2DeflateSerializer::new();
        let mut log = IntervalLogWriterBuilder::new()
            .add_comment(&format!(
                "cpsgd {what}; values in nanoseconds; one interval per tag"
            ))
            .with_start_time(std::time::SystemTime::now())
            .begin_log_with(&mut buf, &mut ser)
            .context("cannot start an interval log")?;
        for (tag, h, dur) in entries {
            let tag = Tag::new(tag).with_context(|| format!("bad tag {tag:?}"))?;
            log.write_histogram(h, Duration::ZERO, *dur, Some(tag))
                .map_err(|e| anyhow::anyhow!("cannot write a histogram: {e:?}"))?;
        }
    }
    let mut f =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    f.write_all(&buf)
        .with_context(|| format!("cannot write {}", path.display()))
}
