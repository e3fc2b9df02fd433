//! The firmware on a real Cortex-M4F image: the board crate `firmware/boards/mps2-an386`
//! built for `thumbv7em-none-eabihf`, booted under `qemu-system-arm -machine
//! mps2-an386`, its UART0 on a pty that the host's `Client` opens like any serial port.
//!
//! ```text
//!  Client ──► /dev/pts/N ══ QEMU chardev ══ CMSDK UART0 ──► Device (ARM code)
//!  Client ──► /dev/pts/M ══ threadcam-sim (same Device, x86) ◄── the reference
//!  test  ◄── QEMU stdio ══ CMSDK UART1: console (memory layout, benchmarks, stack)
//! ```
//!
//! QEMU runs with `-icount shift=0`: every instruction is 1 ns of virtual time, so the
//! SysTick figures on the console count instructions (40 per tick at 25 MHz, checked
//! by a calibration loop), independent of the host's speed. They are not Cortex-M4
//! cycles.
//!
//! Skips, with a loud `#### SKIP` line, when `qemu-system-arm` or the
//! `thumbv7em-none-eabihf` target is not installed. Every wait is bounded. Set
//! `THREADCAM_BOARD_ELF` to use a prebuilt image instead of building it.

#[path = "common/qemu.rs"]
mod board;
mod common;

use board::{BOARD, Qemu, boot, field, one_at_a_time};
use common::{Raw, frame};
use std::time::{Duration, Instant};
use threadcam_firmware::FrameSource as _;
use threadcam_firmware::device::DevicePipeline;
use threadcam_hil_sim::render::{Scene, render};
use threadcam_hil_sim::sensor::{SimScene, SimSensor};
use threadcam_host::{Client, ClientOptions, HostError};
use threadcam_protocol::frame::CRC32;
use threadcam_protocol::message::{PixelFormat, RequestBody, ResponseBody, Stats};
use threadcam_protocol::{
    AxisMode, Config, ConfigError, DeviceError, EVENT_ID, Features, FrameError, FrameSource,
    MAX_ENCODED_FRAME_LEN, PROTOCOL_VERSION, Roi, ThresholdMode, Vision,
};

/// The board's test-card sensor (firmware/boards/mps2-an386/src/sensor.rs).
const SENSOR: (u16, u16) = (320, 240);

/// Budgets of issue 6 for the image (the target part: STM32F4-class).
const FLASH_BUDGET: u64 = 256 * 1024;
const RAM_BUDGET: u64 = 192 * 1024;
/// Instructions per pixel for the whole streaming vision pipeline (`push_row`:
/// smoothing, edge points, labelling), measured on [`PIPELINE_WINDOW`].
const INSNS_PER_PIXEL_BUDGET: f64 = 30.0;
/// The window of the seed's sucker rod the pipeline is timed on: at the seed's scale,
/// as wide as the link affords (a 5480 px frame would take minutes to inject).
const PIPELINE_WINDOW: (u16, u16) = (1400, 176);
/// Regression guard for the whole answer to an `InjectRow` (COBS, CRC-32, postcard,
/// row copy, frame statistics, `RowAck`), instructions per pixel.
const ROW_ANSWER_INSNS_PER_PIXEL_GUARD: f64 = 45.0;
/// SysTick runs at 25 MHz; under `-icount shift=0` that is 40 instructions a tick.
const INSNS_PER_TICK: f64 = 40.0;

/// Windows of the seed's scene injected for bit-identity: the upper profile, two or
/// three teeth. The link to QEMU moves about 15-30 KiB/s: every pixel costs time.
const ROD_WINDOW: (u16, u16) = (480, 176);
/// The ROI of the second configuration: inside the board's 320 x 240 sensor (a ROI
/// must fit the sensor) and around the tooth at column 150 (or 170.6) of a window.
const ROD_ROI: Roi = Roi {
    x: 40,
    y: 8,
    width: 280,
    height: 160,
};

