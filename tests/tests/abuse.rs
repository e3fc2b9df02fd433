//! Protocol abuse over a real pty: garbage, truncated and corrupt frames, oversize
//! frames, unknown variants, disconnects mid-frame, injected link faults, and hosts
//! that do not follow the protocol. In every case the host gets a clear error or a
//! successful retry, the device stays responsive, and nothing is half applied.

mod common;

use common::{Raw, connect, frame, quick, sim};
use std::time::Duration;
use threadcam_host::{Client, ClientOptions, HostError};
use threadcam_protocol::frame::CRC32;
use threadcam_protocol::message::{PixelFormat, RequestBody, ResponseBody};
use threadcam_protocol::{Config, EVENT_ID, FrameError, PROTOCOL_VERSION, Roi};

const WAIT: Duration = Duration::from_millis(300);

fn link_errors(responses: &[threadcam_protocol::message::Response]) -> Vec<(u32, FrameError)> {
    responses
        .iter()
        .map(|r| match r.body {
            ResponseBody::LinkError(e) => (r.id, e),
            ref other => panic!("expected a link error, got {other:?}"),
        })
        .collect()
}

fn cobs_frame(payload_and_crc: &[u8]) -> Vec<u8> {
    let mut enc = vec![0u8; payload_and_crc.len() + 8];
    let n = cobs::encode(payload_and_crc, &mut enc);
    let mut out = vec![0];
    out.extend(&enc[..n]);
    out.push(0);
    out
}

/// After abuse: a normal client still works and the device counted what happened.
fn still_responsive(
    dev: &threadcam_hil_sim::serve::SimDevice,
) -> threadcam_protocol::message::Stats {
    let mut client = connect(dev);
    assert_eq!(client.get_config().unwrap(), Config::default());
    client.stats().unwrap()
}

#[test]
fn garbage_bytes_are_answered_and_counted() {
    let dev = sim(64, 48, None);
    let mut raw = Raw::open(dev.path());
    raw.write(&[0x13, 0x37, 0xff, 0xfe, 0x00, 0x42, 0x00]);
    let errs = link_errors(&raw.responses(WAIT));
    assert_eq!(errs.len(), 2, "{errs:?}");
    assert!(errs.iter().all(|(id, _)| *id == EVENT_ID));
    drop(raw);
    let s = still_responsive(&dev);
    assert_eq!(s.link.errors(), 2);
}

#[test]
fn truncated_frame_then_a_good_one() {
    let dev = sim(64, 48, None);
    let mut raw = Raw::open(dev.path());
    let good = frame(9, RequestBody::GetStats);
    // Half a frame, then a full one: the full one's leading delimiter ends the half.
    raw.write(&good[..good.len() / 2]);
    raw.write(&good);
    let r = raw.responses(WAIT);
    assert_eq!(r.len(), 2, "{r:?}");
    assert!(matches!(r[0].body, ResponseBody::LinkError(_)));
    assert_eq!(r[1].id, 9);
    assert!(matches!(r[1].body, ResponseBody::Stats(_)));
}

#[test]
fn bad_crc_is_rejected_with_both_crcs() {
    let dev = sim(64, 48, None);
    let mut raw = Raw::open(dev.path());
    let mut p = vec![5u8, 1]; // id 5, GetConfig
    let crc = CRC32.checksum(&p) ^ 0x8000_0000;
    p.extend(crc.to_le_bytes());
    raw.write(&cobs_frame(&p));
    let errs = link_errors(&raw.responses(WAIT));
    assert_eq!(
        errs,
        vec![(
            EVENT_ID,
            FrameError::Crc {
                received: crc,
                computed: crc ^ 0x8000_0000
            }
        )]
    );
}

