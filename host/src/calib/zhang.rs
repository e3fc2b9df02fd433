//! Zhang's flexible calibration from views of a planar target (Zhang 1998/2000; cited
//! by both seeds: seed 000 Eq. 1, seed 001 sec. 4.2 a).
//!
//! 1. A homography per view by the normalised DLT ([`super::homography::dlt`]).
//! 2. Closed-form intrinsics from the constraints h1ᵀBh2 = 0 and
//!    h1ᵀBh1 = h2ᵀBh2 on B = K^-T K^-1 (the v_ij vectors of Zhang's Eq. 8-9),
//!    computed on Hartley-conditioned pixel coordinates; without `skew` the row
//!    [0 1 0 0 0 0] b = 0 is added (gamma = 0).
//! 3. Extrinsics per view: r1 = λK^-1h1, r2 = λK^-1h2, r3 = r1 x r2, t = λK^-1h3, R
//!    projected onto SO(3) by SVD.
//! 4. Levenberg-Marquardt ([`super::refine`]) over intrinsics, the selected
//!    distortion coefficients and every pose (Rodrigues vectors), minimising the
//!    reprojection error in pixels (numerical Jacobian, central differences, block
//!    structure: a pose column touches only its view's rows).
//!
//! ## Near-affine views (telecentric lenses)
//!
//! An affine camera (a telecentric lens, seed 000) has homographies whose third row is
//! [0 0 h33]: the constraints then only fix B11, B12, B22, the focal length and the
//! target distance are inseparable, and the closed form has no unique solution.
//! [`calibrate`] detects this on the closed form's system (the ratio of its two
//! smallest singular values, [`AFFINE_SINGULAR_RATIO`], or a B that is not positive
//! definite) and returns [`ZhangError::NearAffine`] rather than letting the solver
//! wander; the caller then falls back to [`plane_homography`], the main view's
//! homography alone, which is all pixel -> world mapping on that plane needs. When
//! the closed form succeeds but the refined focal length is poorly determined (relative
//! standard deviation above [`FOCAL_RSD_WARN`]) the report says so in
//! `focal_ill_conditioned` and `warnings`.

use super::camera::{Intrinsics, Pose, project};
use super::distortion::Distortion;
use super::homography::{apply, dlt};
use super::io::{Calibration, PoseRecord};
use super::refine::{
    LmOptions, LmStop, levenberg_marquardt, scaled_condition_number, standard_deviations,
};
use crate::stats::median;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::Serialize;

/// Closed-form degeneracy threshold: when the second-smallest singular value of the
/// (conditioned) v_ij system is below this multiple of the largest, the system has more
/// than one null direction: the views are (near-)affine.
pub const AFFINE_SINGULAR_RATIO: f64 = 1e-6;

/// Relative standard deviation of alpha or beta above which the focal length is
/// reported as ill-conditioned (1 %).
pub const FOCAL_RSD_WARN: f64 = 0.01;

/// Default outlier rule: a view whose RMS exceeds this multiple of the median view RMS.
pub const OUTLIER_FACTOR: f64 = 3.0;

/// Which distortion coefficients are estimated (OpenCV-style flags); the others stay 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum DistortionModel {
    /// No distortion.
    None,
    /// k1.
    K1,
    /// k1, k2 (Zhang's model).
    K1K2,
    /// k1, k2, k3.
    K1K2K3,
    /// k1, k2, p1, p2, k3 (the seeds' model).
    #[default]
    Full,
}

impl DistortionModel {
    /// Indices into [k1, k2, p1, p2, k3] that are estimated.
    pub fn indices(self) -> &'static [usize] {
        match self {
            DistortionModel::None => &[],
            DistortionModel::K1 => &[0],
            DistortionModel::K1K2 => &[0, 1],
            DistortionModel::K1K2K3 => &[0, 1, 4],
            DistortionModel::Full => &[0, 1, 2, 3, 4],
        }
    }
}

impl std::fmt::Display for DistortionModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DistortionModel::None => "none",
            DistortionModel::K1 => "k1",
            DistortionModel::K1K2 => "k1k2",
            DistortionModel::K1K2K3 => "k1k2k3",
            DistortionModel::Full => "full",
        })
    }
}

impl std::str::FromStr for DistortionModel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "none" => DistortionModel::None,
            "k1" => DistortionModel::K1,
            "k1k2" => DistortionModel::K1K2,
            "k1k2k3" => DistortionModel::K1K2K3,
            "full" => DistortionModel::Full,
            _ => {
                return Err(format!(
                    "unknown distortion model `{s}` (none|k1|k1k2|k1k2k3|full)"
                ));
            }
        })
    }
}

