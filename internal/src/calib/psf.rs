//! The blur step (issue 19 item 3): the lens PSF and the laser sheet's thickness,
//! separated, from the laser step's images (seed 001 sec. 4.2 b: the fan on the flat
//! board at several poses).
//!
//! # The model
//!
//! On a plane the stripe is straight, and its cross-profile is the Gaussian of sigma
//!
//! ```text
//!  w^2 = sigma_psf^2 + (s a . n)^2 = sigma_psf^2 + g^2 s^2
//! ```
//!
//! (`s` the sheet's Gaussian thickness, mm; `a` the image of a step of 1 mm off the
//! laser plane within the board, px/mm; `n` the stripe's image normal; the
//! simulator's `internal::optics`, the validated "sheared straight line" case). The
//! geometric factor `g = |a . n|` is known per stripe point from the calibration
//! itself: the board's plane of that pose (from its `--laser-board` image, the pose
//! of [`super::pnp`]) and the fitted laser plane (`n_L`) give the lit band on the
//! board, the board point moving by `dP/dx = g_B / |g_B|^2` with
//! `g_B = n_L - (n_L . n_B) n_B` (the in-board gradient of the distance from the laser
//! plane); the point itself is the camera ray of the stripe centre met with the board
//! plane (seed Eq. 6 with the board as the plane), and `a`, the line's tangent and so
//! `n` are its images through the calibrated camera (seed Eq. 1, distortion
//! included; central differences of [`DIFF_MM`]). The poses differ in distance and
//! tilt, so `g` differs between images (on the simulator's default three boards
//! 17.66, 19.42 and 20.04 px/mm), and `sigma_psf^2`, `s^2` are the linear least-squares fit of
//! `w^2` against `g^2` over the images.
//!
//! # The width of each stripe point
//!
//! Per image column of a stripe centre (the laser step's column centroids,
//! [`super::stripe`]): a Gaussian plus a constant fitted by Gauss-Newton (LM-damped)
//! to the column's grey levels within [`FIT_HALF_WINDOW_PX`] rows of the centre; a
//! straight line at the image angle `theta` has the column sigma `w / cos theta`
//! (`tan theta` the local slope of the centres over [`SLOPE_HALF_SPAN_PX`] columns),
//! so `w = sigma_col cos theta`. The width is that of the sampled image: a pixel's
//! box, when the sensor integrates over it, is part of the blur the stripe centres
//! see and is in `sigma_psf` (the renderer samples at pixel centres).
//!
//! Steger's `stripe_sigma_px` ([`crate::steger`]) is not used: it is a
//! seed for the extractor's smoothing scale, the median over runs of the second
//! moments of a column and a row cut combined by their "parallel sum" with the pixel
//! box's 1/12 px^2 taken off. On this step's stripes (along the image rows) the row
//! cut runs along the stripe, where its moment is not the width; measured on the
//! simulator's psf-model laser images (`tests/calib_internal.rs`,
//! `psf_and_sheet_from_psf_laser_frames`) it reads 23 % under to 8 % over the
//! closed-form width (PSF 0.6-1.5 px, sheet 0.03-0.12 mm),
//! while this fit reads within 0.1 %.
//!
//! # The fit
//!
//! Per image `k`: the stripe points' `w_i^2` and `g_i^2`, outliers beyond
//! [`OUTLIER_MADS`] median absolute deviations of `w^2` dropped (a print edge along
//! the stripe, a speck), then the means `y_k`, `x_k` and the standard error of `y_k`,
//! with the width's systematic error [`SYSTEMATIC_W2`] in quadrature.
//! Weighted least squares of `y = sigma_psf^2 + s^2 x` over the images; the
//! covariance is `(X^T W X)^-1` scaled by the reduced chi-square when above 1 (the
//! images' own scatter beyond their standard errors; with two images there is no
//! dof and the standard errors alone set it). A negative `s^2` (or `sigma_psf^2`)
//! is refitted with it held at zero (its standard deviation then the one-parameter
//! fit's). The standard deviations of `sigma_psf` and `s` are
//! `sd(sigma^2) / (2 sigma)` (first order; a value held at zero gets
//! `sqrt(sd(value^2))`, a bound).
//!
//! **When the poses do not separate them** (the `g` of all images nearly equal, or
//! a single image), the unconstrained fit's standard deviation of `sigma_psf^2`
//! exceeds [`MAX_PSF_VAR_SD_PX2`]; then neither is determined, only bounds are:
//! `sigma_psf <= sqrt(min_k y_k)` (the sheet adds width) and `s <= sqrt(min_k y_k /
//! x_k)`. [`BlurFit::determined`] is false and the command stores neither key: no
//! correction is better than a wrong PSF (the step before stored Steger's width as
//! the PSF, 1.59 px against 1.0 on the simulator's default psf-model scene, and
//! over-corrected the sweep's tooth heights by 12.7 um on average; BENCHMARKS.md).
//!
//! Not modelled: a PSF that changes with the board's distance (defocus) is taken in
//! part for the sheet (one PSF for all poses); the sheet's thickness is taken the
//! same at every distance from the laser.

