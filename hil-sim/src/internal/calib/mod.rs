//! Calibration images of the internal-thread rig (issue 7 item 3; seed 001 sec. 4.2,
//! the three-step method), with exact truth: the same camera (pose, intrinsics, lens
//! distortion `rig.distortion`), laser and prism as [`super::render_internal`].
//!
//! ```text
//!  CalibScene ─► Rig (render.rs: camera O_c, R, t; laser O_e, fan; mirrors I1, I2)
//!     (a) camera step   random target poses (render/target.rs) ─► camera_NN.png
//!     (b) laser step    boards across the laser axis, no prism:
//!                       board image (laser off)  ─► laser_NN_board.png
//!                       stripe image (room dark) ─► laser_NN_stripe.png
//!     (c) mirror step   prism in place, a dot target standing on face I1 / I2:
//!                       direct view + its mirror image in one frame ─► mirror_IK_NN.png
//!  ─► truth.json (every pose, point, pixel; planes in world and camera frames)
//!     camera_true.json (the exact camera as a `threadcam calibrate` file)
//! ```
//!
//! Frames and units: world = the seed's frame of sec. 3.1 (mm; origin on the prism's
//! top edge, `Z` the laser axis, see [`super::geometry`]); camera frame
//! `X_c = R X_w + t` (mm). A plane is `n . X = d`, `|n| = 1`. Pixels: house
//! convention (pixel centre = integer coordinate). Grey levels 0..=255.
//!
//! # Geometry, where the seed is vague
//!
//! * (a) Seed 4.2 a: 15 chessboard views "without the prism". Here: the poses of
//!   `threadcam-sim render-target` (random tilts 10-40 deg, the board filling 45-80 %
//!   of the image), in the camera frame; the prism plays no part.
//! * (b) Seed 4.2 b (Fig. 7): the board "fixed at the front of the camera", the laser
//!   projecting its plane onto it, then "moved to a different position along the
//!   laser axis". Read literally, the prism is not yet installed (it is in step c), so
//!   the fan falls straight down the laser axis: boards are placed across the axis
//!   (printed side up, facing laser and camera) at several heights `Z`, with small
//!   tilts. The default heights straddle `Z = -r`, where the camera sees the virtual
//!   stripe points of a thread (the mirrors map the lit meridian `Y = ∓r` to the
//!   plane `Z ≈ -r`), so the fitted plane is interpolated, not extrapolated, where
//!   it is used. Two images per pose: the board lit, laser off (for the board's
//!   pose), and the laser on in a dark room (the stripe: the board's print modulates
//!   the stripe's brightness, its albedo `1 - (1 - black/white) blackness`).
//!   The plane so calibrated is the emitted fan's plane. With the prism, the real
//!   stripe of side k lies in that plane mirrored in face k, and the virtual points
//!   the camera sees lie in the fan's plane itself (mirroring twice is the identity):
//!   this is why seed Eq. 6 intersects the camera ray with the laser plane directly
//!   and Eq. 8 then un-mirrors. In the seed's rig (and here) the fan plane `X = 0` is
//!   perpendicular to the prism edge, so both mirrors map it onto itself and real and
//!   virtual stripe points share it.
//! * (c) Seed 4.2 c: "a dot calibration target is added next to the prism" so the
//!   camera sees "the real image of the calibration target and the virtual image in
//!   the prism" at once. The seed's prism fills most of the field (faces clipped to
//!   the prism radius about the axis, as in [`super::render_internal`]), so the target
//!   stands in front of a face, between the face and the camera: a plate
//!   perpendicular to the face (within a tilt), its near edge `gap_mm` off the face,
//!   its printed side towards the camera. The camera sees the plate directly and,
//!   beside it, its mirror image through the unobstructed part of the face. Each
//!   pixel is ray-traced: the first of {plate, face} along the ray decides; a ray that
//!   meets the face first is reflected and may meet the plate's mirror image.
//!   Everything else (the scene behind) is a uniform `background` grey. Every dot
//!   must be visible in both views, or the scene is rejected.
//!
//! # Image formation
//!
//! The print is blurred exactly as [`crate::render::target`] blurs it (its pattern
//! model, through the local Jacobian of the pixel -> plane map, Gaussian PSF of
//! sigma `imaging.blur_px`), under the same light (white level, linear gradient,
//! vignetting). The stripe is lit inside the fan `gamma / 2` of the axis, on the
//! board's paper, and formed by the rig's stripe model (`rig.stripe_model`, as for
//! [`super::render_internal`]; issue 19 item 3):
//!
//! * **psf** (the command line's default): the optics of [`super::optics`], the very
//!   code the thread frames are formed with. The sheet (Gaussian thickness
//!   `rig.sheet_mm`, across the laser plane) lights a band on the board; per
//!   centre-line sample (about 0.05 px apart in the image) `c` is the centre line's
//!   pixel, `a = Q_x` the image of a step `x` away from the laser plane within the
//!   board (the board point moves along the in-board gradient `g` of the plane's
//!   distance, `dS/dx = g / |g|^2`), the weight the fan's power `dphi` times the
//!   image-to-surface area ratio `D / A` times the print's albedo at the point
//!   (`1 - (1 - black/white) blackness`, sharp: the PSF blurs it with the band), and
//!   `d1` the relative rate of `D` across the sheet (`A` is constant on a plane). The
//!   image is [`super::optics::splat`] with the PSF `imaging.blur_px`: the same lens
//!   blurs the print and the stripe. The straight stripe's cross-profile is then the
//!   Gaussian of sigma `sqrt(blur^2 + (sheet a . n)^2)` (`n` the image normal of the
//!   line; the optics module's "sheared straight line" case): the truth samples carry
//!   `a`, `n` and that width (`StripeSample`). The level: the 99th percentile of the
//!   samples' straight-stripe peaks on white paper is `laser_level`.
//! * **distance** (the renderer before issue 19): a Gaussian of sigma
//!   `hypot(rig.stripe_width_px, imaging.blur_px)` px across the exact line (laser
//!   plane ∩ board), by pixel distance through the same Jacobian, times the blurred
//!   print's albedo. Its width is the same at every pose.
//!
//! Additive Gaussian noise of sigma `imaging.noise`; rounding to u8.

