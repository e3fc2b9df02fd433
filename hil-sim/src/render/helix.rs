//! The exact outline of the 3-D helical thread as seen by a telecentric or pinhole
//! camera (issue 17, item 1), in the plate plane `z = 0` (see [`super::view`] for the
//! 3-D frame and the projections).
//!
//! # The solid
//!
//! A point at cylindrical coordinates `(x, rho, theta)` (`y = rho cos theta`,
//! `z = rho sin theta`) is inside the thread iff
//! `rho <= r(x - phase - hand (L / 2 pi) theta)` (and `start <= x <= end`), with
//! `r(u)` the axial profile ([`super::profile`], period `P`), `L = N P` the lead and
//! `hand = +1` (right) or `-1` (left). `theta = 0` is the upper axial section (the
//! truth's values), `theta = pi` the lower one. In the right-handed frame
//! `(x, y, z)` this helix is right-handed for `hand = +1`.
//!
//! # The outline
//!
//! The ray of a plate point `(X, Y)` lies in the ray plane of the plate line `x = X`
//! (points `(X + kappa z, y, z)`, `view::Proj`). Along the direction `theta`
//! of that plane the solid occupies `rho in [0, rho_b(theta)]`, where
//! `rho_b = r(X + kappa rho_b sin theta - hand L theta / 2 pi - phase)` (a contraction
//! when `|kappa| max|r'| < 1`, which the renderer checks; solved by safeguarded
//! Newton). The ray touches the solid iff `Y_low(X) <= Y <= Y_up(X)` with
//! `Y_up(X) = max Y'(rho_b cos theta, rho_b sin theta)` over the half circle where `Y'`
//! grows with `rho` (around `theta = 0`), and `Y_low` the corresponding minimum around
//! `theta = pi`. The maximum is multimodal, with kinks where a sharp crest corner (a
//! helical edge) becomes the outline: `Helix::outline_y` restricts `theta` to the
//! window where even the major cylinder could beat the value at the axial section,
//! samples it at `P / 512` of axial advance per step, and refines every sampling interval
//! that may hold a value above the best (its end values plus a curvature and kink
//! bound from the second differences) by golden-section search to about 1e-11 rad.
//!
//! For rendering, `Y_up` and `Y_low` are precomputed over the visible X range as
//! adaptive polylines (telecentric: over one pitch, repeated, since the outline then
//! has the period P exactly) (`Polyline`: a chord is split while its midpoint deviates by
//! more than the tolerance, 0.0004 px; kinks are resolved by the same bisection),
//! indexed by X buckets, and the renderer takes the exact distance (mm) to the
//! polylines, converted to px with the local Jacobian as for the flat profile.
//!
//! # End faces (the simpler method)
//!
//! With `start_mm` / `end_mm` the outline is the helical outline cut at plate
//! `X = start` and `X = end` by straight face segments from `Y_low` to `Y_up`, i.e.
//! the faces are drawn as if they lay in the plate plane. This is exact when
//! `kappa = 0` (telecentric without tilt about y: every ray plane is `x = X`). The
//! true face is the plane `x = start` of the 3-D solid, which a pinhole or a
//! telecentric view tilted about y sees displaced by up to `|kappa| R_maj` along the
//! axis and with its edge curve; this is not modelled (the default scene has no faces; the partial teeth at a face are
//! never `complete` in the truth).

use super::geometry::{V2, nearest_on_segment};
use super::profile::Profile;
use super::view::Proj;

/// The radius function of the body.
#[derive(Debug, Clone)]
pub(crate) enum Radial {
    /// A thread profile `r(u)`.
    Thread(Box<Profile>),
    /// A plain cylinder, `r(u) = r` (for the closed-form validation).
    #[cfg_attr(not(test), allow(dead_code))]
    Cylinder { r: f64 },
}

