//! `index.html`: one self-contained page (inline CSS and SVG, no script,
//! nothing fetched) with the run's facts, the paper's claims, the results,
//! the equal-budget table, the figures and the config as written and as
//! resolved. Written with maud: the markup is checked when compiled, and
//! every value it holds is escaped.

use super::format::{fixed, sci, thousands};
use super::load::Run;
use super::markup::{fact, inline_svg};
use super::style::{CSS, status_class, verdict_class};
use crate::summary::{ExperimentSummary, OptimumSummary, Remark, Status, Summary};
use maud::{DOCTYPE, Markup, PreEscaped, html};
use shared::algorithm::AlgorithmKind;

/// One figure of the page.
#[derive(Debug)]
pub struct FigureRef<'a> {
    /// File name in the run folder.
    pub file: &'a str,
    /// What it shows, one sentence.
    pub caption: &'a str,
    /// The SVG text.
    pub svg: &'a str,
}

/// `n` things: `1 experiment`, `3 experiments`.
fn counted(n: usize, one: &str, many: &str) -> String {
    match n {
        1 => format!("1 {one}"),
        n => format!("{n} {many}"),
    }
}

/// How `x*` was found: the search's starts, minima and why it stopped.
fn search_text(o: &OptimumSummary) -> String {
    let points = match o.stationary_points {
        1 => "1 stationary point".to_string(),
        k => format!("lowest of {k} stationary points"),
    };
    let starts = counted(o.starts, "start", "starts");
    let minima = match o.minima {
        1 => "1 minimum".to_string(),
        k => format!("{k} distinct minima"),
    };
    let why = match (o.ended.as_deref(), o.patience) {
        (Some("patience"), Some(p)) => format!("; stopped: no lower f in the last {p}"),
        (Some("time-budget"), _) => "; stopped: time budget".into(),
        (Some("max-starts"), _) => "; stopped: most starts".into(),
        _ => String::new(),
    };
    let took = o
        .search_seconds
        .map_or(String::new(), |t| format!(", {t:.2} s"));
    format!("{points} ({minima}; {starts}{why}{took})")
}

/// Where `x*` came from and what the Hessian says there.
fn optimum_facts(o: &OptimumSummary) -> Markup {
    let found = match &o.file {
        Some(f) if o.source == "file" => format!("given: {f}"),
        _ => search_text(o),
    };
    let kind = match o.kind.as_str() {
        "local-minimum" => "positive definite",
        "flat" => "singular",
        _ => "saddle or maximum",
    };
    let hessian = format!("{kind}, λ_min = {}", sci(o.min_hessian_eigenvalue));
    html! {
        (fact("x*", &found))
        (fact("Hessian at x*", &hessian))
    }
}

/// The facts list of the header.
fn facts(s: &Summary) -> Markup {
    let graph = format!(
        "{}: {} edges, max degree {}",
        s.graph.kind.name(),
        s.graph.edges,
        s.graph.max_degree
    );
    html! {
        dl.facts {
            (fact("engine", s.engine.name()))
            (fact("transport", s.transport.map_or("none", |t| t.name())))
            (fact("agents", &s.agents.to_string()))
            (fact("dimension d", &s.dim.to_string()))
            (fact("rounds per experiment", &thousands(s.rounds)))
            (fact("seed", &super::seeds::seed_fact(s)))
            (fact("graph", &graph))
            @if let Some(d) = &s.dynamics {
                @if let Some(g) = &d.graph_changes {
                    (fact("the graph changes", g))
                }
                @if !d.stragglers.is_empty() {
                    (fact("stragglers", &stragglers(&d.stragglers)))
                }
            }
            (fact("λ₂ of the Laplacian", &fixed(s.graph.laplacian_lambda2, 4)))
            (fact("spectral gap of the mixing matrix", &fixed(s.graph.mixing_spectral_gap, 4)))
            (fact("f* = f(x*)", &fixed(s.f_star, 6)))
            (fact("‖∇f(x*)‖", &sci(s.optimum_grad_norm)))
            @if let Some(o) = &s.optimum {
                (optimum_facts(o))
            }
            (fact("residual target", &format!("R_k < {}", s.target_text())))
            (fact("wall time", &format!("{} s", fixed(s.wall_seconds, 2))))
            (fact("partial", if s.partial { "yes" } else { "no" }))
        }
    }
}

