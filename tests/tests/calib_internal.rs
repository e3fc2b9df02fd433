//! Calibration of the internal-thread rig (issue 7 item 3, seed 001 sec. 4.2 b-c)
//! from `threadcam-sim render-internal-calib` images against the exact truth
//! (`threadcam_tests::calib_internal` for the figures), and the CLI's bad-input
//! answers.
//!
//! Measured (seed 0, exact camera; `cargo run --release -p threadcam-tests --example
//! calib_internal_sweep` gives 10 seeds, BENCHMARKS.md): laser plane 0.00099 deg,
//! d -2.9 um; mirrors <= 0.00045 deg, |d| <= 1.1 um; reconstruction of 3412 stripe
//! points max 1.11 um, RMS 0.80 um. Over 10 seeds the maxima are 0.0012 deg / 3.9 um
//! (laser), 0.0008 deg / 2.0 um (mirrors), 2.05 um (reconstruction max). The
//! assertions hold those with margin; the reconstruction bound is the issue's 2 um.

mod common;

use common::bin;
use std::path::Path;
use std::process::Command;
use threadcam_hil_sim::internal::calib::{CalibScene, CalibTruth, Steps};
use threadcam_tests::calib_internal::{line, render, run_seed, scratch};

#[test]
fn calibrates_laser_plane_and_mirrors_from_simulator_images() {
    let (o, rep) = run_seed(0, false);
    println!("{}", line(&o));
    println!(
        "laser fit RMS {:.3} um over {} points",
        rep.laser.rms_mm * 1e3,
        rep.laser.points
    );
    assert!(o.laser.angle_deg < 0.003, "{}", o.laser.angle_deg);
    assert!(o.laser.d_mm.abs() < 0.008, "{}", o.laser.d_mm);
    for m in &o.mirrors {
        assert!(m.angle_deg < 0.002, "{}", m.angle_deg);
        assert!(m.d_mm.abs() < 0.004, "{}", m.d_mm);
    }
    assert!(o.recon_points > 1000);
    assert!(o.recon_max_mm < 0.002, "{}", o.recon_max_mm);
    // The refinement is what brings the mirrors there: the closed form is worse.
    let closed = o
        .mirrors_closed
        .iter()
        .map(|m| m.d_mm.abs())
        .fold(0.0, f64::max);
    let refined = o.mirrors.iter().map(|m| m.d_mm.abs()).fold(0.0, f64::max);
    assert!(refined < closed, "{refined} {closed}");
}

