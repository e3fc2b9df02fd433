//! The exact Gaussian-PSF blur of a silhouette ([`super::BlurModel::Psf`]).
//!
//! The blurred transmittance at a pixel centre `p` (px) is the 2-D convolution of the
//! hard transmittance `T` (0 in the rod, 1 outside) with the isotropic Gaussian
//! `G(q) = exp(-|q|^2 / 2 sigma^2) / (2 pi sigma^2)` of the image plane:
//!
//! ```text
//!  I(p) = ∫∫ G(q - p) T(q) dq
//!       = (1/2pi) ∫ dθ ∫_0^∞ (r / sigma^2) exp(-r^2 / 2 sigma^2) T(p + r u(θ)) dr
//!       = (1/2pi) ∫ dθ [ T(p) + Σ_k ΔT_k exp(-r_k(θ)^2 / 2 sigma^2) ]
//! ```
//!
//! in polar coordinates about `p`, `u(θ) = (cos θ, sin θ)`. Along each ray `T` is
//! piecewise constant and jumps by `ΔT_k = ±1` at the distances `r_k` where the ray
//! crosses the outline; the radial weight `(r / sigma^2) exp(-r^2 / 2 sigma^2)` has
//! the antiderivative `-exp(-r^2 / 2 sigma^2)`, so the radial integral is exact: each
//! crossing adds `ΔT_k exp(-r_k^2 / 2 sigma^2)`. Only the angular integral is
//! numerical.
//!
//! # Evaluation
//!
//! - **Crossings** of a ray are found by sphere tracing with a lower bound of the
//!   pixel distance to the outline (the caller's `probe`; the renderer gives the exact
//!   world distance divided by the largest mm-per-px of the local Jacobian), with a
//!   minimum step of [`PSF_MIN_STEP_PX`]; a step that changes the inside state
//!   brackets a crossing, refined by the Illinois method (regula falsi on the signed
//!   distance bound, bisection as the fallback) to [`PSF_ROOT_TOL_PX`]. Rays end at the
//!   support radius `R = BLUR_SUPPORT_SIGMAS sigma`; the state at `R` stands for the
//!   rest of the ray (a crossing beyond `R` weighs at most `exp(-18) = 1.5e-8`).
//! - **Control variate**: with a `hint` (the signed distance `s` and unit outward
//!   normal of the tangent half-plane at the nearest outline point, the Distance
//!   model's own data), the rule integrates `g(θ) = f(θ) - f_hp(θ)`, the difference to
//!   that half-plane's integrand (closed form: one crossing at `r = -s / (u . m)`), and
//!   adds the half-plane's exact value `Phi(s / sigma)` ([`normal_cdf_precise`]).
//!   `g` vanishes on every ray that meets only the straight tangent piece, so a
//!   straight edge costs nothing; beyond `R` the half-plane stands for the outline.
//! - **The angular integral** is adaptive Simpson (Richardson-corrected, the error
//!   estimate `|S2 - S1| / 15` against a tolerance halved per subdivision, floored at
//!   1e-4 of it) to the absolute tolerance [`PSF_TOLERANCE`] on `I`, at most
//!   [`PSF_MAX_RAYS`] rays per pixel. Without a hint: [`PSF_BASE_PANELS`] uniform
//!   panels over `[0, 2pi)`. With a hint the circle is split at the tangent
//!   direction into the half facing the line and the half facing away, each with
//!   `PSF_BASE_PANELS / 2` uniform panels in the angle ψ from the foot of the
//!   perpendicular; for `|s| < 2 sigma` the facing half also gets the breakpoints
//!   `ψ = atan((sigma / |s|) tan τ)` of `PSF_BASE_PANELS / 2` uniform panels in τ. The
//!   facing ray at ψ meets the line at `x = |s| tan ψ`, so the ends of the straight
//!   piece (corners at `|x| = L`) are seen within `|s| / L` of the tangent direction:
//!   a uniform rule in θ (the periodic trapezoid rule) misses them for a
//!   pixel close to the outline, while the τ breakpoints (uniform in `atan(x / sigma)`)
//!   resolve them at any distance. The kinks of `g` where a ray sweeps over a corner,
//!   and the steps of a pixel exactly at a corner (the wedge test), are located by
//!   the adaptive subdivision.
//!
//! Accuracy (tests below, sigma 1.5 px, support 6 sigma; worst `|error|` with the
//! renderer's constants, and with the tolerance 1e-9): half-plane at distance `d`
//! (without the hint) 1.5e-7 / 7.6e-11; right-angle corner 5.3e-8 / 5.3e-8; wedge at
//! its apex 4.1e-10 / 1.8e-13; strip 2.1e-8 / 9.0e-11; disc at its centre 1.1e-16.
//! The corner's floor is the minimum step (a ray grazing the vertex within 0.005 px
//! has its two crossings within one step); with `min_step` 1e-4 px it is 3e-11. With
//! the hint the half-plane is exact to 1e-9 (the 1e-9 px a pixel on the line is put to
//! its side). A uniform rule needs far more rays: for a pixel 0.05 px off an edge
//! 2 px from a corner, 256 uniform rays err by 4.9e-6 and 4096 by 3.1e-7, where the
//! adaptive rule errs by 1.2e-9 with 341. Rendered pixels against a brute-force
//! quadrature: module `psf_tests` of [`super`].

