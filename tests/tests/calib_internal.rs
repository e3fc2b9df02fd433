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
use threadcam_tests::calib_internal::{blur_line, line, render, run_blur, run_seed, scratch};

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
    // Issue 19 item 3 on distance-model frames (this test's scene, the library's
    // default): the stripe is a Gaussian of sigma hypot(stripe_width_px, blur_px)
    // across the line at every pose, a width that does not grow with the band's
    // image, so the fit gives it all to the PSF and no sheet (psf-model frames:
    // `the_cli_stores_psf_and_sheet`).
    let want = scene
        .stripe_width_px
        .hypot(CalibScene::default().imaging.blur_px);
    let psf = file["psf_sigma_px"].as_f64().expect("psf_sigma_px stored");
    assert_eq!(rep["psf_sigma_px"], file["psf_sigma_px"]);
    assert!((psf - want).abs() < 0.1 * want, "{psf} vs {want}");
    let sheet = file["sheet_mm"].as_f64().expect("sheet_mm stored");
    assert!(sheet < 0.01, "{sheet}");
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

/// A psf-model scene (the command line's default): the laser step's stripe formed
/// by the optics, PSF `blur_px`, sheet `sheet_mm`.
fn psf_scene(blur_px: f64, sheet_mm: f64) -> CalibScene {
    let mut s = CalibScene::default();
    s.rig.stripe_model = threadcam_hil_sim::internal::StripeModel::Psf;
    s.rig.sheet_mm = sheet_mm;
    s.imaging.blur_px = blur_px;
    s
}

/// Issue 19 item 3: the blur step on the simulator's psf-model laser step (full size,
/// the default three boards, noise 1 grey level, exact camera) recovers the PSF and
/// the sheet. Measured (seed 0, PSF 1.0 px, sheet 0.075 mm; the example
/// `calib_blur_sweep` over PSF 0.6-1.5 px and sheets 0.03-0.12 mm, BENCHMARKS.md):
/// PSF 0.9919 px (sd 0.0172), sheet 0.07527 mm (sd 0.00063); over the sweep's five
/// cases the errors are at most 0.025 px and 0.00075 mm, each within 0.85 sd. Per
/// image the measured width is within 0.10 % of the closed form and the host's band
/// factor `g` within 0.01 % of the renderer's `|a . n|`; Steger's `stripe_sigma_px`
/// reads 9-11 % narrow here (why it is not used: module doc of
/// `threadcam_internal::calib::psf`). Bounds: PSF 0.03 px, sheet 0.0015 mm
/// (1.7 and 2.4 sd of this case; 1.2 and 2 times the sweep's worst errors).
#[test]
fn psf_and_sheet_from_psf_laser_frames() {
    let o = run_blur(&psf_scene(1.0, 0.075), "blur-psf");
    println!("{}", blur_line(&o));
    let f = &o.fit;
    assert!(f.determined, "{:?}", f.reason);
    assert!((f.psf_sigma_px - 1.0).abs() < 0.03, "{}", f.psf_sigma_px);
    assert!((f.sheet_mm - 0.075).abs() < 0.0015, "{}", f.sheet_mm);
    // The stated uncertainties cover the errors.
    assert!(
        (f.psf_sigma_px - 1.0).abs() < 3.0 * f.psf_sigma_sd_px,
        "{f:?}"
    );
    assert!((f.sheet_mm - 0.075).abs() < 3.0 * f.sheet_sd_mm, "{f:?}");
    assert!(f.psf_sigma_sd_px < 0.03 && f.sheet_sd_mm < 0.001, "{f:?}");
    assert_eq!(o.images.len(), 3);
    for [truth_w, got_w, _steger, truth_g, got_g] in &o.images {
        assert!(
            (got_w / truth_w - 1.0).abs() < 0.003,
            "{got_w} vs {truth_w}"
        );
        assert!((got_g / truth_g - 1.0).abs() < 1e-3, "{got_g} vs {truth_g}");
    }
    // The total width is not the PSF: storing it (the step before) over-corrects.
    assert!(o.images.iter().all(|i| i[0] > 1.6), "{:?}", o.images);
}