/// `threadcam <args>` in `dir`: exit code, stdout, stderr.
fn run_in(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(bin("threadcam"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `threadcam calibrate-internal <args>` in `dir`: exit code, stderr.
fn threadcam(args: &[&str], dir: &Path) -> (Option<i32>, String) {
    let (code, _, err) = run_in(dir, &[&["calibrate-internal"], args].concat());
    (code, err)
}

/// The laser and mirror images of `scene` on half-size frames (the same optics on 720
/// x 540 px, which keeps the debug CLI quick) rendered into `dir`, with the exact
/// camera as `cam.json`; the rig's scene (half size) and the truth.
fn half_size_images(
    scene: CalibScene,
    dir: &Path,
) -> (threadcam_hil_sim::internal::InternalScene, CalibTruth) {
    let rig = threadcam_hil_sim::internal::InternalScene {
        width: 720,
        height: 540,
        ..scene.rig.clone()
    };
    let t = render(
        &CalibScene {
            rig: rig.clone(),
            ..scene
        },
        Steps {
            camera: false,
            laser: true,
            mirror: true,
        },
        dir,
    );
    let k = t.camera_k;
    let cam = serde_json::json!({
        "homography": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "camera_matrix": [k[0][0], 0.0, k[0][2], 0.0, k[1][1], k[1][2], 0.0, 0.0, 1.0],
    });
    std::fs::write(dir.join("cam.json"), cam.to_string()).unwrap();
    (rig, t)
}

#[test]
fn bad_input_is_refused_with_exit_code_2() {
    let dir = scratch("bad");
    let scene = CalibScene {
        mirror_targets: CalibScene::default().mirror_targets[..1].to_vec(),
        laser_boards: CalibScene::default().laser_boards[..2].to_vec(),
        ..CalibScene::default()
    };
    let (_, t) = half_size_images(scene, &dir);
    std::fs::write(
        dir.join("nocam.json"),
        r#"{"homography": [1, 0, 0, 0, 1, 0, 0, 0, 1]}"#,
    )
    .unwrap();
    std::fs::write(dir.join("junk.png"), b"not an image").unwrap();
    let (b0, s0) = (
        &t.laser_views[0].board_image,
        &t.laser_views[0].stripe_image,
    );
    let (b1, s1) = (
        &t.laser_views[1].board_image,
        &t.laser_views[1].stripe_image,
    );
    let m = &t.mirror_views[0].image;
    let cases: Vec<(Vec<&str>, &str)> = vec![
        // No camera matrix.
        (
            vec![
                "--camera",
                "nocam.json",
                "--laser",
                s0,
                s1,
                "--laser-board",
                b0,
                b1,
                "--mirror",
                m,
                m,
                "--out",
                "o.json",
            ],
            "camera_matrix",
        ),
        // Unreadable image.
        (
            vec![
                "--camera",
                "cam.json",
                "--laser",
                s0,
                s1,
                "--laser-board",
                "junk.png",
                b1,
                "--mirror",
                m,
                m,
                "--out",
                "o.json",
            ],
            "cannot read",
        ),
        // Too few poses.
        (
            vec![
                "--camera",
                "cam.json",
                "--laser",
                s0,
                "--laser-board",
                b0,
                "--mirror",
                m,
                m,
                "--out",
                "o.json",
            ],
            "at least 2",
        ),
        // Degenerate: the same pose twice (the stripe points on one line).
        (
            vec![
                "--camera",
                "cam.json",
                "--laser",
                s0,
                s0,
                "--laser-board",
                b0,
                b0,
                "--mirror",
                m,
                m,
                "--out",
                "o.json",
            ],
            "degenerate",
        ),
        // Counts differ.
        (
            vec![
                "--camera",
                "cam.json",
                "--laser",
                s0,
                s1,
                "--laser-board",
                b0,
                "--mirror",
                m,
                m,
                "--out",
                "o.json",
            ],
            "one board image per stripe image",
        ),
        // A face without images (only I1 shown).
        (
            vec![
                "--camera",
                "cam.json",
                "--laser",
                s0,
                s1,
                "--laser-board",
                b0,
                b1,
                "--mirror",
                m,
                m,
                "--out",
                "o.json",
            ],
            "face I2",
        ),
        // Not a mirror image: one target only.
        (
            vec![
                "--camera",
                "cam.json",
                "--laser",
                s0,
                s1,
                "--laser-board",
                b0,
                b1,
                "--mirror",
                m,
                b0,
                "--out",
                "o.json",
            ],
            "",
        ),
    ];
    for (args, want) in cases {
        let (code, err) = threadcam(&args, &dir);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The whole command on the default (half-size) images, steps b-c with the ghost
/// step: the rig file gets `laser_plane`, `mirrors` and a `ghost` near the
/// renderer's (8 % of 200 grey levels = 16, offset 1 mm, sigma 2.88 px), and
/// `measure-internal` with that file corrects the device's centroids for it.
#[test]
fn the_cli_writes_the_rig_with_its_ghost() {
    let dir = scratch("cli-ghost");
    let (scene, t) = half_size_images(CalibScene::default(), &dir);
    // Three frames of a coupling on the same rig, laser on: two for the ghost step,
    // one to measure.
    assert_eq!(scene.stray, 0.08);
    for (name, seed) in [("c0.png", 0), ("c1.png", 5), ("c2.png", 9)] {
        let (img, _) = threadcam_hil_sim::internal::render_internal(
            &threadcam_hil_sim::internal::InternalScene {
                seed,
                ..scene.clone()
            },
        )
        .unwrap();
        img.save(dir.join(name)).unwrap();
    }
    let mut args: Vec<String> = vec!["--camera".into(), "cam.json".into(), "--laser".into()];
    args.extend(t.laser_views.iter().map(|v| v.stripe_image.clone()));
    args.push("--laser-board".into());
    args.extend(t.laser_views.iter().map(|v| v.board_image.clone()));
    args.push("--mirror".into());
    args.extend(t.mirror_views.iter().map(|v| v.image.clone()));
    args.extend(["--ghost", "c0.png", "c2.png", "--out", "rig.json", "--json"].map(String::from));
    let arg_strs: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, out, err) = run_in(&dir, &[&["calibrate-internal"], &arg_strs[..]].concat());
    assert_eq!(code, Some(0), "{err}");
    let rep: serde_json::Value = serde_json::from_str(&out).unwrap();
    eprintln!("{}", rep["ghost"]);
    let g = &rep["ghost"];
    let num = |k: &str| g[k].as_f64().unwrap_or(f64::NAN);
    // Half size: pixels twice as large in mm (measured 0.976 mm; the full-size
    // estimate's accuracy, 0.02 mm, is asserted in tests/device_ghost.rs).
    assert!((num("offset_mm") - 1.0).abs() < 0.04, "{g}");
    assert!((num("peak") - 16.0).abs() < 1.6, "{g}");
    assert!((num("sigma_px") - 2.884).abs() < 0.29, "{g}");
    assert_eq!(rep["ghost_frames"].as_array().map(Vec::len), Some(2));
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("rig.json")).unwrap()).unwrap();
    assert_eq!(file["ghost"], rep["ghost"]);
    assert!(file["mirrors"].is_array() && file["laser_plane"].is_object());
    // Issue 19 item 3: the blur, the straight stripe's sigma on the laser images,
    // stored as psf_sigma_px (the calibration renderer's stripe is a Gaussian of
    // sigma hypot(stripe_width_px, blur_px) across the line).
    let want = scene
        .stripe_width_px
        .hypot(CalibScene::default().imaging.blur_px);
    let psf = file["psf_sigma_px"].as_f64().expect("psf_sigma_px stored");
    assert_eq!(rep["psf_sigma_px"], file["psf_sigma_px"]);
    assert!((psf - want).abs() < 0.1 * want, "{psf} vs {want}");
    // The device's extractor (the default) with the file on a frame the ghost step did
    // not see: the ghost is taken off its centroids. (Half-size frames are too coarse
    // to measure this thread well: what the correction does to the figures is
    // asserted at full size in tests/device_ghost.rs.)
    let (code, out, err) = run_in(
        &dir,
        &[
            "measure-internal",
            "c1.png",
            "--calib",
            "rig.json",
            "--json",
        ],
    );
    assert_eq!(code, Some(0), "{err}");
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(
        m["extractor"]["ghost_correction"]["mean_shift_px"]
            .as_f64()
            .unwrap()
            > 0.01,
        "{}",
        m["extractor"]
    );
    let c = &m["extractor"]["ghost_correction"];
    let extracted = m["points"]["extracted"].as_u64().unwrap();
    assert!(extracted > 500, "{}", m["points"]);
    assert!(c["corrected"].as_u64().unwrap() * 2 > extracted, "{c}");
    assert_eq!(c["model"], rep["ghost"]);
    // A ghost image that cannot be read is bad input, and nothing is written.
    std::fs::remove_file(dir.join("rig.json")).unwrap();
    std::fs::write(dir.join("junk.png"), b"not an image").unwrap();
    let bad: Vec<&str> = arg_strs
        .iter()
        .map(|&a| if a == "c2.png" { "junk.png" } else { a })
        .collect();
    let (code, err) = threadcam(&bad, &dir);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("junk.png"), "{err}");
    assert!(!dir.join("rig.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
