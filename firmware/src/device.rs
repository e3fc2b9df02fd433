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
// Wire-facing: overflow-checked arithmetic only (see the crate docs).
#![cfg_attr(not(test), deny(clippy::arithmetic_side_effects))]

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

/// Largest encoded `LinkError` response: id, tag and error (postcard `MaxSize`), CRC,
/// COBS overhead and both delimiters.
const LINK_ERROR_FRAME_LEN: usize = cobs_len(
    <u32 as MaxSize>::POSTCARD_MAX_SIZE + 1 + <FrameError as MaxSize>::POSTCARD_MAX_SIZE + CRC_LEN,
);

// Compile-time only: constant operands, overflow would fail the build.
#[allow(clippy::arithmetic_side_effects)]
const fn cobs_len(n: usize) -> usize {
    // One overhead byte per 254 bytes started, plus the two delimiters.
    n + n / 254 + 1 + 2
}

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

/// An injected frame being received.
#[derive(Clone, Copy, Debug)]
struct Injection {
    header: InjectHeader,
    frame_id: u32,
    /// The id of the `InjectBegin` / `InjectBeginWith` that opened the frame.
    request_id: u32,
    next_row: u16,
    next_offset: u16,
    /// [`Clock::now_ms`] when the host last sent a request for this frame.
    touched_ms: u32,
}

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
    /// Abandons the open injected frame if the host has been silent about it for
    /// [`INJECT_IDLE_TIMEOUT_MS`].
    fn expire_injection(&mut self) {
        if let Some(inj) = self.injection
            && self.now_ms.wrapping_sub(inj.touched_ms) > INJECT_IDLE_TIMEOUT_MS
        {
            self.abandon_injection();
        }
    }

    /// Drops the open injected frame, if any, and counts it.
    fn abandon_injection(&mut self) {
        if self.injection.take().is_some() {
            self.count_abandoned();
        }
    }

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

    /// A sensor capture asked for by the host, with `config`: refused while an
    /// injected frame is open.
    fn capture_request<L, F, S, T, D, C>(
        &mut self,
        id: u32,
        config: Config,
        board: &mut Board<L, F, S, T, D, C>,
    ) -> Answer
    where
        F: FrameSource,
        S: OutputPin,
        D: DelayNs,
    {
        if self.injection.is_some() {
            ResponseBody::Error(DeviceError::Busy)
        } else {
            self.capture(board, Source::Sensor, config, Some(id))
        }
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

    /// The ROI of `config` for a `width` x `height` frame, if it fits.
    fn roi_for(config: &Config, width: u16, height: u16) -> Option<Roi> {
        match config.roi {
            None => Some(full_roi((width, height))),
            Some(roi) => roi.fits(width, height).then_some(roi),
        }
    }

    fn next_frame_id(&self) -> u32 {
        self.frame_counter.wrapping_add(1).max(1)
    }

    fn capture<L, F, S, T, D, C>(
        &mut self,
        board: &mut Board<L, F, S, T, D, C>,
        source: Source,
        config: Config,
        request_id: Option<u32>,
    ) -> Answer
    where
        F: FrameSource,
        S: OutputPin,
        D: DelayNs,
    {
        let (width, height) = board.frames.size();
        let roi = match Self::roi_for(&config, width, height) {
            Some(roi) if usize::from(width) <= MAX_FRAME_WIDTH => roi,
            _ => return self.sensor_fault(),
        };
        self.start_frame(roi, config);
        let Some(row) = self.row.get_mut(..usize::from(width)) else {
            return self.sensor_fault();
        };
        // Light on for the exposure; off again even if the sensor fails.
        let exposed = board.strobe.set_high().is_ok() && board.frames.begin_frame().is_ok();
        board.delay.delay_us(self.frame_config.strobe_us);
        let off = board.strobe.set_low().is_ok();
        if !exposed || !off {
            return self.sensor_fault();
        }
        for y in 0..height {
            if board.frames.read_row(row).is_err() {
                return self.sensor_fault();
            }
            self.accumulator.push_row(y, row);
            self.pipeline.borrow_mut().push_row(y, row);
        }
        self.stats.frames_from_sensor = self.stats.frames_from_sensor.saturating_add(1);
        self.finish_frame(source, width, height, request_id)
    }

    /// Resets the statistics and the vision pipeline for a frame of `roi` processed
    /// with `config`. A ROI the pipeline cannot take (narrower than its kernels)
    /// gives statistics only.
    fn start_frame(&mut self, roi: Roi, config: Config) {
        self.stripe_frame = None;
        self.accumulator = FrameStatsAccumulator::new(roi);
        self.frame_config = config;
        let _ = self.pipeline.borrow_mut().begin(&config, roi);
    }

    fn sensor_fault(&mut self) -> Answer {
        self.stats.sensor_faults = self.stats.sensor_faults.saturating_add(1);
        ResponseBody::Error(DeviceError::SensorFault)
    }

    /// Ends the frame in progress: its features into `self.features`, started by
    /// request `request_id` (`None`: by the trigger).
    fn finish_frame(
        &mut self,
        source: Source,
        width: u16,
        height: u16,
        request_id: Option<u32>,
    ) -> Answer {
        self.frame_counter = self.next_frame_id();
        self.features_request = request_id;
        self.stats.frames_processed = self.stats.frames_processed.saturating_add(1);
        let stats = self.accumulator.finish();
        let threshold = match self.frame_config.threshold {
            ThresholdMode::Otsu => stats.otsu_threshold,
            ThresholdMode::Fixed { level } => level,
            // Until the vision core provides local levels: the midpoint of the
            // frame's darkest and brightest level.
            ThresholdMode::LocalMidpoint => {
                let mid = u16::from(stats.min)
                    .saturating_add(u16::from(stats.max))
                    .div_ceil(2);
                u8::try_from(mid).unwrap_or(u8::MAX)
            }
        };
        // Written in place: the features (about 11 KB) never travel the stack.
        let f = &mut self.features;
        f.frame_id = self.frame_counter;
        f.source = source;
        f.width = width;
        f.height = height;
        f.roi = self.accumulator.roi();
        f.stats = stats;
        f.threshold = threshold;
        let engine = self.pipeline.borrow_mut();
        engine.finish(&mut f.vision, &mut f.stripe);
        // The engine's mode, set when the frame began: a `SetConfig` during an
        // injection changes the next frame, not this one.
        f.mode = engine.mode();
        if f.mode == threadcam_protocol::Mode::Stripe {
            self.stripe_frame = Some(self.frame_counter);
        }
        ResponseBody::Features(FeaturesReady)
    }

    fn count_abandoned(&mut self) {
        self.stats.injections_abandoned = self.stats.injections_abandoned.saturating_add(1);
    }

    fn inject_begin(&mut self, request_id: u32, header: InjectHeader, config: Config) -> Answer {
        let InjectHeader { width, height, .. } = header;
        let refuse = |problem| {
            ResponseBody::Error(DeviceError::FrameSizeInvalid {
                width,
                height,
                problem,
            })
        };
        if width == 0 || height == 0 {
            return refuse(FrameSizeProblem::Empty);
        }
        if usize::from(width) > MAX_FRAME_WIDTH || usize::from(height) > MAX_FRAME_HEIGHT {
            return refuse(FrameSizeProblem::TooLarge {
                max_width: u16::try_from(MAX_FRAME_WIDTH).unwrap_or(u16::MAX),
                max_height: u16::try_from(MAX_FRAME_HEIGHT).unwrap_or(u16::MAX),
            });
        }
        let roi = match (Self::roi_for(&config, width, height), config.roi) {
            (Some(roi), _) => roi,
            (None, Some(wanted)) => return refuse(FrameSizeProblem::RoiOutside(wanted)),
            // `roi_for` gives the whole frame when no ROI is set.
            (None, None) => return refuse(FrameSizeProblem::Empty),
        };
        self.abandon_injection();
        let frame_id = self.next_frame_id();
        // The id is taken now: abandoned, it is not given to another frame.
        self.frame_counter = frame_id;
        self.start_frame(roi, config);
        self.injection = Some(Injection {
            header,
            frame_id,
            request_id,
            next_row: 0,
            next_offset: 0,
            touched_ms: self.now_ms,
        });
        ResponseBody::InjectReady { frame_id }
    }

    fn inject_row(&mut self, segment: RowSegment<'_>) -> Answer {
        let Some(mut inj) = self.injection else {
            return ResponseBody::Error(DeviceError::NotInjecting);
        };
        let RowSegment {
            row,
            offset,
            pixels,
        } = segment;
        if row != inj.next_row || offset != inj.next_offset {
            return ResponseBody::Error(DeviceError::RowOutOfOrder {
                expected_row: inj.next_row,
                expected_offset: inj.next_offset,
                row,
                offset,
            });
        }
        let bpp = inj.header.format.bytes_per_pixel();
        let bytes = pixels.0;
        let npx = bytes.len().checked_div(bpp).unwrap_or(0);
        let start = usize::from(offset);
        let end = start.saturating_add(npx);
        let valid = !bytes.is_empty()
            && bytes.len() <= MAX_ROW_SEGMENT_BYTES
            && bytes.len().checked_rem(bpp) == Some(0)
            && end <= usize::from(inj.header.width);
        let dst = match self.row.get_mut(start..end) {
            Some(dst) if valid => dst,
            _ => return ResponseBody::Error(DeviceError::RowSegmentInvalid { row }),
        };
        match inj.header.format {
            PixelFormat::Grey8 => dst.copy_from_slice(bytes),
            PixelFormat::Rgb8 => {
                for (g, rgb) in dst.iter_mut().zip(bytes.chunks_exact(3)) {
                    *g = crate::vision::grey::rgb_to_grey(rgb);
                }
            }
        }
        if end < usize::from(inj.header.width) {
            // `end < width <= u16::MAX`.
            inj.next_offset = u16::try_from(end).unwrap_or(u16::MAX);
            self.injection = Some(inj);
            return ResponseBody::RowAck {
                next_row: inj.next_row,
                next_offset: inj.next_offset,
            };
        }
        let full_row = self.row.get(..usize::from(inj.header.width)).unwrap_or(&[]);
        self.accumulator.push_row(row, full_row);
        self.pipeline.borrow_mut().push_row(row, full_row);
        inj.next_row = row.saturating_add(1);
        inj.next_offset = 0;
        if inj.next_row < inj.header.height {
            self.injection = Some(inj);
            return ResponseBody::RowAck {
                next_row: inj.next_row,
                next_offset: 0,
            };
        }
        self.injection = None;
        self.stats.frames_injected = self.stats.frames_injected.saturating_add(1);
        // The id announced in InjectReady; a sensor capture cannot intervene.
        self.frame_counter = inj.frame_id.wrapping_sub(1);
        self.finish_frame(
            Source::Injected,
            inj.header.width,
            inj.header.height,
            Some(inj.request_id),
        )
    }

    /// Encodes `body` under `id` into the reply buffer and sends it; features are
    /// encoded straight from `self.features`.
    fn send<L: Write>(
        &mut self,
        id: u32,
        body: Answer,
        link: &mut L,
    ) -> Result<(), LinkFault<L::Error>> {
        let Core {
            features,
            tx,
            tx_len,
            pipeline,
            ..
        } = self;
        let frame_id = features.frame_id;
        let points = (*pipeline).borrow().stripe_points();
        let body = body.map(
            |FeaturesReady| &*features,
            |PageReady { first }| {
                let start = usize::from(first).min(points.len());
                let end = start.saturating_add(STRIPE_PAGE_LEN).min(points.len());
                StripePageRef {
                    frame_id,
                    first: u16::try_from(start).unwrap_or(u16::MAX),
                    total: u16::try_from(points.len()).unwrap_or(u16::MAX),
                    points: points.get(start..end).unwrap_or(&[]),
                }
            },
        );
        // Cannot fail: the buffer holds the largest response (MaxSize).
        *tx_len = encode_response(&Response { id, body }, tx).unwrap_or(0);
        self.flush(link)
    }

    fn flush<L: Write>(&mut self, link: &mut L) -> Result<(), LinkFault<L::Error>> {
        let frame = self.tx.get(..self.tx_len).unwrap_or(&[]);
        link.write_all(frame).map_err(LinkFault)?;
        link.flush().map_err(LinkFault)
    }

    /// Sends a link error from its own small buffer, so that the stored reply survives
    /// and a retry of the last request still gets it instead of executing twice.
    fn send_link_error<L: Write>(
        &mut self,
        id: u32,
        e: FrameError,
        link: &mut L,
    ) -> Result<(), LinkFault<L::Error>> {
        let mut buf = [0u8; LINK_ERROR_FRAME_LEN];
        let resp = Response {
            id,
            // `P` borrowed: the default `StripePage` would put an 8 KiB enum on the stack.
            body: ResponseBody::<&Features, StripePageRef<'_>>::LinkError(e),
        };
        let n = encode_response(&resp, &mut buf).unwrap_or(0);
        link.write_all(buf.get(..n).unwrap_or(&[]))
            .map_err(LinkFault)?;
        link.flush().map_err(LinkFault)
    }
}

/// The firmware version compiled in.
pub const fn firmware_version() -> FirmwareVersion {
    FIRMWARE_VERSION
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_error_buffer_holds_the_largest_link_error() {
        let worst = Response {
            id: u32::MAX,
            body: ResponseBody::<Features>::LinkError(FrameError::Crc {
                received: u32::MAX,
                computed: u32::MAX,
            }),
        };
        let mut buf = [0u8; LINK_ERROR_FRAME_LEN];
        assert!(encode_response(&worst, &mut buf).is_ok());
    }
}