mod calib_truth;
#[cfg(test)]
mod tests;
mod views;

pub use calib_truth::{
    CalibTruth, CameraPose, LaserViewTruth, MirrorPlaneTruth, MirrorViewTruth, PairTruth,
    PlaneTruth, StripeSample,
};
use views::{laser_view, mirror_view};

use image::GrayImage;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use super::geometry::{Plane as WPlane, V3};
use super::optics::{self, BandSample};
use super::render::{Rig, gauss, splitmix};
use super::{InternalError, InternalScene, StripeModel};
use crate::render::target::{
    Imaging, TargetCamera, TargetPattern, TargetPose, TargetTruth, ViewTruth, random_poses,
    render_target,
};

/// Margin of white paper around a board's printed pattern (in pattern spacings).
pub const PAPER_MARGIN_SPACINGS: f64 = 0.5;
/// Sampling step of the truth stripe centre line on a laser board (mm).
pub const STRIPE_TRUTH_STEP_MM: f64 = 0.5;
/// Smallest distance of a feature point from the image border (px).
pub const BORDER_MARGIN_PX: f64 = 12.0;
/// Step of the central differences across the sheet and along the line (mm) of the
/// psf model's band samples: the projection is linear over it to far below 1e-6 px.
pub const SHEET_DIFF_MM: f64 = 1e-3;

