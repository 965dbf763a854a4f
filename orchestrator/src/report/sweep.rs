//! The report of a sweep folder: `frontier.svg` (bits needed to reach the
//! target residual against the residual reached, one marker per
//! configuration and experiment, aggregated over seeds) and one
//! self-contained `index.html` linking every run's own page.

use super::chart::{self, Axis, Figure, HLine, LegendEntry, LineStyle, Mark, MarkStyle, Panel};
use super::html::{CSS, escape, fact, inline_svg, sci, thousands};
use crate::output::write_atomic;
use crate::summary::{ExperimentSummary, Status, Summary};
use anyhow::Result;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The frontier plot, in the sweep folder.
pub const FRONTIER: &str = "frontier.svg";

/// Everything the sweep report shows.
#[derive(Debug)]
pub struct SweepView {
    /// The sweep file, as given.
    pub source: String,
    /// The base config, as given.
    pub base: String,
    /// `processes` or `in-process`.
    pub engine: String,
    /// The grid keys, in file order.
    pub keys: Vec<KeyView>,
    /// The grid points, in grid order.
    pub points: Vec<PointView>,
}

/// One grid key.
#[derive(Debug)]
pub struct KeyView {
    /// The key as written in the sweep file.
    pub key: String,
    /// Its short name in point ids and labels.
    pub short: String,
    /// Its values as text (TOML, strings bare).
    pub values: Vec<String>,
    /// Its values as they appear in point ids: `top-k-k2`.
    pub slugs: Vec<String>,
    /// True for the top-level `seed`: the frontier averages over it.
    pub seed: bool,
}

impl KeyView {
    /// True when the key takes more than one value.
    pub fn varying(&self) -> bool {
        self.values.len() > 1
    }
}

/// What happened to a grid point in this invocation.
#[derive(Debug, Clone, PartialEq)]
pub enum PointState {
    /// Run now.
    Ran,
    /// Finished by an earlier invocation, not run again.
    Skipped,
    /// Run now, and failed.
    Failed(String),
    /// Not run: the sweep was stopped first.
    NotRun,
}

/// One grid point.
#[derive(Debug)]
pub struct PointView {
    /// Its id, also its folder under `runs/`.
    pub id: String,
    /// Index of its value of every key.
    pub choice: Vec<usize>,
    /// Its experiments, in config order.
    pub experiments: Vec<String>,
    /// What happened.
    pub state: PointState,
    /// Its `summary.json`, when there is one.
    pub summary: Option<Summary>,
    /// True when `runs/<id>/index.html` exists.
    pub has_page: bool,
}

impl PointView {
    /// The summary entry of experiment `name`.
    pub fn experiment(&self, name: &str) -> Option<&ExperimentSummary> {
        self.summary
            .as_ref()?
            .experiments
            .iter()
            .find(|e| e.name == name)
    }

    /// Why the point counts as failed; `None` when every experiment is ok.
    pub fn failure(&self) -> Option<String> {
        match &self.state {
            PointState::Failed(m) => return Some(m.clone()),
            PointState::NotRun => return Some("not run: the sweep was stopped first".into()),
            PointState::Ran | PointState::Skipped => {}
        }
        let Some(s) = &self.summary else {
            return Some("the run wrote no summary.json".into());
        };
        let bad: Vec<String> = s
            .experiments
            .iter()
            .filter(|e| e.status != Status::Ok)
            .map(|e| {
                format!(
                    "{}: {}",
                    e.name,
                    e.error.clone().unwrap_or_else(|| e.status.to_string())
                )
            })
            .collect();
        if s.partial {
            return Some(s.reason.clone().unwrap_or_else(|| "partial run".into()));
        }
        (!bad.is_empty()).then(|| bad.join("; "))
    }
}

/// Mean, smallest and largest of some values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Arithmetic mean.
    pub mean: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// How many.
    pub n: usize,
}

impl Spread {
    /// The spread of `values`; `None` when empty.
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let n = values.len();
        Some(Self {
            mean: values.iter().sum::<f64>() / n as f64,
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            n,
        })
    }
}

/// One marker of the frontier: a configuration without its seed, and one
/// of its experiments.
#[derive(Debug, Clone)]
pub struct Group {
    /// Legend text.
    pub label: String,
    /// Indexes of its grid points (one per seed).
    pub points: Vec<usize>,
    /// Runs of the experiment (one per seed).
    pub runs: usize,
    /// Runs with status ok.
    pub ok: usize,
    /// Ok runs that reached the target.
    pub reached: usize,
    /// Nominal bits to the target, over the ok runs that reached it.
    pub bits: Option<Spread>,
    /// Final `R_k`, over the ok runs.
    pub residual: Option<Spread>,
}

