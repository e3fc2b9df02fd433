//! `threadcam-sim render-target` (issue 5 item 5): calibration-target views with
//! their exact truth.
//!
//! ```text
//! threadcam-sim render-target --out-dir DIR [--target chessboard:9x6:20] [--size 1280x960]
//!     [--fx F --fy F --cx U --cy V] [--distortion k1,k2,p1,p2,k3] [--telecentric PX_PER_MM]
//!     [--views 20 | --poses POSES.json] [--blur-px 1 --noise 1 --light-gradient 0.2] [--seed S]
//!   -> DIR/view_00.png .. and DIR/truth.json (camera, target, poses, exact image points)
//! ```

use std::path::PathBuf;

use anyhow::{Context, Result};

use crate::render::SceneError;
use crate::render::target::{
    Imaging, TargetCamera, TargetPattern, TargetPose, TargetTruth, ViewTruth, random_poses,
    render_target,
};

pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{s}`: expected WxH"))?;
    let w = w.parse().map_err(|_| format!("`{w}`: bad width"))?;
    let h = h.parse().map_err(|_| format!("`{h}`: bad height"))?;
    Ok((w, h))
}

pub(crate) fn parse_five(s: &str) -> Result<[f64; 5], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{x}`: not a number"))
        })
        .collect::<Result<_, _>>()?;
    <[f64; 5]>::try_from(v).map_err(|_| "expected five numbers k1,k2,p1,p2,k3".to_string())
}

