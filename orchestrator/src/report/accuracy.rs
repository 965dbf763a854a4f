//! A classifier's test accuracy at `x̄` against rounds, nominal bits, wire
//! bytes and time, with the residual figures' conventions (report/goal.rs):
//! one colour per experiment, the seeds' band behind their median, a dot
//! where the accuracy first reaches the target.

use super::chart::{self, Axis, Figure, LegendEntry, LineStyle, Panel, Series, decimate};
use super::format::sci;
use super::goal;
use super::load::Run;
use super::plots::ResidualAxis;
use anyhow::Result;
use shared::metrics::TraceRow;

const Y_DESC: &str = "test accuracy at the mean iterate x̄";

fn accuracy(r: &TraceRow) -> f64 {
    r.test_accuracy.unwrap_or(f64::NAN)
}

fn title(x: ResidualAxis) -> String {
    let against = match x {
        ResidualAxis::Round => "the round",
        ResidualAxis::Bits => "the nominal bits sent",
        ResidualAxis::WireBytes => "the bytes put on the wire",
        ResidualAxis::Time => "time",
    };
    format!("Test accuracy against {against}")
}

/// The figure of test accuracy against `x` (log but for the round).
pub fn test_accuracy(run: &Run, x: ResidualAxis) -> Result<String> {
    let shown = |a: f64, b: f64| x.shows(a, b);
    let mut series = Vec::new();
    let mut legend = Vec::new();
    let mut marks = Vec::new();
    let mut notes = Vec::new();
    let goal = run.summary.target_test_accuracy;
    for (i, e) in run.experiments.iter().enumerate() {
        let points: Vec<(f64, f64)> = e
            .trace
            .iter()
            .map(|r| (x.of(r), accuracy(r)))
            .filter(|&(a, b)| shown(a, b))
            .collect();
        if points.is_empty() {
            notes.push(format!(
                "no curve for {}: no test accuracy to draw",
                e.summary.name
            ));
            continue;
        }
        let style = LineStyle::nth(i);
        let last = points[points.len() - 1];
        series.push(Series {
            points: decimate(points),
            styles: vec![style],
            hover: format!(
                "{}: test accuracy = {:.4} at {} {}",
                e.summary.name,
                last.1,
                x.short(),
                sci(last.0)
            ),
        });
        legend.push(LegendEntry {
            label: e.summary.legend_label(),
            style,
            mark: None,
        });
        if let Some(g) = goal
            && let Some(hit) = e.trace.iter().find(|r| accuracy(r) >= g)
            && shown(x.of(hit), accuracy(hit))
        {
            let hover = format!(
                "{}: test accuracy {:.4} ≥ {g} first at round {} ({} {})",
                e.summary.name,
                accuracy(hit),
                hit.round,
                sci(x.of(hit)),
                x.short()
            );
            marks.push(goal::first_reached(i, x.of(hit), accuracy(hit), hover));
        }
    }
    let bands = goal::seed_bands(run, |r| x.of(r), accuracy, shown, "test accuracy");
    let all_x: Vec<f64> = series
        .iter()
        .chain(&bands)
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .collect();
    let Some(xa) = x.axis(all_x.into_iter()).filter(|_| !series.is_empty()) else {
        let mut lines = vec!["Nothing to draw: no test accuracy (or no message sent).".to_string()];
        lines.extend(notes);
        return chart::message(&title(x), lines);
    };
    let y = Axis::linear_from_zero(Y_DESC, [1.0].into_iter());
    let mut hlines = Vec::new();
    if let Some(g) = goal {
        let (line, entry) = goal::target_line(g, format!("target: test accuracy {g}"));
        hlines.push(line);
        legend.push(entry);
    }
    if !marks.is_empty() {
        legend.push(goal::dot_legend(
            "the test accuracy first reaches the target",
        ));
    }
    let mut all = bands;
    all.extend(series);
    chart::render(&Figure {
        title: title(x),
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
