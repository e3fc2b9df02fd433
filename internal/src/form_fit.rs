//! The whole-profile fit of one side: the API 5B round-thread form, as a curve, fitted
//! to every point of the side's profile by orthogonal distance, or by distance in the
//! image (Levenberg-Marquardt).
//!
//! The apex analysis ([`super::parameters`]) uses only the points near each crest and
//! root apex, about a fifth of the profile, and fits a free circle to each: with the
//! stripe's speckle scatter (about 30 um a point radially) its crest and root lines
//! scatter by several micrometres. Here every point counts, flanks included, and the
//! form has the few parameters API 5B gives it (seed 001 sec. 5.3 quotes API 5B for
//! the definitions; the form is API 5B's 8-round thread: 60 deg symmetric flanks,
//! crest and root rounded by arcs tangent to the flanks):
//!
//! ```text
//!  s = r - (a + b u)        depth below the crest line (radial, ⟂ axis), mm
//!  x = u - u0 - P n         axial offset from the nearest crest bisector, |x| <= P/2
//!
//!  s ▲  root arc, radius rho_r, apex at s = h
//!  h ┤ ─╮                 ╭─
//!    │   ╲   flank       ╱        flank: s = -S_c + k |x|   (k = cot of the half angle)
//!    │    ╲ s = -S_c+k|x╱         sharp-V height H = k P / 2 = h + S_c + S_r
//!  0 ┤     ╰────────────╯        crest arc, radius rho_c, apex at s = 0
//!    └───────────┼─────────► x   rho = S / (sqrt(1 + k²) - 1)  (tangent to the flanks)
//!               x = 0
//! ```
//!
//! Parameters (7 a side): `u0` (a crest bisector), `P`, `a`, `b` (the crest line
//! `r = a + b u`), `h` (the tooth height: root apex line minus crest apex line,
//! radially), `S_c` (the crest truncation: it sets `rho_c`; `S_r` follows from `H`),
//! and `k` (the flank slope `ds/d|x|`: the flank angle is fitted, not assumed). The
//! residual of a point is its signed distance from the curve in the `(x, s)` plane
//! (or in the image: "Residuals" below).
//! That plane is `(u, r)` sheared by the slope `b`, so a flank point's distance there
//! differs from its distance in `(u, r)` by about `± k b / (1 + k²)` (1.4 % at 1:16,
//! opposite on the two flanks): a weighting of the points, not a bias (the model is
//! exact in `(x, s)`).
//!
//! # Residuals
//!
//! Without an image metric the residual is the orthogonal distance in mm. Steger's
//! centres err along the stripe's *image* normal, which the rig's 4x radial
//! foreshortening turns into a direction that is not the curve's normal in mm: the
//! error's part along the curve then adds `kappa e_t² / 2` to the distance at the
//! arcs (errors-in-variables), always outwards. On the renderer's exact points moved
//! along their image normals (`fit_bias` with `SIGMA_PX`, frame 11, 100 trials, rho
//! 0.7) the tooth height comes out +3.8 +- 0.5 um long at 0.15 px and +12.4 +- 1.0 um
//! at 0.3 px.
//!
//! With each point's image metric `G = JᵀJ` (`J = d pixel / d(u, r)`,
//! [`super::reconstruct::RealPoint::px_per_mm`], which the pipeline fills for Steger's
//! centres) the residual is the distance in the image instead: the foot point
//! minimises `(p - c)ᵀ G (p - c)` (Gauss-Newton from the radial foot), which for an
//! error along the image normal is the error itself, with no curvature term. The same
//! trials: +0.3 +- 0.4 um and -0.8 +- 1.0 um, with a smaller scatter (tooth height sd
//! 4.44 against 4.60 um, taper 0.25 against 0.28 mm/m). On the images the orthogonal
//! fit's bias had been offset by the profile's tight outlier cut, which shortens the
//! tooth height ([`super::parameters::ProfileOptions::form_outlier_mm`]); the two are
//! changed together. The residuals are in px, scaled by the side's median radial mm per
//! px so that the rejection limits and the RMS keep their meaning in mm (the caller
//! gives that scale, [`radial_mm_per_px`]). (Rerun on the code of 2026-12-14, the
//! 0.3 px trials give +1.25 +- 0.98 um in the image metric.)
//!
//! The device's column centroids err along the image columns instead. Their metric
//! weighs the image's row direction 100 times (`parameters::ImageErrors::Columns`), so
//! a point's foot stays on its column and the residual is the column distance. Exact
//! points moved along their columns by 0.3 px (`fit_bias` with `COLUMN=1`): +15.9 um in
//! mm, +1.8 um in the image's own metric, +0.12 um in the column metric.
//!
//! # The form's shear: a departure from API 5B to note
//!
//! The form is added radially to the cone (`r = a + b u + d(x)`), as the simulator's
//! renderer builds its thread (hil-sim `internal/thread.rs`). The flanks are then
//! sheared by the taper: their slopes are `k + b` and `b - k`, half angles 30 deg
//! `∓ 0.45 deg` at 1:16: the bisector tilts by about `b / (1 + k²)`. API 5B (as
//! recalled, not checked against the standard) and the renderer's own doc put the
//! bisector perpendicular to the axis. The renderer and this fit agree with each
//! other, so the sweep cannot show the difference; on a real part the fit would see
//! flanks 0.45 deg off its model. Changing both to the API convention is an open
//! item.
//!
//! # Outliers and uncertainty
//!
//! A first fit, then the points farther than `max(4.5 robust sigmas, 15 um)` from
//! the curve are dropped once and the fit is repeated. The standard errors are those
//! of least squares, `s² (JᵀJ)⁻¹`, inflated for the correlation of neighbouring
//! points' errors (speckle grains span neighbouring stripe columns) by
//! [`super::correlated::variance_factor`] of the residuals in `u` order.

