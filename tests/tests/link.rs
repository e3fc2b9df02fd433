//! Host and simulated device over a real pseudo-terminal: the happy paths.

mod common;

use common::{connect, sim};
use std::time::Duration;
use threadcam_host::HostError;
use threadcam_protocol::message::PixelFormat;
use threadcam_protocol::{
    Config, ConfigError, DeviceError, FrameSource, PROTOCOL_VERSION, Roi, ThresholdMode,
};

#[test]
fn handshake_over_a_pty() {
    let dev = sim(320, 240, None);
    let client = connect(&dev);
    let info = client.info();
    assert_eq!(info.protocol_version, PROTOCOL_VERSION);
    assert_eq!(info.board_name(), "threadcam-sim");
    assert_eq!((info.sensor_width, info.sensor_height), (320, 240));
    assert_eq!(
        info.capacities.max_frame_len as usize,
        threadcam_protocol::MAX_ENCODED_FRAME_LEN
    );
}

#[test]
fn configuration_round_trip_and_atomic_rejection() {
    let dev = sim(320, 240, None);
    let mut client = connect(&dev);
    assert_eq!(client.get_config().unwrap(), Config::default());
    let mut c = Config::default();
    c.roi = Some(Roi {
        x: 10,
        y: 20,
        width: 200,
        height: 100,
    });
    c.threshold = ThresholdMode::Fixed { level: 90 };
    c.vision.flank_angle_mdeg = 55_000;
    assert_eq!(client.set_config(c).unwrap(), c);
    assert_eq!(client.get_config().unwrap(), c);

    let mut bad = c;
    bad.vision.flank_angle_mdeg = 60_000; // fine on its own
    bad.vision.max_tilt_mdeg = 50_000; // out of range
    match client.set_config(bad) {
        Err(HostError::Device {
            error: DeviceError::InvalidConfig(ConfigError::ParameterOutOfRange { param }),
            ..
        }) => assert_eq!(param.name(), "max_tilt_mdeg"),
        other => panic!("expected a rejection, got {other:?}"),
    }
    assert_eq!(
        client.get_config().unwrap(),
        c,
        "nothing of the rejected config applied"
    );
    assert_eq!(client.stats().unwrap().configs_rejected, 1);
}

#[test]
fn sensor_capture_uses_the_strobe_and_reports_the_roi() {
    let dev = sim(320, 240, None);
    let mut client = connect(&dev);
    let mut c = Config::default();
    c.roi = Some(Roi {
        x: 0,
        y: 100,
        width: 320,
        height: 40,
    });
    client.set_config(c).unwrap();
    let f = client.capture().unwrap();
    assert_eq!(dev.strobe().flashes(), 1);
    assert_eq!(f.source, FrameSource::Sensor);
    assert_eq!(f.roi, c.roi.unwrap());
    assert_eq!(f.stats.pixels, 320 * 40);
    // Rows 100..140 straddle the axis (120): all object, grey 30 +- 3 noise.
    assert!(f.stats.min >= 27 && f.stats.max <= 33, "{:?}", f.stats);
    let f2 = client.capture().unwrap();
    assert_eq!(f2.frame_id, f.frame_id + 1);
}

#[test]
fn injected_frame_statistics_are_exact() {
    let dev = sim(320, 240, None);
    let mut client = connect(&dev);
    // 5000 px wide: rows need two segments.
    let (w, h) = (5000u16, 6u16);
    let pixels: Vec<u8> = (0..h as usize * w as usize)
        .map(|i| (i % 7 * 30) as u8)
        .collect();
    let f = client.inject(w, h, PixelFormat::Grey8, &pixels).unwrap();
    assert_eq!(f.source, FrameSource::Injected);
    assert_eq!((f.width, f.height, f.stats.pixels), (w, h, 30_000));
    assert_eq!((f.stats.min, f.stats.max), (0, 180));
    let sum: u64 = pixels.iter().map(|&p| p as u64).sum();
    assert_eq!(f.stats.mean_q8 as u64, (sum * 256 + 15_000) / 30_000);
    let rgb: Vec<u8> = [255u8, 0, 0].repeat(16 * 16);
    let f = client.inject(16, 16, PixelFormat::Rgb8, &rgb).unwrap();
    assert_eq!((f.stats.min, f.stats.max), (77, 77));
    let s = client.stats().unwrap();
    assert_eq!(
        (s.frames_injected, s.injections_abandoned, s.errors),
        (2, 0, 0)
    );
}

