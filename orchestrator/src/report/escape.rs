//! Escaping text for HTML and XML.

/// `s` with `& < > " '` escaped, safe in HTML and XML text and attributes.
pub fn escape(s: &str) -> String {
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
}
