//! The one way the report writes SVG: elements with their attributes and
//! text, every value escaped here, pixel numbers written alike. Every
//! figure (chart.rs's panels, phases.rs's bars) is drawn through it.

use std::fmt::Write as _;

/// `s` with `& < > " '` escaped, safe in HTML and XML text and attributes.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A colour, `#rrggbb` in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Color(pub u8, pub u8, pub u8);

impl Color {
    /// Black.
    pub const BLACK: Self = Self(0, 0, 0);
    /// White.
    pub const WHITE: Self = Self(255, 255, 255);

    /// `#rrggbb`.
    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
}

/// Where a text sits against its point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    /// Its start at the point.
    Start,
    /// Centred on it.
    Middle,
    /// Its end at it.
    End,
}

impl Anchor {
    fn name(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

/// How a line is stroked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stroke {
    /// Colour.
    pub color: Color,
    /// Width, px.
    pub width: f64,
    /// Dash and gap, px; `None` for a solid line.
    pub dash: Option<(u32, u32)>,
}

impl Stroke {
    /// A solid line.
    pub fn solid(color: Color, width: f64) -> Self {
        Self {
            color,
            width,
            dash: None,
        }
    }
}

/// How a shape is filled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fill {
    /// Colour.
    pub color: Color,
    /// Opacity, 0 to 1.
    pub opacity: f64,
}

impl Fill {
    /// An opaque fill.
    pub fn solid(color: Color) -> Self {
        Self {
            color,
            opacity: 1.0,
        }
    }
}

/// A text's look.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Font {
    /// Size, px.
    pub size: u32,
    /// Colour.
    pub color: Color,
    /// Placement against its point (always centred vertically).
    pub anchor: Anchor,
}

/// The font family of every text.
const FAMILY: &str = "sans-serif";

/// A pixel number: whole, or with one decimal.
fn px(v: f64) -> String {
    let r = (v * 10.0).round() / 10.0;
    if r == r.trunc() {
        format!("{}", r as i64)
    } else {
        format!("{r:.1}")
    }
}

/// `points` as an SVG points list.
fn points(pts: &[(f64, f64)]) -> String {
    let list: Vec<String> = pts
        .iter()
        .map(|&(x, y)| format!("{},{}", px(x), px(y)))
        .collect();
    list.join(" ")
}

fn stroke_attrs(s: Stroke) -> Vec<(&'static str, String)> {
    let mut a = vec![("stroke", s.color.hex()), ("stroke-width", px(s.width))];
    if let Some((on, off)) = s.dash {
        a.push(("stroke-dasharray", format!("{on} {off}")));
    }
    a
}

fn fill_attrs(f: Fill) -> Vec<(&'static str, String)> {
    let mut a = vec![("fill", f.color.hex())];
    if f.opacity < 1.0 {
        a.push(("fill-opacity", format!("{}", f.opacity)));
    }
    a
}

/// An SVG document being written.
#[derive(Debug)]
pub struct Svg {
    out: String,
}

impl Svg {
    /// A `width` × `height` document on white.
    pub fn new(width: u32, height: u32) -> Self {
        let mut s = Self {
            out: format!(
                "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg width=\"{width}\" height=\"{height}\" \
                 viewBox=\"0 0 {width} {height}\" xmlns=\"http://www.w3.org/2000/svg\">\n"
            ),
        };
        s.rect(
            (0.0, 0.0),
            (f64::from(width), f64::from(height)),
            Fill::solid(Color::WHITE),
            "",
        );
        s
    }

    /// One element: its attributes, then a `<title>` (hover text) when
    /// `title` is not empty, or `text` as its content.
    fn element(&mut self, name: &str, attrs: &[(&str, String)], title: &str, text: &str) {
        let _ = write!(self.out, "<{name}");
        for (k, v) in attrs {
            let _ = write!(self.out, " {k}=\"{}\"", escape(v));
        }
        if title.is_empty() && text.is_empty() {
            self.out.push_str("/>\n");
            return;
        }
        self.out.push('>');
        if !title.is_empty() {
            let _ = write!(self.out, "<title>{}</title>", escape(title));
        }
        self.out.push_str(&escape(text));
        let _ = writeln!(self.out, "</{name}>");
    }

    /// A rectangle from `at`, `size` wide and high.
    pub fn rect(&mut self, at: (f64, f64), size: (f64, f64), fill: Fill, title: &str) {
        let mut a = vec![
            ("x", px(at.0)),
            ("y", px(at.1)),
            ("width", px(size.0.max(0.0))),
            ("height", px(size.1.max(0.0))),
        ];
        a.extend(fill_attrs(fill));
        self.element("rect", &a, title, "");
    }

    /// A line through `pts` (nothing for fewer than two).
    pub fn polyline(&mut self, pts: &[(f64, f64)], stroke: Stroke, title: &str) {
        if pts.len() < 2 {
            return;
        }
        let mut a = vec![("points", points(pts)), ("fill", "none".to_string())];
        a.extend(stroke_attrs(stroke));
        a.push(("stroke-linejoin", "round".to_string()));
        self.element("polyline", &a, title, "");
    }

