//! The serial client: framing, request ids, timeouts, retries and the handshake.
//!
//! Retries: a request is resent, with the same id, when no valid answer arrives within
//! the timeout or the device reports it could not decode the frame. The device answers
//! a repeated id from its stored reply without executing the request again
//! (`threadcam_protocol::message`), so every request is idempotent on the wire and
//! safe to retry. Ids start at a value derived from the clock and process id, so two
//! sessions one after the other do not reuse each other's ids; the `Hello` that opens
//! a session clears the device's stored reply in any case.
//!
//! Lost answers never turn work the device did into a failure: the features of an
//! injected frame whose last answer was lost are fetched again (`GetFeatures`), those
//! of a sensor capture whose every answer was lost by the id of the `Capture` request
//! (`GetFeaturesFor`: the host never learnt that frame's id), and
//! a `SetConfig` that failed is followed by a read-back of what the device holds
//! ([`Client::set_config_verified`]). An injection interrupted by SIGINT / SIGTERM
//! (see [`crate::interrupt`]) or by any error is aborted on the device (`InjectAbort`).

use crate::error::HostError;
use serialport::SerialPort;
use std::io::{ErrorKind, Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use threadcam_protocol::frame::{FeedResult, FrameDecoder};
use threadcam_protocol::message::{
    Info, InjectHeader, PixelFormat, Pixels, Request, RequestBody, Response, ResponseBody,
    RowSegment, Stats,
};
use threadcam_protocol::{
    Config, DeviceError, EVENT_ID, Features, LinkCounters, MAX_ENCODED_FRAME_LEN, PROTOCOL_VERSION,
    decode_response, encode_request,
};

/// Client settings.
#[derive(Clone, Copy, Debug)]
pub struct ClientOptions {
    /// Baud rate (ignored by pseudo-terminals and USB CDC links).
    pub baud: u32,
    /// How long to wait for each answer.
    pub timeout: Duration,
    /// How long to wait for the answer to a sensor capture (exposure, readout and
    /// processing of a full frame).
    pub capture_timeout: Duration,
    /// Resends after the first attempt (at most [`MAX_RETRIES`]; more are not made).
    pub retries: u32,
}

/// Most resends of one request the client makes, whatever [`ClientOptions::retries`]
/// says (the CLI's `--retries` is bounded to this range).
pub const MAX_RETRIES: u32 = 100;

impl Default for ClientOptions {
    fn default() -> Self {
        ClientOptions {
            baud: 921_600,
            timeout: Duration::from_millis(1000),
            capture_timeout: Duration::from_secs(20),
            retries: 4,
        }
    }
}

/// A connected device.
pub struct Client {
    port: Box<dyn SerialPort>,
    decoder: Box<FrameDecoder<MAX_ENCODED_FRAME_LEN>>,
    next_id: u32,
    options: ClientOptions,
    info: Info,
    /// Link errors seen on the host side (answers that did not decode).
    host_link: LinkCounters,
    /// Events (trigger captures) received while waiting for answers.
    events: Vec<Features>,
    retries_used: u32,
    segment_halvings: u32,
    /// Whether a pending signal ends the current request (an injection is open).
    interruptible: bool,
    /// Features fetched again with `GetFeatures` after a lost answer.
    refetches: u32,
}

/// Opens `path` as a serial port with the client's settings.
fn open_port(path: &Path, options: &ClientOptions) -> Result<Box<dyn SerialPort>, HostError> {
    if !path.exists() {
        return Err(HostError::PortMissing {
            path: path.to_path_buf(),
        });
    }
    let name = path.to_string_lossy();
    let port = serialport::new(name, options.baud)
        .timeout(options.timeout.min(Duration::from_millis(50)))
        .open()
        .map_err(|source| {
            // The path exists (checked above), so serialport's `NoDevice` means the
            // port is locked (flock) or in exclusive use (TIOCEXCL, EBUSY).
            if matches!(source.kind(), serialport::ErrorKind::NoDevice) {
                HostError::PortBusy {
                    path: path.to_path_buf(),
                }
            } else {
                HostError::PortOpen {
                    path: path.to_path_buf(),
                    source,
                }
            }
        })?;
    // Whatever the device said before we came is not for us.
    let _ = port.clear(serialport::ClearBuffer::All);
    Ok(port)
}

fn first_id() -> u32 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos() ^ (d.as_secs() as u32).rotate_left(16))
        .unwrap_or(0);
    (t ^ std::process::id().rotate_left(8)) & 0x3fff_ffff | 1
}

