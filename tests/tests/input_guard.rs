//! Issue 18 items 7-15: meaningless input must not exit 0, outputs never destroy
//! inputs, a bad file does not end a batch, special files do not hang. Each test was
//! seen failing on the code before the fix.

mod common;
#[path = "common/input_files.rs"]
mod files;

use common::{threadcam, tmpdir};
use files::{noise, one_line, p, png_header_only, scale_calibration, threadcam_within};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use threadcam_hil_sim::internal::render_step;
use threadcam_hil_sim::render::{Scene, render};
use threadcam_host::measure::{self, HelixOptions, Mapping};
use threadcam_protocol::{AxisMode, Point};
use threadcam_tests::step_sweep::frame_scene;

/// The seed's rod on a small frame (0.03 mm/px, 1000 x 1100 px).
fn thread_scene() -> Scene {
    let mut s = Scene::default();
    s.camera.width = 1000;
    s.camera.height = 1100;
    s.camera.mm_per_px = 0.03;
    s
}

fn thread_frame(path: &Path) {
    let (img, _) = render(&thread_scene()).unwrap();
    img.save(path).unwrap();
}

/// A step-block frame and its truth file (the rig).
fn step_frame(dir: &Path) -> (PathBuf, PathBuf) {
    let (img, truth) = render_step(&frame_scene(0)).unwrap();
    let png = dir.join("step.png");
    let tj = dir.join("step.json");
    img.save(&png).unwrap();
    std::fs::write(&tj, truth.to_json().unwrap()).unwrap();
    (png, tj)
}

// ---- item 7: a step measurement must find its steps ----

#[test]
fn measure_step_refuses_noise() {
    let dir = tmpdir("guard", "stepnoise");
    let (_, rig) = step_frame(&dir);
    let mut frames = vec![];
    for i in 0..4 {
        let f = dir.join(format!("noise{i}.png"));
        noise(&f, 1440, 1080, i + 1);
        frames.push(f);
    }
    let (code, out, err) = threadcam(&["measure-step", p(&frames[0]), "--truth-rig", p(&rig)]);
    assert_eq!(code, Some(3), "noise measured: {out}{err}");
    assert!(err.contains("no step height measured"), "{err}");
    assert!(
        err.contains("residual") || err.contains("plausib"),
        "says which check failed: {err}"
    );
    let mut args = vec!["measure-step", "--combine", "--truth-rig", p(&rig)];
    args.extend(frames.iter().map(|f| p(f)));
    let (code, out, err) = threadcam(&args);
    assert_eq!(code, Some(3), "noise combined: {out}{err}");
}

#[test]
fn measure_step_still_measures_the_block_and_judges_the_nominal() {
    let dir = tmpdir("guard", "stepgood");
    let (png, rig) = step_frame(&dir);
    let (code, out, err) = threadcam(&["measure-step", p(&png), "--truth-rig", p(&rig)]);
    assert_eq!(code, Some(0), "{out}{err}");
    // A 10 mm block read against a 25 mm nominal is not the block the user named.
    let (code, _, err) = threadcam(&[
        "measure-step",
        p(&png),
        "--truth-rig",
        p(&rig),
        "--nominal-mm",
        "25",
    ]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("plausib"), "{err}");
}

// ---- item 8: the calibration's image size ----

#[test]
fn calibration_for_another_image_size_is_bad_input() {
    let dir = tmpdir("guard", "calsize");
    let img = dir.join("rod.png");
    thread_frame(&img);
    let wrong = dir.join("wrong.json");
    scale_calibration(&wrong, Some((1280, 960)));
    let right = dir.join("right.json");
    scale_calibration(&right, Some((1000, 1100)));
    let (code, out, err) = threadcam(&["measure", p(&img), "--calibration", p(&wrong)]);
    assert_eq!(code, Some(2), "{out}{err}");
    one_line(&err);
    assert!(
        err.contains("1280x960") && err.contains("1000x1100"),
        "{err}"
    );
    let (code, _, err) = threadcam(&["measure", p(&img), "--calibration", p(&right)]);
    assert_eq!(code, Some(0), "{err}");
    // gauge (a plug gauge is measured as a thread).
    let (code, out, err) = threadcam(&[
        "gauge",
        p(&img),
        "--calibration",
        p(&wrong),
        "--block",
        "plug:25.2",
    ]);
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(err.contains("1280x960"), "{err}");
}

