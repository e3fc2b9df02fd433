//! Helpers shared by the end-to-end tests.
#![allow(dead_code)]

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use threadcam_hil_sim::fault::FaultSpec;
use threadcam_hil_sim::sensor::SimScene;
use threadcam_hil_sim::serve::{SensorScene, ServeOptions, SimDevice, spawn};
use threadcam_host::{Client, ClientOptions};
use threadcam_protocol::frame::{FeedResult, FrameDecoder};
use threadcam_protocol::message::{Request, RequestBody, Response};
use threadcam_protocol::{MAX_ENCODED_FRAME_LEN, decode_response, encode_request};

/// A simulated device whose small sensor shows the plain test pattern, with
/// optional faults.
pub fn sim(width: u16, height: u16, faults: Option<&str>) -> SimDevice {
    spawn(ServeOptions {
        scene: SensorScene::Pattern(SimScene::for_sensor(width, height)),
        faults: faults.map_or_else(FaultSpec::default, |f| f.parse().unwrap()),
        link: None,
    })
    .expect("simulated device starts")
}

/// A simulated device whose sensor is the synthetic camera showing `scene`.
pub fn sim_rendered(scene: threadcam_hil_sim::render::Scene) -> SimDevice {
    spawn(ServeOptions {
        scene: SensorScene::Rendered(Box::new(scene)),
        faults: FaultSpec::default(),
        link: None,
    })
    .expect("simulated device starts")
}

/// Client options for tests: short timeouts so fault tests stay fast.
pub fn quick() -> ClientOptions {
    ClientOptions {
        timeout: Duration::from_millis(300),
        capture_timeout: Duration::from_secs(10),
        retries: 6,
        ..ClientOptions::default()
    }
}

pub fn connect(dev: &SimDevice) -> Client {
    Client::connect(dev.path(), quick()).expect("handshake")
}

/// A raw port on the device, for writing bytes no client would send.
pub struct Raw {
    port: Box<dyn serialport::SerialPort>,
    decoder: Box<FrameDecoder<MAX_ENCODED_FRAME_LEN>>,
}

impl Raw {
    pub fn open(path: &Path) -> Raw {
        let port = serialport::new(path.to_string_lossy(), 115_200)
            .timeout(Duration::from_millis(50))
            .open()
            .expect("raw port opens");
        Raw {
            port,
            decoder: Box::new(FrameDecoder::new()),
        }
    }

    /// Writes all of `bytes`, waiting while the device drains the line: QEMU's
    /// one-byte UART on a loaded machine can leave the pty full for longer than the
    /// port's read timeout.
    pub fn write(&mut self, bytes: &[u8]) {
        let deadline = Instant::now() + Duration::from_secs(30);
        let mut rest = bytes;
        while !rest.is_empty() {
            match self.port.write(rest) {
                Ok(n) => rest = &rest[n..],
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::Interrupted
                    ) && Instant::now() < deadline => {}
                Err(e) => panic!("writing {} B to the device: {e}", bytes.len()),
            }
        }
        self.port.flush().unwrap();
    }

    pub fn send(&mut self, id: u32, body: RequestBody<'_>) {
        self.write(&frame(id, body));
    }

    /// Responses arriving within `wait`.
    pub fn responses(&mut self, wait: Duration) -> Vec<Response> {
        let mut out = vec![];
        self.collect(&mut out, Instant::now() + wait);
        out
    }

    /// Responses until `n` have arrived (waiting up to `limit`, for a device slowed
    /// by a loaded machine), then any more that arrive within `settle`: a count
    /// that does not depend on how fast the device answers.
    pub fn responses_n(&mut self, n: usize, limit: Duration, settle: Duration) -> Vec<Response> {
        let deadline = Instant::now() + limit;
        let mut out = vec![];
        while out.len() < n && Instant::now() < deadline {
            self.collect(&mut out, Instant::now() + Duration::from_millis(20));
        }
        self.collect(&mut out, Instant::now() + settle);
        out
    }

    fn collect(&mut self, out: &mut Vec<Response>, deadline: Instant) {
        let mut buf = [0u8; 512];
        while Instant::now() < deadline {
            let n = match self.port.read(&mut buf) {
                Ok(n) => n,
                Err(_) => continue,
            };
            let mut input = &buf[..n];
            loop {
                match self.decoder.feed(input) {
                    FeedResult::Consumed => break,
                    FeedResult::Frame { rest } => {
                        out.push(
                            decode_response(self.decoder.payload()).expect("device frames decode"),
                        );
                        input = rest;
                    }
                    FeedResult::Error { error, .. } => panic!("device sent a bad frame: {error}"),
                }
            }
        }
    }
}