/// The command on psf-model images (half size, as the CLI tests): the rig file gets
/// `psf_sigma_px` and `sheet_mm`, the JSON their standard deviations; measure-internal
/// reads them back, loads a rig file without them (written before issue 19), and
/// refuses a bad value with exit code 2. Two boards at nearly one distance do not
/// separate the PSF from the sheet: neither is stored, the bounds are reported.
#[test]
fn the_cli_stores_psf_and_sheet() {
    let dir = scratch("cli-blur");
    let scene = CalibScene {
        mirror_targets: vec![
            CalibScene::default().mirror_targets[0],
            CalibScene::default().mirror_targets[3],
        ],
        ..psf_scene(1.0, 0.075)
    };
    let (rig_scene, t) = half_size_images(scene.clone(), &dir);
    let args = |t: &CalibTruth, out: &str| -> Vec<String> {
        let mut a: Vec<String> = vec!["--camera".into(), "cam.json".into(), "--laser".into()];
        a.extend(t.laser_views.iter().map(|v| v.stripe_image.clone()));
        a.push("--laser-board".into());
        a.extend(t.laser_views.iter().map(|v| v.board_image.clone()));
        a.push("--mirror".into());
        a.extend(t.mirror_views.iter().map(|v| v.image.clone()));
        a.extend(["--out", out, "--json"].map(String::from));
        a
    };
    let a = args(&t, "rig.json");
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let (code, out, err) = run_in(&dir, &[&["calibrate-internal"], &a[..]].concat());
    assert_eq!(code, Some(0), "{err}");
    let rep: serde_json::Value = serde_json::from_str(&out).unwrap();
    println!(
        "psf {} +- {} px, sheet {} +- {} mm",
        rep["psf_sigma_px"], rep["psf_sigma_sd_px"], rep["sheet_mm"], rep["sheet_sd_mm"]
    );
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    // Half size: the band images half as wide (g about 9-10 px/mm), so the sheet
    // is less separated from the PSF than at full size. Measured: PSF 0.9998 px
    // (sd 0.0094), sheet 0.07497 mm (sd 0.0014).
    let (psf, sheet) = (num(&rep["psf_sigma_px"]), num(&rep["sheet_mm"]));
    let (psf_sd, sheet_sd) = (num(&rep["psf_sigma_sd_px"]), num(&rep["sheet_sd_mm"]));
    assert!(
        (psf - 1.0).abs() < 0.05 && (psf - 1.0).abs() < 3.0 * psf_sd,
        "{psf} {psf_sd}"
    );
    assert!(
        (sheet - 0.075).abs() < 0.004 && (sheet - 0.075).abs() < 3.0 * sheet_sd,
        "{sheet} {sheet_sd}"
    );
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("rig.json")).unwrap()).unwrap();
    assert_eq!(file["psf_sigma_px"], rep["psf_sigma_px"]);
    assert_eq!(file["sheet_mm"], rep["sheet_mm"]);
    assert_eq!(file["blur_calibration"]["determined"], true);
    // measure-internal reads both back and reports them.
    // The frame only has to measure (half-size psf frames of some seeds have too
    // few whole crests): the distance model, seed 5, as the ghost test's, without
    // the mirror's ghost (this rig has no ghost model), measured by Steger (the
    // device's centroids find one whole crest on it through this rig, whose mirrors
    // come from one image per face).
    let (img, _) =
        threadcam_hil_sim::internal::render_internal(&threadcam_hil_sim::internal::InternalScene {
            seed: 5,
            stripe_model: threadcam_hil_sim::internal::StripeModel::Distance,
            stray: 0.0,
            ..rig_scene.clone()
        })
        .unwrap();
    img.save(dir.join("c.png")).unwrap();
    let measure = |rig: &str| {
        run_in(
            &dir,
            &[
                "measure-internal",
                "c.png",
                "--calib",
                rig,
                "--extractor",
                "steger",
                "--json",
            ],
        )
    };
    let (code, out, err) = measure("rig.json");
    assert_eq!(code, Some(0), "{err}");
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    let text = m.to_string();
    assert!(text.contains("rig_psf_sigma_px"), "{text}");
    let find = |v: &serde_json::Value, k: &str| -> Option<serde_json::Value> {
        fn walk(v: &serde_json::Value, k: &str) -> Option<serde_json::Value> {
            match v {
                serde_json::Value::Object(o) => o
                    .get(k)
                    .cloned()
                    .or_else(|| o.values().find_map(|x| walk(x, k))),
                serde_json::Value::Array(a) => a.iter().find_map(|x| walk(x, k)),
                _ => None,
            }
        }
        walk(v, k)
    };
    assert_eq!(
        find(&m, "rig_psf_sigma_px"),
        Some(rep["psf_sigma_px"].clone())
    );
    // A rig file without the keys (written before issue 19) still loads: no blur.
    let mut old = file.as_object().unwrap().clone();
    for k in ["psf_sigma_px", "sheet_mm", "blur_calibration"] {
        old.remove(k);
    }
    std::fs::write(
        dir.join("old.json"),
        serde_json::Value::Object(old.clone()).to_string(),
    )
    .unwrap();
    let (code, out, err) = measure("old.json");
    assert_eq!(code, Some(0), "{err}");
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(find(&m, "rig_psf_sigma_px"), Some(serde_json::Value::Null));
    // Bad values are typed errors: exit code 2, one line naming the key.
    for (k, v) in [
        ("psf_sigma_px", serde_json::json!(-1.0)),
        ("psf_sigma_px", serde_json::json!(9.0)),
        ("psf_sigma_px", serde_json::json!("1")),
        ("sheet_mm", serde_json::json!(2.0)),
        ("sheet_mm", serde_json::json!("0.07")),
    ] {
        let mut bad = old.clone();
        bad.insert(k.into(), v.clone());
        std::fs::write(
            dir.join("bad.json"),
            serde_json::Value::Object(bad).to_string(),
        )
        .unwrap();
        let (code, _, err) = measure("bad.json");
        assert_eq!(code, Some(2), "{k} = {v}: {err}");
        assert!(err.contains(k), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    // Two boards 2 mm apart in height, untilted: g differs by about 1 %, which does
    // not separate the PSF from the sheet (the width's systematic 0.2 % of w^2 is
    // of the size of the sheet term's change). Neither key is stored.
    let near = |z: f64, spin: f64| threadcam_hil_sim::internal::calib::BoardPlacement {
        centre_mm: [8.0, 0.0, z],
        tilt_x_deg: 0.0,
        tilt_y_deg: 0.0,
        spin_deg: spin,
    };
    let dir2 = scratch("cli-blur-near");
    let (_, t2) = half_size_images(
        CalibScene {
            laser_boards: vec![near(-36.0, 3.0), near(-38.0, -3.0)],
            ..scene
        },
        &dir2,
    );
    let a = args(&t2, "rig.json");
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let (code, out, err) = run_in(&dir2, &[&["calibrate-internal"], &a[..]].concat());
    assert_eq!(code, Some(0), "{err}");
    let rep: serde_json::Value = serde_json::from_str(&out).unwrap();
    println!("near boards: {}", rep["blur"]);
    assert_eq!(rep["blur"]["determined"], false, "{}", rep["blur"]);
    assert!(rep["psf_sigma_px"].is_null() && rep["sheet_mm"].is_null());
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir2.join("rig.json")).unwrap()).unwrap();
    assert!(file.get("psf_sigma_px").is_none() && file.get("sheet_mm").is_none());
    // The bound holds the PSF (1.0 px) and is the narrowest stripe's width.
    let bound = num(&rep["blur"]["psf_sigma_max_px"]);
    assert!((1.0..1.4).contains(&bound), "{bound}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}
