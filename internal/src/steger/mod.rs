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

mod refine;
pub use refine::*;

#[cfg(test)]
mod tests;