use super::stripe::column_centroids;
use super::{CameraModel, InternalCalibError};
use crate::rig::Plane;
use nalgebra::{Matrix4, Vector3, Vector4};
use serde::Serialize;
use std::path::PathBuf;
use threadcam_host::calib::detect::GreyF32;

/// Half window of the column fit (rows either side of the centre): 5 sigmas of a
/// 1.6 px stripe, wide enough for the constant.
pub const FIT_HALF_WINDOW_PX: isize = 8;
/// Half span (columns) of the local line through the centres that gives the slope.
pub const SLOPE_HALF_SPAN_PX: f64 = 12.0;
/// Fewest centres in the slope's span.
pub const MIN_SLOPE_POINTS: usize = 8;
/// Fewest widths an image must give to be used.
pub const MIN_WIDTH_POINTS: usize = 20;
/// Outlier cut of the per-image widths, in median absolute deviations of `w^2`
/// (scaled to a normal sigma).
pub const OUTLIER_MADS: f64 = 4.0;
/// Largest standard deviation of the fitted `sigma_psf^2` (px^2) for the PSF to
/// count as determined: the blur's tooth-height bias is about -8 um per px^2 of
/// variance (issue 19), so this is about 1.2 um of tooth height.
pub const MAX_PSF_VAR_SD_PX2: f64 = 0.15;
/// Systematic error of an image's mean `w^2`, relative: 0.2 %, twice the largest
/// per-image deviation of the measured width from the closed form (0.10 %) on the
/// simulator's psf-model laser steps (PSF 0.6-1.5 px, sheet 0.03-0.12 mm; example
/// `calib_blur_sweep`). Without it two images have no estimate of it and the fit's
/// standard deviations would be the noise's alone.
pub const SYSTEMATIC_W2: f64 = 0.002;
/// Central-difference step of the projection Jacobian (mm).
pub const DIFF_MM: f64 = 1e-3;

/// One stripe point's width and geometric factor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WidthPoint {
    /// Column (px).
    pub u: f64,
    /// Fitted centre row (px).
    pub v: f64,
    /// Cross-profile Gaussian sigma (px, normal to the stripe).
    pub width_px: f64,
    /// `g = |a . n|` (px per mm of sheet).
    pub g_px_per_mm: f64,
}

/// One laser image's summary.
#[derive(Clone, Debug, Serialize)]
pub struct WidthImage {
    /// The stripe image.
    pub stripe_image: PathBuf,
    /// Widths used (after the outlier cut).
    pub points: usize,
    /// Dropped as outliers.
    pub outliers: usize,
    /// `sqrt(mean w^2)` (px).
    pub width_px: f64,
    /// `mean w^2` (px^2).
    pub mean_w2_px2: f64,
    /// Its standard error (px^2).
    pub sem_w2_px2: f64,
    /// `sqrt(mean g^2)` (px/mm).
    pub g_px_per_mm: f64,
    /// `mean g^2` (px^2/mm^2).
    pub mean_g2: f64,
}

