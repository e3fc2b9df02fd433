//! Every message, both ways.
//!
//! The host sends [`Request`]s, each with an `id` it chooses (never [`EVENT_ID`]);
//! the device answers each with exactly one [`Response`] carrying the same `id`.
//! A host that retries a request resends it with the same `id`: the device then
//! re-sends its stored answer instead of executing the request twice, so every request
//! is safe to retry. Frames the device could not decode are answered with
//! [`ResponseBody::LinkError`] under [`EVENT_ID`] (their id is not trustworthy);
//! captures started by the trigger input are sent as events under [`EVENT_ID`] too.

use crate::config::Config;
use crate::error::LinkCounters;
use crate::error::{DeviceError, FrameError};
use crate::features::{Features, StripePage};
use core::fmt;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The id of unsolicited device messages (trigger events, link errors). Hosts number
/// their requests from 1.
pub const EVENT_ID: u32 = 0;

/// Largest number of pixel bytes in one [`RowSegment`]. A row longer than this is
/// sent in several segments. 4 KiB keeps the device's receive buffer small while a
/// 5480 px grey row needs only two segments.
pub const MAX_ROW_SEGMENT_BYTES: usize = 4096;

pub use crate::config::INJECT_IDLE_TIMEOUT_MS;

/// Length of [`Info::board`] in bytes.
pub const BOARD_NAME_LEN: usize = 24;

/// A request from the host.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Request<'a> {
    /// Chosen by the host, echoed in the reply. Never [`EVENT_ID`].
    pub id: u32,
    /// What is asked.
    #[serde(borrow)]
    pub body: RequestBody<'a>,
}

/// What the host asks. Variants are only ever appended (their index is the wire tag).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum RequestBody<'a> {
    /// Handshake; answered by [`ResponseBody::Info`].
    Hello {
        /// The host's [`crate::PROTOCOL_VERSION`].
        protocol_version: u16,
    },
    /// Answered by [`ResponseBody::Config`] with the configuration in force.
    GetConfig,
    /// Replace the whole configuration. Answered by [`ResponseBody::Config`] with the
    /// new configuration, or an error after which the old one stays in force.
    SetConfig(Config),
    /// Capture a frame from the board's sensor and process it with the configuration
    /// in force; answered by [`ResponseBody::Features`].
    Capture,
    /// Open an injected frame, processed with the configuration in force; answered by
    /// [`ResponseBody::InjectReady`]. Replaces an injected frame still open.
    InjectBegin(InjectHeader),
    /// One segment of one row of the open injected frame; answered by
    /// [`ResponseBody::RowAck`], or by [`ResponseBody::Features`] for the frame's last
    /// segment.
    InjectRow(#[serde(borrow)] RowSegment<'a>),
    /// Discard the open injected frame; answered by [`ResponseBody::Ack`].
    InjectAbort,
    /// Answered by [`ResponseBody::Stats`].
    GetStats,
    /// Zero the statistics; answered by [`ResponseBody::Ack`].
    ResetStats,
    /// A page of the stripe points of frame `frame_id` (stripe mode) from point
    /// `first`; answered by [`ResponseBody::StripePoints`]. Only the last processed
    /// frame's points are kept: another frame is refused with
    /// [`DeviceError::NoStripePoints`].
    GetStripePoints {
        /// The frame (its `Features::frame_id`).
        frame_id: u32,
        /// Index of the first point wanted (past the end: an empty page).
        first: u16,
    },
    /// Like `Capture`, but the frame is processed with this configuration (validated
    /// whole, as `SetConfig` would) instead of the one in force, which stays as it
    /// is: a per-frame setting (stripe mode, an axis) leaves nothing to restore.
    /// Refused with [`DeviceError::InvalidConfig`].
    CaptureWith(Config),
    /// Like `InjectBegin`, but the frame is processed with this configuration
    /// (validated whole); the configuration in force is not changed.
    InjectBeginWith(InjectHeader, Config),
    /// The features of frame `frame_id` again, if it is the last frame processed;
    /// answered by [`ResponseBody::Features`], or refused with
    /// [`DeviceError::NoFeatures`]. A host whose answer to a frame's last `InjectRow`
    /// (or to `Capture`) was lost fetches them with this instead of failing.
    GetFeatures {
        /// The frame (the id `InjectReady` announced, or a `Features::frame_id`).
        frame_id: u32,
    },
    /// The features of the frame that request `request_id` of this session started
    /// (`Capture`, `CaptureWith`, `InjectBegin` or `InjectBeginWith`), if it is the
    /// last frame processed; answered by [`ResponseBody::Features`], or refused with
    /// [`DeviceError::NoFeaturesFor`] (that request started no frame, its frame is
    /// not the last one, or a `Hello` began another session since).
    ///
    /// A host whose every attempt at a `Capture` lost its answer has no frame id to
    /// ask `GetFeatures` for, but it chose the request's id itself: this fetches the
    /// frame by that id. Why the request id and not "the last frame": a trigger
    /// capture or another host's request may have ended a frame since, and nothing in
    /// a sensor frame's features tells a host whether it is the one it asked for; a
    /// request id names one request of one session. The request id is echoed by the
    /// device rather than a new tag added to `Capture`, so `Capture` keeps its
    /// encoding and a retry (the same id) stays what it was.
    GetFeaturesFor {
        /// The id of the request that started the frame.
        request_id: u32,
    },
}

