//! Reads a run folder: `summary.json` (with `x_star.csv` when it names
//! it), `config.toml`, `config.written.toml`, every experiment's
//! `trace.csv` and, for the process engine, its `.hlog` files. Nothing
//! else is read. Missing or damaged experiment files are noted, not fatal:
//! a failed experiment still has its row on the page.

use super::hlog;
use super::trace::parse_trace;
use crate::summary::{Engine, ExperimentSummary, Summary};
use anyhow::{Result, bail};
use hdrhistogram::Histogram;
use shared::metrics::TraceRow;
use std::path::Path;

/// Everything the report draws.
#[derive(Debug)]
pub struct Run {
    /// `summary.json`.
    pub summary: Summary,
    /// `config.toml`, when present.
    pub config: Option<String>,
    /// `config.written.toml`, when present: the config as written.
    pub written: Option<String>,
    /// One entry per experiment of the summary, in its order.
    pub experiments: Vec<Experiment>,
}

/// One experiment's files.
#[derive(Debug)]
pub struct Experiment {
    /// Its entry in the summary.
    pub summary: ExperimentSummary,
    /// Rows of `trace.csv` that parsed, in file order.
    pub trace: Vec<TraceRow>,
    /// Merged latency histograms (process engine), ns.
    pub latency: Option<LatencyHistograms>,
    /// What was missing or damaged.
    pub notes: Vec<String>,
    /// For a run over seeds, the smallest and largest seed's values of
    /// `trace`, which is then the median across the seeds.
    pub spread: Option<super::spread::TraceSpread>,
}

/// Latency histograms of one experiment, ns.
#[derive(Debug)]
pub struct LatencyHistograms {
    /// `round_time.hlog`, merged over agents.
    pub round_time: Histogram<u64>,
    /// `message.hlog`, merged over directed edges.
    pub message: Histogram<u64>,
}

impl Run {
    /// True when the run folder is from the process engine.
    pub fn has_process_engine(&self) -> bool {
        self.summary.engine == Engine::Processes
    }
}

/// Reads the run folder `dir`. Fails only when `summary.json` is missing or
/// is not a summary, or names an `x*` file that cannot be read.
pub fn load(dir: &Path) -> Result<Run> {
    if !dir.join(crate::summary::SUMMARY_FILE).is_file() {
        bail!(
            "{} is not a run folder: it has no summary.json",
            dir.display()
        );
    }
    let summary = crate::summary::read(dir)?;
    let config = std::fs::read_to_string(dir.join("config.toml")).ok();
    let written = std::fs::read_to_string(dir.join(super::WRITTEN_CONFIG)).ok();
    let experiments = summary
        .experiments
        .iter()
        .map(|e| load_experiment(dir, e, summary.engine == Engine::Processes))
        .collect();
    Ok(Run {
        summary,
        config,
        written,
        experiments,
    })
}

fn load_experiment(dir: &Path, e: &ExperimentSummary, processes: bool) -> Experiment {
    let folder = dir.join(&e.name);
    let mut notes = Vec::new();
    let mut trace = match std::fs::read_to_string(folder.join("trace.csv")) {
        Ok(text) => parse_trace(&text, &mut notes),
        Err(_) => {
            notes.push("no trace.csv".to_string());
            Vec::new()
        }
    };
    let spread = super::spread::load(&folder, e, &mut notes).map(|(median, spread)| {
        trace = median;
        spread
    });
    let latency = if processes {
        match load_latency(&folder) {
            Ok(Some(l)) => Some(l),
            Ok(None) => {
                notes.push("no latency histograms".to_string());
                None
            }
            Err(err) => {
                notes.push(format!("latency histograms unreadable: {err:#}"));
                None
            }
        }
    } else {
        None
    };
    Experiment {
        summary: e.clone(),
        trace,
        latency,
        notes,
        spread,
    }
}

fn load_latency(folder: &Path) -> Result<Option<LatencyHistograms>> {
    let round_time = hlog::read_merged(&folder.join("round_time.hlog"))?;
    let message = hlog::read_merged(&folder.join("message.hlog"))?;
    Ok(match (round_time, message) {
        (Some(round_time), Some(message)) => Some(LatencyHistograms {
            round_time,
            message,
        }),
        _ => None,
    })
}
