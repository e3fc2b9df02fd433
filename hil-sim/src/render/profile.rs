//! The thread: its parameters ([`ThreadParams`]) and the exact profile geometry
//! derived from them (outline primitives, heights, distances, pitch diameter).
//!
//! # World frame (mm)
//!
//! The thread axis is the world x axis; world y is radial, "up" is +y. The *upper*
//! profile is the outline `y = r(x - phase)`, the *lower* profile is
//! `y = -r(x - phase + P/2)`: the two silhouette edges of a single-start helix are
//! offset by half a pitch (seed Fig. 9b, Fig. 23).
//!
//! One period of `r(u)`, with the crest of tooth 0 centred on `u = 0`:
//!
//! ```text
//!   r
//!   R_maj  A____B                         A'____
//!         /      \  right flank     left /
//!        /        \ (half angle aR)     / flank (aL)
//!   R_min          C~~~~~~~~~~~~~~~~~~D
//!                   root: fillet(rho) + flat + fillet(rho)
//!       -c/2    c/2                   P-c/2      u
//! ```
//!
//! Half angles are measured from the radial direction (the normal to the axis), as
//! in thread standards; the included angle is `aL + aR`. "Left" is the flank facing
//! -x, on both profiles (it is the same helicoidal surface). The minor diameter is
//! the bottom of the root (the root flat, to which the fillets are tangent); the
//! crest corners are sharp. The sucker rod of seed 000, Sec. 2.1 / Table 1
//! (1-1/16in 10UNR-2A) is the default, see [`ThreadParams::default`].

use serde::{Deserialize, Serialize};

use super::SceneError;
use super::geometry::{Prim, V2, line_intersection};

/// Millimetres per inch.
pub const MM_PER_INCH: f64 = 25.4;

/// Geometry of the (external) thread in the world plane. All lengths in mm, angles in
/// degrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ThreadParams {
    /// Pitch P (mm). Default 2.54 (10 TPI).
    pub pitch_mm: f64,
    /// Major diameter D (crest to crest, mm). Default 26.90 (inside the 26.624-26.952
    /// range of seed Table 1 as corrected in DESIGN.md).
    pub major_mm: f64,
    /// Minor diameter d (root to root, mm). Thread height is `(D - d) / 2`.
    /// Default `D - 2 * 17H/24` with `H = 0.866025 P` (the UNR external profile:
    /// crest truncated by H/8, root by H/6) = 23.784 mm (seed Table 1: <= 23.835).
    pub minor_mm: f64,
    /// Half angle of the left (-x facing) flank, from the radial direction (deg).
    pub half_angle_left_deg: f64,
    /// Half angle of the right (+x facing) flank, from the radial direction (deg).
    pub half_angle_right_deg: f64,
    /// Width of the flat crest along the axis (mm). Default P/8 (basic UN).
    pub crest_flat_mm: f64,
    /// Radius of the two root fillets (mm), tangent to the flank and to the root flat;
    /// 0 gives a sharp-cornered flat root. Default 0.125 P, between the UNR
    /// minimum 0.108 P and the full-radius 0.14434 P (where the flat vanishes).
    pub root_radius_mm: f64,
    /// World x of the centre of the crest of upper tooth 0 (mm): the axial phase.
    pub phase_mm: f64,
    /// World x where the thread starts (a plane end face); `None`: runs off the image.
    pub start_mm: Option<f64>,
    /// World x where the thread ends (a plane end face); `None`: runs off the image.
    pub end_mm: Option<f64>,
    /// Hand of the helix (see [`super::helix`]). Default right. The axial section of
    /// the upper profile does not depend on it; the outline seen does.
    pub hand: Hand,
    /// Number of starts N >= 1 (the lead is `N P`). Default 1. With N even the lower
    /// axial section (theta = pi) is in phase with the upper one (no half-pitch shift).
    pub starts: u32,
}

/// Which silhouette edge a tooth belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProfileSide {
    /// World y > 0 (the top of the image for axis angle 0).
    Upper,
    /// World y < 0.
    Lower,
}

/// Hand of a helical thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hand {
    /// Right-handed (the usual thread): `hand = +1` in the helix formula.
    #[default]
    Right,
    /// Left-handed: `hand = -1`.
    Left,
}