impl Radial {
    fn r_slope(&self, u: f64) -> (f64, f64) {
        match self {
            Radial::Thread(p) => p.height_slope_local(u),
            Radial::Cylinder { r } => (*r, 0.0),
        }
    }
    fn bounds(&self) -> (f64, f64) {
        match self {
            Radial::Thread(p) => (p.r_min, p.r_maj),
            Radial::Cylinder { r } => (*r, *r),
        }
    }
    fn period(&self) -> f64 {
        match self {
            Radial::Thread(p) => p.p,
            Radial::Cylinder { .. } => 1.0,
        }
    }
    /// The largest `|r'|`.
    pub(crate) fn max_slope(&self) -> f64 {
        match self {
            Radial::Thread(p) => p.max_slope(),
            Radial::Cylinder { .. } => 0.0,
        }
    }
}

/// Upper (`theta` around 0, the maximum) or lower (`theta` around pi, the minimum)
/// outline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Side {
    Up,
    Low,
}

impl Side {
    fn sign(self) -> f64 {
        match self {
            Side::Up => 1.0,
            Side::Low => -1.0,
        }
    }
}

/// Samples per period of axial advance in `Helix::outline_y`.
pub(crate) const SAMPLES_PER_PERIOD: f64 = 512.0;
/// Golden-section iterations per candidate interval (one sampling step, 0.012 rad
/// for one start: 7e-12 rad at the end, i.e. about 1e-11 mm at a kink and far below
/// at a smooth maximum).
const GOLDEN_ITERATIONS: usize = 44;

/// The helical solid and the projection it is seen through.
#[derive(Debug, Clone)]
pub(crate) struct Helix {
    pub(crate) radial: Radial,
    pub(crate) phase: f64,
    /// Lead (mm).
    pub(crate) lead: f64,
    /// +1 right, -1 left.
    pub(crate) hand: f64,
    pub(crate) proj: Proj,
}

impl Helix {
    /// The helix of a thread profile.
    pub(crate) fn of_profile(p: &Profile, proj: Proj) -> Self {
        Self {
            radial: Radial::Thread(Box::new(p.clone())),
            phase: p.phase,
            lead: p.lead,
            hand: p.hand,
            proj,
        }
    }

