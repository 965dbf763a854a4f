//! The results table `cpsgd run` prints: the problem, one line per
//! experiment, the claims' verdicts.

use crate::summary::{Claim, ExperimentSummary, Summary, Verdict};
use std::fmt::Display;
use std::path::Path;

/// Prints the table of `s`, a run written to `out`.
pub(super) fn print(s: &Summary, out: &Path) {
    say_problem(s);
    let repeated = s.experiments.iter().any(|e| e.stats.is_some());
    if repeated {
        say_seeds(s);
    }
    let (fin, min) = if s.has_x_star() {
        ("final r_k", "R_K=min r_k")
    } else {
        ("test acc", "test loss")
    };
    let header: [&dyn Display; 8] = [
        &"experiment",
        &"algorithm",
        &"comp.",
        &fin,
        &min,
        &"to target",
        &"bits",
        &"status",
    ];
    say!("{}", row(header, repeated));
    for e in &s.experiments {
        say_experiment(s, e, repeated);
    }
    for c in &s.claims {
        say_claim(c);
    }
    say!("wrote {} in {:.2} s", out.display(), s.wall_seconds);
}

/// The problem's size and its `x*`.
fn say_problem(s: &Summary) {
    if s.has_x_star() {
        say!(
            "{} agents, d = {}, {} rounds; f* = {:.6}, ‖∇f(x*)‖ = {:.1e}",
            s.agents,
            s.dim,
            s.rounds,
            s.f_star,
            s.optimum_grad_norm
        );
    } else {
        say!(
            "{} agents, d = {}, {} rounds; no x* (the problem has no unique minimiser): judged by test accuracy",
            s.agents,
            s.dim,
            s.rounds
        );
    }
}

/// Which seeds the cells are over.
fn say_seeds(s: &Summary) {
    // mean ± sd over the seeds; to target over the seeds that reached it
    say!(
        "{} seeds ({}): mean ± sd over the seeds; to target: over the seeds that reached it",
        s.seeds.len(),
        s.seeds
            .iter()
            .map(|r| r.seed.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
}

/// One line of the table; over seeds, the figures' columns are wider.
/// Each cell formats itself (a status, for one, ignores the width).
fn row(cells: [&dyn Display; 8], repeated: bool) -> String {
    let [name, algorithm, compressor, fin, min, to, bits, status] = cells;
    format!(
        "{:<22} {:<10} {:<8} {:>w$} {:>w$} {:>t$} {:>11} {:>8}",
        name,
        algorithm,
        compressor,
        fin,
        min,
        to,
        bits,
        status,
        w = if repeated { 19 } else { 11 },
        t = if repeated { 22 } else { 9 },
    )
}

fn say_experiment(s: &Summary, e: &ExperimentSummary, repeated: bool) {
    let (fin, min, to) = figures(s, e);
    say!(
        "{}",
        row(
            [
                &e.name,
                &e.algorithm.kind().name(),
                &e.compressor.label(),
                &fin,
                &min,
                &to,
                &e.bits,
                &e.status,
            ],
            repeated
        )
    );
}

/// An experiment's final and least residual and its rounds to target
/// (without `x*`, the first seed's test accuracy and loss instead).
fn figures(s: &Summary, e: &ExperimentSummary) -> (String, String, String) {
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    let rounds = |r: Option<u64>| r.map_or("never".to_string(), |r| r.to_string());
    match &e.stats {
        // no x*: the (first seed's) test figures in the residuals' place
        _ if !s.has_x_star() => (
            opt(e.test_accuracy),
            opt(e.test_loss),
            rounds(e.rounds_to_target),
        ),
        Some(st) => (
            crate::seeds::residual_text(&st.final_residual),
            crate::seeds::residual_text(&st.min_residual),
            crate::seeds::reach_text(&st.rounds_to_target, st.seeds),
        ),
        None => (
            format!("{:.3e}", e.final_residual),
            format!("{:.3e}", e.min_residual),
            rounds(e.rounds_to_target),
        ),
    }
}

fn say_claim(c: &Claim) {
    let mark = match c.verdict {
        Verdict::Holds => c.verdict_text(),
        _ => c.verdict_text().to_uppercase(),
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