impl Hand {
    /// `+1` for right, `-1` for left.
    pub fn sign(self) -> f64 {
        match self {
            Hand::Right => 1.0,
            Hand::Left => -1.0,
        }
    }
    /// `"right"` or `"left"`.
    pub fn name(self) -> &'static str {
        match self {
            Hand::Right => "right",
            Hand::Left => "left",
        }
    }
}

/// Largest accepted number of starts.
pub const MAX_STARTS: u32 = 64;

/// Fundamental triangle height of a 60 degree thread, `H = sqrt(3)/2 P`, per mm of pitch.
pub const UN_H_PER_P: f64 = 0.866_025_403_784_438_6;

impl Default for ThreadParams {
    fn default() -> Self {
        let p = MM_PER_INCH / 10.0;
        let major = 26.90;
        Self {
            pitch_mm: p,
            major_mm: major,
            minor_mm: major - 2.0 * 17.0 / 24.0 * UN_H_PER_P * p,
            half_angle_left_deg: 30.0,
            half_angle_right_deg: 30.0,
            crest_flat_mm: p / 8.0,
            root_radius_mm: 0.125 * p,
            phase_mm: 0.0,
            start_mm: None,
            end_mm: None,
            hand: Hand::Right,
            starts: 1,
        }
    }
}

impl ThreadParams {
    /// Thread height `(D - d) / 2` (mm).
    pub fn thread_height_mm(&self) -> f64 {
        0.5 * (self.major_mm - self.minor_mm)
    }
    /// Included angle `aL + aR` (deg).
    pub fn included_angle_deg(&self) -> f64 {
        self.half_angle_left_deg + self.half_angle_right_deg
    }
    /// Width of the root flat before the fillets are cut (mm):
    /// `P - c - h (tan aL + tan aR)`.
    pub fn root_flat_mm(&self) -> f64 {
        self.pitch_mm - self.crest_flat_mm - self.thread_height_mm() * self.tan_sum()
    }
    fn tan_sum(&self) -> f64 {
        self.half_angle_left_deg.to_radians().tan() + self.half_angle_right_deg.to_radians().tan()
    }
    /// The largest root radius that fits (mm): the two fillets then meet at the bottom
    /// of the root and the root is one arc (for symmetric 60 degree flanks with the
    /// UNR truncation this is 0.14434 P).
    pub fn max_root_radius_mm(&self) -> f64 {
        // Tangent length of a fillet of radius rho at a corner with deflection theta
        // is rho tan(theta/2); the flank makes (90 - a) with the root flat.
        let k = |a: f64| (0.5 * (90.0 - a).to_radians()).tan();
        let f = k(self.half_angle_left_deg) + k(self.half_angle_right_deg);
        let flank_l = |a: f64| self.thread_height_mm() / a.to_radians().cos();
        let by_flat = self.root_flat_mm().max(0.0) / f;
        let by_flank = (flank_l(self.half_angle_left_deg) / k(self.half_angle_left_deg))
            .min(flank_l(self.half_angle_right_deg) / k(self.half_angle_right_deg));
        by_flat.min(by_flank)
    }

