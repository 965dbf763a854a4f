//! The optimization problems: local objectives `f_i`, their data, the
//! stochastic gradient oracle, and the central optimum `x*`.

#[cfg(test)]
mod breast_cancer_like;
mod curvature;
mod data;
mod hessian;
mod newton_cg;
mod optimum;
mod oracle;
mod synthetic;

pub use curvature::{Curvature, PointKind, hessian_extremes};
pub use data::{
    DataError, parse_libsvm, parse_x_star_csv, parse_x0_csv, write_csv_row, write_libsvm,
};
pub use hessian::HessianAt;
pub use newton_cg::{Descent, MAX_ITERATIONS, Stop, newton_cg};
pub use optimum::{
    Evidence, Optimum, OptimumError, Source, Start, StartKind, StationaryPoint, default_starts,
    given, search, start_points,
};
pub use oracle::{Oracle, OracleKind};
pub use synthetic::synthetic;

/// The per-sample loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Loss {
    /// `log(1 + exp(−u · a·x))`, labels `u ∈ {−1, +1}` (eq. simulation0).
    Logistic,
    /// `½ (a·x − u)²`, real targets.
    Squared,
    /// `½ ‖x − c‖²` with the agent's centre `c` in `targets` and no
    /// features: an O(d) gradient, for measuring transports rather than
    /// arithmetic. Strongly convex, so P–Ł.
    Quadratic,
}

/// Logistic loss `log(1 + e^{−t})` at margin `t = u·z`, and `σ(−t)`, from
/// one exponential; stable for any `t`.
#[inline(always)]
fn logistic_loss_and_weight(t: f64) -> (f64, f64) {
    let e = (-t.abs()).exp();
    let loss = (-t).max(0.0) + e.ln_1p();
    let weight = if t >= 0.0 {
        e / (1.0 + e)
    } else {
        1.0 / (1.0 + e)
    };
    (loss, weight)
}

/// `σ(−t) = 1 / (1 + e^t)` alone, for gradients without the loss value.
#[inline(always)]
fn logistic_weight(t: f64) -> f64 {
    let e = (-t.abs()).exp();
    if t >= 0.0 {
        e / (1.0 + e)
    } else {
        1.0 / (1.0 + e)
    }
}

/// Whether a local objective of this loss and regularizer is convex
/// whatever its data: no regularizer, or the quadratic, whose unit
/// curvature outweighs the regularizer's most negative one, `−λα/2`.
pub fn is_convex(loss: Loss, lambda: f64, alpha: f64) -> bool {
    lambda == 0.0 || (loss == Loss::Quadratic && lambda * alpha <= 2.0)
}

/// One agent's objective
/// `f_i(x) = (1/m) Σ_j loss(a_j, u_j; x) + Σ_s λ α x_s² / (1 + α x_s²)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalProblem {
    /// Per-sample loss.
    pub loss: Loss,
    /// Weight λ of the nonconvex regularizer (0 disables it).
    pub lambda: f64,
    /// Shape α of the regularizer.
    pub alpha: f64,
    /// Dimension `d`.
    pub dim: usize,
    /// Row-major `m × d` features.
    pub features: Vec<f64>,
    /// `m` labels (`±1` for logistic) or targets.
    pub targets: Vec<f64>,
}

impl LocalProblem {
    /// Number of samples `m`.
    pub fn samples(&self) -> usize {
        self.targets.len()
    }

    #[inline(always)]
    fn row(&self, j: usize) -> &[f64] {
        &self.features[j * self.dim..(j + 1) * self.dim]
    }

    #[inline(always)]
    fn dot(a: &[f64], x: &[f64]) -> f64 {
        // four accumulators: independent chains the compiler can vectorize
        let mut acc = [0.0; 4];
        let chunks = a.len() / 4 * 4;
        for (ca, cx) in a[..chunks].chunks_exact(4).zip(x[..chunks].chunks_exact(4)) {
            for l in 0..4 {
                acc[l] += ca[l] * cx[l];
            }
        }
        let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
        for (p, q) in a[chunks..].iter().zip(&x[chunks..]) {
            s += p * q;
        }
        s
    }

