//! `cpsgd sweep`: one base config run over a grid of overrides.
//!
//! A sweep file names a base config and a grid of dotted config keys, each
//! over a list of values. Every point of the Cartesian product is built on
//! the base's TOML tree, parsed and validated before anything runs; then
//! each point runs as a normal run into `DIR/runs/<point id>/`, one after
//! another or `--jobs` at once. A point whose run folder already holds a
//! finished run of the same config is skipped, so a stopped sweep resumes.
//! The sweep writes `sweep.csv`, `frontier.svg` and `index.html`.

use super::run::{Job, execute};
use crate::cli::{Engine, SweepArgs, TransportKind};
use crate::failure::{Classify, CmdResult, Failure};
use crate::report::sweep::{KeyView, PointState, PointView, SweepView};
use crate::summary::Status;
use serde::Deserialize;
use shared::config::{Config, Plan};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use toml::Value;

/// Most grid points a sweep may have.
const MAX_POINTS: usize = 10_000;
/// Longest point id; longer ones are cut and end in a hash.
const MAX_ID: usize = 96;

/// The sweep file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    /// Base config, relative to the sweep file (default: the paper config).
    base: Option<String>,
    /// Options.
    #[serde(default)]
    sweep: SweepSection,
    /// Key → list of values.
    #[serde(default)]
    grid: BTreeMap<String, toml::Spanned<Value>>,
}

/// `[sweep]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepSection {
    /// Run only these experiments of the base config.
    experiments: Option<Vec<String>>,
}

/// One part of a grid key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    /// A table key.
    Key(String),
    /// A list element by position: `experiment.2`, `experiment[2]`.
    Index(usize),
    /// Every list element: `experiment.*`, `experiment[*]`.
    All,
    /// The list elements with this `name`: `experiment[CP-SGD-F-C1]`.
    Name(String),
}

impl Seg {
    fn short(&self) -> String {
        match self {
            Seg::Key(k) | Seg::Name(k) => k.clone(),
            Seg::Index(i) => i.to_string(),
            Seg::All => "all".into(),
        }
    }
}

fn ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '-'
}

fn index_or(s: &str, other: impl FnOnce(String) -> Seg) -> Result<Seg, String> {
    if !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()) {
        s.parse()
            .map(Seg::Index)
            .map_err(|_| format!("index {s} is too large"))
    } else {
        Ok(other(s.to_string()))
    }
}

/// Parses a dotted key: `graph.agents`, `experiment.2.eta`,
/// `experiment.*.compressor`, `experiment[CP-SGD-F-C1].eta`.
pub fn parse_key(key: &str) -> Result<Vec<Seg>, String> {
    let chars: Vec<char> = key.chars().collect();
    let mut segs = Vec::new();
    let mut i = 0;
    loop {
        if chars.get(i) == Some(&'*') {
            segs.push(Seg::All);
            i += 1;
        } else {
            let start = i;
            while chars.get(i).is_some_and(|c| ident_char(*c)) {
                i += 1;
            }
            if i == start {
                return Err(match chars.get(i) {
                    None if segs.is_empty() => "the key is empty".to_string(),
                    None => "the key ends with '.'".to_string(),
                    Some(c) => format!(
                        "expected a key name, '*' or an index at character {} ({c:?}); names are letters, digits, '_' and '-'",
                        i + 1
                    ),
                });
            }
            let word: String = chars[start..i].iter().collect();
            segs.push(index_or(&word, Seg::Key)?);
        }
        while chars.get(i) == Some(&'[') {
            let start = i + 1;
            let Some(len) = chars[start..].iter().position(|c| *c == ']') else {
                return Err(format!("'[' at character {} is never closed", start));
            };
            let inner: String = chars[start..start + len].iter().collect();
            if inner.is_empty() {
                return Err(format!(
                    "empty [] at character {start}: write [N], [*] or [name]"
                ));
            }
            segs.push(if inner == "*" {
                Seg::All
            } else {
                index_or(&inner, Seg::Name)?
            });
            i = start + len + 1;
        }
        match chars.get(i) {
            None => return Ok(segs),
            Some('.') => i += 1,
            Some(c) => {
                return Err(format!(
                    "unexpected {c:?} at character {}; parts are separated by '.'",
                    i + 1
                ));
            }
        }
    }
}

fn dotted(path: &[String]) -> String {
    if path.is_empty() {
        "the config".to_string()
    } else {
        path.join(".")
    }
}

fn kind_of(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "a list",
        Value::Table(_) => "a table",
    }
}

fn element_name(v: &Value) -> Option<&str> {
    v.get("name").and_then(Value::as_str)
}

