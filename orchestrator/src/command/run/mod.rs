//! `cpsgd run`: plan, run every experiment (for each of its seeds) on an
//! engine, write the run folder.

mod args;
mod end;
mod table;

use super::{check_seed_plans, load_config, resolve};
use crate::claims;
use crate::cli::RunArgs;
use crate::engine::{Cut, Engine, SeedOutcome, SeedTask};
use crate::failure::{CmdResult, Failure};
use crate::outdir::{self, OutRequest};
use crate::output::{self, Layout};
use crate::progress::Bars;
use crate::seeds::SeedResult;
use crate::stop::StopToken;
use crate::summary::{
    AgentClock, Claim, DynamicsSummary, ExperimentSummary, GraphSummary, OptimumSummary, Remark,
    SeedRun, Status, Summary,
};
use end::RunEnd;
use shared::config::Plan;
use shared::engine::Instance;
use shared::problem::{Loss, OptimumError};
use std::path::{Path, PathBuf};
use std::time::Instant;

pub fn run(args: RunArgs) -> CmdResult {
    if let Some(what) =
        crate::features::run_over_zenoh(args.transport, args.external, args.insecure)
    {
        crate::features::need_zenoh(&what)?;
    }
    let mut loaded = load_config(args.config.as_deref())?;
    args::apply_overrides(&mut loaded, &args);
    let plan = resolve(&loaded)?;
    let engine = args::engine(&args, &plan)?;
    execute(Job {
        plan,
        source: loaded.source,
        written: Some(loaded.text),
        sweep_page: None,
        out: match args.out {
            Some(path) => OutRequest::Given {
                path,
                force: args.force,
            },
            None => OutRequest::Default(loaded.name),
        },
        engine: engine.as_ref(),
        quiet: args.quiet,
        bars: !args.quiet,
    })
}

/// One run, validated and ready: what [`execute`] needs. `cpsgd run`
/// builds one from its arguments; `cpsgd sweep` one per grid point.
pub struct Job<'a> {
    /// The resolved plan.
    pub plan: Plan,
    /// Where the config came from (`config_source` of the summary).
    pub source: String,
    /// The config file as the user wrote it, comments included (for a
    /// grid point, the sweep file): `config.written.toml`.
    pub written: Option<String>,
    /// For a grid point of a sweep, the link from its page to the
    /// sweep's (`sweep_page` of the summary).
    pub sweep_page: Option<String>,
    /// Output folder (default: a new `runs/<name>-<UTC time>`).
    pub out: OutRequest,
    /// What runs the agents.
    pub engine: &'a dyn Engine,
    /// Print no results table, notes or report path.
    pub quiet: bool,
    /// Draw the progress bars (when stderr is a terminal).
    pub bars: bool,
}

/// Runs every experiment of `job.plan` (for each of its seeds) and writes
/// the run folder: `config.toml`, the traces, `summary.json` and the report.
pub fn execute(job: Job<'_>) -> CmdResult {
    let started = Instant::now();
    job.engine.refuse(&job.plan)?;
    // every seed's plan is checked before anything runs
    check_seed_plans(&job.plan, &job.source)?;
    // the folder is claimed before anything runs: a bad one is bad usage
    let out = outdir::prepare(&job.out).map_err(Failure::Usage)?;
    // a stop request from here on is ours to handle, also during set-up
    let stop = StopToken::install();
    announce_search(&job.plan, job.quiet);
    let seeds: Vec<u64> = job.plan.seeds().collect();
    let inst = first_instance(job.plan, &out, stop)?;
    // before the run, so a long run does not hide that its x* is doubtful
    let optimum = say_remarks(&inst, job.quiet, (seeds.len() > 1).then_some(seeds[0]));
    let run = Run {
        inst,
        out,
        seeds,
        optimum,
        source: &job.source,
        sweep_page: job.sweep_page.as_deref(),
        engine: job.engine,
        quiet: job.quiet,
        bars: job.bars,
        stop,
        started,
    };
    run.write_configs(job.written.as_deref())?;
    match run.first_seed() {
        Ok(first) => {
            let ran = run.further_seeds(first)?;
            run.finish(ran)
        }
        Err(f) => run.not_started(f),
    }
}

