//! Forward tracing of the stripe centre line, visibility, image formation and the
//! truth file (see the module doc of [`super`]).

use image::GrayImage;
use nalgebra::Matrix4;

use super::geometry::{Camera, Mirror, Plane, V3};
use super::optics::{self, BandSample};
use super::thread::{Feature, RoundThread};
use super::{InternalError, InternalScene, OCCLUSION_STEP_MM, StripeModel};

/// The truth types moved to [`super::stripe_truth`]; their paths here stay.
pub use super::stripe_truth::{Apex, InternalTruth, MirrorTruth, RigTruth, SideTruth, StripePoint};

/// One side of the longitudinal section and the mirror that shows it.
#[derive(Debug, Clone, Copy)]
pub struct Side {
    /// "left" (world -Y, mirror I1) or "right" (+Y, I2).
    pub name: &'static str,
    /// Mirror name as in the seed.
    pub mirror_name: &'static str,
    /// -1 or +1: the sign of world Y.
    pub sign: f64,
    /// The mirror.
    pub mirror: Mirror,
}

/// The rig: camera, mirrors, laser, thread, prism.
#[derive(Debug, Clone, Copy)]
pub struct Rig {
    /// The camera.
    pub camera: Camera,
    /// Left (I1) and right (I2) sides.
    pub sides: [Side; 2],
    /// Laser centre `O_e`.
    pub laser: V3,
    /// Half fan angle (rad).
    pub half_fan: f64,
    /// The thread.
    pub thread: RoundThread,
    /// Prism clip radius (mm).
    pub prism_radius: f64,
    /// Coupling face plane `Z = dz`.
    pub dz: f64,
    /// The laser plane `X = sheet_x` (the scene's `axis_offset_mm`; the rig sits
    /// there, the coupling's axis is the `Z` axis).
    pub sheet_x: f64,
}

impl Rig {
    /// The rig of a validated scene. The mirrors are the prism faces through the top
    /// edge (the `X` axis) at 45 deg to the axis: I1 is `y = z` (left, outward normal
    /// `(0, -1, 1)/sqrt 2`), I2 is `y = -z` (right, `(0, 1, 1)/sqrt 2`).
    pub fn new(s: &InternalScene) -> Result<Self, InternalError> {
        let thread = s.validate()?;
        let mut camera = Camera::seed(
            s.h_mm,
            s.l_mm,
            s.phi_deg.to_radians(),
            s.f_mm,
            s.sx_mm,
            s.sy_mm,
            s.width,
            s.height,
        );
        camera.distortion = s.distortion;
        // The rig off the coupling's axis by `e` along X: its camera and laser move
        // with it; the mirror planes (normals without an X part) and the prism's
        // faces are the same planes.
        let e = s.axis_offset_mm;
        camera.centre.x += e;
        let o = V3::zeros();
        let i1 = Mirror {
            plane: Plane::through(o, V3::new(0.0, -1.0, 1.0)),
        };
        let i2 = Mirror {
            plane: Plane::through(o, V3::new(0.0, 1.0, 1.0)),
        };
        Ok(Rig {
            camera,
            sides: [
                Side {
                    name: "left",
                    mirror_name: "I1",
                    sign: -1.0,
                    mirror: i1,
                },
                Side {
                    name: "right",
                    mirror_name: "I2",
                    sign: 1.0,
                    mirror: i2,
                },
            ],
            laser: V3::new(e, 0.0, s.d1_mm),
            half_fan: 0.5 * s.gamma_deg.to_radians(),
            thread,
            prism_radius: s.prism_radius(),
            dz: s.dz_mm,
            sheet_x: e,
        })
    }

    /// Whether a point of a mirror plane lies on side `side`'s prism face.
    pub(super) fn on_face(&self, side: &Side, m: &V3) -> bool {
        m.z <= 1e-9
            && m.y * side.sign >= -1e-9
            && (m.x - self.sheet_x).hypot(m.y) <= self.prism_radius
    }