/// Sets `value` at every place `segs` selects below `node` (`at` is the
/// path of `node`) and appends the paths it set to `set_paths`. A missing
/// table key is added. `keep`, when given, are the names of the elements
/// of this list that may be selected.
fn set(
    node: &mut Value,
    segs: &[Seg],
    value: &Value,
    at: &mut Vec<String>,
    keep: Option<&[String]>,
    set_paths: &mut Vec<Vec<String>>,
) -> Result<(), String> {
    let Some((first, rest)) = segs.split_first() else {
        return Ok(());
    };
    match node {
        Value::Table(t) => {
            let Seg::Key(k) = first else {
                let keys: Vec<&str> = t.keys().map(String::as_str).collect();
                return Err(format!(
                    "{} is a table, not a list; its keys are {}",
                    dotted(at),
                    if keys.is_empty() {
                        "none".to_string()
                    } else {
                        keys.join(", ")
                    }
                ));
            };
            at.push(k.clone());
            if rest.is_empty() {
                t.insert(k.clone(), value.clone());
                set_paths.push(at.clone());
            } else {
                if !t.contains_key(k) {
                    if !matches!(rest[0], Seg::Key(_)) {
                        return Err(format!("{}: the config has no such list", dotted(at)));
                    }
                    t.insert(k.clone(), Value::Table(toml::Table::new()));
                }
                let keep_below = if at.len() == 1 && k == "experiment" {
                    keep
                } else {
                    None
                };
                let child = t.get_mut(k).expect("present or just added");
                set(child, rest, value, at, keep_below, set_paths)?;
            }
            at.pop();
            Ok(())
        }
        Value::Array(a) => {
            let list = dotted(at);
            let kept = |v: &Value| {
                keep.is_none_or(|k| element_name(v).is_some_and(|n| k.iter().any(|x| x == n)))
            };
            let not_kept = |i: usize| {
                format!(
                    "{list}.{i} ({}) is not among the [sweep] experiments",
                    element_name(&a[i]).unwrap_or("unnamed")
                )
            };
            let picked: Vec<usize> = match first {
                Seg::Index(i) => {
                    if *i >= a.len() {
                        return Err(if a.is_empty() {
                            format!("{list}.{i}: {list} is an empty list")
                        } else {
                            format!(
                                "{list}.{i}: there is no {list} {i}; the config has {} (indexes 0 to {})",
                                a.len(),
                                a.len() - 1
                            )
                        });
                    }
                    if !kept(&a[*i]) {
                        return Err(not_kept(*i));
                    }
                    vec![*i]
                }
                Seg::All => {
                    let all: Vec<usize> = (0..a.len()).filter(|&i| kept(&a[i])).collect();
                    if all.is_empty() {
                        return Err(format!("{list}.*: {list} is an empty list"));
                    }
                    all
                }
                Seg::Name(n) => {
                    let found: Vec<usize> = (0..a.len())
                        .filter(|&i| element_name(&a[i]) == Some(n.as_str()))
                        .collect();
                    if found.is_empty() {
                        let names: Vec<&str> = a.iter().filter_map(element_name).collect();
                        return Err(format!(
                            "{list}[{n}]: no {list} is named {n:?}; the names are {}",
                            if names.is_empty() {
                                "none".to_string()
                            } else {
                                names.join(", ")
                            }
                        ));
                    }
                    if let Some(&i) = found.iter().find(|&&i| !kept(&a[i])) {
                        return Err(not_kept(i));
                    }
                    found
                }
                Seg::Key(k) => {
                    return Err(format!(
                        "{list} is a list, not a table: select its elements with {list}.N, {list}.* or {list}[name], not .{k}"
                    ));
                }
            };
            for i in picked {
                at.push(i.to_string());
                if rest.is_empty() {
                    a[i] = value.clone();
                    set_paths.push(at.clone());
                } else {
                    set(&mut a[i], rest, value, at, None, set_paths)?;
                }
                at.pop();
            }
            Ok(())
        }
        other => Err(format!(
            "{} is {}, not a table or a list",
            dotted(at),
            kind_of(other)
        )),
    }
}

/// Sets `value` at `segs` in the config tree `root` (the experiment list
/// restricted to the names in `keep`); returns every path it set.
pub fn apply(
    root: &mut Value,
    segs: &[Seg],
    value: &Value,
    keep: Option<&[String]>,
) -> Result<Vec<Vec<String>>, String> {
    let mut out = Vec::new();
    set(root, segs, value, &mut Vec::new(), keep, &mut out)?;
    Ok(out)
}

/// One key of the grid.
#[derive(Debug, Clone)]
struct GridKey {
    text: String,
    segs: Vec<Seg>,
    values: Vec<Value>,
    short: String,
}

impl GridKey {
    fn seed(&self) -> bool {
        self.segs == [Seg::Key("seed".into())]
    }
}

/// A value as text: a string as it is, anything else as TOML.
pub fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A value in a point id: tables as `kind` then `key value` pairs
/// (`top-k-k2`), lists joined by `+`.
pub fn slug(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Array(a) => a.iter().map(slug).collect::<Vec<_>>().join("+"),
        Value::Table(t) => {
            let mut parts = Vec::new();
            if let Some(k) = t.get("kind") {
                parts.push(slug(k));
            }
            for (k, x) in t.iter().filter(|(k, _)| *k != "kind") {
                parts.push(format!("{k}{}", slug(x)));
            }
            parts.join("-")
        }
        other => other.to_string(),
    }
}

fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// A point id: the zero-padded index, then `short=value` of every varying
/// key; only `A-Z a-z 0-9 . _ = + -`, and at most [`MAX_ID`] characters.
pub fn point_id(index: usize, width: usize, parts: &[(String, String)]) -> String {
    let mut id = format!("{index:0width$}");
    for (k, v) in parts {
        let _ = write!(id, "-{k}={v}");
    }
    let id: String = id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if id.len() <= MAX_ID {
        return id;
    }
    format!("{}-{:08x}", &id[..MAX_ID - 9], fnv1a(&id) as u32)
}

/// Short names: the fewest trailing parts of each key that no other key
/// ends with.
fn short_names(keys: &[Vec<Seg>]) -> Vec<String> {
    let texts: Vec<Vec<String>> = keys
        .iter()
        .map(|k| k.iter().map(Seg::short).collect())
        .collect();
    texts
        .iter()
        .enumerate()
        .map(|(i, t)| {
            (1..=t.len())
                .map(|n| t[t.len() - n..].join("."))
                .find(|s| {
                    texts.iter().enumerate().all(|(j, u)| {
                        j == i || {
                            let n = s.matches('.').count() + 1;
                            u.len() < n || u[u.len() - n..].join(".") != *s
                        }
                    })
                })
                .unwrap_or_else(|| t.join("."))
        })
        .collect()
}