/// The frontier groups, in grid order then experiment order.
pub fn groups(view: &SweepView) -> Vec<Group> {
    let mut keys: Vec<(Vec<usize>, String)> = Vec::new();
    let mut out: Vec<Group> = Vec::new();
    for (pi, p) in view.points.iter().enumerate() {
        let config: Vec<usize> = p
            .choice
            .iter()
            .zip(&view.keys)
            .filter(|(_, k)| !k.seed)
            .map(|(c, _)| *c)
            .collect();
        for name in &p.experiments {
            let key = (config.clone(), name.clone());
            let gi = match keys.iter().position(|k| *k == key) {
                Some(i) => i,
                None => {
                    keys.push(key);
                    out.push(Group {
                        label: group_label(view, p, name),
                        points: Vec::new(),
                        runs: 0,
                        ok: 0,
                        reached: 0,
                        bits: None,
                        residual: None,
                    });
                    out.len() - 1
                }
            };
            out[gi].points.push(pi);
        }
    }
    for (g, (_, name)) in out.iter_mut().zip(&keys) {
        let mut bits = Vec::new();
        let mut residual = Vec::new();
        g.runs = g.points.len();
        for &pi in &g.points {
            let Some(e) = view.points[pi].experiment(name) else {
                continue;
            };
            if e.status != Status::Ok {
                continue;
            }
            g.ok += 1;
            if e.min_residual.is_finite() && e.min_residual > 0.0 {
                residual.push(e.min_residual);
            }
            if let Some(b) = e.bits_to_target {
                g.reached += 1;
                bits.push(b as f64);
            }
        }
        g.bits = Spread::of(&bits);
        g.residual = Spread::of(&residual);
    }
    out
}

/// `experiment · compressor · key=value …` over the varying keys but the
/// seed (a compressor key is named by the compressor label).
fn group_label(view: &SweepView, p: &PointView, experiment: &str) -> String {
    let mut label = experiment.to_string();
    if let Some(e) = p.experiment(experiment) {
        let _ = write!(label, " · {}", e.compressor);
    }
    for (k, &c) in view.keys.iter().zip(&p.choice) {
        if k.varying() && !k.seed && !k.key.ends_with("compressor") {
            let _ = write!(label, " · {}={}", k.short, k.slugs[c]);
        }
    }
    label
}

/// The target residual of every run, when all share one.
fn common_target(view: &SweepView) -> Option<f64> {
    let mut t: Option<f64> = None;
    for s in view.points.iter().filter_map(|p| p.summary.as_ref()) {
        match t {
            None => t = Some(s.target_residual),
            Some(v) if v.to_bits() == s.target_residual.to_bits() => {}
            Some(_) => return None,
        }
    }
    t
}

fn target_text(view: &SweepView) -> String {
    common_target(view).map_or_else(|| "the target".to_string(), |t| format!("{t}"))
}

/// Why a group has no marker, for the notes and the page.
fn missing(g: &Group) -> Option<String> {
    if g.ok == 0 {
        Some(format!("no run finished ok ({} runs)", g.runs))
    } else if g.reached == 0 {
        Some(format!(
            "never reached the target ({} of {} runs ok, final R_k {})",
            g.ok,
            g.runs,
            g.residual.map_or_else(|| "—".to_string(), |r| sci(r.mean))
        ))
    } else {
        None
    }
}

fn legend_label(n: usize, g: &Group) -> String {
    let mut s = format!("{n}. {}", g.label);
    if g.reached < g.runs {
        let _ = write!(s, " ({} of {} runs reached the target)", g.reached, g.runs);
    }
    chart::truncate(&s, 110)
}

