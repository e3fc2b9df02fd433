//! Measuring a thread (issue 4, DESIGN steps 9-10): an image through the firmware's
//! vision pipeline in-process, the features mapped to the world plane, the thread
//! parameters with their uncertainties.
//!
//! ```text
//! image file ─► image::load_grey ─► image::run (Pipeline<5480>, row by row) ─► Vision
//!   Vision + Mapping (plain scale, or calibration: undistort + H^-1)
//!     ─► params::thread_params ─► ThreadParams ─► format (JSON object / text)
//! ```
//!
//! Units: device features in 1/256 px (frame coordinates, y down); everything after
//! the mapping in world mm and degrees.

pub mod batch;
pub mod consistency;
pub mod format;
pub mod image;
pub mod outline;
pub mod params;
pub mod pitch;
pub mod robust;

use crate::calib::{MapError, WorldMap};
use std::time::Instant;
use threadcam_protocol::{AxisMode, Vision, VisionCounters};

use crate::calib::Projection;
pub use image::{ImageError, MAX_WIDTH, load_grey};
pub use outline::{Eye, HelixModel, ThreadHand};
pub use params::{
    OutlineCorrection, ThreadParams, ToothParams, thread_params, thread_params_helix,
};
pub use robust::Estimate;

/// Pixel -> world plane.
#[derive(Clone, Debug)]
pub enum Mapping {
    /// World = pixel x scale (mm/px), axes as the image's (y down).
    Scale(f64),
    /// A calibration: undistort, then H^-1 (seed 000 Eq. 6-7).
    Calibrated(Box<WorldMap>),
}

impl Mapping {
    /// Refuses a frame of another size than the calibration was made for (a plain
    /// scale, or a calibration without `image_size`, takes any size).
    pub fn check_image_size(&self, width: u32, height: u32) -> Result<(), ImageError> {
        match self {
            Mapping::Calibrated(m) => match m.image_size() {
                Some((cw, ch)) if (cw, ch) != (width, height) => Err(ImageError::CalibrationSize {
                    width,
                    height,
                    cal_width: cw,
                    cal_height: ch,
                }),
                _ => Ok(()),
            },
            Mapping::Scale(_) => Ok(()),
        }
    }

    /// A pixel (frame coordinates, px) in world mm.
    pub fn to_world(&self, u: f64, v: f64) -> Result<(f64, f64), MapError> {
        match self {
            Mapping::Scale(s) => {
                if u.is_finite() && v.is_finite() {
                    Ok((u * s, v * s))
                } else {
                    Err(MapError::NonFinite(u, v))
                }
            }
            Mapping::Calibrated(m) => m.pixel_to_world(u, v),
        }
    }
}

impl Mapping {
    /// The projection the helix model uses, whether it was assumed (no `projection`
    /// key, or a plain scale), the camera (centre or view direction, world mm) and the
    /// axis's offset from the plate plane.
    pub fn optics(&self) -> (Projection, bool, Eye, f64) {
        match self {
            // World = pixel x scale keeps the image's orientation: the camera is on the
            // plate frame's -z side.
            Mapping::Scale(_) => (
                Projection::Telecentric,
                true,
                Eye::Parallel([0.0, 0.0, -1.0]),
                0.0,
            ),
            Mapping::Calibrated(m) => {
                let (p, assumed) = m.projection();
                let eye = match p {
                    Projection::Telecentric => Eye::Parallel(m.eye()),
                    Projection::Perspective => Eye::Centre(m.eye()),
                };
                (p, assumed, eye, m.axis_plane_offset_mm())
            }
        }
    }
}

/// How the thread is modelled (`measure --hand --starts --planar --root-radius-mm`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HelixOptions {
    /// Hand of the helix.
    pub hand: ThreadHand,
    /// Starts (>= 1).
    pub starts: u32,
    /// A flat object: no helix model, the outline is the section.
    pub planar: bool,
    /// Root fillet radius of the helix model, mm (`None`: sharp).
    pub root_radius_mm: Option<f64>,
}

impl Default for HelixOptions {
    fn default() -> Self {
        HelixOptions {
            hand: ThreadHand::Right,
            starts: 1,
            planar: false,
            root_radius_mm: None,
        }
    }
}

/// The model a measurement used (JSON `model`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ModelInfo {
    /// `"telecentric"` or `"perspective"`.
    pub projection: &'static str,
    /// True when the projection was assumed (no `projection` key in the calibration,
    /// or a plain `--scale`).
    pub assumed: bool,
    /// Perspective: the camera centre's distance from the plate plane, mm.
    pub camera_distance_mm: Option<f64>,
    /// `"right"` or `"left"`.
    pub hand: &'static str,
    /// Starts.
    pub starts: u32,
    /// Root fillet radius the helix model assumed, mm (`None`: a sharp root).
    pub root_radius_mm: Option<f64>,
    /// `"helix"` (the outline corrected) or `"planar"` (`--planar`: taken as the
    /// section).
    pub object: &'static str,
    /// False when the helix model could not be applied (no axis or pitch to build it
    /// on: fewer than two teeth on a profile): the parameters are then the outline's,
    /// uncorrected, and off by the helix's effect (tens of um in the pitch diameter).
    pub applied: bool,
}

