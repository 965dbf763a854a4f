//! `phases.svg`: where an agent's round goes, per experiment. The process
//! engine times every phase of every round of every agent (`phases.hlog`,
//! summarised in `summary.json` as `latency.gradient` … `latency.step`):
//! one stacked bar of the phase medians per experiment, and a tick at the
//! median round. The in-process engine times no phase on its own (every
//! agent runs in one process, one after another, so there is no wait to
//! time): its bars are the mean modelled round, `time_s` over the rounds,
//! said so on the figure.

use super::chart::{WIDTH, count_label, linear_ticks, truncate};
use super::format::fixed;
use super::load::Run;
use super::svg::{Anchor, Color, Fill, Font, Stroke, Svg};
use crate::summary::{ExperimentSummary, Latency};

/// The phases in the order of a round, with their colours.
const PHASES: [(&str, Color); 5] = [
    ("gradient", Color(0x1f, 0x77, 0xb4)),
    ("encode", Color(0xff, 0x7f, 0x0e)),
    ("wait", Color(0xbc, 0xbd, 0x22)),
    ("decode", Color(0x2c, 0xa0, 0x2c)),
    ("step", Color(0x94, 0x67, 0xbd)),
];

/// Colour of a whole-round bar (the in-process engine).
const ROUND_COLOUR: Color = Color(0x7f, 0x7f, 0x7f);

const TITLE_H: i32 = 44;
const ROW_H: i32 = 34;
const BAR_H: i32 = 20;
const LABEL_W: i32 = 230;
const RIGHT: i32 = 30;
const AXIS_H: i32 = 76;
const LINE_H: i32 = 22;