impl RequestBody<'_> {
    /// Number of variants; a received tag at or above it is an unknown variant.
    pub const VARIANTS: u32 = 14;

    /// Short name for logs and error messages.
    pub const fn name(&self) -> &'static str {
        match self {
            RequestBody::Hello { .. } => "Hello",
            RequestBody::GetConfig => "GetConfig",
            RequestBody::SetConfig(_) => "SetConfig",
            RequestBody::Capture => "Capture",
            RequestBody::InjectBegin(_) => "InjectBegin",
            RequestBody::InjectRow(_) => "InjectRow",
            RequestBody::InjectAbort => "InjectAbort",
            RequestBody::GetStats => "GetStats",
            RequestBody::ResetStats => "ResetStats",
            RequestBody::GetStripePoints { .. } => "GetStripePoints",
            RequestBody::CaptureWith(_) => "CaptureWith",
            RequestBody::InjectBeginWith(..) => "InjectBeginWith",
            RequestBody::GetFeatures { .. } => "GetFeatures",
            RequestBody::GetFeaturesFor { .. } => "GetFeaturesFor",
        }
    }
}

/// Pixel layout of injected rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum PixelFormat {
    /// One byte per pixel, grey.
    Grey8,
    /// Three bytes per pixel, R, G, B; the device converts to grey by the integer
    /// weighted average `(77 R + 150 G + 29 B + 128) >> 8` (ITU-R BT.601 weights).
    Rgb8,
}

impl PixelFormat {
    /// Bytes per pixel.
    pub const fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Grey8 => 1,
            PixelFormat::Rgb8 => 3,
        }
    }
}

/// Declares an injected frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct InjectHeader {
    /// Width in pixels.
    pub width: u16,
    /// Height in pixels.
    pub height: u16,
    /// Layout of the row bytes.
    pub format: PixelFormat,
}

/// Raw pixel bytes of a row segment, borrowed from the receive buffer (zero copy).
/// At most [`MAX_ROW_SEGMENT_BYTES`]; the device rejects longer ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pixels<'a>(pub &'a [u8]);

impl Serialize for Pixels<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(self.0)
    }
}

impl<'de: 'a, 'a> Deserialize<'de> for Pixels<'a> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        <&'a [u8]>::deserialize(d).map(Pixels)
    }
}

impl MaxSize for Pixels<'_> {
    // A varint length prefix (at most 2 bytes for 4096) plus the bytes.
    const POSTCARD_MAX_SIZE: usize = <u16 as MaxSize>::POSTCARD_MAX_SIZE + MAX_ROW_SEGMENT_BYTES;
}

/// One segment of one row of an injected frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct RowSegment<'a> {
    /// Row index, 0 at the top.
    pub row: u16,
    /// Index of the first pixel of the segment within the row.
    pub offset: u16,
    /// The pixels, in the frame's [`PixelFormat`].
    #[serde(borrow)]
    pub pixels: Pixels<'a>,
}

/// A reply or event from the device.
///
/// `F` is how the features are held: by value ([`Features`], the default, what a
/// host decodes) or by reference (`&Features`: the device encodes its features from
/// where its pipeline wrote them, never copying 11 KB onto its stack). Both encode
/// to the same bytes. `P` likewise holds a stripe page ([`StripePage`], or the
/// device's borrowed [`StripePageRef`](crate::features::StripePageRef)).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Response<F = Features, P = StripePage> {
    /// The id of the request answered, or [`EVENT_ID`].
    pub id: u32,
    /// The answer.
    pub body: ResponseBody<F, P>,
}

/// What the device answers. Variants are only ever appended. `F`: see [`Response`].
///
/// With `F = Features` this is large (about 11 KB); a host boxes it where it keeps
/// many.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum ResponseBody<F = Features, P = StripePage> {
    /// Answer to `Hello`.
    Info(Info),
    /// The configuration in force (after `GetConfig` or a successful `SetConfig`).
    Config(Config),
    /// The features of a processed frame.
    Features(F),
    /// An injected frame is open; send its rows.
    InjectReady {
        /// Device frame counter value the frame will get.
        frame_id: u32,
    },
    /// A row segment was taken; the next one expected.
    RowAck {
        /// Next row expected.
        next_row: u16,
        /// Next pixel offset expected within that row.
        next_offset: u16,
    },
    /// Device statistics.
    Stats(Stats),
    /// Done, nothing to report.
    Ack,
    /// The request was refused; nothing changed.
    Error(DeviceError),
    /// A frame arrived that could not be decoded (sent under [`EVENT_ID`]).
    LinkError(FrameError),
    /// A page of stripe points (answer to `GetStripePoints`).
    StripePoints(P),
}

