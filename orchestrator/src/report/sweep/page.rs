//! The sweep's `index.html`: its facts, the frontier with its table, the
//! grid, one row per point and experiment, the failures and the files.
//! Written with maud, like the run's page: every value escaped.

use super::frontier::{Cost, Spread, groups, missing};
use super::view::{PointState, PointView, SweepView, target_text};
use crate::report::format::{sci, thousands};
use crate::report::markup::{fact, inline_svg};
use crate::report::style::{CSS, status_class};
use maud::{DOCTYPE, Markup, PreEscaped, html};

const SWEEP_CSS: &str = r#"
td.point { white-space: nowrap; font-family: ui-monospace, SFMono-Regular, Menlo, monospace; font-size: 13px; }
td.val { white-space: nowrap; font-family: ui-monospace, SFMono-Regular, Menlo, monospace; font-size: 13px; }
tr.first td { border-top: 2px solid #d5d9df; }
td.gone { color: #8a95a5; }
"#;

fn count(view: &SweepView, f: impl Fn(&PointView) -> bool) -> usize {
    view.points.iter().filter(|p| f(p)).count()
}

fn header(view: &SweepView) -> Markup {
    let runs: usize = view.points.iter().map(|p| p.experiments.len()).sum();
    let run_now = count(view, |p| {
        matches!(p.state, PointState::Ran | PointState::Failed(_))
    });
    let skipped = count(view, |p| p.state == PointState::Skipped);
    let failed = count(view, |p| p.failure().is_some());
    let n = view.points.len();
    html! {
        header {
            h1 { "cpsgd sweep report" }
            p.sub {
                (n) " grid points (" (runs) " experiment runs) from " (view.source)
                ", written by cpsgd " (env!("CARGO_PKG_VERSION"))
            }
            dl.facts {
                (fact("base config", &view.base))
                (fact("engine", &view.engine))
                (fact("grid points", &n.to_string()))
                (fact("run now", &run_now.to_string()))
                (fact("finished earlier (skipped)", &skipped.to_string()))
                (fact("failed", &failed.to_string()))
                (fact("residual target", &format!("R_k < {}", target_text(view))))
            }
            @if failed == 0 {
                p.banner.ok { "Every one of the " (n) " grid points finished." }
            } @else {
                p.banner {
                    strong { (failed) " of " (n) " grid points failed or did not finish" }
                    ": see " a href="#failures" { "Failures" } "."
                }
            }
        }
    }
}

fn grid(view: &SweepView) -> Markup {
    html! {
        section #grid {
            h2 { "Grid" }
            p {
                "The grid is the Cartesian product of these values, the first key varying slowest. \
                 The frontier averages over " code { "seed" } "."
            }
            div.scroll { table {
                thead { tr { th { "key" } th { "short name" } th.num { "how many" } th { "values" } } }
                tbody {
                    @if view.keys.is_empty() {
                        tr { td colspan="4" { "The grid is empty: one point, the base config." } }
                    }
                    @for k in &view.keys {
                        tr {
                            td.val { (k.key) }
                            td.val { (k.short) }
                            td.num { (k.values.len()) }
                            td {
                                @for (i, v) in k.values.iter().enumerate() {
                                    @if i > 0 { ", " }
                                    code { (v) }
                                }
                            }
                        }
                    }
                }
            } }
        }
    }
}

fn spread_cell(s: Option<Spread>, f: impl Fn(f64) -> String) -> Markup {
    match s {
        None => html! { "—" },
        Some(s) if s.n == 1 || s.min == s.max => html! { (f(s.mean)) },
        // the spread on a line of its own keeps the frontier table within a page
        Some(s) => html! { (f(s.mean)) br; span.err { "(" (f(s.min)) " – " (f(s.max)) ")" } },
    }
}

/// What a frontier figure's axis counts, for its caption.
fn cost_words(cost: Cost) -> &'static str {
    match cost {
        Cost::Bits => "Nominal bits all agents sent",
        Cost::WireBytes => "Wire bytes all agents sent (headers included, every broadcast once)",
        Cost::Seconds => {
            "Seconds from round 0 (process engine: measured; in-process: the modelled clock, the measured computation plus [network]'s links when set)"
        }
    }
}

fn frontier_figure(cost: Cost, svg: &str, target: &str) -> Markup {
    let file = cost.file();
    html! {
        figure id=(file.trim_end_matches(".svg")) {
            (inline_svg(svg))
            figcaption {
                (cost_words(cost)) " until R" sub { "k" } "\u{a0}<\u{a0}" (target) " (log scale) against R"
                sub { "K" } " = min r" sub { "k" } " (log scale): one marker per configuration and \
                experiment, the mean over seeds, bars from the smallest to the largest seed; marker shape \
                and colour name the compressor family, whose configurations are joined in order of their \
                parameter (k, b); the black staircase is the Pareto front, the configurations no other \
                beats on both axes. Lower left is better. "
                a href=(file) { code { (file) } }
            }
        }
    }
}

