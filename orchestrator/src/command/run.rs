//! `cpsgd run`: plan, run every experiment, write the run folder.

use super::{Loaded, load_config, resolve};
use crate::claims;
use crate::cli::{Engine, RunArgs, TransportKind};
use crate::failure::{CmdResult, Failure};
use crate::outdir::{self, OutRequest};
use crate::output::{self, TraceWriter};
use crate::progress::Bars;
use crate::summary::{
    Claim, ExperimentSummary, GraphSummary, OptimumSummary, Remark, Status, Summary, Verdict,
    experiment_summary,
};
use shared::config::Plan;
use shared::engine::{EngineError, Instance, run_experiment};
use shared::metrics::Progress;
use shared::problem::{Loss, OptimumError};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub fn run(args: RunArgs) -> CmdResult {
    let mut loaded = load_config(args.config.as_deref())?;
    apply_overrides(&mut loaded, &args);
    let plan = resolve(&loaded)?;
    let hosts = match &args.hosts {
        Some(path) => Some(load_hosts(path, plan.agents(), args.transport)?),
        None => None,
    };
    let node_bin = match args.engine {
        Engine::Processes => Some(
            crate::process::spawn::node_binary(args.node_bin.as_deref()).map_err(Failure::Usage)?,
        ),
        Engine::InProcess => None,
    };
    execute(Job {
        plan,
        source: loaded.source,
        out: match args.out {
            Some(path) => OutRequest::Given {
                path,
                force: args.force,
            },
            None => OutRequest::Default(loaded.name),
        },
        node_bin,
        transport: args.transport,
        hosts,
        quiet: args.quiet,
        bars: !args.quiet,
        clean_dead_runs: true,
    })
}

/// One run, validated and ready: what [`execute`] needs. `cpsgd run`
/// builds one from its arguments; `cpsgd sweep` one per grid point.
#[derive(Debug)]
pub struct Job {
    /// The resolved plan.
    pub plan: Plan,
    /// Where the config came from (`config_source` of the summary).
    pub source: String,
    /// Output folder (default: a new `runs/<name>-<UTC time>`).
    pub out: OutRequest,
    /// The agent binary: the process engine; `None`: in-process.
    pub node_bin: Option<PathBuf>,
    /// Transport of the process engine.
    pub transport: TransportKind,
    /// The hosts agents run on (none: all on this host).
    pub hosts: Option<shared::hosts::Hosts>,
    /// Print no results table, notes or report path.
    pub quiet: bool,
    /// Draw the progress bars (when stderr is a terminal).
    pub bars: bool,
    /// Remove the leftovers of dead cpsgd runs before spawning agents.
    pub clean_dead_runs: bool,
}

