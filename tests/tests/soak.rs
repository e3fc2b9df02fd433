//! Issue 18 soak: the CLI against `threadcam-sim serve --fault drop=0.0005,flip=0.0001`
//! over a real pty, injections and `config set` in a seeded mix, hosts killed at
//! random points (SIGINT, SIGTERM, SIGKILL). At the end every frame's result was
//! correct (the exact features of a clean link) or a typed error, every reported
//! configuration was the device's, and the device is idle and answering.
//!
//! The short run (20 + 20) is part of `cargo test`; the full one (200 + 200) is
//! ignored, run it with
//!
//! ```text
//! cargo build -p threadcam-host -p threadcam-hil-sim
//! cargo test -p threadcam-tests --test soak -- --ignored --nocapture
//! ```
//!
//! (`SOAK_SEED=N` picks another seed.) Both print their counts.

mod common;

use common::bin;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use threadcam_protocol::message::PixelFormat;

/// The issue's link faults, per byte, both directions.
const FAULTS: &str = "drop=0.0005,flip=0.0001";

fn serve(seed: u64) -> common::ServedSim {
    let faults = format!("{FAULTS},seed={seed}");
    common::serve_cli(&["--sensor", "320x240", "--pattern", "--fault", &faults])
}

/// xorshift64*: the mix, the kills and the values, from one seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// Frames to inject: a noisy band (320 x 240, small answers) and the simulator's
/// rod, upper profile (1000 x 300, answers of a few KB that the link often damages).
fn frames(dir: &Path) -> Vec<(PathBuf, image::GrayImage)> {
    let mut s = 7u64;
    let band = image::GrayImage::from_fn(320, 240, |x, y| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let dark = (80..160).contains(&y) && x % 97 > 10;
        image::Luma([if dark { 30 } else { 200 } + (s % 16) as u8])
    });
    let mut scene = threadcam_hil_sim::render::Scene::default();
    scene.camera.width = 1000;
    scene.camera.height = 1100;
    scene.camera.mm_per_px = 0.03;
    let (rod, _) = threadcam_hil_sim::render::render(&scene).unwrap();
    let rod = image::imageops::crop_imm(&rod, 0, 0, 1000, 300).to_image();
    [("band.png", band), ("rod.png", rod)]
        .into_iter()
        .map(|(name, img)| {
            let p = dir.join(name);
            img.save(&p).unwrap();
            (p, img)
        })
        .collect()
}

/// The features of `img` over a clean link, as JSON without the frame id.
fn reference(img: &image::GrayImage) -> Value {
    let dev = common::sim(320, 240, None);
    let f = common::connect(&dev)
        .inject(
            img.width() as u16,
            img.height() as u16,
            PixelFormat::Grey8,
            img.as_raw(),
        )
        .unwrap();
    without_frame_id(serde_json::to_value(&f).unwrap())
}

fn without_frame_id(mut v: Value) -> Value {
    if let Some(o) = v.as_object_mut() {
        o.remove("frame_id");
    }
    v
}

struct Run {
    code: Option<i32>,
    out: String,
    err: String,
    /// The signal sent, if the host was killed on purpose before it ended.
    killed: Option<&'static str>,
}

