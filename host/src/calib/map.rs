//! Pixel <-> world-plane mapping (DESIGN step 9; seed 000 Eq. 1, 6, 7).
//!
//! ```text
//! pixel (u, v), distorted ──K^-1──► normalised (x_d, y_d) ──undistort (Newton)──►
//!   (x, y) ──K──► undistorted pixel ──H^-1, de-homogenise (Eq. 6-7)──► world (X, Y) mm
//! ```
//!
//! Without a camera matrix (a homography-only file) the first three steps are the
//! identity. The inverse, world -> distorted pixel, is H, de-homogenise, K^-1,
//! distort, K.

use super::camera::Intrinsics;
use super::distortion::Distortion;
use super::homography::apply;
use super::io::{CalibFileError, Calibration, Projection};
use nalgebra::Matrix3;

/// Why a point could not be mapped.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MapError {
    /// The input coordinates are not finite.
    #[error("point ({0}, {1}) is not finite")]
    NonFinite(f64, f64),
    /// Undistortion did not converge (the pixel lies where the distortion model folds
    /// back, far outside the calibrated field).
    #[error("pixel ({u}, {v}) cannot be undistorted: the distortion model is not invertible there")]
    NotInvertible {
        /// Pixel u.
        u: f64,
        /// Pixel v.
        v: f64,
    },
    /// The point maps to the line at infinity of the other plane (the horizon).
    #[error("point ({0}, {1}) maps to infinity (it lies on the plane's horizon)")]
    AtInfinity(f64, f64),
    /// The world point lies behind the camera (beyond the plane's horizon): no pixel
    /// sees it.
    #[error(
        "world point ({0}, {1}) mm is behind the camera (beyond the plane's horizon): no pixel sees it"
    )]
    BehindCamera(f64, f64),
}

/// A ready-to-use mapping, built once from a checked [`Calibration`].
#[derive(Clone, Debug)]
pub struct WorldMap {
    h: Matrix3<f64>,
    h_inv: Matrix3<f64>,
    camera: Option<Intrinsics>,
    distortion: Distortion,
    projection: Projection,
    projection_assumed: bool,
    /// Perspective: the camera centre (world mm); telecentric: the view direction.
    eye: [f64; 3],
    axis_plane_offset_mm: f64,
    image_size: Option<(u32, u32)>,
    /// Sign of the homogeneous `w = (H (x, y, 1))_3` of world points the camera sees
    /// (that of the image's reference pixel); 0 when `H` is affine (nothing is behind).
    front_sign: f64,
}

impl WorldMap {
    /// Builds the map (inverts H once, seed Eq. 6).
    pub fn new(cal: &Calibration) -> Result<Self, CalibFileError> {
        let h_inv = cal
            .homography
            .try_inverse()
            .ok_or(CalibFileError::SingularHomography)?;
        if h_inv.iter().any(|x| !x.is_finite()) {
            return Err(CalibFileError::SingularHomography);
        }
        let (projection, projection_assumed) = cal.projection_or_assumed();
        let eye = match projection {
            Projection::Perspective => {
                cal.camera_centre_mm().ok_or(CalibFileError::NoCameraPose)?
            }
            Projection::Telecentric => cal.view_direction.unwrap_or_else(|| {
                // Square onto the plate, from the side the camera is on: a plate frame
                // with the image's orientation (u right, v down, into the scene) has
                // its z axis away from the camera.
                let h = &cal.homography;
                let det = (h[(0, 0)] * h[(1, 1)] - h[(0, 1)] * h[(1, 0)]) * h[(2, 2)].signum();
                [0.0, 0.0, if det > 0.0 { -1.0 } else { 1.0 }]
            }),
        };
        // The side of the horizon the camera sees: that of a pixel of the image (the
        // principal point, else the image centre, else the origin pixel).
        let (ru, rv) = match (&cal.camera, cal.image_size) {
            (Some(k), _) => k.denormalise(0.0, 0.0),
            (None, Some((w, h))) => (f64::from(w) / 2.0, f64::from(h) / 2.0),
            (None, None) => (0.0, 0.0),
        };
        let affine = cal.homography[(2, 0)] == 0.0 && cal.homography[(2, 1)] == 0.0;
        let w_ref = (h_inv * nalgebra::Vector3::new(ru, rv, 1.0)).z;
        let front_sign = if affine || !w_ref.is_finite() {
            0.0
        } else {
            w_ref.signum()
        };
        Ok(WorldMap {
            front_sign,
            h: cal.homography,
            h_inv,
            projection,
            projection_assumed,
            eye,
            axis_plane_offset_mm: cal.axis_plane_offset_mm,
            image_size: cal.image_size,
            camera: cal.camera,
            distortion: if cal.camera.is_some() {
                cal.distortion
            } else {
                Distortion::default()
            },
        })
    }

