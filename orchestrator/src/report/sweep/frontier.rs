//! The frontier: configurations grouped over seeds and into compressor
//! families, and the frontier figures (`frontier.svg` by nominal bits,
//! and by wire bytes and by seconds).

use super::view::{PointView, SweepView, common_target, target_text};
use crate::report::chart::{
    self, Axis, Figure, HLine, LegendEntry, LineStyle, Mark, MarkStyle, Panel, Series, Shape,
};
use crate::report::format::sci;
use anyhow::Result;
use std::fmt::Write as _;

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

/// What a frontier puts on its horizontal axis: the cost of reaching the
/// target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cost {
    /// The paper's nominal bits, all agents.
    Bits,
    /// Bytes on the wire, headers included, every broadcast once.
    WireBytes,
    /// Seconds from round 0 (measured, or modelled by `[network]`).
    Seconds,
}

impl Cost {
    /// Every cost, in the page's order.
    pub const ALL: [Cost; 3] = [Cost::Bits, Cost::WireBytes, Cost::Seconds];

    /// The figure's file in the sweep folder.
    pub fn file(self) -> &'static str {
        match self {
            Cost::Bits => super::FRONTIER,
            Cost::WireBytes => "frontier_wire_bytes.svg",
            Cost::Seconds => "frontier_seconds.svg",
        }
    }

    /// Plain words: `nominal bits`.
    pub fn words(self) -> &'static str {
        match self {
            Cost::Bits => "nominal bits",
            Cost::WireBytes => "wire bytes",
            Cost::Seconds => "seconds",
        }
    }

    fn axis(self, tt: &str) -> String {
        match self {
            Cost::Bits => format!("nominal bits all agents sent until R_k < {tt} (log scale)"),
            Cost::WireBytes => {
                format!("wire bytes all agents sent until R_k < {tt}, headers included (log scale)")
            }
            Cost::Seconds => format!("seconds from round 0 until R_k < {tt} (log scale)"),
        }
    }

    /// The group's spread of this cost over its seeds.
    pub fn of(self, g: &Group) -> Option<Spread> {
        match self {
            Cost::Bits => g.bits,
            Cost::WireBytes => g.wire_bytes,
            Cost::Seconds => g.seconds,
        }
    }

    fn value(self, v: f64) -> String {
        match self {
            Cost::Seconds => format!("{v:.4} s"),
            _ => crate::report::format::thousands(v.round() as u64),
        }
    }
}

/// One marker of the frontier: a configuration without its seed, and one
/// of its experiments.
#[derive(Debug, Clone)]
pub struct Group {
    /// Legend text.
    pub label: String,
    /// The compressor label of its first run.
    pub compressor: String,
    /// Index of its family in [`families`].
    pub family: usize,
    /// The compressor's parameter (`k`, `b`, levels), when it has one.
    pub param: Option<f64>,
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
    /// Wire bytes to the target, over the same runs.
    pub wire_bytes: Option<Spread>,
    /// Seconds to the target, over those of the same runs that have one.
    pub seconds: Option<Spread>,
    /// Final `R_k`, over the ok runs.
    pub residual: Option<Spread>,
}

/// A compressor family of one experiment, the other keys equal: its
/// groups are joined in order of the compressor's parameter.
#[derive(Debug, Clone)]
pub struct Family {
    /// `CP-SGD-F-C1 · top-k`, with the other varying keys.
    pub label: String,
    /// Its groups, by parameter.
    pub members: Vec<usize>,
}

/// The frontier groups, in grid order then experiment order.
pub fn groups(view: &SweepView) -> Vec<Group> {
    groups_and_families(view).0
}

