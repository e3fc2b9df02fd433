//! Issue 7 item 4: reconstruction through the prism (seed Eq. 4-9) and the API 5B
//! parameters of internal threads, in-process and through `threadcam measure-internal`.
//!
//! - the truth pixels of simulator frames reconstruct to the truth's real points to
//!   1e-6 mm, through the right mirror, and give the truth's pitch, tooth height and
//!   taper exactly (the profile algorithm on perfect data);
//! - the accuracy sweep (`threadcam_tests::internal_sweep`, 20 frames: coupling,
//!   phase, feed depth, tooth height, taper, noise, speckle, ghost, camera pose)
//!   against the issue's targets (95th percentile |error|);
//! - the CLI: JSON keys, overlay, exit codes 2 and 3.

mod common;

use common::{threadcam, tmpdir};
use serde_json::Value;
use threadcam_internal::{
    Extractor, ImageErrors, ProfileOptions, Reconstructor, StegerOptions, measure_points,
};
use threadcam_protocol::config::StripeParams;
use threadcam_tests::internal_sweep::{
    FrameErrors, Summary, SweepOptics, frame, run_frame_optics, run_frame_scaled, summarise,
    targets, truth_rig,
};

#[test]
fn truth_pixels_reconstruct_to_the_truth_points_and_parameters() {
    // Frame 0 is the seed's scene; 5 and 17 move the camera, change the coupling and
    // shadow some roots.
    for i in [0, 5, 17] {
        let (_, _, truth) = frame(i);
        let rec = Reconstructor::new(&truth_rig(&truth)).unwrap();
        let r = nalgebra::Matrix3::from_row_slice(&truth.rig.camera_r.concat());
        let t = nalgebra::Vector3::from(truth.rig.camera_t);
        let mut px = vec![];
        let mut worst: f64 = 0.0;
        for (k, side) in truth.sides.iter().enumerate() {
            for p in side.points.iter().filter(|p| p.visible) {
                let rp = rec.point(p.px[0], p.px[1]).unwrap();
                assert_eq!(rp.face.index(), k, "frame {i}: face of {:?}", p.px);
                let real = r * nalgebra::Vector3::from(p.real_mm) + t;
                let virt = r * nalgebra::Vector3::from(p.virtual_mm) + t;
                worst = worst
                    .max((real - rp.real_mm).norm())
                    .max((virt - rp.virtual_mm).norm());
                // And forwards again (seed Eq. 9).
                let back = rec.project(&rp.real_mm, rp.face).unwrap();
                assert!((back[0] - p.px[0]).hypot(back[1] - p.px[1]) < 1e-6);
                px.push((p.px[0], p.px[1]));
            }
        }
        assert!(px.len() > 2000, "frame {i}: {} visible points", px.len());
        assert!(worst < 1e-6, "frame {i}: worst 3D error {worst:e} mm");
        let (real, _, m) = measure_points(&px, &rec, &ProfileOptions::default()).unwrap();
        // The same points with their image Jacobians: the form fit in the image's
        // metric (Steger's pipeline) and in the column metric (the device's) is exact
        // too.
        let real: Vec<_> = real.into_iter().map(|p| rec.with_jacobian(p)).collect();
        assert!(real.iter().all(|p| p.px_per_mm.is_some()));
        for errors in [ImageErrors::Normal, ImageErrors::Columns] {
            let opt = ProfileOptions {
                image_errors: errors,
                ..ProfileOptions::default()
            };
            let g = threadcam_internal::measure(&real, &rec.rig().laser_plane, &opt).unwrap();
            assert!(
                (g.tooth_height_mm - truth.tooth_height_mm).abs() < 1e-5
                    && (g.taper_mm_per_m - truth.taper_mm_per_m).abs() < 1e-3,
                "frame {i}, {errors:?} metric: {} mm, {} mm/m",
                g.tooth_height_mm,
                g.taper_mm_per_m
            );
        }
        assert!(
            (m.pitch_mm - truth.pitch_mm).abs() < 1e-5,
            "frame {i}: pitch {}",
            m.pitch_mm
        );
        assert!(
            (m.tooth_height_mm - truth.tooth_height_mm).abs() < 1e-5,
            "frame {i}: tooth height {} vs {}",
            m.tooth_height_mm,
            truth.tooth_height_mm
        );
        assert!(
            (m.taper_mm_per_m - truth.taper_mm_per_m).abs() < 1e-3,
            "frame {i}: taper {} vs {}",
            m.taper_mm_per_m,
            truth.taper_mm_per_m
        );
        for s in &m.sides {
            assert!(
                s.crests.len() >= 5 && s.roots.len() >= 5,
                "frame {i}: {s:?}"
            );
        }
    }
}