    /// Loss of sample `j` at margin `z = a_j·x`, and its derivative in `z`.
    #[inline(always)]
    fn loss_and_slope(&self, z: f64, u: f64) -> (f64, f64) {
        match self.loss {
            Loss::Logistic => {
                let (loss, w) = logistic_loss_and_weight(u * z);
                (loss, -u * w)
            }
            Loss::Squared | Loss::Quadratic => {
                let r = z - u;
                (0.5 * r * r, r)
            }
        }
    }

    /// Derivative of the loss in `z` only.
    #[inline(always)]
    fn slope(&self, z: f64, u: f64) -> f64 {
        match self.loss {
            Loss::Logistic => -u * logistic_weight(u * z),
            Loss::Squared | Loss::Quadratic => z - u,
        }
    }

    /// Curvature of the loss in `z`.
    #[inline(always)]
    fn curvature(&self, z: f64, u: f64) -> f64 {
        match self.loss {
            Loss::Logistic => {
                let w = logistic_weight(u * z);
                w * (1.0 - w)
            }
            Loss::Squared | Loss::Quadratic => 1.0,
        }
    }

    fn regularizer(&self, x: &[f64]) -> f64 {
        if self.lambda == 0.0 {
            return 0.0;
        }
        let (l, a) = (self.lambda, self.alpha);
        // λq/(1+q) with q = αx²; the second form stays finite for huge q
        x.iter()
            .map(|&v| {
                let q = a * v * v;
                if q <= 1.0 {
                    l * q / (1.0 + q)
                } else {
                    l * (1.0 - 1.0 / (1.0 + q))
                }
            })
            .sum()
    }

    /// `f_i(x)`.
    pub fn value(&self, x: &[f64]) -> f64 {
        if self.loss == Loss::Quadratic {
            return 0.5
                * x.iter()
                    .zip(&self.targets)
                    .map(|(a, c)| (a - c) * (a - c))
                    .sum::<f64>()
                + self.regularizer(x);
        }
        let mut s = 0.0;
        for (a, &u) in self.features.chunks_exact(self.dim).zip(&self.targets) {
            s += self.loss_and_slope(Self::dot(a, x), u).0;
        }
        s / self.samples() as f64 + self.regularizer(x)
    }

    /// `f_i(x)`, with `∇f_i(x)` written to `grad`.
    pub fn value_and_gradient(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        if self.loss == Loss::Quadratic {
            self.gradient(x, grad);
            return self.value(x);
        }
        let m = self.samples();
        grad.fill(0.0);
        let inv_m = 1.0 / m as f64;
        let mut s = 0.0;
        for (a, &u) in self.features.chunks_exact(self.dim).zip(&self.targets) {
            let (loss, slope) = self.loss_and_slope(Self::dot(a, x), u);
            s += loss;
            let c = slope * inv_m;
            for (g, &av) in grad.iter_mut().zip(a) {
                *g += c * av;
            }
        }
        self.add_regularizer_gradient(x, grad);
        s * inv_m + self.regularizer(x)
    }

    /// `∇f_i(x)` into `grad`.
    pub fn gradient(&self, x: &[f64], grad: &mut [f64]) {
        if self.loss == Loss::Quadratic {
            for ((g, a), c) in grad.iter_mut().zip(x).zip(&self.targets) {
                *g = a - c;
            }
            self.add_regularizer_gradient(x, grad);
            return;
        }
        let m = self.samples();
        grad.fill(0.0);
        let inv_m = 1.0 / m as f64;
        for (a, &u) in self.features.chunks_exact(self.dim).zip(&self.targets) {
            let c = self.slope(Self::dot(a, x), u) * inv_m;
            for (g, &av) in grad.iter_mut().zip(a) {
                *g += c * av;
            }
        }
        self.add_regularizer_gradient(x, grad);
    }

