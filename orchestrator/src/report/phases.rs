//! `phases.svg`: where an agent's round goes, per experiment. The process
//! engine times every phase of every round of every agent (`phases.hlog`,
//! summarised in `summary.json` as `latency.gradient` … `latency.step`):
//! one stacked bar of the phase medians per experiment, and a tick at the
//! median round. The in-process engine times no phase on its own (every
//! agent runs in one process, one after another, so there is no wait to
//! time): its bars are the mean modelled round, `time_s` over the rounds,
//! said so on the figure.

use super::chart::{WIDTH, count_label, linear_ticks, truncate};
use super::html::{escape, fixed};
use super::load::Run;
use crate::summary::{ExperimentSummary, Latency};
use std::fmt::Write as _;

/// The phases in the order of a round, with their colours.
const PHASES: [(&str, &str); 5] = [
    ("gradient", "#1f77b4"),
    ("encode", "#ff7f0e"),
    ("wait", "#bcbd22"),
    ("decode", "#2ca02c"),
    ("step", "#9467bd"),
];

/// Colour of a whole-round bar (the in-process engine).
const ROUND_COLOUR: &str = "#7f7f7f";

const TITLE_H: i32 = 44;
const ROW_H: i32 = 34;
const BAR_H: i32 = 20;
const LABEL_W: i32 = 230;
const RIGHT: i32 = 30;
const AXIS_H: i32 = 76;
const LINE_H: i32 = 22;
const FONT: &str = "sans-serif";

/// One bar: its segments `(phase, µs)` and the round's median, µs.
struct Bar {
    segments: Vec<(&'static str, &'static str, f64)>,
    round: Option<f64>,
}

fn phase_medians(l: &Latency) -> [f64; 5] {
    [
        l.gradient.p50_us,
        l.encode.p50_us,
        l.wait.p50_us,
        l.decode.p50_us,
        l.step.p50_us,
    ]
}

/// The bar of one experiment; `None` when it has nothing to show.
fn bar(e: &ExperimentSummary, processes: bool) -> Option<Bar> {
    if processes {
        let l = e.latency.as_ref()?;
        let segments = PHASES
            .iter()
            .zip(phase_medians(l))
            .filter(|(_, v)| v.is_finite() && *v >= 0.0)
            .map(|(&(name, colour), v)| (name, colour, v))
            .collect();
        Some(Bar {
            segments,
            round: Some(l.round_time.p50_us).filter(|v| v.is_finite()),
        })
    } else {
        let us = e.time_s / e.rounds_completed as f64 * 1e6;
        (e.rounds_completed > 0 && us.is_finite() && us > 0.0).then(|| Bar {
            segments: vec![("round, modelled", ROUND_COLOUR, us)],
            round: None,
        })
    }
}

fn text(out: &mut String, x: i32, y: i32, size: u32, anchor: &str, fill: &str, s: &str) {
    let _ = writeln!(
        out,
        "<text x=\"{x}\" y=\"{y}\" font-family=\"{FONT}\" font-size=\"{size}\" text-anchor=\"{anchor}\" dominant-baseline=\"middle\" fill=\"{fill}\">{}</text>",
        escape(s)
    );
}

