//! `threadcam-sim`: the simulated threadcam device.
//!
//! One file per subcommand in the library's [`threadcam_hil_sim::cmd`]; this file only
//! names them and maps errors to exit codes (2: a scene the renderer rejects, 1: any
//! other failure).

use clap::{Parser, Subcommand};
use threadcam_hil_sim::cmd;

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
    Serve(cmd::serve::ServeArgs),
    /// Render one synthetic thread image and its exact ground truth.
    Render(cmd::render::RenderArgs),
    /// Render a seeded batch of varied thread images with their truth files.
    Batch(cmd::batch::BatchArgs),
    /// Render calibration-target views (chessboard or dot grid) for given intrinsics,
    /// distortion and poses, with the exact truth.
    RenderTarget(cmd::render_target::RenderTargetArgs),
    /// Render gauges with their truth: backlit length and angle blocks at five positions
    /// x three poses in the plane of a rendered target set's main image, gauge pins
    /// (`--pin`) and thread plug gauges (`--plug`) under a telecentric or pinhole view.
    RenderGauge(cmd::render_gauge::RenderGaugeArgs),
    /// Render the laser stripes on an internal thread (tubing coupling) seen through
    /// the two-sided 45 deg prism, with the exact truth (seed 001).
    RenderInternal(cmd::render_internal::RenderInternalArgs),
    /// Render the internal rig's calibration images (seed 001 sec. 4.2: camera
    /// target views, laser stripe on boards, a target and its mirror image in each
    /// prism face), with the exact truth.
    RenderInternalCalib(cmd::render_internal_calib::RenderInternalCalibArgs),
    /// Render the seed's ceramic step block (three 20 x 50 mm steps, 10 mm between
    /// middle and lower) in front of a prism face, the reflected laser stripe across
    /// it seen through the mirror, with the exact truth (seed 001 sec. 5.2, Fig. 11).
    RenderInternalStep(cmd::render_internal_step::RenderInternalStepArgs),
    /// Time the device's vision pipeline on a rendered full frame (build with
    /// --release).
    Bench(cmd::bench::BenchArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Serve(args) => cmd::serve::run_serve(args),
        Command::Render(args) => cmd::render::run_render(&args),
        Command::Batch(args) => cmd::batch::run_batch(&args),
        Command::RenderTarget(args) => cmd::render_target::run_render_target(&args),
        Command::RenderGauge(args) => cmd::render_gauge::run_render_gauge(&args),
        Command::RenderInternal(args) => cmd::render_internal::run_render_internal(&args),
        Command::RenderInternalCalib(args) => {
            cmd::render_internal_calib::run_render_internal_calib(&args)
        }
        Command::RenderInternalStep(args) => {
            cmd::render_internal_step::run_render_internal_step(&args)
        }
        Command::Bench(args) => cmd::bench::run_bench(&args),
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

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::CommandFactory;

    /// Every subcommand's long help, as `threadcam-sim CMD --help` prints it, is plain
    /// text: no rustdoc link syntax leaks from a doc comment into it.
    #[test]
    fn help_texts_have_no_rustdoc_links() {
        let mut cli = Cli::command();
        cli.build();
        for sub in cli.get_subcommands_mut() {
            let help = sub.render_long_help().to_string();
            for bad in ["[`", "`]"] {
                assert!(
                    !help.contains(bad),
                    "{}: help contains {bad}:\n{help}",
                    sub.get_name()
                );
            }
        }
    }
}
