//! A [`Figure`] drawn as SVG through [`Svg`]: the title, the panels side
//! by side (grid, axes, curves cut to the plot, markers), the legend
//! and notes below, and the hover shapes last.

use super::super::svg::{Anchor, Color, Fill, Font, Stroke, Svg};
use super::{
    Axis, Figure, LegendEntry, LineStyle, MarkStyle, PANEL_HEIGHT, Panel, ROW_HEIGHT, SAMPLE_WIDTH,
    Shape, TITLE_HEIGHT, WIDTH, legend_columns, stripes, wrap_notes,
};
use anyhow::Result;

/// Opacity of a band's shade: the lines over it and other bands through
/// it stay visible.
const BAND_OPACITY: f64 = 0.16;

/// Length of one stripe of a shared curve, px.
const STRIPE: f64 = 9.0;

/// Most points of a hover line: it is only where the pointer is caught.
const HOVER_POINTS: usize = 400;

/// Room around a panel's plot, px: left, right, top, bottom (tick labels
/// and axis names included), and a panel title's height.
const PAD_LEFT: f64 = 86.0;
const PAD_RIGHT: f64 = 22.0;
const PAD_TOP: f64 = 8.0;
const PAD_BOTTOM: f64 = 56.0;
const PANEL_TITLE: f64 = 30.0;

/// Grey of the labelled grid lines, of the light ones, of the notes.
const GRID: Color = Color(205, 205, 205);
const GRID_LIGHT: Color = Color(238, 238, 238);
const NOTE: Color = Color(70, 70, 70);

fn font(size: u32, anchor: Anchor) -> Font {
    Font {
        size,
        color: Color::BLACK,
        anchor,
    }
}

/// The figure as SVG text.
pub fn render(fig: &Figure) -> Result<String> {
    let (cols, col_w) = legend_columns(&fig.legend);
    let legend_rows = fig.legend.len().div_ceil(cols);
    let notes = wrap_notes(&fig.notes);
    let below = (legend_rows + notes.len()) as u32 * ROW_HEIGHT
        + if legend_rows + notes.len() > 0 { 16 } else { 0 };
    let panels_h = if fig.panels.is_empty() {
        0
    } else {
        PANEL_HEIGHT
    };
    let height = TITLE_HEIGHT + panels_h + below + 8;
    let mut svg = Svg::new(WIDTH, height);
    svg.text(
        (f64::from(WIDTH) / 2.0, 24.0),
        font(22, Anchor::Middle),
        &fig.title,
        0.0,
    );
    let mut hover = Hover::default();
    let count = fig.panels.len().max(1) as f64;
    let panel_w = f64::from(WIDTH) / count;
    for (i, p) in fig.panels.iter().enumerate() {
        let area = (
            i as f64 * panel_w,
            f64::from(TITLE_HEIGHT),
            panel_w,
            f64::from(PANEL_HEIGHT),
        );
        draw_panel(&mut svg, area, p, &mut hover);
    }
    let legend_top = f64::from(TITLE_HEIGHT + panels_h);
    draw_legend(&mut svg, legend_top, &fig.legend, cols, col_w, &notes);
    hover.draw(&mut svg);
    Ok(svg.finish())
}

/// The plot of a panel, px, and its axes' ranges.
struct Frame<'a> {
    left: f64,
    top: f64,
    w: f64,
    h: f64,
    x: &'a Axis,
    y: &'a Axis,
}

impl Frame<'_> {
    /// A value of the x axis (drawing units) as a pixel column inside the
    /// plot; far outside values are held at a bound, and cut by [`clip`].
    fn col(&self, v: f64) -> f64 {
        let span = self.x.hi - self.x.lo;
        let t = if span > 0.0 {
            (v - self.x.lo) / span
        } else {
            0.0
        };
        (t * self.w).clamp(-1e6, 1e6)
    }

    /// A value of the y axis as a pixel row inside the plot.
    fn row(&self, v: f64) -> f64 {
        let span = self.y.hi - self.y.lo;
        let t = if span > 0.0 {
            (v - self.y.lo) / span
        } else {
            0.0
        };
        (self.h - t * self.h).clamp(-1e6, 1e6)
    }

    /// A point in drawing units, inside the plot.
    fn local(&self, (x, y): (f64, f64)) -> (f64, f64) {
        (self.col(x), self.row(y))
    }

    /// A point inside the plot, in the figure's pixels.
    fn global(&self, (x, y): (f64, f64)) -> (f64, f64) {
        (x + self.left, y + self.top)
    }
}