use super::correlated::variance_factor;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use threadcam_host::calib::refine::{LmOptions, levenberg_marquardt};
use threadcam_host::stats::{MAD_TO_SIGMA, kept, median};

/// A point's image metric in the side's `(u, r)` (px² per mm²: `g11, g12, g22`, the
/// Gram matrix of `d pixel / d(u, r)`).
pub type Metric = [f64; 3];

/// Gauss-Newton steps for a point's foot on the curve in the image metric ...
const MAX_FOOT_ITERATIONS: usize = 12;

/// ... each at most this far along the axis (mm), so that the foot stays on the
/// point's own flank or arc.
const MAX_FOOT_STEP_MM: f64 = 0.05;

/// Points farther than this many robust sigmas from the first fit are dropped.
pub const REJECT_SIGMAS: f64 = 4.5;

/// ... or than this distance (mm), whichever is larger.
pub const REJECT_MIN_MM: f64 = 0.015;

/// Index of each parameter in the fit vector.
mod ix {
    pub const U0: usize = 0;
    pub const P: usize = 1;
    pub const A: usize = 2;
    pub const B: usize = 3;
    pub const H: usize = 4;
    pub const SC: usize = 5;
    pub const K: usize = 6;
    pub const N: usize = 7;
}

/// The form of one side: a start for the fit, and its result.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Form {
    /// Axial position of a crest bisector (mm).
    pub u0_mm: f64,
    /// Pitch (mm).
    pub pitch_mm: f64,
    /// Crest apex line `r = a + b u`: intercept (mm).
    pub crest_intercept_mm: f64,
    /// ... and slope (mm/mm).
    pub slope: f64,
    /// Tooth height (mm): root apex line minus crest apex line, radially.
    pub tooth_height_mm: f64,
    /// Crest truncation from the sharp V (mm).
    pub crest_trunc_mm: f64,
    /// Flank slope `ds/d|x|` (cot of the flank half angle; sqrt 3 for 60 deg).
    pub flank_slope: f64,
}

impl Form {
    fn to_vec(self) -> DVector<f64> {
        DVector::from_vec(vec![
            self.u0_mm,
            self.pitch_mm,
            self.crest_intercept_mm,
            self.slope,
            self.tooth_height_mm,
            self.crest_trunc_mm,
            self.flank_slope,
        ])
    }

