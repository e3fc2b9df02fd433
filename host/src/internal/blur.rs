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
//! Measured (BENCHMARKS.md, PSF sweep, 20 speckle-free frames, sigma 0.6-1.5 px,
//! the truth rig's PSF and sheet): Steger's tooth height p95 23.1 um (mean -16.8)
//! uncorrected, 8.3 um (mean -5.7) corrected. With a thin sheet (0.02 mm) frame 0
//! reads -9.6 um uncorrected and -0.3 um corrected: the ring's rule is the PSF's
//! shift; what remains with the sheet of 0.075 mm (about 1.3 px) is the band's, which
//! the parabola forward model ([`forward_ridge_offset`]) does not capture (frame 0:
//! -5.6 um with the ring's rule, -5.1 um with the forward model).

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
    /// Centres moved.
    pub corrected: usize,
    /// Centres kept as measured (no usable local fit).
    pub kept: usize,
    /// Largest move (px).
    pub max_shift_px: f64,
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
    let mut c = Correction::default();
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

fn ridge_shift(nb: &[(f64, f64)], optics: &Optics, sa: Option<[f64; 2]>) -> Option<(f64, f64)> {
    if nb.len() < MIN_NEIGHBOURS {
        return None;
    }
    let sigma = optics.sigma_px;
    // The principal axis of the neighbours: the local direction u, normal v.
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
    let local: Vec<(f64, f64)> = nb
        .iter()
        .map(|p| (p.0 * u.0 + p.1 * u.1, p.0 * v.0 + p.1 * v.1))
        .collect();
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

    #[test]
    fn bad_sigma_is_a_typed_error() {
        assert!(check_sigma(f64::NAN).is_err());
        assert!(check_sigma(-0.1).is_err());
        assert!(check_sigma(9.0).is_err());
        assert_eq!(check_sigma(1.0), Ok(1.0));
    }
}
