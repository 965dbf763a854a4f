//! The frontier: configurations grouped over seeds, and `frontier.svg`.

use super::view::{PointView, SweepView, common_target, target_text};
use crate::report::chart::{
    self, Axis, Figure, HLine, LegendEntry, LineStyle, Mark, MarkStyle, Panel,
};
use crate::report::html::sci;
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
        "R_K = min over k of r_k = Σ_i ‖x_i,k − x*‖²  (log scale)",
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
    }
}