    /// The real stripe point of `side` at axial position `z` (on the laser plane
    /// `X = sheet_x`; `X = 0`, the axial section, in closed form).
    pub fn stripe_point(&self, side: &Side, z: f64) -> (V3, Feature) {
        if self.sheet_x == 0.0 {
            let theta = side.sign * std::f64::consts::FRAC_PI_2;
            let (r, f) = self.thread.radius(z, theta);
            return (V3::new(0.0, side.sign * r, z), f);
        }
        let p = self.surface_point(side, z, self.sheet_x);
        let (_, f) = self.thread.radius(z, p.y.atan2(p.x));
        (p, f)
    }

    /// Whether the segment `a -> b` passes through thread material (ignoring the
    /// last `OCCLUSION_STEP_MM` before `b`, which lies on the surface).
    fn occluded(&self, a: &V3, b: &V3) -> bool {
        let len = (b - a).norm();
        let dir = (a - b) / len;
        let free = self.thread.crest_envelope(b.z.min(a.z)) - self.thread.sharp_height();
        let mut t = OCCLUSION_STEP_MM;
        while t < len {
            let p = b + dir * t;
            if p.z < self.dz {
                if p.x.hypot(p.y) < free {
                    break;
                }
                if self.thread.in_material(&p) {
                    return true;
                }
            }
            t += OCCLUSION_STEP_MM;
        }
        false
    }

    /// Laser path to a real point: lit (inside the fan, on the prism, unshadowed)?
    pub fn lit(&self, side: &Side, p: &V3) -> bool {
        let virt_src = side.mirror.reflect_point(&self.laser);
        let d = p - virt_src;
        let Some(t) = side.mirror.plane.intersect(&virt_src, &d) else {
            return false;
        };
        if !(0.0..=1.0).contains(&t) {
            return false;
        }
        let m = virt_src + d * t;
        let inc = m - self.laser;
        let angle = inc.y.abs().atan2(-inc.z);
        angle <= self.half_fan + 1e-12 && self.on_face(side, &m) && !self.occluded(&m, p)
    }

    /// Camera path to a real point: the mirror point, if the point is seen.
    pub fn seen(&self, side: &Side, p: &V3) -> Option<V3> {
        let pv = side.mirror.reflect_point(p);
        let o = self.camera.centre;
        let d = pv - o;
        let t = side.mirror.plane.intersect(&o, &d)?;
        if !(0.0..=1.0).contains(&t) {
            return None;
        }
        let m = o + d * t;
        if !self.on_face(side, &m) {
            return None;
        }
        // Through the coupling face and the bore down to the mirror.
        if let Some(tf) = Plane::through(V3::new(0.0, 0.0, self.dz), V3::z()).intersect(&o, &d)
            && (0.0..t).contains(&tf)
        {
            let f = o + d * tf;
            if f.x.hypot(f.y) >= self.thread.crest_envelope(self.dz) {
                return None;
            }
            if self.occluded(&f, &m) {
                return None;
            }
        }
        if self.occluded(&m, p) {
            return None;
        }
        Some(m)
    }
}

impl RigTruth {
    /// The truth of `rig` with the emitted fan's plane `laser_plane`.
    pub(super) fn of(rig: &Rig, laser_plane: ([f64; 3], f64)) -> RigTruth {
        let cam = &rig.camera;
        RigTruth {
            camera_k: mat3(&cam.k()),
            camera_r: mat3(&cam.rot),
            camera_t: arr3(&cam.t()),
            camera_distortion: cam.distortion,
            camera_centre_mm: arr3(&cam.centre),
            laser_origin_mm: arr3(&rig.laser),
            laser_plane,
            mirrors: rig
                .sides
                .iter()
                .map(|sd| MirrorTruth {
                    name: sd.mirror_name.into(),
                    n: arr3(&sd.mirror.plane.n),
                    d: sd.mirror.plane.d,
                    matrix: mat4(&sd.mirror.matrix()),
                })
                .collect(),
        }
    }
}

fn arr3(v: &V3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn mat4(m: &Matrix4<f64>) -> [[f64; 4]; 4] {
    let mut o = [[0.0; 4]; 4];
    for (i, row) in o.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = m[(i, j)];
        }
    }
    o
}

fn mat3(m: &nalgebra::Matrix3<f64>) -> [[f64; 3]; 3] {
    let mut o = [[0.0; 3]; 3];
    for (i, row) in o.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = m[(i, j)];
        }
    }
    o
}

