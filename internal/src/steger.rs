//! The floating-point reference stripe-centre extractor (seed 001 sec. 5.3: "the local
//! threshold extraction algorithm \[30\] and Steger algorithm \[31\]"): a local threshold
//! picks the stripe's pixels, Steger's Hessian method puts a sub-pixel centre on each.
//!
//! ```text
//! grey u8 ─► local threshold: I - mean_(2R+1)^2(I) > T   (candidates, integral image)
//!         ─► Gaussian derivatives r_x r_y r_xx r_xy r_yy at sigma (sampled kernels)
//!         ─► Hessian eigenvector n of the most negative eigenvalue (the stripe normal)
//!         ─► t = -(∇r . n) / (n^T H n): the first derivative along n vanishes at p + t n
//!         ─► keep |t n_x|, |t n_y| <= 0.5 px (the centre lies in this pixel), -lambda
//!            above a fraction of the strongest: one point per cross-section
//! ```
//!
//! Units: pixels, the house convention (pixel `(i, j)` covers `i - 0.5 .. i + 0.5`, its
//! centre is the integer coordinate; the same as the simulator's truth `px`).
//!
//! # sigma
//!
//! Steger's condition for a bar of half-width `w` is `sigma >= w / sqrt 3`; for the
//! Gaussian-profile laser stripe any sigma keeps the centre, a larger one averages more
//! noise. [`StegerOptions::sigma_px`] `None` estimates the stripe's Gaussian width from
//! the image (second moments across the candidate runs) and uses 1.2 times it.
//!
//! # Curvature: the 2-D estimate and the normal profile
//!
//! Smoothing a curved stripe in 2-D moves its ridge towards the centre of curvature by
//! `kappa sigma^2 / 2` (a line `y = kappa x^2 / 2` smoothed along `x` is the mixture of
//! copies shifted by `kappa x^2 / 2`, mean `kappa sigma^2 / 2`). On this rig the thread's
//! radial direction is foreshortened about four times in the image (0.19 mm/px radially,
//! 0.05 mm/px axially), so a crest arc of 0.5 mm becomes a 37 px curve and the shift,
//! 0.03 px, is 6 um radially: twice that off the tooth height. [`CentreMode::Normal`]
//! (under every ghost mode) therefore evaluates Steger's first and second derivative along the
//! normal only, on the profile sampled along `n` (Keys' cubic interpolation, not
//! bilinear: `interpolate`; 0.25 px steps) and smoothed
//! in 1-D: the same sub-pixel rule, no smoothing along the curve, no curvature term.
//! [`CentreMode::Hessian`] is the textbook 2-D form, kept for comparison (tests).
//!
//! # The mirror's ghost
//!
//! A back-silvered mirror shows a second, weaker and wider stripe (its front face),
//! which crosses the main one in the image (on the seed's rig it runs 0-12 px beside
//! it). Its flank under the main stripe is a sloped background, and a sloped
//! background moves a derivative-based centre towards it: on the renderer's frame 0
//! with a ghost of 8 % and no other noise, Steger's centres gave the tooth height
//! 15 um short. Two refinements remove it; both fit the profile along the normal at
//! each centre (raw samples, cubic interpolation, 0.25 px), take the fitted background's
//! parameters as medians over the centres within 5 px (the ghost changes slowly along
//! the stripe, speckle does not), and apply Steger's 1-D rule to the profile less that
//! background, so the smoothing's noise averaging is kept.
//!
//! - [`CentreMode::Ghost`] models the ghost as what it is, a second,
//!   wider Gaussian beside the stripe: peak, offset and width (held within 1.5-3
//!   stripe sigmas, which keeps speckle bumps, about one sigma wide, from passing for
//!   it) over `±7` stripe sigmas. Frame 0 with the 8 % ghost alone: 0.9 um short (with
//!   bilinear reads 2.0 um; without the ghost 0.04 um: the extraction is exact).
//! - [`CentreMode::GaussRamp`] takes the background for a parabola over `±2.5` stripe
//!   sigmas: it absorbs the ghost's slope and curvature, not its shape beyond (the
//!   same frame: 4.4 um short).
//!
//! On the internal sweep (BENCHMARKS.md) the ghost model gives the lower tooth height
//! and taper errors of the two, with speckle and without.
//!
//! Both are image-only, and both fail where it matters most: at the crests the ghost
//! lies on the stripe (about 1 px off on the sweep's rig: two Gaussians there cannot be
//! told apart), at the roots beyond the window, and under speckle most per-centre fits
//! fail (on sweep frame 7, 61 % without speckle, 76 % with). [`CentreMode::RigGhost`]
//! predicts the ghost through the calibrated rig instead ([`super::ghost`]: one offset,
//! peak and width a frame) and removes it from the image before the Normal-mode
//! centres; it needs the rig, so [`super::measure::measure_grey`] runs it.

use image::GrayImage;
use threadcam_host::stats::percentile;

/// Half-size of the local-threshold window (px): the mean is taken over
/// `(2 R + 1)^2` pixels. 7 (a 15 x 15 window) holds a stripe of sigma up to 3 px and
/// enough background on either side.
pub const LOCAL_WINDOW_RADIUS: u32 = 7;

/// Default smoothing sigma per estimated stripe sigma. Larger averages more speckle
/// along the normal, smaller lets the mirror's ghost stripe pull less; 1.2 was the
/// best of 1.0, 1.2 and 1.7 on the internal sweep's tooth height.
pub const SIGMA_PER_STRIPE_SIGMA: f64 = 1.2;

/// Step of the profile samples along the normal (px), in every mode but
/// [`CentreMode::Hessian`].
const STEP: f64 = 0.25;

