//! Figures as SVG text: axes with explicit ticks (log axes are drawn as
//! linear axes over `log10` of the data, so every tick is ours), line
//! series, a legend below the panels that never covers a curve, and notes
//! naming what could not be drawn.

mod draw;

pub use super::svg::Color;
pub use draw::render;

use anyhow::Result;

/// Width of every figure, px.
pub const WIDTH: u32 = 960;
/// Height of the panels, px.
const PANEL_HEIGHT: u32 = 500;
/// Height of the figure title, px.
const TITLE_HEIGHT: u32 = 44;
/// Height of a legend or note row, px.
const ROW_HEIGHT: u32 = 22;
/// Estimated width of one legend character, px (font size 15).
const CHAR_WIDTH: f64 = 7.4;
/// Width of a legend sample line and its gap to the label, px.
const SAMPLE_WIDTH: i32 = 44;
/// Points kept per curve: more cannot be told apart on 900 px.
const MAX_POINTS: usize = 3000;

/// Tableau's ten colours, easy to tell apart.
const PALETTE: [Color; 10] = [
    Color(31, 119, 180),
    Color(255, 127, 14),
    Color(44, 160, 44),
    Color(214, 39, 40),
    Color(148, 103, 189),
    Color(140, 86, 75),
    Color(227, 119, 194),
    Color(127, 127, 127),
    Color(188, 189, 34),
    Color(23, 190, 207),
];

/// Grey of reference lines.
const REFERENCE: Color = Color(90, 90, 90);

/// How a line is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineStyle {
    /// Colour.
    pub color: Color,
    /// Dashed rather than solid.
    pub dashed: bool,
    /// Thin and pale: the raw series behind a smoothed one of the same
    /// colour.
    pub light: bool,
    /// A shaded area, not a line: the series is a closed outline (a band
    /// of spread behind the line of the same colour).
    pub band: bool,
}

impl LineStyle {
    /// The style of series `i` (colours repeat after ten, dashed then).
    pub fn nth(i: usize) -> Self {
        Self {
            color: PALETTE[i % PALETTE.len()],
            dashed: (i / PALETTE.len()) % 2 == 1,
            light: false,
            band: false,
        }
    }

    /// The same colour, thin and pale.
    pub fn lighter(self) -> Self {
        Self {
            light: true,
            ..self
        }
    }

    /// The same colour as a translucent shaded area.
    pub fn band(self) -> Self {
        Self { band: true, ..self }
    }

    /// Dashed grey, for reference lines.
    pub fn reference() -> Self {
        Self {
            color: REFERENCE,
            dashed: true,
            light: false,
            band: false,
        }
    }
}

/// One curve, in data units.
#[derive(Debug, Clone)]
pub struct Series {
    /// Points `(x, y)` in data units.
    pub points: Vec<(f64, f64)>,
    /// How it is drawn: one style, or the styles of several experiments
    /// with this very curve, drawn as alternating stripes so each shows.
    pub styles: Vec<LineStyle>,
    /// What a pointer over the line shows (an SVG `<title>`); empty for
    /// none.
    pub hover: String,
}

/// One legend row.
#[derive(Debug, Clone)]
pub struct LegendEntry {
    /// Text.
    pub label: String,
    /// Sample line.
    pub style: LineStyle,
    /// A marker sample instead of the line, for a [`Mark`].
    pub mark: Option<MarkStyle>,
}

/// Shape of a marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// A filled circle.
    Circle,
    /// A filled square.
    Square,
    /// A filled triangle.
    Triangle,
}

/// How a marker is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkStyle {
    /// Colour.
    pub color: Color,
    /// Shape.
    pub shape: Shape,
}

/// One point with optional error bars, in data units.
#[derive(Debug, Clone)]
pub struct Mark {
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
    /// Horizontal bar `(lo, hi)`.
    pub x_span: Option<(f64, f64)>,
    /// Vertical bar `(lo, hi)`.
    pub y_span: Option<(f64, f64)>,
    /// Marker.
    pub style: MarkStyle,
    /// Short text beside the marker (its legend number); empty for none.
    pub tag: String,
    /// What a pointer over the marker shows (an SVG `<title>`); empty for
    /// none.
    pub hover: String,
}