impl Qemu {
    fn connect(&self) -> Client {
        Client::connect(&self.pty, options()).expect("handshake with the MCU image")
    }
}

fn options() -> ClientOptions {
    ClientOptions {
        // QEMU polls a pty nobody has open once a second: a fresh connection's first
        // answer can take that long.
        timeout: Duration::from_millis(3000),
        capture_timeout: Duration::from_secs(10),
        retries: 4,
        ..ClientOptions::default()
    }
}

// --- frames ---------------------------------------------------------------------

struct TestFrame {
    width: u16,
    height: u16,
    format: PixelFormat,
    pixels: Vec<u8>,
}

fn grey_pattern(width: u16, height: u16) -> TestFrame {
    let mut pixels = vec![];
    for y in 0..u32::from(height) {
        for x in 0..u32::from(width) {
            pixels.push(((x * 5 + y * 3) ^ (x * y)) as u8);
        }
    }
    TestFrame {
        width,
        height,
        format: PixelFormat::Grey8,
        pixels,
    }
}

fn rgb_pattern(width: u16, height: u16) -> TestFrame {
    let mut pixels = vec![];
    for y in 0..u32::from(height) {
        for x in 0..u32::from(width) {
            pixels.extend([(x * 6) as u8, (y * 8) as u8, ((x + y) * 3) as u8]);
        }
    }
    TestFrame {
        width,
        height,
        format: PixelFormat::Rgb8,
        pixels,
    }
}

/// A frame rendered by the simulator's thread scene (backlit V thread, seeded noise).
fn rendered(width: u16, height: u16, seed: u64) -> TestFrame {
    let mut scene = SimScene::for_sensor(width, height);
    scene.seed = seed;
    let mut sensor = SimSensor::new(scene);
    sensor.begin_frame().unwrap();
    let mut pixels = vec![0u8; usize::from(width) * usize::from(height)];
    for row in pixels.chunks_exact_mut(usize::from(width)) {
        sensor.read_row(row).unwrap();
    }
    TestFrame {
        width,
        height,
        format: PixelFormat::Grey8,
        pixels,
    }
}

/// A `width` x `height` window of the synthetic camera's default scene, the seed's
/// 1-1/16in 10 TPI sucker rod at 0.0119 mm/px (pitch 213 px, thread height 131 px):
/// the upper profile across the middle rows, the apex of an upper tooth at column
/// `apex_x` (the others every pitch from it).
fn rod_window(width: u16, height: u16, apex_x: f64, seed: u64) -> TestFrame {
    let mut scene = Scene::default();
    scene.camera.width = u32::from(width);
    scene.camera.height = u32::from(height);
    // The world origin is on the axis; upper tooth 0 has its crest centred at world
    // x = 0 (phase 0). Mean radius of the profile below the middle row.
    let mean_radius_px =
        0.25 * (scene.thread.major_mm + scene.thread.minor_mm) / scene.camera.mm_per_px;
    scene.camera.centre_px = Some([apex_x, 0.5 * (f64::from(height) - 1.0) + mean_radius_px]);
    scene.seed = seed;
    let (img, truth) = render(&scene).unwrap();
    assert!(
        truth.teeth.iter().any(|t| t.complete),
        "no complete tooth in the {width}x{height} window"
    );
    TestFrame {
        width,
        height,
        format: PixelFormat::Grey8,
        pixels: img.into_raw(),
    }
}

/// What the firmware's pipeline finds in a grey frame under `config`, run in process.
fn in_process(f: &TestFrame, config: &Config) -> Vision {
    assert_eq!(f.format, PixelFormat::Grey8);
    let mut p: Box<DevicePipeline> = Box::new(DevicePipeline::new());
    let roi = config.roi.unwrap_or(Roi {
        x: 0,
        y: 0,
        width: f.width,
        height: f.height,
    });
    p.begin(config, roi).unwrap();
    for (y, row) in f.pixels.chunks(usize::from(f.width)).enumerate() {
        p.push_row(y as u16, row);
    }
    let mut v = Vision::default();
    let mut stripe = threadcam_protocol::StripeSummary::ZERO;
    p.finish(&mut v, &mut stripe);
    v
}

