//! Calibration and world mapping (issue 5 items 2-4, issue 4 item 2).
//!
//! Reference data: seed 000 Eq. (5) and Figure 25; Zhang's 1998 files and BoofCV's
//! 13 chessboard photographs in the repository's `tests/data/` (its README says
//! where they came from; a missing file fails the test).

use nalgebra::Matrix3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use threadcam_host::calib::camera::project;
use threadcam_host::calib::points::{Points, read_correspondences};
use threadcam_host::calib::zhang::plane_homography;
use threadcam_host::calib::*;

/// Seed 000 Eq. (5): world mm -> pixel.
fn seed_h() -> Matrix3<f64> {
    Matrix3::new(
        7088.055,
        -125869.124,
        3.027e6,
        125924.583,
        7128.754,
        1.65e6,
        -0.004,
        0.009,
        1498.156,
    )
}

/// Seed 000 Figure 25: apex pixel coordinates (X, Y), upper and lower rows. The first
/// label of the upper row is cut in the text ("91 Y:41"): read as X:91.
const FIG25_UPPER: [(f64, f64); 8] = [
    (91.0, 41.0),
    (97.0, 255.0),
    (98.0, 469.0),
    (102.0, 683.0),
    (108.0, 897.0),
    (113.0, 1111.0),
    (117.0, 1324.0),
    (120.0, 1536.0),
];
const FIG25_LOWER: [(f64, f64); 7] = [
    (274.0, 146.0),
    (281.0, 361.0),
    (285.0, 574.0),
    (290.0, 786.0),
    (292.0, 1000.0),
    (297.0, 1215.0),
    (301.0, 1430.0),
];

fn mean_spacing(map: &WorldMap, pts: &[(f64, f64)]) -> f64 {
    let w: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| map.pixel_to_world(p.0, p.1).unwrap())
        .collect();
    let d: Vec<f64> = w
        .windows(2)
        .map(|p| (p[1].0 - p[0].0).hypot(p[1].1 - p[0].1))
        .collect();
    d.iter().sum::<f64>() / d.len() as f64
}

#[test]
fn seed_eq5_and_figure25_give_the_seeds_pitch() {
    let cal = Calibration::from_json_str(&format!(
        "{{\"homography\": {:?}}}",
        [
            7088.055,
            -125869.124,
            3.027e6,
            125924.583,
            7128.754,
            1.65e6,
            -0.004,
            0.009,
            1498.156
        ]
    ))
    .unwrap();
    assert_eq!(cal.homography, seed_h());
    let map = WorldMap::new(&cal).unwrap();
    let upper = mean_spacing(&map, &FIG25_UPPER);
    let lower = mean_spacing(&map, &FIG25_LOWER);
    eprintln!("seed Fig. 25 pitch: upper {upper:.4} mm, lower {lower:.4} mm");
    // Table 4 reports 2.531-2.555 mm per row (mean 2.540 / 2.537); the nominal is 2.54.
    // The apex pixels are printed as integers (±0.5 px = ±6 um at 84 px/mm).
    for p in [upper, lower] {
        assert!((p - 2.54).abs() < 0.01, "pitch {p}");
    }
    assert!(((upper + lower) / 2.0 - 2.54).abs() < 0.005);
    // And back: world -> pixel is the inverse.
    for p in FIG25_UPPER.iter().chain(&FIG25_LOWER) {
        let (x, y) = map.pixel_to_world(p.0, p.1).unwrap();
        let (u, v) = map.world_to_pixel(x, y).unwrap();
        assert!((u - p.0).abs() < 1e-6 && (v - p.1).abs() < 1e-6);
    }
}

fn err_of(text: &str) -> CalibFileError {
    Calibration::from_json_str(text).unwrap_err()
}

const H_OK: &str = "[1,0,0, 0,1,0, 0,0,1]";

#[test]
fn bad_calibration_files_are_typed_errors() {
    assert!(matches!(err_of("{"), CalibFileError::Json(_)));
    assert!(matches!(err_of("[1,2]"), CalibFileError::NotAnObject));
    assert!(matches!(
        err_of("{\"camera_matrix\": [1,0,0,0,1,0,0,0,1]}"),
        CalibFileError::MissingKey { key: "homography" }
    ));
    assert!(matches!(
        err_of("{\"homography\": [1,2,3]}"),
        CalibFileError::WrongLength {
            key: "homography",
            expected: 9,
            got: 3
        }
    ));
    assert!(matches!(
        err_of("{\"homography\": \"eye\"}"),
        CalibFileError::WrongType { .. }
    ));
    assert!(matches!(
        err_of("{\"homography\": [1,0,0,0,1,0,0,0,\"x\"]}"),
        CalibFileError::WrongType { .. }
    ));
    // JSON has no NaN; serde_json rejects the token, and 1e999 overflows f64.
    assert!(matches!(
        err_of("{\"homography\": [1,0,0,0,1,0,0,0,NaN]}"),
        CalibFileError::Json(_)
    ));
    match Calibration::from_json_str("{\"homography\": [1,0,0,0,1,0,0,0,1e999]}") {
        Err(CalibFileError::Json(_)) | Err(CalibFileError::NonFinite { .. }) => {}
        other => panic!("1e999 accepted: {other:?}"),
    }
    assert!(matches!(
        err_of("{\"homography\": [1,2,3, 2,4,6, 0,0,1]}"),
        CalibFileError::SingularHomography
    ));
    assert!(matches!(
        err_of("{\"homography\": [0,0,0, 0,0,0, 0,0,0]}"),
        CalibFileError::SingularHomography
    ));
    assert!(matches!(
        err_of(&format!(
            "{{\"homography\": {H_OK}, \"distortion\": [0.1,0,0,0,0]}}"
        )),
        CalibFileError::DistortionWithoutCameraMatrix
    ));
    assert!(matches!(
        err_of(&format!(
            "{{\"homography\": {H_OK}, \"camera_matrix\": [800,0,320,0,800,240,0,0,1], \"distortion\": [0.1,0,0,0]}}"
        )),
        CalibFileError::WrongLength {
            key: "distortion",
            expected: 5,
            got: 4
        }
    ));
    assert!(matches!(
        err_of(&format!(
            "{{\"homography\": {H_OK}, \"camera_matrix\": [800,0,320,5,800,240,0,0,1]}}"
        )),
        CalibFileError::BadCameraMatrix { .. }
    ));
    assert!(matches!(
        err_of(&format!(
            "{{\"homography\": {H_OK}, \"camera_matrix\": [-800,0,320,0,800,240,0,0,1]}}"
        )),
        CalibFileError::BadCameraMatrix { .. }
    ));
    assert!(matches!(
        err_of(&format!(
            "{{\"homography\": {H_OK}, \"image_size\": [640]}}"
        )),
        CalibFileError::BadImageSize
    ));
    assert!(matches!(
        err_of(&format!("{{\"homography\": {H_OK}, \"rms_px\": -1}}")),
        CalibFileError::BadRms
    ));
    assert!(matches!(
        err_of(&format!(
            "{{\"homography\": {H_OK}, \"poses\": [{{\"rvec\": [0,0]}}]}}"
        )),
        CalibFileError::BadPose { index: 0 }
    ));
}

