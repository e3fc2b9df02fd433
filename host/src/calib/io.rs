//! The calibration file (JSON), as fixed by issue 4 item 2 and issue 5 item 3:
//!
//! ```json
//! {
//!   "homography": [9 numbers, row-major: world-plane mm -> undistorted pixel],
//!   "camera_matrix": [9 numbers, row-major, optional],
//!   "distortion": [k1, k2, p1, p2, k3],            (optional, needs camera_matrix)
//!   "image_size": [width_px, height_px],           (optional)
//!   "rms_px": 0.336,                               (optional)
//!   "poses": [{"rvec": [..3], "t": [..3], "rms_px": ..}, ..]   (optional, ours)
//!   "projection": "telecentric" | "perspective",   (optional, issue 17)
//!   "axis_plane_offset_mm": 0.0,                   (optional, perspective only)
//!   "view_direction": [vx, vy, vz]                 (optional, telecentric only)
//! }
//! ```
//!
//! `projection` says how the camera sees the thread, which the helix model of
//! [`crate::measure::outline`] needs: `telecentric` (parallel rays, the seed's lens) or
//! `perspective` (a pinhole camera, `homography` = K [r1 r2 t] with `camera_matrix` K,
//! seed 000 Eq. 1). A file without the key is measured as telecentric, and the
//! measurement says the projection was assumed. For `perspective` the thread axis is
//! taken to lie in the plate plane, as the seed's calibration puts it (the plate is laid
//! through the axis); `axis_plane_offset_mm` is the axis's distance from the plate
//! plane for a plate that sat off the axis, positive towards the camera. A telecentric
//! lens looks square onto the plate unless `view_direction` (world axes, from the
//! object towards the camera; normalised on loading) says otherwise: a tilt of the
//! axis out of the image plane changes the outline of a helix a great deal (about
//! (1 + (kappa r / lambda)^2) times the square-on correction, kappa the tilt's
//! tangent), and an affine homography alone cannot tell its sign.
//!
//! A file holding only `homography` (e.g. seed 000 Eq. 5) is a complete calibration
//! without distortion. Unknown keys are ignored. Loading checks everything once
//! ([`Calibration::from_json_str`]); a [`Calibration`] in hand is always usable.