    /// `r(x - phase - hand L theta / 2 pi)`: the solid's radius at axial position `x`,
    /// direction `theta`.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) fn radius_at(&self, x: f64, theta: f64) -> f64 {
        let u = x - self.phase - self.hand * self.lead * theta / std::f64::consts::TAU;
        self.radial.r_slope(u).0
    }

    /// `rho_b(theta)` in the ray plane of plate line `x`, by safeguarded Newton on
    /// `rho - r(c0 + k rho)`, started from `guess` (a nearby direction's value) if given.
    fn rho_boundary_near(&self, x: f64, theta: f64, st: f64, guess: Option<f64>) -> f64 {
        let k = self.proj.kappa(x) * st;
        let c0 = x - self.phase - self.hand * self.lead * theta / std::f64::consts::TAU;
        let (lo0, hi0) = self.radial.bounds();
        if k == 0.0 || lo0 == hi0 {
            return self.radial.r_slope(c0).0;
        }
        let (mut lo, mut hi) = (lo0, hi0);
        let mut rho = match guess {
            Some(g) if g > lo && g < hi => g,
            _ => self.radial.r_slope(c0 + k * 0.5 * (lo + hi)).0,
        };
        for _ in 0..100 {
            let (h, s) = self.radial.r_slope(c0 + k * rho);
            let f = rho - h;
            let d = 1.0 - k * s;
            // Close enough for one last Newton step (|d| >= 0.1 by the contraction
            // check: the root is within 1e-11 of rho, and within about 1e-15 after
            // the step on a smooth piece).
            if f.abs() <= 1e-12 {
                return if d > 0.0 { rho - f / d } else { rho };
            }
            if f < 0.0 {
                lo = rho;
            } else {
                hi = rho;
            }
            if hi - lo <= 1e-15 {
                break;
            }
            let newton = rho - f / d;
            rho = if d > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        rho
    }

    /// The plate coordinate `Y'` of the boundary point in direction `theta` of the ray
    /// plane of `x`.
    pub(crate) fn seen(&self, x: f64, theta: f64) -> f64 {
        self.seen_near(x, theta, None).0
    }

    /// [`Helix::seen`] and the boundary radius `rho_b`, Newton started from `guess`.
    fn seen_near(&self, x: f64, theta: f64, guess: Option<f64>) -> (f64, f64) {
        let (s, c) = theta.sin_cos();
        let rho = self.rho_boundary_near(x, theta, s, guess);
        (self.proj.project(rho * c, rho * s), rho)
    }

    /// The `theta` window that can hold the extremum of `side` at `x` (module doc).
    fn window(&self, x: f64, side: Side) -> (f64, f64) {
        use std::f64::consts::{FRAC_PI_2, PI};
        let (_, r_max) = self.radial.bounds();
        let tc = if side == Side::Up { 0.0 } else { PI };
        let yc = self.seen(x, tc);
        let (a, b, e) = self.proj.level_coefficients(r_max, yc);
        let m = a.hypot(b);
        let phi = b.atan2(a);
        let beta = self.proj.monotone_shift();
        let eps = 1e-9;
        let (mono_lo, mono_hi) = match side {
            Side::Up => (-beta - FRAC_PI_2 + eps, -beta + FRAC_PI_2 - eps),
            Side::Low => (-beta + FRAC_PI_2 + eps, -beta + 3.0 * FRAC_PI_2 - eps),
        };
        let ratio = e / m;
        let (lo, hi) = match side {
            Side::Up => {
                let half = ratio.clamp(-1.0, 1.0).acos();
                (phi - half - eps, phi + half + eps)
            }
            Side::Low => {
                if ratio >= 1.0 {
                    (mono_lo, mono_hi)
                } else {
                    let half = ratio.max(-1.0).acos();
                    (phi + half - eps, phi + 2.0 * PI - half + eps)
                }
            }
        };
        let (lo, hi) = (lo.max(mono_lo), hi.min(mono_hi));
        if lo <= tc && tc <= hi {
            (lo, hi)
        } else {
            (tc, tc)
        }
    }

    /// The exact outline `Y_up(x)` or `Y_low(x)` in the plate plane (mm), and the
    /// `theta` where it is attained.
    pub(crate) fn outline_y_theta(&self, x: f64, side: Side) -> (f64, f64) {
        let s = side.sign();
        let (lo, hi) = self.window(x, side);
        let last = std::cell::Cell::new(None);
        let g = |t: f64| {
            let (y, rho) = self.seen_near(x, t, last.get());
            last.set(Some(rho));
            s * y
        };
        if hi <= lo {
            return (s * g(lo), lo);
        }
        let step = std::f64::consts::TAU * self.radial.period()
            / (self.lead.max(1e-9) * SAMPLES_PER_PERIOD);
        let n = (((hi - lo) / step).ceil() as usize).clamp(2, 200_000);
        let dt = (hi - lo) / n as f64;
        let vals: Vec<f64> = (0..=n).map(|i| g(lo + dt * i as f64)).collect();
        let mut best = (f64::NEG_INFINITY, lo);
        for (i, v) in vals.iter().enumerate() {
            if *v > best.0 {
                best = (*v, lo + dt * i as f64);
            }
        }
        // Second differences: the curvature at the sampling scale, and kinks.
        let d2 = |i: usize| -> f64 {
            if i == 0 || i >= n {
                0.0
            } else {
                (vals[i + 1] - 2.0 * vals[i] + vals[i - 1]).abs()
            }
        };
        // Interval [i, i+1] may hide a maximum above its end values by about
        // |g''| dt^2 / 8 (a smooth piece) or a kink's rise; bound both, with a
        // factor 2, by half the largest second difference around it.
        let golden = 0.5 * (5f64.sqrt() - 1.0);
        // Candidate intervals with their upper bounds, the most promising first; an
        // interval whose bound is below the best value found so far is skipped.
        let mut cands: Vec<(f64, usize)> = (0..n)
            .filter_map(|i| {
                let hump = 0.5
                    * d2(i.saturating_sub(1))
                        .max(d2(i))
                        .max(d2(i + 1))
                        .max(d2((i + 2).min(n)))
                    + 1e-13;
                let bound = vals[i].max(vals[i + 1]) + hump;
                (bound >= best.0).then_some((bound, i))
            })
            .collect();
        cands.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (bound, i) in cands {
            if bound < best.0 {
                continue;
            }
            let (mut a, mut b) = (lo + dt * i as f64, lo + dt * (i + 1) as f64);
            let mut c = b - golden * (b - a);
            let mut d = a + golden * (b - a);
            let (mut fc, mut fd) = (g(c), g(d));
            for _ in 0..GOLDEN_ITERATIONS {
                if fc >= fd {
                    b = d;
                    d = c;
                    fd = fc;
                    c = b - golden * (b - a);
                    fc = g(c);
                } else {
                    a = c;
                    c = d;
                    fc = fd;
                    d = a + golden * (b - a);
                    fd = g(d);
                }
            }
            for (t, f) in [(c, fc), (d, fd)] {
                if f > best.0 {
                    best = (f, t);
                }
            }
        }
        (s * best.0, best.1)
    }

    /// The exact outline `Y_up(x)` or `Y_low(x)` (mm).
    pub(crate) fn outline_y(&self, x: f64, side: Side) -> f64 {
        self.outline_y_theta(x, side).0
    }
}

