//! `threadcam-sim render` (issue 3, item 4): one synthetic thread image and its exact
//! ground truth.
//!
//! ```text
//! threadcam-sim render --out F.png [--truth F.json] [scene flags]
//! ```
//!
//! The scene flags are [`SceneArgs`] ([`super::args`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::args::SceneArgs;
use crate::render::{Scene, render};

/// `threadcam-sim render`: render one frame and its truth.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderArgs {
    /// Output image (format from the extension: .png, .tiff, .bmp).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Output truth JSON. Default: the image path with extension .json.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Print a machine-readable summary (JSON) on stdout instead of a line of text.
    #[arg(long)]
    pub json: bool,
    /// Scene parameters.
    #[command(flatten)]
    pub scene: SceneArgs,
}

pub(crate) fn write_frame(
    scene: &Scene,
    out: &Path,
    truth_path: &Path,
) -> Result<crate::render::Truth> {
    let (img, truth) = render(scene)?;
    img.save(out)
        .with_context(|| format!("writing image {}", out.display()))?;
    let json = truth.to_json().context("serialising truth")?;
    std::fs::write(truth_path, json)
        .with_context(|| format!("writing truth {}", truth_path.display()))?;
    Ok(truth)
}

pub(crate) fn summary(
    out: &Path,
    truth_path: &Path,
    t: &crate::render::Truth,
) -> serde_json::Value {
    serde_json::json!({
        "image": out.display().to_string(),
        "truth": truth_path.display().to_string(),
        "seed": t.seed,
        "width": t.image_width,
        "height": t.image_height,
        "pitch_mm": t.pitch_mm,
        "major_diameter_mm": t.major_diameter_mm,
        "minor_diameter_mm": t.minor_diameter_mm,
        "pitch_diameter_mm": t.pitch_diameter_mm,
        "included_angle_deg": t.included_angle_deg,
        "complete_teeth": t.teeth.iter().filter(|x| x.complete).count(),
        "contaminants": t.contaminants.len(),
    })
}

/// Run `threadcam-sim render`.
pub fn run_render(args: &RenderArgs) -> Result<()> {
    let scene = args.scene.to_scene()?;
    let truth_path = args
        .truth
        .clone()
        .unwrap_or_else(|| args.out.with_extension("json"));
    if truth_path == args.out {
        bail!("--truth must differ from --out");
    }
    let t = write_frame(&scene, &args.out, &truth_path)?;
    if args.json {
        println!("{}", summary(&args.out, &truth_path, &t));
    } else {
        println!(
            "{} ({}x{}): P {:.4} mm, D {:.4} mm, d {:.4} mm, d2 {:.4} mm, {:.3} deg, {} complete teeth, {} contaminants; truth {}",
            args.out.display(),
            t.image_width,
            t.image_height,
            t.pitch_mm,
            t.major_diameter_mm,
            t.minor_diameter_mm,
            t.pitch_diameter_mm,
            t.included_angle_deg,
            t.teeth.iter().filter(|x| x.complete).count(),
            t.contaminants.len(),
            truth_path.display()
        );
    }
    Ok(())
}
