//! Issue 7's last target, "reconstruction of the seed's 10 mm step block to 2 um" (seed
//! 001 sec. 5.2, Fig. 11), with the rig from the truth (a perfect calibration):
//!
//! - the truth pixels of a step frame give the exact height (the algorithm on perfect
//!   data);
//! - TARGET: on speckle-free frames (`threadcam_tests::step_sweep`: noise seed, noise
//!   1-4, stripe width, blur, mirror ghost, block pose and face varied), the device
//!   extractor's height is within 2 um of the truth on every frame;
//! - REGRESSION GUARD, NOT THE TARGET: with the sweep's speckle (0.1-0.3) the target is
//!   missed (BENCHMARKS.md: rms 13 um, max 41 um over 20 frames); the guard holds the
//!   measured figures so a regression shows;
//! - the CLI: JSON keys, exit codes 2 and 3.

mod common;

use common::threadcam;
use serde_json::Value;
use threadcam_hil_sim::internal::step_block::{Surface, render_step};
use threadcam_internal::Reconstructor;
use threadcam_internal::step::{StepOptions, measure_points};
use threadcam_tests::step_sweep::{frame_scene, run_frame, truth_rig};

/// The issue's target (um).
const TARGET_UM: f64 = 2.0;

#[test]
fn truth_pixels_give_the_exact_step_height() {
    for i in [0, 3, 5] {
        let (_, truth) = render_step(&frame_scene(i)).unwrap();
        let rec = Reconstructor::new(&truth_rig(&truth)).unwrap();
        let px: Vec<(f64, f64)> = truth
            .points
            .iter()
            .filter(|p| p.visible && p.surface != Surface::Other)
            .map(|p| (p.px[0], p.px[1]))
            .collect();
        let (real, dropped) = rec.points(&px);
        // Every truth pixel has its 3D point; a few beside the prism's ridge or edges
        // are left out (`Reconstructor::points`). The rest are the truth's
        // camera-frame points (paired by the same rule).
        assert_eq!(dropped.outside_prism, 0, "frame {i}");
        assert!(
            dropped.beside_ridge * 20 < px.len(),
            "frame {i}: {dropped:?} of {}",
            px.len()
        );
        let truth_pts: Vec<_> = truth
            .points
            .iter()
            .filter(|p| p.visible && p.surface != Surface::Other)
            .filter(|p| {
                rec.point(p.px[0], p.px[1])
                    .is_ok_and(|q| rec.clear_of_ridge(p.px[0], p.px[1], q.face))
            })
            .collect();
        assert_eq!(real.len(), truth_pts.len());
        for (r, t) in real.iter().zip(&truth_pts) {
            let e = (r.real_mm - nalgebra::Vector3::from(t.real_camera_mm)).norm();
            assert!(e < 1e-6, "frame {i}: point error {e} mm");
        }
        let m = measure_points(&real, &rec, &StepOptions::default()).unwrap();
        for (name, v) in [
            ("step_height", m.step_height_mm),
            ("plane_distance", m.plane_distance_mm),
        ] {
            assert!(
                (v - truth.line_distance_mm).abs() < 1e-6,
                "frame {i}: {name} {v} vs {}",
                truth.line_distance_mm
            );
        }
        let up = m.upper_middle_mm.unwrap_or(truth.upper_middle_mm);
        assert!((up - truth.upper_middle_mm).abs() < 1e-6, "upper {up}");
    }
}

#[test]
fn speckle_free_frames_meet_the_2um_target() {
    let mut worst: f64 = 0.0;
    for i in 0..6 {
        let (r, _) = run_frame(i, true, false, None);
        let e = r
            .step_height_um
            .unwrap_or_else(|| panic!("frame {i}: {:?}", r.failure));
        let p = r.plane_distance_um.unwrap_or(f64::NAN);
        eprintln!("frame {i}: step height {e:+.2} um, plane distance {p:+.2} um");
        assert!(e.abs() <= TARGET_UM, "frame {i}: step height {e:+.2} um");
        assert!(p.abs() <= TARGET_UM, "frame {i}: plane distance {p:+.2} um");
        worst = worst.max(e.abs()).max(p.abs());
    }
    eprintln!("speckle-free: worst {worst:.2} um");
}