#[test]
fn rig_for_another_image_size_is_bad_input() {
    let dir = tmpdir("guard", "rigsize");
    let (png, rig) = step_frame(&dir);
    let small = dir.join("small.png");
    let img = image::open(&png).unwrap().to_luma8();
    image::imageops::crop_imm(&img, 0, 0, 1280, 960)
        .to_image()
        .save(&small)
        .unwrap();
    for cmd in ["measure-step", "measure-internal"] {
        let (code, out, err) = threadcam(&[cmd, p(&small), "--truth-rig", p(&rig)]);
        assert_eq!(code, Some(2), "{cmd}: {out}{err}");
        assert!(err.contains("1280x960"), "{cmd}: {err}");
    }
}

// ---- item 9: physically meaningful ranges ----

#[test]
fn absurd_numbers_are_refused() {
    let dir = tmpdir("guard", "ranges");
    let img = dir.join("rod.png");
    thread_frame(&img);
    for s in ["1e154", "1e308", "1e-30", "5000"] {
        let (code, out, err) = threadcam(&["measure", p(&img), "--mm-per-px", s]);
        assert_eq!(code, Some(2), "--mm-per-px {s}: {out}{err}");
        assert!(err.contains("--mm-per-px"), "{err}");
    }
    let (code, out, err) = threadcam(&["design", "--step-mm", "1e-300"]);
    assert_eq!(code, Some(2), "design --step-mm 1e-300: {out}{err}");
}

#[test]
fn map_inverse_refuses_points_behind_the_camera() {
    let dir = tmpdir("guard", "behind");
    // A perspective homography: the horizon w = 0 at world y = 100 mm; beyond it the
    // points are behind the camera.
    let cal = dir.join("cal.json");
    std::fs::write(
        &cal,
        serde_json::json!({
            "homography": [10.0, 0.0, 640.0, 0.0, 10.0, 480.0, 0.0, -0.01, 1.0],
        })
        .to_string(),
    )
    .unwrap();
    let (code, out, err) = threadcam(&["map", "--calibration", p(&cal), "--inverse", "0", "50"]);
    assert_eq!(code, Some(0), "in front: {out}{err}");
    let (code, out, err) = threadcam(&["map", "--calibration", p(&cal), "--inverse", "0", "150"]);
    assert_ne!(code, Some(0), "behind the camera mapped: {out}{err}");
}

// ---- item 10: features that cannot be a thread ----

/// The features of the rendered rod, and its mapping.
fn rod_vision() -> (threadcam_protocol::Vision, u32, u32, Mapping) {
    let (img, _) = render(&thread_scene()).unwrap();
    let v = measure::pipeline::run(&img, AxisMode::Auto).unwrap();
    assert!(v.teeth.len() >= 6, "{} teeth", v.teeth.len());
    (v, img.width(), img.height(), Mapping::Scale(0.03))
}

fn measure_features(
    v: &threadcam_protocol::Vision,
    w: u32,
    h: u32,
    map: &Mapping,
) -> Result<measure::Measurement, measure::MeasureError> {
    measure::measure_vision_with(
        v.clone(),
        w,
        h,
        map,
        Instant::now(),
        &HelixOptions::default(),
    )
}

#[test]
fn corrupted_features_are_refused() {
    let (v, w, h, map) = rod_vision();
    if let Err(e) = measure_features(&v, w, h, &map) {
        panic!("the clean features do not measure: {e}");
    }
    let mut cases: Vec<(&str, threadcam_protocol::Vision)> = vec![];
    // One apex moved by a third of a pitch along the axis.
    let mut c = v.clone();
    c.teeth[2].apex.x_q8 += 256 * 28;
    c.teeth[2].apex.y_q8 += 256 * 28;
    cases.push(("apex moved", c));
    // A crest point outside the frame.
    let mut c = v.clone();
    c.teeth[1].crest = Some(Point {
        x_q8: 256 * 9000,
        y_q8: 256 * 50,
    });
    cases.push(("crest outside", c));
    // A line centroid outside the frame.
    let mut c = v.clone();
    c.lines[0].centroid.y_q8 = -256 * 4000;
    cases.push(("centroid outside", c));
    // A left flank's moments mirrored: its direction is a right flank's.
    let mut c = v.clone();
    let i = usize::from(c.teeth[3].left);
    c.lines[i].sxy_q16 = -c.lines[i].sxy_q16;
    cases.push(("direction against class", c));
    // A tooth naming the same line as both flanks.
    let mut c = v.clone();
    c.teeth[4].right = c.teeth[4].left;
    cases.push(("same line twice", c));
    // One changed byte in an apex's high bits.
    let mut c = v.clone();
    c.teeth[0].apex.x_q8 ^= 1 << 17;
    cases.push(("apex byte flipped", c));
    for (what, c) in &cases {
        match measure_features(c, w, h, &map) {
            Ok(m) => panic!(
                "{what}: measured, pitch {:?}",
                m.params.pitch.map(|e| e.value)
            ),
            Err(e) => assert!(
                matches!(e, measure::MeasureError::Inconsistent(_)),
                "{what}: {e}"
            ),
        }
    }
}