    fn from_vec(p: &DVector<f64>) -> Form {
        Form {
            u0_mm: p[ix::U0],
            pitch_mm: p[ix::P],
            crest_intercept_mm: p[ix::A],
            slope: p[ix::B],
            tooth_height_mm: p[ix::H],
            crest_trunc_mm: p[ix::SC],
            flank_slope: p[ix::K],
        }
    }

    /// Root truncation `H - h - S_c` (mm).
    pub fn root_trunc_mm(&self) -> f64 {
        0.5 * self.flank_slope * self.pitch_mm - self.tooth_height_mm - self.crest_trunc_mm
    }

    /// Included flank angle (deg): twice the half angle `atan(1 / k)`.
    pub fn included_angle_deg(&self) -> f64 {
        2.0 * (1.0 / self.flank_slope).atan().to_degrees()
    }

    /// Root apex line intercept `a + h` (mm).
    pub fn root_intercept_mm(&self) -> f64 {
        self.crest_intercept_mm + self.tooth_height_mm
    }

    /// The curve's geometry, or `None` outside the form's domain (non-positive
    /// truncations, no straight flank left between the arcs).
    fn curve(&self) -> Option<Curve> {
        let (p, h, sc, k) = (
            self.pitch_mm,
            self.tooth_height_mm,
            self.crest_trunc_mm,
            self.flank_slope,
        );
        let sr = self.root_trunc_mm();
        let ok = [p, h, sc, sr, k].iter().all(|v| v.is_finite() && *v > 0.0);
        if !ok {
            return None;
        }
        let l = k.hypot(1.0);
        let (rho_c, rho_r) = (sc / (l - 1.0), sr / (l - 1.0));
        // Tangent points: crest at x = rho_c k / L, root at P/2 - rho_r k / L.
        let (xc, xr) = (rho_c * k / l, 0.5 * p - rho_r * k / l);
        (xc < xr).then_some(Curve {
            half: 0.5 * p,
            h,
            k,
            sc,
            rho_c,
            rho_r,
            xc,
            xr,
        })
    }

    /// The form's radius (mm) at axial `u`: `a + b u` plus the curve's depth.
    pub fn radius(&self, u: f64) -> Option<f64> {
        let c = self.curve()?;
        let t = (u - self.u0_mm) / self.pitch_mm;
        let x = ((t - t.round()) * self.pitch_mm).abs();
        Some(self.crest_intercept_mm + self.slope * u + c.depth(x))
    }

    /// Signed orthogonal distance (mm) of the axis-frame point `(u, r)` from the
    /// curve: positive beyond it (larger `s` than the curve at the same `x`).
    pub fn distance(&self, u: f64, r: f64) -> Option<f64> {
        self.curve().map(|c| self.distance_on(&c, u, r))
    }

    /// The form's radius and its slope `dr/du` at axial `v`.
    fn radius_and_slope(&self, c: &Curve, v: f64) -> (f64, f64) {
        let p = self.pitch_mm;
        let t = (v - self.u0_mm) / p;
        let xs = (t - t.round()) * p;
        let x = xs.abs();
        let slope = if x <= c.xc {
            x / (c.rho_c * c.rho_c - x * x).max(1e-18).sqrt()
        } else if x >= c.xr {
            let d = c.half - x;
            d / (c.rho_r * c.rho_r - d * d).max(1e-18).sqrt()
        } else {
            c.k
        };
        (
            self.crest_intercept_mm + self.slope * v + c.depth(x),
            self.slope + slope.copysign(xs),
        )
    }

