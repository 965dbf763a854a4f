//! Synthetic data, generated from each agent's keyed data stream.

use super::{LocalProblem, Loss};
use crate::rng::{self, Purpose};
use rand_distr::{Distribution, StandardNormal};

/// Synthetic data of one agent, as in the paper: features `N(0, I_d)`;
/// logistic labels uniform on `{−1, +1}`; least-squares targets
/// `a·z_i + 0.1 ε` with an agent-specific `z_i ~ N(0, I_d)`, so agents'
/// minimizers differ.
pub fn synthetic(
    loss: Loss,
    lambda: f64,
    alpha: f64,
    dim: usize,
    samples: usize,
    seed: u64,
    agent: usize,
) -> LocalProblem {
    use rand::Rng as _;
    let mut r = rng::stream(seed, agent as u64, Purpose::Data);
    if loss == Loss::Quadratic {
        // the agent's centre c_i ~ N(0, I_d)
        return LocalProblem {
            loss,
            lambda,
            alpha,
            dim,
            features: Vec::new(),
            targets: (0..dim).map(|_| StandardNormal.sample(&mut r)).collect(),
        };
    }
    let z: Vec<f64> = match loss {
        Loss::Squared => (0..dim).map(|_| StandardNormal.sample(&mut r)).collect(),
        Loss::Logistic | Loss::Quadratic => Vec::new(),
    };
    let mut features = Vec::with_capacity(samples * dim);
    let mut targets = Vec::with_capacity(samples);
    for _ in 0..samples {
        let start = features.len();
        features.extend((0..dim).map(|_| -> f64 { StandardNormal.sample(&mut r) }));
        let t = match loss {
            Loss::Logistic => {
                if r.next_u64() & 1 == 1 {
                    1.0
                } else {
                    -1.0
                }
            }
            Loss::Squared | Loss::Quadratic => {
                let a = &features[start..];
                let noise: f64 = StandardNormal.sample(&mut r);
                a.iter().zip(&z).map(|(x, y)| x * y).sum::<f64>() + 0.1 * noise
            }
        };
        targets.push(t);
    }
    LocalProblem {
        loss,
        lambda,
        alpha,
        dim,
        features,
        targets,
    }
}
