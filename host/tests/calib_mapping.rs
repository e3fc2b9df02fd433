//! World mapping through a calibration file (issue 4 item 2): seed 000 Eq. (5) and
//! Figure 25, and the typed errors of bad calibration files.

use nalgebra::Matrix3;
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