    /// Check the parameters describe a thread profile (called by the renderer).
    pub fn validate(&self) -> Result<(), SceneError> {
        let bad = |what: &str| Err(SceneError::Thread(what.to_string()));
        let finite = [
            self.pitch_mm,
            self.major_mm,
            self.minor_mm,
            self.half_angle_left_deg,
            self.half_angle_right_deg,
            self.crest_flat_mm,
            self.root_radius_mm,
            self.phase_mm,
        ];
        if finite.iter().any(|v| !v.is_finite())
            || self.start_mm.is_some_and(|v| !v.is_finite())
            || self.end_mm.is_some_and(|v| !v.is_finite())
        {
            return bad("all thread parameters must be finite numbers");
        }
        if self.pitch_mm <= 0.0 {
            return bad("pitch must be > 0");
        }
        if self.starts == 0 || self.starts > MAX_STARTS {
            return Err(SceneError::Thread(format!(
                "starts must be within 1..={MAX_STARTS}"
            )));
        }
        if self.minor_mm <= 0.0 || self.minor_mm >= self.major_mm {
            return bad("need 0 < minor diameter < major diameter");
        }
        for a in [self.half_angle_left_deg, self.half_angle_right_deg] {
            if !(0.0..=80.0).contains(&a) {
                return bad("half angles must be within 0..80 degrees");
            }
        }
        if self.crest_flat_mm < 0.0 || self.crest_flat_mm >= 0.5 * self.pitch_mm {
            return bad("crest flat must be within 0 .. P/2");
        }
        if self.root_flat_mm() < -1e-12 {
            return bad(
                "flanks do not fit in one pitch: P - crest flat - height*(tan aL + tan aR) < 0 \
                 (reduce the thread height, the angle or the crest flat)",
            );
        }
        if self.root_radius_mm < 0.0
            || self.root_radius_mm > self.max_root_radius_mm() * (1.0 + 1e-9)
        {
            return Err(SceneError::Thread(format!(
                "root radius must be within 0 .. {:.6} mm for this profile",
                self.max_root_radius_mm()
            )));
        }
        if let (Some(s), Some(e)) = (self.start_mm, self.end_mm)
            && s >= e
        {
            return bad("thread start must be < end");
        }
        // The groove at the minor diameter must be narrower than P/2, else there is no
        // pitch diameter on the flanks.
        if self.pitch_mm - self.ridge_width_straight(self.minor_mm * 0.5) >= 0.5 * self.pitch_mm {
            return bad("root wider than half a pitch: the profile has no pitch diameter");
        }
        Ok(())
    }

    /// The lead `N P` (mm): axial advance of one start per turn.
    pub fn lead_mm(&self) -> f64 {
        self.starts as f64 * self.pitch_mm
    }

    /// Ridge width at radius `r` if the flanks were straight down to the minor
    /// diameter: `c + (R - r)(tan aL + tan aR)`.
    fn ridge_width_straight(&self, r: f64) -> f64 {
        self.crest_flat_mm + (0.5 * self.major_mm - r) * self.tan_sum()
    }
}

/// The profile geometry derived from validated [`ThreadParams`].
#[derive(Debug, Clone)]
pub(crate) struct Profile {
    pub(crate) p: f64,
    pub(crate) phase: f64,
    pub(crate) r_maj: f64,
    pub(crate) r_min: f64,
    pub(crate) c: f64,
    pub(crate) tl: f64,
    pub(crate) tr: f64,
    pub(crate) start: f64,
    pub(crate) end: f64,
    /// Axial shift of the lower profile: it is `y = -r(x - phase + lower_shift)`;
    /// `P/2` for an odd number of starts, 0 for an even number.
    pub(crate) lower_shift: f64,
    /// The lead `N P` (mm).
    pub(crate) lead: f64,
    /// `+1` right hand, `-1` left hand.
    pub(crate) hand: f64,
    /// Fillet at the foot of the right flank: tangent point on the flank, centre,
    /// tangent point on the flat.
    fc: (V2, V2, V2),
    /// Fillet at the foot of the next tooth's left flank: tangent point on the flat,
    /// centre, tangent point on the flank.
    fd: (V2, V2, V2),
    rho: f64,
    /// One period of the upper outline in local coordinates, u in [-c/2, P - c/2].
    prims: Vec<Prim>,
    /// Lipschitz factor sqrt(1 + max|r'|^2) of r(u); infinite for vertical flanks.
    lip: f64,
}

/// A fillet of radius `rho` at corner `v` between incoming unit direction `u1` and
/// outgoing `u2`, turning counter-clockwise. Returns (tangent in, centre, tangent out).
fn fillet(v: V2, u1: V2, u2: V2, rho: f64) -> (V2, V2, V2) {
    let cos_t = u1.dot(u2).clamp(-1.0, 1.0);
    let theta = cos_t.acos();
    let t = rho * (0.5 * theta).tan();
    let t1 = v - u1 * t;
    let t2 = v + u2 * t;
    (t1, t2 + u2.perp() * rho, t2)
}