/// Kernel half-length in sigmas.
const KERNEL_SIGMAS: f64 = 4.0;

/// Where the sub-pixel centre's derivatives are taken (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CentreMode {
    /// 2-D Gaussian derivatives (Steger 1998 as published).
    Hessian,
    /// The normal from the 2-D Hessian, the derivatives along it in 1-D.
    Normal,
    /// [`CentreMode::Normal`]'s centre with the background under the stripe removed:
    /// a parabola fitted beside a Gaussian, its slope and curvature the median over
    /// neighbours (module doc, "The mirror's ghost").
    GaussRamp,
    /// [`CentreMode::Normal`]'s centre with the ghost modelled: a second, wider
    /// Gaussian fitted beside the stripe, its parameters the median over neighbours,
    /// subtracted before Steger's 1-D rule (module doc).
    Ghost,
    /// [`CentreMode::Normal`] on the image less the ghost predicted through the rig
    /// ([`super::ghost`]; the default). It needs the rig:
    /// [`super::measure::steger_centres`] does it; [`extract`] alone gives the
    /// Normal-mode centres.
    RigGhost,
}

/// Extraction settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StegerOptions {
    /// Gaussian sigma (px); `None`: [`SIGMA_PER_STRIPE_SIGMA`] times the estimated
    /// stripe sigma (module doc), at least 0.8 px.
    pub sigma_px: Option<f64>,
    /// Local threshold: a candidate is brighter than its window's mean by this many
    /// grey levels; `None`: 20 % of (99.9th percentile - median) of the image, at
    /// least 8.
    pub threshold: Option<f64>,
    /// A centre is kept when its ridge strength `-lambda` is at least this fraction of
    /// the 90th percentile of all candidates' strengths (rejects the weak, wide ghost
    /// of a back-silvered mirror and noise).
    pub min_strength_fraction: f64,
    /// Where the derivatives are taken.
    pub mode: CentreMode,
    /// How the centres are corrected for the lens blur when the rig has a PSF (the
    /// pipeline applies it after the extraction).
    pub blur_model: super::blur::BlurModel,
}

impl Default for StegerOptions {
    fn default() -> Self {
        StegerOptions {
            sigma_px: None,
            threshold: None,
            min_strength_fraction: 0.25,
            mode: CentreMode::RigGhost,
            blur_model: super::blur::BlurModel::Local,
        }
    }
}

/// One sub-pixel stripe centre.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StripeCentre {
    /// Column (px, pixel centre = integer).
    pub x: f64,
    /// Row (px).
    pub y: f64,
    /// Unit normal of the stripe (across it).
    pub normal: [f64; 2],
    /// Ridge strength `-lambda` (grey levels / px^2 at sigma).
    pub strength: f64,
}

/// What the extraction did.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Extraction {
    /// The centres, in row-major order of their pixels.
    pub points: Vec<StripeCentre>,
    /// Sigma used (px).
    pub sigma_px: f64,
    /// The stripe's own Gaussian sigma as estimated (px).
    pub stripe_sigma_px: f64,
    /// Local threshold used (grey levels).
    pub threshold: f64,
    /// Pixels that passed the local threshold.
    pub candidates: usize,
    /// Where the centres came from.
    pub mode: CentreMode,
}

/// Why no extraction was possible.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StegerError {
    /// The image is too small for the kernels.
    #[error("image {width}x{height} is too small for stripe extraction (needs 16x16)")]
    TooSmall {
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
    },
    /// An option is out of range.
    #[error("stripe extractor: {0}")]
    BadOption(&'static str),
}

/// Sampled Gaussian kernels `g`, `g'`, `g''` on `-r..=r`, normalised so that they are
/// exact on constants, ramps and parabolas respectively.
struct Kernels {
    r: i64,
    g: Vec<f64>,
    g1: Vec<f64>,
    g2: Vec<f64>,
}

impl Kernels {
    fn new(sigma: f64, step: f64) -> Kernels {
        let r = (KERNEL_SIGMAS * sigma / step).ceil() as i64;
        let xs: Vec<f64> = (-r..=r).map(|k| k as f64 * step).collect();
        let mut g: Vec<f64> = xs
            .iter()
            .map(|x| (-x * x / (2.0 * sigma * sigma)).exp())
            .collect();
        let s: f64 = g.iter().sum();
        g.iter_mut().for_each(|v| *v /= s);
        // r_x of the ramp I = x is sum_k I(x+k) w(k) = sum_k k w(k) = 1 with w(k) = k g.
        let mut g1: Vec<f64> = xs.iter().zip(&g).map(|(x, g)| x * g).collect();
        let m1: f64 = xs.iter().zip(&g1).map(|(x, w)| x * w).sum();
        g1.iter_mut().for_each(|v| *v /= m1);
        // Second derivative: zero sum, and exact on I = x^2 / 2.
        let mut g2: Vec<f64> = xs
            .iter()
            .zip(&g)
            .map(|(x, g)| (x * x / (sigma * sigma) - 1.0) * g)
            .collect();
        let mean = g2.iter().sum::<f64>() / g2.len() as f64;
        g2.iter_mut().for_each(|v| *v -= mean);
        let m2: f64 = xs.iter().zip(&g2).map(|(x, w)| 0.5 * x * x * w).sum();
        g2.iter_mut().for_each(|v| *v /= m2);
        Kernels { r, g, g1, g2 }
    }
}

/// Clamped pixel read.
fn at(img: &GrayImage, x: i64, y: i64) -> f64 {
    let xc = x.clamp(0, i64::from(img.width()) - 1) as u32;
    let yc = y.clamp(0, i64::from(img.height()) - 1) as u32;
    f64::from(img.get_pixel(xc, yc).0[0])
}

