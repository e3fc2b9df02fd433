//! Issue 18, items 1-6 and 16: the device's session state survives interrupted and
//! killed hosts, and the host tells the truth on a lossy link. Through the CLI
//! binaries (build them first: `cargo build -p threadcam-host -p threadcam-hil-sim`)
//! and a raw port on the simulated device.

mod common;

use common::{Raw, bin, sim, threadcam, tmpdir};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use threadcam_host::{Client, ClientOptions};
use threadcam_protocol::message::{InjectHeader, PixelFormat, Pixels, RowSegment};
use threadcam_protocol::{
    Config, DeviceError, Features, Mode, PROTOCOL_VERSION, RequestBody, ResponseBody,
};

/// A grey noise image, seeded.
fn noise_png(dir: &Path, name: &str, w: u32, h: u32, seed: u64) -> PathBuf {
    let mut s = seed | 1;
    let img = image::GrayImage::from_fn(w, h, |x, y| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        // A dark band in the middle: edges for the vision core.
        let band = (h / 3..2 * h / 3).contains(&y) && x % 97 > 10;
        image::Luma([if band { 30 } else { 200 } + (s % 16) as u8])
    });
    let p = dir.join(name);
    img.save(&p).unwrap();
    p
}

fn spawn_threadcam(args: &[&str]) -> Child {
    Command::new(bin("threadcam"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn kill(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(child.id().to_string())
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{sig}");
}

/// Exit code (None: killed by a signal), stdout, stderr.
fn finish(child: Child) -> (Option<i32>, String, String) {
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Sends `body` under `id` on a raw port (no handshake) and waits for its answer.
fn ask(raw: &mut Raw, id: u32, body: RequestBody<'_>) -> ResponseBody {
    raw.send(id, body);
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        for r in raw.responses(Duration::from_millis(100)) {
            if r.id == id {
                return r.body;
            }
        }
    }
    panic!("no answer to request {id}");
}

fn is_features(b: &ResponseBody) -> bool {
    matches!(b, ResponseBody::Features(_))
}

/// Item 1: Ctrl-C during `capture --inject` aborts the injection on the device
/// before the host exits (exit 130), so the next capture works even without the
/// handshake that would end a dead session's injection.
#[test]
fn ctrl_c_during_an_injection_aborts_it_on_the_device() {
    let dir = tmpdir("session", "ctrlc");
    // Large enough that each injection takes about a second on a pty; five of them,
    // so that the signal lands in one whatever the machine's load.
    let png = noise_png(&dir, "big.png", 5000, 4000, 1);
    let dev = sim(320, 240, None);
    let port = dev.path().to_str().unwrap().to_owned();
    let mut landed = false;
    for delay_ms in [1500, 3000, 5000] {
        let child = spawn_threadcam(&[
            "capture",
            "--port",
            &port,
            "--inject",
            png.to_str().unwrap(),
            "--count",
            "5",
        ]);
        std::thread::sleep(Duration::from_millis(delay_ms));
        kill(&child, "INT");
        let (code, _, err) = finish(child);
        assert_eq!(
            code,
            Some(130),
            "exit code after SIGINT at {delay_ms} ms: {err}"
        );
        assert!(err.contains("interrupted by signal 2"), "{err}");
        // Between two frames (or still loading the image) nothing was open: again.
        if err.contains("aborted on the device") {
            landed = true;
            break;
        }
    }
    assert!(landed, "the signal never arrived during an injection");
    let mut raw = Raw::open(dev.path());
    let capture = ask(&mut raw, 7001, RequestBody::Capture);
    assert!(is_features(&capture), "capture after Ctrl-C: {capture:?}");
    match ask(&mut raw, 7002, RequestBody::GetStats) {
        ResponseBody::Stats(s) => assert_eq!(s.injections_abandoned, 1, "{s:?}"),
        other => panic!("{other:?}"),
    }
}

/// Item 1: an injection left open by a dead host ends at the next session's
/// `Hello`, and on its own after the inactivity timeout; `Busy` says so.
#[test]
fn hello_or_silence_ends_an_abandoned_injection() {
    let dev = sim(320, 240, None);
    let mut raw = Raw::open(dev.path());
    let header = InjectHeader {
        width: 320,
        height: 240,
        format: PixelFormat::Grey8,
    };
    let row = vec![100u8; 320];
    let seg = RowSegment {
        row: 0,
        offset: 0,
        pixels: Pixels(&row),
    };
    assert!(matches!(
        ask(&mut raw, 1, RequestBody::InjectBegin(header)),
        ResponseBody::InjectReady { .. }
    ));
    ask(&mut raw, 2, RequestBody::InjectRow(seg));
    match ask(&mut raw, 3, RequestBody::Capture) {
        ResponseBody::Error(e @ DeviceError::Busy) => {
            let text = e.to_string();
            assert!(
                text.contains("Hello") && text.contains("InjectAbort"),
                "{text}"
            );
        }
        other => panic!("expected Busy, got {other:?}"),
    }
    // A new session.
    assert!(matches!(
        ask(
            &mut raw,
            4,
            RequestBody::Hello {
                protocol_version: PROTOCOL_VERSION
            }
        ),
        ResponseBody::Info(_)
    ));
    let c = ask(&mut raw, 5, RequestBody::Capture);
    assert!(is_features(&c), "capture after Hello: {c:?}");

    // A stalled host: no Hello, no abort, only silence.
    assert!(matches!(
        ask(&mut raw, 6, RequestBody::InjectBegin(header)),
        ResponseBody::InjectReady { .. }
    ));
    ask(&mut raw, 7, RequestBody::InjectRow(seg));
    assert!(matches!(
        ask(&mut raw, 8, RequestBody::Capture),
        ResponseBody::Error(DeviceError::Busy)
    ));
    // The protocol's INJECT_IDLE_TIMEOUT_MS (5 s) and a margin.
    std::thread::sleep(Duration::from_millis(5_600));
    let c = ask(&mut raw, 9, RequestBody::Capture);
    assert!(is_features(&c), "capture after the timeout: {c:?}");
    // A late row of the abandoned frame is refused, typed.
    let late = RowSegment { row: 1, ..seg };
    assert!(matches!(
        ask(&mut raw, 10, RequestBody::InjectRow(late)),
        ResponseBody::Error(DeviceError::NotInjecting)
    ));
    match ask(&mut raw, 11, RequestBody::GetStats) {
        ResponseBody::Stats(s) => assert_eq!(s.injections_abandoned, 2, "{s:?}"),
        other => panic!("{other:?}"),
    }
}

/// Item 2: `measure-internal --port` killed at any point (SIGKILL: nothing can be
/// restored) leaves the stored configuration as it was: stripe mode is sent with each
/// request, never stored.
#[test]
fn killed_measure_internal_leaves_the_stored_configuration_alone() {
    let dir = tmpdir("session", "mint");
    let (_, img, truth) = threadcam_tests::internal_sweep::frame(3);
    let png = dir.join("f3.png");
    let tj = dir.join("f3.json");
    img.save(&png).unwrap();
    std::fs::write(&tj, truth.to_json().unwrap()).unwrap();
    let dev = sim(320, 240, None);
    let port = dev.path().to_str().unwrap().to_owned();
    let args = [
        "measure-internal",
        "--port",
        &port,
        "--inject",
        png.to_str().unwrap(),
        "--truth-rig",
        tj.to_str().unwrap(),
        "--count",
        "50",
    ];
    for (delay_ms, sig) in [(700, "KILL"), (1200, "KILL"), (1800, "INT"), (2500, "TERM")] {
        let child = spawn_threadcam(&args);
        std::thread::sleep(Duration::from_millis(delay_ms));
        kill(&child, sig);
        let (code, _, err) = finish(child);
        assert_ne!(
            code,
            Some(0),
            "SIG{sig} after {delay_ms} ms: the run ended first"
        );
        let mut client = Client::connect(dev.path(), ClientOptions::default()).unwrap();
        let c = client.get_config().unwrap();
        assert_eq!(
            c,
            Config::default(),
            "after SIG{sig} at {delay_ms} ms ({err})"
        );
        assert_eq!(c.mode, Mode::Silhouette);
        // And the device is not stuck in an injection either.
        client.capture().unwrap();
    }
}

/// Item 3: `measure --port` does not change the device's stored axis, with or
/// without `--axis`; a given `--axis` applies to its own frames.
#[test]
fn measure_over_the_port_keeps_the_devices_axis() {
    let dir = tmpdir("session", "axis");
    let mut scene = threadcam_hil_sim::render::Scene::default();
    scene.camera.width = 1000;
    scene.camera.height = 1100;
    scene.camera.mm_per_px = 0.03;
    let (img, _) = threadcam_hil_sim::render::render(&scene).unwrap();
    let png = dir.join("rod.png");
    img.save(&png).unwrap();
    let png = png.to_str().unwrap();
    let dev = sim(320, 240, None);
    let port = dev.path().to_str().unwrap().to_owned();
    let (code, _, err) = threadcam(&["config", "set", "--port", &port, "--axis", "horizontal"]);
    assert_eq!(code, Some(0), "{err}");
    let axis_on_device = || {
        let (code, out, err) = threadcam(&["config", "get", "--port", &port, "--json"]);
        assert_eq!(code, Some(0), "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        v["axis"].as_str().unwrap().to_owned()
    };
    let measure = |extra: &[&str]| {
        let mut a = vec![
            "measure",
            "--port",
            &port,
            "--inject",
            png,
            "--mm-per-px",
            "0.03",
            "--timeout-ms",
            "5000",
        ];
        a.extend_from_slice(extra);
        threadcam(&a)
    };
    // The device's own axis (horizontal) measures the horizontal rod.
    let (code, _, err) = measure(&[]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(axis_on_device(), "Horizontal");
    // A wrong axis for these frames only: no thread found, the device unchanged.
    let (code, _, err) = measure(&["--axis", "vertical"]);
    assert_eq!(code, Some(3), "vertical axis on a horizontal rod: {err}");
    assert_eq!(axis_on_device(), "Horizontal");
    let (code, _, err) = measure(&["--axis", "auto"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(axis_on_device(), "Horizontal");
}

fn lossy_options(retries: u32) -> ClientOptions {
    ClientOptions {
        timeout: Duration::from_millis(300),
        retries,
        ..ClientOptions::default()
    }
}

fn without_id(mut f: Features) -> Features {
    f.frame_id = 0;
    f
}

/// The upper profile of the simulator's rod, 1000 x 300 px: a frame whose features
/// (some twenty flank lines, a dozen teeth) make an answer of a few KB, which a lossy
/// link often damages.
fn rod_band() -> image::GrayImage {
    let mut scene = threadcam_hil_sim::render::Scene::default();
    scene.camera.width = 1000;
    scene.camera.height = 1100;
    scene.camera.mm_per_px = 0.03;
    let (img, _) = threadcam_hil_sim::render::render(&scene).unwrap();
    image::imageops::crop_imm(&img, 0, 0, 1000, 300).to_image()
}

/// Item 4: on a lossy link the answer to an injected frame's last segment is
/// sometimes lost on every attempt; the device has processed the frame, so the host
/// must come back with its features, never with "no injected frame is open".
#[test]
fn a_lost_answer_never_fails_a_processed_frame() {
    let img = rod_band();
    let (w, h) = (img.width() as u16, img.height() as u16);
    let clean = sim(320, 240, None);
    let want = without_id(
        common::connect(&clean)
            .inject(w, h, PixelFormat::Grey8, img.as_raw())
            .unwrap(),
    );
    assert!(want.vision.lines.len() >= 10, "{:?}", want.vision.counters);
    let dev = sim(320, 240, Some("drop=0.0005,flip=0.0001,seed=18"));
    let mut client = Client::connect(dev.path(), lossy_options(4)).unwrap();
    let (mut ok, mut failed) = (0, vec![]);
    for i in 0..10 {
        match client.inject(w, h, PixelFormat::Grey8, img.as_raw()) {
            Ok(f) => {
                assert_eq!(without_id(f), want, "injection {i}: features differ");
                ok += 1;
            }
            Err(e) => failed.push(format!("{i}: {e}")),
        }
    }
    let not_open: Vec<_> = failed.iter().filter(|e| e.contains("code 2")).collect();
    assert!(
        not_open.is_empty(),
        "processed frames reported failed: {not_open:?}"
    );
    assert!(ok >= 8, "{ok} of 10 injections ok; failures: {failed:?}");
}

/// Item 5: `config set` on a lossy link: whatever it reports is what the device
/// holds. Success only when the device holds the change; a failure prints what the
/// device holds (or says it is unknown).
#[test]
fn config_set_on_a_lossy_link_reports_what_the_device_holds() {
    let dev = sim(320, 240, Some("drop=0.001,flip=0.0002,seed=5"));
    let port = dev.path().to_str().unwrap().to_owned();
    let (mut ok, mut failed) = (0, 0);
    for i in 0..24u32 {
        let strobe = (1000 + i).to_string();
        let (code, out, err) = threadcam(&[
            "config",
            "set",
            "--port",
            &port,
            "--strobe-us",
            &strobe,
            "--json",
            "--retries",
            "0",
            "--timeout-ms",
            "300",
        ]);
        // (The port is opened exclusively: the checker only between runs.)
        let held = Client::connect(dev.path(), lossy_options(30))
            .and_then(|mut c| c.get_config())
            .unwrap();
        let reported: Option<Config> = serde_json::from_str(&out).ok();
        match code {
            Some(0) => {
                ok += 1;
                assert_eq!(held.strobe_us, 1000 + i, "run {i}: exit 0 but not applied");
                assert_eq!(reported, Some(held), "run {i}: reported {out}");
            }
            Some(3) if err.contains("unknown") => failed += 1,
            Some(3) => {
                failed += 1;
                assert_ne!(
                    held.strobe_us,
                    1000 + i,
                    "run {i}: applied but failed: {err}"
                );
                if reported.is_some() || err.contains("configuration not applied") {
                    assert_eq!(reported, Some(held), "run {i}: reported {out} ({err})");
                }
            }
            other => panic!("run {i}: exit {other:?}: {err}"),
        }
    }
    assert!(ok > 0, "no config set got through ({failed} failed)");
}

/// Item 6: `--retries` is bounded; an absurd value is bad input, not zero attempts.
#[test]
fn the_retries_flag_is_bounded() {
    for args in [
        &[
            "config",
            "get",
            "--port",
            "/dev/null",
            "--retries",
            "4294967295",
        ][..],
        &["capture", "--port", "/dev/null", "--retries", "101"],
        &[
            "measure",
            "--port",
            "/dev/null",
            "--mm-per-px",
            "0.03",
            "--retries",
            "4294967295",
        ],
        &[
            "measure-internal",
            "--port",
            "/dev/null",
            "--truth-rig",
            "x.json",
            "--retries",
            "4294967295",
        ],
    ] {
        let (code, _, err) = threadcam(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains("--retries"), "{args:?}: {err}");
    }
}

/// Item 16: a simulator stopped by SIGTERM or SIGINT removes its `--link` symlink.
#[test]
fn a_stopped_simulator_removes_its_link() {
    let dir = tmpdir("session", "link");
    for sig in ["TERM", "INT"] {
        let link = dir.join(format!("dev-{sig}"));
        let mut child = Command::new(bin("threadcam-sim"))
            .args(["serve", "--sensor", "64x64", "--pattern", "--link"])
            .arg(&link)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        assert_eq!(
            std::fs::read_link(&link).unwrap(),
            PathBuf::from(line.trim())
        );
        kill(&child, sig);
        let status = child.wait().unwrap();
        assert!(
            std::fs::symlink_metadata(&link).is_err(),
            "SIG{sig} ({status}): {} left behind",
            link.display()
        );
    }
}

/// Issue 18, messages: an injection refused because the frame does not contain the
/// device's ROI says which ROI the device holds, the smallest frame that holds it,
/// and the flag that changes it (bad input, exit 2).
#[test]
fn a_frame_refused_for_the_roi_says_what_to_do() {
    let dir = tmpdir("session", "roi-refusal");
    let png = noise_png(&dir, "small.png", 200, 100, 3);
    let dev = sim(320, 240, None);
    let port = dev.path().to_str().unwrap().to_owned();
    let (code, _, err) = threadcam(&["config", "set", "--port", &port, "--roi", "20,10,250,200"]);
    assert_eq!(code, Some(0), "{err}");
    let (code, _, err) = threadcam(&[
        "capture",
        "--port",
        &port,
        "--inject",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("frame size 200x100 not accepted"), "{err}");
    assert!(
        err.contains("ROI 250x200 at (20, 10)") && err.contains("at least 270x210 px"),
        "says which ROI the device holds and what it needs: {err}"
    );
    assert!(err.contains("config set --port PORT --roi full"), "{err}");
    // Doing what it says makes the injection work.
    let (code, _, err) = threadcam(&["config", "set", "--port", &port, "--roi", "full"]);
    assert_eq!(code, Some(0), "{err}");
    let (code, _, err) = threadcam(&[
        "capture",
        "--port",
        &port,
        "--inject",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
}

/// Issue 18, lost answers: on a lossy link every answer to a `Capture` is sometimes
/// lost (each attempt's answer is resent from the device's stored reply, and each
/// resend can be lost again). The device processed the frame, so the host must come
/// back with it: it asks for the frame by the `Capture` request's id
/// (`GetFeaturesFor`), having never learnt the frame id. The drop rate is set from
/// the size of the answer so that half of the answers are lost (measured: 6 or 7 of
/// 100 captures lose all three answers their two retries get). A host that gives
/// those up, as before `GetFeaturesFor`, reports processed frames failed (tried with
/// the refetch disabled: 3 runs of 3 failed, 6 or 7 of 100 frames lost each); the
/// nine attempts by request id that follow all lose their answers far more rarely.
#[test]
fn a_lost_capture_answer_never_fails_a_processed_frame() {
    let (w, h) = (320, 240);
    let clean = sim(w, h, None);
    let f = common::connect(&clean).capture().unwrap();
    let mut buf = vec![0u8; threadcam_protocol::MAX_ENCODED_FRAME_LEN];
    let answer_len = threadcam_protocol::encode_response(
        &threadcam_protocol::Response {
            id: 1,
            body: ResponseBody::<Features>::Features(f),
        },
        &mut buf,
    )
    .unwrap();
    let p_drop = 1.0 - 0.5f64.powf(1.0 / answer_len as f64);
    let faults = format!("drop={p_drop:.8},seed=20");
    let dev = sim(w, h, Some(&faults));
    let options = ClientOptions {
        timeout: Duration::from_millis(300),
        capture_timeout: Duration::from_millis(1000),
        retries: 2,
        ..ClientOptions::default()
    };
    let mut client = Client::connect(dev.path(), options).unwrap();
    let runs = 100;
    let (mut ids, mut failed) = (vec![], vec![]);
    for i in 0..runs {
        match client.capture() {
            Ok(f) => {
                assert_eq!(f.source, threadcam_protocol::FrameSource::Sensor);
                assert_eq!((f.width, f.height), (w, h));
                ids.push(f.frame_id);
            }
            Err(e) => failed.push(format!("{i}: {e}")),
        }
    }
    let refetched = client.refetches();
    drop(client);
    let mut checker = Client::connect(dev.path(), lossy_options(30)).unwrap();
    let stats = checker.stats().unwrap();
    eprintln!(
        "answer {answer_len} B, drop {p_drop:.2e}/B: {} of {runs} captures ok, {refetched} \
         fetched by request id, device processed {}; failures {failed:?}",
        ids.len(),
        stats.frames_from_sensor
    );
    assert_eq!(
        stats.frames_from_sensor as usize,
        ids.len(),
        "processed frames the host reported failed: {failed:?}"
    );
    assert!(
        ids.windows(2).all(|p| p[1] == p[0] + 1),
        "gaps in the frame ids: {ids:?}"
    );
    assert!(
        refetched > 0,
        "no capture lost all its answers: raise the runs"
    );
    assert!(ids.len() >= runs - 3, "{failed:?}");
}
