//! `cpsgd check`: validate a config and say what it would run.

use super::{load_config, resolve};
use crate::failure::CmdResult;
use std::path::Path;

pub fn check(path: &Path) -> CmdResult {
    let loaded = load_config(Some(path))?;
    let plan = resolve(&loaded)?;
    let s = plan.graph.spectrum();
    println!(
        "{}: ok — {} agents, {} edges (λ₂(L) = {:.4}, mixing gap = {:.4}), d = {}, {} rounds",
        loaded.source,
        plan.agents(),
        plan.graph.edge_count(),
        s.laplacian_lambda2,
        s.mixing_spectral_gap,
        plan.problem.dim,
        plan.rounds()
    );
    for e in &plan.experiments {
        let c = e
            .compressor
            .build(plan.problem.dim, plan.config.wire_float)
            .map_err(|m| {
                crate::failure::Failure::Usage(anyhow::anyhow!("experiment {}: {m}", e.name))
            })?;
        println!(
            "  {:<22} {:<10} {:<9} {:>6} B/message, {:>6} nominal bits",
            e.name,
            e.kind.name(),
            e.compressor.label(),
            c.payload_len() + shared::wire::HEADER_LEN,
            c.nominal_bits()
        );
    }
    Ok(())
}