/// Keys' cubic convolution weights (`a = -1/2`) of the four pixels around a
/// fractional offset `f` in `[0, 1)`: pixels at `-1, 0, 1, 2`.
fn keys_weights(f: f64) -> [f64; 4] {
    let w = |t: f64| {
        let t = t.abs();
        if t < 1.0 {
            (1.5 * t - 2.5) * t * t + 1.0
        } else if t < 2.0 {
            ((-0.5 * t + 2.5) * t - 4.0) * t + 2.0
        } else {
            0.0
        }
    };
    [w(1.0 + f), w(f), w(1.0 - f), w(2.0 - f)]
}

/// Sub-pixel read by Keys' cubic convolution (clamped at the border).
///
/// Not bilinear: bilinear interpolation averages over about a pixel (variance 1/6
/// px^2 on average) and, read along a curved stripe, moves its centre towards the
/// centre of curvature by about `0.1 / R` px (measured on a rendered ring: `-0.095 /
/// R`; 1 um radially at this rig's crests and roots, twice that off the tooth
/// height). Keys' kernel reproduces quadratics, so that term vanishes (the same ring:
/// module tests).
pub(crate) fn interpolate(img: &GrayImage, x: f64, y: f64) -> f64 {
    let (x0, y0) = (x.floor(), y.floor());
    let (wx, wy) = (keys_weights(x - x0), keys_weights(y - y0));
    let (xi, yi) = (x0 as i64, y0 as i64);
    let mut v = 0.0;
    for (j, wyj) in wy.iter().enumerate() {
        let row: f64 = wx
            .iter()
            .enumerate()
            .map(|(i, wxi)| wxi * at(img, xi + i as i64 - 1, yi + j as i64 - 1))
            .sum();
        v += wyj * row;
    }
    v
}

/// Gradient and Hessian `[r_x, r_y, r_xx, r_xy, r_yy]` at pixel `(x, y)`.
fn derivatives(img: &GrayImage, k: &Kernels, x: i64, y: i64) -> [f64; 5] {
    let mut d = [0.0; 5];
    for (j, dy) in (-k.r..=k.r).enumerate() {
        let (mut h0, mut h1, mut h2) = (0.0, 0.0, 0.0);
        for (i, dx) in (-k.r..=k.r).enumerate() {
            let v = at(img, x + dx, y + dy);
            h0 += v * k.g[i];
            h1 += v * k.g1[i];
            h2 += v * k.g2[i];
        }
        d[0] += h1 * k.g[j];
        d[1] += h0 * k.g1[j];
        d[2] += h2 * k.g[j];
        d[3] += h1 * k.g1[j];
        d[4] += h0 * k.g2[j];
    }
    d
}

/// Eigen-decomposition of the symmetric `[[a, b], [b, c]]`: the eigenvalue of largest
/// magnitude and its unit eigenvector.
fn principal(a: f64, b: f64, c: f64) -> (f64, [f64; 2]) {
    let mean = 0.5 * (a + c);
    let rad = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (l1, l2) = (mean + rad, mean - rad);
    let l = if l1.abs() >= l2.abs() { l1 } else { l2 };
    // (A - l I) v = 0: v = (b, l - a) or (l - c, b), whichever is better conditioned.
    let (v1, v2) = ([b, l - a], [l - c, b]);
    let n1 = v1[0].hypot(v1[1]);
    let n2 = v2[0].hypot(v2[1]);
    let v = if n1 >= n2 {
        if n1 > 0.0 {
            [v1[0] / n1, v1[1] / n1]
        } else {
            [1.0, 0.0]
        }
    } else {
        [v2[0] / n2, v2[1] / n2]
    };
    (l, v)
}

/// The integral image (sum table with a zero row and column), `(w + 1) * (h + 1)`.
fn integral(img: &GrayImage) -> Vec<u64> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut s = vec![0u64; (w + 1) * (h + 1)];
    for y in 0..h {
        let mut row = 0u64;
        for x in 0..w {
            row += u64::from(img.get_pixel(x as u32, y as u32).0[0]);
            s[(y + 1) * (w + 1) + x + 1] = s[y * (w + 1) + x + 1] + row;
        }
    }
    s
}

