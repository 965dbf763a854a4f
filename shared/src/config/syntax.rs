//! Syntax and type errors of a config file, as one line naming the key.

use super::ConfigError;

/// One line naming the key (as far as the text shows it), the line and
/// the column, and what is wrong: `experiment[1].compressor: line 12,
/// column 39: unknown field `z`, expected one of …`. The TOML crate's own
/// message quotes the source over several lines; a config error is one line.
pub(super) fn syntax_error(text: &str, e: &toml::de::Error) -> ConfigError {
    let message = e
        .message()
        .trim()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    let Some(span) = e.span() else {
        return ConfigError::Syntax(message);
    };
    let mut at = span.start.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = before.matches('\n').count() + 1;
    let column = before[line_start..].chars().count() + 1;
    let place = format!("line {line}, column {column}");
    ConfigError::Syntax(match key_at(text, line_start) {
        Some(key) => format!("{key}: {place}: {message}"),
        None => format!("{place}: {message}"),
    })
}

/// The dotted key of the line starting at byte `line_start`, from the
/// table headers above it and the key before its `=`: `problem.dim`,
/// `experiment[2].eta`. A best effort for messages only (multi-line
/// strings and arrays can mislead it; the line and column are exact).
fn key_at(text: &str, line_start: usize) -> Option<String> {
    // `[name]` / `[[name]]` with a plain (dotted, maybe quoted) key
    fn header(line: &str) -> Option<(&str, bool)> {
        let l = line.split('#').next().unwrap_or("").trim();
        let (inner, array) = if let Some(r) = l.strip_prefix("[[") {
            (r.strip_suffix("]]")?, true)
        } else {
            (l.strip_prefix('[')?.strip_suffix(']')?, false)
        };
        let inner = inner.trim();
        let plain = !inner.is_empty()
            && inner
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.\" ".contains(c));
        plain.then_some((inner, array))
    }
    fn plain_key(k: &str) -> Option<&str> {
        let k = k.trim();
        let ok = !k.is_empty()
            && k.chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.\"".contains(c));
        ok.then_some(k)
    }
    let mut table: Option<String> = None;
    let mut counts: Vec<(String, usize)> = Vec::new();
    let mut enter = |line: &str, table: &mut Option<String>| {
        if let Some((name, array)) = header(line) {
            let name = name.replace(' ', "");
            *table = Some(if array {
                let i = match counts.iter_mut().find(|(n, _)| *n == name) {
                    Some((_, c)) => {
                        *c += 1;
                        *c - 1
                    }
                    None => {
                        counts.push((name.clone(), 1));
                        0
                    }
                };
                format!("{name}[{i}]")
            } else {
                name
            });
            true
        } else {
            false
        }
    };
    for line in text[..line_start].lines() {
        enter(line, &mut table);
    }
    let current = text[line_start..].lines().next().unwrap_or("");
    if enter(current, &mut table) {
        return table;
    }
    if current.trim_start().starts_with('[') {
        // a header that does not parse belongs to no table
        return None;
    }
    let key = current.split_once('=').and_then(|(k, _)| plain_key(k));
    match (table, key) {
        (Some(t), Some(k)) => Some(format!("{t}.{k}")),
        (Some(t), None) => Some(t),
        (None, k) => k.map(str::to_string),
    }
}