/// A board of the laser step, placed in the world (mm, degrees). Unrotated, the
/// pattern's x axis runs along world `Y` (along the stripe), its y axis along world
/// `X`, the printed side faces `+Z` (up, towards laser and camera).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardPlacement {
    /// World position of the centre of the printed pattern (mm).
    pub centre_mm: [f64; 3],
    /// Tilt about world `X` (deg).
    pub tilt_x_deg: f64,
    /// Tilt about world `Y` (deg).
    pub tilt_y_deg: f64,
    /// Rotation about the board's normal (deg).
    pub spin_deg: f64,
}

/// Which prism face.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MirrorName {
    /// The left face (world `-Y`), seen in the left image half.
    I1,
    /// The right face (world `+Y`).
    I2,
}

impl MirrorName {
    /// Index into the rig's sides (0 = I1, 1 = I2).
    pub fn index(self) -> usize {
        match self {
            MirrorName::I1 => 0,
            MirrorName::I2 => 1,
        }
    }
}

/// A dot target of the mirror step, standing on a prism face (mm, degrees). The plate
/// is spanned by a direction in the face (world `X`, turned by `spin_deg` about the
/// face normal) and the face normal (turned by `tilt_deg` about the first
/// direction); the pattern's rows run away from the face.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MirrorPlacement {
    /// The face.
    pub mirror: MirrorName,
    /// World `X` of the foot point on the face (mm).
    pub along_mm: f64,
    /// Depth of the foot point below the top edge: it is `(X, ∓a, -a)` (mm).
    pub depth_mm: f64,
    /// Gap between the face and the plate's near edge, along the plate (mm).
    pub gap_mm: f64,
    /// Rotation about the face normal (deg).
    pub spin_deg: f64,
    /// Tilt of the plate from perpendicular to the face (deg).
    pub tilt_deg: f64,
}

/// Everything that defines a calibration image set. Lengths mm, angles deg.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibScene {
    /// The rig (camera with its lens distortion, laser, prism; its stripe model,
    /// sheet and stripe width form the laser step's stripe, its thread is not used).
    /// The library's default keeps the rig's default, the distance model; the
    /// command line's is the psf model.
    pub rig: InternalScene,
    /// Light, blur and noise of every image.
    pub imaging: Imaging,
    /// Target of the camera step (a).
    pub camera_target: TargetPattern,
    /// Number of camera-step views (the seed takes 15).
    pub camera_views: usize,
    /// Board of the laser step (b).
    pub laser_target: TargetPattern,
    /// Board poses of the laser step (at least 2 for a plane).
    pub laser_boards: Vec<BoardPlacement>,
    /// Stripe peak level above the dark level, on white paper.
    pub laser_level: f64,
    /// Grey level of the dark room in the stripe images.
    pub dark_level: f64,
    /// Target of the mirror step (c).
    pub mirror_target: TargetPattern,
    /// Target placements of the mirror step (each shows one face).
    pub mirror_targets: Vec<MirrorPlacement>,
    /// Grey level of the scene behind targets and in the mirrors (mirror step).
    pub background: f64,
    /// Seed of the noise and of the camera-step poses.
    pub seed: u64,
}