impl Client {
    /// Opens the port at `path` and performs the handshake.
    pub fn connect(path: impl AsRef<Path>, options: ClientOptions) -> Result<Client, HostError> {
        let port = open_port(path.as_ref(), &options)?;
        Client::over(port, options)
    }

    /// Performs the handshake over an already open port.
    pub fn over(port: Box<dyn SerialPort>, options: ClientOptions) -> Result<Client, HostError> {
        let mut client = Client {
            port,
            decoder: Box::new(FrameDecoder::new()),
            next_id: first_id(),
            options,
            info: placeholder_info(),
            host_link: LinkCounters::default(),
            events: Vec::new(),
            retries_used: 0,
            segment_halvings: 0,
            interruptible: false,
            refetches: 0,
        };
        match client.request(RequestBody::Hello {
            protocol_version: PROTOCOL_VERSION,
        })? {
            ResponseBody::Info(info) if info.protocol_version == PROTOCOL_VERSION => {
                client.info = info;
                Ok(client)
            }
            ResponseBody::Info(info) => Err(HostError::ProtocolVersion {
                device: info.protocol_version,
                host: PROTOCOL_VERSION,
            }),
            other => Err(unexpected("Hello", &other)),
        }
    }

    /// What the device said in the handshake.
    pub fn info(&self) -> &Info {
        &self.info
    }

    /// Frames from the device this host could not decode.
    pub fn host_link_counters(&self) -> &LinkCounters {
        &self.host_link
    }

    /// Resends made so far.
    pub fn retries_used(&self) -> u32 {
        self.retries_used
    }

    /// Trigger events received so far (taken).
    pub fn take_events(&mut self) -> Vec<Features> {
        std::mem::take(&mut self.events)
    }

    /// The port path, if known.
    pub fn port_name(&self) -> Option<PathBuf> {
        self.port.name().map(PathBuf::from)
    }

    /// Sends `body` and waits for its answer, retrying as the module docs say. A
    /// device error is returned as [`HostError::Device`].
    pub fn request(&mut self, body: RequestBody<'_>) -> Result<ResponseBody, HostError> {
        let id = self.take_id();
        self.request_as(id, body)
    }

    /// A fresh request id (never [`EVENT_ID`]).
    fn take_id(&mut self) -> u32 {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        id
    }

    /// [`Client::request`] under the id `id` (from [`Client::take_id`]).
    fn request_as(&mut self, id: u32, body: RequestBody<'_>) -> Result<ResponseBody, HostError> {
        let name = body.name();
        let mut frame = vec![0u8; MAX_ENCODED_FRAME_LEN];
        let n = encode_request(&Request { id, body }, &mut frame).map_err(|_| {
            HostError::Unexpected {
                request: name,
                got: "request too large to encode".into(),
            }
        })?;
        frame.truncate(n);
        let timeout = match body {
            RequestBody::Capture => self.options.capture_timeout,
            _ => self.options.timeout,
        };
        let attempts = self.options.retries.min(MAX_RETRIES) + 1;
        let mut last = String::from("no answer");
        for attempt in 0..attempts {
            self.check_interrupt()?;
            if attempt > 0 {
                self.retries_used += 1;
            }
            self.port.write_all(&frame)?;
            self.port.flush()?;
            match self.await_answer(id, timeout)? {
                Answer::Body(body) => {
                    if let ResponseBody::Error(error) = *body {
                        return Err(HostError::Device {
                            request: name,
                            error,
                        });
                    }
                    return Ok(*body);
                }
                Answer::DeviceLinkError(e) => {
                    last = format!("device: {e}");
                    if attempt + 1 == attempts {
                        return Err(HostError::Link {
                            request: name,
                            error: e,
                        });
                    }
                }
                Answer::Garbled(why) => last = why,
                Answer::Timeout => last = format!("timeout {timeout:?}"),
            }
        }
        Err(HostError::Timeout {
            request: name,
            attempts,
            last,
        })
    }