fn arc_prim(t_in: V2, c: V2, t_out: V2, rho: f64) -> Option<Prim> {
    if rho <= 0.0 {
        return None;
    }
    let a0 = (t_in.y - c.y).atan2(t_in.x - c.x);
    let a1 = (t_out.y - c.y).atan2(t_out.x - c.x);
    (a1 > a0).then_some(Prim::Arc { c, r: rho, a0, a1 })
}

fn seg_prim(a: V2, b: V2) -> Option<Prim> {
    ((b - a).norm() > 1e-12).then_some(Prim::Seg { a, b })
}

/// World geometry of one tooth (one ridge) of one profile, with the groove on its +x
/// side.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ToothGeom {
    pub(crate) apex: V2,
    /// Straight part of the left flank: root end, crest end.
    pub(crate) left: (V2, V2),
    /// Straight part of the right flank: crest end, root end.
    pub(crate) right: (V2, V2),
    pub(crate) crest_point: V2,
    pub(crate) root_vertex: V2,
    pub(crate) root_point: V2,
}

impl Profile {
    pub(crate) fn new(t: &ThreadParams) -> Result<Self, SceneError> {
        t.validate()?;
        let p = t.pitch_mm;
        let r_maj = 0.5 * t.major_mm;
        let r_min = 0.5 * t.minor_mm;
        let h = r_maj - r_min;
        let c = t.crest_flat_mm;
        let tl = t.half_angle_left_deg.to_radians().tan();
        let tr = t.half_angle_right_deg.to_radians().tan();
        let rho = t.root_radius_mm;
        let a = V2::new(-0.5 * c, r_maj);
        let b = V2::new(0.5 * c, r_maj);
        let cc = V2::new(0.5 * c + h * tr, r_min);
        let dd = V2::new(p - 0.5 * c - h * tl, r_min);
        let a2 = V2::new(p - 0.5 * c, r_maj);
        let flat = V2::new(1.0, 0.0);
        let fc = fillet(cc, (cc - b).unit(), flat, rho);
        let fd = fillet(dd, flat, (a2 - dd).unit(), rho);
        let prims: Vec<Prim> = [
            seg_prim(a, b),
            seg_prim(b, fc.0),
            arc_prim(fc.0, fc.1, fc.2, rho),
            seg_prim(fc.2, fd.0),
            arc_prim(fd.0, fd.1, fd.2, rho),
            seg_prim(fd.2, a2),
        ]
        .into_iter()
        .flatten()
        .collect();
        let tmin = tl.min(tr);
        let lip = if tmin > 1e-3 {
            (1.0 + 1.0 / (tmin * tmin)).sqrt()
        } else {
            f64::INFINITY
        };
        Ok(Self {
            p,
            phase: t.phase_mm,
            r_maj,
            r_min,
            c,
            tl,
            tr,
            start: t.start_mm.unwrap_or(f64::NEG_INFINITY),
            end: t.end_mm.unwrap_or(f64::INFINITY),
            lower_shift: if t.starts % 2 == 1 { 0.5 * p } else { 0.0 },
            lead: t.lead_mm(),
            hand: t.hand.sign(),
            fc,
            fd,
            rho,
            prims,
            lip,
        })
    }

    /// Height r(u) of the profile at local axial coordinate `u` (crest of tooth 0 at 0).
    pub(crate) fn height_local(&self, u: f64) -> f64 {
        let k = ((u + 0.5 * self.c) / self.p).floor();
        let v = u - k * self.p;
        let (c2, rm, rr) = (0.5 * self.c, self.r_min, self.r_maj);
        let arc =
            |cen: V2, x: f64| cen.y - (self.rho * self.rho - (x - cen.x).powi(2)).max(0.0).sqrt();
        if v <= c2 {
            rr
        } else if v < self.fc.0.x {
            rr - (v - c2) / self.tr
        } else if v < self.fc.2.x {
            arc(self.fc.1, v)
        } else if v <= self.fd.0.x {
            rm
        } else if v < self.fd.2.x {
            arc(self.fd.1, v)
        } else {
            rr - (self.p - c2 - v) / self.tl
        }
    }