use super::BLUR_SUPPORT_SIGMAS;
use super::geometry::V2;
use std::f64::consts::TAU;

/// Base panels of the adaptive angular rule (each Simpson panel has a midpoint, so
/// the base has `2 x` this many rays, and the first error check as many again).
pub const PSF_BASE_PANELS: usize = 16;
/// Absolute tolerance of the adaptive angular rule on the blurred transmittance.
pub const PSF_TOLERANCE: f64 = 1e-6;
/// Most rays one pixel may cast (refinement stops there; the worst case seen in the
/// tests is far below).
pub const PSF_MAX_RAYS: usize = 6000;
/// Smallest sphere-tracing step (px). Two crossings closer than this along a ray
/// (a sliver thinner than 0.01 px, where a ray grazes a corner) can be missed; their
/// weight is below `0.01 / sigma` on that ray alone, 5e-8 in the corner test.
pub const PSF_MIN_STEP_PX: f64 = 0.01;
/// Crossings are located to this accuracy (px).
pub const PSF_ROOT_TOL_PX: f64 = 1e-10;
/// Over-relaxation of the sphere-tracing step (1: plain sphere tracing).
const OVER_RELAX: f64 = 1.6;
/// Deepest angular subdivision.
const MAX_DEPTH: u32 = 48;

/// The tangent half-plane at the nearest outline point, in pixels: the signed
/// distance `s` of the pixel centre (positive outside) and the unit outward normal
/// `m` (the direction in which `s` grows).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfPlane {
    /// Signed distance of the pixel centre (px, positive outside the rod).
    pub s: f64,
    /// Unit outward normal (px).
    pub m: V2,
}

/// The evaluation of one pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsfValue {
    /// Blurred transmittance.
    pub t: f64,
    /// Rays cast.
    pub rays: usize,
    /// Calls of the probe.
    pub probes: usize,
}

/// The polar-form integrator of a Gaussian PSF (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsfIntegrator {
    /// Gaussian sigma (px).
    pub sigma: f64,
    /// Ray length (px), `BLUR_SUPPORT_SIGMAS sigma` by default.
    pub support: f64,
    /// Absolute tolerance on the transmittance.
    pub tol: f64,
    /// Base panels of the angular rule.
    pub base_panels: usize,
    /// Ray budget per pixel.
    pub max_rays: usize,
    /// Smallest sphere-tracing step (px).
    pub min_step: f64,
}

impl PsfIntegrator {
    /// The integrator for `sigma` (px > 0) with the module's constants.
    pub fn new(sigma: f64) -> Self {
        Self {
            sigma,
            support: BLUR_SUPPORT_SIGMAS * sigma,
            tol: PSF_TOLERANCE,
            base_panels: PSF_BASE_PANELS,
            max_rays: PSF_MAX_RAYS,
            min_step: PSF_MIN_STEP_PX,
        }
    }

