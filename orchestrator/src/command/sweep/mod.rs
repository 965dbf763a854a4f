//! `cpsgd sweep`: one base config run over a grid of overrides.
//!
//! A sweep file names a base config and a grid of dotted config keys, each
//! over a list of values. Every point of the Cartesian product is built on
//! the base's TOML tree, parsed and validated before anything runs; then
//! each point runs as a normal run into `DIR/runs/<point id>/`, one after
//! another or `--jobs` at once. A point whose run folder already holds a
//! finished run of the same config is skipped, so a stopped sweep resumes.
//! The sweep writes `sweep.csv`, `frontier.svg` and `index.html`.

mod csv;
mod grid;
mod plan;
mod point_id;
#[cfg(test)]
mod tests;

use super::run::{Job, execute};
use crate::cli::{Engine as EngineKind, SweepArgs};
use crate::engine::{Engine, InProcess, Processes};
use crate::failure::{Classify, CmdResult, Failure};
use crate::report::sweep::{KeyView, PointState, PointView, SweepView};
use crate::stop::StopToken;
use crate::summary::Status;
use grid::value_text;
use plan::{Point, Sweep, one_line, prepare};
use point_id::slug;
use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// True when `dir` holds a finished run of `point` by `engine`: its
/// `config.toml` is the point's, and its `summary.json` is complete, every
/// experiment ok or diverged (a re-run would diverge again).
fn finished(dir: &Path, point: &Point, engine: EngineKind) -> bool {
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
                e.name == *name
                    && matches!(e.status, Status::Ok | Status::Growing | Status::Diverged)
            })
}

/// Runs one point into `dir`, a fresh folder.
fn run_point(
    sweep: &Sweep,
    point: &Point,
    dir: &Path,
    engine: &dyn Engine,
    bars: bool,
) -> Result<(), String> {
    if dir.exists() {
        std::fs::remove_dir_all(dir)
            .map_err(|e| format!("cannot remove the unfinished run {}: {e}", dir.display()))?;
    }
    execute(Job {
        plan: point.plan.clone(),
        source: format!("{}, grid point {}", sweep.source, point.id),
        written: Some(sweep.text.clone()),
        sweep_page: Some(crate::report::sweep::BACK_LINK.to_string()),
        out: crate::outdir::OutRequest::Given {
            path: dir.to_path_buf(),
            force: false,
        },
        engine,
        quiet: true,
        bars,
    })
    .map_err(|f| one_line(&format!("{:#}", f.error())))
}

/// True when `text` is a sweep file rather than a config: it has a `grid`
/// or a `base`, keys that no config has.
pub fn is_sweep_file(text: &str) -> bool {
    toml::from_str::<toml::Table>(text)
        .is_ok_and(|t| t.contains_key("grid") || t.contains_key("base"))
}

/// `cpsgd check` of a sweep file: every grid point built and validated,
/// as `cpsgd sweep` does before it runs anything, and nothing run.
pub fn check(path: &Path) -> CmdResult {
    let sweep = prepare(path)?;
    let experiments: usize = sweep.points.iter().map(|p| p.experiments.len()).sum();
    say!(
        "{}: ok — a sweep of {} on {} grid points, {experiments} experiment runs",
        sweep.source,
        sweep.base,
        sweep.points.len()
    );
    for k in &sweep.keys {
        let values: Vec<String> = k.values.iter().map(value_text).collect();
        say!("  {:<28} {}", k.text, values.join(", "));
    }
    if let Some(w) = sweep.points.iter().find_map(|p| p.plan.optimum_warning()) {
        eprintln!("warning: {w}");
    }
    Ok(())
}

/// `cpsgd sweep`.
pub fn sweep(args: SweepArgs) -> CmdResult {
    let sweep = prepare(&args.sweep)?;
    let engine: Box<dyn Engine> = match args.engine {
        EngineKind::Processes => Box::new(Processes::new(args.node_bin.as_deref())?),
        EngineKind::InProcess => Box::new(InProcess),
    };
    let out = args.out.clone().unwrap_or_else(|| default_out(&args.sweep));
    let runs = out.join("runs");
    let done: Vec<bool> = sweep
        .points
        .iter()
        .map(|p| finished(&runs.join(&p.id), p, engine.kind()))
        .collect();
    let todo: Vec<usize> = (0..sweep.points.len()).filter(|&i| !done[i]).collect();
    std::fs::create_dir_all(&runs).run_ctx(format!("cannot create {}", runs.display()))?;
    crate::output::write_atomic(&out.join("sweep.toml"), sweep.text.as_bytes())
        .map_err(Failure::Run)?;
    let jobs = usize::from(args.jobs).min(todo.len()).max(1);
    if !args.quiet {
        announce(&sweep, todo.len(), jobs, engine.kind());
    }
    if engine.kind() == EngineKind::Processes {
        Processes::clean_dead_runs(args.quiet);
    }
    let stop = StopToken::install();
    let points = Points {
        sweep: &sweep,
        runs: &runs,
        engine: engine.as_ref(),
        todo: &todo,
        jobs,
        quiet: args.quiet,
    };
    let results = points.run(stop);
    let views = point_views(&sweep, &runs, states(&done, &todo, results));
    let csv_path = out.join("sweep.csv");
    crate::output::write_atomic(&csv_path, csv::text(&sweep, &views).as_bytes())
        .map_err(Failure::Run)?;
    let view = sweep_view(&sweep, engine.kind(), views);
    let report = crate::report::sweep::write(&out, &view);
    if !args.quiet {
        say!(
            "wrote {} (and {}, {})",
            csv_path.display(),
            crate::report::sweep::FRONTIER,
            crate::report::INDEX
        );
        say!("report: {}", out.join(crate::report::INDEX).display());
    }
    let report_error = report
        .err()
        .map(|e| e.context(format!("cannot draw the sweep report in {}", out.display())));
    outcome(&view, report_error, stop, &out)
}