    /// Signed distance of `(u, r)` from the curve in the image's metric `g` at the
    /// point (module doc, "Residuals"), px: Gauss-Newton on the foot point from the
    /// radial foot, signed as [`Form::distance`].
    fn metric_distance_on(&self, c: &Curve, u: f64, r: f64, g: &Metric) -> f64 {
        // G = LᵀL, L upper triangular: |L (du, dr)| is the image distance.
        let l11 = g[0].max(1e-300).sqrt();
        let l12 = g[1] / l11;
        let l22 = (g[2] - l12 * l12).max(0.0).sqrt();
        let image = |du: f64, dr: f64| (l11 * du + l12 * dr, l22 * dr);
        let mut v = u;
        for _ in 0..MAX_FOOT_ITERATIONS {
            let (rv, dv) = self.radius_and_slope(c, v);
            let (p1, p2) = image(u - v, r - rv);
            let (j1, j2) = image(-1.0, -dv);
            let den = j1 * j1 + j2 * j2;
            if den.is_nan() || den <= 0.0 {
                break;
            }
            let step = (-(j1 * p1 + j2 * p2) / den).clamp(-MAX_FOOT_STEP_MM, MAX_FOOT_STEP_MM);
            v += step;
            if step.abs() < 1e-12 {
                break;
            }
        }
        let (rv, _) = self.radius_and_slope(c, v);
        let (p1, p2) = image(u - v, r - rv);
        let d = p1.hypot(p2);
        let (r_at_u, _) = self.radius_and_slope(c, u);
        if r >= r_at_u { d } else { -d }
    }

    fn distance_on(&self, c: &Curve, u: f64, r: f64) -> f64 {
        let p = self.pitch_mm;
        let t = (u - self.u0_mm) / p;
        let x = (t - t.round()) * p;
        let s = r - self.crest_intercept_mm - self.slope * u;
        c.signed_distance(x.abs(), s)
    }
}

/// The form's curve over half a period, `0 <= x <= P/2` (module doc).
#[derive(Clone, Copy, Debug)]
struct Curve {
    half: f64,
    h: f64,
    k: f64,
    sc: f64,
    rho_c: f64,
    rho_r: f64,
    /// Axial end of the crest arc (its tangent point).
    xc: f64,
    /// Axial start of the root arc.
    xr: f64,
}

impl Curve {
    /// The curve's depth at `0 <= x <= P/2`.
    fn depth(&self, x: f64) -> f64 {
        if x <= self.xc {
            self.rho_c - (self.rho_c * self.rho_c - x * x).max(0.0).sqrt()
        } else if x >= self.xr {
            let d = self.half - x;
            self.h - self.rho_r + (self.rho_r * self.rho_r - d * d).max(0.0).sqrt()
        } else {
            -self.sc + self.k * x
        }
    }

    /// Unsigned distance of `(x, s)` to the crest arc, the flank segment and the root
    /// arc, the least of the three; signed by the side of the curve.
    fn signed_distance(&self, x: f64, s: f64) -> f64 {
        // Crest arc: centre (0, rho_c), from straight down to the tangent normal.
        let crest = {
            let (dx, ds) = (x, s - self.rho_c);
            if ds < 0.0 && dx <= -ds * self.k {
                (dx.hypot(ds) - self.rho_c).abs()
            } else {
                let ty = self.depth(self.xc);
                (x - self.xc).hypot(s - ty)
            }
        };
        // Root arc: centre (P/2, h - rho_r), from straight up to its tangent normal.
        let root = {
            let (dx, ds) = (self.half - x, s - (self.h - self.rho_r));
            if ds > 0.0 && dx <= ds * self.k {
                (dx.hypot(ds) - self.rho_r).abs()
            } else {
                let ty = self.depth(self.xr);
                (x - self.xr).hypot(s - ty)
            }
        };
        // Flank segment between the tangent points.
        let flank = {
            let (x0, s0) = (self.xc, self.depth(self.xc));
            let (x1, s1) = (self.xr, self.depth(self.xr));
            let (vx, vs) = (x1 - x0, s1 - s0);
            let t = (((x - x0) * vx + (s - s0) * vs) / (vx * vx + vs * vs)).clamp(0.0, 1.0);
            (x - x0 - t * vx).hypot(s - s0 - t * vs)
        };
        let d = crest.min(root).min(flank);
        if s >= self.depth(x) { d } else { -d }
    }
}

