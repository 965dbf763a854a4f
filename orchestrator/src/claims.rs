//! The paper's claims about its own experiment, checked against a run.
//!
//! Section V claims: CP-SGD-T converges faster than Choco-SGD with the same
//! compressor (C1), CP-SGD-F is close to it, and CP-SGD-T reaches the same
//! accuracy with fewer bits than the others. Each claim is judged on two
//! figures per row: the round (or bits) at which `R_k` first falls below the
//! residual target, and `R_K = min_k r_k` at the end. Rows are found by the paper's
//! names; a tuned variant (`CP-SGD-T-C1-…`) is judged as well, labelled.

use crate::summary::{Claim, ExperimentSummary, Verdict};

fn reach(e: &ExperimentSummary) -> String {
    match e.rounds_to_target {
        Some(r) => format!("{r} rounds"),
        None => format!(
            "never (R = {:.3e} at round {})",
            e.min_residual, e.rounds_completed
        ),
    }
}

fn reach_bits(e: &ExperimentSummary) -> String {
    match e.bits_to_target {
        Some(b) => format!("{b} bits"),
        None => "never".to_string(),
    }
}

/// `Some(true)` when `a` is strictly earlier than `b`.
fn earlier(a: Option<u64>, b: Option<u64>) -> Option<bool> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a < b),
        (Some(_), None) => Some(true),
        (None, Some(_)) => Some(false),
        (None, None) => None,
    }
}

fn verdict(parts: &[bool]) -> Verdict {
    if parts.iter().all(|&p| p) {
        Verdict::Holds
    } else if parts.iter().any(|&p| p) {
        Verdict::Mixed
    } else {
        Verdict::DoesNotHold
    }
}

/// Checks every claim whose rows are in `exps`.
pub fn assess(exps: &[ExperimentSummary], target: f64) -> Vec<Claim> {
    let find = |name: &str| exps.iter().find(|e| e.name == name && e.status.finished());
    let mut out = Vec::new();
    let Some(choco) = find("Choco-SGD-C1") else {
        return out;
    };
    let t = |e: &ExperimentSummary| format!("{:.3e}", e.min_residual);
    if let Some(f) = find("CP-SGD-F-C1") {
        let (ra, rb) = (f.rounds_to_target, choco.rounds_to_target);
        let close_rounds = match (ra, rb) {
            (Some(a), Some(b)) => (a as f64 - b as f64).abs() <= 0.2 * a.max(b) as f64,
            _ => false,
        };
        let ratio = f.min_residual / choco.min_residual;
        let close_final = (0.5..=2.0).contains(&ratio);
        out.push(Claim {
            claim: "CP-SGD-F converges about as fast as Choco-SGD with the same compressor (C1)".into(),
            subject: f.name.clone(),
            as_printed: true,
            verdict: verdict(&[close_rounds, close_final]),
            evidence: format!(
                "to R_k < {target}: {} {} vs {} {} (within 20%: {}); R_K (min r_k) {} vs {} (within 2x: {})",
                f.name,
                reach(f),
                choco.name,
                reach(choco),
                if close_rounds { "yes" } else { "no" },
                t(f),
                t(choco),
                if close_final { "yes" } else { "no" }
            ),
            seeds: Vec::new(),
        });
    }
    for tv in exps
        .iter()
        .filter(|e| e.status.finished() && e.name.starts_with("CP-SGD-T-C1"))
    {
        let as_printed = tv.name == "CP-SGD-T-C1";
        let faster = earlier(tv.rounds_to_target, choco.rounds_to_target).unwrap_or(false);
        let more_accurate = tv.min_residual < choco.min_residual;
        out.push(Claim {
            claim: "CP-SGD-T converges faster than Choco-SGD with the same compressor (C1)".into(),
            subject: tv.name.clone(),
            as_printed,
            verdict: verdict(&[faster, more_accurate]),
            evidence: format!(
                "to R_k < {target}: {} {} vs {} {}; R_K (min r_k) {} vs {}",
                tv.name,
                reach(tv),
                choco.name,
                reach(choco),
                t(tv),
                t(choco)
            ),
            seeds: Vec::new(),
        });
        let others: Vec<&ExperimentSummary> = exps
            .iter()
            .filter(|e| e.status.finished() && !e.name.starts_with("CP-SGD-T-C1"))
            .collect();
        let fewer: Vec<bool> = others
            .iter()
            .map(|o| earlier(tv.bits_to_target, o.bits_to_target).unwrap_or(false))
            .collect();
        let beaten: Vec<String> = others
            .iter()
            .zip(&fewer)
            .filter(|(_, f)| !**f)
            .map(|(o, _)| format!("{} ({})", o.name, reach_bits(o)))
            .collect();
        let v = if tv.bits_to_target.is_none() {
            Verdict::DoesNotHold
        } else {
            verdict(&fewer)
        };
        out.push(Claim {
            claim: "CP-SGD-T reaches the same accuracy with fewer bits than the other algorithms"
                .into(),
            subject: tv.name.clone(),
            as_printed,
            verdict: v,
            evidence: if beaten.is_empty() {
                format!(
                    "to R_k < {target}: {} needs {}, fewer than every other row",
                    tv.name,
                    reach_bits(tv)
                )
            } else {
                format!(
                    "to R_k < {target}: {} needs {}; as few or fewer: {}",
                    tv.name,
                    reach_bits(tv),
                    beaten.join(", ")
                )
            },
            seeds: Vec::new(),
        });
    }
    out
}
