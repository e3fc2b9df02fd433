//! Calibration from target images against exact truth (issue 5 "Targets"):
//! simulator chessboards and dot grids (20 views, noise 1 grey level) and the real
//! BoofCV chessboard photographs in `tests/data/` (part of the repository).
//!
//! Noise floor (the reprojection target's reference): the random part of the
//! detector's error, measured by rendering [`TWIN_VIEWS`] views a second time with
//! other noise (same scene) and detecting again: sigma_loc = RMS |p1 - p2| / sqrt 2
//! (Euclidean, per point). The floor is sigma_loc x sqrt(1 - p / m), m = 2 x points
//! residuals, p estimated parameters (intrinsics, distortion, 6 per pose): the RMS a
//! least-squares fit leaves when only that noise remains. The fit "reaches the
//! floor" when its reprojection RMS is within 10 % of it. The detection error against
//! the exact truth is printed too: it also holds systematic parts that the poses
//! absorb.
//!
//! These tests use 640 x 480 images to stay fast; the full-size run (1280 x 960) is the
//! README's `threadcam-sim render-target` + `threadcam calibrate --images` commands.

use std::path::Path;
use threadcam_hil_sim::render::target::{
    Imaging, TargetCamera, TargetPattern, random_poses, render_target,
};
use threadcam_host::calib::detect::{DetectError, GreyF32, TargetSpec, detect, detect_file};
use threadcam_host::calib::targets::calibrate_views;
use threadcam_host::calib::{CalibrationReport, DistortionModel, ZhangOptions};

fn camera() -> TargetCamera {
    TargetCamera {
        width: 640,
        height: 480,
        fx: 760.0,
        fy: 757.5,
        skew: 0.0,
        cx: 326.3,
        cy: 236.8,
        distortion: [-0.24, 0.11, 0.0009, -0.0006, -0.02],
        telecentric_px_per_mm: None,
    }
}

struct Outcome {
    rep: CalibrationReport,
    floor: f64,
    detection_rms: f64,
}

/// Views rendered twice to measure the detector's random error.
const TWIN_VIEWS: usize = 6;