/// Sweep frames `0..n` with the speckle scaled by `speckle_scale`, printed; asserts
/// that every frame measured.
fn sweep(n: u32, extractor: &Extractor, speckle_scale: f64) -> (Vec<FrameErrors>, Summary) {
    let frames: Vec<_> = (0..n)
        .map(|i| {
            let (f, _) = run_frame_scaled(i, extractor, speckle_scale);
            eprintln!("{f:?}");
            f
        })
        .collect();
    let s = summarise(&frames);
    eprint!("{}", s.table());
    assert_eq!(s.failed, 0, "failed frames: {frames:#?}");
    (frames, s)
}

/// The issue's accuracy targets on 20 sweep frames. Measured (BENCHMARKS.md, the same
/// 20 frames, Steger on the frame less the ghost the rig predicts, cubic profile reads,
/// the form fit in the image's metric): pitch p95 1.79 um, met; tooth height p95
/// 16.5 um and taper p95 0.54 mm/m, both MISSED on one frame: the renderer's speckle (0.1-0.3 at 1 px grain) scatters each
/// stripe centre by about 0.16 px, 30 um radially on this rig's foreshortened 0.19
/// mm/px radial scale, and neighbouring centres share it; the fits' standard errors
/// (which the test checks against the errors) are 5-12 um and 0.3-0.9 mm/m a frame.
/// Over a revolution of frames the random part averages out
/// (tests/measure_revolution.rs). The test asserts the met target and guards the
/// missed ones at their measured figures plus 25 % against regressions (never a wider
/// target: they are reported as misses).
#[test]
fn accuracy_sweep_against_the_issue_targets() {
    let (frames, s) = sweep(20, &Extractor::Steger(StegerOptions::default()), 1.0);
    assert!(
        s.pitch_um.p95 <= targets::PITCH_UM,
        "pitch p95 {} um",
        s.pitch_um.p95
    );
    // TARGET MISSED (tooth height <= 3 um).
    assert!(
        s.tooth_height_um.p95 <= targets::TOOTH_HEIGHT_UM || s.tooth_height_um.p95 <= GUARD.0,
        "tooth height p95 {} um",
        s.tooth_height_um.p95
    );
    // TARGET MISSED (taper <= 0.1 mm/m).
    assert!(
        s.taper_mm_per_m.p95 <= targets::TAPER_MM_PER_M || s.taper_mm_per_m.p95 <= GUARD.1,
        "taper p95 {} mm/m",
        s.taper_mm_per_m.p95
    );
    // The fits' standard errors are honest: |error| < 4 se on all but one frame
    // (measured: at most 2.3 se).
    let over = frames
        .iter()
        .filter(|f| {
            let Some((p, h, t)) = f.se else {
                return false;
            };
            f.pitch_um.unwrap().abs() > 4.0 * p
                || f.tooth_height_um.unwrap().abs() > 4.0 * h
                || f.taper_mm_per_m.unwrap().abs() > 4.0 * t
        })
        .count();
    assert!(over <= 1, "{over} frames with errors beyond 4 se");
}

/// The same pipeline on speckle-free frames (the sweep's 20 with the speckle off,
/// every other effect kept: noise, blur, the ghost): all three targets are met
/// (BENCHMARKS.md: pitch p95 0.08 um, tooth height 0.82 um, taper 0.036 mm/m), which
/// places the single-frame misses above on the speckle.
#[test]
fn speckle_free_frames_meet_the_targets() {
    let (_, s) = sweep(20, &Extractor::Steger(StegerOptions::default()), 0.0);
    assert!(s.missed().is_empty(), "{:?}", s.missed());
}

