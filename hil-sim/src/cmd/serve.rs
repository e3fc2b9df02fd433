//! `threadcam-sim serve`: the firmware on a pseudo-terminal ([`crate::serve::spawn`]);
//! prints the port path to open.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;

use crate::fault::FaultSpec;
use crate::sensor::SimScene;
use crate::serve::{SensorScene, ServeOptions, spawn};

/// Arguments of `threadcam-sim serve`.
#[derive(clap::Args)]
pub struct ServeArgs {
    /// Also create a symlink at PATH pointing to the port (removed when the
    /// simulator stops: stdin closed with --exit-on-stdin-close, SIGTERM, SIGINT or
    /// SIGHUP).
    #[arg(long, value_name = "PATH")]
    pub link: Option<PathBuf>,
    /// Sensor size, WIDTHxHEIGHT pixels.
    #[arg(long, default_value = "5480x3648", value_parser = parse_size)]
    pub sensor: (u16, u16),
    /// Link faults: drop=P,flip=P,seed=N (probabilities per byte, both directions).
    #[arg(long, value_name = "SPEC")]
    pub fault: Option<FaultSpec>,
    /// Show the plain test pattern instead of the synthetic thread camera.
    #[arg(long)]
    pub pattern: bool,
    /// Scene for the synthetic camera (JSON: a `Scene`, e.g. the `scene` object of
    /// a truth file); its camera size replaces --sensor.
    #[arg(long, value_name = "FILE", conflicts_with = "pattern")]
    pub scene: Option<PathBuf>,
    /// Noise amplitude of the test pattern, grey levels.
    #[arg(long, default_value_t = 3)]
    pub noise: u8,
    /// Stop when standard input closes (for a parent process that owns the device,
    /// such as `threadcam demo`). Without it, run until killed.
    #[arg(long)]
    pub exit_on_stdin_close: bool,
    /// View and helix of the synthetic camera's scene (override the --scene file's).
    #[command(flatten)]
    pub view: super::args::ViewArgs,
}

pub(crate) fn parse_size(s: &str) -> Result<(u16, u16), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s:?}: expected WIDTHxHEIGHT"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<u16>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("{v:?}: not a size in 1..=65535"))
    };
    Ok((parse(w)?, parse(h)?))
}

/// Runs `threadcam-sim serve`: the device on a pty until a signal (or, with
/// `--exit-on-stdin-close`, until stdin closes).
pub fn run_serve(args: ServeArgs) -> anyhow::Result<()> {
    let (w, h) = args.sensor;
    let scene = if args.pattern {
        SensorScene::Pattern(SimScene {
            noise: args.noise,
            ..SimScene::for_sensor(w, h)
        })
    } else if let Some(path) = &args.scene {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let scene: crate::render::Scene = serde_json::from_str(&text)
            .map_err(|e| crate::render::SceneError::Camera(format!("{}: {e}", path.display())))?;
        let mut scene = scene;
        args.view.apply(&mut scene);
        SensorScene::Rendered(Box::new(scene))
    } else {
        match SensorScene::rendered(w, h) {
            SensorScene::Rendered(mut scene) => {
                args.view.apply(&mut scene);
                SensorScene::Rendered(scene)
            }
            other => other,
        }
    };
    let opts = ServeOptions {
        scene,
        faults: args.fault.unwrap_or_default(),
        link: args.link.clone(),
    };
    // The handlers go in before the port is announced: a script that signals as
    // soon as it reads the path must still find the link removed.
    let done = Arc::new(AtomicBool::new(false));
    for sig in [
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGHUP,
    ] {
        signal_hook::flag::register(sig, done.clone())
            .with_context(|| format!("handling signal {sig}"))?;
    }
    let dev = spawn(opts).context("starting the simulated device")?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{}", dev.path().display())?;
    out.flush()?;
    drop(out);
    if let Some(l) = &args.link {
        eprintln!(
            "threadcam-sim: device port {} (link {})",
            dev.path().display(),
            l.display()
        );
    } else {
        eprintln!("threadcam-sim: device port {}", dev.path().display());
    }
    // Run until a signal, or until stdin closes when asked to; then stop the device
    // (which removes the --link symlink, so it never outlives the pty it names).
    if args.exit_on_stdin_close {
        let flag = done.clone();
        std::thread::spawn(move || {
            let _ = std::io::copy(&mut std::io::stdin(), &mut std::io::sink());
            flag.store(true, Ordering::Relaxed);
        });
    }
    while !done.load(Ordering::Relaxed) {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let report = dev.stop();
    eprintln!(
        "threadcam-sim: stopped; {} sensor frames, faults injected: {} dropped, {} flipped",
        report.frames, report.faults.0, report.faults.1
    );
    Ok(())
}
