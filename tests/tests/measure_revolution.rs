//! Issue 7's targets over revolutions: one coupling measured at several rotations
//! and the frames combined (`threadcam_internal::revolution`,
//! `threadcam measure-internal --combine`, `threadcam-sim render-internal
//! --rotation-deg`).
//!
//! - the CLI: frames rendered by the simulator's CLI at several rotations, combined;
//!   the JSON keys; a frame without a thread left out and named; exit codes;
//! - on real frames of the sweep: the combined figures' errors stay within their
//!   Type A standard errors, which shrink as `1/sqrt(n)` from one frame's scatter;
//! - the targets on 20 couplings x 64 rotations, with Steger's centres and with the
//!   device's (`#[ignore]`: 22 and 12 min on 2 cores, more than CI's budget; run by
//!   `cargo test --release -p threadcam-tests --test measure_revolution -- --ignored`,
//!   or the `revolution_sweep` example, figures in BENCHMARKS.md): pitch, tooth
//!   height and taper met.

mod common;

use common::{bin, threadcam, tmpdir};
use serde_json::Value;
use std::process::Command;
use threadcam_internal::{Extractor, StegerOptions};
use threadcam_tests::internal_sweep::summarise;
use threadcam_tests::revolution_sweep::run_revolution;

#[test]
fn measure_internal_combine_over_rendered_rotations() {
    let dir = tmpdir("mrev", "cli");
    let mut pngs = vec![];
    for (k, deg) in [0.0, 60.0, 120.0, 180.0, 240.0, 300.0].iter().enumerate() {
        let png = dir.join(format!("r{k}.png"));
        let st = Command::new(bin("threadcam-sim"))
            .args(["render-internal", "--out", png.to_str().unwrap()])
            .args([
                "--rotation-deg",
                &deg.to_string(),
                "--seed",
                &(100 + k).to_string(),
            ])
            .args(["--truth", dir.join(format!("r{k}.json")).to_str().unwrap()])
            .status()
            .unwrap();
        assert!(st.success());
        pngs.push(png.to_str().unwrap().to_string());
    }
    let black = dir.join("black.png");
    // The rig's image size (another size is bad input, exit 2).
    image::GrayImage::new(1440, 1080).save(&black).unwrap();
    let truth = dir.join("r0.json");
    let tj: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let rig = truth.to_str().unwrap();

    // Each frame alone, then combined: the combined figures are the frames' means.
    let mut args: Vec<&str> = vec!["measure-internal"];
    args.extend(pngs.iter().map(String::as_str));
    args.extend(["--truth-rig", rig, "--json"]);
    let (code, out, err) = threadcam(&args);
    assert_eq!(code, Some(0), "{err}");
    let each: Vec<Value> = serde_json::from_str(&out).unwrap();
    let mean = |key: &str| each.iter().map(|v| v[key].as_f64().unwrap()).sum::<f64>() / 6.0;
    // --rotation-deg turned the coupling: the profile moved by -P deg / 360.
    let pitch: f64 = 25.4 / 8.0;
    for (k, deg) in [0.0, 60.0, 120.0, 180.0, 240.0, 300.0].iter().enumerate() {
        let text = std::fs::read_to_string(dir.join(format!("r{k}.json"))).unwrap();
        let t: Value = serde_json::from_str(&text).unwrap();
        let phase = t["scene"]["phase_mm"].as_f64().unwrap();
        let want = (-pitch * deg / 360.0).rem_euclid(pitch);
        let got = phase.rem_euclid(pitch);
        assert!((got - want).abs() < 1e-9, "rotation {deg}: phase {phase}");
    }

    let mut cargs = args.clone();
    cargs.push("--combine");
    cargs.insert(1, black.to_str().unwrap());
    let (code, out, err) = threadcam(&cargs);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("black.png: left out of the combination: no thread"),
        "{err}"
    );
    let v: Value = serde_json::from_str(&out).unwrap();
    common::assert_keys(
        &v,
        &[
            "pitch_mm",
            "taper_mm_per_m",
            "tooth_height_mm",
            "uncertainty",
            "verdict",
            "frames",
        ],
    );
    assert_eq!(v["combined"], true);
    assert_eq!(v["frames"]["given"], 7);
    assert_eq!(v["frames"]["measured"], 6);
    assert_eq!(v["frames"]["used"], 6);
    assert_eq!(v["frames"]["failed"].as_array().unwrap().len(), 1);
    assert_eq!(v["frames"]["each"].as_array().unwrap().len(), 6);
    for key in ["pitch_mm", "taper_mm_per_m", "tooth_height_mm"] {
        let c = v[key].as_f64().unwrap();
        assert!((c - mean(key)).abs() < 1e-12, "{key}: {c} vs {}", mean(key));
        assert!(v["uncertainty"][key].as_f64().unwrap() > 0.0);
    }
    let th = tj["tooth_height_mm"].as_f64().unwrap();
    assert!((v["tooth_height_mm"].as_f64().unwrap() - th).abs() < 0.02);
    assert_eq!(v["verdict"]["standard"], "api-5b-8rd");

    // Text output names the combination.
    cargs.retain(|a| *a != "--json");
    let (code, out, _) = threadcam(&cargs);
    assert_eq!(code, Some(0));
    assert!(
        out.starts_with("combined over 7 frames (6 measured, 6 used)"),
        "{out}"
    );

    // One frame is not a combination (a bad option: exit 2), nor is one frame with a
    // thread (exit 3); an unreadable image is bad input (2).
    let (code, _, err) = threadcam(&[
        "measure-internal",
        &pngs[0],
        "--truth-rig",
        rig,
        "--combine",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("at least 2"), "{err}");
    let (code, _, err) = threadcam(&[
        "measure-internal",
        &pngs[0],
        black.to_str().unwrap(),
        "--truth-rig",
        rig,
        "--combine",
    ]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("black.png: left out"), "{err}");
    let missing = dir.join("nope.png");
    let (code, _, err) = threadcam(&[
        "measure-internal",
        &pngs[0],
        missing.to_str().unwrap(),
        "--truth-rig",
        rig,
        "--combine",
    ]);
    assert_eq!(code, Some(2), "{err}");
    // A rotation the simulator cannot use.
    let st = Command::new(bin("threadcam-sim"))
        .args([
            "render-internal",
            "--out",
            dir.join("x.png").to_str().unwrap(),
        ])
        .args(["--rotation-deg", "nan"])
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(2));
}