    /// The blurred transmittance at `p` (px). `probe(q)` returns whether pixel-plane
    /// point `q` is inside the rod and a lower bound (px, >= 0) of its distance to the
    /// outline; `hint` is the tangent half-plane at the nearest outline point (the
    /// control variate, see the module doc), `None` to integrate `f` itself.
    pub fn transmittance<F: Fn(V2) -> (bool, f64)>(
        &self,
        p: V2,
        probe: F,
        hint: Option<HalfPlane>,
    ) -> PsfValue {
        let count = std::cell::Cell::new(0usize);
        let probe = |q: V2| {
            count.set(count.get() + 1);
            probe(q)
        };
        let start = probe(p);
        let t0 = if start.0 { 0.0 } else { 1.0 };
        let k = 0.5 / (self.sigma * self.sigma);
        let big_r = self.support;
        // The half-plane consistent with the pixel's own inside state (a pixel on the
        // outline is put 1e-9 px to its side of it).
        let hp = hint.map(|h| {
            let a = h.s.abs().max(1e-9);
            (if start.0 { -a } else { a }, h.m)
        });
        let base = match hp {
            Some((s, _)) => normal_cdf_precise(s / self.sigma),
            None => 0.0,
        };
        let integrand = |theta: f64| -> f64 {
            let (sn, cs) = theta.sin_cos();
            let u = V2::new(cs, sn);
            let f = self.ray(p, u, start, &probe, k);
            match hp {
                None => f,
                Some((s, m)) => {
                    let um = u.dot(m);
                    let mut fh = t0;
                    if um != 0.0 {
                        let rc = -s / um;
                        if rc > 0.0 && rc < big_r {
                            let dt = if um > 0.0 { 1.0 } else { -1.0 };
                            fh += dt * (-k * rc * rc).exp();
                        }
                    }
                    f - fh
                }
            }
        };
        let n0 = self.base_panels.max(2);
        let nh = (n0 / 2).max(1);
        let mut rays = 0usize;
        let half = std::f64::consts::FRAC_PI_2;
        let pi = std::f64::consts::PI;
        let uniform = |n: usize| -> Vec<f64> {
            (0..=n)
                .map(|j| {
                    if j == n {
                        half
                    } else {
                        -half + pi * j as f64 / n as f64
                    }
                })
                .collect()
        };
        let total = match hp {
            None => {
                let br: Vec<f64> = (0..=n0).map(|j| TAU * j as f64 / n0 as f64).collect();
                self.integrate(&integrand, &br, self.tol / n0 as f64, &mut rays)
            }
            Some((s, m)) => {
                // Angles ψ from the foot direction (toward the tangent line): rays of
                // the facing half meet the line at x = a tan ψ. The ends of the
                // straight piece at |x| = L are seen at ψ within a / L of ±pi/2, so
                // for a < 2 sigma the facing half also gets the breakpoints of a
                // uniform rule in τ, x = sigma tan τ (features at a given x are then
                // resolved whatever the distance a).
                let a = s.abs();
                let foot = if s > 0.0 { -m } else { m };
                let phi_f = foot.y.atan2(foot.x);
                let mut br = uniform(nh);
                if a < 2.0 * self.sigma {
                    let l0 = self.sigma;
                    for tau in uniform(nh).into_iter().skip(1).take(nh.saturating_sub(1)) {
                        br.push((l0 * tau.sin()).atan2(a * tau.cos()));
                    }
                    br.sort_by(f64::total_cmp);
                    br.dedup_by(|x, y| (*x - *y).abs() < 1e-14);
                }
                let panels = (br.len() - 1 + nh) as f64;
                let eps = self.tol / panels;
                let facing = |psi: f64| integrand(phi_f + psi);
                let away = |psi: f64| integrand(phi_f + pi + psi);
                self.integrate(&facing, &br, eps, &mut rays)
                    + self.integrate(&away, &uniform(nh), eps, &mut rays)
            }
        };
        PsfValue {
            t: base + total / TAU,
            rays,
            probes: count.get(),
        }
    }