/// The sweep's folder when `--out` names none: `runs/sweep-<stem>`.
fn default_out(sweep_file: &Path) -> PathBuf {
    let stem = sweep_file
        .file_stem()
        .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
    // `sweep-compressors.toml` sweeps into runs/sweep-compressors
    let name = if stem.starts_with("sweep") {
        stem
    } else {
        format!("sweep-{stem}")
    };
    PathBuf::from("runs").join(name)
}

/// Says what the sweep is about to run of `todo` points.
fn announce(sweep: &Sweep, todo: usize, jobs: usize, engine: EngineKind) {
    let experiments: usize = sweep.points.iter().map(|p| p.experiments.len()).sum();
    say!(
        "sweep {}: {} grid points, {experiments} experiment runs, engine {engine}",
        sweep.source,
        sweep.points.len()
    );
    let skipped = sweep.points.len() - todo;
    if skipped > 0 {
        say!("skipped {skipped} finished runs");
    }
    if todo > 0 {
        say!("running {todo} grid points, {jobs} at a time");
    }
}

/// The points left to run, and how.
struct Points<'a> {
    sweep: &'a Sweep,
    runs: &'a Path,
    engine: &'a dyn Engine,
    /// Indexes into `sweep.points`, in order.
    todo: &'a [usize],
    /// How many run at once.
    jobs: usize,
    quiet: bool,
}

/// A point's run: `None` when it did not start.
type PointResult = Option<Result<(), String>>;

impl Points<'_> {
    /// Runs the points, `jobs` at once, until done or stopped; one result
    /// per point of `todo`.
    fn run(&self, stop: StopToken) -> Vec<PointResult> {
        let bar = self.bar();
        let next = AtomicUsize::new(0);
        let count = AtomicUsize::new(0);
        let results: Mutex<Vec<PointResult>> = Mutex::new(vec![None; self.todo.len()]);
        std::thread::scope(|s| {
            for _ in 0..self.jobs {
                s.spawn(|| {
                    while !stop.requested() {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(r) = self.run_one(k, &bar, &count) else {
                            break;
                        };
                        results.lock().expect("no worker panics holding it")[k] = Some(r);
                    }
                });
            }
        });
        bar.finish_and_clear();
        results.into_inner().expect("no worker panicked")
    }

    /// One run at a time draws its own bars; several at once share one
    /// bar of points.
    fn bar(&self) -> indicatif::ProgressBar {
        if self.jobs == 1 || self.quiet || !std::io::stderr().is_terminal() {
            return indicatif::ProgressBar::hidden();
        }
        let b = indicatif::ProgressBar::new(self.todo.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "sweep [{bar:30}] {pos}/{len} grid points  {elapsed_precise}  ETA {eta}",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        b
    }

    /// Runs the `k`th point to do and says how it went (`None`: there is
    /// none left); `count` counts the points done.
    fn run_one(
        &self,
        k: usize,
        bar: &indicatif::ProgressBar,
        count: &AtomicUsize,
    ) -> Option<Result<(), String>> {
        let point = &self.sweep.points[*self.todo.get(k)?];
        let started = Instant::now();
        let bars = self.jobs == 1 && !self.quiet;
        let r = run_point(
            self.sweep,
            point,
            &self.runs.join(&point.id),
            self.engine,
            bars,
        );
        let n = count.fetch_add(1, Ordering::Relaxed) + 1;
        if !self.quiet {
            let secs = started.elapsed().as_secs_f64();
            let total = self.todo.len();
            let line = match &r {
                Ok(()) => format!("[{n}/{total}] {}  ok  {secs:.2} s", point.id),
                Err(e) => format!("[{n}/{total}] {}  FAILED  {secs:.2} s: {e}", point.id),
            };
            bar.suspend(|| say!("{line}"));
        }
        bar.inc(1);
        Some(r)
    }
}

/// Every point's state: skipped as finished before, or as `results`
/// (one per point of `todo`) says.
fn states(done: &[bool], todo: &[usize], results: Vec<PointResult>) -> Vec<PointState> {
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
    state
}

/// What the report shows of each point: its state and its run's summary.
fn point_views(sweep: &Sweep, runs: &Path, state: Vec<PointState>) -> Vec<PointView> {
    sweep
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
        .collect()
}

fn sweep_view(sweep: &Sweep, engine: EngineKind, points: Vec<PointView>) -> SweepView {
    SweepView {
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
        points,
    }
}

/// The sweep's result: failed points fail it, naming the first five; a
/// report that could not be drawn fails it too.
fn outcome(
    view: &SweepView,
    report_error: Option<anyhow::Error>,
    stop: StopToken,
    out: &Path,
) -> CmdResult {
    let failed: Vec<String> = view.points.iter().filter_map(PointView::failure).collect();
    if failed.is_empty() {
        return report_error.map_or(Ok(()), |e| Err(Failure::Run(e)));
    }
    if let Some(e) = report_error {
        eprintln!("error: {e:#}");
    }
    let stopped = if stop.requested() {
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
        "{} of {} grid points failed or did not finish{stopped}: {}{more}; the first: {}; details in {}",
        ids.len(),
        view.points.len(),
        ids[..ids.len().min(5)].join(", "),
        failed[0],
        out.join(crate::report::INDEX).display()
    )))
}