fn inject(client: &mut Client, f: &TestFrame) -> Features {
    client
        .inject(f.width, f.height, f.format, &f.pixels)
        .unwrap_or_else(|e| panic!("inject {}x{}: {e}", f.width, f.height))
}

/// The same requests, in the same order, for both devices: the features of every
/// injected frame under several configurations.
fn session(client: &mut Client) -> Vec<Features> {
    let grey = grey_pattern(64, 48);
    let thread = rendered(160, 120, 7);
    let rgb = rgb_pattern(40, 30);
    let mut out = vec![inject(client, &grey), inject(client, &thread)];

    let mut c = Config::default();
    // Fits every frame of the session (the smallest is 40 x 30).
    c.roi = Some(Roi {
        x: 4,
        y: 2,
        width: 32,
        height: 24,
    });
    c.threshold = ThresholdMode::Fixed { level: 100 };
    client.set_config(c).unwrap();
    out.push(inject(client, &grey));
    out.push(inject(client, &rgb));

    c.roi = None;
    c.threshold = ThresholdMode::LocalMidpoint;
    client.set_config(c).unwrap();
    out.push(inject(client, &thread));
    out.push(inject(client, &rendered(160, 120, 8)));

    client.set_config(Config::default()).unwrap();
    out.push(inject(client, &rgb));
    out
}

// --- tests ----------------------------------------------------------------------

#[test]
fn handshake_and_configuration_round_trip_on_the_mcu() {
    let _one = one_at_a_time();
    let Some(qemu) = boot() else { return };
    let mut client = qemu.connect();
    let info = *client.info();
    assert_eq!(info.board_name(), BOARD);
    assert_eq!(info.protocol_version, PROTOCOL_VERSION);
    assert_eq!((info.sensor_width, info.sensor_height), SENSOR);
    assert_eq!(
        info.capacities.max_frame_len as usize,
        MAX_ENCODED_FRAME_LEN
    );
    assert_eq!(
        info.capacities.max_width as usize,
        threadcam_firmware::MAX_FRAME_WIDTH
    );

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
    bad.vision.max_tilt_mdeg = 50_000;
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
        "rejected config not applied"
    );
    assert_eq!(client.stats().unwrap().configs_rejected, 1);

    // A second session on the same device: the handshake again, state kept.
    drop(client);
    let mut again = qemu.connect();
    assert_eq!(again.get_config().unwrap(), c);
}