/// Runs the extractor on a grey frame (module doc).
pub fn extract(img: &GrayImage, opt: &StegerOptions) -> Result<Extraction, StegerError> {
    let (w, h) = img.dimensions();
    if w < 16 || h < 16 {
        return Err(StegerError::TooSmall {
            width: w,
            height: h,
        });
    }
    if let Some(s) = opt.sigma_px
        && !(s.is_finite() && (0.3..=20.0).contains(&s))
    {
        return Err(StegerError::BadOption("sigma must be within 0.3..20 px"));
    }
    if let Some(t) = opt.threshold
        && !(t.is_finite() && t > 0.0)
    {
        return Err(StegerError::BadOption("threshold must be > 0"));
    }
    if !(opt.min_strength_fraction.is_finite() && (0.0..1.0).contains(&opt.min_strength_fraction)) {
        return Err(StegerError::BadOption(
            "strength fraction must be within 0..1",
        ));
    }
    let threshold = opt.threshold.unwrap_or_else(|| {
        let mut hist = [0usize; 256];
        for p in img.pixels() {
            hist[p.0[0] as usize] += 1;
        }
        let n = (w as usize) * (h as usize);
        let level = |q: f64| {
            let target = (q * n as f64) as usize;
            let mut acc = 0;
            for (v, c) in hist.iter().enumerate() {
                acc += c;
                if acc > target {
                    return v as f64;
                }
            }
            255.0
        };
        (0.2 * (level(0.999) - level(0.5))).max(8.0)
    });

    // Local threshold.
    let sum = integral(img);
    let r = LOCAL_WINDOW_RADIUS as usize;
    let (wu, hu) = (w as usize, h as usize);
    let mut cand = Vec::new();
    for y in 0..hu {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(hu));
        for x in 0..wu {
            let v = f64::from(img.get_pixel(x as u32, y as u32).0[0]);
            if v < threshold {
                continue;
            }
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(wu));
            let s = sum[y1 * (wu + 1) + x1] + sum[y0 * (wu + 1) + x0]
                - sum[y0 * (wu + 1) + x1]
                - sum[y1 * (wu + 1) + x0];
            let mean = s as f64 / ((x1 - x0) * (y1 - y0)) as f64;
            if v - mean > threshold {
                cand.push((x as i64, y as i64));
            }
        }
    }

    let stripe_sigma = estimate_sigma(img, &cand);
    let sigma = match opt.sigma_px {
        Some(s) => s,
        None => (SIGMA_PER_STRIPE_SIGMA * stripe_sigma).max(0.8),
    };
    let k2 = Kernels::new(sigma, 1.0);
    let k1 = Kernels::new(sigma, STEP);

    let mut raw = Vec::with_capacity(cand.len());
    for &(x, y) in &cand {
        let d = derivatives(img, &k2, x, y);
        let (lambda, n) = principal(d[2], d[3], d[4]);
        if lambda >= 0.0 {
            continue;
        }
        let (t, strength) = match opt.mode {
            CentreMode::Hessian => {
                let den = d[2] * n[0] * n[0] + 2.0 * d[3] * n[0] * n[1] + d[4] * n[1] * n[1];
                (-(d[0] * n[0] + d[1] * n[1]) / den, -lambda)
            }
            CentreMode::Normal
            | CentreMode::GaussRamp
            | CentreMode::Ghost
            | CentreMode::RigGhost => {
                // The profile along n, smoothed and differentiated in 1-D at s = 0.
                let (mut r1, mut r2) = (0.0, 0.0);
                for (i, kk) in (-k1.r..=k1.r).enumerate() {
                    let s = kk as f64 * STEP;
                    let v = interpolate(img, x as f64 + s * n[0], y as f64 + s * n[1]);
                    r1 += v * k1.g1[i];
                    r2 += v * k1.g2[i];
                }
                if r2 >= 0.0 {
                    continue;
                }
                (-r1 / r2, -r2)
            }
        };
        if !t.is_finite() || (t * n[0]).abs() > 0.5 || (t * n[1]).abs() > 0.5 {
            continue;
        }
        raw.push(StripeCentre {
            x: x as f64 + t * n[0],
            y: y as f64 + t * n[1],
            normal: n,
            strength,
        });
    }
    let mut strengths: Vec<f64> = raw.iter().map(|p| p.strength).collect();
    let top = percentile(&mut strengths, 0.9);
    let keep = opt.min_strength_fraction * top;
    let mut points: Vec<StripeCentre> = raw.into_iter().filter(|p| p.strength >= keep).collect();
    if opt.mode == CentreMode::GaussRamp {
        points = refine_gauss_ramp(img, &points, stripe_sigma, &k1);
    } else if opt.mode == CentreMode::Ghost {
        points = refine_ghost(img, &points, stripe_sigma, &k1);
    }
    Ok(Extraction {
        points,
        sigma_px: sigma,
        stripe_sigma_px: stripe_sigma,
        threshold,
        candidates: cand.len(),
        mode: opt.mode,
    })
}

/// Half-width of the [`CentreMode::GaussRamp`] fit window, in stripe sigmas: wide
/// enough for the Gaussian's flanks and a background on either side, narrow enough
/// that the twice-as-wide ghost is a smooth background across it.
pub const GAUSS_RAMP_WINDOW_SIGMAS: f64 = 2.5;

/// Radius (px) of the neighbourhood along the stripe over which the background's
/// slope and curvature are taken as the median: the ghost changes over tens of
/// pixels, the speckle over one.
pub const GAUSS_RAMP_NEIGHBOURS_PX: f64 = 5.0;

/// The profile along `n` through `(x, y)`: `(s, grey)` every [`STEP`] px
/// for `|s| <= half` ([`interpolate`]).
fn profile_samples(img: &GrayImage, (x, y): (f64, f64), n: [f64; 2], half: f64) -> Vec<(f64, f64)> {
    let m = (half / STEP).ceil() as i64;
    (-m..=m)
        .map(|k| {
            let s = k as f64 * STEP;
            (s, interpolate(img, x + s * n[0], y + s * n[1]))
        })
        .collect()
}

/// A profile fit along a normal: the background's slope and curvature (grey levels
/// per px, per px², at the Normal-mode centre).
#[derive(Clone, Copy, Debug)]
struct ProfileFit {
    b1: f64,
    b2: f64,
}

