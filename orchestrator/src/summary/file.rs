//! The file itself: writing `summary.json` (with a large `x*` beside
//! it) and reading it back.

use super::run::Summary;

/// Parses `summary.json`. An `x*` written beside it (`x_star_file`) is
/// not read: [`read`] reads both.
pub fn parse(text: &str) -> anyhow::Result<Summary> {
    serde_json::from_str(text).map_err(|e| match older_label(text) {
        Some(field) => anyhow::anyhow!(
            "{field} is a label, as an older cpsgd wrote it; this one reads an experiment's \
             algorithm and compressor as data: re-run the config to write a new summary.json"
        ),
        None => anyhow::anyhow!("not a cpsgd summary: {e}"),
    })
}

/// The first experiment field of `text` that holds a display label where
/// this version writes data (`"algorithm": "cp-sgd"`, `"compressor":
/// "top-2"`): `experiments[0].algorithm = "cp-sgd"`. Labels are never
/// parsed back into data.
fn older_label(text: &str) -> Option<String> {
    let v: serde_json::Value = serde_json::from_str(text).ok()?;
    let experiments = v.get("experiments")?.as_array()?;
    experiments.iter().enumerate().find_map(|(i, e)| {
        ["algorithm", "compressor"].into_iter().find_map(|field| {
            let label = e.get(field)?.as_str()?;
            Some(format!("experiments[{i}].{field} = {label:?}"))
        })
    })
}

/// The summary's file name in a run folder.
pub const SUMMARY_FILE: &str = "summary.json";

/// Where a large `x*` goes, beside the summary: one number per line.
pub const X_STAR_FILE: &str = "x_star.csv";

/// Largest `d` whose `x*` the summary holds inline; a larger one is
/// written to [`X_STAR_FILE`] (at d = 10^6 it would be 25 MB of JSON).
pub const X_STAR_INLINE_MAX: usize = 10_000;

/// Writes `summary.json` into the run folder `dir` and, when `d` is above
/// [`X_STAR_INLINE_MAX`], `x*` into [`X_STAR_FILE`] beside it (first, so
/// a summary never names a file not yet written). An `x*` with a
/// non-finite entry stays inline: the CSV holds only numbers.
pub fn write(dir: &std::path::Path, summary: &Summary) -> anyhow::Result<()> {
    let beside =
        summary.x_star.len() > X_STAR_INLINE_MAX && summary.x_star.iter().all(|v| v.is_finite());
    let json = if beside {
        crate::output::write_atomic(
            &dir.join(X_STAR_FILE),
            x_star_csv(&summary.x_star).as_bytes(),
        )?;
        let mut s = summary.clone();
        s.x_star = Vec::new();
        s.x_star_file = Some(X_STAR_FILE.to_string());
        serde_json::to_string_pretty(&s)
    } else {
        serde_json::to_string_pretty(summary)
    }
    .expect("a summary serializes");
    crate::output::write_atomic(&dir.join(SUMMARY_FILE), json.as_bytes())
}

/// `x*` as [`X_STAR_FILE`] holds it: a comment, then one number per line
/// in shortest round-trip form (what `problem.x_star_file` reads back).
pub fn x_star_csv(x: &[f64]) -> String {
    use std::fmt::Write as _;
    let mut out = format!("# x*: {} numbers, one per line\n", x.len());
    for v in x {
        let _ = writeln!(out, "{v:e}");
    }
    out
}

/// Reads the summary of the run folder `dir`, with its `x*` from the file
/// it names when it is not inline.
pub fn read(dir: &std::path::Path) -> anyhow::Result<Summary> {
    use anyhow::Context as _;
    let path = dir.join(SUMMARY_FILE);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut summary = parse(&text).with_context(|| format!("{}", path.display()))?;
    if let Some(name) = summary.x_star_file.clone() {
        // a bare file name: a summary does not point outside its folder
        if std::path::Path::new(&name).file_name() != Some(std::ffi::OsStr::new(&name)) {
            anyhow::bail!(
                "{}: x_star_file = {name:?} is not a file name in the run folder",
                path.display()
            );
        }
        let file = dir.join(&name);
        let text = std::fs::read_to_string(&file).with_context(|| {
            format!("cannot read {} (x* of {})", file.display(), path.display())
        })?;
        summary.x_star = shared::problem::parse_x_star_csv(&text, &name, summary.dim)
            .with_context(|| format!("{}", file.display()))?;
    }
    Ok(summary)
}
