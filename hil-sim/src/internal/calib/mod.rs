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

pub mod cli;
#[cfg(test)]
mod tests;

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

/// A plane in the world and in the camera frame (`n . X = d`, mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlaneTruth {
    /// Unit normal, world.
    pub n_world: [f64; 3],
    /// Offset, world (mm).
    pub d_world: f64,
    /// Unit normal, camera frame.
    pub n_camera: [f64; 3],
    /// Offset, camera frame (mm).
    pub d_camera: f64,
}

/// A pose in the camera frame, `X_c = R(rvec) X_target + t` (rad, mm).
pub type CameraPose = TargetPose;

/// One stripe centre-line sample on a laser board.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StripeSample {
    /// Exact (distorted) pixel of the centre line.
    pub px: [f64; 2],
    /// The 3D point, camera frame (mm).
    pub camera_mm: [f64; 3],
    /// The image of the sheet's thickness direction at the point, `a = Q_x` (px per
    /// mm of distance from the laser plane, moving within the board; module doc,
    /// "Image formation"). Zero in truth files written before issue 19.
    #[serde(default)]
    pub sheet_px_per_mm: [f64; 2],
    /// Unit normal of the imaged centre line at the point (px frame).
    #[serde(default)]
    pub normal: [f64; 2],
    /// The closed-form Gaussian sigma of the stripe's cross-profile there (px): the
    /// psf model's `sqrt(blur^2 + (sheet a . n)^2)`, the distance model's
    /// `hypot(stripe_width_px, blur_px)`. Zero in truth files written before issue 19.
    #[serde(default)]
    pub width_px: f64,
}

/// Truth of one laser-step pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaserViewTruth {
    /// Board image (laser off), relative to the truth file.
    pub board_image: String,
    /// Stripe image (laser on, room dark).
    pub stripe_image: String,
    /// The placement.
    pub placement: BoardPlacement,
    /// Board pose, camera frame.
    pub pose: CameraPose,
    /// The board's plane (world and camera frames; normal towards the camera).
    pub board_plane: PlaneTruth,
    /// Exact pixel of every pattern point, in pattern order.
    pub image_points: Vec<[f64; 2]>,
    /// Samples of the stripe centre line on the printed area, lit and in the image.
    pub stripe: Vec<StripeSample>,
}

/// One real/virtual dot pair of the mirror step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairTruth {
    /// Real dot centre, camera frame (mm).
    pub real_mm: [f64; 3],
    /// Its mirror image, camera frame (mm).
    pub virtual_mm: [f64; 3],
    /// Pixel of the real dot centre (direct view).
    pub real_px: [f64; 2],
    /// Pixel of the virtual dot centre (through the mirror).
    pub virtual_px: [f64; 2],
}

/// Truth of one mirror-step image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MirrorViewTruth {
    /// Image, relative to the truth file.
    pub image: String,
    /// The placement.
    pub placement: MirrorPlacement,
    /// The real target's pose, camera frame.
    pub real_pose: CameraPose,
    /// Pose of its mirror image as a (proper) planar target, camera frame.
    pub virtual_pose: CameraPose,
    /// Every dot, pattern order.
    pub pairs: Vec<PairTruth>,
}

/// A mirror's truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MirrorPlaneTruth {
    /// "I1" or "I2".
    pub name: String,
    /// The plane, normal towards the reflecting side (the camera).
    pub plane: PlaneTruth,
}

/// The truth file of a calibration image set.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CalibTruth {
    /// The scene.
    pub scene: CalibScene,
    /// Image width (px).
    pub image_width: u32,
    /// Image height (px).
    pub image_height: u32,
    /// Intrinsic matrix K (row-major).
    pub camera_k: [[f64; 3]; 3],
    /// Distortion `[k1, k2, p1, p2, k3]`.
    pub distortion: [f64; 5],
    /// World-to-camera rotation R (row-major).
    pub camera_r: [[f64; 3]; 3],
    /// Translation t (`X_c = R X_w + t`).
    pub camera_t: [f64; 3],
    /// The laser (fan) plane; its camera-frame form is what step (b) calibrates.
    pub laser_plane: PlaneTruth,
    /// The mirrors I1, I2.
    pub mirrors: Vec<MirrorPlaneTruth>,
    /// Step (a): the camera-step views, in `render-target`'s truth format.
    pub camera_step: TargetTruth,
    /// Step (b).
    pub laser_views: Vec<LaserViewTruth>,
    /// Step (c).
    pub mirror_views: Vec<MirrorViewTruth>,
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

