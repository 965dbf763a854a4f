//! The equal-budget table: the `R_K` each experiment had reached when all
//! agents together had sent a given number of nominal bits, or of wire
//! bytes, for a few budgets every finished experiment spent in full. It
//! answers "for the same traffic, who gets closer to x*?" where the
//! rounds-to-target columns only say who crossed one line first.

use super::format::{sci, thousands};
use super::load::Run;
use maud::{Markup, html};
use shared::metrics::TraceRow;

/// What a budget counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spend {
    /// Cumulative nominal bits.
    Bits,
    /// Cumulative wire bytes, headers included.
    WireBytes,
}

impl Spend {
    fn of(self, r: &TraceRow) -> u64 {
        match self {
            Spend::Bits => r.bits,
            Spend::WireBytes => r.wire_bytes,
        }
    }

    fn words(self) -> &'static str {
        match self {
            Spend::Bits => "nominal bits",
            Spend::WireBytes => "wire bytes",
        }
    }
}

/// `R_K` within `budget`: the running minimum at the last logged round
/// that had spent at most `budget`, and that round. `None` when the trace
/// never got as far as the budget (the experiment stopped before), so
/// a short run is not credited with what it did not spend.
#[cfg(test)]
pub fn at_budget(trace: &[TraceRow], spend: Spend, budget: u64) -> Option<(f64, u64)> {
    at_budget_of(trace, spend, budget, Measure::Residual)
}

/// What the table compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Measure {
    /// `R_K`, lower is better.
    Residual,
    /// A classifier's test accuracy at `x̄`, higher is better.
    TestAccuracy,
}

impl Measure {
    fn of(self, r: &TraceRow) -> f64 {
        match self {
            Measure::Residual => r.min_residual,
            Measure::TestAccuracy => r.test_accuracy.unwrap_or(f64::NAN),
        }
    }

    /// `a` better than `b`.
    fn better(self, a: f64, b: f64) -> bool {
        match self {
            Measure::Residual => a < b,
            Measure::TestAccuracy => a > b,
        }
    }

    fn text(self, v: f64) -> String {
        match self {
            Measure::Residual => sci(v),
            Measure::TestAccuracy => format!("{v:.4}"),
        }
    }
}

/// [`at_budget`] of `measure`.
fn at_budget_of(
    trace: &[TraceRow],
    spend: Spend,
    budget: u64,
    measure: Measure,
) -> Option<(f64, u64)> {
    let last = trace.last()?;
    if spend.of(last) < budget {
        return None;
    }
    trace
        .iter()
        .take_while(|r| spend.of(r) <= budget)
        .last()
        .map(|r| (measure.of(r), r.round))
}

/// `v` rounded down to two significant digits: a budget that reads
/// plainly and stays within what was spent.
fn round_down(v: u64) -> u64 {
    if v < 100 {
        return v;
    }
    let scale = 10u64.pow(v.ilog10() - 1);
    v / scale * scale
}

/// Three budgets, 1/100, 1/10 and all of the least any finished
/// experiment spent (each rounded down to two digits), distinct and
/// positive; empty when no finished experiment spent anything.
pub fn budgets(spent: impl Iterator<Item = u64>) -> Vec<u64> {
    let Some(least) = spent.filter(|&s| s > 0).min() else {
        return Vec::new();
    };
    let mut out: Vec<u64> = [least / 100, least / 10, least]
        .into_iter()
        .map(round_down)
        .filter(|&b| b > 0)
        .collect();
    out.dedup();
    out
}

/// The section of the page: one table per kind of budget; empty when no
/// finished experiment spent anything.
pub fn section(run: &Run) -> Markup {
    let finished = || {
        run.experiments
            .iter()
            .filter(|e| e.summary.status.finished())
            .filter_map(|e| e.trace.last())
    };
    let plans: Vec<(Spend, Vec<u64>)> = [Spend::Bits, Spend::WireBytes]
        .into_iter()
        .map(|s| (s, budgets(finished().map(|r| s.of(r)))))
        .filter(|(_, b)| !b.is_empty())
        .collect();
    if plans.is_empty() {
        return html! {};
    }
    let measure = if run.summary.has_test_accuracy() {
        Measure::TestAccuracy
    } else {
        Measure::Residual
    };
    let best = match measure {
        Measure::Residual => "the lowest",
        Measure::TestAccuracy => "the highest",
    };
    html! {
        section #budget {
            h2 { "At equal budgets" }
            p {
                @match measure {
                    Measure::Residual => { "R" sub { "K" } " = min r" sub { "k" } },
                    Measure::TestAccuracy => "The test accuracy at x̄",
                }
                " each experiment had reached once all agents together had sent the budget, at its last \
                 logged round within it (the round below); " (best) " of each column in bold. The budgets \
                 are 1/100, 1/10 and all of the least that any finished experiment sent, so every finished \
                 experiment has a value; — for one that stopped before."
            }
            @for (spend, bs) in &plans {
                (table(run, *spend, bs, measure))
            }
        }
    }
}

