//! Calibration and world mapping (issue 5 items 2-4, issue 4 item 2).
//!
//! Reference data: seed 000 Eq. (5) and Figure 25; Zhang's 1998 files in
//! `../shared/data/zhang/` (skipped, loudly, where that folder is absent).

use nalgebra::Matrix3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use threadcam_host::calib::camera::project;
use threadcam_host::calib::points::read_correspondences;
use threadcam_host::calib::zhang::plane_homography;
use threadcam_host::calib::*;

/// Seed 000 Eq. (5): world mm -> pixel.
fn seed_h() -> Matrix3<f64> {
    Matrix3::new(
        7088.055, -125869.124, 3.027e6, 125924.583, 7128.754, 1.65e6, -0.004, 0.009, 1498.156,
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

fn zhang_dir() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/zhang");
    if d.join("Model.txt").exists() {
        Some(d)
    } else {
        eprintln!("SKIP: {} not present", d.display());
        None
    }
}

fn zhang_data(d: &Path) -> (Vec<(f64, f64)>, Vec<Vec<(f64, f64)>>) {
    let imgs: Vec<PathBuf> = (1..=5).map(|i| d.join(format!("data{i}.txt"))).collect();
    read_correspondences(&d.join("Model.txt"), &imgs).unwrap()
}

/// Zhang's published result (calibration-result-zhang-withdistortion.txt).
const ZHANG: [f64; 7] = [
    832.5, 832.53, 0.204494, 303.959, 206.585, -0.228601, 0.190353,
];

#[test]
fn zhang_published_parameters_reproject_at_0_336_px() {
    let Some(d) = zhang_dir() else { return };
    let (model, views) = zhang_data(&d);
    assert_eq!(model.len(), 256);
    let text = std::fs::read_to_string(d.join("calibration-result-zhang-withdistortion.txt")).unwrap();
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
    let Some(d) = zhang_dir() else { return };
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
    assert!((rep.distortion.k1 - ZHANG[5]).abs() < 1e-6, "k1 {}", rep.distortion.k1);
    assert!((rep.distortion.k2 - ZHANG[6]).abs() < 2e-6, "k2 {}", rep.distortion.k2);
    assert!((rep.rms_px - 0.336).abs() < 0.0005, "rms {}", rep.rms_px);
    // The per-view RMS of the published parameters (data/zhang/SOURCE.md).
    for (v, want) in rep.views.iter().zip([0.347, 0.231, 0.540, 0.236, 0.211]) {
        assert!((v.rms_px - want).abs() < 0.001, "view {} rms {}", v.index, v.rms_px);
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
    let Some(d) = zhang_dir() else { return };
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
