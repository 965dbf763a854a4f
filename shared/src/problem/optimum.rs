//! The central optimum `x*` of `f`, by truncated Newton (Newton-CG).
//!
//! Matrix-free: it needs only gradients and Hessian-vector products, so it
//! serves `d = 10` and `d = 10^6` alike. Negative curvature (the
//! regularizer is nonconvex) falls back to the steepest-descent direction.

use super::Problem;
use serde::Serialize;
use thiserror::Error;

/// The computed optimum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Optimum {
    /// `x*`.
    pub x_star: Vec<f64>,
    /// `f(x*)`.
    pub f_star: f64,
    /// `‖∇f(x*)‖`.
    pub grad_norm: f64,
    /// Newton iterations used.
    pub iterations: usize,
}

/// Newton-CG did not reach the tolerance.
#[derive(Debug, Error, Clone, PartialEq)]
#[error(
    "the optimum search stopped at ‖∇f‖ = {grad_norm:e} after {iterations} iterations (tolerance {tolerance:e})"
)]
pub struct OptimumError {
    /// Gradient norm reached.
    pub grad_norm: f64,
    /// Iterations used.
    pub iterations: usize,
    /// Tolerance asked for.
    pub tolerance: f64,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Minimizes `f` from `start` until `‖∇f‖ ≤ tolerance`.
pub fn newton_cg(
    problem: &Problem,
    start: &[f64],
    tolerance: f64,
) -> Result<Optimum, OptimumError> {
    let d = problem.dim();
    let max_iter = 100;
    let mut x = start.to_vec();
    let (mut g, mut scratch) = (vec![0.0; d], vec![0.0; d]);
    let (mut p, mut r, mut q, mut hq) = (vec![0.0; d], vec![0.0; d], vec![0.0; d], vec![0.0; d]);
    let mut trial = vec![0.0; d];
    let mut fx = problem.value_and_gradient(&x, &mut g, &mut scratch);
    let mut best_gn = f64::INFINITY;
    for iter in 0..max_iter {
        let gn = dot(&g, &g).sqrt();
        best_gn = best_gn.min(gn);
        if gn <= tolerance {
            return Ok(Optimum {
                x_star: x,
                f_star: fx,
                grad_norm: gn,
                iterations: iter,
            });
        }
        // CG on H p = −g, stopped early far from the optimum (Eisenstat–Walker).
        let cg_tol = gn * gn.sqrt().min(0.5);
        p.fill(0.0);
        for (ri, gi) in r.iter_mut().zip(&g) {
            *ri = -gi;
        }
        q.copy_from_slice(&r);
        let mut rr = dot(&r, &r);
        for cg_iter in 0..(2 * d).max(20) {
            problem.hessian_vector(&x, &q, &mut hq, &mut scratch);
            let curv = dot(&q, &hq);
            if curv <= 1e-14 * dot(&q, &q) {
                if cg_iter == 0 {
                    for (pi, gi) in p.iter_mut().zip(&g) {
                        *pi = -gi;
                    }
                }
                break;
            }
            let a = rr / curv;
            for i in 0..d {
                p[i] += a * q[i];
                r[i] -= a * hq[i];
            }
            let rr_new = dot(&r, &r);
            if rr_new.sqrt() <= cg_tol {
                break;
            }
            let beta = rr_new / rr;
            rr = rr_new;
            for i in 0..d {
                q[i] = r[i] + beta * q[i];
            }
        }
        // Backtracking; near the optimum `f` changes below its rounding, so a
        // step that keeps `f` within rounding of its value is accepted.
        let slope = dot(&g, &p);
        let mut t = 1.0;
        let slack = 1e-14 * fx.abs().max(1.0);
        for _ in 0..60 {
            for i in 0..d {
                trial[i] = x[i] + t * p[i];
            }
            let ft = problem.value(&trial);
            if ft <= fx + 1e-4 * t * slope + slack {
                break;
            }
            t *= 0.5;
        }
        x.copy_from_slice(&trial);
        fx = problem.value_and_gradient(&x, &mut g, &mut scratch);
    }
    let gn = dot(&g, &g).sqrt();
    if gn <= tolerance {
        return Ok(Optimum {
            x_star: x,
            f_star: fx,
            grad_norm: gn,
            iterations: max_iter,
        });
    }
    Err(OptimumError {
        grad_norm: gn.min(best_gn),
        iterations: max_iter,
        tolerance,
    })
}