use super::camera::{Intrinsics, Pose};
use super::distortion::Distortion;
use super::homography::is_singular;
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Why a calibration file was rejected. Every variant is bad input (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum CalibFileError {
    /// The file cannot be read or written.
    #[error("calibration file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not JSON (syntax error, with line and column).
    #[error("calibration file is not valid JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// The top level is not an object.
    #[error("calibration file: the top level must be a JSON object")]
    NotAnObject,
    /// A required key is absent.
    #[error("calibration file: missing key `{key}`")]
    MissingKey {
        /// The key.
        key: &'static str,
    },
    /// A key holds the wrong JSON type.
    #[error("calibration file: `{key}` must be {expected}")]
    WrongType {
        /// The key.
        key: &'static str,
        /// What it must be.
        expected: &'static str,
    },
    /// An array has the wrong number of elements.
    #[error("calibration file: `{key}` must hold {expected} numbers, it holds {got}")]
    WrongLength {
        /// The key.
        key: &'static str,
        /// Required length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A number is NaN, infinite or out of f64 range.
    #[error("calibration file: `{key}[{index}]` is not a finite number")]
    NonFinite {
        /// The key.
        key: &'static str,
        /// Index in the array.
        index: usize,
    },
    /// The homography cannot be inverted (pixel -> world is undefined).
    #[error("calibration file: `homography` is singular")]
    SingularHomography,
    /// The camera matrix is not of the form [[a, g, u0], [0, b, v0], [0, 0, 1]] with
    /// a, b > 0.
    #[error("calibration file: `camera_matrix` {reason}")]
    BadCameraMatrix {
        /// What is wrong.
        reason: &'static str,
    },
    /// Distortion needs the camera matrix to normalise pixels.
    #[error("calibration file: `distortion` given without `camera_matrix`")]
    DistortionWithoutCameraMatrix,
    /// `image_size` is not two positive integers.
    #[error("calibration file: `image_size` must be [width, height], positive integers")]
    BadImageSize,
    /// `rms_px` is negative or not finite.
    #[error("calibration file: `rms_px` must be a finite number >= 0")]
    BadRms,
    /// `projection` is not one of the two names.
    #[error("calibration file: `projection` must be \"telecentric\" or \"perspective\", not {got}")]
    BadProjection {
        /// What the file holds (JSON text).
        got: String,
    },
    /// A perspective calibration needs the camera matrix to place the camera centre.
    #[error(
        "calibration file: `projection` \"perspective\" needs `camera_matrix` (H = K [r1 r2 t] locates the camera)"
    )]
    PerspectiveWithoutCameraMatrix,
    /// `homography` and `camera_matrix` do not describe a camera in front of the plate.
    #[error(
        "calibration file: `homography` is not K [r1 r2 t] for this `camera_matrix` (no camera pose)"
    )]
    NoCameraPose,
    /// `axis_plane_offset_mm` is not a finite number, or given for a telecentric file.
    #[error(
        "calibration file: `axis_plane_offset_mm` must be a finite number (mm) and needs `projection` \"perspective\""
    )]
    BadAxisPlaneOffset,
    /// `view_direction` is not three finite numbers with a non-zero z, or given for a
    /// perspective file.
    #[error(
        "calibration file: `view_direction` must be [vx, vy, vz] with vz != 0, for a telecentric file"
    )]
    BadViewDirection,
    /// A pose entry is malformed.
    #[error(
        "calibration file: `poses[{index}]` must be {{\"rvec\": [3 numbers], \"t\": [3 numbers]}}"
    )]
    BadPose {
        /// Index of the pose.
        index: usize,
    },
}

/// How the camera projects the scene (the file's `projection` key).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Projection {
    /// Parallel rays perpendicular to the plate (a telecentric lens).
    Telecentric,
    /// A pinhole camera at a finite distance (an ordinary, entocentric lens).
    Perspective,
}

impl Projection {
    /// The name used in files and JSON output.
    pub fn name(self) -> &'static str {
        match self {
            Projection::Telecentric => "telecentric",
            Projection::Perspective => "perspective",
        }
    }
}

/// One view's pose as stored in the file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    /// Rodrigues rotation vector, rad.
    pub rvec: [f64; 3],
    /// Translation, world unit (mm for a mm target).
    pub t: [f64; 3],
    /// This view's reprojection RMS, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_px: Option<f64>,
}

impl PoseRecord {
    /// The pose without its RMS.
    pub fn pose(&self) -> Pose {
        Pose {
            rvec: self.rvec,
            t: self.t,
        }
    }
}

/// A checked calibration: everything pixel <-> world mapping needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// World plane (mm) -> undistorted pixel (seed 000 Eq. 1 and 5), scaled as given.
    pub homography: Matrix3<f64>,
    /// The camera matrix, when known; required for a non-zero distortion.
    pub camera: Option<Intrinsics>,
    /// Lens distortion; zero when the file has none.
    pub distortion: Distortion,
    /// Image size (width, height), px.
    pub image_size: Option<(u32, u32)>,
    /// Overall reprojection RMS of the calibration, px.
    pub rms_px: Option<f64>,
    /// Per-view poses, when the calibration came from several views.
    pub poses: Vec<PoseRecord>,
    /// The file's `projection`; `None` when the key is absent (measured as
    /// telecentric, and said so).
    pub projection: Option<Projection>,
    /// Distance of the thread axis from the plate plane, mm, towards the camera
    /// (perspective only; 0 when absent).
    pub axis_plane_offset_mm: f64,
    /// Telecentric view direction (unit, world axes, towards the camera); `None`:
    /// square onto the plate.
    pub view_direction: Option<[f64; 3]>,
}

