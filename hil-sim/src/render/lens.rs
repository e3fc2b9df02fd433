//! The lens model of every hil-sim renderer (issue 5, "`threadcam measure --calibration
//! FILE` uses the file end to end, distortion included"; issue 20: one model, one
//! inversion): the thread camera ([`Lens`], [`CameraMap`]), the calibration targets
//! and gauge blocks ([`super::target::TargetCamera`]) and the internal-thread rig's
//! camera ([`crate::internal::geometry::Camera`]) all distort with [`distort`] and
//! undistort with [`undistort`].
//!
//! ```text
//!  world (X, Y) mm ──H──► undistorted pixel ──K^-1──► (x, y) ──distort──► (x_d, y_d)
//!                                                               ──K──► sensor pixel
//!  sensor pixel ──K^-1──► (x_d, y_d) ──undistort (Newton, analytic Jacobian)──► (x, y)
//!                ──K──► undistorted pixel ──H^-1──► world
//! ```
//!
//! The model is OpenCV's (Brown-Conrady) on normalised coordinates
//! `x = (u - cx) / fx`, `y = (v - cy) / fy`, `r^2 = x^2 + y^2`:
//!
//! ```text
//!  x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
//!  y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
//! ```
//!
//! The inversion is Newton's method with the analytic Jacobian, stopped when the step
//! is below [`UNDISTORT_STEP_PX`] and accepted only if the point maps back to within
//! [`UNDISTORT_RESIDUAL_PX`] (a unit test checks `distort(undistort(p)) = p` to 1e-9 px
//! over whole frames with strong distortion).
//!
//! `H` (the truth's `homography`) maps world mm to **undistorted** pixels, as in the
//! calibration file. The renderer samples each sensor pixel centre (a distorted pixel)
//! at its undistorted pixel's world point, which is what a real camera does.
//!
//! This code is written independently of the host's (`host/src/calib/distortion.rs`)
//! and shares no code with it: the renderer makes the truth the host's methods are
//! tested against, so a mistake or an assumption shared by both would pass every test
//! unseen; two independent writings of the model only agree if both are right.
//!
//! Units: `fx, fy, cx, cy` in pixels (pixel-centre convention of [`super`]),
//! coefficients dimensionless.

use serde::{Deserialize, Serialize};

use super::SceneError;
use super::geometry::{Homography, V2};

/// Default focal length (px) for `threadcam-sim render --distortion`: a 16 mm lens on
/// the seed camera's 2.4 um pixels (seed Table 2), `16 / 0.0024 = 6667` px. With it,
/// `k1 = -0.2` moves the corner of a 2740 x 1824 frame by about 20 px and of the full
/// 5480 x 3648 frame by about 160 px.
pub const DEFAULT_FOCAL_PX: f64 = 16.0 / 0.0024;

/// Newton iterations of [`undistort`] at most (it converges in 3 to 6 on any field a
/// renderer validates its lens on).
pub const UNDISTORT_ITERATIONS: usize = 40;

/// [`undistort`] stops when the Newton step is below this (px; about 4 ulp of a pixel
/// coordinate of 2000).
pub const UNDISTORT_STEP_PX: f64 = 1e-12;

/// [`undistort`] accepts its point only if it distorts back to within this of the
/// input (px).
pub const UNDISTORT_RESIDUAL_PX: f64 = 1e-10;

/// Brown-Conrady coefficients `[k1, k2, p1, p2, k3]` (OpenCV's order; dimensionless).
pub type Distortion = [f64; 5];

/// The distortion of normalised coordinates `(x, y)` and its Jacobian
/// `j[r][c] = d out_r / d in_c`.
pub fn distort_with_jacobian(d: &Distortion, x: f64, y: f64) -> ((f64, f64), [[f64; 2]; 2]) {
    let [k1, k2, p1, p2, k3] = *d;
    let r2 = x * x + y * y;
    let rad = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    // d rad / d r2
    let drad = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);
    let out = (
        x * rad + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    );
    let j = [
        [
            rad + 2.0 * x * x * drad + 2.0 * p1 * y + 6.0 * p2 * x,
            2.0 * x * y * drad + 2.0 * p1 * x + 2.0 * p2 * y,
        ],
        [
            2.0 * x * y * drad + 2.0 * p1 * x + 2.0 * p2 * y,
            rad + 2.0 * y * y * drad + 6.0 * p1 * y + 2.0 * p2 * x,
        ],
    ];
    (out, j)
}