    /// `r(u)` and its slope `r'(u)` (one-sided at the corners: the slope of the
    /// piece [`Profile::height_local`] evaluates).
    pub(crate) fn height_slope_local(&self, u: f64) -> (f64, f64) {
        let k = ((u + 0.5 * self.c) / self.p).floor();
        let v = u - k * self.p;
        let (c2, rm, rr) = (0.5 * self.c, self.r_min, self.r_maj);
        let arc = |cen: V2, x: f64| {
            let dx = x - cen.x;
            let s = (self.rho * self.rho - dx * dx).max(0.0).sqrt();
            (cen.y - s, if s > 0.0 { dx / s } else { 0.0 })
        };
        if v <= c2 {
            (rr, 0.0)
        } else if v < self.fc.0.x {
            (rr - (v - c2) / self.tr, -1.0 / self.tr)
        } else if v < self.fc.2.x {
            arc(self.fc.1, v)
        } else if v <= self.fd.0.x {
            (rm, 0.0)
        } else if v < self.fd.2.x {
            arc(self.fd.1, v)
        } else {
            (rr - (self.p - c2 - v) / self.tl, 1.0 / self.tl)
        }
    }

    /// The largest `|r'(u)|` (cot of the smaller half angle; infinite for a vertical
    /// flank).
    pub(crate) fn max_slope(&self) -> f64 {
        let t = self.tl.min(self.tr);
        if t > 0.0 { 1.0 / t } else { f64::INFINITY }
    }

    /// Axial position (local) where the straight right flank meets its root fillet.
    #[cfg(test)]
    pub(crate) fn fc_tangent_x(&self) -> f64 {
        self.fc.0.x
    }

    /// Upper profile height at world x.
    pub(crate) fn upper(&self, x: f64) -> f64 {
        self.height_local(x - self.phase)
    }
    /// Lower profile depth at world x (the lower outline is `y = -lower(x)`).
    pub(crate) fn lower(&self, x: f64) -> f64 {
        self.height_local(x - self.phase + self.lower_shift)
    }

    /// Is `w` inside the silhouette (the rod)?
    pub(crate) fn contains(&self, w: V2) -> bool {
        w.x >= self.start && w.x <= self.end && w.y <= self.upper(w.x) && w.y >= -self.lower(w.x)
    }

    /// Is `w` inside the rod, and a lower bound of its distance to the outline (mm).
    ///
    /// The bound uses the Lipschitz constant L of r(u) (|r'| <= cot of the smaller
    /// half angle): for any outline point q, `|y - r(x)| <= sqrt(1 + L^2) |w - q|`;
    /// it is combined with the radial band `[R_min, R_maj]` of each profile and the
    /// distance to the end faces.
    pub(crate) fn classify(&self, w: V2) -> (bool, f64) {
        let ru = self.upper(w.x);
        let rl = self.lower(w.x);
        let in_x = w.x >= self.start && w.x <= self.end;
        let inside = in_x && w.y <= ru && w.y >= -rl;
        let band = |y: f64, lo: f64, hi: f64| (lo - y).max(y - hi).max(0.0);
        let (gu, gl) = if self.lip.is_finite() {
            ((w.y - ru).abs() / self.lip, (w.y + rl).abs() / self.lip)
        } else {
            (0.0, 0.0)
        };
        let du = gu.max(band(w.y, self.r_min, self.r_maj));
        let dl = gl.max(band(w.y, -self.r_maj, -self.r_min));
        let dface = (w.x - self.start).abs().min((w.x - self.end).abs());
        let slab = (self.start - w.x).max(w.x - self.end).max(0.0);
        (inside, du.min(dl).min(dface).max(slab))
    }