/// A side's fitted form with its statistics.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FormFit {
    /// The fitted form.
    pub form: Form,
    /// Standard errors (k = 1) of its parameters, in the order of [`Form`]'s fields,
    /// inflated for correlated neighbours (module doc).
    pub se: [f64; 7],
    /// RMS orthogonal residual of the points kept (mm).
    pub rms_mm: f64,
    /// Lag-1 autocorrelation of the residuals.
    pub rho1: f64,
    /// Points used.
    pub points: usize,
    /// Points dropped as off the curve.
    pub rejected: usize,
    /// LM iterations (both passes).
    pub iterations: usize,
}

impl FormFit {
    /// Standard error of the slope.
    pub fn slope_se(&self) -> f64 {
        self.se[ix::B]
    }
    /// Standard error of the tooth height.
    pub fn tooth_height_se(&self) -> f64 {
        self.se[ix::H]
    }
    /// Standard error of the pitch.
    pub fn pitch_se(&self) -> f64 {
        self.se[ix::P]
    }
}

/// Each point's residual: its distance from the curve in mm, or with `metric` in the
/// image's metric, in px times `scale` (mm per px: module doc, "Residuals").
fn residuals(
    pts: &[[f64; 2]],
    metric: Option<(&[Metric], f64)>,
    p: &DVector<f64>,
) -> Option<DVector<f64>> {
    let f = Form::from_vec(p);
    let c = f.curve()?;
    Some(match metric {
        Some((g, scale)) => DVector::from_iterator(
            pts.len(),
            pts.iter()
                .zip(g)
                .map(|(q, g)| scale * f.metric_distance_on(&c, q[0], q[1], g)),
        ),
        None => {
            DVector::from_iterator(pts.len(), pts.iter().map(|q| f.distance_on(&c, q[0], q[1])))
        }
    })
}

/// Central-difference Jacobian with fixed steps; one-sided where a step would leave
/// the form's domain (a truncation at 0, no flank left), so that a fit near the edge
/// of the domain still gets its derivatives.
fn jacobian(
    pts: &[[f64; 2]],
    metric: Option<(&[Metric], f64)>,
    p: &DVector<f64>,
) -> Option<DMatrix<f64>> {
    // Steps (mm or mm/mm): small against the form's sizes, large against rounding.
    const STEP: [f64; ix::N] = [1e-6, 1e-7, 1e-6, 1e-8, 1e-6, 1e-6, 1e-6];
    let residuals = |p: &DVector<f64>| residuals(pts, metric, p);
    let r0 = residuals(p)?;
    let mut j = DMatrix::zeros(pts.len(), ix::N);
    for (col, h) in STEP.iter().enumerate() {
        let mut hi = p.clone();
        hi[col] += h;
        let mut lo = p.clone();
        lo[col] -= h;
        let d = match (residuals(&hi), residuals(&lo)) {
            (Some(rh), Some(rl)) => (rh - rl) / (2.0 * h),
            (Some(rh), None) => (rh - &r0) / *h,
            (None, Some(rl)) => (&r0 - rl) / *h,
            (None, None) => return None,
        };
        j.set_column(col, &d);
    }
    Some(j)
}

/// The median radial mm per px of points' image metrics `G = JᵀJ`: the scale that
/// keeps residuals in px meaning (radial) mm in [`fit_form`].
pub fn radial_mm_per_px(metric: &[Metric]) -> f64 {
    let mut s: Vec<f64> = metric
        .iter()
        .map(|g| 1.0 / g[2].max(1e-300).sqrt())
        .collect();
    median(&mut s)
}