    /// How the camera sees the plate, and whether that was assumed (a file without
    /// `projection`).
    pub fn projection(&self) -> (Projection, bool) {
        (self.projection, self.projection_assumed)
    }

    /// Perspective: the camera centre (world mm, z = x × y of the world axes);
    /// telecentric: the unit view direction towards the camera.
    pub fn eye(&self) -> [f64; 3] {
        self.eye
    }

    /// Distance of the thread axis from the plate plane towards the camera, mm.
    pub fn axis_plane_offset_mm(&self) -> f64 {
        self.axis_plane_offset_mm
    }

    /// The image size (width, height) px the calibration was made for, when the file
    /// says.
    pub fn image_size(&self) -> Option<(u32, u32)> {
        self.image_size
    }

    /// The homography world mm -> undistorted pixel.
    pub fn homography(&self) -> &Matrix3<f64> {
        &self.h
    }

    /// Removes lens distortion from a pixel: the undistorted pixel (px), to within
    /// [`super::distortion::UNDISTORT_TOLERANCE`] times the focal length.
    pub fn undistort_pixel(&self, u: f64, v: f64) -> Result<(f64, f64), MapError> {
        if !(u.is_finite() && v.is_finite()) {
            return Err(MapError::NonFinite(u, v));
        }
        match &self.camera {
            Some(k) if !self.distortion.is_zero() => {
                let (xd, yd) = k.normalise(u, v);
                let (x, y) = self
                    .distortion
                    .undistort(xd, yd)
                    .ok_or(MapError::NotInvertible { u, v })?;
                Ok(k.denormalise(x, y))
            }
            _ => Ok((u, v)),
        }
    }

    /// Applies lens distortion to an undistorted pixel (px).
    pub fn distort_pixel(&self, u: f64, v: f64) -> Result<(f64, f64), MapError> {
        if !(u.is_finite() && v.is_finite()) {
            return Err(MapError::NonFinite(u, v));
        }
        match &self.camera {
            Some(k) if !self.distortion.is_zero() => {
                let (x, y) = k.normalise(u, v);
                let (xd, yd) = self.distortion.distort(x, y);
                Ok(k.denormalise(xd, yd))
            }
            _ => Ok((u, v)),
        }
    }

    /// Pixel (as the camera sees it, distorted) -> world plane, mm: undistort, then
    /// H^-1 and de-homogenise (seed 000 Eq. 6-7).
    pub fn pixel_to_world(&self, u: f64, v: f64) -> Result<(f64, f64), MapError> {
        let (uu, vu) = self.undistort_pixel(u, v)?;
        apply(&self.h_inv, uu, vu).ok_or(MapError::AtInfinity(u, v))
    }

    /// World plane (mm) -> distorted pixel: H (seed 000 Eq. 1), then distortion.
    pub fn world_to_pixel(&self, x: f64, y: f64) -> Result<(f64, f64), MapError> {
        if !(x.is_finite() && y.is_finite()) {
            return Err(MapError::NonFinite(x, y));
        }
        let w = (self.h * nalgebra::Vector3::new(x, y, 1.0)).z;
        if w * self.front_sign < 0.0 {
            return Err(MapError::BehindCamera(x, y));
        }
        let (u, v) = apply(&self.h, x, y).ok_or(MapError::AtInfinity(x, y))?;
        self.distort_pixel(u, v)
    }
}
