//! `threadcam map`: pixel -> world mm through a calibration file, or back (issue 5
//! item 4).

use super::print_json;
use crate::BadInput;
use std::io::Read;
use std::path::PathBuf;
use threadcam_host::calib::{Calibration, WorldMap};

/// Arguments of `threadcam map`.
#[derive(clap::Args)]
pub struct Args {
    /// Calibration file (JSON: `homography`, optional `camera_matrix`, `distortion`).
    #[arg(long, value_name = "FILE")]
    calibration: PathBuf,
    /// World mm -> (distorted) pixel instead of pixel -> world mm.
    #[arg(long)]
    inverse: bool,
    /// Print JSON: an array of {"u", "v", "x_mm", "y_mm"}.
    #[arg(long)]
    json: bool,
    /// Coordinate pairs: U V ... (pixels) or, with --inverse, X Y ... (mm). Read
    /// from stdin (whitespace-separated) when none are given.
    #[arg(value_name = "U V", allow_negative_numbers = true)]
    coords: Vec<String>,
}

fn parse_pairs(tokens: &[&str]) -> Result<Vec<(f64, f64)>, BadInput> {
    let nums = tokens
        .iter()
        .map(|t| match t.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(BadInput(format!("`{t}` is not a finite number"))),
        })
        .collect::<Result<Vec<f64>, _>>()?;
    if nums.is_empty() || nums.len() % 2 != 0 {
        return Err(BadInput(format!(
            "{} numbers given: coordinates come in pairs",
            nums.len()
        )));
    }
    Ok(nums.chunks_exact(2).map(|c| (c[0], c[1])).collect())
}

/// Runs `threadcam map`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let cal = Calibration::load(&args.calibration).map_err(|e| BadInput(e.to_string()))?;
    let map = WorldMap::new(&cal).map_err(|e| BadInput(e.to_string()))?;
    let mut stdin_text = String::new();
    let tokens: Vec<&str> = if args.coords.is_empty() {
        std::io::stdin()
            .read_to_string(&mut stdin_text)
            .map_err(|e| BadInput(format!("stdin: {e}")))?;
        stdin_text.split_whitespace().collect()
    } else {
        args.coords.iter().map(String::as_str).collect()
    };
    let pairs = parse_pairs(&tokens)?;
    let mut rows = Vec::with_capacity(pairs.len());
    for (a, b) in pairs {
        let r = if args.inverse {
            map.world_to_pixel(a, b).map(|(u, v)| (u, v, a, b))
        } else {
            map.pixel_to_world(a, b).map(|(x, y)| (a, b, x, y))
        };
        rows.push(r.map_err(|e| BadInput(e.to_string()))?);
    }
    if args.json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|(u, v, x, y)| serde_json::json!({"u": u, "v": v, "x_mm": x, "y_mm": y}))
            .collect();
        print_json(&v)
    } else {
        for (u, v, x, y) in rows {
            if args.inverse {
                out!("{u:.6} {v:.6}");
            } else {
                out!("{x:.6} {y:.6}");
            }
        }
        Ok(())
    }
}