/// How an axis labels its ticks.
#[derive(Debug, Clone, Copy)]
enum Format {
    /// [`count_label`] in the unit of the axis's end.
    Count,
    /// [`log_label`].
    Log,
    /// The percentile axis.
    Percentile,
}

/// An axis: linear, or logarithmic (drawn over `log10` of the data).
#[derive(Debug, Clone)]
pub struct Axis {
    /// What it shows.
    pub desc: String,
    log: bool,
    /// Range in drawing units (`log10` of the data on a log axis).
    lo: f64,
    hi: f64,
    /// Labelled ticks, drawing units.
    ticks: Vec<f64>,
    /// Light grid lines, drawing units.
    minor: Vec<f64>,
    /// Labels of the ticks.
    format: Format,
}

impl Axis {
    /// A linear axis from 0 (or below, if a value is) to the largest value.
    pub fn linear_from_zero(desc: &str, values: impl Iterator<Item = f64>) -> Self {
        let (mut lo, mut hi) = (0.0f64, 0.0f64);
        for v in values.filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if hi - lo <= 0.0 {
            hi = lo + 1.0;
        }
        let ticks = linear_ticks(lo, hi);
        Self {
            desc: desc.to_string(),
            log: false,
            lo,
            hi,
            ticks,
            minor: Vec::new(),
            format: Format::Count,
        }
    }

    /// Like [`Axis::linear_from_zero`] with 12% headroom above, so a flat
    /// curve at the maximum is not drawn on the frame.
    pub fn linear_with_headroom(desc: &str, values: impl Iterator<Item = f64>) -> Self {
        let mut a = Self::linear_from_zero(desc, values);
        a.hi = a.lo + (a.hi - a.lo) * 1.12;
        a.ticks = linear_ticks(a.lo, a.hi);
        a
    }

    /// A log axis over whole decades holding every positive finite value;
    /// `None` when there is none.
    pub fn log(desc: &str, values: impl Iterator<Item = f64>) -> Option<Self> {
        let mut range: Option<(f64, f64)> = None;
        for v in values.filter(|v| v.is_finite() && *v > 0.0) {
            let l = v.log10();
            range = Some(match range {
                None => (l, l),
                Some((a, b)) => (a.min(l), b.max(l)),
            });
        }
        let (a, b) = range?;
        let lo = (a + 1e-9).floor();
        let mut hi = (b - 1e-9).ceil();
        if hi <= lo {
            hi = lo + 1.0;
        }
        let (ticks, minor) = decade_ticks(lo, hi);
        Some(Self {
            desc: desc.to_string(),
            log: true,
            lo,
            hi,
            ticks,
            minor,
            format: Format::Log,
        })
    }

    /// Like [`Axis::log`], with every value at least `margin` decades
    /// inside the frame, so a marker is never drawn on it.
    pub fn log_with_margin(
        desc: &str,
        values: impl Iterator<Item = f64>,
        margin: f64,
    ) -> Option<Self> {
        let logs: Vec<f64> = values
            .filter(|v| v.is_finite() && *v > 0.0)
            .map(f64::log10)
            .collect();
        let a = logs.iter().copied().fold(f64::INFINITY, f64::min);
        let b = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if logs.is_empty() {
            return None;
        }
        let lo = (a - margin).floor();
        let mut hi = (b + margin).ceil();
        if hi <= lo {
            hi = lo + 1.0;
        }
        let (ticks, minor) = decade_ticks(lo, hi);
        Some(Self {
            desc: desc.to_string(),
            log: true,
            lo,
            hi,
            ticks,
            minor,
            format: Format::Log,
        })
    }

