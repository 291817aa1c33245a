//! A small Levenberg–Marquardt engine for reprojection problems: every residual is a pixel
//! (two components) that depends on a handful of parameters, so the normal equations are
//! accumulated from sparse rows and solved densely (a few hundred unknowns at most).

use nalgebra::{DMatrix, DVector};

use super::{CalibError, Result};

/// One pixel residual: (observed - predicted is not needed) the predicted-minus-observed
/// error and its derivatives as (parameter index, d err_u, d err_v).
pub type Sink<'a> = dyn FnMut([f64; 2], &[(usize, f64, f64)]) + 'a;

pub trait Problem {
    fn n_params(&self) -> usize;
    /// Emits every residual; `false` when the parameters are invalid (a point behind a camera).
    fn evaluate(&self, params: &[f64], sink: &mut Sink<'_>) -> bool;
}

pub struct Solution {
    pub params: Vec<f64>,
    /// Sum of squared pixel errors and the number of pixels.
    pub sse: f64,
    pub n_points: usize,
    /// J^T J over the free parameters (in the order of `free`), for standard deviations.
    pub jtj: DMatrix<f64>,
    pub free: Vec<usize>,
    pub iterations: usize,
}

impl Solution {
    /// Standard deviations like `calibrateCameraExtended`: sqrt(diag((J^T J)^-1) * sigma^2)
    /// with sigma^2 = SSE / (2 * points - free parameters); zero for fixed parameters.
    pub fn std_devs(&self, n_params: usize) -> Vec<f64> {
        let mut out = vec![0.0; n_params];
        let dof = 2 * self.n_points as isize - self.free.len() as isize;
        if dof <= 0 {
            return out;
        }
        let sigma2 = self.sse / dof as f64;
        if let Some(inv) = self.jtj.clone().cholesky().map(|c| c.inverse()) {
            for (k, &p) in self.free.iter().enumerate() {
                out[p] = (inv[(k, k)].max(0.0) * sigma2).sqrt();
            }
        }
        out
    }
}

fn accumulate(
    problem: &dyn Problem,
    params: &[f64],
    slot: &[Option<usize>],
    nf: usize,
) -> Option<(DMatrix<f64>, DVector<f64>, f64, usize)> {
    let mut jtj = DMatrix::<f64>::zeros(nf, nf);
    let mut jte = DVector::<f64>::zeros(nf);
    let mut sse = 0.0;
    let mut count = 0;
    let mut local: Vec<(usize, f64, f64)> = Vec::with_capacity(32);
    let ok = problem.evaluate(params, &mut |e, d| {
        sse += e[0] * e[0] + e[1] * e[1];
        count += 1;
        local.clear();
        local.extend(d.iter().filter_map(|&(i, a, b)| slot[i].map(|s| (s, a, b))));
        for &(sa, a0, a1) in &local {
            jte[sa] += a0 * e[0] + a1 * e[1];
            for &(sb, b0, b1) in &local {
                jtj[(sa, sb)] += a0 * b0 + a1 * b1;
            }
        }
    });
    ok.then_some((jtj, jte, sse, count))
}

fn cost(problem: &dyn Problem, params: &[f64]) -> Option<f64> {
    let mut sse = 0.0;
    problem
        .evaluate(params, &mut |e, _| sse += e[0] * e[0] + e[1] * e[1])
        .then_some(sse)
}

/// Minimizes the squared pixel errors over the parameters where `free` is true.
pub fn solve(
    problem: &dyn Problem,
    initial: Vec<f64>,
    free_mask: &[bool],
    max_iterations: usize,
) -> Result<Solution> {
    let n = problem.n_params();
    let free: Vec<usize> = (0..n).filter(|&i| free_mask[i]).collect();
    let mut slot = vec![None; n];
    for (k, &i) in free.iter().enumerate() {
        slot[i] = Some(k);
    }
    let nf = free.len();
    let mut params = initial;
    let (mut jtj, mut jte, mut sse, n_points) = accumulate(problem, &params, &slot, nf)
        .ok_or_else(|| {
            CalibError::Numerical("initial guess puts board points behind the camera".into())
        })?;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        let mut accepted = false;
        for _ in 0..12 {
            let mut m = jtj.clone();
            for k in 0..nf {
                let d = m[(k, k)];
                m[(k, k)] = d + lambda * d.max(1e-12);
            }
            let Some(step) = m.cholesky().map(|c| c.solve(&jte)) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial = params.clone();
            for (k, &i) in free.iter().enumerate() {
                trial[i] -= step[k];
            }
            match cost(problem, &trial) {
                Some(e) if e.is_finite() && e <= sse => {
                    let rel = (sse - e) / sse.max(1e-300);
                    let step_norm = step.norm();
                    params = trial;
                    lambda = (lambda * 0.1).max(1e-15);
                    accepted = true;
                    if rel < 1e-12 || step_norm < 1e-12 {
                        iterations = max_iterations;
                    }
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        let Some(next) = accumulate(problem, &params, &slot, nf) else {
            break;
        };
        (jtj, jte, sse, _) = next;
        if !accepted {
            break;
        }
    }
    Ok(Solution {
        params,
        sse,
        n_points,
        jtj,
        free,
        iterations,
    })
}