/// Problems whose `x*` search takes seconds or more (`d` times the samples
/// beyond this) say so before it starts, so a wait is never silent.
const LONG_SEARCH_WORK: usize = 10_000_000;

/// Says what the optimum search is about to do, when it is doubtful or long.
fn announce_search(plan: &Plan, quiet: bool) {
    if let Some(w) = plan.optimum_warning() {
        eprintln!("warning: {w}");
    }
    let work = plan.problem.dim.saturating_mul(plan.total_samples());
    let searched = plan.problem.optimum.given.is_none()
        && plan.problem.loss != Loss::Quadratic
        && shared::problem::has_unique_minimiser(plan.problem.loss, plan.problem.lambda);
    if !quiet && searched && work >= LONG_SEARCH_WORK {
        eprintln!(
            "note: searching for x* (d = {}, {} samples); Ctrl-C stops it, problem.x_star_file skips it",
            plan.problem.dim,
            plan.total_samples()
        );
    }
}

/// The first seed's instance: its data and `x*`. Stopped or failed,
/// the run fails and leaves no empty folder.
fn first_instance(plan: Plan, out: &Path, stop: StopToken) -> CmdResult<Instance> {
    let interrupted = || stop.requested();
    match Instance::new_unless(plan, &interrupted) {
        Ok(i) if !stop.requested() => Ok(i),
        result => {
            // nothing of this run is in the folder yet: leave no empty one
            let _ = std::fs::remove_dir(out);
            Err(Failure::Run(match result {
                Err(OptimumError::Interrupted) | Ok(_) => {
                    anyhow::anyhow!("interrupted before any experiment started")
                }
                Err(e) => anyhow::Error::new(e).context("cannot compute the optimum x*"),
            }))
        }
    }
}

/// Prints what a reader of the residuals must know about `x*`.
fn say_remarks(inst: &Instance, quiet: bool, seed: Option<u64>) -> Option<OptimumSummary> {
    if !inst.optimum.exists() {
        return None;
    }
    let optimum = OptimumSummary::new(&inst.optimum);
    let which = seed.map_or(String::new(), |s| format!("seed {s}: "));
    for r in optimum.remarks(inst.optimum.f_star, inst.optimum.grad_norm) {
        match r {
            Remark::Warning(w) => eprintln!("warning: {which}{w}"),
            Remark::Note(n) if !quiet => eprintln!("note: {which}{n}"),
            Remark::Note(_) => {}
        }
    }
    Some(optimum)
}

/// A run under way: its first seed's instance, its folder, and how it
/// runs its seeds.
struct Run<'a> {
    inst: Instance,
    out: PathBuf,
    seeds: Vec<u64>,
    optimum: Option<OptimumSummary>,
    source: &'a str,
    sweep_page: Option<&'a str>,
    engine: &'a dyn Engine,
    quiet: bool,
    bars: bool,
    stop: StopToken,
    started: Instant,
}

/// The seeds run so far.
struct Ran {
    results: Vec<SeedResult>,
    /// What ended the run early.
    cut: Option<Cut>,
    /// The first seed's agents' clocks.
    clocks: Vec<AgentClock>,
}

impl Ran {
    /// True when the seeds run so far ended the run (what did is recorded).
    fn stopped(&self) -> bool {
        self.cut.is_some()
            || self
                .results
                .last()
                .is_some_and(|r| r.experiments.iter().any(|e| e.status == Status::Stopped))
    }
}