    /// Like [`Axis::log_with_margin`], but when the values span little
    /// more than a decade the ends snap to a whole multiple of a power of
    /// ten (4e4, 9e4) rather than to whole decades, so close values spread
    /// over the width; labelled ticks at 1, 2 and 5 times each power, or
    /// at every multiple when those are fewer than three, light lines at
    /// every multiple.
    pub fn log_narrow(desc: &str, values: impl Iterator<Item = f64>, margin: f64) -> Option<Self> {
        let values: Vec<f64> = values.filter(|v| v.is_finite() && *v > 0.0).collect();
        let logs: Vec<f64> = values.iter().map(|v| v.log10()).collect();
        let a = logs.iter().copied().fold(f64::INFINITY, f64::min);
        let b = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if logs.is_empty() || b - a + 2.0 * margin > 1.2 {
            return Self::log_with_margin(desc, values.into_iter(), margin);
        }
        const EPS: f64 = 1e-9;
        // the multiple of the decade at or below (above) 10^v
        let down = |v: f64| {
            let d = v.floor();
            let m = (10f64.powf(v - d) + EPS).floor().clamp(1.0, 9.0);
            d + m.log10()
        };
        let up = |v: f64| {
            let d = v.floor();
            let m = (10f64.powf(v - d) - EPS).ceil().clamp(1.0, 10.0);
            d + m.log10()
        };
        let (lo, hi) = (down(a - margin), up(b + margin));
        let within = |t: f64| t >= lo - EPS && t <= hi + EPS;
        let decades = lo.floor() as i64..=hi.ceil() as i64;
        let multiples = |ms: &'static [u8]| -> Vec<f64> {
            decades
                .clone()
                .flat_map(|d| ms.iter().map(move |&m| d as f64 + f64::from(m).log10()))
                .filter(|&t| within(t))
                .collect()
        };
        let every = multiples(&[1, 2, 3, 4, 5, 6, 7, 8, 9]);
        let mut ticks = multiples(&[1, 2, 5]);
        if ticks.len() < 3 {
            ticks = every.clone();
        }
        Some(Self {
            desc: desc.to_string(),
            log: true,
            lo,
            hi,
            ticks,
            minor: every,
            format: Format::Log,
        })
    }

    /// This log axis, widened to whole decades holding `v` too (no
    /// margin); unchanged when `v` cannot be shown.
    pub fn reaching(mut self, v: f64) -> Self {
        if !(self.log && v.is_finite() && v > 0.0) {
            return self;
        }
        let l = v.log10();
        self.lo = self.lo.min((l + 1e-9).floor());
        self.hi = self.hi.max((l - 1e-9).ceil());
        (self.ticks, self.minor) = decade_ticks(self.lo, self.hi);
        self
    }

    /// The percentile axis: 0% to 99.99% with ticks at every nine, then
    /// the maximum.
    pub fn percentile(desc: &str) -> Self {
        use super::percentile_axis as p;
        Self {
            desc: desc.to_string(),
            log: false,
            lo: 0.0,
            hi: p::MAX_X,
            ticks: p::ticks(),
            minor: Vec::new(),
            format: Format::Percentile,
        }
    }

    /// `v` in drawing units; `None` when the axis cannot show it.
    pub fn map(&self, v: f64) -> Option<f64> {
        if !v.is_finite() || (self.log && v <= 0.0) {
            return None;
        }
        Some(if self.log { v.log10() } else { v })
    }

    fn label(&self, drawing_units: f64) -> String {
        match self.format {
            Format::Log => log_label(10f64.powf(drawing_units)),
            Format::Count => count_label(drawing_units, self.hi),
            Format::Percentile => super::percentile_axis::label_of_x(drawing_units),
        }
    }
}

/// Nice linear ticks (steps of 1, 2 or 5 times a power of ten) in `[lo, hi]`.
pub fn linear_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    if !(span > 0.0 && span.is_finite()) {
        return vec![lo];
    }
    let raw = span / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|s| span / s <= 7.0)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// Labelled decades (at most nine, evenly strided) and light lines at 2–9