fn draw_panel(svg: &mut Svg, area: (f64, f64, f64, f64), p: &Panel, hover: &mut Hover) {
    let (ax, ay, aw, ah) = area;
    let title_h = if p.title.is_empty() { 0.0 } else { PANEL_TITLE };
    let f = Frame {
        left: ax + PAD_LEFT,
        top: ay + PAD_TOP + title_h,
        w: aw - PAD_LEFT - PAD_RIGHT,
        h: ah - PAD_TOP - title_h - PAD_BOTTOM,
        x: &p.x,
        y: &p.y,
    };
    svg.text(
        (f.left + f.w / 2.0, ay + PAD_TOP + 12.0),
        font(17, Anchor::Middle),
        &p.title,
        0.0,
    );
    draw_mesh(svg, &f);
    for h in &p.hlines {
        if let Some(y) = p.y.map(h.y).filter(|y| (p.y.lo..=p.y.hi).contains(y)) {
            let y = f.row(y);
            let dashed = Stroke {
                dash: Some((6, 5)),
                ..stroke(h.style, 1.0)
            };
            svg.line(f.global((0.0, y)), f.global((f.w, y)), dashed, "");
        }
    }
    for s in &p.series {
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter_map(|&(x, y)| Some(f.local((p.x.map(x)?, p.y.map(y)?))))
            .collect();
        hover.line(pts.iter().map(|&q| f.global(q)).collect(), &s.hover);
        if s.styles.len() == 1 && s.styles[0].band {
            // an outline: held inside the plot, point by point
            let inside: Vec<(f64, f64)> = pts
                .iter()
                .map(|&(x, y)| f.global((x.clamp(0.0, f.w), y.clamp(0.0, f.h))))
                .collect();
            draw_series(svg, &inside, &s.styles);
            continue;
        }
        for run in clip(&pts, f.w, f.h) {
            let run: Vec<(f64, f64)> = run.into_iter().map(|q| f.global(q)).collect();
            draw_series(svg, &run, &s.styles);
        }
    }
    for m in &p.marks {
        let (Some(x), Some(y)) = (p.x.map(m.x), p.y.map(m.y)) else {
            continue;
        };
        let at = f.local((x, y));
        let bar = Stroke::solid(m.style.color, 2.0);
        if let Some((lo, hi)) = m.x_span
            && let (Some(a), Some(b)) = (p.x.map(lo), p.x.map(hi))
            && b > a
        {
            let (a, b) = (f.col(a), f.col(b));
            bar_line(svg, &f, ((a, at.1), (b, at.1)), bar);
            for end in [a, b] {
                bar_line(svg, &f, ((end, at.1 - 5.0), (end, at.1 + 5.0)), bar);
            }
        }
        if let Some((lo, hi)) = m.y_span
            && let (Some(a), Some(b)) = (p.y.map(lo), p.y.map(hi))
            && b > a
        {
            let (a, b) = (f.row(a), f.row(b));
            bar_line(svg, &f, ((at.0, a), (at.0, b)), bar);
            for end in [a, b] {
                bar_line(svg, &f, ((at.0 - 5.0, end), (at.0 + 5.0, end)), bar);
            }
        }
    }
    // markers over the frame, not clipped by it
    for m in &p.marks {
        let (Some(x), Some(y)) = (p.x.map(m.x), p.y.map(m.y)) else {
            continue;
        };
        let at = f.global(f.local((x, y)));
        hover.mark(at, &m.hover);
        draw_marker(svg, at, m.style);
        svg.text(
            (at.0 + 8.0, at.1 - 12.0),
            font(13, Anchor::Start),
            &m.tag,
            0.0,
        );
    }
}

/// A segment of an error bar, in the plot's pixels, the part inside it.
fn bar_line(svg: &mut Svg, f: &Frame<'_>, (a, b): ((f64, f64), (f64, f64)), stroke: Stroke) {
    if let Some((a, b)) = clip_segment(a, b, f.w, f.h) {
        svg.line(f.global(a), f.global(b), stroke, "");
    }
}

/// The part of the segment from `a` to `b` inside `[0, w] × [0, h]`
/// (Liang–Barsky); `None` when none is.
fn clip_segment(a: (f64, f64), b: (f64, f64), w: f64, h: f64) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0), (dx, w - a.0), (-dy, a.1), (dy, h - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
    (t0 <= t1).then(|| (at(t0), at(t1)))
}