/// Value index of every key at point `p`: the first key varies slowest.
fn choice(p: usize, lens: &[usize]) -> Vec<usize> {
    let mut rem = p;
    let mut c = vec![0; lens.len()];
    for i in (0..lens.len()).rev() {
        c[i] = rem % lens[i];
        rem /= lens[i];
    }
    c
}

/// A grid point, validated.
#[derive(Debug)]
struct Point {
    id: String,
    choice: Vec<usize>,
    /// Resolved once, when the sweep is prepared; this is what runs.
    plan: Plan,
    /// `config.toml` its run folder must hold.
    toml: String,
    experiments: Vec<(String, String, String)>,
}

/// Everything a sweep needs, validated.
#[derive(Debug)]
struct Sweep {
    source: String,
    text: String,
    base: String,
    keys: Vec<GridKey>,
    points: Vec<Point>,
}

/// The base config as a TOML tree, paths absolute, and what to call it.
fn load_base(sweep_dir: &Path, base: Option<&str>) -> CmdResult<(Value, String)> {
    let (config, name) = match base {
        None => {
            let cwd = std::env::current_dir().usage_ctx("cannot read the current folder")?;
            let mut c = Config::paper();
            c.absolutize_paths(&cwd);
            (c, "the embedded paper config".to_string())
        }
        Some(rel) => {
            let path = sweep_dir.join(rel);
            let name = path.display().to_string();
            let text = std::fs::read_to_string(&path)
                .usage_ctx(format!("cannot read the base config {name}"))?;
            let mut c = Config::parse(&text).usage_ctx(format!("base config {name}"))?;
            let dir = path.parent().unwrap_or(sweep_dir);
            c.absolutize_paths(dir);
            (c, name)
        }
    };
    let tree = Value::try_from(&config).usage_ctx("cannot convert the base config")?;
    Ok((tree, name))
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The plan of a built tree, paths made absolute against the sweep
/// file's folder, resolved once: it is what the point runs.
fn to_plan(tree: &Value, sweep_dir: &Path) -> Result<Plan, String> {
    let mut c = Config::from_value(tree.clone()).map_err(|e| one_line(&e.to_string()))?;
    c.absolutize_paths(sweep_dir);
    Plan::resolve(c).map_err(|e| one_line(&e.to_string()))
}

/// The base tree with the first `upto` keys set to their values at
/// `choice`. An error names the index of the key at fault.
fn build(
    base: &Value,
    keys: &[GridKey],
    choice: &[usize],
    keep: Option<&[String]>,
    upto: usize,
) -> Result<Value, (usize, String)> {
    let mut root = base.clone();
    let mut paths: Vec<(usize, Vec<String>)> = Vec::new();
    for (i, k) in keys.iter().enumerate().take(upto) {
        let set = apply(&mut root, &k.segs, &k.values[choice[i]], keep).map_err(|m| (i, m))?;
        for p in &set {
            let n = |q: &Vec<String>| p.len().min(q.len());
            if let Some((j, q)) = paths.iter().find(|(_, q)| p[..n(q)] == q[..n(q)]) {
                return Err((
                    i,
                    format!(
                        "sets {}, and so does key {:?} ({}): give each setting one key",
                        dotted(p),
                        keys[*j].text,
                        dotted(q)
                    ),
                ));
            }
        }
        paths.extend(set.into_iter().map(|p| (i, p)));
    }
    if let Some(keep) = keep
        && let Some(Value::Array(a)) = root.get_mut("experiment")
    {
        a.retain(|e| element_name(e).is_some_and(|n| keep.iter().any(|k| k == n)));
    }
    Ok(root)
}

/// The plan of one point, or the index of the key at fault (`None`: the
/// base config) and the error.
fn point_plan(
    base: &Value,
    keys: &[GridKey],
    choice: &[usize],
    keep: Option<&[String]>,
    sweep_dir: &Path,
) -> Result<Plan, (Option<usize>, String)> {
    let tree = build(base, keys, choice, keep, keys.len()).map_err(|(i, m)| (Some(i), m))?;
    to_plan(&tree, sweep_dir).map_err(|m| {
        // blame the key whose value first makes the config invalid
        let first_bad = (0..=keys.len()).find(|&j| {
            build(base, keys, choice, keep, j).map_or(true, |t| to_plan(&t, sweep_dir).is_err())
        });
        (first_bad.and_then(|j| j.checked_sub(1)), m)
    })
}

/// Reads and validates the sweep file and every grid point.
fn prepare(path: &Path) -> CmdResult<Sweep> {
    let source = path.display().to_string();
    let text =
        std::fs::read_to_string(path).usage_ctx(format!("cannot read sweep file {source}"))?;
    let file: SweepFile = toml::from_str(&text).map_err(|e| {
        Failure::Usage(anyhow::anyhow!(
            "sweep file {source}: {}",
            e.to_string().trim_end()
        ))
    })?;
    let dir = path
        .parent()
        .map(Path::to_path_buf)
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| PathBuf::from("."));
    let dir = std::path::absolute(&dir).usage_ctx("cannot resolve the sweep file's folder")?;
    let (base, base_name) = load_base(&dir, file.base.as_deref())?;
    let usage = |m: String| Failure::Usage(anyhow::anyhow!("sweep file {source}: {m}"));
    let keep = file.sweep.experiments.clone();
    if let Some(k) = &keep {
        let names: Vec<&str> = base
            .get("experiment")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(element_name).collect())
            .unwrap_or_default();
        if k.is_empty() {
            return Err(usage(
                "sweep.experiments is empty: name at least one experiment".into(),
            ));
        }
        if let Some(bad) = k.iter().find(|n| !names.contains(&n.as_str())) {
            return Err(usage(format!(
                "sweep.experiments: {base_name} has no experiment named {bad:?}; its experiments are {}",
                names.join(", ")
            )));
        }
    }
    let mut entries: Vec<(String, toml::Spanned<Value>)> = file.grid.into_iter().collect();
    entries.sort_by_key(|(_, v)| v.span().start);
    let mut keys = Vec::new();
    for (k, v) in entries {
        let segs = parse_key(&k).map_err(|m| usage(format!("grid key {k:?}: {m}")))?;
        let values = match v.into_inner() {
            Value::Array(a) if !a.is_empty() => a,
            Value::Array(_) => {
                return Err(usage(format!(
                    "grid key {k:?}: the list of values is empty"
                )));
            }
            other => {
                return Err(usage(format!(
                    "grid key {k:?}: give a list of values, e.g. [{}]",
                    other
                )));
            }
        };
        keys.push(GridKey {
            text: k,
            segs,
            values,
            short: String::new(),
        });
    }
    let shorts = short_names(&keys.iter().map(|k| k.segs.clone()).collect::<Vec<_>>());
    for (k, s) in keys.iter_mut().zip(shorts) {
        k.short = s;
    }
    let lens: Vec<usize> = keys.iter().map(|k| k.values.len()).collect();
    let total = lens
        .iter()
        .try_fold(1usize, |a, &b| a.checked_mul(b))
        .filter(|&n| n <= MAX_POINTS)
        .ok_or_else(|| {
            usage(format!(
                "the grid has more than {MAX_POINTS} points ({}); split the sweep",
                lens.iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(" x ")
            ))
        })?;
    let width = (total.saturating_sub(1)).to_string().len().max(4);
    let mut points = Vec::with_capacity(total);
    let mut first_error: Option<String> = None;
    let mut invalid = 0usize;
    for p in 0..total {
        let c = choice(p, &lens);
        let parts: Vec<(String, String)> = keys
            .iter()
            .zip(&c)
            .filter(|(k, _)| k.values.len() > 1)
            .map(|(k, &i)| (k.short.clone(), slug(&k.values[i])))
            .collect();
        let id = point_id(p, width, &parts);
        let outcome = if first_error.is_none() {
            point_plan(&base, &keys, &c, keep.as_deref(), &dir)
        } else {
            build(&base, &keys, &c, keep.as_deref(), keys.len())
                .map_err(|(i, m)| (Some(i), m))
                .and_then(|t| to_plan(&t, &dir).map_err(|m| (None, m)))
        };
        match outcome {
            Ok(plan) => {
                let experiments = plan
                    .experiments
                    .iter()
                    .map(|e| {
                        (
                            e.name.clone(),
                            e.kind.name().to_string(),
                            e.compressor.label(),
                        )
                    })
                    .collect();
                points.push(Point {
                    id,
                    choice: c,
                    toml: plan.config.to_toml(),
                    plan,
                    experiments,
                });
            }
            Err((key, m)) => {
                invalid += 1;
                if first_error.is_none() {
                    let values: Vec<String> = keys
                        .iter()
                        .zip(&c)
                        .filter(|(k, _)| k.values.len() > 1)
                        .map(|(k, &i)| format!("{} = {}", k.text, k.values[i]))
                        .collect();
                    let at = if values.is_empty() {
                        format!("grid point {id}")
                    } else {
                        format!("grid point {id} ({})", values.join(", "))
                    };
                    first_error = Some(match key {
                        Some(i) => format!(
                            "{at}: key {:?} = {}: {m}",
                            keys[i].text, keys[i].values[c[i]]
                        ),
                        None => format!("{at}: the base config {base_name}: {m}"),
                    });
                }
            }
        }
    }
    if let Some(e) = first_error {
        let more = if invalid > 1 {
            format!(" ({invalid} of {total} grid points are invalid)")
        } else {
            String::new()
        };
        return Err(usage(format!("{e}{more}; nothing was run")));
    }
    Ok(Sweep {
        source,
        text,
        base: base_name,
        keys,
        points,
    })
}

