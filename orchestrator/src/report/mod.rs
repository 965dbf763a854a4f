//! The report of a run folder: SVG plots and one self-contained
//! `index.html`, drawn from the folder's files alone (`summary.json`,
//! `config.toml`, `<experiment>/trace.csv` and `.hlog`), so `cpsgd report
//! DIR` redraws exactly what `cpsgd run` drew. Output is deterministic:
//! the same folder gives byte-identical files.

mod chart;
mod hlog;
mod html;
mod load;
mod percentile_axis;
mod plots;
pub mod sweep;

pub use load::{Run, load};

use crate::output::write_atomic;
use anyhow::Result;
use plots::ResidualAxis;
use std::path::{Path, PathBuf};

/// The page, in the run folder.
pub const INDEX: &str = "index.html";

/// Reads the run folder `dir` and writes every plot and the page into it.
/// Returns the paths written, `index.html` last.
pub fn render(dir: &Path) -> Result<Vec<PathBuf>> {
    let run = load(dir)?;
    write(dir, &run)
}

/// Writes every plot of `run` and the page into `dir`; `index.html` last.
pub fn write(dir: &Path, run: &Run) -> Result<Vec<PathBuf>> {
    let figures: [(&str, &str, String); 5] = [
        (
            "residual_vs_round.svg",
            "The residual R_k (log scale) against the round, one line per experiment: the paper's Fig. 1.",
            plots::residual(run, ResidualAxis::Round)?,
        ),
        (
            "residual_vs_bits.svg",
            "R_k against the cumulative nominal bits all agents sent (the paper's count): the paper's Fig. 2.",
            plots::residual(run, ResidualAxis::Bits)?,
        ),
        (
            "residual_vs_wire_bytes.svg",
            "R_k against the cumulative bytes all agents put on the wire, 40-byte headers included.",
            plots::residual(run, ResidualAxis::WireBytes)?,
        ),
        (
            "bytes_per_round.svg",
            "Wire bytes per agent per round, from the trace: Δwire_bytes / Δround / agents.",
            plots::bytes_per_round(run)?,
        ),
        (
            "latency.svg",
            "Latency percentile distributions, HdrHistogram style: round time merged over agents, message latency merged over directed edges.",
            plots::latency(run)?,
        ),
    ];
    let mut written = Vec::new();
    for (file, _, svg) in &figures {
        let path = dir.join(file);
        write_atomic(&path, svg.as_bytes())?;
        written.push(path);
    }
    let refs: Vec<html::FigureRef<'_>> = figures
        .iter()
        .map(|(file, caption, svg)| html::FigureRef { file, caption, svg })
        .collect();
    let page = html::page(run, &refs);
    let path = dir.join(INDEX);
    write_atomic(&path, page.as_bytes())?;
    written.push(path);
    Ok(written)
}

#[cfg(test)]
mod tests;