    /// Adaptive Simpson of `g` over the panels between the sorted breakpoints `br`,
    /// each to `eps` (absolute, halved per subdivision).
    fn integrate(&self, g: &dyn Fn(f64) -> f64, br: &[f64], eps: f64, rays: &mut usize) -> f64 {
        let floor = self.tol * 1e-4;
        let Some(&lo) = br.first() else {
            return 0.0;
        };
        let mut fa = g(lo);
        *rays += 1;
        let mut total = 0.0;
        for w in br.windows(2) {
            let (a, b) = (w[0], w[1]);
            let m = 0.5 * (a + b);
            let (fm, fb) = (g(m), g(b));
            *rays += 2;
            let whole = (b - a) / 6.0 * (fa + 4.0 * fm + fb);
            total += self.adapt(g, [a, m, b], [fa, fm, fb], whole, eps, floor, 0, rays);
            fa = fb;
        }
        total
    }

    /// Adaptive Simpson on `[x[0], x[2]]` (midpoint `x[1]`), values `f`.
    #[allow(clippy::too_many_arguments)]
    fn adapt(
        &self,
        g: &dyn Fn(f64) -> f64,
        x: [f64; 3],
        f: [f64; 3],
        whole: f64,
        eps: f64,
        floor: f64,
        depth: u32,
        rays: &mut usize,
    ) -> f64 {
        let (lm, rm) = (0.5 * (x[0] + x[1]), 0.5 * (x[1] + x[2]));
        let (flm, frm) = (g(lm), g(rm));
        *rays += 2;
        let half = x[1] - x[0];
        let left = half / 6.0 * (f[0] + 4.0 * flm + f[1]);
        let right = half / 6.0 * (f[1] + 4.0 * frm + f[2]);
        let delta = left + right - whole;
        if depth >= MAX_DEPTH || *rays >= self.max_rays || delta.abs() <= 15.0 * eps.max(floor) {
            return left + right + delta / 15.0;
        }
        self.adapt(
            g,
            [x[0], lm, x[1]],
            [f[0], flm, f[1]],
            left,
            0.5 * eps,
            floor,
            depth + 1,
            rays,
        ) + self.adapt(
            g,
            [x[1], rm, x[2]],
            [f[1], frm, f[2]],
            right,
            0.5 * eps,
            floor,
            depth + 1,
            rays,
        )
    }

    /// `T(p) + Σ ΔT_k exp(-k r_k^2)` along the ray `p + r u`, `0 <= r < support`.
    fn ray<F: Fn(V2) -> (bool, f64)>(
        &self,
        p: V2,
        u: V2,
        start: (bool, f64),
        probe: &F,
        k: f64,
    ) -> f64 {
        let (mut inside, mut dist) = start;
        let mut acc = if inside { 0.0 } else { 1.0 };
        let mut r = 0.0;
        let big_r = self.support;
        // A hard cap (never reached: every step but a retreat is at least min_step).
        let max_steps = 2 * (big_r / self.min_step).ceil() as usize + 8;
        let mut relax = true;
        for _ in 0..max_steps {
            // Done at the support, or when the bound proves the rest of the ray clear.
            if r >= big_r || dist >= big_r - r {
                break;
            }
            // Over-relaxed sphere tracing (Keinert et al. 2014): a step of
            // OVER_RELAX x the distance bound is kept when the two bounding discs
            // still cover it, else the safe step is taken from the same point.
            let safe = dist.max(self.min_step);
            let step = if relax {
                (OVER_RELAX * dist).max(self.min_step)
            } else {
                safe
            };
            let rn = (r + step).min(big_r);
            let (i2, d2) = probe(p + u * rn);
            if relax && i2 == inside && step > safe && dist + d2 < rn - r {
                relax = false;
                continue;
            }
            relax = true;
            if i2 != inside {
                let rc = self.root(p, u, (r, dist), (rn, d2), inside, probe);
                let dt = if inside { 1.0 } else { -1.0 };
                acc += dt * (-k * rc * rc).exp();
                inside = i2;
            }
            r = rn;
            dist = d2;
        }
        acc
    }