/// What to estimate.
#[derive(Clone, Copy, Debug)]
pub struct ZhangOptions {
    /// Distortion coefficients to estimate.
    pub distortion: DistortionModel,
    /// Estimate the skew gamma (else fixed at 0).
    pub skew: bool,
    /// Index of the view whose target plane is the world frame (seed 000 uses the first).
    pub main_image: usize,
    /// Outlier rule: view RMS > factor x median view RMS.
    pub outlier_factor: f64,
    /// Image size (width, height), px, stored in the calibration file.
    pub image_size: Option<(u32, u32)>,
    /// Solver stopping rules.
    pub lm: LmOptions,
}

impl Default for ZhangOptions {
    fn default() -> Self {
        ZhangOptions {
            distortion: DistortionModel::Full,
            skew: false,
            main_image: 0,
            outlier_factor: OUTLIER_FACTOR,
            image_size: None,
            lm: LmOptions::default(),
        }
    }
}

/// Why calibration failed.
#[derive(Debug, thiserror::Error)]
pub enum ZhangError {
    /// Fewer views than the unknowns need (2 with gamma = 0, 3 with skew).
    #[error("{got} views given, at least {need} are needed")]
    TooFewViews {
        /// Views given.
        got: usize,
        /// Views needed.
        need: usize,
    },
    /// Too few points per view or model and view counts differ.
    #[error("view {view}: {got} points, need at least 4 matching the model's {model}")]
    BadPointCount {
        /// View index.
        view: usize,
        /// Its point count.
        got: usize,
        /// The model's.
        model: usize,
    },
    /// `main_image` is out of range.
    #[error("main image {index} out of range ({views} views)")]
    MainImageOutOfRange {
        /// Requested index.
        index: usize,
        /// Views given.
        views: usize,
    },
    /// A view's homography could not be estimated (collinear or coincident points).
    #[error("view {view}: no homography (points collinear or coincident)")]
    Homography {
        /// View index.
        view: usize,
    },
    /// The views are (near-)affine: focal length and distance are not separable.
    #[error(
        "the views are near-affine (telecentric lens, or a long focal length with little tilt): \
         focal length and distance cannot be separated ({detail})"
    )]
    NearAffine {
        /// The evidence.
        detail: String,
    },
    /// The closed form gave no camera for another reason.
    #[error("closed-form intrinsics failed: {0}")]
    ClosedForm(String),
    /// The refinement failed to start.
    #[error("refinement could not start: the initial estimate projects points behind the camera")]
    Refine,
}

/// Per-view results.
#[derive(Clone, Debug, Serialize)]
pub struct ViewReport {
    /// View index (0-based, in input order).
    pub index: usize,
    /// Reprojection RMS (Euclidean), px.
    pub rms_px: f64,
    /// Largest reprojection error, px.
    pub max_px: f64,
    /// Flagged by the outlier rule.
    pub outlier: bool,
    /// Pose (target -> camera).
    pub pose: Pose,
}

/// Standard deviations of the estimated parameters (same units); `None` where the
/// parameter was not estimated.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ParameterStd {
    /// alpha, px.
    pub alpha: Option<f64>,
    /// beta, px.
    pub beta: Option<f64>,
    /// gamma, px.
    pub gamma: Option<f64>,
    /// u0, px.
    pub u0: Option<f64>,
    /// v0, px.
    pub v0: Option<f64>,
    /// [k1, k2, p1, p2, k3].
    pub distortion: [Option<f64>; 5],
}

/// The outcome of [`calibrate`].
#[derive(Clone, Debug, Serialize)]
pub struct CalibrationReport {
    /// Refined intrinsics.
    pub intrinsics: Intrinsics,
    /// Refined distortion (unestimated coefficients are 0).
    pub distortion: Distortion,
    /// The closed-form intrinsics before refinement.
    pub closed_form: Intrinsics,
    /// Parameter standard deviations (s² (JᵀJ)^-1 at the optimum); `None` when JᵀJ is
    /// singular.
    pub std: Option<ParameterStd>,
    /// Overall reprojection RMS (Euclidean, over all points), px.
    pub rms_px: f64,
    /// Per-view results.
    pub views: Vec<ViewReport>,
    /// Indices of outlier views.
    pub outliers: Vec<usize>,
    /// The world frame's view.
    pub main_image: usize,
    /// World plane -> undistorted pixel of the main view, K [r1 r2 t], row-major.
    pub homography: [f64; 9],
    /// Condition number of the column-scaled Jacobian at the optimum.
    pub condition_number: f64,
    /// Focal length poorly determined (relative std > [`FOCAL_RSD_WARN`]).
    pub focal_ill_conditioned: bool,
    /// Solver iterations.
    pub iterations: usize,
    /// Why the solver stopped.
    pub stop: LmStop,
    /// What was estimated.
    pub distortion_model: DistortionModel,
    /// Whether gamma was estimated.
    pub skew: bool,
    /// Human-readable warnings.
    pub warnings: Vec<String>,
    /// Image size, px.
    pub image_size: Option<(u32, u32)>,
}

