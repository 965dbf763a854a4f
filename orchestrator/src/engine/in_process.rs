//! The in-process engine: every agent of an experiment in one thread,
//! several experiments at once on a multi-core host.

use super::{Engine, SeedOutcome, SeedTask};
use crate::failure::CmdResult;
use crate::output::TraceWriter;
use crate::progress::Bars;
use crate::stop::StopToken;
use crate::summary::{self, ExperimentSummary, Status, experiment_summary};
use node::protocol::TransportKind;
use shared::engine::{EngineError, Instance, run_experiment};
use shared::metrics::Progress;
use std::ops::ControlFlow;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Every agent in this process.
#[derive(Debug, Clone, Copy)]
pub struct InProcess;

impl Engine for InProcess {
    fn kind(&self) -> summary::Engine {
        summary::Engine::InProcess
    }

    fn transport(&self) -> Option<TransportKind> {
        None
    }

    fn run_seed(&self, seed: &SeedTask<'_>) -> CmdResult<SeedOutcome> {
        // a stop request ends each experiment, which says so itself
        Ok(SeedOutcome {
            experiments: run_all(seed),
            cut: None,
            clocks: Vec::new(),
        })
    }
}

/// Runs every experiment, as many at once as there are cores.
fn run_all(seed: &SeedTask<'_>) -> Vec<ExperimentSummary> {
    let n = seed.inst.plan.experiments.len();
    let threads = std::thread::available_parallelism()
        .map_or(1, |p| p.get())
        .min(n);
    let next = AtomicUsize::new(0);
    let mut results: Vec<Option<ExperimentSummary>> = vec![None; n];
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| s.spawn(|| run_taken(seed, &next)))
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

/// One thread's share: the experiments it takes from `next` in turn.
fn run_taken(seed: &SeedTask<'_>, next: &AtomicUsize) -> Vec<(usize, ExperimentSummary)> {
    let inst = seed.inst;
    let mut mine = Vec::new();
    loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        if i >= inst.plan.experiments.len() {
            return mine;
        }
        let dir = seed.layout.experiment(&inst.plan.experiments[i].name);
        mine.push((i, run_one(inst, i, &dir, seed.bars, seed.stop)));
    }
}

fn run_one(
    inst: &Instance,
    index: usize,
    dir: &Path,
    bars: &Bars,
    stop: StopToken,
) -> ExperimentSummary {
    let started = Instant::now();
    tracing::info!(experiment = %inst.plan.experiments[index].name, "experiment started");
    let mut progress = Progress::toward(inst.plan.goal(inst.target_residual()), inst.plan.rounds());
    let mut write_error = None;
    let result = match TraceWriter::create(dir) {
        Err(e) => Err(e),
        Ok(mut w) => {
            let r = run_experiment(inst, index, &mut |row| {
                progress.observe(row);
                bars.set(index, row.round);
                if stop.requested() {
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
        (Ok(r), None) => status_of(r, stop),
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

/// An experiment's status and error from how its engine run ended.
fn status_of<T>(r: Result<T, EngineError>, stop: StopToken) -> (Status, Option<String>) {
    match r {
        Ok(_) => (Status::Ok, None),
        Err(EngineError::Diverged(e)) => (Status::Diverged, Some(e.to_string())),
        Err(EngineError::Stopped { round }) => (
            Status::Stopped,
            Some(format!(
                "interrupted by {} after round {round}",
                stop.signal_name().unwrap_or("SIGTERM")
            )),
        ),
        Err(e) => (Status::Failed, Some(e.to_string())),
    }
}
