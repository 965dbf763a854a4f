//! A run repeated over seeds, as the report shows it: the band of every
//! curve (from `spread.rs`), the seeds fact, the figures' caption, and the
//! results table's mean ± sd from `summary.json`'s `stats`.

use super::chart::decimate;
use super::format::{sci, thousands};
use super::load::Experiment;
use super::style::status_class;
use crate::summary::{ExperimentSummary, Spread, Summary};
use maud::{Markup, html};
use shared::metrics::TraceRow;

/// The outline of the band of column `y` of `e` (smallest to largest
/// seed, at the median row's `x`): along the top, then back along the
/// bottom; `None` without seeds or with nothing `shown` (`(x, y)` fit the
/// axes).
pub fn band(
    e: &Experiment,
    x: impl Fn(&TraceRow) -> f64,
    y: fn(&TraceRow) -> f64,
    shown: impl Fn(f64, f64) -> bool,
) -> Option<Vec<(f64, f64)>> {
    let spread = e.spread.as_ref()?;
    let mut top = Vec::new();
    let mut bottom = Vec::new();
    for ((m, lo), hi) in e.trace.iter().zip(&spread.min).zip(&spread.max) {
        let (at, a, b) = (x(m), y(lo), y(hi));
        if shown(at, a) && shown(at, b) {
            top.push((at, b));
            bottom.push((at, a));
        }
    }
    if top.is_empty() {
        return None;
    }
    let mut outline = decimate(top);
    outline.extend(decimate(bottom).into_iter().rev());
    Some(outline)
}

/// The seeds of a run: `1` or `1 to 10 (10 seeds)`.
pub fn seed_fact(s: &Summary) -> String {
    match (s.seeds.first(), s.seeds.last()) {
        (Some(a), Some(b)) if s.seeds.len() > 1 => {
            format!("{} to {} ({} seeds)", a.seed, b.seed, s.seeds.len())
        }
        _ => s.seed.to_string(),
    }
}

/// What a figure's caption adds for a run over seeds.
pub fn caption(s: &Summary, caption: &str) -> String {
    if s.seeds.len() < 2 {
        return caption.to_string();
    }
    format!(
        "{caption} Over {} seeds: every line is the median across the seeds at each logged round \
         (the x of the time axis too); the shaded band spans the smallest to the largest seed's R_k \
         (min–max, not a confidence interval); a dot marks where the median R_k first falls below the \
         first seed's target; latencies are the first seed's.",
        s.seeds.len()
    )
}

/// The results table's cells for a run over seeds, in its order: final
/// `r_k`, `R_K`, rounds, bits and seconds to the target: the mean, and
/// under it, smaller, `± sd` and how many seeds reached the target (one
/// line each would make the table wider than the page).
pub fn cells(e: &ExperimentSummary) -> Option<[Markup; 5]> {
    let st = e.stats.as_ref()?;
    let two = |main: String, under: String| html! { (main) br; span.spread { (under) } };
    let res = |s: &Spread| match (s.mean, s.sd) {
        (Some(m), Some(sd)) => two(sci(m), format!("± {}", sci(sd))),
        (Some(m), None) => html! { (sci(m)) },
        _ => html! { "—" },
    };
    // counts as whole numbers with separators, seconds with four decimals
    let reach = |s: &Spread, decimals: usize| {
        let num = |v: f64| {
            if decimals == 0 {
                thousands(v.round() as u64)
            } else {
                format!("{v:.decimals$}")
            }
        };
        let of = format!("{} of {}", s.n, st.seeds);
        match (s.mean, s.sd) {
            (Some(m), Some(sd)) => two(num(m), format!("± {} ({of})", num(sd))),
            (Some(m), None) => two(num(m), format!("({of})")),
            _ => two("never".to_string(), format!("({of})")),
        }
    };
    Some([
        res(&st.final_residual),
        res(&st.min_residual),
        reach(&st.rounds_to_target, 0),
        reach(&st.bits_to_target, 0),
        reach(&st.seconds_to_target, 4),
    ])
}

/// A paragraph under the results table of a run over seeds: how to read
/// the spread columns, and every seed's own `R_K` and round to the target.
pub fn results_note(s: &Summary) -> Markup {
    if s.seeds.len() < 2 {
        return html! {};
    }
    let target = |seed: u64| {
        s.seeds
            .iter()
            .find(|r| r.seed == seed)
            .map_or(f64::NAN, |r| r.target_residual)
    };
    html! {
        p {
            "Over " (s.seeds.len()) " seeds: final r" sub { "k" } " and R" sub { "K" } " are mean ± \
             sample standard deviation over the seeds; the columns to the target are over the seeds that \
             reached it (how many, of how many, in brackets; a seed that never reached it is left out, not \
             counted as the last round); every seed's target is its own (a relative target follows its r"
            sub { "0" } "). Status is the worst seed's; the other columns are the first seed's."
        }
        details {
            summary { "Each seed's figures" }
            div.scroll { table {
                thead { tr {
                    th { "experiment" } th { "seed" } th { "status" }
                    th.num { "final r" sub { "k" } } th.num { "R" sub { "K" } }
                    th.num { "first round below target" } th.num { "target" }
                } }
                tbody {
                    @for e in &s.experiments {
                        @for f in &e.seeds {
                            tr {
                                td.name { (e.name) }
                                td.num { (f.seed) }
                                td { span class=(status_class(f.status)) { (f.status.name()) } }
                                td.num { (sci(f.final_residual)) }
                                td.num { (sci(f.min_residual)) }
                                td.num { (f.rounds_to_target.map_or_else(|| "never".to_string(), |r| r.to_string())) }
                                td.num { (sci(target(f.seed))) }
                            }
                        }
                    }
                }
            } }
        }
    }
}
