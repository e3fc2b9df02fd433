//! The centre refinements of the stripe modes beyond Steger's Normal ([`CentreMode`]):
//! the Gaussian-ramp and the ghost profile fits, and the stripe's sigma estimate
//! (module doc of [`super`]).

use super::*;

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
pub(super) fn profile_samples(
    img: &GrayImage,
    (x, y): (f64, f64),
    n: [f64; 2],
    half: f64,
) -> Vec<(f64, f64)> {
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
pub(super) struct ProfileFit {
    b1: f64,
    b2: f64,
}

/// Gauss-Newton on `v(s) = b0 + b1 s + b2 s^2 + a exp(-(s - c)^2 / (2 w^2))` over the
/// interpolated profile along `n` at `|s| <= GAUSS_RAMP_WINDOW_SIGMAS sigma` from
/// `(x, y)`. `None` when the fit does not converge in 15 steps, the peak is not
/// positive, the width leaves `sigma / 2 .. 2 sigma` or the centre moves by more than
/// a pixel.
pub(super) fn fit_profile(
    img: &GrayImage,
    (x, y): (f64, f64),
    n: [f64; 2],
    sigma: f64,
) -> Option<ProfileFit> {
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
pub(super) fn oriented(pts: &[StripeCentre]) -> Vec<StripeCentre> {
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
pub(super) fn neighbours<F>(
    pts: &[StripeCentre],
    fits: &[Option<F>],
    radius: f64,
) -> Vec<Vec<usize>> {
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
pub(super) fn centre_less(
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
pub(super) fn refine<F: Copy, B: Fn(f64) -> f64>(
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
pub(super) fn refine_gauss_ramp(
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
pub(super) const GHOST_MIN_LEVEL: f64 = 1.5;

/// A ghost beside a centre: peak (grey levels), offset along the oriented normal
/// from the centre (px) and sigma (px).
#[derive(Clone, Copy, Debug)]
pub(super) struct GhostFit {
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
pub(super) fn fit_ghost(
    img: &GrayImage,
    (x, y): (f64, f64),
    n: [f64; 2],
    sigma: f64,
) -> Option<GhostFit> {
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
pub(super) fn refine_ghost(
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
pub(super) fn estimate_sigma(img: &GrayImage, cand: &[(i64, i64)]) -> f64 {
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