fn frontier_section(view: &SweepView, svgs: &[(Cost, String)]) -> Markup {
    let tt = target_text(view);
    let gs = groups(view);
    // seconds are known only when the runs measured or modelled time
    let shown = |cost: Cost| cost != Cost::Seconds || gs.iter().any(|g| g.seconds.is_some());
    html! {
        section #frontier {
            h2 { "Frontier" }
            @for (cost, svg) in svgs.iter().filter(|(c, _)| shown(*c)) {
                (frontier_figure(*cost, svg, &tt))
            }
            div.scroll { table {
                thead { tr {
                    th.num { "#" } th { "configuration" }
                    th.num { "runs" } th.num { "ok" } th.num { "reached the target" }
                    th.num { "nominal bits to the target: mean (min – max)" }
                    th.num { "wire bytes to the target: mean (min – max)" }
                    th.num { "seconds to the target: mean (min – max)" }
                    th.num { "R" sub { "K" } " = min r" sub { "k" } ": mean (min – max)" }
                    th { "points" }
                } }
                tbody {
                    @for (i, g) in gs.iter().enumerate() {
                        tr {
                            td.num { (i + 1) }
                            td { (g.label) @if let Some(m) = missing(g) { div.err { (m) } } }
                            td.num { (g.runs) }
                            td.num { (g.ok) }
                            td.num { (g.reached) }
                            td.num { (spread_cell(g.bits, |v| thousands(v.round() as u64))) }
                            td.num { (spread_cell(g.wire_bytes, |v| thousands(v.round() as u64))) }
                            td.num { (spread_cell(g.seconds, |v| format!("{v:.4}"))) }
                            td.num { (spread_cell(g.residual, sci)) }
                            td.point {
                                @for (k, &pi) in g.points.iter().enumerate() {
                                    @if k > 0 { br; }
                                    (point_link(&view.points[pi]))
                                }
                            }
                        }
                    }
                }
            } }
        }
    }
}

fn point_link(p: &PointView) -> Markup {
    html! {
        @if p.has_page {
            a href={ "runs/" (p.id) "/index.html" } { (p.id) }
        } @else {
            span.gone { (p.id) }
        }
    }
}

/// The columns of the grid points table after the point and its keys.
const POINT_COLUMNS: [&str; 3] = ["experiment", "compressor", "status"];

/// An experiment's cells of the grid points table; dashes for one that
/// has no summary (the point failed or did not run).
fn experiment_cells(p: &PointView, name: &str) -> Markup {
    let never = || "never".to_string();
    let Some(e) = p.experiment(name) else {
        let status = if p.state == PointState::NotRun {
            "not-run"
        } else {
            "failed"
        };
        return html! {
            td.name { strong { (name) } }
            td { "—" }
            td { span.status-bad { (status) } }
            @for _ in 0..5 { td.num { "—" } }
        };
    };
    let seconds = match (e.rounds_to_target, e.seconds_to_target) {
        (None, _) => never(),
        (Some(_), Some(t)) => format!("{t:.4}"),
        (Some(_), None) => "—".to_string(),
    };
    html! {
        td.name { strong { (name) } }
        td { (e.compressor.label()) }
        td { span class=(status_class(e.status)) { (e.status.name()) } }
        td.num { (sci(e.min_residual)) }
        td.num { (e.rounds_to_target.map_or_else(never, thousands)) }
        td.num { (e.bits_to_target.map_or_else(never, thousands)) }
        td.num { (e.wire_bytes_to_target.map_or_else(never, thousands)) }
        td.num { (seconds) }
    }
}

/// A grid point's rows: the first holds the point and its keys, spanning
/// the rows of its experiments.
fn point_rows(view: &SweepView, p: &PointView, varying: &[usize]) -> Markup {
    let rows = p.experiments.len().max(1);
    let state = match &p.state {
        PointState::Ran | PointState::Failed(_) => "run now",
        PointState::Skipped => "finished earlier",
        PointState::NotRun => "not run",
    };
    let lead = html! {
        td.point rowspan=(rows) { (point_link(p)) div.err { (state) } }
        @for &k in varying {
            td.val rowspan=(rows) { (view.keys[k].slugs[p.choice[k]]) }
        }
    };
    html! {
        @if p.experiments.is_empty() {
            tr.first { (lead) td colspan="8" { "no experiments" } }
        }
        @for (j, name) in p.experiments.iter().enumerate() {
            @if j == 0 {
                tr.first { (lead) (experiment_cells(p, name)) }
            } @else {
                tr { (experiment_cells(p, name)) }
            }
        }
    }
}