/// Zhang's files in the repository (`tests/data/zhang`, see its `SOURCE.md`).
fn zhang_dir() -> PathBuf {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/zhang");
    assert!(
        d.join("Model.txt").is_file(),
        "{} is missing: it is part of the repository",
        d.display()
    );
    d
}

fn zhang_data(d: &Path) -> (Points, Vec<Points>) {
    let imgs: Vec<PathBuf> = (1..=5).map(|i| d.join(format!("data{i}.txt"))).collect();
    read_correspondences(&d.join("Model.txt"), &imgs).unwrap()
}

/// Zhang's published result (calibration-result-zhang-withdistortion.txt).
const ZHANG: [f64; 7] = [
    832.5, 832.53, 0.204494, 303.959, 206.585, -0.228601, 0.190353,
];

#[test]
fn zhang_published_parameters_reproject_at_0_336_px() {
    let d = zhang_dir();
    let (model, views) = zhang_data(&d);
    assert_eq!(model.len(), 256);
    let text =
        std::fs::read_to_string(d.join("calibration-result-zhang-withdistortion.txt")).unwrap();
    let nums: Vec<f64> = text
        .split_whitespace()
        .filter_map(|t| t.parse().ok())
        .collect();
    let k = Intrinsics {
        alpha: nums[0],
        gamma: nums[1],
        beta: nums[2],
        u0: nums[3],
        v0: nums[4],
    };
    let dist = Distortion {
        k1: nums[5],
        k2: nums[6],
        ..Distortion::default()
    };
    let mut sq = 0.0;
    for (i, v) in views.iter().enumerate() {
        let o = 7 + 12 * i;
        let r = Matrix3::from_row_slice(&nums[o..o + 9]);
        let t = [nums[o + 9], nums[o + 10], nums[o + 11]];
        for (m, p) in model.iter().zip(v) {
            let (u, w) = project(&k, &dist, &r, &t, m.0, m.1).unwrap();
            sq += (u - p.0).powi(2) + (w - p.1).powi(2);
        }
    }
    let rms = (sq / 1280.0).sqrt();
    eprintln!("published parameters reproject at {rms:.4} px");
    assert!((rms - 0.336).abs() < 0.0005, "{rms}");
}

#[test]
fn zhang_data_reproduces_the_published_calibration() {
    let d = zhang_dir();
    let (model, views) = zhang_data(&d);
    let opts = ZhangOptions {
        distortion: DistortionModel::K1K2,
        skew: true,
        ..ZhangOptions::default()
    };
    let rep = calibrate(&model, &views, &opts).unwrap();
    let k = rep.intrinsics;
    let s = rep.std.clone().unwrap();
    eprintln!(
        "closed form: {:?}\nrefined: {k:?} {:?}\nstd: {s:?}\nrms {:.4}, views {:?}, cond {:.3e}, it {} {:?}",
        rep.closed_form,
        rep.distortion,
        rep.rms_px,
        rep.views.iter().map(|v| v.rms_px).collect::<Vec<_>>(),
        rep.condition_number,
        rep.iterations,
        rep.stop
    );
    // Zhang prints alpha to 0.1, beta to 0.01, gamma to 1e-6, u0 and v0 to 1e-3,
    // k1 and k2 to 1e-6: we agree to within one unit of the last printed digit
    // (measured: 832.49979, 832.52963, 0.2044986, 303.95890, 206.58524, -0.22860149,
    // 0.19035403).
    assert!((k.alpha - ZHANG[0]).abs() < 0.05, "alpha {}", k.alpha);
    assert!((k.beta - ZHANG[1]).abs() < 0.005, "beta {}", k.beta);
    assert!((k.gamma - ZHANG[2]).abs() < 1e-5, "gamma {}", k.gamma);
    assert!((k.u0 - ZHANG[3]).abs() < 1e-3, "u0 {}", k.u0);
    assert!((k.v0 - ZHANG[4]).abs() < 1e-3, "v0 {}", k.v0);
    assert!(
        (rep.distortion.k1 - ZHANG[5]).abs() < 1e-6,
        "k1 {}",
        rep.distortion.k1
    );
    assert!(
        (rep.distortion.k2 - ZHANG[6]).abs() < 2e-6,
        "k2 {}",
        rep.distortion.k2
    );
    assert!((rep.rms_px - 0.336).abs() < 0.0005, "rms {}", rep.rms_px);
    // The per-view RMS of the published parameters (data/zhang/SOURCE.md).
    for (v, want) in rep.views.iter().zip([0.347, 0.231, 0.540, 0.236, 0.211]) {
        assert!(
            (v.rms_px - want).abs() < 0.001,
            "view {} rms {}",
            v.index,
            v.rms_px
        );
    }
    // Standard deviations are positive and small against the values.
    assert!(s.alpha.unwrap() > 0.0 && s.alpha.unwrap() < 5.0);
    assert!(s.u0.unwrap() > 0.0 && s.u0.unwrap() < 5.0);
    assert!(s.distortion[0].unwrap() < 0.02 && s.distortion[2].is_none());
    assert!(rep.outliers.is_empty());
    assert!(!rep.focal_ill_conditioned);
}