/// Traced centre line of one side: every sample (dense), with the ghost pixel and,
/// under the PSF model, the band sample of each visible point.
struct Traced {
    pts: Vec<StripePoint>,
    ghost: Vec<Option<[f64; 2]>>,
    band: Vec<Option<BandSample>>,
}

/// Most fixed-point steps of a surface point ([`Rig::surface_point`]).
const MAX_SURFACE_STEPS: usize = 16;

/// Half step (mm) of the finite differences across the sheet ([`optics`] module doc).
const SHEET_DIFF_MM: f64 = 0.01;

impl Rig {
    /// The surface point of `side` at axial position `z` in the plane `X = x`: the
    /// thread's radius at the angle whose `cos` puts it there, by fixed-point steps
    /// until the angle repeats (the radius changes by the helix only: each step
    /// shrinks the error by about `x / rho^2 * dr/dtheta`, 0.004 at x = 5 mm; a sheet's
    /// `±SHEET_DIFF_MM` repeats after three or four).
    fn surface_point(&self, side: &Side, z: f64, x: f64) -> V3 {
        let mut rho = self
            .thread
            .radius(z, side.sign * std::f64::consts::FRAC_PI_2)
            .0;
        let mut theta = f64::NAN;
        for _ in 0..MAX_SURFACE_STEPS {
            let next =
                side.sign * (std::f64::consts::FRAC_PI_2 - (x / rho).clamp(-1.0, 1.0).asin());
            if next == theta {
                break;
            }
            theta = next;
            rho = self.thread.radius(z, theta).0;
        }
        V3::new(rho * theta.cos(), rho * theta.sin(), z)
    }
}

/// A sample's surface points at `x = -h, 0, +h` and their pixels.
type SheetRow = ([V3; 3], [[f64; 2]; 3]);

/// The band samples of a traced side ([`optics`] module doc): for each visible point
/// `k` with visible neighbours, `c`, `a = Q_x`, the power `dphi_k` times `D0 / A0`,
/// and `d1`, all by central differences (`z` over the neighbours, `x` at
/// `±SHEET_DIFF_MM`).
fn band_samples(rig: &Rig, side: &Side, z: &[f64], pts: &[StripePoint]) -> Vec<Option<BandSample>> {
    let h = SHEET_DIFF_MM;
    let src = side.mirror.reflect_point(&rig.laser);
    let img = |p: &V3| rig.camera.project(&side.mirror.reflect_point(p));
    // Per sample: surface points at x = -h, 0, +h and their pixels.
    let rows: Vec<Option<SheetRow>> = pts
        .iter()
        .zip(z)
        .map(|(p, &zk)| {
            if !p.visible {
                return None;
            }
            let s3 = [
                rig.surface_point(side, zk, rig.sheet_x - h),
                V3::new(p.real_mm[0], p.real_mm[1], p.real_mm[2]),
                rig.surface_point(side, zk, rig.sheet_x + h),
            ];
            let q = [img(&s3[0])?, p.px, img(&s3[2])?];
            Some((s3, q))
        })
        .collect();
    let cross = |a: [f64; 2], b: [f64; 2]| (a[0] * b[1] - a[1] * b[0]).abs();
    let sub = |a: [f64; 2], b: [f64; 2]| [0.5 * (a[0] - b[0]), 0.5 * (a[1] - b[1])];
    (0..rows.len())
        .map(|k| {
            let (Some(prev), Some(cur), Some(next)) = (
                rows.get(k.wrapping_sub(1)).copied().flatten(),
                rows[k],
                rows.get(k + 1).copied().flatten(),
            ) else {
                return None;
            };
            let (s3, q) = cur;
            let a = [
                (q[2][0] - q[0][0]) / (2.0 * h),
                (q[2][1] - q[0][1]) / (2.0 * h),
            ];
            let sx = (s3[2] - s3[0]) / (2.0 * h);
            // Image area (D) and surface area (A) per dz dx at x = -h, 0, +h.
            let d: Vec<f64> = (0..3)
                .map(|j| cross(sub(next.1[j], prev.1[j]), a))
                .collect();
            let area: Vec<f64> = (0..3)
                .map(|j| ((next.0[j] - prev.0[j]) * 0.5).cross(&sx).norm())
                .collect();
            if !(d[1] > 0.0 && area[1] > 0.0) {
                return None;
            }
            let d1 = (d[2] - d[0]) / (2.0 * h * d[1]) - (area[2] - area[0]) / (2.0 * h * area[1]);
            let (u, v) = (prev.0[1] - src, next.0[1] - src);
            let dphi = 0.5 * u.angle(&v);
            Some(BandSample {
                c: q[1],
                a,
                w: dphi * d[1] / area[1],
                d1,
            })
        })
        .collect()
}