impl Default for CalibScene {
    fn default() -> Self {
        let board = |x: f64, z: f64, tx: f64, ty: f64, spin: f64| BoardPlacement {
            centre_mm: [x, 0.0, z],
            tilt_x_deg: tx,
            tilt_y_deg: ty,
            spin_deg: spin,
        };
        let m = |mirror, along, depth, spin, tilt| MirrorPlacement {
            mirror,
            along_mm: along,
            depth_mm: depth,
            gap_mm: 2.0,
            spin_deg: spin,
            tilt_deg: tilt,
        };
        CalibScene {
            rig: InternalScene::default(),
            imaging: Imaging {
                blur_px: 1.0,
                noise: 1.0,
                white: 220.0,
                black: 30.0,
                light_gradient: 0.1,
                vignetting: 0.1,
            },
            camera_target: TargetPattern::Chessboard {
                cols: 9,
                rows: 6,
                square_mm: 4.0,
            },
            camera_views: 15,
            laser_target: TargetPattern::Chessboard {
                cols: 8,
                rows: 6,
                square_mm: 4.0,
            },
            laser_boards: vec![
                board(8.0, -25.0, 5.0, 0.0, 3.0),
                board(8.0, -37.0, 0.0, -6.0, -4.0),
                board(8.0, -49.0, -4.0, 4.0, 0.0),
            ],
            laser_level: 200.0,
            dark_level: 6.0,
            mirror_target: TargetPattern::Dots {
                cols: 7,
                rows: 5,
                pitch_mm: 2.5,
                diameter_mm: 1.25,
            },
            mirror_targets: vec![
                // I2's placements are I1's mirrored in the plane Y = 0 (spin and
                // tilt change sign).
                m(MirrorName::I1, -2.0, 14.0, 12.0, 10.0),
                m(MirrorName::I1, 4.0, 18.0, -12.0, 0.0),
                m(MirrorName::I1, 14.0, 16.0, 0.0, 0.0),
                m(MirrorName::I2, -2.0, 14.0, -12.0, -10.0),
                m(MirrorName::I2, 4.0, 18.0, 12.0, 0.0),
                m(MirrorName::I2, 14.0, 16.0, 0.0, 0.0),
            ],
            background: 40.0,
            seed: 0,
        }
    }
}

/// The calibration steps to render.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Steps {
    /// (a) camera.
    pub camera: bool,
    /// (b) laser plane.
    pub laser: bool,
    /// (c) mirrors.
    pub mirror: bool,
}

impl Steps {
    /// All three.
    pub const ALL: Steps = Steps {
        camera: true,
        laser: true,
        mirror: true,
    };
}

/// A rendered image set: `(file name, image)` pairs and the truth.
pub struct CalibSet {
    /// Images with their file names (relative to the output folder).
    pub images: Vec<(String, GrayImage)>,
    /// The truth.
    pub truth: CalibTruth,
}

fn arr(v: &V3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn mat(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    let mut o = [[0.0; 3]; 3];
    for (i, row) in o.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = m[(i, j)];
        }
    }
    o
}

fn pose_of(r: &Matrix3<f64>, t: &V3) -> CameraPose {
    let a = Rotation3::from_matrix(r).scaled_axis();
    TargetPose {
        rvec: [a.x, a.y, a.z],
        t: arr(t),
    }
}

/// A planar target (paper) in the camera frame: `X_c = R (x, y, 0) + t`.
#[derive(Debug, Clone, Copy)]
struct Surface {
    r: Matrix3<f64>,
    t: V3,
    /// Paper extent in target coordinates [x0, y0, x1, y1] (mm).
    paper: [f64; 4],
    /// `Some(k)`: the mirror image of a target, seen only through face `k`.
    via: Option<usize>,
}

impl Surface {
    fn normal(&self) -> V3 {
        self.r.column(2).into_owned()
    }

    /// Depth parameter `lambda` (ray `lambda (x, y, 1)`) and target coordinates.
    fn hit(&self, ray: &V3) -> Option<(f64, [f64; 2])> {
        let n = self.normal();
        let den = n.dot(ray);
        if den.abs() < 1e-12 {
            return None;
        }
        let lambda = n.dot(&self.t) / den;
        if !(lambda.is_finite() && lambda > 0.0) {
            return None;
        }
        let q = self.r.transpose() * (ray * lambda - self.t);
        Some((lambda, [q.x, q.y]))
    }

    fn on_paper(&self, p: [f64; 2]) -> bool {
        let [x0, y0, x1, y1] = self.paper;
        (x0..=x1).contains(&p[0]) && (y0..=y1).contains(&p[1])
    }

    fn point(&self, p: [f64; 2]) -> V3 {
        self.r * V3::new(p[0], p[1], 0.0) + self.t
    }
}

