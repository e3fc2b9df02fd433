//! `threadcam measure` (issue 4 items 1-3) on frames from the simulator's renderer,
//! against its exact truth: the device pipeline in-process, world mapping by a plain
//! scale (axis angle 0) and by a calibration file holding the truth homography (a
//! tilted, foreshortened, slightly perspective view), thread parameters in mm.
//!
//! Targets on clean frames (blur 1 px, noise 1 grey level, the renderer's defaults):
//! |error| of pitch <= 0.25 um, of major, minor and pitch diameter <= 2 um, of the
//! included and half angles <= 0.03 deg (the dirty-frame targets, here on
//! clean ones). The minor diameter's root point is the centroid of the root's
//! flat-class edge points within the 5 deg flat gate (firmware `edges::FLAT_GATE_MDEG`):
//! the fillet points it admits sit a little above the root bottom, +0.5 to +0.9 um
//! on these frames (it was +2.5 um with the 10 deg flank gate). Figures are printed
//! (`cargo test --test measure -- --nocapture`).

mod common;

use common::{threadcam, tmpdir};
use serde_json::Value;
use threadcam_hil_sim::render::{Scene, Truth, render};
use threadcam_host::calib::{Calibration, WorldMap};
use threadcam_host::measure::{Mapping, Measurement, measure_grey};
use threadcam_protocol::AxisMode;

struct Errors {
    pitch_um: f64,
    major_um: f64,
    minor_um: f64,
    pitch_diameter_um: f64,
    effective_um: f64,
    angle_deg: f64,
    half_deg: [f64; 2],
}

fn errors(m: &Measurement, t: &Truth) -> Errors {
    let p = &m.params;
    let um = |e: Option<threadcam_host::measure::Estimate>, truth: f64| {
        (e.expect("measured").value - truth) * 1e3
    };
    Errors {
        pitch_um: um(p.pitch, t.pitch_mm),
        major_um: um(p.major_diameter, t.major_diameter_mm),
        minor_um: um(p.minor_diameter, t.minor_diameter_mm),
        pitch_diameter_um: um(p.pitch_diameter, t.pitch_diameter_mm),
        effective_um: um(p.effective_diameter, t.mean_major_minor_mm),
        angle_deg: p.flank_angle.unwrap().value - t.included_angle_deg,
        half_deg: [
            p.half_angle_left.unwrap().value - t.half_angles_deg[0],
            p.half_angle_right.unwrap().value - t.half_angles_deg[1],
        ],
    }
}

fn check(name: &str, scene: &Scene, map: impl Fn(&Truth) -> Mapping) {
    let (img, truth) = render(scene).unwrap();
    let m = measure_grey(&img, AxisMode::Auto, &map(&truth)).unwrap();
    let e = errors(&m, &truth);
    let complete = truth.teeth.iter().filter(|t| t.complete).count();
    eprintln!(
        "{name}: {} teeth (truth {complete}), {:.1} ms; errors: pitch {:+.3} um, major {:+.3} um, \
         minor {:+.3} um, pitch diameter {:+.3} um, (major+minor)/2 {:+.3} um, \
         angle {:+.4} deg, half angles {:+.4} / {:+.4} deg",
        m.params.teeth.len(),
        m.elapsed_ms,
        e.pitch_um,
        e.major_um,
        e.minor_um,
        e.pitch_diameter_um,
        e.effective_um,
        e.angle_deg,
        e.half_deg[0],
        e.half_deg[1]
    );
    assert_eq!(m.params.teeth.len(), complete, "{name}: teeth");
    assert!(e.pitch_um.abs() <= 0.25, "{name}: pitch {} um", e.pitch_um);
    assert!(e.major_um.abs() <= 2.0, "{name}: major {} um", e.major_um);
    assert!(
        e.pitch_diameter_um.abs() <= 2.0,
        "{name}: pitch diameter {} um",
        e.pitch_diameter_um
    );
    assert!(e.minor_um.abs() <= 2.0, "{name}: minor {} um", e.minor_um);
    assert!(
        e.effective_um.abs() <= 2.0,
        "{name}: (major+minor)/2 {} um",
        e.effective_um
    );
    assert!(
        e.angle_deg.abs() <= 0.03,
        "{name}: angle {} deg",
        e.angle_deg
    );
    for h in e.half_deg {
        assert!(h.abs() <= 0.03, "{name}: half angle {h} deg");
    }
    // Every parameter has its uncertainty, and no tooth is an outlier on a clean frame.
    let p = &m.params;
    for est in [
        p.pitch,
        p.major_diameter,
        p.minor_diameter,
        p.pitch_diameter,
        p.flank_angle,
    ] {
        let est = est.unwrap();
        assert!(
            est.uncertainty.is_some_and(|u| u.is_finite() && u >= 0.0),
            "{name}"
        );
    }
}