/// Segments per bounding-box block of a [`Polyline`].
const BLOCK: usize = 16;

/// An adaptive polyline `y = f(x)` over `[x0, x1]`, indexed by x buckets.
#[derive(Debug, Clone)]
pub(crate) struct Polyline {
    pub(crate) pts: Vec<V2>,
    x0: f64,
    inv_bw: f64,
    first: Vec<u32>,
    /// Bounding boxes `[x0, x1, y0, y1]` of the segments `BLOCK k .. BLOCK (k + 1)`.
    blocks: Vec<[f64; 4]>,
    /// Largest |slope| of a segment.
    pub(crate) lip: f64,
    pub(crate) ymin: f64,
    pub(crate) ymax: f64,
}

impl Polyline {
    /// Sample `f` on `[lo, hi]` from an initial step `h0`, splitting chords whose
    /// midpoint deviates from `f` by more than `tol` (perpendicular distance).
    pub(crate) fn build(f: &dyn Fn(f64) -> f64, lo: f64, hi: f64, h0: f64, tol: f64) -> Self {
        let n0 = (((hi - lo) / h0).ceil() as usize).max(1);
        let mut pts = Vec::with_capacity(n0 * 4);
        let xs: Vec<f64> = (0..=n0)
            .map(|i| {
                if i == n0 {
                    hi
                } else {
                    lo + (hi - lo) * i as f64 / n0 as f64
                }
            })
            .collect();
        let mut prev = V2::new(xs[0], f(xs[0]));
        pts.push(prev);
        for &x in &xs[1..] {
            let next = V2::new(x, f(x));
            refine(f, prev, next, tol, 0, &mut pts);
            pts.push(next);
            prev = next;
        }
        Self::from_points(pts)
    }