    /// Unsigned distance from `w` to the outline and the nearest outline point. Exact
    /// for every `w` whose nearest outline point is less than a pitch away (always the
    /// case where the renderer uses it).
    pub(crate) fn nearest(&self, w: V2) -> (f64, V2) {
        let mut best = (f64::INFINITY, w);
        let clip = self.start.is_finite() || self.end.is_finite();
        let band = |y: f64| (self.r_min - y).max(y - self.r_maj).max(0.0);
        // Nearer profile first (by the radial band), so the other is usually pruned.
        let order = if w.y >= 0.0 {
            [(1.0, 0.0), (-1.0, self.lower_shift)]
        } else {
            [(-1.0, self.lower_shift), (1.0, 0.0)]
        };
        for (sign, shift) in order {
            // Local frame of this profile: (x + shift, sign * y) lies on y = r(x - phase).
            let q = V2::new(w.x + shift, sign * w.y);
            if band(q.y) >= best.0 {
                continue;
            }
            let k = ((q.x - self.phase + 0.5 * self.c) / self.p).floor();
            // Period k spans [x0, x0 + P) in this frame; a neighbour can only hold a
            // nearer point if q is nearer than `best` to the shared boundary.
            let x0 = self.phase + k * self.p - 0.5 * self.c;
            for kk in [k, k - 1.0, k + 1.0] {
                if (kk < k && q.x - x0 >= best.0) || (kk > k && x0 + self.p - q.x >= best.0) {
                    continue;
                }
                let d = V2::new(self.phase + kk * self.p, 0.0);
                for prim in &self.prims {
                    let pr = prim.shifted(d);
                    if pr.bbox_distance(q) >= best.0 {
                        continue;
                    }
                    let pr = if clip {
                        match pr.clip_x(self.start + shift, self.end + shift) {
                            Some(p) => p,
                            None => continue,
                        }
                    } else {
                        pr
                    };
                    let n = pr.nearest(q);
                    let dist = (q - n).norm();
                    if dist < best.0 {
                        best = (dist, V2::new(n.x - shift, sign * n.y));
                    }
                }
            }
        }
        for x in [self.start, self.end] {
            if x.is_finite() {
                let a = V2::new(x, -self.lower(x));
                let b = V2::new(x, self.upper(x));
                let n = super::geometry::nearest_on_segment(w, a, b);
                let dist = (w - n).norm();
                if dist < best.0 {
                    best = (dist, n);
                }
            }
        }
        best
    }

    /// Does exactly one piece of the outline come within `r` (mm, below half a pitch)
    /// of `w`, and is it a straight segment? Then (the neighbouring pieces share its
    /// end points) the outline within the disc of radius `r` is one straight chord, and
    /// the Gaussian blur of a disc-supported PSF is exactly `Phi(d / sigma)` (the fast
    /// path of [`super::BlurModel::Psf`]).
    pub(crate) fn straight_alone(&self, w: V2, r: f64) -> bool {
        let clip = self.start.is_finite() || self.end.is_finite();
        let band = |y: f64| (self.r_min - y).max(y - self.r_maj).max(0.0);
        let mut count = 0usize;
        let mut straight = false;
        for (sign, shift) in [(1.0, 0.0), (-1.0, self.lower_shift)] {
            let q = V2::new(w.x + shift, sign * w.y);
            if band(q.y) >= r {
                continue;
            }
            let k = ((q.x - self.phase + 0.5 * self.c) / self.p).floor();
            for kk in [k - 1.0, k, k + 1.0] {
                let d = V2::new(self.phase + kk * self.p, 0.0);
                for prim in &self.prims {
                    let pr = prim.shifted(d);
                    if pr.bbox_distance(q) >= r {
                        continue;
                    }
                    let pr = if clip {
                        match pr.clip_x(self.start + shift, self.end + shift) {
                            Some(p) => p,
                            None => continue,
                        }
                    } else {
                        pr
                    };
                    if (q - pr.nearest(q)).norm() < r {
                        count += 1;
                        straight = matches!(pr, Prim::Seg { .. });
                        if count > 1 {
                            return false;
                        }
                    }
                }
            }
        }
        for x in [self.start, self.end] {
            if x.is_finite() {
                let a = V2::new(x, -self.lower(x));
                let b = V2::new(x, self.upper(x));
                if (w - super::geometry::nearest_on_segment(w, a, b)).norm() < r {
                    return false;
                }
            }
        }
        count == 1 && straight
    }

    /// The unit outward normal of the outline at its point `q` nearest to `w`, when
    /// `w` is on the outline (used only as a fallback direction).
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