    /// A crossing in `[a, b]` (state `sa` at `a`, the other at `b`): Illinois on the
    /// signed distance bound, bisection when the bound gives no interpolation.
    fn root<F: Fn(V2) -> (bool, f64)>(
        &self,
        p: V2,
        u: V2,
        a: (f64, f64),
        b: (f64, f64),
        sa: bool,
        probe: &F,
    ) -> f64 {
        let (mut a, mut ga) = a;
        let (mut b, mut gb) = (b.0, -b.1);
        let mut side = 0i8;
        for _ in 0..200 {
            if b - a <= PSF_ROOT_TOL_PX {
                break;
            }
            let mut c = if ga - gb > 0.0 {
                (a * (-gb) + b * ga) / (ga - gb)
            } else {
                0.5 * (a + b)
            };
            if !(c > a && c < b) {
                c = 0.5 * (a + b);
            }
            let (ic, dc) = probe(p + u * c);
            if dc <= 1e-13 {
                return c;
            }
            if ic == sa {
                a = c;
                ga = dc;
                if side == 1 {
                    gb *= 0.5;
                }
                side = 1;
            } else {
                b = c;
                gb = -dc;
                if side == -1 {
                    ga *= 0.5;
                }
                side = -1;
            }
        }
        0.5 * (a + b)
    }
}

/// The standard normal CDF to about 1e-15 absolute (series of erf below 3, the
/// continued fraction of erfc above): the exact value the control variate adds.
pub fn normal_cdf_precise(x: f64) -> f64 {
    let z = -x * std::f64::consts::FRAC_1_SQRT_2;
    0.5 * erfc_precise(z)
}

