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
//! quadratic's tangent; [`FORWARD_SUBSAMPLES`] sub-samples), with the band image `a_j`
//! (`sheet_mm` times the laser plane normal's image, the rig) and its power, the
//! measured cross-profile integral times its length; the image is the sum of
//! Gaussians `N(u; sigma^2 I + a a^T)`, where Steger's Normal mode finds its ridge
//! ([`band_ridge_offset`]: the Hessian's direction at `smooth_px`, the maximum of the
//! profile along it smoothed in 1-D). With `y_i` the model ridge's offset from the
//! model curve at `i` (the local quartic's point, moved with the model), the model is
//! moved to `f_i = m_i - y_i n_i`; the fixed point, [`FORWARD_ITERATIONS`] steps, is
//! a curve whose imaged ridge passes through the measured centres. The power is
//! deconvolved the same way: each iteration scales it by the measured over the
//! model's cross-profile integral (the measured one is the true one blurred along
//! the stripe). Against the closed form: a thin ring's model ridge lies on the
//! ring's root to 1e-3 px (tests); a stadium (a half ring of 6 px between straight
//! runs) lit by a sheared band of varying power: raw ridge points 0.22 px off,
//! corrected 0.012 px, the local rule 0.23 px. Cost: about 0.7 s a frame on 2 vCPUs
//! (three passes of ~1400 ridge searches over ~100 model samples each).
//!
//! Measured after (frame 0 clean, truth rig; BENCHMARKS.md): sheet 0.02 / 0.068 /
//! 0.075 mm at blur 1.05 px: -1.5 / -1.5 / -1.5 um (the local rule: -0.3 / -4.6 /
//! -5.1 um); what is left sits at one flank's junctions (0.02-0.03 px), about what
//! the renderer's own model, evaluated on the exact centre line, under-predicts
//! there (not identified: the model leaves out the renderer's `d1` term, the band's
//! area change across the sheet, and the ends of the lit line at occlusions).
//! Over the 20 speckle-free sweep frames (noise and ghost in): p95 8.25 -> 4.58 um,
//! mean -5.65 -> -2.74 um. Under speckle (32 rotations combined) it is no better than
//! the local rule (mean -6.1 against -5.7 um): the speckle multiplies the blurred
//! image, so its grain reaches the measured power as gradients the band does not
//! have (not resolved; smoothing the power along the stripe made both worse).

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
    /// Better on speckle-free frames (BENCHMARKS.md, issue 19: tooth height p95 4.6
    /// against 8.3 um), no better under speckle, about 4 times the time, and not
    /// robust yet: on a half-size frame with a calibrated rig it moved centres so
    /// that a root was lost and the frame gave no measurement (the local rule
    /// measures it; `calib_internal` test `the_cli_stores_psf_and_sheet`). Opt-in.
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

/// Step of the forward model's samples along the curve (px).
const FORWARD_STEP_PX: f64 = 0.1;

