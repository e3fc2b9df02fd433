//! The outline of a helical thread as the camera sees it, and the correction that
//! recovers the axial section from it (issue 17; DESIGN "The physics the images come
//! from"; seed 000 cites the effect as its ref. \[21\] and sidesteps it).
//!
//! ```text
//! device features in the plate plane (mm) ─► thread frame (axis from the crest lines)
//!   per tooth: a local axial model (its flank lines, the crest and root radii, the pitch)
//!   ─► forward outline of that model's helicoid under the calibrated projection
//!   ─► correction = model's outline features - model's axial features
//!   ─► measured features - correction ─► parameters again ─► (3 passes)
//! ```
//!
//! # Why the outline is not the axial section
//!
//! A thread is a helicoid: in the thread frame (x along the axis, y and z radial, z
//! towards the camera, right-handed) a point at cylindrical `(x, rho, theta)` is inside
//! iff `rho <= R(x - lambda theta)`, where `R` is the axial section at `theta = 0` and
//! `lambda = hand * L / (2 pi)`, `L = starts * P` the lead. A line of sight that grazes
//! a flank touches it a few degrees round the circumference from the axial plane, where
//! the profile is shifted axially by `lambda theta`, so the silhouette is the envelope
//! of the rotated profiles, not the section.
//!
//! # The forward outline, exactly
//!
//! Every ray through a plate point `(X, Y)` lies in the plane through the plate line
//! `{x = X}` that contains the camera centre `C` (or, telecentric, the view direction
//! `v`). In that plane `x = X + kappa (z - z_p)` with `kappa = (C_x - X) / (C_z - z_p)`
//! (`v_x / v_z`), and a point `(y, z)` of it projects onto the plate (`z = z_p`) at
//! `Y' = C_y + (y - C_y) (C_z - z_p) / (C_z - z)` (`y - (v_y / v_z)(z - z_p)`). So the
//! outline of the side at `theta_s` (0 or pi) is
//!
//! ```text
//! Y(X) = max over phi of  s Y'(rho cos(theta_s + phi), rho sin(theta_s + phi)),
//!        rho = R_s(X + kappa (rho sin(theta_s + phi) - z_p) - lambda phi)
//! ```
//!
//! (`s = +-1` the side's sign, `R_s` its axial section; `rho` by fixed-point iteration,
//! a contraction since `|kappa R'| << 1`). `Y'` grows with `rho` for fixed `phi`, so the
//! extreme over a ray's points lies on the surface. The maximum over `phi` is found by
//! dense sampling and golden-section refinement: the profile's sharp crest corners are
//! helical edges that become the outline near the crest, so the function has kinks.
//!
//! # The correction
//!
//! For each tooth the model is its own (corrected) flank lines, the measured crest and
//! root radii and the measured pitch, periodic with the pitch, with a sharp crest
//! corner and a sharp-cornered flat root unless a root fillet radius is given (the
//! straight flank part the device fits grazes only the flanks).
//! The model's outline flank is sampled at the radii the device's flank segment
//! covers (4 Gauss-Legendre nodes, the continuous uniform least-squares fit), fitted
//! as `x = a + b (r - r_c)`, and the difference to the model's axial flank is taken
//! off the measured line; crest and root points take the radial difference at their
//! axial position. [`PASSES`] passes, each from the parameters of the one before (the
//! first from the uncorrected ones); from the second to the third the seed rod's
//! figures under a 300 mm pinhole move by 0.14 um (minor) and 0.05 um (pitch
//! diameter), telecentric by less than 0.01 um. Each pass starts its searches where
//! the last one ended.

use super::robust::{Line, V};

/// Hand of the thread's helix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ThreadHand {
    /// Right-hand thread (the usual).
    #[default]
    Right,
    /// Left-hand thread.
    Left,
}

impl ThreadHand {
    /// +1 right, -1 left.
    pub fn sign(self) -> f64 {
        match self {
            ThreadHand::Right => 1.0,
            ThreadHand::Left => -1.0,
        }
    }
    /// The name in JSON and text output.
    pub fn name(self) -> &'static str {
        match self {
            ThreadHand::Right => "right",
            ThreadHand::Left => "left",
        }
    }
}

