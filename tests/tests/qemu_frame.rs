//! The firmware on whole 5480 x 3648 frames, under QEMU, without the UART (issue 21
//! items 4 and 5): the board's frame harness (`threadcam-mps2-an386-frame`,
//! firmware/boards/mps2-an386/src/bin/frame) reads a frame from a host file through
//! semihosting, row by row, into the device's own per-row calls (the row statistics,
//! then the engine's `push_row`; at the end both `finish`es), and writes back the
//! SysTick time of each call and the frame's `Features`.
//!
//! ```text
//!  render (seed's rod, 5480 x 3648) [+ shot noise] ─► IN file ─► QEMU -icount shift=0
//!        │                                                         harness: per-row ticks,
//!        └► DevicePipeline in process (x86) ─► Features ══ equal ══ Features ◄─ OUT file
//! ```
//!
//! Under `-icount shift=0` one instruction is 1 ns of virtual time and SysTick (25 MHz)
//! counts 40 instructions a tick (the harness's `bench calib:` line measures it), so
//! the counts are QEMU instructions, independent of the host. Printed: instructions
//! per pixel over the whole frame, for rows without a flank (background, rod) and for
//! the profile bands, the end of frame, and from them frames per second on a
//! Cortex-M4F at 168 MHz and a Cortex-M7 at 480 MHz under the CPI assumptions below.
//!
//! Frames: the synthetic camera's default scene (the seed's 1-1/16in 10 TPI rod) at
//! full size, as `threadcam-sim render` renders it: clean (its defaults, noise 1) and
//! noisy: rendered with read noise [`READ_NOISE`] and then given this test's own shot
//! noise, a seeded Gaussian of variance [`SHOT_GAIN`] times the pixel's grey level
//! (the renderer has no shot noise option). Skips loudly, like `qemu.rs`, without
//! QEMU or the target.

#[path = "common/qemu.rs"]
mod board;
mod common;

use board::{TARGET, board_elf, field, one_at_a_time, skip, wait_bounded};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use threadcam_firmware::device::DevicePipeline;
use threadcam_firmware::vision::frame_stats::FrameStatsAccumulator;
use threadcam_hil_sim::render::{RowRenderer, Scene};
use threadcam_protocol::frame::{FeedResult, FrameDecoder};
use threadcam_protocol::message::{Request, RequestBody, ResponseBody};
use threadcam_protocol::{
    Config, Features, FrameSource, MAX_ENCODED_FRAME_LEN, Roi, ThresholdMode, Vision,
    decode_response, encode_request,
};

/// The frame harness's image, built beside the firmware's by the board crate.
const FRAME_BIN: &str = "threadcam-mps2-an386-frame";
/// Read noise of the noisy frame, grey levels (`threadcam-sim render --noise 3`).
const READ_NOISE: f64 = 3.0;
/// Shot noise of the noisy frame: variance per grey level (grey levels^2 per grey
/// level; 0.1 is a sensor at 10 electrons per grey level: sigma 4.8 on the 230
/// backlight, 1.4 on the rod's 20).
const SHOT_GAIN: f64 = 0.1;
/// Seed of the shot noise.
const SHOT_SEED: u64 = 0x5407_2101;
/// Rows added above and below the rows that cross a profile to make its band: the
/// edge stage works on the row 3 above the newest, with levels 3 px along the
/// gradient, behind a 3 x 3 smoothing, and the blur spreads an edge over about 3 rows.
const BAND_MARGIN: usize = 8;
/// SysTick runs at 25 MHz; under `-icount shift=0` that is 40 instructions a tick.
const INSNS_PER_TICK: f64 = 40.0;
/// Issue 21's target for the whole noisy frame, instructions per pixel (reported,
/// not asserted: the firmware's vision code is not this test's to change).
const TARGET_INSNS_PER_PIXEL: f64 = 20.0;
/// One QEMU run of a whole frame (about 1 G instructions) on a loaded machine.
const RUN_TIMEOUT: Duration = Duration::from_secs(600);
/// Clocks and cycles per instruction for the frame rates. Cortex-M4F at 168 MHz
/// (STM32F4: code from flash through the ART accelerator, hot loops in its cache):
/// single-issue, most ALU instructions 1 cycle, loads 2, taken branches 2-4, so this
/// integer, branchy code runs at about 1.25. Cortex-M7 at 480 MHz (STM32H7: code
/// and data in TCM or cache): dual-issue gains back what branches and loads cost, so
/// 1.0. Neither is measured: QEMU counts instructions, not cycles.
const CORES: [(&str, f64, f64); 2] = [("Cortex-M4F", 168e6, 1.25), ("Cortex-M7", 480e6, 1.0)];