/// Gauss-Newton on `v(s) = b0 + b1 s + b2 s^2 + a exp(-(s - c)^2 / (2 w^2))` over the
/// interpolated profile along `n` at `|s| <= GAUSS_RAMP_WINDOW_SIGMAS sigma` from
/// `(x, y)`. `None` when the fit does not converge in 15 steps, the peak is not
/// positive, the width leaves `sigma / 2 .. 2 sigma` or the centre moves by more than
/// a pixel.
fn fit_profile(img: &GrayImage, (x, y): (f64, f64), n: [f64; 2], sigma: f64) -> Option<ProfileFit> {
    use nalgebra::{Matrix6, Vector6};
    let samples = profile_samples(img, (x, y), n, GAUSS_RAMP_WINDOW_SIGMAS * sigma);
    let lo = samples.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = samples
        .iter()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max);
    // p = (a, c, w, b0, b1, b2)
    let mut p = Vector6::new(hi - lo, 0.0, sigma, lo, 0.0, 0.0);
    let mut converged = false;
    for _ in 0..15 {
        let mut jtj = Matrix6::<f64>::zeros();
        let mut jtr = Vector6::<f64>::zeros();
        for &(s, v) in &samples {
            let d = s - p[1];
            let w2 = p[2] * p[2];
            let e = (-d * d / (2.0 * w2)).exp();
            let model = p[3] + p[4] * s + p[5] * s * s + p[0] * e;
            let j = Vector6::new(
                e,
                p[0] * e * d / w2,
                p[0] * e * d * d / (w2 * p[2]),
                1.0,
                s,
                s * s,
            );
            jtj += j * j.transpose();
            jtr += j * (v - model);
        }
        let step = jtj.cholesky()?.solve(&jtr);
        p += step;
        if !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        if step[1].abs() < 1e-6 && step[2].abs() < 1e-6 {
            converged = true;
            break;
        }
    }
    let ok =
        converged && p[0] > 0.0 && p[2] > 0.5 * sigma && p[2] < 2.0 * sigma && p[1].abs() <= 1.0;
    ok.then_some(ProfileFit { b1: p[4], b2: p[5] })
}

/// The centres with their normals oriented (`n_y > 0`), so that the background
/// fits of neighbours compare (a slope or an offset changes sign with the normal).
fn oriented(pts: &[StripeCentre]) -> Vec<StripeCentre> {
    pts.iter()
        .map(|p| {
            let flip = p.normal[1] < 0.0 || (p.normal[1] == 0.0 && p.normal[0] < 0.0);
            let n = if flip {
                [-p.normal[0], -p.normal[1]]
            } else {
                p.normal
            };
            StripeCentre { normal: n, ..*p }
        })
        .collect()
}

/// For each centre, the indices of the centres with `Some` fit within `radius` px
/// whose normals are within 30 deg of its own (itself included).
fn neighbours<F>(pts: &[StripeCentre], fits: &[Option<F>], radius: f64) -> Vec<Vec<usize>> {
    use std::collections::HashMap;
    let key = |p: &StripeCentre| ((p.x / radius).floor() as i64, (p.y / radius).floor() as i64);
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (i, p) in pts.iter().enumerate() {
        if fits[i].is_some() {
            grid.entry(key(p)).or_default().push(i);
        }
    }
    pts.iter()
        .map(|p| {
            let (kx, ky) = key(p);
            let mut out = Vec::new();
            for gx in kx - 1..=kx + 1 {
                for gy in ky - 1..=ky + 1 {
                    for &j in grid.get(&(gx, gy)).into_iter().flatten() {
                        let q = &pts[j];
                        let near = (q.x - p.x).hypot(q.y - p.y) <= radius;
                        let along = q.normal[0] * p.normal[0] + q.normal[1] * p.normal[1] >= 0.866;
                        if near && along {
                            out.push(j);
                        }
                    }
                }
            }
            out
        })
        .collect()
}

/// Steger's 1-D rule on the profile along `p.normal` less `background(s)` (`s` in px
/// from `p`), twice from the centre found; `None` when the corrected profile has no
/// maximum within a pixel of `p`.
fn centre_less(
    img: &GrayImage,
    p: &StripeCentre,
    k1: &Kernels,
    background: impl Fn(f64) -> f64,
) -> Option<StripeCentre> {
    let (mut cx, mut cy) = (p.x, p.y);
    let mut t_sum = 0.0;
    for _ in 0..2 {
        let (mut r1, mut r2) = (0.0, 0.0);
        for (i, kk) in (-k1.r..=k1.r).enumerate() {
            let s = kk as f64 * STEP;
            let v = interpolate(img, cx + s * p.normal[0], cy + s * p.normal[1]);
            let v = v - background(s + t_sum);
            r1 += v * k1.g1[i];
            r2 += v * k1.g2[i];
        }
        if r2 >= 0.0 {
            return None;
        }
        let t = -r1 / r2;
        cx += t * p.normal[0];
        cy += t * p.normal[1];
        t_sum += t;
    }
    (t_sum.abs() <= 1.0).then_some(StripeCentre { x: cx, y: cy, ..*p })
}

/// The refinement both background modes share: `fit` at each (oriented) centre, the
/// fits of its neighbours within `radius` px handed to `background`, which returns
/// the background to take off the profile, then [`centre_less`].
fn refine<F: Copy, B: Fn(f64) -> f64>(
    img: &GrayImage,
    pts: &[StripeCentre],
    k1: &Kernels,
    radius: f64,
    fit: impl Fn(&StripeCentre) -> Option<F>,
    background: impl Fn(&[F]) -> B,
) -> Vec<StripeCentre> {
    let pts = oriented(pts);
    let fits: Vec<Option<F>> = pts.iter().map(fit).collect();
    let near = neighbours(&pts, &fits, radius);
    pts.iter()
        .zip(&near)
        .filter_map(|(p, js)| {
            let found: Vec<F> = js.iter().filter_map(|&j| fits[j]).collect();
            centre_less(img, p, k1, background(&found))
        })
        .collect()
}

