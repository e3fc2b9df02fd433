//! The device state machine: reads requests from the link, answers each, captures or
//! accepts injected frames and processes them row by row.
//!
//! ```text
//!  link bytes ─► FrameDecoder ─► Request ─► dispatch ──► Response ─► encode ─► link
//!                  │ (errors counted,          │ Capture: strobe, FrameSource rows ─┐
//!                  │  answered as LinkError)   │ InjectRow: segment ─► grey row ────┤
//!                  ▼                           │                                    ▼
//!              LinkCounters                    └─ SetConfig: validate whole,  row processing
//!                                                 then swap                (frame statistics)
//! ```
//!
//! Invariants:
//! - Every request is answered by exactly one response with its id. A request whose id
//!   equals the last one answered is a retry: the stored reply is sent again and the
//!   request is not executed twice (so every request is safe to retry). `Hello`
//!   always executes and clears the stored reply (a new host session); it also
//!   abandons an injected frame left open by the previous session.
//! - An open injected frame that gets no `InjectBegin` / `InjectRow` for
//!   [`INJECT_IDLE_TIMEOUT_MS`] of the board's [`Clock`] is abandoned, so a host that
//!   died or stalled mid-frame never leaves the device refusing captures (`Busy`).
//! - A frame is processed with the configuration it began with: the one in force,
//!   or the one a `CaptureWith` / `InjectBeginWith` carried (which leaves the one in
//!   force untouched). A `SetConfig` during an injection changes the next frame.
//! - The last processed frame's features stay in the reply buffer's source until the
//!   next frame ends: `GetFeatures` sends them again. Frame ids are never reused
//!   within a power cycle (an abandoned injection consumes its id), so a frame id
//!   names one frame. The device also keeps the id of the request that started that
//!   frame (`Capture`, `CaptureWith`, `InjectBegin`, `InjectBeginWith`; none for a
//!   trigger capture, forgotten at a `Hello`): `GetFeaturesFor` by that id sends the
//!   features to a host that lost every answer to its `Capture` and so never learnt
//!   the frame id.
//! - A rejected request changes nothing: configuration and row segments are checked
//!   whole before anything is written.
//! - Nothing that arrives from the link or the sensor can make it panic: all indexing
//!   is checked and all arithmetic saturating or proven in range.
//!
//! This file holds the device, its request loop and dispatch; beside it `frames`
//! (captures, frame start and end), `injection` (injected frames) and `tx` (the
//! reply buffer and the link's writes).
// Wire-facing: overflow-checked arithmetic only (see the crate docs).
#![cfg_attr(not(test), deny(clippy::arithmetic_side_effects))]

mod frames;
mod injection;
mod tx;

use injection::Injection;

use crate::board::{Clock, FrameSource};
use crate::engine::Engine;
use crate::vision::frame_stats::FrameStatsAccumulator;
use crate::{FIRMWARE_VERSION, MAX_FRAME_HEIGHT, MAX_FRAME_WIDTH, RX_CHUNK_LEN};
use core::borrow::BorrowMut;
use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{InputPin, OutputPin};
use embedded_io::{Read, ReadReady, Write};
use threadcam_protocol::features::STRIPE_PAGE_LEN;
use threadcam_protocol::frame::{CRC_LEN, FeedResult, LinkCounters, peek_id};
use threadcam_protocol::message::{
    Capacities, FirmwareVersion, INJECT_IDLE_TIMEOUT_MS, Info, InjectHeader, MAX_ROW_SEGMENT_BYTES,
    PixelFormat, Request, RequestBody, Response, ResponseBody, RowSegment, Stats,
};
use threadcam_protocol::postcard_max_size::MaxSize;
use threadcam_protocol::{
    Config, DeviceError, EVENT_ID, Features, FrameDecoder, FrameError, FrameSizeProblem,
    FrameSource as Source, MAX_ENCODED_FRAME_LEN, PROTOCOL_VERSION, Roi, StripePageRef,
    StripeSummary, ThresholdMode, Vision, decode_request, encode_response,
};