    /// Area under one period of r(u) (mm^2), exact (for the renderer's area test).
    #[cfg(test)]
    pub(crate) fn period_area(&self) -> f64 {
        let mut area = 0.0;
        for prim in &self.prims {
            match *prim {
                Prim::Seg { a, b } => area += 0.5 * (a.y + b.y) * (b.x - a.x),
                Prim::Arc { c, r, a0, a1 } => {
                    // Lower arc y = c.y - sqrt(r^2 - s^2), s = x - c.x.
                    let f = |s: f64| {
                        let s = s.clamp(-r, r);
                        0.5 * (s * (r * r - s * s).max(0.0).sqrt() + r * r * (s / r).asin())
                    };
                    let (s0, s1) = (r * a0.cos(), r * a1.cos());
                    area += c.y * (s1 - s0) - (f(s1) - f(s0));
                }
            }
        }
        area
    }

    /// Ridge width at radius `r` (mm): the axial length of `{u : r(u) >= r}` per period.
    pub(crate) fn ridge_width(&self, r: f64) -> f64 {
        if r >= self.r_maj {
            return self.c;
        }
        if r <= self.r_min {
            return self.p;
        }
        let t = self.r_maj - r;
        // Right side (descending), from the crest centre.
        let xr = if r >= self.fc.0.y {
            0.5 * self.c + t * self.tr
        } else {
            let cen = self.fc.1;
            cen.x - (self.rho * self.rho - (cen.y - r).powi(2)).max(0.0).sqrt()
        };
        // Left side (ascending, of this tooth), i.e. the next tooth's left flank shifted
        // back a period.
        let xl = if r >= self.fd.2.y {
            -0.5 * self.c - t * self.tl
        } else {
            let cen = self.fd.1;
            cen.x + (self.rho * self.rho - (cen.y - r).powi(2)).max(0.0).sqrt() - self.p
        };
        xr - xl
    }

    /// Standard pitch diameter (mm): where ridge and groove are each P/2 wide.
    /// Closed form `D - 2 (P/2 - c) / (tan aL + tan aR)` when that radius lies on the
    /// straight flanks (always, for real threads); bisection on the exact ridge width
    /// otherwise.
    pub(crate) fn pitch_diameter(&self) -> f64 {
        let r = self.r_maj - (0.5 * self.p - self.c) / (self.tl + self.tr);
        if r >= self.fc.0.y.max(self.fd.2.y) && r <= self.r_maj {
            return 2.0 * r;
        }
        let (mut lo, mut hi) = (self.r_min, self.r_maj);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.ridge_width(mid) > 0.5 * self.p {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo + hi
    }

    /// Radius at which the straight part of the flanks ends at the root (mm).
    pub(crate) fn flank_root_radius(&self) -> (f64, f64) {
        (self.fd.2.y, self.fc.0.y)
    }

    /// Geometry of upper (`lower == false`) or lower tooth `k`.
    pub(crate) fn tooth(&self, k: i64, lower: bool) -> ToothGeom {
        let u0 = self.phase + k as f64 * self.p;
        let (rr, c2) = (self.r_maj, 0.5 * self.c);
        // Local (upper-profile) coordinates, crest centre at u0.
        let a = V2::new(u0 - c2, rr);
        let b = V2::new(u0 + c2, rr);
        let left_root = self.fd.2 + V2::new(u0 - self.p, 0.0);
        let right_root = self.fc.0 + V2::new(u0, 0.0);
        let apex =
            line_intersection(a, a - left_root, b, b - right_root).unwrap_or(V2::new(u0, rr));
        let next_left_root = self.fd.2 + V2::new(u0, 0.0);
        let next_a = V2::new(u0 + self.p - c2, rr);
        let root_vertex = line_intersection(b, right_root - b, next_a, next_left_root - next_a)
            .unwrap_or(V2::new(u0 + 0.5 * self.p, self.r_min));
        let root_point = V2::new(root_vertex.x, self.height_local(root_vertex.x - self.phase));
        let crest_point = V2::new(apex.x, rr);
        let map = |v: V2| {
            if lower {
                V2::new(v.x - self.lower_shift, -v.y)
            } else {
                v
            }
        };
        ToothGeom {
            apex: map(apex),
            left: (map(left_root), map(a)),
            right: (map(b), map(right_root)),
            crest_point: map(crest_point),
            root_vertex: map(root_vertex),
            root_point: map(root_point),
        }
    }
}

#[cfg(test)]
mod tests;