/// `frontier.svg`: one marker per group that reached the target, at the
/// mean over seeds, with min–max bars; the others are named in the notes.
pub fn frontier(view: &SweepView) -> Result<String> {
    let gs = groups(view);
    let target = common_target(view);
    let tt = target_text(view);
    let title = format!("Frontier: bits to reach R_k < {tt} against the R_k reached");
    let mut notes = Vec::new();
    let mut marks = Vec::new();
    let mut legend = Vec::new();
    for (i, g) in gs.iter().enumerate() {
        let n = i + 1;
        match (g.bits, g.residual, missing(g)) {
            (Some(b), Some(r), None) => {
                let style = MarkStyle::nth(i);
                marks.push(Mark {
                    x: b.mean,
                    y: r.mean,
                    x_span: (b.n > 1).then_some((b.min, b.max)),
                    y_span: (r.n > 1).then_some((r.min, r.max)),
                    style,
                    tag: n.to_string(),
                });
                legend.push(LegendEntry {
                    label: legend_label(n, g),
                    style: LineStyle::nth(i),
                    mark: Some(style),
                });
            }
            (_, _, why) => notes.push(chart::truncate(
                &format!(
                    "{n}. {}: {}",
                    g.label,
                    why.unwrap_or_else(|| "no positive, finite R_k".into())
                ),
                240,
            )),
        }
    }
    if marks.is_empty() {
        let mut lines = vec![
            format!(
                "No configuration reached R_k < {tt}, so there is nothing to place on the frontier."
            ),
            String::new(),
        ];
        if gs.is_empty() {
            lines.push("The sweep has no runs.".to_string());
        }
        lines.extend(notes);
        return chart::message(&title, lines);
    }
    notes.insert(
        0,
        "Each marker: the mean over the seeds of one configuration; bars: smallest to largest over the seeds.".to_string(),
    );
    let x = Axis::log_with_margin(
        &format!("nominal bits all agents sent until R_k < {tt} (log scale)"),
        marks.iter().flat_map(|m| {
            [
                m.x,
                m.x_span.map_or(m.x, |s| s.0),
                m.x_span.map_or(m.x, |s| s.1),
            ]
        }),
        0.08,
    );
    // the target bounds the markers from above (a run that reached it
    // ends below it): the axis reaches it, without a margin above
    let y = Axis::log_with_margin(
        "final R_k = min over t of Σ_i ‖x_i,t − x*‖²  (log scale)",
        marks.iter().flat_map(|m| {
            [
                m.y,
                m.y_span.map_or(m.y, |s| s.0),
                m.y_span.map_or(m.y, |s| s.1),
            ]
        }),
        0.08,
    )
    .map(|a| match target {
        Some(t) => a.reaching(t),
        None => a,
    });
    let (Some(x), Some(y)) = (x, y) else {
        return chart::message(&title, notes);
    };
    let mut hlines = Vec::new();
    if let Some(t) = target.filter(|t| t.is_finite() && *t > 0.0) {
        hlines.push(HLine {
            y: t,
            style: LineStyle::reference(),
        });
        legend.push(LegendEntry {
            label: format!("target R_k = {t}"),
            style: LineStyle::reference(),
            mark: None,
        });
    }
    chart::render(&Figure {
        title,
        panels: vec![Panel {
            title: String::new(),
            x,
            y,
            series: Vec::new(),
            hlines,
            marks,
        }],
        legend,
        notes,
    })
}

/// Writes `frontier.svg` and `index.html` into the sweep folder `dir`;
/// returns their paths.
pub fn write(dir: &Path, view: &SweepView) -> Result<Vec<PathBuf>> {
    let svg = frontier(view)?;
    let f = dir.join(FRONTIER);
    write_atomic(&f, svg.as_bytes())?;
    let i = dir.join(super::INDEX);
    write_atomic(&i, page(view, &svg).as_bytes())?;
    Ok(vec![f, i])
}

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
         <th class=\"num\">values</th><th>values</th></tr></thead><tbody>",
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
            "{} <span class=\"err\">({} – {})</span>",
            f(s.mean),
            f(s.min),
            f(s.max)
        ),
    }
}

