//! `threadcam-sim`: the simulated threadcam device.

use anyhow::Context;
use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use threadcam_hil_sim::fault::FaultSpec;
use threadcam_hil_sim::sensor::SimScene;
use threadcam_hil_sim::serve::{SensorScene, ServeOptions, spawn};

#[derive(Parser)]
#[command(
    name = "threadcam-sim",
    version,
    about = "The simulated threadcam device"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the firmware on a pseudo-terminal; prints the port path to open.
    Serve(ServeArgs),
    /// Render one synthetic thread image and its exact ground truth.
    Render(threadcam_hil_sim::render::cli::RenderArgs),
    /// Render a seeded batch of varied thread images with their truth files.
    Batch(threadcam_hil_sim::render::cli::BatchArgs),
    /// Render calibration-target views (chessboard or dot grid) for given intrinsics,
    /// distortion and poses, with the exact truth.
    RenderTarget(threadcam_hil_sim::render::target_cli::RenderTargetArgs),
    /// Render gauges with their truth: backlit length and angle blocks at five positions
    /// x three poses in the plane of a rendered target set's main image, gauge pins
    /// (`--pin`) and thread plug gauges (`--plug`) under a telecentric or pinhole view.
    RenderGauge(threadcam_hil_sim::render::target_cli::RenderGaugeArgs),
    /// Render the laser stripes on an internal thread (tubing coupling) seen through
    /// the two-sided 45 deg prism, with the exact truth (seed 001).
    RenderInternal(threadcam_hil_sim::internal::cli::RenderInternalArgs),
    /// Render the internal rig's calibration images (seed 001 sec. 4.2: camera
    /// target views, laser stripe on boards, a target and its mirror image in each
    /// prism face), with the exact truth.
    RenderInternalCalib(threadcam_hil_sim::internal::calib::cli::RenderInternalCalibArgs),
    /// Render the seed's ceramic step block (three 20 x 50 mm steps, 10 mm between
    /// middle and lower) in front of a prism face, the reflected laser stripe across
    /// it seen through the mirror, with the exact truth (seed 001 sec. 5.2, Fig. 11).
    RenderInternalStep(threadcam_hil_sim::internal::step_block::cli::RenderInternalStepArgs),
    /// Time the device's vision pipeline on a rendered full frame (build with
    /// --release).
    Bench(threadcam_hil_sim::bench::BenchArgs),
}

#[derive(clap::Args)]
struct ServeArgs {
    /// Also create a symlink at PATH pointing to the port (removed when the
    /// simulator stops: stdin closed with --exit-on-stdin-close, SIGTERM, SIGINT or
    /// SIGHUP).
    #[arg(long, value_name = "PATH")]
    link: Option<PathBuf>,
    /// Sensor size, WIDTHxHEIGHT pixels.
    #[arg(long, default_value = "5480x3648", value_parser = parse_size)]
    sensor: (u16, u16),
    /// Link faults: drop=P,flip=P,seed=N (probabilities per byte, both directions).
    #[arg(long, value_name = "SPEC")]
    fault: Option<FaultSpec>,
    /// Show the plain test pattern instead of the synthetic thread camera.
    #[arg(long)]
    pattern: bool,
    /// Scene for the synthetic camera (JSON: a `Scene`, e.g. the `scene` object of
    /// a truth file); its camera size replaces --sensor.
    #[arg(long, value_name = "FILE", conflicts_with = "pattern")]
    scene: Option<PathBuf>,
    /// Noise amplitude of the test pattern, grey levels.
    #[arg(long, default_value_t = 3)]
    noise: u8,
    /// Stop when standard input closes (for a parent process that owns the device,
    /// such as `threadcam demo`). Without it, run until killed.
    #[arg(long)]
    exit_on_stdin_close: bool,
    /// View and helix of the synthetic camera's scene (override the --scene file's).
    #[command(flatten)]
    view: threadcam_hil_sim::render::cli::ViewArgs,
}

fn parse_size(s: &str) -> Result<(u16, u16), String> {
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

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Serve(args) => serve(args),
        Command::Render(args) => threadcam_hil_sim::render::cli::run_render(&args),
        Command::Batch(args) => threadcam_hil_sim::render::cli::run_batch(&args),
        Command::RenderTarget(args) => {
            threadcam_hil_sim::render::target_cli::run_render_target(&args)
        }
        Command::RenderGauge(args) => {
            threadcam_hil_sim::render::target_cli::run_render_gauge(&args)
        }
        Command::RenderInternal(args) => {
            threadcam_hil_sim::internal::cli::run_render_internal(&args)
        }
        Command::RenderInternalCalib(args) => {
            threadcam_hil_sim::internal::calib::cli::run_render_internal_calib(&args)
        }
        Command::RenderInternalStep(args) => {
            threadcam_hil_sim::internal::step_block::cli::run_render_internal_step(&args)
        }
        Command::Bench(args) => threadcam_hil_sim::bench::run_bench(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("threadcam-sim: {e:#}");
            // A scene the renderer rejects is bad input.
            let bad_input = e.chain().any(|c| {
                c.is::<threadcam_hil_sim::render::SceneError>()
                    || c.is::<threadcam_hil_sim::internal::InternalError>()
            });
            std::process::ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}

fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let (w, h) = args.sensor;
    let scene = if args.pattern {
        SensorScene::Pattern(SimScene {
            noise: args.noise,
            ..SimScene::for_sensor(w, h)
        })
    } else if let Some(path) = &args.scene {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let scene: threadcam_hil_sim::render::Scene = serde_json::from_str(&text).map_err(|e| {
            threadcam_hil_sim::render::SceneError::Camera(format!("{}: {e}", path.display()))
        })?;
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
