//! `threadcam info`: the handshake's answer.

use super::{PortArgs, print_json};
use crate::report::{info_json, info_text};

/// Arguments of `threadcam info`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    port: PortArgs,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs `threadcam info`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let client = args.port.connect()?;
    if args.json {
        print_json(&info_json(client.info()))
    } else {
        out!("{}", info_text(client.info()));
        Ok(())
    }
}