    /// A straight segment.
    pub fn line(&mut self, from: (f64, f64), to: (f64, f64), stroke: Stroke, title: &str) {
        self.polyline(&[from, to], stroke, title);
    }

    /// A closed shape through `pts`, filled, outlined when `edge` is set.
    pub fn polygon(&mut self, pts: &[(f64, f64)], fill: Fill, edge: Option<Stroke>) {
        if pts.len() < 3 {
            return;
        }
        let mut a = vec![("points", points(pts))];
        a.extend(fill_attrs(fill));
        a.extend(edge.map(stroke_attrs).unwrap_or_default());
        self.element("polygon", &a, "", "");
    }

    /// A circle, filled, outlined when `edge` is set.
    pub fn circle(&mut self, at: (f64, f64), r: f64, fill: Fill, edge: Option<Stroke>) {
        let mut a = vec![("cx", px(at.0)), ("cy", px(at.1)), ("r", px(r))];
        a.extend(fill_attrs(fill));
        a.extend(edge.map(stroke_attrs).unwrap_or_default());
        self.element("circle", &a, "", "");
    }

    /// An invisible shape over a line or a point that shows `title` when a
    /// pointer is over it: a wide transparent line through `pts`, or a
    /// circle of radius 8 around a single point.
    pub fn hover(&mut self, pts: &[(f64, f64)], title: &str) {
        if title.is_empty() {
            return;
        }
        match pts {
            [] => {}
            [one] => {
                let a = [
                    ("cx", px(one.0)),
                    ("cy", px(one.1)),
                    ("r", "8".to_string()),
                    ("fill", "transparent".to_string()),
                ];
                self.element("circle", &a, title, "");
            }
            many => {
                let a = [
                    ("points", points(many)),
                    ("fill", "none".to_string()),
                    ("stroke", "transparent".to_string()),
                    ("stroke-width", "10".to_string()),
                ];
                self.element("polyline", &a, title, "");
            }
        }
    }

    /// `text` centred vertically on `at`; `rotate` degrees about it.
    pub fn text(&mut self, at: (f64, f64), font: Font, text: &str, rotate: f64) {
        if text.is_empty() {
            return;
        }
        let mut a = vec![
            ("x", px(at.0)),
            ("y", px(at.1)),
            ("font-family", FAMILY.to_string()),
            ("font-size", font.size.to_string()),
            ("text-anchor", font.anchor.name().to_string()),
            ("dominant-baseline", "middle".to_string()),
            ("fill", font.color.hex()),
        ];
        if rotate != 0.0 {
            a.push((
                "transform",
                format!("rotate({} {} {})", px(rotate), px(at.0), px(at.1)),
            ));
        }
        self.element("text", &a, "", text);
    }

    /// Opens a group (`class` names it, empty for none); what is drawn
    /// until [`Svg::close`] is in it.
    pub fn group(&mut self, class: &str) {
        if class.is_empty() {
            self.out.push_str("<g>\n");
        } else {
            let _ = writeln!(self.out, "<g class=\"{}\">", escape(class));
        }
    }

    /// Closes the last group.
    pub fn close(&mut self) {
        self.out.push_str("</g>\n");
    }

    /// The document's text.
    pub fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping_covers_markup_and_quotes() {
        assert_eq!(
            escape(r#"<a href="x">R & 'k'</a>"#),
            "&lt;a href=&quot;x&quot;&gt;R &amp; &#39;k&#39;&lt;/a&gt;"
        );
        assert_eq!(escape("λ₂ ‖∇f‖ µs"), "λ₂ ‖∇f‖ µs");
        assert_eq!(escape(""), "");
    }

    #[test]
    fn text_and_attributes_are_escaped_and_the_document_parses() {
        let mut s = Svg::new(100, 50);
        let font = Font {
            size: 12,
            color: Color::BLACK,
            anchor: Anchor::Middle,
        };
        s.text((10.0, 10.5), font, "a <b> & \"c\"", 0.0);
        s.rect((1.0, 2.0), (3.0, 4.0), Fill::solid(Color(1, 2, 3)), "t<&>");
        s.hover(&[(1.0, 1.0)], "dot");
        let text = s.finish();
        let doc = roxmltree::Document::parse(&text).expect("the SVG parses");
        let texts: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text") || n.has_tag_name("title"))
            .filter_map(|n| n.text())
            .collect();
        assert_eq!(texts, ["a <b> & \"c\"", "t<&>", "dot"]);
        let rect = doc
            .descendants()
            .filter(|n| n.has_tag_name("rect"))
            .nth(1)
            .unwrap();
        assert_eq!(rect.attribute("fill"), Some("#010203"));
        assert_eq!(px(10.04), "10");
        assert_eq!(px(10.46), "10.5");
        assert_eq!(px(-3.0), "-3");
    }
}
