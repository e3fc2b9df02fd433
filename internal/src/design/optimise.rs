//! Structural parameters for a requirement (seed sec. 5.1, Table 2): Levenberg-Marquardt
//! as the seed does, here `calib::refine::levenberg_marquardt` (our small dense LM on
//! nalgebra 0.35; its closure API takes any residual vector and Jacobian, so it fits
//! as is; the `levenberg-marquardt` crate would need nalgebra 0.34, see
//! host/Cargo.toml).
//!
//! The seed does not print its objective. Ours is a least-squares problem whose zero
//! set is the feasible set, plus a weak pull towards the start (so the answer is the
//! nearest feasible design, not an arbitrary one) and an optional pull towards a small
//! prism:
//!
//! ```text
//!  r_1 = max(0, m - d_l)                 strip no longer than J1J4      (mm)
//!  r_2 = max(0, U_r + m)                 strip below J1J4 side         (mm)
//!  r_3 = max(0, D_w + m)                 strip above J2J3 side         (mm)
//!  r_4 = max(0, |F_c2| - (r - m))        prism enters the coupling     (mm)
//!  r_5 = max(0, F_m - (r - m))           end face does not occlude     (mm)
//!  r_6 = max(0, n_min P + m - visible)   at least n_min teeth of pitch P (mm)
//!  r_7.. = w (p_i - p0_i) / s_i          s_i = 10 mm or 1 deg          (mm-equivalent)
//!  r_.. = c (H1, H2, L3, L4)             only with compact weight c > 0 (mm)
//! ```
//!
//! Squared hinges are continuously differentiable, so LM with a central-difference
//! Jacobian behaves; the margin m (mm) keeps the optimum strictly inside the
//! constraints despite the pull terms, which leave a violation of order w² of the
//! margin at most. Steps that leave the model's domain (a ray missing its surface, a
//! parameter out of range) are rejected by the solver like a cost increase.

use super::model::{Evaluation, evaluate};
use super::sensitivity::Steps;
use super::{DesignError, Param, Requirement, Structure};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use threadcam_host::calib::refine::{LmOptions, LmStop, levenberg_marquardt};

/// Options of the search.
#[derive(Clone, Debug, Serialize)]
pub struct OptimiseOptions {
    /// The parameters LM may move (the others stay at the start).
    pub free: Vec<Param>,
    /// Constraint margin m, mm.
    pub margin: f64,
    /// Weight w of the pull towards the start.
    pub pull: f64,
    /// Weight c of the prism-size terms (0: off). Without bounds on the parameters it
    /// degenerates (d1 -> 0, gamma -> 90 deg when both are free).
    pub compact: f64,
    /// Jacobian steps.
    pub steps: Steps,
    /// Maximum LM iterations.
    pub max_iterations: usize,
}

impl Default for OptimiseOptions {
    fn default() -> Self {
        OptimiseOptions {
            free: vec![Param::H, Param::L, Param::Phi, Param::D1, Param::Gamma],
            margin: 0.5,
            pull: 0.01,
            compact: 0.0,
            steps: Steps::default(),
            max_iterations: 5000,
        }
    }
}

/// What the search did.
#[derive(Clone, Debug, Serialize)]
pub struct OptimiseReport {
    /// The options.
    pub options: OptimiseOptions,
    /// The model at the start.
    pub start: Evaluation,
    /// The model at the result.
    pub result: Evaluation,
    /// LM iterations.
    pub iterations: usize,
    /// Why LM stopped.
    pub stop: LmStop,
    /// Sum of squared constraint residuals r_1..r_6 at the result, mm².
    pub violation: f64,
    /// Whether every constraint and the tooth count hold at the result.
    pub feasible: bool,
}

fn scale(p: Param) -> f64 {
    if p.is_angle() { 1.0 } else { 10.0 }
}