impl Run<'_> {
    /// `config.toml`, and the config as written beside it.
    fn write_configs(&self, written: Option<&str>) -> CmdResult {
        output::write_atomic(
            &self.out.join("config.toml"),
            self.inst.plan.config.to_toml().as_bytes(),
        )
        .map_err(Failure::Run)?;
        if let Some(text) = written {
            output::write_atomic(
                &self.out.join(crate::report::WRITTEN_CONFIG),
                text.as_bytes(),
            )
            .map_err(Failure::Run)?;
        }
        Ok(())
    }

    /// Runs every experiment of `inst` once on the engine, its files
    /// where `layout` says.
    fn run_seed(&self, inst: &Instance, layout: &Layout, first: bool) -> CmdResult<SeedOutcome> {
        let names: Vec<String> = inst
            .plan
            .experiments
            .iter()
            .map(|e| match layout.seed {
                Some(s) => format!("{} (seed {s})", e.name),
                None => e.name.clone(),
            })
            .collect();
        let bars = Bars::new(&names, inst.plan.rounds(), !self.bars);
        self.engine.run_seed(&SeedTask {
            inst,
            layout,
            bars: &bars,
            stop: self.stop,
            first,
            quiet: self.quiet,
        })
    }

    /// The first seed, its files where a single seed's go. An error: the
    /// engine could not start.
    fn first_seed(&self) -> CmdResult<Ran> {
        let o = self.run_seed(&self.inst, &Layout::single(&self.out), true)?;
        Ok(Ran {
            results: vec![seed_result(&self.inst, o.experiments)],
            cut: o.cut,
            clocks: o.clocks,
        })
    }

    /// Every further seed, in turn, until one ends the run.
    fn further_seeds(&self, mut ran: Ran) -> CmdResult<Ran> {
        let Some((_, further)) = self.seeds.split_first().filter(|(_, f)| !f.is_empty()) else {
            return Ok(ran);
        };
        let names: Vec<String> = self
            .inst
            .plan
            .experiments
            .iter()
            .map(|e| e.name.clone())
            .collect();
        crate::seeds::copy_first(&self.out, &names, self.seeds[0]).map_err(Failure::Run)?;
        for &s in further {
            if ran.stopped() {
                break;
            }
            if self.stop.requested() {
                ran.cut = Some(Cut::Interrupted(format!("interrupted before seed {s}")));
                break;
            }
            let inst = match self.seed_instance(s) {
                Ok(i) => i,
                Err(cut) => {
                    ran.cut = Some(cut);
                    break;
                }
            };
            say_remarks(&inst, self.quiet, Some(s));
            let layout = Layout {
                root: self.out.clone(),
                seed: Some(s),
            };
            let o = self.run_seed(&inst, &layout, false)?;
            ran.cut = o.cut.map(|c| c.of_seed(s));
            ran.results.push(seed_result(&inst, o.experiments));
        }
        Ok(ran)
    }

    /// Seed `s`'s instance. A seed whose `x*` cannot be found fails the
    /// run, keeping the seeds before it.
    fn seed_instance(&self, s: u64) -> Result<Instance, Cut> {
        let interrupted = || self.stop.requested();
        crate::seeds::plan(&self.inst.plan, s)
            .map_err(anyhow::Error::new)
            .and_then(|p| {
                Instance::new_unless(p, &interrupted)
                    .map_err(|e| anyhow::Error::new(e).context("cannot compute the optimum x*"))
            })
            .map_err(|e| {
                if self.stop.requested() {
                    Cut::Interrupted(format!("interrupted before seed {s}"))
                } else {
                    Cut::Failed {
                        reason: format!("seed {s} did not run"),
                        error: e.context(format!("seed {s}")),
                    }
                }
            })
    }

    /// The engine could not start: the folder says why it holds no
    /// experiment; the failure itself is what the run reports.
    fn not_started(&self, f: Failure) -> CmdResult {
        let end = RunEnd::NotStarted(f);
        let summary = self.summary(&end, Vec::new(), Vec::new());
        if let Err(e) = crate::summary::write(&self.out, &summary) {
            eprintln!("error: {e:#}");
        }
        end.exit(&self.out, None)
    }

    /// Folds the seeds into one summary, writes it and the report, and
    /// says how the run ended.
    fn finish(&self, ran: Ran) -> CmdResult {
        let Ran {
            mut results,
            cut,
            clocks,
        } = ran;
        let (experiments, claims, seed_runs) = if self.seeds.len() > 1 {
            crate::seeds::combine(&results)
        } else {
            let r = results.pop().expect("the first seed ran");
            (r.experiments, r.claims, Vec::new())
        };
        let end = RunEnd::of(cut, &experiments);
        let mut summary = self.summary(&end, experiments, claims);
        summary.seeds = seed_runs;
        summary.clock_offsets = clocks;
        warn_growing(&summary);
        crate::summary::write(&self.out, &summary).map_err(Failure::Run)?;
        if !self.quiet {
            table::print(&summary, &self.out);
        }
        end.exit(&self.out, self.render_report())
    }

    /// Draws the report. summary.json and the traces are written: a
    /// report that cannot be drawn is an error, but loses nothing (`cpsgd
    /// report DIR` draws it again).
    fn render_report(&self) -> Option<anyhow::Error> {
        match crate::report::render(&self.out) {
            Ok(_) => {
                if !self.quiet {
                    say!("report: {}", self.out.join(crate::report::INDEX).display());
                }
                None
            }
            Err(e) => Some(e.context(format!(
                "cannot draw the report of {} (summary.json and the traces are written)",
                self.out.display()
            ))),
        }
    }

    /// The run's summary: how it ended, its experiments and claims.
    fn summary(
        &self,
        end: &RunEnd,
        experiments: Vec<ExperimentSummary>,
        claims: Vec<Claim>,
    ) -> Summary {
        let (inst, plan) = (&self.inst, &self.inst.plan);
        let s = plan.graph.spectrum();
        Summary {
            cpsgd_version: env!("CARGO_PKG_VERSION").into(),
            status: end.status(),
            partial: end.partial(),
            reason: end.reason(),
            engine: self.engine.kind(),
            transport: self.engine.transport(),
            config_source: self.source.to_string(),
            agents: plan.agents(),
            dim: plan.problem.dim,
            rounds: plan.rounds(),
            seed: plan.config.seed,
            graph: GraphSummary {
                kind: plan.config.graph.kind,
                edges: plan.graph.edge_count(),
                max_degree: plan.graph.max_degree(),
                laplacian_lambda2: s.laplacian_lambda2,
                mixing_spectral_gap: s.mixing_spectral_gap,
            },
            x_star: inst.optimum.x_star.clone(),
            x_star_file: None,
            f_star: inst.optimum.f_star,
            optimum_grad_norm: inst.optimum.grad_norm,
            optimum: self.optimum.clone(),
            dynamics: plan.dynamics.as_ref().and_then(DynamicsSummary::of),
            network: plan.config.network.clone(),
            target_residual: inst.target_residual(),
            target_test_accuracy: plan.config.report.target.map(|g| g.test_accuracy),
            target_relative: plan.config.report.target_residual.relative(),
            initial_residual: inst.initial_residual(),
            wall_seconds: self.started.elapsed().as_secs_f64(),
            experiments,
            claims,
            seeds: Vec::new(),
            sweep_page: self.sweep_page.map(str::to_string),
            clock_offsets: Vec::new(),
        }
    }
}

/// One seed's result: its experiments, and the claims judged on them.
fn seed_result(inst: &Instance, experiments: Vec<ExperimentSummary>) -> SeedResult {
    SeedResult {
        run: seed_run(inst),
        claims: claims::assess(
            &experiments,
            inst.target_residual(),
            &inst.plan.config.claims,
        ),
        experiments,
    }
}

fn seed_run(inst: &Instance) -> SeedRun {
    SeedRun {
        seed: inst.plan.config.seed,
        f_star: inst.optimum.f_star,
        optimum_grad_norm: inst.optimum.grad_norm,
        initial_residual: inst.initial_residual(),
        target_residual: inst.target_residual(),
    }
}

/// Warns of every experiment whose residual grows.
fn warn_growing(summary: &Summary) {
    for e in summary
        .experiments
        .iter()
        .filter(|e| e.status == Status::Growing)
    {
        eprintln!(
            "warning: {}: {}",
            e.name,
            e.error.as_deref().unwrap_or("the residual grows")
        );
    }
}