/// One measured frame.
#[derive(Clone, Debug)]
pub struct Measurement {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// What the device pipeline found.
    pub vision: Vision,
    /// The thread parameters.
    pub params: ThreadParams,
    /// The model the parameters were measured with.
    pub model: ModelInfo,
    /// What the helix model changed (`None` with `--planar`, or when the frame gave no
    /// model to build on).
    pub outline_correction: Option<OutlineCorrection>,
    /// Pipeline plus parameters, ms (no image decoding).
    pub elapsed_ms: f64,
}

/// Why a frame gave no measurement.
#[derive(Debug, thiserror::Error)]
pub enum MeasureError {
    /// The image cannot be used (bad input).
    #[error(transparent)]
    Image(#[from] ImageError),
    /// The pipeline found no complete tooth, or too few to measure; says which
    /// stage lost the thread.
    #[error("no thread measured: {0}")]
    NoThread(String),
    /// The features contradict each other: they cannot be a thread (a corrupted or
    /// faulty device; [`consistency`]).
    #[error("no thread measured: the features cannot be a thread: {0}")]
    Inconsistent(#[from] consistency::Inconsistent),
}

/// Which stage lost the thread, from the device's counters (None: teeth found).
pub fn lost_at(v: &Vision) -> Option<String> {
    let c: &VisionCounters = &v.counters;
    if !v.teeth.is_empty() {
        return None;
    }
    Some(if c.candidates == 0 {
        "no edge candidates (no contrast in the image)".into()
    } else if c.edge_points == 0 {
        format!(
            "no edge points ({} candidates rejected: contrast {}, crossing {}, direction {}, DEDO {}, width {})",
            c.candidates,
            c.rejected_contrast,
            c.rejected_crossing,
            c.rejected_direction,
            c.rejected_dedo,
            c.rejected_width
        )
    } else if v.lines.is_empty() {
        format!(
            "no flank lines ({} edge points, {} components: area filter {}, inclination filter {})",
            c.edge_points, c.components_closed, c.filtered_area, c.filtered_inclination
        )
    } else {
        format!(
            "no complete tooth ({} flank lines: unmatched {}, partial teeth {}, short flanks {}, irregular {})",
            v.lines.len(),
            c.unmatched_flanks,
            c.partial_teeth,
            c.short_flanks,
            c.irregular_teeth
        )
    })
}

/// Measures one decoded grey frame (a right-hand single-start helix).
pub fn measure_grey(
    img: &::image::GrayImage,
    axis: AxisMode,
    map: &Mapping,
) -> Result<Measurement, MeasureError> {
    measure_grey_with(img, axis, map, &HelixOptions::default())
}

/// Measures one decoded grey frame with the given thread model.
pub fn measure_grey_with(
    img: &::image::GrayImage,
    axis: AxisMode,
    map: &Mapping,
    opts: &HelixOptions,
) -> Result<Measurement, MeasureError> {
    let t0 = Instant::now();
    map.check_image_size(img.width(), img.height())?;
    let vision = image::run(img, axis)?;
    measure_vision_with(vision, img.width(), img.height(), map, t0, opts)
}

/// The thread parameters from features a pipeline (in-process or on a device) found
/// on a `width` x `height` frame; `t0` is when processing began (for `elapsed_ms`).
pub fn measure_vision(
    vision: Vision,
    width: u32,
    height: u32,
    map: &Mapping,
    t0: Instant,
) -> Result<Measurement, MeasureError> {
    measure_vision_with(vision, width, height, map, t0, &HelixOptions::default())
}

/// [`measure_vision`] with the given thread model.
pub fn measure_vision_with(
    vision: Vision,
    width: u32,
    height: u32,
    map: &Mapping,
    t0: Instant,
    opts: &HelixOptions,
) -> Result<Measurement, MeasureError> {
    map.check_image_size(width, height)?;
    if let Some(why) = lost_at(&vision) {
        return Err(MeasureError::NoThread(why));
    }
    consistency::check(&vision, width, height)?;
    let (projection, assumed, eye, offset) = map.optics();
    let mut model = ModelInfo {
        projection: projection.name(),
        assumed,
        camera_distance_mm: match eye {
            Eye::Centre(c) => Some(c[2].abs()),
            Eye::Parallel(_) => None,
        },
        hand: opts.hand.name(),
        starts: opts.starts,
        root_radius_mm: opts.root_radius_mm,
        object: if opts.planar { "planar" } else { "helix" },
        applied: true,
    };
    let (params, outline_correction) = if opts.planar {
        (thread_params(&vision, map), None)
    } else {
        thread_params_helix(
            &vision,
            map,
            &HelixModel {
                eye,
                axis_plane_offset_mm: offset,
                hand: opts.hand,
                starts: opts.starts.max(1),
                root_radius_mm: opts.root_radius_mm,
            },
        )
    };
    model.applied = opts.planar || outline_correction.is_some();
    let elapsed_ms = t0.elapsed().as_secs_f64() * 1e3;
    if params.teeth.is_empty() {
        return Err(MeasureError::NoThread(format!(
            "{} teeth found, none could be mapped to the world plane",
            vision.teeth.len()
        )));
    }
    Ok(Measurement {
        width,
        height,
        vision,
        params,
        model,
        outline_correction,
        elapsed_ms,
    })
}
