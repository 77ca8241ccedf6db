//! Least-squares fit of F(v, u) = o0 + o1 v + ... + o4 v^4 + (c0 + c1 v + c2 v^2) u.
//!
//! The columns of the design matrix (1, v, ..., v^4, u, uv, uv^2) span many orders of
//! magnitude (v^4 reaches 8e5 at 30 m/s), so both solvers work on columns scaled to unit
//! root-mean-square and scale back. Unconstrained: Householder QR of the scaled matrix, then a
//! triangular solve (no normal equations). Constrained (every coefficient >= 0 and every
//! fitted rate >= a floor): the convex QP min |X c - f|^2 / n on Clarabel.

use clarabel::solver::{DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

use crate::error::{EcoError, Result};
use crate::sparse::{ClarabelSettings, Triplets};

/// Number of coefficients: o0..o4, c0..c2.
pub const N_COEF: usize = 8;

/// The regressors of one sample.
#[inline]
pub fn basis(v: f64, u: f64) -> [f64; N_COEF] {
    let (v2, v3) = (v * v, v * v * v);
    [1.0, v, v2, v3, v2 * v2, u, u * v, u * v2]
}

/// Outcome of a constrained fit's QP.
#[derive(Debug, Clone, PartialEq)]
pub struct QpOutcome {
    /// Clarabel's status, e.g. `Solved`.
    pub status: String,
    /// Whether Clarabel reached its tolerance (`Solved` or `AlmostSolved`).
    pub converged: bool,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Scaled design matrix and the column scales.
fn design(samples: &[(f64, f64, f64)]) -> (DMatrix<f64>, [f64; N_COEF]) {
    let n = samples.len();
    let mut x = DMatrix::<f64>::zeros(n, N_COEF);
    for (r, &(v, u, _)) in samples.iter().enumerate() {
        for (k, phi) in basis(v, u).into_iter().enumerate() {
            x[(r, k)] = phi;
        }
    }
    let mut scale = [1.0; N_COEF];
    for k in 0..N_COEF {
        let rms = (x.column(k).norm_squared() / n as f64).sqrt();
        if rms > 0.0 {
            scale[k] = rms;
            x.column_mut(k).scale_mut(1.0 / rms);
        }
    }
    (x, scale)
}

fn check(samples: &[(f64, f64, f64)]) -> Result<()> {
    if samples.len() < N_COEF {
        return Err(EcoError::param(
            "fit.samples",
            format!("{} samples cannot determine {N_COEF} coefficients", samples.len()),
        ));
    }
    if samples.iter().any(|(v, u, f)| !(v.is_finite() && u.is_finite() && f.is_finite())) {
        return Err(EcoError::param("fit.samples", "every (v, u, rate) must be finite"));
    }
    Ok(())
}

/// Unconstrained least squares over (v, u, rate) samples: [o0..o4, c0..c2].
pub fn fit_unconstrained(samples: &[(f64, f64, f64)]) -> Result<[f64; N_COEF]> {
    check(samples)?;
    let (x, scale) = design(samples);
    let f = DVector::from_iterator(samples.len(), samples.iter().map(|s| s.2));
    let qr = x.qr();
    let r = qr.r();
    let rhs = qr.q().transpose() * f;
    let smallest = (0..N_COEF).map(|k| r[(k, k)].abs()).fold(f64::INFINITY, f64::min);
    let largest = (0..N_COEF).map(|k| r[(k, k)].abs()).fold(0.0, f64::max);
    if smallest.is_nan() || smallest <= 1e-12 * largest {
        return Err(EcoError::param(
            "fit.samples",
            "the samples do not determine the coefficients (too few distinct speeds or tractions)",
        ));
    }
    let d = r.solve_upper_triangular(&rhs).ok_or_else(|| EcoError::Solver("singular least-squares system".into()))?;
    Ok(std::array::from_fn(|k| d[k] / scale[k]))
}

/// Least squares with every coefficient >= 0 and every fitted rate >= `floor` (ml/s), as a QP
/// on Clarabel. Coefficients within the solver's tolerance of zero are returned as 0.
pub fn fit_constrained(
    samples: &[(f64, f64, f64)],
    floor: f64,
    settings: &ClarabelSettings,
) -> Result<([f64; N_COEF], QpOutcome)> {
    check(samples)?;
    settings.validate()?;
    crate::error::finite("fit.floor", floor)?;
    let n = samples.len();
    let (x, scale) = design(samples);
    let f = DVector::from_iterator(n, samples.iter().map(|s| s.2));
    // Objective |X d - f|^2 / n = d' (X'X / n) d - 2 (X'f / n)' d + const; Clarabel minimises
    // d' P d / 2 + q' d, so P = 2 X'X / n, q = -2 X'f / n.
    let g = x.transpose() * &x * (2.0 / n as f64);
    let q: Vec<f64> = (x.transpose() * &f * (-2.0 / n as f64)).iter().copied().collect();
    let mut p = Triplets::new(N_COEF, N_COEF);
    for c in 0..N_COEF {
        for r in 0..=c {
            p.push(r, c, g[(r, c)]);
        }
    }
    // A d + s = b, s >= 0: rows 0..8 give d >= 0; rows 8.. give X d >= floor.
    let mut a = Triplets::new(N_COEF + n, N_COEF);
    for k in 0..N_COEF {
        a.push(k, k, -1.0);
    }
    for r in 0..n {
        for k in 0..N_COEF {
            a.push(N_COEF + r, k, -x[(r, k)]);
        }
    }
    let mut b = vec![0.0; N_COEF + n];
    b[N_COEF..].iter_mut().for_each(|x| *x = -floor);
    let (pm, _) = p.to_csc();
    let (am, _) = a.to_csc();
    let cones: Vec<SupportedConeT<f64>> = vec![NonnegativeConeT(N_COEF + n)];
    let mut solver = DefaultSolver::new(&pm, &q, &am, &b, &cones, settings.to_clarabel())
        .map_err(|e| EcoError::Solver(format!("constrained fit set-up: {e:?}")))?;
    solver.solve();
    let sol = &solver.solution;
    let converged = matches!(sol.status, SolverStatus::Solved | SolverStatus::AlmostSolved);
    if !converged && matches!(sol.status, SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible) {
        return Err(EcoError::Solver(format!("constrained fit: the constraints cannot be met ({:?})", sol.status)));
    }
    if sol.x.iter().any(|v| !v.is_finite()) {
        return Err(EcoError::Solver(format!("constrained fit: no finite solution ({:?})", sol.status)));
    }
    let active: Vec<usize> = (0..N_COEF + n).filter(|&i| sol.z[i] > sol.s[i]).collect();
    let d = polish(&x, &f, floor, &active).unwrap_or_else(|| DVector::from_column_slice(&sol.x));
    let coef = std::array::from_fn(|k| (d[k] / scale[k]).max(0.0));
    Ok((coef, QpOutcome { status: format!("{:?}", sol.status), converged, iterations: sol.iterations }))
}

/// The exact optimum on the interior-point solution's active set: the equality-constrained
/// least squares (active bounds d_k = 0, active floors X_r d = floor) solved from its KKT
/// system, kept only if it is feasible and its multipliers are >= 0 (so it is the QP's exact
/// solution); otherwise `None` and the interior-point solution stands.
fn polish(x: &DMatrix<f64>, f: &DVector<f64>, floor: f64, active: &[usize]) -> Option<DVector<f64>> {
    let n = x.nrows();
    let m = active.len();
    if m > N_COEF {
        return None;
    }
    let dim = N_COEF + m;
    let mut k = DMatrix::<f64>::zeros(dim, dim);
    let mut rhs = DVector::<f64>::zeros(dim);
    let g = x.transpose() * x;
    let xf = x.transpose() * f;
    k.view_mut((0, 0), (N_COEF, N_COEF)).copy_from(&g);
    rhs.rows_mut(0, N_COEF).copy_from(&xf);
    for (j, &i) in active.iter().enumerate() {
        let row: Vec<f64> = if i < N_COEF {
            (0..N_COEF).map(|c| if c == i { 1.0 } else { 0.0 }).collect()
        } else {
            (0..N_COEF).map(|c| x[(i - N_COEF, c)]).collect()
        };
        for c in 0..N_COEF {
            k[(N_COEF + j, c)] = row[c];
            k[(c, N_COEF + j)] = -row[c];
        }
        rhs[N_COEF + j] = if i < N_COEF { 0.0 } else { floor };
    }
    // Stationarity G d - A' lambda = X' f, with lambda >= 0 for A d >= b.
    let sol = k.lu().solve(&rhs)?;
    let d = sol.rows(0, N_COEF).into_owned();
    let tol = 1e-9;
    let feasible =
        d.iter().all(|&v| v >= -tol) && (0..n).all(|r| x.row(r).dot(&d.transpose()) >= floor - tol * floor.max(1.0));
    let dual_ok = (0..m).all(|j| sol[N_COEF + j] >= -1e-9 * (1.0 + xf.amax()));
    (feasible && dual_ok && d.iter().all(|v| v.is_finite())).then_some(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn synthetic(coef: [f64; N_COEF]) -> Vec<(f64, f64, f64)> {
        let mut s = Vec::new();
        for i in 0..40 {
            for j in 0..10 {
                let (v, u) = (i as f64 * 0.75, 0.05 + j as f64 * 0.2);
                let f: f64 = basis(v, u).iter().zip(coef).map(|(p, c)| p * c).sum();
                s.push((v, u, f));
            }
        }
        s
    }

    #[test]
    fn exact_data_is_recovered() {
        let coef = [0.3, 9e-3, -2e-4, 3e-6, 7e-8, 0.17, 0.36, 2.4e-4];
        let c = fit_unconstrained(&synthetic(coef)).unwrap();
        for k in 0..N_COEF {
            assert!((c[k] - coef[k]).abs() <= 1e-9 * coef[k].abs().max(1e-3), "{k}: {} vs {}", c[k], coef[k]);
        }
        // Feasible truth: the constrained fit finds it too.
        let coef = [0.3, 9e-3, 2e-4, 3e-6, 7e-8, 0.17, 0.36, 2.4e-4];
        let (c, out) = fit_constrained(&synthetic(coef), 0.058, &ClarabelSettings::default()).unwrap();
        assert!(out.converged, "{out:?}");
        for k in 0..N_COEF {
            assert!((c[k] - coef[k]).abs() <= 1e-5 * coef[k].abs().max(1e-2), "{k}: {} vs {}", c[k], coef[k]);
        }
    }

    #[test]
    fn too_few_samples_is_an_error() {
        let s = vec![(1.0, 1.0, 1.0); 5];
        assert!(fit_unconstrained(&s).unwrap_err().to_string().contains("fit.samples"));
        let s = vec![(1.0, 1.0, 1.0); 50];
        assert!(fit_unconstrained(&s).unwrap_err().to_string().contains("do not determine"));
    }
}