/// One bar: its segments `(phase, µs)` and the round's median, µs.
struct Bar {
    segments: Vec<(&'static str, Color, f64)>,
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

/// `s` at `(x, y)`, vertically centred.
fn text(svg: &mut Svg, (x, y): (i32, i32), size: u32, anchor: Anchor, color: Color, s: &str) {
    let font = Font {
        size,
        color,
        anchor,
    };
    svg.text((f64::from(x), f64::from(y)), font, s, 0.0);
}

/// A vertical line at `x` from `y0` to `y1`.
fn vline(svg: &mut Svg, x: i32, (y0, y1): (i32, i32), stroke: Stroke, title: &str) {
    let x = f64::from(x);
    svg.line((x, f64::from(y0)), (x, f64::from(y1)), stroke, title);
}

/// The notes under the bars.
fn notes(processes: bool) -> Vec<&'static str> {
    if processes {
        vec![
            "Each bar: the median time of each phase over every agent and round (phases.hlog), stacked in round order.",
            "The black tick: the median round. Medians do not add up: the stack and the tick differ by what the",
            "phases' spreads and the time between phases take.",
        ]
    } else {
        vec![
            "The in-process engine runs every agent in one process, one after another: it times no gradient, encode,",
            "wait, decode or step of an agent on its own, and records no histogram. Each bar is the mean modelled round,",
            "time_s of the last round over the rounds (the measured computation, and [network]'s links when set).",
            "Run with --engine processes for the phase medians.",
        ]
    }
}

/// The axis's ticks, up to the first at or past `hi` (the longest bar),
/// and the value at its end.
fn ticks(hi: f64) -> (Vec<f64>, f64) {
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
    (ticks, top)
}

/// Where the bars go: the value axis from `x0` to `x1` px for 0 to `top`,
/// the rows from `chart_top` down to `axis_y`.
struct Layout {
    x0: i32,
    x1: i32,
    top: f64,
    chart_top: i32,
    axis_y: i32,
    /// The process engine's run: phases timed.
    processes: bool,
}

impl Layout {
    fn px(&self, v: f64) -> f64 {
        f64::from(self.x0) + v / self.top * f64::from(self.x1 - self.x0)
    }
}

const GRID: Color = Color(0xdd, 0xdd, 0xdd);
const MUTED: Color = Color(0x5a, 0x62, 0x70);
const NOTE: Color = Color(0x46, 0x46, 0x46);

/// The grid, the ticks' labels and the axis with its name.
fn draw_axis(svg: &mut Svg, l: &Layout, ticks: &[f64]) {
    for &t in ticks {
        let x = l.px(t).round() as i32;
        vline(
            svg,
            x,
            (l.chart_top, l.axis_y),
            Stroke::solid(GRID, 1.0),
            "",
        );
        let label = count_label(t, l.top);
        text(
            svg,
            (x, l.axis_y + 14),
            14,
            Anchor::Middle,
            Color::BLACK,
            &label,
        );
    }
    let y = f64::from(l.axis_y);
    let axis = Stroke::solid(Color::BLACK, 1.0);
    svg.line((f64::from(l.x0), y), (f64::from(l.x1), y), axis, "");
    let name = if l.processes {
        "µs per round, medians over every agent and round"
    } else {
        "µs per round, modelled (time_s / rounds)"
    };
    let at = ((l.x0 + l.x1) / 2, l.axis_y + 38);
    text(svg, at, 16, Anchor::Middle, Color::BLACK, name);
}

/// Row `i`: the experiment's name and its stacked bar with the median
/// round's tick, or why it has none.
fn draw_row(svg: &mut Svg, l: &Layout, i: usize, e: &ExperimentSummary, b: Option<&Bar>) {
    let y = l.chart_top + i as i32 * ROW_H + (ROW_H - BAR_H) / 2;
    let mid = y + BAR_H / 2;
    let name = truncate(&e.name, 30);
    text(svg, (l.x0 - 10, mid), 14, Anchor::End, Color::BLACK, &name);
    let Some(b) = b else {
        let why = if l.processes {
            "no latency figures in summary.json"
        } else {
            "no round completed"
        };
        let s = format!("no phase times ({}): {why}", e.status);
        text(svg, (l.x0 + 8, mid), 13, Anchor::Start, MUTED, &s);
        return;
    };
    let mut at = 0.0;
    for &(phase, colour, v) in &b.segments {
        let (a, z) = (l.px(at), l.px(at + v));
        let title = format!("{}: {phase} {} µs", e.name, fixed(v, 1));
        let size = ((z - a).max(0.0), f64::from(BAR_H));
        svg.rect((a, f64::from(y)), size, Fill::solid(colour), &title);
        at += v;
    }
    if let Some(r) = b.round {
        let title = format!("{}: median round {} µs", e.name, fixed(r, 1));
        let tick = Stroke::solid(Color::BLACK, 3.0);
        vline(
            svg,
            l.px(r).round() as i32,
            (y - 4, y + BAR_H + 4),
            tick,
            &title,
        );
    }
}

/// The phases' colours and the tick's meaning, on one line at `y`.
fn draw_legend(svg: &mut Svg, y: i32) {
    let mut x = 20;
    for (name, colour) in PHASES {
        let at = (f64::from(x), f64::from(y - 6));
        svg.rect(at, (24.0, 12.0), Fill::solid(colour), "");
        text(svg, (x + 30, y), 15, Anchor::Start, Color::BLACK, name);
        x += 40 + (name.len() as i32) * 8 + 20;
    }
    let tick = Stroke::solid(Color::BLACK, 3.0);
    vline(svg, x, (y - 8, y + 8), tick, "");
    text(
        svg,
        (x + 10, y),
        15,
        Anchor::Start,
        Color::BLACK,
        "median round",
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
    let notes = notes(processes);
    let rows = bars.len() as i32;
    let chart_top = TITLE_H + 8;
    let legend_y = chart_top + rows * ROW_H + AXIS_H;
    let legend_rows = i32::from(processes);
    let height = legend_y + (legend_rows + notes.len() as i32) * LINE_H + 16;
    let width = WIDTH as i32;
    let (ticks, top) = ticks(hi);
    let layout = Layout {
        x0: LABEL_W,
        x1: width - RIGHT,
        top,
        chart_top,
        axis_y: chart_top + rows * ROW_H,
        processes,
    };
    let mut svg = Svg::new(WIDTH, height as u32);
    text(
        &mut svg,
        (width / 2, 24),
        22,
        Anchor::Middle,
        Color::BLACK,
        title,
    );
    draw_axis(&mut svg, &layout, &ticks);
    for (i, (e, b)) in run.summary.experiments.iter().zip(&bars).enumerate() {
        draw_row(&mut svg, &layout, i, e, b.as_ref());
    }
    let mut ly = legend_y;
    if processes {
        draw_legend(&mut svg, ly);
        ly += LINE_H;
    }
    for n in notes {
        text(&mut svg, (20, ly), 15, Anchor::Start, NOTE, n);
        ly += LINE_H;
    }
    svg.finish()
}
