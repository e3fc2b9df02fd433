//! Internal threads (issue 7, seed 001): the laser-stripe rig through the two-sided
//! 45 deg prism. The rig model ([`rig`]) is what calibration produces and what
//! reconstruction consumes; everything is in the camera frame (mm), so nothing
//! depends on where the prism's world frame is.
//!
//! ```text
//!  grey frame ─► steger (f64 reference: local threshold + Hessian) ─► stripe points (px)
//!     (ghost: the mirror's ghost predicted through the rig and taken off the frame first;
//!      device_ghost: taken off the device's column centroids by the rig's ghost model)
//!     ─► reconstruct: undistort ─► camera ray ─► which mirror (prism faces)
//!        ─► ray ∩ laser plane (the fan plane, where the virtual points lie) ─► P_virtual
//!        ─► un-mirror (seed Eq. 8)
//!        ─► P_real in the laser plane
//!     ─► profile: axis, crests, roots ─► pitch, tooth height, taper (API 5B)
//!     ─► tolerance: verdict (api-5b-8rd)
//! ```
//!
//! [`step`] is the seed's accuracy check (sec. 5.2, Fig. 11): the height of a step
//! block's middle step above its lower one (`threadcam measure-step`).
//!
//! [`revolution`] combines the frames of one coupling at several rotations
//! (`measure-internal --combine`).
//!
//! [`calib`] produces the rig (seed 4.2 b-c, `threadcam calibrate-internal`).

pub mod blur;
pub mod calib;
pub mod correlated;
pub mod device_ghost;
pub mod form_fit;
pub mod ghost;
pub mod overlay;
pub mod pipeline;
pub mod profile;
pub mod reconstruct;
pub mod revolution;
pub mod rig;
pub mod steger;
pub mod step;
pub mod tolerance;
pub mod uncertainty;

pub use pipeline::{
    Extractor, InternalMeasureError, InternalRun, device_centres, device_points,
    device_stripe_points, ghost_model, measure_device_centres, measure_grey, measure_points,
    measure_points_as,
};
pub use profile::{
    ImageErrors, InternalMeasurement, Parameters, ProfileError, ProfileOptions, TaperDirection,
    measure,
};
pub use reconstruct::{Dropped, Face, PixelError, RealPoint, ReconstructError, Reconstructor};
pub use revolution::{CombineError, Combined, combine};
pub use rig::{InternalRig, Plane, RigError};
pub use steger::{CentreMode, Extraction, StegerError, StegerOptions, StripeCentre};