fn paper_of(t: &TargetPattern) -> [f64; 4] {
    let [x0, y0, x1, y1] = t.extent();
    let m = PAPER_MARGIN_SPACINGS * t.grid().2;
    [x0 - m, y0 - m, x1 + m, y1 + m]
}

/// The scene's fixed parts: the rig, its camera as a [`TargetCamera`] and the
/// undistorted ray of every pixel centre (with a one-pixel border).
struct Bench {
    rig: Rig,
    cam: TargetCamera,
    /// World-to-camera rotation and translation.
    r: Matrix3<f64>,
    t: V3,
    w: usize,
    h: usize,
    /// (w + 2) x (h + 2) normalised rays (x, y, 1); NaN where undistortion fails.
    rays: Vec<V3>,
    /// The faces' planes in the camera frame: (n, d).
    faces: [(V3, f64); 2],
}

impl Bench {
    fn new(s: &CalibScene) -> Result<Self, InternalError> {
        let rig = Rig::new(&s.rig)?;
        let c = &rig.camera;
        let cam = TargetCamera {
            width: c.width,
            height: c.height,
            fx: c.fx,
            fy: c.fy,
            skew: 0.0,
            cx: c.cx,
            cy: c.cy,
            distortion: s.rig.distortion,
            telecentric_px_per_mm: None,
        };
        cam.validate()
            .map_err(|e| InternalError::Image(e.to_string()))?;
        let (w, h) = (c.width as usize, c.height as usize);
        let unit = TargetPose {
            rvec: [0.0; 3],
            t: [0.0, 0.0, 1.0],
        };
        let mut rays = Vec::with_capacity((w + 2) * (h + 2));
        for j in 0..h + 2 {
            for i in 0..w + 2 {
                let p = cam
                    .back_project(&unit, i as f64 - 1.0, j as f64 - 1.0)
                    .unwrap_or([f64::NAN; 2]);
                rays.push(V3::new(p[0], p[1], 1.0));
            }
        }
        let face = |k: usize| {
            let pl = rig.sides[k].mirror.plane;
            let n = c.rot * pl.n;
            (n, pl.d + n.dot(&c.t()))
        };
        let faces = [face(0), face(1)];
        Ok(Bench {
            faces,
            r: c.rot,
            t: c.t(),
            rig,
            cam,
            w,
            h,
            rays,
        })
    }

    fn ray(&self, i: isize, j: isize) -> V3 {
        let k = (j + 1) as usize * (self.w + 2) + (i + 1) as usize;
        self.rays
            .get(k)
            .copied()
            .unwrap_or(V3::new(f64::NAN, f64::NAN, 1.0))
    }

    fn to_world(&self, p: &V3) -> V3 {
        self.r.transpose() * (p - self.t)
    }

    fn plane_truth(&self, p: &WPlane) -> PlaneTruth {
        let n = self.r * p.n;
        PlaneTruth {
            n_world: arr(&p.n),
            d_world: p.d,
            n_camera: arr(&n),
            d_camera: p.d + n.dot(&self.t),
        }
    }

    /// Exact (distorted) pixel of a camera-frame point.
    fn project(&self, p: &V3) -> Option<[f64; 2]> {
        let pose = TargetPose {
            rvec: [0.0; 3],
            t: arr(p),
        };
        self.cam.project(&pose, 0.0, 0.0)
    }

    fn in_image(&self, q: [f64; 2]) -> bool {
        let m = BORDER_MARGIN_PX;
        q[0] >= m && q[1] >= m && q[0] <= self.w as f64 - 1.0 - m && q[1] <= self.h as f64 - 1.0 - m
    }