/// The runs of the line through `pts` inside `[0, w] × [0, h]`: what the
/// plot's frame shows of it.
fn clip(pts: &[(f64, f64)], w: f64, h: f64) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    for seg in pts.windows(2) {
        let Some((a, b)) = clip_segment(seg[0], seg[1], w, h) else {
            runs.push(std::mem::take(&mut run));
            continue;
        };
        // a segment that does not start where the run ended starts a new run
        if run.last() != Some(&a) {
            runs.push(std::mem::replace(&mut run, vec![a]));
        }
        run.push(b);
    }
    runs.push(run);
    runs.retain(|r| r.len() > 1);
    runs
}

/// The grid, the axes with their ticks and labels, and the axes' names.
fn draw_mesh(svg: &mut Svg, f: &Frame<'_>) {
    let inside = |a: &Axis, v: f64| (a.lo - 1e-9..=a.hi + 1e-9).contains(&v);
    let (l, t, r, b) = (f.left, f.top, f.left + f.w, f.top + f.h);
    for (lines, color) in [(&f.x.minor, GRID_LIGHT), (&f.x.ticks, GRID)] {
        for &v in lines.iter().filter(|&&v| inside(f.x, v)) {
            let x = l + f.col(v);
            svg.line((x, t), (x, b), Stroke::solid(color, 1.0), "");
        }
    }
    for (lines, color) in [(&f.y.minor, GRID_LIGHT), (&f.y.ticks, GRID)] {
        for &v in lines.iter().filter(|&&v| inside(f.y, v)) {
            let y = t + f.row(v);
            svg.line((l, y), (r, y), Stroke::solid(color, 1.0), "");
        }
    }
    let axis = Stroke::solid(Color::BLACK, 1.0);
    svg.line((l, t), (l, b), axis, "");
    svg.line((l, b), (r, b), axis, "");
    for &v in f.x.ticks.iter().filter(|&&v| inside(f.x, v)) {
        let x = l + f.col(v);
        svg.line((x, b), (x, b + 5.0), axis, "");
        svg.text((x, b + 16.0), font(14, Anchor::Middle), &f.x.label(v), 0.0);
    }
    for &v in f.y.ticks.iter().filter(|&&v| inside(f.y, v)) {
        let y = t + f.row(v);
        svg.line((l - 5.0, y), (l, y), axis, "");
        svg.text((l - 8.0, y), font(14, Anchor::End), &f.y.label(v), 0.0);
    }
    svg.text(
        (l + f.w / 2.0, b + 40.0),
        font(16, Anchor::Middle),
        &f.x.desc,
        0.0,
    );
    svg.text(
        (l - PAD_LEFT + 20.0, t + f.h / 2.0),
        font(16, Anchor::Middle),
        &f.y.desc,
        -90.0,
    );
}

/// One curve in its style; a curve several experiments share as stripes
/// of each one's style in turn.
fn draw_series(svg: &mut Svg, pts: &[(f64, f64)], styles: &[LineStyle]) {
    match styles {
        _ if pts.is_empty() => {}
        [] => {}
        [one] if one.band => svg.polygon(pts, band_fill(one.color), None),
        [one] if one.dashed => {
            let dashed = Stroke {
                dash: Some((9, 7)),
                ..stroke(*one, 2.0)
            };
            svg.polyline(pts, dashed, "");
        }
        [one] => svg.polyline(pts, stroke(*one, 2.0), ""),
        many => {
            for (k, pieces) in stripes(pts, STRIPE, many.len()).into_iter().enumerate() {
                for piece in pieces {
                    let piece: Vec<(f64, f64)> = piece
                        .into_iter()
                        .map(|(x, y)| (f64::from(x), f64::from(y)))
                        .collect();
                    svg.polyline(&piece, stroke(many[k], 2.0), "");
                }
            }
        }
    }
}

fn band_fill(color: Color) -> Fill {
    Fill {
        color,
        opacity: BAND_OPACITY,
    }
}

/// The stroke of a line style `width` wide; a light one is thin and pale.
fn stroke(style: LineStyle, width: f64) -> Stroke {
    if style.light {
        // 60% white: pale, but its hue still matches the solid line's
        let c = style.color;
        let pale = |v: u8| ((u16::from(v) * 2 + 255 * 3) / 5) as u8;
        return Stroke::solid(Color(pale(c.0), pale(c.1), pale(c.2)), 1.0);
    }
    Stroke::solid(style.color, width)
}