/// REGRESSION GUARD, NOT THE TARGET. With speckle the 2 um target is MISSED on single
/// frames (BENCHMARKS.md "Step block"): the speckle moves each stripe centre by about
/// 0.16 px, 20-30 um along the step normal at this rig's 0.13 mm/px, and a 20 mm step
/// gives about 200 columns, and neighbouring columns share the speckle, so one frame's
/// standard uncertainty is 6-20 um (with the correlation factor; 4-10 um without, which
/// left errors of up to 5.8 of them). The guard: every frame within 50 um (measured max
/// 41 um) and within 4 standard uncertainties of the truth (measured max 3.5 over the
/// 20 sweep frames), and the stated uncertainty not below 3 um.
#[test]
fn speckled_frames_regression_guard() {
    for i in 0..6 {
        let (r, _) = run_frame(i, false, false, None);
        let (Some(e), Some(se)) = (r.plane_distance_um, r.plane_distance_se_um) else {
            panic!("frame {i}: {:?}", r.failure);
        };
        eprintln!("frame {i}: plane distance {e:+.2} um (se {se:.2})");
        assert!(e.abs() <= 50.0, "frame {i}: {e:+.2} um");
        assert!(e.abs() <= 4.0 * se, "frame {i}: {e:+.2} um, se {se:.2}");
        assert!(se >= 3.0, "frame {i}: se {se:.2} um");
    }
}