/// `agent 3` or `agents 1, 4`.
fn stragglers(agents: &[usize]) -> String {
    let list: Vec<String> = agents.iter().map(|a| a.to_string()).collect();
    let word = if list.len() == 1 { "agent" } else { "agents" };
    format!("{word} {}", list.join(", "))
}

/// A remark as a sentence on the page; `x*` keeps its case.
fn sentence(text: &str) -> String {
    let mut text = text.to_string();
    if !text.starts_with("x*")
        && let Some(first) = text.get(..1)
    {
        text = first.to_uppercase() + &text[1..];
    }
    if !text.ends_with('.') {
        text.push('.');
    }
    text
}

/// The banners under the facts: the optimum's remarks, a partial run,
/// experiments that did not finish, residuals that grow, a graph that
/// changes.
fn banners(s: &Summary) -> Markup {
    let remarks = s
        .optimum
        .iter()
        .flat_map(|o| o.remarks(s.f_star, s.optimum_grad_norm));
    let failed: Vec<String> = s
        .experiments
        .iter()
        .filter(|e| !e.status.finished())
        .map(|e| format!("{} ({})", e.name, e.status))
        .collect();
    let growing: Vec<&str> = s
        .experiments
        .iter()
        .filter(|e| e.status == Status::Growing)
        .map(|e| e.name.as_str())
        .collect();
    html! {
        @for r in remarks {
            @match &r {
                Remark::Warning(t) => p.banner { (sentence(t)) },
                Remark::Note(t) => p.banner.note { (sentence(t)) },
            }
        }
        @if s.partial {
            p.banner {
                strong { "Partial run:" }
                " it stopped before every experiment finished. "
                (sentence(s.reason.as_deref().unwrap_or("no reason was recorded")))
            }
        }
        @if !failed.is_empty() {
            p.banner {
                strong { (failed.len()) " of " (s.experiments.len()) " experiments did not finish:" }
                " " (failed.join(", "))
            }
        }
        @if !growing.is_empty() {
            p.banner.note {
                strong { "The raw residual r" sub { "k" } " grows in " (growing.join(", ")) ":" }
                " its running minimum R" sub { "k" } " looks flat, but the iterates move away from x* \
                 (status " code { "growing" } "; the residual figure draws r" sub { "k" } " too)."
            }
        }
        (time_varying_note(s))
    }
}

fn header(run: &Run) -> Markup {
    let s = &run.summary;
    // a grid point's page leads back to its sweep (a relative link only)
    let back = s.sweep_page.as_deref().filter(|l| !l.contains(':'));
    html! {
        @if let Some(link) = back {
            nav.back { a href=(link) { "← the sweep this run is a grid point of" } }
        }
        header {
            h1 { "cpsgd run report" }
            p.sub {
                (counted(s.experiments.len(), "experiment", "experiments"))
                " from " (s.config_source) ", written by cpsgd " (s.cpsgd_version)
            }
            (facts(s))
            (banners(s))
        }
    }
}

/// The paper analyses CP-SGD (and PD-SGD) on a fixed graph: a run on a
/// graph that changes says so, rather than let its rows read as the
/// paper's setting.
fn time_varying_note(s: &Summary) -> Markup {
    let Some(changes) = s.dynamics.as_ref().and_then(|d| d.graph_changes.as_ref()) else {
        return html! {};
    };
    let fixed_graph: Vec<&str> = s
        .experiments
        .iter()
        .filter(|e| {
            matches!(
                e.algorithm.kind(),
                AlgorithmKind::CpSgd | AlgorithmKind::PdSgd
            )
        })
        .map(|e| e.name.as_str())
        .collect();
    if fixed_graph.is_empty() {
        return html! {};
    }
    html! {
        p.banner.note {
            strong { "A graph that changes (" (changes) "):" }
            " the paper's analysis of CP-SGD and PD-SGD assumes a fixed connected graph, so no rate or \
             parameter condition of the paper covers " (fixed_graph.join(", ")) ". Each round uses that \
             round's Laplacian (DSGD and Choco-SGD: that round's Metropolis weights); a round's graph \
             need not be connected."
        }
    }
}