/// How the camera sees the plate plane, in world (plate) coordinates: x, y in the plate
/// (the calibration's world frame), z = x × y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Eye {
    /// Parallel rays along this unit vector (pointing from the object towards the
    /// camera; `[0, 0, +-1]` for a lens square to the plate).
    Parallel([f64; 3]),
    /// A pinhole camera with its centre here, mm.
    Centre([f64; 3]),
}

/// What the helix model needs to know about the thread and the optics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HelixModel {
    /// The projection.
    pub eye: Eye,
    /// Distance of the thread axis from the plate plane towards the camera, mm.
    pub axis_plane_offset_mm: f64,
    /// Hand of the helix.
    pub hand: ThreadHand,
    /// Number of starts (>= 1): the lead is `starts * P`.
    pub starts: u32,
    /// Radius of the root's fillets, mm; `None`: [`DEFAULT_ROOT_RADIUS_PER_PITCH`]
    /// times the pitch.
    pub root_radius_mm: Option<f64>,
}

/// The root radius the model assumes unless told (`--root-radius-mm`), per mm of
/// pitch: 0, a sharp-cornered flat root. Fillets (ISO 68-1 / ASME B1.1 UNR external
/// threads have 0.108-0.144 P) matter only where a line of sight grazes the root off
/// its centre (tilted or perspective views); with the device's root points compared at
/// their own axial position they did not improve the sweep (pinhole seed rod: minor
/// +1.19 um with 0.125 P against +0.77 um sharp), so the default stays sharp.
pub const DEFAULT_ROOT_RADIUS_PER_PITCH: f64 = 0.0;

/// Passes of correct-then-remeasure (module doc).
pub const PASSES: usize = 3;
/// Gauss-Legendre nodes on [-1, 1] (4 points): the least-squares line of a flank
/// sampled uniformly in radius, exact for outlines up to degree 7.
const GL4: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
];

/// The thread frame: origin on the axis, `ex` along it, `ey = ez × ex` in the plate,
/// `ez = s ẑ` towards the camera. Plate points in it have z = `zp`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frame {
    o: V,
    ex: V,
    ey: V,
    /// The camera, in the thread frame.
    eye: Eye,
    zp: f64,
    lambda: f64,
}

impl Frame {
    /// The frame of an axis through `o` along unit `d` (plate coordinates) for `model`
    /// and pitch `p` (mm).
    pub(crate) fn new(o: V, d: V, model: &HelixModel, p: f64) -> Option<Frame> {
        let zc = match model.eye {
            Eye::Parallel(v) => v[2],
            Eye::Centre(c) => c[2],
        };
        if zc == 0.0 || !zc.is_finite() {
            return None;
        }
        let s = zc.signum();
        let ex = d;
        // ez × ex with ez = s ẑ: s (-d.y, d.x).
        let ey = V {
            x: -s * d.y,
            y: s * d.x,
        };
        let off = model.axis_plane_offset_mm;
        let to = |x: f64, y: f64| {
            let q = V {
                x: x - o.x,
                y: y - o.y,
            };
            (q.x * ex.x + q.y * ex.y, q.x * ey.x + q.y * ey.y)
        };
        let eye = match model.eye {
            Eye::Parallel(v) => Eye::Parallel([
                v[0] * ex.x + v[1] * ex.y,
                v[0] * ey.x + v[1] * ey.y,
                s * v[2],
            ]),
            Eye::Centre(c) => {
                let (x, y) = to(c[0], c[1]);
                Eye::Centre([x, y, s * c[2] - off])
            }
        };
        Some(Frame {
            o,
            ex,
            ey,
            eye,
            zp: -off,
            lambda: model.hand.sign() * f64::from(model.starts.max(1)) * p / std::f64::consts::TAU,
        })
    }

    /// Plate point -> thread frame (x, y).
    pub(crate) fn local_of(&self, p: V) -> (f64, f64) {
        let q = V {
            x: p.x - self.o.x,
            y: p.y - self.o.y,
        };
        (
            q.x * self.ex.x + q.y * self.ex.y,
            q.x * self.ey.x + q.y * self.ey.y,
        )
    }

    /// Thread frame (x, y) -> plate point.
    pub(crate) fn plate_of(&self, x: f64, y: f64) -> V {
        V {
            x: self.o.x + x * self.ex.x + y * self.ey.x,
            y: self.o.y + x * self.ex.y + y * self.ey.y,
        }
    }