/// Fits the form to a side's profile `(u, r)` (sorted by `u`) from `start`, with each
/// point's image `metric` when given (module doc, "Residuals") and the mm per px its
/// residuals are scaled by (so that the thresholds and the RMS stay in radial mm:
/// [`radial_mm_per_px`] of the unweighted metric). `None` when the fit leaves the
/// form's domain or does not converge, the data do not determine the parameters, or
/// `metric` does not have one entry per point.
pub fn fit_form(
    pts: &[[f64; 2]],
    metric: Option<(&[Metric], f64)>,
    start: Form,
) -> Option<FormFit> {
    if pts.len() < 4 * ix::N || metric.is_some_and(|m| m.0.len() != pts.len()) {
        return None;
    }
    let scale = metric.map(|m| m.1);
    let metric = metric.map(|m| m.0);
    let opts = LmOptions {
        max_iterations: 200,
        ftol: 1e-12,
        xtol: 1e-12,
        gtol: 1e-14,
    };
    let run = |pts: &[[f64; 2]], g: Option<&[Metric]>, p0: DVector<f64>| {
        let m = g.zip(scale);
        levenberg_marquardt(|p| residuals(pts, m, p), |p| jacobian(pts, m, p), p0, &opts)
            .filter(|r| r.stop.converged())
    };
    let first = run(pts, metric, start.to_vec())?;
    let mut abs: Vec<f64> = first.residuals.iter().map(|r| r.abs()).collect();
    let limit = (REJECT_SIGMAS * MAD_TO_SIGMA * median(&mut abs)).max(REJECT_MIN_MM);
    let keep: Vec<bool> = first.residuals.iter().map(|r| r.abs() <= limit).collect();
    let kept_metric: Option<Vec<Metric>> = metric.map(|m| kept(m, &keep));
    let kept = kept(pts, &keep);
    let rejected = pts.len() - kept.len();
    let (fit, kept) = if rejected == 0 {
        (first.clone(), pts.to_vec())
    } else {
        (
            run(&kept, kept_metric.as_deref(), first.params.clone())?,
            kept,
        )
    };
    let r = &fit.residuals;
    let m = r.len();
    let rss = r.norm_squared();
    let (rho1, inflate) = variance_factor(r.as_slice());
    let s2 = rss / (m - ix::N) as f64;
    let ata = fit.jacobian.transpose() * &fit.jacobian;
    let inv = ata.try_inverse()?;
    let mut se = [0.0; ix::N];
    for (i, v) in se.iter_mut().enumerate() {
        *v = (s2 * inflate * inv[(i, i)]).max(0.0).sqrt();
    }
    let form = Form::from_vec(&fit.params);
    (se.iter().all(|v| v.is_finite()) && form.curve().is_some()).then_some(FormFit {
        form,
        se,
        rms_mm: (rss / m as f64).sqrt(),
        rho1,
        points: kept.len(),
        rejected,
        iterations: first.iterations + if rejected == 0 { 0 } else { fit.iterations },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 8-round form of a 2-7/8 in coupling, near the sweep's frame 0.
    fn form() -> Form {
        let p = 25.4 / 8.0;
        let k = 3f64.sqrt();
        Form {
            u0_mm: 0.4,
            pitch_mm: p,
            crest_intercept_mm: 36.0,
            slope: 0.03125,
            tooth_height_mm: 1.81,
            crest_trunc_mm: 0.43,
            flank_slope: k,
        }
    }

    /// Points on the curve at sampled `u`, with a deterministic zig-zag `noise`
    /// along the radius.
    fn sample(f: &Form, noise: f64) -> Vec<[f64; 2]> {
        let c = f.curve().expect("valid form");
        (0..900)
            .map(|i| {
                let u = -14.0 + 0.031 * f64::from(i);
                let t = (u - f.u0_mm) / f.pitch_mm;
                let x = ((t - t.round()) * f.pitch_mm).abs();
                let z = if i % 2 == 0 { noise } else { -noise };
                [u, f.crest_intercept_mm + f.slope * u + c.depth(x) + z]
            })
            .collect()
    }

    #[test]
    fn points_on_the_curve_have_zero_distance_and_offsets_their_distance() {
        let f = form();
        for p in sample(&f, 0.0) {
            assert!(f.distance(p[0], p[1]).unwrap().abs() < 1e-12, "{p:?}");
        }
        // A radial offset of d on the crest apex, the root apex and a flank: d, d,
        // and d / sqrt(1 + k²) = d / 2 on the flank.
        let c = f.curve().unwrap();
        let u_crest = f.u0_mm;
        let r_crest = f.crest_intercept_mm + f.slope * u_crest;
        assert!((f.distance(u_crest, r_crest - 0.01).unwrap() + 0.01).abs() < 1e-9);
        let u_root = f.u0_mm + 0.5 * f.pitch_mm;
        let r_root = f.root_intercept_mm() + f.slope * u_root;
        assert!((f.distance(u_root, r_root + 0.01).unwrap() - 0.01).abs() < 1e-9);
        let xm = 0.5 * (c.xc + c.xr);
        let u_fl = f.u0_mm + xm;
        let r_fl = f.crest_intercept_mm + f.slope * u_fl + c.depth(xm);
        assert!((f.distance(u_fl, r_fl + 0.01).unwrap() - 0.005).abs() < 1e-9);
    }

    #[test]
    fn the_radius_is_the_curve_the_samples_lie_on() {
        let f = form();
        for p in sample(&f, 0.0) {
            assert!((f.radius(p[0]).unwrap() - p[1]).abs() < 1e-12);
        }
        // Crest apex at a + b u0, root apex h beyond its line.
        let u = f.u0_mm;
        assert!((f.radius(u).unwrap() - (f.crest_intercept_mm + f.slope * u)).abs() < 1e-12);
        let u = f.u0_mm + 0.5 * f.pitch_mm;
        assert!((f.radius(u).unwrap() - (f.root_intercept_mm() + f.slope * u)).abs() < 1e-12);
    }

    #[test]
    fn the_arcs_are_tangent_to_the_flanks() {
        let f = form();
        let c = f.curve().unwrap();
        for x in [c.xc, c.xr] {
            let e = 1e-7;
            let slope = (c.depth(x + e) - c.depth(x - e)) / (2.0 * e);
            assert!((slope - c.k).abs() < 1e-5, "{slope} at {x}");
        }
        // S_c = 0.43 with k = sqrt 3: rho_c = S_c.
        assert!((c.rho_c - 0.43).abs() < 1e-12);
    }

    #[test]
    fn the_fit_recovers_the_form_from_a_perturbed_start() {
        let truth = form();
        let pts = sample(&truth, 0.002);
        let mut start = truth;
        start.u0_mm += 0.05;
        start.pitch_mm *= 1.002;
        start.crest_intercept_mm += 0.03;
        start.slope += 0.001;
        start.tooth_height_mm -= 0.04;
        start.crest_trunc_mm *= 0.8;
        start.flank_slope *= 1.03;
        let fit = fit_form(&pts, None, start).expect("fit converges");
        let f = fit.form;
        assert!(
            (f.tooth_height_mm - truth.tooth_height_mm).abs() < 2e-4,
            "{f:?}"
        );
        assert!((f.slope - truth.slope).abs() < 2e-6, "{f:?}");
        assert!((f.pitch_mm - truth.pitch_mm).abs() < 2e-5, "{f:?}");
        assert!((f.flank_slope - truth.flank_slope).abs() < 1e-3, "{f:?}");
        assert_eq!(fit.rejected, 0);
        // The zig-zag alternates: strongly negative lag-1 autocorrelation.
        assert!(fit.rho1 < -0.5, "{}", fit.rho1);
    }

    #[test]
    fn a_far_outlier_is_rejected() {
        let truth = form();
        let mut pts = sample(&truth, 0.001);
        pts[300][1] -= 0.2;
        let fit = fit_form(&pts, None, truth).expect("fit converges");
        assert_eq!(fit.rejected, 1);
        assert!((fit.form.tooth_height_mm - truth.tooth_height_mm).abs() < 1e-4);
    }

    #[test]
    fn a_start_outside_the_domain_gives_none() {
        let mut f = form();
        f.crest_trunc_mm = -0.1;
        assert!(fit_form(&sample(&form(), 0.0), None, f).is_none());
        assert!(f.distance(0.0, 36.0).is_none());
    }
}