fn claims(run: &Run) -> Markup {
    let s = &run.summary;
    if s.claims.is_empty() {
        return html! {};
    }
    html! {
        section #claims {
            h2 { "The paper's claims on this run" }
            p {
                "Each claim of Section V is judged on two figures per row: the round (or bits) at which R"
                sub { "k" } " first falls below " (s.target_text()) " and R" sub { "K" } " = min r"
                sub { "k" } " at the end. A tuned row is not in the paper's table and is labelled so."
            }
            div.scroll { table.stack {
                thead { tr { th { "claim" } th { "row" } th { "row is" } th { "verdict" } th { "evidence" } } }
                tbody {
                    @for c in &s.claims {
                        tr {
                            td data-label="claim" { (c.claim) }
                            td.name data-label="row" { strong { (c.subject) } }
                            @if c.as_printed {
                                td data-label="row is" { "as printed in the paper" }
                            } @else {
                                td.tuned data-label="row is" { "a tuned row, not in the paper" }
                            }
                            td data-label="verdict" {
                                span class={ "verdict " (verdict_class(c.verdict)) } { (c.verdict_text()) }
                            }
                            td data-label="evidence" { (c.evidence) }
                        }
                    }
                }
            } }
        }
    }
}

/// The convergence table's five figures of experiment `e`: final `r_k`
/// and `R_K` (or test accuracy and loss), rounds, bits and seconds to the
/// target; over seeds, mean ± sd.
fn convergence_cells(e: &ExperimentSummary, x_star: bool) -> [Markup; 5] {
    let never = || "never".to_string();
    let opt = |v: Option<f64>| v.map_or("—".to_string(), |v| fixed(v, 4));
    let cells = if x_star {
        super::seeds::cells(e)
    } else {
        Some(
            [
                opt(e.test_accuracy),
                opt(e.test_loss),
                e.rounds_to_target.map_or_else(never, thousands),
                e.bits_to_target.map_or_else(never, thousands),
                seconds_to_target(e),
            ]
            .map(|t| html! { (t) }),
        )
    };
    cells.unwrap_or_else(|| {
        [
            sci(e.final_residual),
            sci(e.min_residual),
            e.rounds_to_target.map_or_else(never, thousands),
            e.bits_to_target.map_or_else(never, thousands),
            seconds_to_target(e),
        ]
        .map(|t| html! { (t) })
    })
}

/// The first table: how far each experiment got and when it reached the
/// target.
fn convergence_table(s: &Summary) -> Markup {
    let x_star = s.has_x_star();
    let target = s.target_text();
    html! {
        div.scroll { table {
            thead { tr {
                th { "experiment" } th { "algorithm" } th { "compressor" } th { "status" }
                // no x*: a classifier's test figures lead in the residuals' place
                @if x_star {
                    th.num title="the raw residual at the last round" { "final r" sub { "k" } }
                    th.num title="the running minimum at the last round" { "R" sub { "K" } " = min r" sub { "k" } }
                } @else {
                    th.num title="at the mean iterate, the last round" { "test accuracy" }
                    th.num title="at the mean iterate, the last round" { "test loss" }
                }
                th.num {
                    @if s.target_test_accuracy.is_some() {
                        "first round with " (target)
                    } @else {
                        "first round with R" sub { "k" } "\u{a0}<\u{a0}" (target)
                    }
                }
                th.num { "bits sent by then" }
                th.num { "seconds by then" }
            } }
            tbody {
                @for e in &s.experiments {
                    tr {
                        td.name { strong { (e.name) } }
                        td { (e.algorithm.kind().name()) }
                        td { (e.compressor.label()) }
                        td {
                            span class=(status_class(e.status)) { (e.status.name()) }
                            @if let Some(m) = &e.error { div.err { (m) } }
                        }
                        @for cell in convergence_cells(e, x_star) {
                            td.num { (cell) }
                        }
                    }
                }
            }
        } }
    }
}

/// `—` for what is not there.
fn or_dash(v: Option<String>) -> String {
    v.unwrap_or_else(|| "—".to_string())
}