#[test]
fn injected_frames_give_features_bit_identical_to_the_simulator() {
    let _one = one_at_a_time();
    let Some(qemu) = boot() else { return };
    let sim = common::sim(SENSOR.0, SENSOR.1, None);
    let mut reference = Client::connect(sim.path(), options()).unwrap();
    let mut mcu = qemu.connect();

    let expected = session(&mut reference);
    let got = session(&mut mcu);
    assert_eq!(got.len(), expected.len());
    for (i, (g, e)) in got.iter().zip(&expected).enumerate() {
        assert_eq!(g, e, "frame {i}: MCU (left) and simulator (right) differ");
    }
    assert!(got.iter().all(|f| f.source == FrameSource::Injected));

    // The synthetic camera's sucker rod, frames with teeth: two windows, each under
    // the default configuration and under a horizontal axis with a ROI. Every
    // `Features`, the vision results included, as the simulator's; every frame has
    // teeth (and the same as the pipeline run in process).
    let t = Instant::now();
    let windows = [
        rod_window(ROD_WINDOW.0, ROD_WINDOW.1, 150.0, 11),
        rod_window(ROD_WINDOW.0, ROD_WINDOW.1, 170.6, 12),
    ];
    let mut horizontal_roi = Config::default();
    horizontal_roi.axis = AxisMode::Horizontal;
    horizontal_roi.roi = Some(ROD_ROI);
    let mut bytes = 0;
    for config in [Config::default(), horizontal_roi] {
        assert_eq!(reference.set_config(config).unwrap(), config);
        assert_eq!(mcu.set_config(config).unwrap(), config);
        for (i, w) in windows.iter().enumerate() {
            let (g, e) = (inject(&mut mcu, w), inject(&mut reference, w));
            bytes += w.pixels.len();
            assert_eq!(
                g, e,
                "rod window {i}, {config:?}: MCU (left) and simulator (right) differ"
            );
            assert!(
                !g.vision.teeth.is_empty() && !g.vision.counters.overflowed(),
                "rod window {i}, {config:?}: no teeth: {:?}",
                g.vision
            );
            assert_eq!(
                g.vision,
                in_process(w, &config),
                "rod window {i}, {config:?}"
            );
            println!(
                "rod window {i} ({}x{}), axis {:?}, roi {:?}: {} teeth, {} lines, identical",
                w.width,
                w.height,
                config.axis,
                config.roi,
                g.vision.teeth.len(),
                g.vision.lines.len()
            );
        }
    }
    let elapsed = t.elapsed();
    println!(
        "rod windows: {bytes} B injected into each device in {elapsed:?} ({:.1} KiB/s to the MCU and the simulator)",
        bytes as f64 / 1024.0 / elapsed.as_secs_f64()
    );

    let (s_mcu, s_sim) = (mcu.stats().unwrap(), reference.stats().unwrap());
    let counts = |s: &Stats| {
        (
            s.frames_processed,
            s.frames_injected,
            s.injections_abandoned,
            s.errors,
            s.configs_rejected,
        )
    };
    assert_eq!(counts(&s_mcu), counts(&s_sim));
    assert_eq!(s_mcu.link.errors(), 0, "{:?}", s_mcu.link);
    assert_eq!(mcu.retries_used(), 0, "the link to QEMU lost nothing");
}

#[test]
fn stripe_mode_on_the_mcu_matches_the_simulator_and_switches_back() {
    let _one = one_at_a_time();
    let Some(qemu) = boot() else { return };
    let sim = common::sim(SENSOR.0, SENSOR.1, None);
    let mut reference = Client::connect(sim.path(), options()).unwrap();
    let mut mcu = qemu.connect();
    // A 480 x 56 band of the seed 001 rig's frame through the laser stripe.
    let (w, h, px) = common::stripe_band(480, 245, 56, 5);
    let stripe = Config {
        mode: threadcam_protocol::Mode::Stripe,
        ..Config::default()
    };
    for c in [&mut mcu, &mut reference] {
        assert_eq!(c.set_config(stripe).unwrap(), stripe);
    }
    let frame = TestFrame {
        width: w,
        height: h,
        format: PixelFormat::Grey8,
        pixels: px,
    };
    let (g, e) = (inject(&mut mcu, &frame), inject(&mut reference, &frame));
    assert_eq!(
        g, e,
        "stripe features: MCU (left) and simulator (right) differ"
    );
    let (summary, points) = common::stripe_in_process(w, h, &frame.pixels, &stripe);
    assert_eq!(g.stripe, summary);
    assert!(points.len() > 400, "{summary:?}");
    let (pg, pe) = (
        mcu.stripe_points(&g).unwrap(),
        reference.stripe_points(&e).unwrap(),
    );
    assert_eq!(
        pg, points,
        "MCU stripe points differ from the extractor in process"
    );
    assert_eq!(pe, points);
    println!(
        "stripe band {w}x{h}: {} points, identical on the MCU",
        points.len()
    );
    // The engine's mode switch writes the idle state in place, relying on it being
    // all zero bits: as the board's static engine shows by living in `.bss`.
    let memory = qemu
        .console
        .iter()
        .find(|l| l.starts_with("memory:"))
        .expect("the boot banner reports the memory map");
    assert_eq!(field(memory, "data"), 0, "{memory}");

    // Back to silhouette mode in place: a rod window gives the simulator's features.
    let rod = rod_window(ROD_WINDOW.0, ROD_WINDOW.1, 150.0, 11);
    for c in [&mut mcu, &mut reference] {
        c.set_config(Config::default()).unwrap();
    }
    let (g, e) = (inject(&mut mcu, &rod), inject(&mut reference, &rod));
    assert_eq!(g, e);
    assert!(!g.vision.teeth.is_empty());
    assert_eq!(g.vision, in_process(&rod, &Config::default()));
    assert_eq!(mcu.retries_used(), 0, "the link to QEMU lost nothing");
}

