//! A run repeated over seeds, as read: every experiment's curves are the
//! median across its seeds' traces (`<experiment>/seed-<s>/trace.csv`) at
//! each logged round, with the smallest and largest seed's value beside it
//! for the band.

use super::trace::parse_trace;
use crate::output::seed_folder;
use crate::summary::ExperimentSummary;
use shared::metrics::TraceRow;
use std::path::Path;

/// Column-wise spread of several seeds' traces, row by row.
#[derive(Debug, Clone)]
pub struct TraceSpread {
    /// Seeds with a trace.
    pub seeds: usize,
    /// The smallest value of every column at every row.
    pub min: Vec<TraceRow>,
    /// The largest.
    pub max: Vec<TraceRow>,
}

/// Reads every seed's trace of experiment `e` from `folder` and returns
/// the median trace and the spread; `None` when `e` has no seeds or no
/// seed's trace could be read. What is missing is noted.
pub fn load(
    folder: &Path,
    e: &ExperimentSummary,
    notes: &mut Vec<String>,
) -> Option<(Vec<TraceRow>, TraceSpread)> {
    if e.seeds.is_empty() {
        return None;
    }
    let mut traces = Vec::new();
    for s in &e.seeds {
        let path = folder.join(seed_folder(s.seed)).join("trace.csv");
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                let mut mine = Vec::new();
                let rows = parse_trace(&text, &mut mine);
                notes.extend(mine.into_iter().map(|n| format!("seed {}: {n}", s.seed)));
                traces.push(rows);
            }
            Err(_) => notes.push(format!("seed {}: no trace.csv", s.seed)),
        }
    }
    if traces.is_empty() {
        // nothing to take a median of: the first seed's own trace is drawn
        notes.push("no seed's trace.csv: the curves are the first seed's".to_string());
        return None;
    }
    let longest = traces.iter().map(Vec::len).max().unwrap_or(0);
    let short = traces.iter().filter(|t| t.len() < longest).count();
    if short > 0 {
        notes.push(format!(
            "{short} of {} seeds' traces end early: later rows are over the seeds that have them",
            traces.len()
        ));
    }
    let (median, min, max) = across(&traces);
    Some((
        median,
        TraceSpread {
            seeds: traces.len(),
            min,
            max,
        },
    ))
}

/// The median, smallest and largest of every column at every row index,
/// over the traces long enough to have that row (non-finite values left
/// out; a median of an even count is the mean of the middle two, rounded
/// down for whole-number columns).
pub fn across(traces: &[Vec<TraceRow>]) -> (Vec<TraceRow>, Vec<TraceRow>, Vec<TraceRow>) {
    let longest = traces.iter().map(Vec::len).max().unwrap_or(0);
    let (mut med, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..longest {
        let rows: Vec<&TraceRow> = traces.iter().filter_map(|t| t.get(i)).collect();
        let f = |g: fn(&TraceRow) -> f64| {
            let mut v: Vec<f64> = rows
                .iter()
                .map(|r| g(r))
                .filter(|x| x.is_finite())
                .collect();
            v.sort_by(f64::total_cmp);
            match v.len() {
                0 => [f64::NAN; 3],
                n if n % 2 == 1 => [v[n / 2], v[0], v[n - 1]],
                n => [(v[n / 2 - 1] + v[n / 2]) / 2.0, v[0], v[n - 1]],
            }
        };
        let u = |g: fn(&TraceRow) -> u64| median_u64(rows.iter().map(|r| g(r)).collect());
        let round = u(|r| r.round);
        let residual = f(|r| r.residual);
        let min_residual = f(|r| r.min_residual);
        let consensus = f(|r| r.consensus_error);
        let grad = f(|r| r.grad_norm_sq);
        let sub = f(|r| r.suboptimality);
        let bits = u(|r| r.bits);
        let wire = u(|r| r.wire_bytes);
        let time = f(|r| r.time_s);
        let train = f(|r| r.train_loss);
        // a median over the seeds that have it (all, or none)
        let test_loss =
            f(|r| r.test_loss.unwrap_or(f64::NAN)).map(|v| Some(v).filter(|v| !v.is_nan()));
        let accuracy =
            f(|r| r.test_accuracy.unwrap_or(f64::NAN)).map(|v| Some(v).filter(|v| !v.is_nan()));
        // an older trace lacks the dynamics columns: none in the median
        let opt = |g: fn(&TraceRow) -> Option<u64>| {
            let v: Option<Vec<u64>> = rows.iter().map(|r| g(r)).collect();
            match v {
                Some(v) => median_u64(v).map(Some),
                None => [None; 3],
            }
        };
        let edges = opt(|r| r.active_edges);
        let skipped = opt(|r| r.messages_skipped);
        for (k, out) in [&mut med, &mut lo, &mut hi].into_iter().enumerate() {
            out.push(TraceRow {
                round: round[k],
                residual: residual[k],
                min_residual: min_residual[k],
                consensus_error: consensus[k],
                grad_norm_sq: grad[k],
                suboptimality: sub[k],
                bits: bits[k],
                wire_bytes: wire[k],
                time_s: time[k],
                active_edges: edges[k],
                messages_skipped: skipped[k],
                train_loss: train[k],
                test_loss: test_loss[k],
                test_accuracy: accuracy[k],
            });
        }
    }
    (med, lo, hi)
}

/// Median (the lower middle's midpoint with its upper neighbour, in
/// integers), smallest and largest of `v`, not empty.
fn median_u64(mut v: Vec<u64>) -> [u64; 3] {
    v.sort_unstable();
    let n = v.len();
    let m = if n % 2 == 1 {
        v[n / 2]
    } else {
        v[n / 2 - 1] + (v[n / 2] - v[n / 2 - 1]) / 2
    };
    [m, v[0], v[n - 1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(round: u64, r: f64, bits: u64) -> TraceRow {
        TraceRow {
            round,
            residual: r,
            min_residual: r,
            consensus_error: r,
            grad_norm_sq: r,
            suboptimality: r,
            bits,
            wire_bytes: bits,
            time_s: r,
            active_edges: None,
            messages_skipped: None,
            train_loss: 0.0,
            test_loss: None,
            test_accuracy: None,
        }
    }

    #[test]
    fn medians_and_extremes_are_taken_per_row() {
        let a = vec![row(0, 1.0, 10), row(1, 4.0, 20)];
        let b = vec![row(0, 3.0, 10), row(1, f64::NAN, 30)];
        let c = vec![row(0, 2.0, 10)];
        let (med, lo, hi) = across(&[a, b, c]);
        assert_eq!(med.len(), 2);
        assert_eq!(
            (med[0].residual, lo[0].residual, hi[0].residual),
            (2.0, 1.0, 3.0)
        );
        // row 1: two traces have it, one of them NaN there
        assert_eq!(
            (med[1].residual, lo[1].residual, hi[1].residual),
            (4.0, 4.0, 4.0)
        );
        assert_eq!((med[1].bits, lo[1].bits, hi[1].bits), (25, 20, 30));
        assert!(across(&[]).0.is_empty());
    }
}