/// The second table: what each experiment sent, and how fast its rounds
/// went.
fn traffic_table(s: &Summary) -> Markup {
    let triggered = s.experiments.iter().any(|e| e.trigger.is_some());
    let timed = s
        .experiments
        .iter()
        .any(|e| e.latency.is_some() || e.rounds_per_second.is_some());
    html! {
        div.scroll { table {
            thead { tr {
                th { "experiment" }
                th.num title="messages each agent sends per round (SPARQ-SGD: one every sync_every rounds) × vectors in each message, as in the figures' legends" { "messages per round × vectors per message" }
                th.num title="the paper's count per message" { "nominal bits per message" }
                th.num { "payload bytes per message" }
                th.num title="payload and the 40-byte header" { "wire bytes per message" }
                th.num title="every broadcast counted once" { "wire bytes sent (per broadcast)" }
                th.num title="every broadcast counted once per receiving neighbour" { "wire bytes delivered (per directed edge)" }
                @if triggered {
                    th.num title="each sent as its 40-byte header alone" { "messages the trigger suppressed" }
                    th.num title="suppressed messages times the nominal bits per message" { "nominal bits saved" }
                }
                @if timed {
                    th.num { "round time p50, µs" }
                    th.num { "round time p99, µs" }
                    th.num { "rounds/s" }
                }
            } }
            tbody {
                @for e in &s.experiments {
                    tr {
                        td.name { strong { (e.name) } }
                        td.num { (or_dash(e.traffic_label())) }
                        td.num { (thousands(e.message_bits)) }
                        td.num { (thousands(e.payload_bytes as u64)) }
                        td.num { (thousands(e.message_bytes as u64)) }
                        td.num { (thousands(e.wire_bytes)) }
                        td.num { (or_dash(s.bytes_delivered(e).map(thousands))) }
                        @if triggered {
                            @let skipped = e.trigger.as_ref().and(e.messages_skipped);
                            td.num { (or_dash(skipped.map(thousands))) }
                            td.num { (or_dash(skipped.map(|k| thousands(k.saturating_mul(e.message_bits))))) }
                        }
                        @if timed {
                            @let l = e.latency.as_ref();
                            td.num { (or_dash(l.map(|l| fixed(l.round_time.p50_us, 1)))) }
                            td.num { (or_dash(l.map(|l| fixed(l.round_time.p99_us, 1)))) }
                            td.num { (or_dash(e.rounds_per_second.map(|r| fixed(r, 1)))) }
                        }
                    }
                }
            }
        } }
    }
}

fn results(run: &Run) -> Markup {
    let s = &run.summary;
    let notes: Vec<String> = run
        .experiments
        .iter()
        .flat_map(|e| {
            // where the method's analysis does not cover the compressor, first
            e.summary
                .outside_theory
                .iter()
                .chain(&e.notes)
                .map(move |n| format!("{}: {n}", e.summary.name))
        })
        .collect();
    // two tables, convergence then messages, so that neither is wider
    // than the page
    html! {
        section #results {
            h2 { "Results" }
            (convergence_table(s))
            (traffic_table(s))
            (super::seeds::results_note(s))
            @if !notes.is_empty() {
                ul.notes { @for n in &notes { li { (n) } } }
            }
        }
    }
}

fn figures(figs: &[FigureRef<'_>]) -> Markup {
    html! {
        section #figures {
            h2 { "Figures" }
            @for f in figs {
                figure id=(f.file.trim_end_matches(".svg")) {
                    (inline_svg(f.svg))
                    figcaption { (f.caption) " " code { (f.file) } }
                }
            }
        }
    }
}

fn config(run: &Run) -> Markup {
    let written = super::WRITTEN_CONFIG;
    html! {
        section #config {
            h2 { "Config" }
            @match &run.written {
                Some(text) => details {
                    summary {
                        "The config as written (" code { (written) } ": the file as given, comments \
                         included; for a grid point of a sweep, the sweep file)"
                    }
                    pre { (text) }
                },
                None => p {
                    "The run folder has no " code { (written) } " (the config as written; runs of older \
                     versions kept only the resolved one)."
                },
            }
            @match &run.config {
                Some(text) => details open {
                    summary {
                        "The config as run (" code { "config.toml" } ": resolved, paths absolute, \
                         overrides applied)"
                    }
                    pre { (text) }
                },
                None => p { "The run folder has no " code { "config.toml" } "." },
            }
        }
    }
}

/// The page.
pub fn page(run: &Run, figs: &[FigureRef<'_>]) -> String {
    let page = html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { "cpsgd run: " (run.summary.config_source) }
                style { (PreEscaped(CSS)) }
            }
            body { main {
                (header(run))
                (claims(run))
                (results(run))
                (super::budget::section(run))
                (figures(figs))
                (config(run))
            } }
        }
    };
    page.into_string() + "\n"
}

/// The results table's seconds to target: `never` when the target was
/// not reached, `—` for a summary that has no time (older versions).
fn seconds_to_target(e: &ExperimentSummary) -> String {
    match (e.rounds_to_target, e.seconds_to_target) {
        (None, _) => "never".to_string(),
        (Some(_), Some(t)) => format!("{t:.4}"),
        (Some(_), None) => "—".to_string(),
    }
}