/// What a board hands the device.
pub struct Board<L, F, S, T, D, C> {
    /// The serial link to the host.
    pub link: L,
    /// The sensor.
    pub frames: F,
    /// Backlight / strobe output, high while the light is on.
    pub strobe: S,
    /// Trigger input: a rising edge starts a capture whose features are sent as an
    /// event.
    pub trigger: T,
    /// Delays (strobe timing).
    pub delay: D,
    /// Milliseconds (the injection inactivity timeout).
    pub clock: C,
    /// Board name reported in `Info`.
    pub name: &'static str,
}

/// A link failure (the only error [`Device::poll`] returns; the device state is intact
/// and polling may go on).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkFault<E>(pub E);

/// Static RAM the device's own state may take on any target, bytes: the 192 KiB of
/// an STM32F4-class MCU less [`STACK_RESERVE`]. Checked at compile time.
pub const STATIC_RAM_BUDGET: usize = 192 * 1024 - STACK_RESERVE;

/// Stack the device needs besides its static state, bytes. Features are written in
/// place and encoded by reference; this covers the request path and the encoder.
pub const STACK_RESERVE: usize = 24 * 1024;

const _: () = assert!(
    core::mem::size_of::<Core<&'static mut DevicePipeline>>()
        + core::mem::size_of::<DevicePipeline>()
        + core::mem::size_of::<FrameDecoder<MAX_ENCODED_FRAME_LEN>>()
        + RX_CHUNK_LEN
        <= STATIC_RAM_BUDGET
);

/// Marks an answer whose features are in the device's features buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct FeaturesReady;

/// Marks an answer that is a page of the engine's stripe points, from `first`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PageReady {
    first: u16,
}

/// An answer of the device before encoding.
type Answer = ResponseBody<FeaturesReady, PageReady>;

const EMPTY_FEATURES: Features = Features {
    frame_id: 0,
    source: Source::Sensor,
    width: 0,
    height: 0,
    roi: Roi {
        x: 0,
        y: 0,
        width: 0,
        height: 0,
    },
    stats: threadcam_protocol::FrameStats {
        pixels: 0,
        min: 0,
        max: 0,
        mean_q8: 0,
        otsu_threshold: 0,
        histogram: [0; threadcam_protocol::features::HISTOGRAM_BINS],
    },
    threshold: 0,
    mode: threadcam_protocol::Mode::Silhouette,
    vision: Vision::EMPTY,
    stripe: StripeSummary::ZERO,
};

/// The frame engine a device runs (silhouette pipeline or stripe extractor, by the
/// configured mode), sized for the widest frame.
pub type DevicePipeline = Engine<MAX_FRAME_WIDTH>;

/// The device. `P` owns or borrows the vision pipeline (most of the device's RAM):
/// `&'static mut DevicePipeline` on an MCU, where it lives in a zero-initialised
/// static (`.bss`, no flash image, never on the stack), or `Box<DevicePipeline>` on
/// a desktop.
pub struct Device<L, F, S, T, D, C, P = &'static mut DevicePipeline> {
    board: Board<L, F, S, T, D, C>,
    decoder: FrameDecoder<MAX_ENCODED_FRAME_LEN>,
    rx_chunk: [u8; RX_CHUNK_LEN],
    core: Core<P>,
}

/// Everything but the link and decoder, so that a decoded request (borrowing the
/// decoder's buffer) can be handled while the rest is mutated.
struct Core<P> {
    config: Config,
    /// The configuration of the frame in progress (or the last one): the one in
    /// force when it began, or the one its request carried.
    frame_config: Config,
    /// [`Clock::now_ms`] at the start of this poll.
    now_ms: u32,
    stats: Stats,
    frame_counter: u32,
    injection: Option<Injection>,
    accumulator: FrameStatsAccumulator,
    /// The streaming vision core.
    pipeline: P,
    /// The last frame's features, filled in place by the pipeline and encoded from
    /// here (static, not on the stack).
    features: Features,
    /// One grey row being assembled (injection) or read (sensor).
    row: [u8; MAX_FRAME_WIDTH],
    tx: [u8; MAX_ENCODED_FRAME_LEN],
    tx_len: usize,
    /// Id of the request whose reply is in `tx`, if any.
    answered: Option<u32>,
    trigger_was_high: bool,
    /// The decoder's counters at the last `ResetStats`.
    link_baseline: LinkCounters,
    /// The frame whose stripe points the engine holds (stripe mode), if any.
    stripe_frame: Option<u32>,
    /// The id of the request that started the frame in `features`, if a request of
    /// this session did (`GetFeaturesFor`).
    features_request: Option<u32>,
}