fn row_major(h: &Matrix3<f64>) -> [f64; 9] {
    let mut a = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            a[3 * r + c] = h[(r, c)];
        }
    }
    a
}

impl CalibrationReport {
    /// The calibration file content (issue 5 item 3).
    pub fn to_calibration(&self) -> Calibration {
        Calibration {
            homography: Matrix3::from_row_slice(&self.homography),
            camera: Some(self.intrinsics),
            distortion: self.distortion,
            image_size: self.image_size,
            rms_px: Some(self.rms_px),
            poses: self
                .views
                .iter()
                .map(|v| PoseRecord {
                    rvec: v.pose.rvec,
                    t: v.pose.t,
                    rms_px: Some(v.rms_px),
                })
                .collect(),
            // Zhang's method calibrates a pinhole camera (seed 000 Eq. 1).
            projection: Some(super::io::Projection::Perspective),
            axis_plane_offset_mm: 0.0,
            view_direction: None,
        }
    }
}

fn v_ij(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let hi = h.column(i);
    let hj = h.column(j);
    [
        hi[0] * hj[0],
        hi[0] * hj[1] + hi[1] * hj[0],
        hi[1] * hj[1],
        hi[2] * hj[0] + hi[0] * hj[2],
        hi[2] * hj[1] + hi[1] * hj[2],
        hi[2] * hj[2],
    ]
}

/// Closed-form intrinsics from homographies (Zhang's Eq. 9 and appendix B), on
/// conditioned pixel coordinates (`t` maps pixels to conditioned coordinates).
pub fn closed_form(
    homographies: &[Matrix3<f64>],
    t: &Matrix3<f64>,
    skew: bool,
) -> Result<Intrinsics, ZhangError> {
    let rows = 2 * homographies.len() + usize::from(!skew);
    let mut v = DMatrix::<f64>::zeros(rows.max(6), 6);
    for (k, h) in homographies.iter().enumerate() {
        let mut hn = t * h;
        hn /= hn.norm();
        let a = v_ij(&hn, 0, 1);
        let b = v_ij(&hn, 0, 0);
        let c = v_ij(&hn, 1, 1);
        for col in 0..6 {
            v[(2 * k, col)] = a[col];
            v[(2 * k + 1, col)] = b[col] - c[col];
        }
    }
    if !skew {
        v[(2 * homographies.len(), 1)] = 1.0;
    }
    let svd = v.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| ZhangError::ClosedForm("SVD failed".into()))?;
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|a, b| svd.singular_values[*a].total_cmp(&svd.singular_values[*b]));
    let smax = svd.singular_values.max();
    let s1 = svd.singular_values[order[1]];
    if s1 < AFFINE_SINGULAR_RATIO * smax {
        return Err(ZhangError::NearAffine {
            detail: format!(
                "the closed form's system has two null directions: singular values {:.3e} and {:.3e} of {:.3e}",
                svd.singular_values[order[0]], s1, smax
            ),
        });
    }
    let b = vt.row(order[0]);
    let mut b = [b[0], b[1], b[2], b[3], b[4], b[5]];
    if b[0] < 0.0 {
        b.iter_mut().for_each(|x| *x = -*x);
    }
    let [b11, b12, b22, b13, b23, b33] = b;
    let den = b11 * b22 - b12 * b12;
    if b11.is_nan() || den.is_nan() || b11 <= 0.0 || den <= 0.0 {
        return Err(ZhangError::NearAffine {
            detail: "B = K^-T K^-1 from the closed form is not positive definite".into(),
        });
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let ratio = lambda / b11;
    if ratio.is_nan() || ratio <= 0.0 {
        return Err(ZhangError::NearAffine {
            detail: "the closed form gives an imaginary focal length (lambda/B11 <= 0)".into(),
        });
    }
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let gamma = -b12 * alpha * alpha * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    // Undo the conditioning: K = T^-1 K'.
    let kc = Matrix3::new(alpha, gamma, u0, 0.0, beta, v0, 0.0, 0.0, 1.0);
    let tinv = t
        .try_inverse()
        .ok_or_else(|| ZhangError::ClosedForm("conditioning transform singular".into()))?;
    let k = tinv * kc;
    let k = k / k[(2, 2)];
    let out = Intrinsics {
        alpha: k[(0, 0)],
        gamma: if skew { k[(0, 1)] } else { 0.0 },
        u0: k[(0, 2)],
        beta: k[(1, 1)],
        v0: k[(1, 2)],
    };
    if [out.alpha, out.beta, out.u0, out.v0]
        .iter()
        .all(|x| x.is_finite())
    {
        Ok(out)
    } else {
        Err(ZhangError::ClosedForm("non-finite intrinsics".into()))
    }
}