    /// Face `k` hit by the ray `lambda ray` (camera frame), as `lambda`.
    fn face_hit(&self, k: usize, ray: &V3) -> Option<f64> {
        let side = self.rig.sides.get(k)?;
        let (n, d) = *self.faces.get(k)?;
        let den = n.dot(ray);
        if den.abs() < 1e-12 {
            return None;
        }
        let lambda = d / den;
        if !(lambda.is_finite() && lambda > 0.0) {
            return None;
        }
        let m = self.to_world(&(ray * lambda));
        let on = m.z <= 1e-9 && m.y * side.sign >= -1e-9 && m.x.hypot(m.y) <= self.rig.prism_radius;
        on.then_some(lambda)
    }

    /// The camera-frame mirror `k`: linear part and offset (`X' = L X + o`).
    fn mirror(&self, k: usize) -> (Matrix3<f64>, V3) {
        let (n, d) = self.faces[k];
        (Matrix3::identity() - 2.0 * n * n.transpose(), 2.0 * d * n)
    }

    /// What the pixel ray `ray` meets first: `(surface index, target coordinates)`.
    fn first_hit(&self, ray: &V3, surfaces: &[Surface], prism: bool) -> Option<(usize, [f64; 2])> {
        let mut direct: Option<(f64, usize, [f64; 2])> = None;
        for (k, s) in surfaces.iter().enumerate() {
            if s.via.is_some() {
                continue;
            }
            if let Some((l, p)) = s.hit(ray)
                && s.on_paper(p)
                && direct.is_none_or(|d| l < d.0)
            {
                direct = Some((l, k, p));
            }
        }
        if prism {
            let face = (0..2)
                .filter_map(|k| self.face_hit(k, ray).map(|l| (l, k)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((lm, m)) = face
                && direct.is_none_or(|d| lm < d.0)
            {
                let mut best: Option<(f64, usize, [f64; 2])> = None;
                for (k, s) in surfaces.iter().enumerate() {
                    if s.via != Some(m) {
                        continue;
                    }
                    if let Some((l, p)) = s.hit(ray)
                        && l > lm
                        && s.on_paper(p)
                        && best.is_none_or(|b| l < b.0)
                    {
                        best = Some((l, k, p));
                    }
                }
                return best.map(|b| (b.1, b.2));
            }
        }
        direct.map(|d| (d.1, d.2))
    }

    /// Target coordinates of pixel `(i, j)` on surface `s` and the Jacobian
    /// d(x, y)/d(u, v) by central differences.
    fn local(&self, s: &Surface, i: isize, j: isize) -> Option<([f64; 2], [[f64; 2]; 2])> {
        let p = s.hit(&self.ray(i, j))?.1;
        let l = s.hit(&self.ray(i - 1, j))?.1;
        let r = s.hit(&self.ray(i + 1, j))?.1;
        let u = s.hit(&self.ray(i, j - 1))?.1;
        let d = s.hit(&self.ray(i, j + 1))?.1;
        let jac = [
            [0.5 * (r[0] - l[0]), 0.5 * (d[0] - u[0])],
            [0.5 * (r[1] - l[1]), 0.5 * (d[1] - u[1])],
        ];
        jac.iter()
            .flatten()
            .chain(&p)
            .all(|x| x.is_finite())
            .then_some((p, jac))
    }

    /// Renders: `shade(surface, xy, jacobian, light)` gives the grey level of a pixel
    /// that sees a surface (`light` = the white level there); others get `background`.
    fn render(
        &self,
        surfaces: &[Surface],
        prism: bool,
        imaging: &Imaging,
        background: f64,
        seed: u64,
        shade: impl Fn(usize, [f64; 2], &[[f64; 2]; 2], f64) -> f64,
    ) -> GrayImage {
        let (w, h) = (self.w, self.h);
        let key = splitmix(seed ^ 0x6361_6C69_6272_6174);
        let (cxi, cyi) = (0.5 * (w as f64 - 1.0), 0.5 * (h as f64 - 1.0));
        let r2max = (cxi * cxi + cyi * cyi).max(1.0);
        let mut img = GrayImage::new(w as u32, h as u32);
        for (k, px) in img.pixels_mut().enumerate() {
            let (i, j) = ((k % w) as isize, (k / w) as isize);
            let ray = self.ray(i, j);
            let (du, dv) = (i as f64 - cxi, j as f64 - cyi);
            let light = imaging.white
                * (1.0 - imaging.light_gradient * i as f64 / w as f64)
                * (1.0 - imaging.vignetting * (du * du + dv * dv) / r2max);
            let mut v = background;
            if ray.x.is_finite()
                && let Some((si, _)) = self.first_hit(&ray, surfaces, prism)
                && let Some(s) = surfaces.get(si)
                && let Some((p, jac)) = self.local(s, i, j)
            {
                v = shade(si, p, &jac, light);
            }
            if imaging.noise > 0.0 {
                v += imaging.noise * gauss(key, k as u64);
            }
            px.0[0] = v.round().clamp(0.0, 255.0) as u8;
        }
        img
    }
}

/// A `w x h` image of the levels `level(pixel index)` plus the noise that
/// [`Bench::render`] adds (same key from `seed`), rounded and clamped to u8.
fn finish(w: u32, h: u32, level: impl Fn(usize) -> f64, noise: f64, seed: u64) -> GrayImage {
    let key = splitmix(seed ^ 0x6361_6C69_6272_6174);
    let mut img = GrayImage::new(w, h);
    for (k, px) in img.pixels_mut().enumerate() {
        let mut v = level(k);
        if noise > 0.0 {
            v += noise * gauss(key, k as u64);
        }
        px.0[0] = v.round().clamp(0.0, 255.0) as u8;
    }
    img
}

/// Pixel distance of an in-plane distance `dist` (mm) whose in-plane gradient is the
/// unit `n`, through the Jacobian `j` = d(x, y)/d(u, v).
fn px_distance(dist: f64, n: [f64; 2], j: &[[f64; 2]; 2]) -> f64 {
    let gu = n[0] * j[0][0] + n[1] * j[1][0];
    let gv = n[0] * j[0][1] + n[1] * j[1][1];
    let g = gu.hypot(gv);
    if g > 0.0 { dist / g } else { f64::INFINITY }
}

fn rot_deg(axis: V3, deg: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), deg.to_radians()).into_inner()
}