/// The serialised form (what [`Calibration::to_json_string`] writes).
#[derive(Serialize)]
struct FileOut<'a> {
    homography: [f64; 9],
    #[serde(skip_serializing_if = "Option::is_none")]
    camera_matrix: Option<[f64; 9]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    distortion: Option<[f64; 5]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    image_size: Option<[u32; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rms_px: Option<f64>,
    #[serde(skip_serializing_if = "<[PoseRecord]>::is_empty")]
    poses: &'a [PoseRecord],
    #[serde(skip_serializing_if = "Option::is_none")]
    projection: Option<Projection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    axis_plane_offset_mm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    view_direction: Option<[f64; 3]>,
}

fn numbers(
    obj: &serde_json::Map<String, Value>,
    key: &'static str,
    len: usize,
) -> Result<Option<Vec<f64>>, CalibFileError> {
    let Some(v) = obj.get(key) else {
        return Ok(None);
    };
    if v.is_null() {
        return Ok(None);
    }
    let arr = v.as_array().ok_or(CalibFileError::WrongType {
        key,
        expected: "an array of numbers",
    })?;
    if arr.len() != len {
        return Err(CalibFileError::WrongLength {
            key,
            expected: len,
            got: arr.len(),
        });
    }
    arr.iter()
        .enumerate()
        .map(|(index, x)| match x.as_f64() {
            Some(f) if f.is_finite() => Ok(f),
            Some(_) => Err(CalibFileError::NonFinite { key, index }),
            None if x.is_number() => Err(CalibFileError::NonFinite { key, index }),
            None => Err(CalibFileError::WrongType {
                key,
                expected: "an array of numbers",
            }),
        })
        .collect::<Result<Vec<f64>, _>>()
        .map(Some)
}

fn matrix3(v: &[f64]) -> Matrix3<f64> {
    Matrix3::from_row_slice(v)
}

/// Checks a row-major camera matrix and returns its intrinsics. A matrix whose `[2][2]`
/// entry is not 1 is divided by it first.
pub fn intrinsics_from_matrix(m: &[f64]) -> Result<Intrinsics, CalibFileError> {
    if m.len() != 9 {
        return Err(CalibFileError::WrongLength {
            key: "camera_matrix",
            expected: 9,
            got: m.len(),
        });
    }
    let s = m[8];
    if s == 0.0 {
        return Err(CalibFileError::BadCameraMatrix {
            reason: "has a zero in its last entry",
        });
    }
    let k: Vec<f64> = m.iter().map(|x| x / s).collect();
    let scale = k.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let tol = 1e-9 * scale.max(1.0);
    if k[3].abs() > tol || k[6].abs() > tol || k[7].abs() > tol {
        return Err(CalibFileError::BadCameraMatrix {
            reason: "must be upper triangular: [[fx, skew, u0], [0, fy, v0], [0, 0, 1]]",
        });
    }
    if !(k[0] > 0.0 && k[4] > 0.0) {
        return Err(CalibFileError::BadCameraMatrix {
            reason: "must have positive focal lengths",
        });
    }
    Ok(Intrinsics {
        alpha: k[0],
        gamma: k[1],
        u0: k[2],
        beta: k[4],
        v0: k[5],
    })
}

impl Calibration {
    /// A calibration holding only a homography (world mm -> pixel), e.g. seed 000
    /// Eq. (5). Fails on a singular or non-finite matrix.
    pub fn from_homography(h: Matrix3<f64>) -> Result<Self, CalibFileError> {
        if is_singular(&h) {
            return Err(CalibFileError::SingularHomography);
        }
        Ok(Calibration {
            homography: h,
            camera: None,
            distortion: Distortion::default(),
            image_size: None,
            rms_px: None,
            poses: Vec::new(),
            projection: None,
            axis_plane_offset_mm: 0.0,
            view_direction: None,
        })
    }

