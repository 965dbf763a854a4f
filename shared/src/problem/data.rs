//! Parsers of the input files a config may name: LIBSVM data and x0 CSV.
//! Every error names the file and, where there is one, the line.

use super::Loss;
use thiserror::Error;

/// A problem with an input file.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DataError {
    /// A file holds no sample.
    #[error("{file}: no samples (the file is empty)")]
    Empty { file: String },
    /// A line that is not valid LIBSVM / CSV.
    #[error("{file}:{line}: {reason}")]
    Line {
        file: String,
        line: usize,
        reason: String,
    },
    /// A file's shape disagrees with the config or with another file.
    #[error("{file}: {reason}")]
    Shape { file: String, reason: String },
}

/// Samples parsed from one LIBSVM file.
#[derive(Debug, Clone, PartialEq)]
pub struct LibsvmData {
    /// Row-major `m × dim` features.
    pub features: Vec<f64>,
    /// Labels mapped to `±1` (logistic) or raw targets (squared loss).
    pub targets: Vec<f64>,
    /// Largest 1-based feature index seen.
    pub max_index: usize,
    /// The line of each sample (1-based).
    pub lines: Vec<usize>,
}

fn line_err(file: &str, line: usize, reason: impl Into<String>) -> DataError {
    DataError::Line {
        file: file.to_string(),
        line,
        reason: reason.into(),
    }
}

/// Largest class label a classifier's file may use.
pub const MAX_CLASS: f64 = 10_000.0;

/// Largest feature index a LIBSVM file may use (the bound of `problem.dim`).
const MAX_DIM: usize = 100_000_000;

/// Largest `samples × dimension` of one file's dense feature matrix: 2^28
/// values, 2 GiB. Every agent keeps its matrix dense, and the orchestrator
/// holds all of them, so a typo'd index (`1 99999999:1`) must not turn a
/// small file into tens of GiB.
const MAX_VALUES: usize = 1 << 28;

/// Parses LIBSVM text `label idx:val idx:val …` (1-based, increasing
/// indices; `#` starts a comment). With `dim = None` the dimension is the
/// largest index of the file; otherwise indices may not exceed `dim`.
/// For the logistic loss labels are `±1` or `0/1` (0 maps to −1).
pub fn parse_libsvm(
    text: &str,
    file: &str,
    dim: Option<usize>,
    loss: Loss,
) -> Result<LibsvmData, DataError> {
    parse_libsvm_within(text, file, dim.map(|d| (d, "problem.dim")), loss)
}

/// [`parse_libsvm`] with indices bounded by `bound`, named in the error
/// (`"problem.dim"`, `"the training data's dimension"`).
pub fn parse_libsvm_within(
    text: &str,
    file: &str,
    bound: Option<(usize, &str)>,
    loss: Loss,
) -> Result<LibsvmData, DataError> {
    let mut lines = Vec::new();
    let mut rows: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut targets = Vec::new();
    let mut max_index = 0usize;
    for (no, raw) in text.lines().enumerate() {
        let at = Line { file, no: no + 1 };
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut tokens = line.split_whitespace();
        let target = parse_target(tokens.next().unwrap_or(""), loss, at)?;
        let row = parse_features(tokens, bound, at)?;
        max_index = max_index.max(row.last().map_or(0, |&(i, _)| i));
        lines.push(at.no);
        rows.push(row);
        targets.push(target);
    }
    let d = bound.map_or(max_index, |b| b.0);
    Ok(LibsvmData {
        features: dense(&rows, d, file)?,
        targets,
        max_index,
        lines,
    })
}

/// Where in a file a sample is: its errors name the file and line.
#[derive(Clone, Copy)]
struct Line<'a> {
    file: &'a str,
    no: usize,
}

impl Line<'_> {
    fn err(self, reason: impl Into<String>) -> DataError {
        line_err(self.file, self.no, reason)
    }
}

/// A sample's label as `loss` reads it: ±1 for the logistic loss, a
/// class for a classifier, the number itself otherwise.
fn parse_target(label_s: &str, loss: Loss, at: Line<'_>) -> Result<f64, DataError> {
    let label: f64 = label_s
        .parse()
        .map_err(|_| at.err(format!("label {label_s:?} is not a number")))?;
    if !label.is_finite() {
        return Err(at.err(format!("label {label_s:?} is not finite")));
    }
    match loss {
        Loss::Logistic if label == 1.0 => Ok(1.0),
        Loss::Logistic if label == -1.0 || label == 0.0 => Ok(-1.0),
        Loss::Logistic => Err(at.err(format!("label {label_s:?} is not ±1 or 0/1"))),
        Loss::Softmax | Loss::Mlp => {
            if label.fract() != 0.0 || !(0.0..=MAX_CLASS).contains(&label) {
                return Err(at.err(format!(
                    "label {label_s:?} is not a class: classes are the integers 0..C-1 or 1..C, C at most {MAX_CLASS}"
                )));
            }
            Ok(label)
        }
        Loss::Squared | Loss::Quadratic => Ok(label),
    }
}

