//! The stochastic gradient oracle of one agent.

use super::LocalProblem;
use crate::rng::{self, Purpose, Rng};
use rand::RngExt as _;
use rand_distr::{Distribution, StandardNormal};

/// How the stochastic gradient is formed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OracleKind {
    /// Exact local gradient plus `N(mean, variance · I)` noise; the paper's
    /// oracle (variance 0.5). Variance 0 and mean 0 give exact gradients.
    Gaussian { variance: f64, mean: f64 },
    /// Gradient of `batch` of the `m` samples drawn without replacement,
    /// plus the Gaussian noise as above.
    Minibatch {
        batch: usize,
        variance: f64,
        mean: f64,
    },
}

/// One agent's oracle: its own noise and sampling streams.
#[derive(Debug)]
pub struct Oracle {
    kind: OracleKind,
    std: f64,
    mean: f64,
    noise: Rng,
    sampler: Rng,
    perm: Vec<u32>,
}

impl Oracle {
    /// The oracle of `agent` under `seed`.
    pub fn new(kind: OracleKind, samples: usize, seed: u64, agent: usize) -> Self {
        let (variance, mean) = match kind {
            OracleKind::Gaussian { variance, mean } => (variance, mean),
            OracleKind::Minibatch { variance, mean, .. } => (variance, mean),
        };
        let perm = match kind {
            OracleKind::Minibatch { .. } => (0..samples as u32).collect(),
            OracleKind::Gaussian { .. } => Vec::new(),
        };
        Self {
            kind,
            std: variance.sqrt(),
            mean,
            noise: rng::stream(seed, agent as u64, Purpose::GradientNoise),
            sampler: rng::stream(seed, agent as u64, Purpose::Minibatch),
            perm,
        }
    }

    /// Writes a stochastic gradient of `p` at `x` into `out`.
    pub fn sample(&mut self, p: &LocalProblem, x: &[f64], out: &mut [f64]) {
        match self.kind {
            OracleKind::Gaussian { .. } => p.gradient(x, out),
            OracleKind::Minibatch { batch, .. } => {
                let m = self.perm.len();
                for j in 0..batch {
                    let r = self.sampler.random_range(j..m);
                    self.perm.swap(j, r);
                }
                p.batch_gradient(x, &self.perm[..batch], out);
            }
        }
        if self.std > 0.0 {
            for o in out.iter_mut() {
                let z: f64 = StandardNormal.sample(&mut self.noise);
                *o += self.mean + self.std * z;
            }
        } else if self.mean != 0.0 {
            for o in out.iter_mut() {
                *o += self.mean;
            }
        }
    }
}
