#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod blur;
pub mod calib;
pub mod correlated;
pub mod design;
pub mod device_ghost;
pub mod form_fit;
pub mod ghost;
pub mod measure;
pub mod overlay;
pub mod parameters;
pub mod reconstruct;
pub mod revolution;
pub mod rig;
pub mod search;
pub mod steger;
pub mod step;
pub mod uncertainty;
pub mod verdict;

pub use measure::{
    Extractor, InternalMeasureError, InternalRun, device_centres, device_points,
    device_stripe_points, ghost_model, measure_device_centres, measure_grey, measure_points,
    measure_points_as,
};
pub use parameters::{
    ImageErrors, InternalMeasurement, Parameters, ProfileError, ProfileOptions, TaperDirection,
    measure,
};
pub use reconstruct::{Dropped, Face, PixelError, RealPoint, ReconstructError, Reconstructor};
pub use revolution::{CombineError, Combined, combine};
pub use rig::{GhostModel, InternalRig, Plane, RigError};
pub use steger::{CentreMode, Extraction, StegerError, StegerOptions, StripeCentre};