/// [`CentreMode::GaussRamp`]: each centre's profile fitted with a free quadratic
/// background ([`fit_profile`]); the background's slope and curvature replaced by
/// their medians over the centres within [`GAUSS_RAMP_NEIGHBOURS_PX`]; then
/// [`centre_less`] that background. A centre whose own fit fails still gets its
/// neighbours' background (none without neighbours: plain [`CentreMode::Normal`]).
fn refine_gauss_ramp(
    img: &GrayImage,
    pts: &[StripeCentre],
    sigma: f64,
    k1: &Kernels,
) -> Vec<StripeCentre> {
    refine(
        img,
        pts,
        k1,
        GAUSS_RAMP_NEIGHBOURS_PX,
        |p| fit_profile(img, (p.x, p.y), p.normal, sigma),
        |found: &[ProfileFit]| {
            let (mut b1, mut b2): (Vec<f64>, Vec<f64>) = found.iter().map(|f| (f.b1, f.b2)).unzip();
            let (b1, b2) = (percentile(&mut b1, 0.5), percentile(&mut b2, 0.5));
            move |s: f64| b1 * s + b2 * s * s
        },
    )
}

/// Half-width of the [`CentreMode::Ghost`] fit window, in stripe sigmas: the ghost
/// (twice as wide) matters within about two of its widths of the stripe.
pub const GHOST_WINDOW_SIGMAS: f64 = 7.0;

/// Radius (px) of the neighbourhood over which the ghost's parameters are taken as
/// the median (15 px, tried with the ghost's width free: speckle-free tooth height
/// -9.6 um mean on the internal sweep against -1.7 um: the ghost's offset changes
/// faster than that).
pub const GHOST_NEIGHBOURS_PX: f64 = 5.0;

/// A ghost below this peak (grey levels) is not modelled.
const GHOST_MIN_LEVEL: f64 = 1.5;

/// A ghost beside a centre: peak (grey levels), offset along the oriented normal
/// from the centre (px) and sigma (px).
#[derive(Clone, Copy, Debug)]
struct GhostFit {
    a: f64,
    c: f64,
    w: f64,
}

/// Levenberg-Marquardt on `v(s) = b0 + a G(s - c, w) + a2 G(s - c2, w2)` over the
/// profile along `n` at `|s| <= GHOST_WINDOW_SIGMAS sigma`. `Some(a = 0)` when the
/// residual of the stripe alone shows no ghost; `None` when the fit fails or leaves the
/// plausible ranges (the ghost's width within 1.5-3 stripe sigmas: the renderer's is
/// twice the stripe's, a speckle bump about one; 1-6 sigmas let speckle pass for a
/// ghost: tooth height +7.5 um mean on the speckled sweep).
fn fit_ghost(img: &GrayImage, (x, y): (f64, f64), n: [f64; 2], sigma: f64) -> Option<GhostFit> {
    use nalgebra::{SMatrix, SVector};
    type V7 = SVector<f64, 7>;
    let half = GHOST_WINDOW_SIGMAS * sigma;
    let samples = profile_samples(img, (x, y), n, half);
    let mut lows: Vec<f64> = samples.iter().map(|p| p.1).collect();
    let lo = percentile(&mut lows, 0.1);
    let peak = samples
        .iter()
        .filter(|p| p.0.abs() <= 0.5)
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let a0 = peak - lo;
    // Where the stripe alone leaves most, smoothed over a pixel: the ghost's start.
    let res: Vec<f64> = samples
        .iter()
        .map(|&(s, v)| v - lo - a0 * (-s * s / (2.0 * sigma * sigma)).exp())
        .collect();
    let (mut best, mut at) = (f64::NEG_INFINITY, 0.0);
    for i in 2..res.len().saturating_sub(2) {
        let v = res[i - 2..=i + 2].iter().sum::<f64>() / 5.0;
        if v > best {
            best = v;
            at = samples[i].0;
        }
    }
    if best < GHOST_MIN_LEVEL {
        return Some(GhostFit {
            a: 0.0,
            c: 0.0,
            w: 0.0,
        });
    }
    let model = |p: &V7, s: f64| {
        let (d, d2) = (s - p[1], s - p[4]);
        let (e, e2) = (
            (-d * d / (2.0 * p[2] * p[2])).exp(),
            (-d2 * d2 / (2.0 * p[5] * p[5])).exp(),
        );
        (
            p[6] + p[0] * e + p[3] * e2,
            V7::from([
                e,
                p[0] * e * d / (p[2] * p[2]),
                p[0] * e * d * d / (p[2] * p[2] * p[2]),
                e2,
                p[3] * e2 * d2 / (p[5] * p[5]),
                p[3] * e2 * d2 * d2 / (p[5] * p[5] * p[5]),
                1.0,
            ]),
        )
    };
    let cost = |p: &V7| {
        samples
            .iter()
            .map(|&(s, v)| (v - model(p, s).0).powi(2))
            .sum::<f64>()
    };
    let mut p = V7::from([a0, 0.0, sigma, best, at, 2.0 * sigma, lo]);
    let mut c0 = cost(&p);
    let mut mu = 1e-3;
    for _ in 0..40 {
        let mut jtj = SMatrix::<f64, 7, 7>::zeros();
        let mut jtr = V7::zeros();
        for &(s, v) in &samples {
            let (f, j) = model(&p, s);
            jtj += j * j.transpose();
            jtr += j * (v - f);
        }
        let mut damped = jtj;
        for i in 0..7 {
            damped[(i, i)] += mu * jtj[(i, i)].max(1e-12);
        }
        let Some(step) = damped.cholesky().map(|c| c.solve(&jtr)) else {
            mu *= 10.0;
            continue;
        };
        let trial = p + step;
        let c1 = cost(&trial);
        if c1.is_finite() && c1 <= c0 {
            let done = (c0 - c1) <= 1e-10 * c0.max(1e-12);
            p = trial;
            c0 = c1;
            mu = (mu / 10.0).max(1e-9);
            if done {
                break;
            }
        } else {
            mu *= 10.0;
            if mu > 1e8 {
                break;
            }
        }
    }
    let ok = p[0] > 0.0
        && (0.5 * sigma..2.0 * sigma).contains(&p[2])
        && p[1].abs() <= 1.0
        && p[3] >= 0.0
        && (1.5 * sigma..3.0 * sigma).contains(&p[5])
        && p[4].abs() <= half;
    ok.then_some(GhostFit {
        a: p[3],
        c: p[4],
        w: p[5],
    })
}