/// Where an extractor finds the ridge of a blurred, banded curve (px along the normal
/// towards the centre of curvature; the forward model of the simulator's
/// `internal::optics`): the parabola `(t, kappa t^2 / 2)` lit by a sheet whose image
/// is `sa` (px, tangent and normal components), blurred by the PSF `sigma`, smoothed
/// along the normal by `smooth` (Steger's 1-D sigma), its maximum along the normal at
/// `t = 0`.
pub fn forward_ridge_offset(kappa: f64, sa: [f64; 2], sigma: f64, smooth: f64) -> f64 {
    let spread = (sigma * sigma + sa[0] * sa[0] + sa[1] * sa[1] + smooth * smooth).sqrt();
    let l = 6.0 * spread + 1.0;
    let m = (l / FORWARD_STEP_PX).ceil() as i64;
    // Sigma_k = P + a a^T, P = diag(sigma^2, sigma^2 + smooth^2) in the (t, n) frame.
    let (pxx, pyy) = (sigma * sigma, sigma * sigma + smooth * smooth);
    let (sxx, sxy, syy) = (pxx + sa[0] * sa[0], sa[0] * sa[1], pyy + sa[1] * sa[1]);
    let det = sxx * syy - sxy * sxy;
    let (ixx, ixy, iyy) = (syy / det, -sxy / det, sxx / det);
    let samples: Vec<(f64, f64, f64)> = (-m..=m)
        .map(|j| {
            let t = j as f64 * FORWARD_STEP_PX;
            // Image area per sample: |c'(t) x a| (a thin sheet: |c'|).
            let w = if sa == [0.0, 0.0] {
                (1.0 + kappa * kappa * t * t).sqrt()
            } else {
                (sa[1] - kappa * t * sa[0]).abs()
            };
            (t, 0.5 * kappa * t * t, w)
        })
        .collect();
    let profile = |y: f64| -> f64 {
        samples
            .iter()
            .map(|&(t, cy, w)| {
                let (ux, uy) = (-t, y - cy);
                let q = ux * (ixx * ux + ixy * uy) + uy * (ixy * ux + iyy * uy);
                w * (-0.5 * q).exp()
            })
            .sum()
    };
    // Golden section on [-1, 1] px (the shifts are hundredths of a px).
    let gr = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (-1.0f64, 1.0f64);
    let (mut a, mut b) = (hi - gr * (hi - lo), lo + gr * (hi - lo));
    let (mut fa, mut fb) = (profile(a), profile(b));
    for _ in 0..48 {
        if fa > fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - gr * (hi - lo);
            fa = profile(a);
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + gr * (hi - lo);
            fb = profile(b);
        }
    }
    0.5 * (lo + hi)
}

/// Fixed-point iterations of [`correct_forward`].
pub const FORWARD_ITERATIONS: usize = 3;
/// Sub-samples per centre of [`correct_forward`]'s model curve (along its tangent,
/// over its share of the curve's length).
pub const FORWARD_SUBSAMPLES: usize = 5;
/// Reach of [`correct_forward`]'s model (sigmas of the widest blob: the ridge moves
/// by less than 1e-4 px from samples beyond).
pub const FORWARD_REACH_SIGMAS: f64 = 4.0;

/// Degree of the local polynomial that puts [`correct_forward`]'s model point.
pub const BASE_DEGREE: usize = 4;

/// The least-squares polynomial of `degree` through `(t, w)`, at `t = 0`.
fn polynomial_at_zero(pts: &[(f64, f64)], degree: usize) -> Option<f64> {
    let k = degree + 1;
    if pts.len() < k + 1 {
        return None;
    }
    let mut m = nalgebra::DMatrix::<f64>::zeros(k, k);
    let mut r = nalgebra::DVector::<f64>::zeros(k);
    for &(t, w) in pts {
        let v: Vec<f64> = (0..k).map(|j| t.powi(j as i32)).collect();
        for i in 0..k {
            r[i] += v[i] * w;
            for j in 0..k {
                m[(i, j)] += v[i] * v[j];
            }
        }
    }
    let s = m.cholesky()?.solve(&r);
    Some(s[0])
}

/// One centre's local frame from its neighbours' quadratic ([`WINDOW_PX`]): the
/// fitted curve's point, its unit tangent and normal, and the centre's share of
/// the curve: from half-way to its nearest neighbour behind to half-way to the one
/// ahead along the tangent (px, `lo < 0 < hi`).
#[derive(Clone, Copy, Debug)]
struct Frame {
    s: [f64; 2],
    t: [f64; 2],
    n: [f64; 2],
    lo: f64,
    hi: f64,
}

