//! `cpsgd check`: validate a config and say what it would run.

use super::{check_seed_plans, load_config, resolve};
use crate::failure::{CmdResult, Failure};
use shared::config::Plan;
use std::path::Path;

pub fn check(path: &Path) -> CmdResult {
    // a sweep file is checked as `cpsgd sweep` would check it
    if std::fs::read_to_string(path).is_ok_and(|t| super::sweep::is_sweep_file(&t)) {
        return super::sweep::check(path);
    }
    let loaded = load_config(Some(path))?;
    let plan = resolve(&loaded)?;
    check_seed_plans(&plan, &loaded.source)?;
    say_plan(&plan, &loaded.source);
    say_optimum(&plan);
    if let Some(w) = plan.optimum_warning() {
        eprintln!("warning: {w}");
    }
    for e in &plan.experiments {
        say_experiment(&plan, e)?;
    }
    Ok(())
}

/// The graph, the problem's size and the seeds.
fn say_plan(plan: &Plan, source: &str) {
    let seeds = plan.seeds();
    let s = plan.graph.spectrum();
    say!(
        "{}: ok — {} agents, {} edges (λ₂(L) = {:.4}, mixing gap = {:.4}), d = {}, {} rounds",
        source,
        plan.agents(),
        plan.graph.edge_count(),
        s.laplacian_lambda2,
        s.mixing_spectral_gap,
        plan.problem.dim,
        plan.rounds()
    );
    if seeds.end - seeds.start > 1 {
        say!(
            "  seeds {} to {}: every experiment runs {} times, once per seed",
            seeds.start,
            seeds.end - 1,
            seeds.end - seeds.start
        );
    }
}

/// How `x*` is found: given, absent, or searched for.
fn say_optimum(plan: &Plan) {
    match &plan.problem.optimum.given {
        Some(g) => say!("  x*: given by {}", g.path),
        None if !shared::problem::has_unique_minimiser(plan.problem.loss, plan.problem.lambda) => {
            say!(
                "  x*: none, the problem has no unique minimiser (no residuals; judged by test accuracy)"
            )
        }
        None => say_search(plan),
    }
}

/// The search for `x*`: its starts and its tolerance.
fn say_search(plan: &Plan) {
    let (o, p) = (&plan.problem.optimum, &plan.problem);
    let convex = shared::problem::is_convex(p.loss, p.lambda, p.alpha);
    let starts = o
        .starts
        .unwrap_or_else(|| shared::problem::default_starts(convex, plan.agents()));
    if o.starts.is_none() && !convex {
        say!(
            "  x*: the lowest point of descents from {starts} starts, then more until the lowest f has not improved for {} starts (at most {} starts, {} s), to ‖∇f‖ ≤ {:.0e} (the objective may be nonconvex)",
            o.patience,
            shared::problem::MAX_STARTS,
            o.time_budget_s,
            o.tolerance
        );
    } else if starts == 1 {
        say!(
            "  x*: one descent from the mean of x0, to ‖∇f‖ ≤ {:.0e}{}",
            o.tolerance,
            if convex {
                " (the objective is convex)"
            } else {
                ""
            }
        );
    } else {
        say!(
            "  x*: the lowest point of descents from {starts} starts, to ‖∇f‖ ≤ {:.0e}{}",
            o.tolerance,
            if convex {
                ""
            } else {
                " (the objective may be nonconvex)"
            }
        );
    }
}

/// One experiment: its message's size and bits, and what its method's
/// theory says of its compressor. A message that cannot be sized is
/// bad usage.
fn say_experiment(plan: &Plan, e: &shared::algorithm::ExperimentSpec) -> CmdResult {
    let size = e
        .message_size(plan.problem.dim, plan.config.wire_float)
        .map_err(|m| Failure::Usage(anyhow::anyhow!("experiment {}: {m}", e.name)))?;
    let algorithm = e.params.algorithm;
    let sent = algorithm.messages_in(plan.rounds());
    let rounds = if sent == plan.rounds() {
        String::new()
    } else {
        format!(", messages in {sent} of {} rounds", plan.rounds())
    };
    say!(
        "  {:<22} {:<10} {:<9} {:>6} B/message, {:>6} nominal bits, {} vector(s)/message{rounds}",
        e.name,
        e.kind().name(),
        e.compressor.label(),
        size.payload_bytes + shared::wire::HEADER_LEN,
        size.nominal_bits,
        algorithm.sections(),
    );
    if let Some(line) = e.kind().outside_theory(&e.compressor, plan.problem.dim) {
        say!("    {line}");
    }
    Ok(())
}
