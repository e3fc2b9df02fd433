#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::arithmetic_side_effects
    )
)]

pub mod config;
pub mod error;
pub mod features;
pub mod frame;
pub mod message;

/// postcard's `MaxSize`, re-exported so dependants size buffers with the same trait.
pub use postcard::experimental::max_size as postcard_max_size;

pub use config::{AxisMode, Config, Mode, Roi, StripeParams, ThresholdMode, VisionParams};
pub use error::{ConfigError, DeviceError, FrameError, FrameSizeProblem};
pub use features::{
    Axis, Features, FlankLine, FrameSource, FrameStats, Hand, Point, Side, StripePage,
    StripePageRef, StripePoint, StripeSummary, Tooth, Vision, VisionCounters,
};
pub use frame::{
    FrameDecoder, LinkCounters, MAX_ENCODED_FRAME_LEN, MAX_FRAME_LEN, MAX_PAYLOAD_LEN,
    decode_request, decode_response, encode_request, encode_response,
};
pub use message::{
    Capacities, EVENT_ID, INJECT_IDLE_TIMEOUT_MS, Info, InjectHeader, PixelFormat, Pixels, Request,
    RequestBody, Response, ResponseBody, RowSegment, Stats,
};

/// Version of the wire encoding. Bumped on every change to any message's encoding;
/// the handshake (`Hello` → `Info`) compares it.
pub const PROTOCOL_VERSION: u16 = 7;