#[test]
fn sensor_capture_flashes_the_strobe_led() {
    let _one = one_at_a_time();
    let Some(mut qemu) = boot() else { return };
    let mut client = qemu.connect();
    let f = client.capture().unwrap();
    assert_eq!(f.source, FrameSource::Sensor);
    assert_eq!((f.width, f.height), SENSOR);
    // The test card: background 200, rod 30.
    assert_eq!((f.stats.min, f.stats.max), (30, 200), "{:?}", f.stats);
    assert_eq!(client.stats().unwrap().frames_from_sensor, 1);
    let report = qemu
        .latest("report:", Duration::from_millis(1500))
        .expect("a console report");
    assert_eq!(field(&report, "strobe_flashes"), 1, "{report}");
}

#[test]
fn protocol_abuse_against_the_mcu_build() {
    let _one = one_at_a_time();
    let Some(qemu) = boot() else { return };
    // Each step waits for the answers it expects (up to `limit`: QEMU on a loaded
    // machine is slow), then `settle` more for any it does not.
    let (limit, settle) = (Duration::from_secs(20), Duration::from_millis(300));
    let mut raw = Raw::open(&qemu.pty);
    // QEMU notices a newly opened pty within a second (it polls while no one has it
    // open): one round trip first, so the fixed waits below start on a live link.
    raw.send(1, RequestBody::GetStats);
    let deadline = Instant::now() + Duration::from_secs(5);
    while raw.responses(Duration::from_millis(100)).is_empty() {
        assert!(Instant::now() < deadline, "no answer from the MCU image");
    }

    // Garbage: two frames that are not frames.
    raw.write(&[0x13, 0x37, 0xff, 0xfe, 0x00, 0x42, 0x00]);
    let r = raw.responses_n(2, limit, settle);
    assert_eq!(r.len(), 2, "{r:?}");
    assert!(
        r.iter()
            .all(|r| r.id == EVENT_ID && matches!(r.body, ResponseBody::LinkError(_)))
    );

    // A bad CRC: rejected with both CRCs.
    let mut p = vec![5u8, 1]; // id 5, GetConfig
    let crc = CRC32.checksum(&p) ^ 0x8000_0000;
    p.extend(crc.to_le_bytes());
    let mut enc = vec![0u8; p.len() + 8];
    let n = cobs::encode(&p, &mut enc);
    let mut bad = vec![0];
    bad.extend(&enc[..n]);
    bad.push(0);
    raw.write(&bad);
    let r = raw.responses_n(1, limit, settle);
    assert_eq!(r.len(), 1, "{r:?}");
    assert_eq!(
        r[0].body,
        ResponseBody::LinkError(FrameError::Crc {
            received: crc,
            computed: crc ^ 0x8000_0000
        })
    );

    // Oversize, then a good frame: dropped, counted, and the link recovers.
    let mut big = vec![0x41u8; 3 * MAX_ENCODED_FRAME_LEN];
    big.push(0);
    raw.write(&big);
    raw.send(3, RequestBody::GetConfig);
    // 12 KiB through the one-byte UART: about half a second under QEMU.
    let r = raw.responses_n(2, limit, settle);
    assert_eq!(r.len(), 2, "{r:?}");
    assert!(matches!(
        r[0].body,
        ResponseBody::LinkError(FrameError::TooLong { .. })
    ));
    assert_eq!(
        (r[1].id, r[1].body.clone()),
        (3, ResponseBody::Config(Config::default()))
    );

    // Unknown request variant: told apart, id echoed.
    let mut p = vec![77u8, 120];
    p.extend(CRC32.checksum(&p).to_le_bytes());
    let mut enc = vec![0u8; p.len() + 8];
    let n = cobs::encode(&p, &mut enc);
    let mut unknown = vec![0];
    unknown.extend(&enc[..n]);
    unknown.push(0);
    raw.write(&unknown);
    let r = raw.responses_n(1, limit, settle);
    assert_eq!(r.len(), 1, "{r:?}");
    assert_eq!(
        (r[0].id, r[0].body.clone()),
        (
            77,
            ResponseBody::LinkError(FrameError::UnknownVariant { variant: 120 })
        )
    );

    // Half a frame, then a whole one: the half is dropped, the whole one answered.
    let good = frame(9, RequestBody::GetStats);
    raw.write(&good[..good.len() / 2]);
    raw.write(&good);
    let r = raw.responses_n(2, limit, settle);
    assert_eq!(r.len(), 2, "{r:?}");
    assert!(matches!(r[1].body, ResponseBody::Stats(_)) && r[1].id == 9);

    // A row before any InjectBegin: a typed error, nothing else changes.
    raw.send(
        10,
        RequestBody::InjectRow(threadcam_protocol::message::RowSegment {
            row: 0,
            offset: 0,
            pixels: threadcam_protocol::message::Pixels(&[1, 2, 3]),
        }),
    );
    let r = raw.responses_n(1, limit, settle);
    assert_eq!(
        r.iter().map(|r| (r.id, r.body.clone())).collect::<Vec<_>>(),
        vec![(10, ResponseBody::Error(DeviceError::NotInjecting))]
    );
    drop(raw);

    // Still responsive, and every abuse was counted.
    let mut client = qemu.connect();
    assert_eq!(client.get_config().unwrap(), Config::default());
    let s = client.stats().unwrap();
    assert_eq!(s.link.crc, 1, "{:?}", s.link);
    assert_eq!(s.link.too_long, 1, "{:?}", s.link);
    assert_eq!(s.link.unknown_variant, 1, "{:?}", s.link);
    assert!(s.link.errors() >= 5, "{:?}", s.link);
}

