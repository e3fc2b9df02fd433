//! How the camera sees the 3-D thread (issue 17, item 1): the [`View`] and the
//! projection of 3-D world points onto the plate (axial) plane.
//!
//! # 3-D world frame (mm)
//!
//! `x` is the thread axis, `y` is "up" (the radial direction of the upper axial
//! section, as in [`super::profile`]), `z = x × y` points **toward the camera**. The
//! axial section is the plane `z = 0` (the "plate plane": where a calibration plate
//! through the axis lies); its points are the world points `(X, Y)` the homography
//! `H` maps to (undistorted) pixels.
//!
//! # Views
//!
//! - [`View::Flat`]: the old model, a plane object in the plate plane (the axial
//!   section); the renderer is bit for bit what it was before the helix.
//! - [`View::Telecentric`] (default): rays parallel to the unit view direction `v`
//!   (pointing from the object toward the camera). With `tilt_deg = [t0, t1]`,
//!   `v = (sin t1, sin t0, sqrt(1 - sin^2 t1 - sin^2 t0))`, so that a plate vector
//!   along x is foreshortened by exactly `cos t1` and one along y by `cos t0`, the
//!   factors of `H`'s `F = diag(cos t1, cos t0)`. No tilt: `v = +z`. The image of a
//!   3-D point is its projection along `v` onto the plate plane, mapped by `H` (with
//!   both tilts non-zero the true orthographic map of the plate also has a shear of
//!   `sin t0 sin t1`, which `H` omits: the camera is this projection followed by `H`).
//! - [`View::Pinhole`]: a physical pinhole camera. Its centre is
//!   `C = Ry(AY) Rx(AX) (0, 0, D)` with `D = camera_distance_mm` and
//!   `[AX, AY] = camera_tilt_deg` (`Rx`, `Ry` the right-handed rotations about the
//!   world x and y axes), its optical axis passes through the world origin, which
//!   images at the principal point `centre_px` (default the image centre), and its
//!   roll puts the image of the thread axis at `axis_angle_deg` as for the other
//!   views. `K = [[f, 0, cx], [0, f, cy], [0, 0, 1]]` with `f = D / mm_per_px` (so the
//!   scale at the world origin is `mm_per_px`), and `H = K [r1 r2 t]` where
//!   `[R | t]`, `t = -R C`, maps world to camera coordinates (OpenCV convention: camera
//!   x right, y down, z forward). With zero tilt `H` equals the telecentric `H` of
//!   the same camera. With a lens, `K` is the lens's camera matrix (its `fx, fy, cx,
//!   cy`): the scale at the origin is then `D / fx`. `tilt_deg` and `perspective`
//!   must be zero (the pose says everything).
//!
//! Every 3-D point on the ray of a plate point `(X, Y)` lies in the plane through the
//! plate line `{x = X, z = 0}` that contains `C` (pinhole) or `v` (telecentric): its
//! points are `(X + kappa z, y, z)` with `kappa = (C_x - X) / C_z` or `v_x / v_z`, and
//! a point `(y, z)` of that plane projects onto the plate at
//! `Y' = C_y + (y - C_y) C_z / (C_z - z)` (pinhole) or `Y' = y - (v_y / v_z) z`
//! (telecentric): `Proj::kappa`, `Proj::project`.

use serde::{Deserialize, Serialize};

use super::SceneError;
use super::geometry::Homography;

/// How the camera sees the thread (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum View {
    /// The axial section as a plane object (the old model; flat templates).
    Flat,
    /// The 3-D helical thread through a telecentric lens (the default: the seed's
    /// optics).
    #[default]
    Telecentric,
    /// The 3-D helical thread through a pinhole camera at `camera_distance_mm`.
    Pinhole,
}

impl View {
    /// `"flat"`, `"telecentric"` or `"pinhole"` (the truth's `projection`).
    pub fn name(self) -> &'static str {
        match self {
            View::Flat => "flat",
            View::Telecentric => "telecentric",
            View::Pinhole => "pinhole",
        }
    }
}

/// Default pinhole camera distance from the axis point at the world origin (mm).
pub const DEFAULT_CAMERA_DISTANCE_MM: f64 = 300.0;