/// Extrinsics of one view from its homography (Zhang's Eq. 10), R projected onto
/// SO(3) by SVD; the sign is chosen so the target lies in front of the camera.
pub fn extrinsics(k: &Intrinsics, h: &Matrix3<f64>) -> Option<Pose> {
    let kinv = k.matrix().try_inverse()?;
    let m = kinv * h;
    let l = 1.0 / m.column(0).norm();
    let mut sign = 1.0;
    if (m[(2, 2)] * l) < 0.0 {
        sign = -1.0;
    }
    let r1: Vector3<f64> = m.column(0) * (l * sign);
    let r2: Vector3<f64> = m.column(1) * (l * sign);
    let t: Vector3<f64> = m.column(2) * (l * sign);
    let r3 = r1.cross(&r2);
    let mut q = Matrix3::zeros();
    q.set_column(0, &r1);
    q.set_column(1, &r2);
    q.set_column(2, &r3);
    let svd = q.svd(true, true);
    let r = svd.u? * svd.v_t?;
    if r.determinant() < 0.0 {
        return None;
    }
    Some(Pose::from_rt(&r, t))
}

/// Parameter vector layout: [alpha, beta, (gamma), u0, v0, distortion..., per view
/// rvec(3), t(3)].
struct Layout {
    skew: bool,
    dist: &'static [usize],
}

impl Layout {
    fn n_intr(&self) -> usize {
        4 + usize::from(self.skew)
    }
    fn n_global(&self) -> usize {
        self.n_intr() + self.dist.len()
    }
    fn global(&self, p: &DVector<f64>) -> (Intrinsics, Distortion) {
        let (alpha, beta) = (p[0], p[1]);
        let (gamma, o) = if self.skew { (p[2], 3) } else { (0.0, 2) };
        let k = Intrinsics {
            alpha,
            beta,
            gamma,
            u0: p[o],
            v0: p[o + 1],
        };
        let mut d = [0.0; 5];
        for (i, idx) in self.dist.iter().enumerate() {
            d[*idx] = p[self.n_intr() + i];
        }
        (k, Distortion::from_array(d))
    }
    fn pose(&self, p: &DVector<f64>, view: usize) -> Pose {
        let o = self.n_global() + 6 * view;
        Pose {
            rvec: [p[o], p[o + 1], p[o + 2]],
            t: [p[o + 3], p[o + 4], p[o + 5]],
        }
    }
    fn pack(&self, k: &Intrinsics, d: &Distortion, poses: &[Pose]) -> DVector<f64> {
        let mut v = vec![k.alpha, k.beta];
        if self.skew {
            v.push(k.gamma);
        }
        v.push(k.u0);
        v.push(k.v0);
        let da = d.to_array();
        v.extend(self.dist.iter().map(|i| da[*i]));
        for p in poses {
            v.extend_from_slice(&p.rvec);
            v.extend_from_slice(&p.t);
        }
        DVector::from_vec(v)
    }
}

/// Reprojection residuals (projected - observed, u then v per point) of one view.
fn view_residuals(
    k: &Intrinsics,
    d: &Distortion,
    pose: &Pose,
    model: &[(f64, f64)],
    obs: &[(f64, f64)],
    out: &mut [f64],
) -> Option<()> {
    let r = pose.rotation();
    for (i, (m, o)) in model.iter().zip(obs).enumerate() {
        let (u, v) = project(k, d, &r, &pose.t, m.0, m.1)?;
        out[2 * i] = u - o.0;
        out[2 * i + 1] = v - o.1;
    }
    Some(())
}