/// Runs `threadcam ARGS`; with `kill`, sends that signal after the delay if the
/// host is still running.
fn run(args: &[String], kill: Option<(&'static str, Duration)>) -> Run {
    let mut child = Command::new(bin("threadcam"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut killed = None;
    if let Some((sig, after)) = kill {
        let t0 = Instant::now();
        while t0.elapsed() < after {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        if child.try_wait().unwrap().is_none() {
            let ok = Command::new("kill")
                .arg(format!("-{sig}"))
                .arg(child.id().to_string())
                .status()
                .unwrap()
                .success();
            if ok {
                killed = Some(sig);
            }
        }
    }
    let out = child.wait_with_output().unwrap();
    Run {
        code: out.status.code(),
        out: String::from_utf8_lossy(&out.stdout).into_owned(),
        err: String::from_utf8_lossy(&out.stderr).into_owned(),
        killed,
    }
}

fn port_args(port: &Path, cmd: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = cmd.iter().map(|s| s.to_string()).collect();
    a.extend(["--port".into(), port.display().to_string()]);
    a.extend(["--timeout-ms".into(), "500".into()]);
    a
}

/// The device's configuration, read with the CLI (retried: the link is lossy).
fn device_config(port: &Path) -> Value {
    let mut args = port_args(port, &["config", "get", "--json"]);
    args.extend(["--retries".into(), "20".into()]);
    for _ in 0..10 {
        let r = run(&args, None);
        if r.code == Some(0) {
            return serde_json::from_str(&r.out).unwrap();
        }
        assert_eq!(r.code, Some(3), "config get: {}", r.err);
    }
    panic!("the device's configuration could not be read in 10 tries");
}

/// What happened, by kind.
#[derive(Default, Debug)]
struct Counts {
    injections: u32,
    inject_correct: u32,
    inject_typed: u32,
    inject_killed: u32,
    configs: u32,
    config_applied: u32,
    config_refused_reported: u32,
    config_unknown: u32,
    config_killed: u32,
    /// Typed errors by their first words.
    errors: BTreeMap<String, u32>,
}

fn typed(counts: &mut Counts, err: &str) {
    // "threadcam: no answer to InjectRow after 5 attempts (...)": the kind, not the
    // details.
    let line = err
        .lines()
        .last()
        .unwrap_or("")
        .trim_start_matches("threadcam: ");
    let key: String = line
        .split(['(', ':'])
        .next()
        .unwrap_or("")
        .trim()
        .chars()
        .filter(|c| !c.is_ascii_digit())
        .collect();
    *counts.errors.entry(key).or_default() += 1;
}

fn signal_exit(sig: &str) -> Option<i32> {
    match sig {
        "INT" => Some(130),
        "TERM" => Some(143),
        _ => None,
    }
}

fn soak(injections: u32, configs: u32, seed: u64) -> Counts {
    let dir = common::tmpdir("soak", &format!("{injections}-{configs}-{seed}"));
    let frames = frames(&dir);
    let want: Vec<Value> = frames.iter().map(|(_, img)| reference(img)).collect();
    let sim = serve(seed);
    let port = sim.1.clone();
    let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut ops: Vec<bool> = (0..injections)
        .map(|_| true)
        .chain((0..configs).map(|_| false))
        .collect();
    for i in (1..ops.len()).rev() {
        ops.swap(i, rng.below(i as u64 + 1) as usize);
    }
    let mut c = Counts::default();
    let t0 = Instant::now();
    for (n, inject) in ops.into_iter().enumerate() {
        // One host in four is killed at a random point.
        let kill = (rng.below(4) == 0).then(|| {
            let sig = ["INT", "TERM", "KILL"][rng.below(3) as usize];
            let ms = if inject {
                20 + rng.below(600)
            } else {
                5 + rng.below(150)
            };
            (sig, Duration::from_millis(ms))
        });
        if inject {
            c.injections += 1;
            let k = rng.below(frames.len() as u64) as usize;
            let image = frames[k].0.display().to_string();
            let args = port_args(&port, &["capture", "--json", "--inject", &image]);
            let r = run(&args, kill);
            match (r.code, r.killed) {
                (Some(0), _) => {
                    let got: Value = serde_json::from_str(&r.out)
                        .unwrap_or_else(|e| panic!("op {n}: {e}: {}", r.out));
                    assert_eq!(without_frame_id(got), want[k], "op {n}: wrong features");
                    c.inject_correct += 1;
                }
                (Some(3), None) => {
                    c.inject_typed += 1;
                    typed(&mut c, &r.err);
                }
                (code, Some(sig)) if code == signal_exit(sig) || code == Some(3) => {
                    c.inject_killed += 1
                }
                (code, killed) => panic!("op {n}: inject exit {code:?} ({killed:?}): {}", r.err),
            }
        } else {
            c.configs += 1;
            let strobe = (100 + rng.below(5000)).to_string();
            let min_w = (1 + rng.below(4)).to_string();
            let max_w = (8 + rng.below(56)).to_string();
            let mut args = port_args(
                &port,
                &[
                    "config",
                    "set",
                    "--json",
                    "--strobe-us",
                    &strobe,
                    "--stripe-min-width",
                    &min_w,
                    "--stripe-max-width",
                    &max_w,
                ],
            );
            if rng.below(3) == 0 {
                // Some with no retries at all: answers lost for good.
                args.extend(["--retries".into(), "0".into()]);
            }
            let r = run(&args, kill);
            let reported: Option<Value> = serde_json::from_str(&r.out).ok();
            match (r.code, r.killed) {
                (_, Some(_)) if reported.is_none() => c.config_killed += 1,
                (Some(0), _) => {
                    let held = device_config(&port);
                    assert_eq!(reported.as_ref(), Some(&held), "op {n}: reported != device");
                    assert_eq!(held["strobe_us"].to_string(), strobe, "op {n}");
                    c.config_applied += 1;
                }
                (Some(3), _) if reported.is_some() => {
                    let held = device_config(&port);
                    assert_eq!(reported.as_ref(), Some(&held), "op {n}: reported != device");
                    assert!(r.err.contains("configuration not applied"), "{}", r.err);
                    c.config_refused_reported += 1;
                    typed(&mut c, &r.err);
                }
                (Some(3), None) => {
                    // Nothing reported: the handshake or the first read failed
                    // (nothing was sent), or the read-back failed (then it says so).
                    c.config_unknown += 1;
                    typed(&mut c, &r.err);
                }
                (code, killed) => panic!("op {n}: config exit {code:?} ({killed:?}): {}", r.err),
            }
        }
    }
    // The device is idle (a sensor capture is not refused as Busy) and answering.
    let mut idle = false;
    for _ in 0..10 {
        let r = run(&port_args(&port, &["capture", "--json"]), None);
        assert!(!r.err.contains("code 7"), "device left busy: {}", r.err);
        if r.code == Some(0) {
            idle = true;
            break;
        }
        assert_eq!(r.code, Some(3), "{}", r.err);
    }
    assert!(idle, "no sensor capture got through in 10 tries");
    let mut stats = None;
    for _ in 0..10 {
        let mut a = port_args(&port, &["stats", "--json"]);
        a.extend(["--retries".into(), "20".into()]);
        let r = run(&a, None);
        if r.code == Some(0) {
            stats = serde_json::from_str::<Value>(&r.out).ok();
            break;
        }
    }
    let stats = stats.expect("device answers GetStats");
    eprintln!(
        "soak seed {seed}: {injections} injections + {configs} config sets in {:.0} s\n\
         {c:#?}\ndevice stats: {stats}",
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(
        c.inject_correct + c.inject_typed + c.inject_killed,
        c.injections
    );
    assert_eq!(
        c.config_applied + c.config_refused_reported + c.config_unknown + c.config_killed,
        c.configs
    );
    c
}

#[test]
fn soak_short_20_injections_20_config_sets() {
    let c = soak(20, 20, 18);
    // Most get through: the soak is not vacuous.
    assert!(c.inject_correct >= 10, "{c:?}");
    assert!(c.config_applied >= 10, "{c:?}");
}

#[test]
#[ignore = "issue 18 soak, several minutes: see the module docs"]
fn soak_issue_18_200_injections_200_config_sets() {
    let seed = std::env::var("SOAK_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(18);
    let c = soak(200, 200, seed);
    assert!(c.inject_correct >= 100, "{c:?}");
    assert!(c.config_applied >= 100, "{c:?}");
}