/// times each decade when few decades are shown, in `log10` units.
pub fn decade_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (lo_i, hi_i) = (lo.round() as i64, hi.round() as i64);
    let count = (hi_i - lo_i).max(0) as usize + 1;
    let stride = count.div_ceil(9).max(1);
    let ticks: Vec<f64> = (lo_i..=hi_i)
        .filter(|d| ((d - lo_i) as usize).is_multiple_of(stride))
        .map(|d| d as f64)
        .collect();
    let mut minor = Vec::new();
    if count <= 7 {
        for d in lo_i..hi_i {
            for m in 2..=9 {
                minor.push(d as f64 + f64::from(m).log10());
            }
        }
    } else {
        minor.extend((lo_i..=hi_i).map(|d| d as f64));
    }
    if count <= 2 {
        // a single decade: label 2x and 5x too, or the axis has two labels
        let mut t: Vec<f64> = ticks.clone();
        for d in lo_i..hi_i {
            t.push(d as f64 + 2f64.log10());
            t.push(d as f64 + 5f64.log10());
        }
        t.sort_by(f64::total_cmp);
        return (t, minor);
    }
    (ticks, minor)
}

/// Label of a log-axis value: 0.001 … 1000 written out, else `1e-5`, `2e4`.
pub fn log_label(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    let e = v.log10().floor();
    let mantissa = (v / 10f64.powf(e)).round();
    if (-3.0..=3.0).contains(&e) {
        let decimals = if e < 0.0 { (-e) as usize } else { 0 };
        format!("{:.*}", decimals, mantissa * 10f64.powf(e))
    } else {
        format!("{mantissa}e{e}")
    }
}

/// The unit of the labels of a linear axis reaching `hi`: none below
/// 10,000, else k, M or G, the same for every label of the axis.
fn count_unit(hi: f64) -> (f64, &'static str) {
    let a = hi.abs();
    if a >= 1e9 {
        (1e9, "G")
    } else if a >= 1e6 {
        (1e6, "M")
    } else if a >= 1e4 {
        (1e3, "k")
    } else {
        (1.0, "")
    }
}

/// Label of a count on an axis whose largest value is `hi`: 0, 750,
/// 1.5k, 12k, 3M, 2.5G.
pub fn count_label(v: f64, hi: f64) -> String {
    let (div, unit) = count_unit(hi);
    if v == 0.0 {
        return "0".to_string();
    }
    let x = v / div;
    let s = if (x - x.round()).abs() < 1e-9 {
        format!("{}", x.round() as i64)
    } else {
        let s = format!("{x:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    };
    format!("{s}{unit}")
}

/// Keeps at most [`MAX_POINTS`] points, evenly strided, always the last.
pub fn decimate(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if points.len() <= MAX_POINTS {
        return points;
    }
    let stride = points.len().div_ceil(MAX_POINTS);
    let last = points.len() - 1;
    points
        .into_iter()
        .enumerate()
        .filter(|(i, _)| i % stride == 0 || *i == last)
        .map(|(_, p)| p)
        .collect()
}

/// For every series, the index of the first earlier series with exactly
/// the same points, if any.
pub fn duplicates(curves: &[&[(f64, f64)]]) -> Vec<Option<usize>> {
    curves
        .iter()
        .enumerate()
        .map(|(i, c)| {
            if c.is_empty() {
                return None;
            }
            (0..i).find(|&j| {
                curves[j].len() == c.len()
                    && curves[j].iter().zip(c.iter()).all(|(a, b)| {
                        a.0.to_bits() == b.0.to_bits() && a.1.to_bits() == b.1.to_bits()
                    })
            })
        })
        .collect()
}

/// A horizontal reference line.
#[derive(Debug, Clone)]
pub struct HLine {
    /// Height, data units.
    pub y: f64,
    /// Style.
    pub style: LineStyle,
}

/// One chart of a figure.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title above the chart; empty for none.
    pub title: String,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// Curves.
    pub series: Vec<Series>,
    /// Reference lines.
    pub hlines: Vec<HLine>,
    /// Markers with error bars.
    pub marks: Vec<Mark>,
}

/// A whole figure: a title, panels side by side, a legend and notes.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Title.
    pub title: String,
    /// Charts, left to right.
    pub panels: Vec<Panel>,
    /// Legend rows.
    pub legend: Vec<LegendEntry>,
    /// Lines of text below the legend.
    pub notes: Vec<String>,
}

