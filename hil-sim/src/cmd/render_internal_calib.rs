//! The `threadcam-sim render-internal-calib` subcommand (issue 7 item 3).
//!
//! ```text
//! threadcam-sim render-internal-calib --out-dir DIR [--scene CALIB.json] [--rig-scene SCENE.json]
//!     [--steps camera,laser,mirror] [--distortion k1,k2,p1,p2,k3] [--noise L] [--blur-px PX]
//!     [--stripe-model psf|distance] [--sheet-mm MM] [--camera-views N] [--seed S] [--json]
//!   -> DIR/camera_NN.png (a), DIR/laser_NN_board.png + laser_NN_stripe.png (b),
//!      DIR/mirror_I1_NN.png, mirror_I2_NN.png (c), DIR/truth.json, DIR/camera_true.json
//! ```
//!
//! `camera_true.json` is the exact camera as a `threadcam calibrate` output file (its
//! `homography` maps the world plane `Z = 0` of the seed's frame), for running
//! `threadcam calibrate-internal` without the camera step.

use std::path::PathBuf;

use anyhow::{Context, Result};

use crate::internal::InternalError;
use crate::internal::calib::{CalibScene, Steps, render_calib};

/// `threadcam-sim render-internal-calib`: the three-step calibration images.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderInternalCalibArgs {
    /// Output folder (created).
    #[arg(long, value_name = "DIR")]
    pub out_dir: PathBuf,
    /// Base scene as JSON (a `CalibScene`, e.g. the `scene` of a truth.json).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// The rig as JSON (an `InternalScene`, e.g. the `scene` of a `render-internal`
    /// truth file): replaces the scene's `rig`.
    #[arg(long, value_name = "FILE")]
    pub rig_scene: Option<PathBuf>,
    /// Steps to render, comma-separated: camera, laser, mirror.
    #[arg(long, value_name = "LIST", default_value = "camera,laser,mirror", value_parser = parse_steps)]
    pub steps: Steps,
    /// Lens distortion k1,k2,p1,p2,k3 of the rig's camera (sets `rig.distortion`;
    /// default none, as render-internal).
    #[arg(long, value_name = "K1,K2,P1,P2,K3", value_parser = parse_five, allow_hyphen_values = true)]
    pub distortion: Option<[f64; 5]>,
    /// Additive noise sigma (grey levels). Default 1.
    #[arg(long, value_name = "LEVELS")]
    pub noise: Option<f64>,
    /// Optical blur sigma (px): the PSF of the print and of the laser stripe. Default 1.
    #[arg(long, value_name = "PX")]
    pub blur_px: Option<f64>,
    /// How the laser step's stripe is formed, as for render-internal: `psf` (the lit
    /// band of the sheet `--sheet-mm` on the board imaged through the Gaussian PSF
    /// `--blur-px`) or `distance` (a Gaussian of the distance to the line, sigma
    /// hypot(the rig's stripe_width_px, --blur-px): the same width at every pose).
    /// Default psf; a `--scene` or `--rig-scene` file without the key: distance.
    #[arg(long, value_enum)]
    pub stripe_model: Option<crate::internal::StripeModel>,
    /// Laser sheet thickness, Gaussian sigma (mm; the psf model). Default 0.075.
    #[arg(long, value_name = "MM")]
    pub sheet_mm: Option<f64>,
    /// Number of camera-step views. Default 15 (the seed's).
    #[arg(long, value_name = "N")]
    pub camera_views: Option<usize>,
    /// Noise and pose seed. Default 0.
    #[arg(long, value_name = "SEED")]
    pub seed: Option<u64>,
    /// Print a machine-readable summary (JSON) on stdout.
    #[arg(long)]
    pub json: bool,
}

fn parse_steps(s: &str) -> Result<Steps, String> {
    let mut st = Steps {
        camera: false,
        laser: false,
        mirror: false,
    };
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        match part {
            "camera" => st.camera = true,
            "laser" => st.laser = true,
            "mirror" => st.mirror = true,
            other => return Err(format!("`{other}`: expected camera, laser or mirror")),
        }
    }
    if st
        == (Steps {
            camera: false,
            laser: false,
            mirror: false,
        })
    {
        return Err("name at least one step".into());
    }
    Ok(st)
}