    /// A direction in the thread frame -> plate.
    fn dir_to_plate(&self, x: f64, y: f64) -> V {
        V {
            x: x * self.ex.x + y * self.ey.x,
            y: x * self.ex.y + y * self.ey.y,
        }
    }
}

/// The axial section of one tooth, periodic with the pitch (module doc): radii from
/// the axis, axial positions in the thread frame. Build with [`ToothModel::new`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct ToothModel {
    /// Apex axial position and radius.
    pub xa: f64,
    pub ra: f64,
    /// tan of the left / right half angles (axial per radial).
    pub tl: f64,
    pub tr: f64,
    pub r_maj: f64,
    pub r_min: f64,
    pub p: f64,
    root: Option<Root>,
}

/// The root's fillets: two arcs of radius `rho` tangent to the flat at `r_min` and to
/// the flanks, in the groove coordinate `w = x - xa` (mod P, in [0, P)).
#[derive(Clone, Copy, Debug)]
struct Root {
    rho: f64,
    /// Centres' w of the right flank's fillet and of the next tooth's left flank's.
    cr: f64,
    cl: f64,
    /// The arcs span [wr0, cr] and [cl, wl1].
    wr0: f64,
    wl1: f64,
}

impl ToothModel {
    /// The tooth with its apex at `(xa, ra)`, flanks of `tan` half angles `tl`, `tr`,
    /// a crest at `r_maj`, a root at `r_min` with fillets of radius `rho` (0: sharp
    /// corners; shrunk to a single arc where two do not fit), pitch `p`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        xa: f64,
        ra: f64,
        tl: f64,
        tr: f64,
        r_maj: f64,
        r_min: f64,
        p: f64,
        rho: f64,
    ) -> Self {
        let mut m = ToothModel {
            xa,
            ra,
            tl,
            tr,
            r_maj,
            r_min,
            p,
            root: None,
        };
        // The sharp root: from w_r (right flank meets the flat) to w_l (next left).
        let wr = (ra - r_min) * tr;
        let wl = p - (ra - r_min) * tl;
        // A fillet at a corner of deflection 90 deg - a has tangent length
        // rho tan((90 deg - a) / 2).
        let half = |t: f64| 0.5 * (std::f64::consts::FRAC_PI_2 - t.atan());
        let (kr, kl) = (half(tr).tan(), half(tl).tan());
        if rho > 0.0 && wl > wr && kr + kl > 0.0 {
            let rho = rho.min((wl - wr) / (kr + kl));
            let (sr, sl) = (tr.atan().sin(), tl.atan().sin());
            m.root = Some(Root {
                rho,
                cr: wr + rho * kr,
                cl: wl - rho * kl,
                wr0: wr - rho * kr * sr,
                wl1: wl + rho * kl * sl,
            });
        }
        m
    }

    /// The section's radius at axial `x`.
    #[cfg(test)]
    fn radius(&self, x: f64) -> f64 {
        self.radius_slope(x).0
    }

    /// The section's radius at axial `x` and its derivative dr/dx there.
    fn radius_slope(&self, x: f64) -> (f64, f64) {
        let k = ((x - self.xa) / self.p).round();
        let u = x - self.xa - k * self.p;
        if let Some(rt) = &self.root {
            let w = if u < 0.0 { u + self.p } else { u };
            let arc = |c: f64| {
                let d = w - c;
                let q = (rt.rho * rt.rho - d * d).max(1e-300).sqrt();
                (self.r_min + rt.rho - q, d / q)
            };
            if w > rt.wr0 && w < rt.cr {
                return arc(rt.cr);
            }
            if w > rt.cl && w < rt.wl1 {
                return arc(rt.cl);
            }
        }
        let (depth, slope) = if -u * self.tr > u * self.tl {
            (-u / self.tl, 1.0 / self.tl)
        } else {
            (u / self.tr, -1.0 / self.tr)
        };
        let r = self.ra - depth;
        if r >= self.r_maj {
            (self.r_maj, 0.0)
        } else if r <= self.r_min {
            (self.r_min, 0.0)
        } else {
            (r, slope)
        }
    }

    /// Axial position of the left (`right == false`) or right flank at radius `r`.
    fn flank_x(&self, r: f64, right: bool) -> f64 {
        if right {
            self.xa + (self.ra - r) * self.tr
        } else {
            self.xa - (self.ra - r) * self.tl
        }
    }
}