/// The fitted PSF and sheet.
#[derive(Clone, Debug, Serialize)]
pub struct BlurFit {
    /// Per image.
    pub images: Vec<WidthImage>,
    /// Whether the poses separate the PSF from the sheet (module doc).
    pub determined: bool,
    /// Why not, when not.
    pub reason: Option<String>,
    /// The unconstrained fit's standard deviation of `sigma_psf^2` (px^2): the
    /// separation criterion (at most [`MAX_PSF_VAR_SD_PX2`]).
    pub psf_var_sd_unconstrained_px2: f64,
    /// Fitted `sigma_psf^2` (px^2) and its standard deviation.
    pub psf_var_px2: f64,
    /// See `psf_var_px2`.
    pub psf_var_sd_px2: f64,
    /// Fitted `s^2` (mm^2) and its standard deviation.
    pub sheet_var_mm2: f64,
    /// See `sheet_var_mm2`.
    pub sheet_var_sd_mm2: f64,
    /// Correlation of the two.
    pub correlation: f64,
    /// `sigma_psf` (px) and its standard deviation.
    pub psf_sigma_px: f64,
    /// See `psf_sigma_px`.
    pub psf_sigma_sd_px: f64,
    /// `s` (mm) and its standard deviation.
    pub sheet_mm: f64,
    /// See `sheet_mm`.
    pub sheet_sd_mm: f64,
    /// Which value was held at zero (`"sheet"`, `"psf"`), if one was.
    pub held_at_zero: Option<&'static str>,
    /// Reduced chi-square of the fit over the images (`None` with two images).
    pub chi2_per_dof: Option<f64>,
    /// Upper bound of `sigma_psf` from the narrowest image (px).
    pub psf_sigma_max_px: f64,
    /// Upper bound of `s` (mm).
    pub sheet_max_mm: f64,
}

