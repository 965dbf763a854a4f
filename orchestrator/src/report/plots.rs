//! The run's figures: `R_k` against rounds, nominal bits, wire bytes and
//! time, wire bytes per agent per round, and the latency percentile
//! distributions.

use super::chart::{
    self, Axis, Figure, LegendEntry, LineStyle, Mark, Panel, Series, decimate, duplicates, truncate,
};
use super::format::sci;
use super::goal;
use super::load::{Experiment, Run};
use super::percentile_axis;
use anyhow::Result;
use shared::metrics::TraceRow;

/// What the residual figures put on the horizontal axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResidualAxis {
    /// The round (the paper's Fig. 1).
    Round,
    /// Cumulative nominal bits (the paper's Fig. 2).
    Bits,
    /// Cumulative wire bytes, headers included.
    WireBytes,
    /// `time_s`: seconds from round 0.
    Time,
}

impl ResidualAxis {
    pub(super) fn of(self, r: &TraceRow) -> f64 {
        match self {
            ResidualAxis::Round => r.round as f64,
            ResidualAxis::Bits => r.bits as f64,
            ResidualAxis::WireBytes => r.wire_bytes as f64,
            ResidualAxis::Time => r.time_s,
        }
    }

    /// The unit of a hover text: `round`, `nominal bits`, `wire bytes`, `s`.
    pub(super) fn short(self) -> &'static str {
        match self {
            ResidualAxis::Round => "round",
            ResidualAxis::Bits => "nominal bits",
            ResidualAxis::WireBytes => "wire bytes",
            ResidualAxis::Time => "s",
        }
    }

    pub(super) fn desc(self) -> &'static str {
        match self {
            ResidualAxis::Round => "round k",
            ResidualAxis::Bits => "cumulative nominal bits, all agents",
            ResidualAxis::WireBytes => "cumulative wire bytes (headers included), all agents",
            ResidualAxis::Time => {
                "seconds since round 0 (processes: measured; in-process: modelled)"
            }
        }
    }

    /// Log for all but the round: the uncompressed curves of bits, bytes
    /// and seconds would squeeze the others into a corner of a linear axis.
    pub(super) fn is_log(self) -> bool {
        self != ResidualAxis::Round
    }

    /// Whether a point `(x, y)` can be drawn against this axis (`y` finite).
    pub(super) fn shows(self, x: f64, y: f64) -> bool {
        x.is_finite() && (!self.is_log() || x > 0.0) && y.is_finite()
    }

    /// The horizontal axis over `xs`; `None` when a log axis has no
    /// positive value.
    pub(super) fn axis(self, xs: impl Iterator<Item = f64>) -> Option<Axis> {
        if self.is_log() {
            Axis::log(&format!("{} (log scale)", self.desc()), xs)
        } else {
            Some(Axis::linear_from_zero(self.desc(), xs))
        }
    }

    fn title(self) -> &'static str {
        match self {
            ResidualAxis::Round => "Residual R_k against the round (the paper's Fig. 1)",
            ResidualAxis::Bits => "Residual R_k against the nominal bits sent (the paper's Fig. 2)",
            ResidualAxis::WireBytes => "Residual R_k against the bytes put on the wire",
            ResidualAxis::Time => "Residual R_k against time",
        }
    }
}

const R_DESC: &str = "R_k = min over t ≤ k of r_t,  r_t = Σ_i ‖x_i,t − x*‖²  (log scale)";

/// Why an experiment has no curve, for the notes.
fn why_missing(e: &Experiment, what: &str) -> String {
    let s = &e.summary;
    let mut why = if e.trace.is_empty() {
        e.notes
            .iter()
            .find(|n| n.contains("trace"))
            .cloned()
            .unwrap_or_else(|| "no trace rows".to_string())
    } else {
        what.to_string()
    };
    if s.status != crate::summary::Status::Ok {
        why = format!("{why}; status {}", s.status);
        if let Some(err) = &s.error {
            why = format!("{why}: {err}");
        }
    }
    truncate(&format!("no curve for {}: {why}", s.name), 240)
}

/// The curve of one experiment; empty when it has no point to show.
struct Curve<'a> {
    /// Index of the experiment (and so its colour).
    index: usize,
    experiment: &'a Experiment,
    points: Vec<(f64, f64)>,
}

/// Curves of every experiment, thinned.
fn curves(run: &Run, points: impl Fn(&Experiment) -> Vec<(f64, f64)>) -> Vec<Curve<'_>> {
    run.experiments
        .iter()
        .enumerate()
        .map(|(index, experiment)| Curve {
            index,
            experiment,
            points: decimate(points(experiment)),
        })
        .collect()
}