    /// [`Polyline::build`] for a function of period `period`: one period is sampled
    /// adaptively and repeated over `[lo, hi]` (the end points are evaluated).
    pub(crate) fn build_periodic(
        f: &dyn Fn(f64) -> f64,
        lo: f64,
        hi: f64,
        period: f64,
        h0: f64,
        tol: f64,
    ) -> Self {
        if hi - lo <= 2.0 * period {
            return Self::build(f, lo, hi, h0, tol);
        }
        let one = Self::build(f, lo, lo + period, h0, tol);
        let mut pts = Vec::with_capacity(one.pts.len() * ((hi - lo) / period).ceil() as usize);
        let mut k = 0.0;
        'outer: loop {
            for (i, q) in one.pts.iter().enumerate() {
                if k > 0.0 && i == 0 {
                    continue; // the previous period's last point
                }
                let x = q.x + k * period;
                if x >= hi {
                    break 'outer;
                }
                pts.push(V2::new(x, q.y));
            }
            k += 1.0;
        }
        pts.push(V2::new(hi, f(hi)));
        Self::from_points(pts)
    }

    fn from_points(pts: Vec<V2>) -> Self {
        let (lo, hi) = (pts[0].x, pts[pts.len() - 1].x);
        let nb = pts.len().max(1);
        let bw = ((hi - lo) / nb as f64).max(1e-12);
        let inv_bw = 1.0 / bw;
        let mut first = Vec::with_capacity(nb + 1);
        let mut i = 0usize;
        for b in 0..=nb {
            let xb = lo + b as f64 * bw;
            while i + 1 < pts.len() && pts[i + 1].x <= xb {
                i += 1;
            }
            first.push(i as u32);
        }
        let mut lip: f64 = 0.0;
        for w in pts.windows(2) {
            let dx = w[1].x - w[0].x;
            if dx > 0.0 {
                lip = lip.max(((w[1].y - w[0].y) / dx).abs());
            }
        }
        let ymin = pts.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
        let ymax = pts.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
        let nseg = pts.len().saturating_sub(1);
        let blocks = (0..nseg.div_ceil(BLOCK))
            .map(|k| {
                let v = &pts[k * BLOCK..=((k + 1) * BLOCK).min(nseg)];
                let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
                for q in v {
                    y0 = y0.min(q.y);
                    y1 = y1.max(q.y);
                }
                [v[0].x, v[v.len() - 1].x, y0, y1]
            })
            .collect();
        Self {
            pts,
            x0: lo,
            inv_bw,
            first,
            blocks,
            lip,
            ymin,
            ymax,
        }
    }

    pub(crate) fn x_range(&self) -> (f64, f64) {
        (self.pts[0].x, self.pts[self.pts.len() - 1].x)
    }

    /// Index `i` of the segment `[pts[i], pts[i+1]]` holding `x` (clamped to the ends).
    fn segment(&self, x: f64) -> usize {
        let last = self.pts.len().saturating_sub(2);
        let b = ((x - self.x0) * self.inv_bw).floor();
        let mut i = if b <= 0.0 {
            0
        } else {
            let b = (b as usize).min(self.first.len() - 1);
            self.first[b] as usize
        };
        i = i.min(last);
        while i < last && self.pts[i + 1].x < x {
            i += 1;
        }
        i
    }

    /// `f(x)` interpolated, `None` outside the range.
    pub(crate) fn eval(&self, x: f64) -> Option<f64> {
        let (a, b) = self.x_range();
        if !(a..=b).contains(&x) || self.pts.len() < 2 {
            return None;
        }
        let i = self.segment(x);
        let (p, q) = (self.pts[i], self.pts[i + 1]);
        let dx = q.x - p.x;
        Some(if dx > 0.0 {
            p.y + (q.y - p.y) * (x - p.x) / dx
        } else {
            p.y
        })
    }

    /// Improve `best` (distance, nearest point) with the polyline's points.
    pub(crate) fn nearest(&self, w: V2, best: &mut (f64, V2)) {
        if self.pts.len() < 2 {
            return;
        }
        let i0 = self.segment(w.x);
        let check = |i: usize, best: &mut (f64, V2)| {
            let (a, b) = (self.pts[i], self.pts[i + 1]);
            let dx = (a.x.min(b.x) - w.x).max(w.x - a.x.max(b.x)).max(0.0);
            let dy = (a.y.min(b.y) - w.y).max(w.y - a.y.max(b.y)).max(0.0);
            if dx * dx + dy * dy >= best.0 * best.0 {
                return;
            }
            let q = nearest_on_segment(w, a, b);
            let d = (w - q).norm();
            if d < best.0 {
                *best = (d, q);
            }
        };
        check(i0, best);
        // A block of segments whose bounding box is farther than the best so far is
        // skipped whole.
        let far = |k: usize, best: &(f64, V2)| {
            let b = self.blocks[k];
            let dx = (b[0] - w.x).max(w.x - b[1]).max(0.0);
            let dy = (b[2] - w.y).max(w.y - b[3]).max(0.0);
            dx * dx + dy * dy >= best.0 * best.0
        };
        let nseg = self.pts.len() - 1;
        let mut j = i0;
        while j > 0 {
            j -= 1;
            if self.pts[j + 1].x < w.x - best.0 {
                break;
            }
            if j % BLOCK == BLOCK - 1 && far(j / BLOCK, best) {
                j -= BLOCK - 1;
                continue;
            }
            check(j, best);
        }
        let mut j = i0 + 1;
        while j < nseg {
            if self.pts[j].x > w.x + best.0 {
                break;
            }
            if j.is_multiple_of(BLOCK) && far(j / BLOCK, best) {
                j += BLOCK;
                continue;
            }
            check(j, best);
            j += 1;
        }
    }
}

