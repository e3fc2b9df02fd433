//! The harness of the device tests: an in-memory link, a pattern sensor, mock pins
//! and a settable clock, and helpers that send requests and collect the answers.
// Each test binary uses a part of the harness.
#![allow(dead_code, unused_imports)]

pub use core::convert::Infallible;
pub use embedded_hal::delay::DelayNs;
pub use embedded_hal::digital::{ErrorType as PinErrorType, InputPin, OutputPin};
pub use std::cell::Cell;
pub use std::collections::VecDeque;
pub use std::rc::Rc;
pub use threadcam_firmware::device::DevicePipeline;
pub use threadcam_firmware::{Board, Clock, Device, FrameSource};
pub use threadcam_protocol::frame::{FeedResult, FrameDecoder};
pub use threadcam_protocol::message::{
    INJECT_IDLE_TIMEOUT_MS, InjectHeader, PixelFormat, Pixels, Request, RequestBody, Response,
    ResponseBody, RowSegment,
};
pub use threadcam_protocol::{
    Config, ConfigError, DeviceError, EVENT_ID, FrameError, FrameSource as Source,
    MAX_ENCODED_FRAME_LEN, PROTOCOL_VERSION, Roi, decode_response, encode_request,
};

#[derive(Default)]

pub struct MemLink {
    pub rx: VecDeque<u8>,
    pub tx: Vec<u8>,
}
impl embedded_io::ErrorType for MemLink {
    type Error = Infallible;
}
impl embedded_io::Read for MemLink {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        let n = buf.len().min(self.rx.len()).min(37); // odd chunking on purpose
        for b in buf.iter_mut().take(n) {
            *b = self.rx.pop_front().unwrap();
        }
        Ok(n)
    }
}
impl embedded_io::ReadReady for MemLink {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        Ok(!self.rx.is_empty())
    }
}
impl embedded_io::Write for MemLink {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        self.tx.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}

/// Sensor whose pixel (x, y) is `(x + 3 y) % 251`.
pub struct Pattern {
    pub size: (u16, u16),
    pub y: u16,
    pub frames: u32,
}
impl FrameSource for Pattern {
    type Error = ();
    fn size(&self) -> (u16, u16) {
        self.size
    }
    fn begin_frame(&mut self) -> Result<(), ()> {
        self.y = 0;
        self.frames += 1;
        Ok(())
    }
    fn read_row(&mut self, row: &mut [u8]) -> Result<(), ()> {
        for (x, p) in row.iter_mut().enumerate() {
            *p = ((x + 3 * self.y as usize) % 251) as u8;
        }
        self.y += 1;
        Ok(())
    }
}

#[derive(Default)]
pub struct Pin {
    pub high: bool,
    pub edges: Vec<bool>,
}
impl PinErrorType for Pin {
    type Error = Infallible;
}
impl OutputPin for Pin {
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.high = false;
        self.edges.push(false);
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Infallible> {
        self.high = true;
        self.edges.push(true);
        Ok(())
    }
}
impl InputPin for Pin {
    fn is_high(&mut self) -> Result<bool, Infallible> {
        Ok(self.high)
    }
    fn is_low(&mut self) -> Result<bool, Infallible> {
        Ok(!self.high)
    }
}
pub struct NoDelay;
impl DelayNs for NoDelay {
    fn delay_ns(&mut self, _: u32) {}
}

/// A clock the test sets by hand (shared with the test through the `Rc`).
#[derive(Clone, Default)]
pub struct TestClock(pub Rc<Cell<u32>>);
impl TestClock {
    pub fn advance(&self, ms: u32) {
        self.0.set(self.0.get().wrapping_add(ms));
    }
}
impl Clock for TestClock {
    fn now_ms(&mut self) -> u32 {
        self.0.get()
    }
}

pub type Dev = Device<MemLink, Pattern, Pin, Pin, NoDelay, TestClock, Box<DevicePipeline>>;

pub fn device(w: u16, h: u16) -> Dev {
    Device::new(
        Board {
            link: MemLink::default(),
            frames: Pattern {
                size: (w, h),
                y: 0,
                frames: 0,
            },
            strobe: Pin::default(),
            trigger: Pin::default(),
            delay: NoDelay,
            // Starts just below the u32 wrap: the timeout must survive it.
            clock: TestClock(Rc::new(Cell::new(u32::MAX - 1000))),
            name: "test-board",
        },
        Box::new(DevicePipeline::new()),
    )
}

pub fn send(dev: &mut Dev, req: &Request<'_>) {
    let mut buf = vec![0u8; MAX_ENCODED_FRAME_LEN];
    let n = encode_request(req, &mut buf).unwrap();
    dev.board_mut().link.rx.extend(&buf[..n]);
}

pub fn run(dev: &mut Dev) -> Vec<Response> {
    while dev.poll().unwrap() {}
    let tx = std::mem::take(&mut dev.board_mut().link.tx);
    let mut dec = FrameDecoder::<MAX_ENCODED_FRAME_LEN>::new();
    let mut out = vec![];
    let mut input = &tx[..];
    loop {
        match dec.feed(input) {
            FeedResult::Consumed => break,
            FeedResult::Frame { rest } => {
                out.push(decode_response(dec.payload()).unwrap());
                input = rest;
            }
            FeedResult::Error { error, .. } => panic!("device sent a bad frame: {error}"),
        }
    }
    out
}

pub fn ask(dev: &mut Dev, id: u32, body: RequestBody<'_>) -> ResponseBody {
    send(dev, &Request { id, body });
    let mut r = run(dev);
    assert_eq!(r.len(), 1, "{r:?}");
    let r = r.remove(0);
    assert_eq!(r.id, id);
    r.body
}

pub fn inject(
    dev: &mut Dev,
    first_id: u32,
    w: u16,
    h: u16,
    px: impl Fn(u16, u16) -> u8,
) -> ResponseBody {
    let header = InjectHeader {
        width: w,
        height: h,
        format: PixelFormat::Grey8,
    };
    assert!(matches!(
        ask(dev, first_id, RequestBody::InjectBegin(header)),
        ResponseBody::InjectReady { .. }
    ));
    let mut id = first_id;
    let mut last = ResponseBody::Ack;
    for y in 0..h {
        let row: Vec<u8> = (0..w).map(|x| px(x, y)).collect();
        // Two segments per row, to exercise offsets.
        let mid = w / 2;
        for (offset, part) in [(0, &row[..mid as usize]), (mid, &row[mid as usize..])] {
            id += 1;
            last = ask(
                dev,
                id,
                RequestBody::InjectRow(RowSegment {
                    row: y,
                    offset,
                    pixels: Pixels(part),
                }),
            );
        }
    }
    last
}

pub fn header(w: u16, h: u16) -> InjectHeader {
    InjectHeader {
        width: w,
        height: h,
        format: PixelFormat::Grey8,
    }
}

pub fn row_of(row: u16, px: &[u8]) -> RequestBody<'_> {
    RequestBody::InjectRow(RowSegment {
        row,
        offset: 0,
        pixels: Pixels(px),
    })
}
