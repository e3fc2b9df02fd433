//! `threadcam demo`: a real measurement on the simulated device (issue 4 item 8). The
//! simulator renders the seed's sucker rod (1-1/16-10 UNR pin, 5480 x 3648 px at
//! 0.0119 mm/px) with its exact truth, serves a device on a pseudo-terminal, the host
//! sends it the frame over that serial port, and measures from the features the
//! device returns: parameters, the verdict against `api-11b-1-1/16`, the overlay, and
//! the error of every parameter against the renderer's truth.
//!
//! `--protocol-tour` adds the protocol round trip (configuration set and read back, a
//! sensor capture with an ROI, an injected frame, the device's counters).
//!
//! The simulator is the `threadcam-sim` binary, found beside this executable (both
//! are built by `cargo build --release`), or given by `--sim` / `THREADCAM_SIM`.

use crate::report::{config_text, features_text, info_text, stats_text};
use crate::{BadInput, NotMeasured};
use anyhow::Context;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Instant;
use threadcam_host::measure::{self, Mapping, format};
use threadcam_host::{Client, ClientOptions};
use threadcam_host::{overlay, tolerance};
use threadcam_protocol::message::PixelFormat;
use threadcam_protocol::{Roi, ThresholdMode};

/// Arguments of `threadcam demo`.
#[derive(clap::Args)]
pub struct Args {
    /// The simulator binary (default: `threadcam-sim` beside this executable, or
    /// $THREADCAM_SIM).
    #[arg(long, value_name = "PATH")]
    sim: Option<PathBuf>,
    /// Sensor size of the simulated camera, WIDTHxHEIGHT.
    #[arg(long, default_value = "5480x3648")]
    sensor: String,
    /// Link faults for the simulated device: drop=P,flip=P,seed=N.
    #[arg(long, value_name = "SPEC")]
    fault: Option<String>,
    /// Directory for the rendered frame, its truth, the overlay and the measurement
    /// JSON.
    #[arg(long, default_value = "threadcam-demo", value_name = "DIR")]
    out_dir: PathBuf,
    /// Also show the protocol round trip (configuration, ROI capture, a small injected
    /// frame, counters).
    #[arg(long)]
    protocol_tour: bool,
}

fn find_sim(arg: Option<&PathBuf>) -> Result<PathBuf, BadInput> {
    if let Some(p) = arg {
        return Ok(p.clone());
    }
    if let Some(p) = std::env::var_os("THREADCAM_SIM") {
        return Ok(PathBuf::from(p));
    }
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join("threadcam-sim")));
    match beside {
        Some(p) if p.exists() => Ok(p),
        _ => Err(BadInput(
            "threadcam-sim not found beside threadcam; build it (cargo build --release) or pass --sim".into(),
        )),
    }
}

/// The simulator child process, killed when dropped.
struct Sim(Child);

impl Drop for Sim {
    fn drop(&mut self) {
        // Closing its stdin stops it; kill in case it hangs.
        drop(self.0.stdin.take());
        let deadline = Instant::now() + std::time::Duration::from_secs(2);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_sim(args: &Args) -> anyhow::Result<(Sim, PathBuf)> {
    let exe = find_sim(args.sim.as_ref())?;
    let mut cmd = Command::new(&exe);
    cmd.args(["serve", "--exit-on-stdin-close", "--sensor", &args.sensor]);
    if let Some(f) = &args.fault {
        cmd.args(["--fault", f]);
    }
    let mut child = cmd
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .with_context(|| format!("starting {}", exe.display()))?;
    let stdout = child.stdout.take().context("simulator stdout")?;
    let sim = Sim(child);
    let mut line = String::new();
    BufReader::new(stdout)
        .read_line(&mut line)
        .context("reading the simulator's port path")?;
    let path = PathBuf::from(line.trim());
    if path.as_os_str().is_empty() {
        anyhow::bail!("the simulator did not print a port path");
    }
    Ok((sim, path))
}

/// The seed's rod, rendered by the simulator into `dir`: (image, truth JSON).
fn render_rod(args: &Args, dir: &std::path::Path) -> anyhow::Result<(PathBuf, serde_json::Value)> {
    let exe = find_sim(args.sim.as_ref())?;
    let (w, h) = args
        .sensor
        .split_once(['x', 'X'])
        .ok_or_else(|| BadInput(format!("--sensor {}: expected WIDTHxHEIGHT", args.sensor)))?;
    let png = dir.join("rod.png");
    let truth = dir.join("rod.json");
    // The seed's 0.0119 mm/px, or coarser when a small --sensor would not show both
    // profiles of the 26.9 mm rod.
    let short = w
        .trim()
        .parse::<f64>()
        .ok()
        .zip(h.trim().parse::<f64>().ok())
        .map_or(3648.0, |(w, h)| w.min(h));
    let scale = (26.9 * 1.3 / short).max(0.0119).to_string();
    let status = Command::new(&exe)
        .args([
            "render",
            "--width",
            w,
            "--height",
            h,
            "--mm-per-px",
            &scale,
            "--out",
        ])
        .arg(&png)
        .arg("--truth")
        .arg(&truth)
        .stdout(Stdio::null())
        .status()
        .with_context(|| format!("starting {}", exe.display()))?;
    anyhow::ensure!(
        status.success(),
        "the simulator could not render the rod ({status})"
    );
    let t: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&truth)?)?;
    Ok((png, t))
}