fn validate(s: &CalibScene) -> Result<(), InternalError> {
    let im = |m: &str| Err(InternalError::Image(m.into()));
    let levels = [s.laser_level, s.dark_level, s.background];
    if levels
        .iter()
        .any(|v| !(v.is_finite() && (0.0..=255.0).contains(v)))
    {
        return im("laser level, dark level and background must be within 0..=255");
    }
    if !(s.imaging.blur_px.is_finite() && (0.0..=20.0).contains(&s.imaging.blur_px)) {
        return im("blur must be within 0..=20 px");
    }
    let nums = [
        s.imaging.noise,
        s.imaging.white,
        s.imaging.black,
        s.imaging.light_gradient,
        s.imaging.vignetting,
    ];
    if nums.iter().any(|v| !v.is_finite() || *v < 0.0) || s.imaging.light_gradient >= 1.0 {
        return im("imaging levels must be finite and >= 0, the light gradient < 1");
    }
    if s.rig.stripe_model == StripeModel::Psf {
        if s.imaging.blur_px < 0.3 {
            return im("the psf stripe model needs a blur sigma >= 0.3 px");
        }
        if !(s.rig.sheet_mm.is_finite() && (0.0..=1.0).contains(&s.rig.sheet_mm)) {
            return im("the laser sheet's sigma must be within 0..=1 mm");
        }
    }
    let rig = |m: String| Err(InternalError::Rig(m));
    for b in &s.laser_boards {
        let v = [b.tilt_x_deg, b.tilt_y_deg, b.spin_deg];
        if b.centre_mm.iter().chain(&v).any(|x| !x.is_finite()) {
            return rig("laser board placements must be finite".into());
        }
        if b.tilt_x_deg.abs() > 60.0 || b.tilt_y_deg.abs() > 60.0 {
            return rig("laser board tilts must be within -60..60 deg".into());
        }
    }
    for m in &s.mirror_targets {
        let v = [m.along_mm, m.depth_mm, m.gap_mm, m.spin_deg, m.tilt_deg];
        if v.iter().any(|x| !x.is_finite()) || m.depth_mm < 0.0 || m.gap_mm < 0.0 {
            return rig("mirror placements must be finite, depth and gap >= 0".into());
        }
        if m.tilt_deg.abs() > 45.0 {
            return rig("mirror target tilt must be within -45..45 deg".into());
        }
    }
    Ok(())
}

