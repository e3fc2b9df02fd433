//! Camera calibration and pixel <-> world mapping (issue 5; seed 000 sec. 2.3-2.4,
//! seed 001 sec. 4.2 a).
//!
//! ```text
//!  Model.txt + dataN.txt ─► points ─► homography::dlt (per view, Hartley-normalised)
//!        ─► zhang::closed_form (v_ij constraints) ─► extrinsics per view
//!        ─► refine::levenberg_marquardt (intrinsics, distortion, every pose)
//!        ─► Calibration (io: the JSON file) ─► map::WorldMap (pixel <-> mm)
//! ```
//!
//! Units: pixels for image coordinates and the camera matrix; the target's unit (mm
//! for our targets, inches in Zhang's data) for world coordinates and translations;
//! radians for rotation vectors; distortion coefficients are dimensionless (they act
//! on normalised coordinates).

pub mod camera;
pub mod detect;
pub mod distortion;
pub mod homography;
pub mod io;
pub mod map;
pub mod points;
pub mod refine;
pub mod targets;
pub mod zhang;

pub use camera::{Intrinsics, Pose};
pub use distortion::Distortion;
pub use io::{CalibFileError, Calibration, PoseRecord, Projection};
pub use map::{MapError, WorldMap};
pub use points::PointsError;
pub use zhang::{CalibrationReport, DistortionModel, ZhangError, ZhangOptions, calibrate};