// ---- item 11: never write an output over an input ----

#[test]
fn outputs_over_inputs_are_refused() {
    let dir = tmpdir("guard", "overwrite");
    let img = dir.join("rod.png");
    thread_frame(&img);
    let before = std::fs::read(&img).unwrap();
    for flag in ["--overlay", "--csv", "--summary-json"] {
        let (code, out, err) =
            threadcam(&["measure", p(&img), "--mm-per-px", "0.03", flag, p(&img)]);
        assert_eq!(code, Some(2), "{flag}: {out}{err}");
        one_line(&err);
        assert_eq!(
            std::fs::read(&img).unwrap(),
            before,
            "{flag} destroyed the input"
        );
    }
    // Another spelling of the same file.
    let other = dir.join(".").join("rod.png");
    let (code, _, err) = threadcam(&[
        "measure",
        p(&img),
        "--mm-per-px",
        "0.03",
        "--overlay",
        p(&other),
    ]);
    assert_eq!(code, Some(2), "{err}");
    // The calibration file is an input too.
    let cal = dir.join("cal.json");
    scale_calibration(&cal, None);
    let cal_before = std::fs::read(&cal).unwrap();
    let (code, _, err) = threadcam(&[
        "measure",
        p(&img),
        "--calibration",
        p(&cal),
        "--csv",
        p(&cal),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(std::fs::read(&cal).unwrap(), cal_before);
    // calibrate --out onto one of its images.
    let (code, _, err) = threadcam(&[
        "calibrate",
        "--images",
        p(&img),
        "--target",
        "chessboard:9x6:5",
        "--out",
        p(&img),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(
        std::fs::read(&img).unwrap(),
        before,
        "calibrate --out destroyed the input"
    );
    // measure-internal --overlay onto its image.
    let (png, rig) = step_frame(&dir);
    let png_before = std::fs::read(&png).unwrap();
    let (code, _, err) = threadcam(&[
        "measure-internal",
        p(&png),
        "--truth-rig",
        p(&rig),
        "--overlay",
        p(&png),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(std::fs::read(&png).unwrap(), png_before);
}

#[test]
fn batch_overlay_names_are_never_inputs_and_never_collide() {
    let dir = tmpdir("guard", "batchnames");
    let a = dir.join("a.png");
    thread_frame(&a);
    // `ov-a.png` is what the overlay of a.png would be called, and a later input.
    let ov_a = dir.join("ov-a.png");
    std::fs::copy(&a, &ov_a).unwrap();
    let before = std::fs::read(&ov_a).unwrap();
    let out = dir.join("ov.png");
    let (code, o, err) = threadcam(&[
        "measure",
        p(&a),
        p(&ov_a),
        "--mm-per-px",
        "0.03",
        "--overlay",
        p(&out),
    ]);
    assert_eq!(code, Some(2), "{o}{err}");
    assert_eq!(
        std::fs::read(&ov_a).unwrap(),
        before,
        "an input was overwritten"
    );
    // Two inputs with one stem in different folders: two overlays.
    let (d1, d2) = (dir.join("x"), dir.join("y"));
    std::fs::create_dir_all(&d1).unwrap();
    std::fs::create_dir_all(&d2).unwrap();
    let (f1, f2) = (d1.join("part.png"), d2.join("part.png"));
    std::fs::copy(&a, &f1).unwrap();
    std::fs::copy(&a, &f2).unwrap();
    let ov = dir.join("o.png");
    let (code, o, err) = threadcam(&[
        "measure",
        p(&f1),
        p(&f2),
        "--mm-per-px",
        "0.03",
        "--overlay",
        p(&ov),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&o).unwrap();
    let names: Vec<&str> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["overlay"].as_str().unwrap())
        .collect();
    assert_eq!(names.len(), 2);
    assert_ne!(names[0], names[1], "two images, one overlay");
    for n in names {
        assert!(Path::new(n).is_file(), "{n}");
    }
}

// ---- item 12: atomic writes ----

#[test]
fn outputs_are_written_whole_without_temporaries_left() {
    let dir = tmpdir("guard", "atomic");
    let img = dir.join("rod.png");
    thread_frame(&img);
    let csv = dir.join("r.csv");
    std::fs::write(&csv, "old").unwrap();
    let (code, _, err) = threadcam(&[
        "measure",
        p(&img),
        "--mm-per-px",
        "0.03",
        "--csv",
        p(&csv),
        "--overlay",
        p(&dir.join("ov.png")),
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(std::fs::read_to_string(&csv).unwrap().starts_with("image,"));
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["ov.png", "r.csv", "rod.png"]);
}

// ---- item 13: gauge goes on after a bad image ----

#[test]
fn gauge_continues_after_an_unreadable_image() {
    let dir = tmpdir("guard", "gaugebatch");
    let img = dir.join("plug_25.2_p1.png");
    thread_frame(&img);
    let bad = dir.join("plug_25.2_p2.png");
    std::fs::write(&bad, "not an image").unwrap();
    let cal = dir.join("cal.json");
    scale_calibration(&cal, None);
    let (code, out, err) = threadcam(&["gauge", p(&bad), p(&img), "--calibration", p(&cal)]);
    assert_ne!(code, Some(0), "{err}");
    assert!(
        err.contains("plug_25.2_p2.png"),
        "names the bad file: {err}"
    );
    let rows: Vec<&str> = out.lines().collect();
    assert_eq!(
        rows.len(),
        2,
        "the header and the good image's row: {out}\n{err}"
    );
    assert!(rows[1].starts_with("plug,25.2,"), "{out}");
}

// ---- item 15: special files ----

#[cfg(unix)]
#[test]
fn special_files_are_refused_not_read() {
    let dir = tmpdir("guard", "fifo");
    let fifo = dir.join("frame.png");
    let st = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(st.success());
    let cal = dir.join("cal.json");
    scale_calibration(&cal, None);
    let limit = Duration::from_secs(20);
    let rod = dir.join("rod.png");
    let runs: Vec<Vec<&str>> = vec![
        vec!["measure", p(&fifo), "--mm-per-px", "0.03"],
        vec!["measure", "/dev/zero", "--mm-per-px", "0.03"],
        vec!["measure", "/dev/urandom", "--mm-per-px", "0.03"],
        vec![
            "gauge",
            p(&fifo),
            "--calibration",
            p(&cal),
            "--block",
            "length:20",
        ],
        vec![
            "calibrate",
            "--images",
            p(&fifo),
            "--target",
            "chessboard:9x6:5",
            "--out",
            "/dev/null/x",
        ],
        vec!["measure", p(&rod), "--calibration", p(&fifo)],
    ];
    for args in &runs {
        let (code, err) = threadcam_within(args, limit);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains("not a regular file"), "{args:?}: {err}");
        assert!(!err.contains("empty file"), "{args:?}: {err}");
    }
}

// ---- messages ----

#[test]
fn toml_errors_say_the_cause() {
    let dir = tmpdir("guard", "toml");
    let img = dir.join("rod.png");
    thread_frame(&img);
    let tol = dir.join("t.toml");
    std::fs::write(
        &tol,
        "name = \"x\"\n[limits]\nmajor_diameter_mm = [26.6, \n",
    )
    .unwrap();
    let (code, _, err) = threadcam(&[
        "measure",
        p(&img),
        "--mm-per-px",
        "0.03",
        "--tolerances",
        p(&tol),
    ]);
    assert_eq!(code, Some(2), "{err}");
    one_line(&err);
    let cause = err.split("column").nth(1).unwrap_or("");
    assert!(cause.contains(':') && cause.len() > 8, "no cause: {err}");
}

#[test]
fn invalid_block_is_not_called_missing() {
    let dir = tmpdir("guard", "block");
    let img = dir.join("rod.png");
    thread_frame(&img);
    let cal = dir.join("cal.json");
    scale_calibration(&cal, None);
    let (_, _, missing) = threadcam(&["gauge", p(&img), "--calibration", p(&cal)]);
    let (code, _, invalid) = threadcam(&[
        "gauge",
        p(&img),
        "--calibration",
        p(&cal),
        "--block",
        "length:abc",
    ]);
    assert_eq!(code, Some(2), "{invalid}");
    one_line(&invalid);
    assert!(invalid.contains("length:abc"), "{invalid}");
    assert_ne!(missing, invalid);
}

/// measure-internal on noise (checked for item 7): no thread, exit 3, alone and with
/// --combine (it was so before; kept as a guard).
#[test]
fn measure_internal_refuses_noise() {
    let dir = tmpdir("guard", "intnoise");
    let (_, rig) = step_frame(&dir);
    let mut frames = vec![];
    for i in 0..2 {
        let f = dir.join(format!("noise{i}.png"));
        noise(&f, 1440, 1080, 10 + i);
        frames.push(f);
    }
    let (code, out, err) = threadcam(&["measure-internal", p(&frames[0]), "--truth-rig", p(&rig)]);
    assert_eq!(code, Some(3), "{out}{err}");
    let mut args = vec!["measure-internal", "--combine", "--truth-rig", p(&rig)];
    args.extend(frames.iter().map(|f| p(f)));
    let (code, out, err) = threadcam(&args);
    assert_eq!(code, Some(3), "{out}{err}");
}

#[test]
fn memory_limit_says_the_declared_size() {
    let dir = tmpdir("guard", "limit");
    let big = dir.join("big.png");
    png_header_only(&big, 40_000, 40_000);
    let (code, _, err) = threadcam(&["measure", p(&big), "--mm-per-px", "0.03"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("40000x40000"), "{err}");
}

#[test]
fn count_zero_is_refused() {
    for (cmd, extra) in [
        ("measure", &["--mm-per-px", "0.03"][..]),
        ("measure-internal", &[][..]),
    ] {
        let mut args = vec![cmd, "--port", "/dev/null", "--count", "0"];
        args.extend_from_slice(extra);
        let (code, out, err) = threadcam(&args);
        assert_eq!(code, Some(2), "{cmd}: {out}{err}");
        assert!(err.contains("--count"), "{cmd}: {err}");
    }
}

#[cfg(unix)]
#[test]
fn non_utf8_names_are_escaped_not_replaced() {
    use std::os::unix::ffi::OsStrExt;
    let dir = tmpdir("guard", "utf8");
    let a = dir.join(std::ffi::OsStr::from_bytes(b"rod\xff.png"));
    let b = dir.join(std::ffi::OsStr::from_bytes(b"rod\xfe.png"));
    thread_frame(&a);
    std::fs::copy(&a, &b).unwrap();
    let csv = dir.join("r.csv");
    let (code, _, err) = std::process::Command::new(common::bin("threadcam"))
        .arg("measure")
        .arg(&a)
        .arg(&b)
        .args(["--mm-per-px", "0.03", "--csv"])
        .arg(&csv)
        .output()
        .map(|o| {
            (
                o.status.code(),
                o.stdout,
                String::from_utf8_lossy(&o.stderr).into_owned(),
            )
        })
        .unwrap();
    assert_eq!(code, Some(0), "{err}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(!text.contains('\u{fffd}'), "lossy: {text}");
    assert!(
        text.contains("rod\\xff.png") && text.contains("rod\\xfe.png"),
        "{text}"
    );
}

#[test]
fn subfolders_of_a_batch_folder_are_named() {
    let dir = tmpdir("guard", "subdir");
    thread_frame(&dir.join("a.png"));
    std::fs::create_dir_all(dir.join("more")).unwrap();
    thread_frame(&dir.join("more").join("b.png"));
    let (code, _, err) = threadcam(&["measure", p(&dir), "--mm-per-px", "0.03"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("more") && err.contains("not searched"),
        "silent: {err}"
    );
}

#[test]
fn twelve_bit_data_in_a_16_bit_png_keeps_its_contrast() {
    let dir = tmpdir("guard", "twelve");
    let (img, _) = render(&thread_scene()).unwrap();
    let (w, h) = img.dimensions();
    let data: Vec<u16> = img
        .as_raw()
        .iter()
        .map(|&v| (u32::from(v) * 4095 / 255) as u16)
        .collect();
    let path = dir.join("rod12.png");
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(w, h, data)
        .unwrap()
        .save(&path)
        .unwrap();
    let (code, out, err) = threadcam(&["measure", p(&path), "--mm-per-px", "0.03", "--json"]);
    assert_eq!(code, Some(0), "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let pitch = v["pitch_mm"].as_f64().unwrap_or(f64::NAN);
    assert!((pitch - 2.54).abs() < 0.01, "pitch {pitch}: {out}");
}

#[cfg(target_os = "linux")]
#[test]
fn files_and_dev_null_are_not_serial_ports() {
    let dir = tmpdir("guard", "port");
    let f = dir.join("port.txt");
    std::fs::write(&f, "x").unwrap();
    for port in ["/dev/null", p(&f)] {
        let (code, _, err) = threadcam(&["info", "--port", port]);
        assert_eq!(code, Some(2), "{port}: {err}");
        one_line(&err);
        assert!(err.contains("not a serial port"), "{port}: {err}");
    }
}

/// One flipped bit anywhere in a frame's teeth and lines (a fake device's CRC-valid
/// corruption, issue 18 item 10): 210 seeded flips. None may give a pitch off the
/// clean frame's by more than its own k = 2 uncertainty plus 1 um while exiting 0.
#[test]
fn single_bit_flips_never_give_a_wrong_pitch() {
    let (v, w, h, map) = rod_vision();
    let clean = measure_features(&v, w, h, &map).unwrap();
    let p0 = clean.params.pitch.unwrap().value;
    let mut s = 0x1234_5678_9abc_def0u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let (mut refused, mut right, mut wrong) = (0, 0, vec![]);
    for run in 0..210 {
        let mut c = v.clone();
        let r = next();
        let bit = ((r >> 8) % 32) as u32;
        let flip32 = |x: &mut i32| *x ^= 1i32.wrapping_shl(bit);
        if r % 2 == 0 {
            let t = (r >> 16) as usize % c.teeth.len();
            let tooth = &mut c.teeth[t];
            match (r >> 24) % 4 {
                0 => flip32(&mut tooth.apex.x_q8),
                1 => flip32(&mut tooth.apex.y_q8),
                2 => {
                    if let Some(p) = tooth.crest.as_mut() {
                        flip32(&mut p.y_q8)
                    }
                }
                _ => {
                    if let Some(p) = tooth.root.as_mut() {
                        flip32(&mut p.x_q8)
                    }
                }
            }
        } else {
            let i = (r >> 16) as usize % c.lines.len();
            let l = &mut c.lines[i];
            let bit64 = ((r >> 8) % 64) as u32;
            match (r >> 24) % 6 {
                0 => flip32(&mut l.centroid.x_q8),
                1 => flip32(&mut l.centroid.y_q8),
                2 => l.sxy_q16 ^= 1i64.wrapping_shl(bit64),
                3 => l.sxx_q16 ^= 1i64.wrapping_shl(bit64),
                4 => flip32(&mut l.ends[0].x_q8),
                _ => flip32(&mut l.ends[1].y_q8),
            }
        }
        match measure_features(&c, w, h, &map) {
            Err(_) => refused += 1,
            Ok(m) => match m.params.pitch {
                Some(e) if (e.value - p0).abs() <= e.uncertainty.unwrap_or(0.0) + 1e-3 => {
                    right += 1
                }
                other => wrong.push((run, other.map(|e| (e.value, e.uncertainty)))),
            },
        }
    }
    eprintln!("refused {refused}, right {right}, wrong {}", wrong.len());
    assert!(wrong.is_empty(), "wrong pitches exit 0: {wrong:?}");
}

/// A 1 x 1 image is bad input in-process and over the port alike (it was 2 and 3).
#[test]
fn a_one_pixel_image_is_bad_input_over_the_port_too() {
    let dir = tmpdir("guard", "onepx");
    let one = dir.join("one.png");
    image::GrayImage::from_pixel(1, 1, image::Luma([128]))
        .save(&one)
        .unwrap();
    let (code, _, err) = threadcam(&["measure", p(&one), "--mm-per-px", "0.03"]);
    assert_eq!(code, Some(2), "in-process: {err}");
    let dev = common::sim(640, 480, None);
    let port = dev.path().to_str().unwrap().to_string();
    let (code, _, err) = threadcam(&[
        "measure",
        "--port",
        &port,
        "--inject",
        p(&one),
        "--mm-per-px",
        "0.03",
    ]);
    assert_eq!(code, Some(2), "over the port: {err}");
    one_line(&err);
}
