//! Lens distortion: the radial + tangential model of both seeds (seed 001 sec. 4.2 a;
//! seed 000 Eq. 2 gives its coefficients in the same order), Brown-Conrady as OpenCV
//! writes it, acting on **normalised** image coordinates (x, y) = ((u-u0)/f, ..), i.e.
//! after removing the camera matrix, before applying it:
//!
//! ```text
//! r² = x² + y²
//! x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
//! y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
//! ```
//!
//! The inverse (undistortion) has no closed form; [`Distortion::undistort`] solves it by
//! Newton's method on the 2x2 system, started at the distorted point.

use serde::{Deserialize, Serialize};

/// Residual tolerance of [`Distortion::undistort`], in normalised units (|D(x) - x_d|,
/// Euclidean). Times the focal length this is the pixel tolerance: 8e-10 px for
/// f = 832 px (Zhang's camera), 1.3e-7 px for f = 126 105 px (seed 000's telecentric
/// fit).
pub const UNDISTORT_TOLERANCE: f64 = 1e-12;

/// Maximum Newton iterations in [`Distortion::undistort`]. Inside the region where the
/// model is one-to-one, convergence from the distorted point takes 2-6 iterations;
/// hitting the limit means the point lies where the model folds back (far outside any
/// calibrated field).
pub const UNDISTORT_MAX_ITERATIONS: usize = 50;

/// The five coefficients [k1, k2, p1, p2, k3] (dimensionless, on normalised
/// coordinates), in the seeds' and OpenCV's order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Distortion {
    /// Radial r² coefficient.
    pub k1: f64,
    /// Radial r⁴ coefficient.
    pub k2: f64,
    /// Tangential coefficient p1.
    pub p1: f64,
    /// Tangential coefficient p2.
    pub p2: f64,
    /// Radial r⁶ coefficient.
    pub k3: f64,
}

impl Distortion {
    /// From [k1, k2, p1, p2, k3].
    pub fn from_array(a: [f64; 5]) -> Self {
        Distortion {
            k1: a[0],
            k2: a[1],
            p1: a[2],
            p2: a[3],
            k3: a[4],
        }
    }

    /// As [k1, k2, p1, p2, k3].
    pub fn to_array(self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// Whether every coefficient is exactly zero (no distortion).
    pub fn is_zero(&self) -> bool {
        self.to_array().iter().all(|c| *c == 0.0)
    }

    /// Distorts an ideal normalised point (x, y) -> (x_d, y_d) (module doc formula).
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        (
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// The distorted point and the 2x2 Jacobian d(x_d, y_d)/d(x, y), row-major.
    fn distort_with_jacobian(&self, x: f64, y: f64) -> ((f64, f64), [f64; 4]) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d radial / d r²
        let dradial = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        let dxdx = radial + 2.0 * x * x * dradial + 2.0 * self.p1 * y + 6.0 * self.p2 * x;
        let dxdy = 2.0 * x * y * dradial + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dydx = 2.0 * x * y * dradial + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dydy = radial + 2.0 * y * y * dradial + 6.0 * self.p1 * y + 2.0 * self.p2 * x;
        ((xd, yd), [dxdx, dxdy, dydx, dydy])
    }

    /// Undistorts a normalised point: finds (x, y) with `distort(x, y) == (xd, yd)` to
    /// within [`UNDISTORT_TOLERANCE`], by Newton's method from (xd, yd). Returns `None`
    /// when it does not converge within [`UNDISTORT_MAX_ITERATIONS`] or the Jacobian
    /// becomes singular (the point lies where the model is not invertible).
    pub fn undistort(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        if !(xd.is_finite() && yd.is_finite()) {
            return None;
        }
        if self.is_zero() {
            return Some((xd, yd));
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..UNDISTORT_MAX_ITERATIONS {
            let ((fx, fy), j) = self.distort_with_jacobian(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            if (ex * ex + ey * ey).sqrt() <= UNDISTORT_TOLERANCE {
                return Some((x, y));
            }
            let det = j[0] * j[3] - j[1] * j[2];
            if !det.is_finite() || det.abs() < 1e-12 {
                return None;
            }
            // Newton step: J * d = -e.
            let dx = -(j[3] * ex - j[1] * ey) / det;
            let dy = -(-j[2] * ex + j[0] * ey) / det;
            x += dx;
            y += dy;
            if !(x.is_finite() && y.is_finite()) {
                return None;
            }
        }
        let (fx, fy) = self.distort(x, y);
        let e = ((fx - xd).powi(2) + (fy - yd).powi(2)).sqrt();
        (e <= UNDISTORT_TOLERANCE).then_some((x, y))
    }
}
