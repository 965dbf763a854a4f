//! The sweep's `index.html`: its facts, the frontier with its table, the
//! grid, one row per point and experiment, the failures and the files.

use super::frontier::{Cost, Spread, groups, missing};
use super::view::{PointState, PointView, SweepView, target_text};
use crate::report::html::{CSS, escape, fact, inline_svg, sci, status_class, thousands};
use std::fmt::Write as _;

const SWEEP_CSS: &str = r#"
td.point { white-space: nowrap; font-family: ui-monospace, SFMono-Regular, Menlo, monospace; font-size: 13px; }
td.val { white-space: nowrap; font-family: ui-monospace, SFMono-Regular, Menlo, monospace; font-size: 13px; }
tr.first td { border-top: 2px solid #d5d9df; }
td.gone { color: #8a95a5; }
"#;

fn count(view: &SweepView, f: impl Fn(&PointView) -> bool) -> usize {
    view.points.iter().filter(|p| f(p)).count()
}

fn header(out: &mut String, view: &SweepView) {
    let runs: usize = view.points.iter().map(|p| p.experiments.len()).sum();
    let _ = write!(
        out,
        "<header><h1>cpsgd sweep report</h1><p class=\"sub\">{} grid points ({} experiment runs) from {}, written by cpsgd {}</p><dl class=\"facts\">",
        view.points.len(),
        runs,
        escape(&view.source),
        escape(env!("CARGO_PKG_VERSION"))
    );
    fact(out, "base config", &view.base);
    fact(out, "engine", &view.engine);
    fact(out, "grid points", &view.points.len().to_string());
    fact(
        out,
        "run now",
        &count(view, |p| {
            matches!(p.state, PointState::Ran | PointState::Failed(_))
        })
        .to_string(),
    );
    fact(
        out,
        "finished earlier (skipped)",
        &count(view, |p| p.state == PointState::Skipped).to_string(),
    );
    fact(
        out,
        "failed",
        &count(view, |p| p.failure().is_some()).to_string(),
    );
    fact(
        out,
        "residual target",
        &format!("R_k < {}", target_text(view)),
    );
    out.push_str("</dl>");
    let failed = count(view, |p| p.failure().is_some());
    if failed == 0 {
        let _ = write!(
            out,
            "<p class=\"banner ok\">Every one of the {} grid points finished.</p>",
            view.points.len()
        );
    } else {
        let _ = write!(
            out,
            "<p class=\"banner\"><strong>{failed} of {} grid points failed or did not finish</strong>: see <a href=\"#failures\">Failures</a>.</p>",
            view.points.len()
        );
    }
    out.push_str("</header>");
}

fn grid(out: &mut String, view: &SweepView) {
    out.push_str(
        "<section id=\"grid\"><h2>Grid</h2><p>The grid is the Cartesian product of these values, \
         the first key varying slowest. The frontier averages over <code>seed</code>.</p>\
         <div class=\"scroll\"><table><thead><tr><th>key</th><th>short name</th>\
         <th class=\"num\">how many</th><th>values</th></tr></thead><tbody>",
    );
    if view.keys.is_empty() {
        out.push_str(
            "<tr><td colspan=\"4\">The grid is empty: one point, the base config.</td></tr>",
        );
    }
    for k in &view.keys {
        let vals: Vec<String> = k
            .values
            .iter()
            .map(|v| format!("<code>{}</code>", escape(v)))
            .collect();
        let _ = write!(
            out,
            "<tr><td class=\"val\">{}</td><td class=\"val\">{}</td><td class=\"num\">{}</td><td>{}</td></tr>",
            escape(&k.key),
            escape(&k.short),
            k.values.len(),
            vals.join(", ")
        );
    }
    out.push_str("</tbody></table></div></section>");
}

fn spread_cell(s: Option<Spread>, f: impl Fn(f64) -> String) -> String {
    match s {
        None => "—".into(),
        Some(s) if s.n == 1 || s.min == s.max => f(s.mean),
        Some(s) => format!(
            "{}<br><span class=\"err\">({} – {})</span>",
            f(s.mean),
            f(s.min),
            f(s.max)
        ),
    }
}

fn frontier_section(out: &mut String, view: &SweepView, svgs: &[(Cost, String)]) {
    let tt = escape(&target_text(view));
    let gs = groups(view);
    out.push_str("<section id=\"frontier\"><h2>Frontier</h2>");
    for (cost, svg) in svgs {
        // seconds are known only when the runs measured or modelled time
        if *cost == Cost::Seconds && gs.iter().all(|g| g.seconds.is_none()) {
            continue;
        }
        let _ = write!(
            out,
            "<figure id=\"{}\">{}<figcaption>{} until R<sub>k</sub>&nbsp;&lt;&nbsp;{tt} (log scale) against \
             R<sub>K</sub> = min r<sub>k</sub> (log scale): one marker per configuration and experiment, the mean \
             over seeds, bars from the smallest to the largest seed; marker shape and colour name the compressor \
             family, whose configurations are joined in order of their parameter (k, b); the black staircase is \
             the Pareto front, the configurations no other beats on both axes. Lower left is better. \
             <a href=\"{file}\"><code>{file}</code></a></figcaption></figure>",
            escape(cost.file().trim_end_matches(".svg")),
            inline_svg(svg),
            match cost {
                Cost::Bits => "Nominal bits all agents sent",
                Cost::WireBytes =>
                    "Wire bytes all agents sent (headers included, every broadcast once)",
                Cost::Seconds =>
                    "Seconds from round 0 (process engine: measured; in-process: the modelled clock, the measured computation plus [network]'s links when set)",
            },
            file = escape(cost.file()),
        );
    }
    out.push_str(
        "<div class=\"scroll\"><table><thead><tr><th class=\"num\">#</th><th>configuration</th>\
         <th class=\"num\">runs</th><th class=\"num\">ok</th><th class=\"num\">reached the target</th>\
         <th class=\"num\">nominal bits to the target: mean (min – max)</th>\
         <th class=\"num\">wire bytes to the target: mean (min – max)</th>\
         <th class=\"num\">seconds to the target: mean (min – max)</th>\
         <th class=\"num\">R<sub>K</sub> = min r<sub>k</sub>: mean (min – max)</th><th>points</th></tr></thead><tbody>",
    );
    for (i, g) in gs.iter().enumerate() {
        let links: Vec<String> = g
            .points
            .iter()
            .map(|&pi| point_link(&view.points[pi]))
            .collect();
        let note = missing(g)
            .map(|m| format!("<div class=\"err\">{}</div>", escape(&m)))
            .unwrap_or_default();
        let _ = write!(
            out,
            "<tr><td class=\"num\">{}</td><td>{}{note}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td><td class=\"point\">{}</td></tr>",
            i + 1,
            escape(&g.label),
            g.runs,
            g.ok,
            g.reached,
            spread_cell(g.bits, |v| thousands(v.round() as u64)),
            spread_cell(g.wire_bytes, |v| thousands(v.round() as u64)),
            spread_cell(g.seconds, |v| format!("{v:.4}")),
            spread_cell(g.residual, sci),
            links.join("<br>")
        );
    }
    out.push_str("</tbody></table></div></section>");
}

fn point_link(p: &PointView) -> String {
    if p.has_page {
        format!("<a href=\"runs/{0}/index.html\">{0}</a>", escape(&p.id))
    } else {
        format!("<span class=\"gone\">{}</span>", escape(&p.id))
    }
}

/// The columns of the grid points table after the point and its keys.
const POINT_COLUMNS: [&str; 3] = ["experiment", "compressor", "status"];

fn points(out: &mut String, view: &SweepView) {
    // a key whose short name is a column of its own (`compressor`) is
    // shown by that column, per experiment, and not twice
    let varying: Vec<usize> = (0..view.keys.len())
        .filter(|&i| {
            view.keys[i].varying() && !POINT_COLUMNS.contains(&view.keys[i].short.as_str())
        })
        .collect();
    let tt = escape(&target_text(view));
    out.push_str(
        "<section id=\"points\"><h2>Grid points</h2><p>One row per grid point and experiment; each \
         point links its own run report. Values are written as in the point ids; keys with a single \
         value are only in the grid table.</p>\
         <div class=\"scroll\"><table><thead><tr><th>point</th>",
    );
    for &k in &varying {
        let _ = write!(
            out,
            "<th title=\"grid key {}\"><code>{}</code></th>",
            escape(&view.keys[k].key),
            escape(&view.keys[k].short)
        );
    }
    let _ = write!(
        out,
        "<th>experiment</th><th>compressor</th><th>status</th>\
         <th class=\"num\">R<sub>K</sub> = min r<sub>k</sub></th>\
         <th class=\"num\">first round with R<sub>k</sub>&nbsp;&lt;&nbsp;{tt}</th>\
         <th class=\"num\">bits sent by then</th><th class=\"num\">wire bytes by then</th>\
         <th class=\"num\">seconds by then</th></tr></thead><tbody>"
    );
    for p in &view.points {
        let rows = p.experiments.len().max(1);
        let state = match &p.state {
            PointState::Ran | PointState::Failed(_) => "run now",
            PointState::Skipped => "finished earlier",
            PointState::NotRun => "not run",
        };
        let _ = write!(
            out,
            "<tr class=\"first\"><td class=\"point\" rowspan=\"{rows}\">{}<div class=\"err\">{state}</div></td>",
            point_link(p)
        );
        for &k in &varying {
            let _ = write!(
                out,
                "<td class=\"val\" rowspan=\"{rows}\">{}</td>",
                escape(&view.keys[k].slugs[p.choice[k]])
            );
        }
        if p.experiments.is_empty() {
            out.push_str("<td colspan=\"8\">no experiments</td></tr>");
            continue;
        }
        for (j, name) in p.experiments.iter().enumerate() {
            if j > 0 {
                out.push_str("<tr>");
            }
            let never = || "never".to_string();
            match p.experiment(name) {
                Some(e) => {
                    let class = status_class(e.status);
                    let _ = write!(
                        out,
                        "<td class=\"name\"><strong>{}</strong></td><td>{}</td><td><span class=\"{class}\">{}</span></td>\
                         <td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
                        escape(name),
                        escape(&e.compressor.label()),
                        escape(e.status.name()),
                        sci(e.min_residual),
                        e.rounds_to_target.map_or_else(never, thousands),
                        e.bits_to_target.map_or_else(never, thousands),
                        e.wire_bytes_to_target.map_or_else(never, thousands),
                        match (e.rounds_to_target, e.seconds_to_target) {
                            (None, _) => never(),
                            (Some(_), Some(t)) => format!("{t:.4}"),
                            (Some(_), None) => "—".to_string(),
                        },
                    );
                }
                None => {
                    let status = if p.state == PointState::NotRun {
                        "not-run"
                    } else {
                        "failed"
                    };
                    let _ = write!(
                        out,
                        "<td class=\"name\"><strong>{}</strong></td><td>—</td><td><span class=\"status-bad\">{status}</span></td>\
                         <td class=\"num\">—</td><td class=\"num\">—</td><td class=\"num\">—</td><td class=\"num\">—</td><td class=\"num\">—</td></tr>",
                        escape(name)
                    );
                }
            }
        }
    }
    out.push_str("</tbody></table></div></section>");
}

fn failures(out: &mut String, view: &SweepView) {
    out.push_str("<section id=\"failures\"><h2>Failures</h2>");
    let failed: Vec<(&PointView, String)> = view
        .points
        .iter()
        .filter_map(|p| Some((p, p.failure()?)))
        .collect();
    if failed.is_empty() {
        out.push_str("<p>None: every run of every grid point finished with status ok.</p>");
    } else {
        out.push_str(
            "<p>A failed point is run again by the next <code>cpsgd sweep</code> of the same file \
             and folder, unless it only diverged (which a re-run repeats).</p>\
             <div class=\"scroll\"><table><thead><tr><th>point</th><th>what happened</th></tr></thead><tbody>",
        );
        for (p, why) in failed {
            let _ = write!(
                out,
                "<tr><td class=\"point\">{}</td><td class=\"err\">{}</td></tr>",
                point_link(p),
                escape(&why)
            );
        }
        out.push_str("</tbody></table></div>");
    }
    out.push_str("</section>");
}

fn files(out: &mut String) {
    let link = |f: &str| format!("<a href=\"{0}\"><code>{0}</code></a>", escape(f));
    let _ = write!(
        out,
        "<section id=\"files\"><h2>Files</h2><ul class=\"notes\">\
         <li>{}: one row per grid point and experiment (header documented in docs/guide/sweeps.md)</li>\
         <li>{}, {}, {}: the frontier figures above, by nominal bits, wire bytes and seconds</li>\
         <li>{}: the sweep file as run</li>\
         <li><a href=\"runs/\"><code>runs/&lt;point&gt;/</code></a>: each point's run folder, as <code>cpsgd run</code> writes it</li>\
         </ul></section>",
        link("sweep.csv"),
        link(Cost::Bits.file()),
        link(Cost::WireBytes.file()),
        link(Cost::Seconds.file()),
        link("sweep.toml"),
    );
}

/// The sweep page.
pub fn page(view: &SweepView, frontier_svgs: &[(Cost, String)]) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>cpsgd sweep: {}</title><style>{CSS}{SWEEP_CSS}</style></head><body><main>",
        escape(&view.source)
    );
    header(&mut out, view);
    frontier_section(&mut out, view, frontier_svgs);
    grid(&mut out, view);
    points(&mut out, view);
    failures(&mut out, view);
    files(&mut out);
    out.push_str("</main></body></html>\n");
    out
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
