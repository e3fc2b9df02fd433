//! `threadcam calibrate` writes the calibration file's `projection` key (issue 17
//! item 2): Zhang's pinhole calibration writes "perspective", `--telecentric` fits the
//! main image's affine plane-to-image map and writes "telecentric"; nonsense flag
//! combinations exit 2 with one line.

use nalgebra::{Matrix3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use threadcam_host::calib::camera::project;
use threadcam_host::calib::{Calibration, Distortion, Intrinsics, Pose, Projection};

fn threadcam(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_threadcam"))
        .args(args)
        .output()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("threadcam-calproj-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// An 11 x 8 grid of 10 mm squares (mm).
fn grid() -> Vec<(f64, f64)> {
    (0..8)
        .flat_map(|j| (0..11).map(move |i| (i as f64 * 10.0, j as f64 * 10.0)))
        .collect()
}

/// Gaussian noise by Box-Muller (px).
fn gauss(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    sigma * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn write_points(path: &Path, pts: &[(f64, f64)]) {
    let text: String = pts.iter().map(|p| format!("{} {}\n", p.0, p.1)).collect();
    std::fs::write(path, text).unwrap();
}

/// A telecentric view: rotation `a` in the image, magnification `mag` px/mm, a little
/// anisotropy and shear (a tilted plate seen by parallel rays), offset `c`.
fn affine_truth(a: f64, mag: f64, c: (f64, f64)) -> Matrix3<f64> {
    let (co, si) = (a.cos(), a.sin());
    let (sx, sy, shear) = (mag, mag * 0.985, 0.012 * mag);
    Matrix3::new(
        co * sx - si * shear,
        -si * sy + co * shear,
        c.0,
        si * sx,
        co * sy,
        c.1,
        0.0,
        0.0,
        1.0,
    )
}

fn apply(h: &Matrix3<f64>, p: (f64, f64)) -> (f64, f64) {
    let q = h * Vector3::new(p.0, p.1, 1.0);
    (q.x / q.z, q.y / q.z)
}

/// Model file and `n` telecentric views of the grid (noise `sigma` px); the truths.
fn telecentric_set(
    tag: &str,
    n: usize,
    sigma: f64,
    seed: u64,
) -> (Vec<PathBuf>, Vec<Matrix3<f64>>) {
    let model = grid();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mp = tmp(&format!("{tag}-model.txt"));
    write_points(&mp, &model);
    let mut files = vec![mp];
    let mut truths = Vec::new();
    for i in 0..n {
        let h = affine_truth(
            0.6 * (rng.random::<f64>() - 0.5),
            84.17 * (1.0 + 0.01 * i as f64),
            (1800.0 + 50.0 * i as f64, 900.0),
        );
        let v: Vec<(f64, f64)> = model
            .iter()
            .map(|&m| {
                let p = apply(&h, m);
                (p.0 + gauss(&mut rng, sigma), p.1 + gauss(&mut rng, sigma))
            })
            .collect();
        let p = tmp(&format!("{tag}-{i}.txt"));
        write_points(&p, &v);
        files.push(p);
        truths.push(h);
    }
    (files, truths)
}

fn strs(p: &[PathBuf]) -> Vec<&str> {
    p.iter().map(|p| p.to_str().unwrap()).collect()
}

#[test]
fn telecentric_points_recover_the_affine_map_to_1e_4_px_and_write_telecentric() {
    let (files, truths) = telecentric_set("tele", 3, 1e-4, 17);
    let out = tmp("tele.json");
    let mut args = vec![
        "calibrate",
        "--telecentric",
        "--main-image",
        "1",
        "--image-size",
        "4000x3000",
        "--json",
        "--out",
        out.to_str().unwrap(),
        "--points",
    ];
    args.extend(strs(&files));
    let o = threadcam(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rep["projection"], "telecentric");
    assert_eq!(rep["model"], "affine");
    assert_eq!(rep["main_image"], 1);
    let views = rep["views"].as_array().unwrap();
    assert_eq!(views.len(), 3);
    for v in views {
        let rms = v["rms_px"].as_f64().unwrap();
        assert!(rms > 0.0 && rms < 3e-4, "{v}");
    }

    let cal = Calibration::load(&out).unwrap();
    assert_eq!(cal.projection, Some(Projection::Telecentric));
    assert_eq!(
        cal.projection_or_assumed(),
        (Projection::Telecentric, false)
    );
    assert!(cal.camera.is_none() && cal.distortion.is_zero());
    assert_eq!(cal.image_size, Some((4000, 3000)));
    assert!(cal.camera_centre_mm().is_none());
    assert_eq!(cal.rms_px, rep["rms_px"].as_f64());
    let h = cal.homography / cal.homography[(2, 2)];
    assert_eq!((h[(2, 0)], h[(2, 1)]), (0.0, 0.0), "not affine: {h}");
    let raw: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(raw["projection"], "telecentric");
    assert!(raw.get("camera_matrix").is_none() && raw.get("distortion").is_none());

    // The main image's map against its truth, over the grid and beyond its corners.
    let truth = truths[1];
    let mut worst: f64 = 0.0;
    let mut pts = grid();
    pts.extend([(-20.0, -20.0), (120.0, -20.0), (120.0, 90.0), (-20.0, 90.0)]);
    for p in pts {
        let (a, b) = (apply(&h, p), apply(&truth, p));
        worst = worst.max((a.0 - b.0).hypot(a.1 - b.1));
    }
    eprintln!("telecentric affine fit: worst map error {worst:.2e} px");
    assert!(worst < 1e-4, "{worst} px");
}

#[test]
fn telecentric_text_report_says_the_projection_and_each_images_rms() {
    let (files, _) = telecentric_set("tele-text", 2, 0.05, 3);
    let out = tmp("tele-text.json");
    let mut args = vec!["calibrate", "--telecentric", "--out", out.to_str().unwrap()];
    args.push("--points");
    args.extend(strs(&files));
    let o = threadcam(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("projection telecentric"), "{text}");
    assert!(text.contains("main image 0 affine RMS"), "{text}");
    // One row per image.
    let rows = text
        .lines()
        .filter(|l| l.starts_with("0 ") || l.starts_with("1 "))
        .count();
    assert_eq!(rows, 2, "{text}");
    let cal = Calibration::load(&out).unwrap();
    let rms = cal.rms_px.unwrap();
    assert!((0.03..0.07).contains(&rms), "{rms}");
}

/// Without `--telecentric`, near-affine views fall back to the plane homography as
/// before and write no `projection` (measured as telecentric, assumed).
#[test]
fn near_affine_fallback_writes_no_projection() {
    let (files, _) = telecentric_set("near", 4, 0.05, 5);
    let out = tmp("near.json");
    let mut args = vec!["calibrate", "--json", "--out", out.to_str().unwrap()];
    args.push("--points");
    args.extend(strs(&files));
    let o = threadcam(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rep["model"], "homography-only");
    assert!(rep["projection"].is_null(), "{rep}");
    let cal = Calibration::load(&out).unwrap();
    assert_eq!(cal.projection, None);
    assert_eq!(cal.projection_or_assumed(), (Projection::Telecentric, true));
}

/// Pinhole views of the grid (no distortion), camera about `dist` mm away.
fn pinhole_set(tag: &str, n: usize, dist: f64, seed: u64) -> Vec<PathBuf> {
    let k = Intrinsics {
        alpha: 1400.0,
        beta: 1396.0,
        gamma: 0.0,
        u0: 650.0,
        v0: 470.0,
    };
    let d = Distortion::default();
    let model = grid();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mp = tmp(&format!("{tag}-model.txt"));
    write_points(&mp, &model);
    let mut files = vec![mp];
    for i in 0..n {
        let (ax, ay) = (rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
        let nrm = ax.hypot(ay).max(1e-9);
        let ang = 0.5 * (0.4 + 0.6 * rng.random::<f64>());
        let pose = Pose {
            rvec: [
                ax / nrm * ang,
                ay / nrm * ang,
                0.2 * (rng.random::<f64>() - 0.5),
            ],
            t: [0.0; 3],
        };
        let r = pose.rotation();
        let c = r * Vector3::new(50.0, 35.0, 0.0);
        let t = [-c.x, -c.y, dist - c.z];
        let v: Vec<(f64, f64)> = model
            .iter()
            .map(|m| {
                let (u, w) = project(&k, &d, &r, &t, m.0, m.1).unwrap();
                (u + gauss(&mut rng, 0.05), w + gauss(&mut rng, 0.05))
            })
            .collect();
        let p = tmp(&format!("{tag}-{i}.txt"));
        write_points(&p, &v);
        files.push(p);
    }
    files
}

#[test]
fn zhang_calibration_writes_perspective() {
    let files = pinhole_set("pin", 5, 400.0, 9);
    let out = tmp("pin.json");
    let mut args = vec![
        "calibrate",
        "--distortion",
        "k1k2",
        "--json",
        "--out",
        out.to_str().unwrap(),
        "--points",
    ];
    args.extend(strs(&files));
    let o = threadcam(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rep["model"], "pinhole");
    assert_eq!(rep["projection"], "perspective");
    let cal = Calibration::load(&out).unwrap();
    assert_eq!(cal.projection, Some(Projection::Perspective));
    assert!(cal.camera.is_some());
    let c = cal.camera_centre_mm().unwrap();
    let r = (c[0] - 50.0).hypot(c[1] - 35.0).hypot(c[2]);
    assert!((r - 400.0).abs() < 5.0, "camera centre {c:?}");
    let raw: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(raw["projection"], "perspective");

    // The text report says it too.
    let mut args = vec!["calibrate", "--out", out.to_str().unwrap(), "--points"];
    args.extend(strs(&files));
    let o = threadcam(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("projection perspective"), "{text}");
}

#[test]
fn telecentric_nonsense_exits_2_with_one_line() {
    let (files, _) = telecentric_set("bad", 1, 0.0, 1);
    let (m, v) = (files[0].to_str().unwrap(), files[1].to_str().unwrap());
    let two_m = tmp("bad-two-model.txt");
    let two_v = tmp("bad-two-view.txt");
    write_points(&two_m, &[(0.0, 0.0), (10.0, 0.0)]);
    write_points(&two_v, &[(100.0, 100.0), (900.0, 100.0)]);
    let line_m = tmp("bad-line-model.txt");
    let line_v = tmp("bad-line-view.txt");
    let line: Vec<(f64, f64)> = (0..6).map(|i| (10.0 * i as f64, 5.0 * i as f64)).collect();
    write_points(&line_m, &line);
    write_points(
        &line_v,
        &line
            .iter()
            .map(|p| (3.0 * p.0, 2.0 * p.1 + 7.0))
            .collect::<Vec<_>>(),
    );
    // A good model whose image collapses onto a line.
    let flat_v = tmp("bad-flat-view.txt");
    write_points(
        &flat_v,
        &grid()
            .iter()
            .map(|p| (p.0 + p.1, 2.0 * (p.0 + p.1)))
            .collect::<Vec<_>>(),
    );
    let out = tmp("bad.json");
    let o = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--skew", "--points", m, v], "--skew does not apply"),
        (
            vec!["--distortion", "k1", "--points", m, v],
            "--distortion does not apply",
        ),
        (
            vec!["--distortion", "full", "--points", m, v],
            "--distortion does not apply",
        ),
        (
            vec!["--distortion", "k1k2", "--skew", "--points", m, v],
            "--distortion and --skew do not apply",
        ),
        (
            vec!["--points", two_m.to_str().unwrap(), two_v.to_str().unwrap()],
            "at least 3",
        ),
        (
            vec![
                "--points",
                line_m.to_str().unwrap(),
                line_v.to_str().unwrap(),
            ],
            "collinear",
        ),
        (vec!["--points", m, flat_v.to_str().unwrap()], "collinear"),
        (vec!["--main-image", "3", "--points", m, v], "out of range"),
    ];
    for (extra, want) in cases {
        let mut args = vec!["calibrate", "--telecentric", "--out", o];
        args.extend(extra);
        let r = threadcam(&args);
        assert_eq!(r.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    // `--distortion none` is what a telecentric calibration is: accepted.
    let r = threadcam(&[
        "calibrate",
        "--telecentric",
        "--distortion",
        "none",
        "--out",
        o,
        "--points",
        m,
        v,
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}
