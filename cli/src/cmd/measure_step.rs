//! `threadcam measure-step`: the seed's accuracy check of the internal rig (seed 001
//! sec. 5.2, Fig. 11): the laser stripe across a ceramic step block in front of a prism
//! face, reconstructed through the calibrated rig, the height of the middle step above
//! the lower one (`step_height_mm`, the seed's 10 mm standard) with its uncertainty
//! and the per-point errors of Fig. 11 (d).
//!
//! With several frames each is measured and reported; with `--combine` they are one
//! block slid along the face between them, reported as one measurement: the means
//! with the standard errors of their scatter (`internal::step::combine_steps`).
//!
//! Exit codes (as `measure-internal`): 0 measured; 2 bad input (unreadable image, bad
//! calibration, bad option, an image of another size than the rig's `image_size`: one
//! line on stderr); 3 nothing measurable (fewer than two steps in the frame; the line
//! says what was found), or steps that cannot be the block's: a step's line-fit
//! residuals beyond `MAX_RESIDUAL_BAND_FRACTION` of the band (points filling the band
//! as noise does), or a height outside the plausibility band `--nominal-mm` ±
//! `--plausible-pct` (default 10 %); the line says which check failed. With several images every image
//! is tried and the exit code is that of the last failure. With `--combine`: 0 when the
//! combination is made (frames without two steps are left out and named, on stderr
//! and in the JSON); 2 bad input as above, fewer than 2 frames given, or frames
//! through different prism faces; 3 fewer than 2 frames usable (measured, and left
//! after rejection).

use super::measure_internal::{ExtractorArg, RigArgs};
use super::print_json;
use crate::{BadInput, NotMeasured};
use std::path::PathBuf;
use threadcam_host::measure::load_grey;
use threadcam_internal::revolution::{CombineError, MIN_FRAMES};
use threadcam_internal::step::{
    StepCombined, StepMeasurement, StepOptions, StepRun, combine_steps, measure_step,
};