/// A sample's `index:value` pairs: indices from 1, increasing, within
/// `bound` and [`MAX_DIM`]; values finite.
fn parse_features<'t>(
    tokens: impl Iterator<Item = &'t str>,
    bound: Option<(usize, &str)>,
    at: Line<'_>,
) -> Result<Vec<(usize, f64)>, DataError> {
    let mut row = Vec::new();
    let mut prev = 0usize;
    for tok in tokens {
        let (i_s, v_s) = tok
            .split_once(':')
            .ok_or_else(|| at.err(format!("{tok:?} is not index:value")))?;
        let i: usize = i_s
            .parse()
            .map_err(|_| at.err(format!("index {i_s:?} is not a positive integer")))?;
        if i == 0 {
            return Err(at.err("feature indices start at 1"));
        }
        if i <= prev {
            return Err(at.err(format!("index {i} after {prev}: indices must increase")));
        }
        if let Some((d, name)) = bound
            && i > d
        {
            return Err(at.err(format!("feature index {i} exceeds {name} = {d}")));
        }
        if i > MAX_DIM {
            return Err(at.err(format!(
                "feature index {i} exceeds the largest dimension, {MAX_DIM}"
            )));
        }
        let v: f64 = v_s
            .parse()
            .map_err(|_| at.err(format!("value {v_s:?} is not a number")))?;
        if !v.is_finite() {
            return Err(at.err(format!("value {v_s:?} is not finite")));
        }
        prev = i;
        row.push((i, v));
    }
    Ok(row)
}

/// The sparse rows as one row-major `m × d` block, after checking that
/// there are samples, features, and not too many values.
fn dense(rows: &[Vec<(usize, f64)>], d: usize, file: &str) -> Result<Vec<f64>, DataError> {
    if rows.is_empty() {
        return Err(DataError::Empty {
            file: file.to_string(),
        });
    }
    if d == 0 {
        return Err(DataError::Shape {
            file: file.to_string(),
            reason: "no sample has any feature".into(),
        });
    }
    if rows.len().saturating_mul(d) > MAX_VALUES {
        return Err(DataError::Shape {
            file: file.to_string(),
            reason: format!(
                "{} samples x {d} features is too large (at most {MAX_VALUES} values per file)",
                rows.len()
            ),
        });
    }
    let mut features = vec![0.0; rows.len() * d];
    for (j, row) in rows.iter().enumerate() {
        for &(i, v) in row {
            features[j * d + i - 1] = v;
        }
    }
    Ok(features)
}

/// The comma-separated numbers of CSV line `no` (1-based), each finite.
fn csv_numbers(line: &str, file: &str, no: usize, capacity: usize) -> Result<Vec<f64>, DataError> {
    // a row has at most one number per two bytes: no huge reservation
    // for a short line under a large problem.dim
    let mut row = Vec::with_capacity(capacity.min(line.len() / 2 + 1));
    for cell in line.split(',') {
        let c = cell.trim();
        let v: f64 = c
            .parse()
            .map_err(|_| line_err(file, no, format!("{c:?} is not a number")))?;
        if !v.is_finite() {
            return Err(line_err(file, no, format!("{c:?} is not finite")));
        }
        row.push(v);
    }
    Ok(row)
}