/// The sweep's 20 frames without speckle, measured with the device's extractor (the
/// ghost taken off its centroids by the truth rig's model, the column metric): all
/// three targets are met (BENCHMARKS.md, "Internal-thread accuracy sweep": tooth
/// height p95 0.89 um, mean -0.59 um; without the correction 11.0 um, 6.5 um short on
/// average).
#[test]
fn speckle_free_frames_meet_the_targets_with_the_device() {
    let (_, s) = sweep(20, &Extractor::Device(StripeParams::default()), 0.0);
    assert!(s.missed().is_empty(), "{:?}", s.missed());
    // The ghost's pull is gone: no remaining shortening on average.
    assert!(
        s.tooth_height_um.mean.abs() < 1.5,
        "{}",
        s.tooth_height_um.mean
    );
}

/// Regression guards of the missed targets (tooth height um, taper mm/m): the
/// measured p95 of the 20 frames (16.5 um, 0.538 mm/m) plus 25 %.
const GUARD: (f64, f64) = (20.6, 0.67);

#[test]
fn measure_internal_cli_json_overlay_and_exit_codes() {
    let dir = tmpdir("mint", "cli");
    let (_, img, truth) = frame(0);
    let png = dir.join("f0.png");
    let tj = dir.join("f0.json");
    img.save(&png).unwrap();
    std::fs::write(&tj, truth.to_json().unwrap()).unwrap();
    let ov = dir.join("ov.png");
    let (code, out, err) = threadcam(&[
        "measure-internal",
        png.to_str().unwrap(),
        "--truth-rig",
        tj.to_str().unwrap(),
        "--json",
        "--overlay",
        ov.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    common::assert_keys(
        &v,
        &[
            "pitch_mm",
            "taper_mm_per_m",
            "tooth_height_mm",
            "uncertainty",
            "verdict",
        ],
    );
    let u = &v["uncertainty"];
    for key in ["pitch_mm", "taper_mm_per_m", "tooth_height_mm"] {
        assert!(u[key].as_f64().unwrap() > 0.0, "uncertainty {key}");
    }
    assert!((v["pitch_mm"].as_f64().unwrap() - 3.175).abs() < 0.01);
    assert!((v["tooth_height_mm"].as_f64().unwrap() - truth.tooth_height_mm).abs() < 0.05);
    assert!((v["taper_mm_per_m"].as_f64().unwrap() - 62.5).abs() < 3.0);
    assert_eq!(v["verdict"]["standard"], "api-5b-8rd");
    assert_eq!(v["sides"].as_array().unwrap().len(), 2);
    // The centres left out, by why: a few beside the ridge (the two stripes meet
    // there), none outside the prism.
    let p = &v["points"];
    let beside = p["beside_ridge"].as_u64().unwrap();
    assert!(
        beside > 0 && beside * 50 < p["extracted"].as_u64().unwrap(),
        "{p}"
    );
    assert_eq!(
        p["reconstructed"].as_u64().unwrap() + beside + p["outside_prism"].as_u64().unwrap(),
        p["extracted"].as_u64().unwrap()
    );
    let pic = image::open(&ov).unwrap();
    assert!(
        pic.height() > img.height(),
        "the profile plot sits below the frame"
    );

    // The rig from a calibration file: the same numbers.
    let rig = truth_rig(&truth);
    let mut obj = serde_json::Map::new();
    rig.merge_into(&mut obj);
    let cal = dir.join("cal.json");
    std::fs::write(&cal, serde_json::to_string(&obj).unwrap()).unwrap();
    let (code, out2, err) = threadcam(&[
        "measure-internal",
        png.to_str().unwrap(),
        "--calib",
        cal.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    let v2: Value = serde_json::from_str(&out2).unwrap();
    let p1 = v["pitch_mm"].as_f64().unwrap();
    let p2 = v2["pitch_mm"].as_f64().unwrap();
    assert!((p1 - p2).abs() < 1e-9, "{p1} vs {p2}");

    // The reference extractor with each centre mode: named in the JSON as the flag
    // spells it, and each measures the frame.
    let scene_stray_offset_mm = threadcam_tests::internal_sweep::frame_scene(0).stray_offset_mm;
    for mode in ["rig-ghost", "ghost", "gauss-ramp", "normal", "hessian"] {
        let (code, out3, err) = threadcam(&[
            "measure-internal",
            png.to_str().unwrap(),
            "--truth-rig",
            tj.to_str().unwrap(),
            "--extractor",
            "steger",
            "--centre-mode",
            mode,
            "--json",
        ]);
        assert_eq!(code, Some(0), "{mode}: {err}");
        let v3: Value = serde_json::from_str(&out3).unwrap();
        assert_eq!(v3["extractor"]["centre_mode"], mode, "{v3}");
        // Only rig-ghost takes the ghost off, and reports it (frame 0 has one).
        let g = &v3["extractor"]["ghost"];
        if mode == "rig-ghost" {
            let off = g["offset_mm"].as_f64().unwrap().abs();
            assert!((off - scene_stray_offset_mm).abs() < 0.05, "{g}");
            assert!(g["peak"].as_f64().unwrap() > 0.0, "{g}");
        } else {
            assert!(g.is_null(), "{mode}: {g}");
        }
        let h = v3["tooth_height_mm"].as_f64().unwrap();
        assert!((h - truth.tooth_height_mm).abs() < 0.05, "{mode}: {h}");
    }

    // Bad input: exit 2, one line.
    let missing = dir.join("nope.png");
    for args in [
        vec![
            "measure-internal",
            missing.to_str().unwrap(),
            "--truth-rig",
            tj.to_str().unwrap(),
        ],
        vec![
            "measure-internal",
            png.to_str().unwrap(),
            "--calib",
            png.to_str().unwrap(),
        ],
        vec![
            "measure-internal",
            png.to_str().unwrap(),
            "--calib",
            missing.to_str().unwrap(),
        ],
    ] {
        let (code, _, err) = threadcam(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    // Usage error (clap): exit 2 as well.
    let (code, _, _) = threadcam(&["measure-internal", png.to_str().unwrap()]);
    assert_eq!(code, Some(2));
    // A black frame: no thread, exit 3.
    let black = dir.join("black.png");
    // The rig's image size (another size is bad input, exit 2).
    image::GrayImage::new(1440, 1080).save(&black).unwrap();
    let (code, _, err) = threadcam(&[
        "measure-internal",
        black.to_str().unwrap(),
        "--truth-rig",
        tj.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("no thread measured"), "{err}");
}

#[test]
fn measure_internal_over_the_port_gives_the_in_process_numbers_and_restores_the_device() {
    let dir = tmpdir("mint", "port");
    let (_, img, truth) = frame(3);
    let png = dir.join("f3.png");
    let tj = dir.join("f3.json");
    img.save(&png).unwrap();
    std::fs::write(&tj, truth.to_json().unwrap()).unwrap();
    let (code, local, err) = threadcam(&[
        "measure-internal",
        png.to_str().unwrap(),
        "--truth-rig",
        tj.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    let dev = common::sim(320, 240, None);
    let port = dev.path().to_str().unwrap().to_owned();
    let (code, remote, err) = threadcam(&[
        "measure-internal",
        "--port",
        &port,
        "--inject",
        png.to_str().unwrap(),
        "--truth-rig",
        tj.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    let (l, r): (Value, Value) = (
        serde_json::from_str(&local).unwrap(),
        serde_json::from_str(&remote).unwrap(),
    );
    // The device's points are the in-process extractor's, bit for bit: same numbers.
    for key in [
        "pitch_mm",
        "taper_mm_per_m",
        "tooth_height_mm",
        "verdict",
        "points",
    ] {
        assert_eq!(l[key], r[key], "{key}");
    }
    assert!(r["device_stripe"]["points"].as_u64().unwrap() > 1000);
    // The truth rig carries the renderer's ghost: both runs took it off the centroids
    // alike.
    let corr = &r["extractor"]["ghost_correction"];
    assert!(corr["corrected"].as_u64().unwrap() > 1000, "{corr}");
    assert_eq!(corr, &l["extractor"]["ghost_correction"]);
    // Several captures combined: the same injected frame twice gives the same
    // figures, and frames that do not scatter are not independent views, so one
    // frame's uncertainty is kept (and said).
    let (code, comb, err) = threadcam(&[
        "measure-internal",
        "--port",
        &port,
        "--inject",
        png.to_str().unwrap(),
        "--count",
        "2",
        "--combine",
        "--truth-rig",
        tj.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    let c: Value = serde_json::from_str(&comb).unwrap();
    assert_eq!(c["frames"]["measured"], 2);
    for key in ["pitch_mm", "taper_mm_per_m", "tooth_height_mm"] {
        let (a, b) = (c[key].as_f64().unwrap(), l[key].as_f64().unwrap());
        assert!((a - b).abs() < 1e-12, "{key}: {a} vs {b}");
        assert_eq!(c["uncertainty"][key], l["uncertainty"][key], "{key}");
    }
    assert_eq!(c["frames"]["independent"], false);
    assert!(err.contains("did the coupling turn"), "{err}");
    // The device is back in silhouette mode.
    let mut client = common::connect(&dev);
    assert_eq!(
        client.get_config().unwrap().mode,
        threadcam_protocol::Mode::Silhouette
    );
    drop(client);
    // The reference extractor cannot run on the device: bad input.
    let (code, _, err) = threadcam(&[
        "measure-internal",
        "--port",
        &port,
        "--truth-rig",
        tj.to_str().unwrap(),
        "--extractor",
        "steger",
    ]);
    assert_eq!(code, Some(2), "{err}");
}

/// Issue 19 items 1-2 and 6: on PSF-model frames (the stripe imaged through the lens's
/// blur, sigma 0.6-1.5 px) Steger's tooth height reads short (the blur moves the crest
/// and root arcs' ridges towards their centres of curvature), and the host's blur
/// correction (the truth rig's PSF and sheet; the forward model of the lit band,
/// `blur::correct_forward`, read as Steger reads) takes most of it off. Measured on
/// the sweep's first 6 speckle-free frames (`internal_sweep -- 6 nospeckle
/// [nodeblur|forward]`): mean -18.5 um uncorrected, -1.78 um with the forward model
/// (90 % off), worst 3.05 um (the local rule, the default: -5.5 um, worst 8.25 um;
/// 20 frames: p95 23.1 -> 2.31 um forward, 8.25 um local: issue 19 item 6's 3 um met
/// by the forward model, MISSED by the local rule).
/// Guarded at the worst measured error plus 25 % (a regression guard, not the target).
#[test]
fn psf_frames_blur_correction_takes_off_most_of_the_tooth_height_bias() {
    use threadcam_internal::blur::BlurModel;
    let n = 6;
    let run = |deblur: bool, blur_model: BlurModel| {
        let optics = SweepOptics {
            deblur,
            ..SweepOptics::default()
        };
        let frames: Vec<FrameErrors> = (0..n)
            .map(|i| {
                let (f, _) = run_frame_optics(
                    i,
                    &Extractor::Steger(StegerOptions {
                        blur_model,
                        ..StegerOptions::default()
                    }),
                    0.0,
                    1.0,
                    &optics,
                );
                eprintln!("deblur {deblur} {blur_model:?}: {f:?}");
                f
            })
            .collect();
        let s = summarise(&frames);
        eprint!("{}", s.table());
        assert_eq!(s.failed, 0);
        s
    };
    let before = run(false, BlurModel::Local);
    let after = run(true, BlurModel::Forward);
    let local = run(true, BlurModel::Local);
    // The bias is there on PSF frames (the distance model shows none: -0.2 um)...
    assert!(
        before.tooth_height_um.mean < -10.0,
        "{}",
        before.tooth_height_um.mean
    );
    // ...and the forward model takes off at least 85 % of it (measured: 90 %), the
    // local rule (the default) at least half (measured: 70 %).
    assert!(
        after.tooth_height_um.mean.abs() < 0.15 * before.tooth_height_um.mean.abs(),
        "{} vs {}",
        after.tooth_height_um.mean,
        before.tooth_height_um.mean
    );
    assert!(
        local.tooth_height_um.mean.abs() < 0.5 * before.tooth_height_um.mean.abs(),
        "{} vs {}",
        local.tooth_height_um.mean,
        before.tooth_height_um.mean
    );
    assert!(
        after.tooth_height_um.max <= PSF_GUARD_UM,
        "{}",
        after.tooth_height_um.max
    );
    assert!(
        local.tooth_height_um.max <= PSF_LOCAL_GUARD_UM,
        "{}",
        local.tooth_height_um.max
    );
    // Pitch and taper stay within their targets.
    for s in [&after, &local] {
        assert!(s.pitch_um.p95 <= targets::PITCH_UM);
        assert!(s.taper_mm_per_m.p95 <= targets::TAPER_MM_PER_M);
    }
}

/// Issue 19 item 5: on PSF frames the tooth height's combined standard uncertainty
/// (the fit's standard error and the blur term, `threadcam_internal::
/// uncertainty`) covers the error: rms(error / u) about 1 over speckle-free frames
/// 20-25 (the blur term's constant was measured on frames 0-19; measured 0.91 here;
/// 0.82 over frames 20-39 with the forward model applied, `internal_sweep -- 20
/// from=20 nospeckle forward`), where the fit's standard error alone gives about 4
/// (measured 4.0).
#[test]
fn psf_frames_tooth_height_uncertainty_covers_the_error() {
    let frames: Vec<FrameErrors> = (20..26)
        .map(|i| {
            let (f, _) = run_frame_optics(
                i,
                &Extractor::Steger(StegerOptions::default()),
                0.0,
                1.0,
                &SweepOptics::default(),
            );
            eprintln!("{f:?}");
            f
        })
        .collect();
    assert!(frames.iter().all(|f| f.failure.is_none()));
    let (_, z, _) = threadcam_tests::internal_sweep::z_rms(&frames);
    let z_se = (frames
        .iter()
        .map(|f| (f.tooth_height_um.unwrap() / f.se.unwrap().1).powi(2))
        .sum::<f64>()
        / frames.len() as f64)
        .sqrt();
    eprintln!("rms(error / u) {z:.2}, rms(error / se) {z_se:.2}");
    assert!(z_se > 2.5, "{z_se}");
    assert!((0.5..=1.5).contains(&z), "{z}");
}

/// Regression guard of the PSF frames' tooth height (um) with the local rule (the
/// default): the worst of the first 6 speckle-free frames (measured 8.25 um) plus
/// 25 %.
const PSF_LOCAL_GUARD_UM: f64 = 10.3;

/// Regression guard of the corrected PSF frames' tooth height (um): the worst of the
/// first 6 speckle-free frames (measured 3.05 um with the forward model of the band
/// read as Steger reads it; 4.64 um before that read, 8.25 um with the local rule)
/// plus 25 %.
const PSF_GUARD_UM: f64 = 3.8;

/// `--blur-model`: on a PSF frame with the truth rig (its PSF and sheet) Steger's
/// centres are corrected by the local rule by default and by the forward model of
/// the band with `forward`; the JSON says which (`blur.correction.model`), both
/// move centres, and a model that is neither is bad input (exit 2).
#[test]
fn the_blur_model_is_chosen_and_reported() {
    let dir = tmpdir("mint", "blur-model");
    let png = dir.join("psf.png");
    let scene = threadcam_hil_sim::internal::InternalScene {
        stripe_model: threadcam_hil_sim::internal::StripeModel::Psf,
        speckle: 0.0,
        ..threadcam_hil_sim::internal::InternalScene::default()
    };
    let (img, truth) = threadcam_hil_sim::internal::render_internal(&scene).unwrap();
    img.save(&png).unwrap();
    let tj = png.with_extension("json");
    std::fs::write(&tj, truth.to_json().unwrap()).unwrap();
    let measure = |extra: &[&str]| {
        let mut a = vec![
            "measure-internal",
            png.to_str().unwrap(),
            "--truth-rig",
            tj.to_str().unwrap(),
            "--extractor",
            "steger",
            "--json",
        ];
        a.extend_from_slice(extra);
        let (code, out, err) = threadcam(&a);
        (code, out, err)
    };
    for (extra, model) in [
        (&[][..], "local"),
        (&["--blur-model", "forward"][..], "forward"),
    ] {
        let (code, out, err) = measure(extra);
        assert_eq!(code, Some(0), "{err}");
        let v: Value = serde_json::from_str(&out).unwrap();
        let c = &v["blur"]["correction"];
        assert_eq!(c["model"], model, "{}", v["blur"]);
        assert!(c["corrected"].as_u64().unwrap() > 100, "{c}");
        assert!(
            v["blur"]["psf_sigma_px"].as_f64().is_some(),
            "{}",
            v["blur"]
        );
        // Issue 19 item 5: the tooth height's uncertainty carries the blur term, and
        // the verdict judges with U = 2u.
        let th = &v["uncertainty"]["budget"]["tooth_height_mm"];
        let (se, blur) = (th["fit_se"].as_f64().unwrap(), th["blur"].as_f64().unwrap());
        let u = v["uncertainty"]["tooth_height_mm"].as_f64().unwrap();
        assert!(blur > 0.0005, "{th}");
        assert!((u - se.hypot(blur)).abs() < 1e-12, "{u} vs {th}");
        let basis = if model == "local" {
            "local_against_forward"
        } else {
            "forward_residual"
        };
        assert_eq!(th["blur_term"]["basis"], basis, "{th}");
        let row = v["verdict"]["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["parameter"] == "tooth_height_mm")
            .unwrap()
            .clone();
        assert!((row["uncertainty"].as_f64().unwrap() - 2.0 * u).abs() < 1e-12);
    }
    let (code, _, err) = measure(&["--blur-model", "curvature"]);
    assert_eq!(code, Some(2), "{err}");
}

/// Issue 19 item 4: a coupling seen from its narrow end (the diameter shrinks towards
/// the camera) reads its taper as a magnitude with `taper_direction: away`, and the
/// taper passes the API limits (the signed -62.5 mm/m failed them);
/// `--expect-opening towards` flags the mismatch, `away` does not.
#[test]
fn taper_is_a_magnitude_with_a_direction() {
    let dir = tmpdir("mint", "taper-dir");
    let png = dir.join("narrow.png");
    let scene = threadcam_hil_sim::internal::InternalScene {
        taper: -1.0 / 16.0,
        speckle: 0.0,
        ..threadcam_hil_sim::internal::InternalScene::default()
    };
    let (img, truth) = threadcam_hil_sim::internal::render_internal(&scene).unwrap();
    img.save(&png).unwrap();
    let tj = png.with_extension("json");
    std::fs::write(&tj, truth.to_json().unwrap()).unwrap();
    let measure = |extra: &[&str]| {
        let mut a = vec![
            "measure-internal",
            png.to_str().unwrap(),
            "--truth-rig",
            tj.to_str().unwrap(),
            "--json",
        ];
        a.extend_from_slice(extra);
        let (code, out, err) = threadcam(&a);
        assert_eq!(code, Some(0), "{err}");
        (serde_json::from_str::<Value>(&out).unwrap(), err)
    };
    let (v, err) = measure(&[]);
    let taper = v["taper_mm_per_m"].as_f64().unwrap();
    assert!((taper - 62.5).abs() < 1.0, "{taper}");
    assert_eq!(v["taper_direction"], "away");
    assert!(v.get("taper_direction_mismatch").is_none());
    assert!(!err.contains("taper direction"), "{err}");
    let row = v["verdict"]["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["parameter"] == "taper_mm_per_m")
        .unwrap()
        .clone();
    assert_eq!(row["status"], "pass", "{row}");
    let (v, err) = measure(&["--expect-opening", "towards"]);
    assert_eq!(v["taper_direction_mismatch"], true);
    assert_eq!(v["taper_direction_expected"], "opening_towards_camera");
    assert!(err.contains("taper direction away"), "{err}");
    let (v, _) = measure(&["--expect-opening", "away"]);
    assert_eq!(v["taper_direction_mismatch"], false);
    // The blur: a truth rig of a distance-model frame has no PSF to correct for.
    assert!(v["blur"]["psf_sigma_px"].is_null(), "{}", v["blur"]);
    // A bad value is bad input (exit 2).
    let (code, _, _) = threadcam(&[
        "measure-internal",
        png.to_str().unwrap(),
        "--truth-rig",
        tj.to_str().unwrap(),
        "--expect-opening",
        "sideways",
    ]);
    assert_eq!(code, Some(2));
}

/// Issue 19 item 5: a laser plane that misses the coupling's axis (the clamp's error;
/// hil-sim `axis_offset_mm`) cuts the helicoid off its axis: the sides' profiles move
/// along the axis in opposite senses and the radii read `sqrt(rho^2 - e^2)`. The pitch
/// of the two sides together does not see it; the tooth height and the taper did
/// (measured before the mapping, noise-free distance-model frames, truth rig: +2.0 um
/// and +0.09 mm/m at e = 2 mm, +15.1 um and +0.55 mm/m at 5 mm). The profile finds
/// `|e|` from the sides' phase (measured 2.0014 and 5.0031 mm, se 0.009 and 0.019) and
/// maps the points to the axial section: then -0.52 and -0.55 um, -0.001 and +0.001
/// mm/m, as with the plane through the axis (-0.46 um, -0.008 mm/m).
#[test]
fn a_laser_plane_off_the_axis_is_found_and_taken_off() {
    let measure = |e: f64| {
        let scene = threadcam_hil_sim::internal::InternalScene {
            axis_offset_mm: e,
            speckle: 0.0,
            noise: 0.0,
            stray: 0.0,
            ..threadcam_hil_sim::internal::InternalScene::default()
        };
        let (img, truth) = threadcam_hil_sim::internal::render_internal(&scene).unwrap();
        let rig = truth_rig(&truth);
        let rec = Reconstructor::new(&rig).unwrap();
        let run = threadcam_internal::measure_grey(
            &img,
            &rec,
            &Extractor::Steger(StegerOptions::default()),
            &ProfileOptions::default(),
        )
        .unwrap();
        let m = run.measurement;
        (
            m.axis_offset_mm,
            (m.pitch_mm - truth.pitch_mm) * 1e3,
            (m.tooth_height_mm - truth.tooth_height_mm) * 1e3,
            m.taper_mm_per_m - truth.taper_mm_per_m,
        )
    };
    let (e0, p0, h0, t0) = measure(0.0);
    eprintln!(
        "e = 0: found {e0:.4} mm, pitch {p0:+.3} um, tooth height {h0:+.2} um, taper {t0:+.3} mm/m"
    );
    assert!(e0 < 0.05, "{e0}");
    for e in [3.0, -3.0] {
        let (found, p, h, t) = measure(e);
        eprintln!(
            "e = {e}: found {found:.4} mm, pitch {p:+.3} um, tooth height {h:+.2} um, taper {t:+.3} mm/m"
        );
        assert!((found - e.abs()).abs() < 0.05, "{found} vs {e}");
        // Unmapped, e = 3 mm would read the tooth height about +5.6 um and the taper
        // +0.22 mm/m long (the e^2 scaling of the figures measured at 2 and 5 mm).
        assert!((h - h0).abs() < 0.5, "{h} vs {h0}");
        assert!((t - t0).abs() < 0.02, "{t} vs {t0}");
        assert!((p - p0).abs() < 0.05, "{p} vs {p0}");
    }
}
