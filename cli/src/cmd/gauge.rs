//! `threadcam gauge`: measure gauge blocks in images (issue 5 item 6), one CSV row
//! `kind,nominal,measured,position` per image, for `threadcam verify`. Every image is
//! tried: one that cannot be used (unreadable, not a regular file, another size than
//! the calibration's `image_size`, a file name that does not name the gauge) or whose
//! gauge cannot be measured is reported on stderr and skipped, the other rows are
//! printed; the exit code is then 2 if any image was bad input, else 3.
//!
//! Kinds (issue 17 item 5): `length`, `angle` (blocks), `pin` (a plain cylinder
//! across the field, its axis in the plate plane: the diameter through the calibrated
//! projection, [`measure::pin_diameter`]; `--planar` reports the apparent one) and
//! `plug` (a thread plug gauge: the thread measurement of `threadcam measure`, its
//! pitch diameter through the helix model; `--hand`, `--starts`, `--planar` as there).

use super::print_json;
use crate::BadInput;
use std::path::PathBuf;
use threadcam_host::calib::detect::GreyF32;
use threadcam_host::calib::{Calibration, WorldMap};
use threadcam_host::gauge::measure::{self, Block, measure_block};
use threadcam_host::measure::{HelixOptions, Mapping, ThreadHand};
use threadcam_protocol::AxisMode;

/// Arguments of `threadcam gauge`.
#[derive(clap::Args)]
pub struct Args {
    /// Images of one backlit block each.
    #[arg(required = true, value_name = "IMAGE")]
    images: Vec<PathBuf>,
    /// Calibration file (the blocks lie in its world plane).
    #[arg(long, value_name = "FILE")]
    calibration: PathBuf,
    /// The gauge: length:MM or angle:DEG (blocks), pin:MM (a gauge pin's true
    /// diameter) or plug:D2 (a thread plug gauge's certified pitch diameter). Default:
    /// from the file name as `threadcam-sim render-gauge` writes it
    /// (`length_20_p3_b.png`, `pin_10_p1.png`, `plug_25.2245_p1.png`).
    #[arg(long, value_name = "KIND:NOMINAL")]
    block: Option<String>,
    /// Pins and plugs: no projection model (a flat object in the plate plane): the
    /// diameter as seen in the plate.
    #[arg(long)]
    planar: bool,
    /// Plugs: hand of the thread's helix.
    #[arg(long, value_enum, default_value = "right")]
    hand: ThreadHand,
    /// Plugs: number of starts.
    #[arg(long, default_value_t = 1)]
    starts: u32,
    /// Position label for the CSV. Default: `pN` in the file name, else empty.
    #[arg(long)]
    position: Option<String>,
    /// Print JSON instead of CSV.
    #[arg(long)]
    json: bool,
}

/// What one image holds.
#[derive(Clone, Copy, Debug)]
enum Gauge {
    Block(Block),
    Pin,
    Plug,
}

fn parse_block(s: &str) -> Option<(Gauge, &'static str, f64)> {
    let (k, v) = s.split_once([':', '_'])?;
    let v: f64 = v
        .split('_')
        .next()?
        .parse()
        .ok()
        .filter(|x: &f64| x.is_finite() && *x > 0.0)?;
    match k {
        "length" => Some((Gauge::Block(Block::Length(v)), "length", v)),
        "angle" => Some((Gauge::Block(Block::Angle(v)), "angle", v)),
        "pin" => Some((Gauge::Pin, "pin", v)),
        "plug" => Some((Gauge::Plug, "plug", v)),
        _ => None,
    }
}

fn position_from_name(name: &str) -> Option<String> {
    name.split(['_', '.'])
        .find(|t| t.len() >= 2 && t.starts_with('p') && t[1..].chars().all(|c| c.is_ascii_digit()))
        .map(|t| t[1..].to_string())
}

