//! The report of a run folder: SVG plots and one self-contained
//! `index.html`, drawn from the folder's files alone (`summary.json`,
//! `config.toml`, `<experiment>/trace.csv` and `.hlog`), so `cpsgd report
//! DIR` redraws exactly what `cpsgd run` drew. Output is deterministic:
//! the same folder gives byte-identical files.

mod accuracy;
mod budget;
mod chart;
mod format;
mod goal;
mod hlog;
mod html;
mod load;
mod markup;
mod percentile_axis;
mod phases;
mod plots;
mod seeds;
mod spread;
mod style;
mod svg;
pub mod sweep;
mod trace;

pub use load::{Run, load};

use crate::output::write_atomic;
use anyhow::Result;
use plots::ResidualAxis;
use std::path::{Path, PathBuf};

/// The page, in the run folder.
pub const INDEX: &str = "index.html";

/// The config as the user wrote it, comments included, in the run folder
/// (the resolved one is `config.toml`).
pub const WRITTEN_CONFIG: &str = "config.written.toml";

/// Reads the run folder `dir` and writes every plot and the page into it.
/// Returns the paths written, `index.html` last.
pub fn render(dir: &Path) -> Result<Vec<PathBuf>> {
    let run = load(dir)?;
    write(dir, &run)
}

/// Writes every plot of `run` and the page into `dir`; `index.html` last.
pub fn write(dir: &Path, run: &Run) -> Result<Vec<PathBuf>> {
    let mut figures: Vec<(&str, &str, String)> = Vec::new();
    if run.summary.has_test_accuracy() {
        figures.extend(accuracy_figures(run)?);
    }
    let residuals: Vec<(&str, &str, String)> = vec![
        (
            "residual_vs_round.svg",
            "The residual R_k = min over t ≤ k of r_t (log scale, solid) against the round, one colour per experiment: the paper's Fig. 1. The pale line of the same colour is the raw residual r_k, which R_k hides when it grows; a dot marks where R_k first falls below the target.",
            plots::residual(run, ResidualAxis::Round)?,
        ),
        (
            "residual_vs_bits.svg",
            "R_k (solid) and r_k (pale) against the cumulative nominal bits all agents sent (the paper's count; log scale, so round 0, before any bit, is not drawn): the paper's Fig. 2.",
            plots::residual(run, ResidualAxis::Bits)?,
        ),
        (
            "residual_vs_wire_bytes.svg",
            "R_k (solid) and r_k (pale) against the cumulative bytes all agents put on the wire, 40-byte headers included, counted once per broadcast (log scale).",
            plots::residual(run, ResidualAxis::WireBytes)?,
        ),
        (
            "residual_vs_time.svg",
            "R_k against seconds since round 0: measured by the process engine (real computation plus the modelled links of [network]), modelled by the in-process engine.",
            plots::residual(run, ResidualAxis::Time)?,
        ),
    ];
    // no x*, no residuals: the page leads with the test accuracy alone
    if run.summary.has_x_star() {
        figures.extend(residuals);
    }
    figures.extend([
        (
            "convergence.svg",
            "The consensus error (1/n) Σ_i ‖x_i − x̄‖² and ‖∇f(x̄)‖² at the mean iterate against the round (log scales), from trace.csv.",
            plots::convergence(run)?,
        ),
        (
            "bytes_per_round.svg",
            "Wire bytes each agent broadcasts per round, from the trace: Δwire_bytes / Δround / agents (a broadcast is counted once, however many neighbours receive it).",
            plots::bytes_per_round(run)?,
        ),
        (
            "latency.svg",
            "Latency percentile distributions, HdrHistogram style, up to 99.99% and then the maximum: round time merged over agents, message latency merged over directed edges; both panels share one latency range.",
            plots::latency(run)?,
        ),
        (
            "phases.svg",
            "Where an agent's round goes, per experiment: the median of each phase (gradient, encode, wait for the neighbours, decode, step) over every agent and round, stacked, with the median round as a tick (process engine, from phases.hlog). An in-process run times no phase on its own: its bars are the mean modelled round, and the figure says so.",
            phases::phases(run),
        ),
    ]);
    // networks that change: drawn only for a run that has them
    if run
        .summary
        .dynamics
        .as_ref()
        .is_some_and(|d| d.graph_changes.is_some())
    {
        figures.push((
            "edges_per_round.svg",
            "Edges up in each logged round (trace.csv's active_edges), one line per experiment: every experiment meets the same network, so the lines coincide. The graph changes from round to round (the time-varying topology and the link outages of the config).",
            plots::edges_per_round(run)?,
        ));
    }
    if run.summary.experiments.iter().any(|e| e.trigger.is_some()) {
        figures.push((
            "bits_saved.svg",
            "Nominal bits the event trigger saved, cumulative: the messages it suppressed (trace.csv's messages_skipped) times the nominal bits of one message. A suppressed message still costs its 40-byte header on the wire.",
            plots::bits_saved(run)?,
        ));
    }
    let mut written = Vec::new();
    for (file, _, svg) in &figures {
        let path = dir.join(file);
        write_atomic(&path, svg.as_bytes())?;
        written.push(path);
    }
    let captions: Vec<String> = figures
        .iter()
        .map(|(_, caption, _)| seeds::caption(&run.summary, caption))
        .collect();
    let refs: Vec<html::FigureRef<'_>> = figures
        .iter()
        .zip(&captions)
        .map(|((file, _, svg), caption)| html::FigureRef { file, caption, svg })
        .collect();
    let page = html::page(run, &refs);
    let path = dir.join(INDEX);
    write_atomic(&path, page.as_bytes())?;
    written.push(path);
    Ok(written)
}

/// A classifier's test accuracy figures, against the residual figures'
/// four axes.
fn accuracy_figures(run: &Run) -> Result<Vec<(&'static str, &'static str, String)>> {
    Ok(vec![
        (
            "accuracy_vs_round.svg",
            "Test accuracy at the mean iterate x̄ against the round, one colour per experiment; a dot marks where it first reaches the target of [report] target.",
            accuracy::test_accuracy(run, ResidualAxis::Round)?,
        ),
        (
            "accuracy_vs_bits.svg",
            "Test accuracy against the cumulative nominal bits all agents sent (log scale).",
            accuracy::test_accuracy(run, ResidualAxis::Bits)?,
        ),
        (
            "accuracy_vs_wire_bytes.svg",
            "Test accuracy against the cumulative bytes all agents put on the wire, headers included (log scale).",
            accuracy::test_accuracy(run, ResidualAxis::WireBytes)?,
        ),
        (
            "accuracy_vs_time.svg",
            "Test accuracy against seconds since round 0: measured by the process engine, modelled by the in-process engine.",
            accuracy::test_accuracy(run, ResidualAxis::Time)?,
        ),
    ])
}

#[cfg(test)]
mod parsed;
#[cfg(test)]
mod tests;
