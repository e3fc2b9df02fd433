//! `threadcam calibrate`: Zhang's calibration from point correspondences
//! (`--points`) or from target images (`--images GLOB --target SPEC`) (issue 5
//! item 3), written as the calibration JSON.
//!
//! The file says how the camera sees (issue 17 item 2, key `projection`): Zhang's
//! method calibrates a pinhole camera and writes `"perspective"`. `--telecentric`
//! calibrates a telecentric lens instead, which has no perspective (Zhang's method
//! cannot separate its focal length and distance): the main image's plane-to-image
//! map is fitted as an affine map (6 parameters, linear least squares over all its
//! correspondences) and written as `homography` with last row 0 0 1,
//! `"projection": "telecentric"`, no camera matrix and no distortion.

use super::print_json;
use crate::BadInput;
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::PathBuf;
use threadcam_host::calib::detect::TargetSpec;
use threadcam_host::calib::points::read_correspondences;
use threadcam_host::calib::targets::{ImageOutcome, calibrate_views, detect_all, outcomes};
use threadcam_host::calib::zhang::plane_homography;
use threadcam_host::calib::{
    Calibration, CalibrationReport, DistortionModel, Projection, ZhangError, ZhangOptions,
    calibrate,
};

/// Arguments of `threadcam calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// Target model file: "X Y" pairs (Z = 0), whitespace-separated, any number per
    /// line, in the target's unit (mm for a mm target), followed by one points file
    /// per image with the pixel coordinates of the same points in the same order
    /// (the format of Zhang's published data).
    #[arg(long, num_args = 2.., value_names = ["MODEL", "IMAGE"], required_unless_present = "images", conflicts_with_all = ["images", "target"])]
    points: Vec<PathBuf>,
    /// Target images: files or glob patterns (quoted, expanded here, sorted), e.g.
    /// 'calib/*.png'. Needs --target.
    #[arg(long, num_args = 1.., value_name = "GLOB", requires = "target")]
    images: Vec<String>,
    /// The target in the images: chessboard:COLSxROWS:SQUARE_MM (inner corners) or
    /// dots:COLSxROWS:PITCH_MM[:DIAMETER_MM] (the diameter enables the perspective
    /// correction of the dot centroids).
    // The help text's brackets are the syntax, not links.
    #[allow(rustdoc::broken_intra_doc_links)]
    #[arg(long, value_name = "SPEC")]
    target: Option<TargetSpec>,
    /// Distortion coefficients to estimate: none|k1|k1k2|k1k2k3|full (full = k1, k2,
    /// p1, p2, k3) [default: full]. Not with --telecentric.
    #[arg(long, value_name = "MODEL")]
    distortion: Option<DistortionModel>,
    /// Estimate the skew (gamma); otherwise gamma = 0. Not with --telecentric.
    #[arg(long)]
    skew: bool,
    /// The target set was imaged through a telecentric lens: fit the main image's
    /// plane-to-image map as an affine map (no perspective, no camera matrix, no
    /// distortion) and write `"projection": "telecentric"`. Without it the calibration
    /// is Zhang's pinhole model, written as `"projection": "perspective"`.
    #[arg(long)]
    telecentric: bool,
    /// Image size WxH in pixels (stored in the calibration file).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    image_size: Option<(u32, u32)>,
    /// Image (0-based, in the order given) whose target plane is the world frame
    /// (seed 000 uses the first: 0). World coordinates are in the model file's unit.
    #[arg(long, default_value_t = 0, value_name = "N")]
    main_image: usize,
    /// Calibration file to write.
    #[arg(long, default_value = "calibration.json", value_name = "FILE")]
    out: PathBuf,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{s}`: expected WxH, e.g. 640x480"))?;
    let w: u32 = w.trim().parse().map_err(|_| format!("`{s}`: bad width"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("`{s}`: bad height"))?;
    if w == 0 || h == 0 {
        return Err(format!("`{s}`: width and height must be positive"));
    }
    Ok((w, h))
}

fn opt(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_string(), |v| format!("{v:.6}"))
}

fn table(rep: &CalibrationReport, out: &std::path::Path) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let k = &rep.intrinsics;
    let d = rep.distortion.to_array();
    let sd = rep.std.clone().unwrap_or_default();
    let _ = writeln!(
        s,
        "projection {} (pinhole camera, Zhang's method)",
        Projection::Perspective.name()
    );
    let _ = writeln!(
        s,
        "{} views, distortion {}, skew {}, {} iterations ({:?})",
        rep.views.len(),
        rep.distortion_model,
        if rep.skew { "estimated" } else { "fixed at 0" },
        rep.iterations,
        rep.stop
    );
    let _ = writeln!(s, "{:<12} {:>16} {:>12}", "parameter", "value", "std");
    for (name, v, e) in [
        ("alpha px", k.alpha, sd.alpha),
        ("beta px", k.beta, sd.beta),
        ("gamma px", k.gamma, sd.gamma),
        ("u0 px", k.u0, sd.u0),
        ("v0 px", k.v0, sd.v0),
        ("k1", d[0], sd.distortion[0]),
        ("k2", d[1], sd.distortion[1]),
        ("p1", d[2], sd.distortion[2]),
        ("p2", d[3], sd.distortion[3]),
        ("k3", d[4], sd.distortion[4]),
    ] {
        let _ = writeln!(s, "{name:<12} {v:>16.6} {:>12}", opt(e));
    }
    let _ = writeln!(
        s,
        "{:<6} {:>10} {:>10}  outlier",
        "view", "rms px", "max px"
    );
    for v in &rep.views {
        let _ = writeln!(
            s,
            "{:<6} {:>10.4} {:>10.4}  {}",
            v.index,
            v.rms_px,
            v.max_px,
            if v.outlier { "YES" } else { "" }
        );
    }
    let _ = writeln!(s, "overall RMS {:.4} px", rep.rms_px);
    for w in &rep.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    let _ = write!(s, "wrote {}", out.display());
    s
}

/// Expands files and glob patterns, sorted within each pattern, duplicates removed.
fn expand(patterns: &[String]) -> Result<Vec<PathBuf>, BadInput> {
    let mut out: Vec<PathBuf> = Vec::new();
    for p in patterns {
        if !p.contains(['*', '?', '[']) {
            out.push(PathBuf::from(p));
            continue;
        }
        let paths = glob::glob(p).map_err(|e| BadInput(format!("--images `{p}`: {e}")))?;
        let mut v: Vec<PathBuf> = paths
            .filter_map(Result::ok)
            .filter(|p| p.is_file())
            .collect();
        if v.is_empty() {
            return Err(BadInput(format!("--images `{p}`: no file matches")));
        }
        v.sort();
        out.extend(v);
    }
    let mut seen = std::collections::HashSet::new();
    out.retain(|p| seen.insert(p.clone()));
    Ok(out)
}

fn images_table(imgs: &[ImageOutcome], rep: Option<&CalibrationReport>) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<40} {:>10} {:>10}  status",
        "image", "rms px", "max px"
    );
    for o in imgs {
        let name = o.file.display().to_string();
        match (o.view, rep) {
            (Some(v), Some(r)) => {
                if let Some(vr) = r.views.get(v) {
                    let _ = writeln!(
                        s,
                        "{name:<40} {:>10.4} {:>10.4}  view {v}{}",
                        vr.rms_px,
                        vr.max_px,
                        if vr.outlier { ", OUTLIER" } else { "" }
                    );
                }
            }
            _ => {
                let why = o
                    .reason
                    .as_ref()
                    .map_or_else(|| "not used".to_string(), |e| e.to_string());
                let _ = writeln!(s, "{name:<40} {:>10} {:>10}  not found: {why}", "-", "-");
            }
        }
    }
    s
}

/// Runs `threadcam calibrate`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if args.telecentric {
        let mut bad = Vec::new();
        if args.distortion.is_some_and(|d| d != DistortionModel::None) {
            bad.push("--distortion");
        }
        if args.skew {
            bad.push("--skew");
        }
        if !bad.is_empty() {
            return Err(BadInput(format!(
                "--telecentric: {} do{} not apply (a telecentric lens is calibrated as an \
                 affine map: no camera matrix, no distortion)",
                bad.join(" and "),
                if bad.len() == 1 { "es" } else { "" }
            ))
            .into());
        }
    }
    if !args.images.is_empty() {
        return run_images(args);
    }
    run_points(args)
}

/// The distortion model Zhang's method estimates (`--distortion`, default full).
fn distortion(args: &Args) -> DistortionModel {
    args.distortion.unwrap_or(DistortionModel::Full)
}

/// `--out` must not be one of the files read (issue 18 item 11).
fn refuse_overwrite(out: &std::path::Path, inputs: &[PathBuf]) -> Result<(), BadInput> {
    let inputs: Vec<&std::path::Path> = inputs.iter().map(PathBuf::as_path).collect();
    threadcam_host::files::refuse_overwrite(&[out], &inputs).map_err(|e| BadInput(e.to_string()))
}

fn run_images(args: &Args) -> anyhow::Result<()> {
    let Some(spec) = args.target else {
        return Err(BadInput("--images needs --target".into()).into());
    };
    let files = expand(&args.images)?;
    refuse_overwrite(&args.out, &files)?;
    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(files.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} images  {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let dets = detect_all(&files, &spec, |f, _| {
        bar.set_message(
            f.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
        );
        bar.inc(1);
    });
    bar.finish_and_clear();
    let (imgs, views) = outcomes(&files, &dets);
    // The world frame: --main-image counts the images given; it must have been found.
    let main_view = imgs.get(args.main_image).ok_or_else(|| {
        BadInput(format!(
            "--main-image {} out of range ({} images)",
            args.main_image,
            imgs.len()
        ))
    })?;
    let Some(main_view_idx) = main_view.view else {
        let why = main_view
            .reason
            .as_ref()
            .map(|e| e.to_string())
            .unwrap_or_default();
        return Err(BadInput(format!(
            "main image {}: target not found ({why})",
            main_view.file.display()
        ))
        .into());
    };
    let sizes: std::collections::BTreeSet<(u32, u32)> =
        imgs.iter().filter_map(|o| o.image_size).collect();
    if sizes.len() > 1 {
        return Err(BadInput(format!("the images differ in size: {sizes:?}")).into());
    }
    let image_size = args.image_size.or_else(|| sizes.iter().next().copied());
    if args.telecentric {
        let extra = serde_json::json!({
            "target": serde_json::to_value(spec)?,
            "images": serde_json::to_value(&imgs)?,
        });
        let fits = affine_views(&spec.model(), &views)?;
        if !args.json {
            out!("{}", affine_images_table(&imgs, &fits).trim_end());
        }
        return write_telecentric(args, &fits, main_view_idx, image_size, Some(extra));
    }
    let need = if args.skew { 3 } else { 2 };
    if views.len() < need {
        let mut msg = format!(
            "target found in {} of {} images, {need} needed",
            views.len(),
            imgs.len()
        );
        if let Some(o) = imgs.iter().find(|o| !o.found) {
            let why = o.reason.as_ref().map(|e| e.to_string()).unwrap_or_default();
            msg.push_str(&format!("; e.g. {}: {why}", o.file.display()));
        }
        return Err(BadInput(msg).into());
    }
    let opts = ZhangOptions {
        distortion: distortion(args),
        skew: args.skew,
        main_image: main_view_idx,
        image_size,
        ..ZhangOptions::default()
    };
    let model = spec.model();
    match calibrate_views(&spec, &views, &opts) {
        Ok((rep, _)) => {
            rep.to_calibration()
                .save(&args.out)
                .map_err(|e| BadInput(e.to_string()))?;
            if args.json {
                let mut v = serde_json::to_value(&rep)?;
                if let Some(o) = v.as_object_mut() {
                    o.insert("model".into(), "pinhole".into());
                    o.insert("projection".into(), Projection::Perspective.name().into());
                    o.insert("target".into(), serde_json::to_value(spec)?);
                    o.insert("images".into(), serde_json::to_value(&imgs)?);
                    o.insert("out".into(), args.out.display().to_string().into());
                }
                print_json(&v)
            } else {
                out!("{}", images_table(&imgs, Some(&rep)).trim_end());
                out!("{}", table(&rep, &args.out));
                Ok(())
            }
        }
        Err(ZhangError::NearAffine { detail }) => {
            if !args.json {
                out!("{}", images_table(&imgs, None).trim_end());
            }
            near_affine(args, &model, &views, main_view_idx, &detail, image_size)
        }
        Err(e) => Err(BadInput(e.to_string()).into()),
    }
}

fn run_points(args: &Args) -> anyhow::Result<()> {
    let Some((model_path, image_paths)) = args.points.split_first() else {
        return Err(BadInput("--points needs MODEL.txt and at least one image file".into()).into());
    };
    refuse_overwrite(&args.out, &args.points)?;
    let (model, views) =
        read_correspondences(model_path, image_paths).map_err(|e| BadInput(e.to_string()))?;
    if args.telecentric {
        if args.main_image >= views.len() {
            return Err(BadInput(format!(
                "--main-image {} out of range ({} images)",
                args.main_image,
                views.len()
            ))
            .into());
        }
        let fits = affine_views(&model, &views)?;
        return write_telecentric(args, &fits, args.main_image, args.image_size, None);
    }
    let opts = ZhangOptions {
        distortion: distortion(args),
        skew: args.skew,
        main_image: args.main_image,
        image_size: args.image_size,
        ..ZhangOptions::default()
    };
    match calibrate(&model, &views, &opts) {
        Ok(rep) => {
            rep.to_calibration()
                .save(&args.out)
                .map_err(|e| BadInput(e.to_string()))?;
            if args.json {
                let mut v = serde_json::to_value(&rep)?;
                if let Some(o) = v.as_object_mut() {
                    o.insert("model".into(), "pinhole".into());
                    o.insert("projection".into(), Projection::Perspective.name().into());
                    o.insert("out".into(), args.out.display().to_string().into());
                }
                print_json(&v)
            } else {
                out!("{}", table(&rep, &args.out));
                Ok(())
            }
        }
        Err(ZhangError::NearAffine { detail }) => near_affine(
            args,
            &model,
            &views,
            args.main_image,
            &detail,
            args.image_size,
        ),
        Err(e) => Err(BadInput(e.to_string()).into()),
    }
}

/// Telecentric / near-affine views: the camera is not separable, the main plane's
/// homography is (zhang module doc). Writes it as a homography-only calibration.
fn near_affine(
    args: &Args,
    model: &[(f64, f64)],
    views: &[Vec<(f64, f64)>],
    main: usize,
    detail: &str,
    image_size: Option<(u32, u32)>,
) -> anyhow::Result<()> {
    let view = views
        .get(main)
        .ok_or_else(|| BadInput(format!("main image {} out of range", main)))?;
    let (h, rms) = plane_homography(model, view)
        .ok_or_else(|| BadInput("main image: no homography (points collinear)".into()))?;
    let mut cal = Calibration::from_homography(h).map_err(|e| BadInput(e.to_string()))?;
    cal.rms_px = Some(rms);
    cal.image_size = image_size;
    cal.save(&args.out).map_err(|e| BadInput(e.to_string()))?;
    let reason = format!(
        "near-affine views (telecentric lens?): focal length and distance cannot be \
                 separated ({detail}); wrote the main image's plane homography only (no camera \
                 matrix, no distortion) and no `projection` key (measured as telecentric, \
                 assumed); for a telecentric lens use --telecentric"
    );
    if args.json {
        print_json(&serde_json::json!({
            "model": "homography-only",
            "projection": null,
            "reason": reason,
            "main_image": main,
            "homography": h.transpose().as_slice(),
            "rms_px": rms,
            "out": args.out.display().to_string(),
        }))
    } else {
        out!("warning: {reason}");
        out!("main image {} plane homography RMS {rms:.4} px", main);
        out!("wrote {}", args.out.display());
        Ok(())
    }
}

/// One image's affine fit (plane to image, `--telecentric`).
#[derive(Clone, Debug, Serialize)]
struct AffineView {
    /// View index (in the order given / found).
    index: usize,
    /// RMS reprojection error of the fit, px.
    rms_px: f64,
    /// Largest reprojection error, px.
    max_px: f64,
    /// The affine map as a 3x3 (last row 0 0 1), row-major; world -> pixel.
    #[serde(skip)]
    h: Matrix3<f64>,
}

/// Relative size below which the smaller spread of a point set counts as zero
/// (collinear points).
const COLLINEAR_REL: f64 = 1e-9;

/// Least-squares affine map u = a11 x + a12 y + a13, v = a21 x + a22 y + a23 from
/// model points (x, y) to image points (u, v): 6 parameters, two independent linear
/// problems sharing the design [x y 1], solved on centred coordinates (well
/// conditioned whatever the origin). `Err` for fewer than 3 points, collinear model
/// points, or an image that collapses the plane to a line.
fn fit_affine(
    model: &[(f64, f64)],
    view: &[(f64, f64)],
    index: usize,
) -> Result<AffineView, BadInput> {
    let n = model.len().min(view.len());
    if n < 3 {
        return Err(BadInput(format!(
            "--telecentric: image {index}: {n} points, an affine map needs at least 3 \
             non-collinear points"
        )));
    }
    let mean = |p: &[(f64, f64)]| {
        let (sx, sy) = p[..n]
            .iter()
            .fold((0.0, 0.0), |a, q| (a.0 + q.0, a.1 + q.1));
        (sx / n as f64, sy / n as f64)
    };
    let (mx, my) = mean(model);
    let (mu, mv) = mean(view);
    // Normal equations of the centred problem: S a = b, S the model's scatter.
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    let (mut bux, mut buy, mut bvx, mut bvy) = (0.0, 0.0, 0.0, 0.0);
    for (m, o) in model[..n].iter().zip(&view[..n]) {
        let (x, y, u, v) = (m.0 - mx, m.1 - my, o.0 - mu, o.1 - mv);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
        bux += u * x;
        buy += u * y;
        bvx += v * x;
        bvy += v * y;
    }
    let det = sxx * syy - sxy * sxy;
    let tr = sxx + syy;
    if !(det.is_finite() && tr > 0.0 && det > COLLINEAR_REL * tr * tr) {
        return Err(BadInput(format!(
            "--telecentric: image {index}: the target points are collinear, an affine map \
             needs at least 3 non-collinear points"
        )));
    }
    let solve = |bx: f64, by: f64| ((syy * bx - sxy * by) / det, (sxx * by - sxy * bx) / det);
    let (a11, a12) = solve(bux, buy);
    let (a21, a22) = solve(bvx, bvy);
    let lin = a11 * a22 - a12 * a21;
    let scale = a11.hypot(a12).max(a21.hypot(a22));
    if !(lin.is_finite() && scale > 0.0 && lin.abs() > COLLINEAR_REL * scale * scale) {
        return Err(BadInput(format!(
            "--telecentric: image {index}: the image points are collinear (the fitted map is \
             singular)"
        )));
    }
    let h = Matrix3::new(
        a11,
        a12,
        mu - a11 * mx - a12 * my,
        a21,
        a22,
        mv - a21 * mx - a22 * my,
        0.0,
        0.0,
        1.0,
    );
    let (mut sq, mut max) = (0.0f64, 0.0f64);
    for (m, o) in model[..n].iter().zip(&view[..n]) {
        let p = h * Vector3::new(m.0, m.1, 1.0);
        let e = (p.x - o.0).hypot(p.y - o.1);
        sq += e * e;
        max = max.max(e);
    }
    Ok(AffineView {
        index,
        rms_px: (sq / n as f64).sqrt(),
        max_px: max,
        h,
    })
}

/// The affine fit of every view.
fn affine_views(
    model: &[(f64, f64)],
    views: &[Vec<(f64, f64)>],
) -> Result<Vec<AffineView>, BadInput> {
    views
        .iter()
        .enumerate()
        .map(|(i, v)| fit_affine(model, v, i))
        .collect()
}

fn affine_images_table(imgs: &[ImageOutcome], fits: &[AffineView]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<40} {:>10} {:>10}  status",
        "image", "rms px", "max px"
    );
    for o in imgs {
        let name = o.file.display().to_string();
        match o.view.and_then(|v| fits.get(v)) {
            Some(f) => {
                let _ = writeln!(
                    s,
                    "{name:<40} {:>10.4} {:>10.4}  view {}",
                    f.rms_px, f.max_px, f.index
                );
            }
            None => {
                let why = o
                    .reason
                    .as_ref()
                    .map_or_else(|| "not used".to_string(), |e| e.to_string());
                let _ = writeln!(s, "{name:<40} {:>10} {:>10}  not found: {why}", "-", "-");
            }
        }
    }
    s
}

/// Writes the telecentric calibration (the main view's affine map) and reports it.
/// `extra` holds JSON fields of the images path (target, per-image outcomes).
fn write_telecentric(
    args: &Args,
    fits: &[AffineView],
    main: usize,
    image_size: Option<(u32, u32)>,
    extra: Option<serde_json::Value>,
) -> anyhow::Result<()> {
    let fit = fits
        .get(main)
        .ok_or_else(|| BadInput(format!("main image {main} out of range")))?;
    let mut cal = Calibration::from_homography(fit.h).map_err(|e| BadInput(e.to_string()))?;
    cal.rms_px = Some(fit.rms_px);
    cal.image_size = image_size;
    cal.projection = Some(Projection::Telecentric);
    cal.save(&args.out).map_err(|e| BadInput(e.to_string()))?;
    if args.json {
        let mut v = serde_json::json!({
            "model": "affine",
            "projection": Projection::Telecentric.name(),
            "main_image": main,
            "homography": fit.h.transpose().as_slice(),
            "rms_px": fit.rms_px,
            "max_px": fit.max_px,
            "views": fits,
            "image_size": image_size,
            "out": args.out.display().to_string(),
        });
        if let (Some(o), Some(serde_json::Value::Object(e))) = (v.as_object_mut(), extra) {
            o.extend(e);
        }
        print_json(&v)
    } else {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "projection {} (affine map of the main image: no perspective, no camera matrix, \
             no distortion)",
            Projection::Telecentric.name()
        );
        let _ = writeln!(s, "{:<6} {:>10} {:>10}", "view", "rms px", "max px");
        for f in fits {
            let _ = writeln!(
                s,
                "{:<6} {:>10.4} {:>10.4}{}",
                f.index,
                f.rms_px,
                f.max_px,
                if f.index == main { "  main" } else { "" }
            );
        }
        let h = &fit.h;
        let _ = writeln!(
            s,
            "u = {:.6} x + {:.6} y + {:.4}\nv = {:.6} x + {:.6} y + {:.4}",
            h[(0, 0)],
            h[(0, 1)],
            h[(0, 2)],
            h[(1, 0)],
            h[(1, 1)],
            h[(1, 2)]
        );
        let _ = writeln!(s, "main image {main} affine RMS {:.4} px", fit.rms_px);
        let _ = write!(s, "wrote {}", args.out.display());
        out!("{s}");
        Ok(())
    }
}
