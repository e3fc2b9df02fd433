//! `threadcam stats`: device counters.

use super::{PortArgs, print_json};
use crate::report::stats_text;

/// Arguments of `threadcam stats`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    port: PortArgs,
    /// Zero the counters after reading them.
    #[arg(long)]
    reset: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs `threadcam stats`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let mut client = args.port.connect()?;
    let stats = client.stats()?;
    if args.reset {
        client.reset_stats()?;
    }
    if args.json {
        print_json(&stats)
    } else {
        out!("{}", stats_text(&stats));
        Ok(())
    }
}