#[test]
fn a_long_run_of_injected_frames_does_not_drift_or_leak() {
    const FRAMES: usize = 300;
    let _one = one_at_a_time();
    let Some(mut qemu) = boot() else { return };
    let mut client = qemu.connect();
    let f = grey_pattern(24, 6);
    let first = inject(&mut client, &f);
    let early = qemu
        .latest("report:", Duration::from_millis(1000))
        .expect("a console report");
    let t = Instant::now();
    for i in 1..FRAMES {
        let last = inject(&mut client, &f);
        assert_eq!(last.frame_id, first.frame_id + i as u32);
        assert_eq!(
            Features {
                frame_id: first.frame_id,
                ..last
            },
            first,
            "frame {i} differs from the first"
        );
    }
    let elapsed = t.elapsed();
    let s = client.stats().unwrap();
    assert_eq!(s.frames_injected as usize, FRAMES);
    assert_eq!(
        (s.errors, s.injections_abandoned, s.link.errors()),
        (0, 0, 0)
    );
    // Hello, 7 requests a frame, and this GetStats.
    assert_eq!(s.requests as usize, 2 + FRAMES * 7, "{s:?}");
    assert_eq!(client.retries_used(), 0);
    let late = qemu
        .latest("report:", Duration::from_millis(1000))
        .expect("a console report");
    assert_eq!(
        field(&late, "stack_high_water"),
        field(&early, "stack_high_water"),
        "the stack grew during the run: {early} -> {late}"
    );
    assert_eq!(field(&late, "uart_overruns"), 0);
    println!(
        "long run: {FRAMES} frames of 24x6 in {elapsed:?} ({:.1} ms per frame, 7 requests each)",
        elapsed.as_secs_f64() * 1e3 / FRAMES as f64
    );
}

