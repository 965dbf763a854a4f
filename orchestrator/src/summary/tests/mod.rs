//! The summary's tests, by topic.

mod experiment;
mod file;
mod optimum;

use super::*;

/// A summary of no experiment with `x*` = `x`.
fn with_x_star(x: Vec<f64>) -> Summary {
    let mut s: Summary = serde_json::from_value(serde_json::json!({
        "cpsgd_version": "0", "partial": false, "engine": "in-process",
        "transport": "none", "config_source": "x", "agents": 2, "dim": x.len(),
        "rounds": 1, "seed": 1,
        "graph": { "kind": "ring", "edges": 1, "max_degree": 1,
                   "laplacian_lambda2": 2.0, "mixing_spectral_gap": 0.5 },
        "f_star": 0.5, "optimum_grad_norm": 0.0, "target_residual": 1.0,
        "wall_seconds": 0.0, "experiments": []
    }))
    .expect("a summary");
    s.x_star = x;
    s
}
