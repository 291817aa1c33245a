//! A small Levenberg–Marquardt engine for reprojection problems. Every residual is a pixel
//! (two components) that depends on a few shared parameters (intrinsics, a stereo pose) and
//! on at most one block of per-view parameters (a board pose). The normal equations are
//! accumulated from sparse rows and solved by the Schur complement on the shared part, so an
//! iteration costs O(views), as in bundle adjustment.

use nalgebra::{DMatrix, DVector, Matrix6, Vector6};

use super::{CalibError, Result};

/// Receives one pixel residual (predicted - observed) and its derivatives as
/// (parameter index, d err_u, d err_v).
pub type Sink<'a> = dyn FnMut([f64; 2], &[(usize, f64, f64)]) + 'a;

pub trait Problem {
    fn n_params(&self) -> usize;
    /// (shared, block): parameters `[0, shared)` are shared; the rest come in blocks of
    /// `block` (6: a pose), and a residual touches at most one block. `block` 0: all shared.
    fn structure(&self) -> (usize, usize);
    /// Emits every residual; `false` when the parameters are invalid (a point behind a camera).
    fn evaluate(&self, params: &[f64], sink: &mut Sink<'_>) -> bool;
    /// Sum of squared residuals (problems may skip the Jacobians here).
    fn cost(&self, params: &[f64]) -> Option<f64> {
        let mut sse = 0.0;
        self.evaluate(params, &mut |e, _| sse += e[0] * e[0] + e[1] * e[1])
            .then_some(sse)
    }
}

#[derive(Debug)]
pub struct Solution {
    pub params: Vec<f64>,
    /// Sum of squared pixel errors and the number of pixels.
    pub sse: f64,
    pub n_points: usize,
    pub iterations: usize,
    /// Like `calibrateCameraExtended`: sqrt(diag((J^T J)^-1) * sigma^2), sigma^2 = SSE /
    /// (2 * points - free parameters); 0 for fixed parameters.
    pub std_devs: Vec<f64>,
}

const B: usize = 6;

/// J^T J and J^T e split into shared (a, g), shared-by-block (b) and block (c, gb) parts.
struct Normal {
    a: DMatrix<f64>,
    g: DVector<f64>,
    b: Vec<DMatrix<f64>>,
    c: Vec<Matrix6<f64>>,
    gb: Vec<Vector6<f64>>,
    sse: f64,
    count: usize,
}

fn accumulate(
    problem: &dyn Problem,
    params: &[f64],
    ns: usize,
    nb: usize,
    free: &[bool],
) -> Option<Normal> {
    let mut n = Normal {
        a: DMatrix::zeros(ns, ns),
        g: DVector::zeros(ns),
        b: vec![DMatrix::zeros(ns, B); nb],
        c: vec![Matrix6::zeros(); nb],
        gb: vec![Vector6::zeros(); nb],
        sse: 0.0,
        count: 0,
    };
    let mut shared: Vec<(usize, f64, f64)> = Vec::with_capacity(32);
    let mut local: Vec<(usize, f64, f64)> = Vec::with_capacity(B);
    let ok = problem.evaluate(params, &mut |e, d| {
        n.sse += e[0] * e[0] + e[1] * e[1];
        n.count += 1;
        shared.clear();
        local.clear();
        let mut blk = usize::MAX;
        for &(i, d0, d1) in d {
            if !free[i] {
                continue;
            }
            if i < ns {
                shared.push((i, d0, d1));
            } else {
                blk = (i - ns) / B;
                local.push(((i - ns) % B, d0, d1));
            }
        }
        for (x, &(i, a0, a1)) in shared.iter().enumerate() {
            n.g[i] += a0 * e[0] + a1 * e[1];
            for &(j, b0, b1) in &shared[x..] {
                let v = a0 * b0 + a1 * b1;
                n.a[(i, j)] += v;
                if i != j {
                    n.a[(j, i)] += v;
                }
            }
        }
        if blk != usize::MAX && blk < nb {
            let (bm, cm, gv) = (&mut n.b[blk], &mut n.c[blk], &mut n.gb[blk]);
            for &(k, a0, a1) in &local {
                gv[k] += a0 * e[0] + a1 * e[1];
                for &(l, b0, b1) in &local {
                    cm[(k, l)] += a0 * b0 + a1 * b1;
                }
                for &(i, s0, s1) in &shared {
                    bm[(i, k)] += s0 * a0 + s1 * a1;
                }
            }
        }
    });
    if !ok {
        return None;
    }
    // Fixed parameters: identity rows so their step is zero.
    for i in 0..ns {
        if !free[i] {
            n.a[(i, i)] = 1.0;
        }
    }
    for (bi, c) in n.c.iter_mut().enumerate() {
        for k in 0..B {
            if !free[ns + bi * B + k] {
                c[(k, k)] = 1.0;
            }
        }
    }
    Some(n)
}

fn damp(d: f64, lambda: f64) -> f64 {
    d + lambda * d.max(1e-12)
}

/// The LM step for damping `lambda`, or `None` when a system is not positive definite.
/// Also returns S^-1 and the blocks' C^-1 (used for covariances when lambda = 0).
#[allow(clippy::type_complexity)]
fn step(
    n: &Normal,
    lambda: f64,
) -> Option<(
    DVector<f64>,
    Vec<Vector6<f64>>,
    DMatrix<f64>,
    Vec<Matrix6<f64>>,
)> {
    let ns = n.a.nrows();
    let mut s = n.a.clone();
    for i in 0..ns {
        s[(i, i)] = damp(n.a[(i, i)], lambda);
    }
    let mut r = n.g.clone();
    let mut cinv = Vec::with_capacity(n.c.len());
    for (bi, c) in n.c.iter().enumerate() {
        let mut cd = *c;
        for k in 0..B {
            cd[(k, k)] = damp(c[(k, k)], lambda);
        }
        let ci = cd.cholesky()?.inverse();
        if ns > 0 {
            let bc = &n.b[bi] * ci;
            s -= &bc * n.b[bi].transpose();
            r -= &bc * n.gb[bi];
        }
        cinv.push(ci);
    }
    let (dg, sinv) = if ns > 0 {
        let ch = s.cholesky()?;
        (ch.solve(&r), ch.inverse())
    } else {
        (DVector::zeros(0), DMatrix::zeros(0, 0))
    };
    let db = cinv
        .iter()
        .enumerate()
        .map(|(bi, ci)| {
            let rhs = if ns > 0 {
                n.gb[bi] - n.b[bi].transpose() * &dg
            } else {
                n.gb[bi]
            };
            ci * rhs
        })
        .collect();
    Some((dg, db, sinv, cinv))
}

fn cost(problem: &dyn Problem, params: &[f64]) -> Option<f64> {
    problem.cost(params)
}

/// Minimizes the squared pixel errors over the parameters where `free` is true.
pub fn solve(
    problem: &dyn Problem,
    initial: Vec<f64>,
    free: &[bool],
    max_iterations: usize,
) -> Result<Solution> {
    let n_params = problem.n_params();
    let (mut ns, blk) = problem.structure();
    if blk == 0 {
        ns = n_params;
    } else if blk != B || !(n_params - ns).is_multiple_of(B) {
        return Err(CalibError::Numerical(
            "unsupported problem structure".into(),
        ));
    }
    let nb = (n_params - ns) / B;
    let mut params = initial;
    let mut normal = accumulate(problem, &params, ns, nb, free).ok_or_else(|| {
        CalibError::Numerical("initial guess puts board points behind the camera".into())
    })?;
    if !normal.sse.is_finite() {
        return Err(CalibError::Numerical(
            "the initial guess gives NaN or infinite reprojection errors (extreme camera matrix or distortion?)".into(),
        ));
    }
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < max_iterations && !converged {
        iterations += 1;
        let mut accepted = false;
        for _ in 0..12 {
            let Some((dg, db, _, _)) = step(&normal, lambda) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial = params.clone();
            let mut norm2 = 0.0;
            for i in 0..ns {
                trial[i] -= dg[i];
                norm2 += dg[i] * dg[i];
            }
            for (bi, d) in db.iter().enumerate() {
                for k in 0..B {
                    trial[ns + bi * B + k] -= d[k];
                    norm2 += d[k] * d[k];
                }
            }
            match cost(problem, &trial) {
                Some(e) if e.is_finite() && e <= normal.sse => {
                    let rel = (normal.sse - e) / normal.sse.max(1e-300);
                    params = trial;
                    lambda = (lambda * 0.1).max(1e-15);
                    accepted = true;
                    converged = rel < 1e-12 || norm2.sqrt() < 1e-12;
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !accepted {
            break;
        }
        match accumulate(problem, &params, ns, nb, free) {
            Some(n) => normal = n,
            None => break,
        }
    }

    // Covariance from the undamped system: shared block S^-1; pose block
    // C^-1 + C^-1 B^T S^-1 B C^-1.
    let n_free = free.iter().filter(|&&f| f).count();
    let mut std_devs = vec![0.0; n_params];
    let dof = 2 * normal.count as isize - n_free as isize;
    if dof > 0 {
        if let Some((_, _, sinv, cinv)) = step(&normal, 0.0) {
            let sigma2 = normal.sse / dof as f64;
            for i in 0..ns {
                if free[i] {
                    std_devs[i] = (sinv[(i, i)].max(0.0) * sigma2).sqrt();
                }
            }
            for (bi, ci) in cinv.iter().enumerate() {
                let var = if ns > 0 {
                    // B C^-1: ns x 6
                    let m = &normal.b[bi] * ci;
                    let extra = m.transpose() * &sinv * &m;
                    ci + Matrix6::from_fn(|r, c| extra[(r, c)])
                } else {
                    *ci
                };
                for k in 0..B {
                    let idx = ns + bi * B + k;
                    if free[idx] {
                        std_devs[idx] = (var[(k, k)].max(0.0) * sigma2).sqrt();
                    }
                }
            }
        }
    }
    Ok(Solution {
        params,
        sse: normal.sse,
        n_points: normal.count,
        iterations,
        std_devs,
    })
}