/// Board pose of a laser-step placement: world rotation and the world point of the
/// pattern origin.
fn board_world(b: &BoardPlacement, t: &TargetPattern) -> (Matrix3<f64>, V3) {
    // Unrotated: pattern x -> world Y, y -> world X, z -> world -Z (printed side up).
    let r0 = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let r = rot_deg(V3::x(), b.tilt_x_deg)
        * rot_deg(V3::y(), b.tilt_y_deg)
        * r0
        * rot_deg(V3::z(), b.spin_deg);
    let [x0, y0, x1, y1] = t.extent();
    let centre = V3::new(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0);
    let origin = V3::from(b.centre_mm) - r * centre;
    (r, origin)
}

type LaserOut = (LaserViewTruth, GrayImage, GrayImage);

fn laser_view(
    bench: &Bench,
    s: &CalibScene,
    b: &BoardPlacement,
    laser_world: &WPlane,
    k: usize,
) -> Result<LaserOut, InternalError> {
    let (rw, ow) = board_world(b, &s.laser_target);
    let surf = Surface {
        r: bench.r * rw,
        t: bench.r * ow + bench.t,
        paper: paper_of(&s.laser_target),
        via: None,
    };
    let bad = |m: String| InternalError::Rig(format!("laser board {k}: {m}"));
    // Every pattern point in the image; the printed side towards the camera.
    if surf.normal().dot(&surf.t) <= 0.0 {
        return Err(bad("the camera sees the board's back".into()));
    }
    let pts: Vec<[f64; 2]> = s
        .laser_target
        .points()
        .iter()
        .map(|p| {
            bench
                .project(&surf.point(*p))
                .filter(|q| bench.in_image(*q))
        })
        .collect::<Option<_>>()
        .ok_or_else(|| bad("a board point lies outside the image".into()))?;
    let laser = bench.rig.laser;
    let half_fan = bench.rig.half_fan;
    let normal_w = rw.column(2).into_owned();
    let lit = |p_w: &V3| {
        let inc = p_w - laser;
        let in_fan = inc.y.abs().atan2(-inc.z) <= half_fan + 1e-12;
        // The printed side (-z of the board) faces the laser.
        in_fan && (laser - p_w).dot(&normal_w) < 0.0
    };
    // In-plane gradient of the laser plane's signed distance, board coordinates.
    let g_w = laser_world.n - laser_world.n.dot(&normal_w) * normal_w;
    let g_len = g_w.norm();
    if g_len < 1e-6 {
        return Err(bad("the board is parallel to the laser plane".into()));
    }
    let g_b = rw.transpose() * (g_w / g_len);
    let gdir = [g_b.x, g_b.y].map(|x| x / g_b.x.hypot(g_b.y));
    let sigma = s.rig.stripe_width_px.hypot(s.imaging.blur_px);
    let im = &s.imaging;
    let pattern = s.laser_target;
    let surfaces = [surf];
    let board = bench.render(
        &surfaces,
        false,
        im,
        s.background,
        s.seed ^ (2 * k as u64 + 1) << 8,
        {
            |_, p, j, light| {
                let q = pattern.blackness(p, j, im.blur_px);
                light + (im.black - light) * q
            }
        },
    );
    let ratio = if im.white > 0.0 {
        im.black / im.white
    } else {
        0.0
    };
    // The centre line (laser plane ∩ board) and the sheet's direction within the
    // board: `dS/dx = g / |g|^2` moves a point by `x` mm off the laser plane.
    let dir_w = laser_world.n.cross(&normal_w).normalize();
    let across_w = g_w / (g_len * g_len);
    // A point on both planes: the board centre moved along g within the board.
    let centre_w = V3::from(b.centre_mm);
    let p0 = centre_w - (g_w / g_len) * (laser_world.signed_distance(&centre_w) / g_len);
    let proj = |p_w: &V3| bench.project(&(bench.r * p_w + bench.t));
    let local = |p_w: &V3| {
        let q = rw.transpose() * (p_w - ow);
        [q.x, q.y]
    };
    let sheet = s.rig.sheet_mm;
    let psf = s.rig.stripe_model == StripeModel::Psf;
    // The band's image at a centre-line point: `a = Q_x` and the line's image
    // tangent `Q_t` (px per mm), by central differences of `h` mm.
    let h = SHEET_DIFF_MM;
    let band_at = |p_w: &V3| -> Option<([f64; 2], [f64; 2], [f64; 2])> {
        let c = proj(p_w)?;
        let (xp, xm) = (proj(&(p_w + across_w * h))?, proj(&(p_w - across_w * h))?);
        let (tp, tm) = (proj(&(p_w + dir_w * h))?, proj(&(p_w - dir_w * h))?);
        let a = [(xp[0] - xm[0]) / (2.0 * h), (xp[1] - xm[1]) / (2.0 * h)];
        let t = [(tp[0] - tm[0]) / (2.0 * h), (tp[1] - tm[1]) / (2.0 * h)];
        Some((c, a, t))
    };
    let unit_normal = |t: [f64; 2]| {
        let l = t[0].hypot(t[1]);
        [-t[1] / l, t[0] / l]
    };
    let width_at = |a: [f64; 2], n: [f64; 2]| {
        if psf {
            let an = sheet * (a[0] * n[0] + a[1] * n[1]);
            (im.blur_px * im.blur_px + an * an).sqrt()
        } else {
            sigma
        }
    };
    let [x0, y0, x1, y1] = pattern.extent();
    let reach = (x1 - x0).hypot(y1 - y0);
    let stripe = if psf {
        let (w, hgt) = (bench.w as u32, bench.h as u32);
        let Some((_, _, t0)) = band_at(&p0) else {
            return Err(bad("the stripe's centre is not imaged".into()));
        };
        // About 0.05 px between samples in the image.
        let step = 0.05 / t0[0].hypot(t0[1]).max(1e-9);
        let n = (reach / step).ceil() as i64;
        let ident = [[1.0, 0.0], [0.0, 1.0]];
        // (sample on white paper, its albedo, its tangent per sample)
        let mut raw: Vec<(BandSample, f64, [f64; 2])> = Vec::new();
        for i in -n..=n {
            let p_w = p0 + dir_w * (i as f64 * step);
            let q = local(&p_w);
            if !(surf.on_paper(q) && lit(&p_w)) {
                continue;
            }
            let Some((c, a, t)) = band_at(&p_w) else {
                continue;
            };
            // Image area per dz dx at x = -h, +h (D), the surface's is 1 / |g|.
            let d_at = |x: f64| -> Option<f64> {
                let p = p_w + across_w * x;
                let (tp, tm) = (proj(&(p + dir_w * h))?, proj(&(p - dir_w * h))?);
                let tt = [(tp[0] - tm[0]) / (2.0 * h), (tp[1] - tm[1]) / (2.0 * h)];
                Some((tt[0] * a[1] - tt[1] * a[0]).abs())
            };
            let d0 = (t[0] * a[1] - t[1] * a[0]).abs();
            let (Some(dp), Some(dm)) = (d_at(h), d_at(-h)) else {
                continue;
            };
            if d0.is_nan() || d0 <= 0.0 {
                continue;
            }
            // The fan's angle per mm along the line, seen from the laser.
            let r = p_w - bench.rig.laser;
            let dphi = r.cross(&dir_w).norm() / r.norm_squared();
            let albedo = 1.0 - (1.0 - ratio) * pattern.blackness(q, &ident, 0.0);
            raw.push((
                BandSample {
                    c,
                    a,
                    w: dphi * d0 * g_len * step,
                    d1: (dp - dm) / (2.0 * h * d0),
                },
                albedo,
                [t[0] * step, t[1] * step],
            ));
        }
        let mut peaks: Vec<f64> = raw
            .iter()
            .filter_map(|(b, _, t)| optics::line_peak(b, *t, sheet, im.blur_px))
            .collect();
        peaks.sort_by(f64::total_cmp);
        let scale = match peaks.get(peaks.len() * 99 / 100) {
            Some(&m) if m > 0.0 => s.laser_level / m,
            _ => 0.0,
        };
        let bands: Vec<BandSample> = raw
            .iter()
            .map(|(b, albedo, _)| BandSample {
                w: b.w * albedo * scale,
                ..*b
            })
            .collect();
        let mut buf = vec![0.0; bench.w * bench.h];
        optics::splat(&bands, sheet, im.blur_px, w, hgt, &mut buf);
        finish(
            w,
            hgt,
            |k| s.dark_level + buf.get(k).copied().unwrap_or(0.0),
            im.noise,
            s.seed ^ (2 * k as u64 + 2) << 8,
        )
    } else {
        bench.render(
            &surfaces,
            false,
            &Imaging {
                light_gradient: 0.0,
                vignetting: 0.0,
                ..im.clone()
            },
            s.dark_level,
            s.seed ^ (2 * k as u64 + 2) << 8,
            |_, p, j, _| {
                let p_c = surf.point(p);
                let p_w = bench.to_world(&p_c);
                let mut v = s.dark_level;
                if lit(&p_w) {
                    let dist = laser_world.signed_distance(&p_w) / g_len;
                    let d = px_distance(dist, gdir, j);
                    if d.abs() < 8.0 * sigma {
                        let albedo = 1.0 - (1.0 - ratio) * pattern.blackness(p, j, im.blur_px);
                        v += s.laser_level * albedo * (-d * d / (2.0 * sigma * sigma)).exp();
                    }
                }
                v
            },
        )
    };
    // Truth samples of the centre line on the printed area.
    let n = (reach / STRIPE_TRUTH_STEP_MM).ceil() as i64;
    let mut samples = Vec::new();
    for i in -n..=n {
        let p_w = p0 + dir_w * (i as f64 * STRIPE_TRUTH_STEP_MM);
        let q = local(&p_w);
        if !((x0..=x1).contains(&q[0]) && (y0..=y1).contains(&q[1]) && lit(&p_w)) {
            continue;
        }
        let p_c = bench.r * p_w + bench.t;
        if let Some(px) = bench.project(&p_c).filter(|q| bench.in_image(*q))
            && let Some((_, a, t)) = band_at(&p_w)
        {
            let normal = unit_normal(t);
            samples.push(StripeSample {
                px,
                camera_mm: arr(&p_c),
                sheet_px_per_mm: a,
                normal,
                width_px: width_at(a, normal),
            });
        }
    }
    if samples.len() < 2 {
        return Err(bad(
            "the laser stripe misses the board's printed area".into()
        ));
    }
    let board_plane = WPlane::through(ow, -normal_w);
    let truth = LaserViewTruth {
        board_image: format!("laser_{k:02}_board.png"),
        stripe_image: format!("laser_{k:02}_stripe.png"),
        placement: *b,
        pose: pose_of(&surf.r, &surf.t),
        board_plane: bench.plane_truth(&board_plane),
        image_points: pts,
        stripe: samples,
    };
    Ok((truth, board, stripe))
}

