//! Calibration of the internal-thread rig (issue 7 item 3): seed 001 sec. 4.2, the
//! three-step method. Step (a), the camera, is `threadcam calibrate` (Zhang's method,
//! [`threadcam_host::calib`]); this module does steps (b) and (c) on top of its result and
//! produces the [`InternalRig`] (camera frame, mm).
//!
//! ```text
//!  camera calibration (K, distortion) ─┐
//!  (b) per pose: board image ─► corners ─► pose (planar PnP + LM) ─► board plane
//!                stripe image ─► column centroids (inside the board, uniform print)
//!                ─► undistort ─► ray ∩ board plane ─► 3D stripe points
//!      all poses ─► least-squares (total) plane ─► laser_plane           [laser.rs]
//!      per pose: stripe widths w, band factor g (board pose, laser plane)
//!      all poses ─► w^2 = sigma_psf^2 + g^2 s^2 (least squares)
//!               ─► psf_sigma_px, sheet_mm (issue 19 item 3)          [psf.rs]
//!  (c) per image: dot grid A ─► mask ─► dot grid B (target and its mirror image)
//!                ─► poses ─► 3D dots ─► label pairing (grid symmetries)
//!                ─► perpendicular-bisector plane (SVD over pairs)          [mirror.rs]
//!      per face: LM on the reprojection of both views (mirror + one pose per image)
//!  ─► InternalRig::merge_into(camera calibration JSON) ─► RIG.json
//! ```
//!
//! Units: pixels (house convention: pixel centre = integer coordinate), mm, radians
//! inside, degrees in reports. Planes `n . X = d`, `|n| = 1`, camera frame. Sign
//! conventions of the output: the laser plane's `d > 0` (the normal points from the
//! camera towards the plane); a mirror's `d < 0` (the normal points to the reflecting
//! side, where the camera is: seed Eq. 8, "d is negative when n is facing the
//! origin"). I1 is the face seen in the left image half (its camera-facing normal has
//! `n_x < 0`), I2 the right (seed 3.1: the sensor is split between the faces).
//!
//! What the laser plane means: step (b) is done without the prism (seed 4.2 b; it is
//! installed in step c), so the plane fitted is the emitted fan's plane. The camera
//! sees a thread's stripe through face k as virtual points, and these lie in exactly
//! that plane (the fan, mirrored by face k onto the thread, mirrored again by the
//! camera's view through face k, is the fan again): seed Eq. 6 intersects the camera
//! ray with it, Eq. 8 un-mirrors. The real stripe of side k lies in the fan's plane
//! mirrored in face k; in the seed's layout (fan perpendicular to the prism edge)
//! both faces map the fan's plane onto itself.

pub mod laser;
pub mod mirror;
pub mod pnp;
pub mod psf;
pub mod stripe;

use crate::rig::{InternalRig, Plane};
use nalgebra::{DMatrix, DVector, Vector3};
use serde::Serialize;
use std::path::{Path, PathBuf};
use threadcam_host::calib::camera::Intrinsics;
use threadcam_host::calib::detect::{DetectError, TargetSpec};
use threadcam_host::calib::distortion::Distortion;
use threadcam_host::calib::io::{CalibFileError, Calibration};

pub use laser::{LaserFit, LaserPose, fit_laser_plane};
pub use mirror::{MirrorFit, MirrorImage, fit_mirrors};

/// Laser-step poses needed at least (seed 4.2 b: "two or more").
pub const MIN_LASER_POSES: usize = 2;
/// Stripe points per laser pose needed at least.
pub const MIN_STRIPE_POINTS: usize = 20;
/// Smallest ratio of the stripe points' second to first principal spread: below it
/// the points are (nearly) on one line and do not fix a plane.
pub const MIN_PLANE_SPREAD_RATIO: f64 = 0.02;
/// Largest RMS (mm) of `|virtual - mirror(real)|` over a mirror image's pairs for the
/// two grids to be taken as a target and its mirror image.
pub const MAX_PAIR_RMS_MM: f64 = 0.2;

