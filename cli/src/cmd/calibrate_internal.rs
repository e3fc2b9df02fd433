//! `threadcam calibrate-internal`: steps (b) and (c) of seed 001 sec. 4.2 on top of
//! a camera calibration (step a, `threadcam calibrate`): the laser plane and the two
//! mirror planes, added to the calibration JSON as `laser_plane` and `mirrors`
//! (issue 7 item 3; [`threadcam_internal::calib`]); with `--ghost`, the mirror's
//! ghost estimated on stripe frames through the new rig, as `ghost`; the blur (issue
//! 19 item 3): the lens PSF and the laser sheet separated by the width of the
//! straight stripe on the laser step's images at their several poses, as
//! `psf_sigma_px` and `sheet_mm` (with the fit as `blur_calibration`), which
//! `measure-internal` corrects the stripe centres with.

use super::print_json;
use crate::BadInput;
use std::path::PathBuf;
use threadcam_host::calib::detect::TargetSpec;
use threadcam_internal::calib::{CameraFile, Inputs, calibrate_internal};

/// Arguments of `threadcam calibrate-internal`.
#[derive(clap::Args)]
pub struct Args {
    /// Camera calibration (a `threadcam calibrate` output with `camera_matrix`); its
    /// keys are kept in the output.
    #[arg(long, value_name = "CAM.json")]
    camera: PathBuf,
    /// Laser step: stripe images (laser on, room dark), one per board pose (at least
    /// two poses along the laser axis, seed 4.2 b).
    #[arg(long, num_args = 1.., value_name = "IMG", required = true)]
    laser: Vec<PathBuf>,
    /// Laser step: the board image (laser off, board lit) of each pose, in the order
    /// of --laser.
    #[arg(long, num_args = 1.., value_name = "IMG", required = true)]
    laser_board: Vec<PathBuf>,
    /// The laser step's board: chessboard:COLSxROWS:SQUARE_MM or
    /// dots:COLSxROWS:PITCH_MM[:DIAMETER_MM].
    // The help text's brackets are the syntax, not links.
    #[allow(rustdoc::broken_intra_doc_links)]
    #[arg(long, value_name = "SPEC", default_value = "chessboard:8x6:4")]
    laser_target: TargetSpec,
    /// Mirror step: images each showing a target and its mirror image in one prism
    /// face (at least one per face; the face is found from the geometry).
    #[arg(long, num_args = 1.., value_name = "IMG", required = true)]
    mirror: Vec<PathBuf>,
    /// The mirror step's target (the diameter enables the dot-centroid correction).
    #[arg(long, value_name = "SPEC", default_value = "dots:7x5:2.5:1.25")]
    mirror_target: TargetSpec,
    /// Keep the closed-form mirror planes (skip the LM refinement on the
    /// reprojection of both views).
    #[arg(long)]
    no_refine: bool,
    /// Ghost step (optional): stripe images through the prism (a coupling, or any
    /// surface the fan lights), laser on as in measurement, same exposure. The
    /// mirror's ghost (the prism's front surface) is estimated on each through the
    /// new rig and the median stored as `ghost`: the device's column centroids are
    /// then corrected for it (`measure-internal`, extractor device).
    #[arg(long, num_args = 1.., value_name = "IMG")]
    ghost: Vec<PathBuf>,
    /// Rig calibration file to write (the camera file plus `laser_plane`, `mirrors`,
    /// and `ghost` with --ghost).
    #[arg(long, value_name = "RIG.json")]
    out: PathBuf,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

fn plane(p: &threadcam_internal::Plane) -> String {
    format!(
        "n ({:+.6}, {:+.6}, {:+.6})  d {:+.4} mm",
        p.n[0], p.n[1], p.n[2], p.d
    )
}

/// Runs the command.
pub fn run(a: &Args) -> anyhow::Result<()> {
    let bad = |e: threadcam_internal::calib::InternalCalibError| BadInput(e.to_string());
    // `--out` must not replace a file it is made from (issue 18 item 11).
    let inputs: Vec<&std::path::Path> = std::iter::once(&a.camera)
        .chain(&a.laser)
        .chain(&a.laser_board)
        .chain(&a.mirror)
        .chain(&a.ghost)
        .map(|p| p.as_path())
        .collect();
    threadcam_host::files::refuse_overwrite(&[&a.out], &inputs)
        .map_err(|e| BadInput(e.to_string()))?;
    let cam = CameraFile::load(&a.camera).map_err(bad)?;
    if a.laser.len() != a.laser_board.len() {
        return Err(bad(
            threadcam_internal::calib::InternalCalibError::LaserCountMismatch {
                boards: a.laser_board.len(),
                stripes: a.laser.len(),
            },
        )
        .into());
    }
    let inputs = Inputs {
        laser: a
            .laser_board
            .iter()
            .cloned()
            .zip(a.laser.iter().cloned())
            .collect(),
        laser_target: a.laser_target,
        mirror: a.mirror.clone(),
        mirror_target: a.mirror_target,
        refine: !a.no_refine,
    };
    let rep = calibrate_internal(&cam.camera, &inputs).map_err(bad)?;
    let mut rig = rep.rig(&cam);
    let (ghost, ghost_frames) = ghost_step(&a.ghost, &rig)?;
    rig.ghost = ghost;
    let blur = blur_step(&cam.camera, &rep.laser)?;
    (rig.psf_sigma_px, rig.sheet_mm) = if blur.determined {
        (Some(blur.psf_sigma_px), Some(blur.sheet_mm))
    } else {
        (None, None)
    };
    // Per laser image, its stripe's width (px; null: not measured).
    let psf_frames: Vec<Option<f64>> = rep
        .laser
        .poses
        .iter()
        .map(|p| {
            blur.images
                .iter()
                .find(|i| i.stripe_image == p.stripe_image)
                .map(|i| i.width_px)
        })
        .collect();
    let mut obj = cam.json.clone();
    rig.merge_into(&mut obj);
    // The fit behind the two keys (read by no one; a stale one is replaced).
    obj.insert("blur_calibration".into(), serde_json::json!(blur));
    let text = serde_json::to_string_pretty(&obj)? + "\n";
    threadcam_host::files::write_atomic(&a.out, text.as_bytes())
        .map_err(|e| BadInput(format!("cannot write {e}")))?;
    if a.json {
        return print_json(&serde_json::json!({
            "out": a.out.display().to_string(),
            "laser_plane": rep.laser.plane,
            "mirrors": rep.mirrors.iter().map(|m| serde_json::json!({"name": m.name, "n": m.plane.n, "d": m.plane.d})).collect::<Vec<_>>(),
            "ghost": rig.ghost,
            "ghost_frames": ghost_frames,
            "psf_sigma_px": rig.psf_sigma_px,
            "psf_sigma_sd_px": rig.psf_sigma_px.map(|_| blur.psf_sigma_sd_px),
            "sheet_mm": rig.sheet_mm,
            "sheet_sd_mm": rig.sheet_mm.map(|_| blur.sheet_sd_mm),
            "psf_frames": psf_frames,
            "blur": blur,
            "report": rep,
        }));
    }
    out!("laser plane  {}", plane(&rep.laser.plane));
    out!(
        "             {} stripe points on {} poses, RMS {:.2} um, max {:.2} um",
        rep.laser.points,
        rep.laser.poses.len(),
        rep.laser.rms_mm * 1e3,
        rep.laser.max_mm * 1e3
    );
    for m in &rep.mirrors {
        out!("mirror {:<5} {}", m.name, plane(&m.plane));
        out!(
            "             {} pairs in {} images, pair RMS {:.2} um{}",
            m.pairs,
            m.images,
            m.pair_rms_mm * 1e3,
            m.refined_rms_px.map_or_else(String::new, |r| format!(
                ", refined reprojection RMS {r:.3} px"
            ))
        );
    }
    if !a.ghost.is_empty() {
        match &rig.ghost {
            Some(g) => out!(
                "ghost        offset {:+.4} mm, peak {:.2} grey levels, sigma {:.3} px (stripe {:.3} px), background {:.2}; median of {} of {} images",
                g.offset_mm,
                g.peak,
                g.sigma_px,
                g.stripe_sigma_px,
                g.background,
                ghost_frames.iter().filter(|f| f.is_some()).count(),
                a.ghost.len()
            ),
            None => out!(
                "ghost        none stands out in the {} images: not stored",
                a.ghost.len()
            ),
        }
    }
    for i in &blur.images {
        out!(
            "stripe width {:.3} px at g {:.2} px/mm ({} points, {} outliers): {}",
            i.width_px,
            i.g_px_per_mm,
            i.points,
            i.outliers,
            i.stripe_image.display()
        );
    }
    if blur.determined {
        out!(
            "blur         PSF sigma {:.3} +- {:.3} px, sheet sigma {:.4} +- {:.4} mm{} (w^2 = sigma^2 + g^2 s^2 over {} images): stored as psf_sigma_px, sheet_mm",
            blur.psf_sigma_px,
            blur.psf_sigma_sd_px,
            blur.sheet_mm,
            blur.sheet_sd_mm,
            blur.held_at_zero
                .map_or(String::new(), |z| format!(" ({z} held at zero)")),
            blur.images.len()
        );
    } else {
        out!(
            "blur         {}; PSF sigma <= {:.3} px, sheet sigma <= {:.4} mm: psf_sigma_px and sheet_mm not stored",
            blur.reason.as_deref().unwrap_or("not determined"),
            blur.psf_sigma_max_px,
            blur.sheet_max_mm
        );
    }
    out!("wrote {}", a.out.display());
    Ok(())
}

/// The blur step (issue 19 item 3; [`threadcam_internal::calib::psf`]): the
/// lens PSF and the laser sheet separated by the least-squares fit of the straight
/// stripe's width over the laser poses (seed 4.2 b's images), `w^2 = sigma_psf^2 +
/// g^2 s^2` with `g` from each board's pose and the laser plane. Both are stored
/// when the poses separate them; otherwise neither (no correction rather than a
/// wrong one) and the fit's bounds are reported.
fn blur_step(
    cam: &threadcam_internal::calib::CameraModel,
    laser: &threadcam_internal::calib::LaserFit,
) -> anyhow::Result<threadcam_internal::calib::psf::BlurFit> {
    let (fit, _) = threadcam_internal::calib::psf::calibrate_blur(cam, laser)
        .map_err(|e| BadInput(e.to_string()))?;
    Ok(fit)
}

/// The ghost step: each image's estimate through `rig` (`None` where no ghost
/// stands out, or where it falls outside the ranges a rig file may hold) and their
/// median; an unreadable image or one the extractor refuses is bad input.
fn ghost_step(
    images: &[PathBuf],
    rig: &threadcam_internal::InternalRig,
) -> anyhow::Result<(
    Option<threadcam_internal::rig::GhostModel>,
    Vec<Option<threadcam_internal::rig::GhostModel>>,
)> {
    if images.is_empty() {
        return Ok((None, vec![]));
    }
    let rec = threadcam_internal::Reconstructor::new(rig)
        .map_err(|e| BadInput(format!("the calibrated rig does not reconstruct: {e}")))?;
    let mut each = vec![];
    for p in images {
        let img = threadcam_host::measure::load_grey(p).map_err(|e| BadInput(e.to_string()))?;
        let g = threadcam_internal::ghost_model(&img, &rec)
            .map_err(|e| BadInput(format!("{}: {e}", p.display())))?;
        each.push(g.filter(|g| g.problem().is_none()));
    }
    let found: Vec<_> = each.iter().flatten().copied().collect();
    // Each value's median lies within the range of the values, so it passes too.
    Ok((threadcam_internal::rig::GhostModel::median_of(&found), each))
}