fn groups_and_families(view: &SweepView) -> (Vec<Group>, Vec<Family>) {
    let mut keys: Vec<(Vec<usize>, String)> = Vec::new();
    let mut out: Vec<Group> = Vec::new();
    let mut family_keys: Vec<(String, String, Vec<usize>)> = Vec::new();
    let mut fams: Vec<Family> = Vec::new();
    for (pi, p) in view.points.iter().enumerate() {
        let config: Vec<usize> = p
            .choice
            .iter()
            .zip(&view.keys)
            .filter(|(_, k)| !k.seed)
            .map(|(c, _)| *c)
            .collect();
        // the family's other keys: all but the seed and the compressors
        let others: Vec<usize> = p
            .choice
            .iter()
            .zip(&view.keys)
            .filter(|(_, k)| !k.seed && !k.key.ends_with("compressor"))
            .map(|(c, _)| *c)
            .collect();
        for name in &p.experiments {
            let key = (config.clone(), name.clone());
            let gi = match keys.iter().position(|k| *k == key) {
                Some(i) => i,
                None => {
                    keys.push(key);
                    let spec = p.experiment(name).map(|e| e.compressor);
                    let compressor = spec.map_or_else(|| "?".to_string(), |c| c.label());
                    let (fam, param) = spec.map_or(("?", None), |c| super::pareto::family(&c));
                    let fam = fam.to_string();
                    let fkey = (name.clone(), fam.clone(), others.clone());
                    let fi = match family_keys.iter().position(|k| *k == fkey) {
                        Some(i) => i,
                        None => {
                            family_keys.push(fkey);
                            fams.push(Family {
                                label: family_label(view, p, name, &fam),
                                members: Vec::new(),
                            });
                            fams.len() - 1
                        }
                    };
                    fams[fi].members.push(out.len());
                    out.push(Group {
                        label: group_label(view, p, name),
                        compressor,
                        family: fi,
                        param,
                        points: Vec::new(),
                        runs: 0,
                        ok: 0,
                        reached: 0,
                        bits: None,
                        wire_bytes: None,
                        seconds: None,
                        residual: None,
                    });
                    out.len() - 1
                }
            };
            out[gi].points.push(pi);
        }
    }
    for (g, (_, name)) in out.iter_mut().zip(&keys) {
        let (mut bits, mut bytes, mut seconds, mut residual) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        g.runs = g.points.len();
        for &pi in &g.points {
            let Some(e) = view.points[pi].experiment(name) else {
                continue;
            };
            if !e.status.finished() {
                continue;
            }
            g.ok += 1;
            if e.min_residual.is_finite() && e.min_residual > 0.0 {
                residual.push(e.min_residual);
            }
            if let Some(b) = e.bits_to_target {
                g.reached += 1;
                bits.push(b as f64);
                bytes.extend(e.wire_bytes_to_target.map(|b| b as f64));
                seconds.extend(e.seconds_to_target.filter(|t| t.is_finite()));
            }
        }
        g.bits = Spread::of(&bits);
        g.wire_bytes = Spread::of(&bytes);
        g.seconds = Spread::of(&seconds);
        g.residual = Spread::of(&residual);
    }
    for f in &mut fams {
        // by parameter, grid order among equals
        f.members.sort_by(|&a, &b| {
            let p = |g: usize| out[g].param.unwrap_or(f64::INFINITY);
            p(a).total_cmp(&p(b)).then(a.cmp(&b))
        });
    }
    (out, fams)
}

/// `experiment · compressor · key=value …` over the varying keys but the
/// seed (a compressor key is named by the compressor label).
fn group_label(view: &SweepView, p: &PointView, experiment: &str) -> String {
    let mut label = experiment.to_string();
    if let Some(e) = p.experiment(experiment) {
        let _ = write!(label, " · {}", e.compressor.label());
    }
    push_keys(&mut label, view, p);
    label
}

/// `experiment · family · key=value …`.
fn family_label(view: &SweepView, p: &PointView, experiment: &str, family: &str) -> String {
    let mut label = format!("{experiment} · {family}");
    push_keys(&mut label, view, p);
    label
}

fn push_keys(label: &mut String, view: &SweepView, p: &PointView) {
    for (k, &c) in view.keys.iter().zip(&p.choice) {
        if k.varying() && !k.seed && !k.key.ends_with("compressor") {
            let _ = write!(label, " · {}={}", k.short, k.slugs[c]);
        }
    }
}

/// Why a group has no marker, for the notes and the page.
pub(super) fn missing(g: &Group) -> Option<String> {
    if g.ok == 0 {
        Some(format!("no run finished ok ({} runs)", g.runs))
    } else if g.reached == 0 {
        Some(format!(
            "never reached the target ({} of {} runs ok, R_K = min r_k {})",
            g.ok,
            g.runs,
            g.residual.map_or_else(|| "—".to_string(), |r| sci(r.mean))
        ))
    } else {
        None
    }
}