/// A 3-D vector `[x, y, z]`.
pub(crate) type V3 = [f64; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn scale(a: V3, k: f64) -> V3 {
    [a[0] * k, a[1] * k, a[2] * k]
}
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn unit(a: V3) -> V3 {
    scale(a, 1.0 / dot(a, a).sqrt())
}

/// The telecentric view direction for `tilt_deg = [t0, t1]` (see the module doc);
/// `None` if `sin^2 t0 + sin^2 t1 >= 1`.
pub fn telecentric_direction(tilt_deg: [f64; 2]) -> Option<V3> {
    let vx = tilt_deg[1].to_radians().sin();
    let vy = tilt_deg[0].to_radians().sin();
    let z2 = 1.0 - vx * vx - vy * vy;
    (z2 > 1e-6).then(|| [vx, vy, z2.sqrt()])
}

/// The pinhole camera centre `Ry(AY) Rx(AX) (0, 0, D)` (world mm).
pub fn pinhole_centre(distance_mm: f64, tilt_deg: [f64; 2]) -> V3 {
    let (sa, ca) = tilt_deg[0].to_radians().sin_cos();
    let (sb, cb) = tilt_deg[1].to_radians().sin_cos();
    let d = distance_mm;
    [d * ca * sb, -d * sa, d * ca * cb]
}

/// The pinhole camera's rotation `R` (rows: camera x, y, z axes in world
/// coordinates), for centre `c` and axis angle `axis_deg`.
pub fn pinhole_rotation(c: V3, axis_deg: f64) -> [V3; 3] {
    let cz = unit(scale(c, -1.0));
    let ex = [1.0, 0.0, 0.0];
    let u = unit(sub(ex, scale(cz, dot(ex, cz))));
    let w = cross(cz, u);
    let (sa, ca) = axis_deg.to_radians().sin_cos();
    let cx = [
        ca * u[0] + sa * w[0],
        ca * u[1] + sa * w[1],
        ca * u[2] + sa * w[2],
    ];
    let cy = [
        ca * w[0] - sa * u[0],
        ca * w[1] - sa * u[1],
        ca * w[2] - sa * u[2],
    ];
    [cx, cy, cz]
}

/// `H = K [r1 r2 t]` (world plate mm -> undistorted px) for camera matrix `k`
/// (row-major), centre `c` and rotation `r`.
pub fn pinhole_homography(k: [f64; 9], c: V3, r: [V3; 3]) -> Option<Homography> {
    let t = [-dot(r[0], c), -dot(r[1], c), -dot(r[2], c)];
    // [r1 r2 t]: columns = R e_x, R e_y, t.
    let m = [
        [r[0][0], r[0][1], t[0]],
        [r[1][0], r[1][1], t[1]],
        [r[2][0], r[2][1], t[2]],
    ];
    let mut h = [[0.0; 3]; 3];
    for (i, hi) in h.iter_mut().enumerate() {
        for (j, hij) in hi.iter_mut().enumerate() {
            *hij = (0..3).map(|l| k[3 * i + l] * m[l][j]).sum();
        }
    }
    Homography::from_matrix(h)
}

/// The projection of 3-D points onto the plate plane `z = 0` (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Proj {
    /// Along the unit direction `v` (toward the camera), `v_z > 0`.
    Tele { v: V3 },
    /// Through the camera centre `c`, `c_z > 0`.
    Pin { c: V3 },
}

impl Proj {
    /// The shear of the ray plane of plate line `x = X`: its points are
    /// `(X + kappa z, y, z)`.
    pub(crate) fn kappa(&self, x: f64) -> f64 {
        match *self {
            Proj::Tele { v } => v[0] / v[2],
            Proj::Pin { c } => (c[0] - x) / c[2],
        }
    }

    /// The plate coordinate `Y'` of the point `(y, z)` of a ray plane.
    pub(crate) fn project(&self, y: f64, z: f64) -> f64 {
        match *self {
            Proj::Tele { v } => y - v[1] / v[2] * z,
            Proj::Pin { c } => c[1] + (y - c[1]) * c[2] / (c[2] - z),
        }
    }

    /// Coefficients `(A, B, E)` of the curve `Y'(R cos t, R sin t) = T`, written as
    /// `A cos t + B sin t = E`; `A cos t + B sin t - E` has the sign of `Y' - T`.
    pub(crate) fn level_coefficients(&self, r: f64, target: f64) -> (f64, f64, f64) {
        match *self {
            Proj::Tele { v } => (r, -r * v[1] / v[2], target),
            // (R cos t - Cy) Cz = (T - Cy)(Cz - R sin t), times Cz - R sin t > 0.
            Proj::Pin { c } => (r * c[2], r * (target - c[1]), target * c[2]),
        }
    }

    /// The angle `beta` such that `Y'` increases with the radius along direction
    /// `theta` iff `cos(theta + beta) > 0`.
    pub(crate) fn monotone_shift(&self) -> f64 {
        match *self {
            Proj::Tele { v } => (v[1] / v[2]).atan(),
            Proj::Pin { c } => c[1].atan2(c[2]),
        }
    }

    /// The 3-D point on the ray of plate point `(x, y)` at camera-ward depth `z`.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) fn ray_point(&self, x: f64, y: f64, z: f64) -> V3 {
        match *self {
            Proj::Tele { v } => [x + v[0] / v[2] * z, y + v[1] / v[2] * z, z],
            Proj::Pin { c } => {
                let s = z / c[2];
                [x + s * (c[0] - x), y + s * (c[1] - y), z]
            }
        }
    }
}

/// Check the view-specific camera parameters.
pub(crate) fn validate(cam: &super::CameraParams) -> Result<(), SceneError> {
    let bad = |w: &str| Err(SceneError::Camera(w.to_string()));
    if !cam.camera_distance_mm.is_finite() || !cam.camera_tilt_deg.iter().all(|v| v.is_finite()) {
        return bad("camera distance and tilt must be finite numbers");
    }
    match cam.view {
        View::Flat => Ok(()),
        View::Telecentric => {
            if telecentric_direction(cam.tilt_deg).is_none() {
                return bad("telecentric tilts too large: sin^2 t0 + sin^2 t1 must be < 1");
            }
            Ok(())
        }
        View::Pinhole => {
            if cam.tilt_deg != [0.0, 0.0] || cam.perspective != [0.0, 0.0] {
                return bad(
                    "with the pinhole view, tilt_deg and perspective must be 0 (use camera_tilt_deg)",
                );
            }
            if cam.camera_distance_mm <= 0.0 {
                return bad("camera distance must be > 0");
            }
            if cam.camera_tilt_deg.iter().any(|t| t.abs() >= 60.0) {
                return bad("camera tilts must be within +-60 degrees");
            }
            Ok(())
        }
    }
}