/// True when `dir` holds a finished run of `point` by `engine`: its
/// `config.toml` is the point's, and its `summary.json` is complete, every
/// experiment ok or diverged (a re-run would diverge again).
fn finished(dir: &Path, point: &Point, engine: Engine) -> bool {
    let same_config =
        std::fs::read_to_string(dir.join("config.toml")).is_ok_and(|t| t == point.toml);
    if !same_config {
        return false;
    }
    let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) else {
        return false;
    };
    let Ok(s) = crate::summary::parse(&text) else {
        return false;
    };
    !s.partial
        && s.engine == engine
        && s.experiments.len() == point.experiments.len()
        && s.experiments
            .iter()
            .zip(&point.experiments)
            .all(|(e, (name, _, _))| {
                e.name == *name && matches!(e.status, Status::Ok | Status::Diverged)
            })
}

/// The header of `sweep.csv`, after `point` and the grid keys.
pub const CSV_COLUMNS: [&str; 14] = [
    "experiment",
    "algorithm",
    "compressor",
    "status",
    "final_residual",
    "min_residual",
    "rounds_to_target",
    "bits_to_target",
    "wire_bytes_to_target",
    "bits",
    "wire_bytes",
    "round_time_p50_us",
    "round_time_p99_us",
    "rounds_per_second",
];