/// The engines do not run a changing network yet (the config and the
/// per-round derivation in `shared::dynamics` are done): such a config is
/// refused, naming its key, rather than run on the static graph under its
/// name.
fn refuse_unrun_dynamics(plan: &Plan) -> CmdResult {
    let c = &plan.config;
    let dynamics = c.dynamics.as_ref();
    let key = if c.graph.time_varying.is_some() {
        Some("graph.time_varying".to_string())
    } else if dynamics.is_some_and(|d| !d.straggler.is_empty()) {
        Some("dynamics.straggler".to_string())
    } else if dynamics.is_some_and(|d| !d.link_down.is_empty()) {
        Some("dynamics.link_down".to_string())
    } else {
        c.experiments
            .iter()
            .position(|e| e.trigger.is_some())
            .map(|i| format!("experiment[{i}].trigger"))
    };
    match key {
        Some(key) => Err(Failure::Usage(anyhow::anyhow!(
            "{key}: valid, but the engines do not run a changing network yet; `cpsgd check` accepts it"
        ))),
        None => Ok(()),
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
    let searched = plan.problem.optimum.given.is_none() && plan.problem.loss != Loss::Quadratic;
    if !quiet && searched && work >= LONG_SEARCH_WORK {
        eprintln!(
            "note: searching for x* (d = {}, {} samples); Ctrl-C stops it, problem.x_star_file skips it",
            plan.problem.dim,
            plan.total_samples()
        );
    }
}

/// Runs every experiment of `job.plan` and writes the run folder:
/// `config.toml`, the traces, `summary.json` and the report.
pub fn execute(job: Job) -> CmdResult {
    let started = Instant::now();
    refuse_unrun_dynamics(&job.plan)?;
    // the folder is claimed before anything runs: a bad one is bad usage
    let out = outdir::prepare(&job.out).map_err(Failure::Usage)?;
    // a stop request from here on is ours to handle, also during set-up
    node::signals::install();
    announce_search(&job.plan, job.quiet);
    let inst = match Instance::new_unless(job.plan, &node::signals::requested) {
        Ok(i) if !node::signals::requested() => i,
        result => {
            // nothing of this run is in the folder yet: leave no empty one
            let _ = std::fs::remove_dir(&out);
            return Err(Failure::Run(match result {
                Err(OptimumError::Interrupted) | Ok(_) => {
                    anyhow::anyhow!("interrupted before any experiment started")
                }
                Err(e) => anyhow::Error::new(e).context("cannot compute the optimum x*"),
            }));
        }
    };
    // before the run, so a long run does not hide that its x* is doubtful
    let optimum = OptimumSummary::new(&inst.optimum);
    for r in optimum.remarks(inst.optimum.f_star, inst.optimum.grad_norm) {
        match r {
            Remark::Warning(w) => eprintln!("warning: {w}"),
            Remark::Note(n) if !job.quiet => eprintln!("note: {n}"),
            Remark::Note(_) => {}
        }
    }
    output::write_atomic(
        &out.join("config.toml"),
        inst.plan.config.to_toml().as_bytes(),
    )
    .map_err(Failure::Run)?;
    let names: Vec<String> = inst
        .plan
        .experiments
        .iter()
        .map(|e| e.name.clone())
        .collect();
    let bars = Bars::new(&names, inst.plan.rounds(), !job.bars);
    let (experiments, engine, transport, partial, failure) = match &job.node_bin {
        None => (
            run_in_process(&inst, &out, &bars),
            Engine::InProcess,
            None,
            None,
            None,
        ),
        Some(bin) => {
            if job.clean_dead_runs {
                let removed = crate::command::clean::remove_dead_runs();
                if !job.quiet {
                    crate::command::clean::report(&removed);
                }
            }
            let opts = crate::process::spawn::Options {
                transport: job.transport,
                bench_payload: None,
                announce: !job.quiet,
                hosts: job.hosts.clone(),
            };
            let o = crate::process::run(&inst, &out, bin, &opts, &bars).map_err(Failure::Run)?;
            if !o.leftovers.is_empty() && !job.quiet {
                eprintln!(
                    "note: removed {} shared-memory files the agents left behind",
                    o.leftovers.len()
                );
            }
            (
                o.experiments,
                Engine::Processes,
                Some(job.transport),
                o.partial,
                o.failure,
            )
        }
    };
    let target = inst.target_residual();
    let claims = claims::assess(&experiments, target);
    let mut summary = build_summary(
        &inst,
        &job.source,
        engine,
        transport,
        experiments,
        claims,
        started,
    );
    if partial.is_some() {
        summary.partial = true;
        summary.reason = partial;
    } else if let Some(e) = summary
        .experiments
        .iter()
        .find(|e| e.status == Status::Stopped)
    {
        summary.partial = true;
        summary.reason = e.error.clone();
    }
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
    let json = serde_json::to_string_pretty(&summary).expect("a summary serializes");
    output::write_atomic(&out.join("summary.json"), json.as_bytes()).map_err(Failure::Run)?;
    if !job.quiet {
        print_summary(&summary, &out);
    }
    // summary.json and the traces are written: a report that cannot be drawn
    // is an error, but loses nothing (`cpsgd report DIR` draws it again)
    let report_error = match crate::report::render(&out) {
        Ok(_) => {
            if !job.quiet {
                say!("report: {}", out.join(crate::report::INDEX).display());
            }
            None
        }
        Err(e) => Some(e.context(format!(
            "cannot draw the report of {} (summary.json and the traces are written)",
            out.display()
        ))),
    };
    if let Some(f) = failure {
        if let Some(e) = report_error {
            eprintln!("error: {e:#}");
        }
        return Err(Failure::Run(f));
    }
    if summary.partial {
        if let Some(e) = report_error {
            eprintln!("error: {e:#}");
        }
        return Err(Failure::Run(anyhow::anyhow!(
            "{}; the rounds completed so far are in {} (summary.json is marked partial)",
            summary.reason.as_deref().unwrap_or("the run stopped early"),
            out.display()
        )));
    }
    let failed: Vec<String> = summary
        .experiments
        .iter()
        .filter(|e| !e.status.finished())
        .map(|e| {
            let why = e.error.clone().unwrap_or_else(|| e.status.to_string());
            format!("{}: {why}", e.name)
        })
        .collect();
    if failed.is_empty() {
        report_error.map_or(Ok(()), |e| Err(Failure::Run(e)))
    } else {
        if let Some(e) = report_error {
            eprintln!("error: {e:#}");
        }
        Err(Failure::Run(anyhow::anyhow!(
            "{} of {} experiments failed: {}",
            failed.len(),
            summary.experiments.len(),
            failed.join("; ")
        )))
    }
}

/// Reads and checks a hosts file for a run of `agents` agents; a bad one
/// is bad usage, named by file and key.
fn load_hosts(
    path: &Path,
    agents: usize,
    transport: TransportKind,
) -> CmdResult<shared::hosts::Hosts> {
    use shared::hosts::Hosts;
    let text = std::fs::read_to_string(path).map_err(|e| {
        Failure::Usage(anyhow::anyhow!(
            "hosts {}: cannot read it: {e}",
            path.display()
        ))
    })?;
    let hosts = Hosts::parse(&text)
        .and_then(|f| Hosts::resolve(&f, agents))
        .map_err(|e| Failure::Usage(anyhow::anyhow!("hosts {}: {e}", path.display())))?;
    let one_host = hosts.hosts.len() == 1 && hosts.hosts[0].is_local();
    if !one_host && matches!(transport, TransportKind::Iceoryx2 | TransportKind::Uds) {
        return Err(Failure::Usage(anyhow::anyhow!(
            "hosts {}: --transport {} cannot reach other hosts; use --transport zenoh or auto",
            path.display(),
            transport.name()
        )));
    }
    Ok(hosts)
}

fn apply_overrides(loaded: &mut Loaded, args: &RunArgs) {
    if let Some(r) = args.rounds {
        loaded.config.rounds = r;
    }
    if let Some(s) = args.seed {
        loaded.config.seed = s;
    }
}

/// Runs every experiment in-process, several at once on a multi-core host.
fn run_in_process(inst: &Instance, out: &Path, bars: &Bars) -> Vec<ExperimentSummary> {
    let n = inst.plan.experiments.len();
    let threads = std::thread::available_parallelism()
        .map_or(1, |p| p.get())
        .min(n);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut results: Vec<Option<ExperimentSummary>> = vec![None; n];
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if i >= n {
                            break;
                        }
                        mine.push((
                            i,
                            run_one(inst, i, &out.join(&inst.plan.experiments[i].name), bars),
                        ));
                    }
                    mine
                })
            })
            .collect();
        for h in handles {
            for (i, r) in h.join().expect("an experiment thread panicked") {
                results[i] = Some(r);
            }
        }
    });
    results
        .into_iter()
        .map(|r| r.expect("every experiment ran"))
        .collect()
}