/// [`CentreMode::Ghost`]: [`fit_ghost`] at each centre, the ghost's peak, offset and
/// width replaced by their medians over the centres within [`GHOST_NEIGHBOURS_PX`]
/// (the peak's median counts centres without a ghost as 0), then [`centre_less`]
/// that ghost.
fn refine_ghost(
    img: &GrayImage,
    pts: &[StripeCentre],
    sigma: f64,
    k1: &Kernels,
) -> Vec<StripeCentre> {
    refine(
        img,
        pts,
        k1,
        GHOST_NEIGHBOURS_PX,
        |p| fit_ghost(img, (p.x, p.y), p.normal, sigma),
        |found: &[GhostFit]| {
            let mut a: Vec<f64> = found.iter().map(|f| f.a).collect();
            let present = found.iter().filter(|f| f.a > 0.0);
            let (mut c, mut w): (Vec<f64>, Vec<f64>) = present.map(|f| (f.c, f.w)).unzip();
            let ga = percentile(&mut a, 0.5);
            let (ga, gc, gw) = if ga > 0.0 && !c.is_empty() {
                (ga, percentile(&mut c, 0.5), percentile(&mut w, 0.5))
            } else {
                (0.0, 0.0, 1.0)
            };
            move |s: f64| {
                let d = s - gc;
                ga * (-d * d / (2.0 * gw * gw)).exp()
            }
        },
    )
}