/// The figure as SVG text.
pub fn phases(run: &Run) -> String {
    let processes = run.has_process_engine();
    let bars: Vec<Option<Bar>> = run
        .summary
        .experiments
        .iter()
        .map(|e| bar(e, processes))
        .collect();
    let title = if processes {
        "Where an agent's round goes: phase medians"
    } else {
        "Time per round (in-process: no phase is timed on its own)"
    };
    let hi = bars
        .iter()
        .flatten()
        .map(|b| {
            let sum: f64 = b.segments.iter().map(|s| s.2).sum();
            sum.max(b.round.unwrap_or(0.0))
        })
        .fold(0.0, f64::max);
    let notes: Vec<String> = if processes {
        vec![
            "Each bar: the median time of each phase over every agent and round (phases.hlog), stacked in round order.".into(),
            "The black tick: the median round. Medians do not add up: the stack and the tick differ by what the".into(),
            "phases' spreads and the time between phases take.".into(),
        ]
    } else {
        vec![
            "The in-process engine runs every agent in one process, one after another: it times no gradient, encode,".into(),
            "wait, decode or step of an agent on its own, and records no histogram. Each bar is the mean modelled round,".into(),
            "time_s of the last round over the rounds (the measured computation, and [network]'s links when set).".into(),
            "Run with --engine processes for the phase medians.".into(),
        ]
    };
    let rows = bars.len() as i32;
    let chart_top = TITLE_H + 8;
    let legend_y = chart_top + rows * ROW_H + AXIS_H;
    let legend_rows = if processes { 1 } else { 0 };
    let height = legend_y + (legend_rows + notes.len() as i32) * LINE_H + 16;
    let width = WIDTH as i32;
    let (x0, x1) = (LABEL_W, width - RIGHT);
    // ticks up to the first at or past the longest bar, which ends the axis
    let mut ticks = if hi > 0.0 {
        linear_ticks(0.0, hi)
    } else {
        Vec::new()
    };
    if let [.., a, b] = ticks[..] {
        let step = b - a;
        while step > 0.0 && ticks.last().is_some_and(|&t| t < hi) {
            ticks.push(ticks[ticks.len() - 1] + step);
        }
    }
    let top = ticks
        .last()
        .copied()
        .unwrap_or(1.0)
        .max(hi)
        .max(f64::MIN_POSITIVE);
    let px = |v: f64| x0 as f64 + v / top * (x1 - x0) as f64;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\" xmlns=\"http://www.w3.org/2000/svg\">"
    );
    let _ = writeln!(
        out,
        "<rect x=\"0\" y=\"0\" width=\"{width}\" height=\"{height}\" fill=\"#ffffff\"/>"
    );
    text(&mut out, width / 2, 24, 22, "middle", "#000000", title);
    let axis_y = chart_top + rows * ROW_H;
    for &t in &ticks {
        let x = px(t).round() as i32;
        let _ = writeln!(
            out,
            "<line x1=\"{x}\" y1=\"{chart_top}\" x2=\"{x}\" y2=\"{axis_y}\" stroke=\"#dddddd\" stroke-width=\"1\"/>"
        );
        text(
            &mut out,
            x,
            axis_y + 14,
            14,
            "middle",
            "#000000",
            &count_label(t, top),
        );
    }
    let _ = writeln!(
        out,
        "<line x1=\"{x0}\" y1=\"{axis_y}\" x2=\"{x1}\" y2=\"{axis_y}\" stroke=\"#000000\" stroke-width=\"1\"/>"
    );
    text(
        &mut out,
        (x0 + x1) / 2,
        axis_y + 38,
        16,
        "middle",
        "#000000",
        if processes {
            "µs per round, medians over every agent and round"
        } else {
            "µs per round, modelled (time_s / rounds)"
        },
    );
    for (i, (e, b)) in run.summary.experiments.iter().zip(&bars).enumerate() {
        let y = chart_top + i as i32 * ROW_H + (ROW_H - BAR_H) / 2;
        let mid = y + BAR_H / 2;
        text(
            &mut out,
            x0 - 10,
            mid,
            14,
            "end",
            "#000000",
            &truncate(&e.name, 30),
        );
        let Some(b) = b else {
            text(
                &mut out,
                x0 + 8,
                mid,
                13,
                "start",
                "#5a6270",
                &format!(
                    "no phase times ({}): {}",
                    e.status,
                    if processes {
                        "no latency figures in summary.json"
                    } else {
                        "no round completed"
                    }
                ),
            );
            continue;
        };
        let mut at = 0.0;
        for &(name, colour, v) in &b.segments {
            let (a, z) = (px(at), px(at + v));
            let _ = writeln!(
                out,
                "<rect x=\"{:.1}\" y=\"{y}\" width=\"{:.1}\" height=\"{BAR_H}\" fill=\"{colour}\"><title>{}: {name} {} µs</title></rect>",
                a,
                (z - a).max(0.0),
                escape(&e.name),
                fixed(v, 1)
            );
            at += v;
        }
        if let Some(r) = b.round {
            let x = px(r).round() as i32;
            let _ = writeln!(
                out,
                "<line x1=\"{x}\" y1=\"{}\" x2=\"{x}\" y2=\"{}\" stroke=\"#000000\" stroke-width=\"3\"><title>{}: median round {} µs</title></line>",
                y - 4,
                y + BAR_H + 4,
                escape(&e.name),
                fixed(r, 1)
            );
        }
    }
    let mut ly = legend_y;
    if processes {
        let mut x = 20;
        for (name, colour) in PHASES {
            let _ = writeln!(
                out,
                "<rect x=\"{x}\" y=\"{}\" width=\"24\" height=\"12\" fill=\"{colour}\"/>",
                ly - 6
            );
            text(&mut out, x + 30, ly, 15, "start", "#000000", name);
            x += 40 + (name.len() as i32) * 8 + 20;
        }
        let _ = writeln!(
            out,
            "<line x1=\"{x}\" y1=\"{}\" x2=\"{x}\" y2=\"{}\" stroke=\"#000000\" stroke-width=\"3\"/>",
            ly - 8,
            ly + 8
        );
        text(&mut out, x + 10, ly, 15, "start", "#000000", "median round");
        ly += LINE_H;
    }
    for n in &notes {
        text(&mut out, 20, ly, 15, "start", "#464646", n);
        ly += LINE_H;
    }
    out.push_str("</svg>\n");
    out
}
