//! The device's frames against an in-memory link: injected frames (grey and RGB,
//! refused rows, stalled and abandoned injections, refused frame sizes),
//! per-request configurations and fetching the features again.

mod common;
use common::*;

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