fn all_residuals(
    lay: &Layout,
    p: &DVector<f64>,
    model: &[(f64, f64)],
    views: &[Vec<(f64, f64)>],
) -> Option<DVector<f64>> {
    let n = model.len();
    let (k, d) = lay.global(p);
    let mut r = DVector::zeros(2 * n * views.len());
    for (i, obs) in views.iter().enumerate() {
        let pose = lay.pose(p, i);
        view_residuals(
            &k,
            &d,
            &pose,
            model,
            obs,
            &mut r.as_mut_slice()[2 * n * i..2 * n * (i + 1)],
        )?;
    }
    Some(r)
}

fn step_for(x: f64) -> f64 {
    1e-6 * x.abs().max(1e-2)
}

fn jacobian(
    lay: &Layout,
    p: &DVector<f64>,
    model: &[(f64, f64)],
    views: &[Vec<(f64, f64)>],
) -> Option<DMatrix<f64>> {
    let n = model.len();
    let m = 2 * n * views.len();
    let mut jac = DMatrix::zeros(m, p.len());
    for j in 0..lay.n_global() {
        let h = step_for(p[j]);
        let mut pp = p.clone();
        pp[j] += h;
        let rp = all_residuals(lay, &pp, model, views)?;
        pp[j] = p[j] - h;
        let rm = all_residuals(lay, &pp, model, views)?;
        jac.set_column(j, &((rp - rm) / (2.0 * h)));
    }
    let (k, d) = lay.global(p);
    let mut rp = vec![0.0; 2 * n];
    let mut rm = vec![0.0; 2 * n];
    for (i, obs) in views.iter().enumerate() {
        let base = lay.pose(p, i);
        for c in 0..6 {
            let j = lay.n_global() + 6 * i + c;
            let h = step_for(p[j]);
            let mut plus = base;
            let mut minus = base;
            if c < 3 {
                plus.rvec[c] += h;
                minus.rvec[c] -= h;
            } else {
                plus.t[c - 3] += h;
                minus.t[c - 3] -= h;
            }
            view_residuals(&k, &d, &plus, model, obs, &mut rp)?;
            view_residuals(&k, &d, &minus, model, obs, &mut rm)?;
            for row in 0..2 * n {
                jac[(2 * n * i + row, j)] = (rp[row] - rm[row]) / (2.0 * h);
            }
        }
    }
    Some(jac)
}

/// Hartley-style conditioning of pixel coordinates for the closed form: centre of all
/// observed points, scale sqrt(2) / mean distance.
fn pixel_conditioning(views: &[Vec<(f64, f64)>]) -> Option<Matrix3<f64>> {
    let all: Vec<(f64, f64)> = views.iter().flatten().copied().collect();
    super::homography::normalising_transform(&all)
}

/// Validates the inputs and estimates one homography per view.
fn homographies(
    model: &[(f64, f64)],
    views: &[Vec<(f64, f64)>],
) -> Result<Vec<Matrix3<f64>>, ZhangError> {
    views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            if v.len() != model.len() || v.len() < 4 {
                return Err(ZhangError::BadPointCount {
                    view: i,
                    got: v.len(),
                    model: model.len(),
                });
            }
            dlt(model, v).ok_or(ZhangError::Homography { view: i })
        })
        .collect()
}