/// Normalised coordinates -> distorted normalised coordinates.
pub fn distort(d: &Distortion, x: f64, y: f64) -> (f64, f64) {
    distort_with_jacobian(d, x, y).0
}

/// Distorted normalised coordinates `(xd, yd)` -> normalised coordinates, by Newton's
/// method with the analytic Jacobian. `fx`, `fy` (px per normalised unit, the focal
/// lengths) turn the tolerances into pixels: the iteration stops when the step is below
/// [`UNDISTORT_STEP_PX`], and the point is returned only if it distorts back to within
/// [`UNDISTORT_RESIDUAL_PX`] of `(xd, yd)`. `None` where the model folds (the Jacobian's
/// determinant is not positive) or the iteration does not converge.
pub fn undistort(d: &Distortion, xd: f64, yd: f64, fx: f64, fy: f64) -> Option<(f64, f64)> {
    let (mut x, mut y) = (xd, yd);
    let (tx, ty) = (UNDISTORT_STEP_PX / fx, UNDISTORT_STEP_PX / fy);
    for _ in 0..UNDISTORT_ITERATIONS {
        let ((dx, dy), j) = distort_with_jacobian(d, x, y);
        let (ex, ey) = (dx - xd, dy - yd);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if !(det.is_finite() && det > 1e-6) {
            return None;
        }
        let sx = (j[1][1] * ex - j[0][1] * ey) / det;
        let sy = (-j[1][0] * ex + j[0][0] * ey) / det;
        x -= sx;
        y -= sy;
        if sx.abs() <= tx && sy.abs() <= ty {
            break;
        }
    }
    // Converged or out of iterations (rounding can keep the last step just above the
    // tolerance): accept the point only if it maps back.
    let (bx, by) = distort(d, x, y);
    (((bx - xd) * fx).hypot((by - yd) * fy) < UNDISTORT_RESIDUAL_PX).then_some((x, y))
}

/// A pinhole camera matrix and Brown distortion, as a calibration finds them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lens {
    /// Focal length in x (px).
    pub fx: f64,
    /// Focal length in y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Radial r^2 coefficient.
    pub k1: f64,
    /// Radial r^4 coefficient.
    pub k2: f64,
    /// Tangential coefficient p1.
    pub p1: f64,
    /// Tangential coefficient p2.
    pub p2: f64,
    /// Radial r^6 coefficient.
    pub k3: f64,
}

impl Lens {
    /// A lens with focal length `f` (px) centred on a `width x height` frame, with
    /// distortion `[k1, k2, p1, p2, k3]`.
    pub fn centred(width: u32, height: u32, f: f64, d: [f64; 5]) -> Self {
        let [k1, k2, p1, p2, k3] = d;
        Self {
            fx: f,
            fy: f,
            cx: 0.5 * (width as f64 - 1.0),
            cy: 0.5 * (height as f64 - 1.0),
            k1,
            k2,
            p1,
            p2,
            k3,
        }
    }

    /// The camera matrix, row-major (as in the calibration file).
    pub fn camera_matrix(&self) -> [f64; 9] {
        [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]
    }