/// Cuts `s` to at most `n` characters, marking the cut.
pub fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(n.saturating_sub(1)).collect();
        t.push('…');
        t
    }
}

fn est_width(s: &str) -> f64 {
    s.chars().count() as f64 * CHAR_WIDTH
}

/// Columns of the legend and the width of each.
fn legend_columns(entries: &[LegendEntry]) -> (usize, i32) {
    let usable = f64::from(WIDTH) - 40.0;
    let widest = entries
        .iter()
        .map(|e| est_width(&e.label) + f64::from(SAMPLE_WIDTH) + 24.0)
        .fold(120.0, f64::max);
    let cols = ((usable / widest).floor() as usize).clamp(1, 3);
    (cols, (usable / cols as f64) as i32)
}

/// Lines of notes, wrapped at the figure's width.
fn wrap_notes(notes: &[String]) -> Vec<String> {
    let per_line = ((f64::from(WIDTH) - 40.0) / (CHAR_WIDTH * 0.95)) as usize;
    let mut out = Vec::new();
    for n in notes {
        let mut line = String::new();
        for word in n.split(' ') {
            if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > per_line {
                out.push(std::mem::take(&mut line));
                line.push_str("    ");
            }
            if !line.is_empty() && !line.ends_with("    ") {
                line.push(' ');
            }
            line.push_str(word);
        }
        out.push(line);
    }
    out
}

/// Cuts a pixel polyline into pieces of length `len` dealt in turn to
/// `members` styles: piece `i` goes to member `i % members`. Returns the
/// pieces of every member.
pub fn stripes(pix: &[(f64, f64)], len: f64, members: usize) -> Vec<Vec<Vec<(i32, i32)>>> {
    let members = members.max(1);
    let mut out: Vec<Vec<Vec<(i32, i32)>>> = vec![Vec::new(); members];
    let round = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    let Some(&first) = pix.first() else {
        return out;
    };
    let mut piece = 0usize;
    let mut left = len; // length still to go in the current piece
    let mut current = vec![round(first)];
    for w in pix.windows(2) {
        let (mut a, b) = (w[0], w[1]);
        let mut seg = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        while seg > left {
            let t = left / seg;
            let cut = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            current.push(round(cut));
            out[piece % members].push(std::mem::replace(&mut current, vec![round(cut)]));
            piece += 1;
            seg -= left;
            left = len;
            a = cut;
        }
        left -= seg;
        current.push(round(b));
    }
    if current.len() > 1 {
        out[piece % members].push(current);
    }
    out
}