/// Why the internal-rig calibration failed. Every variant is bad input (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum InternalCalibError {
    /// The camera calibration file is unreadable or invalid.
    #[error("camera calibration {path}: {source}")]
    CameraFile {
        /// The file.
        path: PathBuf,
        /// Why.
        source: CalibFileError,
    },
    /// The camera calibration has no intrinsics (a homography-only file).
    #[error(
        "camera calibration {path} has no `camera_matrix` (run `threadcam calibrate --images ...` on target views first)"
    )]
    NoCameraMatrix {
        /// The file.
        path: PathBuf,
    },
    /// A target was not found in an image (or the image is unreadable).
    #[error("{path}: {source}")]
    Detect {
        /// The image.
        path: PathBuf,
        /// Why.
        source: DetectError,
    },
    /// The stripe image cannot be read.
    #[error("{path}: cannot read the image: {detail}")]
    Unreadable {
        /// The image.
        path: PathBuf,
        /// The decoder's message.
        detail: String,
    },
    /// Board and stripe images differ in number.
    #[error(
        "{boards} laser board images but {stripes} stripe images: give one board image per stripe image, same order"
    )]
    LaserCountMismatch {
        /// Board images.
        boards: usize,
        /// Stripe images.
        stripes: usize,
    },
    /// Board and stripe images differ in size.
    #[error("{path}: image is {got:?} px, its board image {want:?} px")]
    SizeMismatch {
        /// The stripe image.
        path: PathBuf,
        /// Its size.
        got: (usize, usize),
        /// The board image's size.
        want: (usize, usize),
    },
    /// Too few laser poses.
    #[error("the laser plane needs at least {need} board poses, {got} given")]
    TooFewLaserPoses {
        /// Given.
        got: usize,
        /// Needed.
        need: usize,
    },
    /// Too few stripe centres found on a board.
    #[error(
        "{path}: only {found} stripe centres on the board (at least {need}): is the laser on the board's printed area, the room dark?"
    )]
    NoStripe {
        /// The stripe image.
        path: PathBuf,
        /// Found.
        found: usize,
        /// Needed.
        need: usize,
    },
    /// The board pose could not be computed.
    #[error("{path}: the target's pose cannot be computed ({reason})")]
    Pose {
        /// The image.
        path: PathBuf,
        /// Why.
        reason: &'static str,
    },
    /// The stripe points do not fix a plane.
    #[error(
        "degenerate laser geometry: the stripe points lie on (nearly) one line (spread ratio {ratio:.2e} < {min:.2e}); move the board along the laser axis between poses"
    )]
    DegenerateLaser {
        /// Second / first principal spread.
        ratio: f64,
        /// Threshold.
        min: f64,
    },
    /// A mirror image does not show a target and its mirror image.
    #[error(
        "{path}: the two targets found are not a target and its mirror image (pair RMS {rms_mm:.3} mm > {max_mm} mm)"
    )]
    NotAReflection {
        /// The image.
        path: PathBuf,
        /// Best pairing's RMS.
        rms_mm: f64,
        /// Threshold.
        max_mm: f64,
    },
    /// A face got no mirror image.
    #[error(
        "no mirror image shows face {mirror} (give at least one per face: I1 left image half, I2 right)"
    )]
    NoMirrorImages {
        /// "I1" or "I2".
        mirror: &'static str,
    },
    /// Too few mirror images overall.
    #[error("the mirrors need at least 2 images (one per face), {got} given")]
    TooFewMirrorImages {
        /// Given.
        got: usize,
    },
    /// The mirror refinement failed.
    #[error("face {mirror}: the refinement failed ({reason})")]
    Refine {
        /// "I1" or "I2".
        mirror: &'static str,
        /// Why.
        reason: &'static str,
    },
}

/// The calibrated camera: intrinsics and distortion (from `threadcam calibrate`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Intrinsics (px).
    pub k: Intrinsics,
    /// Distortion.
    pub dist: Distortion,
}

impl CameraModel {
    /// Unnormalised camera-frame ray `(x, y, 1)` of a distorted pixel; `None` where
    /// the distortion cannot be inverted.
    pub fn ray(&self, u: f64, v: f64) -> Option<Vector3<f64>> {
        let (xd, yd) = self.k.normalise(u, v);
        let (x, y) = self.dist.undistort(xd, yd)?;
        Some(Vector3::new(x, y, 1.0))
    }

    /// Distorted pixel of a camera-frame point; `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        if !(p.z > 1e-9 && p.z.is_finite()) {
            return None;
        }
        let (xd, yd) = self.dist.distort(p.x / p.z, p.y / p.z);
        let (u, v) = self.k.denormalise(xd, yd);
        (u.is_finite() && v.is_finite()).then_some((u, v))
    }
}

/// A camera calibration file: the model and the file's JSON object (kept whole, so
/// the rig keys are added to it).
#[derive(Clone, Debug)]
pub struct CameraFile {
    /// The camera.
    pub camera: CameraModel,
    /// Image size, when the file has it.
    pub image_size: Option<(u32, u32)>,
    /// The whole JSON object.
    pub json: serde_json::Map<String, serde_json::Value>,
}