fn trace_side(rig: &Rig, side: &Side, s: &InternalScene) -> Traced {
    // Deepest point the fan can reach: the seed's J6 (section 3.2) plus a margin for
    // the thread depth.
    let reach = (rig.thread.root_envelope(0.0) + s.d1_mm) * rig.half_fan.tan() + 2.0;
    let n = (reach / s.sample_step_mm).ceil() as usize;
    let ghost_mirror = Mirror {
        plane: Plane {
            n: side.mirror.plane.n,
            d: side.mirror.plane.d + s.stray_offset_mm,
        },
    };
    let mut pts = Vec::with_capacity(n + 1);
    let mut ghost = Vec::with_capacity(n + 1);
    let mut zs = Vec::with_capacity(n + 1);
    for k in (0..=n).rev() {
        let z = -(k as f64) * s.sample_step_mm;
        zs.push(z);
        let (p, feature) = rig.stripe_point(side, z);
        let pv = side.mirror.reflect_point(&p);
        let px = rig.camera.project(&pv);
        let lit = rig.lit(side, &p);
        let visible =
            lit && px.is_some_and(|q| rig.camera.in_image(q)) && rig.seen(side, &p).is_some();
        pts.push(StripePoint {
            real_mm: arr3(&p),
            virtual_mm: arr3(&pv),
            px: px.unwrap_or([f64::NAN; 2]),
            feature,
            lit,
            visible,
        });
        ghost.push(if visible && s.stray > 0.0 {
            rig.camera.project(&ghost_mirror.reflect_point(&p))
        } else {
            None
        });
    }
    let band = match s.stripe_model {
        StripeModel::Psf => band_samples(rig, side, &zs, &pts),
        StripeModel::Distance => Vec::new(),
    };
    Traced { pts, ghost, band }
}

/// Min squared distance field (px^2) to the polylines through consecutive `Some`
/// points, within `reach` px.
pub(super) fn distance_field(
    w: u32,
    h: u32,
    lines: &[Vec<Option<[f64; 2]>>],
    reach: f64,
) -> Vec<f32> {
    let mut f = vec![f32::INFINITY; w as usize * h as usize];
    for line in lines {
        for pair in line.windows(2) {
            let (Some(a), Some(b)) = (pair[0], pair[1]) else {
                continue;
            };
            let x0 = (a[0].min(b[0]) - reach).floor().max(0.0) as i64;
            let x1 = (a[0].max(b[0]) + reach).ceil().min(w as f64 - 1.0) as i64;
            let y0 = (a[1].min(b[1]) - reach).floor().max(0.0) as i64;
            let y1 = (a[1].max(b[1]) + reach).ceil().min(h as f64 - 1.0) as i64;
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l2 = dx * dx + dy * dy;
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let (px, py) = (x as f64 - a[0], y as f64 - a[1]);
                    let t = if l2 > 0.0 {
                        ((px * dx + py * dy) / l2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let (ex, ey) = (px - t * dx, py - t * dy);
                    let d2 = (ex * ex + ey * ey) as f32;
                    let i = y as usize * w as usize + x as usize;
                    if d2 < f[i] {
                        f[i] = d2;
                    }
                }
            }
        }
    }
    f
}