/// Arguments of `threadcam measure-step`.
#[derive(clap::Args)]
pub struct Args {
    /// Frames of the laser stripe on the step block through the prism (PNG, TIFF, BMP,
    /// JPEG; grey).
    #[arg(value_name = "IMAGE", required = true, num_args = 1..)]
    images: Vec<PathBuf>,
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
    /// Plausibility band: a step height farther than this from --nominal-mm (percent
    /// of it) is refused (exit 3), whatever its fit says: not the block named, or no
    /// block. (0, 100].
    #[arg(long, value_name = "PCT", default_value_t = 100.0 * threadcam_internal::step::PLAUSIBLE_FRACTION, allow_hyphen_values = true)]
    plausible_pct: f64,
    /// Points dropped at each end of a step, along the stripe (mm).
    #[arg(long, value_name = "MM", default_value_t = StepOptions::default().trim_mm, allow_hyphen_values = true)]
    trim_mm: f64,
    /// Half-width of a step's band about its line (mm).
    #[arg(long, value_name = "MM", default_value_t = StepOptions::default().band_mm, allow_hyphen_values = true)]
    band_mm: f64,
    /// Print JSON: one object per image, an array for several (with `--combine`: one
    /// object, the combination, with each frame's figures in `frames.each`).
    #[arg(long)]
    json: bool,
    /// The frames are one block slid along the prism face between them (new speckle in
    /// each, the same step): report one measurement, the means over the frames with the
    /// standard error of their scatter. Frames without two steps are left out and
    /// named; an outlying frame is rejected and named. Needs 2 frames or more. One
    /// frame is speckle-limited (about 13 um rms on the simulator's frames); the 2 um
    /// of the seed's check takes a few hundred (BENCHMARKS.md "Step block").
    #[arg(long)]
    combine: bool,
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
            "outside_prism": run.dropped.outside_prism,
            "beside_ridge": run.dropped.beside_ridge,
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

/// The JSON of a `--combine` run.
fn combined_json(
    c: &StepCombined,
    measured: &[(String, StepMeasurement)],
    failed: &[(String, String)],
    extractor: &str,
) -> serde_json::Value {
    let name_of = |i: usize| measured[i].0.as_str();
    let each: Vec<serde_json::Value> = measured
        .iter()
        .enumerate()
        .map(|(i, (name, m))| {
            serde_json::json!({
                "image": name,
                "used": c.used.contains(&i),
                "face": m.face.name(),
                "step_height_mm": m.step_height_mm,
                "plane_distance_mm": m.plane_distance_mm,
                "uncertainty": {
                    "k": 1,
                    "step_height_mm": m.step_height_se_mm,
                    "plane_distance_mm": m.plane_distance_se_mm,
                },
            })
        })
        .collect();
    let (rejected, failed_json) =
        crate::report::combined::rejected_and_failed_json(&c.rejected, name_of, failed);
    serde_json::json!({
        "combined": true,
        "step_height_mm": c.step_height_mm,
        "plane_distance_mm": c.plane_distance_mm,
        "uncertainty": {
            "k": 1,
            "kind": "Type A: standard error of the mean from the scatter of the frames used (sd / sqrt(n)), never below what the frames' own fits predict for the mean (uncertainty.predicted_from_fits); covers what varies between frames (speckle, noise), not calibration or extractor bias that repeats; one frame's fit standard error instead where the frames are not independent views (frames.independent false)",
            "step_height_mm": c.step_height_se_mm,
            "plane_distance_mm": c.plane_distance_se_mm,
            "predicted_from_fits": c.predicted_se,
        },
        "nominal_mm": measured.first().map(|(_, m)| m.nominal_mm),
        "frame_sd": c.frame_sd,
        "frames": {
            "given": measured.len() + failed.len(),
            "measured": measured.len(),
            "used": c.used.len(),
            "independent": c.independent,
            "rejected": rejected,
            "failed": failed_json,
            "each": each,
        },
        "extractor": extractor,
    })
}

fn combined_text(c: &StepCombined, measured: &[(String, StepMeasurement)], given: usize) -> String {
    let mut t = format!(
        "combined over {given} frames ({} measured, {} used)",
        measured.len(),
        c.used.len()
    );
    t.push_str(&crate::report::combined::rejected_text(&c.rejected, |i| {
        measured[i].0.as_str()
    }));
    t.push_str(&format!(
        "\n  step height (middle - lower)  {:.4} mm ± {:.4} (k=1, {})\n  plane distance (parallel fit) {:.4} mm ± {:.4}\n  one frame's sd: step height {:.1} um, plane distance {:.1} um",
        c.step_height_mm,
        c.step_height_se_mm,
        if c.independent {
            "the frames' scatter"
        } else {
            "one frame's: the frames are not independent views"
        },
        c.plane_distance_mm,
        c.plane_distance_se_mm,
        c.frame_sd.step_height_mm * 1e3,
        c.frame_sd.plane_distance_mm * 1e3,
    ));
    t
}

/// Runs `threadcam measure-step`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if args.combine && args.images.len() < MIN_FRAMES {
        return Err(BadInput(format!("--combine needs at least {MIN_FRAMES} frames")).into());
    }
    let rec = args.rig.rig()?;
    let extractor = args.rig.extractor()?;
    let opt = StepOptions {
        nominal_mm: args.nominal_mm,
        trim_mm: args.trim_mm,
        band_mm: args.band_mm,
        plausible_fraction: args.plausible_pct / 100.0,
        ..StepOptions::default()
    };
    let ex = match args.rig.extractor {
        ExtractorArg::Device => "device",
        ExtractorArg::Steger => "steger",
    };
    // Steger's centre mode beside the extractor's name in every JSON object.
    let with_centre_mode = |mut o: serde_json::Value| {
        if let (ExtractorArg::Steger, Some(obj)) = (args.rig.extractor, o.as_object_mut()) {
            obj.insert(
                "centre_mode".into(),
                serde_json::json!(args.rig.centre_mode.mode()),
            );
        }
        o
    };
    let count = args.images.len();
    let mut objects = vec![];
    let mut last_err: Option<anyhow::Error> = None;
    let mut measured: Vec<(String, StepMeasurement)> = vec![];
    let mut failed: Vec<(String, String)> = vec![];
    for path in &args.images {
        let name = path.display().to_string();
        let result = load_grey(path)
            .map_err(|e| anyhow::Error::from(BadInput(e.to_string())))
            .and_then(|img| {
                super::measure_internal::check_rig_size(&rec, img.dimensions(), &name)?;
                Ok(img)
            })
            .and_then(|img| {
                measure_step(&img, &rec, &extractor, &opt).map_err(|e| {
                    if e.is_bad_input() {
                        anyhow::Error::from(BadInput(format!("{name}: {e}")))
                    } else {
                        NotMeasured(format!("{name}: no step height measured: {e}")).into()
                    }
                })
            });
        match result {
            Ok(run) if args.combine => measured.push((name, run.measurement)),
            Ok(run) if args.json => objects.push(with_centre_mode(json(&name, &run, ex))),
            Ok(run) => out!("{}", text(&name, &run)),
            Err(e) if args.combine && e.downcast_ref::<NotMeasured>().is_some() => {
                let why = crate::report::combined::left_out_reason(&name, &e);
                failed.push((name, why));
            }
            Err(e) => {
                if args.json && count > 1 {
                    objects.push(serde_json::json!({"image": name, "error": format!("{e:#}")}));
                }
                if let Some(prev) = last_err.take() {
                    eprintln!("threadcam: {prev:#}");
                }
                last_err = Some(e);
            }
        }
    }
    if args.combine {
        crate::report::combined::say_left_out(&failed);
        // Bad input (an unreadable image) is not combined around: exit 2.
        if let Some(e) = last_err {
            return Err(e);
        }
        let refs: Vec<&StepMeasurement> = measured.iter().map(|(_, m)| m).collect();
        let c = combine_steps(&refs).map_err(|e| match e {
            // Frames the user should not have combined: bad input.
            CombineError::MixedFace(..) => anyhow::Error::from(BadInput(format!("--combine: {e}"))),
            _ => NotMeasured(format!("--combine: {e}")).into(),
        })?;
        if !c.independent {
            eprintln!(
                "threadcam: --combine: the frames scatter far less than one frame's own uncertainty (the same speckle: was the block moved between them?); one frame's standard error is kept"
            );
        }
        if args.json {
            print_json(&with_centre_mode(combined_json(&c, &measured, &failed, ex)))?;
        } else {
            out!("{}", combined_text(&c, &measured, count));
        }
        return Ok(());
    }
    if args.json {
        if count == 1 {
            if let Some(o) = objects.first() {
                print_json(o)?;
            }
        } else {
            print_json(&serde_json::Value::Array(objects))?;
        }
    }
    last_err.map_or(Ok(()), Err)
}