impl CameraFile {
    /// Reads and checks a `threadcam calibrate` output file; it must hold a camera
    /// matrix.
    pub fn load(path: &Path) -> Result<Self, InternalCalibError> {
        let err = |source| InternalCalibError::CameraFile {
            path: path.to_path_buf(),
            source,
        };
        let text = threadcam_host::files::read_to_string(path).map_err(|e| {
            err(CalibFileError::Io {
                path: path.to_path_buf(),
                source: e.into_io(),
            })
        })?;
        let cal = Calibration::from_json_str(&text).map_err(err)?;
        let k = cal
            .camera
            .ok_or_else(|| InternalCalibError::NoCameraMatrix {
                path: path.to_path_buf(),
            })?;
        let json = match serde_json::from_str::<serde_json::Value>(&text) {
            Ok(serde_json::Value::Object(m)) => m,
            _ => return Err(err(CalibFileError::NotAnObject)),
        };
        Ok(CameraFile {
            camera: CameraModel {
                k,
                dist: cal.distortion,
            },
            image_size: cal.image_size,
            json,
        })
    }
}

/// The inputs of steps (b) and (c).
#[derive(Clone, Debug)]
pub struct Inputs {
    /// Laser step: (board image, stripe image) per pose.
    pub laser: Vec<(PathBuf, PathBuf)>,
    /// The laser step's board.
    pub laser_target: TargetSpec,
    /// Mirror step images.
    pub mirror: Vec<PathBuf>,
    /// The mirror step's target.
    pub mirror_target: TargetSpec,
    /// Refine each mirror by LM on the reprojection of both views (else the
    /// closed-form bisector plane is kept).
    pub refine: bool,
}

/// The result: the rig and how well each part fitted.
#[derive(Clone, Debug, Serialize)]
pub struct InternalCalibReport {
    /// The laser plane and its fit.
    pub laser: LaserFit,
    /// Mirrors I1, I2 and their fits.
    pub mirrors: [MirrorFit; 2],
    /// Per mirror image: which face, pairing residual.
    pub mirror_images: Vec<MirrorImage>,
}

impl InternalCalibReport {
    /// The rig with camera `cam`.
    pub fn rig(&self, cam: &CameraFile) -> InternalRig {
        InternalRig {
            camera: cam.camera.k,
            distortion: cam.camera.dist,
            image_size: cam.image_size,
            laser_plane: self.laser.plane,
            mirrors: [self.mirrors[0].plane, self.mirrors[1].plane],
            ghost: None,
            psf_sigma_px: None,
            sheet_mm: None,
        }
    }
}

/// Steps (b) and (c) of seed 4.2 with the camera of `cam` (module doc).
pub fn calibrate_internal(
    cam: &CameraModel,
    inputs: &Inputs,
) -> Result<InternalCalibReport, InternalCalibError> {
    let laser = fit_laser_plane(cam, &inputs.laser, &inputs.laser_target)?;
    let (mirrors, mirror_images) =
        fit_mirrors(cam, &inputs.mirror, &inputs.mirror_target, inputs.refine)?;
    Ok(InternalCalibReport {
        laser,
        mirrors,
        mirror_images,
    })
}

/// Angle between two planes' normals, degrees (orientation ignored).
pub fn normal_angle_deg(a: &Plane, b: &Plane) -> f64 {
    // atan2 of |sin| and |cos|: accurate for tiny angles, where acos is not.
    let (na, nb) = (a.normal(), b.normal());
    na.cross(&nb).norm().atan2(na.dot(&nb).abs()).to_degrees()
}

/// Central-difference Jacobian of `f` at `p` (steps relative to each parameter's size,
/// at least `h0`). `None` where `f` is undefined.
pub(crate) fn numeric_jacobian(
    f: &impl Fn(&DVector<f64>) -> Option<DVector<f64>>,
    p: &DVector<f64>,
    h0: f64,
) -> Option<DMatrix<f64>> {
    let r0 = f(p)?;
    let mut jac = DMatrix::zeros(r0.len(), p.len());
    for j in 0..p.len() {
        let h = h0.max(1e-7 * p[j].abs());
        let mut a = p.clone();
        let mut b = p.clone();
        a[j] += h;
        b[j] -= h;
        let (ra, rb) = (f(&a)?, f(&b)?);
        if ra.len() != r0.len() || rb.len() != r0.len() {
            return None;
        }
        jac.set_column(j, &((ra - rb) / (2.0 * h)));
    }
    Some(jac)
}

#[cfg(test)]
mod tests;