/// The board's `pipeline:` console line (`firmware/boards/mps2-an386/src/pipetime.rs`)
/// for the next frame injected to its end with `rows` + 1 rows.
fn pipeline_times(qemu: &mut Qemu, rows: u64) -> String {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let line = qemu.wait_for("pipeline:", left);
        if field(&line, "rows") == rows {
            return line;
        }
    }
}

#[test]
fn budgets_flash_ram_and_instructions_per_pixel() {
    let _one = one_at_a_time();
    let Some(mut qemu) = boot() else { return };
    // Work the device a little (the deepest paths: handshake, config, injection of
    // the widest row the protocol takes in one segment, and a sensor capture).
    let mut client = qemu.connect();
    // Rows of the protocol's largest segment, all alike: the first row is the
    // longest request (the device keeps the first of the longest), answered with a
    // RowAck, so its time is one row's work without the end-of-frame statistics.
    let wide = TestFrame {
        width: 4096,
        height: 3,
        format: PixelFormat::Grey8,
        pixels: (0..3 * 4096u32).map(|i| (i % 4096 * 37) as u8).collect(),
    };
    inject(&mut client, &wide);
    inject(&mut client, &rendered(160, 120, 3));
    client.capture().unwrap();

    // The vision pipeline's `push_row`, timed by the board around each call (see
    // pipetime.rs): each interval is `push_row` plus a constant tail (the RowAck's
    // encoding), and the tail alone is the interval of a row outside the ROI, the
    // shortest of a frame with such rows (here rows 32..39 of a 128 x 40 frame).
    let mut c = Config::default();
    c.roi = Some(Roi {
        x: 0,
        y: 0,
        width: 128,
        height: 32,
    });
    client.set_config(c).unwrap();
    inject(&mut client, &grey_pattern(128, 40));
    let tail = pipeline_times(&mut qemu, 39);
    client.set_config(Config::default()).unwrap();
    // The seed's sucker rod at its scale, the widest window the link affords: its
    // upper profile (flank rows) across the middle.
    let rod = rod_window(PIPELINE_WINDOW.0, PIPELINE_WINDOW.1, 300.0, 21);
    let t = Instant::now();
    let f = inject(&mut client, &rod);
    let rod_link = t.elapsed();
    let times = pipeline_times(&mut qemu, u64::from(rod.height) - 1);
    assert_eq!(f.vision, in_process(&rod, &Config::default()));
    assert!(!f.vision.teeth.is_empty(), "{:?}", f.vision);
    drop(client);
    let report = qemu
        .latest("report:", Duration::from_millis(1500))
        .expect("a console report");

    let mem = qemu.latest("memory:", Duration::ZERO).unwrap();
    let calib = qemu.latest("bench calib:", Duration::ZERO).unwrap();
    let row = qemu.latest("bench row:", Duration::ZERO).unwrap();
    let boot = qemu.latest("boot stack:", Duration::ZERO).unwrap();

    let flash = field(&mem, "flash");
    let static_ram = field(&mem, "static_ram");
    // Each stage painted afresh: the boot benchmarks, building the device, the
    // device at work. The image needs the deepest.
    let (bench_stack, init_stack) = (field(&boot, "bench"), field(&boot, "init"));
    let device_stack = field(&report, "stack_high_water");
    let stack = bench_stack.max(init_stack).max(device_stack);
    assert!(
        stack < field(&mem, "stack_region"),
        "the stack overflowed into the statics: {boot} {report} {mem}"
    );
    let insns_per_tick = field(&calib, "insns") as f64 / field(&calib, "ticks") as f64;
    let pixels = field(&row, "width") * field(&row, "rows");
    let stats_insns_per_px = field(&row, "ticks") as f64 * insns_per_tick / pixels as f64;
    let busiest = field(&report, "busiest_poll_ticks") as f64 * insns_per_tick;
    // The largest request is row 0 of the 4096-px frame injected above.
    let request_bytes = field(&report, "largest_request_bytes");
    assert!(request_bytes > 4096, "{report}");
    let row_insns = field(&report, "largest_request_ticks") as f64 * insns_per_tick;
    let row_insns_per_px = row_insns / 4096.0;

    // Rows 0..height-1 of the rod window (the last row's interval has the end of
    // the frame in it), less the tail of each.
    let rows = field(&times, "rows");
    let tail_ticks = field(&tail, "min_row_ticks");
    let push_ticks = field(&times, "row_ticks") - rows * tail_ticks;
    let rod_px = rows * u64::from(rod.width);
    let pipeline_insns_per_px = push_ticks as f64 * insns_per_tick / rod_px as f64;
    let slowest_row = field(&times, "max_row_ticks").saturating_sub(tail_ticks) as f64
        * insns_per_tick
        / f64::from(rod.width);
    let finish_insns = field(&times, "finish_ticks") as f64 * insns_per_tick;
    println!("{mem}\n{calib}\n{row}\n{boot}\n{report}\n{tail}\n{times}");
    println!(
        "budgets: flash {flash} B of {FLASH_BUDGET}; RAM {static_ram} B static + {stack} B \
         stack (boot benchmarks {bench_stack}, device construction {init_stack}, device \
         {device_stack}) = {} B of {RAM_BUDGET}; frame statistics {stats_insns_per_px:.2} insns/px; \
         busiest request {busiest:.0} insns; a 4096 px InjectRow ({request_bytes} B \
         frame) answered in {row_insns:.0} insns = {row_insns_per_px:.2} insns/px (link \
         decoding included); {insns_per_tick:.3} insns/tick",
        static_ram + stack
    );
    println!(
        "vision pipeline on the rod window {}x{} ({} teeth, {} lines; {:.1} s on the link): \
         push_row {pipeline_insns_per_px:.2} insns/px over {rows} rows (slowest row \
         {slowest_row:.1} insns/px; a RowAck tail of {} insns taken off each row), \
         finish + Features answer {finish_insns:.0} insns a frame; with the frame \
         statistics {:.2} insns/px",
        rod.width,
        rod.height,
        f.vision.teeth.len(),
        f.vision.lines.len(),
        rod_link.as_secs_f64(),
        tail_ticks as f64 * insns_per_tick,
        pipeline_insns_per_px + stats_insns_per_px
    );

    assert!(
        (insns_per_tick - INSNS_PER_TICK).abs() < 0.1,
        "QEMU not in -icount shift=0 mode? {insns_per_tick} insns/tick"
    );
    assert!(flash <= FLASH_BUDGET, "flash {flash} B > {FLASH_BUDGET} B");
    assert!(
        static_ram + stack <= RAM_BUDGET,
        "RAM {static_ram} + {stack} B > {RAM_BUDGET} B"
    );
    // Issue 6's target: 29.76 insns/px measured on the 1400 x 176 rod window (down
    // from 90.0; the figure jitters by about 0.03 between builds).
    assert!(
        pipeline_insns_per_px <= INSNS_PER_PIXEL_BUDGET,
        "#### INSTRUCTIONS PER PIXEL BUDGET BROKEN: the vision pipeline takes \
         {pipeline_insns_per_px:.2} insns/px > {INSNS_PER_PIXEL_BUDGET}"
    );
    // Not a budget of the issue but a guard: the whole answer to a row, link
    // decoding included.
    assert!(
        row_insns_per_px <= ROW_ANSWER_INSNS_PER_PIXEL_GUARD,
        "answering a 4096 px row takes {row_insns_per_px:.2} insns/px"
    );
}