    /// `[k1, k2, p1, p2, k3]` (as in the calibration file).
    pub fn distortion(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// The distortion of normalised coordinates and its Jacobian (as
    /// [`distort_with_jacobian`]).
    fn distort_norm(&self, x: f64, y: f64) -> (V2, [[f64; 2]; 2]) {
        let ((dx, dy), j) = distort_with_jacobian(&self.distortion(), x, y);
        (V2::new(dx, dy), j)
    }

    fn normalise(&self, p: V2) -> V2 {
        V2::new((p.x - self.cx) / self.fx, (p.y - self.cy) / self.fy)
    }

    fn denormalise(&self, q: V2) -> V2 {
        V2::new(self.fx * q.x + self.cx, self.fy * q.y + self.cy)
    }

    /// Undistorted pixel -> sensor (distorted) pixel.
    pub fn distort(&self, p: V2) -> V2 {
        let q = self.normalise(p);
        self.denormalise(self.distort_norm(q.x, q.y).0)
    }

    /// Sensor (distorted) pixel -> undistorted pixel, by [`undistort`]; `None` if it
    /// does not converge (the model folds there). Round trip `distort(undistort(p)) = p`
    /// to 1e-9 px over any field [`Lens::validate_on`] accepted (a unit test).
    pub fn undistort_checked(&self, p: V2) -> Option<V2> {
        let qd = self.normalise(p);
        let (x, y) = undistort(&self.distortion(), qd.x, qd.y, self.fx, self.fy)?;
        Some(self.denormalise(V2::new(x, y)))
    }

    /// [`Lens::undistort_checked`] on the per-pixel path: on a field the lens was
    /// validated on it always converges; elsewhere the pixel itself is returned.
    pub fn undistort(&self, p: V2) -> V2 {
        self.undistort_checked(p).unwrap_or(p)
    }

    /// The Jacobian of sensor pixel -> undistorted pixel at sensor pixel `p`
    /// (`j[r][c] = d undistorted_r / d sensor_c`): `K J_d^-1 K^-1` at the undistorted
    /// point.
    pub fn undistort_jacobian(&self, p: V2) -> [[f64; 2]; 2] {
        let q = self.normalise(self.undistort(p));
        let (_, j) = self.distort_norm(q.x, q.y);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        let inv = [
            [j[1][1] / det, -j[0][1] / det],
            [-j[1][0] / det, j[0][0] / det],
        ];
        let (fx, fy) = (self.fx, self.fy);
        [
            [inv[0][0], inv[0][1] * fx / fy],
            [inv[1][0] * fy / fx, inv[1][1]],
        ]
    }

    /// Check the parameters, and that the model is invertible with a positive Jacobian
    /// over the `width x height` sensor (pixel-centre rectangle plus half a pixel),
    /// sampled on a 33 x 33 grid.
    pub fn validate_on(&self, width: u32, height: u32) -> Result<(), SceneError> {
        let bad = |w: &str| Err(SceneError::Camera(w.to_string()));
        let all = [
            self.fx, self.fy, self.cx, self.cy, self.k1, self.k2, self.p1, self.p2, self.k3,
        ];
        if !all.iter().all(|v| v.is_finite()) {
            return bad("lens parameters must be finite numbers");
        }
        if self.fx <= 0.0 || self.fy <= 0.0 {
            return bad("lens focal lengths must be > 0");
        }
        for p in field_grid(width, height, 33) {
            let Some(u) = self.undistort_checked(p) else {
                return bad("lens distortion is not invertible over the image");
            };
            let q = self.normalise(u);
            let (_, j) = self.distort_norm(q.x, q.y);
            if j[0][0] * j[1][1] - j[0][1] * j[1][0] < 0.05 {
                return bad("lens distortion folds over within the image");
            }
        }
        Ok(())
    }
}

/// `n x n` points spanning the sensor `[-0.5, w - 0.5] x [-0.5, h - 0.5]`, borders
/// included.
pub(crate) fn field_grid(width: u32, height: u32, n: usize) -> impl Iterator<Item = V2> {
    let (w, h) = (width as f64, height as f64);
    let n1 = (n.max(2) - 1) as f64;
    (0..n * n).map(move |k| {
        let (i, j) = ((k % n) as f64, (k / n) as f64);
        V2::new(-0.5 + w * i / n1, -0.5 + h * j / n1)
    })
}

/// The renderer's sensor pixel <-> world map: the homography, behind the lens if any.
/// Without a lens every method is exactly the homography's (bit for bit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraMap {
    /// World mm -> undistorted pixel.
    pub h: Homography,
    /// The lens, if any.
    pub lens: Option<Lens>,
}

