//! The stripe image as optics form it ([`super::StripeModel::Psf`]; issue 19 item 1,
//! DESIGN.md "The physics the images come from").
//!
//! # The model
//!
//! The laser sheet has a Gaussian thickness: at the distance `x` (mm) from its
//! mid-plane (`X = 0` in this rig) it carries `N(x; s) = exp(-x^2 / 2 s^2)` times its
//! power per fan angle (`s` = `sheet_mm`). It lights a band on the thread surface,
//! parametrised by the axial position `z` of the centre-line point and `x`. The power
//! reaching the surface element `dz dx` is `(dphi/dz) N(x) dz dx`, `phi` the fan angle
//! seen from the laser's virtual source (its mirror image, the source of the
//! reflected fan, seed sec. 3.2): this holds the incidence cosine and the `1 / r`
//! spreading of the fan. The surface is Lambertian, so its radiance is proportional to
//! its irradiance `E = (dphi/dz) N(x) / A`, `A = |S_z x S_x|` the surface's area
//! element, and the image irradiance equals the radiance (cos^4 vignetting left out).
//! The camera images the point `S(z, x)` at `Q(z, x)` (px, through the mirror and the
//! lens, seed Eq. (8), Eq. (1)); a lens with the isotropic Gaussian PSF `G_sigma`
//! (sigma = `blur_px`) gives the image
//!
//! ```text
//!  I(p) = ∫ G(p - q) E(q) dq = ∫∫ G(p - Q(z, x)) (dphi/dz) N(x) (D(z, x) / A(z, x)) dz dx
//! ```
//!
//! with `D = |Q_z x Q_x|` the image area per `dz dx`: the change of variables from the
//! image to the surface, so the foreshortening of the band (its image width
//! `s |Q_x . n|` across the stripe) and its shear (`Q_x` need not be normal to the
//! stripe) are in it exactly. Over the sheet `Q` is linear in `x` to better than
//! 1e-3 px (`s` <= 0.2 mm against radii of 35 mm and a camera 150 mm away), so per
//! centre-line sample `k`, with `c = Q(z_k, 0)`, `a = Q_x`, `D / A = (D0 / A0)(1 + d1 x)`
//! (`d1 = D_x / D - A_x / A`, finite differences at `x = ±h`), the `x` integral is
//! Gaussian in closed form. With `u = p - c`, `Sigma = sigma^2 I + s^2 a a^T` (the
//! PSF plus the band, a 2-D Gaussian):
//!
//! ```text
//!  ∫ N(x) (1 + d1 x) G(u - x a) dx = sqrt(2 pi) s N2(u; Sigma) (1 + d1 s^2 a^T Sigma^-1 u)
//! ```
//!
//! (`x` given `u` is Gaussian with the mean `s^2 a^T Sigma^-1 u`). The image is the
//! sum of these anisotropic Gaussians over the centre-line samples, each weighted by
//! its power `dphi_k` and `D0 / A0`: [`splat`]. The sum over `z` is a trapezoid rule
//! on samples 0.05-0.1 px apart against Gaussians of sigma >= 0.3 px, exact to far
//! below a grey level; the truth pixel of a sample is still `c`, where the centre line
//! is imaged: the method's error is what the model shows.
//!
//! The level is set so that the 99th percentile of the samples' straight-stripe
//! peaks, `w_k / |dc_k| / (sqrt(2 pi) sigma_n)` with `sigma_n^2 = sigma^2 + s^2 (a .
//! n)^2`, is `laser_level` (an exposure that does not saturate): the crests, flanks
//! and roots differ in brightness as the incidence and the view make them (on the
//! default rig the flanks are about half as bright as the crests and roots; the
//! sheet of 0.075 mm images 1.15-1.35 px wide across the flanks, 1.3-1.4 px across
//! crests and roots).
//!
//! # Validation: the blurred ring and the blurred line (closed forms)
//!
//! A thin ring of radius `R` (px) with unit power per length, blurred by `G_sigma`:
//! in polar coordinates about its centre, at the radius `r`,
//!
//! ```text
//!  I(r) = ∫_0^2pi R dt G(r - R (cos t, sin t))
//!       = (R / 2 pi sigma^2) ∫ exp(-(r^2 + R^2 - 2 r R cos t) / 2 sigma^2) dt
//!       = (R / sigma^2) exp(-(r^2 + R^2) / 2 sigma^2) I0(r R / sigma^2)
//! ```
//!
//! (`I0`, `I1`: modified Bessel functions, `I0' = I1`). The ridge, `dI/dr = 0`:
//!
//! ```text
//!  -r I0(k) + R I1(k) = 0,   k = r R / sigma^2,   i.e.   r = R I1(k) / I0(k)
//! ```
//!
//! which has a root `r* < R` for `R > sqrt 2 sigma` (else the ridge is the centre).
//! With `I1 / I0 = 1 - 1/(2k) - 1/(8k^2) - ...` the displacement towards the centre is
//! `R - r* = sigma^2 / (2 R) + 3 sigma^4 / (8 R^3) + O(sigma^6 / R^5)`: the first term
//! is the heat equation's drift `-1/r` of a ridge in polar coordinates over the time
//! `sigma^2 / 2`. [`ring_ridge_radius`] solves the exact equation (bisection, the
//! ratio `I1 / I0` by its continued fraction, [`bessel_i1_over_i0`]); the tests put
//! rendered rings on it to 2e-3 px. A ring lit by a sheet of `s` px (radial band,
//! `d1 = 1 / R`) has the reference `I(r) = ∫ N(rho - R; s) (rho / sigma^2)
//! exp(-(r - rho)^2 / 2 sigma^2) I0e(r rho / sigma^2) d rho` (a 1-D quadrature of
//! thin rings, `I0e = exp(-k) I0`); to first order in `sigma^2 / R^2` its ridge moves
//! by the same `sigma^2 / (2R)`: the band's symmetric profile adds no drift.
//! A straight line lit by the sheet at any shear has its ridge on the line and the
//! Gaussian cross-profile of sigma `sqrt(sigma^2 + (s a . n)^2)` (the sheet's image
//! width across the line and the PSF in quadrature).