pub(super) fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A standard normal deviate keyed by `(key, i)` (Box-Muller on a counter hash).
pub(super) fn gauss(key: u64, i: u64) -> f64 {
    let c = splitmix(key ^ splitmix(i));
    let u1 = ((c >> 32) as f64 + 0.5) * (1.0 / 4_294_967_296.0);
    let u2 = (c & 0xFFFF_FFFF) as f64 * (1.0 / 4_294_967_296.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Unit-variance Gaussian field smoothed by a box of radius `r` (separable).
fn speckle_field(w: usize, h: usize, r: usize, key: u64) -> Vec<f64> {
    let mut f: Vec<f64> = (0..w * h).map(|i| gauss(key, i as u64)).collect();
    if r == 0 {
        return f;
    }
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let (a, b) = (x.saturating_sub(r), (x + r).min(w - 1));
            tmp[y * w + x] = f[y * w + a..=y * w + b].iter().sum::<f64>();
        }
    }
    for y in 0..h {
        for x in 0..w {
            let (a, b) = (y.saturating_sub(r), (y + r).min(h - 1));
            f[y * w + x] = (a..=b).map(|j| tmp[j * w + x]).sum::<f64>();
        }
    }
    let n = (2 * r + 1) as f64;
    for v in &mut f {
        *v /= n; // variance 1 for interior pixels: sum of n^2 unit deviates / n
    }
    f
}

/// The stripe image model of the module doc ([`super`], "Image formation"):
/// `background + stripe s + ghost + noise` over the polylines `main` (centre line,
/// px) and `ghost` (the mirror ghost, drawn only if `s.stray > 0`), with the speckle
/// and noise seeded by `s.seed ^ salt`. The stripe and the ghost are formed by
/// `s.stripe_model`: the distance model's Gaussian of the distance, or the PSF model
/// ([`optics`]) on `bands` (per line, the band sample of each point; `None`: an
/// image-space band of sigma `stripe_width_px` across each polyline, the step block's
/// case). Shared by [`render_internal`] and the step block ([`super::step_block`]).
pub(super) fn form_image(
    s: &InternalScene,
    main: &[Vec<Option<[f64; 2]>>],
    ghost: &[Vec<Option<[f64; 2]>>],
    bands: Option<&[Vec<Option<BandSample>>]>,
    salt: u64,
) -> GrayImage {
    let (w, h) = (s.width, s.height);
    let (stripe, ghost_level) = match s.stripe_model {
        StripeModel::Distance => distance_levels(s, main, ghost),
        StripeModel::Psf => psf_levels(s, main, ghost, bands),
    };
    let key = splitmix(s.seed ^ salt);
    let speckle = (s.speckle > 0.0).then(|| {
        speckle_field(
            w as usize,
            h as usize,
            s.speckle_grain_px as usize,
            key ^ 0x5350,
        )
    });
    let mut img = GrayImage::new(w, h);
    for (i, px) in img.pixels_mut().enumerate() {
        let mut g = stripe[i];
        if let Some(sp) = &speckle {
            g *= (1.0 + s.speckle * sp[i]).max(0.0);
        }
        let mut v = s.background + g;
        if let Some(gl) = &ghost_level {
            v += gl[i];
        }
        if s.noise > 0.0 {
            v += s.noise * gauss(key, i as u64);
        }
        px.0[0] = v.round().clamp(0.0, 255.0) as u8;
    }
    img
}

/// Stripe and ghost levels (grey levels above the background) of the distance model.
fn distance_levels(
    s: &InternalScene,
    main: &[Vec<Option<[f64; 2]>>],
    ghost: &[Vec<Option<[f64; 2]>>],
) -> (Vec<f64>, Option<Vec<f64>>) {
    let (w, h) = (s.width, s.height);
    let sigma = s.stripe_width_px.hypot(s.blur_px);
    let gauss_of = |d2: f32, sg: f64| {
        let d2 = f64::from(d2);
        if d2.is_finite() {
            (-d2 / (2.0 * sg * sg)).exp()
        } else {
            0.0
        }
    };
    let field = distance_field(w, h, main, 6.0 * sigma + 1.0);
    let stripe = field
        .iter()
        .map(|&d2| s.laser_level * gauss_of(d2, sigma))
        .collect();
    let sigma2 = 2.0 * sigma;
    let ghost_level = (s.stray > 0.0).then(|| {
        distance_field(w, h, ghost, 6.0 * sigma2 + 1.0)
            .iter()
            .map(|&d2| s.stray * s.laser_level * gauss_of(d2, sigma2))
            .collect()
    });
    (stripe, ghost_level)
}

