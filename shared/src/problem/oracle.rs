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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::Loss;
    use crate::problem::synthetic;

    #[test]
    fn minibatch_of_every_sample_is_the_exact_gradient() {
        let p = synthetic(Loss::Logistic, 0.001, 1.0, 6, 40, 1, 0);
        let x = vec![0.3; 6];
        let mut exact = vec![0.0; 6];
        p.gradient(&x, &mut exact);
        let kind = OracleKind::Minibatch {
            batch: 40,
            variance: 0.0,
            mean: 0.0,
        };
        let mut o = Oracle::new(kind, p.samples(), 1, 0);
        let mut g = vec![0.0; 6];
        o.sample(&p, &x, &mut g);
        for (a, b) in g.iter().zip(&exact) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn small_minibatches_are_unbiased_and_reproducible() {
        let p = synthetic(Loss::Logistic, 0.001, 1.0, 4, 50, 2, 1);
        let x = vec![-0.2, 0.1, 0.4, 0.0];
        let mut exact = vec![0.0; 4];
        p.gradient(&x, &mut exact);
        let kind = OracleKind::Minibatch {
            batch: 5,
            variance: 0.0,
            mean: 0.0,
        };
        let (mut a, mut b) = (Oracle::new(kind, 50, 7, 1), Oracle::new(kind, 50, 7, 1));
        let (mut ga, mut gb) = (vec![0.0; 4], vec![0.0; 4]);
        let mut mean = [0.0; 4];
        let trials = 20_000;
        for _ in 0..trials {
            a.sample(&p, &x, &mut ga);
            b.sample(&p, &x, &mut gb);
            assert_eq!(ga, gb, "same seed, same batches");
            for (m, v) in mean.iter_mut().zip(&ga) {
                *m += v / trials as f64;
            }
        }
        for (m, e) in mean.iter().zip(&exact) {
            assert!((m - e).abs() < 0.01, "{m} vs {e}");
        }
    }

    #[test]
    fn gaussian_noise_has_the_configured_mean_and_variance() {
        let p = synthetic(Loss::Squared, 0.0, 1.0, 3, 10, 3, 0);
        let x = vec![0.0; 3];
        let mut exact = vec![0.0; 3];
        p.gradient(&x, &mut exact);
        let kind = OracleKind::Gaussian {
            variance: 0.5,
            mean: 0.2,
        };
        let mut o = Oracle::new(kind, 10, 1, 0);
        let mut g = vec![0.0; 3];
        let (mut s, mut s2, n) = (0.0, 0.0, 60_000.0);
        for _ in 0..60_000 {
            o.sample(&p, &x, &mut g);
            let e = g[1] - exact[1];
            s += e;
            s2 += e * e;
        }
        let mean = s / n;
        let var = s2 / n - mean * mean;
        assert!((mean - 0.2).abs() < 0.02, "{mean}");
        assert!((var - 0.5).abs() < 0.03, "{var}");
    }
}