fn parse_five(s: &str) -> Result<[f64; 5], String> {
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

fn read_json<T: serde::de::DeserializeOwned>(p: &PathBuf, what: &str) -> Result<T> {
    let txt =
        std::fs::read_to_string(p).with_context(|| format!("reading {what} {}", p.display()))?;
    Ok(serde_json::from_str::<T>(&txt)
        .map_err(|e| InternalError::Rig(format!("{what} {}: {e}", p.display())))?)
}

impl RenderInternalCalibArgs {
    /// The scene these flags describe (validated by rendering).
    pub fn to_scene(&self) -> Result<CalibScene> {
        let mut s: CalibScene = match &self.scene {
            Some(p) => read_json(p, "scene")?,
            // The command line renders with the optics unless told otherwise, as
            // render-internal does.
            None => {
                let mut s = CalibScene::default();
                s.rig.stripe_model = crate::internal::StripeModel::Psf;
                s
            }
        };
        if let Some(p) = &self.rig_scene {
            s.rig = read_json(p, "rig scene")?;
        }
        if let Some(m) = self.stripe_model {
            s.rig.stripe_model = m;
        }
        if let Some(v) = self.sheet_mm {
            s.rig.sheet_mm = v;
        }
        if let Some(d) = self.distortion {
            s.rig.distortion = d;
        }
        if let Some(v) = self.noise {
            s.imaging.noise = v;
        }
        if let Some(v) = self.blur_px {
            s.imaging.blur_px = v;
        }
        if let Some(v) = self.camera_views {
            s.camera_views = v;
        }
        if let Some(v) = self.seed {
            s.seed = v;
        }
        Ok(s)
    }
}

/// Run `threadcam-sim render-internal-calib`.
pub fn run_render_internal_calib(args: &RenderInternalCalibArgs) -> Result<()> {
    let scene = args.to_scene()?;
    let set = render_calib(&scene, args.steps)?;
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("creating {}", args.out_dir.display()))?;
    for (name, img) in &set.images {
        let p = args.out_dir.join(name);
        img.save(&p)
            .with_context(|| format!("writing image {}", p.display()))?;
    }
    let t = &set.truth;
    let truth_path = args.out_dir.join("truth.json");
    std::fs::write(
        &truth_path,
        serde_json::to_string_pretty(t).context("serialising truth")?,
    )
    .with_context(|| format!("writing {}", truth_path.display()))?;
    // The exact camera as a calibration file.
    let k = t.camera_k;
    let (r, tt) = (t.camera_r, t.camera_t);
    let mut h = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            h[3 * i + j] = (0..3)
                .map(|m| k[i][m] * if j == 2 { tt[m] } else { r[m][j] })
                .sum();
        }
    }
    let cam = serde_json::json!({
        "homography": h,
        "camera_matrix": [k[0][0], k[0][1], k[0][2], k[1][0], k[1][1], k[1][2], k[2][0], k[2][1], k[2][2]],
        "distortion": t.distortion,
        "image_size": [t.image_width, t.image_height],
    });
    let cam_path = args.out_dir.join("camera_true.json");
    std::fs::write(
        &cam_path,
        serde_json::to_string_pretty(&cam).context("serialising camera")? + "\n",
    )
    .with_context(|| format!("writing {}", cam_path.display()))?;
    let names = |p: &str| -> Vec<&str> {
        set.images
            .iter()
            .map(|(n, _)| n.as_str())
            .filter(|n| n.starts_with(p))
            .collect()
    };
    if args.json {
        let doc = serde_json::json!({
            "out_dir": args.out_dir.display().to_string(),
            "truth": truth_path.display().to_string(),
            "camera_true": cam_path.display().to_string(),
            "width": t.image_width,
            "height": t.image_height,
            "camera_images": names("camera_"),
            "laser_board_images": t.laser_views.iter().map(|v| v.board_image.clone()).collect::<Vec<_>>(),
            "laser_stripe_images": t.laser_views.iter().map(|v| v.stripe_image.clone()).collect::<Vec<_>>(),
            "mirror_images": names("mirror_"),
            "camera_target": scene.camera_target,
            "laser_target": scene.laser_target,
            "mirror_target": scene.mirror_target,
            "stripe_model": scene.rig.stripe_model.name(),
            "sheet_mm": scene.rig.sheet_mm,
            "blur_px": scene.imaging.blur_px,
            "laser_plane_camera": {"n": t.laser_plane.n_camera, "d": t.laser_plane.d_camera},
            "mirrors_camera": t.mirrors.iter().map(|m| serde_json::json!({"name": m.name, "n": m.plane.n_camera, "d": m.plane.d_camera})).collect::<Vec<_>>(),
        });
        println!("{doc}");
    } else {
        println!(
            "{}: {} camera, {} laser (board + stripe), {} mirror images ({}x{}); truth {}, exact camera {}",
            args.out_dir.display(),
            names("camera_").len(),
            t.laser_views.len(),
            names("mirror_").len(),
            t.image_width,
            t.image_height,
            truth_path.display(),
            cam_path.display()
        );
    }
    Ok(())
}