    fn add_regularizer_gradient(&self, x: &[f64], grad: &mut [f64]) {
        if self.lambda == 0.0 {
            return;
        }
        let (l, a) = (self.lambda, self.alpha);
        for (g, &v) in grad.iter_mut().zip(x) {
            let q = 1.0 + a * v * v;
            *g += 2.0 * l * a * v / (q * q);
        }
    }

    /// Adds `scale · ∇loss_j(x)` for each sample `j` of `batch`, plus the
    /// regularizer's gradient once, to `grad` (minibatch oracle).
    pub fn batch_gradient(&self, x: &[f64], batch: &[u32], grad: &mut [f64]) {
        grad.fill(0.0);
        let scale = 1.0 / batch.len() as f64;
        for &j in batch {
            let a = self.row(j as usize);
            let c = self.slope(Self::dot(a, x), self.targets[j as usize]) * scale;
            for (g, &av) in grad.iter_mut().zip(a) {
                *g += c * av;
            }
        }
        self.add_regularizer_gradient(x, grad);
    }

    /// Whether `f_i` is convex whatever its data ([`is_convex`]).
    pub fn is_convex(&self) -> bool {
        is_convex(self.loss, self.lambda, self.alpha)
    }

    /// Hessian-vector product `∇²f_i(x) p` into `out`.
    pub fn hessian_vector(&self, x: &[f64], p: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        if self.loss == Loss::Quadratic {
            out.copy_from_slice(p);
        }
        let m = self.samples();
        let inv_m = 1.0 / m as f64;
        for (a, &u) in self.features.chunks_exact(self.dim).zip(&self.targets) {
            let w = self.curvature(Self::dot(a, x), u) * Self::dot(a, p) * inv_m;
            for (o, &av) in out.iter_mut().zip(a) {
                *o += w * av;
            }
        }
        if self.lambda != 0.0 {
            let (l, al) = (self.lambda, self.alpha);
            for ((o, &v), &pv) in out.iter_mut().zip(x).zip(p) {
                let q = 1.0 + al * v * v;
                *o += 2.0 * l * al * (1.0 - 3.0 * al * v * v) / (q * q * q) * pv;
            }
        }
    }
}

/// The global objective `f = (1/n) Σ_i f_i`.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// One local objective per agent.
    pub locals: Vec<std::sync::Arc<LocalProblem>>,
}

impl Problem {
    /// Dimension `d`.
    pub fn dim(&self) -> usize {
        self.locals[0].dim
    }

    /// Whether `f` is convex whatever the data ([`LocalProblem::is_convex`]).
    pub fn is_convex(&self) -> bool {
        self.locals.iter().all(|p| p.is_convex())
    }

    /// `f(x)`.
    pub fn value(&self, x: &[f64]) -> f64 {
        self.locals.iter().map(|p| p.value(x)).sum::<f64>() / self.locals.len() as f64
    }

    /// `f(x)`, with `∇f(x)` into `grad`; `scratch` has length `d`.
    pub fn value_and_gradient(&self, x: &[f64], grad: &mut [f64], scratch: &mut [f64]) -> f64 {
        grad.fill(0.0);
        let n = self.locals.len() as f64;
        let mut v = 0.0;
        for p in &self.locals {
            v += p.value_and_gradient(x, scratch);
            for (g, s) in grad.iter_mut().zip(scratch.iter()) {
                *g += s;
            }
        }
        for g in grad.iter_mut() {
            *g /= n;
        }
        v / n
    }