/// A marker centred on `at`, outlined in white so overlapping markers stay
/// apart.
fn draw_marker(svg: &mut Svg, at: (f64, f64), style: MarkStyle) {
    let fill = Fill::solid(style.color);
    let edge = Some(Stroke::solid(Color::WHITE, 1.0));
    let (x, y) = at;
    match style.shape {
        Shape::Circle => svg.circle(at, 6.0, fill, edge),
        Shape::Square => svg.polygon(
            &[
                (x - 5.0, y - 5.0),
                (x + 5.0, y - 5.0),
                (x + 5.0, y + 5.0),
                (x - 5.0, y + 5.0),
            ],
            fill,
            edge,
        ),
        Shape::Triangle => svg.polygon(
            &[(x, y - 7.0), (x + 7.0, y + 5.0), (x - 7.0, y + 5.0)],
            fill,
            edge,
        ),
    }
}

fn draw_legend(
    svg: &mut Svg,
    top: f64,
    entries: &[LegendEntry],
    cols: usize,
    col_w: i32,
    notes: &[String],
) {
    let row_h = f64::from(ROW_HEIGHT);
    let rows = entries.len().div_ceil(cols.max(1));
    for (i, e) in entries.iter().enumerate() {
        // fill column by column, so the order reads top to bottom
        let (col, row) = (i / rows.max(1), i % rows.max(1));
        let x = 20.0 + col as f64 * f64::from(col_w);
        let y = top + 14.0 + row as f64 * row_h;
        let line = stroke(e.style, 3.0);
        if let Some(m) = e.mark {
            draw_marker(svg, (x + 16.0, y), m);
        } else if e.style.band {
            svg.rect((x, y - 6.0), (32.0, 12.0), band_fill(e.style.color), "");
        } else if e.style.dashed {
            svg.line((x, y), (x + 12.0, y), line, "");
            svg.line((x + 20.0, y), (x + 32.0, y), line, "");
        } else {
            svg.line((x, y), (x + 32.0, y), line, "");
        }
        svg.text(
            (x + f64::from(SAMPLE_WIDTH), y),
            font(15, Anchor::Start),
            &e.label,
            0.0,
        );
    }
    for (k, n) in notes.iter().enumerate() {
        let y = top + 14.0 + (rows + k) as f64 * row_h;
        let grey = Font {
            color: NOTE,
            ..font(15, Anchor::Start)
        };
        svg.text((20.0, y), grey, n, 0.0);
    }
}

/// Invisible shapes over the drawn lines and markers, each with a
/// `<title>` that a browser shows on hover: the value can be read without
/// the CSV. Markers come last, so a marker on a line shows its own text.
#[derive(Default)]
struct Hover {
    lines: Vec<(Vec<(f64, f64)>, String)>,
    marks: Vec<((f64, f64), String)>,
}

impl Hover {
    fn line(&mut self, pix: Vec<(f64, f64)>, title: &str) {
        if title.is_empty() || pix.is_empty() {
            return;
        }
        let stride = pix.len().div_ceil(HOVER_POINTS);
        let last = pix.len() - 1;
        let kept = pix
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % stride == 0 || *i == last)
            .map(|(_, p)| p)
            .collect();
        self.lines.push((kept, title.to_string()));
    }

    fn mark(&mut self, at: (f64, f64), title: &str) {
        if !title.is_empty() {
            self.marks.push((at, title.to_string()));
        }
    }

    fn draw(self, svg: &mut Svg) {
        if self.lines.is_empty() && self.marks.is_empty() {
            return;
        }
        svg.group("hover");
        for (pts, title) in &self.lines {
            // a line of one point is caught by a circle: widen it to two
            match pts.as_slice() {
                [one] => svg.hover(&[*one, *one], title),
                many => svg.hover(many, title),
            }
        }
        for (at, title) in &self.marks {
            svg.hover(&[*at], title);
        }
        svg.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_cut_to_the_plot() {
        // in, out over the right edge, back in: two runs
        let pts = [(1.0, 1.0), (5.0, 1.0), (15.0, 1.0), (5.0, 5.0), (6.0, 6.0)];
        let runs = clip(&pts, 10.0, 10.0);
        assert_eq!(runs.len(), 2, "{runs:?}");
        assert_eq!(runs[0], [(1.0, 1.0), (5.0, 1.0), (10.0, 1.0)]);
        assert_eq!(runs[1][0].0, 10.0);
        assert_eq!(runs[1].last(), Some(&(6.0, 6.0)));
        assert!(clip(&[(20.0, 20.0), (30.0, 30.0)], 10.0, 10.0).is_empty());
        assert!(clip(&[(1.0, 1.0)], 10.0, 10.0).is_empty());
        assert_eq!(
            clip_segment((-5.0, 5.0), (15.0, 5.0), 10.0, 10.0),
            Some(((0.0, 5.0), (10.0, 5.0)))
        );
    }
}
