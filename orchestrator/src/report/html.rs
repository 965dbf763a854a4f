//! `index.html`: one self-contained page (inline CSS and SVG, no script,
//! nothing fetched) with the run's facts, the paper's claims, the results,
//! the equal-budget table, the figures and the config as written and as
//! resolved.

use super::escape::escape;
use super::format::{fixed, sci, thousands};
use super::load::Run;
use super::style::{CSS, status_class, verdict_class};
use crate::summary::{ExperimentSummary, OptimumSummary, Remark, Status};
use shared::algorithm::AlgorithmKind;
use std::fmt::Write as _;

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

/// An SVG file's text ready to sit inside HTML: no XML prolog, and no
/// namespace URL (inline SVG needs none, and the page names no URL).
pub fn inline_svg(svg: &str) -> String {
    let start = svg.find("<svg").unwrap_or(0);
    svg[start..].replacen(" xmlns=\"http://www.w3.org/2000/svg\"", "", 1)
}

/// One `<dt>`/`<dd>` pair of a facts list.
pub(super) fn fact(out: &mut String, name: &str, value: &str) {
    let _ = write!(
        out,
        "<div><dt>{}</dt><dd>{}</dd></div>",
        escape(name),
        escape(value)
    );
}

/// Where `x*` came from and what the Hessian says there.
fn optimum_facts(out: &mut String, o: &OptimumSummary) {
    let found = match &o.file {
        Some(f) if o.source == "file" => format!("given: {f}"),
        _ => {
            let points = match o.stationary_points {
                1 => "1 stationary point".to_string(),
                k => format!("lowest of {k} stationary points"),
            };
            let starts = match o.starts {
                1 => "1 start".to_string(),
                k => format!("{k} starts"),
            };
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
    };
    fact(out, "x*", &found);
    let kind = match o.kind.as_str() {
        "local-minimum" => "positive definite",
        "flat" => "singular",
        _ => "saddle or maximum",
    };
    fact(
        out,
        "Hessian at x*",
        &format!("{kind}, λ_min = {}", sci(o.min_hessian_eigenvalue)),
    );
}

fn header(out: &mut String, run: &Run) {
    let s = &run.summary;
    // a grid point's page leads back to its sweep (a relative link only)
    if let Some(link) = s.sweep_page.as_deref().filter(|l| !l.contains(':')) {
        let _ = write!(
            out,
            "<nav class=\"back\"><a href=\"{}\">← the sweep this run is a grid point of</a></nav>",
            escape(link)
        );
    }
    let _ = write!(
        out,
        "<header><h1>cpsgd run report</h1><p class=\"sub\">{} from {}, written by cpsgd {}</p><dl class=\"facts\">",
        match s.experiments.len() {
            1 => "1 experiment".to_string(),
            n => format!("{n} experiments"),
        },
        escape(&s.config_source),
        escape(&s.cpsgd_version)
    );
    fact(out, "engine", s.engine.name());
    fact(out, "transport", s.transport.map_or("none", |t| t.name()));
    fact(out, "agents", &s.agents.to_string());
    fact(out, "dimension d", &s.dim.to_string());
    fact(out, "rounds per experiment", &thousands(s.rounds));
    fact(out, "seed", &super::seeds::seed_fact(s));
    fact(
        out,
        "graph",
        &format!(
            "{}: {} edges, max degree {}",
            s.graph.kind.name(),
            s.graph.edges,
            s.graph.max_degree
        ),
    );
    if let Some(d) = &s.dynamics {
        if let Some(g) = &d.graph_changes {
            fact(out, "the graph changes", g);
        }
        if !d.stragglers.is_empty() {
            let list: Vec<String> = d.stragglers.iter().map(|a| a.to_string()).collect();
            let agents = if list.len() == 1 { "agent" } else { "agents" };
            fact(out, "stragglers", &format!("{agents} {}", list.join(", ")));
        }
    }
    fact(
        out,
        "λ₂ of the Laplacian",
        &fixed(s.graph.laplacian_lambda2, 4),
    );
    fact(
        out,
        "spectral gap of the mixing matrix",
        &fixed(s.graph.mixing_spectral_gap, 4),
    );
    fact(out, "f* = f(x*)", &fixed(s.f_star, 6));
    fact(out, "‖∇f(x*)‖", &sci(s.optimum_grad_norm));
    if let Some(o) = &s.optimum {
        optimum_facts(out, o);
    }
    fact(
        out,
        "residual target",
        &format!("R_k < {}", s.target_text()),
    );
    fact(out, "wall time", &format!("{} s", fixed(s.wall_seconds, 2)));
    fact(out, "partial", if s.partial { "yes" } else { "no" });
    out.push_str("</dl>");
    for r in s
        .optimum
        .iter()
        .flat_map(|o| o.remarks(s.f_star, s.optimum_grad_norm))
    {
        let (class, text) = match &r {
            Remark::Warning(t) => ("banner", t),
            Remark::Note(t) => ("banner note", t),
        };
        // a sentence on the page; `x*` keeps its case
        let mut text = text.clone();
        if !text.starts_with("x*")
            && let Some(first) = text.get(..1)
        {
            text = first.to_uppercase() + &text[1..];
        }
        let _ = write!(out, "<p class=\"{class}\">{}.</p>", escape(&text));
    }
    if s.partial {
        let _ = write!(
            out,
            "<p class=\"banner\"><strong>Partial run:</strong> it stopped before every experiment finished. {}</p>",
            escape(s.reason.as_deref().unwrap_or("No reason was recorded."))
        );
    }
    let failed: Vec<&ExperimentSummary> = s
        .experiments
        .iter()
        .filter(|e| !e.status.finished())
        .collect();
    if !failed.is_empty() {
        let names: Vec<String> = failed
            .iter()
            .map(|e| format!("{} ({})", e.name, e.status))
            .collect();
        let _ = write!(
            out,
            "<p class=\"banner\"><strong>{} of {} experiments did not finish:</strong> {}</p>",
            failed.len(),
            s.experiments.len(),
            escape(&names.join(", "))
        );
    }
    let growing: Vec<&str> = s
        .experiments
        .iter()
        .filter(|e| e.status == Status::Growing)
        .map(|e| e.name.as_str())
        .collect();
    if !growing.is_empty() {
        let _ = write!(
            out,
            "<p class=\"banner note\"><strong>The raw residual r<sub>k</sub> grows in {}:</strong> \
             its running minimum R<sub>k</sub> looks flat, but the iterates move away from x* \
             (status <code>growing</code>; the residual figure draws r<sub>k</sub> too).</p>",
            escape(&growing.join(", "))
        );
    }
    time_varying_note(out, s);
    out.push_str("</header>");
}

/// The paper analyses CP-SGD (and PD-SGD) on a fixed graph: a run on a
/// graph that changes says so, rather than let its rows read as the
/// paper's setting.
fn time_varying_note(out: &mut String, s: &crate::summary::Summary) {
    let Some(changes) = s.dynamics.as_ref().and_then(|d| d.graph_changes.as_ref()) else {
        return;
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
        return;
    }
    let _ = write!(
        out,
        "<p class=\"banner note\"><strong>A graph that changes ({}):</strong> the paper's analysis of \
         CP-SGD and PD-SGD assumes a fixed connected graph, so no rate or parameter condition of the paper \
         covers {}. Each round uses that round's Laplacian (DSGD and Choco-SGD: that round's Metropolis \
         weights); a round's graph need not be connected.</p>",
        escape(changes),
        escape(&fixed_graph.join(", "))
    );
}

fn claims(out: &mut String, run: &Run) {
    let s = &run.summary;
    if s.claims.is_empty() {
        return;
    }
    let _ = write!(
        out,
        "<section id=\"claims\"><h2>The paper's claims on this run</h2>\
         <p>Each claim of Section V is judged on two figures per row: the round (or bits) at which R<sub>k</sub> \
         first falls below {} and R<sub>K</sub> = min r<sub>k</sub> at the end. A tuned row is not in the paper's table and is labelled so.</p>\
         <div class=\"scroll\"><table class=\"stack\"><thead><tr><th>claim</th><th>row</th><th>row is</th><th>verdict</th><th>evidence</th></tr></thead><tbody>",
        escape(&s.target_text())
    );
    for c in &s.claims {
        let (kind, class) = if c.as_printed {
            ("as printed in the paper", "")
        } else {
            ("a tuned row, not in the paper", " class=\"tuned\"")
        };
        let _ = write!(
            out,
            "<tr><td data-label=\"claim\">{}</td><td data-label=\"row\" class=\"name\"><strong>{}</strong></td><td data-label=\"row is\"{class}>{kind}</td>\
             <td data-label=\"verdict\"><span class=\"verdict {}\">{}</span></td><td data-label=\"evidence\">{}</td></tr>",
            escape(&c.claim),
            escape(&c.subject),
            verdict_class(c.verdict),
            escape(&c.verdict_text()),
            escape(&c.evidence)
        );
    }
    out.push_str("</tbody></table></div></section>");
}

fn results(out: &mut String, run: &Run) {
    let s = &run.summary;
    let timed = s
        .experiments
        .iter()
        .any(|e| e.latency.is_some() || e.rounds_per_second.is_some());
    let target = escape(&s.target_text());
    // two tables, convergence then messages, so that neither is wider
    // than the page
    // no x*: a classifier's test figures lead in the residuals' place
    let x_star = s.has_x_star();
    let (first, second) = if x_star {
        (
            "<th class=\"num\" title=\"the raw residual at the last round\">final r<sub>k</sub></th>",
            "<th class=\"num\" title=\"the running minimum at the last round\">R<sub>K</sub> = min r<sub>k</sub></th>",
        )
    } else {
        (
            "<th class=\"num\" title=\"at the mean iterate, the last round\">test accuracy</th>",
            "<th class=\"num\" title=\"at the mean iterate, the last round\">test loss</th>",
        )
    };
    let reach = if s.target_test_accuracy.is_some() {
        format!("first round with {target}")
    } else {
        format!("first round with R<sub>k</sub>&nbsp;&lt;&nbsp;{target}")
    };
    let _ = write!(
        out,
        "<section id=\"results\"><h2>Results</h2><div class=\"scroll\"><table><thead><tr>\
         <th>experiment</th><th>algorithm</th><th>compressor</th><th>status</th>\
         {first}{second}<th class=\"num\">{reach}</th>\
         <th class=\"num\">bits sent by then</th>\
         <th class=\"num\">seconds by then</th></tr></thead><tbody>"
    );
    for e in &s.experiments {
        let status_class = status_class(e.status);
        let error = e
            .error
            .as_deref()
            .map(|m| format!("<div class=\"err\">{}</div>", escape(m)))
            .unwrap_or_default();
        let never = || "never".to_string();
        // over seeds: mean ± sd, and how many seeds reached the target
        let opt = |v: Option<f64>| v.map_or("—".to_string(), |v| fixed(v, 4));
        let cells = if x_star {
            super::seeds::cells(e)
        } else {
            Some([
                opt(e.test_accuracy),
                opt(e.test_loss),
                e.rounds_to_target.map_or_else(never, thousands),
                e.bits_to_target.map_or_else(never, thousands),
                seconds_to_target(e),
            ])
        };
        let [fin, min, rounds, bits, secs] = cells.unwrap_or_else(|| {
            [
                sci(e.final_residual),
                sci(e.min_residual),
                e.rounds_to_target.map_or_else(never, thousands),
                e.bits_to_target.map_or_else(never, thousands),
                seconds_to_target(e),
            ]
        });
        let _ = write!(
            out,
            "<tr><td class=\"name\"><strong>{}</strong></td><td>{}</td><td>{}</td>\
             <td><span class=\"{status_class}\">{}</span>{error}</td>\
             <td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
            escape(&e.name),
            escape(e.algorithm.kind().name()),
            escape(&e.compressor.label()),
            escape(e.status.name()),
            fin,
            min,
            rounds,
            bits,
            secs,
        );
    }
    out.push_str(
        "</tbody></table></div><div class=\"scroll\"><table><thead><tr><th>experiment</th>\
         <th class=\"num\" title=\"messages each agent sends per round (SPARQ-SGD: one every sync_every rounds) × vectors in each message, as in the figures' legends\">messages per round × vectors per message</th>\
         <th class=\"num\" title=\"the paper's count per message\">nominal bits per message</th>\
         <th class=\"num\">payload bytes per message</th>\
         <th class=\"num\" title=\"payload and the 40-byte header\">wire bytes per message</th>\
         <th class=\"num\" title=\"every broadcast counted once\">wire bytes sent (per broadcast)</th>\
         <th class=\"num\" title=\"every broadcast counted once per receiving neighbour\">wire bytes delivered (per directed edge)</th>",
    );
    let triggered = s.experiments.iter().any(|e| e.trigger.is_some());
    if triggered {
        out.push_str(
            "<th class=\"num\" title=\"each sent as its 40-byte header alone\">messages the trigger suppressed</th>\
             <th class=\"num\" title=\"suppressed messages times the nominal bits per message\">nominal bits saved</th>",
        );
    }
    if timed {
        out.push_str(
            "<th class=\"num\">round time p50, µs</th><th class=\"num\">round time p99, µs</th>\
             <th class=\"num\">rounds/s</th>",
        );
    }
    out.push_str("</tr></thead><tbody>");
    for e in &s.experiments {
        let _ = write!(
            out,
            "<tr><td class=\"name\"><strong>{}</strong></td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td><td class=\"num\">{}</td>",
            escape(&e.name),
            e.traffic_label().unwrap_or_else(|| "—".to_string()),
            thousands(e.message_bits),
            thousands(e.payload_bytes as u64),
            thousands(e.message_bytes as u64),
            thousands(e.wire_bytes),
            s.bytes_delivered(e)
                .map_or_else(|| "—".to_string(), thousands),
        );
        if triggered {
            let (skipped, saved) = match (e.trigger.as_ref(), e.messages_skipped) {
                (Some(_), Some(k)) => (thousands(k), thousands(k.saturating_mul(e.message_bits))),
                _ => ("—".to_string(), "—".to_string()),
            };
            let _ = write!(
                out,
                "<td class=\"num\">{skipped}</td><td class=\"num\">{saved}</td>"
            );
        }
        if timed {
            let (p50, p99) = e.latency.as_ref().map_or_else(
                || ("—".to_string(), "—".to_string()),
                |l| (fixed(l.round_time.p50_us, 1), fixed(l.round_time.p99_us, 1)),
            );
            let rps = e
                .rounds_per_second
                .map_or_else(|| "—".to_string(), |r| fixed(r, 1));
            let _ = write!(
                out,
                "<td class=\"num\">{p50}</td><td class=\"num\">{p99}</td><td class=\"num\">{rps}</td>"
            );
        }
        out.push_str("</tr>");
    }
    out.push_str("</tbody></table></div>");
    super::seeds::results_note(out, s);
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
    if !notes.is_empty() {
        out.push_str("<ul class=\"notes\">");
        for n in notes {
            let _ = write!(out, "<li>{}</li>", escape(&n));
        }
        out.push_str("</ul>");
    }
    out.push_str("</section>");
}

fn figures(out: &mut String, figs: &[FigureRef<'_>]) {
    out.push_str("<section id=\"figures\"><h2>Figures</h2>");
    for f in figs {
        let id = f.file.trim_end_matches(".svg");
        let _ = write!(
            out,
            "<figure id=\"{}\">{}<figcaption>{} <code>{}</code></figcaption></figure>",
            escape(id),
            inline_svg(f.svg),
            escape(f.caption),
            escape(f.file)
        );
    }
    out.push_str("</section>");
}

fn config(out: &mut String, run: &Run) {
    out.push_str("<section id=\"config\"><h2>Config</h2>");
    match &run.written {
        Some(text) => {
            let _ = write!(
                out,
                "<details><summary>The config as written (<code>{}</code>: the file as given, comments \
                 included; for a grid point of a sweep, the sweep file)</summary><pre>{}</pre></details>",
                super::WRITTEN_CONFIG,
                escape(text)
            );
        }
        None => {
            let _ = write!(
                out,
                "<p>The run folder has no <code>{}</code> (the config as written; runs of older versions \
                 kept only the resolved one).</p>",
                super::WRITTEN_CONFIG
            );
        }
    }
    match &run.config {
        Some(text) => {
            let _ = write!(
                out,
                "<details open><summary>The config as run (<code>config.toml</code>: resolved, paths absolute, \
                 overrides applied)</summary><pre>{}</pre></details>",
                escape(text)
            );
        }
        None => out.push_str("<p>The run folder has no <code>config.toml</code>.</p>"),
    }
    out.push_str("</section>");
}

/// The page.
pub fn page(run: &Run, figs: &[FigureRef<'_>]) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>cpsgd run: {}</title><style>{CSS}</style></head><body><main>",
        escape(&run.summary.config_source)
    );
    header(&mut out, run);
    claims(&mut out, run);
    results(&mut out, run);
    out.push_str(&super::budget::section(run));
    figures(&mut out, figs);
    config(&mut out, run);
    out.push_str("</main></body></html>\n");
    out
}

/// The results table's seconds to target: `never` when the target was
/// not reached, `—` for a summary that has no time (older versions).
fn seconds_to_target(e: &crate::summary::ExperimentSummary) -> String {
    match (e.rounds_to_target, e.seconds_to_target) {
        (None, _) => "never".to_string(),
        (Some(_), Some(t)) => format!("{t:.4}"),
        (Some(_), None) => "—".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_svg_drops_prolog_and_namespace_url() {
        let svg = "<?xml version=\"1.0\"?>\n<svg width=\"1\" xmlns=\"http://www.w3.org/2000/svg\">\n</svg>\n";
        let s = inline_svg(svg);
        assert!(s.starts_with("<svg width=\"1\">"), "{s}");
        assert!(!s.contains("http"));
    }
}
