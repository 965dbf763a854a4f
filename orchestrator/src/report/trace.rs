//! A `trace.csv` read back: its rows, what did not parse noted.

use shared::metrics::{TRACE_HEADER, TraceRow};

/// The rows of a `trace.csv`; a wrong header or a row that does not parse
/// (a half-written last line of an interrupted run) is noted and skipped.
/// A trace of an older version, whose header is the current one's first 8
/// or 9 columns, reads too.
pub fn parse_trace(text: &str, notes: &mut Vec<String>) -> Vec<TraceRow> {
    let mut lines = text.lines();
    let known = |h: &str| {
        let h = h.trim_end();
        let columns = h.split(',').count();
        h == TRACE_HEADER
            || ((8..=9).contains(&columns)
                && TRACE_HEADER.starts_with(h)
                && TRACE_HEADER.as_bytes()[h.len()] == b',')
    };
    match lines.next() {
        Some(h) if known(h) => {}
        _ => {
            notes.push("trace.csv does not start with the trace header".to_string());
            return Vec::new();
        }
    }
    let mut rows = Vec::new();
    let mut bad = 0usize;
    for line in lines.filter(|l| !l.trim().is_empty()) {
        match TraceRow::parse(line) {
            Ok(r) => rows.push(r),
            Err(_) => bad += 1,
        }
    }
    if bad > 0 {
        notes.push(format!("trace.csv: skipped {bad} rows that do not parse"));
    }
    rows
}