/// Runs `threadcam gauge`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let cal = Calibration::load(&args.calibration).map_err(|e| BadInput(e.to_string()))?;
    let map = WorldMap::new(&cal).map_err(|e| BadInput(e.to_string()))?;
    if args.starts == 0 || args.starts > 16 {
        return Err(BadInput(format!("--starts {}: must be within 1..=16", args.starts)).into());
    }
    let helix = HelixOptions {
        hand: args.hand,
        starts: args.starts,
        planar: args.planar,
        ..HelixOptions::default()
    };
    let thread_map = Mapping::Calibrated(Box::new(map.clone()));
    // An invalid --block is the user's argument: refused at once, saying what it is.
    if let Some(b) = &args.block
        && parse_block(b).is_none()
    {
        return Err(BadInput(format!(
            "--block {b}: not a gauge: give length:MM, angle:DEG, pin:MM or plug:D2 with a number > 0"
        ))
        .into());
    }
    let mut rows = Vec::new();
    // Every image is tried (issue 18 item 13): one line on stderr per failure, the
    // exit code at the end (2 when an image was bad input, else 3).
    let mut failed = 0usize;
    let mut bad = 0usize;
    for path in &args.images {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let spec = args.block.clone().unwrap_or_else(|| name.clone());
        let Some((gauge, kind, nominal)) = parse_block(&spec) else {
            eprintln!(
                "threadcam: {}: the file name does not name the gauge (kind_NOMINAL_..., e.g. length_20_p3.png): give --block length:MM, angle:DEG, pin:MM or plug:D2",
                path.display()
            );
            bad += 1;
            continue;
        };
        let result = measure_one(path, gauge, &map, &thread_map, &helix, args.planar);
        let (measured, extra) = match result {
            Ok(m) => m,
            Err(GaugeFail::Bad(e)) => {
                eprintln!("threadcam: {}: {e}", path.display());
                bad += 1;
                continue;
            }
            Err(GaugeFail::NotMeasured(e)) => {
                eprintln!("threadcam: {}: not measured: {e}", path.display());
                failed += 1;
                continue;
            }
        };
        let position = args
            .position
            .clone()
            .or_else(|| position_from_name(&name))
            .unwrap_or_default();
        rows.push((
            path.display().to_string(),
            kind,
            nominal,
            measured,
            position,
            extra,
        ));
    }
    let done = if args.json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|(f, k, n, m, p, x)| {
                let mut v = serde_json::json!({"image": f, "kind": k, "nominal": n, "measured": m, "position": p});
                if let (Some(obj), Some(serde_json::Value::Object(more))) = (v.as_object_mut(), x) {
                    for (key, val) in more {
                        obj.insert(key.clone(), val.clone());
                    }
                }
                v
            })
            .collect();
        print_json(&v)
    } else {
        out!("kind,nominal,measured,position");
        for (_, k, n, m, p, _) in &rows {
            out!("{k},{n},{m:.6},{p}");
        }
        Ok(())
    };
    done?;
    let n = args.images.len();
    if bad > 0 {
        return Err(BadInput(format!(
            "{} of {n} images not measured ({bad} bad input)",
            bad + failed
        ))
        .into());
    }
    if failed > 0 {
        return Err(crate::NotMeasured(format!("{failed} of {n} images not measured")).into());
    }
    Ok(())
}

/// Why one image gave no row.
enum GaugeFail {
    /// The image cannot be used (unreadable, not a regular file, another size than the
    /// calibration's): bad input.
    Bad(String),
    /// The gauge was not found in it.
    NotMeasured(String),
}

/// Measures one image: the value and the JSON extras.
fn measure_one(
    path: &std::path::Path,
    gauge: Gauge,
    map: &WorldMap,
    thread_map: &Mapping,
    helix: &HelixOptions,
    planar: bool,
) -> Result<(f64, Option<serde_json::Value>), GaugeFail> {
    let grey_f32 = || -> Result<GreyF32, GaugeFail> {
        let img = GreyF32::open(path).map_err(|e| GaugeFail::Bad(e.to_string()))?;
        thread_map
            .check_image_size(img.width() as u32, img.height() as u32)
            .map_err(|e| GaugeFail::Bad(e.to_string()))?;
        Ok(img)
    };
    let not = |e: String| GaugeFail::NotMeasured(e);
    match gauge {
        Gauge::Block(block) => measure_block(&grey_f32()?, map, block)
            .map(|m| (m, None))
            .map_err(|e| not(e.to_string())),
        Gauge::Pin => measure::pin_diameter(&grey_f32()?, map, planar)
            .map(|m| {
                let extra = serde_json::json!({
                    "apparent": m.apparent_mm,
                    "axis_offset_mm": m.axis_offset_mm,
                    "axis_angle_deg": m.axis_angle_deg,
                    "model": m.model,
                });
                (m.diameter_mm, Some(extra))
            })
            .map_err(|e| not(e.to_string())),
        Gauge::Plug => {
            let img = threadcam_host::measure::load_grey(path).map_err(|e| {
                // The image error names the file already.
                let msg = e.to_string();
                let prefix = format!("{}: ", path.display());
                GaugeFail::Bad(msg.strip_prefix(&prefix).unwrap_or(&msg).to_string())
            })?;
            match threadcam_host::measure::measure_grey_with(
                &img,
                AxisMode::Auto,
                thread_map,
                helix,
            ) {
                Ok(m) => match m.params.pitch_diameter {
                    Some(e) => Ok((
                        e.value,
                        Some(serde_json::json!({
                            "uncertainty": e.uncertainty,
                            "model": if planar { "planar" } else { map.projection().0.name() },
                            "outline_correction_um": m
                                .outline_correction
                                .as_ref()
                                .and_then(|c| c.pitch_diameter_um),
                        })),
                    )),
                    None => Err(not("no pitch diameter measured".to_string())),
                },
                Err(threadcam_host::measure::MeasureError::Image(e)) => {
                    Err(GaugeFail::Bad(e.to_string()))
                }
                Err(e) => Err(not(e.to_string())),
            }
        }
    }
}