/// The stripe's Gaussian sigma (px) from the candidates: at the brightest pixel of
/// each candidate column run, the intensity-weighted second moments of the column and
/// row cuts over 6 px either side, combined to be independent of the stripe's angle;
/// the median over runs. Falls back to 1.5 px without runs.
fn estimate_sigma(img: &GrayImage, cand: &[(i64, i64)]) -> f64 {
    use std::collections::BTreeSet;
    let set: BTreeSet<(i64, i64)> = cand.iter().copied().collect();
    let mut moments = Vec::new();
    for &(x, y) in cand.iter().step_by(7) {
        if set.contains(&(x, y - 1)) {
            continue;
        }
        // (x, y) starts a vertical run: find its brightest pixel.
        let mut best = (at(img, x, y), y);
        let mut yy = y + 1;
        while set.contains(&(x, yy)) {
            let v = at(img, x, yy);
            if v > best.0 {
                best = (v, yy);
            }
            yy += 1;
        }
        let c = best.1;
        // Second moments of the cuts through the brightest pixel along y and x: for
        // a line at angle a they are sigma^2 / cos^2 a and sigma^2 / sin^2 a (plus the
        // pixel box's 1/12), so their "parallel sum" is sigma^2 at any angle.
        let moment = |dx: i64, dy: i64| {
            let base = (-8..=8)
                .map(|k| at(img, x + k * dx, c + k * dy))
                .fold(f64::INFINITY, f64::min);
            let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
            for k in -6..=6 {
                let v = (at(img, x + k * dx, c + k * dy) - base).max(0.0);
                m0 += v;
                m1 += v * k as f64;
                m2 += v * (k * k) as f64;
            }
            (m0 > 0.0).then(|| {
                let mean = m1 / m0;
                (m2 / m0 - mean * mean - 1.0 / 12.0).max(0.05)
            })
        };
        if let (Some(mv), Some(mh)) = (moment(0, 1), moment(1, 0)) {
            moments.push(mv * mh / (mv + mh));
        }
    }
    if moments.is_empty() {
        return 1.5;
    }
    percentile(&mut moments, 0.5).max(0.0625).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight Gaussian stripe at angle `a` through `(cx, cy)`, sigma `s`.
    fn stripe(w: u32, h: u32, cx: f64, cy: f64, a: f64, s: f64) -> GrayImage {
        let (nx, ny) = (-a.sin(), a.cos());
        GrayImage::from_fn(w, h, |x, y| {
            let d = (x as f64 - cx) * nx + (y as f64 - cy) * ny;
            image::Luma([(10.0 + 200.0 * (-d * d / (2.0 * s * s)).exp()).round() as u8])
        })
    }

    #[test]
    fn straight_stripes_are_centred_to_a_few_hundredths_of_a_pixel() {
        for mode in [
            CentreMode::Hessian,
            CentreMode::Normal,
            CentreMode::GaussRamp,
        ] {
            for (a, cy) in [(0.0, 30.3), (0.3, 31.77), (1.2, 29.5)] {
                let img = stripe(64, 64, 32.0, cy, a, 1.4);
                let opt = StegerOptions {
                    mode,
                    ..StegerOptions::default()
                };
                let e = extract(&img, &opt).unwrap();
                let stripe = e.sigma_px / SIGMA_PER_STRIPE_SIGMA;
                assert!((stripe - 1.4).abs() < 0.3, "sigma {stripe}");
                let (nx, ny) = (-f64::sin(a), a.cos());
                let inner: Vec<_> = e
                    .points
                    .iter()
                    .filter(|p| (p.x - 32.0).abs() < 20.0 && (p.y - 32.0).abs() < 20.0)
                    .collect();
                assert!(inner.len() > 25, "{mode:?} {a}: {} points", inner.len());
                // Grey levels rounded to u8: a few hundredths of a pixel per point,
                // no bias.
                let mut sum = 0.0;
                for p in &inner {
                    let d = (p.x - 32.0) * nx + (p.y - cy) * ny;
                    assert!(d.abs() < 0.05, "{mode:?} a {a}: off by {d} px");
                    sum += d;
                }
                let mean = sum / inner.len() as f64;
                assert!(mean.abs() < 0.01, "{mode:?} a {a}: mean {mean} px");
            }
        }
    }

    /// Mean signed offset (px, along the normal) of the centres within 20 px of
    /// the middle from the line at angle `a` through `(32, cy)`.
    fn mean_offset(img: &GrayImage, mode: CentreMode, a: f64, cy: f64) -> f64 {
        let opt = StegerOptions {
            mode,
            ..StegerOptions::default()
        };
        let e = extract(img, &opt).unwrap();
        let (nx, ny) = (-f64::sin(a), a.cos());
        let d: Vec<f64> = e
            .points
            .iter()
            .filter(|p| (p.x - 32.0).abs() < 20.0 && (p.y - 32.0).abs() < 20.0)
            .map(|p| (p.x - 32.0) * nx + (p.y - cy) * ny)
            .filter(|d| d.abs() < 2.0)
            .collect();
        assert!(d.len() > 25, "{mode:?}: {} points", d.len());
        d.iter().sum::<f64>() / d.len() as f64
    }

    #[test]
    fn the_gauss_ramp_fit_resists_a_ghost_beside_the_stripe() {
        // The renderer's ghost: 8 % of the stripe, twice its width, here 3 px aside.
        let (s, level, off) = (1.4, 0.08, 3.0);
        for a in [0.0, 0.4] {
            let cy = 30.3;
            let (nx, ny) = (-f64::sin(a), a.cos());
            let img = GrayImage::from_fn(64, 64, |x, y| {
                let d = (x as f64 - 32.0) * nx + (y as f64 - cy) * ny;
                let g = (-d * d / (2.0 * s * s)).exp();
                let dg = d - off;
                let ghost = level * (-dg * dg / (8.0 * s * s)).exp();
                image::Luma([(10.0 + 200.0 * (g + ghost)).round() as u8])
            });
            let normal = mean_offset(&img, CentreMode::Normal, a, cy);
            let ramp = mean_offset(&img, CentreMode::GaussRamp, a, cy);
            let ghost = mean_offset(&img, CentreMode::Ghost, a, cy);
            eprintln!(
                "ghost 3 px aside, angle {a}: Normal {normal:+.4} px, GaussRamp {ramp:+.4} px, Ghost {ghost:+.4} px"
            );
            // The derivative rule is pulled towards the ghost; the ramp fit removes
            // most of it.
            assert!(normal > 0.03, "a {a}: Normal {normal} px");
            assert!(
                ramp.abs() < 0.25 * normal,
                "a {a}: GaussRamp {ramp} px, Normal {normal} px"
            );
            // The ghost model is this ghost: nothing left.
            assert!(ghost.abs() < 0.05 * normal, "a {a}: Ghost {ghost} px");
        }
    }

    /// A ring of radius `r` (Gaussian of the distance to it, as the simulator
    /// renders stripes): the mean radial offset of the centres found (px).
    fn ring_offset(r: f64, mode: CentreMode) -> f64 {
        let (cx, cy, sigma) = (100.3, 100.7, 1.44);
        let img = GrayImage::from_fn(200, 200, |x, y| {
            let d = (f64::from(x) - cx).hypot(f64::from(y) - cy) - r;
            let v = 6.0 + 200.0 * (-d * d / (2.0 * sigma * sigma)).exp();
            image::Luma([v.round() as u8])
        });
        let opt = StegerOptions {
            mode,
            ..StegerOptions::default()
        };
        let e = extract(&img, &opt).unwrap();
        assert!(e.points.len() as f64 > 5.0 * r, "{} points", e.points.len());
        let off: Vec<f64> = e
            .points
            .iter()
            .map(|p| (p.x - cx).hypot(p.y - cy) - r)
            .collect();
        off.iter().sum::<f64>() / off.len() as f64
    }

    #[test]
    fn curved_stripes_keep_their_centre_along_the_normal_but_not_in_2d() {
        // Along the normal with cubic interpolation: no shift to the centre of
        // curvature (bilinear reads gave about -0.095 / R px: -0.0117 px at R 8,
        // -0.0077 px at R 12; cubic reads -0.0032 and -0.0012 px).
        for r in [8.0, 12.0] {
            for mode in [CentreMode::Normal, CentreMode::Ghost] {
                let o = ring_offset(r, mode);
                assert!(o.abs() < 0.004, "{mode:?} R {r}: {o} px");
            }
        }
        // The 2-D Hessian moves it by kappa sigma_k^2 / 2 (module doc), sigma_k 1.2
        // x 1.44 px: 0.124 px at R 12.
        let o = ring_offset(12.0, CentreMode::Hessian);
        assert!((o + 0.124).abs() < 0.01, "{o} px");
    }

    #[test]
    fn a_flat_or_tiny_image_gives_no_points_and_no_panic() {
        let flat = GrayImage::from_pixel(40, 40, image::Luma([7]));
        assert!(
            extract(&flat, &StegerOptions::default())
                .unwrap()
                .points
                .is_empty()
        );
        assert!(matches!(
            extract(&GrayImage::new(8, 8), &StegerOptions::default()),
            Err(StegerError::TooSmall { .. })
        ));
        let bad = StegerOptions {
            sigma_px: Some(f64::NAN),
            ..StegerOptions::default()
        };
        assert!(extract(&flat, &bad).is_err());
    }
}
