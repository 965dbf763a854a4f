//! The equal-budget table: the `R_K` each experiment had reached when all
//! agents together had sent a given number of nominal bits, or of wire
//! bytes, for a few budgets every finished experiment spent in full. It
//! answers "for the same traffic, who gets closer to x*?" where the
//! rounds-to-target columns only say who crossed one line first.

use super::escape::escape;
use super::format::{sci, thousands};
use super::load::Run;
use shared::metrics::TraceRow;
use std::fmt::Write as _;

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
pub fn section(run: &Run) -> String {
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
        return String::new();
    }
    let measure = if run.summary.has_test_accuracy() {
        Measure::TestAccuracy
    } else {
        Measure::Residual
    };
    let (what, best) = match measure {
        Measure::Residual => ("R<sub>K</sub> = min r<sub>k</sub>", "the lowest"),
        Measure::TestAccuracy => ("The test accuracy at x̄", "the highest"),
    };
    let mut out = format!(
        "<section id=\"budget\"><h2>At equal budgets</h2><p>{what} each experiment had \
         reached once all agents together had sent the budget, at its last logged round within it (the round \
         below); {best} of each column in bold. The budgets are 1/100, 1/10 and all of the least that any \
         finished experiment sent, so every finished experiment has a value; — for one that stopped before.</p>",
    );
    for (spend, bs) in &plans {
        table(&mut out, run, *spend, bs, measure);
    }
    out.push_str("</section>");
    out
}

fn table(out: &mut String, run: &Run, spend: Spend, budgets: &[u64], measure: Measure) {
    let _ = write!(
        out,
        "<div class=\"scroll\"><table><thead><tr><th>experiment</th>"
    );
    for b in budgets {
        let _ = write!(
            out,
            "<th class=\"num\">{} {}</th>",
            thousands(*b),
            spend.words()
        );
    }
    out.push_str("</tr></thead><tbody>");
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
    let best: Vec<f64> = (0..budgets.len())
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
        .collect();
    for (e, row) in run.experiments.iter().zip(&cells) {
        let _ = write!(
            out,
            "<tr><td class=\"name\"><strong>{}</strong> <span class=\"err\">{}</span></td>",
            escape(&e.summary.name),
            escape(&e.summary.compressor.label())
        );
        for (c, cell) in row.iter().enumerate() {
            match cell {
                Some((r, round)) => {
                    let v = measure.text(*r);
                    let v = if r.to_bits() == best[c].to_bits() {
                        format!("<strong>{v}</strong>")
                    } else {
                        v
                    };
                    let _ = write!(
                        out,
                        "<td class=\"num\">{v}<div class=\"err\">round {}</div></td>",
                        thousands(*round)
                    );
                }
                None => out.push_str("<td class=\"num\">—</td>"),
            }
        }
        out.push_str("</tr>");
    }
    out.push_str("</tbody></table></div>");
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