fn run_one(inst: &Instance, index: usize, dir: &Path, bars: &Bars) -> ExperimentSummary {
    let started = Instant::now();
    tracing::info!(experiment = %inst.plan.experiments[index].name, "experiment started");
    let mut progress = Progress::new(inst.target_residual(), inst.plan.rounds());
    let mut write_error = None;
    let result = match TraceWriter::create(dir) {
        Err(e) => Err(e),
        Ok(mut w) => {
            let r = run_experiment(inst, index, &mut |row| {
                progress.observe(row);
                bars.set(index, row.round);
                if node::signals::requested() {
                    // a Ctrl-C or SIGTERM: keep what is written, stop here
                    let _ = w.row(row);
                    return ControlFlow::Break(());
                }
                match w.row(row) {
                    Ok(()) => ControlFlow::Continue(()),
                    Err(e) => {
                        write_error = Some(e);
                        ControlFlow::Break(())
                    }
                }
            });
            w.finish().and(Ok(r))
        }
    };
    let (status, error) = match (result, write_error) {
        (_, Some(e)) | (Err(e), _) => (Status::Failed, Some(format!("{e:#}"))),
        (Ok(Ok(_)), None) => (Status::Ok, None),
        (Ok(Err(EngineError::Diverged(e))), None) => (Status::Diverged, Some(e.to_string())),
        (Ok(Err(EngineError::Stopped { round })), None) => (
            Status::Stopped,
            Some(format!(
                "interrupted by {} after round {round}",
                match node::signals::signal() {
                    Some(libc::SIGINT) => "SIGINT",
                    _ => "SIGTERM",
                }
            )),
        ),
        (Ok(Err(e)), None) => (Status::Failed, Some(e.to_string())),
    };
    let rounds = progress.last.map_or(0, |r| r.round);
    bars.finish(
        index,
        status.name(),
        rounds,
        started.elapsed().as_secs_f64(),
    );
    tracing::info!(experiment = %inst.plan.experiments[index].name, status = status.name(), "experiment ended");
    experiment_summary(
        inst,
        index,
        &progress,
        status,
        error,
        started.elapsed().as_secs_f64(),
    )
}