/// The marker style of family `f`: its colour and one of three shapes, so
/// neighbouring families differ in both.
fn family_style(f: usize) -> MarkStyle {
    const SHAPES: [Shape; 3] = [Shape::Circle, Shape::Square, Shape::Triangle];
    MarkStyle {
        color: LineStyle::nth(f).color,
        shape: SHAPES[f % SHAPES.len()],
    }
}

/// The Pareto front's line.
fn front_style() -> LineStyle {
    LineStyle {
        color: chart::Color(40, 40, 40),
        dashed: false,
        light: false,
        band: false,
    }
}

/// What [`markers`] places: the markers, where each group's is (`None`
/// for a group not drawn), and a note naming every group without one and
/// why.
struct Placed {
    marks: Vec<Mark>,
    at: Vec<Option<(f64, f64)>>,
    notes: Vec<String>,
}

/// The markers of the groups that have both figures.
fn markers(gs: &[Group], cost: Cost) -> Placed {
    let mut notes = Vec::new();
    let mut marks = Vec::new();
    let mut at: Vec<Option<(f64, f64)>> = vec![None; gs.len()];
    for (i, g) in gs.iter().enumerate() {
        let n = i + 1;
        let why = missing(g).or_else(|| match (cost.of(g), g.residual) {
            (Some(_), Some(_)) => None,
            (None, _) if cost == Cost::Seconds => Some("no seconds to the target recorded".into()),
            _ => Some("no positive, finite R_K".into()),
        });
        if let Some(why) = why {
            notes.push(chart::truncate(&format!("{n}. {}: {why}", g.label), 240));
            continue;
        }
        let (Some(c), Some(r)) = (cost.of(g), g.residual) else {
            continue;
        };
        at[i] = Some((c.mean, r.mean));
        marks.push(Mark {
            x: c.mean,
            y: r.mean,
            x_span: (c.n > 1).then_some((c.min, c.max)),
            y_span: (r.n > 1).then_some((r.min, r.max)),
            style: family_style(g.family),
            tag: n.to_string(),
            hover: format!(
                "{n}. {}: {} {}, R_K = {} (mean of {} runs)",
                g.label,
                cost.value(c.mean),
                cost.words(),
                sci(r.mean),
                c.n
            ),
        });
    }
    Placed { marks, at, notes }
}

/// The lines of a figure with no marker: why, then the notes.
fn nothing_to_place(gs: &[Group], cost: Cost, tt: &str, notes: Vec<String>) -> Vec<String> {
    let why = match cost {
        Cost::Seconds if gs.iter().any(|g| g.reached > 0) => {
            format!("No run that reached R_k < {tt} recorded its seconds to the target.")
        }
        _ => format!(
            "No configuration reached R_k < {tt}, so there is nothing to place on the frontier."
        ),
    };
    let mut lines = vec![why, String::new()];
    if gs.is_empty() {
        lines.push("The sweep has no runs.".to_string());
    }
    lines.extend(notes);
    lines
}

/// Each family's line through its drawn markers, and its legend entry.
fn family_lines(
    gs: &[Group],
    fams: &[Family],
    at: &[Option<(f64, f64)>],
) -> (Vec<Series>, Vec<LegendEntry>) {
    let mut series = Vec::new();
    let mut legend = Vec::new();
    for (fi, f) in fams.iter().enumerate() {
        let drawn: Vec<usize> = f
            .members
            .iter()
            .copied()
            .filter(|&g| at[g].is_some())
            .collect();
        if drawn.is_empty() {
            continue;
        }
        if drawn.len() > 1 {
            series.push(Series {
                points: drawn.iter().filter_map(|&g| at[g]).collect(),
                styles: vec![LineStyle::nth(fi)],
                hover: format!("{}, joined in order of the parameter", f.label),
            });
        }
        let members: Vec<String> = drawn
            .iter()
            .map(|&g| format!("{} {}", g + 1, gs[g].compressor))
            .collect();
        legend.push(LegendEntry {
            label: chart::truncate(&format!("{}: {}", f.label, members.join(", ")), 110),
            style: LineStyle::nth(fi),
            mark: Some(family_style(fi)),
        });
    }
    (series, legend)
}

