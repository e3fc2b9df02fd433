//! Gauge pins prove the projection model (issue 17 item 5): `threadcam-sim
//! render-gauge --pin` renders the exact outline of a cylinder lying in the plate
//! plane (pinhole: the tangents from the camera centre, apparent radius
//! r D / sqrt(D^2 - r^2) straight under the camera; telecentric: r, tilted: along the
//! view direction), `threadcam gauge` inverts the calibrated projection, and `verify`
//! states the MPEE over pin rows.

mod common;

use common::{bin, threadcam, tmpdir};
use std::path::{Path, PathBuf};
use threadcam_tests::sweep::truth_calibration_of;

fn sim(args: &[&str]) -> (Option<i32>, String, String) {
    let out = std::process::Command::new(bin("threadcam-sim"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Renders `pins` into `dir` with `flags`, writes the truth calibration, and measures
/// them corrected and `--planar`: per image (true, apparent seen, corrected, planar)
/// in mm, and the CSV of the corrected run.
fn render_and_measure(dir: &Path, pins: &str, flags: &[&str]) -> (Vec<[f64; 4]>, String) {
    let out = dir.to_str().unwrap();
    let mut args = vec![
        "render-gauge",
        "--out-dir",
        out,
        "--pin",
        pins,
        "--mm-per-px",
        "0.02",
        "--size",
        "2000x1700",
        "--axis-angle-deg",
        "1.5",
        "--seed",
        "3",
    ];
    args.extend_from_slice(flags);
    let (code, _, err) = sim(&args);
    assert_eq!(code, Some(0), "{err}");
    let index = read_json(&dir.join("pin_truth.json"));
    let entries = index.as_array().unwrap();
    let images: Vec<PathBuf> = entries
        .iter()
        .map(|e| dir.join(e["image"].as_str().unwrap()))
        .collect();
    let first = read_json(&dir.join(entries[0]["truth"].as_str().unwrap()));
    let cal = dir.join("cal.json");
    std::fs::write(&cal, truth_calibration_of(&first).to_string()).unwrap();
    let run = |extra: &[&str]| -> (serde_json::Value, String) {
        let mut a: Vec<&str> = vec!["gauge"];
        a.extend(images.iter().map(|p| p.to_str().unwrap()));
        a.extend_from_slice(&["--calibration", cal.to_str().unwrap()]);
        a.extend_from_slice(extra);
        let (code, csv, err) = threadcam(&a);
        assert_eq!(code, Some(0), "{err}");
        let mut j = a.clone();
        j.push("--json");
        let (code, json, err) = threadcam(&j);
        assert_eq!(code, Some(0), "{err}");
        (serde_json::from_str(&json).unwrap(), csv)
    };
    let (corrected, csv) = run(&[]);
    let (planar, _) = run(&["--planar"]);
    let rows = entries
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let t = read_json(&dir.join(e["truth"].as_str().unwrap()));
            [
                t["pin"]["diameter_mm"].as_f64().unwrap(),
                t["apparent_diameter_mm"].as_f64().unwrap(),
                corrected[k]["measured"].as_f64().unwrap(),
                planar[k]["measured"].as_f64().unwrap(),
            ]
        })
        .collect();
    (rows, csv)
}

/// Pins of 10 and 25 mm under a pinhole 200 and 600 mm away (straight above, and
/// tilted 2, -1.5 deg with the axis 3 mm off the origin), through the perspective
/// truth calibration: within 1 um of the true diameter; the planar figure is the
/// apparent one, r D / sqrt(D^2 - r^2) doubled, about r^3 / D^2 too large (48.97 um
/// for 25 mm at 200 mm, 3.13 um for 10 mm; 5.43 and 0.35 um at 600 mm).
#[test]
fn pinhole_pins_are_measured_to_1um_through_the_perspective_model() {
    let tmp = tmpdir("gauge_pins", "pinhole");
    for d in ["200", "600"] {
        for (tag, extra) in [
            ("square", vec![]),
            (
                "tilted",
                vec!["--camera-tilt", "2,-1.5", "--pin-offset", "3"],
            ),
        ] {
            let dir = tmp.join(format!("{d}_{tag}"));
            let mut flags = vec!["--view", "pinhole", "--camera-distance", d];
            flags.extend(extra);
            let (rows, _) = render_and_measure(&dir, "10,25", &flags);
            for [truth, seen, corrected, planar] in rows {
                let r = 0.5 * truth;
                let dd: f64 = d.parse().unwrap();
                eprintln!(
                    "pinhole D {d} {tag}: pin {truth} mm: corrected {:+.3} um, planar {:+.3} um (seen {:+.3} um, r^3/D^2 {:.3} um)",
                    (corrected - truth) * 1e3,
                    (planar - truth) * 1e3,
                    (seen - truth) * 1e3,
                    r.powi(3) / (dd * dd) * 1e3
                );
                assert!((corrected - truth).abs() < 1e-3, "corrected {corrected}");
                if tag == "square" {
                    let closed = 2.0 * r * dd / (dd * dd - r * r).sqrt();
                    assert!((seen - closed).abs() < 1e-12, "{seen} {closed}");
                }
                // Uncorrected: what the plate sees, to within the same 1 um.
                assert!((planar - seen).abs() < 1e-3, "planar {planar}, seen {seen}");
                assert!(planar - truth > 0.3e-3, "no magnification? {planar}");
            }
        }
    }
}

/// The same pins through a telecentric lens, square on and with the view direction
/// tilted 2 deg (the apparent diameter then d sqrt(1 + tan^2 2deg), 15 um too large
/// for 25 mm): within 1 um of the truth.
#[test]
fn telecentric_pins_are_measured_to_1um() {
    let tmp = tmpdir("gauge_pins", "telecentric");
    for (tag, extra) in [("square", vec![]), ("tilted", vec!["--tilt-deg", "2,0"])] {
        let dir = tmp.join(tag);
        let mut flags = vec!["--view", "telecentric"];
        flags.extend(extra);
        let (rows, _) = render_and_measure(&dir, "10,25", &flags);
        for [truth, seen, corrected, planar] in rows {
            eprintln!(
                "telecentric {tag}: pin {truth} mm: corrected {:+.3} um, planar {:+.3} um (seen {:+.3} um)",
                (corrected - truth) * 1e3,
                (planar - truth) * 1e3,
                (seen - truth) * 1e3
            );
            assert!((corrected - truth).abs() < 1e-3, "corrected {corrected}");
            assert!((planar - seen).abs() < 1e-3, "planar {planar}, seen {seen}");
            if tag == "square" {
                assert!((seen - truth).abs() < 1e-12);
            }
        }
    }
}

/// `verify` over pin rows (5, 10, 20, 30 mm, two axis positions each, pinhole 300 mm):
/// per-pin statistics and an MPEE statement bounding them.
#[test]
fn verify_states_the_mpee_over_pins() {
    let dir = tmpdir("gauge_pins", "verify");
    let (rows, csv) = render_and_measure(
        &dir,
        "5,10,20,30",
        &[
            "--view",
            "pinhole",
            "--camera-distance",
            "300",
            "--pin-offset",
            "-0.5,0.5",
            "--noise",
            "2",
        ],
    );
    assert_eq!(rows.len(), 8);
    assert!(csv.starts_with("kind,nominal,measured,position\n"), "{csv}");
    assert_eq!(csv.lines().filter(|l| l.starts_with("pin,")).count(), 8);
    let m = dir.join("m.csv");
    std::fs::write(&m, &csv).unwrap();
    let (code, text, err) = threadcam(&["verify", m.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    eprintln!("{text}");
    assert!(text.contains("MPEE (length"), "{text}");
    let (code, json, err) = threadcam(&["verify", m.to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let blocks = v["blocks"].as_array().unwrap();
    assert_eq!(blocks.len(), 4);
    for b in blocks {
        assert_eq!(b["gauge"], "pin");
        assert_eq!(b["n"], 2);
        assert!(b["max_deviation"].as_f64().unwrap() < 1e-3, "{b}");
    }
    // Every pin's mean error is well within 1 um: A = 1 um, any L term tiny.
    let m = &v["mpee"];
    assert_eq!(m["length_a_um"], 1.0, "{v}");
    assert!(m["length_k"].as_f64().is_none_or(|k| k >= 300.0), "{v}");
}

/// Bad input exits 2 with one line: a pin diameter <= 0, a pin that does not fit the
/// frame, a pin under the flat view; `gauge --block pin:0`.
#[test]
fn bad_pins_exit_2_with_one_line() {
    let dir = tmpdir("gauge_pins", "bad");
    let out = dir.to_str().unwrap();
    for pin in ["0", "-3", "40", "nan"] {
        let (code, _, err) = sim(&[
            "render-gauge",
            "--out-dir",
            out,
            "--pin",
            pin,
            "--size",
            "2000x1700",
            "--mm-per-px",
            "0.02",
        ]);
        assert_eq!(code, Some(2), "--pin {pin}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    let (code, _, err) = sim(&[
        "render-gauge",
        "--out-dir",
        out,
        "--pin",
        "10",
        "--view",
        "flat",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    let (code, _, err) = sim(&["render-gauge", "--out-dir", out]);
    assert_eq!(code, Some(2), "{err}");
    let cal = dir.join("cal.json");
    std::fs::write(&cal, r#"{"homography": [50,0,1000,0,-50,850,0,0,1]}"#).unwrap();
    let img = dir.join("x.png");
    image::GrayImage::new(64, 64).save(&img).unwrap();
    let (code, _, err) = threadcam(&[
        "gauge",
        img.to_str().unwrap(),
        "--calibration",
        cal.to_str().unwrap(),
        "--block",
        "pin:0",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

/// A thread plug gauge (certified d2 = the seed rod's 25.2245 mm) under a pinhole
/// 300 mm away: `render-gauge --plug` renders a thread whose truth has that pitch
/// diameter, and `gauge` (kind `plug`) measures it through the helix model to within
/// 2 um (the item 4 target); `--planar` is about 100 um off.
#[test]
fn plug_gauge_pitch_diameter_through_the_helix_model() {
    let dir = tmpdir("gauge_pins", "plug");
    let out = dir.to_str().unwrap();
    let (code, _, err) = sim(&[
        "render-gauge",
        "--out-dir",
        out,
        "--plug",
        "25.2245",
        "--view",
        "pinhole",
        "--camera-distance",
        "300",
        "--size",
        "3000x2600",
    ]);
    assert_eq!(code, Some(0), "{err}");
    let truth = read_json(&dir.join("plug_25.2245_p1.json"));
    assert!((truth["pitch_diameter_mm"].as_f64().unwrap() - 25.2245).abs() < 1e-9);
    let cal = dir.join("cal.json");
    std::fs::write(&cal, truth_calibration_of(&truth).to_string()).unwrap();
    let img = dir.join("plug_25.2245_p1.png");
    let measure = |extra: &[&str]| -> f64 {
        let mut a = vec![
            "gauge",
            img.to_str().unwrap(),
            "--calibration",
            cal.to_str().unwrap(),
            "--json",
        ];
        a.extend_from_slice(extra);
        let (code, json, err) = threadcam(&a);
        assert_eq!(code, Some(0), "{err}");
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v[0]["kind"], "plug");
        v[0]["measured"].as_f64().unwrap()
    };
    let (corrected, planar) = (measure(&[]), measure(&["--planar"]));
    eprintln!(
        "plug d2 25.2245, pinhole 300 mm: corrected {:+.3} um, planar {:+.3} um",
        (corrected - 25.2245) * 1e3,
        (planar - 25.2245) * 1e3
    );
    assert!((corrected - 25.2245).abs() < 2e-3, "{corrected}");
    assert!(planar - 25.2245 > 20e-3, "{planar}");
}