fn build_summary(
    inst: &Instance,
    source: &str,
    engine: Engine,
    transport: Option<TransportKind>,
    experiments: Vec<ExperimentSummary>,
    claims: Vec<Claim>,
    started: Instant,
) -> Summary {
    let plan = &inst.plan;
    let s = plan.graph.spectrum();
    let partial = experiments.iter().any(|e| e.status == Status::Stopped);
    Summary {
        cpsgd_version: env!("CARGO_PKG_VERSION").into(),
        partial,
        reason: None,
        engine,
        transport,
        config_source: source.to_string(),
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
        f_star: inst.optimum.f_star,
        optimum_grad_norm: inst.optimum.grad_norm,
        optimum: Some(OptimumSummary::new(&inst.optimum)),
        network: plan.config.network.clone(),
        target_residual: inst.target_residual(),
        target_relative: plan.config.report.target_residual.relative(),
        initial_residual: inst.initial_residual(),
        wall_seconds: started.elapsed().as_secs_f64(),
        experiments,
        claims,
    }
}

fn print_summary(s: &Summary, out: &Path) {
    say!(
        "{} agents, d = {}, {} rounds; f* = {:.6}, ‖∇f(x*)‖ = {:.1e}",
        s.agents,
        s.dim,
        s.rounds,
        s.f_star,
        s.optimum_grad_norm
    );
    say!(
        "{:<22} {:<10} {:<8} {:>11} {:>11} {:>9} {:>11} {:>8}",
        "experiment",
        "algorithm",
        "comp.",
        "final r_k",
        "R_K=min r_k",
        "to target",
        "bits",
        "status"
    );
    for e in &s.experiments {
        say!(
            "{:<22} {:<10} {:<8} {:>11.3e} {:>11.3e} {:>9} {:>11} {:>8}",
            e.name,
            e.algorithm,
            e.compressor,
            e.final_residual,
            e.min_residual,
            e.rounds_to_target
                .map_or("never".to_string(), |r| r.to_string()),
            e.bits,
            e.status
        );
    }
    for c in &s.claims {
        let mark = match c.verdict {
            Verdict::Holds => c.verdict.words().to_string(),
            _ => c.verdict.words().to_uppercase(),
        };
        let label = if c.as_printed {
            "as printed"
        } else {
            "tuned row, not in the paper"
        };
        say!(
            "claim: {} [{}, {label}]: {mark}\n       {}",
            c.claim,
            c.subject,
            c.evidence
        );
    }
    say!("wrote {} in {:.2} s", out.display(), s.wall_seconds);
}
