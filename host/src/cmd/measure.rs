//! `threadcam measure`: image files through the device's vision pipeline in-process,
//! mapped to mm, thread parameters (issue 4 items 1-3).
//!
//! Exit codes: 0 every image measured; 2 bad input (unreadable, empty or too wide
//! image, bad calibration file, bad flag); 3 no thread measured in an image (the
//! message says which pipeline stage lost it). With several images every image is
//! tried; the exit code is that of the last failure, each failure one line on stderr
//! (the JSON array then holds `{"image", "error"}` objects for them).

use super::print_json;
use crate::{BadInput, NotMeasured};
use std::path::PathBuf;
use threadcam_host::calib::{Calibration, WorldMap};
use threadcam_host::measure::{self, Mapping, MeasureError, report};
use threadcam_protocol::AxisMode;

/// Axis direction to look for.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum AxisArg {
    /// Whichever direction has more flank points.
    Auto,
    /// Along the rows.
    Horizontal,
    /// Along the columns.
    Vertical,
}

/// Arguments of `threadcam measure`.
#[derive(clap::Args)]
pub struct Args {
    /// Image files (PNG, TIFF, BMP, JPEG; 8 or 16 bit; grey, or colour converted with
    /// the device's integer weighted average 77/150/29).
    #[arg(value_name = "IMAGE", required = true)]
    images: Vec<PathBuf>,
    /// Plain scale: world mm = pixel x S (a telecentric, aligned, undistorted camera).
    #[arg(
        long,
        value_name = "S",
        allow_hyphen_values = true,
        conflicts_with = "calibration",
        required_unless_present = "calibration"
    )]
    mm_per_px: Option<f64>,
    /// Calibration file (JSON: `homography`, optional `camera_matrix`, `distortion`):
    /// points are undistorted and mapped through H^-1.
    #[arg(long, value_name = "FILE")]
    calibration: Option<PathBuf>,
    /// Thread axis direction in the image.
    #[arg(long, value_enum, default_value = "auto")]
    axis: AxisArg,
    /// Print JSON: one object per image, an array for several images.
    #[arg(long)]
    json: bool,
}

fn mapping(args: &Args) -> Result<Mapping, BadInput> {
    if let Some(path) = &args.calibration {
        let cal = Calibration::load(path).map_err(|e| BadInput(e.to_string()))?;
        let map = WorldMap::new(&cal).map_err(|e| BadInput(e.to_string()))?;
        return Ok(Mapping::Calibrated(Box::new(map)));
    }
    match args.mm_per_px {
        Some(s) if s.is_finite() && s > 0.0 => Ok(Mapping::Scale(s)),
        Some(s) => Err(BadInput(format!(
            "--mm-per-px {s}: must be a positive finite number"
        ))),
        None => Err(BadInput("give --mm-per-px S or --calibration FILE".into())),
    }
}

/// Runs `threadcam measure`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let map = mapping(args)?;
    let axis = match args.axis {
        AxisArg::Auto => AxisMode::Auto,
        AxisArg::Horizontal => AxisMode::Horizontal,
        AxisArg::Vertical => AxisMode::Vertical,
    };
    let cal_name = args.calibration.as_ref().map(|p| p.display().to_string());
    let mut objects = vec![];
    let mut last_err: Option<anyhow::Error> = None;
    for path in &args.images {
        let name = path.display().to_string();
        let result = measure::load_grey(path)
            .map_err(MeasureError::from)
            .and_then(|img| measure::measure_grey(&img, axis, &map));
        match result {
            Ok(m) => {
                if args.json {
                    objects.push(report::json(
                        &name,
                        report::mapping_json(&map, cal_name.as_deref()),
                        &m,
                    ));
                } else {
                    out!("{}", report::text(&name, &m));
                }
            }
            Err(e) => {
                if args.json && args.images.len() > 1 {
                    objects.push(serde_json::json!({"image": name, "error": e.to_string()}));
                }
                if let Some(prev) = last_err.take() {
                    eprintln!("threadcam: {prev:#}");
                }
                last_err = Some(match e {
                    MeasureError::Image(e) => BadInput(e.to_string()).into(),
                    MeasureError::NoThread(_) => NotMeasured(format!("{name}: {e}")).into(),
                });
            }
        }
    }
    if args.json {
        if args.images.len() == 1 {
            if let Some(o) = objects.pop() {
                print_json(&o)?;
            }
        } else {
            print_json(&objects)?;
        }
    }
    last_err.map_or(Ok(()), Err)
}