/// On two sweep couplings (the default scene and a 3-1/2 in one with other noise
/// levels) over 24 rotations: every frame measures; the frames' scatter is what their
/// own fits' standard errors predict (within a factor 2: the per-frame uncertainty is
/// honest); the combination is several times better than one frame, and its errors are
/// within 3.5 of its standard errors here. What repeats from frame to frame does not
/// average out (BENCHMARKS.md "Revolutions"); since the ghost is taken off through the
/// rig and the form fit measures in the image's metric, little is left of it.
#[test]
fn combined_errors_stay_within_their_standard_errors() {
    // One frame's scatter: 5-8 um and 0.3-0.5 mm/m; 24 frames: under 2 um, 0.12 mm/m.
    combined_within_se(&Extractor::Steger(StegerOptions::default()), (2.0, 0.12));
}

/// The same with the device's centroids (the ghost taken off by the truth rig's model,
/// the column metric): what was its ghost's repeating pull (-3 to -17 um per coupling)
/// is gone, so the combined errors are within their standard errors too.
#[test]
fn combined_device_errors_stay_within_their_standard_errors() {
    // 24 frames: 1.54 / 2.00 um and 0.090 / 0.108 mm/m measured on the two couplings
    // (one frame scatters a little more than Steger's); guarded at +25 %.
    combined_within_se(
        &Extractor::Device(threadcam_protocol::config::StripeParams::default()),
        (2.5, 0.135),
    );
}

/// Couplings 0 and 3 over 24 rotations with `ex`: the frames' scatter is what their
/// fits predict, the combined standard errors are below `(tooth height um, taper
/// mm/m)`, and the errors within 3.5 of them.
fn combined_within_se(ex: &Extractor, (max_sh, max_st): (f64, f64)) {
    for i in [0, 3] {
        let r = run_revolution(i, 24, ex);
        eprintln!("{r:?}");
        assert!(r.measured >= 23, "{r:?}");
        let e = &r.errors;
        let (sp, sh, st) = e.se.expect("combined");
        let ratio = [
            r.frame_sd.0 / r.frame_fit_se.0,
            r.frame_sd.1 / r.frame_fit_se.1,
            r.frame_sd.2 / r.frame_fit_se.2,
        ];
        assert!(ratio.iter().all(|q| (0.5..2.0).contains(q)), "{ratio:?}");
        assert!(sh < max_sh && st < max_st, "{sh} um, {st} mm/m");
        assert!(e.pitch_um.unwrap().abs() < 3.5 * sp, "{r:?}");
        assert!(e.tooth_height_um.unwrap().abs() < 3.5 * sh, "{r:?}");
        assert!(e.taper_mm_per_m.unwrap().abs() < 3.5 * st, "{r:?}");
    }
}

/// The issue's targets on revolutions: 20 couplings, 64 rotations each (5.6 deg
/// steps), every frame measured with `ex`, asserted.
fn targets_over_revolutions(ex: &Extractor) {
    let errors: Vec<_> = (0..20)
        .map(|i| {
            let r = run_revolution(i, 64, ex);
            eprintln!("{r:?}");
            r.errors
        })
        .collect();
    let s = summarise(&errors);
    eprint!("{}", s.table());
    assert!(s.missed().is_empty(), "{:?}", s.missed());
}

/// Steger's centres (the rig's ghost taken off the frame). Measured (BENCHMARKS.md
/// "Revolutions", session 8, centres beside the ridge left out): pitch p95 0.14 um,
/// tooth height p95 2.87 um, taper p95 0.075 mm/m: all three met and asserted (session
/// 6: 0.25, 2.91, 0.080; at 32 rotations the taper missed by 0.001 mm/m on random
/// error). The runs are seeded: the same code gives the same figures.
#[test]
#[ignore = "22 min on 2 cores: run with --ignored, or the revolution_sweep example"]
fn revolutions_against_the_issue_targets() {
    targets_over_revolutions(&Extractor::Steger(StegerOptions::default()));
}

/// The device's column centroids, corrected for the ghost by the rig's model (the
/// truth's), in the column metric. Measured (BENCHMARKS.md "Revolutions", session 8,
/// centres beside the ridge left out): pitch p95 0.26 um, tooth height p95 2.35 um,
/// taper p95 0.069 mm/m: all three met (12 min of the sweep; the test renders the same
/// frames; session 7: 0.28, 2.28, 0.065).
#[test]
#[ignore = "12 min on 2 cores: run with --ignored, or the revolution_sweep example"]
fn revolutions_with_the_device_against_the_issue_targets() {
    targets_over_revolutions(&Extractor::Device(
        threadcam_protocol::config::StripeParams::default(),
    ));
}