/// A grey frame and what each of its rows shows.
struct Frame {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
    rows: Vec<RowKind>,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum RowKind {
    /// Backlight only.
    Background,
    /// Inside the rod's shadow only.
    Rod,
    /// In a profile's band (the rows crossing it, and [`BAND_MARGIN`] more).
    Band,
}

/// The default scene at full size, with `read_noise`, and shot noise of
/// `shot_gain` grey levels^2 per grey level on top (0: none).
fn rod_frame(read_noise: f64, shot_gain: f64) -> Frame {
    let mut scene = Scene::default();
    scene.camera.noise = read_noise;
    let r = RowRenderer::new(&scene).unwrap();
    let (width, height) = (r.width() as usize, r.height() as usize);
    let mut pixels = vec![0u8; width * height];
    let mut gauss = Gaussian::new(SHOT_SEED);
    let mid = 0.5 * (scene.camera.object + scene.camera.background);
    let mut crossing = vec![false; height];
    let mut dark = vec![false; height];
    for (y, row) in pixels.chunks_exact_mut(width).enumerate() {
        r.render_row(y as u32, row);
        let below = row.iter().any(|&p| f64::from(p) < mid);
        let above = row.iter().any(|&p| f64::from(p) > mid);
        crossing[y] = below && above;
        dark[y] = below && !above;
        if shot_gain > 0.0 {
            for p in row.iter_mut() {
                let v = f64::from(*p);
                let noisy = v + (shot_gain * v).sqrt() * gauss.next();
                *p = (noisy.clamp(0.0, 255.0) + 0.5) as u8;
            }
        }
    }
    let rows = (0..height)
        .map(|y| {
            let near = y.saturating_sub(BAND_MARGIN)..(y + BAND_MARGIN + 1).min(height);
            if crossing[near].iter().any(|&c| c) {
                RowKind::Band
            } else if dark[y] {
                RowKind::Rod
            } else {
                RowKind::Background
            }
        })
        .collect();
    Frame {
        width,
        height,
        pixels,
        rows,
    }
}

/// Standard normal deviates, seeded: xorshift64* and Box-Muller.
struct Gaussian {
    state: u64,
    spare: Option<f64>,
}

impl Gaussian {
    fn new(seed: u64) -> Gaussian {
        Gaussian {
            state: seed | 1,
            spare: None,
        }
    }

