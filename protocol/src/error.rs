//! Typed errors that cross the wire, each with a stable numeric code.
//!
//! The codes are part of the protocol: a host script may match on them. Never reuse or
//! renumber a code; add new ones at the end of their range.

pub use crate::config::ConfigError;
use crate::config::Roi;
use core::fmt;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

/// Why a received frame was dropped. The receiver counts each kind
/// (see [`crate::LinkCounters`]) and, on the device, answers with
/// [`crate::ResponseBody::LinkError`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum FrameError {
    /// The CRC-32 over the payload did not match the one carried in the frame.
    Crc {
        /// CRC carried by the frame.
        received: u32,
        /// CRC computed over the payload.
        computed: u32,
    },
    /// More bytes arrived before a delimiter than the largest frame can hold.
    /// The bytes up to the next delimiter were discarded.
    TooLong {
        /// Bytes seen before the frame was cut off (at least `max + 1`).
        len: u32,
        /// The largest encoded frame, [`crate::MAX_ENCODED_FRAME_LEN`].
        max: u32,
    },
    /// The bytes between two delimiters are not valid COBS.
    Cobs,
    /// The frame is shorter than a CRC plus one payload byte.
    TooShort {
        /// Decoded length in bytes.
        len: u32,
    },
    /// The CRC matched but the payload is not a valid message: wrong field values,
    /// truncated fields or trailing bytes.
    Malformed,
    /// The CRC matched but the message names a variant this side does not know
    /// (usually a newer peer).
    UnknownVariant {
        /// The variant index found.
        variant: u32,
    },
}

impl FrameError {
    /// Stable numeric code, 100..=199.
    pub const fn code(&self) -> u16 {
        match self {
            FrameError::Crc { .. } => 100,
            FrameError::TooLong { .. } => 101,
            FrameError::Cobs => 102,
            FrameError::TooShort { .. } => 103,
            FrameError::Malformed => 104,
            FrameError::UnknownVariant { .. } => 105,
        }
    }
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameError::Crc { received, computed } => write!(
                f,
                "frame CRC mismatch (received {received:#010x}, computed {computed:#010x})"
            ),
            FrameError::TooLong { len, max } => {
                write!(
                    f,
                    "frame too long ({len} bytes before a delimiter, max {max})"
                )
            }
            FrameError::Cobs => write!(f, "frame is not valid COBS"),
            FrameError::TooShort { len } => write!(f, "frame too short ({len} bytes)"),
            FrameError::Malformed => write!(f, "frame payload is not a valid message"),
            FrameError::UnknownVariant { variant } => {
                write!(f, "unknown message variant {variant}")
            }
        }
    }
}

impl core::error::Error for FrameError {}

/// Why an injected frame's size was refused ([`DeviceError::FrameSizeInvalid`]),
/// with what the device expected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum FrameSizeProblem {
    /// The width or the height is zero.
    Empty,
    /// Wider or taller than the device processes.
    TooLarge {
        /// Widest frame the device processes, pixels.
        max_width: u16,
        /// Tallest frame the device processes, pixels.
        max_height: u16,
    },
    /// The frame does not contain the ROI of the configuration it would be processed
    /// with (the one in force, or the one `InjectBeginWith` carried). A ROI is
    /// validated against the sensor, so a frame smaller than the sensor needs a ROI
    /// that fits it (configuration key `roi`; `None` is the whole frame).
    RoiOutside(Roi),
}

/// An error reply from the device to one request. Nothing was changed on the device.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum DeviceError {
    /// `Hello` named a protocol version the device does not speak.
    UnsupportedVersion {
        /// The device's version.
        device: u16,
        /// The version the host asked for.
        requested: u16,
    },
    /// The configuration was rejected whole; the previous one stays in force.
    InvalidConfig(ConfigError),
    /// A row arrived but no injected frame is open (`InjectBegin` first).
    NotInjecting,
    /// A row segment arrived out of order. Rows must come top to bottom and, within a
    /// row, segments left to right without gaps.
    RowOutOfOrder {
        /// Row the device expects next.
        expected_row: u16,
        /// Pixel offset within that row the device expects next.
        expected_offset: u16,
        /// Row that arrived.
        row: u16,
        /// Offset that arrived.
        offset: u16,
    },
    /// A row segment would reach past the end of the declared row, or its byte count
    /// is not a whole number of pixels.
    RowSegmentInvalid {
        /// Row of the segment.
        row: u16,
    },
    /// The injected frame's size is zero, larger than the device can process, or
    /// does not contain the configured ROI; `problem` says which, with what the
    /// device expected.
    FrameSizeInvalid {
        /// Declared width in pixels.
        width: u16,
        /// Declared height in pixels.
        height: u16,
        /// Which limit the size broke.
        problem: FrameSizeProblem,
    },
    /// The board's sensor failed to deliver a frame.
    SensorFault,
    /// The request is valid but cannot be served in this state (e.g. a sensor capture
    /// while an injected frame is open).
    Busy,
    /// `GetStripePoints` for a frame whose stripe points are not kept: not the last
    /// processed frame, or that frame was not processed in stripe mode.
    NoStripePoints {
        /// The frame asked for.
        frame_id: u32,
        /// The last processed frame (0: none yet).
        last: u32,
    },
    /// `GetFeatures` for a frame that is not the last one processed (its features
    /// are gone, or it was never completed).
    NoFeatures {
        /// The frame asked for.
        frame_id: u32,
        /// The last processed frame (0: none yet).
        last: u32,
    },
    /// `GetFeaturesFor` a request that did not start the last processed frame (it
    /// started no frame, or another frame ended since, or a new session began).
    NoFeaturesFor {
        /// The request id asked for.
        request_id: u32,
        /// The last processed frame (0: none yet).
        last: u32,
    },
}