/// One side's outline under the frame's projection.
pub(crate) struct Side<'a> {
    pub f: &'a Frame,
    pub m: ToothModel,
    /// +1: the side at theta = 0 (+ey), -1: at theta = pi.
    pub s: f64,
}

impl Side<'_> {
    /// The projected radius `s Y'` of the ray grazing direction `phi` (module doc).
    fn at(&self, x_plate: f64, phi: f64) -> f64 {
        let th = if self.s > 0.0 {
            phi
        } else {
            std::f64::consts::PI + phi
        };
        let (sn, cs) = th.sin_cos();
        let zp = self.f.zp;
        let kappa = match self.f.eye {
            Eye::Parallel(v) => v[0] / v[2],
            Eye::Centre(c) => (c[0] - x_plate) / (c[2] - zp),
        };
        let u0 = x_plate - kappa * zp - self.f.lambda * phi;
        let (mut rho, _) = self.m.radius_slope(u0);
        if kappa != 0.0 {
            // rho = R(u0 + kappa rho sin): Newton on the piecewise-linear section (exact
            // within a piece; |kappa R' sin| << 1 keeps it a contraction across pieces).
            let ks = kappa * sn;
            for _ in 0..8 {
                let (r, dr) = self.m.radius_slope(u0 + ks * rho);
                let g = rho - r;
                if g.abs() < 1e-13 {
                    break;
                }
                let dg = 1.0 - dr * ks;
                rho -= if dg.abs() > 0.5 { g / dg } else { g };
            }
        }
        let (y, z) = (rho * cs, rho * sn);
        let seen = match self.f.eye {
            Eye::Parallel(v) => y - v[1] / v[2] * (z - zp),
            Eye::Centre(c) => c[1] + (y - c[1]) * (c[2] - zp) / (c[2] - z),
        };
        self.s * seen
    }

    /// The outline's radius at plate axial position `x` (max over phi).
    #[cfg(test)]
    pub(crate) fn outline(&self, x: f64) -> f64 {
        self.outline_near(x, None).0
    }

    /// The outline's radius at `x` and the grazing direction phi that gives it. With a
    /// `hint` (the phi of a nearby `x` on the same flank) only a window of samples
    /// around it is scanned, widened to the full range when the best lies at its edge.
    fn outline_near(&self, x: f64, hint: Option<f64>) -> (f64, f64) {
        let m = &self.m;
        let lead = self.f.lambda.abs()
            + match self.f.eye {
                Eye::Parallel(v) => (v[0] / v[2]).abs(),
                Eye::Centre(c) => ((c[0] - x) / (c[2] - self.f.zp)).abs(),
            } * m.r_maj;
        // Beyond the profile's own reach, the camera's: a ray from a centre at
        // distance D grazes a cylinder of radius r at asin(r / D) from the plate;
        // a tilted parallel view at its tilt in the (y, z) plane.
        let view = match self.f.eye {
            Eye::Parallel(v) => (v[1] / v[2]).atan().abs(),
            Eye::Centre(c) => {
                let dist = (c[1] * c[1] + (c[2] - self.f.zp).powi(2)).sqrt();
                (m.r_maj / dist).clamp(-1.0, 1.0).asin() + (c[1] / (c[2] - self.f.zp)).atan().abs()
            }
        };
        let phi_max =
            ((m.r_min / m.r_maj).clamp(-1.0, 1.0).acos() * 1.3 + 0.02 + view * 1.2).min(1.4);
        // Sample so that the profile moves at most P/60 between samples (its narrowest
        // feature, the crest flat, is P/8 or more; the refinement does the rest).
        let n = ((2.0 * phi_max * lead * 60.0 / m.p).ceil() as usize).clamp(16, 4000);
        let step = 2.0 * phi_max / n as f64;
        let scan = |lo: f64, k: usize| {
            let (mut best, mut best_i) = (f64::NEG_INFINITY, 0);
            for i in 0..=k {
                let v = self.at(x, lo + i as f64 * step);
                if v > best {
                    best = v;
                    best_i = i;
                }
            }
            (best, best_i)
        };
        const WINDOW: usize = 3;
        let local = hint.and_then(|h| {
            let lo = h - WINDOW as f64 * step;
            let (best, i) = scan(lo, 2 * WINDOW);
            (i > 0 && i < 2 * WINDOW).then_some((best, lo + i as f64 * step))
        });
        let (best, best_phi) = local.unwrap_or_else(|| {
            let (best, i) = scan(-phi_max, n);
            (best, -phi_max + i as f64 * step)
        });
        self.refine(x, best, best_phi, step)
    }

    /// The maximum of `at(x, .)` in `[phi0 - step, phi0 + step]` around the best sample
    /// `(phi0, f0)`: parabolic steps through the three best points (a smooth maximum,
    /// a flank grazed: a few steps), golden section when they stall (a kink, a crest
    /// corner's helical edge), to 1e-8 rad, where a kink's value errs by at most
    /// `|dY/dphi| 1e-8 < 1e-6 um`.
    fn refine(&self, x: f64, f0: f64, phi0: f64, step: f64) -> (f64, f64) {
        let (mut a, mut b) = (phi0 - step, phi0 + step);
        let (fa, fb) = (self.at(x, a), self.at(x, b));
        // Points (phi, value), the best in the middle.
        let mut pts = [(a, fa), (phi0, f0), (b, fb)];
        for _ in 0..12 {
            let [(x0, y0), (x1, y1), (x2, y2)] = pts;
            let den = (x1 - x0) * (y1 - y2) - (x1 - x2) * (y1 - y0);
            let num = (x1 - x0).powi(2) * (y1 - y2) - (x1 - x2).powi(2) * (y1 - y0);
            if den.abs() < 1e-300 {
                break;
            }
            let xp = x1 - 0.5 * num / den;
            if !(xp > a && xp < b) || (xp - x1).abs() < 1e-9 {
                if (xp - x1).abs() < 1e-9 && (b - a) < 1e-3 {
                    return (y1, x1);
                }
                break;
            }
            let yp = self.at(x, xp);
            // Keep the bracket [a, b] around the best point.
            if yp > y1 {
                if xp < x1 {
                    b = x1;
                    pts = [(x0, y0), (xp, yp), (x1, y1)];
                } else {
                    a = x1;
                    pts = [(x1, y1), (xp, yp), (x2, y2)];
                }
            } else if xp < x1 {
                a = xp;
                pts = [(xp, yp), (x1, y1), (x2, y2)];
            } else {
                b = xp;
                pts = [(x0, y0), (x1, y1), (xp, yp)];
            }
            if b - a < 1e-8 {
                return (pts[1].1, pts[1].0);
            }
        }
        // Golden section on what is left of the bracket.
        let (best_v, best_phi) = (pts[1].1, pts[1].0);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
        let (mut fc, mut fd) = (self.at(x, c), self.at(x, d));
        while b - a > 1e-8 {
            if fc > fd {
                b = d;
                d = c;
                fd = fc;
                c = b - g * (b - a);
                fc = self.at(x, c);
            } else {
                a = c;
                c = d;
                fc = fd;
                d = a + g * (b - a);
                fd = self.at(x, d);
            }
        }
        if best_v >= fc.max(fd) {
            (best_v, best_phi)
        } else if fc > fd {
            (fc, c)
        } else {
            (fd, d)
        }
    }

    /// Plate axial position where the outline's flank reaches radius `r`, starting from
    /// the axial section's flank (secant iteration on the monotone flank).
    fn outline_flank_x(&self, r: f64, right: bool, hint: &mut Option<(f64, f64)>) -> f64 {
        let slope = if right {
            -1.0 / self.m.tr
        } else {
            1.0 / self.m.tl
        };
        let xs = self.m.flank_x(r, right);
        // Keep within a tenth of a pitch of the section's flank.
        let lim = 0.1 * self.m.p;
        // Start where the last node's outline sat relative to its section.
        let mut x0 = xs + hint.map_or(0.0, |h| h.1);
        let (v0, h0) = self.outline_near(x0, hint.map(|h| h.0));
        let mut hint_phi = h0;
        let mut f0 = v0 - r;
        let mut x1 = (x0 - f0 / slope).clamp(xs - lim, xs + lim);
        for _ in 0..40 {
            let (v1, h1) = self.outline_near(x1, Some(hint_phi));
            hint_phi = h1;
            let f1 = v1 - r;
            if f1.abs() < 1e-12 {
                break;
            }
            let den = f1 - f0;
            let next = if den.abs() > 1e-18 {
                x1 - f1 * (x1 - x0) / den
            } else {
                x1 - f1 / slope
            };
            (x0, f0) = (x1, f1);
            x1 = next.clamp(xs - lim, xs + lim);
            if (x1 - x0).abs() < 1e-12 {
                break;
            }
        }
        *hint = Some((hint_phi, x1 - xs));
        x1
    }
}