fn local_frame(p: (f64, f64), nb: &[(f64, f64)]) -> Option<Frame> {
    if nb.len() < MIN_NEIGHBOURS {
        return None;
    }
    let (u, v, local) = principal_frame(nb);
    let (_, b, _, _) = quadratic(&local)?;
    // The curve's point at t = 0 by a quartic: the quadratic's value is off the
    // curve by its smoothing where the curvature changes within the window (frame 0,
    // sheet 0.075 mm, clean: tooth height -1.9 um with the quadratic's point, -1.5 um
    // with the quartic's).
    let a = polynomial_at_zero(&local, BASE_DEGREE)?;
    let g = (1.0 + b * b).sqrt();
    let (tl, nl) = ((1.0 / g, b / g), (-b / g, 1.0 / g));
    let t = [tl.0 * u.0 + tl.1 * v.0, tl.0 * u.1 + tl.1 * v.1];
    let nn = [nl.0 * u.0 + nl.1 * v.0, nl.0 * u.1 + nl.1 * v.1];
    // The share of length: nearest neighbours ahead and behind along t.
    let (mut ahead, mut behind) = (f64::INFINITY, f64::INFINITY);
    for q in nb {
        let d = q.0 * t[0] + q.1 * t[1];
        if d > 1e-6 {
            ahead = ahead.min(d);
        } else if d < -1e-6 {
            behind = behind.min(-d);
        }
    }
    let (hi, lo) = match (ahead.is_finite(), behind.is_finite()) {
        (true, true) => (0.5 * ahead, -0.5 * behind),
        (true, false) => (0.5 * ahead, -0.5 * ahead),
        (false, true) => (0.5 * behind, -0.5 * behind),
        _ => return None,
    };
    Some(Frame {
        s: [p.0 + a * v.0, p.1 + a * v.1],
        t,
        n: nn,
        lo,
        hi,
    })
}