pub fn frame(id: u32, body: RequestBody<'_>) -> Vec<u8> {
    let mut buf = vec![0u8; MAX_ENCODED_FRAME_LEN];
    let n = encode_request(&Request { id, body }, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

/// A binary of this workspace (built by `cargo test --workspace`, which builds every
/// member's binaries for their own integration tests).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(Path::parent).unwrap();
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} not built: run the workspace tests (cargo test --workspace)",
        path.display()
    );
    path
}

/// Asserts that the JSON object `v` has every key of `keys`.
pub fn assert_keys(v: &serde_json::Value, keys: &[&str]) {
    for key in keys {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
}

/// Runs the `threadcam` binary: exit code, stdout, stderr.
pub fn threadcam(args: &[&str]) -> (Option<i32>, String, String) {
    let out = std::process::Command::new(bin("threadcam"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A fresh, empty directory under the system temp dir, named after the test file
/// (`group`), the case and the process.
pub fn tmpdir(group: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("threadcam-{group}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A band of rows of the internal-thread renderer's default frame (seed 001 rig)
/// around its laser stripes: `(width, height, grey pixels)`, `height` rows from `top`,
/// `width` columns from the left.
pub fn stripe_band(width: u32, top: u32, height: u32, seed: u64) -> (u16, u16, Vec<u8>) {
    let scene = threadcam_hil_sim::internal::InternalScene {
        seed,
        ..Default::default()
    };
    let (img, _) = threadcam_hil_sim::internal::render_internal(&scene).unwrap();
    let band = image::imageops::crop_imm(&img, 0, top, width, height).to_image();
    (width as u16, height as u16, band.into_raw())
}

/// What the firmware's stripe extractor finds in a grey frame, in process.
pub fn stripe_in_process(
    width: u16,
    height: u16,
    pixels: &[u8],
    config: &threadcam_protocol::Config,
) -> (
    threadcam_protocol::StripeSummary,
    Vec<threadcam_protocol::StripePoint>,
) {
    let mut st: Box<threadcam_firmware::vision::stripe::StripeStage<5480>> = Box::default();
    let roi = config.roi.unwrap_or(threadcam_protocol::Roi {
        x: 0,
        y: 0,
        width,
        height,
    });
    st.begin(&config.stripe, roi).unwrap();
    for (y, row) in pixels.chunks(usize::from(width)).enumerate() {
        st.push_row(y as u16, row);
    }
    let s = st.finish();
    (s, st.points().to_vec())
}

/// `threadcam-sim serve` run as a user runs it: its pty path (the first line it
/// prints) in `.1`; ended by closing its stdin (`--exit-on-stdin-close`) on drop.
pub struct ServedSim(pub std::process::Child, pub PathBuf);

impl Drop for ServedSim {
    fn drop(&mut self) {
        drop(self.0.stdin.take());
        let _ = self.0.wait();
    }
}

/// Starts `threadcam-sim serve ARGS --exit-on-stdin-close` and waits for its pty.
pub fn serve_cli(args: &[&str]) -> ServedSim {
    use std::io::BufRead;
    use std::process::{Command, Stdio};
    let mut child = Command::new(bin("threadcam-sim"))
        .arg("serve")
        .args(args)
        .arg("--exit-on-stdin-close")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    ServedSim(child, PathBuf::from(line.trim()))
}