/// The constraint residuals r_1..r_6 of an evaluation.
fn violations(e: &Evaluation, m: f64) -> [f64; 6] {
    let c = &e.constraints;
    let r = e.structure.r;
    let need = e.requirement.min_teeth * e.requirement.pitch + m;
    [
        (m - c.d_l.value).max(0.0),
        (c.u_r.value + m).max(0.0),
        (c.d_w.value + m).max(0.0),
        (c.f_c2.value - (r - m)).max(0.0),
        (c.f_i2.value - (r - m)).max(0.0),
        (need - e.strip.visible).max(0.0),
    ]
}

fn check_options(o: &OptimiseOptions) -> Result<(), DesignError> {
    let bad = |name, value, reason| {
        Err(DesignError::InvalidRequirement {
            name,
            value,
            reason,
        })
    };
    if o.free.is_empty() {
        return bad("free", 0.0, "at least one parameter must be free");
    }
    if !(o.margin.is_finite() && o.margin >= 0.0) {
        return bad("margin", o.margin, "must be >= 0 mm");
    }
    if !(o.pull.is_finite() && o.pull >= 0.0) {
        return bad("pull", o.pull, "must be >= 0");
    }
    if !(o.compact.is_finite() && o.compact >= 0.0) {
        return bad("compact", o.compact, "must be >= 0");
    }
    if !(o.steps.mm > 0.0 && o.steps.deg > 0.0) {
        return bad("step", o.steps.mm.min(o.steps.deg), "must be > 0");
    }
    Ok(())
}