fn refine(f: &dyn Fn(f64) -> f64, a: V2, b: V2, tol: f64, depth: u32, out: &mut Vec<V2>) {
    let xm = 0.5 * (a.x + b.x);
    let m = V2::new(xm, f(xm));
    let chord = 0.5 * (a.y + b.y);
    let slope = (b.y - a.y) / (b.x - a.x);
    let dev = (m.y - chord).abs() / (1.0 + slope * slope).sqrt();
    if dev > tol && depth < 40 && b.x - a.x > 1e-9 {
        refine(f, a, m, tol, depth + 1, out);
        out.push(m);
        refine(f, m, b, tol, depth + 1, out);
    } else {
        out.push(m);
    }
}

/// The rendered outline: the two polylines, the faces, and the exact helix for
/// points outside the precomputed range.
#[derive(Debug, Clone)]
pub(crate) struct HelixOutline {
    pub(crate) helix: Helix,
    pub(crate) up: Polyline,
    pub(crate) low: Polyline,
    start: f64,
    end: f64,
    /// Precomputed X range (within the faces).
    lo: f64,
    hi: f64,
    empty: bool,
}

impl HelixOutline {
    /// Precompute the outline over plate `[lo, hi]` (cut by the faces) to `tol` mm.
    pub(crate) fn new(helix: Helix, lo: f64, hi: f64, start: f64, end: f64, tol: f64) -> Self {
        let (a, b) = (lo.max(start), hi.min(end));
        let empty = a >= b;
        let (a, b) = if empty { (lo, lo + 1e-6) } else { (a, b) };
        let h0 = helix.radial.period() / 64.0;
        // The two outlines on two threads (the precompute dominates a frame's setup).
        let (up, low) = std::thread::scope(|sc| {
            let hx = &helix;
            // Telecentric: the outline has the period P exactly (kappa and the
            // projection do not depend on X).
            let period = match hx.proj {
                Proj::Tele { .. } => Some(hx.radial.period()),
                Proj::Pin { .. } => None,
            };
            let build = move |side: Side| {
                let f = |x: f64| hx.outline_y(x, side);
                match period {
                    Some(p) => Polyline::build_periodic(&f, a, b, p, h0, tol),
                    None => Polyline::build(&f, a, b, h0, tol),
                }
            };
            let low = sc.spawn(move || build(Side::Low));
            let up = build(Side::Up);
            let low = low.join().unwrap_or_else(|_| build(Side::Low));
            (up, low)
        });
        Self {
            helix,
            up,
            low,
            start,
            end,
            lo: a,
            hi: b,
            empty,
        }
    }

    fn y_up(&self, x: f64) -> f64 {
        self.up
            .eval(x)
            .unwrap_or_else(|| self.helix.outline_y(x, Side::Up))
    }
    fn y_low(&self, x: f64) -> f64 {
        self.low
            .eval(x)
            .unwrap_or_else(|| self.helix.outline_y(x, Side::Low))
    }