    /// Reads until the answer to `id` arrives, the device reports a link error, a
    /// garbled frame arrives (the answer was likely damaged), or the timeout passes.
    fn await_answer(&mut self, id: u32, timeout: Duration) -> Result<Answer, HostError> {
        let deadline = Instant::now() + timeout;
        let mut buf = [0u8; 1024];
        let mut garbled = None;
        loop {
            self.check_interrupt()?;
            let now = Instant::now();
            if now >= deadline {
                return Ok(garbled.map_or(Answer::Timeout, Answer::Garbled));
            }
            let n = match self.port.read(&mut buf) {
                Ok(0) => continue,
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                    ) =>
                {
                    // Quiet line: a damaged answer is not coming back on its own.
                    if let Some(why) = garbled.take() {
                        return Ok(Answer::Garbled(why));
                    }
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            let mut input = &buf[..n];
            while !input.is_empty() {
                match self.decoder.feed(input) {
                    FeedResult::Consumed => break,
                    FeedResult::Error { error, rest } => {
                        garbled = Some(format!("garbled answer: {error}"));
                        input = rest;
                    }
                    FeedResult::Frame { rest } => {
                        input = rest;
                        let resp = decode_response(self.decoder.payload());
                        match resp {
                            Err(e) => {
                                self.decoder.record(&e);
                                garbled = Some(format!("undecodable answer: {e}"));
                            }
                            Ok(Response { id: rid, body }) if rid == id => {
                                if let ResponseBody::LinkError(e) = body {
                                    return Ok(Answer::DeviceLinkError(e));
                                }
                                return Ok(Answer::Body(Box::new(body)));
                            }
                            Ok(Response {
                                id: EVENT_ID,
                                body: ResponseBody::LinkError(e),
                            }) => {
                                // The device could not read a frame; while we wait,
                                // that was most likely ours.
                                return Ok(Answer::DeviceLinkError(e));
                            }
                            Ok(Response {
                                id: EVENT_ID,
                                body: ResponseBody::Features(f),
                            }) => self.events.push(f),
                            // A stale answer to an earlier attempt: skip.
                            Ok(_) => {}
                        }
                    }
                }
            }
            self.host_link = *self.decoder.counters();
        }
    }

    /// [`HostError::Interrupted`] if a signal arrived while an injection is open.
    fn check_interrupt(&self) -> Result<(), HostError> {
        match crate::interrupt::pending() {
            Some(signal) if self.interruptible => Err(HostError::Interrupted { signal }),
            _ => Ok(()),
        }
    }

    /// The configuration in force.
    pub fn get_config(&mut self) -> Result<Config, HostError> {
        match self.request(RequestBody::GetConfig)? {
            ResponseBody::Config(c) => Ok(c),
            other => Err(unexpected("GetConfig", &other)),
        }
    }

    /// Replaces the configuration; returns the one now in force.
    pub fn set_config(&mut self, config: Config) -> Result<Config, HostError> {
        match self.request(RequestBody::SetConfig(config))? {
            ResponseBody::Config(c) => Ok(c),
            other => Err(unexpected("SetConfig", &other)),
        }
    }

    /// Replaces the configuration; on any failure reads back what the device holds.
    /// Returns the configuration now in force: `config` also when the answer was
    /// lost but the device applied it. When the device holds anything else, the
    /// error is [`HostError::ConfigNotApplied`] with what it holds (or `None` when
    /// it could not be read back).
    pub fn set_config_verified(&mut self, config: Config) -> Result<Config, HostError> {
        let cause = match self.set_config(config) {
            Ok(c) => return Ok(c),
            Err(e) => e,
        };
        match self.get_config() {
            Ok(held) if held == config => Ok(held),
            Ok(held) => Err(HostError::ConfigNotApplied {
                cause: Box::new(cause),
                holds: Some(Box::new(held)),
                readback: None,
            }),
            Err(e) => Err(HostError::ConfigNotApplied {
                cause: Box::new(cause),
                holds: None,
                readback: Some(Box::new(e)),
            }),
        }
    }

    /// Captures and processes a sensor frame.
    pub fn capture(&mut self) -> Result<Features, HostError> {
        self.capture_with(None)
    }

    /// Captures a sensor frame and processes it with `config` (`CaptureWith`: the
    /// configuration in force is not changed), or with the one in force (`None`).
    ///
    /// If every attempt lost its answer (a timeout or a link error), the device may
    /// have processed the frame all the same: its features are fetched by the
    /// request's id (`GetFeaturesFor`, up to [`REFETCH_REQUESTS`] requests). The
    /// capture fails only when the device says that request started no frame (then
    /// with the capture's own error) or cannot be reached.
    pub fn capture_with(&mut self, config: Option<Config>) -> Result<Features, HostError> {
        let (body, name) = match config {
            Some(c) => (RequestBody::CaptureWith(c), "CaptureWith"),
            None => (RequestBody::Capture, "Capture"),
        };
        let id = self.take_id();
        match self.request_as(id, body) {
            Ok(ResponseBody::Features(f)) => Ok(f),
            Ok(other) => Err(unexpected(name, &other)),
            Err(e @ (HostError::Timeout { .. } | HostError::Link { .. })) => {
                match self.refetch_for(id)? {
                    Some(f) => Ok(f),
                    None => Err(e),
                }
            }
            Err(e) => Err(e),
        }
    }

    /// The features of the sensor frame that request `request_id` started, fetched
    /// after its answers were lost: `None` when the device says that request started
    /// no frame it still holds.
    fn refetch_for(&mut self, request_id: u32) -> Result<Option<Features>, HostError> {
        let ask = |c: &mut Client| c.request(RequestBody::GetFeaturesFor { request_id });
        let mut answer = ask(self);
        for _ in 1..REFETCH_REQUESTS {
            match &answer {
                Err(HostError::Timeout { .. } | HostError::Link { .. }) => answer = ask(self),
                _ => break,
            }
        }
        match answer {
            Ok(ResponseBody::Features(f))
                if f.source == threadcam_protocol::FrameSource::Sensor =>
            {
                self.refetches += 1;
                Ok(Some(f))
            }
            Ok(other) => Err(unexpected("GetFeaturesFor", &other)),
            Err(HostError::Device {
                error: DeviceError::NoFeaturesFor { .. },
                ..
            }) => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// The features of frame `frame_id` again (`GetFeatures`; only the last frame's
    /// are kept).
    pub fn features_again(&mut self, frame_id: u32) -> Result<Features, HostError> {
        match self.request(RequestBody::GetFeatures { frame_id })? {
            ResponseBody::Features(f) => Ok(f),
            other => Err(unexpected("GetFeatures", &other)),
        }
    }

    /// Times features were fetched again after a lost answer.
    pub fn refetches(&self) -> u32 {
        self.refetches
    }

    /// All stripe points of frame `frame_id` (stripe mode), fetched page by page
    /// (`GetStripePoints`). `features.stripe.points` says how many to expect; the
    /// device's `total` is checked against each page.
    pub fn stripe_points(
        &mut self,
        features: &Features,
    ) -> Result<Vec<threadcam_protocol::StripePoint>, HostError> {
        let frame_id = features.frame_id;
        let total = features.stripe.points;
        let mut out = Vec::with_capacity(usize::from(total));
        while out.len() < usize::from(total) {
            let first = u16::try_from(out.len()).unwrap_or(u16::MAX);
            match self.request(RequestBody::GetStripePoints { frame_id, first })? {
                ResponseBody::StripePoints(page)
                    if page.frame_id == frame_id
                        && page.first == first
                        && page.total == total
                        && !page.points.is_empty() =>
                {
                    out.extend_from_slice(&page.points);
                }
                other => return Err(unexpected("GetStripePoints", &other)),
            }
        }
        Ok(out)
    }

    /// Device statistics.
    pub fn stats(&mut self) -> Result<Stats, HostError> {
        match self.request(RequestBody::GetStats)? {
            ResponseBody::Stats(s) => Ok(s),
            other => Err(unexpected("GetStats", &other)),
        }
    }

    /// Zeroes the device statistics.
    pub fn reset_stats(&mut self) -> Result<(), HostError> {
        match self.request(RequestBody::ResetStats)? {
            ResponseBody::Ack => Ok(()),
            other => Err(unexpected("ResetStats", &other)),
        }
    }

    /// Sends a whole frame (`pixels` row-major, `width * height * bpp` bytes) to the
    /// device row by row, in segments the device accepts, and returns its features.
    pub fn inject(
        &mut self,
        width: u16,
        height: u16,
        format: PixelFormat,
        pixels: &[u8],
    ) -> Result<Features, HostError> {
        self.inject_with(None, width, height, format, pixels)
    }

    /// [`Client::inject`], the frame processed with `config` (`InjectBeginWith`: the
    /// configuration in force is not changed), or with the one in force (`None`).
    ///
    /// From `InjectBegin` until the features arrive the client holds an
    /// [`interrupt::Guard`](crate::interrupt::Guard): a SIGINT / SIGTERM then aborts
    /// the frame on the device and returns [`HostError::Interrupted`]. Any other
    /// failure aborts it too.
    pub fn inject_with(
        &mut self,
        config: Option<Config>,
        width: u16,
        height: u16,
        format: PixelFormat,
        pixels: &[u8],
    ) -> Result<Features, HostError> {
        let bpp = format.bytes_per_pixel();
        let row_len = usize::from(width) * bpp;
        if pixels.len() != row_len * usize::from(height) {
            return Err(HostError::Unexpected {
                request: "InjectBegin",
                got: format!(
                    "frame of {} bytes for {width}x{height} x {bpp} B/px",
                    pixels.len()
                ),
            });
        }
        let header = InjectHeader {
            width,
            height,
            format,
        };
        let (begin, name) = match config {
            Some(c) => (RequestBody::InjectBeginWith(header, c), "InjectBeginWith"),
            None => (RequestBody::InjectBegin(header), "InjectBegin"),
        };
        let _guard = crate::interrupt::Guard::new();
        self.interruptible = true;
        let result = match self.request(begin) {
            Ok(ResponseBody::InjectReady { frame_id }) => {
                let max_px = (usize::from(self.info.capacities.max_row_segment) / bpp).max(1);
                self.send_rows(frame_id, header, max_px, pixels)
            }
            Ok(other) => Err(unexpected(name, &other)),
            Err(e) => Err(e),
        };
        self.interruptible = false;
        let result = match (result, crate::interrupt::pending()) {
            // Interrupted just as the frame completed: the device is idle, but the
            // user asked to stop.
            (Ok(_), Some(signal)) => Err(HostError::Interrupted { signal }),
            (r, _) => r,
        };
        if result.is_err() {
            // Leave the device idle; a failure here must not leave it Busy. After a
            // signal: one quick attempt more, the user is waiting.
            if crate::interrupt::pending().is_some() {
                let options = self.options;
                self.options.retries = self.options.retries.min(1);
                self.options.timeout = self.options.timeout.min(Duration::from_millis(300));
                let _ = self.request(RequestBody::InjectAbort);
                self.options = options;
            } else {
                let _ = self.request(RequestBody::InjectAbort);
            }
        }
        result
    }

    /// The features of the injected frame `frame_id` (`header`), fetched again after
    /// its answer was lost: `None` when the device does not have them (it has not
    /// processed that frame).
    fn refetch(
        &mut self,
        frame_id: u32,
        header: InjectHeader,
    ) -> Result<Option<Features>, HostError> {
        // The link just lost an answer: try a few requests (each with its retries)
        // before giving the processed frame up.
        let mut answer = self.features_again(frame_id);
        for _ in 1..REFETCH_REQUESTS {
            match &answer {
                Err(HostError::Timeout { .. } | HostError::Link { .. }) => {
                    answer = self.features_again(frame_id);
                }
                _ => break,
            }
        }
        match answer {
            Ok(f)
                if f.frame_id == frame_id
                    && f.source == threadcam_protocol::FrameSource::Injected
                    && (f.width, f.height) == (header.width, header.height) =>
            {
                self.refetches += 1;
                Ok(Some(f))
            }
            Ok(f) => Err(HostError::Unexpected {
                request: "GetFeatures",
                got: format!(
                    "frame {} ({:?}, {}x{}) for injected frame {frame_id}",
                    f.frame_id, f.source, f.width, f.height
                ),
            }),
            Err(HostError::Device {
                error: DeviceError::NoFeatures { .. },
                ..
            }) => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// Sends every row in segments of at most `max_px` pixels. A segment the link
    /// keeps damaging is resent in halves (down to [`MIN_SEGMENT_PX`]): on a noisy
    /// line short frames get through where long ones cannot. If the device has
    /// already taken a segment whose answer was lost, its `RowOutOfOrder` error names
    /// the position it expects, and sending resumes there. If the answer to the
    /// frame's last segment was lost, the device has closed the frame: its features
    /// are fetched again (`GetFeatures`) instead of failing.
    fn send_rows(
        &mut self,
        frame_id: u32,
        header: InjectHeader,
        max_px: usize,
        pixels: &[u8],
    ) -> Result<Features, HostError> {
        let bpp = header.format.bytes_per_pixel();
        let (w, h) = (usize::from(header.width), usize::from(header.height));
        let row_len = w * bpp;
        let mut seg_px = max_px;
        let (mut y, mut x) = (0usize, 0usize);
        while y < h {
            let n = seg_px.min(w - x);
            let start = y * row_len + x * bpp;
            let seg = RowSegment {
                row: y as u16,
                offset: x as u16,
                pixels: Pixels(&pixels[start..start + n * bpp]),
            };
            let last = y + 1 == h && x + n == w;
            match self.request(RequestBody::InjectRow(seg)) {
                Ok(ResponseBody::Features(f)) if last => return Ok(f),
                Ok(ResponseBody::RowAck {
                    next_row,
                    next_offset,
                }) if !last => {
                    (y, x) = (usize::from(next_row), usize::from(next_offset));
                }
                Ok(other) => return Err(unexpected("InjectRow", &other)),
                Err(HostError::Device {
                    error:
                        DeviceError::RowOutOfOrder {
                            expected_row,
                            expected_offset,
                            ..
                        },
                    ..
                }) if taken_already(
                    (y, x),
                    x + max_px.min(w - x),
                    w,
                    (usize::from(expected_row), usize::from(expected_offset)),
                ) =>
                {
                    // An earlier, longer segment from here arrived; only its answer
                    // was lost. Resume where the device is.
                    (y, x) = (usize::from(expected_row), usize::from(expected_offset));
                }
                Err(
                    e @ HostError::Device {
                        error: DeviceError::NotInjecting,
                        ..
                    },
                ) => {
                    // The frame is closed: completed by a segment whose answer was
                    // lost (then its features are there), or abandoned.
                    return self.refetch(frame_id, header)?.ok_or(e);
                }
                Err(e @ (HostError::Link { .. } | HostError::Timeout { .. })) => {
                    if last && let Some(f) = self.refetch(frame_id, header)? {
                        return Ok(f);
                    }
                    if seg_px <= MIN_SEGMENT_PX {
                        return Err(e);
                    }
                    seg_px = (seg_px / 2).max(MIN_SEGMENT_PX);
                    self.segment_halvings += 1;
                }
                Err(e) => return Err(e),
            }
        }
        Err(HostError::Unexpected {
            request: "InjectRow",
            got: "frame ended without features".into(),
        })
    }

    /// Times a row segment was halved because the link kept damaging it.
    pub fn segment_halvings(&self) -> u32 {
        self.segment_halvings
    }
}

/// Whether a device expecting `expected` can only have got there by taking a segment
/// this client sent from `at` (segments from `at` reach at most column `reach` of a
/// row `width` wide; a completed row makes the device expect the next row's start).
fn taken_already(at: (usize, usize), reach: usize, width: usize, expected: (usize, usize)) -> bool {
    expected > at && (expected <= (at.0, reach) || (reach == width && expected == (at.0 + 1, 0)))
}

/// `GetFeatures` / `GetFeaturesFor` requests (each with the client's retries) made to
/// fetch a processed frame's features after its answer was lost, before the link
/// failure is reported.
pub const REFETCH_REQUESTS: u32 = 3;

/// Smallest row segment the client falls back to on a noisy link, pixels.
pub const MIN_SEGMENT_PX: usize = 64;

enum Answer {
    Body(Box<ResponseBody>),
    DeviceLinkError(threadcam_protocol::FrameError),
    Garbled(String),
    Timeout,
}

fn unexpected(request: &'static str, got: &ResponseBody) -> HostError {
    HostError::Unexpected {
        request,
        got: format!("{got:?}"),
    }
}

fn placeholder_info() -> Info {
    Info {
        protocol_version: 0,
        firmware_version: threadcam_protocol::message::FirmwareVersion {
            major: 0,
            minor: 0,
            patch: 0,
        },
        board: [0; threadcam_protocol::message::BOARD_NAME_LEN],
        sensor_width: 0,
        sensor_height: 0,
        capacities: threadcam_protocol::message::Capacities {
            max_frame_len: 0,
            max_row_segment: 0,
            max_width: 0,
            max_height: 0,
        },
    }
}
