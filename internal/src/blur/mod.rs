//! The lens blur's shift of curved stripe centres, taken off (issue 19 item 2;
//! DESIGN.md "The physics the images come from").
//!
//! A lens PSF (Gaussian, sigma px) moves the intensity ridge of a curved stripe
//! towards its centre of curvature: for a thin ring of radius `R` the ridge lies at
//! the root of `r I0(r R / sigma^2) = R I1(r R / sigma^2)`, `R - r =
//! sigma^2 / (2 R) + 3 sigma^4 / (8 R^3) + O(sigma^6 / R^5)` (derived in the
//! simulator's `internal::optics` module doc, where rendered rings are checked against
//! it); a sheet of finite thickness imaged across the stripe adds no first-order
//! drift (a symmetric cross-profile). Seed 001's rig images the crest and root arcs
//! squashed about four times radially (curvature radii of 30-40 px at the apexes),
//! so sigma 0.6-1.5 px moves them 0.005-0.04 px, 1-7 um radially each: the tooth
//! height (crest envelope to root envelope, seed 5.3) reads short by twice that.
//!
//! The correction uses the calibrated PSF (`InternalRig::psf_sigma_px`) and the local
//! curvature of the measured centre line: per centre, a quadratic `w = a + b t + c t^2`
//! fitted to the centres within [`WINDOW_PX`] (least squares; refused when fewer than
//! [`MIN_NEIGHBOURS`] or their rms residual exceeds [`MAX_FIT_RMS_PX`], e.g. where two
//! stripes meet: the centre is kept as measured).
//!
//! - **Ridge centres** (Steger, the maximum along the stripe's normal): `t` along the
//!   local direction (the neighbours' principal axis), `kappa = 2c / (1 + b^2)^1.5`,
//!   each centre moved by the ring's shift at `R = 1 / |kappa|` away from the centre of
//!   curvature, along the curve's normal.
//! - **Column centroids** (the device: the intensity centroid of each column's run): a
//!   column centroid of the blurred stripe is the mean of the centre line's `y` over
//!   the PSF's spread in `x`, `E[y(x + e)] = y + y'' sigma^2 / 2` to first order (for
//!   any slope; the `y`-blur leaves the centroid alone), so `y -= c sigma^2` with
//!   `y = a + b x + c x^2` fitted in image coordinates; where the stripe runs steeper
//!   than [`MAX_COLUMN_SLOPE`] the column fit is ill-posed and the centroid is kept.
//!   **Not applied by the pipeline**: on the PSF sweep the device's centroids read the
//!   tooth height 2.3 um short on average uncorrected and 7.6 um long corrected (its
//!   thresholded runs are not the column's full mean); the rule is kept, tested, for
//!   the work that finds the device's own shift.
//!
//! Measured before the forward model (BENCHMARKS.md, PSF sweep, 20 speckle-free
//! frames, sigma 0.6-1.5 px, the truth rig's PSF and sheet): Steger's tooth height
//! p95 23.1 um (mean -16.8) uncorrected, 8.3 um (mean -5.7) by the local rule. With a
//! thin sheet (0.02 mm) frame 0 read -9.6 um uncorrected and -0.3 um by the local
//! rule; with the sheet of 0.075 mm (about 1.3 px) -5.6 um by the ring's rule and
//! -5.1 um by the parabola model ([`forward_ridge_offset`]).
//!
//! # Where the sheet's part comes from (measured)
//!
//! Frame 0 without noise, speckle or ghost (`internal_diag` with `PROFILE`: each
//! centre against the renderer's centre line, binned along the thread form): at the
//! crest and root apexes the local rule is right to 0.001 px; the error sits where
//! the crest and root arcs meet the flanks (0.14 P and 0.38 P from the crest), raw
//! up to 0.19 px (20 um in the laser plane) with the sheet of 0.075 mm against 0.06
//! px with 0.02 mm, and the local rule takes off only a quarter of it there. The
//! renderer's own model evaluated on its exact centre line, with Steger's Normal
//! mode's rule (below), reproduces those raw errors to about 10 % when each sample
//! carries its real power (the fan's angle per sample times the image-to-surface
//! area ratio: the incidence and the view change fastest at those junctions), and
//! only half of them when the power per px of image is taken constant. The band's
//! direction against the laser plane's normal (the helicoid's lead moves the band
//! 1.4 % of its length along the curve) changes it by < 5e-4 px. Two terms,
//! neither local curvature alone:
//!
//! - a band image `a` with a component `a_t` along the curve spreads the stripe along
//!   itself: the curvature shift is `kappa (sigma^2 + a_t^2) / 2`, with curvature
//!   radii down to about 6 px at the junctions (the arcs image as ellipses squashed
//!   radially), and there the curvature jumps to 0 within the blur's reach;
//! - where the stripe's power per length varies, `lambda(t) = lambda0 (1 + g t)`, a
//!   blob of covariance `Sigma = sigma^2 I + a a^T` is tilted: given `t`, its
//!   normal coordinate has the mean `(Sigma_tn / Sigma_tt) (-t)`, and the weights
//!   `lambda(t) exp(-t^2 / 2 Sigma_tt)` have the mean `E[t] = g Sigma_tt`, so the
//!   ridge along the normal moves by `-Sigma_tn g = -a_t a_n g` (px), even on a
//!   straight stripe. Steger finds the ridge along its Hessian's eigenvector, which
//!   such a gradient tilts too: modelled along the normal only, the shift at the
//!   junctions comes out 40 % too large.
//!
//! To first order, `d = kappa Sigma_tt / 2 - Sigma_tn g` from the curve along its
//! normal towards the centre of curvature.
//!
//! # The forward model ([`correct_forward`], Steger's centres in the pipeline)
//!
//! The stripe is modelled as the optics form it (the simulator's
//! `internal::optics`): each centre `j` stands for its share of the curve (from
//! half-way to its neighbour behind to half-way to the one ahead along the local
//! quadratic's tangent; [`FORWARD_SUBSAMPLES`] sub-samples on that quadratic, not on
//! its tangent), with the band image `a_j` (`sheet_mm` times the laser plane normal's
//! image, the rig) and its power, the measured cross-profile integral times its
//! length; the image is the sum of Gaussians `N(u; sigma^2 I + a a^T)`, and the model
//! is read as the extractor reads the frame ([`steger_read`]): from the pixel the
//! centre was found at, the Hessian's normal there (the image smoothed by
//! `smooth_px`), the profile along it smoothed in 1-D, one Newton step from the pixel
//! centre. How far that read lies from the model's curve (the local quartic through
//! the model's points) along the centre's normal is the read's shift there (the
//! blur's and the Newton step's from that pixel), and the measured centre less that
//! shift is the model's next point; the fixed point, [`FORWARD_ITERATIONS`] steps,
//! is a curve whose image, read as Steger reads it, gives the measured centres (the
//! read compared with the smooth curve, not with the noisy centre: compared with
//! the centre, each step added the centres' noise again, on sweep frame 5 the fit's
//! rms 9.9 -> 18.3 um and taper +0.14 mm/m). The power is deconvolved the same way: each
//! iteration scales it by the measured over the model's cross-profile integral (the
//! measured one is the true one blurred along the stripe). Against closed forms: a
//! thin ring's model ridge lies on the ring's root to 1e-3 px; a straight line read
//! from a pixel `t0` off its ridge lands at `-t0^3 / (S^2 - t0^2)`, the Newton step's
//! closed form, to 1e-6 px (tests); a stadium (a half ring of 6 px between straight
//! runs) lit by a sheared band of varying power, its centres read from each pixel:
//! raw 0.090 px off on average (worst 0.22), corrected 0.0034 (worst 0.014), the local
//! rule 0.073 (worst 0.27). Cost: three passes of ~1400 reads over ~100 model
//! samples each, one sum per read (the maximum read before took 40); on the sweep's
//! frames 0-5 the pipeline with it takes 1.2-1.6 s a frame, 0.36-0.47 s uncorrected
//! (shared 2 vCPUs at load 3, the blur term's extra profile fit included).
//!
//! **Why the read matters** (frame 0 clean, `internal_diag` `PROFILE`, which reads the
//! renderer's own exact model both ways): at the arc-flank junctions the maximum of
//! the profile along the Hessian's normal at the curve point, the model's read
//! before, under-predicted Steger's centres by 10-15 % (-0.155 against -0.177 px at the
//! root-flank junction; and at two bins where the lit line ends at an occlusion it
//! had the wrong sign: -0.023 against +0.043 px), while Steger's own read of the same
//! model ([`steger_read`]) gives -0.173 and +0.041: the renderer is right, the model
//! read was not Steger's. The tangent sub-samples stood `kappa L^2 / 24` outside the
//! curve (`L` the centre spacing; 0.007 px at a 6 px radius).
//!
//! Measured after (frame 0 clean, truth rig): tooth height -0.44 um at sheet 0.068
//! mm, blur 1.05 px (the tangent samples and the maximum read: -1.55 um; on the curve
//! with the maximum read: -0.83 um); -0.44 to -0.04 um at sheets 0.02 / 0.075 mm and
//! blurs 0.6 / 1.05 / 1.5 px (before: -1.35 to -1.78). What is left sits at single
//! bins: one root-flank junction (-0.033 px on side I1) and where the lit line ends
//! at occlusions (+0.066 px on I1, -0.05 px on I2: the model built from the
//! measured centres does not reproduce the line's end). Over the 20 speckle-free
//! sweep frames (noise and ghost in): p95 8.25 (local rule) -> 2.31 um, mean -5.65
//! -> -1.26 um (frames 20-39: 2.76, mean -1.21; the maximum read:
//! 4.58, mean -2.74). Under speckle (32 rotations combined) the model with the
//! maximum read was no better than the local rule (mean -6.1 against -5.7 um): the
//! speckle multiplies the blurred image, so its grain reaches the measured power as
//! gradients the band does not have (not resolved; smoothing the power along the
//! stripe made both worse).

