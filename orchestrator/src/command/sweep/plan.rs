//! A sweep file read and every grid point built, parsed and resolved once,
//! before anything runs.

use super::grid::{GridKey, apply, dotted, element_name, parse_key};
use super::point_id::{choice, point_id, short_names, slug};
use crate::failure::{Classify, CmdResult, Failure};
use serde::Deserialize;
use shared::config::{Config, Plan};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml::Value;

/// Most grid points a sweep may have.
pub(super) const MAX_POINTS: usize = 10_000;

/// The sweep file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SweepFile {
    /// Base config, relative to the sweep file (default: the paper config).
    pub(super) base: Option<String>,
    /// Options.
    #[serde(default)]
    pub(super) sweep: SweepSection,
    /// Key → list of values.
    #[serde(default)]
    pub(super) grid: BTreeMap<String, toml::Spanned<Value>>,
}

/// `[sweep]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SweepSection {
    /// Run only these experiments of the base config.
    pub(super) experiments: Option<Vec<String>>,
}

/// A grid point, validated.
#[derive(Debug)]
pub(super) struct Point {
    pub(super) id: String,
    pub(super) choice: Vec<usize>,
    /// Resolved once, when the sweep is prepared; this is what runs.
    pub(super) plan: Plan,
    /// `config.toml` its run folder must hold.
    pub(super) toml: String,
    pub(super) experiments: Vec<(String, String, String)>,
}

/// Everything a sweep needs, validated.
#[derive(Debug)]
pub(super) struct Sweep {
    pub(super) source: String,
    pub(super) text: String,
    pub(super) base: String,
    pub(super) keys: Vec<GridKey>,
    pub(super) points: Vec<Point>,
}

/// The base config as a TOML tree, paths absolute, and what to call it.
pub(super) fn load_base(sweep_dir: &Path, base: Option<&str>) -> CmdResult<(Value, String)> {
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

pub(super) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The plan of a built tree, paths made absolute against the sweep
/// file's folder, resolved once: it is what the point runs.
pub(super) fn to_plan(tree: &Value, sweep_dir: &Path) -> Result<Plan, String> {
    let mut c = Config::from_value(tree.clone()).map_err(|e| one_line(&e.to_string()))?;
    c.absolutize_paths(sweep_dir);
    Plan::resolve(c).map_err(|e| one_line(&e.to_string()))
}

/// The base tree with the first `upto` keys set to their values at
/// `choice`. An error names the index of the key at fault.
pub(super) fn build(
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
        keep_claims(&mut root)?;
    }
    Ok(root)
}

/// The claims of a config whose experiments were cut down: those about
/// the experiments left ([`shared::config::retain_claims`]).
fn keep_claims(root: &mut Value) -> Result<(), (usize, String)> {
    let Some(claims) = root.get("claim").cloned() else {
        return Ok(());
    };
    let names: Vec<String> = match root.get("experiment") {
        Some(Value::Array(a)) => a
            .iter()
            .filter_map(element_name)
            .map(String::from)
            .collect(),
        _ => Vec::new(),
    };
    // a claim table that does not parse is left for the config's own
    // check to report
    let Ok(mut parsed) = claims.try_into::<Vec<shared::config::ClaimConfig>>() else {
        return Ok(());
    };
    let kept: Vec<&str> = names.iter().map(String::as_str).collect();
    shared::config::retain_claims(&mut parsed, &kept);
    let value = Value::try_from(parsed).map_err(|e| (0, format!("claim: {e}")))?;
    if let Some(t) = root.as_table_mut() {
        t.insert("claim".into(), value);
    }
    Ok(())
}

/// The plan of one point, or the index of the key at fault (`None`: the
/// base config) and the error.
pub(super) fn point_plan(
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
pub(super) fn prepare(path: &Path) -> CmdResult<Sweep> {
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
        check_kept(k, &base, &base_name).map_err(usage)?;
    }
    let keys = grid_keys(file.grid).map_err(usage)?;
    let grid = Grid {
        base: &base,
        base_name: &base_name,
        keys: &keys,
        keep: keep.as_deref(),
        dir: &dir,
    };
    let points = grid.points().map_err(usage)?;
    refuse_seeded(&points).map_err(usage)?;
    Ok(Sweep {
        source,
        text,
        base: base_name,
        keys,
        points,
    })
}

/// `[sweep] experiments`: at least one, each an experiment of the base.
fn check_kept(keep: &[String], base: &Value, base_name: &str) -> Result<(), String> {
    let names: Vec<&str> = base
        .get("experiment")
        .and_then(Value::as_array)
        .map(|a| a.iter().filter_map(element_name).collect())
        .unwrap_or_default();
    if keep.is_empty() {
        return Err("sweep.experiments is empty: name at least one experiment".into());
    }
    if let Some(bad) = keep.iter().find(|n| !names.contains(&n.as_str())) {
        return Err(format!(
            "sweep.experiments: {base_name} has no experiment named {bad:?}; its experiments are {}",
            names.join(", ")
        ));
    }
    Ok(())
}

