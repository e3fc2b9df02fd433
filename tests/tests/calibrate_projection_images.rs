//! `threadcam calibrate --images` writes the calibration file's `projection` key
//! (issue 17 item 2): a telecentric chessboard set with `--telecentric` gives the main
//! image's affine map and "telecentric"; a pinhole set without it gives Zhang's
//! calibration and "perspective". Images from the simulator's target renderer.

mod common;

use common::{threadcam, tmpdir};
use threadcam_hil_sim::render::target::{
    Imaging, TargetCamera, TargetPattern, random_poses, render_target,
};
use threadcam_host::calib::{Calibration, Projection, WorldMap};

fn board() -> TargetPattern {
    TargetPattern::Chessboard {
        cols: 9,
        rows: 6,
        square_mm: 2.5,
    }
}

#[test]
fn telecentric_image_set_writes_an_affine_telecentric_file_that_maps_20_mm_to_1_um() {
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
    let imaging = Imaging {
        noise: 1.0,
        ..Imaging::default()
    };
    let dir = tmpdir("calproj", "tele-images");
    let poses = random_poses(&cam, &board(), 3, 31, 2.0).unwrap();
    for (k, pose) in poses.iter().enumerate() {
        let (img, _) = render_target(&cam, &board(), &imaging, pose, 31 + k as u64).unwrap();
        img.save(dir.join(format!("view{k}.png"))).unwrap();
    }
    let out = dir.join("tele.json");
    let pattern = dir.join("view*.png");
    let (code, stdout, stderr) = threadcam(&[
        "calibrate",
        "--telecentric",
        "--images",
        pattern.to_str().unwrap(),
        "--target",
        "chessboard:9x6:2.5",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let rep: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(rep["projection"], "telecentric");
    assert_eq!(rep["views"].as_array().unwrap().len(), 3);
    assert_eq!(rep["images"].as_array().unwrap().len(), 3);
    assert_eq!(rep["image_size"], serde_json::json!([960, 720]));

    let cal = Calibration::load(&out).unwrap();
    assert_eq!(cal.projection, Some(Projection::Telecentric));
    assert!(cal.camera.is_none() && cal.distortion.is_zero());
    assert_eq!(cal.image_size, Some((960, 720)));
    let map = WorldMap::new(&cal).unwrap();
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
        worst = worst.max(((wb.0 - wa.0).hypot(wb.1 - wa.1) - 20.0).abs());
    }
    eprintln!(
        "telecentric images: affine RMS {:.4} px, worst 20 mm length error {:.3} um",
        rep["rms_px"],
        worst * 1e3
    );
    assert!(worst < 1e-3, "worst 20 mm length error {} um", worst * 1e3);
}

#[test]
fn pinhole_image_set_writes_perspective() {
    let cam = TargetCamera {
        width: 640,
        height: 480,
        fx: 760.0,
        fy: 757.5,
        skew: 0.0,
        cx: 326.3,
        cy: 236.8,
        distortion: [-0.24, 0.11, 0.0009, -0.0006, -0.02],
        telecentric_px_per_mm: None,
    };
    let dir = tmpdir("calproj", "pinhole-images");
    let poses = random_poses(&cam, &board(), 8, 5, 2.0).unwrap();
    for (k, pose) in poses.iter().enumerate() {
        let (img, _) =
            render_target(&cam, &board(), &Imaging::default(), pose, 5 + k as u64).unwrap();
        img.save(dir.join(format!("view{k}.png"))).unwrap();
    }
    let out = dir.join("pin.json");
    let pattern = dir.join("view*.png");
    let (code, stdout, stderr) = threadcam(&[
        "calibrate",
        "--images",
        pattern.to_str().unwrap(),
        "--target",
        "chessboard:9x6:2.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("projection perspective"), "{stdout}");
    let cal = Calibration::load(&out).unwrap();
    assert_eq!(cal.projection, Some(Projection::Perspective));
    assert!(cal.camera_centre_mm().is_some());
}