/// Half-width of the neighbourhood of the local fit (px): inside the crest and root
/// arcs of seed 001's rig (about +-7 px long) and long enough to average the
/// centres' noise.
pub const WINDOW_PX: f64 = 4.0;
/// Fewest centres (the one corrected included) a local fit takes.
pub const MIN_NEIGHBOURS: usize = 6;
/// Largest rms residual (px) of a local fit that is used.
pub const MAX_FIT_RMS_PX: f64 = 0.15;
/// Steepest local slope `|dy/dx|` of the column-centroid fit.
pub const MAX_COLUMN_SLOPE: f64 = 3.0;
/// Largest PSF sigma (px) the correction takes (beyond it the series is not the
/// shift: the arcs are then within a few sigma of their radius).
pub const MAX_SIGMA_PX: f64 = 4.0;

/// Which rule a centre was found by ([`correct`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CentreKind {
    /// The ridge along the stripe's normal (Steger).
    Ridge,
    /// The intensity centroid of an image column (the device).
    Column,
}

/// Why a PSF sigma is refused (bad input).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum BlurError {
    /// Not finite, negative, or beyond [`MAX_SIGMA_PX`].
    #[error("PSF sigma {0} px is outside 0..={MAX_SIGMA_PX}")]
    BadSigma(f64),
}