#[test]
fn zhang_data_without_distortion_matches_the_secondary_result() {
    let d = zhang_dir();
    let (model, views) = zhang_data(&d);
    let opts = ZhangOptions {
        distortion: DistortionModel::None,
        skew: true,
        ..ZhangOptions::default()
    };
    let rep = calibrate(&model, &views, &opts).unwrap();
    let k = rep.intrinsics;
    eprintln!("no distortion: {k:?} rms {:.4}", rep.rms_px);
    // calibration-result-zhang-nodistortion.txt: 867.307 0.05411 867.194 299.159 218.676
    // (secondary: its origin is not stated). Measured: 867.3084 0.054116 867.1952
    // 299.1588 218.6764, i.e. within 1.5e-3 px of every printed figure.
    assert!((k.alpha - 867.307).abs() < 0.005, "alpha {}", k.alpha);
    assert!((k.gamma - 0.05411).abs() < 1e-4, "gamma {}", k.gamma);
    assert!((k.beta - 867.194).abs() < 0.005, "beta {}", k.beta);
    assert!((k.u0 - 299.159).abs() < 0.005, "u0 {}", k.u0);
    assert!((k.v0 - 218.676).abs() < 0.005, "v0 {}", k.v0);
    assert!(rep.distortion.is_zero());
}

/// An 11 x 8 grid of 10 mm squares, centred-ish (mm).
fn grid() -> Vec<(f64, f64)> {
    let mut g = Vec::new();
    for j in 0..8 {
        for i in 0..11 {
            g.push((i as f64 * 10.0, j as f64 * 10.0));
        }
    }
    g
}