#[test]
fn oversize_frame_is_dropped_and_the_link_recovers() {
    let dev = sim(64, 48, None);
    let mut raw = Raw::open(dev.path());
    let mut big = vec![0x41u8; 3 * threadcam_protocol::MAX_ENCODED_FRAME_LEN];
    big.push(0);
    raw.write(&big);
    raw.send(3, RequestBody::GetConfig);
    let r = raw.responses(WAIT);
    assert_eq!(r.len(), 2, "{r:?}");
    assert!(matches!(
        r[0].body,
        ResponseBody::LinkError(FrameError::TooLong { .. })
    ));
    assert_eq!(r[1].id, 3);
    assert_eq!(r[1].body, ResponseBody::Config(Config::default()));
}

#[test]
fn unknown_variant_is_told_apart_and_its_id_echoed() {
    let dev = sim(64, 48, None);
    let mut raw = Raw::open(dev.path());
    let mut p = vec![77u8, 120]; // id 77, request tag 120
    p.extend(CRC32.checksum(&p).to_le_bytes());
    raw.write(&cobs_frame(&p));
    let errs = link_errors(&raw.responses(WAIT));
    assert_eq!(
        errs,
        vec![(77, FrameError::UnknownVariant { variant: 120 })]
    );
    drop(raw);
    assert_eq!(still_responsive(&dev).link.unknown_variant, 1);
}

#[test]
fn malformed_config_changes_nothing() {
    let dev = sim(64, 48, None);
    let mut raw = Raw::open(dev.path());
    // SetConfig whose body is cut short: CRC valid, payload not a message.
    let mut c = Config::default();
    c.vision.min_component_area = 99;
    let full = frame(4, RequestBody::SetConfig(c));
    let mut payload = vec![0u8; full.len()];
    let n = cobs::decode(&full[1..full.len() - 1], &mut payload)
        .unwrap()
        .frame_size();
    let cut = &payload[..(n - 4) / 2];
    let mut p = cut.to_vec();
    p.extend(CRC32.checksum(cut).to_le_bytes());
    raw.write(&cobs_frame(&p));
    let errs = link_errors(&raw.responses(WAIT));
    assert_eq!(errs, vec![(4, FrameError::Malformed)]);
    drop(raw);
    let s = still_responsive(&dev); // asserts the default config is still in force
    assert_eq!(s.link.malformed, 1);
}

#[test]
fn disconnect_mid_frame_then_reconnect() {
    let dev = sim(64, 48, None);
    {
        let mut raw = Raw::open(dev.path());
        let f = frame(
            1,
            RequestBody::SetConfig(Config {
                roi: Some(Roi {
                    x: 0,
                    y: 0,
                    width: 32,
                    height: 32,
                }),
                ..Config::default()
            }),
        );
        raw.write(&f[..f.len() - 5]);
    } // port closed with the frame unfinished
    std::thread::sleep(Duration::from_millis(50));
    let s = still_responsive(&dev); // default config: the partial SetConfig did nothing
    assert_eq!(
        s.link.errors(),
        1,
        "the partial frame counts as one bad frame"
    );
}

#[test]
fn injection_interrupted_by_a_disconnect_is_abandoned_by_the_next_session() {
    let dev = sim(64, 48, None);
    {
        let mut raw = Raw::open(dev.path());
        raw.send(
            1,
            RequestBody::InjectBegin(threadcam_protocol::InjectHeader {
                width: 8,
                height: 4,
                format: PixelFormat::Grey8,
            }),
        );
        raw.send(
            2,
            RequestBody::InjectRow(threadcam_protocol::RowSegment {
                row: 0,
                offset: 0,
                pixels: threadcam_protocol::Pixels(&[1; 8]),
            }),
        );
        assert_eq!(raw.responses(WAIT).len(), 2);
    }
    // The new session's Hello abandons the frame the dead one left open (issue 18):
    // sensor captures work at once ...
    let mut client = connect(&dev);
    client.capture().unwrap();
    let s = client.stats().unwrap();
    assert_eq!((s.injections_abandoned, s.frames_injected), (1, 0));
    // ... and a new injection starts at row 0.
    let f = client.inject(8, 4, PixelFormat::Grey8, &[200; 32]).unwrap();
    assert_eq!((f.stats.min, f.stats.max, f.stats.pixels), (200, 200, 32));
    let s = client.stats().unwrap();
    assert_eq!((s.injections_abandoned, s.frames_injected), (1, 1));
    client.capture().unwrap();
}

