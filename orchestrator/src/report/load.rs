//! Reads a run folder: `summary.json`, `config.toml`, every experiment's
//! `trace.csv` and, for the process engine, its `.hlog` files. Nothing
//! else is read. Missing or damaged experiment files are noted, not fatal:
//! a failed experiment still has its row on the page.

use super::hlog;
use crate::summary::{ExperimentSummary, Summary};
use anyhow::{Context as _, Result, bail};
use hdrhistogram::Histogram;
use serde_json::Value;
use shared::metrics::{TRACE_HEADER, TraceRow};
use std::path::Path;

/// Everything the report draws.
#[derive(Debug)]
pub struct Run {
    /// `summary.json`.
    pub summary: Summary,
    /// `config.toml`, when present.
    pub config: Option<String>,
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
        self.summary.engine == "processes"
    }
}

/// Reads the run folder `dir`. Fails only when `summary.json` is missing or
/// is not a summary.
pub fn load(dir: &Path) -> Result<Run> {
    let path = dir.join("summary.json");
    if !path.is_file() {
        bail!(
            "{} is not a run folder: it has no summary.json",
            dir.display()
        );
    }
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let summary = parse_summary(&text).with_context(|| format!("{}", path.display()))?;
    let config = std::fs::read_to_string(dir.join("config.toml")).ok();
    let experiments = summary
        .experiments
        .iter()
        .map(|e| load_experiment(dir, e, summary.engine == "processes"))
        .collect();
    Ok(Run {
        summary,
        config,
        experiments,
    })
}

/// Parses `summary.json`. `serde_json` writes a NaN or infinite float as
/// `null` (a failed experiment without a trace has NaN residuals), so the
/// plain float fields accept `null` here and read it back as NaN.
pub fn parse_summary(text: &str) -> Result<Summary> {
    let mut v: Value = serde_json::from_str(text).context("not valid JSON")?;
    let mut nulls: Vec<Vec<String>> = Vec::new();
    let patch = |nulls: &mut Vec<Vec<String>>, obj: &mut Value, keys: &[&str], at: &[String]| {
        if let Some(map) = obj.as_object_mut() {
            for k in keys {
                if map.get(*k).is_some_and(Value::is_null) {
                    map.insert((*k).to_string(), Value::from(0.0));
                    let mut p = at.to_vec();
                    p.push((*k).to_string());
                    nulls.push(p);
                }
            }
        }
    };
    patch(
        &mut nulls,
        &mut v,
        &[
            "f_star",
            "optimum_grad_norm",
            "target_residual",
            "wall_seconds",
        ],
        &[],
    );
    if let Some(g) = v.get_mut("graph") {
        patch(
            &mut nulls,
            g,
            &["laplacian_lambda2", "mixing_spectral_gap"],
            &["graph".into()],
        );
    }
    if let Some(xs) = v.get_mut("x_star").and_then(Value::as_array_mut) {
        for (i, x) in xs.iter_mut().enumerate() {
            if x.is_null() {
                *x = Value::from(0.0);
                nulls.push(vec!["x_star".into(), i.to_string()]);
            }
        }
    }
    if let Some(es) = v.get_mut("experiments").and_then(Value::as_array_mut) {
        for (i, e) in es.iter_mut().enumerate() {
            patch(
                &mut nulls,
                e,
                &["final_residual", "min_residual", "wall_seconds"],
                &["experiments".into(), i.to_string()],
            );
        }
    }
    let mut s: Summary = serde_json::from_value(v).context("not a cpsgd summary")?;
    for p in nulls {
        let p: Vec<&str> = p.iter().map(String::as_str).collect();
        match p.as_slice() {
            ["f_star"] => s.f_star = f64::NAN,
            ["optimum_grad_norm"] => s.optimum_grad_norm = f64::NAN,
            ["target_residual"] => s.target_residual = f64::NAN,
            ["wall_seconds"] => s.wall_seconds = f64::NAN,
            ["graph", "laplacian_lambda2"] => s.graph.laplacian_lambda2 = f64::NAN,
            ["graph", "mixing_spectral_gap"] => s.graph.mixing_spectral_gap = f64::NAN,
            ["x_star", i] => set_nan(s.x_star.get_mut(index(i))),
            ["experiments", i, field] => {
                if let Some(e) = s.experiments.get_mut(index(i)) {
                    match *field {
                        "final_residual" => e.final_residual = f64::NAN,
                        "min_residual" => e.min_residual = f64::NAN,
                        _ => e.wall_seconds = f64::NAN,
                    }
                }
            }
            _ => {}
        }
    }
    Ok(s)
}

fn index(s: &str) -> usize {
    s.parse().unwrap_or(usize::MAX)
}

fn set_nan(x: Option<&mut f64>) {
    if let Some(x) = x {
        *x = f64::NAN;
    }
}

fn load_experiment(dir: &Path, e: &ExperimentSummary, processes: bool) -> Experiment {
    let folder = dir.join(&e.name);
    let mut notes = Vec::new();
    let trace = match std::fs::read_to_string(folder.join("trace.csv")) {
        Ok(text) => parse_trace(&text, &mut notes),
        Err(_) => {
            notes.push("no trace.csv".to_string());
            Vec::new()
        }
    };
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
    }
}

/// The rows of a `trace.csv`; a wrong header or a row that does not parse
/// (a half-written last line of an interrupted run) is noted and skipped.
pub fn parse_trace(text: &str, notes: &mut Vec<String>) -> Vec<TraceRow> {
    let mut lines = text.lines();
    match lines.next() {
        Some(h) if h.trim_end() == TRACE_HEADER => {}
        _ => {
            notes.push("trace.csv does not start with the trace header".to_string());
            return Vec::new();
        }
    }
    let mut rows = Vec::new();
    let mut bad = 0usize;
    for line in lines.filter(|l| !l.trim().is_empty()) {
        match TraceRow::parse(line) {
            Ok(r) => rows.push(r),
            Err(_) => bad += 1,
        }
    }
    if bad > 0 {
        notes.push(format!("trace.csv: skipped {bad} rows that do not parse"));
    }
    rows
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
