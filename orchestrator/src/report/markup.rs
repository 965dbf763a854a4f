//! Pieces every page shares: a fact of a facts list, and a figure's SVG
//! set inside the page.

use maud::{Markup, PreEscaped, html};

/// One `<dt>`/`<dd>` pair of a facts list.
pub fn fact(name: &str, value: &str) -> Markup {
    html! { div { dt { (name) } dd { (value) } } }
}

/// An SVG file's text ready to sit inside HTML: no XML prolog, and no
/// namespace URL (inline SVG needs none, and the page names no URL). The
/// SVG is the report's own, its text escaped where it was written.
pub fn inline_svg(svg: &str) -> Markup {
    let start = svg.find("<svg").unwrap_or(0);
    PreEscaped(svg[start..].replacen(" xmlns=\"http://www.w3.org/2000/svg\"", "", 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_svg_drops_prolog_and_namespace_url() {
        let svg = "<?xml version=\"1.0\"?>\n<svg width=\"1\" xmlns=\"http://www.w3.org/2000/svg\">\n</svg>\n";
        let s = inline_svg(svg).into_string();
        assert!(s.starts_with("<svg width=\"1\">"), "{s}");
        assert!(!s.contains("http"));
    }

    #[test]
    fn a_fact_escapes_its_text() {
        let f = fact("a<b", "x & y").into_string();
        assert_eq!(f, "<div><dt>a&lt;b</dt><dd>x &amp; y</dd></div>");
    }
}
