//! A small dense Levenberg-Marquardt solver on nalgebra 0.35 (see host/Cargo.toml for
//! why not the `levenberg-marquardt` crate), and the parameter covariance at the
//! optimum.
//!
//! Minimises `0.5 |r(p)|²`. Each iteration solves
//! `(JᵀJ + μ diag(JᵀJ)) δ = -Jᵀr` (Marquardt's scaling, so the damping is invariant to
//! the units of each parameter: pixels, radians, inches), accepts the step when the
//! cost decreases (μ /= 10) and rejects it otherwise (μ *= 10). Stops when the
//! relative cost decrease of an accepted step is below `ftol`, the step is below
//! `xtol` relative to the parameters, the gradient's infinity norm is below `gtol`, or
//! after `max_iterations`.

use nalgebra::{DMatrix, DVector};

/// Stopping rules.
#[derive(Clone, Copy, Debug)]
pub struct LmOptions {
    /// Maximum accepted + rejected iterations.
    pub max_iterations: usize,
    /// Relative cost decrease below which an accepted step ends the run.
    pub ftol: f64,
    /// Relative step size below which the run ends.
    pub xtol: f64,
    /// Gradient infinity norm below which the run ends.
    pub gtol: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 500,
            ftol: 1e-15,
            xtol: 1e-14,
            gtol: 1e-14,
        }
    }
}

/// Why the solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LmStop {
    /// Relative cost decrease below `ftol`.
    CostConverged,
    /// Step below `xtol`.
    StepConverged,
    /// Gradient below `gtol`.
    GradientConverged,
    /// `max_iterations` reached (not converged).
    MaxIterations,
    /// The damping grew without bound: no descent direction could be found.
    Stalled,
}

impl LmStop {
    /// Whether the stop counts as converged.
    pub fn converged(self) -> bool {
        matches!(
            self,
            LmStop::CostConverged | LmStop::StepConverged | LmStop::GradientConverged
        )
    }
}

/// The result of a run.
#[derive(Clone, Debug)]
pub struct LmResult {
    /// Parameters at the optimum.
    pub params: DVector<f64>,
    /// Residuals at the optimum.
    pub residuals: DVector<f64>,
    /// Jacobian at the optimum.
    pub jacobian: DMatrix<f64>,
    /// Iterations done.
    pub iterations: usize,
    /// Why it stopped.
    pub stop: LmStop,
}

/// Runs LM from `p0`. `residuals(p)` returns `None` for parameters outside the
/// model's domain (such a trial step is rejected like a cost increase);
/// `jacobian(p)` returns d r / d p (rows: residuals, columns: parameters). `None`
/// when the start itself is outside the domain.
pub fn levenberg_marquardt<R, J>(
    residuals: R,
    jacobian: J,
    p0: DVector<f64>,
    opts: &LmOptions,
) -> Option<LmResult>
where
    R: Fn(&DVector<f64>) -> Option<DVector<f64>>,
    J: Fn(&DVector<f64>) -> Option<DMatrix<f64>>,
{
    let mut p = p0;
    let mut r = residuals(&p)?;
    let mut jac = jacobian(&p)?;
    let mut cost = r.norm_squared();
    let mut mu = 1e-3;
    let mut stop = LmStop::MaxIterations;
    let mut it = 0;
    let mut a = jac.transpose() * &jac;
    let mut g = jac.transpose() * &r;
    while it < opts.max_iterations {
        it += 1;
        if g.amax() <= opts.gtol {
            stop = LmStop::GradientConverged;
            break;
        }
        let mut damped = a.clone();
        for i in 0..damped.nrows() {
            let d = a[(i, i)].max(1e-300);
            damped[(i, i)] += mu * d;
        }
        let step = damped.cholesky().map(|c| c.solve(&(-&g)));
        let Some(delta) = step else {
            mu *= 10.0;
            if mu > 1e30 {
                stop = LmStop::Stalled;
                break;
            }
            continue;
        };
        let p_new = &p + &delta;
        let trial = residuals(&p_new).map(|rn| (rn.norm_squared(), rn));
        match trial {
            Some((c_new, r_new)) if c_new.is_finite() && c_new <= cost => {
                let rel = (cost - c_new) / cost.max(1e-300);
                let small_step = delta.norm() <= opts.xtol * (p.norm() + opts.xtol);
                p = p_new;
                r = r_new;
                cost = c_new;
                jac = jacobian(&p)?;
                a = jac.transpose() * &jac;
                g = jac.transpose() * &r;
                mu = (mu / 10.0).max(1e-12);
                if rel <= opts.ftol {
                    stop = LmStop::CostConverged;
                    break;
                }
                if small_step {
                    stop = LmStop::StepConverged;
                    break;
                }
            }
            _ => {
                mu *= 10.0;
                if mu > 1e30 {
                    stop = LmStop::Stalled;
                    break;
                }
            }
        }
    }
    Some(LmResult {
        params: p,
        residuals: r,
        jacobian: jac,
        iterations: it,
        stop,
    })
}

/// Standard deviations of the parameters at the optimum: the square roots of the
/// diagonal of `s² (JᵀJ)^-1`, with `s² = |r|² / (m - n)` the residual variance per
/// residual component. `None` when m <= n or JᵀJ is not invertible (a parameter the
/// data does not determine). The columns are scaled to unit norm before inversion so
/// the test is independent of parameter units.
pub fn standard_deviations(jac: &DMatrix<f64>, r: &DVector<f64>) -> Option<DVector<f64>> {
    let (m, n) = jac.shape();
    if m <= n {
        return None;
    }
    let s2 = r.norm_squared() / (m - n) as f64;
    let norms: Vec<f64> = (0..n).map(|j| jac.column(j).norm()).collect();
    if norms.iter().any(|x| x.is_nan() || *x <= 0.0) {
        return None;
    }
    let mut js = jac.clone();
    for (j, s) in norms.iter().enumerate() {
        js.column_mut(j).unscale_mut(*s);
    }
    let a = js.transpose() * js;
    let inv = a.cholesky()?.inverse();
    let sd = DVector::from_iterator(
        n,
        (0..n).map(|j| (s2 * inv[(j, j)]).max(0.0).sqrt() / norms[j]),
    );
    sd.iter().all(|x| x.is_finite()).then_some(sd)
}

/// Condition number (largest / smallest singular value) of the column-scaled Jacobian:
/// how well the data separates the parameters. Above ~1e8 some combination of
/// parameters is not determined by the data.
pub fn scaled_condition_number(jac: &DMatrix<f64>) -> f64 {
    let n = jac.ncols();
    let mut js = jac.clone();
    for j in 0..n {
        let s = js.column(j).norm();
        if s > 0.0 {
            js.column_mut(j).unscale_mut(s);
        }
    }
    let sv = js.singular_values();
    let min = sv.min();
    if min > 0.0 {
        sv.max() / min
    } else {
        f64::INFINITY
    }
}