/// The grid's keys in the order the file gives them, each with its list
/// of values and its short name.
fn grid_keys(grid: BTreeMap<String, toml::Spanned<Value>>) -> Result<Vec<GridKey>, String> {
    let mut entries: Vec<(String, toml::Spanned<Value>)> = grid.into_iter().collect();
    entries.sort_by_key(|(_, v)| v.span().start);
    let mut keys = Vec::new();
    for (k, v) in entries {
        let segs = parse_key(&k).map_err(|m| format!("grid key {k:?}: {m}"))?;
        let values = match v.into_inner() {
            Value::Array(a) if !a.is_empty() => a,
            Value::Array(_) => return Err(format!("grid key {k:?}: the list of values is empty")),
            other => {
                return Err(format!(
                    "grid key {k:?}: give a list of values, e.g. [{}]",
                    other
                ));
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
    Ok(keys)
}

/// A point's own seeds would hide in its summary: the sweep's table and
/// frontier read one figure per point and experiment, and group over a
/// `seed` grid key instead.
fn refuse_seeded(points: &[Point]) -> Result<(), String> {
    let Some(p) = points
        .iter()
        .find(|p| p.plan.config.report.seeds.is_some_and(|n| n > 1))
    else {
        return Ok(());
    };
    Err(format!(
        "grid point {}: report.seeds = {}: a sweep does not repeat its points over seeds; \
         give it a grid key `seed = [1, 2, 3]` instead (the frontier groups the seeds); nothing was run",
        p.id,
        p.plan.config.report.seeds.unwrap_or(1)
    ))
}

/// The grid over the base config: what every point is built from.
struct Grid<'a> {
    base: &'a Value,
    base_name: &'a str,
    keys: &'a [GridKey],
    keep: Option<&'a [String]>,
    /// The sweep file's folder.
    dir: &'a Path,
}

impl Grid<'_> {
    /// Every point, built and resolved; an error names the first invalid
    /// one and counts them all.
    fn points(&self) -> Result<Vec<Point>, String> {
        let lens: Vec<usize> = self.keys.iter().map(|k| k.values.len()).collect();
        let total = point_count(&lens)?;
        let width = (total.saturating_sub(1)).to_string().len().max(4);
        let mut points = Vec::with_capacity(total);
        let mut first_error: Option<String> = None;
        let mut invalid = 0usize;
        for p in 0..total {
            let c = choice(p, &lens);
            let id = point_id(
                p,
                width,
                &self.varied(&c, |k, v| (k.short.clone(), slug(v))),
            );
            match self.plan(&c, first_error.is_none()) {
                Ok(plan) => points.push(point(id, c, plan)),
                Err((key, m)) => {
                    invalid += 1;
                    first_error.get_or_insert_with(|| self.error_at(&id, &c, key, &m));
                }
            }
        }
        let Some(e) = first_error else {
            return Ok(points);
        };
        let more = if invalid > 1 {
            format!(" ({invalid} of {total} grid points are invalid)")
        } else {
            String::new()
        };
        Err(format!("{e}{more}; nothing was run"))
    }

    /// What of each key that takes several values the point at `c` has.
    fn varied<T>(&self, c: &[usize], f: impl Fn(&GridKey, &Value) -> T) -> Vec<T> {
        self.keys
            .iter()
            .zip(c)
            .filter(|(k, _)| k.values.len() > 1)
            .map(|(k, &i)| f(k, &k.values[i]))
            .collect()
    }

    /// The plan of the point at `c`; with `blame`, an error names the key
    /// at fault (the search for it is only worth it for the first).
    fn plan(&self, c: &[usize], blame: bool) -> Result<Plan, (Option<usize>, String)> {
        let (base, keys, keep, dir) = (self.base, self.keys, self.keep, self.dir);
        if blame {
            return point_plan(base, keys, c, keep, dir);
        }
        build(base, keys, c, keep, keys.len())
            .map_err(|(i, m)| (Some(i), m))
            .and_then(|t| to_plan(&t, dir).map_err(|m| (None, m)))
    }

    /// The error of the point `id` at `c`, naming its values and the key
    /// at fault (`None`: the base config).
    fn error_at(&self, id: &str, c: &[usize], key: Option<usize>, m: &str) -> String {
        let values = self.varied(c, |k, v| format!("{} = {v}", k.text));
        let at = if values.is_empty() {
            format!("grid point {id}")
        } else {
            format!("grid point {id} ({})", values.join(", "))
        };
        match key {
            Some(i) => format!(
                "{at}: key {:?} = {}: {m}",
                self.keys[i].text, self.keys[i].values[c[i]]
            ),
            None => format!("{at}: the base config {}: {m}", self.base_name),
        }
    }
}

/// How many points a grid of these lists has, at most [`MAX_POINTS`].
fn point_count(lens: &[usize]) -> Result<usize, String> {
    lens.iter()
        .try_fold(1usize, |a, &b| a.checked_mul(b))
        .filter(|&n| n <= MAX_POINTS)
        .ok_or_else(|| {
            format!(
                "the grid has more than {MAX_POINTS} points ({}); split the sweep",
                lens.iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(" x ")
            )
        })
}

/// A valid point.
fn point(id: String, choice: Vec<usize>, plan: Plan) -> Point {
    let experiments = plan
        .experiments
        .iter()
        .map(|e| {
            (
                e.name.clone(),
                e.kind().name().to_string(),
                e.compressor.label(),
            )
        })
        .collect();
    Point {
        id,
        choice,
        toml: plan.config.to_toml(),
        plan,
        experiments,
    }
}