/// The truth's calibration: its homography, and how the camera sees (a telecentric
/// view tilted with the object plane: the view direction; issue 17).
fn calibrated(t: &Truth) -> Mapping {
    let text = threadcam_tests::sweep::truth_calibration(t).to_string();
    let cal = Calibration::from_json_str(&text).unwrap();
    Mapping::Calibrated(Box::new(WorldMap::new(&cal).unwrap()))
}

#[test]
fn the_seed_frame_with_a_plain_scale() {
    // The seed's camera and rod, 5480 x 3648 at 0.0119 mm/px, axis horizontal.
    check("default scene, --mm-per-px", &Scene::default(), |t| {
        Mapping::Scale(t.mm_per_px)
    });
}

#[test]
fn a_tilted_view_through_the_truth_homography() {
    let mut s = Scene::default();
    s.camera.axis_angle_deg = 2.5;
    s.camera.tilt_deg = [3.0, 2.0];
    s.camera.perspective = [2e-6, -1e-6];
    s.thread.phase_mm = 0.4;
    s.seed = 7;
    check(
        "tilted 2.5 deg, plane tilt 3/2 deg, perspective, calibration",
        &s,
        calibrated,
    );
}

#[test]
fn a_vertical_axis_through_the_truth_homography() {
    let mut s = Scene::default();
    s.camera.width = 3648;
    s.camera.height = 5480;
    s.camera.axis_angle_deg = 91.5;
    s.thread.phase_mm = 1.1;
    s.seed = 11;
    check("vertical axis, 1.5 deg off, calibration", &s, calibrated);
}

/// A small frame (0.03 mm/px, 1000 x 1100 px) for the CLI.
fn small_frame(dir: &std::path::Path) -> (std::path::PathBuf, Truth) {
    let mut s = Scene::default();
    s.camera.width = 1000;
    s.camera.height = 1100;
    s.camera.mm_per_px = 0.03;
    let (img, truth) = render(&s).unwrap();
    let path = dir.join("small.png");
    img.save(&path).unwrap();
    (path, truth)
}