fn run(target: TargetPattern, spec: TargetSpec, views: usize, seed: u64) -> Outcome {
    let cam = camera();
    let imaging = Imaging {
        noise: 1.0,
        ..Imaging::default()
    };
    let poses = random_poses(&cam, &target, views, seed, 2.0).unwrap();
    let mut found = Vec::new();
    let mut truths = Vec::new();
    let (mut twin_sq, mut twin_n) = (0.0, 0usize);
    for (k, pose) in poses.iter().enumerate() {
        let (img, pts) = render_target(&cam, &target, &imaging, pose, seed + k as u64).unwrap();
        let det =
            detect(&GreyF32::from_luma8(&img), &spec).unwrap_or_else(|e| panic!("view {k}: {e}"));
        if k < TWIN_VIEWS {
            let (img2, _) =
                render_target(&cam, &target, &imaging, pose, seed + 500 + k as u64).unwrap();
            let det2 = detect(&GreyF32::from_luma8(&img2), &spec).unwrap();
            for (a, b) in det.points.iter().zip(&det2.points) {
                twin_sq += (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2);
                twin_n += 1;
            }
        }
        found.push(det.points);
        truths.push(pts);
    }
    let sigma_loc = (twin_sq / twin_n as f64 / 2.0).sqrt();
    let opts = ZhangOptions {
        distortion: DistortionModel::Full,
        image_size: Some((cam.width, cam.height)),
        ..ZhangOptions::default()
    };
    let (rep, used) = calibrate_views(&spec, &found, &opts).unwrap();
    // Detection error against the truth; the labelling may be any rigid symmetry of
    // the target, so match each detected point to its nearest true point.
    let mut sq = 0.0;
    let mut n = 0usize;
    for (d, t) in used.iter().zip(&truths) {
        for p in d {
            let e = t
                .iter()
                .map(|q| (p.0 - q[0]).hypot(p.1 - q[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(e < 0.5, "a detected point is {e} px from every true point");
            sq += e * e;
            n += 1;
        }
    }
    let detection_rms = (sq / n as f64).sqrt();
    let m = 2 * n;
    let p = 4 + 5 + 6 * views;
    let floor = sigma_loc * (1.0 - p as f64 / m as f64).sqrt();
    Outcome {
        rep,
        floor,
        detection_rms,
    }
}

/// RMS (px) of the difference between the estimated and the true distortion
/// displacement fields, over a 33 x 25 grid of ideal pixels covering the image.
fn displacement_rms(rep: &CalibrationReport, cam: &TargetCamera) -> f64 {
    let k = &rep.intrinsics;
    let d = &rep.distortion;
    let t = cam.distortion;
    let mut sq = 0.0;
    let mut n = 0;
    for j in 0..25 {
        for i in 0..33 {
            let u = i as f64 * (cam.width - 1) as f64 / 32.0;
            let v = j as f64 * (cam.height - 1) as f64 / 24.0;
            // Estimated: ideal pixel -> distorted pixel through the estimated camera.
            let (x, y) = k.normalise(u, v);
            let (xd, yd) = d.distort(x, y);
            let (ue, ve) = k.denormalise(xd, yd);
            // True camera.
            let y0 = (v - cam.cy) / cam.fy;
            let x0 = (u - cam.cx) / cam.fx;
            let r2 = x0 * x0 + y0 * y0;
            let rad = 1.0 + r2 * (t[0] + r2 * (t[1] + r2 * t[4]));
            let xt = x0 * rad + 2.0 * t[2] * x0 * y0 + t[3] * (r2 + 2.0 * x0 * x0);
            let yt = y0 * rad + t[2] * (r2 + 2.0 * y0 * y0) + 2.0 * t[3] * x0 * y0;
            let (ut, vt) = (cam.fx * xt + cam.cx, cam.fy * yt + cam.cy);
            sq += ((ue - u) - (ut - u)).powi(2) + ((ve - v) - (vt - v)).powi(2);
            n += 1;
        }
    }
    (sq / n as f64).sqrt()
}

fn check_targets(name: &str, o: &Outcome) {
    let cam = camera();
    let k = &o.rep.intrinsics;
    let efx = (k.alpha - cam.fx).abs() / cam.fx;
    let efy = (k.beta - cam.fy).abs() / cam.fy;
    let (eu, ev) = ((k.u0 - cam.cx).abs(), (k.v0 - cam.cy).abs());
    let disp = displacement_rms(&o.rep, &cam);
    eprintln!(
        "{name}: fx {:.3} ({:.4} %), fy {:.3} ({:.4} %), u0 {:.3} ({eu:.3} px), v0 {:.3} ({ev:.3} px), \
         displacement field {disp:.4} px RMS, reprojection {:.5} px, detection error {:.5} px, floor {:.5} px",
        k.alpha,
        100.0 * efx,
        k.beta,
        100.0 * efy,
        k.u0,
        k.v0,
        o.rep.rms_px,
        o.detection_rms,
        o.floor
    );
    assert!(
        efx < 1e-3 && efy < 1e-3,
        "{name}: focal lengths off by more than 0.1 %"
    );
    assert!(
        eu < 1.0 && ev < 1.0,
        "{name}: principal point off by 1 px or more"
    );
    assert!(disp < 0.05, "{name}: displacement field {disp} px RMS");
}

/// The reprojection-RMS target. Before the fixes (commit 4cd0038) it was missed:
/// chessboard 0.0203 px against a floor of 0.0128 px (corner refinement on
/// interpolated gradients: 0.016 px of pixel-phase error), dots 0.0066 px against
/// 0.0059 px (a constant, clamped white level under the uneven light). Now: chessboard
/// 0.0131 px against 0.0124 px, dots 0.0061 px against 0.0058 px.
fn check_floor(name: &str, o: &Outcome) {
    assert!(
        (o.rep.rms_px - o.floor).abs() <= 0.1 * o.floor,
        "{name}: reprojection RMS {} px is not within 10 % of the floor {} px",
        o.rep.rms_px,
        o.floor
    );
}

/// The issue's targets on 20 simulated views of each pattern: intrinsics, distortion
/// field (`check_targets`) and the reprojection RMS against the noise floor
/// (`check_floor`), on one calibration each (it is the slow part).
#[test]
fn simulated_chessboard_20_views_meets_the_issue_targets() {
    let o = run(
        TargetPattern::Chessboard {
            cols: 9,
            rows: 6,
            square_mm: 20.0,
        },
        "chessboard:9x6:20".parse().unwrap(),
        20,
        11,
    );
    check_targets("chessboard", &o);
    check_floor("chessboard", &o);
}

#[test]
fn simulated_dot_grid_20_views_meets_the_issue_targets() {
    let o = run(
        TargetPattern::Dots {
            cols: 9,
            rows: 7,
            pitch_mm: 20.0,
            diameter_mm: 8.0,
        },
        "dots:9x7:20:8".parse().unwrap(),
        20,
        23,
    );
    check_targets("dots", &o);
    check_floor("dots", &o);
}

#[test]
fn a_partial_view_and_a_non_image_are_typed_reasons() {
    let cam = camera();
    let target = TargetPattern::Chessboard {
        cols: 9,
        rows: 6,
        square_mm: 20.0,
    };
    let pose = random_poses(&cam, &target, 1, 5, 2.0).unwrap()[0];
    // Shift the board half out of the image.
    let mut shifted = pose;
    shifted.t[0] += 0.45 * 640.0 * pose.t[2] / cam.fx;
    let (img, _) = render_target(&cam, &target, &Imaging::default(), &shifted, 1).unwrap();
    let spec: TargetSpec = "chessboard:9x6:20".parse().unwrap();
    match detect(&GreyF32::from_luma8(&img), &spec) {
        Err(DetectError::Partial { .. }) | Err(DetectError::TooFewFeatures { .. }) => {}
        other => panic!("expected a partial view, got {other:?}"),
    }
    let junk = std::env::temp_dir().join("threadcam_not_an_image.png");
    std::fs::write(&junk, b"not a png at all").unwrap();
    assert!(matches!(
        detect_file(&junk, &spec),
        Err(DetectError::Unreadable { .. })
    ));
    assert!(matches!(
        detect_file(Path::new("/nonexistent/x.png"), &spec),
        Err(DetectError::Unreadable { .. })
    ));
    // An image without a target.
    let blank = GreyF32::from_vec(200, 150, vec![128.0; 200 * 150]).unwrap();
    assert!(detect(&blank, &spec).is_err());
}

/// Issue 5 "robust to partial views", decided as a rule: a plain chessboard or dot grid
/// has no marker, and a shift by two squares (one pitch for dots) maps the visible
/// sub-grid onto another one with the same colours, so a view that does not show the
/// whole grid cannot be labelled safely; it must be reported as a reason, never as a
/// labelled detection. 20 rendered partial views (both targets, the board pushed out
/// of each side of the image until 3 to 12 of its points are outside): every one is an `Err`, and a partial
/// view is never returned as points. The same views pushed back inside are found.
#[test]
fn partial_views_are_never_labelled() {
    let cam = camera();
    let targets = [
        (
            TargetPattern::Chessboard {
                cols: 9,
                rows: 6,
                square_mm: 20.0,
            },
            "chessboard:9x6:20",
        ),
        (
            TargetPattern::Dots {
                cols: 9,
                rows: 7,
                pitch_mm: 20.0,
                diameter_mm: 8.0,
            },
            "dots:9x7:20:8",
        ),
    ];
    let (mut partial, mut found_whole) = (0, 0);
    for (t, (target, spec)) in targets.iter().enumerate() {
        let spec: TargetSpec = spec.parse().unwrap();
        let poses = random_poses(&cam, target, 5, 40 + t as u64, 2.0).unwrap();
        for (k, pose) in poses.iter().enumerate() {
            let (_, pts) = render_target(&cam, target, &Imaging::default(), pose, 1).unwrap();
            // Push the board out of one side until 3, 6, 9 or 12 of its points leave (in
            // small steps: far out, the lens model folds points back into the image).
            for out in [1 + k % 4, 4 - k % 3] {
                let side = (k + out) % 4;
                let (axis, sign) = (side % 2, if side < 2 { 1.0 } else { -1.0 });
                let mut shifted = *pose;
                let mut shown = pts.clone();
                let lim = [cam.width as f64, cam.height as f64];
                for step in 1..4000 {
                    shifted.t[axis] = pose.t[axis] + sign * step as f64 * 0.5;
                    shown = target
                        .points()
                        .iter()
                        .map(|p| cam.project(&shifted, p[0], p[1]).unwrap())
                        .collect();
                    let outside = shown
                        .iter()
                        .filter(|q| q[0] < 0.0 || q[1] < 0.0 || q[0] >= lim[0] || q[1] >= lim[1])
                        .count();
                    if outside >= 3 * out {
                        break;
                    }
                }
                assert!(
                    shown
                        .iter()
                        .any(|q| q[0] < 0.0 || q[1] < 0.0 || q[0] >= lim[0] || q[1] >= lim[1]),
                    "target {t} view {k}: not pushed out"
                );
                let (img, _) =
                    render_target(&cam, target, &Imaging::default(), &shifted, 7).unwrap();
                let r = detect(&GreyF32::from_luma8(&img), &spec);
                assert!(
                    matches!(
                        r,
                        Err(DetectError::Partial { .. }) | Err(DetectError::TooFewFeatures { .. })
                    ),
                    "target {t} view {k} side {side}: a partial view gave {:?}",
                    r.map(|d| d.points.len())
                );
                partial += 1;
            }
            let (img, _) = render_target(&cam, target, &Imaging::default(), pose, 7).unwrap();
            assert!(detect(&GreyF32::from_luma8(&img), &spec).is_ok());
            found_whole += 1;
        }
    }
    assert_eq!((partial, found_whole), (20, 10));
}

/// The 13 real photographs (640 x 480, 4 x 6 inner corners, 30 mm): every board found,
/// reprojection RMS < 0.3 px; intrinsics near BoofCV's with BoofCV's model (k1, k2).
#[test]
fn boofcv_sony_photographs_every_board_found_rms_below_0_3_px() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/boofcv-sony-chessboard");
    let spec: TargetSpec = "chessboard:4x6:30".parse().unwrap();
    let mut views = Vec::new();
    for i in 1..=13 {
        let f = dir.join(format!("frame{i:02}.jpg"));
        let d = detect_file(&f, &spec).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        views.push(d.points);
    }
    for model in [DistortionModel::K1K2, DistortionModel::Full] {
        let opts = ZhangOptions {
            distortion: model,
            image_size: Some((640, 480)),
            ..ZhangOptions::default()
        };
        let (rep, _) = calibrate_views(&spec, &views, &opts).unwrap();
        let k = &rep.intrinsics;
        eprintln!(
            "boofcv {model}: fx {:.2} fy {:.2} cx {:.2} cy {:.2} k1 {:.4} k2 {:.4} RMS {:.4} px (BoofCV: 701.01 698.65 308.46 246.84 -0.2556 0.0999)",
            k.alpha, k.beta, k.u0, k.v0, rep.distortion.k1, rep.distortion.k2, rep.rms_px
        );
        assert!(rep.rms_px < 0.3, "RMS {} px", rep.rms_px);
        if model == DistortionModel::K1K2 {
            // Same model as BoofCV's result: focal lengths within 0.5 %, principal
            // point within 2 of our standard deviations.
            assert!((k.alpha / 701.0117 - 1.0).abs() < 5e-3);
            assert!((k.beta / 698.6538 - 1.0).abs() < 5e-3);
            let sd = rep.std.clone().unwrap();
            assert!((k.u0 - 308.4552).abs() < 2.0 * sd.u0.unwrap());
            assert!((k.v0 - 246.8430).abs() < 2.0 * sd.v0.unwrap());
        }
    }
}

/// Issue 5 target "a telecentric set maps lengths with error below 1 um over 20 mm",
/// through the image path: a telecentric chessboard set (`render-target
/// --telecentric`'s renderer, 960 x 720 at 30 px/mm, noise 1, blur 1 px), detected,
/// calibrated as `threadcam calibrate --images` does (Zhang reports near-affine views;
/// the main image's plane homography becomes a homography-only calibration), then
/// exact world points 20 mm apart on the main image's plane, projected with its true
/// pose, mapped back through [`WorldMap`]: the mapped lengths against 20 mm.
#[test]
fn telecentric_image_set_maps_20_mm_with_error_below_1_um() {
    use threadcam_host::calib::zhang::plane_homography;
    use threadcam_host::calib::{Calibration, WorldMap, ZhangError};
    let cam = TargetCamera {
        width: 960,
        height: 720,
        fx: 1.0,
        fy: 1.0,
        skew: 0.0,
        cx: 491.5,
        cy: 351.0,
        distortion: [0.0; 5],
        telecentric_px_per_mm: Some(30.0),
    };
    let target = TargetPattern::Chessboard {
        cols: 9,
        rows: 6,
        square_mm: 2.5,
    };
    let spec: TargetSpec = "chessboard:9x6:2.5".parse().unwrap();
    let imaging = Imaging {
        noise: 1.0,
        ..Imaging::default()
    };
    let poses = random_poses(&cam, &target, 5, 31, 2.0).unwrap();
    let views: Vec<_> = poses
        .iter()
        .enumerate()
        .map(|(k, pose)| {
            let (img, _) = render_target(&cam, &target, &imaging, pose, 31 + k as u64).unwrap();
            detect(&GreyF32::from_luma8(&img), &spec)
                .unwrap_or_else(|e| panic!("view {k}: {e}"))
                .points
        })
        .collect();
    let opts = ZhangOptions {
        image_size: Some((cam.width, cam.height)),
        ..ZhangOptions::default()
    };
    match calibrate_views(&spec, &views, &opts) {
        Err(ZhangError::NearAffine { .. }) => {}
        other => panic!(
            "expected near-affine views, got {:?}",
            other.map(|r| r.0.rms_px)
        ),
    }
    let (h, rms) = plane_homography(&spec.model(), &views[0]).unwrap();
    let map = WorldMap::new(&Calibration::from_homography(h).unwrap()).unwrap();
    let mut worst: f64 = 0.0;
    for (a, b) in [
        ([0.0, 0.0], [20.0, 0.0]),
        ([0.0, 12.5], [20.0, 12.5]),
        ([-1.0, 0.0], [11.0, 16.0]),
        ([20.0, 0.0], [8.0, 16.0]),
    ] {
        let world = |p: [f64; 2]| {
            let q = cam.project(&poses[0], p[0], p[1]).unwrap();
            map.pixel_to_world(q[0], q[1]).unwrap()
        };
        let (wa, wb) = (world(a), world(b));
        let len = (wb.0 - wa.0).hypot(wb.1 - wa.1);
        worst = worst.max((len - 20.0).abs());
    }
    eprintln!(
        "telecentric images: plane homography RMS {rms:.4} px, worst 20 mm length error {:.3} um",
        worst * 1e3
    );
    assert!(worst < 1e-3, "worst 20 mm length error {} um", worst * 1e3);
}

/// `threadcam gauge` lost 5 mm and 45 degree blocks right of the image centre
/// (positions 3 and 5 of `render-gauge`): Otsu's threshold split the unevenly lit
/// background (20 % fall-off, 10 % vignetting) instead of block from background, above
/// the background level there, so the block's edges on that side were never
/// crossed and the outline did not split into its sides. The same scene at 640 x 480
/// (pinhole, no distortion; the plane's exact homography as the calibration), both
/// blocks at both positions, each in two in-plane rotations.
#[test]
fn small_gauge_blocks_right_of_centre_are_measured_under_uneven_light() {
    use threadcam_hil_sim::render::target::{GaugeBlock, Placement, TargetPose, render_gauge};
    use threadcam_host::calib::zhang::plane_homography;
    use threadcam_host::calib::{Calibration, WorldMap};
    use threadcam_host::gauge::measure::{Block, measure_block};
    let cam = TargetCamera {
        distortion: [0.0; 5],
        ..camera()
    };
    // Frontal plane at 140 mm: 5.4 px/mm, like the README's full-size set at half size.
    let plane = TargetPose {
        rvec: [0.05, -0.04, 0.02],
        t: [-60.0, -45.0, 140.0],
    };
    let grid: Vec<(f64, f64)> = (0..25)
        .map(|k| (20.0 * (k % 5) as f64, 15.0 * (k / 5) as f64))
        .collect();
    let px: Vec<(f64, f64)> = grid
        .iter()
        .map(|p| {
            let q = cam.project(&plane, p.0, p.1).unwrap();
            (q[0], q[1])
        })
        .collect();
    let (h, _) = plane_homography(&grid, &px).unwrap();
    let map = WorldMap::new(&Calibration::from_homography(h).unwrap()).unwrap();
    let blocks = [
        (
            GaugeBlock::Length {
                length_mm: 5.0,
                width_mm: 9.0,
            },
            Block::Length(5.0),
            [2.5, 4.5],
        ),
        (
            GaugeBlock::Angle {
                angle_deg: 45.0,
                side_a_mm: 16.0,
                side_b_mm: 10.0,
            },
            Block::Angle(45.0),
            [
                (16.0 + 10.0 * 0.5f64.sqrt()) / 3.0,
                10.0 * 0.5f64.sqrt() / 3.0,
            ],
        ),
    ];
    let mut k = 0;
    for (block, kind, cen) in blocks {
        for spot in [[0.7, 0.3], [0.7, 0.7]] {
            let centre = cam
                .back_project(&plane, spot[0] * 639.0, spot[1] * 479.0)
                .unwrap();
            for angle_deg in [17.0f64, 104.0] {
                let (s, c) = angle_deg.to_radians().sin_cos();
                let place = Placement {
                    origin_mm: [
                        centre[0] - (c * cen[0] - s * cen[1]),
                        centre[1] - (s * cen[0] + c * cen[1]),
                    ],
                    angle_deg,
                };
                let (img, _) =
                    render_gauge(&cam, &Imaging::default(), &plane, &block, &place, 70 + k)
                        .unwrap();
                k += 1;
                let m = measure_block(&GreyF32::from_luma8(&img), &map, kind)
                    .unwrap_or_else(|e| panic!("{kind:?} at {spot:?}, {angle_deg} deg: {e}"));
                eprintln!("{kind:?} at {spot:?}, {angle_deg} deg: {m:.5}");
                let (nominal, tol) = match kind {
                    Block::Length(l) => (l, 0.01),
                    Block::Angle(a) => (a, 0.05),
                };
                assert!(
                    (m - nominal).abs() < tol,
                    "{kind:?} at {spot:?}, {angle_deg} deg: measured {m}"
                );
            }
        }
    }
}