/// The centres `px` less the blur's shift by the forward model of the lit band
/// (module doc, "The forward model"): `density[i]` the stripe's power per px of
/// length at centre `i` (measured in the image: the cross-profile's integral),
/// over `+-density_half_px` with the background of [`background_free_sum`]),
/// `sheet_dir(i)` the image of the sheet's thickness direction (px per mm).
/// Ridge centres only (Steger's Normal mode, `optics.smooth_px` its sigma).
pub fn correct_forward(
    px: &[(f64, f64)],
    density: &[f64],
    density_half_px: f64,
    optics: &Optics,
    sheet_dir: &dyn Fn(usize) -> Option<[f64; 2]>,
) -> (Vec<(f64, f64)>, Correction) {
    let mut c = Correction {
        model: BlurModel::Forward,
        ..Correction::default()
    };
    let sigma = optics.sigma_px;
    if sigma <= 0.0 || px.is_empty() || density.len() != px.len() {
        c.kept = px.len();
        return (px.to_vec(), c);
    }
    let a: Vec<[f64; 2]> = (0..px.len())
        .map(|i| {
            if optics.sheet_mm > 0.0 {
                sheet_dir(i).map_or([0.0, 0.0], |d| {
                    [d[0] * optics.sheet_mm, d[1] * optics.sheet_mm]
                })
            } else {
                [0.0, 0.0]
            }
        })
        .collect();
    let amax = a.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max);
    let reach = FORWARD_REACH_SIGMAS
        * (sigma * sigma + amax * amax + optics.smooth_px * optics.smooth_px).sqrt()
        + 1.0;
    let cell =
        |p: (f64, f64), size: f64| ((p.0 / size).floor() as i64, (p.1 / size).floor() as i64);
    let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
    for (i, &p) in px.iter().enumerate() {
        if p.0.is_finite() && p.1.is_finite() {
            grid.entry(cell(p, reach)).or_default().push(i);
        }
    }
    let near = |p: (f64, f64), r: f64| -> Vec<usize> {
        let (cx, cy) = cell(p, reach);
        let mut out = vec![];
        for gx in cx - 1..=cx + 1 {
            for gy in cy - 1..=cy + 1 {
                for &j in grid.get(&(gx, gy)).map_or(&[][..], |v| &v[..]) {
                    let q = px[j];
                    if (q.0 - p.0).powi(2) + (q.1 - p.1).powi(2) <= r * r {
                        out.push(j);
                    }
                }
            }
        }
        out
    };
    // Local frames and model neighbourhoods, from the measured centres.
    let frames: Vec<Option<Frame>> = px
        .iter()
        .map(|&p| {
            if !(p.0.is_finite() && p.1.is_finite()) {
                return None;
            }
            let nb: Vec<(f64, f64)> = near(p, WINDOW_PX)
                .into_iter()
                .map(|j| (px[j].0 - p.0, px[j].1 - p.1))
                .collect();
            local_frame(p, &nb)
        })
        .collect();
    let hoods: Vec<Vec<usize>> = px
        .iter()
        .zip(&frames)
        .map(|(&p, f)| match f {
            Some(_) => near(p, reach + 1.0)
                .into_iter()
                .filter(|&j| frames[j].is_some() && density[j] > 0.0)
                .collect(),
            None => vec![],
        })
        .collect();
    let a = &a;
    // The model's power per length, updated so that its image's cross-profile
    // integrals match the measured ones (the measured density is the true one
    // blurred along the stripe).
    let mut dens: Vec<f64> = density.to_vec();
    let mut shift = vec![0.0f64; px.len()];
    let mut model: Vec<(f64, f64)> = px.to_vec();
    let mut dens_next = dens.clone();
    for _ in 0..FORWARD_ITERATIONS {
        let mut next = shift.clone();
        for i in 0..px.len() {
            let Some(fi) = frames[i] else { continue };
            let samples: Vec<BandPoint> = hoods[i]
                .iter()
                .flat_map(|&j| {
                    let fj = frames[j].unwrap_or(fi);
                    let m = model[j];
                    let aj = a[j];
                    let len = fj.hi - fj.lo;
                    let w = dens[j] * len / FORWARD_SUBSAMPLES as f64;
                    (0..FORWARD_SUBSAMPLES).map(move |q| {
                        let tau = fj.lo + len * (q as f64 + 0.5) / FORWARD_SUBSAMPLES as f64;
                        BandPoint {
                            c: [m.0 + tau * fj.t[0], m.1 + tau * fj.t[1]],
                            a: aj,
                            w,
                        }
                    })
                })
                .collect();
            // The model's curve at i: the fitted point moved as the model was.
            let base = [fi.s[0] - shift[i] * fi.n[0], fi.s[1] - shift[i] * fi.n[1]];
            if let Some(y) = band_ridge_offset(&samples, base, fi.n, sigma, optics.smooth_px) {
                next[i] = y;
            }
            let got = cross_integral(&samples, base, fi.n, sigma, density_half_px);
            if got > 0.0 && density[i] > 0.0 {
                dens_next[i] = dens[i] * density[i] / got;
            }
        }
        shift = next;
        dens = dens_next.clone();
        model = px
            .iter()
            .zip(&frames)
            .zip(&shift)
            .map(|((&p, f), &d)| match f {
                Some(f) => (p.0 - d * f.n[0], p.1 - d * f.n[1]),
                None => p,
            })
            .collect();
    }
    for (f, d) in frames.iter().zip(&shift) {
        if f.is_some() {
            c.corrected += 1;
            c.max_shift_px = c.max_shift_px.max(d.abs());
        } else {
            c.kept += 1;
        }
    }
    (model, c)
}

/// Step (px) of the cross-profile integrals ([`cross_integral`] and the pipeline's
/// `line_density`).
pub const DENSITY_STEP_PX: f64 = 0.25;

/// The image of `samples` (PSF `sigma`) at `q`.
fn image_at(samples: &[BandPoint], q: [f64; 2], sigma: f64) -> f64 {
    samples
        .iter()
        .map(|b| {
            let (sxx, sxy, syy) = (
                sigma * sigma + b.a[0] * b.a[0],
                b.a[0] * b.a[1],
                sigma * sigma + b.a[1] * b.a[1],
            );
            let det = sxx * syy - sxy * sxy;
            let u = [q[0] - b.c[0], q[1] - b.c[1]];
            let qq = (syy * u[0] * u[0] - 2.0 * sxy * u[0] * u[1] + sxx * u[1] * u[1]) / det;
            b.w * (-0.5 * qq).exp() / (std::f64::consts::TAU * det.sqrt())
        })
        .sum()
}

