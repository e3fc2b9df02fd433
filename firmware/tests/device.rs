//! The device state machine against an in-memory link, a pattern sensor and mock pins.

use core::convert::Infallible;
use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{ErrorType as PinErrorType, InputPin, OutputPin};
use std::cell::Cell;
use std::collections::VecDeque;
use std::rc::Rc;
use threadcam_firmware::device::DevicePipeline;
use threadcam_firmware::{Board, Clock, Device, FrameSource};
use threadcam_protocol::frame::{FeedResult, FrameDecoder};
use threadcam_protocol::message::{
    INJECT_IDLE_TIMEOUT_MS, InjectHeader, PixelFormat, Pixels, Request, RequestBody, Response,
    ResponseBody, RowSegment,
};
use threadcam_protocol::{
    Config, ConfigError, DeviceError, EVENT_ID, FrameError, FrameSource as Source,
    MAX_ENCODED_FRAME_LEN, PROTOCOL_VERSION, Roi, decode_response, encode_request,
};

#[derive(Default)]
struct MemLink {
    rx: VecDeque<u8>,
    tx: Vec<u8>,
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
struct Pattern {
    size: (u16, u16),
    y: u16,
    frames: u32,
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
struct Pin {
    high: bool,
    edges: Vec<bool>,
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
struct NoDelay;
impl DelayNs for NoDelay {
    fn delay_ns(&mut self, _: u32) {}
}

/// A clock the test sets by hand (shared with the test through the `Rc`).
#[derive(Clone, Default)]
struct TestClock(Rc<Cell<u32>>);
impl TestClock {
    fn advance(&self, ms: u32) {
        self.0.set(self.0.get().wrapping_add(ms));
    }
}
impl Clock for TestClock {
    fn now_ms(&mut self) -> u32 {
        self.0.get()
    }
}

type Dev = Device<MemLink, Pattern, Pin, Pin, NoDelay, TestClock, Box<DevicePipeline>>;

fn device(w: u16, h: u16) -> Dev {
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

fn send(dev: &mut Dev, req: &Request<'_>) {
    let mut buf = vec![0u8; MAX_ENCODED_FRAME_LEN];
    let n = encode_request(req, &mut buf).unwrap();
    dev.board_mut().link.rx.extend(&buf[..n]);
}

fn run(dev: &mut Dev) -> Vec<Response> {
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

fn ask(dev: &mut Dev, id: u32, body: RequestBody<'_>) -> ResponseBody {
    send(dev, &Request { id, body });
    let mut r = run(dev);
    assert_eq!(r.len(), 1, "{r:?}");
    let r = r.remove(0);
    assert_eq!(r.id, id);
    r.body
}

#[test]
fn handshake_reports_version_board_and_capacities() {
    let mut dev = device(640, 480);
    let ResponseBody::Info(info) = ask(
        &mut dev,
        1,
        RequestBody::Hello {
            protocol_version: PROTOCOL_VERSION,
        },
    ) else {
        panic!()
    };
    assert_eq!(info.protocol_version, PROTOCOL_VERSION);
    assert_eq!(info.board_name(), "test-board");
    assert_eq!((info.sensor_width, info.sensor_height), (640, 480));
    assert_eq!(
        info.capacities.max_frame_len as usize,
        MAX_ENCODED_FRAME_LEN
    );
    assert_eq!(
        ask(
            &mut dev,
            2,
            RequestBody::Hello {
                protocol_version: 99
            }
        ),
        ResponseBody::Error(DeviceError::UnsupportedVersion {
            device: PROTOCOL_VERSION,
            requested: 99
        })
    );
}

#[test]
fn rejected_config_changes_nothing_and_accepted_config_is_applied_whole() {
    let mut dev = device(640, 480);
    let mut good = Config::default();
    good.roi = Some(Roi {
        x: 10,
        y: 20,
        width: 100,
        height: 50,
    });
    good.vision.min_component_area = 33;
    assert_eq!(
        ask(&mut dev, 1, RequestBody::SetConfig(good)),
        ResponseBody::Config(good)
    );
    let mut bad = good;
    bad.vision.min_component_area = 77; // valid on its own ...
    bad.roi = Some(Roi {
        x: 600,
        y: 0,
        width: 100,
        height: 50,
    }); // ... but not the ROI
    assert_eq!(
        ask(&mut dev, 2, RequestBody::SetConfig(bad)),
        ResponseBody::Error(DeviceError::InvalidConfig(ConfigError::RoiOutOfSensor {
            sensor_width: 640,
            sensor_height: 480
        }))
    );
    assert_eq!(
        ask(&mut dev, 3, RequestBody::GetConfig),
        ResponseBody::Config(good)
    );
    let ResponseBody::Stats(s) = ask(&mut dev, 4, RequestBody::GetStats) else {
        panic!()
    };
    assert_eq!((s.configs_rejected, s.errors), (1, 1));
}

#[test]
fn sensor_capture_strobes_and_reports_exact_statistics_of_the_roi() {
    let mut dev = device(64, 32);
    let mut cfg = Config::default();
    cfg.roi = Some(Roi {
        x: 4,
        y: 2,
        width: 16,
        height: 16,
    });
    ask(&mut dev, 1, RequestBody::SetConfig(cfg));
    let ResponseBody::Features(f) = ask(&mut dev, 2, RequestBody::Capture) else {
        panic!()
    };
    assert_eq!(dev.board().strobe.edges, vec![true, false]);
    assert_eq!(f.source, Source::Sensor);
    assert_eq!(f.frame_id, 1);
    assert_eq!(f.stats.pixels, 256);
    // Pixel values x + 3y for x in 4..20, y in 2..18: min 10, max 19 + 51 = 70.
    assert_eq!((f.stats.min, f.stats.max), (10, 70));
    let sum: u32 = (2..18).flat_map(|y| (4..20).map(move |x| x + 3 * y)).sum();
    assert_eq!(f.stats.mean_q8 as u32, (sum * 256 + 128) / 256);
}

fn inject(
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

#[test]
fn injected_frame_is_processed_like_a_sensor_frame() {
    let mut dev = device(64, 32);
    let ResponseBody::Features(f) =
        inject(&mut dev, 10, 40, 8, |x, _| if x < 10 { 20 } else { 230 })
    else {
        panic!()
    };
    assert_eq!(f.source, Source::Injected);
    assert_eq!((f.width, f.height, f.stats.pixels), (40, 8, 320));
    assert_eq!(
        (f.stats.min, f.stats.max, f.stats.otsu_threshold),
        (20, 230, 124)
    );
    assert_eq!(f.stats.histogram[20 / 8], 80);
    let ResponseBody::Stats(s) = ask(&mut dev, 100, RequestBody::GetStats) else {
        panic!()
    };
    assert_eq!((s.frames_injected, s.frames_processed), (1, 1));
}

#[test]
fn rgb_rows_are_converted_to_grey() {
    let mut dev = device(64, 32);
    let header = InjectHeader {
        width: 2,
        height: 1,
        format: PixelFormat::Rgb8,
    };
    ask(&mut dev, 1, RequestBody::InjectBegin(header));
    let px = [255, 0, 0, 0, 0, 255];
    let ResponseBody::Features(f) = ask(
        &mut dev,
        2,
        RequestBody::InjectRow(RowSegment {
            row: 0,
            offset: 0,
            pixels: Pixels(&px),
        }),
    ) else {
        panic!()
    };
    assert_eq!((f.stats.min, f.stats.max), (29, 77));
}

#[test]
fn out_of_order_and_oversized_rows_are_refused_without_effect() {
    let mut dev = device(64, 32);
    let header = InjectHeader {
        width: 8,
        height: 2,
        format: PixelFormat::Grey8,
    };
    ask(&mut dev, 1, RequestBody::InjectBegin(header));
    let row = [9u8; 8];
    assert_eq!(
        ask(
            &mut dev,
            2,
            RequestBody::InjectRow(RowSegment {
                row: 1,
                offset: 0,
                pixels: Pixels(&row)
            })
        ),
        ResponseBody::Error(DeviceError::RowOutOfOrder {
            expected_row: 0,
            expected_offset: 0,
            row: 1,
            offset: 0
        })
    );
    assert_eq!(
        ask(
            &mut dev,
            3,
            RequestBody::InjectRow(RowSegment {
                row: 0,
                offset: 0,
                pixels: Pixels(&[1u8; 9])
            })
        ),
        ResponseBody::Error(DeviceError::RowSegmentInvalid { row: 0 })
    );
    // The frame is still open at row 0 and completes normally.
    assert_eq!(
        ask(
            &mut dev,
            4,
            RequestBody::InjectRow(RowSegment {
                row: 0,
                offset: 0,
                pixels: Pixels(&row)
            })
        ),
        ResponseBody::RowAck {
            next_row: 1,
            next_offset: 0
        }
    );
    let ResponseBody::Features(f) = ask(
        &mut dev,
        5,
        RequestBody::InjectRow(RowSegment {
            row: 1,
            offset: 0,
            pixels: Pixels(&[200; 8]),
        }),
    ) else {
        panic!()
    };
    assert_eq!((f.stats.min, f.stats.max, f.stats.pixels), (9, 200, 16));
    assert_eq!(
        ask(
            &mut dev,
            6,
            RequestBody::InjectRow(RowSegment {
                row: 2,
                offset: 0,
                pixels: Pixels(&row)
            })
        ),
        ResponseBody::Error(DeviceError::NotInjecting)
    );
}

#[test]
fn a_repeated_request_id_gets_the_stored_reply_without_re_executing() {
    let mut dev = device(16, 16);
    let first = ask(&mut dev, 7, RequestBody::Capture);
    let again = ask(&mut dev, 7, RequestBody::Capture);
    assert_eq!(first, again);
    assert_eq!(dev.board().frames.frames, 1, "captured once");
    let ResponseBody::Features(f) = ask(&mut dev, 8, RequestBody::Capture) else {
        panic!()
    };
    assert_eq!(f.frame_id, 2);
    let ResponseBody::Stats(s) = ask(&mut dev, 9, RequestBody::GetStats) else {
        panic!()
    };
    assert_eq!((s.repeats, s.frames_from_sensor), (1, 2));
}

#[test]
fn garbage_and_bad_frames_are_answered_as_link_errors_and_counted() {
    let mut dev = device(16, 16);
    dev.board_mut()
        .link
        .rx
        .extend([0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x00]);
    // A CRC-valid frame with an unknown request variant (id 5, tag 42).
    let payload = [5u8, 42];
    let mut framed = payload.to_vec();
    framed.extend(
        threadcam_protocol::frame::CRC32
            .checksum(&payload)
            .to_le_bytes(),
    );
    let mut enc = vec![0u8; 16];
    let n = cobs::encode(&framed, &mut enc);
    dev.board_mut().link.rx.push_back(0);
    dev.board_mut().link.rx.extend(&enc[..n]);
    dev.board_mut().link.rx.push_back(0);
    let replies = run(&mut dev);
    assert_eq!(replies.len(), 2, "{replies:?}");
    assert_eq!(replies[0].id, EVENT_ID);
    assert!(matches!(
        replies[0].body,
        ResponseBody::LinkError(FrameError::Crc { .. } | FrameError::Cobs)
    ));
    assert_eq!(
        replies[1],
        Response {
            id: 5,
            body: ResponseBody::LinkError(FrameError::UnknownVariant { variant: 42 })
        }
    );
    let ResponseBody::Stats(s) = ask(&mut dev, 6, RequestBody::GetStats) else {
        panic!()
    };
    assert_eq!(s.link.unknown_variant, 1);
    assert_eq!(s.link.errors(), 2);
}

#[test]
fn trigger_edge_sends_one_event() {
    let mut dev = device(16, 16);
    dev.board_mut().trigger.high = true;
    let events = run(&mut dev);
    assert_eq!(events.len(), 1);
    assert_eq!(events[0].id, EVENT_ID);
    let ResponseBody::Features(f) = &events[0].body else {
        panic!()
    };
    assert_eq!(f.source, Source::Trigger);
    // Still high: no second event until a new rising edge.
    assert!(run(&mut dev).is_empty());
}

#[test]
fn device_static_state_fits_the_budget() {
    // The device itself plus the pipeline it is handed.
    let size = core::mem::size_of::<Dev>() + core::mem::size_of::<DevicePipeline>();
    println!("Device state: {size} bytes");
    // Vision pipeline + row buffer + receive and reply frames + histogram +
    // config/counters, within the budget that leaves the stack its reserve.
    assert!(
        size <= threadcam_firmware::device::STATIC_RAM_BUDGET,
        "{size} bytes"
    );
}

fn header(w: u16, h: u16) -> InjectHeader {
    InjectHeader {
        width: w,
        height: h,
        format: PixelFormat::Grey8,
    }
}

fn row_of(row: u16, px: &[u8]) -> RequestBody<'_> {
    RequestBody::InjectRow(RowSegment {
        row,
        offset: 0,
        pixels: Pixels(px),
    })
}

#[test]
fn a_stalled_injection_is_abandoned_after_the_idle_timeout() {
    let mut dev = device(64, 32);
    let clock = dev.board().clock.clone();
    let px = [50u8; 40];
    assert!(matches!(
        ask(&mut dev, 1, RequestBody::InjectBegin(header(40, 8))),
        ResponseBody::InjectReady { frame_id: 1 }
    ));
    // Rows keep it alive however long the frame takes, across the clock's wrap.
    for y in 0..3 {
        clock.advance(INJECT_IDLE_TIMEOUT_MS - 1);
        assert!(matches!(
            ask(&mut dev, 2 + u32::from(y), row_of(y, &px)),
            ResponseBody::RowAck { .. }
        ));
    }
    assert_eq!(
        ask(&mut dev, 10, RequestBody::Capture),
        ResponseBody::Error(DeviceError::Busy)
    );
    assert!(dev.injecting());
    clock.advance(INJECT_IDLE_TIMEOUT_MS + 1);
    // The next poll abandons it: a capture works, a late row is refused.
    assert!(matches!(
        ask(&mut dev, 11, RequestBody::Capture),
        ResponseBody::Features(_)
    ));
    assert!(!dev.injecting());
    assert_eq!(
        ask(&mut dev, 12, row_of(3, &px)),
        ResponseBody::Error(DeviceError::NotInjecting)
    );
    let ResponseBody::Stats(s) = ask(&mut dev, 13, RequestBody::GetStats) else {
        panic!()
    };
    assert_eq!((s.injections_abandoned, s.frames_injected), (1, 0));
    // The abandoned frame's id (1) is not reused: the capture was frame 2.
    assert_eq!(
        ask(&mut dev, 14, RequestBody::GetFeatures { frame_id: 1 }),
        ResponseBody::Error(DeviceError::NoFeatures {
            frame_id: 1,
            last: 2
        })
    );
}

#[test]
fn hello_abandons_an_open_injection() {
    let mut dev = device(64, 32);
    ask(&mut dev, 1, RequestBody::InjectBegin(header(40, 8)));
    ask(&mut dev, 2, row_of(0, &[7u8; 40]));
    assert!(matches!(
        ask(
            &mut dev,
            3,
            RequestBody::Hello {
                protocol_version: PROTOCOL_VERSION
            }
        ),
        ResponseBody::Info(_)
    ));
    assert!(!dev.injecting());
    assert!(matches!(
        ask(&mut dev, 4, RequestBody::Capture),
        ResponseBody::Features(_)
    ));
    // A Hello of another version is no session: it changes nothing.
    ask(&mut dev, 5, RequestBody::InjectBegin(header(40, 8)));
    ask(
        &mut dev,
        6,
        RequestBody::Hello {
            protocol_version: PROTOCOL_VERSION + 1,
        },
    );
    assert!(dev.injecting());
}

#[test]
fn get_features_sends_the_last_frame_again() {
    let mut dev = device(64, 32);
    assert_eq!(
        ask(&mut dev, 1, RequestBody::GetFeatures { frame_id: 0 }),
        ResponseBody::Error(DeviceError::NoFeatures {
            frame_id: 0,
            last: 0
        })
    );
    let ResponseBody::Features(f) = inject(&mut dev, 10, 40, 8, |x, y| (x * 5 + y) as u8) else {
        panic!()
    };
    // The host's retry of the last segment under a new id: the frame is closed.
    assert_eq!(
        ask(&mut dev, 100, row_of(7, &[0u8; 40])),
        ResponseBody::Error(DeviceError::NotInjecting)
    );
    assert_eq!(
        ask(
            &mut dev,
            101,
            RequestBody::GetFeatures {
                frame_id: f.frame_id
            }
        ),
        ResponseBody::Features(f.clone())
    );
    assert_eq!(
        ask(
            &mut dev,
            102,
            RequestBody::GetFeatures {
                frame_id: f.frame_id + 1
            }
        ),
        ResponseBody::Error(DeviceError::NoFeatures {
            frame_id: f.frame_id + 1,
            last: f.frame_id
        })
    );
}

#[test]
fn a_per_request_configuration_leaves_the_stored_one_alone() {
    let mut dev = device(64, 32);
    let stored = Config {
        strobe_us: 77,
        ..Config::default()
    };
    assert_eq!(
        ask(&mut dev, 1, RequestBody::SetConfig(stored)),
        ResponseBody::Config(stored)
    );
    let stripe = Config {
        mode: threadcam_protocol::Mode::Stripe,
        roi: Some(Roi {
            x: 0,
            y: 0,
            width: 32,
            height: 16,
        }),
        ..stored
    };
    let ResponseBody::Features(f) = ask(&mut dev, 2, RequestBody::CaptureWith(stripe)) else {
        panic!()
    };
    assert_eq!(f.mode, threadcam_protocol::Mode::Stripe);
    assert_eq!(f.roi, stripe.roi.unwrap());
    assert_eq!(
        ask(&mut dev, 3, RequestBody::GetConfig),
        ResponseBody::Config(stored)
    );
    // An injection with its own configuration, then one with the stored one.
    assert!(matches!(
        ask(
            &mut dev,
            4,
            RequestBody::InjectBeginWith(header(32, 16), stripe)
        ),
        ResponseBody::InjectReady { .. }
    ));
    let mut last = ResponseBody::Ack;
    for y in 0..16 {
        last = ask(&mut dev, 5 + u32::from(y), row_of(y, &[9u8; 32]));
    }
    let ResponseBody::Features(f) = last else {
        panic!("{last:?}")
    };
    assert_eq!(f.mode, threadcam_protocol::Mode::Stripe);
    let ResponseBody::Features(f) = ask(&mut dev, 40, RequestBody::Capture) else {
        panic!()
    };
    assert_eq!(f.mode, threadcam_protocol::Mode::Silhouette);
    assert_eq!(f.roi.width, 64);
    // A per-request configuration is validated whole like SetConfig's.
    let mut bad = stored;
    bad.vision.max_tilt_mdeg = 50_000;
    assert!(matches!(
        ask(&mut dev, 41, RequestBody::CaptureWith(bad)),
        ResponseBody::Error(DeviceError::InvalidConfig(_))
    ));
    assert!(matches!(
        ask(
            &mut dev,
            42,
            RequestBody::InjectBeginWith(header(32, 16), bad)
        ),
        ResponseBody::Error(DeviceError::InvalidConfig(_))
    ));
    assert!(!dev.injecting());
    assert_eq!(
        ask(&mut dev, 43, RequestBody::GetConfig),
        ResponseBody::Config(stored)
    );
}

#[test]
fn a_refused_frame_size_says_what_the_device_expected() {
    use threadcam_firmware::{MAX_FRAME_HEIGHT, MAX_FRAME_WIDTH};
    use threadcam_protocol::FrameSizeProblem;
    let mut dev = device(64, 32);
    let roi = Roi {
        x: 8,
        y: 4,
        width: 40,
        height: 20,
    };
    let config = Config {
        roi: Some(roi),
        ..Config::default()
    };
    assert_eq!(
        ask(&mut dev, 1, RequestBody::SetConfig(config)),
        ResponseBody::Config(config)
    );
    let refused =
        |dev: &mut Dev, id, w, h| match ask(dev, id, RequestBody::InjectBegin(header(w, h))) {
            ResponseBody::Error(e @ DeviceError::FrameSizeInvalid { .. }) => e,
            other => panic!("{w}x{h}: {other:?}"),
        };
    // 47 x 24 cannot hold a ROI that ends at column 48.
    let e = refused(&mut dev, 2, 47, 24);
    assert_eq!(
        e,
        DeviceError::FrameSizeInvalid {
            width: 47,
            height: 24,
            problem: FrameSizeProblem::RoiOutside(roi),
        }
    );
    let text = e.to_string();
    assert!(
        text.contains("ROI 40x20 at (8, 4)") && text.contains("at least 48x24 px"),
        "{text}"
    );
    assert!(
        text.contains("`roi`"),
        "names the key that changes it: {text}"
    );
    // The smallest frame that holds the ROI is taken.
    assert!(matches!(
        ask(&mut dev, 3, RequestBody::InjectBegin(header(48, 24))),
        ResponseBody::InjectReady { .. }
    ));
    assert_eq!(
        refused(&mut dev, 4, 0, 24),
        DeviceError::FrameSizeInvalid {
            width: 0,
            height: 24,
            problem: FrameSizeProblem::Empty,
        }
    );
    let wide = u16::try_from(MAX_FRAME_WIDTH + 1).unwrap();
    let e = refused(&mut dev, 5, wide, 24);
    assert_eq!(
        e,
        DeviceError::FrameSizeInvalid {
            width: wide,
            height: 24,
            problem: FrameSizeProblem::TooLarge {
                max_width: MAX_FRAME_WIDTH as u16,
                max_height: MAX_FRAME_HEIGHT as u16,
            },
        }
    );
    assert!(
        e.to_string()
            .contains(&format!("up to {MAX_FRAME_WIDTH}x{MAX_FRAME_HEIGHT} px")),
        "{e}"
    );
}

#[test]
fn get_features_for_finds_the_frame_a_request_started() {
    let mut dev = device(64, 32);
    let no =
        |request_id, last| ResponseBody::Error(DeviceError::NoFeaturesFor { request_id, last });
    assert_eq!(
        ask(&mut dev, 1, RequestBody::GetFeaturesFor { request_id: 1 }),
        no(1, 0)
    );
    // A capture whose answer the host never saw: its frame by the request's id.
    let ResponseBody::Features(f) = ask(&mut dev, 50, RequestBody::Capture) else {
        panic!()
    };
    assert_eq!(f.source, Source::Sensor);
    assert_eq!(
        ask(&mut dev, 51, RequestBody::GetFeaturesFor { request_id: 50 }),
        ResponseBody::Features(f.clone())
    );
    // Another request's id, the event id and a request that started no frame.
    assert_eq!(
        ask(&mut dev, 52, RequestBody::GetFeaturesFor { request_id: 49 }),
        no(49, f.frame_id)
    );
    assert_eq!(
        ask(
            &mut dev,
            53,
            RequestBody::GetFeaturesFor {
                request_id: EVENT_ID
            }
        ),
        no(EVENT_ID, f.frame_id)
    );
    assert_eq!(
        ask(&mut dev, 54, RequestBody::GetFeaturesFor { request_id: 52 }),
        no(52, f.frame_id)
    );
    // A rejected configuration starts no frame: the capture's frame is still there.
    let bad = Config {
        roi: Some(Roi {
            x: 60,
            y: 0,
            width: 20,
            height: 20,
        }),
        ..Config::default()
    };
    assert!(matches!(
        ask(&mut dev, 55, RequestBody::CaptureWith(bad)),
        ResponseBody::Error(DeviceError::InvalidConfig(_))
    ));
    assert_eq!(
        ask(&mut dev, 56, RequestBody::GetFeaturesFor { request_id: 50 }),
        ResponseBody::Features(f.clone())
    );
    // An injected frame is found by its InjectBegin; it replaces the capture's.
    let ResponseBody::Features(g) = inject(&mut dev, 100, 40, 8, |x, y| (x * 3 + y) as u8) else {
        panic!()
    };
    assert_eq!(
        ask(
            &mut dev,
            200,
            RequestBody::GetFeaturesFor { request_id: 100 }
        ),
        ResponseBody::Features(g.clone())
    );
    assert_eq!(
        ask(
            &mut dev,
            201,
            RequestBody::GetFeaturesFor { request_id: 50 }
        ),
        no(50, g.frame_id)
    );
    // A trigger capture is started by no request.
    dev.board_mut().trigger.high = true;
    let events = run(&mut dev);
    assert_eq!(events.len(), 1);
    assert_eq!(events[0].id, EVENT_ID);
    assert_eq!(
        ask(
            &mut dev,
            202,
            RequestBody::GetFeaturesFor { request_id: 100 }
        ),
        no(100, g.frame_id + 1)
    );
    // A new session's Hello forgets the old session's request ids.
    let ResponseBody::Features(h) = ask(&mut dev, 300, RequestBody::Capture) else {
        panic!()
    };
    assert!(matches!(
        ask(
            &mut dev,
            301,
            RequestBody::Hello {
                protocol_version: PROTOCOL_VERSION
            }
        ),
        ResponseBody::Info(_)
    ));
    assert_eq!(
        ask(
            &mut dev,
            302,
            RequestBody::GetFeaturesFor { request_id: 300 }
        ),
        no(300, h.frame_id)
    );
}