#[test]
fn a_trigger_edge_reaches_the_host_as_an_event() {
    let dev = sim(64, 48, None);
    let mut client = connect(&dev);
    dev.trigger().set(true);
    std::thread::sleep(Duration::from_millis(200));
    client.stats().unwrap();
    let events = client.take_events();
    assert_eq!(events.len(), 1);
    assert_eq!(events[0].source, FrameSource::Trigger);
    assert_eq!(dev.strobe().flashes(), 1);
}

#[test]
fn sessions_can_follow_each_other_on_one_device() {
    let dev = sim(64, 48, None);
    for _ in 0..3 {
        let mut client = connect(&dev);
        client.capture().unwrap();
    }
    let mut client = connect(&dev);
    assert_eq!(client.stats().unwrap().frames_from_sensor, 3);
}

/// A 1400 x 2600 window of the seed's camera and rod.
fn thread_scene() -> threadcam_hil_sim::render::Scene {
    let mut s = threadcam_hil_sim::render::Scene::default();
    s.camera.width = 1400;
    s.camera.height = 2600;
    s
}

#[test]
fn the_simulated_camera_serves_thread_features_over_the_link() {
    let scene = thread_scene();
    let truth = threadcam_hil_sim::render::render(&scene).unwrap().1;
    let dev = common::sim_rendered(scene);
    let mut client = connect(&dev);
    let f = client.capture().unwrap();
    let v = &f.vision;
    let complete = truth.teeth.iter().filter(|t| t.complete).count();
    assert_eq!(v.teeth.len(), complete, "{:?}", v.counters);
    assert_eq!(v.axis, Some(threadcam_protocol::Axis::Horizontal));
    // Frame 1 is the truth's seed; its apexes match the truth's apexes as seen (the
    // outline of the helix, not the axial section).
    for t in &v.teeth {
        let (x, y) = (t.apex.x_q8 as f64 / 256.0, t.apex.y_q8 as f64 / 256.0);
        let best = truth
            .teeth
            .iter()
            .map(|tt| ((tt.apex_seen_px[0] - x).powi(2) + (tt.apex_seen_px[1] - y).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min);
        assert!(best < 0.1, "apex off by {best} px");
    }
}

#[test]
fn an_injected_frame_gives_the_same_features_as_the_pipeline_in_process() {
    // The very frame, once over the pty (row segments, COBS, CRC) and once straight
    // into the firmware pipeline: bit-identical vision features.
    let (img, _) = threadcam_hil_sim::render::render(&thread_scene()).unwrap();
    let (w, h) = img.dimensions();
    let dev = sim(320, 240, None);
    let mut client = connect(&dev);
    let over_link = client
        .inject(w as u16, h as u16, PixelFormat::Grey8, img.as_raw())
        .unwrap();
    let mut p: Box<threadcam_firmware::vision::pipeline::Pipeline<5480>> =
        Box::new(threadcam_firmware::vision::pipeline::Pipeline::new());
    let roi = Roi {
        x: 0,
        y: 0,
        width: w as u16,
        height: h as u16,
    };
    p.begin(&Config::default(), roi).unwrap();
    for (y, row) in img.as_raw().chunks(w as usize).enumerate() {
        p.push_row(y as u16, row);
    }
    let mut local = threadcam_protocol::Vision::default();
    p.finish(&mut local);
    assert!(!local.teeth.is_empty());
    assert_eq!(over_link.vision, local);
}

#[test]
fn stripe_mode_serves_stripe_points_by_page_identical_to_the_extractor_in_process() {
    // The seed 001 rig's laser stripes (a 1440 x 80 band around them): more points
    // than one page holds, so the client pages.
    let (w, h, px) = common::stripe_band(1440, 230, 80, 3);
    let dev = sim(320, 240, None);
    let mut client = connect(&dev);
    let config = Config {
        mode: threadcam_protocol::Mode::Stripe,
        ..Config::default()
    };
    assert_eq!(client.set_config(config).unwrap(), config);
    let f = client.inject(w, h, PixelFormat::Grey8, &px).unwrap();
    let (summary, points) = common::stripe_in_process(w, h, &px, &config);
    assert_eq!(f.stripe, summary);
    assert_eq!(f.mode, threadcam_protocol::Mode::Stripe);
    assert!(
        usize::from(summary.points) > threadcam_protocol::features::STRIPE_PAGE_LEN,
        "{summary:?}"
    );
    assert!(f.vision.lines.is_empty() && f.vision.teeth.is_empty());
    let got = client.stripe_points(&f).unwrap();
    assert_eq!(
        got, points,
        "points over the link (left) and in process (right)"
    );

    // Another frame id, or after a silhouette frame: refused, typed.
    let stale = client.request(threadcam_protocol::RequestBody::GetStripePoints {
        frame_id: f.frame_id + 7,
        first: 0,
    });
    assert!(
        matches!(
            stale,
            Err(HostError::Device {
                error: DeviceError::NoStripePoints { .. },
                ..
            })
        ),
        "{stale:?}"
    );
    client.set_config(Config::default()).unwrap();
    let g = client.inject(w, h, PixelFormat::Grey8, &px).unwrap();
    assert_eq!(g.stripe, threadcam_protocol::StripeSummary::ZERO);
    let old = client.request(threadcam_protocol::RequestBody::GetStripePoints {
        frame_id: f.frame_id,
        first: 0,
    });
    assert!(
        matches!(
            old,
            Err(HostError::Device {
                error: DeviceError::NoStripePoints { .. },
                ..
            })
        ),
        "{old:?}"
    );
}

#[test]
fn a_mode_change_during_an_injection_applies_to_the_next_frame() {
    use threadcam_protocol::message::{InjectHeader, Pixels, RowSegment};
    use threadcam_protocol::{Mode, RequestBody, ResponseBody};
    let (w, h, px) = common::stripe_band(200, 250, 40, 1);
    let dev = sim(320, 240, None);
    let mut client = connect(&dev);
    let begin = RequestBody::InjectBegin(InjectHeader {
        width: w,
        height: h,
        format: PixelFormat::Grey8,
    });
    assert!(matches!(
        client.request(begin).unwrap(),
        ResponseBody::InjectReady { .. }
    ));
    let stripe = Config {
        mode: Mode::Stripe,
        ..Config::default()
    };
    client.set_config(stripe).unwrap();
    let mut last = None;
    for (row, pixels) in px.chunks(usize::from(w)).enumerate() {
        last = Some(
            client
                .request(RequestBody::InjectRow(RowSegment {
                    row: row as u16,
                    offset: 0,
                    pixels: Pixels(pixels),
                }))
                .unwrap(),
        );
    }
    let Some(ResponseBody::Features(f)) = last else {
        panic!("no features: {last:?}")
    };
    assert_eq!(
        f.mode,
        Mode::Silhouette,
        "the frame began in silhouette mode"
    );
    assert_eq!(f.stripe, threadcam_protocol::StripeSummary::ZERO);
    // The next frame is in stripe mode.
    let g = client.inject(w, h, PixelFormat::Grey8, &px).unwrap();
    assert_eq!(g.mode, Mode::Stripe);
    assert!(g.stripe.points > 100, "{:?}", g.stripe);
}