/// A figure without panels: a title and lines of text.
pub fn message(title: &str, lines: Vec<String>) -> Result<String> {
    render(&Figure {
        title: title.to_string(),
        panels: Vec::new(),
        legend: Vec::new(),
        notes: lines,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_axes_cover_whole_decades_and_skip_what_they_cannot_show() {
        let a = Axis::log("r", [0.0, -1.0, f64::NAN, 0.03, 250.0].into_iter()).unwrap();
        assert_eq!((a.lo, a.hi), (-2.0, 3.0));
        assert_eq!(a.map(0.0), None);
        assert_eq!(a.map(-2.0), None);
        assert_eq!(a.map(f64::INFINITY), None);
        assert_eq!(a.map(100.0), Some(2.0));
        assert!(Axis::log("r", [0.0, f64::NAN].into_iter()).is_none());
        let one = Axis::log("r", [5.0].into_iter()).unwrap();
        assert_eq!((one.lo, one.hi), (0.0, 1.0));
        assert!(
            one.ticks.len() >= 3,
            "a single decade gets 2x and 5x labels"
        );
        let exact = Axis::log("r", [1.0, 100.0].into_iter()).unwrap();
        assert_eq!((exact.lo, exact.hi), (0.0, 2.0));
    }

    #[test]
    fn narrow_log_axes_snap_to_multiples_of_a_power_of_ten() {
        let a = Axis::log_narrow("x", [52_000.0, 81_000.0].into_iter(), 0.02).unwrap();
        assert!((a.lo - 4e4f64.log10()).abs() < 1e-12, "{}", a.lo);
        assert!((a.hi - 9e4f64.log10()).abs() < 1e-12, "{}", a.hi);
        let labels: Vec<String> = a.ticks.iter().map(|&t| log_label(10f64.powf(t))).collect();
        assert_eq!(labels, ["4e4", "5e4", "6e4", "7e4", "8e4", "9e4"]);
        let b = Axis::log_narrow("x", [1.5e4, 8.1e4].into_iter(), 0.02).unwrap();
        let labels: Vec<String> = b.ticks.iter().map(|&t| log_label(10f64.powf(t))).collect();
        assert_eq!(labels, ["1e4", "2e4", "5e4"]);
        // a wide span keeps whole decades
        let w = Axis::log_narrow("x", [10.0, 1e4].into_iter(), 0.02).unwrap();
        assert_eq!((w.lo, w.hi), (0.0, 5.0));
    }

    #[test]
    fn labels_read_plainly() {
        assert_eq!(log_label(1.0), "1");
        assert_eq!(log_label(0.01), "0.01");
        assert_eq!(log_label(1000.0), "1000");
        assert_eq!(log_label(10_000.0), "1e4");
        assert_eq!(log_label(1e-5), "1e-5");
        assert_eq!(log_label(2e7), "2e7");
        assert_eq!(count_label(0.0, 2000.0), "0");
        assert_eq!(count_label(500.0, 2000.0), "500");
        assert_eq!(count_label(5000.0, 20_000.0), "5k");
        assert_eq!(count_label(15_000.0, 20_000.0), "15k");
        assert_eq!(count_label(2_500_000.0, 3e6), "2.5M");
        assert_eq!(count_label(500_000.0, 3e6), "0.5M");
        assert_eq!(
            linear_ticks(0.0, 2000.0),
            [0.0, 500.0, 1000.0, 1500.0, 2000.0]
        );
        assert_eq!(linear_ticks(0.0, 1.0).len(), 6);
    }

    #[test]
    fn identical_curves_are_found() {
        let a = [(0.0, 1.0), (1.0, 0.5)];
        let b = [(0.0, 1.0), (1.0, 0.25)];
        let d = duplicates(&[&a, &b, &a, &[], &[]]);
        assert_eq!(d, [None, None, Some(0), None, None]);
    }

    #[test]
    fn shared_curves_are_cut_into_alternating_stripes() {
        let line = [(0.0, 0.0), (25.0, 0.0), (25.0, 20.0)];
        let s = stripes(&line, 10.0, 2);
        assert_eq!(s.len(), 2);
        // 45 px: pieces 0..10, 10..20, 20..30 (round the corner), 30..40, 40..45
        assert_eq!(s[0].len(), 3);
        assert_eq!(s[1].len(), 2);
        assert_eq!(s[0][0], [(0, 0), (10, 0)]);
        assert_eq!(s[1][0], [(10, 0), (20, 0)]);
        assert_eq!(s[0][1], [(20, 0), (25, 0), (25, 5)]);
        assert_eq!(s[0][2], [(25, 15), (25, 20)]);
        assert!(stripes(&[], 10.0, 3).iter().all(Vec::is_empty));
        assert!(stripes(&[(1.0, 1.0)], 10.0, 0)[0].is_empty());
    }

    #[test]
    fn long_curves_are_thinned_but_keep_their_ends() {
        let pts: Vec<(f64, f64)> = (0..10_001).map(|i| (f64::from(i), 1.0)).collect();
        let d = decimate(pts);
        assert!(d.len() <= MAX_POINTS + 1);
        assert_eq!(d.first().unwrap().0, 0.0);
        assert_eq!(d.last().unwrap().0, 10_000.0);
    }
}
