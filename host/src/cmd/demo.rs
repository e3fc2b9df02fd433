//! `threadcam demo`: starts the simulated device on a pseudo-terminal and shows a
//! full round trip through a real serial port: handshake, configuration, a sensor
//! capture, an injected frame, and the device's counters.
//!
//! The simulator is the `threadcam-sim` binary, found beside this executable (both
//! are built by `cargo build --release`), or given by `--sim` / `THREADCAM_SIM`.

use crate::BadInput;
use anyhow::Context;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Instant;
use threadcam_host::report::{config_text, features_text, info_text, stats_text};
use threadcam_host::{Client, ClientOptions};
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

/// Runs `threadcam demo`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let (_sim, port) = start_sim(args)?;
    out!("== simulated device on {}", port.display());
    let t = Instant::now();
    let mut client = Client::connect(&port, ClientOptions::default())?;
    out!(
        "== handshake ({:.1} ms)\n{}",
        ms(t),
        info_text(client.info())
    );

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

    // Whole frame again for the next steps.
    client.set_config(threadcam_protocol::Config::default())?;
    let t = Instant::now();
    let f = client.capture()?;
    out!(
        "== full-frame capture of the simulated camera's thread ({:.1} ms incl. rendering the rows)\n{}",
        ms(t),
        features_text(&f)
    );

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
    out!(
        "== host: {} resends, {} undecodable answers",
        client.retries_used(),
        client.host_link_counters().errors()
    );
    Ok(())
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