/// Image-space band samples of a polyline: the centre, the unit normal as `a` (the
/// sheet coordinate in px), the segment length as the weight, no area change.
fn polyline_bands(line: &[Option<[f64; 2]>]) -> Vec<Option<BandSample>> {
    (0..line.len())
        .map(|k| {
            let (Some(p), Some(c), Some(n)) = (
                line.get(k.wrapping_sub(1)).copied().flatten(),
                line[k],
                line.get(k + 1).copied().flatten(),
            ) else {
                return None;
            };
            let t = [0.5 * (n[0] - p[0]), 0.5 * (n[1] - p[1])];
            let lt = t[0].hypot(t[1]);
            (lt > 0.0).then(|| BandSample {
                c,
                a: [-t[1] / lt, t[0] / lt],
                w: lt,
                d1: 0.0,
            })
        })
        .collect()
}

/// Stripe and ghost levels of the PSF model ([`optics`]; [`form_image`]).
fn psf_levels(
    s: &InternalScene,
    main: &[Vec<Option<[f64; 2]>>],
    ghost: &[Vec<Option<[f64; 2]>>],
    bands: Option<&[Vec<Option<BandSample>>]>,
) -> (Vec<f64>, Option<Vec<f64>>) {
    let (w, h) = (s.width, s.height);
    let (lines, sheet): (Vec<Vec<Option<BandSample>>>, f64) = match bands {
        Some(b) => (b.to_vec(), s.sheet_mm),
        None => (
            main.iter().map(|l| polyline_bands(l)).collect(),
            s.stripe_width_px,
        ),
    };
    let sigma = s.blur_px;
    // The level: the 99th percentile of the samples' straight-stripe peaks is
    // `laser_level` (an exposure that keeps the brightest parts, the crests and
    // roots, below saturation; the flanks are about half as bright on this rig).
    let mut peaks: Vec<f64> = lines
        .iter()
        .zip(main)
        .flat_map(|(bl, ml)| {
            (0..bl.len()).filter_map(move |k| {
                let b = bl[k]?;
                let p = ml.get(k.wrapping_sub(1)).copied().flatten()?;
                let n = ml.get(k + 1).copied().flatten()?;
                optics::line_peak(&b, [0.5 * (n[0] - p[0]), 0.5 * (n[1] - p[1])], sheet, sigma)
            })
        })
        .collect();
    peaks.sort_by(f64::total_cmp);
    let scale = match peaks.get(peaks.len() * 99 / 100) {
        Some(&m) if m > 0.0 => s.laser_level / m,
        _ => 0.0,
    };
    let flat: Vec<BandSample> = lines
        .iter()
        .flatten()
        .flatten()
        .map(|b| BandSample {
            w: b.w * scale,
            ..*b
        })
        .collect();
    let mut stripe = vec![0.0; w as usize * h as usize];
    optics::splat(&flat, sheet, sigma, w, h, &mut stripe);
    let ghost_level = (s.stray > 0.0).then(|| {
        // The ghost: the same band through the mirror's front face, twice as wide.
        let gs: Vec<BandSample> = lines
            .iter()
            .zip(ghost)
            .flat_map(|(bl, gl)| {
                bl.iter().zip(gl).filter_map(|(b, g)| {
                    let (b, g) = ((*b)?, (*g)?);
                    Some(BandSample {
                        c: g,
                        w: b.w * scale * s.stray,
                        ..b
                    })
                })
            })
            .collect();
        let mut buf = vec![0.0; w as usize * h as usize];
        optics::splat(&gs, 2.0 * sheet, 2.0 * sigma, w, h, &mut buf);
        buf
    });
    (stripe, ghost_level)
}

