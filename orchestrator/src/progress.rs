//! Progress on stderr: one indicatif bar per experiment (rounds done of
//! total, rounds/s, ETA). Hidden when stderr is not a terminal, and with
//! `--quiet`.

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal as _;

/// The bars of one run.
#[derive(Debug, Clone)]
pub struct Bars {
    bars: Vec<ProgressBar>,
}

impl Bars {
    /// A bar per experiment name, each of `rounds` rounds.
    pub fn new(names: &[String], rounds: u64, quiet: bool) -> Self {
        let shown = !quiet && std::io::stderr().is_terminal();
        let multi = MultiProgress::with_draw_target(if shown {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        });
        let width = names.iter().map(|n| n.len()).max().unwrap_or(10).min(30);
        let style = ProgressStyle::with_template(&format!(
            "{{prefix:{width}}} [{{bar:30}}] {{pos:>8}}/{{len}} rounds  {{per_sec:>12}}  ETA {{eta:>4}}  {{msg}}"
        ))
        .expect("a valid template")
        .progress_chars("=> ");
        let bars = names
            .iter()
            .map(|n| {
                let b = multi.add(ProgressBar::new(rounds));
                b.set_style(style.clone());
                b.set_prefix(n.clone());
                b
            })
            .collect();
        Self { bars }
    }

    /// Bars that draw nothing.
    pub fn hidden(n: usize) -> Self {
        Self {
            bars: (0..n).map(|_| ProgressBar::hidden()).collect(),
        }
    }

    /// Experiment `i` has reached round `round`.
    #[inline]
    pub fn set(&self, i: usize, round: u64) {
        if let Some(b) = self.bars.get(i) {
            b.set_position(round);
        }
    }

    /// Experiment `i` ended with `status`.
    pub fn finish(&self, i: usize, status: &str) {
        if let Some(b) = self.bars.get(i) {
            b.set_message(status.to_string());
            b.abandon();
        }
    }
}