/// One series per curve that has points, styled by its experiment's
/// index, with the hover text `hover` gives it: the drawing loop of every
/// figure whose curves need no legend of their own.
fn series_of(
    cs: &[Curve<'_>],
    style: impl Fn(usize) -> LineStyle,
    hover: impl Fn(&Curve<'_>) -> String,
) -> Vec<Series> {
    cs.iter()
        .filter(|c| !c.points.is_empty())
        .map(|c| Series {
            points: c.points.clone(),
            styles: vec![style(c.index)],
            hover: hover(c),
        })
        .collect()
}

/// `name: what = y at <x> x` of the last point, the hover text of a
/// curve; `x` is `round`, `nominal bits`, `wire bytes` or `s`.
fn last_point(c: &Curve<'_>, what: &str, x: &str) -> String {
    let name = &c.experiment.summary.name;
    match c.points.last() {
        Some(&(px, py)) => {
            let at = if px.fract() == 0.0 && (0.0..1e15).contains(&px) {
                super::format::thousands(px as u64)
            } else {
                sci(px)
            };
            match x {
                "s" => format!("{name}: {what} = {} at {at} s", sci(py)),
                _ => format!("{name}: {what} = {} at {x} {at}", sci(py)),
            }
        }
        None => name.clone(),
    }
}

/// Series and legend of curves: identical curves share one striped series
/// and say so in the legend.
fn series_and_legend(
    curves: &[Curve<'_>],
    missing: &str,
    what: &str,
    x: &str,
) -> (Vec<Series>, Vec<LegendEntry>, Vec<String>) {
    let refs: Vec<&[(f64, f64)]> = curves.iter().map(|c| c.points.as_slice()).collect();
    let dups = duplicates(&refs);
    let mut series: Vec<Series> = Vec::new();
    // series index of every curve drawn
    let mut drawn: Vec<Option<usize>> = vec![None; curves.len()];
    let mut legend = Vec::new();
    let mut notes = Vec::new();
    for (k, (c, dup)) in curves.iter().zip(dups).enumerate() {
        let (i, e, pts) = (&c.index, c.experiment, &c.points);
        if pts.is_empty() {
            notes.push(why_missing(e, missing));
            continue;
        }
        let style = LineStyle::nth(*i);
        let mut label = e.summary.legend_label();
        match dup.and_then(|j| Some((j, drawn[j]?))) {
            Some((j, s)) => {
                label = format!(
                    "{label} (same curve as {})",
                    curves[j].experiment.summary.name
                );
                series[s].styles.push(style);
                series[s].hover = format!("{label}; {}", series[s].hover);
                drawn[k] = Some(s);
            }
            None => {
                drawn[k] = Some(series.len());
                series.push(Series {
                    points: pts.clone(),
                    styles: vec![style],
                    hover: last_point(c, what, x),
                });
            }
        }
        legend.push(LegendEntry {
            label,
            style,
            mark: None,
        });
    }
    (series, legend, notes)
}

/// `R_k` (solid) and the raw `r_k` (pale, same colour) on a log axis
/// against `x` (log too for bits and bytes, whose uncompressed curves would
/// squeeze the others into a corner of a linear axis), with a marker where
/// each experiment first reaches the target.
pub fn residual(run: &Run, x: ResidualAxis) -> Result<String> {
    let shown = |a: f64, b: f64| x.shows(a, b) && b > 0.0;
    let cs = curves(run, |e| {
        e.trace
            .iter()
            .map(|r| (x.of(r), r.min_residual))
            .filter(|&(a, b)| shown(a, b))
            .collect()
    });
    let raw = curves(run, |e| {
        e.trace
            .iter()
            .map(|r| (x.of(r), r.residual))
            .filter(|&(a, b)| shown(a, b))
            .collect()
    });
    let (mut series, mut legend, notes) = series_and_legend(
        &cs,
        "no positive, finite R_k to draw on a log axis",
        "last R_k",
        x.short(),
    );
    // the raw residual first, so the running minimum is drawn over it
    let pale = series_of(
        &raw,
        |i| LineStyle::nth(i).lighter(),
        |c| last_point(c, "raw r_k, last", x.short()),
    );
    // a run over seeds: the spread of R_k behind its median
    let bands = goal::seed_bands(run, |r| x.of(r), |r| r.min_residual, shown, "R_k");
    let target = run.summary.target_residual;
    let all_y = series
        .iter()
        .chain(&pale)
        .chain(&bands)
        .flat_map(|s| s.points.iter().map(|p| p.1));
    let Some(y) = Axis::log(R_DESC, all_y.chain([target])) else {
        let mut lines = vec!["Nothing to draw.".to_string()];
        lines.extend(notes);
        return chart::message(x.title(), lines);
    };
    let all_x = series
        .iter()
        .chain(&pale)
        .chain(&bands)
        .flat_map(|s| s.points.iter().map(|p| p.0));
    let Some(xa) = x.axis(all_x) else {
        let mut lines = vec!["Nothing to draw: no message was sent.".to_string()];
        lines.extend(notes);
        return chart::message(x.title(), lines);
    };
    let marks = first_below_target(run, x, shown);
    let mut hlines = Vec::new();
    if target.is_finite() && target > 0.0 {
        let (line, entry) = goal::target_line(target, target_label(run));
        hlines.push(line);
        legend.push(entry);
    }
    legend.extend(residual_keys(run, !pale.is_empty(), !marks.is_empty()));
    let mut all = bands;
    all.extend(pale);
    all.append(&mut series);
    chart::render(&Figure {
        title: x.title().to_string(),
        panels: vec![Panel {
            title: String::new(),
            x: xa,
            y,
            series: all,
            hlines,
            marks,
        }],
        legend,
        notes,
    })
}

/// A dot where each experiment's R_k first falls below the target, when
/// that point is on the figure.
fn first_below_target(run: &Run, x: ResidualAxis, shown: impl Fn(f64, f64) -> bool) -> Vec<Mark> {
    let target = run.summary.target_residual;
    let mut marks = Vec::new();
    for (i, e) in run.experiments.iter().enumerate() {
        if let Some(hit) = e.trace.iter().find(|r| r.min_residual < target)
            && shown(x.of(hit), hit.min_residual)
        {
            let hover = format!(
                "{}: R_k = {} < {} first at round {} ({} {})",
                e.summary.name,
                sci(hit.min_residual),
                run.summary.target_text(),
                hit.round,
                sci(x.of(hit)),
                x.short()
            );
            marks.push(goal::first_reached(i, x.of(hit), hit.min_residual, hover));
        }
    }
    marks
}

/// The residual figure's keys beyond its curves: the seeds' bands, the
/// pale raw r_k and the dots, each when drawn.
fn residual_keys(run: &Run, pale: bool, dots: bool) -> Vec<LegendEntry> {
    let mut keys = Vec::new();
    if let Some(n) = run.experiments.iter().find_map(|e| e.spread.as_ref()) {
        keys.push(LegendEntry {
            label: format!(
                "lines: medians over {} seeds; band: their smallest to largest R_k",
                n.seeds
            ),
            style: LineStyle::nth(7).band(),
            mark: None,
        });
    }
    if pale {
        keys.push(LegendEntry {
            label: "pale: the raw r_k of the same colour".to_string(),
            style: LineStyle::nth(7).lighter(),
            mark: None,
        });
    }
    if dots {
        keys.push(goal::dot_legend("R_k first falls below the target"));
    }
    keys
}

/// `target R_k = 0.5`, or `target R_k = 0.01 r_0 = 0.17` for a relative one.
pub fn target_label(run: &Run) -> String {
    format!("target R_k = {}", run.summary.target_text())
}

/// The consensus error and `‖∇f(x̄)‖²` against the round, log scales, one
/// panel each: what `r_k` alone does not tell apart (the agents disagree,
/// or agree on a point that is not stationary).
pub fn convergence(run: &Run) -> Result<String> {
    let title = "Consensus error and gradient norm against the round";
    let panel = |desc: &str, ptitle: &str, f: fn(&TraceRow) -> f64| {
        let cs = curves(run, |e| {
            e.trace
                .iter()
                .map(|r| (r.round as f64, f(r)))
                .filter(|&(a, b)| a.is_finite() && b.is_finite() && b > 0.0)
                .collect()
        });
        let series = series_of(&cs, LineStyle::nth, |c| last_point(c, ptitle, "round"));
        let y = Axis::log(
            desc,
            series.iter().flat_map(|s| s.points.iter().map(|p| p.1)),
        )?;
        let x = Axis::linear_from_zero(
            "round k",
            series.iter().flat_map(|s| s.points.iter().map(|p| p.0)),
        );
        Some(Panel {
            title: ptitle.to_string(),
            x,
            y,
            series,
            hlines: Vec::new(),
            marks: Vec::new(),
        })
    };
    let panels: Vec<Panel> = [
        panel(
            "(1/n) Σ_i ‖x_i − x̄‖²  (log scale)",
            "consensus error",
            |r| r.consensus_error,
        ),
        panel(
            "‖∇f(x̄)‖²  (log scale)",
            "gradient norm at the mean",
            |r| r.grad_norm_sq,
        ),
    ]
    .into_iter()
    .flatten()
    .collect();
    let cs = curves(run, |e| {
        e.trace.iter().map(|r| (r.round as f64, 1.0)).collect()
    });
    let (_, legend, notes) = series_and_legend(&cs, "no trace rows", "", "round");
    if panels.is_empty() {
        let mut lines = vec![
            "Nothing to draw: no positive, finite consensus error or gradient norm.".to_string(),
        ];
        lines.extend(notes);
        lines.push("Experiments of this run:".to_string());
        lines.extend(
            run.experiments
                .iter()
                .map(|e| format!("  {}", e.summary.name)),
        );
        return chart::message(title, lines);
    }
    chart::render(&Figure {
        title: title.to_string(),
        panels,
        legend,
        notes,
    })
}

/// Wire bytes per agent per round: `Δwire_bytes / Δround / agents` between
/// consecutive trace rows, at the later row's round.
pub fn per_round_bytes(rows: &[TraceRow], agents: usize) -> Vec<(f64, f64)> {
    let n = agents.max(1) as f64;
    rows.windows(2)
        .filter(|w| w[1].round > w[0].round && w[1].wire_bytes >= w[0].wire_bytes)
        .map(|w| {
            let dr = (w[1].round - w[0].round) as f64;
            let db = (w[1].wire_bytes - w[0].wire_bytes) as f64;
            (w[1].round as f64, db / dr / n)
        })
        .collect()
}

/// Wire bytes per agent per round against the round.
pub fn bytes_per_round(run: &Run) -> Result<String> {
    let agents = run.summary.agents;
    let cs = curves(run, |e| per_round_bytes(&e.trace, agents));
    line_figure(
        &cs,
        "Wire bytes per agent per round (headers included)",
        "wire bytes per agent per round",
        "a single trace row: no round to take a difference over",
        "wire bytes per agent in the last round",
    )
}

/// Edges up in each logged round (`active_edges`), against the round.
pub fn edges_per_round(run: &Run) -> Result<String> {
    let cs = curves(run, |e| {
        e.trace
            .iter()
            .filter(|r| r.round > 0)
            .filter_map(|r| Some((r.round as f64, r.active_edges? as f64)))
            .collect()
    });
    line_figure(
        &cs,
        &format!(
            "Edges up per round (the base graph has {})",
            run.summary.graph.edges
        ),
        "edges up in round k",
        "a trace without the active_edges column (an older version)",
        "edges up in the last round",
    )
}

/// Nominal bits the event trigger saved, cumulative, against the round:
/// each suppressed message would have cost the experiment's nominal bits
/// per message. Experiments without a trigger are left out.
pub fn bits_saved(run: &Run) -> Result<String> {
    let cs: Vec<Curve<'_>> = curves(run, |e| {
        let per = e.summary.message_bits as f64;
        e.trace
            .iter()
            .filter_map(|r| Some((r.round as f64, r.messages_skipped? as f64 * per)))
            .collect()
    })
    .into_iter()
    .filter(|c| c.experiment.summary.trigger.is_some())
    .collect();
    line_figure(
        &cs,
        "Nominal bits the event trigger saved (cumulative)",
        "nominal bits not sent",
        "a trace without the messages_skipped column (an older version)",
        "bits saved by the last round",
    )
}

/// One panel of lines against the round, a legend, and notes for the
/// curves with nothing to draw.
fn line_figure(
    cs: &[Curve<'_>],
    title: &str,
    y_desc: &str,
    missing: &str,
    what: &str,
) -> Result<String> {
    let (series, legend, notes) = series_and_legend(cs, missing, what, "round");
    if series.is_empty() {
        let mut lines = vec!["Nothing to draw.".to_string()];
        lines.extend(notes);
        return chart::message(title, lines);
    }
    let x = Axis::linear_from_zero(
        "round k",
        series.iter().flat_map(|s| s.points.iter().map(|p| p.0)),
    );
    let y = Axis::linear_with_headroom(
        y_desc,
        series.iter().flat_map(|s| s.points.iter().map(|p| p.1)),
    );
    chart::render(&Figure {
        title: title.to_string(),
        panels: vec![Panel {
            title: String::new(),
            x,
            y,
            series,
            hlines: Vec::new(),
            marks: Vec::new(),
        }],
        legend,
        notes,
    })
}

/// Latency percentile distributions: round time (all agents) and message
/// latency (all directed edges), one line per experiment.
pub fn latency(run: &Run) -> Result<String> {
    let title = "Latency percentile distribution";
    let names: Vec<String> = run
        .experiments
        .iter()
        .map(|e| e.summary.name.clone())
        .collect();
    if !run.has_process_engine() {
        return chart::message(title, in_process_latency_note(run, &names));
    }
    let round_curves = curves(run, |e| {
        e.latency
            .as_ref()
            .map(|l| percentile_axis::curve(&l.round_time))
            .unwrap_or_default()
    });
    let message_curves = curves(run, |e| {
        e.latency
            .as_ref()
            .map(|l| percentile_axis::curve(&l.message))
            .unwrap_or_default()
    });
    let (legend, notes) = latency_legend(run);
    // one latency range for both panels, so their heights compare
    let all_y: Vec<f64> = round_curves
        .iter()
        .chain(&message_curves)
        .flat_map(|c| c.points.iter().map(|p| p.1))
        .collect();
    let panel = |title: &str, cs: &[Curve<'_>]| {
        let series = series_of(cs, LineStyle::nth, |c| {
            format!(
                "{}: {title}, largest {} µs",
                c.experiment.summary.name,
                sci(c.points.last().map_or(f64::NAN, |p| p.1))
            )
        });
        if series.is_empty() {
            return None;
        }
        let y = Axis::log("latency, µs (log scale)", all_y.iter().copied())?;
        Some(Panel {
            title: title.to_string(),
            x: Axis::percentile("percentile"),
            y,
            series,
            hlines: Vec::new(),
            marks: Vec::new(),
        })
    };
    let panels: Vec<Panel> = [
        panel("round time, all agents", &round_curves),
        panel("message latency, all directed edges", &message_curves),
    ]
    .into_iter()
    .flatten()
    .collect();
    if panels.is_empty() {
        let mut lines = vec!["No latency histogram of this run holds a sample.".to_string()];
        lines.extend(notes);
        lines.push("Experiments of this run:".to_string());
        lines.extend(names.iter().map(|n| format!("  {n}")));
        return chart::message(title, lines);
    }
    chart::render(&Figure {
        title: title.to_string(),
        panels,
        legend,
        notes,
    })
}

/// What the latency figure says for a run of the in-process engine.
fn in_process_latency_note(run: &Run, names: &[String]) -> Vec<String> {
    let mut lines = vec![
        format!(
            "There are no latency figures for an in-process run (engine {}): every agent",
            run.summary.engine
        ),
        "ran inside cpsgd, so no round, exchange or message latency was measured.".to_string(),
        "Run with --engine processes to measure them.".to_string(),
        String::new(),
        "Experiments of this run:".to_string(),
    ];
    lines.extend(names.iter().map(|n| format!("  {n}")));
    lines
}

/// A legend entry per experiment with latency histograms, and a note for
/// each one without, saying why.
fn latency_legend(run: &Run) -> (Vec<LegendEntry>, Vec<String>) {
    let mut legend = Vec::new();
    let mut notes = Vec::new();
    for (i, e) in run.experiments.iter().enumerate() {
        if e.latency.is_some() {
            legend.push(LegendEntry {
                label: e.summary.legend_label(),
                style: LineStyle::nth(i),
                mark: None,
            });
        } else {
            let why = e
                .notes
                .iter()
                .find(|n| n.contains("latency"))
                .cloned()
                .unwrap_or_else(|| "no latency histograms".to_string());
            notes.push(truncate(
                &format!(
                    "no latency curves for {} ({}): {why}",
                    e.summary.name, e.summary.status
                ),
                240,
            ));
        }
    }
    (legend, notes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(round: u64, wire_bytes: u64) -> TraceRow {
        TraceRow {
            round,
            residual: 1.0,
            min_residual: 1.0,
            consensus_error: 0.0,
            grad_norm_sq: 0.0,
            suboptimality: 0.0,
            bits: 0,
            wire_bytes,
            time_s: round as f64 * 1e-3,
            active_edges: None,
            messages_skipped: None,
            train_loss: 0.0,
            test_loss: None,
            test_accuracy: None,
        }
    }

    #[test]
    fn bytes_per_round_are_trace_deltas_per_agent() {
        let rows = [row(0, 0), row(1, 400), row(3, 1200)];
        assert_eq!(per_round_bytes(&rows, 4), [(1.0, 100.0), (3.0, 100.0)]);
        assert!(per_round_bytes(&rows[..1], 4).is_empty());
        assert!(per_round_bytes(&[], 4).is_empty());
        // a repeated round (never written, but not a division by zero)
        assert_eq!(per_round_bytes(&[row(2, 5), row(2, 9)], 0), []);
    }
}