/// Render one frame and its truth.
pub fn render_internal(s: &InternalScene) -> Result<(GrayImage, InternalTruth), InternalError> {
    let rig = Rig::new(s)?;
    let (w, h) = (s.width, s.height);
    let traced: Vec<Traced> = rig.sides.iter().map(|sd| trace_side(&rig, sd, s)).collect();
    let visible_samples: usize = traced
        .iter()
        .map(|t| t.pts.iter().filter(|p| p.visible).count())
        .sum();
    if visible_samples == 0 {
        return Err(InternalError::NothingVisible(format!(
            "r {:.2} mm, h {}, l {}, phi {} deg",
            s.r(),
            s.h_mm,
            s.l_mm,
            s.phi_deg
        )));
    }
    let main_lines: Vec<Vec<Option<[f64; 2]>>> = traced
        .iter()
        .map(|t| t.pts.iter().map(|p| p.visible.then_some(p.px)).collect())
        .collect();
    let ghost_lines: Vec<Vec<Option<[f64; 2]>>> = traced.iter().map(|t| t.ghost.clone()).collect();
    let bands: Vec<Vec<Option<BandSample>>> = traced.iter().map(|t| t.band.clone()).collect();
    let img = form_image(
        s,
        &main_lines,
        &ghost_lines,
        (s.stripe_model == StripeModel::Psf).then_some(&bands[..]),
        0x696E_7465_726E_616C,
    );

    // Truth.
    let every = ((s.truth_step_mm / s.sample_step_mm).round() as usize).max(1);
    let t = &rig.thread;
    let mut sides = Vec::new();
    for (sd, tr) in rig.sides.iter().zip(&traced) {
        let theta = sd.sign * std::f64::consts::FRAC_PI_2;
        let points: Vec<StripePoint> = tr.pts.iter().step_by(every).copied().collect();
        let z_lo = tr.pts.first().map_or(0.0, |p| p.real_mm[2]);
        let apexes = |offset: f64| {
            // Bisectors where the form coordinate is `offset` (0 crest, P/2 root).
            let base = t.phase + t.pitch * theta / std::f64::consts::TAU + offset;
            let k0 = ((z_lo - base) / t.pitch).ceil() as i64;
            let k1 = ((0.0 - base) / t.pitch).floor() as i64;
            (k0..=k1)
                .map(|k| {
                    let z = base + k as f64 * t.pitch;
                    let (p, _) = rig.stripe_point(sd, z);
                    let pv = sd.mirror.reflect_point(&p);
                    let px = rig.camera.project(&pv);
                    let vis = rig.lit(sd, &p)
                        && px.is_some_and(|q| rig.camera.in_image(q))
                        && rig.seen(sd, &p).is_some();
                    Apex {
                        z_mm: z,
                        radius_mm: p.y.abs(),
                        px: px.unwrap_or([f64::NAN; 2]),
                        visible: vis,
                    }
                })
                .collect::<Vec<_>>()
        };
        sides.push(SideTruth {
            name: sd.name.into(),
            mirror: sd.mirror_name.into(),
            theta_deg: theta.to_degrees(),
            points,
            crests: apexes(0.0),
            roots: apexes(0.5 * t.pitch),
        });
    }
    let visible_points = sides
        .iter()
        .map(|sd| sd.points.iter().filter(|p| p.visible).count())
        .sum();
    let truth = InternalTruth {
        scene: s.clone(),
        image_width: w,
        image_height: h,
        pitch_mm: t.pitch,
        taper_mm_per_m: t.taper * 1000.0,
        tooth_height_mm: t.tooth_height(),
        sharp_height_mm: t.sharp_height(),
        crest_radius_mm: t.crest_radius(),
        root_radius_mm: t.root_radius(),
        pitch_radius_mm: t.pitch_radius,
        prism_radius_mm: rig.prism_radius,
        rig: RigTruth::of(&rig, ([1.0, 0.0, 0.0], rig.sheet_x)),
        sides,
        visible_points,
    };
    Ok((img, truth))
}

/// Backward trace of pixel `(u, v)` through the mirror of side `side` (0 left, 1
/// right): the point where the reflected camera ray meets the laser plane `X = e`
/// (seed Eq. (4)-(6) and the un-mirroring of Eq. (8), in the equivalent real-space
/// form: intersecting the virtual ray with the virtual laser plane and reflecting back
/// gives the same point). `None` if the ray misses the prism face. For a pixel on the
/// stripe centre this is the real surface point; it checks the forward method.
pub fn trace_pixel(s: &InternalScene, side: usize, u: f64, v: f64) -> Option<V3> {
    let rig = Rig::new(s).ok()?;
    let sd = rig.sides.get(side)?;
    let o = rig.camera.centre;
    let d = rig.camera.ray(u, v);
    let t = sd.mirror.plane.intersect(&o, &d)?;
    let m = o + d * t;
    if t <= 0.0 || !rig.on_face(sd, &m) {
        return None;
    }
    let dr = sd.mirror.reflect_dir(&d);
    let laser = Plane::through(V3::new(rig.sheet_x, 0.0, 0.0), V3::x());
    let tl = laser.intersect(&m, &dr)?;
    Some(m + dr * tl)
}