#[test]
fn measure_step_cli_json_and_exit_codes() {
    let dir = std::env::temp_dir().join(format!("threadcam-mstep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut scene = frame_scene(0);
    scene.rig.speckle = 0.0;
    let (img, truth) = render_step(&scene).unwrap();
    let png = dir.join("s.png");
    let tj = dir.join("s.json");
    img.save(&png).unwrap();
    std::fs::write(&tj, truth.to_json().unwrap()).unwrap();
    for ex in ["device", "steger"] {
        let (code, out, err) = threadcam(&[
            "measure-step",
            png.to_str().unwrap(),
            "--truth-rig",
            tj.to_str().unwrap(),
            "--extractor",
            ex,
            "--json",
        ]);
        assert_eq!(code, Some(0), "{err}");
        let v: Value = serde_json::from_str(&out).unwrap();
        let h = v["step_height_mm"].as_f64().unwrap();
        assert!((h - 10.0).abs() < 2e-3, "{ex}: {h}");
        assert!(v["uncertainty"]["step_height_mm"].as_f64().unwrap() > 0.0);
        assert!(v["points"]["beside_ridge"].is_u64(), "{}", v["points"]);
        for key in ["plane_distance_mm", "point_errors_um", "steps", "face"] {
            assert!(v.get(key).is_some(), "missing {key}");
        }
        assert_eq!(v["face"], "I1");
        assert_eq!(v["extractor"], ex);
        // Frame 0 has the default ghost: the device's centroids are corrected for it
        // by the truth rig's model.
        assert!(v.get("ghost").is_some() && v.get("ghost_correction").is_some());
        if ex == "device" {
            assert!(scene.rig.stray > 0.0);
            let c = &v["ghost_correction"];
            assert!(c["corrected"].as_u64().unwrap() > 100, "{c}");
        }
    }
    // Bad input: exit 2, one line.
    let missing = dir.join("nope.png");
    for args in [
        vec![
            "measure-step",
            missing.to_str().unwrap(),
            "--truth-rig",
            tj.to_str().unwrap(),
        ],
        vec![
            "measure-step",
            png.to_str().unwrap(),
            "--calib",
            png.to_str().unwrap(),
        ],
        vec![
            "measure-step",
            png.to_str().unwrap(),
            "--truth-rig",
            tj.to_str().unwrap(),
            "--trim-mm",
            "-1",
        ],
    ] {
        let (code, _, err) = threadcam(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    // A black frame: nothing measurable, exit 3.
    let black = dir.join("black.png");
    // The rig's image size (another size is bad input, exit 2).
    image::GrayImage::new(1440, 1080).save(&black).unwrap();
    let (code, _, err) = threadcam(&[
        "measure-step",
        black.to_str().unwrap(),
        "--truth-rig",
        tj.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("no step height measured"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--combine` (one block slid along the face): the block's frames scatter as their
/// own fits say (within a factor 2: one frame's uncertainty is honest, so the
/// combination's is), they count as independent views, and the combination's errors
/// are within 3.5 of its standard errors. Blocks 0 (face I1) and 3 (face I2),
/// 24 frames each, with the sweep's speckle.
#[test]
fn combined_blocks_stay_within_their_standard_errors() {
    use threadcam_tests::step_sweep::run_block;
    for i in [0, 3] {
        let r = run_block(i, 24, false, false, None);
        eprintln!("{r:?}");
        assert_eq!(r.used, 24, "block {i}: every frame measures and is used");
        assert!(
            r.independent,
            "block {i}: slid frames are independent views"
        );
        for (e, se, sd, fit) in [
            (
                r.step_height_um,
                r.step_height_se_um,
                r.frame_sd_um.0,
                r.frame_fit_se_um.0,
            ),
            (
                r.plane_distance_um,
                r.plane_distance_se_um,
                r.frame_sd_um.1,
                r.frame_fit_se_um.1,
            ),
        ] {
            let (e, se) = (e.expect("combined"), se.expect("combined"));
            assert!(
                sd <= 2.0 * fit && sd >= fit / 2.0,
                "block {i}: one frame's sd {sd:.2} um against the fits' {fit:.2}"
            );
            assert!(e.abs() <= 3.5 * se, "block {i}: {e:+.2} um, se {se:.2}");
        }
    }
}

#[test]
fn measure_step_combine_cli() {
    use threadcam_tests::step_sweep::block_scene;
    let dir = std::env::temp_dir().join(format!("threadcam-mstepc-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut pngs = vec![];
    let mut want = f64::NAN;
    let tj = dir.join("s.json");
    for k in 0..4 {
        let (img, truth) = render_step(&block_scene(0, k, 4, false)).unwrap();
        let p = dir.join(format!("s{k}.png"));
        img.save(&p).unwrap();
        pngs.push(p.to_str().unwrap().to_string());
        want = truth.line_distance_mm;
        std::fs::write(&tj, truth.to_json().unwrap()).unwrap();
    }
    let black = dir.join("black.png");
    // The rig's image size (another size is bad input, exit 2).
    image::GrayImage::new(1440, 1080).save(&black).unwrap();
    let rig = ["--truth-rig", tj.to_str().unwrap()];
    let args = |extra: &[&str]| -> Vec<String> {
        let mut a = vec!["measure-step".to_string()];
        a.extend(rig.iter().map(|s| s.to_string()));
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |a: Vec<String>| {
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        threadcam(&refs)
    };
    // Four frames and one without a block: combined, the black one left out and named.
    let mut extra: Vec<&str> = pngs.iter().map(String::as_str).collect();
    extra.push(black.to_str().unwrap());
    extra.extend(["--combine", "--json"]);
    let (code, out, err) = run(args(&extra));
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("left out of the combination"), "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["combined"], true);
    assert_eq!(v["frames"]["given"], 5);
    assert_eq!(v["frames"]["measured"], 4);
    assert_eq!(v["frames"]["failed"].as_array().unwrap().len(), 1);
    let each = v["frames"]["each"].as_array().unwrap();
    assert_eq!(each.len(), 4);
    for key in ["step_height_mm", "plane_distance_mm"] {
        let used: Vec<f64> = each
            .iter()
            .filter(|f| f["used"] == true)
            .map(|f| f[key].as_f64().unwrap())
            .collect();
        let n = used.len() as f64;
        assert_eq!(v["frames"]["used"].as_u64().unwrap() as usize, used.len());
        let mean = used.iter().sum::<f64>() / n;
        let sd = (used.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let c = v[key].as_f64().unwrap();
        let se = v["uncertainty"][key].as_f64().unwrap();
        let predicted = v["uncertainty"]["predicted_from_fits"][key]
            .as_f64()
            .unwrap();
        assert!((c - mean).abs() < 1e-12, "{key}: {c} against {mean}");
        assert!((v["frame_sd"][key].as_f64().unwrap() - sd).abs() < 1e-12);
        assert!((se - (sd / n.sqrt()).max(predicted)).abs() < 1e-12, "{key}");
        assert!((c - want).abs() <= 4.0 * se, "{key}: {c} mm, se {se}");
    }
    // The same frame twice: not independent views, one frame's uncertainty, a warning.
    let (code, out, err) = run(args(&[&pngs[0], &pngs[0], "--combine", "--json"]));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("not independent") || err.contains("same speckle"),
        "{err}"
    );
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["frames"]["independent"], false);
    let one = v["frames"]["each"][0]["uncertainty"]["step_height_mm"]
        .as_f64()
        .unwrap();
    assert_eq!(v["uncertainty"]["step_height_mm"].as_f64().unwrap(), one);
    // Several frames without --combine: a JSON array, one object a frame.
    let (code, out, err) = run(args(&[&pngs[0], &pngs[1], "--json"]));
    assert_eq!(code, Some(0), "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 2);
    // Bad input: one frame to combine, or an unreadable one among them: exit 2.
    let missing = dir.join("nope.png");
    for extra in [
        vec![pngs[0].as_str(), "--combine"],
        vec![pngs[0].as_str(), missing.to_str().unwrap(), "--combine"],
    ] {
        let (code, _, err) = run(args(&extra));
        assert_eq!(code, Some(2), "{extra:?}: {err}");
    }
    // Frames through different faces (block 3 stands before I2): not combined, exit 2.
    let (img, _) = render_step(&block_scene(3, 0, 4, false)).unwrap();
    let other = dir.join("i2.png");
    img.save(&other).unwrap();
    let (code, _, err) = run(args(&[&pngs[0], other.to_str().unwrap(), "--combine"]));
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("different prism faces"), "{err}");
    // Only frames without a block: nothing to combine, exit 3.
    let b = black.to_str().unwrap();
    let (code, _, err) = run(args(&[b, b, "--combine"]));
    assert_eq!(code, Some(3), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// TARGET: "reconstruction of the seed's 10 mm step block to 2 um" with the sweep's
/// speckle, each of 20 blocks measured over 256 frames slid along the face and
/// combined (`measure-step --combine`): p95 (nearest rank) of both figures' errors
/// within 2 um, and every block within 3.5 of its standard errors. One frame is
/// speckle-limited (about 13 um rms; BENCHMARKS.md "The speckle limit": no extractor
/// below about 5 um). Measured: BENCHMARKS.md "Step block" (`step_sweep -- 20
/// combine=256`, the same frames).
#[test]
#[ignore = "12 min in release on 2 cores: cargo test --release -p threadcam-tests --test measure_step -- --ignored"]
fn combined_blocks_against_the_issue_target() {
    use threadcam_tests::step_sweep::run_block;
    let rows: Vec<_> = (0..20)
        .map(|i| run_block(i, 256, false, false, None))
        .collect();
    for (name, get) in [
        (
            "step_height_mm",
            (|r| (r.step_height_um, r.step_height_se_um))
                as fn(&threadcam_tests::step_sweep::BlockResult) -> (Option<f64>, Option<f64>),
        ),
        ("plane_distance_mm", |r| {
            (r.plane_distance_um, r.plane_distance_se_um)
        }),
    ] {
        let mut errors = vec![];
        for r in &rows {
            let (Some(e), Some(se)) = get(r) else {
                panic!("block {}: not combined", r.block);
            };
            eprintln!("block {:>2}: {name} {e:+.2} um (se {se:.2})", r.block);
            assert!(
                e.abs() <= 3.5 * se,
                "block {}: {name} {e:+.2}, se {se:.2}",
                r.block
            );
            errors.push(Some(e));
        }
        let p95 = threadcam_tests::stats::stat(errors.into_iter()).p95;
        eprintln!("{name}: p95 {p95:.2} um");
        assert!(p95 <= TARGET_UM, "{name}: p95 {p95:.2} um");
    }
}