/// Checks a PSF sigma (px).
pub fn check_sigma(sigma_px: f64) -> Result<f64, BlurError> {
    if sigma_px.is_finite() && (0.0..=MAX_SIGMA_PX).contains(&sigma_px) {
        Ok(sigma_px)
    } else {
        Err(BlurError::BadSigma(sigma_px))
    }
}

/// The ridge shift (px) of a ring of radius `r` blurred by `sigma`, towards its
/// centre: `sigma^2 / (2R) + 3 sigma^4 / (8 R^3)` (module doc).
pub fn ring_shift_px(r: f64, sigma: f64) -> f64 {
    let s2 = sigma * sigma;
    s2 / (2.0 * r) + 3.0 * s2 * s2 / (8.0 * r * r * r)
}

/// What [`correct`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Correction {
    /// The rule applied.
    pub model: BlurModel,
    /// Centres moved.
    pub corrected: usize,
    /// Centres kept as measured (no usable local fit).
    pub kept: usize,
    /// Largest move (px).
    pub max_shift_px: f64,
}

/// Which rule corrects Steger's ridge centres (`measure-internal --blur-model`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BlurModel {
    /// The forward model of the lit band ([`correct_forward`]): the sheet's spread
    /// along the curve and the stripe's varying power, measured from the frame.
    /// Better on speckle-free frames (BENCHMARKS.md, issue 19: tooth height p95 2.3
    /// against 8.3 um), about 4 times the time. Opt-in (the default stays the local
    /// rule until it is measured under speckle and on the half-size calibrated frame
    /// where it once lost a root: `calib_internal` test
    /// `the_cli_stores_psf_and_sheet`).
    Forward,
    /// The blurred ring's shift at each centre's local curvature ([`correct`]): the
    /// default.
    #[default]
    Local,
}