    /// The projection the measurement uses: the file's, or telecentric when absent
    /// (the flag says which).
    pub fn projection_or_assumed(&self) -> (Projection, bool) {
        match self.projection {
            Some(p) => (p, false),
            None => (Projection::Telecentric, true),
        }
    }

    /// The camera pose of a perspective calibration, from H ~ K [r1 r2 t] (seed 000
    /// Eq. 1): rotation R = [r1 r2 r1 x r2] (orthonormalised) and t with the plate in
    /// front of the camera (t_z > 0). `None` without a camera matrix or when K^-1 H has
    /// no such form.
    pub fn camera_pose(&self) -> Option<(Matrix3<f64>, nalgebra::Vector3<f64>)> {
        let k = self.camera?;
        let m = k.matrix().try_inverse()? * self.homography;
        let (c1, c2) = (m.column(0).into_owned(), m.column(1).into_owned());
        let (n1, n2) = (c1.norm(), c2.norm());
        if !(n1 > 0.0 && n2 > 0.0 && (n1 / n2 - 1.0).abs() < 0.05) {
            return None;
        }
        let mut lambda = 2.0 / (n1 + n2);
        let mut t = m.column(2).into_owned() * lambda;
        if t.z < 0.0 {
            lambda = -lambda;
            t = -t;
        }
        if t.z <= 0.0 {
            return None;
        }
        let (r1, r2) = (c1 * lambda, c2 * lambda);
        let mut r = Matrix3::zeros();
        r.set_column(0, &r1);
        r.set_column(1, &r2);
        r.set_column(2, &r1.cross(&r2));
        // Nearest rotation (SVD): the columns of K^-1 H are orthonormal only up to noise.
        let svd = r.svd(true, true);
        let (u, vt) = (svd.u?, svd.v_t?);
        let rot = u * vt;
        if rot.determinant() < 0.0
            || rot.iter().any(|x| !x.is_finite())
            || t.iter().any(|x| !x.is_finite())
        {
            return None;
        }
        Some((rot, t))
    }

    /// The camera centre of a perspective calibration in world (plate) coordinates,
    /// mm: `C = -R^T t`, the plate frame's z axis being `x × y` of its world axes.
    /// `None` for a telecentric file or without a pose.
    pub fn camera_centre_mm(&self) -> Option<[f64; 3]> {
        if self.projection != Some(Projection::Perspective) {
            return None;
        }
        let (r, t) = self.camera_pose()?;
        let c = -(r.transpose() * t);
        Some([c.x, c.y, c.z])
    }