#[test]
fn faults_on_the_link_are_survived_by_retries() {
    let dev = sim(64, 48, Some("drop=0.002,flip=0.002,seed=11"));
    // Longer per-attempt timeouts than quick(): on a loaded machine (parallel builds)
    // seven 300 ms attempts of one request could all expire and fail the test for a
    // reason that has nothing to do with the faults. A lost frame still costs a resend.
    let patient = ClientOptions {
        timeout: Duration::from_millis(1000),
        retries: 8,
        ..quick()
    };
    let mut client = Client::connect(dev.path(), patient).expect("handshake through faults");
    let mut c = Config::default();
    for i in 0..40u16 {
        c.vision.min_component_area = 10 + i;
        assert_eq!(client.set_config(c).unwrap(), c);
        assert_eq!(client.get_config().unwrap(), c);
    }
    // A 2000 x 20 frame: 40 row segments of ~2 KB, each crossing the faulty link.
    let pixels: Vec<u8> = (0..40_000).map(|i| (i % 200) as u8 + 20).collect();
    let f = client
        .inject(2000, 20, PixelFormat::Grey8, &pixels)
        .unwrap();
    assert_eq!(
        (f.stats.min, f.stats.max, f.stats.pixels),
        (20, 219, 40_000)
    );
    let s = client.stats().unwrap();
    assert_eq!(s.frames_injected, 1, "every row exactly once: {s:?}");
    assert_eq!(s.injections_abandoned, 0);
    assert!(client.retries_used() > 0, "the faults must have bitten");
    let report = dev.stop();
    assert!(report.faults.0 + report.faults.1 > 0);
    eprintln!(
        "faults: {:?}; host resends {}; device repeats {}, link errors {}",
        report.faults,
        client.retries_used(),
        s.repeats,
        s.link.errors()
    );
}

#[test]
fn a_dead_link_gives_a_timeout_not_a_hang() {
    let dev = sim(64, 48, Some("drop=1,seed=1"));
    let t = std::time::Instant::now();
    match Client::connect(dev.path(), quick()) {
        Err(HostError::Timeout {
            request: "Hello",
            attempts: 7,
            ..
        }) => {}
        other => panic!("expected a timeout, got {:?}", other.map(|_| ())),
    }
    assert!(t.elapsed() < Duration::from_secs(5));
}

#[test]
fn missing_and_busy_ports_are_reported_as_such() {
    match Client::connect("/dev/threadcam-no-such-port", quick()) {
        Err(e @ HostError::PortMissing { .. }) => assert!(e.is_bad_input()),
        other => panic!("{:?}", other.map(|_| ())),
    }
    let dev = sim(64, 48, None);
    let _first = connect(&dev);
    match Client::connect(dev.path(), quick()) {
        Err(HostError::PortBusy { .. }) => {}
        other => panic!("expected busy, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn wrong_protocol_version_is_refused_on_both_sides() {
    // Device side: a Hello of another version gets a typed error.
    let dev = sim(64, 48, None);
    let mut raw = Raw::open(dev.path());
    raw.send(
        3,
        RequestBody::Hello {
            protocol_version: PROTOCOL_VERSION + 1,
        },
    );
    let r = raw.responses(WAIT);
    assert_eq!(
        r[0].body,
        ResponseBody::Error(threadcam_protocol::DeviceError::UnsupportedVersion {
            device: PROTOCOL_VERSION,
            requested: PROTOCOL_VERSION + 1
        })
    );
    // Host side: see `fake_device.rs` for a device that claims another version.
}