    fn uniform(&mut self) -> f64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        let x = self.state.wrapping_mul(0x2545_f491_4f6c_dd1d);
        ((x >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn next(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// What the device reports for the frame, computed in process on x86 by the same
/// calls the harness makes (and the device makes for an injected frame).
fn in_process(f: &Frame, config: &Config) -> Features {
    let roi = config.roi.unwrap_or(Roi {
        x: 0,
        y: 0,
        width: f.width as u16,
        height: f.height as u16,
    });
    let mut engine: Box<DevicePipeline> = Box::new(DevicePipeline::new());
    let mut acc = FrameStatsAccumulator::new(roi);
    engine.begin(config, roi).unwrap();
    for (y, row) in f.pixels.chunks_exact(f.width).enumerate() {
        acc.push_row(y as u16, row);
        engine.push_row(y as u16, row);
    }
    let stats = acc.finish();
    let mut features = Features {
        frame_id: 1,
        source: FrameSource::Injected,
        width: f.width as u16,
        height: f.height as u16,
        roi: acc.roi(),
        stats,
        threshold: match config.threshold {
            ThresholdMode::Otsu => stats.otsu_threshold,
            ThresholdMode::Fixed { level } => level,
            ThresholdMode::LocalMidpoint => {
                (u16::from(stats.min) + u16::from(stats.max)).div_ceil(2) as u8
            }
        },
        mode: engine.mode(),
        vision: Vision::default(),
        stripe: threadcam_protocol::StripeSummary::ZERO,
    };
    engine.finish(&mut features.vision, &mut features.stripe);
    features
}

/// The harness's results for one frame.
struct Run {
    /// Per row: (statistics ticks, `push_row` ticks).
    rows: Vec<(u64, u64)>,
    stats_finish_ticks: u64,
    finish_ticks: u64,
    features: Features,
    /// The console's `frame:`, `bench calib:` and `memory:` lines.
    frame_line: String,
    calib_line: String,
    memory_line: String,
    wall: Duration,
}

/// Writes the harness's input file: magic, size, the configuration as a
/// `SetConfig` request frame, the pixels.
fn write_input(path: &Path, f: &Frame, config: &Config) {
    let mut frame = vec![0u8; MAX_ENCODED_FRAME_LEN];
    let request = Request {
        id: 0,
        body: RequestBody::SetConfig(*config),
    };
    let n = encode_request(&request, &mut frame).unwrap();
    let mut out = b"TCFRAME1".to_vec();
    out.extend((f.width as u16).to_le_bytes());
    out.extend((f.height as u16).to_le_bytes());
    out.extend((n as u32).to_le_bytes());
    out.extend(&frame[..n]);
    out.extend(&f.pixels);
    std::fs::write(path, out).unwrap();
}

fn u32_at(b: &[u8], at: usize) -> u64 {
    u64::from(u32::from_le_bytes(b[at..at + 4].try_into().unwrap()))
}

/// Runs `f` under `config` through the harness image `elf`.
fn run_harness(elf: &Path, dir: &Path, name: &str, f: &Frame, config: &Config) -> Run {
    let (input, output) = (
        dir.join(format!("{name}.in")),
        dir.join(format!("{name}.out")),
    );
    write_input(&input, f, config);
    // Semihosting arguments are comma-separated and joined with spaces.
    for p in [&input, &output] {
        let s = p.to_str().unwrap();
        assert!(!s.contains([',', ' ']), "path unusable as an argument: {s}");
    }
    let console = dir.join(format!("{name}.console"));
    let t = Instant::now();
    let mut child = Command::new("qemu-system-arm")
        .args([
            "-machine",
            board::BOARD,
            "-display",
            "none",
            "-monitor",
            "none",
        ])
        .args(["-icount", "shift=0", "-semihosting-config"])
        .arg(format!(
            "enable=on,target=native,arg=frame,arg={},arg={}",
            input.display(),
            output.display()
        ))
        .args(["-serial", "null", "-serial", "stdio", "-kernel"])
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&console).unwrap())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("qemu-system-arm starts");
    let status = wait_bounded(&mut child, RUN_TIMEOUT, "the frame harness under QEMU");
    let wall = t.elapsed();
    let text = std::fs::read_to_string(&console).unwrap();
    assert!(status.success(), "frame harness: {status}\n{text}");
    let line = |prefix: &str| {
        text.lines()
            .find(|l| l.starts_with(prefix))
            .unwrap_or_else(|| panic!("no {prefix:?} line:\n{text}"))
            .to_string()
    };
    let out = std::fs::read(&output).unwrap();
    assert_eq!(&out[..8], b"TCFOUT01");
    assert_eq!(
        (u32_at(&out, 8) & 0xffff, u32_at(&out, 8) >> 16),
        (f.width as u64, f.height as u64)
    );
    let rows: Vec<(u64, u64)> = (0..f.height)
        .map(|y| (u32_at(&out, 12 + 8 * y), u32_at(&out, 16 + 8 * y)))
        .collect();
    let tail = 12 + 8 * f.height;
    let n = u32_at(&out, tail + 8) as usize;
    let bytes = &out[tail + 12..];
    assert_eq!(bytes.len(), n);
    let mut decoder: Box<FrameDecoder<MAX_ENCODED_FRAME_LEN>> = Box::new(FrameDecoder::new());
    let FeedResult::Frame { rest } = decoder.feed(bytes) else {
        panic!("no Features frame in the harness's output");
    };
    assert!(rest.is_empty());
    let response = decode_response(decoder.payload()).unwrap();
    let ResponseBody::Features(features) = response.body else {
        panic!("not Features: {:?}", response.body);
    };
    for p in [&input, &output, &console] {
        let _ = std::fs::remove_file(p);
    }
    Run {
        rows,
        stats_finish_ticks: u32_at(&out, tail),
        finish_ticks: u32_at(&out, tail + 4),
        features,
        frame_line: line("frame:"),
        calib_line: line("bench calib:"),
        memory_line: line("memory:"),
        wall,
    }
}

/// Instructions of the rows of `kind` (`None`: all): (statistics, `push_row`, rows).
fn rows_of(f: &Frame, run: &Run, kind: Option<RowKind>, ipt: f64) -> (f64, f64, usize) {
    let mut n = 0;
    let (mut s, mut p) = (0u64, 0u64);
    for (&(rs, rp), &k) in run.rows.iter().zip(&f.rows) {
        if kind.is_none_or(|want| want == k) {
            n += 1;
            s += rs;
            p += rp;
        }
    }
    (s as f64 * ipt, p as f64 * ipt, n)
}

/// Checks the run against the pipeline in process, prints its counts; returns the
/// whole frame's instructions per pixel.
fn report(label: &str, f: &Frame, run: &Run, config: &Config) -> f64 {
    let want = in_process(f, config);
    assert_eq!(
        run.features, want,
        "{label}: the MCU's features (left) differ from the pipeline in process"
    );
    let v = &run.features.vision;
    assert!(!v.teeth.is_empty(), "{label}: no teeth: {v:?}");
    let ipt = field(&run.calib_line, "insns") as f64 / field(&run.calib_line, "ticks") as f64;
    assert!(
        (ipt - INSNS_PER_TICK).abs() < 0.1,
        "QEMU not in -icount shift=0 mode? {ipt} insns/tick"
    );
    // The file's per-row ticks add up to the console's totals.
    let sum = |pick: fn(&(u64, u64)) -> u64| run.rows.iter().map(pick).sum::<u64>();
    assert_eq!(sum(|r| r.1), field(&run.frame_line, "push_row_ticks"));
    assert_eq!(sum(|r| r.0), field(&run.frame_line, "stats_ticks"));
    assert_eq!(run.finish_ticks, field(&run.frame_line, "finish_ticks"));
    let w = f.width as f64;
    let px = w * f.height as f64;
    let (stats, push, _) = rows_of(f, run, None, ipt);
    let finish = run.finish_ticks as f64 * ipt;
    let stats_finish = run.stats_finish_ticks as f64 * ipt;
    let total = stats + push + finish + stats_finish;
    println!(
        "{label}: {} x {}, {} teeth, {} lines; candidates {}, edge points {} (QEMU {:.1} s)",
        f.width,
        f.height,
        v.teeth.len(),
        v.lines.len(),
        v.counters.candidates,
        v.counters.edge_points,
        run.wall.as_secs_f64()
    );
    println!("{label}: {}", run.frame_line);
    println!(
        "{label}: whole frame {:.2} insns/px ({:.0} M insns): push_row {:.2}/px, row \
         statistics {:.2}/px, finish {:.2} M insns (statistics' finish {:.0} insns)",
        total / px,
        total / 1e6,
        push / px,
        stats / px,
        finish / 1e6,
        stats_finish
    );
    let mut band = (0.0, 0usize);
    for kind in [RowKind::Background, RowKind::Rod, RowKind::Band] {
        let (s, p, n) = rows_of(f, run, Some(kind), ipt);
        if n == 0 {
            continue;
        }
        let slowest = run
            .rows
            .iter()
            .zip(&f.rows)
            .filter(|(_, k)| **k == kind)
            .map(|(r, _)| r.1)
            .max()
            .unwrap_or(0) as f64
            * ipt
            / w;
        println!(
            "{label}: {kind:?} rows: {n} rows, push_row {:.2} insns/px (slowest row {slowest:.1}), \
             with the row statistics {:.2} insns/px",
            p / (n as f64 * w),
            (s + p) / (n as f64 * w)
        );
        if kind == RowKind::Band {
            band = (s + p, n);
        }
    }
    let (_, bp, _) = rows_of(f, run, Some(RowKind::Band), ipt);
    let share = |x: f64| 100.0 * x / total;
    println!(
        "{label}: where they go: push_row of rows without a flank {:.1} %, of the band rows \
         {:.1} %, row statistics {:.1} %, end of frame {:.1} %",
        share(push - bp),
        share(bp),
        share(stats + stats_finish),
        share(finish)
    );
    let roi = band.0 + finish + stats_finish;
    for (core, hz, cpi) in CORES {
        println!(
            "{label}: {core} at {:.0} MHz, CPI {cpi:.2}: full frame {:.2} frames/s, the two \
             profile bands only ({} rows) {:.1} frames/s",
            hz / 1e6,
            hz / (cpi * total),
            band.1,
            hz / (cpi * roi)
        );
    }
    total / px
}

/// The harness image: `THREADCAM_FRAME_ELF`, or built beside the firmware's (a
/// prebuilt `THREADCAM_BOARD_ELF` without it beside it: skip).
fn frame_elf() -> Result<PathBuf, String> {
    if let Some(elf) = std::env::var_os("THREADCAM_FRAME_ELF") {
        return Ok(PathBuf::from(elf));
    }
    let elf = board_elf()?.with_file_name(FRAME_BIN);
    if elf.is_file() {
        Ok(elf)
    } else {
        // Built here, the board crate makes both images.
        assert!(
            std::env::var_os("THREADCAM_BOARD_ELF").is_some(),
            "the board crate was built but {} is missing",
            elf.display()
        );
        Err(format!(
            "no {FRAME_BIN} beside the board image ({}; build the board crate for {TARGET}, \
             or set THREADCAM_FRAME_ELF)",
            elf.display()
        ))
    }
}

#[test]
fn whole_frames_on_the_mcu_give_the_desktop_features_and_their_counts() {
    let _one = one_at_a_time();
    let elf = match frame_elf() {
        Ok(elf) => elf,
        Err(why) => return skip(&why),
    };
    let t = Instant::now();
    let dir = common::tmpdir("qemu", "frame");
    let noisy = rod_frame(READ_NOISE, SHOT_GAIN);
    let clean = rod_frame(Scene::default().camera.noise, 0.0);
    let bands = |f: &Frame| f.rows.iter().filter(|&&k| k == RowKind::Band).count();
    // Two profiles, each a band of its crossing rows and the margins.
    assert!(
        (2 * (2 * BAND_MARGIN + 100)..2 * (2 * BAND_MARGIN + 200)).contains(&bands(&noisy)),
        "{} band rows",
        bands(&noisy)
    );
    println!("frames rendered in {:.1} s", t.elapsed().as_secs_f64());

    let default = Config::default();
    let mut trim = Config::default();
    trim.vision.flank_end_trim = 2;
    let mut per_px = vec![];
    let mut lines = vec![];
    for (label, f, config) in [
        ("noisy", &noisy, &default),
        ("clean", &clean, &default),
        ("noisy, flank_end_trim 2", &noisy, &trim),
    ] {
        let run = run_harness(&elf, &dir, &label.replace([' ', ','], "_"), f, config);
        per_px.push((label, report(label, f, &run, config)));
        if label == "noisy" {
            println!("{}", run.memory_line);
        }
        lines.push(run.features.vision.lines);
    }
    // The configuration reaches the harness: the trim moves the noisy frame's lines.
    assert_ne!(lines[0], lines[2], "flank_end_trim 2 changed nothing");
    let _ = std::fs::remove_dir_all(&dir);
    let noisy_px = per_px[0].1;
    if noisy_px > TARGET_INSNS_PER_PIXEL {
        println!(
            "#### ABOVE ISSUE 21's TARGET: the whole noisy frame takes {noisy_px:.2} insns/px \
             > {TARGET_INSNS_PER_PIXEL}"
        );
    }
    println!(
        "whole frames: {} in {:.1} s",
        per_px
            .iter()
            .map(|(l, p)| format!("{l} {p:.2} insns/px"))
            .collect::<Vec<_>>()
            .join(", "),
        t.elapsed().as_secs_f64()
    );
}