/// The non-blank lines of a CSV that do not start with `#`, with their
/// 1-based numbers.
fn csv_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(no, raw)| (no + 1, raw.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

/// Parses an x0 CSV: one row per agent, `dim` comma-separated numbers per
/// row; blank lines and lines starting with `#` are skipped.
pub fn parse_x0_csv(
    text: &str,
    file: &str,
    agents: usize,
    dim: usize,
) -> Result<Vec<Vec<f64>>, DataError> {
    let mut rows = Vec::new();
    for (no, line) in csv_lines(text) {
        let row = csv_numbers(line, file, no, dim)?;
        if row.len() != dim {
            return Err(line_err(
                file,
                no,
                format!("{} columns, problem.dim is {dim}", row.len()),
            ));
        }
        rows.push(row);
    }
    if rows.len() != agents {
        return Err(DataError::Shape {
            file: file.to_string(),
            reason: format!("{} rows, the graph has {agents} agents", rows.len()),
        });
    }
    Ok(rows)
}

/// Parses a given optimum `x*`: one row of `dim` comma-separated numbers,
/// or a column of `dim` lines of one number each (what `numpy.savetxt`
/// writes for a vector); blank lines and lines starting with `#` are
/// skipped.
pub fn parse_x_star_csv(text: &str, file: &str, dim: usize) -> Result<Vec<f64>, DataError> {
    let mut rows: Vec<(usize, Vec<f64>)> = Vec::new();
    for (no, line) in csv_lines(text) {
        rows.push((no, csv_numbers(line, file, no, dim)?));
    }
    let shape = |reason: String| DataError::Shape {
        file: file.to_string(),
        reason,
    };
    match rows.as_slice() {
        [] => Err(shape(format!("no numbers; x* is one row of {dim} numbers"))),
        [(no, row)] if row.len() != dim => Err(line_err(
            file,
            *no,
            format!(
                "{} numbers, problem.dim is {dim} (x* is one row of d numbers)",
                row.len()
            ),
        )),
        [(_, row)] => Ok(row.clone()),
        many if many.iter().all(|(_, r)| r.len() == 1) => {
            if many.len() == dim {
                Ok(many.iter().map(|(_, r)| r[0]).collect())
            } else {
                Err(shape(format!(
                    "a column of {} numbers, problem.dim is {dim} (x* is one row of d numbers)",
                    many.len()
                )))
            }
        }
        many => Err(shape(format!(
            "{} rows; x* is one row of {dim} numbers",
            many.len()
        ))),
    }
}

/// LIBSVM text of parsed samples, read back by [`parse_libsvm`] to the
/// same bits: every stored value (a zero too, when its sign bit is set) in its
/// shortest round-trip form. How an agent's own data travel to it.
pub fn write_libsvm(features: &[f64], targets: &[f64], dim: usize) -> String {
    use std::fmt::Write as _;
    let mut out = String::with_capacity(targets.len() * (8 + dim.min(64) * 12));
    // ryu: the shortest form that reads back to the same bits, in
    // exponent notation where that is shorter (`Display` writes 1e-300
    // with 300 zeros), several times faster than `Display`
    let mut float = ryu::Buffer::new();
    for (i, t) in targets.iter().enumerate() {
        out.push_str(float.format(*t));
        for (j, v) in features[i * dim..(i + 1) * dim].iter().enumerate() {
            if v.to_bits() != 0 {
                let _ = write!(out, " {}:", j + 1);
                out.push_str(float.format(*v));
            }
        }
        out.push('\n');
    }
    out
}

/// One CSV row of `x`, read back by [`parse_x0_csv`] to the same bits.
pub fn write_csv_row(x: &[f64]) -> String {
    let mut float = ryu::Buffer::new();
    let mut row = String::with_capacity(x.len() * 24);
    for (i, v) in x.iter().enumerate() {
        if i > 0 {
            row.push(',');
        }
        row.push_str(float.format(*v));
    }
    row.push('\n');
    row
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_samples_and_rows_read_back_to_the_same_bits() {
        let features = [
            0.1,
            -0.0,
            0.0,
            1e-300,
            3.0,
            f64::MAX,
            -2.5e17,
            5e-324,
            7.0,
            -1e-310,
            123456.789,
            1e21,
        ];
        let targets = [1.0, -1.0, -1.0, 1.0];
        let text = write_libsvm(&features, &targets, 3);
        let back = parse_libsvm(&text, "f", Some(3), Loss::Logistic).unwrap();
        // exponent form where it is shorter: no 300 zeros
        assert!(text.len() < 200, "{text}");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.features), bits(&features));
        assert_eq!(back.targets, targets);
        let x = [0.1 + 0.2, -1e-310, 12345.678, -0.0];
        let rows = parse_x0_csv(&write_csv_row(&x), "x", 1, 4).unwrap();
        assert_eq!(bits(&rows[0]), bits(&x));
    }

    #[test]
    fn libsvm_parses_sparse_lines_and_maps_labels() {
        let t = "+1 1:0.5 3:-2\n0 2:1 # comment\n\n-1 3:4\n";
        let d = parse_libsvm(t, "a.svm", None, Loss::Logistic).unwrap();
        assert_eq!(d.max_index, 3);
        assert_eq!(d.targets, vec![1.0, -1.0, -1.0]);
        assert_eq!(
            d.features,
            vec![0.5, 0.0, -2.0, 0.0, 1.0, 0.0, 0.0, 0.0, 4.0]
        );
    }

    #[test]
    fn libsvm_errors_name_file_and_line() {
        let e = parse_libsvm("1 1:2\n2 1:1\n", "a.svm", None, Loss::Logistic).unwrap_err();
        assert_eq!(e.to_string(), "a.svm:2: label \"2\" is not ±1 or 0/1");
        let e = parse_libsvm("1 0:2\n", "a.svm", None, Loss::Logistic).unwrap_err();
        assert!(e.to_string().starts_with("a.svm:1:"), "{e}");
        let e = parse_libsvm("1 2:2 1:1\n", "a.svm", None, Loss::Logistic).unwrap_err();
        assert!(e.to_string().contains("must increase"), "{e}");
        let e = parse_libsvm("1 11:2\n", "a.svm", Some(10), Loss::Logistic).unwrap_err();
        assert!(e.to_string().contains("exceeds problem.dim"), "{e}");
        let e = parse_libsvm("1 1:x\n", "a.svm", None, Loss::Logistic).unwrap_err();
        assert!(e.to_string().contains("not a number"), "{e}");
        let e = parse_libsvm("# only a comment\n", "a.svm", None, Loss::Logistic).unwrap_err();
        assert_eq!(
            e,
            DataError::Empty {
                file: "a.svm".into()
            }
        );
    }

    #[test]
    fn a_huge_index_is_an_error_not_a_huge_allocation() {
        // one typo'd index would have asked for 4e9 x 8 bytes per sample
        let e = parse_libsvm("1 1:1 4000000000:1\n", "a.svm", None, Loss::Logistic).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("a.svm:1: feature index 4000000000 exceeds"),
            "{e}"
        );
        // an index beyond usize: not a number we can use
        let e = parse_libsvm(
            "1 99999999999999999999999:1\n",
            "a.svm",
            None,
            Loss::Logistic,
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("a.svm:1: index"), "{e}");
        // each index fine, the dense matrix too large
        let text = "1 100000000:1\n-1 1:1\n0 2:1\n";
        let e = parse_libsvm(text, "a.svm", None, Loss::Logistic).unwrap_err();
        assert!(e.to_string().contains("too large"), "{e}");
        assert!(parse_libsvm("1 100000000:1\n", "a.svm", None, Loss::Logistic).is_ok());
    }

    #[test]
    fn x0_shape_is_checked() {
        assert_eq!(
            parse_x0_csv("1,2\n3,4\n", "x.csv", 2, 2).unwrap()[1],
            vec![3.0, 4.0]
        );
        let e = parse_x0_csv("1,2\n3\n", "x.csv", 2, 2).unwrap_err();
        assert_eq!(e.to_string(), "x.csv:2: 1 columns, problem.dim is 2");
        let e = parse_x0_csv("1,2\n", "x.csv", 2, 2).unwrap_err();
        assert!(e.to_string().contains("1 rows"), "{e}");
    }

    #[test]
    fn x_star_is_one_row_or_one_column_of_dim_numbers() {
        let want = vec![1.5, -2.0, 3e-3];
        for text in ["1.5,-2,3e-3\n", "# x*\n1.5, -2, 3e-3", "1.5\n-2\n\n3e-3\n"] {
            assert_eq!(
                parse_x_star_csv(text, "x.csv", 3).unwrap(),
                want,
                "{text:?}"
            );
        }
        let e = parse_x_star_csv("1,2\n", "x.csv", 3).unwrap_err();
        assert_eq!(
            e.to_string(),
            "x.csv:1: 2 numbers, problem.dim is 3 (x* is one row of d numbers)"
        );
        let e = parse_x_star_csv("1\n2\n3\n4\n", "x.csv", 3).unwrap_err();
        assert!(
            e.to_string().starts_with("x.csv: a column of 4 numbers"),
            "{e}"
        );
        let e = parse_x_star_csv("1,2,3\n4,5,6\n", "x.csv", 3).unwrap_err();
        assert_eq!(e.to_string(), "x.csv: 2 rows; x* is one row of 3 numbers");
        let e = parse_x_star_csv("1,nan,3\n", "x.csv", 3).unwrap_err();
        assert_eq!(e.to_string(), "x.csv:1: \"nan\" is not finite");
        let e = parse_x_star_csv("\n# nothing\n", "x.csv", 3).unwrap_err();
        assert_eq!(
            e.to_string(),
            "x.csv: no numbers; x* is one row of 3 numbers"
        );
    }
}