/// Support of the splatted Gaussians, in sigmas of their widest axis.
pub const SPLAT_SIGMAS: f64 = 6.0;

/// One centre-line sample of the lit band, in the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandSample {
    /// Pixel of the centre line (house convention).
    pub c: [f64; 2],
    /// Image of the sheet's thickness direction, `Q_x` (px per unit of the sheet
    /// coordinate, mm in the renderer).
    pub a: [f64; 2],
    /// Weight: power times image area per surface area (any unit; the level is
    /// normalised).
    pub w: f64,
    /// Relative rate of the area ratio across the sheet, `d1` (per unit of `x`).
    pub d1: f64,
}

/// The Gaussian integral of the module doc for one sample at offset `u = p - c`.
#[inline]
fn kernel(b: &BandSample, s: f64, sigma: f64, u: [f64; 2]) -> f64 {
    let s2 = s * s;
    let sg2 = sigma * sigma;
    // Sigma = sg2 I + s2 a a^T.
    let (sxx, sxy, syy) = (
        sg2 + s2 * b.a[0] * b.a[0],
        s2 * b.a[0] * b.a[1],
        sg2 + s2 * b.a[1] * b.a[1],
    );
    let det = sxx * syy - sxy * sxy;
    let inv = [syy / det, -sxy / det, sxx / det];
    let q = u[0] * (inv[0] * u[0] + inv[1] * u[1]) + u[1] * (inv[1] * u[0] + inv[2] * u[1]);
    let aiu = b.a[0] * (inv[0] * u[0] + inv[1] * u[1]) + b.a[1] * (inv[1] * u[0] + inv[2] * u[1]);
    let g = (-0.5 * q).exp() / (std::f64::consts::TAU * det.sqrt());
    b.w * g * (1.0 + b.d1 * s2 * aiu)
}

