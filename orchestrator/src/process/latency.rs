//! Latency figures: HdrHistogram interval logs (`.hlog`).

use anyhow::{Context as _, Result};
use hdrhistogram::Histogram;
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use std::io::Write as _;
use std::path::Path;
use std::time::Duration;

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