impl<F, P> ResponseBody<F, P> {
    /// Number of variants; a received tag at or above it is an unknown variant.
    pub const VARIANTS: u32 = 10;

    /// The same answer with the features and the stripe page held another way.
    pub fn map<G, Q>(self, f: impl FnOnce(F) -> G, p: impl FnOnce(P) -> Q) -> ResponseBody<G, Q> {
        match self {
            ResponseBody::StripePoints(x) => ResponseBody::StripePoints(p(x)),
            ResponseBody::Info(i) => ResponseBody::Info(i),
            ResponseBody::Config(c) => ResponseBody::Config(c),
            ResponseBody::Features(x) => ResponseBody::Features(f(x)),
            ResponseBody::InjectReady { frame_id } => ResponseBody::InjectReady { frame_id },
            ResponseBody::RowAck {
                next_row,
                next_offset,
            } => ResponseBody::RowAck {
                next_row,
                next_offset,
            },
            ResponseBody::Stats(s) => ResponseBody::Stats(s),
            ResponseBody::Ack => ResponseBody::Ack,
            ResponseBody::Error(e) => ResponseBody::Error(e),
            ResponseBody::LinkError(e) => ResponseBody::LinkError(e),
        }
    }
}

/// Firmware version, semantic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct FirmwareVersion {
    /// Major.
    pub major: u8,
    /// Minor.
    pub minor: u8,
    /// Patch.
    pub patch: u8,
}

impl fmt::Display for FirmwareVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}.{}", self.major, self.minor, self.patch)
    }
}

/// The device's fixed capacities, so a host can plan what it sends.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Capacities {
    /// Largest encoded frame the device receives, bytes ([`crate::MAX_ENCODED_FRAME_LEN`]).
    pub max_frame_len: u32,
    /// Largest row segment, bytes ([`MAX_ROW_SEGMENT_BYTES`]).
    pub max_row_segment: u16,
    /// Widest frame the device processes, pixels.
    pub max_width: u16,
    /// Tallest frame the device processes, pixels.
    pub max_height: u16,
}

/// Answer to `Hello`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Info {
    /// The device's [`crate::PROTOCOL_VERSION`].
    pub protocol_version: u16,
    /// Firmware version.
    pub firmware_version: FirmwareVersion,
    /// Board name, UTF-8, zero-padded to [`BOARD_NAME_LEN`] bytes.
    pub board: [u8; BOARD_NAME_LEN],
    /// Sensor width in pixels.
    pub sensor_width: u16,
    /// Sensor height in pixels.
    pub sensor_height: u16,
    /// Capacities.
    pub capacities: Capacities,
}

impl Info {
    /// The board name as text (up to the first zero; invalid UTF-8 gives `"?"`).
    pub fn board_name(&self) -> &str {
        let end = self
            .board
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(BOARD_NAME_LEN);
        self.board
            .get(..end)
            .and_then(|b| core::str::from_utf8(b).ok())
            .unwrap_or("?")
    }

    /// Packs `name` into the fixed board field, cutting it at [`BOARD_NAME_LEN`] bytes.
    pub fn pack_board_name(name: &str) -> [u8; BOARD_NAME_LEN] {
        let mut out = [0u8; BOARD_NAME_LEN];
        for (o, b) in out.iter_mut().zip(name.bytes()) {
            *o = b;
        }
        out
    }
}

/// Device statistics since power-up or the last `ResetStats`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Stats {
    /// Frames processed, all sources.
    pub frames_processed: u32,
    /// Frames captured from the sensor (request or trigger).
    pub frames_from_sensor: u32,
    /// Injected frames completed.
    pub frames_injected: u32,
    /// Injected frames abandoned (aborted, replaced by a new `InjectBegin`, ended by
    /// a `Hello` or by [`INJECT_IDLE_TIMEOUT_MS`] without a row).
    pub injections_abandoned: u32,
    /// Requests answered (not counting repeats answered from the stored reply).
    pub requests: u32,
    /// Repeated requests answered from the stored reply.
    pub repeats: u32,
    /// Requests answered with an error.
    pub errors: u32,
    /// Configurations rejected.
    pub configs_rejected: u32,
    /// Sensor failures.
    pub sensor_faults: u32,
    /// Frame-level link errors by kind.
    pub link: LinkCounters,
}