/// The cross-profile integral of the image of `samples` as the pipeline's
/// `line_density` measures it: samples [`DENSITY_STEP_PX`] apart along `p + s n`,
/// `|s| <= half`, less the straight background through the means of the two end
/// samples at either end.
pub fn cross_integral(
    samples: &[BandPoint],
    p: [f64; 2],
    n: [f64; 2],
    sigma: f64,
    half: f64,
) -> f64 {
    let k = (half / DENSITY_STEP_PX).ceil() as i64;
    let v: Vec<f64> = (-k..=k)
        .map(|j| {
            let s = j as f64 * DENSITY_STEP_PX;
            image_at(samples, [p[0] + s * n[0], p[1] + s * n[1]], sigma)
        })
        .collect();
    background_free_sum(&v) * DENSITY_STEP_PX
}

/// `sum (v_j - background_j)`, the background the straight line through the means
/// of the two samples at either end.
pub fn background_free_sum(v: &[f64]) -> f64 {
    let n = v.len();
    if n < 4 {
        return 0.0;
    }
    let (lo, hi) = (0.5 * (v[0] + v[1]), 0.5 * (v[n - 2] + v[n - 1]));
    v.iter()
        .enumerate()
        .map(|(j, &x)| x - (lo + (hi - lo) * (j as f64 - 0.5) / (n as f64 - 2.0)))
        .sum()
}

/// One centre-line sample of a lit band in the image, for [`band_ridge_offset`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BandPoint {
    /// Pixel of the centre line.
    pub c: [f64; 2],
    /// Image of the sheet's thickness, one sheet sigma (px): `sheet_mm` times the
    /// image of the surface's offset across the sheet per mm.
    pub a: [f64; 2],
    /// The sample's power in the image (any unit).
    pub w: f64,
}

