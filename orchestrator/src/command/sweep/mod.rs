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
use crate::cli::{Engine, SweepArgs, TransportKind};
use crate::failure::{Classify, CmdResult, Failure};
use crate::report::sweep::{KeyView, PointState, PointView, SweepView};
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
                e.name == *name
                    && matches!(e.status, Status::Ok | Status::Growing | Status::Diverged)
            })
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
        written: Some(sweep.text.clone()),
        sweep_page: Some(crate::report::sweep::BACK_LINK.to_string()),
        out: crate::outdir::OutRequest::Given {
            path: dir.to_path_buf(),
            force: false,
        },
        node_bin: node_bin.map(Path::to_path_buf),
        transport: TransportKind::Iceoryx2,
        hosts: None,
        external: None,
        insecure: false,
        quiet: true,
        bars,
        clean_dead_runs: false,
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
        say!(
            "sweep {}: {} grid points, {experiments} experiment runs, engine {engine}",
            sweep.source,
            sweep.points.len()
        );
        let skipped = sweep.points.len() - todo.len();
        if skipped > 0 {
            say!("skipped {skipped} finished runs");
        }
        if !todo.is_empty() {
            say!("running {} grid points, {jobs} at a time", todo.len());
        }
    }
    if args.engine == Engine::Processes {
        let removed = crate::command::clean::remove_dead_runs();
        if !args.quiet {
            crate::command::clean::report(&removed);
        }
    }
    let stop = crate::stop::StopToken::install();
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
                    if stop.requested() {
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
                        bar.suspend(|| say!("{line}"));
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
    crate::output::write_atomic(&csv_path, csv::text(&sweep, &views).as_bytes())
        .map_err(Failure::Run)?;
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