    /// `∇²f(x) p` into `out`; `scratch` has length `d`.
    pub fn hessian_vector(&self, x: &[f64], p: &[f64], out: &mut [f64], scratch: &mut [f64]) {
        out.fill(0.0);
        for l in &self.locals {
            l.hessian_vector(x, p, scratch);
            for (o, s) in out.iter_mut().zip(scratch.iter()) {
                *o += s;
            }
        }
        let n = self.locals.len() as f64;
        for o in out.iter_mut() {
            *o /= n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{self, Purpose};
    use rand_distr::{Distribution, StandardNormal};

    fn random_problem(loss: Loss, lambda: f64, seed: u64) -> LocalProblem {
        let (m, d) = (30, 7);
        let mut r = rng::stream(seed, 0, Purpose::Data);
        let features: Vec<f64> = (0..m * d).map(|_| StandardNormal.sample(&mut r)).collect();
        let targets = (0..m)
            .map(|j| match loss {
                Loss::Logistic => {
                    if j % 3 == 0 {
                        -1.0
                    } else {
                        1.0
                    }
                }
                Loss::Squared | Loss::Quadratic => StandardNormal.sample(&mut r),
            })
            .collect();
        LocalProblem {
            loss,
            lambda,
            alpha: 1.0,
            dim: d,
            features,
            targets,
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        for (loss, lambda) in [
            (Loss::Logistic, 0.001),
            (Loss::Logistic, 0.5),
            (Loss::Squared, 0.0),
            (Loss::Squared, 0.1),
        ] {
            let p = random_problem(loss, lambda, 4);
            let x: Vec<f64> = (0..p.dim).map(|i| 0.3 * i as f64 - 0.8).collect();
            let mut g = vec![0.0; p.dim];
            p.gradient(&x, &mut g);
            let h = 1e-6;
            for s in 0..p.dim {
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[s] += h;
                xm[s] -= h;
                let fd = (p.value(&xp) - p.value(&xm)) / (2.0 * h);
                assert!(
                    (fd - g[s]).abs() < 1e-7 * (1.0 + g[s].abs()),
                    "{loss:?} λ={lambda} s={s}: {fd} vs {}",
                    g[s]
                );
            }
        }
    }

    #[test]
    fn hessian_vector_matches_finite_differences_of_gradient() {
        for loss in [Loss::Logistic, Loss::Squared, Loss::Quadratic] {
            let mut p = random_problem(loss, 0.3, 5);
            if loss == Loss::Quadratic {
                p.features.clear();
                p.targets.truncate(p.dim);
            }
            let x: Vec<f64> = (0..p.dim).map(|i| 0.5 - 0.2 * i as f64).collect();
            let v: Vec<f64> = (0..p.dim).map(|i| (i as f64).sin()).collect();
            let mut hv = vec![0.0; p.dim];
            p.hessian_vector(&x, &v, &mut hv);
            let h = 1e-6;
            let xp: Vec<f64> = x.iter().zip(&v).map(|(a, b)| a + h * b).collect();
            let xm: Vec<f64> = x.iter().zip(&v).map(|(a, b)| a - h * b).collect();
            let (mut gp, mut gm) = (vec![0.0; p.dim], vec![0.0; p.dim]);
            p.gradient(&xp, &mut gp);
            p.gradient(&xm, &mut gm);
            for s in 0..p.dim {
                let fd = (gp[s] - gm[s]) / (2.0 * h);
                assert!(
                    (fd - hv[s]).abs() < 1e-6,
                    "{loss:?} s={s}: {fd} vs {}",
                    hv[s]
                );
            }
        }
    }

    #[test]
    fn logistic_is_stable_for_huge_margins() {
        let p = LocalProblem {
            loss: Loss::Logistic,
            lambda: 0.001,
            alpha: 1.0,
            dim: 1,
            features: vec![1.0, -1.0],
            targets: vec![1.0, 1.0],
        };
        for x in [1e3, -1e3, 1e300, -1e300] {
            let mut g = [0.0];
            let v = p.value_and_gradient(&[x], &mut g);
            assert!(v.is_finite() && g[0].is_finite(), "x={x}: {v} {g:?}");
        }
        // log(1+e^{-1000}) + log(1+e^{1000}) ≈ 1000
        assert!((p.value(&[1e3]) - (500.0 + 0.001 * 1e6 / (1.0 + 1e6))).abs() < 1e-9);
    }
}