/// A CSV field, quoted when it must be.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) || s.starts_with(' ') || s.ends_with(' ') {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A float in the CSV: shortest round-trip text, in exponent form when
/// very small or large; empty for NaN.
pub fn csv_float(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `sweep.csv`: one row per point and experiment, in grid order.
fn csv(sweep: &Sweep, views: &[PointView]) -> String {
    let mut out = String::from("point");
    for k in &sweep.keys {
        out.push(',');
        out.push_str(&csv_field(&k.text));
    }
    for c in CSV_COLUMNS {
        out.push(',');
        out.push_str(c);
    }
    out.push('\n');
    let opt = |v: Option<u64>| v.map_or_else(String::new, |x| x.to_string());
    let optf = |v: Option<f64>| v.map_or_else(String::new, csv_float);
    for (p, v) in sweep.points.iter().zip(views) {
        for (name, algorithm, compressor) in &p.experiments {
            let mut row = vec![csv_field(&p.id)];
            row.extend(
                sweep
                    .keys
                    .iter()
                    .zip(&p.choice)
                    .map(|(k, &c)| csv_field(&value_text(&k.values[c]))),
            );
            match v.experiment(name) {
                Some(e) => {
                    let lat = e.latency.as_ref().map(|l| &l.round_time);
                    row.extend([
                        csv_field(&e.name),
                        csv_field(&e.algorithm),
                        csv_field(&e.compressor),
                        csv_field(e.status.name()),
                        csv_float(e.final_residual),
                        csv_float(e.min_residual),
                        opt(e.rounds_to_target),
                        opt(e.bits_to_target),
                        opt(e.wire_bytes_to_target),
                        e.bits.to_string(),
                        e.wire_bytes.to_string(),
                        optf(lat.map(|l| l.p50_us)),
                        optf(lat.map(|l| l.p99_us)),
                        optf(e.rounds_per_second),
                    ]);
                }
                None => {
                    let status = if v.state == PointState::NotRun {
                        "not-run"
                    } else {
                        "failed"
                    };
                    row.extend([
                        csv_field(name),
                        csv_field(algorithm),
                        csv_field(compressor),
                        status.to_string(),
                    ]);
                    row.extend(std::iter::repeat_n(String::new(), CSV_COLUMNS.len() - 4));
                }
            }
            out.push_str(&row.join(","));
            out.push('\n');
        }
    }
    out
}

/// Runs one point into `dir`, a fresh folder.
fn run_point(
    sweep: &Sweep,
    point: &Point,
    dir: &Path,
    node_bin: Option<&Path>,
    bars: bool,
) -> Result<(), String> {
    if dir.exists() {
        std::fs::remove_dir_all(dir)
            .map_err(|e| format!("cannot remove the unfinished run {}: {e}", dir.display()))?;
    }
    execute(Job {
        plan: point.plan.clone(),
        source: format!("{}, grid point {}", sweep.source, point.id),
        out: crate::outdir::OutRequest::Given {
            path: dir.to_path_buf(),
            force: false,
        },
        node_bin: node_bin.map(Path::to_path_buf),
        transport: TransportKind::Iceoryx2,
        hosts: None,
        quiet: true,
        bars,
        clean_dead_runs: false,
    })
    .map_err(|f| one_line(&format!("{:#}", f.error())))
}

/// `cpsgd sweep`.
pub fn sweep(args: SweepArgs) -> CmdResult {
    let sweep = prepare(&args.sweep)?;
    let node_bin = match args.engine {
        Engine::Processes => Some(
            crate::process::spawn::node_binary(args.node_bin.as_deref()).map_err(Failure::Usage)?,
        ),
        Engine::InProcess => None,
    };
    let engine = args.engine;
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = args
            .sweep
            .file_stem()
            .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
        // `sweep-compressors.toml` sweeps into runs/sweep-compressors
        let name = if stem.starts_with("sweep") {
            stem
        } else {
            format!("sweep-{stem}")
        };
        PathBuf::from("runs").join(name)
    });
    let runs = out.join("runs");
    let done: Vec<bool> = sweep
        .points
        .iter()
        .map(|p| finished(&runs.join(&p.id), p, engine))
        .collect();
    let todo: Vec<usize> = (0..sweep.points.len()).filter(|&i| !done[i]).collect();
    std::fs::create_dir_all(&runs).run_ctx(format!("cannot create {}", runs.display()))?;
    crate::output::write_atomic(&out.join("sweep.toml"), sweep.text.as_bytes())
        .map_err(Failure::Run)?;
    let jobs = usize::from(args.jobs).min(todo.len()).max(1);
    if !args.quiet {
        let experiments: usize = sweep.points.iter().map(|p| p.experiments.len()).sum();
        println!(
            "sweep {}: {} grid points, {experiments} experiment runs, engine {engine}",
            sweep.source,
            sweep.points.len()
        );
        let skipped = sweep.points.len() - todo.len();
        if skipped > 0 {
            println!("skipped {skipped} finished runs");
        }
        if !todo.is_empty() {
            println!("running {} grid points, {jobs} at a time", todo.len());
        }
    }
    if args.engine == Engine::Processes {
        let removed = crate::command::clean::remove_dead_runs();
        if !args.quiet {
            crate::command::clean::report(&removed);
        }
    }
    node::signals::install();
    // one run at a time draws its own bars; several at once share one bar
    let many = jobs > 1;
    let bar = if many && !args.quiet && std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(todo.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "sweep [{bar:30}] {pos}/{len} grid points  {elapsed_precise}  ETA {eta}",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let next = AtomicUsize::new(0);
    let finished_count = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<(), String>>>> = Mutex::new(vec![None; todo.len()]);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    if node::signals::requested() {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&pi) = todo.get(k) else {
                        break;
                    };
                    let point = &sweep.points[pi];
                    let started = Instant::now();
                    let r = run_point(
                        &sweep,
                        point,
                        &runs.join(&point.id),
                        node_bin.as_deref(),
                        !many && !args.quiet,
                    );
                    let n = finished_count.fetch_add(1, Ordering::Relaxed) + 1;
                    if !args.quiet {
                        let secs = started.elapsed().as_secs_f64();
                        let line = match &r {
                            Ok(()) => format!("[{n}/{}] {}  ok  {secs:.2} s", todo.len(), point.id),
                            Err(e) => format!(
                                "[{n}/{}] {}  FAILED  {secs:.2} s: {e}",
                                todo.len(),
                                point.id
                            ),
                        };
                        bar.suspend(|| println!("{line}"));
                    }
                    bar.inc(1);
                    results.lock().expect("no worker panics holding it")[k] = Some(r);
                }
            });
        }
    });
    bar.finish_and_clear();
    let results = results.into_inner().expect("no worker panicked");
    let mut state: Vec<PointState> = done
        .iter()
        .map(|&d| {
            if d {
                PointState::Skipped
            } else {
                PointState::NotRun
            }
        })
        .collect();
    for (k, r) in results.into_iter().enumerate() {
        state[todo[k]] = match r {
            None => PointState::NotRun,
            Some(Ok(())) => PointState::Ran,
            Some(Err(e)) => PointState::Failed(e),
        };
    }
    let views: Vec<PointView> = sweep
        .points
        .iter()
        .zip(state)
        .map(|(p, state)| {
            let dir = runs.join(&p.id);
            let summary = std::fs::read_to_string(dir.join("summary.json"))
                .ok()
                .and_then(|t| crate::summary::parse(&t).ok());
            PointView {
                id: p.id.clone(),
                choice: p.choice.clone(),
                experiments: p.experiments.iter().map(|e| e.0.clone()).collect(),
                state,
                summary,
                has_page: dir.join(crate::report::INDEX).is_file(),
            }
        })
        .collect();
    let csv_path = out.join("sweep.csv");
    crate::output::write_atomic(&csv_path, csv(&sweep, &views).as_bytes()).map_err(Failure::Run)?;
    let view = SweepView {
        source: sweep.source.clone(),
        base: sweep.base.clone(),
        engine: engine.name().to_string(),
        keys: sweep
            .keys
            .iter()
            .map(|k| KeyView {
                key: k.text.clone(),
                short: k.short.clone(),
                values: k.values.iter().map(value_text).collect(),
                slugs: k.values.iter().map(slug).collect(),
                seed: k.seed(),
            })
            .collect(),
        points: views,
    };
    let report = crate::report::sweep::write(&out, &view);
    let failed: Vec<String> = view.points.iter().filter_map(PointView::failure).collect();
    if !args.quiet {
        println!(
            "wrote {} (and {}, {})",
            csv_path.display(),
            crate::report::sweep::FRONTIER,
            crate::report::INDEX
        );
        println!("report: {}", out.join(crate::report::INDEX).display());
    }
    let report_error = report
        .err()
        .map(|e| e.context(format!("cannot draw the sweep report in {}", out.display())));
    if failed.is_empty() {
        return report_error.map_or(Ok(()), |e| Err(Failure::Run(e)));
    }
    if let Some(e) = report_error {
        eprintln!("error: {e:#}");
    }
    let stopped = if node::signals::requested() {
        "; the sweep was stopped: run the same command again to resume"
    } else {
        ""
    };
    let ids: Vec<&str> = view
        .points
        .iter()
        .filter(|p| p.failure().is_some())
        .map(|p| p.id.as_str())
        .collect();
    let more = if ids.len() > 5 {
        format!(" and {} more", ids.len() - 5)
    } else {
        String::new()
    };
    Err(Failure::Run(anyhow::anyhow!(
        "{} of {} grid points failed{stopped}: {}{more}; the first: {}; details in {}",
        ids.len(),
        view.points.len(),
        ids[..ids.len().min(5)].join(", "),
        failed[0],
        out.join(crate::report::INDEX).display()
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(s: &str) -> Vec<Seg> {
        parse_key(s).unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    fn k(s: &str) -> Seg {
        Seg::Key(s.into())
    }

    #[test]
    fn keys_parse_into_parts() {
        assert_eq!(key("seed"), [k("seed")]);
        assert_eq!(key("graph.agents"), [k("graph"), k("agents")]);
        assert_eq!(
            key("experiment.2.eta"),
            [k("experiment"), Seg::Index(2), k("eta")]
        );
        assert_eq!(
            key("experiment.*.compressor"),
            [k("experiment"), Seg::All, k("compressor")]
        );
        assert_eq!(
            key("experiment[CP-SGD-F-C1].eta"),
            [k("experiment"), Seg::Name("CP-SGD-F-C1".into()), k("eta")]
        );
        assert_eq!(
            key("experiment[a.b].eta"),
            [k("experiment"), Seg::Name("a.b".into()), k("eta")]
        );
        assert_eq!(
            key("experiment[3].eta"),
            [k("experiment"), Seg::Index(3), k("eta")]
        );
        assert_eq!(
            key("experiment[*].eta"),
            [k("experiment"), Seg::All, k("eta")]
        );
        assert_eq!(
            key("experiment.0.eta.scale"),
            [k("experiment"), Seg::Index(0), k("eta"), k("scale")]
        );
        assert_eq!(key("runtime.spin_us"), [k("runtime"), k("spin_us")]);
        for bad in [
            "", ".", "a.", ".a", "a..b", "a[", "a[]", "a b", "a.[0]", "a]b", "a=b",
        ] {
            assert!(parse_key(bad).is_err(), "{bad:?} should not parse");
        }
        assert!(
            parse_key("experiment.99999999999999999999999")
                .unwrap_err()
                .contains("too large")
        );
    }

    fn tree(text: &str) -> Value {
        Value::Table(toml::from_str(text).unwrap())
    }

    const BASE: &str = r#"
seed = 1
[graph]
kind = "ring"
agents = 4
[[experiment]]
name = "a"
eta = 0.1
[[experiment]]
name = "b"
eta = 0.2
[[experiment]]
name = "c.d"
eta = 0.3
"#;

    fn etas(t: &Value) -> Vec<f64> {
        t["experiment"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["eta"].as_float().unwrap())
            .collect()
    }

    #[test]
    fn overrides_land_where_the_key_points() {
        let v = Value::Float(9.0);
        let mut t = tree(BASE);
        let set = apply(&mut t, &key("experiment.1.eta"), &v, None).unwrap();
        assert_eq!(
            set,
            [vec!["experiment".to_string(), "1".into(), "eta".into()]]
        );
        assert_eq!(etas(&t), [0.1, 9.0, 0.3]);

        let mut t = tree(BASE);
        assert_eq!(
            apply(&mut t, &key("experiment.*.eta"), &v, None)
                .unwrap()
                .len(),
            3
        );
        assert_eq!(etas(&t), [9.0, 9.0, 9.0]);

        let mut t = tree(BASE);
        apply(&mut t, &key("experiment[c.d].eta"), &v, None).unwrap();
        assert_eq!(etas(&t), [0.1, 0.2, 9.0]);

        let mut t = tree(BASE);
        apply(&mut t, &key("graph.agents"), &Value::Integer(12), None).unwrap();
        apply(&mut t, &key("seed"), &Value::Integer(3), None).unwrap();
        assert_eq!(t["graph"]["agents"].as_integer(), Some(12));
        assert_eq!(t["seed"].as_integer(), Some(3));

        // a key the base lacks is added (the config parser judges it)
        let mut t = tree(BASE);
        apply(&mut t, &key("experiment.0.gamma"), &v, None).unwrap();
        apply(
            &mut t,
            &key("runtime.wait"),
            &Value::String("spin".into()),
            None,
        )
        .unwrap();
        assert_eq!(t["experiment"][0]["gamma"].as_float(), Some(9.0));
        assert_eq!(t["runtime"]["wait"].as_str(), Some("spin"));

        // a table value replaces the whole table
        let mut t =
            tree("[[experiment]]\nname = \"a\"\ncompressor = { kind = \"top-k\", k = 2 }\n");
        let bbit = tree("kind = \"b-bit\"\nbits = 4\n");
        apply(&mut t, &key("experiment.0.compressor"), &bbit, None).unwrap();
        assert_eq!(t["experiment"][0]["compressor"], bbit);
    }

    #[test]
    fn overrides_that_point_nowhere_say_why() {
        let v = Value::Float(1.0);
        let err = |k: &str| apply(&mut tree(BASE), &key(k), &v, None).unwrap_err();
        let e = err("experiment.3.eta");
        assert!(
            e.contains("no experiment 3") && e.contains("indexes 0 to 2"),
            "{e}"
        );
        let e = err("experiment[zz].eta");
        assert!(e.contains("\"zz\"") && e.contains("a, b, c.d"), "{e}");
        assert!(err("experiment.eta").contains("is a list"));
        assert!(err("graph.0").contains("is a table"));
        assert!(
            err("seed.x").contains("seed is an integer"),
            "{}",
            err("seed.x")
        );
        assert!(err("nothing.0.x").contains("no such list"));
    }

    #[test]
    fn the_keep_list_limits_what_keys_select() {
        let keep = vec!["a".to_string(), "c.d".to_string()];
        let v = Value::Float(9.0);
        let mut t = tree(BASE);
        apply(&mut t, &key("experiment.*.eta"), &v, Some(&keep)).unwrap();
        assert_eq!(etas(&t), [9.0, 0.2, 9.0]);
        let e = apply(&mut tree(BASE), &key("experiment.1.eta"), &v, Some(&keep)).unwrap_err();
        assert!(e.contains("not among the [sweep] experiments"), "{e}");
        let e = apply(&mut tree(BASE), &key("experiment[b].eta"), &v, Some(&keep)).unwrap_err();
        assert!(e.contains("(b)"), "{e}");
        // the keep-list only concerns the experiment list
        apply(&mut tree(BASE), &key("graph.agents"), &v, Some(&keep)).unwrap();
    }

    fn grid_key(text: &str, values: Vec<Value>) -> GridKey {
        GridKey {
            text: text.into(),
            segs: key(text),
            values,
            short: String::new(),
        }
    }

    #[test]
    fn keys_setting_the_same_place_are_refused() {
        let base = tree(BASE);
        let keys = [
            grid_key("experiment.*.eta", vec![Value::Float(1.0)]),
            grid_key("experiment[b].eta", vec![Value::Float(2.0)]),
        ];
        let (i, m) = build(&base, &keys, &[0, 0], None, 2).unwrap_err();
        assert_eq!(i, 1);
        assert!(
            m.contains("experiment.1.eta") && m.contains("experiment.*.eta"),
            "{m}"
        );
        let keys = [
            grid_key("experiment.0", vec![tree("name = \"a\"")]),
            grid_key("experiment.0.eta", vec![Value::Float(2.0)]),
        ];
        assert!(build(&base, &keys, &[0, 0], None, 2).is_err());
        let keys = [
            grid_key("experiment.0.eta", vec![Value::Float(1.0)]),
            grid_key("experiment.1.eta", vec![Value::Float(2.0)]),
        ];
        let t = build(&base, &keys, &[0, 0], Some(&["a".to_string()]), 2).unwrap_err();
        assert!(t.1.contains("not among"), "{t:?}");
        let t = build(&base, &keys[..1], &[0], Some(&["a".to_string()]), 1).unwrap();
        assert_eq!(etas(&t), [1.0], "the keep-list drops the other experiments");
    }

    #[test]
    fn the_first_key_varies_slowest() {
        let lens = [2, 3];
        let all: Vec<Vec<usize>> = (0..6).map(|p| choice(p, &lens)).collect();
        assert_eq!(all, [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]]);
        assert_eq!(choice(0, &[]), Vec::<usize>::new());
    }

    #[test]
    fn point_ids_are_short_safe_and_deterministic() {
        let comp = tree("kind = \"top-k\"\nk = 2\n");
        assert_eq!(slug(&comp), "top-k-k2");
        assert_eq!(
            slug(&tree("scale = 0.1\npower = -0.25\n")),
            "power-0.25-scale0.1"
        );
        assert_eq!(slug(&Value::Float(0.05)), "0.05");
        assert_eq!(slug(&Value::String("ring".into())), "ring");
        let parts = vec![
            ("compressor".to_string(), slug(&comp)),
            ("seed".to_string(), "2".to_string()),
        ];
        assert_eq!(point_id(7, 4, &parts), "0007-compressor=top-k-k2-seed=2");
        assert_eq!(point_id(3, 4, &[]), "0003");
        let odd = vec![("x".to_string(), "a/b c*".to_string())];
        assert_eq!(point_id(1, 4, &odd), "0001-x=a_b_c_");
        let long = vec![("file".to_string(), "y".repeat(300))];
        let id = point_id(12, 4, &long);
        assert_eq!(id.len(), MAX_ID);
        assert!(id.starts_with("0012-file=yyy"));
        assert_eq!(id, point_id(12, 4, &long));
        let other = vec![("file".to_string(), format!("{}z", "y".repeat(300)))];
        assert_ne!(
            id,
            point_id(12, 4, &other),
            "a cut id ends in a hash of the whole"
        );
    }

    #[test]
    fn short_names_are_the_shortest_unique_suffix() {
        let keys: Vec<Vec<Seg>> = [
            "experiment.0.eta",
            "experiment.1.eta",
            "graph.agents",
            "seed",
            "experiment.*.compressor",
        ]
        .iter()
        .map(|s| key(s))
        .collect();
        assert_eq!(
            short_names(&keys),
            ["0.eta", "1.eta", "agents", "seed", "compressor"]
        );
        let keys = vec![key("experiment[F-C1].eta")];
        assert_eq!(short_names(&keys), ["eta"]);
    }

    #[test]
    fn csv_fields_and_floats() {
        assert_eq!(csv_field("abc"), "abc");
        assert_eq!(
            csv_field("{ k = 1, kind = \"top-k\" }"),
            "\"{ k = 1, kind = \"\"top-k\"\" }\""
        );
        assert_eq!(csv_field(""), "");
        assert_eq!(csv_float(0.25), "0.25");
        assert_eq!(csv_float(1e-7), "1e-7");
        assert_eq!(csv_float(2.5e20), "2.5e20");
        assert_eq!(csv_float(f64::NAN), "");
        assert_eq!(csv_float(0.0), "0");
        assert_eq!("1e-7".parse::<f64>().unwrap(), 1e-7);
    }

    #[test]
    fn grid_points_validate_against_the_config_schema() {
        let base = Value::try_from(Config::paper()).unwrap();
        let dir = std::env::temp_dir();
        let ok = [grid_key(
            "experiment[CP-SGD-F-C1].eta",
            vec![Value::Float(0.02)],
        )];
        let c = point_plan(&base, &ok, &[0], None, &dir).unwrap().config;
        assert_eq!(
            c.experiments[2].eta,
            Some(shared::config::Param::Number(0.02))
        );
        let typo = [
            grid_key("seed", vec![Value::Integer(2)]),
            grid_key("experiment.0.etaa", vec![Value::Float(0.05)]),
        ];
        let (i, m) = point_plan(&base, &typo, &[0, 0], None, &dir).unwrap_err();
        assert_eq!(i, Some(1));
        assert!(m.contains("etaa"), "{m}");
        let zero = [grid_key(
            "experiment.1.compressor",
            vec![tree("kind = \"top-k\"\nk = 0\n")],
        )];
        let (i, m) = point_plan(&base, &zero, &[0], None, &dir).unwrap_err();
        assert_eq!(i, Some(0));
        assert!(m.contains("k: must be in 1..=10"), "{m}");
        let keep = ["CP-SGD-F-C1".to_string()];
        let c = point_plan(&base, &ok, &[0], Some(&keep), &dir)
            .unwrap()
            .config;
        assert_eq!(c.experiments.len(), 1);
    }
}