/// Gaussian noise by Box-Muller (px).
fn gauss(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    sigma * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Synthetic views: poses tilted up to `tilt` rad about random axes, the grid centred
/// at distance `dist` mm on the optical axis.
fn synthetic_views(
    k: &Intrinsics,
    d: &Distortion,
    n_views: usize,
    dist: f64,
    tilt: f64,
    noise: f64,
    seed: u64,
) -> (Points, Vec<Points>, Vec<Pose>) {
    let model = grid();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut views = Vec::new();
    let mut poses = Vec::new();
    for _ in 0..n_views {
        let ax = rng.random::<f64>() * 2.0 - 1.0;
        let ay = rng.random::<f64>() * 2.0 - 1.0;
        let az = rng.random::<f64>() * 0.6 - 0.3;
        let n = (ax * ax + ay * ay).sqrt().max(1e-9);
        let ang = tilt * (0.4 + 0.6 * rng.random::<f64>());
        let pose0 = Pose {
            rvec: [ax / n * ang, ay / n * ang, az],
            t: [0.0; 3],
        };
        let r = pose0.rotation();
        // Put the grid centre (50, 35) on the axis at `dist`, with some lateral offset.
        let c = r * nalgebra::Vector3::new(50.0, 35.0, 0.0);
        let off = dist * 0.05;
        let t = [
            -c.x + off * (rng.random::<f64>() - 0.5),
            -c.y + off * (rng.random::<f64>() - 0.5),
            dist - c.z,
        ];
        let pose = Pose { t, ..pose0 };
        let v: Vec<(f64, f64)> = model
            .iter()
            .map(|m| {
                let (u, w) = project(k, d, &r, &t, m.0, m.1).unwrap();
                (u + gauss(&mut rng, noise), w + gauss(&mut rng, noise))
            })
            .collect();
        views.push(v);
        poses.push(pose);
    }
    (model, views, poses)
}

fn truth_k() -> Intrinsics {
    Intrinsics {
        alpha: 1400.0,
        beta: 1396.0,
        gamma: 0.0,
        u0: 650.0,
        v0: 470.0,
    }
}

fn truth_d() -> Distortion {
    Distortion {
        k1: -0.21,
        k2: 0.12,
        p1: 0.0012,
        p2: -0.0008,
        k3: -0.02,
    }
}

#[test]
fn undistortion_inverts_distortion() {
    let d = truth_d();
    for i in -10..=10 {
        for j in -10..=10 {
            let (x, y) = (i as f64 * 0.05, j as f64 * 0.04);
            let (xd, yd) = d.distort(x, y);
            let (xu, yu) = d.undistort(xd, yd).unwrap();
            assert!((xu - x).abs() < 1e-11 && (yu - y).abs() < 1e-11, "{x} {y}");
        }
    }
    // Far outside the field the model folds back: reported, not a wrong answer.
    let strong = Distortion {
        k1: -0.5,
        ..Distortion::default()
    };
    assert!(strong.undistort(3.0, 3.0).is_none());
}

#[test]
fn world_map_with_distortion_round_trips() {
    let k = truth_k();
    let pose = Pose {
        rvec: [0.1, -0.2, 0.05],
        t: [-50.0, -35.0, 600.0],
    };
    let cal = Calibration {
        homography: pose.homography(&k),
        camera: Some(k),
        distortion: truth_d(),
        image_size: Some((1300, 940)),
        rms_px: Some(0.1),
        poses: vec![PoseRecord {
            rvec: pose.rvec,
            t: pose.t,
            rms_px: None,
        }],
        projection: None,
        axis_plane_offset_mm: 0.0,
        view_direction: None,
    };
    let text = cal.to_json_string();
    let back = Calibration::from_json_str(&text).unwrap();
    assert_eq!(back, cal);
    let map = WorldMap::new(&back).unwrap();
    let r = pose.rotation();
    for m in grid() {
        // The map's inverse equals the full camera projection...
        let (u, v) = map.world_to_pixel(m.0, m.1).unwrap();
        let (pu, pv) = project(&k, &truth_d(), &r, &pose.t, m.0, m.1).unwrap();
        assert!((u - pu).abs() < 1e-6 && (v - pv).abs() < 1e-6);
        // ... and pixel -> world recovers the point to 1e-9 mm.
        let (x, y) = map.pixel_to_world(u, v).unwrap();
        assert!(
            (x - m.0).abs() < 1e-9 && (y - m.1).abs() < 1e-9,
            "{m:?} {x} {y}"
        );
    }
    assert!(matches!(
        map.pixel_to_world(f64::NAN, 1.0),
        Err(MapError::NonFinite(..))
    ));
}

#[test]
fn synthetic_pinhole_set_recovers_the_truth() {
    let (k, d) = (truth_k(), truth_d());
    // At 160 mm the 100 x 70 mm grid spans about 870 x 610 px of the 1300 x 940 image
    // (distortion terms are only identifiable over the field they act on).
    let (model, views, poses) = synthetic_views(&k, &d, 20, 160.0, 0.6, 0.1, 7);
    let rep = calibrate(&model, &views, &ZhangOptions::default()).unwrap();
    let e = rep.intrinsics;
    eprintln!(
        "synthetic: {e:?} {:?} rms {:.4} cond {:.2e}",
        rep.distortion, rep.rms_px, rep.condition_number
    );
    // Issue 5 targets: focal within 0.1 %, principal point within 1 px.
    assert!(((e.alpha - k.alpha) / k.alpha).abs() < 1e-3);
    assert!(((e.beta - k.beta) / k.beta).abs() < 1e-3);
    assert!((e.u0 - k.u0).abs() < 1.0 && (e.v0 - k.v0).abs() < 1.0);
    // Reprojection RMS at the noise floor: sqrt(2) * 0.1 px * sqrt((m - n) / m).
    let m = (2 * model.len() * views.len()) as f64;
    let n = (9 + 6 * views.len()) as f64;
    let floor = 0.1 * (2.0 * (m - n) / m).sqrt();
    assert!(
        (rep.rms_px - floor).abs() < 0.1 * floor,
        "rms {} floor {floor}",
        rep.rms_px
    );
    // Distortion: the displacement field over the image matches the truth's.
    let mut sq = 0.0;
    let mut cnt = 0.0;
    for u in (0..1300).step_by(50) {
        for v in (0..940).step_by(50) {
            let (x, y) = k.normalise(u as f64, v as f64);
            let (a, b) = d.distort(x, y);
            let (xe, ye) = e.normalise(u as f64, v as f64);
            let (c, dd) = rep.distortion.distort(xe, ye);
            let (pa, pb) = k.denormalise(a, b);
            let (pc, pd) = e.denormalise(c, dd);
            sq += ((pa - u as f64) - (pc - u as f64)).powi(2)
                + ((pb - v as f64) - (pd - v as f64)).powi(2);
            cnt += 1.0;
        }
    }
    let field_rms = (sq / cnt).sqrt();
    eprintln!("distortion field RMS difference {field_rms:.4} px");
    assert!(field_rms < 0.05, "{field_rms}");
    assert!(!rep.focal_ill_conditioned && rep.outliers.is_empty());
    // Poses: translations to 0.1 % of the distance.
    for (v, p) in rep.views.iter().zip(&poses) {
        for c in 0..3 {
            assert!((v.pose.t[c] - p.t[c]).abs() < 0.16, "{:?} {:?}", v.pose, p);
        }
    }
    // Std devs: the truth lies within 4 sigma.
    let s = rep.std.unwrap();
    assert!((e.alpha - k.alpha).abs() < 4.0 * s.alpha.unwrap());
    assert!((e.u0 - k.u0).abs() < 4.0 * s.u0.unwrap());
}

#[test]
fn an_outlier_view_is_flagged() {
    let (k, d) = (truth_k(), truth_d());
    let (model, mut views, _) = synthetic_views(&k, &d, 8, 160.0, 0.6, 0.1, 11);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for p in &mut views[5] {
        p.0 += gauss(&mut rng, 1.5);
        p.1 += gauss(&mut rng, 1.5);
    }
    let rep = calibrate(&model, &views, &ZhangOptions::default()).unwrap();
    assert_eq!(rep.outliers, vec![5]);
    assert!(rep.views[5].outlier);
    assert!(rep.warnings.iter().any(|w| w.starts_with("view 5")));
}

/// A telecentric (affine) camera like seed 000's: 0.202 x lens, 2.4 um pixels
/// (84.17 px/mm), projection u = m (R X)_xy + c, no perspective at all.
#[test]
fn telecentric_views_are_detected_and_the_plane_homography_maps_to_1_um() {
    let mag = 0.202 / 0.0024; // px per mm
    let model = grid();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut views = Vec::new();
    let mut truths = Vec::new();
    for _ in 0..10 {
        let pose = Pose {
            rvec: [
                0.3 * (rng.random::<f64>() - 0.5),
                0.3 * (rng.random::<f64>() - 0.5),
                0.5 * (rng.random::<f64>() - 0.5),
            ],
            t: [0.0; 3],
        };
        let r = pose.rotation();
        let c = (2740.0 + 200.0 * (rng.random::<f64>() - 0.5), 1824.0);
        let v: Vec<(f64, f64)> = model
            .iter()
            .map(|m| {
                let x = r[(0, 0)] * (m.0 - 50.0) + r[(0, 1)] * (m.1 - 35.0);
                let y = r[(1, 0)] * (m.0 - 50.0) + r[(1, 1)] * (m.1 - 35.0);
                (
                    c.0 + mag * x + gauss(&mut rng, 0.05),
                    c.1 + mag * y + gauss(&mut rng, 0.05),
                )
            })
            .collect();
        views.push(v);
        truths.push(r);
    }
    let err = calibrate(&model, &views, &ZhangOptions::default()).unwrap_err();
    eprintln!("telecentric: {err}");
    assert!(matches!(err, ZhangError::NearAffine { .. }), "{err}");
    // The fallback: view 0's plane homography. Map 20 mm lengths anywhere on the plane.
    let (h, rms) = plane_homography(&model, &views[0]).unwrap();
    assert!(rms < 0.1, "{rms}");
    let map = WorldMap::new(&Calibration::from_homography(h).unwrap()).unwrap();
    let r = truths[0];
    let c0 = (2740.0, 1824.0);
    let _ = c0;
    let mut worst: f64 = 0.0;
    for (a, b) in [
        ((0.0, 0.0), (20.0, 0.0)),
        ((80.0, 70.0), (80.0, 50.0)),
        ((30.0, 10.0), (44.142, 24.142)),
    ] {
        // Pixels of two exact world points (noise-free projection with view 0's truth).
        let proj = |p: (f64, f64)| {
            let x = r[(0, 0)] * (p.0 - 50.0) + r[(0, 1)] * (p.1 - 35.0);
            let y = r[(1, 0)] * (p.0 - 50.0) + r[(1, 1)] * (p.1 - 35.0);
            (mag * x, mag * y)
        };
        let (pa, pb) = (proj(a), proj(b));
        let off = (
            views[0][0].0 - proj(model[0]).0,
            views[0][0].1 - proj(model[0]).1,
        );
        let wa = map.pixel_to_world(pa.0 + off.0, pa.1 + off.1).unwrap();
        let wb = map.pixel_to_world(pb.0 + off.0, pb.1 + off.1).unwrap();
        let len = (wb.0 - wa.0).hypot(wb.1 - wa.1);
        let truth = (b.0 - a.0).hypot(b.1 - a.1);
        worst = worst.max((len - truth).abs());
    }
    eprintln!("telecentric: worst length error {:.3} um", worst * 1000.0);
    assert!(worst < 1e-3, "{worst} mm");
}

fn seed_like(tilt: f64) -> Result<CalibrationReport, ZhangError> {
    let k = Intrinsics {
        alpha: 126105.0,
        beta: 126137.0,
        gamma: 0.0,
        u0: 2740.0,
        v0: 1824.0,
    };
    let (model, views, _) = synthetic_views(&k, &Distortion::default(), 20, 1498.0, tilt, 0.1, 9);
    let rep = calibrate(
        &model,
        &views,
        &ZhangOptions {
            distortion: DistortionModel::None,
            ..ZhangOptions::default()
        },
    );
    match &rep {
        Ok(r) => eprintln!(
            "seed-like, tilt {tilt}: alpha {:.0} +- {:?}, cond {:.2e}, warnings {:?}",
            r.intrinsics.alpha,
            r.std.as_ref().and_then(|s| s.alpha),
            r.condition_number,
            r.warnings
        ),
        Err(e) => eprintln!("seed-like, tilt {tilt}: {e}"),
    }
    rep
}

/// Seed 000 fits its telecentric lens as a pinhole (Eq. 3-4: f = 126 105 px at
/// 1498 mm). Such a pinhole camera, viewed with tilts of 3.4-8.6 deg and 0.1 px noise,
/// still separates focal length and distance: not flagged, and alpha within 0.5 %.
#[test]
fn a_seed_like_long_focal_length_with_tilts_is_determined() {
    let rep = seed_like(0.15).unwrap();
    assert!(!rep.focal_ill_conditioned);
    assert!(((rep.intrinsics.alpha - 126105.0) / 126105.0).abs() < 5e-3);
}

/// The same camera with tilts of 0.05-0.11 deg: the views are near-affine. Either the
/// closed form refuses (NearAffine) or the refined focal length is flagged.
#[test]
fn a_seed_like_long_focal_length_without_tilt_is_flagged() {
    match seed_like(0.002) {
        Ok(rep) => {
            assert!(rep.focal_ill_conditioned);
            assert!(
                rep.warnings
                    .iter()
                    .any(|w| w.contains("focal length poorly determined"))
            );
        }
        Err(e) => assert!(matches!(e, ZhangError::NearAffine { .. }), "{e}"),
    }
}

fn threadcam(args: &[&str], stdin: Option<&str>) -> std::process::Output {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_threadcam"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    input.write_all(stdin.unwrap_or("").as_bytes()).unwrap();
    drop(input);
    child.wait_with_output().unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("threadcam-calib-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn cli_calibrate_on_zhang_data_writes_the_file_and_map_uses_it() {
    let d = zhang_dir();
    let out = tmp("zhang.json");
    let mut args: Vec<String> = vec!["calibrate".into(), "--points".into()];
    args.push(d.join("Model.txt").display().to_string());
    for i in 1..=5 {
        args.push(d.join(format!("data{i}.txt")).display().to_string());
    }
    for a in [
        "--distortion",
        "k1k2",
        "--skew",
        "--image-size",
        "640x480",
        "--json",
        "--out",
    ] {
        args.push(a.into());
    }
    args.push(out.display().to_string());
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = threadcam(&refs, None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rep["model"], "pinhole");
    assert!((rep["intrinsics"]["alpha"].as_f64().unwrap() - 832.5).abs() < 0.05);
    assert!((rep["rms_px"].as_f64().unwrap() - 0.336).abs() < 0.0005);
    assert_eq!(rep["views"].as_array().unwrap().len(), 5);
    let cal = Calibration::load(&out).unwrap();
    assert_eq!(cal.image_size, Some((640, 480)));
    assert_eq!(cal.poses.len(), 5);
    assert!((cal.distortion.k1 + 0.228601).abs() < 1e-6);
    let raw: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(raw["distortion"].as_array().unwrap().len(), 5);

    // map: the first corner of data1 lands near the model's (0, -0.5) inch, to within
    // the view's reprojection error (0.78 px max / ~62 px per inch).
    let o = threadcam(
        &[
            "map",
            "--calibration",
            out.to_str().unwrap(),
            "--json",
            "63.43921044061905",
            "405.57679766845445",
        ],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!((v[0]["x_mm"].as_f64().unwrap() - 0.0).abs() < 0.015);
    assert!((v[0]["y_mm"].as_f64().unwrap() + 0.5).abs() < 0.015);
    // From stdin, inverse, plain text.
    let o = threadcam(
        &["map", "--calibration", out.to_str().unwrap(), "--inverse"],
        Some("0 -0.5\n0.5 -0.5\n"),
    );
    assert!(o.status.success());
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 2);
}

#[test]
fn cli_map_bad_input_exits_2_with_one_line() {
    let good = tmp("seed.json");
    std::fs::write(&good, "{\"homography\": [7088.055, -125869.124, 3.027e6, 125924.583, 7128.754, 1.65e6, -0.004, 0.009, 1498.156]}").unwrap();
    let bad = tmp("bad.json");
    std::fs::write(&bad, "{\"homography\": [1, 2, 3]}").unwrap();
    let cases: Vec<(Vec<&str>, Option<&str>, &str)> = vec![
        (
            vec!["map", "--calibration", bad.to_str().unwrap(), "1", "2"],
            None,
            "9 numbers",
        ),
        (
            vec!["map", "--calibration", "/nonexistent.json", "1", "2"],
            None,
            "nonexistent",
        ),
        (
            vec![
                "map",
                "--calibration",
                good.to_str().unwrap(),
                "1",
                "2",
                "3",
            ],
            None,
            "pairs",
        ),
        (
            vec!["map", "--calibration", good.to_str().unwrap(), "1", "x"],
            None,
            "not a finite",
        ),
        (
            vec!["map", "--calibration", good.to_str().unwrap()],
            Some(""),
            "pairs",
        ),
        (
            vec![
                "calibrate",
                "--points",
                "/nonexistent-model.txt",
                "/nonexistent-1.txt",
            ],
            None,
            "nonexistent",
        ),
    ];
    for (args, stdin, want) in cases {
        let o = threadcam(&args, stdin);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    // The seed's H works from the CLI: the two first Fig. 25 apexes are ~2.54 mm apart.
    let o = threadcam(
        &[
            "map",
            "--calibration",
            good.to_str().unwrap(),
            "91",
            "41",
            "97",
            "255",
        ],
        None,
    );
    assert!(o.status.success());
    let t = String::from_utf8_lossy(&o.stdout);
    let n: Vec<f64> = t.split_whitespace().map(|x| x.parse().unwrap()).collect();
    let d = (n[2] - n[0]).hypot(n[3] - n[1]);
    assert!((d - 2.54).abs() < 0.02, "{d}");
}

#[test]
fn cli_calibrate_telecentric_points_write_a_homography_only_file() {
    let mag = 0.202 / 0.0024;
    let model = grid();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut files = Vec::new();
    let mut angle0 = 0.0;
    let mtext: String = model.iter().map(|m| format!("{} {}\n", m.0, m.1)).collect();
    let mp = tmp("tele-model.txt");
    std::fs::write(&mp, mtext).unwrap();
    for i in 0..4 {
        let a: f64 = 0.4 * (rng.random::<f64>() - 0.5);
        if i == 0 {
            angle0 = a;
        }
        let text: String = model
            .iter()
            .map(|m| {
                let (c, s) = (a.cos(), a.sin());
                let u = 2000.0 + mag * (c * m.0 - s * m.1) + gauss(&mut rng, 0.05);
                let v = 1500.0
                    + mag * (s * m.0 + c * m.1) * (1.0 + 0.01 * i as f64)
                    + gauss(&mut rng, 0.05);
                format!("{u} {v}   ")
            })
            .collect();
        let p = tmp(&format!("tele-{i}.txt"));
        std::fs::write(&p, text).unwrap();
        files.push(p);
    }
    let out = tmp("tele.json");
    let mut args = vec![
        "calibrate",
        "--json",
        "--out",
        out.to_str().unwrap(),
        "--points",
        mp.to_str().unwrap(),
    ];
    args.extend(files.iter().map(|p| p.to_str().unwrap()));
    let o = threadcam(&args, None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rep["model"], "homography-only");
    let cal = Calibration::load(&out).unwrap();
    assert!(cal.camera.is_none() && cal.distortion.is_zero());
    // Noise-free pixels of (0, 0) and (100, 0) mm in view 0 (the world frame) map to
    // 100 mm apart within 1 um.
    let map = WorldMap::new(&cal).unwrap();
    let (c, s) = (angle0.cos(), angle0.sin());
    let wa = map.pixel_to_world(2000.0, 1500.0).unwrap();
    let wb = map
        .pixel_to_world(2000.0 + mag * 100.0 * c, 1500.0 + mag * 100.0 * s)
        .unwrap();
    let len = (wb.0 - wa.0).hypot(wb.1 - wa.1);
    assert!((len - 100.0).abs() < 1e-3, "{len}");
}

#[test]
fn new_subcommands_have_help() {
    for sub in ["calibrate", "map"] {
        let o = threadcam(&[sub, "--help"], None);
        assert!(o.status.success(), "{sub} --help");
        assert!(String::from_utf8_lossy(&o.stdout).contains("Usage"));
    }
}

#[test]
fn main_image_picks_the_world_frame() {
    let d = zhang_dir();
    let (model, views) = zhang_data(&d);
    for main in [0, 2] {
        let opts = ZhangOptions {
            distortion: DistortionModel::K1K2,
            skew: true,
            main_image: main,
            ..ZhangOptions::default()
        };
        let rep = calibrate(&model, &views, &opts).unwrap();
        let map = WorldMap::new(&rep.to_calibration()).unwrap();
        // The file's homography (+ K, distortion) reproduces the main view's refined
        // projection: world -> pixel misses each observed corner by exactly that view's
        // reprojection error, and pixel -> world inverts it.
        let mut worst: f64 = 0.0;
        for (m, p) in model.iter().zip(&views[main]) {
            let (u, v) = map.world_to_pixel(m.0, m.1).unwrap();
            worst = worst.max((u - p.0).hypot(v - p.1));
            let (x, y) = map.pixel_to_world(u, v).unwrap();
            assert!((x - m.0).abs() < 1e-9 && (y - m.1).abs() < 1e-9);
        }
        assert!((worst - rep.views[main].max_px).abs() < 1e-6, "{worst}");
    }
}

/// A `key: number` line of BoofCV's `intrinsic.yaml`, and the two numbers of its
/// `radial:` list.
fn boofcv_intrinsics(yaml: &str) -> ([f64; 4], [f64; 2]) {
    let value = |key: &str| -> f64 {
        yaml.lines()
            .find_map(|l| l.trim().strip_prefix(key)?.strip_prefix(':'))
            .unwrap_or_else(|| panic!("{key} not in intrinsic.yaml"))
            .trim()
            .parse()
            .unwrap()
    };
    let radial: Vec<f64> = yaml
        .lines()
        .skip_while(|l| l.trim() != "radial:")
        .skip(1)
        .map_while(|l| l.trim().strip_prefix("- "))
        .map(|v| v.trim().parse().unwrap())
        .collect();
    assert_eq!(radial.len(), 2, "radial terms in intrinsic.yaml");
    (
        [value("fx"), value("fy"), value("cx"), value("cy")],
        [radial[0], radial[1]],
    )
}

/// Issue 20: the 13 real chessboard photographs of BoofCV's `Sony_DSC-HX5V_Chess` set
/// (tests/data/boofcv-sony-chessboard), calibrated with `threadcam calibrate --images`
/// with BoofCV's model (fx, fy, cx, cy, k1, k2; zero skew, no tangential terms), against
/// BoofCV's published `intrinsic.yaml`. Measured (this code, 2026-12):
///
/// | | ours | BoofCV | difference | our std | difference / std |
/// |---|---|---|---|---|---|
/// | fx px | 701.980 | 701.012 | +0.968 (+0.14 %) | 1.299 | 0.75 |
/// | fy px | 699.658 | 698.654 | +1.004 (+0.14 %) | 1.299 | 0.77 |
/// | cx px | 306.685 | 308.455 | -1.770 | 1.801 | 0.98 |
/// | cy px | 247.050 | 246.843 | +0.207 | 1.171 | 0.18 |
/// | k1 | -0.25524 | -0.25559 | +0.00035 | 0.0064 | 0.05 |
/// | k2 | 0.09964 | 0.09997 | -0.00033 | 0.046 | 0.01 |
///
/// Every board found, reprojection RMS 0.1485 px (0.1425 px with the full
/// k1 k2 p1 p2 k3 model; OpenCV gives 0.162 px with it on these photographs, issue
/// 20). BoofCV publishes no uncertainty, and both results come from the same
/// photographs, so they differ only by how the corners were located: each parameter
/// must agree within two of our standard deviations (all do within one), the focal
/// lengths within 0.2 %, and the RMS stay at or below 0.16 px.
#[test]
fn cli_calibrates_the_boofcv_photographs_to_boofcvs_intrinsics() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/boofcv-sony-chessboard");
    let yaml = std::fs::read_to_string(dir.join("intrinsic.yaml"))
        .unwrap_or_else(|e| panic!("{}: {e} (part of the repository)", dir.display()));
    let ([fx, fy, cx, cy], [k1, k2]) = boofcv_intrinsics(&yaml);
    let pattern = dir.join("frame*.jpg").display().to_string();
    for (model, max_rms) in [("k1k2", 0.16), ("full", 0.16)] {
        let out = tmp(&format!("boofcv-{model}.json"));
        let o = threadcam(
            &[
                "calibrate",
                "--images",
                &pattern,
                "--target",
                "chessboard:4x6:30",
                "--distortion",
                model,
                "--json",
                "--out",
                out.to_str().unwrap(),
            ],
            None,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let images = rep["images"].as_array().unwrap();
        assert_eq!(images.len(), 13);
        for im in images {
            assert_eq!(im["found"], true, "board not found: {im}");
        }
        let rms = rep["rms_px"].as_f64().unwrap();
        let k = &rep["intrinsics"];
        let sd = &rep["std"];
        let got = |v: &serde_json::Value| v.as_f64().unwrap();
        eprintln!(
            "boofcv photographs, {model}: fx {:.3} fy {:.3} cx {:.3} cy {:.3} k1 {:.5} k2 {:.5} \
             RMS {rms:.4} px (BoofCV {fx:.3} {fy:.3} {cx:.3} {cy:.3} {k1:.5} {k2:.5})",
            got(&k["alpha"]),
            got(&k["beta"]),
            got(&k["u0"]),
            got(&k["v0"]),
            got(&rep["distortion"]["k1"]),
            got(&rep["distortion"]["k2"]),
        );
        assert!(rms <= max_rms, "{model}: RMS {rms} px");
        if model != "k1k2" {
            // Another model than BoofCV's: only the fit is compared.
            continue;
        }
        for (name, ours, sigma, theirs) in [
            ("fx", &k["alpha"], &sd["alpha"], fx),
            ("fy", &k["beta"], &sd["beta"], fy),
            ("cx", &k["u0"], &sd["u0"], cx),
            ("cy", &k["v0"], &sd["v0"], cy),
            ("k1", &rep["distortion"]["k1"], &sd["distortion"][0], k1),
            ("k2", &rep["distortion"]["k2"], &sd["distortion"][1], k2),
        ] {
            let (ours, sigma) = (got(ours), got(sigma));
            assert!(
                (ours - theirs).abs() <= 2.0 * sigma,
                "{name}: ours {ours} +- {sigma}, BoofCV {theirs}"
            );
        }
        for (ours, theirs) in [(got(&k["alpha"]), fx), (got(&k["beta"]), fy)] {
            assert!(
                (ours / theirs - 1.0).abs() < 2e-3,
                "focal {ours} vs {theirs}"
            );
        }
    }
}

/// `threadcam calibrate --points` on Zhang's model and views `views` (1-based).
fn calibrate_zhang_args(views: std::ops::RangeInclusive<usize>, out: &Path) -> Vec<String> {
    let d = zhang_dir();
    let mut args: Vec<String> = vec!["calibrate".into(), "--points".into()];
    args.push(d.join("Model.txt").display().to_string());
    for i in views {
        args.push(d.join(format!("data{i}.txt")).display().to_string());
    }
    for a in ["--distortion", "k1k2", "--out"] {
        args.push(a.into());
    }
    args.push(out.display().to_string());
    args
}

/// Issue 18 item 12: `calibrate --out` over a valid calibration, in a process whose
/// file-size limit (RLIMIT_FSIZE, `ulimit -f 1`: 512 or 1024 bytes) stops the write
/// halfway (SIGXFSZ ignored, so the write fails with EFBIG as on a full disk), fails
/// naming the file and the cause, and leaves the old file byte for byte, with no
/// temporary file behind. A writer that truncates the old file first (a plain
/// `std::fs::write`, tried) leaves the first 512 bytes of the new one instead.
#[test]
fn a_failed_write_leaves_the_old_calibration_untouched() {
    let dir = tmp("atomic-dir");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("cal.json");
    let args = calibrate_zhang_args(1..=5, &out);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = threadcam(&refs, None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let old = std::fs::read(&out).unwrap();
    assert!(
        old.len() > 1024,
        "the file must exceed the limit: {} B",
        old.len()
    );
    Calibration::load(&out).unwrap();

    // Another calibration (four views) over it, under the limit.
    let mut args: Vec<String> = vec![
        "-c".into(),
        "trap '' XFSZ; ulimit -f 1 && exec \"$0\" \"$@\"".into(),
        env!("CARGO_BIN_EXE_threadcam").into(),
    ];
    args.extend(calibrate_zhang_args(1..=4, &out));
    let o = std::process::Command::new("sh")
        .args(&args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code().is_some_and(|c| c != 0),
        "not an error exit (0, or killed by a signal): {:?} {err}",
        o.status
    );
    assert!(
        err.contains("cal.json") && err.contains("File too large"),
        "names the file and the cause: {err}"
    );
    let now = std::fs::read(&out).unwrap();
    assert!(
        now == old,
        "the old calibration ({} B) was changed: now {} B",
        old.len(),
        now.len()
    );
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "cal.json")
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}