/// Runs `threadcam demo`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out_dir)
        .map_err(|e| BadInput(format!("{}: {e}", args.out_dir.display())))?;
    let (png, truth) = render_rod(args, &args.out_dir)?;
    let (sim, port) = start_sim(args)?;
    out!("== simulated device on {}", port.display());
    let t = Instant::now();
    let mut client = Client::connect(&port, ClientOptions::default())?;
    out!(
        "== handshake ({:.1} ms)\n{}",
        ms(t),
        info_text(client.info())
    );

    let grey = measure::load_grey(&png).map_err(|e| BadInput(e.to_string()))?;
    let (w, h) = grey.dimensions();
    let (Ok(w16), Ok(h16)) = (u16::try_from(w), u16::try_from(h)) else {
        return Err(BadInput(format!("frame {w}x{h} too large")).into());
    };
    let scale = truth["mm_per_px"].as_f64().unwrap_or(0.0119);
    let map = Mapping::Scale(scale);
    out!(
        "== the seed's sucker rod rendered by the simulator: {} ({w} x {h} px, {scale} mm/px); \
         sent to the device over {}",
        png.display(),
        port.display()
    );
    let t0 = Instant::now();
    let f = client.inject(w16, h16, PixelFormat::Grey8, grey.as_raw())?;
    let m = measure::measure_vision(f.vision, u32::from(f.width), u32::from(f.height), &map, t0)
        .map_err(|e| NotMeasured(e.to_string()))?;
    let tol = tolerance::builtin("api-11b-1-1/16").map_err(|e| BadInput(e.to_string()))?;
    let verdict = tolerance::judge(&tol, &m);
    let name = format!("{} (device frame {})", png.display(), f.frame_id);
    out!(
        "== measured from the device's features (frame over the link, device pipeline, \
         host parameters: {:.0} ms)\n{}\n{}",
        m.elapsed_ms,
        format::text(&name, &m),
        format::verdict_text(&verdict)
    );
    let errors: Vec<String> = [
        ("pitch", m.params.pitch, "pitch_mm"),
        ("major", m.params.major_diameter, "major_diameter_mm"),
        ("minor", m.params.minor_diameter, "minor_diameter_mm"),
        (
            "pitch diameter",
            m.params.pitch_diameter,
            "pitch_diameter_mm",
        ),
    ]
    .iter()
    .filter_map(|(n, e, k)| {
        Some(format!(
            "{n} {:+.2} um",
            (e.as_ref()?.value - truth[*k].as_f64()?) * 1e3
        ))
    })
    .chain(
        m.params
            .flank_angle
            .zip(truth["included_angle_deg"].as_f64())
            .map(|(e, t)| format!("angle {:+.4} deg", e.value - t)),
    )
    .collect();
    out!(
        "== error against the renderer's exact truth: {}",
        errors.join(", ")
    );
    let ov = args.out_dir.join("overlay.png");
    let img = overlay::draw(
        &grey,
        &m,
        &map,
        Some(&verdict),
        &format!("{} ({})", png.display(), tol.name),
    );
    overlay::save(&img, &ov).map_err(BadInput)?;
    let json_path = args.out_dir.join("measurement.json");
    let mut o = format::json(&name, format::mapping_json(&map, None), &m);
    if let Some(obj) = o.as_object_mut() {
        obj.insert("verdict".into(), serde_json::to_value(&verdict)?);
    }
    threadcam_host::files::write_atomic(&json_path, serde_json::to_string_pretty(&o)?.as_bytes())?;
    out!(
        "== overlay: {}\n== measurement JSON: {}",
        ov.display(),
        json_path.display()
    );

    if args.protocol_tour {
        protocol_tour(&mut client)?;
    }
    out!(
        "== host: {} resends, {} undecodable answers",
        client.retries_used(),
        client.host_link_counters().errors()
    );
    drop(sim);
    Ok(())
}

/// The protocol round trip: configuration, ROI capture, a small injected frame,
/// counters.
fn protocol_tour(client: &mut Client) -> anyhow::Result<()> {
    let info = *client.info();
    let mut config = client.get_config()?;
    config.roi = Some(Roi {
        x: info.sensor_width / 8,
        y: info.sensor_height / 8,
        width: info.sensor_width * 3 / 4,
        height: info.sensor_height * 3 / 4,
    });
    config.threshold = ThresholdMode::Otsu;
    let t = Instant::now();
    let applied = client.set_config(config)?;
    anyhow::ensure!(applied == config, "device applied another configuration");
    anyhow::ensure!(
        client.get_config()? == config,
        "configuration did not round-trip"
    );
    out!(
        "== configuration set and read back ({:.1} ms)\n{}",
        ms(t),
        config_text(&applied)
    );
    let t = Instant::now();
    let f = client.capture()?;
    out!("== sensor capture ({:.1} ms)\n{}", ms(t), features_text(&f));
    client.set_config(threadcam_protocol::Config::default())?;

    // A 640 x 480 frame made here: dark rod with a 60 deg V thread on a bright field.
    let (w, h) = (640u16, 480u16);
    let pixels: Vec<u8> = (0..h)
        .flat_map(|y| {
            (0..w).map(move |x| {
                let phase = (f64::from(x) / 40.0).fract();
                let r = 140.0 - 35.0 * (1.0 - 2.0 * (phase - 0.5).abs());
                if (f64::from(y) - 240.0).abs() <= r {
                    25
                } else {
                    225
                }
            })
        })
        .collect();
    let t = Instant::now();
    let f = client.inject(w, h, PixelFormat::Grey8, &pixels)?;
    out!(
        "== injected frame, {} rows over the link ({:.1} ms)\n{}",
        h,
        ms(t),
        features_text(&f)
    );
    let s = client.stats()?;
    out!("== device counters\n{}", stats_text(&s));
    Ok(())
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