impl CameraMap {
    /// World (mm) -> sensor pixel.
    pub fn to_pixel(&self, w: V2) -> V2 {
        let p = self.h.to_pixel(w);
        match &self.lens {
            Some(l) => l.distort(p),
            None => p,
        }
    }
    /// Sensor pixel -> world (mm).
    pub fn to_world(&self, p: V2) -> V2 {
        match &self.lens {
            Some(l) => self.h.to_world(l.undistort(p)),
            None => self.h.to_world(p),
        }
    }
    /// The Jacobian of sensor pixel -> world at sensor pixel `p` (mm per px),
    /// `j[r][c] = d world_r / d pixel_c`.
    pub fn world_jacobian(&self, p: V2) -> [[f64; 2]; 2] {
        match &self.lens {
            None => self.h.world_jacobian(p),
            Some(l) => {
                let a = self.h.world_jacobian(l.undistort(p));
                let b = l.undistort_jacobian(p);
                [
                    [
                        a[0][0] * b[0][0] + a[0][1] * b[1][0],
                        a[0][0] * b[0][1] + a[0][1] * b[1][1],
                    ],
                    [
                        a[1][0] * b[0][0] + a[1][1] * b[1][0],
                        a[1][0] * b[0][1] + a[1][1] * b[1][1],
                    ],
                ]
            }
        }
    }
    /// As [`Homography::mm_per_px_along`], through the lens: `|J^T n|` at sensor pixel
    /// `p` for the unit world direction `n`.
    pub fn mm_per_px_along(&self, p: V2, n: V2) -> f64 {
        match &self.lens {
            None => self.h.mm_per_px_along(p, n),
            Some(_) => {
                let j = self.world_jacobian(p);
                let gx = j[0][0] * n.x + j[1][0] * n.y;
                let gy = j[0][1] * n.x + j[1][1] * n.y;
                gx.hypot(gy)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{Scene, render};

    /// Barrel distortion of the measurement test (about 20 px at the corners of a
    /// 2740 x 1824 frame), with every coefficient non-zero.
    fn lens() -> Lens {
        let mut l = Lens::centred(2740, 1824, DEFAULT_FOCAL_PX, [-0.2, 0.08, 3e-4, -2e-4, 0.1]);
        l.fy *= 1.001;
        l.cx += 3.7;
        l.cy -= 2.2;
        l
    }

    #[test]
    fn undistort_round_trips_to_1e_9_px_over_the_frame() {
        let l = lens();
        l.validate_on(2740, 1824).expect("valid");
        let mut worst: f64 = 0.0;
        let mut moved: f64 = 0.0;
        for p in field_grid(2740, 1824, 101) {
            let u = l.undistort_checked(p).expect("converges");
            worst = worst.max((l.distort(u) - p).norm());
            moved = moved.max((u - p).norm());
            // And the other way: distort, then undistort.
            let d = l.distort(p);
            worst = worst.max((l.undistort(d) - p).norm());
        }
        assert!(worst <= 1e-9, "round trip {worst} px");
        assert!(moved > 15.0, "the lens distorts by {moved} px");
    }

    /// The one inversion every renderer uses, on strong distortion over whole frames:
    /// the calibration targets' default lens (about 60 px at the corners), a stronger
    /// barrel with tangential terms, and the measurement test's lens.
    #[test]
    fn the_one_inversion_round_trips_to_1e_9_px_over_whole_frames() {
        let target = crate::render::target::TargetCamera::default();
        let cases = [
            (target.distortion, target.fx, target.fy, 1280, 960),
            ([-0.35, 0.15, 1e-3, -8e-4, -0.02], 1000.0, 1000.0, 1280, 960),
            (lens().distortion(), lens().fx, lens().fy, 2740, 1824),
        ];
        for (d, fx, fy, w, h) in cases {
            let (cx, cy) = (0.5 * (w as f64 - 1.0), 0.5 * (h as f64 - 1.0));
            let mut worst: f64 = 0.0;
            let mut moved: f64 = 0.0;
            for p in field_grid(w, h, 201) {
                let (xd, yd) = ((p.x - cx) / fx, (p.y - cy) / fy);
                let (x, y) = undistort(&d, xd, yd, fx, fy).expect("converges");
                let (bx, by) = distort(&d, x, y);
                worst = worst.max(((bx - xd) * fx).hypot((by - yd) * fy));
                moved = moved.max(((x - xd) * fx).hypot((y - yd) * fy));
            }
            assert!(worst <= 1e-9, "{d:?}: round trip {worst} px");
            assert!(moved > 15.0, "{d:?}: the lens distorts by {moved} px");
        }
    }

    #[test]
    fn undistort_refuses_where_the_model_folds() {
        // k1 = -1.5: r (1 - 1.5 r^2) has its maximum at r = 0.47 (distorted 0.31).
        let d = [-1.5, 0.0, 0.0, 0.0, 0.0];
        assert!(undistort(&d, 0.2, 0.0, 1000.0, 1000.0).is_some());
        assert!(undistort(&d, 0.4, 0.0, 1000.0, 1000.0).is_none());
    }

    #[test]
    fn undistort_jacobian_matches_finite_differences() {
        let l = lens();
        for p in field_grid(2740, 1824, 7) {
            let j = l.undistort_jacobian(p);
            let e = 1e-3;
            let dx =
                (l.undistort(p + V2::new(e, 0.0)) - l.undistort(p - V2::new(e, 0.0))) * (0.5 / e);
            let dy =
                (l.undistort(p + V2::new(0.0, e)) - l.undistort(p - V2::new(0.0, e))) * (0.5 / e);
            for (a, b) in [
                (j[0][0], dx.x),
                (j[1][0], dx.y),
                (j[0][1], dy.x),
                (j[1][1], dy.y),
            ] {
                assert!((a - b).abs() < 1e-7, "{a} vs {b} at {p:?}");
            }
        }
    }

    #[test]
    fn a_folding_lens_is_rejected() {
        let l = Lens::centred(2740, 1824, 1000.0, [-1.5, 0.0, 0.0, 0.0, 0.0]);
        assert!(l.validate_on(2740, 1824).is_err());
    }

    #[test]
    fn truth_pixels_are_distorted_and_map_back_to_the_world() {
        let mut s = Scene::default();
        s.camera.width = 1370;
        s.camera.height = 912;
        s.camera.mm_per_px = 0.03;
        s.thread.major_mm = 20.0;
        s.thread.minor_mm = 20.0 - (26.9 - Scene::default().thread.minor_mm);
        s.camera.lens = Some(Lens::centred(1370, 912, 2000.0, [-0.2, 0.0, 0.0, 0.0, 0.0]));
        let (_, t) = render(&s).expect("render");
        assert_eq!(t.distortion, Some([-0.2, 0.0, 0.0, 0.0, 0.0]));
        assert!(t.camera_matrix.is_some());
        let h = crate::render::Homography::from_matrix([
            [t.homography[0], t.homography[1], t.homography[2]],
            [t.homography[3], t.homography[4], t.homography[5]],
            [t.homography[6], t.homography[7], t.homography[8]],
        ])
        .expect("H");
        let map = CameraMap {
            h,
            lens: s.camera.lens,
        };
        let mut shift: f64 = 0.0;
        for tooth in &t.teeth {
            let (px, mm) = (V2::new(tooth.apex_px[0], tooth.apex_px[1]), tooth.apex_mm);
            let back = map.to_world(px);
            assert!((back - V2::new(mm[0], mm[1])).norm() < 1e-9);
            shift = shift.max((h.to_pixel(V2::new(mm[0], mm[1])) - px).norm());
        }
        assert!(shift > 1.0, "apexes are distorted pixels ({shift} px)");
    }
}