fn points(view: &SweepView) -> Markup {
    // a key whose short name is a column of its own (`compressor`) is
    // shown by that column, per experiment, and not twice
    let varying: Vec<usize> = (0..view.keys.len())
        .filter(|&i| {
            view.keys[i].varying() && !POINT_COLUMNS.contains(&view.keys[i].short.as_str())
        })
        .collect();
    let tt = target_text(view);
    html! {
        section #points {
            h2 { "Grid points" }
            p {
                "One row per grid point and experiment; each point links its own run report. Values are \
                 written as in the point ids; keys with a single value are only in the grid table."
            }
            div.scroll { table {
                thead { tr {
                    th { "point" }
                    @for &k in &varying {
                        th title={ "grid key " (view.keys[k].key) } { code { (view.keys[k].short) } }
                    }
                    th { "experiment" } th { "compressor" } th { "status" }
                    th.num { "R" sub { "K" } " = min r" sub { "k" } }
                    th.num { "first round with R" sub { "k" } "\u{a0}<\u{a0}" (tt) }
                    th.num { "bits sent by then" } th.num { "wire bytes by then" }
                    th.num { "seconds by then" }
                } }
                tbody {
                    @for p in &view.points { (point_rows(view, p, &varying)) }
                }
            } }
        }
    }
}

fn failures(view: &SweepView) -> Markup {
    let failed: Vec<(&PointView, String)> = view
        .points
        .iter()
        .filter_map(|p| Some((p, p.failure()?)))
        .collect();
    html! {
        section #failures {
            h2 { "Failures" }
            @if failed.is_empty() {
                p { "None: every run of every grid point finished with status ok." }
            } @else {
                p {
                    "A failed point is run again by the next " code { "cpsgd sweep" } " of the same file \
                     and folder, unless it only diverged (which a re-run repeats)."
                }
                div.scroll { table {
                    thead { tr { th { "point" } th { "what happened" } } }
                    tbody {
                        @for (p, why) in &failed {
                            tr { td.point { (point_link(p)) } td.err { (why) } }
                        }
                    }
                } }
            }
        }
    }
}

fn files() -> Markup {
    let link = |f: &str| html! { a href=(f) { code { (f) } } };
    html! {
        section #files {
            h2 { "Files" }
            ul.notes {
                li { (link("sweep.csv")) ": one row per grid point and experiment (header documented in docs/guide/sweeps.md)" }
                li {
                    (link(Cost::Bits.file())) ", " (link(Cost::WireBytes.file())) ", "
                    (link(Cost::Seconds.file())) ": the frontier figures above, by nominal bits, wire bytes and seconds"
                }
                li { (link("sweep.toml")) ": the sweep file as run" }
                li {
                    a href="runs/" { code { "runs/<point>/" } }
                    ": each point's run folder, as " code { "cpsgd run" } " writes it"
                }
            }
        }
    }
}

/// The sweep page.
pub fn page(view: &SweepView, frontier_svgs: &[(Cost, String)]) -> String {
    let page = html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { "cpsgd sweep: " (view.source) }
                style { (PreEscaped(CSS)) (PreEscaped(SWEEP_CSS)) }
            }
            body { main {
                (header(view))
                (frontier_section(view, frontier_svgs))
                (grid(view))
                (points(view))
                (failures(view))
                (files())
            } }
        }
    };
    page.into_string() + "\n"
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{exp, point, view};
    use super::super::frontier;
    use super::*;

    #[test]
    fn the_page_links_every_point_and_fetches_nothing() {
        let one = view(vec![point(
            "0",
            vec![0, 0],
            vec![exp("a", "ok", 0.5, Some(10_000))],
        )]);
        let svgs: Vec<(Cost, String)> = Cost::ALL
            .iter()
            .map(|&c| (c, frontier(&one, c).unwrap()))
            .collect();
        let html = page(&one, &svgs);
        let parsed = crate::report::parsed::Page::parse(&html);
        let links: Vec<&str> = parsed
            .all("a[href]")
            .into_iter()
            .filter_map(|a| a.value().attr("href"))
            .collect();
        assert!(links.contains(&"sweep.csv"), "the files are linked");
        // every table's header has a cell for each cell of its first row
        let tables = parsed.all("table");
        assert!(!tables.is_empty());
        let count = |e: scraper::ElementRef<'_>, css: &str| {
            e.select(&scraper::Selector::parse(css).unwrap()).count()
        };
        for table in tables {
            let first = table
                .select(&scraper::Selector::parse("tbody tr").unwrap())
                .next()
                .expect("a row");
            assert_eq!(
                count(table, "thead th"),
                count(first, "td"),
                "{}",
                table.html()
            );
        }
        assert!(links.contains(&"runs/0/index.html"));
        assert!(!html.contains("http"), "the page fetches nothing");
    }
}