/// Runs LM from `start` for `req`.
pub fn optimise(
    start: &Structure,
    req: &Requirement,
    opts: &OptimiseOptions,
) -> Result<OptimiseReport, DesignError> {
    check_options(opts)?;
    let first = evaluate(start, req)?;
    let free = opts.free.clone();
    let p0 = DVector::from_iterator(free.len(), free.iter().map(|&p| start.get(p)));
    let structure_at = |x: &DVector<f64>| {
        let mut s = *start;
        for (i, &p) in free.iter().enumerate() {
            s.set(p, x[i]);
        }
        s
    };
    let residuals = |x: &DVector<f64>| -> Option<DVector<f64>> {
        let e = evaluate(&structure_at(x), req).ok()?;
        let mut r: Vec<f64> = violations(&e, opts.margin).to_vec();
        for (i, &p) in free.iter().enumerate() {
            r.push(opts.pull * (x[i] - p0[i]) / scale(p));
        }
        if opts.compact > 0.0 {
            let im = &e.imaging;
            r.extend([im.h1, im.h2, im.l3, im.l4].map(|v| opts.compact * v));
        }
        Some(DVector::from_vec(r))
    };
    let jacobian = |x: &DVector<f64>| -> Option<DMatrix<f64>> {
        let r0 = residuals(x)?;
        let mut j = DMatrix::zeros(r0.len(), x.len());
        for (i, &p) in free.iter().enumerate() {
            let dh = opts.steps.of(p);
            let mut xp = x.clone();
            xp[i] += dh;
            let mut xm = x.clone();
            xm[i] -= dh;
            // Central where both sides are in the domain, else one-sided.
            let col = match (residuals(&xp), residuals(&xm)) {
                (Some(a), Some(b)) => (a - b) / (2.0 * dh),
                (Some(a), None) => (a - &r0) / dh,
                (None, Some(b)) => (&r0 - b) / dh,
                (None, None) => return None,
            };
            j.set_column(i, &col);
        }
        Some(j)
    };
    let lm = levenberg_marquardt(
        residuals,
        jacobian,
        p0.clone(),
        // Tolerances looser than the calibration's: the pull terms are 1e-4 of the
        // hinges' curvature, and at 1e-15 LM spends hundreds of iterations on digits
        // of the pull that no design needs.
        &LmOptions {
            max_iterations: opts.max_iterations,
            ftol: 1e-10,
            xtol: 1e-10,
            gtol: 1e-14,
        },
    )
    .ok_or_else(|| DesignError::CannotStart("the start is outside the model's domain".into()))?;
    let result = evaluate(&structure_at(&lm.params), req)?;
    let violation = violations(&result, 0.0).iter().map(|v| v * v).sum();
    Ok(OptimiseReport {
        options: opts.clone(),
        start: first,
        feasible: result.feasible(),
        result,
        iterations: lm.iterations,
        stop: lm.stop,
        violation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sec. 3.3 defaults with the camera 150 mm below the axis fail three ways
    /// (D_w, F_I2 and no teeth in view). LM moves h, l, phi, d1, gamma to a design that
    /// satisfies everything, with margin; the fixed parameters stay.
    #[test]
    fn three_violations_are_repaired() {
        let req = Requirement::default();
        let mut s = Structure::SEED_DEFAULT;
        s.h = 150.0;
        let rep = optimise(&s, &req, &OptimiseOptions::default()).unwrap();
        let c = &rep.start.constraints;
        assert!(!c.d_w.ok && !c.f_i2.ok && !rep.start.strip.teeth_ok);
        assert!(rep.feasible, "{:?}", rep.result.constraints);
        assert!(rep.stop.converged(), "{:?}", rep.stop);
        let c = &rep.result.constraints;
        assert!(c.d_w.value < -0.49 && c.f_i2.value < s.r - 0.49 && c.d_l.value > 0.49);
        assert!(rep.result.strip.whole_teeth >= 11);
        // f, Sx, Sy, r, dz are not free: unchanged.
        let (a, b) = (rep.start.structure, rep.result.structure);
        assert_eq!((a.f, a.sx, a.sy, a.r, a.dz), (b.f, b.sx, b.sy, b.r, b.dz));
    }

    /// Fig. 4 (c) (gamma = 20 deg) shows 8 teeth of 3.175 mm; the requirement asks for
    /// 11. LM widens the fan / lengthens the path until 11 fit inside the FoV.
    #[test]
    fn fig4c_reaches_eleven_teeth() {
        let req = Requirement::default();
        let rep = optimise(&Structure::FIG4C, &req, &OptimiseOptions::default()).unwrap();
        assert!(rep.start.strip.whole_teeth < 11);
        assert!(
            rep.feasible,
            "{:?} {:?}",
            rep.result.constraints, rep.result.strip
        );
        assert!(rep.result.strip.whole_teeth >= 11);
        assert!(rep.stop.converged(), "{:?}", rep.stop);
    }

    /// A small coupling (the seed's 2-7/8in tubing, r about 36.5 mm) from the sec. 3.3
    /// defaults, with the camera optics free too.
    #[test]
    fn small_coupling_from_defaults() {
        let mut s = Structure::SEED_DEFAULT;
        s.r = 36.5;
        let req = Requirement::default();
        let start = evaluate(&s, &req).unwrap();
        assert!(!start.feasible());
        let opts = OptimiseOptions::default();
        let rep = optimise(&s, &req, &opts).unwrap();
        assert!(
            rep.feasible,
            "{:?} {:?}",
            rep.result.constraints, rep.result.strip
        );
    }

    #[test]
    fn a_feasible_start_stays_put() {
        let req = Requirement::default();
        let opts = OptimiseOptions {
            margin: 0.0,
            ..OptimiseOptions::default()
        };
        let rep = optimise(&Structure::SEED_DEFAULT, &req, &opts).unwrap();
        assert!(rep.feasible);
        let (a, b) = (rep.start.structure, rep.result.structure);
        assert!((a.h - b.h).abs() < 1e-6 && (a.gamma - b.gamma).abs() < 1e-6);
    }

    #[test]
    fn bad_options_are_typed_errors() {
        let req = Requirement::default();
        let mut o = OptimiseOptions::default();
        o.free.clear();
        assert!(optimise(&Structure::FIG4A, &req, &o).is_err());
        let mut o = OptimiseOptions::default();
        o.margin = -1.0;
        assert!(optimise(&Structure::FIG4A, &req, &o).is_err());
    }
}