impl DeviceError {
    /// Stable numeric code: 1..=99 for device errors, 200..=299 for configuration
    /// errors (the code of the inner [`ConfigError`]).
    pub const fn code(&self) -> u16 {
        match self {
            DeviceError::UnsupportedVersion { .. } => 1,
            DeviceError::InvalidConfig(e) => e.code(),
            DeviceError::NotInjecting => 2,
            DeviceError::RowOutOfOrder { .. } => 3,
            DeviceError::RowSegmentInvalid { .. } => 4,
            DeviceError::FrameSizeInvalid { .. } => 5,
            DeviceError::SensorFault => 6,
            DeviceError::Busy => 7,
            DeviceError::NoStripePoints { .. } => 8,
            DeviceError::NoFeatures { .. } => 9,
            DeviceError::NoFeaturesFor { .. } => 10,
        }
    }
}

impl fmt::Display for DeviceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DeviceError::UnsupportedVersion { device, requested } => write!(
                f,
                "device speaks protocol version {device}, host asked for {requested}"
            ),
            DeviceError::InvalidConfig(e) => write!(f, "configuration rejected: {e}"),
            DeviceError::NotInjecting => write!(f, "no injected frame is open"),
            DeviceError::RowOutOfOrder {
                expected_row,
                expected_offset,
                row,
                offset,
            } => write!(
                f,
                "row segment {row}@{offset} out of order (expected {expected_row}@{expected_offset})"
            ),
            DeviceError::RowSegmentInvalid { row } => {
                write!(f, "row segment of row {row} does not fit the frame")
            }
            DeviceError::FrameSizeInvalid {
                width,
                height,
                problem,
            } => {
                write!(f, "frame size {width}x{height} not accepted: ")?;
                match problem {
                    FrameSizeProblem::Empty => write!(f, "width and height must be at least 1 px"),
                    FrameSizeProblem::TooLarge {
                        max_width,
                        max_height,
                    } => write!(
                        f,
                        "the device processes frames up to {max_width}x{max_height} px"
                    ),
                    FrameSizeProblem::RoiOutside(roi) => write!(
                        f,
                        "it does not contain the configured ROI {}x{} at ({}, {}), which \
                         needs a frame of at least {}x{} px; inject a frame that large or \
                         change the configuration's `roi` (none: the whole frame)",
                        roi.width,
                        roi.height,
                        roi.x,
                        roi.y,
                        u32::from(roi.x).saturating_add(u32::from(roi.width)),
                        u32::from(roi.y).saturating_add(u32::from(roi.height)),
                    ),
                }
            }
            DeviceError::SensorFault => write!(f, "sensor failed to deliver a frame"),
            DeviceError::Busy => write!(
                f,
                "device busy with an injected frame (it is abandoned by InjectAbort, a new \
                 session's Hello, or {} ms without a row)",
                crate::config::INJECT_IDLE_TIMEOUT_MS
            ),
            DeviceError::NoStripePoints { frame_id, last } => write!(
                f,
                "no stripe points kept for frame {frame_id} (last frame {last}; only the \
                 last frame's, in stripe mode)"
            ),
            DeviceError::NoFeatures { frame_id, last } => write!(
                f,
                "no features kept for frame {frame_id} (only the last frame's: {last})"
            ),
            DeviceError::NoFeaturesFor { request_id, last } => write!(
                f,
                "request {request_id} did not start the last processed frame ({last}); \
                 only the last frame's features are kept"
            ),
        }
    }
}

impl core::error::Error for DeviceError {}

/// Frames dropped by kind, and frames accepted. Counters saturate at `u32::MAX`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct LinkCounters {
    /// Frames that decoded to a message.
    pub frames_ok: u32,
    /// [`FrameError::Crc`].
    pub crc: u32,
    /// [`FrameError::TooLong`].
    pub too_long: u32,
    /// [`FrameError::Cobs`].
    pub cobs: u32,
    /// [`FrameError::TooShort`].
    pub too_short: u32,
    /// [`FrameError::Malformed`].
    pub malformed: u32,
    /// [`FrameError::UnknownVariant`].
    pub unknown_variant: u32,
}

impl LinkCounters {
    /// Counts one dropped frame of the kind of `e`.
    pub fn record(&mut self, e: &FrameError) {
        let c = match e {
            FrameError::Crc { .. } => &mut self.crc,
            FrameError::TooLong { .. } => &mut self.too_long,
            FrameError::Cobs => &mut self.cobs,
            FrameError::TooShort { .. } => &mut self.too_short,
            FrameError::Malformed => &mut self.malformed,
            FrameError::UnknownVariant { .. } => &mut self.unknown_variant,
        };
        *c = c.saturating_add(1);
    }

    /// Counts one good frame.
    pub fn record_ok(&mut self) {
        self.frames_ok = self.frames_ok.saturating_add(1);
    }

    /// All dropped frames.
    pub fn errors(&self) -> u32 {
        [
            self.crc,
            self.too_long,
            self.cobs,
            self.too_short,
            self.malformed,
            self.unknown_variant,
        ]
        .iter()
        .fold(0u32, |a, &b| a.saturating_add(b))
    }
}