impl<L, F, S, T, D, C, P> Device<L, F, S, T, D, C, P>
where
    L: Read + ReadReady + Write,
    F: FrameSource,
    S: OutputPin,
    T: InputPin,
    D: DelayNs,
    C: Clock,
    P: BorrowMut<DevicePipeline>,
{
    /// A device with the default configuration, running `pipeline` (in any state:
    /// every frame starts it afresh).
    pub fn new(mut board: Board<L, F, S, T, D, C>, pipeline: P) -> Self {
        let full = full_roi(board.frames.size());
        let now_ms = board.clock.now_ms();
        Device {
            board,
            decoder: FrameDecoder::new(),
            rx_chunk: [0; RX_CHUNK_LEN],
            core: Core {
                config: Config::default(),
                frame_config: Config::default(),
                now_ms,
                stats: Stats::default(),
                frame_counter: 0,
                injection: None,
                accumulator: FrameStatsAccumulator::new(full),
                pipeline,
                features: EMPTY_FEATURES,
                row: [0; MAX_FRAME_WIDTH],
                tx: [0; MAX_ENCODED_FRAME_LEN],
                tx_len: 0,
                answered: None,
                trigger_was_high: false,
                link_baseline: LinkCounters::default(),
                stripe_frame: None,
                features_request: None,
            },
        }
    }

    /// The configuration in force.
    pub fn config(&self) -> &Config {
        &self.core.config
    }

    /// Whether an injected frame is open (sensor captures are refused with `Busy`).
    pub fn injecting(&self) -> bool {
        self.core.injection.is_some()
    }

    /// The board (e.g. to inspect pins in tests).
    pub fn board(&self) -> &Board<L, F, S, T, D, C> {
        &self.board
    }

    /// The board, mutable.
    pub fn board_mut(&mut self) -> &mut Board<L, F, S, T, D, C> {
        &mut self.board
    }

    /// Does one round of work: a trigger edge, and whatever bytes the link has ready.
    /// Returns `Ok(true)` if anything was done. Call it in the main loop.
    pub fn poll(&mut self) -> Result<bool, LinkFault<L::Error>> {
        self.core.now_ms = self.board.clock.now_ms();
        self.core.expire_injection();
        let mut busy = self.poll_trigger()?;
        if self.board.link.read_ready().map_err(LinkFault)? {
            let n = self
                .board
                .link
                .read(&mut self.rx_chunk)
                .map_err(LinkFault)?;
            self.receive(n)?;
            busy = true;
        }
        Ok(busy)
    }

    /// Feeds the first `n` bytes of `rx_chunk` to the decoder and answers every frame.
    fn receive(&mut self, n: usize) -> Result<(), LinkFault<L::Error>> {
        let mut input = self.rx_chunk.get(..n).unwrap_or(&[]);
        while !input.is_empty() {
            let (rest, failed) = match self.decoder.feed(input) {
                FeedResult::Consumed => break,
                FeedResult::Frame { rest } => {
                    let payload = self.decoder.payload();
                    let failed = match decode_request(payload) {
                        Ok(req) => {
                            let link = self.decoder.counters();
                            self.core.answer(req, link, &mut self.board)?;
                            None
                        }
                        Err(e) => {
                            // The id of a CRC-valid frame is trustworthy: echo it.
                            let id = peek_id(payload).unwrap_or(EVENT_ID);
                            self.core.send_link_error(id, e, &mut self.board.link)?;
                            Some(e)
                        }
                    };
                    (rest, failed)
                }
                FeedResult::Error { error, rest } => {
                    self.core
                        .send_link_error(EVENT_ID, error, &mut self.board.link)?;
                    (rest, None)
                }
            };
            if let Some(e) = failed {
                self.decoder.record(&e);
            }
            input = rest;
        }
        Ok(())
    }

    fn poll_trigger(&mut self) -> Result<bool, LinkFault<L::Error>> {
        // A pin that cannot be read is treated as low: no spurious captures.
        let high = self.board.trigger.is_high().unwrap_or(false);
        let rising = high && !self.core.trigger_was_high;
        self.core.trigger_was_high = high;
        if !rising || self.core.injection.is_some() {
            return Ok(false);
        }
        let config = self.core.config;
        let body = self
            .core
            .capture(&mut self.board, Source::Trigger, config, None);
        self.core.answered = None;
        self.core.send(EVENT_ID, body, &mut self.board.link)?;
        Ok(true)
    }
}

