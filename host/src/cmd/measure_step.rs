//! `threadcam measure-step`: the seed's accuracy check of the internal rig (seed 001
//! sec. 5.2, Fig. 11): the laser stripe across a ceramic step block in front of a prism
//! face, reconstructed through the calibrated rig, the height of the middle step above
//! the lower one (`step_height_mm`, the seed's 10 mm standard) with its uncertainty
//! and the per-point errors of Fig. 11 (d).
//!
//! Exit codes (as `measure-internal`): 0 measured; 2 bad input (unreadable image, bad
//! calibration, bad option: one line on stderr); 3 nothing measurable (fewer than two
//! steps in the frame; the line says what was found).

use super::measure_internal::{ExtractorArg, RigArgs};
use super::print_json;
use crate::{BadInput, NotMeasured};
use std::path::PathBuf;
use threadcam_host::internal::step::{StepOptions, StepRun, measure_step};
use threadcam_host::measure::load_grey;

/// Arguments of `threadcam measure-step`.
#[derive(clap::Args)]
pub struct Args {
    /// Frame of the laser stripe on the step block through the prism (PNG, TIFF, BMP,
    /// JPEG; grey).
    #[arg(value_name = "IMAGE")]
    image: PathBuf,
    #[command(flatten)]
    rig: RigArgs,
    /// Nominal middle-lower height for the per-point errors (mm).
    #[arg(
        long,
        value_name = "MM",
        default_value_t = 10.0,
        allow_hyphen_values = true
    )]
    nominal_mm: f64,
    /// Points dropped at each end of a step, along the stripe (mm).
    #[arg(long, value_name = "MM", default_value_t = StepOptions::default().trim_mm, allow_hyphen_values = true)]
    trim_mm: f64,
    /// Half-width of a step's band about its line (mm).
    #[arg(long, value_name = "MM", default_value_t = StepOptions::default().band_mm, allow_hyphen_values = true)]
    band_mm: f64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// The JSON object of a measured frame (keys: README "threadcam measure-step").
pub fn json(name: &str, run: &StepRun, extractor: &str) -> serde_json::Value {
    let m = &run.measurement;
    serde_json::json!({
        "image": name,
        "step_height_mm": m.step_height_mm,
        "plane_distance_mm": m.plane_distance_mm,
        "mirror_parallel_mm": m.mirror_parallel_mm,
        "upper_middle_mm": m.upper_middle_mm,
        "uncertainty": {
            "k": 1,
            "kind": "standard errors of the line fits, inflated for neighbouring points' correlated errors; calibration and repeating extractor bias not included",
            "step_height_mm": m.step_height_se_mm,
            "plane_distance_mm": m.plane_distance_se_mm,
        },
        "nominal_mm": m.nominal_mm,
        "point_errors_um": m.errors,
        "parallelism_deg": m.parallelism_deg,
        "tilt_to_face_deg": m.tilt_to_face_deg,
        "face": m.face.name(),
        "steps": m.steps,
        "points": {
            "extracted": run.points_px.len(),
            "reconstructed": run.real.len(),
            "outside_prism": run.dropped,
            "through_face": m.face_points,
            "on_no_step": m.unassigned,
        },
        "extractor": extractor,
        // The ghost taken off the frame (Steger's rig-ghost) or off the device's
        // centroids (the rig's model); null when not.
        "ghost": run.ghost,
        "ghost_correction": run.ghost_correction,
        "elapsed_ms": run.elapsed_ms,
    })
}

fn text(name: &str, run: &StepRun) -> String {
    let m = &run.measurement;
    let mut t = format!(
        "{name}: {} stripe points ({} reconstructed, {} through {})\n  step height (middle - lower)  {:.4} mm ± {:.4} (k=1)\n  plane distance (parallel fit) {:.4} mm ± {:.4}\n  point errors vs {} mm: max {:.1} um, mean {:+.1} um, rms {:.1} um, std {:.1} um",
        run.points_px.len(),
        run.real.len(),
        m.face_points,
        m.face.name(),
        m.step_height_mm,
        m.step_height_se_mm,
        m.plane_distance_mm,
        m.plane_distance_se_mm,
        m.nominal_mm,
        m.errors.max_abs_um,
        m.errors.mean_um,
        m.errors.rms_um,
        m.errors.std_um,
    );
    if let Some(u) = m.upper_middle_mm {
        t.push_str(&format!("\n  upper - middle                {u:.4} mm"));
    }
    for s in &m.steps {
        t.push_str(&format!(
            "\n  {:<6} {} points over {:.1} mm, line rms {:.1} um, {:.3} mm from the face",
            s.name, s.points, s.length_mm, s.rms_um, s.face_distance_mm
        ));
    }
    t
}

/// Runs `threadcam measure-step`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let rec = args.rig.rig()?;
    let extractor = args.rig.extractor()?;
    let opt = StepOptions {
        nominal_mm: args.nominal_mm,
        trim_mm: args.trim_mm,
        band_mm: args.band_mm,
        ..StepOptions::default()
    };
    let name = args.image.display().to_string();
    let img = load_grey(&args.image).map_err(|e| BadInput(e.to_string()))?;
    let run = measure_step(&img, &rec, &extractor, &opt).map_err(|e| {
        if e.is_bad_input() {
            anyhow::Error::from(BadInput(format!("{name}: {e}")))
        } else {
            NotMeasured(format!("{name}: no step height measured: {e}")).into()
        }
    })?;
    if args.json {
        let ex = match args.rig.extractor {
            ExtractorArg::Device => "device",
            ExtractorArg::Steger => "steger",
        };
        let mut o = json(&name, &run, ex);
        if let (ExtractorArg::Steger, Some(obj)) = (args.rig.extractor, o.as_object_mut()) {
            obj.insert(
                "centre_mode".into(),
                serde_json::json!(args.rig.centre_mode.mode()),
            );
        }
        print_json(&o)?;
    } else {
        out!("{}", text(&name, &run));
    }
    Ok(())
}
