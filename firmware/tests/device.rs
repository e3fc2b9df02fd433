//! The device state machine against an in-memory link, a pattern sensor and mock
//! pins: the handshake, configuration, sensor captures, retries, link errors, the
//! trigger and the static RAM budget.

mod common;
use common::*;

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