/// Where Steger's Normal mode finds the ridge of the image of the band `samples`
/// (blurred by the PSF `sigma`) near `p`, as its offset (px) along the unit vector
/// `n` from `p`: the stripe's direction is the Hessian's at `p` of the image smoothed
/// in 2-D by `smooth` (Steger's sigma), `m` its eigenvector of the most negative
/// eigenvalue; the ridge is the maximum over `y` in `[-1.5, 1.5]` of the profile
/// along `m`, smoothed along `m` by `smooth`: `sum_k w_k N2(p + y m - c_k;
/// sigma^2 I + a_k a_k^T + smooth^2 m m^T)` (the simulator's `internal::optics` model, its
/// `d1` term left out); the offset is `y (m . n)`. `None` when no sample lies within
/// reach.
pub fn band_ridge_offset(
    samples: &[BandPoint],
    p: [f64; 2],
    n: [f64; 2],
    sigma: f64,
    smooth: f64,
) -> Option<f64> {
    let near: Vec<&BandPoint> = samples
        .iter()
        .filter(|b| {
            let la2 = b.a[0] * b.a[0] + b.a[1] * b.a[1];
            let reach = 6.0 * (sigma * sigma + la2 + smooth * smooth).sqrt() + 1.0;
            let (dx, dy) = (b.c[0] - p[0], b.c[1] - p[1]);
            dx * dx + dy * dy <= reach * reach
        })
        .collect();
    if near.is_empty() {
        return None;
    }
    // Sigma_k + extra (a symmetric 2x2 as [xx, xy, yy]): its inverse and determinant.
    let cov = |b: &BandPoint, extra: [f64; 3]| {
        let (sxx, sxy, syy) = (
            sigma * sigma + b.a[0] * b.a[0] + extra[0],
            b.a[0] * b.a[1] + extra[1],
            sigma * sigma + b.a[1] * b.a[1] + extra[2],
        );
        let det = sxx * syy - sxy * sxy;
        ([syy / det, -sxy / det, sxx / det], det)
    };
    // The Hessian at p of the image smoothed by `smooth` in 2-D: for g = w N(u; S),
    // H = g (S^-1 u u^T S^-1 - S^-1).
    let s2 = smooth * smooth;
    let mut h = [0.0f64; 3];
    for b in &near {
        let (inv, det) = cov(b, [s2, 0.0, s2]);
        if det <= 0.0 {
            continue;
        }
        let u = [p[0] - b.c[0], p[1] - b.c[1]];
        let v = [inv[0] * u[0] + inv[1] * u[1], inv[1] * u[0] + inv[2] * u[1]];
        let g = b.w / det.sqrt() * (-0.5 * (u[0] * v[0] + u[1] * v[1])).exp();
        h[0] += g * (v[0] * v[0] - inv[0]);
        h[1] += g * (v[0] * v[1] - inv[1]);
        h[2] += g * (v[1] * v[1] - inv[2]);
    }
    // Eigenvector of the most negative eigenvalue.
    let ang = 0.5 * (2.0 * h[1]).atan2(h[0] - h[2]);
    let (e1, e2) = ([ang.cos(), ang.sin()], [-ang.sin(), ang.cos()]);
    let quad =
        |e: [f64; 2]| e[0] * (h[0] * e[0] + h[1] * e[1]) + e[1] * (h[1] * e[0] + h[2] * e[1]);
    let m = if quad(e1) < quad(e2) { e1 } else { e2 };
    let along: Vec<(BandPoint, [f64; 3])> = near
        .iter()
        .filter_map(|b| {
            let (inv, det) = cov(b, [s2 * m[0] * m[0], s2 * m[0] * m[1], s2 * m[1] * m[1]]);
            (det > 0.0).then(|| {
                (
                    BandPoint {
                        w: b.w / det.sqrt(),
                        ..**b
                    },
                    inv,
                )
            })
        })
        .collect();
    let profile = |y: f64| -> f64 {
        along
            .iter()
            .map(|(b, inv)| {
                let u = [p[0] + y * m[0] - b.c[0], p[1] + y * m[1] - b.c[1]];
                let q =
                    u[0] * (inv[0] * u[0] + inv[1] * u[1]) + u[1] * (inv[1] * u[0] + inv[2] * u[1]);
                b.w * (-0.5 * q).exp()
            })
            .sum()
    };
    let gr = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (-1.5f64, 1.5f64);
    let (mut a, mut b) = (hi - gr * (hi - lo), lo + gr * (hi - lo));
    let (mut fa, mut fb) = (profile(a), profile(b));
    for _ in 0..40 {
        if fa > fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - gr * (hi - lo);
            fa = profile(a);
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + gr * (hi - lo);
            fb = profile(b);
        }
    }
    let y = 0.5 * (lo + hi);
    Some(y * (m[0] * n[0] + m[1] * n[1]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points of the ridge of a ring blurred by sigma, as the closed form puts them;
    /// the correction gives the ring back.
    #[test]
    fn ridge_points_of_a_blurred_ring_go_back_to_the_ring() {
        for &(r, sigma) in &[(30.0, 1.0), (37.0, 1.5), (12.0, 0.6)] {
            let shifted = r - ring_shift_px(r, sigma);
            let pts: Vec<(f64, f64)> = (0..720)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / 720.0 * (r / 30.0).min(1.0);
                    (100.0 + shifted * t.cos(), 90.0 + shifted * t.sin())
                })
                .collect();
            let o = Optics {
                sigma_px: sigma,
                sheet_mm: 0.0,
                smooth_px: 0.0,
            };
            let (out, c) = correct(&pts, &o, CentreKind::Ridge, &|_| None);
            assert!(c.corrected > 600, "{c:?}");
            for q in &out[10..600] {
                let rr = (q.0 - 100.0).hypot(q.1 - 90.0);
                // The shift evaluated at the measured radius instead of the true:
                // second order, below 1e-3 px here.
                assert!((rr - r).abs() < 1e-3, "R {r} sigma {sigma}: {rr}");
            }
        }
    }

    /// Column centroids of a blurred parabola sit `c sigma^2` above it; corrected,
    /// they are on it. A straight line is left alone.
    #[test]
    fn column_centroids_of_a_parabola_are_corrected() {
        let (c0, sigma) = (0.02, 1.2);
        let pts: Vec<(f64, f64)> = (-30..=30)
            .map(|x| {
                let x = f64::from(x);
                (x + 500.0, 40.0 + 0.3 * x + c0 * x * x + c0 * sigma * sigma)
            })
            .collect();
        let o = Optics {
            sigma_px: sigma,
            sheet_mm: 0.0,
            smooth_px: 0.0,
        };
        let (out, _) = correct(&pts, &o, CentreKind::Column, &|_| None);
        // Where the neighbours within WINDOW_PX are enough (the slope below 0.7).
        for q in &out[20..41] {
            let x = q.0 - 500.0;
            let want = 40.0 + 0.3 * x + c0 * x * x;
            assert!((q.1 - want).abs() < 1e-9, "{x}: {} vs {want}", q.1);
        }
        let line: Vec<(f64, f64)> = (0..40)
            .map(|x| (f64::from(x), 0.5 * f64::from(x)))
            .collect();
        let sheet = Optics {
            sheet_mm: 0.07,
            smooth_px: 2.0,
            ..o
        };
        for kind in [CentreKind::Column, CentreKind::Ridge] {
            let (out, _) = correct(&line, &sheet, kind, &|_| Some([3.0, 15.0]));
            for (a, b) in out.iter().zip(&line) {
                assert!((a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9);
            }
        }
    }

    /// The forward model without a sheet or smoothing is the ring's closed form
    /// (to the series' order), and a sheet across the stripe moves it further.
    #[test]
    fn forward_model_reduces_to_the_ring() {
        for &(r, sigma) in &[(30.0, 1.0), (37.0, 1.5), (12.0, 0.6)] {
            let f = forward_ridge_offset(1.0 / r, [0.0, 0.0], sigma, 0.0);
            let want = ring_shift_px(r, sigma);
            assert!(
                (f - want).abs() < 2e-3 * want.max(0.01),
                "R {r}: {f} vs {want}"
            );
        }
        let thin = forward_ridge_offset(1.0 / 30.0, [0.0, 0.0], 1.0, 2.0);
        let sheared = forward_ridge_offset(1.0 / 30.0, [1.0, 1.0], 1.0, 2.0);
        assert!(sheared > thin + 0.005, "{sheared} vs {thin}");
    }

    /// A dense thin ring (samples 0.02 px apart, unit power per px) centred at the
    /// origin, with the band `a` (px) at every sample.
    fn ring_band(r: f64, a: impl Fn(f64) -> [f64; 2]) -> Vec<BandPoint> {
        let n = (std::f64::consts::TAU * r / 0.02) as usize;
        (0..n)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / n as f64;
                BandPoint {
                    c: [r * t.cos(), r * t.sin()],
                    a: a(t),
                    w: std::f64::consts::TAU * r / n as f64,
                }
            })
            .collect()
    }

    /// The forward model's ridge of a thin ring, no smoothing, against the closed
    /// form (the series, exact to O(sigma^6 / R^5)): the model is the optics.
    #[test]
    fn band_ridge_of_a_thin_ring_is_the_closed_form() {
        for &(r, sigma) in &[(6.0, 1.0), (12.0, 1.5), (30.0, 0.6)] {
            let ring = ring_band(r, |_| [0.0, 0.0]);
            let p = [r * 0.3f64.cos(), r * 0.3f64.sin()];
            let n = [-0.3f64.cos(), -0.3f64.sin()];
            let d = band_ridge_offset(&ring, p, n, sigma, 0.0).unwrap();
            let want = ring_shift_px(r, sigma);
            assert!(
                (d - want).abs() < 1e-3,
                "R {r} sigma {sigma}: {d} vs {want}"
            );
        }
    }

    /// Ridge points of a stripe whose curvature jumps (a half ring of 6 px between
    /// two straight runs), lit by a sheared band and with its power varying along
    /// it, found as Steger's Normal mode finds them in the forward model, go back to
    /// the curve under [`correct_forward`] (given the cross-profile integrals the
    /// pipeline measures) to a tenth of the raw error, where the local rule leaves
    /// all of it (the sheared band's shift where the power varies is not local
    /// curvature).
    #[test]
    fn forward_correction_takes_ridge_points_back_to_a_stadium() {
        let (r, sigma, smooth, half) = (6.0, 1.0, 1.4, 6.0);
        let sa = [0.9, 0.8];
        // Arc length s along the curve: straight y = -r (x from -20 to 0), the half
        // ring on the right, straight y = +r back.
        let power = |s: f64| 1.0 + 0.4 * (s / 4.0).sin();
        let at = |s: f64| -> ([f64; 2], [f64; 2]) {
            let arc = std::f64::consts::PI * r;
            if s < 20.0 {
                ([s - 20.0, -r], [0.0, 1.0])
            } else if s < 20.0 + arc {
                let t = (s - 20.0) / r - std::f64::consts::FRAC_PI_2;
                ([r * t.cos(), r * t.sin()], [-t.cos(), -t.sin()])
            } else {
                ([-(s - 20.0 - arc), r], [0.0, -1.0])
            }
        };
        let total = 40.0 + std::f64::consts::PI * r;
        let step = 0.02;
        let dense: Vec<BandPoint> = (0..(total / step) as usize)
            .map(|k| {
                let s = (k as f64 + 0.5) * step;
                BandPoint {
                    c: at(s).0,
                    a: sa,
                    w: power(s) * step,
                }
            })
            .collect();
        // "Measured" centres about 1 px apart, as the forward model's ridge.
        let mut px = vec![];
        let mut truth = vec![];
        let mut density = vec![];
        let mut s = 8.0;
        while s < total - 8.0 {
            let (c, n) = at(s);
            let d = band_ridge_offset(&dense, c, n, sigma, smooth).unwrap();
            let m = [c[0] + d * n[0], c[1] + d * n[1]];
            px.push((m[0], m[1]));
            truth.push((c, n));
            density.push(cross_integral(&dense, m, n, sigma, half));
            s += 0.93;
        }
        let optics = Optics {
            sigma_px: sigma,
            sheet_mm: 1.0,
            smooth_px: smooth,
        };
        let (fwd, c) = correct_forward(&px, &density, half, &optics, &|_| Some(sa));
        let (local, _) = correct(&px, &optics, CentreKind::Ridge, &|_| Some(sa));
        assert!(c.corrected > px.len() - 4, "{c:?}");
        let err = |q: &[(f64, f64)]| -> (f64, f64) {
            // Worst |offset| from the curve along its normal, away from the ends.
            let mut worst: (f64, f64) = (0.0, 0.0);
            let inner = q.len() - 14;
            for (k, (p, (c, n))) in q.iter().zip(&truth).enumerate() {
                let e = ((p.0 - c[0]) * n[0] + (p.1 - c[1]) * n[1]).abs();
                if k > 6 && k + 7 < q.len() {
                    worst.0 = worst.0.max(e);
                    worst.1 += e / inner as f64;
                }
            }
            worst
        };
        let (raw, f, l) = (err(&px), err(&fwd), err(&local));
        eprintln!("stadium: worst / mean |error| raw {raw:?}, forward {f:?}, local rule {l:?}");
        assert!(raw.0 > 0.05, "{raw:?}");
        // Measured: raw 0.22 px, forward 0.012 px (mean 0.006), the local rule 0.23.
        assert!(f.0 < 0.02, "{f:?}");
        assert!(l.0 > 5.0 * f.0, "{l:?} vs {f:?}");
    }

    #[test]
    fn bad_sigma_is_a_typed_error() {
        assert!(check_sigma(f64::NAN).is_err());
        assert!(check_sigma(-0.1).is_err());
        assert!(check_sigma(9.0).is_err());
        assert_eq!(check_sigma(1.0), Ok(1.0));
    }
}