/// The image at the point `p` (px): the sum over all samples (a reference for the
/// tests; [`splat`] is the fast form).
pub fn evaluate(samples: &[BandSample], s: f64, sigma: f64, p: [f64; 2]) -> f64 {
    samples
        .iter()
        .map(|b| kernel(b, s, sigma, [p[0] - b.c[0], p[1] - b.c[1]]))
        .sum()
}

/// Adds the image of `samples` (sheet sigma `s` in the unit of `a`, PSF `sigma` px)
/// at the pixel centres of the `w x h` buffer `out`, each sample over its
/// [`SPLAT_SIGMAS`] support.
pub fn splat(samples: &[BandSample], s: f64, sigma: f64, w: u32, h: u32, out: &mut [f64]) {
    let (wi, hi) = (i64::from(w), i64::from(h));
    for b in samples {
        let la = s * b.a[0].hypot(b.a[1]);
        let reach = SPLAT_SIGMAS * (sigma * sigma + la * la).sqrt() + 1.0;
        let x0 = ((b.c[0] - reach).floor() as i64).max(0);
        let x1 = ((b.c[0] + reach).ceil() as i64).min(wi - 1);
        let y0 = ((b.c[1] - reach).floor() as i64).max(0);
        let y1 = ((b.c[1] + reach).ceil() as i64).min(hi - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let u = [x as f64 - b.c[0], y as f64 - b.c[1]];
                if u[0] * u[0] + u[1] * u[1] > reach * reach {
                    continue;
                }
                out[y as usize * w as usize + x as usize] += kernel(b, s, sigma, u);
            }
        }
    }
}

/// The straight-stripe peak a sample stands for: its power per image length over
/// `sqrt(2 pi)` times its cross-width `sqrt(sigma^2 + (s a . n)^2)`, `n` normal to
/// the local direction `t` of the centre line (px per sample).
pub fn line_peak(b: &BandSample, t: [f64; 2], s: f64, sigma: f64) -> Option<f64> {
    let lt = t[0].hypot(t[1]);
    if lt.is_nan() || lt <= 0.0 {
        return None;
    }
    let an = (b.a[0] * -t[1] + b.a[1] * t[0]) / lt;
    let width = (sigma * sigma + s * s * an * an).sqrt();
    Some(b.w / lt / ((std::f64::consts::TAU).sqrt() * width))
}

/// `I1(x) / I0(x)` for `x >= 0`, by the backward recurrence of the continued
/// fraction `I_{n+1} / I_n = 1 / (2 (n + 1) / x + I_{n+2} / I_{n+1})`.
pub fn bessel_i1_over_i0(x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let n = (2.0 * x) as usize + 60;
    let mut r = 0.0;
    for k in (0..n).rev() {
        r = 1.0 / (2.0 * (k as f64 + 1.0) / x + r);
    }
    r
}

/// `exp(-x) I0(x)` for `x >= 0` (`I0(x) = (1/pi) ∫_0^pi exp(x cos t) dt`; the
/// trapezoid rule on this periodic integrand converges geometrically).
pub fn bessel_i0e(x: f64) -> f64 {
    let n = 400;
    let h = std::f64::consts::PI / n as f64;
    let mut acc = 0.0;
    for j in 0..=n {
        let t = j as f64 * h;
        let wgt = if j == 0 || j == n { 0.5 } else { 1.0 };
        acc += wgt * (x * (t.cos() - 1.0)).exp();
    }
    acc * h / std::f64::consts::PI
}