/// Least-squares `x = a + b (r - rc)` through weighted points `(r, x, w)`.
fn fit(points: &[(f64, f64, f64)], rc: f64) -> (f64, f64) {
    let sw: f64 = points.iter().map(|p| p.2).sum();
    let mr = points.iter().map(|p| p.2 * (p.0 - rc)).sum::<f64>() / sw;
    let mx = points.iter().map(|p| p.2 * p.1).sum::<f64>() / sw;
    let srr: f64 = points.iter().map(|p| p.2 * (p.0 - rc - mr).powi(2)).sum();
    let srx: f64 = points
        .iter()
        .map(|p| p.2 * (p.0 - rc - mr) * (p.1 - mx))
        .sum();
    let b = if srr > 0.0 { srx / srr } else { 0.0 };
    (mx - b * mr, b)
}

/// The correction of one flank line measured over radii `[r0, r1]`: the measured line
/// (plate) with the model's outline-minus-section difference taken off.
///
/// `start` is the grazing direction and outline offset of the first node from the
/// previous pass (`None`: a full search), and is set to this pass's.
pub(crate) fn correct_flank(
    side: &Side<'_>,
    measured: &Line,
    r0: f64,
    r1: f64,
    right: bool,
    start: &mut Option<(f64, f64)>,
) -> Line {
    let (lo, hi) = (r0.min(r1), r0.max(r1));
    let rc = 0.5 * (lo + hi);
    let half = 0.5 * (hi - lo);
    let mut seen = Vec::with_capacity(4);
    let mut axial = Vec::with_capacity(4);
    // The grazing direction moves smoothly along a flank (and from pass to pass): each
    // node starts from the last one's.
    let mut hint = *start;
    for (i, (t, w)) in GL4.into_iter().enumerate() {
        let r = rc + half * t;
        seen.push((r, side.outline_flank_x(r, right, &mut hint), w));
        if i == 0 {
            *start = hint;
        }
        axial.push((r, side.m.flank_x(r, right), w));
    }
    let (a_s, b_s) = fit(&seen, rc);
    let (a_x, b_x) = fit(&axial, rc);
    // The measured line as x = a + b (r - rc), r = s y.
    let f = side.f;
    let (px, py) = f.local_of(measured.p);
    let d = measured.d;
    let (dx, dy) = (d.x * f.ex.x + d.y * f.ex.y, d.x * f.ey.x + d.y * f.ey.y);
    let s = side.s;
    if dy.abs() < 1e-12 {
        return *measured;
    }
    let b_m = dx / (s * dy);
    let a_m = px + b_m * (rc - s * py);
    let (a, b) = (a_m - (a_s - a_x), b_m - (b_s - b_x));
    let p = f.plate_of(a, s * rc);
    let dir = f.dir_to_plate(b, s);
    let n = (dir.x * dir.x + dir.y * dir.y).sqrt();
    Line {
        p,
        d: V {
            x: dir.x / n,
            y: dir.y / n,
        },
    }
}

/// A crest or root point with the model's outline-minus-section radius at its axial
/// position taken off.
///
/// `hint`: the grazing direction found for this point by the previous pass, updated.
/// (Comparing the outline with the section's extreme instead, r_maj or r_min, fixes
/// the case where an oblique view moves the outline's extreme onto a root fillet, but
/// diverged on a pinhole frame whose root points sit off the model's groove centre:
/// left for a later pass at the root model, see BENCHMARKS.md "Real threads".)
pub(crate) fn correct_point(side: &Side<'_>, q: V, hint: &mut Option<f64>) -> V {
    let f = side.f;
    let (x, y) = f.local_of(q);
    let (seen, phi) = side.outline_near(x, *hint);
    *hint = Some(phi);
    f.plate_of(x, y - side.s * (seen - side.m.radius_slope(x).0))
}

#[cfg(test)]
mod tests;
