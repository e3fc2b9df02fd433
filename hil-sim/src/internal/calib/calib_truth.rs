//! The truth file of [`super`]'s calibration images (`truth.json` of
//! `threadcam-sim render-internal-calib`): per step the exact planes, poses and stripe
//! samples. Lengths in mm (the seed's world frame), pixels in the house convention.

use super::*;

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
