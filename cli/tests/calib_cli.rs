//! `threadcam calibrate` and `threadcam map` (issue 5 items 2-4, issue 18 item 12, issue
//! 20): the binary on Zhang's data, telecentric points and the BoofCV photographs; bad
//! input exits 2 with one line.
//!
//! Reference data: Zhang's 1998 files and BoofCV's 13 chessboard photographs in the
//! repository's `tests/data/` (its README says where they came from; a missing file
//! fails the test).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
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