/// Link counters counted since `base`.
fn since(now: &LinkCounters, base: &LinkCounters) -> LinkCounters {
    LinkCounters {
        frames_ok: now.frames_ok.saturating_sub(base.frames_ok),
        crc: now.crc.saturating_sub(base.crc),
        too_long: now.too_long.saturating_sub(base.too_long),
        cobs: now.cobs.saturating_sub(base.cobs),
        too_short: now.too_short.saturating_sub(base.too_short),
        malformed: now.malformed.saturating_sub(base.malformed),
        unknown_variant: now.unknown_variant.saturating_sub(base.unknown_variant),
    }
}

fn full_roi((width, height): (u16, u16)) -> Roi {
    Roi {
        x: 0,
        y: 0,
        width,
        height,
    }
}

impl<P: BorrowMut<DevicePipeline>> Core<P> {
    fn answer<L, F, S, T, D, C>(
        &mut self,
        req: Request<'_>,
        link: &LinkCounters,
        board: &mut Board<L, F, S, T, D, C>,
    ) -> Result<(), LinkFault<L::Error>>
    where
        L: Write,
        F: FrameSource,
        S: OutputPin,
        D: DelayNs,
    {
        let is_hello = matches!(req.body, RequestBody::Hello { .. });
        if matches!(
            req.body,
            RequestBody::InjectRow(_)
                | RequestBody::InjectBegin(_)
                | RequestBody::InjectBeginWith(..)
        ) && let Some(inj) = &mut self.injection
        {
            // The host is still at it (a repeat counts too: its answer was lost).
            inj.touched_ms = self.now_ms;
        }
        if !is_hello && req.id != EVENT_ID && self.answered == Some(req.id) {
            self.stats.repeats = self.stats.repeats.saturating_add(1);
            return self.flush(&mut board.link);
        }
        self.stats.requests = self.stats.requests.saturating_add(1);
        let body = self.execute(req.id, req.body, link, board);
        if matches!(body, ResponseBody::Error(_)) {
            self.stats.errors = self.stats.errors.saturating_add(1);
        }
        self.send(req.id, body, &mut board.link)?;
        self.answered = Some(req.id);
        Ok(())
    }