fn mirror_view(
    bench: &Bench,
    s: &CalibScene,
    m: &MirrorPlacement,
    name: String,
    k: usize,
) -> Result<(MirrorViewTruth, GrayImage), InternalError> {
    let idx = m.mirror.index();
    let side = bench.rig.sides[idx];
    let bad = |w: String| InternalError::Rig(format!("mirror target {k} ({:?}): {w}", m.mirror));
    let n_m = side.mirror.plane.n;
    let foot = V3::new(m.along_mm, side.sign * m.depth_mm, -m.depth_mm);
    // In-face direction (world X turned about the normal), plate direction away from
    // the face (the normal turned about the in-face direction by the tilt).
    let e1 = rot_deg(n_m, m.spin_deg) * V3::x();
    let e2 = rot_deg(e1, m.tilt_deg) * n_m;
    let mut ex = e1;
    // Printed side towards the camera: the target's +z (ex x e2) points away from it.
    if ex.cross(&e2).dot(&(foot - bench.rig.camera.centre)) < 0.0 {
        ex = -ex;
    }
    let ez = ex.cross(&e2);
    let rw = Matrix3::from_columns(&[ex, e2, ez]);
    let paper = paper_of(&s.mirror_target);
    let [x0, _, x1, _] = s.mirror_target.extent();
    // Paper's near edge (y = paper y0) at `gap` from the face, centred on the foot.
    let ow = foot + e2 * (m.gap_mm - paper[1]) - ex * (0.5 * (x0 + x1));
    let real = Surface {
        r: bench.r * rw,
        t: bench.r * ow + bench.t,
        paper,
        via: None,
    };
    let (l, o) = bench.mirror(idx);
    let d3 = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
    let virt = Surface {
        r: l * real.r * d3,
        t: l * real.t + o,
        paper,
        via: Some(idx),
    };
    let surfaces = [real, virt];
    // Every dot: real in front of the face, seen directly; virtual through the face.
    let mut pairs = Vec::new();
    for p in s.mirror_target.points() {
        let pr = real.point(p);
        let pv = l * pr + o;
        if side.mirror.plane.signed_distance(&bench.to_world(&pr)) <= 0.0 {
            return Err(bad("the target reaches behind the face".into()));
        }
        let qr = bench.project(&pr).filter(|q| bench.in_image(*q));
        let qv = bench.project(&pv).filter(|q| bench.in_image(*q));
        let (Some(qr), Some(qv)) = (qr, qv) else {
            return Err(bad(
                "a dot or its mirror image lies outside the image".into()
            ));
        };
        // The dot's centre and a ring around it (0.45 pitch) must be seen whole.
        let ring = 0.45 * s.mirror_target.grid().2;
        let sees = |want: usize| {
            (0..=8).all(|a| {
                let ang = std::f64::consts::TAU * a as f64 / 8.0;
                let rr = if a == 8 { 0.0 } else { ring };
                let q = real.point([p[0] + rr * ang.cos(), p[1] + rr * ang.sin()]);
                let q = if want == 1 { l * q + o } else { q };
                bench
                    .first_hit(&(q / q.z), &surfaces, true)
                    .is_some_and(|(si, _)| si == want)
            })
        };
        if !sees(0) {
            return Err(bad("a dot is hidden from the camera (by the prism)".into()));
        }
        if !sees(1) {
            return Err(bad(
                "a dot's mirror image is not seen through the face (off the face, or behind the target)"
                    .into(),
            ));
        }
        pairs.push(PairTruth {
            real_mm: arr(&pr),
            virtual_mm: arr(&pv),
            real_px: qr,
            virtual_px: qv,
        });
    }
    let im = &s.imaging;
    let pattern = s.mirror_target;
    let img = bench.render(
        &surfaces,
        true,
        im,
        s.background,
        s.seed ^ ((k as u64 + 1) << 20),
        |_, p, j, light| {
            let q = pattern.blackness(p, j, im.blur_px);
            light + (im.black - light) * q
        },
    );
    let truth = MirrorViewTruth {
        image: name,
        placement: *m,
        real_pose: pose_of(&real.r, &real.t),
        virtual_pose: pose_of(&virt.r, &virt.t),
        pairs,
    };
    Ok((truth, img))
}