/// The Pareto front over the drawn markers: its staircase (with two
/// points or more) and its legend entry.
fn pareto_front(at: &[Option<(f64, f64)>], cost: Cost) -> (Option<Series>, LegendEntry) {
    let drawn: Vec<(usize, (f64, f64))> = (0..at.len()).filter_map(|g| Some((g, at[g]?))).collect();
    let pts: Vec<(f64, f64)> = drawn.iter().map(|d| d.1).collect();
    let front = super::pareto::non_dominated(&pts);
    let front_pts: Vec<(f64, f64)> = front.iter().map(|&k| pts[k]).collect();
    let names: Vec<String> = front
        .iter()
        .map(|&k| (drawn[k].0 + 1).to_string())
        .collect();
    let line = (front_pts.len() > 1).then(|| Series {
        points: super::pareto::staircase(&front_pts),
        styles: vec![front_style()],
        hover: format!("Pareto front: {}", names.join(", ")),
    });
    let entry = LegendEntry {
        label: chart::truncate(
            &format!(
                "Pareto front ({}): nothing else needs fewer {} and reaches a lower R_K",
                names.join(", "),
                cost.words()
            ),
            110,
        ),
        style: front_style(),
        mark: None,
    };
    (line, entry)
}

/// The axes holding every marker and its bars: the cost across, `R_K`
/// up, reaching the target; `None` when nothing can be shown.
fn axes(marks: &[Mark], cost: Cost, tt: &str, target: Option<f64>) -> Option<(Axis, Axis)> {
    let spans = |m: &Mark, x: bool| {
        let (v, s) = if x { (m.x, m.x_span) } else { (m.y, m.y_span) };
        [v, s.map_or(v, |s| s.0), s.map_or(v, |s| s.1)]
    };
    let x = Axis::log_narrow(
        &cost.axis(tt),
        marks.iter().flat_map(|m| spans(m, true)),
        0.08,
    );
    // the target bounds the markers from above (a run that reached it
    // ends below it): the axis reaches it, without a margin above
    let y = Axis::log_with_margin(
        "R_K = min over k of r_k = Σ_i ‖x_i,k − x*‖²  (log scale)",
        marks.iter().flat_map(|m| spans(m, false)),
        0.08,
    )
    .map(|a| match target {
        Some(t) => a.reaching(t),
        None => a,
    });
    Some((x?, y?))
}

/// A frontier figure: one marker per group that reached the target, at
/// the mean over seeds of `cost` and of `R_K`, with min–max bars, shaped
/// and coloured by compressor family; each family joined in order of its
/// parameter; the Pareto front drawn as a staircase. The groups without
/// a marker are named in the notes.
pub fn frontier(view: &SweepView, cost: Cost) -> Result<String> {
    let (gs, fams) = groups_and_families(view);
    let target = common_target(view);
    let tt = target_text(view);
    let title = format!(
        "Frontier: {} to reach R_k < {tt} against the R_K reached",
        cost.words()
    );
    let Placed {
        marks,
        at,
        mut notes,
    } = markers(&gs, cost);
    if marks.is_empty() {
        return chart::message(&title, nothing_to_place(&gs, cost, &tt, notes));
    }
    notes.insert(
        0,
        "Each marker: the mean over the seeds of one configuration, numbered as in the table; bars: smallest to largest over the seeds.".to_string(),
    );
    let (mut series, mut legend) = family_lines(&gs, &fams, &at);
    let (front, front_entry) = pareto_front(&at, cost);
    if let Some(front) = front {
        series.insert(0, front);
    }
    legend.push(front_entry);
    let Some((x, y)) = axes(&marks, cost, &tt, target) else {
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
            series,
            hlines,
            marks,
        }],
        legend,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{exp, point, svg_ok, view};
    use super::*;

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
        let svg = frontier(&v, Cost::Bits).unwrap();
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
        svg_ok(&frontier(&one, Cost::Bits).unwrap());
        let none = view(vec![point(
            "0",
            vec![0, 0],
            vec![exp("a", "ok", 3.0, None)],
        )]);
        let svg = frontier(&none, Cost::Bits).unwrap();
        svg_ok(&svg);
        assert!(svg.contains("nothing to place"), "{svg}");
        let empty = view(Vec::new());
        svg_ok(&frontier(&empty, Cost::Bits).unwrap());
    }
}
