//! The pinhole camera of seed 000 Eq. (1): intrinsics M_in, a pose [R T], and the full
//! projection world -> distorted pixel with the distortion model of
//! [`super::distortion`].

use super::distortion::Distortion;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Intrinsic parameters, the camera matrix
/// `[[alpha, gamma, u0], [0, beta, v0], [0, 0, 1]]` (all in pixels; seed 000 Eq. 1,
/// Zhang's notation).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along u, px (alpha, fx).
    pub alpha: f64,
    /// Focal length along v, px (beta, fy).
    pub beta: f64,
    /// Skew, px (gamma); 0 for square pixel axes.
    pub gamma: f64,
    /// Principal point u, px.
    pub u0: f64,
    /// Principal point v, px.
    pub v0: f64,
}

impl Intrinsics {
    /// The 3x3 camera matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.alpha, self.gamma, self.u0, 0.0, self.beta, self.v0, 0.0, 0.0, 1.0,
        )
    }

    /// Row-major 9 numbers, as the calibration file stores them.
    pub fn to_row_major(&self) -> [f64; 9] {
        [
            self.alpha, self.gamma, self.u0, 0.0, self.beta, self.v0, 0.0, 0.0, 1.0,
        ]
    }

    /// Normalised coordinates of a pixel: K^-1 [u v 1].
    pub fn normalise(&self, u: f64, v: f64) -> (f64, f64) {
        let y = (v - self.v0) / self.beta;
        let x = (u - self.u0 - self.gamma * y) / self.alpha;
        (x, y)
    }

    /// Pixel of normalised coordinates: K [x y 1].
    pub fn denormalise(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.alpha * x + self.gamma * y + self.u0,
            self.beta * y + self.v0,
        )
    }
}

/// A view's pose: world (target plane, mm or the model's unit) -> camera frame,
/// `X_c = R X_w + t`, with R as a Rodrigues rotation vector (axis times angle, rad).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rotation vector, rad.
    pub rvec: [f64; 3],
    /// Translation, in the world unit.
    pub t: [f64; 3],
}

impl Pose {
    /// The rotation matrix R.
    pub fn rotation(&self) -> Matrix3<f64> {
        Rotation3::from_scaled_axis(Vector3::from(self.rvec)).into_inner()
    }

    /// From a rotation matrix (re-orthogonalised by nalgebra) and a translation.
    pub fn from_rt(r: &Matrix3<f64>, t: Vector3<f64>) -> Self {
        let rot = Rotation3::from_matrix(r);
        let a = rot.scaled_axis();
        Pose {
            rvec: [a.x, a.y, a.z],
            t: [t.x, t.y, t.z],
        }
    }

    /// The plane-to-image homography K [r1 r2 t] of this pose (seed 000 Eq. 1), scaled
    /// so `H[2][2] = 1` when that entry is not zero.
    pub fn homography(&self, k: &Intrinsics) -> Matrix3<f64> {
        let r = self.rotation();
        let mut m = Matrix3::zeros();
        m.set_column(0, &r.column(0));
        m.set_column(1, &r.column(1));
        m.set_column(2, &Vector3::from(self.t));
        let mut h = k.matrix() * m;
        let s = h[(2, 2)];
        if s != 0.0 && s.is_finite() {
            h /= s;
        }
        h
    }
}

/// Projects a point of the target plane (X, Y, 0) through pose, distortion and
/// intrinsics to a (distorted) pixel. `None` if the point lies in the plane of the
/// camera centre (z = 0 in the camera frame) or the result is not finite.
pub fn project(
    k: &Intrinsics,
    d: &Distortion,
    r: &Matrix3<f64>,
    t: &[f64; 3],
    x: f64,
    y: f64,
) -> Option<(f64, f64)> {
    let xc = r[(0, 0)] * x + r[(0, 1)] * y + t[0];
    let yc = r[(1, 0)] * x + r[(1, 1)] * y + t[1];
    let zc = r[(2, 0)] * x + r[(2, 1)] * y + t[2];
    if zc.abs() < 1e-300 || !zc.is_finite() {
        return None;
    }
    let (xn, yn) = (xc / zc, yc / zc);
    let (xd, yd) = d.distort(xn, yn);
    Some(k.denormalise(xd, yd))
}
