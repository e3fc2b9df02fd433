//! `threadcam capture`: capture (or inject) frames and print their features.

use super::{PortArgs, print_json};
use crate::BadInput;
use crate::report::features_text;
use std::path::PathBuf;
use threadcam_host::Client;
use threadcam_protocol::Features;
use threadcam_protocol::message::PixelFormat;

/// Arguments of `threadcam capture`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    port: PortArgs,
    /// Send this image to the device over the link instead of using its sensor
    /// (PNG, TIFF, BMP, JPEG; converted to 8-bit grey on the host).
    #[arg(long, value_name = "IMAGE")]
    inject: Option<PathBuf>,
    /// Number of frames.
    #[arg(long, default_value_t = 1)]
    count: u32,
    /// Print JSON (one object per frame; an array when --count > 1).
    #[arg(long)]
    json: bool,
}

/// An image file as 8-bit grey rows, ready to inject.
pub struct GreyFrame {
    /// Width in pixels.
    pub width: u16,
    /// Height in pixels.
    pub height: u16,
    /// Row-major pixels.
    pub pixels: Vec<u8>,
}

/// Reads an image file as 8-bit grey, converted exactly as `threadcam measure` does
/// (so an injected frame gives the in-process numbers).
pub fn load_grey(path: &std::path::Path) -> Result<GreyFrame, BadInput> {
    let grey = threadcam_host::measure::load_grey(path).map_err(|e| BadInput(e.to_string()))?;
    let (w, h) = grey.dimensions();
    let fit = |v: u32| u16::try_from(v).ok().filter(|&v| v > 0);
    match (fit(w), fit(h)) {
        (Some(width), Some(height)) => Ok(GreyFrame {
            width,
            height,
            pixels: grey.into_raw(),
        }),
        _ => Err(BadInput(format!(
            "{}: image size {w}x{h} not usable",
            path.display()
        ))),
    }
}

fn one(client: &mut Client, frame: Option<&GreyFrame>) -> anyhow::Result<Features> {
    Ok(match frame {
        Some(f) => client.inject(f.width, f.height, PixelFormat::Grey8, &f.pixels)?,
        None => client.capture()?,
    })
}

/// Runs `threadcam capture`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let frame = args.inject.as_deref().map(load_grey).transpose()?;
    let mut client = args.port.connect()?;
    let mut all = Vec::new();
    for _ in 0..args.count {
        let f = one(&mut client, frame.as_ref())?;
        if !args.json {
            out!("{}", features_text(&f));
        }
        all.push(f);
    }
    if args.json {
        if let [f] = &all[..] {
            print_json(f)?;
        } else {
            print_json(&all)?;
        }
    }
    Ok(())
}
