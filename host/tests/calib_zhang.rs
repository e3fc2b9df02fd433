//! Zhang's method on Zhang's own data (issue 5 items 2-4): the published parameters,
//! the published calibration reproduced, the world frame of the main image.
//!
//! Reference data: Zhang's 1998 files and BoofCV's 13 chessboard photographs in the
//! repository's `tests/data/` (its README says where they came from; a missing file
//! fails the test).

use nalgebra::Matrix3;
use std::path::{Path, PathBuf};
use threadcam_host::calib::camera::project;
use threadcam_host::calib::points::{Points, read_correspondences};
use threadcam_host::calib::*;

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