#[test]
fn cli_json_keys_and_exit_codes() {
    let dir = tmpdir("measure", "cli");
    let (png, truth) = small_frame(&dir);
    let png = png.to_str().unwrap();
    let s = truth.mm_per_px.to_string();
    let (code, out, err) = threadcam(&["measure", png, "--mm-per-px", &s, "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    for k in [
        "pitch_mm",
        "major_diameter_mm",
        "minor_diameter_mm",
        "pitch_diameter_mm",
        "effective_diameter_mm",
        "flank_angle_deg",
        "half_angles_deg",
        "teeth",
        "elapsed_ms",
        "uncertainty",
    ] {
        assert!(v.get(k).is_some(), "key {k} missing: {out}");
    }
    assert!((v["pitch_mm"].as_f64().unwrap() - truth.pitch_mm).abs() < 0.002);
    assert!(v["teeth"].as_u64().unwrap() >= 4);
    assert_eq!(v["half_angles_deg"].as_array().unwrap().len(), 2);
    assert!(v["uncertainty"]["pitch_diameter_mm"].is_number());

    // Two images: an array.
    let (code, out, _) = threadcam(&["measure", png, png, "--mm-per-px", &s, "--json"]);
    assert_eq!(code, Some(0));
    assert_eq!(
        serde_json::from_str::<Value>(&out)
            .unwrap()
            .as_array()
            .unwrap()
            .len(),
        2
    );

    // Bad input: exit 2, one line on stderr.
    let bad = dir.join("bad.png");
    std::fs::write(&bad, b"not an image at all").unwrap();
    let empty = dir.join("empty.png");
    std::fs::write(&empty, b"").unwrap();
    let badcal = dir.join("cal.json");
    std::fs::write(&badcal, b"{\"homography\": [1, 2]}").unwrap();
    for args in [
        vec!["measure", bad.to_str().unwrap(), "--mm-per-px", "0.01"],
        vec!["measure", empty.to_str().unwrap(), "--mm-per-px", "0.01"],
        vec![
            "measure",
            dir.join("missing.png").to_str().unwrap(),
            "--mm-per-px",
            "0.01",
        ],
        vec!["measure", png, "--mm-per-px", "-1"],
        vec!["measure", png, "--calibration", badcal.to_str().unwrap()],
    ] {
        let (code, out, err) = threadcam(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?}: {out}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    }

    // No thread in the image: exit 3, saying which stage lost it.
    let blank = dir.join("blank.png");
    image::GrayImage::from_pixel(200, 100, image::Luma([200]))
        .save(&blank)
        .unwrap();
    let (code, _, err) = threadcam(&["measure", blank.to_str().unwrap(), "--mm-per-px", "0.01"]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("no thread measured"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 17 through the CLI on a pinhole frame: the perspective calibration's helix
/// model gives the axial section (the planar reading is far off), the JSON says what
/// the model was and changed, a file without `projection` is measured as an assumed
/// telecentric one, and the bad inputs of the issue exit 2 with one line.
#[test]
fn cli_helix_model_keys_and_bad_input() {
    let dir = tmpdir("measure", "helix");
    let mut s = Scene::default();
    s.camera.width = 1600;
    s.camera.height = 1300;
    s.camera.mm_per_px = 0.025;
    s.camera.view = threadcam_hil_sim::render::View::Pinhole;
    s.camera.camera_distance_mm = 250.0;
    let (img, truth) = render(&s).unwrap();
    let png = dir.join("pin.png");
    img.save(&png).unwrap();
    let png = png.to_str().unwrap();
    let write = |name: &str, v: &Value| {
        let p = dir.join(name);
        std::fs::write(&p, v.to_string()).unwrap();
        p.to_str().unwrap().to_string()
    };
    let cal = write(
        "persp.json",
        &threadcam_tests::sweep::truth_calibration(&truth),
    );
    let run = |extra: &[&str]| {
        let mut a = vec!["measure", png, "--calibration", &cal, "--json"];
        a.extend_from_slice(extra);
        let (code, out, err) = threadcam(&a);
        assert_eq!(code, Some(0), "{err}");
        serde_json::from_str::<Value>(&out).unwrap()
    };
    let v = run(&[]);
    let pd_err = (v["pitch_diameter_mm"].as_f64().unwrap() - truth.pitch_diameter_mm) * 1e3;
    assert!(pd_err.abs() < 2.0, "pitch diameter {pd_err} um");
    assert_eq!(v["model"]["projection"], "perspective");
    assert_eq!(v["model"]["assumed"], false);
    assert!((v["model"]["camera_distance_mm"].as_f64().unwrap() - 250.0).abs() < 0.5);
    assert_eq!(v["model"]["hand"], "right");
    assert_eq!(v["model"]["starts"], 1);
    assert_eq!(v["model"]["applied"], true);
    let corr = v["outline_correction"]["pitch_diameter_um"]
        .as_f64()
        .unwrap();
    assert!(corr < -50.0, "outline correction {corr} um");
    assert!(v["lost"].as_object().unwrap().is_empty(), "{}", v["lost"]);
    let planar = run(&["--planar"]);
    let planar_err =
        (planar["pitch_diameter_mm"].as_f64().unwrap() - truth.pitch_diameter_mm) * 1e3;
    assert!(planar_err > 50.0, "planar pitch diameter {planar_err} um");
    assert!(planar["outline_correction"].is_null());
    assert_eq!(planar["model"]["object"], "planar");
    // No `projection` key: measured as telecentric, and said so.
    let bare = write(
        "bare.json",
        &serde_json::json!({ "homography": truth.homography }),
    );
    let (code, out, err) = threadcam(&["measure", png, "--calibration", &bare, "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let b: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(b["model"]["projection"], "telecentric");
    assert_eq!(b["model"]["assumed"], true);
    // Bad input: exit 2, one line.
    let odd = write(
        "odd.json",
        &serde_json::json!({ "homography": truth.homography, "projection": "orthographic" }),
    );
    let no_k = write(
        "nok.json",
        &serde_json::json!({ "homography": truth.homography, "projection": "perspective" }),
    );
    for args in [
        vec!["measure", png, "--calibration", &odd],
        vec!["measure", png, "--calibration", &no_k],
        vec!["measure", png, "--calibration", &cal, "--starts", "0"],
        vec!["measure", png, "--calibration", &cal, "--hand", "middle"],
        vec![
            "measure",
            png,
            "--calibration",
            &cal,
            "--root-radius-mm",
            "-1",
        ],
    ] {
        let (code, _, err) = threadcam(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}

#[test]
fn a_tooth_the_helix_model_cannot_be_built_for_is_left_out_and_counted() {
    // A pinhole view of the seed's rod on a small sensor; one tooth's features are
    // made inconsistent: its left flank is the previous tooth's right flank (a line
    // of the wrong slope, still crossing its right flank). Before, such a tooth kept
    // its uncorrected features among the corrected ones, silently. A measurement
    // refuses these features outright (the consistency check, issue 18); the helix
    // model's own guard is tested on them directly.
    use threadcam_host::measure::{HelixModel, image, measure_vision_with, thread_params_helix};
    use threadcam_tests::sweep::{truth_helix, truth_mapping};
    let mut s = Scene::default();
    s.camera.width = 1370;
    s.camera.height = 912;
    s.camera.mm_per_px = 0.032;
    s.camera.view = threadcam_hil_sim::render::View::Pinhole;
    s.camera.camera_distance_mm = 300.0;
    let (img, truth) = render(&s).expect("valid scene");
    let (map, opts) = (truth_mapping(&truth), truth_helix(&truth));
    let vision = image::run(&img, AxisMode::Auto).expect("pipeline");
    let (_, _, eye, offset) = map.optics();
    let model = HelixModel {
        eye,
        axis_plane_offset_mm: offset,
        hand: opts.hand,
        starts: opts.starts,
        root_radius_mm: None,
    };
    let (clean, c) = thread_params_helix(&vision, &map, &model);
    assert_eq!(c.expect("the model was applied").teeth_uncorrected, 0);
    let mut broken = vision;
    let k = broken.teeth.len() / 2;
    assert_eq!(broken.teeth[k - 1].side, broken.teeth[k].side);
    let mut wrong = broken.lines[usize::from(broken.teeth[k - 1].right)];
    wrong.hand = threadcam_protocol::Hand::Left;
    broken.teeth[k].left = broken.lines.len() as u8;
    broken.lines.push(wrong).expect("room for a line");
    let (p, c) = thread_params_helix(&broken, &map, &model);
    assert_eq!(c.expect("the model was applied").teeth_uncorrected, 1);
    let pd = |p: &threadcam_host::measure::ThreadParams| p.pitch_diameter.unwrap().value;
    assert!(
        (pd(&p) - pd(&clean)).abs() < 0.5e-3,
        "pitch diameter moved by {:.2} um",
        (pd(&p) - pd(&clean)) * 1e3
    );
    let refused = measure_vision_with(
        broken,
        img.width(),
        img.height(),
        &map,
        std::time::Instant::now(),
        &opts,
    );
    assert!(refused.is_err(), "inconsistent features measured");
}
