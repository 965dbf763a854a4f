//! Reads HdrHistogram V2 interval logs (`.hlog`, deflate-compressed,
//! base64) and merges their intervals into one histogram.

use anyhow::{Context as _, Result, anyhow};
use base64::Engine as _;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::Deserializer;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use std::path::Path;

/// Every interval of the log at `path` added up; `None` when the file does
/// not exist or holds no interval.
pub fn read_merged(path: &Path) -> Result<Option<Histogram<u64>>> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    merge(&bytes).with_context(|| format!("{}", path.display()))
}

/// Every interval of an interval log added up.
pub fn merge(log: &[u8]) -> Result<Option<Histogram<u64>>> {
    let mut de = Deserializer::new();
    let mut total: Option<Histogram<u64>> = None;
    for (i, entry) in IntervalLogIterator::new(log).enumerate() {
        let entry = entry.map_err(|e| anyhow!("entry {}: not an interval log: {e:?}", i + 1))?;
        let LogEntry::Interval(h) = entry else {
            continue;
        };
        let tag = h.tag().map_or("(untagged)", |t| t.as_str()).to_string();
        let raw = base64::engine::general_purpose::STANDARD
            .decode(h.encoded_histogram())
            .with_context(|| format!("interval {tag}: not base64"))?;
        let hist: Histogram<u64> = de
            .deserialize(&mut &raw[..])
            .map_err(|e| anyhow!("interval {tag}: not a histogram: {e:?}"))?;
        match &mut total {
            None => {
                let mut first = hist;
                first.auto(true);
                total = Some(first);
            }
            Some(t) => t
                .add(&hist)
                .map_err(|e| anyhow!("interval {tag}: cannot be added: {e:?}"))?,
        }
    }
    Ok(total)
}
