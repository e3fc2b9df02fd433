//! `threadcam calibrate`: Zhang's calibration from point correspondences (issue 5
//! item 3), written as the calibration JSON.

use super::print_json;
use crate::BadInput;
use std::path::PathBuf;
use threadcam_host::calib::points::read_correspondences;
use threadcam_host::calib::zhang::plane_homography;
use threadcam_host::calib::{
    Calibration, CalibrationReport, DistortionModel, ZhangError, ZhangOptions, calibrate,
};

/// Arguments of `threadcam calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// Target model file: "X Y" pairs (Z = 0), whitespace-separated, any number per
    /// line, in the target's unit (mm for a mm target), followed by one points file
    /// per image with the pixel coordinates of the same points in the same order
    /// (the format of Zhang's published data).
    #[arg(long, required = true, num_args = 2.., value_names = ["MODEL", "IMAGE"])]
    points: Vec<PathBuf>,
    /// Distortion coefficients to estimate: none|k1|k1k2|k1k2k3|full (full = k1, k2,
    /// p1, p2, k3).
    #[arg(long, default_value = "full", value_name = "MODEL")]
    distortion: DistortionModel,
    /// Estimate the skew (gamma); otherwise gamma = 0.
    #[arg(long)]
    skew: bool,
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

/// Runs `threadcam calibrate`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let Some((model_path, image_paths)) = args.points.split_first() else {
        return Err(BadInput("--points needs MODEL.txt and at least one image file".into()).into());
    };
    let (model, views) =
        read_correspondences(model_path, image_paths).map_err(|e| BadInput(e.to_string()))?;
    let opts = ZhangOptions {
        distortion: args.distortion,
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
                    o.insert("out".into(), args.out.display().to_string().into());
                }
                print_json(&v)
            } else {
                out!("{}", table(&rep, &args.out));
                Ok(())
            }
        }
        Err(ZhangError::NearAffine { detail }) => {
            // Telecentric / near-affine views: the camera is not separable, the main
            // plane's homography is (zhang module doc).
            let view = views
                .get(args.main_image)
                .ok_or_else(|| BadInput(format!("main image {} out of range", args.main_image)))?;
            let (h, rms) = plane_homography(&model, view)
                .ok_or_else(|| BadInput("main image: no homography (points collinear)".into()))?;
            let mut cal = Calibration::from_homography(h).map_err(|e| BadInput(e.to_string()))?;
            cal.rms_px = Some(rms);
            cal.image_size = args.image_size;
            cal.save(&args.out).map_err(|e| BadInput(e.to_string()))?;
            let reason = format!(
                "near-affine views (telecentric lens?): focal length and distance cannot be \
                 separated ({detail}); wrote the main image's plane homography only (no camera \
                 matrix, no distortion)"
            );
            if args.json {
                print_json(&serde_json::json!({
                    "model": "homography-only",
                    "reason": reason,
                    "main_image": args.main_image,
                    "homography": h.transpose().as_slice(),
                    "rms_px": rms,
                    "out": args.out.display().to_string(),
                }))
            } else {
                out!("warning: {reason}");
                out!(
                    "main image {} plane homography RMS {rms:.4} px",
                    args.main_image
                );
                out!("wrote {}", args.out.display());
                Ok(())
            }
        }
        Err(e) => Err(BadInput(e.to_string()).into()),
    }
}