fn erfc_precise(x: f64) -> f64 {
    let ax = x.abs();
    let e = if ax < 3.0 {
        // erf(x) = 2/sqrt(pi) Σ (-1)^n x^(2n+1) / (n! (2n+1))
        let x2 = ax * ax;
        let mut term = ax;
        let mut sum = ax;
        let mut n = 0.0;
        while term.abs() > 1e-17 * sum.abs() && n < 200.0 {
            n += 1.0;
            term *= -x2 / n;
            sum += term / (2.0 * n + 1.0);
        }
        1.0 - std::f64::consts::FRAC_2_SQRT_PI * sum
    } else {
        // erfc(x) = exp(-x^2)/sqrt(pi) · 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + ...))))
        let mut f = ax;
        for n in (1..=80).rev() {
            f = ax + 0.5 * n as f64 / f;
        }
        (-ax * ax).exp() / (f * std::f64::consts::PI.sqrt())
    };
    if x >= 0.0 { e } else { 2.0 - e }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIGMA: f64 = 1.5;

    /// The renderer's integrator (tolerance 1e-6) and a tight one (1e-9), with the
    /// error each must meet against the closed forms.
    fn integrators() -> [(PsfIntegrator, f64, &'static str); 2] {
        let d = PsfIntegrator::new(SIGMA);
        let tight = PsfIntegrator { tol: 1e-9, ..d };
        [(d, 2e-6, "default"), (tight, 1e-7, "tol 1e-9")]
    }

    /// A probe from an inside test and an exact distance (both in px).
    fn probe_of(
        inside: impl Fn(V2) -> bool,
        dist: impl Fn(V2) -> f64,
    ) -> impl Fn(V2) -> (bool, f64) {
        move |q| (inside(q), dist(q))
    }

    fn seg_dist(q: V2, a: V2, b: V2) -> f64 {
        let ab = b - a;
        let t = ((q - a).dot(ab) / ab.dot(ab)).clamp(0.0, 1.0);
        (q - (a + ab * t)).norm()
    }

    #[test]
    fn precise_normal_cdf() {
        for (x, v) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746_068_542_9),
            (-1.0, 0.158_655_253_931_457_05),
            (2.0, 0.977_249_868_051_820_8),
            (-3.0, 0.001_349_898_031_630_094_6),
            (-5.0, 2.866_515_718_791_939e-7),
            (4.5, 0.999_996_602_326_875_7),
        ] {
            assert!(
                (normal_cdf_precise(x) - v).abs() < 1e-15,
                "{x}: {}",
                normal_cdf_precise(x) - v
            );
        }
        for i in -80..=80 {
            let x = i as f64 * 0.1;
            assert!((normal_cdf_precise(x) - super::super::normal_cdf(x)).abs() < 2e-7);
        }
    }

    /// The half-plane `y <= -d` (rod below, pixel at the origin, distance d above).
    #[test]
    fn half_plane_is_phi() {
        for (psf, tol, label) in integrators() {
            let mut worst: f64 = 0.0;
            let mut rays = 0;
            for &d in &[0.0, 1e-6, 0.003, 0.1, 0.7, 1.5, 3.0, -0.02, -1.0, -4.0] {
                for &ang in &[0.0_f64, 0.3, 1.1] {
                    let n = V2::new(ang.cos(), ang.sin());
                    // Outside iff q.n > -d.
                    let pr = probe_of(
                        move |q: V2| q.dot(n) <= -d,
                        move |q: V2| (q.dot(n) + d).abs(),
                    );
                    let v = psf.transmittance(V2::new(0.0, 0.0), &pr, None);
                    let want = normal_cdf_precise(d / SIGMA);
                    worst = worst.max((v.t - want).abs());
                    rays = rays.max(v.rays);
                    assert!(
                        (v.t - want).abs() < tol,
                        "d {d} ang {ang}: {} rays {}",
                        v.t - want,
                        v.rays
                    );
                    let hint = HalfPlane { s: d, m: n };
                    let v = psf.transmittance(V2::new(0.0, 0.0), &pr, Some(hint));
                    assert!((v.t - want).abs() < 1e-9, "hint d {d}: {}", v.t - want);
                }
            }
            eprintln!(
                "half-plane ({label}, no hint): worst |error| {worst:.2e}, at most {rays} rays"
            );
        }
    }

    #[test]
    fn right_angle_corner_is_phi_phi() {
        // The rod is the quadrant X <= x0, Y <= y0 (pixel at the origin): outside
        // transmittance 1 - Phi(-x/s) Phi(-y/s) ... written with the rod quadrant.
        for (psf, tol, label) in integrators() {
            let mut worst: f64 = 0.0;
            let mut rays = 0;
            for &(x, y) in &[
                (0.4, 0.9),
                (-0.5, 1.2),
                (-1.0, -0.6),
                (2.0, -3.0),
                (0.05, 0.02),
                (0.0, 0.0),
            ] {
                // Rod: q.x >= x and q.y >= y (pixel at origin); "at (x, y)" from the pixel.
                let inside = move |q: V2| q.x >= x && q.y >= y;
                let dist = move |q: V2| {
                    let dx = x - q.x;
                    let dy = y - q.y;
                    if dx <= 0.0 && dy <= 0.0 {
                        (-dx).min(-dy)
                    } else {
                        dx.max(0.0).hypot(dy.max(0.0))
                    }
                };
                let v = psf.transmittance(V2::new(0.0, 0.0), probe_of(inside, dist), None);
                // Covered fraction: P(X >= x) P(Y >= y) = Phi(-x/s) Phi(-y/s).
                let want = 1.0 - normal_cdf_precise(-x / SIGMA) * normal_cdf_precise(-y / SIGMA);
                worst = worst.max((v.t - want).abs());
                rays = rays.max(v.rays);
                assert!(
                    (v.t - want).abs() < tol,
                    "({x}, {y}): {:.3e} rays {}",
                    v.t - want,
                    v.rays
                );
            }
            eprintln!("corner ({label}): worst |error| {worst:.2e}, at most {rays} rays");
        }
    }

    #[test]
    fn wedge_at_its_apex_is_its_angle() {
        for (psf, tol, label) in integrators() {
            let mut worst: f64 = 0.0;
            let mut rays = 0;
            for &beta_deg in &[30.0_f64, 60.0, 90.0, 120.0, 200.0, 330.0] {
                let beta = beta_deg.to_radians();
                let phi0 = 0.37; // first edge direction
                let inside = move |q: V2| {
                    let a = (q.y.atan2(q.x) - phi0).rem_euclid(TAU);
                    a <= beta
                };
                let (e0, e1) = (
                    V2::new(phi0.cos(), phi0.sin()),
                    V2::new((phi0 + beta).cos(), (phi0 + beta).sin()),
                );
                let dist = move |q: V2| {
                    let far = V2::new(0.0, 0.0);
                    seg_dist(q, far, e0 * 100.0).min(seg_dist(q, far, e1 * 100.0))
                };
                let v = psf.transmittance(V2::new(0.0, 0.0), probe_of(inside, dist), None);
                let want = 1.0 - beta / TAU;
                worst = worst.max((v.t - want).abs());
                rays = rays.max(v.rays);
                assert!(
                    (v.t - want).abs() < tol,
                    "beta {beta_deg}: {:.3e} rays {}",
                    v.t - want,
                    v.rays
                );
            }
            eprintln!("wedge ({label}): worst |error| {worst:.2e}, at most {rays} rays");
        }
    }

    #[test]
    fn strip_is_a_phi_difference() {
        for (psf, tol, label) in integrators() {
            let mut worst: f64 = 0.0;
            let mut rays = 0;
            for &w in &[0.3, 2.0, 4.5] {
                for &x in &[0.0, 0.2, 1.1, -2.5, 3.0] {
                    // Rod: |q.x - x| <= w/2 (the pixel at the origin, strip centre at x).
                    let inside = move |q: V2| (q.x - x).abs() <= 0.5 * w;
                    let dist = move |q: V2| ((q.x - x).abs() - 0.5 * w).abs();
                    let v = psf.transmittance(V2::new(0.0, 0.0), probe_of(inside, dist), None);
                    let cover = normal_cdf_precise((x + 0.5 * w) / SIGMA)
                        - normal_cdf_precise((x - 0.5 * w) / SIGMA);
                    let want = 1.0 - cover;
                    worst = worst.max((v.t - want).abs());
                    rays = rays.max(v.rays);
                    assert!(
                        (v.t - want).abs() < tol,
                        "w {w} x {x}: {:.3e} rays {}",
                        v.t - want,
                        v.rays
                    );
                }
            }
            eprintln!("strip ({label}): worst |error| {worst:.2e}, at most {rays} rays");
        }
    }

    #[test]
    fn disc_at_its_centre() {
        for (psf, tol, label) in integrators() {
            let mut worst: f64 = 0.0;
            for &r in &[0.2, 1.0, 2.5, 6.0] {
                let c = V2::new(0.0, 0.0);
                let inside = move |q: V2| (q - c).norm() <= r;
                let dist = move |q: V2| ((q - c).norm() - r).abs();
                let v = psf.transmittance(c, probe_of(inside, dist), None);
                let want = (-r * r / (2.0 * SIGMA * SIGMA)).exp();
                worst = worst.max((v.t - want).abs());
                assert!((v.t - want).abs() < tol, "R {r}: {:.3e}", v.t - want);
            }
            eprintln!("disc ({label}): worst |error| {worst:.2e}");
        }
    }

    /// Why the angular rule is adaptive: the periodic trapezoid rule on N uniform
    /// rays against the closed forms (printed), for a pixel 0.05 px from a straight
    /// edge 2 px from a right-angle corner, and a pixel at a wedge's apex.
    #[test]
    fn uniform_rays_converge_slowly_near_corners() {
        let psf = PsfIntegrator::new(SIGMA);
        let k = 0.5 / (SIGMA * SIGMA);
        let (x, y) = (-2.0, 0.05);
        let inside = move |q: V2| q.x >= x && q.y >= y;
        let dist = move |q: V2| {
            let (dx, dy) = (x - q.x, y - q.y);
            if dx <= 0.0 && dy <= 0.0 {
                (-dx).min(-dy)
            } else {
                dx.max(0.0).hypot(dy.max(0.0))
            }
        };
        let pr = probe_of(inside, dist);
        let want = 1.0 - normal_cdf_precise(-x / SIGMA) * normal_cdf_precise(-y / SIGMA);
        let start = pr(V2::new(0.0, 0.0));
        let mut err256 = 0.0;
        for n in [64usize, 128, 256, 1024, 4096] {
            let sum: f64 = (0..n)
                .map(|i| {
                    let t = TAU * (i as f64 + 0.37) / n as f64;
                    psf.ray(V2::new(0.0, 0.0), V2::new(t.cos(), t.sin()), start, &pr, k)
                })
                .sum();
            let e = (sum / n as f64 - want).abs();
            if n == 256 {
                err256 = e;
            }
            eprintln!("corner 0.05 px off its edge, {n} uniform rays: |error| {e:.2e}");
        }
        let v = psf.transmittance(V2::new(0.0, 0.0), &pr, None);
        eprintln!(
            "adaptive: |error| {:.2e} with {} rays",
            (v.t - want).abs(),
            v.rays
        );
        assert!((v.t - want).abs() < 1e-8 && err256 > 1e-6);
    }
}