    /// Is `w` inside the silhouette, and a lower bound of its distance to the outline
    /// (mm): as [`Profile::classify`], with the Lipschitz constants of the polylines.
    pub(crate) fn classify(&self, w: V2) -> (bool, f64) {
        let slab = (self.start - w.x).max(w.x - self.end).max(0.0);
        if self.empty {
            return (false, slab.max(0.0));
        }
        if slab > 0.0 {
            return (false, slab);
        }
        let yu = self.y_up(w.x);
        let yl = self.y_low(w.x);
        let inside = w.y <= yu && w.y >= yl;
        let band = |y: f64, lo: f64, hi: f64| (lo - y).max(y - hi).max(0.0);
        let gu = (w.y - yu).abs() / (1.0 + self.up.lip * self.up.lip).sqrt();
        let gl = (w.y - yl).abs() / (1.0 + self.low.lip * self.low.lip).sqrt();
        let du = gu.max(band(w.y, self.up.ymin, self.up.ymax));
        let dl = gl.max(band(w.y, self.low.ymin, self.low.ymax));
        let dface = (w.x - self.start).abs().min((w.x - self.end).abs());
        // Beyond the precomputed range the polylines' constants need not hold.
        let lb = if w.x < self.lo || w.x > self.hi {
            0.0
        } else {
            du.min(dl).min(dface)
        };
        (inside, lb)
    }

    /// Distance from `w` to the outline (mm) and the nearest outline point.
    pub(crate) fn nearest(&self, w: V2) -> (f64, V2) {
        let mut best = (f64::INFINITY, w);
        if self.empty {
            return best;
        }
        let band = |y: f64, p: &Polyline| (p.ymin - y).max(y - p.ymax).max(0.0);
        let order = if w.y >= 0.0 {
            [&self.up, &self.low]
        } else {
            [&self.low, &self.up]
        };
        for p in order {
            if band(w.y, p) >= best.0 {
                continue;
            }
            p.nearest(w, &mut best);
        }
        for x in [self.start, self.end] {
            if x.is_finite() && x >= self.lo - 1e-9 && x <= self.hi + 1e-9 {
                let a = V2::new(x, self.y_low(x));
                let b = V2::new(x, self.y_up(x));
                let q = nearest_on_segment(w, a, b);
                let d = (w - q).norm();
                if d < best.0 {
                    best = (d, q);
                }
            }
        }
        best
    }

    /// Does only one polyline come within `r` (mm) of `w`, no face, and do all its
    /// segments that do lie within `tol` (mm) of the line through `q` with normal `n`
    /// (the nearest point and normal)? Then the outline within the disc is that
    /// straight line to within `tol` (the fast path of [`super::BlurModel::Psf`]).
    pub(crate) fn straight_alone(&self, w: V2, r: f64, q: V2, n: V2, tol: f64) -> bool {
        if self.empty || w.x - r < self.lo || w.x + r > self.hi {
            return false;
        }
        if (w.x - self.start).abs() < r || (w.x - self.end).abs() < r {
            return false;
        }
        let mut touched = 0usize;
        for p in [&self.up, &self.low] {
            if (p.ymin - w.y).max(w.y - p.ymax) >= r || p.pts.len() < 2 {
                continue;
            }
            let (i0, i1) = (p.segment(w.x - r), p.segment(w.x + r));
            let mut hit = false;
            for i in i0..=i1 {
                let (Some(&a), Some(&b)) = (p.pts.get(i), p.pts.get(i + 1)) else {
                    continue;
                };
                if (w - nearest_on_segment(w, a, b)).norm() >= r {
                    continue;
                }
                hit = true;
                if (a - q).dot(n).abs() > tol || (b - q).dot(n).abs() > tol {
                    return false;
                }
            }
            if hit {
                touched += 1;
            }
        }
        touched == 1
    }

    /// Is `w` inside?
    pub(crate) fn contains(&self, w: V2) -> bool {
        self.classify(w).0
    }

    /// Outward normal fallback when `w` is on the outline.
    pub(crate) fn fallback_normal(&self, w: V2) -> V2 {
        let e = 1e-6;
        let gx = (self.contains(w + V2::new(e, 0.0)) as i32
            - self.contains(w - V2::new(e, 0.0)) as i32) as f64;
        let gy = (self.contains(w + V2::new(0.0, e)) as i32
            - self.contains(w - V2::new(0.0, e)) as i32) as f64;
        let g = V2::new(-gx, -gy);
        if g.norm() > 0.0 {
            g.unit()
        } else {
            V2::new(0.0, 1.0)
        }
    }
}
