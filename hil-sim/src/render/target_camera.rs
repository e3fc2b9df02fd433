//! The camera of [`super::target`]: a pinhole with hil-sim's lens model
//! ([`super::lens`]) or a telecentric (affine) camera, target poses (Rodrigues vector
//! and translation), and the pixel -> target-plane map with its local Jacobian. See
//! [`super::target`]'s module doc for the conventions.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use super::SceneError;
use super::lens::{distort, undistort};

/// The simulated camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetCamera {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length along u, px (pinhole).
    pub fx: f64,
    /// Focal length along v, px (pinhole).
    pub fy: f64,
    /// Skew, px (pinhole; usually 0).
    #[serde(default)]
    pub skew: f64,
    /// Principal point u, px.
    pub cx: f64,
    /// Principal point v, px.
    pub cy: f64,
    /// Distortion [k1, k2, p1, p2, k3] on normalised coordinates (pinhole only).
    #[serde(default)]
    pub distortion: [f64; 5],
    /// Telecentric (affine) camera with this magnification, px per mm; then fx, fy,
    /// skew and distortion are ignored.
    #[serde(default)]
    pub telecentric_px_per_mm: Option<f64>,
}

impl Default for TargetCamera {
    fn default() -> Self {
        TargetCamera {
            width: 1280,
            height: 960,
            fx: 1400.0,
            fy: 1396.0,
            skew: 0.0,
            cx: 652.0,
            cy: 471.0,
            distortion: [-0.21, 0.12, 0.0008, -0.0005, -0.03],
            telecentric_px_per_mm: None,
        }
    }
}

/// A target pose: `X_c = R(rvec) X_w + t` (rad, mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetPose {
    /// Rodrigues rotation vector, rad.
    pub rvec: [f64; 3],
    /// Translation, mm.
    pub t: [f64; 3],
}

impl TargetPose {
    fn rotation(&self) -> Matrix3<f64> {
        Rotation3::from_scaled_axis(Vector3::from(self.rvec)).into_inner()
    }
}

impl TargetCamera {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), SceneError> {
        let bad = |w: &str| Err(SceneError::Camera(w.to_string()));
        if self.width < 16 || self.height < 16 || self.width > 16_384 || self.height > 16_384 {
            return bad("image size must be within 16..=16384 px");
        }
        let nums = [self.fx, self.fy, self.skew, self.cx, self.cy];
        if nums.iter().chain(&self.distortion).any(|v| !v.is_finite()) {
            return bad("camera parameters must be finite");
        }
        match self.telecentric_px_per_mm {
            Some(m) if !(m.is_finite() && m > 0.0) => bad("magnification must be > 0"),
            None if !(self.fx > 0.0 && self.fy > 0.0) => bad("focal lengths must be > 0"),
            _ => Ok(()),
        }
    }

    /// Projects a target point (X, Y, 0) mm to its (distorted) pixel; `None` behind
    /// the camera.
    pub fn project(&self, pose: &TargetPose, x: f64, y: f64) -> Option<[f64; 2]> {
        let r = pose.rotation();
        let pc = r * Vector3::new(x, y, 0.0) + Vector3::from(pose.t);
        if let Some(m) = self.telecentric_px_per_mm {
            return Some([m * pc.x + self.cx, m * pc.y + self.cy]);
        }
        if pc.z <= 1e-9 {
            return None;
        }
        let (xd, yd) = distort(&self.distortion, pc.x / pc.z, pc.y / pc.z);
        Some([
            self.fx * xd + self.skew * yd + self.cx,
            self.fy * yd + self.cy,
        ])
    }

    /// The target-plane point (X, Y) mm seen at pixel (u, v); `None` if that pixel's
    /// ray misses the plane or cannot be undistorted.
    pub fn back_project(&self, pose: &TargetPose, u: f64, v: f64) -> Option<[f64; 2]> {
        let r = pose.rotation();
        let rt = r.transpose();
        let t = Vector3::from(pose.t);
        // X_w = R^T (X_c - t); the ray is X_c = o + lambda d.
        let (o, d) = if let Some(m) = self.telecentric_px_per_mm {
            (
                Vector3::new((u - self.cx) / m, (v - self.cy) / m, 0.0),
                Vector3::new(0.0, 0.0, 1.0),
            )
        } else {
            let yd = (v - self.cy) / self.fy;
            let xd = (u - self.cx - self.skew * yd) / self.fx;
            let (x, y) = undistort(&self.distortion, xd, yd, self.fx, self.fy)?;
            (Vector3::zeros(), Vector3::new(x, y, 1.0))
        };
        let ow = rt * (o - t);
        let dw = rt * d;
        if dw.z.abs() < 1e-12 {
            return None;
        }
        let lambda = -ow.z / dw.z;
        if self.telecentric_px_per_mm.is_none() && lambda <= 0.0 {
            return None;
        }
        let p = ow + dw * lambda;
        (p.x.is_finite() && p.y.is_finite()).then_some([p.x, p.y])
    }
}

/// The world-plane point of every pixel centre, with a one-pixel border, so the local
/// Jacobian d(X, Y)/d(u, v) comes from central differences.
pub(super) struct PlaneMap {
    pub(super) w: usize,
    pub(super) h: usize,
    /// (w + 2) x (h + 2) points, NaN where the ray misses the plane.
    pts: Vec<[f64; 2]>,
}

impl PlaneMap {
    pub(super) fn new(cam: &TargetCamera, pose: &TargetPose) -> Self {
        let (w, h) = (cam.width as usize, cam.height as usize);
        let mut pts = Vec::with_capacity((w + 2) * (h + 2));
        for j in 0..h + 2 {
            for i in 0..w + 2 {
                let p = cam
                    .back_project(pose, i as f64 - 1.0, j as f64 - 1.0)
                    .unwrap_or([f64::NAN; 2]);
                pts.push(p);
            }
        }
        PlaneMap { w, h, pts }
    }

    fn at(&self, i: usize, j: usize) -> [f64; 2] {
        self.pts
            .get((j + 1) * (self.w + 2) + i + 1)
            .copied()
            .unwrap_or([f64::NAN; 2])
    }

    /// World point of pixel (i, j) and the Jacobian [[dX/du, dX/dv], [dY/du, dY/dv]].
    pub(super) fn point_and_jacobian(&self, i: usize, j: usize) -> ([f64; 2], [[f64; 2]; 2]) {
        let g = |di: isize, dj: isize| {
            let ii = (i as isize + di + 1) as usize;
            let jj = (j as isize + dj + 1) as usize;
            self.pts
                .get(jj * (self.w + 2) + ii)
                .copied()
                .unwrap_or([f64::NAN; 2])
        };
        let (l, r, u, d) = (g(-1, 0), g(1, 0), g(0, -1), g(0, 1));
        (
            self.at(i, j),
            [
                [0.5 * (r[0] - l[0]), 0.5 * (d[0] - u[0])],
                [0.5 * (r[1] - l[1]), 0.5 * (d[1] - u[1])],
            ],
        )
    }
}

/// Pixel distance of a signed world distance `dist` whose world gradient is `n` (unit):
/// `dist / |n^T J|` with J = d(X, Y)/d(u, v).
pub(super) fn px_distance(dist: f64, n: [f64; 2], j: &[[f64; 2]; 2]) -> f64 {
    let gu = n[0] * j[0][0] + n[1] * j[1][0];
    let gv = n[0] * j[0][1] + n[1] * j[1][1];
    let g = (gu * gu + gv * gv).sqrt();
    if g > 0.0 { dist / g } else { f64::INFINITY }
}