/// The best value of every column of `cells` (`NaN` where none is
/// finite).
fn best_of_columns(
    cells: &[Vec<Option<(f64, u64)>>],
    columns: usize,
    measure: Measure,
) -> Vec<f64> {
    (0..columns)
        .map(|c| {
            cells
                .iter()
                .filter_map(|row| row[c].map(|v| v.0))
                .filter(|v| v.is_finite())
                .fold(f64::NAN, |best, v| {
                    if best.is_nan() || measure.better(v, best) {
                        v
                    } else {
                        best
                    }
                })
        })
        .collect()
}

fn table(run: &Run, spend: Spend, budgets: &[u64], measure: Measure) -> Markup {
    let cells: Vec<Vec<Option<(f64, u64)>>> = run
        .experiments
        .iter()
        .map(|e| {
            budgets
                .iter()
                .map(|&b| at_budget_of(&e.trace, spend, b, measure))
                .collect()
        })
        .collect();
    let best = best_of_columns(&cells, budgets.len(), measure);
    html! {
        div.scroll { table {
            thead { tr {
                th { "experiment" }
                @for b in budgets { th.num { (thousands(*b)) " " (spend.words()) } }
            } }
            tbody {
                @for (e, row) in run.experiments.iter().zip(&cells) {
                    tr {
                        td.name { strong { (e.summary.name) } " " span.err { (e.summary.compressor.label()) } }
                        @for (c, cell) in row.iter().enumerate() {
                            @match cell {
                                Some((r, round)) => td.num {
                                    @if r.to_bits() == best[c].to_bits() {
                                        strong { (measure.text(*r)) }
                                    } @else {
                                        (measure.text(*r))
                                    }
                                    div.err { "round " (thousands(*round)) }
                                },
                                None => td.num { "—" },
                            }
                        }
                    }
                }
            }
        } }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(round: u64, min_residual: f64, bits: u64) -> TraceRow {
        TraceRow {
            round,
            residual: min_residual,
            min_residual,
            consensus_error: 0.0,
            grad_norm_sq: 0.0,
            suboptimality: 0.0,
            bits,
            wire_bytes: bits / 8 + 40 * round,
            time_s: 0.0,
            active_edges: None,
            messages_skipped: None,
            train_loss: 0.0,
            test_loss: None,
            test_accuracy: None,
        }
    }

    #[test]
    fn the_residual_at_a_budget_is_the_last_row_within_it() {
        let t = [
            row(0, 9.0, 0),
            row(1, 5.0, 100),
            row(2, 3.0, 200),
            row(3, 1.0, 300),
        ];
        assert_eq!(at_budget(&t, Spend::Bits, 250), Some((3.0, 2)));
        assert_eq!(at_budget(&t, Spend::Bits, 200), Some((3.0, 2)));
        assert_eq!(at_budget(&t, Spend::Bits, 300), Some((1.0, 3)));
        assert_eq!(at_budget(&t, Spend::Bits, 50), Some((9.0, 0)));
        // a run that stopped before the budget gets no value
        assert_eq!(at_budget(&t, Spend::Bits, 301), None);
        assert_eq!(at_budget(&[], Spend::Bits, 1), None);
        // wire bytes: 52, 105, 157 at rounds 1..3
        assert_eq!(at_budget(&t, Spend::WireBytes, 100), Some((5.0, 1)));
    }

    #[test]
    fn budgets_are_fractions_of_the_least_spent_in_two_digits() {
        assert_eq!(
            budgets([432_000, 1_296_000].into_iter()),
            [4_300, 43_000, 430_000]
        );
        assert_eq!(budgets([0, 0].into_iter()), Vec::<u64>::new());
        assert_eq!(budgets([5].into_iter()), [5]);
        assert_eq!(budgets([150].into_iter()), [1, 15, 150]);
        assert_eq!(round_down(98_765), 98_000);
    }
}