/// `(sigma_col, mu)` of a Gaussian plus constant fitted to column `u` of `img`
/// around row `c`; `None` when it does not converge to a plausible stripe.
fn column_gaussian(img: &GreyF32, u: isize, c: f64) -> Option<(f64, f64)> {
    let c0 = c.round() as isize;
    let ys: Vec<f64> = (c0 - FIT_HALF_WINDOW_PX..=c0 + FIT_HALF_WINDOW_PX)
        .map(|y| y as f64)
        .collect();
    let vs: Vec<f64> = (c0 - FIT_HALF_WINDOW_PX..=c0 + FIT_HALF_WINDOW_PX)
        .map(|y| f64::from(img.get(u, y)))
        .collect();
    let lo = vs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi - lo <= 0.0 {
        return None;
    }
    // Start: moments of the levels above the lowest.
    let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
    for (y, v) in ys.iter().zip(&vs) {
        let w = v - lo;
        m0 += w;
        m1 += w * y;
        m2 += w * y * y;
    }
    let mu0 = m1 / m0;
    let s0 = (m2 / m0 - mu0 * mu0).max(0.25).sqrt();
    // p = (background, amplitude, mu, sigma).
    let mut p = Vector4::new(lo, hi - lo, mu0, s0);
    let resid = |p: &Vector4<f64>| -> f64 {
        ys.iter()
            .zip(&vs)
            .map(|(y, v)| {
                let d = y - p[2];
                let f = p[0] + p[1] * (-d * d / (2.0 * p[3] * p[3])).exp();
                (v - f) * (v - f)
            })
            .sum()
    };
    let mut cost = resid(&p);
    let mut lambda = 1e-3;
    for _ in 0..50 {
        let mut jtj = Matrix4::zeros();
        let mut jtr = Vector4::zeros();
        for (y, v) in ys.iter().zip(&vs) {
            let d = y - p[2];
            let e = (-d * d / (2.0 * p[3] * p[3])).exp();
            let f = p[0] + p[1] * e;
            let j = Vector4::new(
                1.0,
                e,
                p[1] * e * d / (p[3] * p[3]),
                p[1] * e * d * d / (p[3] * p[3] * p[3]),
            );
            jtj += j * j.transpose();
            jtr += j * (v - f);
        }
        let mut damped = jtj;
        for k in 0..4 {
            damped[(k, k)] *= 1.0 + lambda;
        }
        let step = damped.lu().solve(&jtr)?;
        let q = p + step;
        if q[3] <= 0.0 {
            lambda *= 10.0;
            continue;
        }
        let c1 = resid(&q);
        if c1 <= cost {
            let done = step.norm() < 1e-9 * (1.0 + p.norm());
            p = q;
            cost = c1;
            lambda = (lambda * 0.1).max(1e-9);
            if done {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e9 {
                break;
            }
        }
    }
    let ok = p[1] > 0.0 && (0.3..6.0).contains(&p[3]) && (p[2] - c).abs() < 2.0;
    ok.then_some((p[3], p[2]))
}

/// Stripe widths `(u, v, w)` (px) in `stripe` inside the board polygon `region`
/// where the board image is uniform (the centres of [`column_centroids`]; module
/// doc, "The width of each stripe point").
pub fn stripe_widths(
    stripe: &GreyF32,
    board: &GreyF32,
    region: &[(f64, f64)],
) -> Vec<(f64, f64, f64)> {
    let centres = column_centroids(stripe, board, region);
    let mut out = Vec::new();
    for &(u, v) in &centres {
        let near: Vec<(f64, f64)> = centres
            .iter()
            .filter(|c| (c.0 - u).abs() <= SLOPE_HALF_SPAN_PX)
            .copied()
            .collect();
        if near.len() < MIN_SLOPE_POINTS {
            continue;
        }
        let n = near.len() as f64;
        let (mu, mv) = (
            near.iter().map(|c| c.0).sum::<f64>() / n,
            near.iter().map(|c| c.1).sum::<f64>() / n,
        );
        let suu: f64 = near.iter().map(|c| (c.0 - mu).powi(2)).sum();
        let suv: f64 = near.iter().map(|c| (c.0 - mu) * (c.1 - mv)).sum();
        if suu <= 0.0 {
            continue;
        }
        let slope = suv / suu;
        if let Some((sc, mu_v)) = column_gaussian(stripe, u as isize, v) {
            out.push((u, mu_v, sc / slope.hypot(1.0)));
        }
    }
    out
}

/// The geometric factor `g = |a . n|` (px per mm of sheet) at the stripe centre
/// `(u, v)` on the board plane `board`, laser plane `laser` (module doc).
pub fn band_factor(cam: &CameraModel, laser: &Plane, board: &Plane, u: f64, v: f64) -> Option<f64> {
    let ray = cam.ray(u, v)?;
    let p = ray * board.ray_parameter(&ray)?;
    let (nl, nb) = (laser.normal(), board.normal());
    let gb = nl - nl.dot(&nb) * nb;
    if gb.norm_squared() < 1e-12 {
        return None;
    }
    let dpdx = gb / gb.norm_squared();
    let dir = nl.cross(&nb).normalize();
    let diff = |d: &Vector3<f64>| -> Option<[f64; 2]> {
        let a = cam.project(&(p + d * DIFF_MM))?;
        let b = cam.project(&(p - d * DIFF_MM))?;
        Some([(a.0 - b.0) / (2.0 * DIFF_MM), (a.1 - b.1) / (2.0 * DIFF_MM)])
    };
    let (a, t) = (diff(&dpdx)?, diff(&dir)?);
    let lt = t[0].hypot(t[1]);
    if lt.is_nan() || lt <= 0.0 {
        return None;
    }
    let g = ((a[0] * -t[1] + a[1] * t[0]) / lt).abs();
    g.is_finite().then_some(g)
}

/// The summary of one image's points (outliers cut; module doc, "The fit"); `None`
/// with fewer than [`MIN_WIDTH_POINTS`].
pub fn summarise(stripe_image: PathBuf, pts: &[WidthPoint]) -> Option<WidthImage> {
    let mut w2: Vec<f64> = pts.iter().map(|p| p.width_px * p.width_px).collect();
    if w2.len() < MIN_WIDTH_POINTS {
        return None;
    }
    w2.sort_by(f64::total_cmp);
    let med = w2[w2.len() / 2];
    let mut dev: Vec<f64> = w2.iter().map(|x| (x - med).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let mad = 1.4826 * dev[dev.len() / 2];
    let keep: Vec<&WidthPoint> = pts
        .iter()
        .filter(|p| (p.width_px * p.width_px - med).abs() <= OUTLIER_MADS * mad.max(1e-9))
        .collect();
    if keep.len() < MIN_WIDTH_POINTS {
        return None;
    }
    let n = keep.len() as f64;
    let mean_w2 = keep.iter().map(|p| p.width_px.powi(2)).sum::<f64>() / n;
    let var = keep
        .iter()
        .map(|p| (p.width_px.powi(2) - mean_w2).powi(2))
        .sum::<f64>()
        / (n - 1.0);
    let mean_g2 = keep.iter().map(|p| p.g_px_per_mm.powi(2)).sum::<f64>() / n;
    Some(WidthImage {
        stripe_image,
        points: keep.len(),
        outliers: pts.len() - keep.len(),
        width_px: mean_w2.sqrt(),
        mean_w2_px2: mean_w2,
        sem_w2_px2: (var / n).sqrt(),
        g_px_per_mm: mean_g2.sqrt(),
        mean_g2,
    })
}

/// Weighted least squares of `y = c0 + c1 x` (module doc, "The fit"): the two, their
/// covariance `[[v00, v01], [v01, v11]]` (chi-square scaled) and the reduced
/// chi-square; `None` when singular.
fn wls(x: &[f64], y: &[f64], wt: &[f64]) -> Option<([f64; 2], [f64; 3], Option<f64>)> {
    let (mut s, mut sx, mut sxx, mut sy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for ((x, y), w) in x.iter().zip(y).zip(wt) {
        s += w;
        sx += w * x;
        sxx += w * x * x;
        sy += w * y;
        sxy += w * x * y;
    }
    let det = s * sxx - sx * sx;
    if !(det.is_finite() && det > 1e-300 * s * sxx) || det <= 0.0 {
        return None;
    }
    let c1 = (s * sxy - sx * sy) / det;
    let c0 = (sy - c1 * sx) / s;
    let dof = x.len().saturating_sub(2);
    let chi2: f64 = x
        .iter()
        .zip(y)
        .zip(wt)
        .map(|((x, y), w)| w * (y - c0 - c1 * x).powi(2))
        .sum();
    let red = (dof > 0).then(|| chi2 / dof as f64);
    let scale = red.map_or(1.0, |r| r.max(1.0));
    Some((
        [c0, c1],
        [sxx / det * scale, -sx / det * scale, s / det * scale],
        red,
    ))
}

/// The fit over the images' summaries (module doc, "The fit").
pub fn fit(images: Vec<WidthImage>) -> BlurFit {
    let x: Vec<f64> = images.iter().map(|i| i.mean_g2).collect();
    let y: Vec<f64> = images.iter().map(|i| i.mean_w2_px2).collect();
    // Standard errors and the width's systematic error in quadrature.
    let wt: Vec<f64> = images
        .iter()
        .map(|i| 1.0 / (i.sem_w2_px2.powi(2) + (SYSTEMATIC_W2 * i.mean_w2_px2).powi(2)))
        .collect();
    let ymin_idx = (0..images.len()).min_by(|&a, &b| y[a].total_cmp(&y[b]));
    let psf_max = ymin_idx.map_or(f64::NAN, |k| y[k].sqrt());
    let sheet_max = (0..images.len())
        .map(|k| (y[k] / x[k]).sqrt())
        .fold(f64::INFINITY, f64::min);
    let mut f = BlurFit {
        images,
        determined: false,
        reason: None,
        psf_var_sd_unconstrained_px2: f64::INFINITY,
        psf_var_px2: f64::NAN,
        psf_var_sd_px2: f64::NAN,
        sheet_var_mm2: f64::NAN,
        sheet_var_sd_mm2: f64::NAN,
        correlation: f64::NAN,
        psf_sigma_px: f64::NAN,
        psf_sigma_sd_px: f64::NAN,
        sheet_mm: f64::NAN,
        sheet_sd_mm: f64::NAN,
        held_at_zero: None,
        chi2_per_dof: None,
        psf_sigma_max_px: psf_max,
        sheet_max_mm: sheet_max,
    };
    if f.images.len() < 2 {
        f.reason = Some(format!(
            "{} laser image(s) with a measurable stripe: the PSF and the sheet need at least two poses",
            f.images.len()
        ));
        return f;
    }
    let Some((c, cov, red)) = wls(&x, &y, &wt) else {
        f.reason = Some(
            "the poses image the sheet equally wide (g the same in every image): the PSF and the sheet are not separated".into(),
        );
        return f;
    };
    f.psf_var_sd_unconstrained_px2 = cov[0].sqrt();
    f.chi2_per_dof = red;
    let (mut c0, mut c1, mut v0, mut v1, mut v01) = (c[0], c[1], cov[0], cov[2], cov[1]);
    if c1 < 0.0 || c0 < 0.0 {
        // One value held at zero: the one-parameter fit of the other.
        let scale = |chi2: f64| {
            let dof = x.len() - 1;
            (chi2 / dof as f64).max(1.0)
        };
        if c1 < 0.0 {
            let sw: f64 = wt.iter().sum();
            c0 = y.iter().zip(&wt).map(|(y, w)| w * y).sum::<f64>() / sw;
            let chi2 = y.iter().zip(&wt).map(|(y, w)| w * (y - c0).powi(2)).sum();
            // s^2's spread: the unconstrained fit's (a bound).
            (c1, v0, v1, v01) = (0.0, scale(chi2) / sw, cov[2], 0.0);
            f.held_at_zero = Some("sheet");
        } else {
            let sxx: f64 = x.iter().zip(&wt).map(|(x, w)| w * x * x).sum();
            c1 = x
                .iter()
                .zip(&y)
                .zip(&wt)
                .map(|((x, y), w)| w * x * y)
                .sum::<f64>()
                / sxx;
            let chi2 = x
                .iter()
                .zip(&y)
                .zip(&wt)
                .map(|((x, y), w)| w * (y - c1 * x).powi(2))
                .sum();
            (c0, v0, v1, v01) = (0.0, cov[0], scale(chi2) / sxx, 0.0);
            f.held_at_zero = Some("psf");
        }
    }
    f.psf_var_px2 = c0;
    f.psf_var_sd_px2 = v0.sqrt();
    f.sheet_var_mm2 = c1;
    f.sheet_var_sd_mm2 = v1.sqrt();
    f.correlation = v01 / (v0 * v1).sqrt();
    let sd_of_root = |val: f64, sd_sq: f64| {
        if val > 0.0 {
            sd_sq / (2.0 * val.sqrt())
        } else {
            sd_sq.sqrt()
        }
    };
    f.psf_sigma_px = c0.max(0.0).sqrt();
    f.psf_sigma_sd_px = sd_of_root(c0, f.psf_var_sd_px2);
    f.sheet_mm = c1.max(0.0).sqrt();
    f.sheet_sd_mm = sd_of_root(c1, f.sheet_var_sd_mm2);
    if f.psf_var_sd_unconstrained_px2 > MAX_PSF_VAR_SD_PX2 {
        f.reason = Some(format!(
            "the poses do not separate the PSF from the sheet (g {:.2}-{:.2} px/mm over the images; sd of sigma_psf^2 {:.3} px^2 > {MAX_PSF_VAR_SD_PX2}): place the boards at more different distances or tilts",
            x.iter().copied().fold(f64::INFINITY, f64::min).sqrt(),
            x.iter().copied().fold(0.0, f64::max).sqrt(),
            f.psf_var_sd_unconstrained_px2
        ));
        return f;
    }
    if crate::blur::check_sigma(f.psf_sigma_px).is_err() || f.sheet_mm > 1.0 {
        f.reason = Some(format!(
            "the fitted PSF {:.3} px / sheet {:.4} mm are outside what a rig file holds (0..=4 px, 0..=1 mm)",
            f.psf_sigma_px, f.sheet_mm
        ));
        return f;
    }
    f.determined = true;
    f
}

/// Per laser image, its stripe points (`None`: too few measurable widths).
pub type PerImage = Vec<Option<Vec<WidthPoint>>>;

/// The blur step over the laser poses of `laser` (module doc): per pose its stripe
/// and board images (re-read), the board region and plane found by step (b), and
/// the fitted laser plane. An image that cannot be read is bad input; one without
/// enough measurable widths is left out of the fit (listed in the `Vec` as `None`).
pub fn calibrate_blur(
    cam: &CameraModel,
    laser: &super::LaserFit,
) -> Result<(BlurFit, PerImage), InternalCalibError> {
    let mut per_image = Vec::new();
    let mut summaries = Vec::new();
    for pose in &laser.poses {
        let open = |p: &PathBuf| {
            GreyF32::open(p).map_err(|e| InternalCalibError::Unreadable {
                path: p.clone(),
                detail: e.to_string(),
            })
        };
        let stripe = open(&pose.stripe_image)?;
        let board = open(&pose.board_image)?;
        let pts: Vec<WidthPoint> = stripe_widths(&stripe, &board, &pose.region_px)
            .into_iter()
            .filter_map(|(u, v, w)| {
                let g = band_factor(cam, &laser.plane, &pose.board_plane, u, v)?;
                Some(WidthPoint {
                    u,
                    v,
                    width_px: w,
                    g_px_per_mm: g,
                })
            })
            .collect();
        match summarise(pose.stripe_image.clone(), &pts) {
            Some(s) => {
                summaries.push(s);
                per_image.push(Some(pts));
            }
            None => per_image.push(None),
        }
    }
    Ok((fit(summaries), per_image))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(pts: &[(f64, f64)]) -> Vec<WidthImage> {
        pts.iter()
            .map(|&(g, w)| WidthImage {
                stripe_image: PathBuf::new(),
                points: 100,
                outliers: 0,
                width_px: w,
                mean_w2_px2: w * w,
                sem_w2_px2: 1e-3,
                g_px_per_mm: g,
                mean_g2: g * g,
            })
            .collect()
    }

    #[test]
    fn the_fit_separates_psf_and_sheet_when_g_differs() {
        let (sigma, s) = (1.0f64, 0.075f64);
        let w = |g: f64| (sigma * sigma + g * g * s * s).sqrt();
        let f = fit(img(&[(17.0, w(17.0)), (19.0, w(19.0)), (21.0, w(21.0))]));
        assert!(f.determined, "{:?}", f.reason);
        assert!((f.psf_sigma_px - sigma).abs() < 1e-6, "{}", f.psf_sigma_px);
        assert!((f.sheet_mm - s).abs() < 1e-8, "{}", f.sheet_mm);
        assert!(f.psf_sigma_sd_px > 0.0 && f.sheet_sd_mm > 0.0);
    }

    #[test]
    fn equal_g_is_not_separated_and_only_bounds_are_given() {
        let f = fit(img(&[(19.0, 1.6), (19.0 + 1e-4, 1.6), (19.0 - 1e-4, 1.6)]));
        assert!(!f.determined);
        assert!(
            f.reason.as_deref().unwrap_or("").contains("not separate"),
            "{:?}",
            f.reason
        );
        assert!((f.psf_sigma_max_px - 1.6).abs() < 1e-12);
        assert!((f.sheet_max_mm - 1.6 / 19.0001).abs() < 1e-4);
        let one = fit(img(&[(19.0, 1.6)]));
        assert!(!one.determined && one.reason.is_some());
    }

    #[test]
    fn a_width_that_does_not_grow_with_g_is_a_psf_alone() {
        // The distance model's stripe: the same width at every pose.
        let f = fit(img(&[(17.0, 1.56), (19.0, 1.5601), (21.0, 1.5599)]));
        assert!(f.determined, "{:?}", f.reason);
        assert!((f.psf_sigma_px - 1.56).abs() < 1e-3);
        assert!(f.sheet_mm < 0.005, "{}", f.sheet_mm);
    }
}
