#![doc = include_str!("../README.md")]

/// `println!` for the CLI's output: a closed pipe (`threadcam ... | head`) ends the
/// program quietly with success instead of a panic.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cmd::write_line(format_args!($($arg)*))
    };
}

mod cmd;
mod report;

use clap::{Parser, Subcommand};
use std::process::ExitCode;
use threadcam_host::HostError;

/// An input the user can fix: exit code 2 with a one-line reason.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// An image that holds no measurable thread: exit code 3, saying which stage lost it.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct NotMeasured(pub String);

/// A design that violates its constraints (`design --check` / `--optimise`): exit 4.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Infeasible(pub String);

#[derive(Parser)]
#[command(
    name = "threadcam",
    version,
    about = "Machine-vision thread gauge: host tool"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Handshake with a device and print what it is.
    Info(cmd::info::Args),
    /// Read or change the device configuration.
    Config(cmd::config::Args),
    /// Capture frames (or inject an image) and print the features.
    Capture(cmd::capture::Args),
    /// Print (and optionally reset) the device counters.
    Stats(cmd::stats::Args),
    /// Start the simulated device and show a full round trip over a serial port.
    Demo(cmd::demo::Args),
    /// Calibrate a camera (Zhang's method) from point correspondences or target images.
    Calibrate(cmd::calibrate::Args),
    /// Calibrate the internal-thread rig on top of a camera calibration (seed 001
    /// sec. 4.2 b-c): the laser plane and the two prism mirror planes.
    CalibrateInternal(cmd::calibrate_internal::Args),
    /// Map pixels to world mm through a calibration file, or back.
    Map(cmd::map::Args),
    /// Measure a thread in image files: the device's pipeline in-process, world mm,
    /// pitch, diameters, flank angles with uncertainties.
    Measure(cmd::measure::Args),
    /// List the built-in tolerance tables, or print one as a TOML tolerance file.
    Tolerances(cmd::tolerances::Args),
    /// Measure gauges in images (length and angle blocks, pins, thread plug gauges):
    /// CSV rows for `verify`.
    Gauge(cmd::gauge::Args),
    /// Statistics and the MPEE statement of gauge-block measurements (CSV).
    Verify(cmd::verify::Args),
    /// Measure internal threads (tubing couplings) in frames of the laser stripes
    /// through the prism (seed 001): pitch, tooth height, taper, verdicts, overlay.
    MeasureInternal(cmd::measure_internal::Args),
    /// The internal rig's accuracy check (seed 001 sec. 5.2, Fig. 11): the height of a
    /// step block's middle step above its lower one, from a frame of the laser stripe.
    MeasureStep(cmd::measure_step::Args),
    /// Optical design of the internal-thread system (seed 001 sec. 3): FoV, prism
    /// size, accessibility constraints, sensitivities, LM optimisation.
    Design(cmd::design::Args),
}

/// Bad arguments as one line on stderr, exit 2 (clap's own help and version output
/// stay as they are): the error's first paragraph, its lines joined, e.g.
/// `error: invalid value 'middle' for '--hand <HAND>' [possible values: right, left]`.
fn parse_or_exit() -> Cli {
    match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                e.exit();
            }
            let text = e.render().to_string();
            let line: Vec<&str> = text
                .lines()
                .take_while(|l| !l.trim().is_empty())
                .map(str::trim)
                .collect();
            eprintln!("{}", line.join(" "));
            std::process::exit(2);
        }
    }
}

fn main() -> ExitCode {
    let cli = parse_or_exit();
    // Signals abort an open injection on the device before the process exits.
    if let Err(e) = threadcam_host::interrupt::install() {
        eprintln!("threadcam: cannot handle signals ({e}); Ctrl-C may leave an injection open");
    }
    let result = match &cli.command {
        Command::Info(a) => cmd::info::run(a),
        Command::Config(a) => cmd::config::run(a),
        Command::Capture(a) => cmd::capture::run(a),
        Command::Stats(a) => cmd::stats::run(a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Calibrate(a) => cmd::calibrate::run(a),
        Command::CalibrateInternal(a) => cmd::calibrate_internal::run(a),
        Command::Map(a) => cmd::map::run(a),
        Command::Measure(a) => cmd::measure::run(a),
        Command::Tolerances(a) => cmd::tolerances::run(a),
        Command::Gauge(a) => cmd::gauge::run(a),
        Command::Verify(a) => cmd::verify::run(a),
        Command::Design(a) => cmd::design::run(a),
        Command::MeasureInternal(a) => cmd::measure_internal::run(a),
        Command::MeasureStep(a) => cmd::measure_step::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("threadcam: {}", chain_text(&e));
            ExitCode::from(exit_code(&e))
        }
    }
}

/// The error and its causes on one line, `: `-separated, leaving out a cause whose
/// text the message before it already ends with (`HostError::Io`'s "serial I/O
/// failed: {0}" over its io::Error printed "Broken pipe: Broken pipe" with `{:#}`).
fn chain_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if !out.is_empty() && out.ends_with(&c) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&c);
    }
    out
}

fn exit_code(e: &anyhow::Error) -> u8 {
    if e.downcast_ref::<BadInput>().is_some() {
        return 2;
    }
    if e.downcast_ref::<NotMeasured>().is_some() {
        return 3;
    }
    if e.downcast_ref::<Infeasible>().is_some() {
        return 4;
    }
    match e.downcast_ref::<HostError>() {
        Some(HostError::Interrupted { signal }) => u8::try_from(128 + signal).unwrap_or(1),
        Some(h) if h.is_bad_input() => 2,
        Some(_) => 3,
        None => 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// Every subcommand's long help, as `threadcam CMD --help` prints it, is plain text:
    /// no rustdoc link syntax leaks from a doc comment into it.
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

    #[test]
    fn a_cause_is_said_once() {
        let io = std::io::Error::from(std::io::ErrorKind::BrokenPipe);
        let e = anyhow::Error::from(HostError::Io(io));
        // What `{:#}` printed: the cause twice.
        let old = format!("{e:#}");
        assert_eq!(old.matches("broken pipe").count(), 2, "{old}");
        assert_eq!(chain_text(&e), "serial I/O failed: broken pipe");
        // Context that adds to the cause keeps it.
        let e = anyhow::Error::from(std::io::Error::other("disk full")).context("writing x");
        assert_eq!(chain_text(&e), "writing x: disk full");
    }
}
