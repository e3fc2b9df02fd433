//! The forward model of the lit band ([`correct_forward`]; module doc of
//! [`super`], "The forward model").

use super::*;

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
    crate::search::golden_max(profile, -1.0, 1.0, 48)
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
    /// Signed curvature along `n` (px^-1): the curve bends towards `+n` when > 0.
    kappa: f64,
    lo: f64,
    hi: f64,
}

fn local_frame(p: (f64, f64), nb: &[(f64, f64)]) -> Option<Frame> {
    if nb.len() < MIN_NEIGHBOURS {
        return None;
    }
    let (u, v, local) = principal_frame(nb);
    let (_, b, c2, _) = quadratic(&local)?;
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
        kappa: 2.0 * c2 / (g * g * g),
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
    // Each centre's window (px), for the model curve's local frames.
    let wins: Vec<Vec<usize>> = px
        .iter()
        .zip(&frames)
        .map(|(&p, f)| match f {
            Some(_) => near(p, WINDOW_PX),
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
        // The model curve's local frames, from the model's points (the measured
        // centres less the shifts): its curvature for the sub-samples, and the
        // smooth curve through its points that Steger's read is compared with.
        let mframes: Vec<Option<Frame>> = (0..px.len())
            .map(|i| {
                let f0 = frames[i]?;
                let m = model[i];
                let nb: Vec<(f64, f64)> = wins[i]
                    .iter()
                    .map(|&j| (model[j].0 - m.0, model[j].1 - m.1))
                    .collect();
                Some(local_frame(m, &nb).unwrap_or(Frame {
                    s: [f0.s[0] - shift[i] * f0.n[0], f0.s[1] - shift[i] * f0.n[1]],
                    ..f0
                }))
            })
            .collect();
        let mut next = shift.clone();
        for i in 0..px.len() {
            let (Some(f0), Some(fi)) = (frames[i], mframes[i]) else {
                continue;
            };
            let samples: Vec<BandPoint> = hoods[i]
                .iter()
                .flat_map(|&j| {
                    let fj = mframes[j].unwrap_or(fi);
                    let m = model[j];
                    let aj = a[j];
                    let len = fj.hi - fj.lo;
                    let w = dens[j] * len / FORWARD_SUBSAMPLES as f64;
                    (0..FORWARD_SUBSAMPLES).map(move |q| {
                        let tau = fj.lo + len * (q as f64 + 0.5) / FORWARD_SUBSAMPLES as f64;
                        // On the local curve, not its tangent: a tangent segment stands
                        // kappa tau^2 / 2 outside the curve, kappa L^2 / 24 on average
                        // (frame 0 clean: tooth height -1.55 um on tangents, -0.83 on
                        // the curve).
                        let bend = 0.5 * fj.kappa * tau * tau;
                        BandPoint {
                            c: [
                                m.0 + tau * fj.t[0] + bend * fj.n[0],
                                m.1 + tau * fj.t[1] + bend * fj.n[1],
                            ],
                            a: aj,
                            w,
                        }
                    })
                })
                .collect();
            // The model's curve at i: the smooth curve through the model's points.
            let base = fi.s;
            // Steger's read of the model from the pixel the centre was found at: how
            // far it lies from the model's curve is the read's shift there (the blur's
            // and the Newton step's from that pixel), taken off the measured centre.
            // Against the smooth curve, not the model's own point: the centres' noise
            // stays noise (compared with the noisy point, each step added it again).
            let pix = [px[i].0.round(), px[i].1.round()];
            if let Some(r) = steger_read(&samples, pix, sigma, optics.smooth_px) {
                next[i] = (r[0] - base[0]) * f0.n[0] + (r[1] - base[1]) * f0.n[1];
            }
            let got = cross_integral(&samples, base, f0.n, sigma, density_half_px);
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
    let y = crate::search::golden_max(profile, -1.5, 1.5, 40);
    Some(y * (m[0] * n[0] + m[1] * n[1]))
}

/// Where Steger's Normal mode reads the centre from the pixel `pix` on the image of
/// the band `samples` (PSF `sigma`, the extractor's sigma `smooth`), as
/// [`super::super::steger::extract`] does it on a frame: the stripe's normal `m` is
/// the Hessian's eigenvector of the most negative eigenvalue at the pixel centre of
/// the image smoothed in 2-D by `smooth`; the profile along `m` through the pixel
/// centre, smoothed in 1-D by `smooth`, gives the first and second derivatives
/// `r1`, `r2` at the pixel centre, and the centre is `pix - (r1 / r2) m` (one Newton
/// step, not the profile's maximum). `None` when no sample is within reach or the
/// profile is not a ridge there.
pub fn steger_read(
    samples: &[BandPoint],
    pix: [f64; 2],
    sigma: f64,
    smooth: f64,
) -> Option<[f64; 2]> {
    let s2 = smooth * smooth;
    let cov = |b: &BandPoint, extra: [f64; 3]| {
        let (sxx, sxy, syy) = (
            sigma * sigma + b.a[0] * b.a[0] + extra[0],
            b.a[0] * b.a[1] + extra[1],
            sigma * sigma + b.a[1] * b.a[1] + extra[2],
        );
        let det = sxx * syy - sxy * sxy;
        ([syy / det, -sxy / det, sxx / det], det)
    };
    let mut h = [0.0f64; 3];
    let mut any = false;
    for b in samples {
        let (inv, det) = cov(b, [s2, 0.0, s2]);
        if det <= 0.0 {
            continue;
        }
        let u = [pix[0] - b.c[0], pix[1] - b.c[1]];
        let v = [inv[0] * u[0] + inv[1] * u[1], inv[1] * u[0] + inv[2] * u[1]];
        let q = u[0] * v[0] + u[1] * v[1];
        if q > 64.0 {
            continue;
        }
        any = true;
        let g = b.w / det.sqrt() * (-0.5 * q).exp();
        h[0] += g * (v[0] * v[0] - inv[0]);
        h[1] += g * (v[0] * v[1] - inv[1]);
        h[2] += g * (v[1] * v[1] - inv[2]);
    }
    if !any {
        return None;
    }
    let ang = 0.5 * (2.0 * h[1]).atan2(h[0] - h[2]);
    let (e1, e2) = ([ang.cos(), ang.sin()], [-ang.sin(), ang.cos()]);
    let quad =
        |e: [f64; 2]| e[0] * (h[0] * e[0] + h[1] * e[1]) + e[1] * (h[1] * e[0] + h[2] * e[1]);
    let m = if quad(e1) < quad(e2) { e1 } else { e2 };
    let (mut r1, mut r2) = (0.0f64, 0.0f64);
    for b in samples {
        let (inv, det) = cov(b, [s2 * m[0] * m[0], s2 * m[0] * m[1], s2 * m[1] * m[1]]);
        if det <= 0.0 {
            continue;
        }
        let u = [pix[0] - b.c[0], pix[1] - b.c[1]];
        let v = [inv[0] * u[0] + inv[1] * u[1], inv[1] * u[0] + inv[2] * u[1]];
        let q = u[0] * v[0] + u[1] * v[1];
        if q > 64.0 {
            continue;
        }
        let g = b.w / det.sqrt() * (-0.5 * q).exp();
        // Along m: d/ds of exp(-q/2) at s = 0 is -(m.v) g, the second ((m.v)^2 - m.inv.m) g.
        let mv = m[0] * v[0] + m[1] * v[1];
        let mim = m[0] * (inv[0] * m[0] + inv[1] * m[1]) + m[1] * (inv[1] * m[0] + inv[2] * m[1]);
        r1 -= mv * g;
        r2 += (mv * mv - mim) * g;
    }
    if r2 >= 0.0 {
        return None;
    }
    let t = -r1 / r2;
    Some([pix[0] + t * m[0], pix[1] + t * m[1]])
}