fn frontier_section(out: &mut String, view: &SweepView, svg: &str) {
    let tt = escape(&target_text(view));
    let _ = write!(
        out,
        "<section id=\"frontier\"><h2>Frontier</h2><figure>{}<figcaption>Nominal bits sent until \
         R<sub>k</sub>&nbsp;&lt;&nbsp;{tt} (log scale) against the final R<sub>k</sub> (log scale); \
         one marker per configuration and experiment, the mean over seeds, bars from the smallest \
         to the largest seed. Lower left is better. <code>{FRONTIER}</code></figcaption></figure>",
        inline_svg(svg)
    );
    out.push_str(
        "<div class=\"scroll\"><table><thead><tr><th class=\"num\">#</th><th>configuration</th>\
         <th class=\"num\">runs</th><th class=\"num\">ok</th><th class=\"num\">reached the target</th>\
         <th class=\"num\">bits to the target: mean (min – max)</th>\
         <th class=\"num\">final R<sub>k</sub>: mean (min – max)</th><th>points</th></tr></thead><tbody>",
    );
    for (i, g) in groups(view).iter().enumerate() {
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
             <td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"point\">{}</td></tr>",
            i + 1,
            escape(&g.label),
            g.runs,
            g.ok,
            g.reached,
            spread_cell(g.bits, |v| thousands(v.round() as u64)),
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

fn points(out: &mut String, view: &SweepView) {
    let varying: Vec<usize> = (0..view.keys.len())
        .filter(|&i| view.keys[i].varying())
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
         <th class=\"num\">final R<sub>k</sub></th>\
         <th class=\"num\">first round with R<sub>k</sub>&nbsp;&lt;&nbsp;{tt}</th>\
         <th class=\"num\">bits sent by then</th><th class=\"num\">wire bytes by then</th>\
         </tr></thead><tbody>"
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
            out.push_str("<td colspan=\"7\">no experiments</td></tr>");
            continue;
        }
        for (j, name) in p.experiments.iter().enumerate() {
            if j > 0 {
                out.push_str("<tr>");
            }
            let never = || "never".to_string();
            match p.experiment(name) {
                Some(e) => {
                    let class = if e.status == Status::Ok {
                        "status-ok"
                    } else {
                        "status-bad"
                    };
                    let _ = write!(
                        out,
                        "<td class=\"name\"><strong>{}</strong></td><td>{}</td><td><span class=\"{class}\">{}</span></td>\
                         <td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
                        escape(name),
                        escape(&e.compressor),
                        escape(e.status.name()),
                        sci(e.min_residual),
                        e.rounds_to_target.map_or_else(never, thousands),
                        e.bits_to_target.map_or_else(never, thousands),
                        e.wire_bytes_to_target.map_or_else(never, thousands),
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
                         <td class=\"num\">—</td><td class=\"num\">—</td><td class=\"num\">—</td><td class=\"num\">—</td></tr>",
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
    let _ = write!(
        out,
        "<section id=\"files\"><h2>Files</h2><ul class=\"notes\">\
         <li><code>sweep.csv</code>: one row per grid point and experiment (header documented in README.md)</li>\
         <li><code>{FRONTIER}</code>: the frontier plot above</li>\
         <li><code>sweep.toml</code>: the sweep file as run</li>\
         <li><code>runs/&lt;point&gt;/</code>: each point's run folder, as <code>cpsgd run</code> writes it</li>\
         </ul></section>"
    );
}

/// The sweep page.
pub fn page(view: &SweepView, frontier_svg: &str) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>cpsgd sweep: {}</title><style>{CSS}{SWEEP_CSS}</style></head><body><main>",
        escape(&view.source)
    );
    header(&mut out, view);
    frontier_section(&mut out, view, frontier_svg);
    grid(&mut out, view);
    points(&mut out, view);
    failures(&mut out, view);
    files(&mut out);
    out.push_str("</main></body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::GraphSummary;

    fn exp(name: &str, status: &str, residual: f64, bits: Option<u64>) -> ExperimentSummary {
        // through JSON, so optional fields added later take their defaults
        let mut e: ExperimentSummary = serde_json::from_value(serde_json::json!({
            "name": name,
            "algorithm": "cp-sgd",
            "compressor": "top-2",
            "status": status,
            "rounds": 30,
            "rounds_completed": 30,
            "final_residual": 0.0,
            "min_residual": 0.0,
            "bits": 1000,
            "wire_bytes": 2000,
            "payload_bytes": 8,
            "message_bytes": 48,
            "message_bits": 40,
            "rounds_to_target": bits.map(|b| b / 10),
            "bits_to_target": bits,
            "wire_bytes_to_target": bits.map(|b| b * 2),
            "wall_seconds": 0.1,
        }))
        .expect("an experiment summary");
        e.final_residual = residual;
        e.min_residual = residual;
        e
    }

    fn summary(experiments: Vec<ExperimentSummary>) -> Summary {
        Summary {
            cpsgd_version: "0".into(),
            partial: false,
            reason: None,
            engine: crate::summary::Engine::InProcess,
            transport: None,
            config_source: "x".into(),
            agents: 4,
            dim: 6,
            rounds: 30,
            seed: 1,
            graph: GraphSummary {
                kind: shared::config::GraphKind::Ring,
                edges: 4,
                max_degree: 2,
                laplacian_lambda2: 2.0,
                mixing_spectral_gap: 0.3,
            },
            x_star: vec![0.0; 6],
            f_star: 0.5,
            optimum_grad_norm: 1e-12,
            target_residual: 1.0,
            wall_seconds: 0.2,
            experiments,
            claims: Vec::new(),
        }
    }

    fn point(id: &str, choice: Vec<usize>, e: Vec<ExperimentSummary>) -> PointView {
        PointView {
            id: id.into(),
            choice,
            experiments: e.iter().map(|e| e.name.clone()).collect(),
            state: PointState::Ran,
            summary: Some(summary(e)),
            has_page: true,
        }
    }

    fn view(points: Vec<PointView>) -> SweepView {
        SweepView {
            source: "s.toml".into(),
            base: "b.toml".into(),
            engine: "in-process".into(),
            keys: vec![
                KeyView {
                    key: "experiment.0.eta".into(),
                    short: "eta".into(),
                    values: vec!["0.02".into(), "0.05".into()],
                    slugs: vec!["0.02".into(), "0.05".into()],
                    seed: false,
                },
                KeyView {
                    key: "seed".into(),
                    short: "seed".into(),
                    values: vec!["1".into(), "2".into()],
                    slugs: vec!["1".into(), "2".into()],
                    seed: true,
                },
            ],
            points,
        }
    }

    fn svg_ok(svg: &str) -> roxmltree::Document<'_> {
        let doc = roxmltree::Document::parse(svg).expect("the frontier is XML");
        assert_eq!(doc.root_element().tag_name().name(), "svg");
        doc
    }

    #[test]
    fn groups_average_over_seeds_only() {
        let v = view(vec![
            point("0", vec![0, 0], vec![exp("a", "ok", 0.2, Some(100))]),
            point("1", vec![0, 1], vec![exp("a", "ok", 0.4, Some(300))]),
            point("2", vec![1, 0], vec![exp("a", "ok", 2.0, None)]),
            point("3", vec![1, 1], vec![exp("a", "diverged", f64::NAN, None)]),
        ]);
        let g = groups(&v);
        assert_eq!(g.len(), 2);
        assert_eq!(g[0].points, [0, 1]);
        assert_eq!((g[0].runs, g[0].ok, g[0].reached), (2, 2, 2));
        let b = g[0].bits.unwrap();
        assert_eq!((b.mean, b.min, b.max, b.n), (200.0, 100.0, 300.0, 2));
        assert!((g[0].residual.unwrap().mean - 0.3).abs() < 1e-12);
        assert!(g[0].label.contains("eta=0.02") && !g[0].label.contains("seed"));
        assert_eq!((g[1].runs, g[1].ok, g[1].reached), (2, 1, 0));
        assert!(g[1].bits.is_none());
        assert!(missing(&g[1]).unwrap().contains("never reached"));
        let svg = frontier(&v).unwrap();
        let doc = svg_ok(&svg);
        let text: String = doc
            .descendants()
            .filter_map(|n| n.text())
            .collect::<Vec<_>>()
            .join("\n");
        assert!(text.contains("1. a · top-2 · eta=0.02"), "{text}");
        assert!(text.contains("never reached"), "{text}");
    }

    #[test]
    fn the_frontier_is_valid_with_one_point_or_none_reaching_the_target() {
        let one = view(vec![point(
            "0",
            vec![0, 0],
            vec![exp("a", "ok", 0.5, Some(10_000))],
        )]);
        svg_ok(&frontier(&one).unwrap());
        let none = view(vec![point(
            "0",
            vec![0, 0],
            vec![exp("a", "ok", 3.0, None)],
        )]);
        let svg = frontier(&none).unwrap();
        svg_ok(&svg);
        assert!(svg.contains("nothing to place"), "{svg}");
        let empty = view(Vec::new());
        svg_ok(&frontier(&empty).unwrap());
        let page = page(&one, &frontier(&one).unwrap());
        assert!(page.contains("href=\"runs/0/index.html\""));
        assert!(!page.contains("http"), "the page fetches nothing");
    }

    #[test]
    fn failures_name_what_went_wrong() {
        let mut p = point("0", vec![0, 0], vec![exp("a", "diverged", f64::NAN, None)]);
        assert!(p.failure().unwrap().contains("a: diverged"));
        p.state = PointState::NotRun;
        p.summary = None;
        assert!(p.failure().unwrap().contains("not run"));
        let ok = point("1", vec![0, 0], vec![exp("a", "ok", 0.5, Some(1))]);
        assert_eq!(ok.failure(), None);
    }
}
