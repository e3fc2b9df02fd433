//! The host against a scripted fake device on a pty: a device of another protocol
//! version, and a device that answers with an error code.

use serialport::{SerialPort, TTYPort};
use std::io::{Read, Write};
use std::time::Duration;
use threadcam_host::{Client, ClientOptions, HostError};
use threadcam_protocol::frame::{FeedResult, FrameDecoder};
use threadcam_protocol::message::{Capacities, FirmwareVersion, Info, Response, ResponseBody};
use threadcam_protocol::*;

/// Serves `answer` to every request on the master side of a new pty; returns the
/// slave path.
fn fake(
    answer: fn(&Request<'_>) -> ResponseBody,
) -> (std::path::PathBuf, std::thread::JoinHandle<()>) {
    let (mut master, slave) = TTYPort::pair().unwrap();
    master.set_timeout(Duration::from_millis(50)).unwrap();
    let path = slave.name().unwrap().into();
    let t = std::thread::spawn(move || {
        let _slave = slave;
        let mut dec = Box::new(FrameDecoder::<MAX_ENCODED_FRAME_LEN>::new());
        let mut buf = [0u8; 256];
        let mut out = vec![0u8; MAX_ENCODED_FRAME_LEN];
        let start = std::time::Instant::now();
        while start.elapsed() < Duration::from_secs(3) {
            let Ok(n) = master.read(&mut buf) else {
                continue;
            };
            let mut input = &buf[..n];
            while let FeedResult::Frame { rest } | FeedResult::Error { rest, .. } = dec.feed(input)
            {
                input = rest;
                if let Ok(req) = decode_request(dec.payload()) {
                    let body = answer(&req);
                    let k = encode_response(&Response { id: req.id, body }, &mut out).unwrap();
                    master.write_all(&out[..k]).unwrap();
                }
            }
        }
    });
    (path, t)
}

fn info(version: u16) -> Info {
    Info {
        protocol_version: version,
        firmware_version: FirmwareVersion {
            major: 9,
            minor: 0,
            patch: 0,
        },
        board: Info::pack_board_name("fake"),
        sensor_width: 100,
        sensor_height: 100,
        capacities: Capacities {
            max_frame_len: 100,
            max_row_segment: 64,
            max_width: 100,
            max_height: 100,
        },
    }
}

fn quick() -> ClientOptions {
    ClientOptions {
        timeout: Duration::from_millis(300),
        retries: 1,
        ..ClientOptions::default()
    }
}

#[test]
fn host_refuses_a_device_of_another_protocol_version() {
    let (path, _t) = fake(|_| ResponseBody::Info(info(PROTOCOL_VERSION + 1)));
    match Client::connect(&path, quick()) {
        Err(e @ HostError::ProtocolVersion { .. }) => {
            assert_eq!(
                e.to_string(),
                format!(
                    "device speaks protocol version {}, this host speaks {}",
                    PROTOCOL_VERSION + 1,
                    PROTOCOL_VERSION
                )
            );
        }
        other => panic!("{:?}", other.map(|_| ())),
    }
}

#[test]
fn device_errors_carry_their_code() {
    let (path, _t) = fake(|req| match req.body {
        message::RequestBody::Hello { .. } => ResponseBody::Info(info(PROTOCOL_VERSION)),
        _ => ResponseBody::Error(DeviceError::SensorFault),
    });
    let mut client = Client::connect(&path, quick()).unwrap();
    let e = client.capture().unwrap_err();
    assert!(matches!(
        e,
        HostError::Device {
            error: DeviceError::SensorFault,
            ..
        }
    ));
    assert_eq!(
        e.to_string(),
        "device refused Capture: sensor failed to deliver a frame (code 6)"
    );
}
