//! The internal sweep (issue 7 item 4, `internal_sweep`) with the blur calibrated
//! (issue 19 item 3) instead of taken from the truth: per frame, the laser step of
//! `render-internal-calib` is rendered for that frame's rig (its camera pose, its
//! sheet, its blur as the PSF; psf model, noise 1 grey level, the default three
//! boards at heights -25, -37, -49 mm; where the frame's camera pose leaves one out
//! of view, moved by up to 4 mm along X and/or their heights brought closer to -37
//! mm), `calibrate-internal`'s steps b and blur run on it (exact camera), and the
//! frame is measured three times with the truth's geometry and
//!
//! * the truth's `psf_sigma_px` and `sheet_mm`,
//! * the calibrated ones (neither when the fit does not separate them),
//! * what the blur step stored before (the median of Steger's `stripe_sigma_px` over
//!   the laser images as the PSF, no sheet).
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example internal_sweep_calibrated_blur -- 20 nospeckle
//! ```
//!
//! Arguments as `internal_sweep`'s (a frame count, `nospeckle`, `blur=LO-HI`, an
//! extractor name). Prints per frame the calibrated values and the tooth-height
//! errors, then the three summary tables.

use std::path::PathBuf;
use threadcam_hil_sim::internal::calib::{CalibScene, Steps};
use threadcam_hil_sim::internal::render_internal;
use threadcam_internal::{InternalRig, ProfileOptions, Reconstructor, measure_grey};
use threadcam_tests::calib_internal::{LASER_TARGET, scratch, true_camera};
use threadcam_tests::internal_sweep::{FrameErrors, SweepOptics, frame_with, summarise, truth_rig};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: u32 = args.iter().find_map(|a| a.parse().ok()).unwrap_or(20);
    // `frames=2,8,9`: only those.
    let only: Option<Vec<u32>> = args
        .iter()
        .find_map(|a| a.strip_prefix("frames="))
        .map(|l| l.split(',').filter_map(|x| x.parse().ok()).collect());
    let extractor = threadcam_tests::extractors::extractor_in(&args);
    let nospeckle = args.iter().any(|a| a == "nospeckle");
    let optics = SweepOptics::from_args(&args);
    let mut runs: [Vec<FrameErrors>; 3] = [vec![], vec![], vec![]];
    let (mut psf_err, mut sheet_err) = (vec![], vec![]);
    for i in 0..n {
        if only.as_ref().is_some_and(|o| !o.contains(&i)) {
            continue;
        }
        let (mut scene, mut img, mut truth) = frame_with(i, &optics);
        if nospeckle {
            scene.speckle = 0.0;
            (img, truth) = render_internal(&scene).expect("sweep scenes are valid");
        }
        // The laser step of this frame's rig.
        let mut cs = CalibScene {
            rig: scene.clone(),
            seed: u64::from(i),
            ..CalibScene::default()
        };
        cs.imaging.blur_px = scene.blur_px;
        let dir = scratch(&format!("sweep-blur-{i}"));
        let steps = Steps {
            camera: false,
            laser: true,
            mirror: false,
        };
        // The default boards; where a frame's camera pose leaves one out of the
        // image (or the stripe off the print), the three moved together (as one
        // would place them in view): the first placement that calibrates.
        let default_boards = cs.laser_boards.clone();
        let spec = LASER_TARGET.parse().expect("valid spec");
        let mut found = None;
        let mut last_err = String::new();
        'place: for zs in [1.0, 0.75, 0.5] {
            for dx in [0.0, -2.0, -4.0, -6.0] {
                cs.laser_boards = default_boards
                    .iter()
                    .map(|b| {
                        let mut b = *b;
                        b.centre_mm[0] += dx;
                        b.centre_mm[2] = -37.0 + (b.centre_mm[2] + 37.0) * zs;
                        b
                    })
                    .collect();
                let set = match threadcam_hil_sim::internal::calib::render_calib(&cs, steps) {
                    Ok(s) => s,
                    Err(e) => {
                        last_err = e.to_string();
                        continue;
                    }
                };
                for (name, im) in &set.images {
                    im.save(dir.join(name)).expect("scratch folder is writable");
                }
                let t = set.truth;
                let cam = true_camera(&t);
                let pairs: Vec<(PathBuf, PathBuf)> = t
                    .laser_views
                    .iter()
                    .map(|v| (dir.join(&v.board_image), dir.join(&v.stripe_image)))
                    .collect();
                match threadcam_internal::calib::fit_laser_plane(&cam, &pairs, &spec) {
                    Ok(laser) => {
                        if dx != 0.0 || zs != 1.0 {
                            eprintln!(
                                "frame {i:2}: boards moved {dx:+} mm along X, heights -37 +- {:.0} mm, to be in view",
                                12.0 * zs
                            );
                        }
                        found = Some((cam, pairs, laser));
                        break 'place;
                    }
                    Err(e) => last_err = e.to_string(),
                }
            }
        }
        let Some((cam, pairs, laser)) = found else {
            eprintln!("frame {i:2}: no board placement calibrates for this rig: {last_err}");
            continue;
        };
        let (fit, _) =
            threadcam_internal::calib::psf::calibrate_blur(&cam, &laser).expect("readable");
        let steger: Vec<f64> = pairs
            .iter()
            .filter_map(|(_, s)| {
                let g = image::open(s).ok()?.to_luma8();
                threadcam_internal::steger::extract(
                    &g,
                    &threadcam_internal::StegerOptions::default(),
                )
                .ok()
                .map(|e| e.stripe_sigma_px)
            })
            .collect();
        let _ = std::fs::remove_dir_all(&dir);
        let mut st = steger.clone();
        st.sort_by(f64::total_cmp);
        let old_psf = st.get(st.len() / 2).copied();
        let truth_r = truth_rig(&truth);
        let cal = InternalRig {
            psf_sigma_px: fit.determined.then_some(fit.psf_sigma_px),
            sheet_mm: fit.determined.then_some(fit.sheet_mm),
            ..truth_r.clone()
        };
        let old = InternalRig {
            psf_sigma_px: old_psf,
            sheet_mm: None,
            ..truth_r.clone()
        };
        if fit.determined {
            psf_err.push(fit.psf_sigma_px - scene.blur_px);
            sheet_err.push(fit.sheet_mm - scene.sheet_mm);
        }
        let mut th = [f64::NAN; 3];
        for (k, rig) in [&truth_r, &cal, &old].into_iter().enumerate() {
            let rec = Reconstructor::new(rig).expect("truth rig reconstructs");
            let mut f = FrameErrors::unmeasured(i, scene.coupling.name());
            match measure_grey(&img, &rec, &extractor, &ProfileOptions::default()) {
                Ok(run) => f.record(&run.measurement.parameters(), &truth),
                Err(e) => f.failure = Some(e.to_string()),
            }
            th[k] = f.tooth_height_um.unwrap_or(f64::NAN);
            runs[k].push(f);
        }
        eprintln!(
            "frame {i:2}: psf {:.3} px sheet {:.4} mm; calibrated {} psf {:.3} +- {:.3} px sheet {:.4} +- {:.4} mm; old step psf {:.3} px; tooth height error truth rig {:+.2} um, calibrated {:+.2} um, old step {:+.2} um",
            scene.blur_px,
            scene.sheet_mm,
            if fit.determined {
                ""
            } else {
                "(not determined)"
            },
            fit.psf_sigma_px,
            fit.psf_sigma_sd_px,
            fit.sheet_mm,
            fit.sheet_sd_mm,
            old_psf.unwrap_or(f64::NAN),
            th[0],
            th[1],
            th[2]
        );
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let maxabs = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    println!(
        "calibrated blur over {} frames: psf error rms {:.4} px max {:.4} px; sheet error rms {:.5} mm max {:.5} mm",
        psf_err.len(),
        rms(&psf_err),
        maxabs(&psf_err),
        rms(&sheet_err),
        maxabs(&sheet_err)
    );
    for (name, r) in ["truth rig", "calibrated blur", "old blur step"]
        .iter()
        .zip(&runs)
    {
        println!("\n{name}:\n{}", summarise(r).table());
    }
}