    fn execute<L, F, S, T, D, C>(
        &mut self,
        id: u32,
        body: RequestBody<'_>,
        link: &LinkCounters,
        board: &mut Board<L, F, S, T, D, C>,
    ) -> Answer
    where
        F: FrameSource,
        S: OutputPin,
        D: DelayNs,
    {
        match body {
            RequestBody::Hello { protocol_version } => {
                if protocol_version == PROTOCOL_VERSION {
                    // A new session: whatever the last one left open is abandoned,
                    // and its request ids name nothing any more.
                    self.abandon_injection();
                    self.features_request = None;
                    ResponseBody::Info(self.info(board))
                } else {
                    ResponseBody::Error(DeviceError::UnsupportedVersion {
                        device: PROTOCOL_VERSION,
                        requested: protocol_version,
                    })
                }
            }
            RequestBody::GetConfig => ResponseBody::Config(self.config),
            RequestBody::SetConfig(config) => match self.check_config(&config, board) {
                Ok(()) => {
                    self.config = config;
                    ResponseBody::Config(config)
                }
                Err(e) => e,
            },
            RequestBody::Capture => self.capture_request(id, self.config, board),
            RequestBody::CaptureWith(config) => match self.check_config(&config, board) {
                Ok(()) => self.capture_request(id, config, board),
                Err(e) => e,
            },
            RequestBody::InjectBegin(header) => self.inject_begin(id, header, self.config),
            RequestBody::InjectBeginWith(header, config) => {
                match self.check_config(&config, board) {
                    Ok(()) => self.inject_begin(id, header, config),
                    Err(e) => e,
                }
            }
            RequestBody::GetFeaturesFor { request_id } => {
                if request_id != EVENT_ID && self.features_request == Some(request_id) {
                    ResponseBody::Features(FeaturesReady)
                } else {
                    ResponseBody::Error(DeviceError::NoFeaturesFor {
                        request_id,
                        last: self.features.frame_id,
                    })
                }
            }
            RequestBody::GetFeatures { frame_id } => {
                let last = self.features.frame_id;
                if frame_id != 0 && frame_id == last {
                    ResponseBody::Features(FeaturesReady)
                } else {
                    ResponseBody::Error(DeviceError::NoFeatures { frame_id, last })
                }
            }
            RequestBody::InjectRow(segment) => self.inject_row(segment),
            RequestBody::InjectAbort => {
                self.abandon_injection();
                ResponseBody::Ack
            }
            RequestBody::GetStats => ResponseBody::Stats(Stats {
                link: since(link, &self.link_baseline),
                ..self.stats
            }),
            RequestBody::ResetStats => {
                self.stats = Stats::default();
                self.link_baseline = *link;
                ResponseBody::Ack
            }
            RequestBody::GetStripePoints { frame_id, first } => {
                if self.stripe_frame == Some(frame_id) {
                    ResponseBody::StripePoints(PageReady { first })
                } else {
                    ResponseBody::Error(DeviceError::NoStripePoints {
                        frame_id,
                        last: self.stripe_frame.unwrap_or(self.features.frame_id),
                    })
                }
            }
        }
    }

    /// Validates `config` against the sensor as `SetConfig` does; a rejection is
    /// counted and returned as the answer.
    fn check_config<L, F: FrameSource, S, T, D, C>(
        &mut self,
        config: &Config,
        board: &Board<L, F, S, T, D, C>,
    ) -> Result<(), Answer> {
        let (w, h) = board.frames.size();
        config.validate(w, h).map_err(|e| {
            self.stats.configs_rejected = self.stats.configs_rejected.saturating_add(1);
            ResponseBody::Error(DeviceError::InvalidConfig(e))
        })
    }

    fn info<L, F: FrameSource, S, T, D, C>(&self, board: &Board<L, F, S, T, D, C>) -> Info {
        let (sensor_width, sensor_height) = board.frames.size();
        Info {
            protocol_version: PROTOCOL_VERSION,
            firmware_version: FIRMWARE_VERSION,
            board: Info::pack_board_name(board.name),
            sensor_width,
            sensor_height,
            capacities: Capacities {
                max_frame_len: u32::try_from(MAX_ENCODED_FRAME_LEN).unwrap_or(u32::MAX),
                max_row_segment: u16::try_from(MAX_ROW_SEGMENT_BYTES).unwrap_or(u16::MAX),
                max_width: u16::try_from(MAX_FRAME_WIDTH).unwrap_or(u16::MAX),
                max_height: u16::try_from(MAX_FRAME_HEIGHT).unwrap_or(u16::MAX),
            },
        }
    }
}

/// The firmware version compiled in.
pub const fn firmware_version() -> FirmwareVersion {
    FIRMWARE_VERSION
}
