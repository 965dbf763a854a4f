//! What one agent measures: the figures and their record are shared's
//! ([`shared::telemetry::stats`]); the peak memory is read here.

pub use shared::telemetry::stats::AgentStats;

/// Peak resident set size of this process, KiB: `VmHWM` of
/// `/proc/self/status`. (`getrusage`'s maximum survives `exec`, so in an
/// agent it would report the orchestrator it was forked from.) Read at the
/// end of an experiment, outside the round loop.
pub fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        })
        .unwrap_or(0)
}