/// The exact ridge radius of a thin ring of radius `r_ring` blurred by `sigma` (module
/// doc): the root of `r = R I1(r R / sigma^2) / I0(r R / sigma^2)` below `R`, or 0 when
/// `R <= sqrt 2 sigma`.
pub fn ring_ridge_radius(r_ring: f64, sigma: f64) -> f64 {
    let s2 = sigma * sigma;
    let f = |r: f64| r - r_ring * bessel_i1_over_i0(r * r_ring / s2);
    if r_ring * r_ring <= 2.0 * s2 {
        return 0.0;
    }
    let (mut lo, mut hi) = (1e-9 * r_ring, r_ring);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The first two terms of the ring's ridge displacement towards its centre (px):
/// `sigma^2 / (2 R) + 3 sigma^4 / (8 R^3)` (module doc).
pub fn ring_shift_series(r_ring: f64, sigma: f64) -> f64 {
    let s2 = sigma * sigma;
    s2 / (2.0 * r_ring) + 3.0 * s2 * s2 / (8.0 * r_ring.powi(3))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(r: f64, sheet: bool, n: usize) -> Vec<BandSample> {
        (0..n)
            .map(|j| {
                let t = std::f64::consts::TAU * (j as f64 + 0.37) / n as f64;
                let (sn, cs) = t.sin_cos();
                BandSample {
                    c: [r * cs, r * sn],
                    a: [cs, sn],
                    w: std::f64::consts::TAU * r / n as f64,
                    d1: if sheet { 1.0 / r } else { 0.0 },
                }
            })
            .collect()
    }

    /// Argmax of `f` on `[lo, hi]` (golden section; `f` unimodal there).
    fn argmax(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut a, mut b) = (hi - g * (hi - lo), lo + g * (hi - lo));
        let (mut fa, mut fb) = (f(a), f(b));
        for _ in 0..80 {
            if fa > fb {
                hi = b;
                b = a;
                fb = fa;
                a = hi - g * (hi - lo);
                fa = f(a);
            } else {
                lo = a;
                a = b;
                fa = fb;
                b = lo + g * (hi - lo);
                fb = f(b);
            }
        }
        0.5 * (lo + hi)
    }

    #[test]
    fn ratio_and_i0e_match_the_series() {
        // Small x: I1/I0 = x/2 - x^3/16 + ...; large x: 1 - 1/(2x) - 1/(8x^2).
        let x: f64 = 1e-3;
        assert!((bessel_i1_over_i0(x) - (x / 2.0 - x.powi(3) / 16.0)).abs() < 1e-12);
        let x: f64 = 400.0;
        let asym = 1.0 - 1.0 / (2.0 * x) - 1.0 / (8.0 * x * x) - 1.0 / (8.0 * x.powi(3));
        assert!((bessel_i1_over_i0(x) - asym).abs() < 1e-9);
        // I0(1) = 1.2660658777520082.
        assert!((bessel_i0e(1.0) * 1f64.exp() - 1.266_065_877_752_008_2).abs() < 1e-13);
        // I1(2)/I0(2) = 1.5906368546373291 / 2.2795853023360673.
        let want = 1.590_636_854_637_329 / 2.279_585_302_336_067;
        assert!((bessel_i1_over_i0(2.0) - want).abs() < 1e-13);
    }

    #[test]
    fn closed_form_ridge_agrees_with_its_series() {
        for (r, sigma) in [(30.0, 1.0), (10.0, 0.6), (40.0, 1.5)] {
            let exact = r - ring_ridge_radius(r, sigma);
            let series = ring_shift_series(r, sigma);
            // The next term is O(sigma^6 / R^5).
            assert!((exact - series).abs() < 2.0 * sigma.powi(6) / r.powi(5) + 1e-12);
        }
    }

    /// The ridge of a rendered thin ring against the closed form, to 0.002 px
    /// (issue 19 item 1), radii 3-40 px and sigma 0.6-1.5 px. The ray from the
    /// centre runs between samples.
    #[test]
    fn thin_ring_ridge_matches_the_closed_form() {
        let mut worst: f64 = 0.0;
        for &r in &[3.0, 5.0, 10.0, 37.0] {
            for &sigma in &[0.6, 1.0, 1.5] {
                let n = (std::f64::consts::TAU * r / 0.05) as usize;
                let samples = ring(r, false, n);
                let dir = [0.3f64.cos(), 0.3f64.sin()];
                let f = |rho: f64| evaluate(&samples, 0.0, sigma, [rho * dir[0], rho * dir[1]]);
                let got = argmax(f, r - 1.5, r + 0.5);
                let want = ring_ridge_radius(r, sigma);
                let err = (got - want).abs();
                worst = worst.max(err);
                assert!(err < 0.002, "R {r} sigma {sigma}: ridge {got} want {want}");
                // And the displacement is real: not the distance model's zero.
                assert!(r - got > 0.9 * sigma * sigma / (2.0 * r));
            }
        }
        eprintln!("thin ring: worst |ridge - closed form| {worst:.2e} px");
    }

    /// A ring lit by a sheet (radial band of `s` px, the area element `rho` in `d1`)
    /// against the 1-D quadrature of thin rings (module doc).
    #[test]
    fn banded_ring_ridge_matches_the_quadrature() {
        for &(r, sigma, s) in &[(5.0, 1.0, 0.8), (10.0, 0.6, 1.2), (37.0, 1.5, 1.0)] {
            let n = (std::f64::consts::TAU * r / 0.05) as usize;
            let samples = ring(r, true, n);
            let dir = [1.1f64.cos(), 1.1f64.sin()];
            let f = |rho: f64| evaluate(&samples, s, sigma, [rho * dir[0], rho * dir[1]]);
            let got = argmax(f, r - 1.5, r + 0.5);
            let reference = |rr: f64| {
                let m = 4000;
                let (lo, hi) = (r - 8.0 * s, r + 8.0 * s);
                let hstep = (hi - lo) / m as f64;
                (0..=m)
                    .map(|j| {
                        let rho = lo + j as f64 * hstep;
                        let wgt = if j == 0 || j == m { 0.5 } else { 1.0 };
                        let k = rr * rho / (sigma * sigma);
                        wgt * (-(rho - r).powi(2) / (2.0 * s * s)).exp() * rho / (sigma * sigma)
                            * (-(rr - rho).powi(2) / (2.0 * sigma * sigma)).exp()
                            * bessel_i0e(k)
                    })
                    .sum::<f64>()
            };
            let want = argmax(reference, r - 1.5, r + 0.5);
            assert!(
                (got - want).abs() < 0.002,
                "R {r} sigma {sigma} s {s}: {got} vs {want}"
            );
        }
    }

    /// A straight line lit by a sheet at a shear of 60 deg: no shift, and the
    /// cross-profile's sigma is `sqrt(sigma^2 + (s a . n)^2)`.
    #[test]
    fn straight_line_has_no_shift_and_the_quadrature_width() {
        let step = 0.07;
        let samples: Vec<BandSample> = (-600..=600)
            .map(|j| BandSample {
                c: [j as f64 * step, 0.0],
                a: [60f64.to_radians().cos(), 60f64.to_radians().sin()],
                w: step,
                d1: 0.0,
            })
            .collect();
        for &(sigma, s) in &[(0.6, 1.0), (1.5, 0.5), (1.0, 0.0)] {
            let f = |y: f64| evaluate(&samples, s, sigma, [0.013, y]);
            let y0 = argmax(f, -1.0, 1.0);
            assert!(y0.abs() < 1e-6, "shift {y0}");
            // sigma from the log-curvature at the ridge.
            let hh = 1e-2;
            let l = |y: f64| f(y).ln();
            let curv = (l(hh) - 2.0 * l(0.0) + l(-hh)) / (hh * hh);
            let width = (-1.0 / curv).sqrt();
            let an = s * 60f64.to_radians().sin();
            let want = (sigma * sigma + an * an).sqrt();
            assert!((width - want).abs() < 1e-5, "width {width} want {want}");
        }
    }

    /// The splatted buffer equals the reference sum at the pixel centres.
    #[test]
    fn splat_equals_the_reference_sum() {
        let samples: Vec<BandSample> = ring(6.0, true, 800)
            .into_iter()
            .map(|mut b| {
                b.c[0] += 12.3;
                b.c[1] += 10.6;
                b
            })
            .collect();
        let (w, h) = (26u32, 24u32);
        let mut buf = vec![0.0; (w * h) as usize];
        splat(&samples, 0.7, 1.1, w, h, &mut buf);
        for y in 0..h {
            for x in 0..w {
                let want = evaluate(&samples, 0.7, 1.1, [f64::from(x), f64::from(y)]);
                let got = buf[(y * w + x) as usize];
                assert!((got - want).abs() < 1e-7, "({x}, {y}): {got} vs {want}");
            }
        }
    }
}