/// Calibrates a camera from views of a planar target: `model` holds the target points
/// (X, Y) in the target's unit, `views[i]` the observed pixels of the same points in
/// the same order (module doc for the steps).
pub fn calibrate(
    model: &[(f64, f64)],
    views: &[Vec<(f64, f64)>],
    opts: &ZhangOptions,
) -> Result<CalibrationReport, ZhangError> {
    let need = if opts.skew { 3 } else { 2 };
    if views.len() < need {
        return Err(ZhangError::TooFewViews {
            got: views.len(),
            need,
        });
    }
    if opts.main_image >= views.len() {
        return Err(ZhangError::MainImageOutOfRange {
            index: opts.main_image,
            views: views.len(),
        });
    }
    let hs = homographies(model, views)?;
    let t = pixel_conditioning(views)
        .ok_or(ZhangError::ClosedForm("all image points coincide".into()))?;
    let k0 = closed_form(&hs, &t, opts.skew)?;
    let poses0: Vec<Pose> = hs
        .iter()
        .map(|h| extrinsics(&k0, h))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| ZhangError::ClosedForm("a view's rotation could not be recovered".into()))?;

    let lay = Layout {
        skew: opts.skew,
        dist: opts.distortion.indices(),
    };
    let p0 = lay.pack(&k0, &Distortion::default(), &poses0);
    let res = levenberg_marquardt(
        |p| all_residuals(&lay, p, model, views),
        |p| jacobian(&lay, p, model, views),
        p0,
        &opts.lm,
    )
    .ok_or(ZhangError::Refine)?;

    let (k, d) = lay.global(&res.params);
    let n = model.len();
    let mut view_reports = Vec::with_capacity(views.len());
    let mut sq_total = 0.0;
    for i in 0..views.len() {
        let seg = res.residuals.rows(2 * n * i, 2 * n);
        let sq: f64 = seg.norm_squared();
        sq_total += sq;
        let max = (0..n)
            .map(|j| seg[2 * j].hypot(seg[2 * j + 1]))
            .fold(0.0, f64::max);
        view_reports.push(ViewReport {
            index: i,
            rms_px: (sq / n as f64).sqrt(),
            max_px: max,
            outlier: false,
            pose: lay.pose(&res.params, i),
        });
    }
    let rms = (sq_total / (n * views.len()) as f64).sqrt();
    let med = median(&mut view_reports.iter().map(|v| v.rms_px).collect::<Vec<_>>());
    let mut outliers = Vec::new();
    for v in &mut view_reports {
        if views.len() >= 3 && v.rms_px > opts.outlier_factor * med {
            v.outlier = true;
            outliers.push(v.index);
        }
    }

    let sd = standard_deviations(&res.jacobian, &res.residuals);
    let std = sd.as_ref().map(|s| {
        let o = if lay.skew { 3 } else { 2 };
        let mut dist = [None; 5];
        for (i, idx) in lay.dist.iter().enumerate() {
            dist[*idx] = Some(s[lay.n_intr() + i]);
        }
        ParameterStd {
            alpha: Some(s[0]),
            beta: Some(s[1]),
            gamma: lay.skew.then(|| s[2]),
            u0: Some(s[o]),
            v0: Some(s[o + 1]),
            distortion: dist,
        }
    });
    let cond = scaled_condition_number(&res.jacobian);
    let mut warnings = Vec::new();
    let focal_ill = match &std {
        Some(s) => {
            let ra = s.alpha.unwrap_or(f64::INFINITY) / k.alpha;
            let rb = s.beta.unwrap_or(f64::INFINITY) / k.beta;
            ra > FOCAL_RSD_WARN || rb > FOCAL_RSD_WARN
        }
        None => true,
    };
    if focal_ill {
        warnings.push(format!(
            "focal length poorly determined (relative std above {:.0} %, or J^T J singular): \
             near-affine views; the main plane's homography is still valid for mapping",
            FOCAL_RSD_WARN * 100.0
        ));
    }
    if !res.stop.converged() {
        warnings.push(format!("the refinement did not converge ({:?})", res.stop));
    }
    for o in &outliers {
        warnings.push(format!(
            "view {o}: RMS {:.3} px is more than {} x the median view RMS {:.3} px",
            view_reports[*o].rms_px, opts.outlier_factor, med
        ));
    }
    let h = view_reports[opts.main_image].pose.homography(&k);
    Ok(CalibrationReport {
        intrinsics: k,
        distortion: d,
        closed_form: k0,
        std,
        rms_px: rms,
        views: view_reports,
        outliers,
        main_image: opts.main_image,
        homography: row_major(&h),
        condition_number: cond,
        focal_ill_conditioned: focal_ill,
        iterations: res.iterations,
        stop: res.stop,
        distortion_model: opts.distortion,
        skew: opts.skew,
        warnings,
        image_size: opts.image_size,
    })
}

/// The fallback for (near-)affine views: the main view's homography alone (normalised
/// DLT), with its reprojection RMS in px. No camera matrix, no distortion: on that
/// plane, mapping needs nothing more.
pub fn plane_homography(model: &[(f64, f64)], view: &[(f64, f64)]) -> Option<(Matrix3<f64>, f64)> {
    let h = dlt(model, view)?;
    let mut sq = 0.0;
    for (m, o) in model.iter().zip(view) {
        let (u, v) = apply(&h, m.0, m.1)?;
        sq += (u - o.0).powi(2) + (v - o.1).powi(2);
    }
    Some((h, (sq / model.len() as f64).sqrt()))
}