    /// Parses and checks a calibration file's text (module doc for the format).
    pub fn from_json_str(text: &str) -> Result<Self, CalibFileError> {
        let v: Value = serde_json::from_str(text)?;
        let obj = v.as_object().ok_or(CalibFileError::NotAnObject)?;
        let h = numbers(obj, "homography", 9)?
            .ok_or(CalibFileError::MissingKey { key: "homography" })?;
        let mut cal = Calibration::from_homography(matrix3(&h))?;
        if let Some(k) = numbers(obj, "camera_matrix", 9)? {
            cal.camera = Some(intrinsics_from_matrix(&k)?);
        }
        if let Some(d) = numbers(obj, "distortion", 5)? {
            let d = Distortion::from_array([d[0], d[1], d[2], d[3], d[4]]);
            if cal.camera.is_none() && !d.is_zero() {
                return Err(CalibFileError::DistortionWithoutCameraMatrix);
            }
            cal.distortion = d;
        }
        if let Some(sz) = obj.get("image_size").filter(|v| !v.is_null()) {
            let arr = sz.as_array().ok_or(CalibFileError::BadImageSize)?;
            let dims: Vec<u32> = arr
                .iter()
                .filter_map(|x| x.as_u64())
                .filter_map(|x| u32::try_from(x).ok())
                .filter(|x| *x > 0)
                .collect();
            if arr.len() != 2 || dims.len() != 2 {
                return Err(CalibFileError::BadImageSize);
            }
            cal.image_size = Some((dims[0], dims[1]));
        }
        if let Some(r) = obj.get("rms_px").filter(|v| !v.is_null()) {
            match r.as_f64() {
                Some(x) if x.is_finite() && x >= 0.0 => cal.rms_px = Some(x),
                _ => return Err(CalibFileError::BadRms),
            }
        }
        if let Some(p) = obj.get("poses").filter(|v| !v.is_null()) {
            let arr = p.as_array().ok_or(CalibFileError::WrongType {
                key: "poses",
                expected: "an array",
            })?;
            for (index, e) in arr.iter().enumerate() {
                let rec: PoseRecord = serde_json::from_value(e.clone())
                    .map_err(|_| CalibFileError::BadPose { index })?;
                if rec.rvec.iter().chain(&rec.t).any(|x| !x.is_finite()) {
                    return Err(CalibFileError::BadPose { index });
                }
                cal.poses.push(rec);
            }
        }
        if let Some(p) = obj.get("projection").filter(|v| !v.is_null()) {
            cal.projection = Some(match p.as_str() {
                Some("telecentric") => Projection::Telecentric,
                Some("perspective") => Projection::Perspective,
                _ => return Err(CalibFileError::BadProjection { got: p.to_string() }),
            });
        }
        if let Some(o) = obj.get("axis_plane_offset_mm").filter(|v| !v.is_null()) {
            match o.as_f64() {
                Some(x) if x.is_finite() && cal.projection == Some(Projection::Perspective) => {
                    cal.axis_plane_offset_mm = x
                }
                _ => return Err(CalibFileError::BadAxisPlaneOffset),
            }
        }
        if let Some(v) = numbers(obj, "view_direction", 3)? {
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if cal.projection == Some(Projection::Perspective) || v[2] == 0.0 || n == 0.0 {
                return Err(CalibFileError::BadViewDirection);
            }
            cal.view_direction = Some([v[0] / n, v[1] / n, v[2] / n]);
        }
        if cal.projection == Some(Projection::Perspective) {
            if cal.camera.is_none() {
                return Err(CalibFileError::PerspectiveWithoutCameraMatrix);
            }
            if cal.camera_centre_mm().is_none() {
                return Err(CalibFileError::NoCameraPose);
            }
        }
        Ok(cal)
    }

    /// Reads and checks a calibration file.
    pub fn load(path: &Path) -> Result<Self, CalibFileError> {
        let text = crate::files::read_to_string(path).map_err(|e| CalibFileError::Io {
            path: path.to_path_buf(),
            source: e.into_io(),
        })?;
        Self::from_json_str(&text)
    }

    /// The file's JSON text (pretty-printed). `distortion` is written as five numbers
    /// whenever a camera matrix is present.
    pub fn to_json_string(&self) -> String {
        let mut h = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                h[3 * r + c] = self.homography[(r, c)];
            }
        }
        let out = FileOut {
            homography: h,
            camera_matrix: self.camera.map(|k| k.to_row_major()),
            distortion: (self.camera.is_some() || !self.distortion.is_zero())
                .then(|| self.distortion.to_array()),
            image_size: self.image_size.map(|(w, h)| [w, h]),
            rms_px: self.rms_px,
            poses: &self.poses,
            projection: self.projection,
            axis_plane_offset_mm: (self.axis_plane_offset_mm != 0.0)
                .then_some(self.axis_plane_offset_mm),
            view_direction: self.view_direction,
        };
        // Serialising plain numbers and arrays cannot fail (non-finite floats become
        // null, which `from_json_str` then rejects).
        serde_json::to_string_pretty(&out).unwrap_or_default()
    }

    /// Writes the file.
    pub fn save(&self, path: &Path) -> Result<(), CalibFileError> {
        let mut text = self.to_json_string();
        text.push('\n');
        crate::files::write_atomic(path, text.as_bytes()).map_err(|e| CalibFileError::Io {
            path: path.to_path_buf(),
            source: e.into_io(),
        })
    }
}
