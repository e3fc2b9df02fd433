//! What a capture returns.
//!
//! Until the streaming vision core lands, a capture reports whole-frame grey-level
//! statistics over the ROI: exact integer sums, no floating point.

use crate::config::Roi;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

/// Number of bins of the coarse histogram carried in [`FrameStats`]; each bin covers
/// `256 / HISTOGRAM_BINS` grey levels. (The device keeps all 256 bins internally.)
pub const HISTOGRAM_BINS: usize = 32;

/// Where the processed frame came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum FrameSource {
    /// The board's image sensor, on a `Capture` request.
    Sensor,
    /// The board's image sensor, started by the trigger input (sent as an event).
    Trigger,
    /// A frame injected over the link (`InjectBegin` + rows).
    Injected,
}

/// Grey-level statistics of the ROI of one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct FrameStats {
    /// Pixels counted (ROI width times height).
    pub pixels: u32,
    /// Darkest grey level.
    pub min: u8,
    /// Brightest grey level.
    pub max: u8,
    /// Mean grey level in 1/256 grey levels, rounded to nearest.
    pub mean_q8: u16,
    /// Otsu's threshold (seed 000 section 3.1, Otsu 1979): the level `t` maximising the
    /// between-class variance of the classes `<= t` and `> t`.
    pub otsu_threshold: u8,
    /// Coarse histogram: bin `i` counts grey levels `8i..8i+7`.
    pub histogram: [u32; HISTOGRAM_BINS],
}

/// The features of one processed frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Features {
    /// Frame counter of the device, starting at 1 after power-up.
    pub frame_id: u32,
    /// Where the frame came from.
    pub source: FrameSource,
    /// Full frame width in pixels.
    pub width: u16,
    /// Full frame height in pixels.
    pub height: u16,
    /// The ROI that was processed (the whole frame when none is configured).
    pub roi: Roi,
    /// Grey-level statistics of the ROI.
    pub stats: FrameStats,
    /// The threshold the configured [`crate::ThresholdMode`] selects for this frame.
    pub threshold: u8,
}