/// Renders the calibration images of `steps` and the truth.
pub fn render_calib(s: &CalibScene, steps: Steps) -> Result<CalibSet, InternalError> {
    validate(s)?;
    let bench = Bench::new(s)?;
    let c = &bench.rig.camera;
    let laser_world = WPlane::through(bench.rig.laser, V3::x());
    let mut images = Vec::new();

    // (a) Camera step: the views of `render-target`.
    let mut camera_views = Vec::new();
    if steps.camera && s.camera_views > 0 {
        let poses = random_poses(&bench.cam, &s.camera_target, s.camera_views, s.seed, 10.0)
            .map_err(|e| InternalError::Image(e.to_string()))?;
        for (k, pose) in poses.iter().enumerate() {
            let (img, pts) = render_target(
                &bench.cam,
                &s.camera_target,
                &s.imaging,
                pose,
                s.seed.wrapping_add(k as u64),
            )
            .map_err(|e| InternalError::Image(e.to_string()))?;
            let name = format!("camera_{k:02}.png");
            camera_views.push(ViewTruth {
                image: name.clone(),
                pose: *pose,
                image_points: pts,
            });
            images.push((name, img));
        }
    }
    let camera_step = TargetTruth {
        camera: bench.cam.clone(),
        target: s.camera_target,
        imaging: s.imaging.clone(),
        seed: s.seed,
        object_points: s.camera_target.points(),
        views: camera_views,
    };

    // (b) Laser step: boards across the laser axis, no prism.
    let mut laser_views = Vec::new();
    if steps.laser {
        for (k, b) in s.laser_boards.iter().enumerate() {
            let (v, board, stripe) = laser_view(&bench, s, b, &laser_world, k)?;
            images.push((v.board_image.clone(), board));
            images.push((v.stripe_image.clone(), stripe));
            laser_views.push(v);
        }
    }

    // (c) Mirror step: a target on a face, direct and mirrored.
    let mut mirror_views = Vec::new();
    if steps.mirror {
        let mut count = [0usize; 2];
        for (k, m) in s.mirror_targets.iter().enumerate() {
            let idx = m.mirror.index();
            let name = format!("mirror_{:?}_{:02}.png", m.mirror, count[idx]);
            count[idx] += 1;
            let (v, img) = mirror_view(&bench, s, m, name, k)?;
            images.push((v.image.clone(), img));
            mirror_views.push(v);
        }
    }

    let truth = CalibTruth {
        scene: s.clone(),
        image_width: c.width,
        image_height: c.height,
        camera_k: mat(&c.k()),
        distortion: s.rig.distortion,
        camera_r: mat(&c.rot),
        camera_t: arr(&c.t()),
        laser_plane: bench.plane_truth(&laser_world),
        mirrors: bench
            .rig
            .sides
            .iter()
            .map(|sd| MirrorPlaneTruth {
                name: sd.mirror_name.into(),
                plane: bench.plane_truth(&sd.mirror.plane),
            })
            .collect(),
        camera_step,
        laser_views,
        mirror_views,
    };
    Ok(CalibSet { images, truth })
}