/// The optics a correction is for.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Optics {
    /// Lens PSF, Gaussian sigma (px).
    pub sigma_px: f64,
    /// Laser sheet thickness, Gaussian sigma (mm; 0: a thin sheet, the ring's shift).
    pub sheet_mm: f64,
    /// The extractor's own 1-D smoothing along the normal (px; Steger's sigma, 0 for
    /// the device's centroids).
    pub smooth_px: f64,
}

/// The centres `px` less the blur's shift for `optics` (module doc). `sheet_dir(i)`
/// is the image of the sheet's thickness direction at centre `i` (px per mm, the
/// laser plane's normal through the rig), `None` where unknown (the thin-sheet rule).
pub fn correct(
    px: &[(f64, f64)],
    optics: &Optics,
    kind: CentreKind,
    sheet_dir: &dyn Fn(usize) -> Option<[f64; 2]>,
) -> (Vec<(f64, f64)>, Correction) {
    let mut out = px.to_vec();
    let mut c = Correction {
        model: BlurModel::Local,
        ..Correction::default()
    };
    let sigma_px = optics.sigma_px;
    if sigma_px <= 0.0 || px.is_empty() {
        c.kept = px.len();
        return (out, c);
    }
    // A grid of WINDOW_PX cells for the neighbour search.
    let cell = |p: (f64, f64)| {
        (
            (p.0 / WINDOW_PX).floor() as i64,
            (p.1 / WINDOW_PX).floor() as i64,
        )
    };
    let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
    for (i, &p) in px.iter().enumerate() {
        if p.0.is_finite() && p.1.is_finite() {
            grid.entry(cell(p)).or_default().push(i);
        }
    }
    for (i, &p) in px.iter().enumerate() {
        if !(p.0.is_finite() && p.1.is_finite()) {
            c.kept += 1;
            continue;
        }
        let (cx, cy) = cell(p);
        let mut nb: Vec<(f64, f64)> = Vec::new();
        for gx in cx - 1..=cx + 1 {
            for gy in cy - 1..=cy + 1 {
                for &j in grid.get(&(gx, gy)).map_or(&[][..], |v| &v[..]) {
                    let q = px[j];
                    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
                    if dx * dx + dy * dy <= WINDOW_PX * WINDOW_PX {
                        nb.push((dx, dy));
                    }
                }
            }
        }
        let a = if optics.sheet_mm > 0.0 {
            sheet_dir(i).map(|a| [a[0] * optics.sheet_mm, a[1] * optics.sheet_mm])
        } else {
            None
        };
        let shift = match kind {
            CentreKind::Column => column_shift(&nb, sigma_px, a),
            CentreKind::Ridge => ridge_shift(&nb, optics, a),
        };
        match shift {
            Some(d) => {
                out[i] = (p.0 + d.0, p.1 + d.1);
                c.corrected += 1;
                c.max_shift_px = c.max_shift_px.max(d.0.hypot(d.1));
            }
            None => c.kept += 1,
        }
    }
    (out, c)
}