/// Lighting and sensor flags shared by both commands.
#[derive(Debug, Clone, clap::Args)]
pub struct ImagingArgs {
    /// Gaussian blur sigma, px.
    #[arg(long, default_value_t = 1.0, value_name = "PX")]
    pub blur_px: f64,
    /// Additive Gaussian noise sigma, grey levels.
    #[arg(long, default_value_t = 1.0, value_name = "LEVELS")]
    pub noise: f64,
    /// Uneven light: the white level falls by this fraction across the image width.
    #[arg(long, default_value_t = 0.2, value_name = "FRACTION")]
    pub light_gradient: f64,
    /// Vignetting: relative drop of the white level at the corners.
    #[arg(long, default_value_t = 0.1, value_name = "FRACTION")]
    pub vignetting: f64,
    /// Grey level of white (backlight) at the image centre.
    #[arg(long, default_value_t = 220.0, value_name = "LEVEL")]
    pub white: f64,
    /// Grey level of black (print, or the block's shadow).
    #[arg(long, default_value_t = 30.0, value_name = "LEVEL")]
    pub black: f64,
    /// Seed of noise and poses.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

impl ImagingArgs {
    pub(crate) fn imaging(&self) -> Imaging {
        Imaging {
            blur_px: self.blur_px,
            noise: self.noise,
            white: self.white,
            black: self.black,
            light_gradient: self.light_gradient,
            vignetting: self.vignetting,
        }
    }
}

/// `threadcam-sim render-target`.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderTargetArgs {
    /// Output folder (created): view_NN.png and truth.json.
    #[arg(long, value_name = "DIR")]
    pub out_dir: PathBuf,
    /// chessboard:COLSxROWS:SQUARE_MM (inner corners) or
    /// dots:COLSxROWS:PITCH_MM[:DIAMETER_MM].
    // The help text's brackets are the syntax, not links.
    #[allow(rustdoc::broken_intra_doc_links)]
    #[arg(long, default_value = "chessboard:9x6:20", value_parser = TargetPattern::parse)]
    pub target: TargetPattern,
    /// Image size WxH, px.
    #[arg(long, default_value = "1280x960", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Focal length along u, px.
    #[arg(long, default_value_t = 1400.0)]
    pub fx: f64,
    /// Focal length along v, px.
    #[arg(long, default_value_t = 1396.0)]
    pub fy: f64,
    /// Principal point u, px. Default: 12 px right of the image centre.
    #[arg(long)]
    pub cx: Option<f64>,
    /// Principal point v, px. Default: 8.5 px above the image centre.
    #[arg(long)]
    pub cy: Option<f64>,
    /// Distortion k1,k2,p1,p2,k3.
    #[arg(long, default_value = "-0.21,0.12,0.0008,-0.0005,-0.03", value_parser = parse_five, allow_hyphen_values = true)]
    pub distortion: [f64; 5],
    /// A telecentric (affine) camera of this magnification, px per mm, instead of the
    /// pinhole (no distortion; tilts of 0-8 degrees).
    #[arg(long, value_name = "PX_PER_MM")]
    pub telecentric: Option<f64>,
    /// Number of random views (ignored with --poses).
    #[arg(long, default_value_t = 20)]
    pub views: usize,
    /// Poses as JSON: [{"rvec": [..3], "t": [..3]}, ..] (rad, mm).
    #[arg(long, value_name = "FILE")]
    pub poses: Option<PathBuf>,
    /// Lighting and sensor.
    #[command(flatten)]
    pub imaging: ImagingArgs,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

impl RenderTargetArgs {
    fn camera(&self) -> TargetCamera {
        let (w, h) = self.size;
        TargetCamera {
            width: w,
            height: h,
            fx: self.fx,
            fy: self.fy,
            skew: 0.0,
            cx: self.cx.unwrap_or(0.5 * (w as f64 - 1.0) + 12.0),
            cy: self.cy.unwrap_or(0.5 * (h as f64 - 1.0) - 8.5),
            distortion: if self.telecentric.is_some() {
                [0.0; 5]
            } else {
                self.distortion
            },
            telecentric_px_per_mm: self.telecentric,
        }
    }
}

/// Renders a target set into `dir` and returns its truth (also written as truth.json).
pub fn render_target_set(
    dir: &std::path::Path,
    cam: &TargetCamera,
    target: &TargetPattern,
    imaging: &Imaging,
    poses: &[TargetPose],
    seed: u64,
) -> Result<TargetTruth> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut views = Vec::with_capacity(poses.len());
    for (k, pose) in poses.iter().enumerate() {
        let (img, pts) = render_target(cam, target, imaging, pose, seed.wrapping_add(k as u64))?;
        let name = format!("view_{k:02}.png");
        let path = dir.join(&name);
        img.save(&path)
            .with_context(|| format!("writing {}", path.display()))?;
        views.push(ViewTruth {
            image: name,
            pose: *pose,
            image_points: pts,
        });
    }
    let truth = TargetTruth {
        camera: cam.clone(),
        target: *target,
        imaging: imaging.clone(),
        seed,
        object_points: target.points(),
        views,
    };
    let path = dir.join("truth.json");
    std::fs::write(&path, serde_json::to_string_pretty(&truth)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(truth)
}

/// Runs `threadcam-sim render-target`.
pub fn run_render_target(a: &RenderTargetArgs) -> Result<()> {
    let cam = a.camera();
    cam.validate()?;
    let poses = match &a.poses {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            serde_json::from_str::<Vec<TargetPose>>(&text)
                .map_err(|e| SceneError::Camera(format!("{}: {e}", p.display())))?
        }
        None => {
            if a.views == 0 || a.views > 500 {
                return Err(SceneError::Camera("--views must be within 1..=500".into()).into());
            }
            random_poses(&cam, &a.target, a.views, a.imaging.seed, 2.0)?
        }
    };
    let truth = render_target_set(
        &a.out_dir,
        &cam,
        &a.target,
        &a.imaging.imaging(),
        &poses,
        a.imaging.seed,
    )?;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "out_dir": a.out_dir.display().to_string(),
                "views": truth.views.len(),
                "points_per_view": truth.object_points.len(),
                "truth": a.out_dir.join("truth.json").display().to_string(),
            })
        );
    } else {
        println!(
            "{} views of {} points in {}; truth {}",
            truth.views.len(),
            truth.object_points.len(),
            a.out_dir.display(),
            a.out_dir.join("truth.json").display()
        );
    }
    Ok(())
}
