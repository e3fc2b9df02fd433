//! Tests of `threadcam-sim render` and `batch` (flags, files, truth).

use std::path::PathBuf;

use super::batch::{BatchArgs, run_batch};
use super::render::{RenderArgs, run_render};
use crate::render::render;
use clap::{CommandFactory, Parser};

#[derive(Debug, Parser)]
enum Cmd {
    Render(RenderArgs),
    Batch(BatchArgs),
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("threadcam-render-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn parse(args: &[&str]) -> Result<Cmd, clap::Error> {
    Cmd::try_parse_from(std::iter::once("threadcam-sim").chain(args.iter().copied()))
}

#[test]
fn flags_are_well_formed() {
    Cmd::command().debug_assert();
}

#[test]
fn render_writes_image_and_truth_with_the_flags_applied() {
    let d = tmp("render");
    let out = d.join("f.png");
    let out_s = out.to_str().expect("utf8 path");
    let cmd = parse(&[
        "render",
        "--out",
        out_s,
        "--width",
        "320",
        "--height",
        "240",
        "--mm-per-px",
        "0.02",
        "--tpi",
        "20",
        "--major-mm",
        "4",
        "--minor-mm",
        "3.2",
        "--half-angles",
        "29,31",
        "--tilt-deg",
        "-2,1",
        "--axis-angle-deg",
        "-1.5",
        "--dust",
        "3",
        "--oil",
        "1",
        "--particles",
        "2",
        "--seed",
        "5",
        "--root-radius-mm",
        "0.05",
    ])
    .expect("parse");
    let Cmd::Render(args) = cmd else {
        panic!("not render")
    };
    run_render(&args).expect("render");
    let img = image::open(&out).expect("png").into_luma8();
    assert_eq!(img.dimensions(), (320, 240));
    let truth: crate::render::Truth =
        serde_json::from_str(&std::fs::read_to_string(d.join("f.json")).expect("truth"))
            .expect("json");
    assert_eq!(truth.half_angles_deg, [29.0, 31.0]);
    assert!((truth.pitch_mm - 1.27).abs() < 1e-12);
    assert_eq!(truth.scene.camera.tilt_deg, [-2.0, 1.0]);
    assert_eq!(truth.contaminants.len(), 6);
    assert_eq!(truth.seed, 5);
    // The scene in the truth re-renders the identical image.
    let (again, _) = render(&truth.scene).expect("render");
    assert_eq!(again.as_raw(), img.as_raw());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn view_flags_reach_the_scene_and_the_truth() {
    let d = tmp("view");
    let out = d.join("v.png");
    let out_s = out.to_str().expect("utf8 path");
    let base = [
        "render",
        "--out",
        out_s,
        "--width",
        "320",
        "--height",
        "240",
        "--mm-per-px",
        "0.02",
        "--tpi",
        "20",
        "--major-mm",
        "4",
        "--minor-mm",
        "3.2",
        "--noise",
        "0",
    ];
    let with = |extra: &[&str]| {
        let mut v: Vec<&str> = base.to_vec();
        v.extend_from_slice(extra);
        parse(&v)
    };
    let Cmd::Render(args) = with(&[
        "--view",
        "pinhole",
        "--camera-distance",
        "200",
        "--camera-tilt",
        "1,-0.5",
        "--hand",
        "left",
        "--starts",
        "2",
    ])
    .expect("parse") else {
        panic!("not render")
    };
    run_render(&args).expect("render");
    let truth: crate::render::Truth =
        serde_json::from_str(&std::fs::read_to_string(d.join("v.json")).expect("truth"))
            .expect("json");
    assert_eq!(truth.format_version, 2);
    assert_eq!(truth.projection, "pinhole");
    assert_eq!(truth.hand, crate::render::Hand::Left);
    assert_eq!(truth.starts, 2);
    assert!((truth.lead_mm - 2.54).abs() < 1e-12);
    assert_eq!(truth.camera_distance_mm, Some(200.0));
    assert_eq!(truth.camera_tilt_deg, Some([1.0, -0.5]));
    let c = truth.camera_centre_mm.expect("centre");
    assert!((c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() - 200.0 < 1e-9);
    let k = truth.camera_matrix.expect("K");
    assert!((k[0] - 200.0 / 0.02).abs() < 1e-9);
    // The default view is telecentric; flat is the old renderer.
    let Cmd::Render(args) = with(&[]).expect("parse") else {
        panic!("not render")
    };
    assert_eq!(
        args.scene.to_scene().expect("scene").camera.view,
        crate::render::View::Telecentric
    );
    // Zero starts and a pinhole with the telecentric tilt are scene errors (exit 2).
    for extra in [
        &["--starts", "0"][..],
        &["--view", "pinhole", "--tilt-deg", "1,0"],
    ] {
        let Cmd::Render(args) = with(extra).expect("parse") else {
            panic!("not render")
        };
        let err = run_render(&args).expect_err("rejected");
        assert!(
            err.chain().any(|c| c.is::<crate::render::SceneError>()),
            "{err:#}"
        );
    }
    assert!(with(&["--hand", "up"]).is_err());
    assert!(with(&["--view", "fisheye"]).is_err());
    assert!(with(&["--starts", "-1"]).is_err());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let d = tmp("bad");
    let out = d.join("f.png");
    let out_s = out.to_str().expect("utf8 path");
    let cmd = parse(&[
        "render",
        "--out",
        out_s,
        "--width",
        "64",
        "--height",
        "64",
        "--minor-mm",
        "30",
    ])
    .expect("parse");
    let Cmd::Render(args) = cmd else {
        panic!("not render")
    };
    let err = run_render(&args).expect_err("minor > major");
    assert!(format!("{err:#}").contains("minor"), "{err:#}");
    assert!(!out.exists());
    assert!(parse(&["render", "--out", out_s, "--half-angles", "1,2,3"]).is_err());
    assert!(
        parse(&[
            "render",
            "--out",
            out_s,
            "--angle-deg",
            "60",
            "--half-angles",
            "30,30"
        ])
        .is_err()
    );
    let cmd = parse(&[
        "render",
        "--out",
        out_s,
        "--scene",
        "/nonexistent/scene.json",
    ])
    .expect("parse");
    let Cmd::Render(args) = cmd else {
        panic!("not render")
    };
    assert!(run_render(&args).is_err());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn batch_is_reproducible_and_varied() {
    let d = tmp("batch");
    let dir = d.to_str().expect("utf8 path");
    let run = || {
        let cmd = parse(&[
            "batch",
            "--count",
            "3",
            "--out-dir",
            dir,
            "--width",
            "200",
            "--height",
            "160",
            "--mm-per-px",
            "0.03",
            "--tpi",
            "16",
            "--major-mm",
            "4",
            "--minor-mm",
            "3.0",
            "--dust",
            "2",
            "--seed",
            "11",
        ])
        .expect("parse");
        let Cmd::Batch(args) = cmd else {
            panic!("not batch")
        };
        run_batch(&args).expect("batch");
        (0..3)
            .map(|i| std::fs::read(d.join(format!("frame_{i:04}.png"))).expect("png"))
            .collect::<Vec<_>>()
    };
    let a = run();
    let b = run();
    assert_eq!(a, b);
    assert_ne!(a[0], a[1]);
    assert!(d.join("batch.json").exists());
    let t: crate::render::Truth =
        serde_json::from_str(&std::fs::read_to_string(d.join("frame_0001.json")).expect("truth"))
            .expect("json");
    assert!((t.scene.camera.axis_angle_deg).abs() <= 3.0);
    assert!((t.scene.camera.mm_per_px / 0.03 - 1.0).abs() <= 0.02 + 1e-12);
    let _ = std::fs::remove_dir_all(&d);
}