/// Least-squares `w = a + b t + c t^2` through `(t, w)`: `(a, b, c, rms)`.
fn quadratic(pts: &[(f64, f64)]) -> Option<(f64, f64, f64, f64)> {
    if pts.len() < MIN_NEIGHBOURS {
        return None;
    }
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for &(t, w) in pts {
        let v = nalgebra::Vector3::new(1.0, t, t * t);
        m += v * v.transpose();
        r += v * w;
    }
    let s = m.try_inverse()? * r;
    let ss: f64 = pts
        .iter()
        .map(|&(t, w)| (w - s[0] - s[1] * t - s[2] * t * t).powi(2))
        .sum();
    let rms = (ss / (pts.len() as f64 - 3.0).max(1.0)).sqrt();
    (rms <= MAX_FIT_RMS_PX).then_some((s[0], s[1], s[2], rms))
}

/// The column centroid's shift (module doc): `y -= c (sigma^2 + (s a_x)^2)`, the band's
/// spread along `x` mixing the columns as the PSF does (`sa` the sheet's image, px).
fn column_shift(nb: &[(f64, f64)], sigma: f64, sa: Option<[f64; 2]>) -> Option<(f64, f64)> {
    let (_, b, c, _) = quadratic(nb)?;
    let sx = sa.map_or(0.0, |a| a[0]);
    (b.abs() <= MAX_COLUMN_SLOPE).then_some((0.0, -c * (sigma * sigma + sx * sx)))
}

/// The principal axis of the neighbours `nb`: the local direction `u`, its normal
/// `v`, and the neighbours in `(u, v)` coordinates.
#[allow(clippy::type_complexity)]
fn principal_frame(nb: &[(f64, f64)]) -> ((f64, f64), (f64, f64), Vec<(f64, f64)>) {
    let n = nb.len() as f64;
    let (mx, my) = (
        nb.iter().map(|p| p.0).sum::<f64>() / n,
        nb.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in nb {
        let (dx, dy) = (p.0 - mx, p.1 - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let ang = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let u = (ang.cos(), ang.sin());
    let v = (-u.1, u.0);
    let local = nb
        .iter()
        .map(|p| (p.0 * u.0 + p.1 * u.1, p.0 * v.0 + p.1 * v.1))
        .collect();
    (u, v, local)
}

fn ridge_shift(nb: &[(f64, f64)], optics: &Optics, sa: Option<[f64; 2]>) -> Option<(f64, f64)> {
    if nb.len() < MIN_NEIGHBOURS {
        return None;
    }
    let sigma = optics.sigma_px;
    let (u, v, local) = principal_frame(nb);
    let (_, b, c, _) = quadratic(&local)?;
    let g = (1.0 + b * b).sqrt();
    let kappa = 2.0 * c / (g * g * g);
    if kappa.abs() < 1e-9 {
        return Some((0.0, 0.0));
    }
    let r = 1.0 / kappa.abs();
    if r < 2.0 * sigma {
        return None;
    }
    // The curve's unit tangent and normal at t = 0, the normal towards the centre of
    // curvature (the side c > 0 bends to, +v), in image coordinates.
    let sgn = c.signum();
    let tl = (1.0 / g, b / g);
    let nl = (-b / g * sgn, 1.0 / g * sgn);
    let timg = (tl.0 * u.0 + tl.1 * v.0, tl.0 * u.1 + tl.1 * v.1);
    let nimg = (nl.0 * u.0 + nl.1 * v.0, nl.0 * u.1 + nl.1 * v.1);
    let d = match sa {
        None if optics.smooth_px == 0.0 => ring_shift_px(r, sigma),
        _ => {
            let a = sa.map_or([0.0, 0.0], |a| {
                [a[0] * timg.0 + a[1] * timg.1, a[0] * nimg.0 + a[1] * nimg.1]
            });
            forward_ridge_offset(1.0 / r, a, sigma, optics.smooth_px)
        }
    };
    // The ridge lies d towards the centre of curvature: move the centre back.
    Some((-d * nimg.0, -d * nimg.1))
}

mod forward;
pub use forward::*;

#[cfg(test)]
mod tests;
