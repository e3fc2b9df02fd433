//! Rays, planes, planar mirrors and the pinhole camera of the internal-thread rig.
//!
//! All lengths are mm in the seed's frame (section 3.1, Fig. 2): origin `O` where the
//! laser axis meets the prism's top edge, `Z` along the laser axis (towards the camera
//! and the laser), `Y` horizontal to the right, `X = Y x Z`. Pixel coordinates follow
//! the house convention of [`crate::render`] (pixel centre = integer coordinate).

use nalgebra::{Matrix3, Matrix4, Vector3};

use crate::render::lens;

/// A point or direction in mm.
pub type V3 = Vector3<f64>;

/// An oriented plane `n . x = d` with unit normal `n` (`d` is the signed distance of
/// the plane from the origin along `n`; the seed's sign rule for Eq. (8): negative when
/// `n` faces the origin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub n: V3,
    /// Offset: `n . x = d` on the plane.
    pub d: f64,
}

impl Plane {
    /// The plane through `point` with normal direction `normal` (normalised here).
    pub fn through(point: V3, normal: V3) -> Self {
        let n = normal.normalize();
        Plane {
            n,
            d: n.dot(&point),
        }
    }

    /// Signed distance of `p` from the plane (positive on the side `n` points to).
    pub fn signed_distance(&self, p: &V3) -> f64 {
        self.n.dot(p) - self.d
    }

    /// Ray parameter `t` of the intersection with `o + t dir`, if the ray is not
    /// parallel to the plane (seed Eq. (2) in vector form).
    pub fn intersect(&self, o: &V3, dir: &V3) -> Option<f64> {
        let den = self.n.dot(dir);
        if den.abs() < 1e-15 {
            return None;
        }
        Some((self.d - self.n.dot(o)) / den)
    }
}

/// A planar front-surface mirror: the reflection `x -> (I - 2 n n^T) x + 2 d n`
/// (seed section 3.1 and Eq. (8)); an involution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mirror {
    /// The mirror plane, normal pointing to the reflecting side.
    pub plane: Plane,
}

impl Mirror {
    /// The linear part `I - 2 n n^T`.
    pub fn linear(&self) -> Matrix3<f64> {
        Matrix3::identity() - 2.0 * self.plane.n * self.plane.n.transpose()
    }

    /// The homogeneous 4x4 matrix `[I - 2nn^T, 2dn; 0^T, 1]` of seed Eq. (8).
    pub fn matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.linear());
        m.fixed_view_mut::<3, 1>(0, 3)
            .copy_from(&(2.0 * self.plane.d * self.plane.n));
        m
    }

    /// Mirror image of a point.
    pub fn reflect_point(&self, p: &V3) -> V3 {
        p - 2.0 * self.plane.signed_distance(p) * self.plane.n
    }

    /// Mirror image of a direction.
    pub fn reflect_dir(&self, v: &V3) -> V3 {
        v - 2.0 * self.plane.n.dot(v) * self.plane.n
    }
}

/// The seed's pinhole camera (Eq. (1) without distortion) placed as in section 3.1:
/// optical centre `O_c = (-h, 0, l)`, optical axis `(sin phi, 0, -cos phi)` (tilted
/// from the `-Z` laser axis towards `+X` by `phi`), image `+x` along world `+Y`, image
/// `+y` along `(cos phi, 0, sin phi)`. (The seed's sensor vertices `l_1..l_4` lie
/// behind the lens, so its "right" sensor half is our image's left half.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Optical centre (world mm).
    pub centre: V3,
    /// World-to-camera rotation: rows are the camera x, y, z axes in world coordinates.
    pub rot: Matrix3<f64>,
    /// Focal length in px along image x.
    pub fx: f64,
    /// Focal length in px along image y.
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Lens distortion `[k1, k2, p1, p2, k3]` on normalised coordinates (the model
    /// of seed 001 Eq. (1) and of the host's calibration, `calib::distortion`);
    /// zero: a pinhole.
    pub distortion: [f64; 5],
}

/// Distorts normalised coordinates: radial `k1 r² + k2 r⁴ + k3 r⁶` and tangential
/// `p1`, `p2` (seed 001 Eq. (1)); hil-sim's one lens model, [`crate::render::lens`].
pub use crate::render::lens::distort;

impl Camera {
    /// The camera of the seed's structural parameters: `h`, `l` (mm), `phi` (rad),
    /// focal length `f` and sensor `sx` x `sy` (mm) imaged on `width` x `height` px
    /// (principal point at the image centre).
    #[allow(clippy::too_many_arguments)]
    pub fn seed(
        h: f64,
        l: f64,
        phi: f64,
        f: f64,
        sx: f64,
        sy: f64,
        width: u32,
        height: u32,
    ) -> Self {
        let (s, c) = phi.sin_cos();
        let xc = V3::new(0.0, 1.0, 0.0);
        let yc = V3::new(c, 0.0, s);
        let zc = V3::new(s, 0.0, -c);
        let rot = Matrix3::from_rows(&[xc.transpose(), yc.transpose(), zc.transpose()]);
        Camera {
            centre: V3::new(-h, 0.0, l),
            rot,
            fx: f * width as f64 / sx,
            fy: f * height as f64 / sy,
            cx: 0.5 * (width as f64 - 1.0),
            cy: 0.5 * (height as f64 - 1.0),
            width,
            height,
            distortion: [0.0; 5],
        }
    }

    /// Translation `t` of the extrinsic matrix `[R t]` (seed Eq. (1), Eq. (7):
    /// `0 = R O_c + t`).
    pub fn t(&self) -> V3 {
        -(self.rot * self.centre)
    }

    /// Intrinsic matrix `K` (3x3 part of seed Eq. (1), zero skew).
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Pixel of a world point, `None` behind the camera.
    pub fn project(&self, p: &V3) -> Option<[f64; 2]> {
        let q = self.rot * (p - self.centre);
        if q.z <= 1e-9 {
            return None;
        }
        let (x, y) = distort(&self.distortion, q.x / q.z, q.y / q.z);
        Some([self.cx + self.fx * x, self.cy + self.fy * y])
    }

    /// Unit world direction of the ray through pixel `(u, v)`.
    pub fn ray(&self, u: f64, v: f64) -> V3 {
        let (xd, yd) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        // Where the model folds (outside any field the rig validates) the ray of the
        // distorted point itself.
        let (x, y) =
            lens::undistort(&self.distortion, xd, yd, self.fx, self.fy).unwrap_or((xd, yd));
        let q = V3::new(x, y, 1.0);
        (self.rot.transpose() * q).normalize()
    }

    /// Whether a pixel position lies on the image.
    pub fn in_image(&self, p: [f64; 2]) -> bool {
        p[0] >= -0.5
            && p[1] >= -0.5
            && p[0] < self.width as f64 - 0.5
            && p[1] < self.height as f64 - 0.5
    }
}
