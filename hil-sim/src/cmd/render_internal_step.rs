//! `threadcam-sim render-internal-step`: the step block through the prism.
//!
//! ```text
//! threadcam-sim render-internal-step --out F.png [--truth F.json] [--json]
//!     [--step-scene STEP.json] [--face I1|I2] [--standoff-mm MM] [--along-mm MM]
//!     [--across-mm MM] [--tilt-deg D] [--roll-deg D] [--yaw-deg D]
//!     [--upper-middle-mm MM] [every render-internal rig and image flag]
//! ```

use std::path::PathBuf;

use anyhow::{Context, Result, bail};

use super::render_internal::RenderInternalArgs;
use crate::internal::InternalError;
use crate::internal::calib::MirrorName;
use crate::internal::step_block::{StepScene, Surface, render_step};

/// Arguments of `threadcam-sim render-internal-step`.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderInternalStepArgs {
    /// The rig, image model and output flags of `render-internal` (the thread
    /// flags only set the default prism radius; `--scene` is an `InternalScene`
    /// for the rig).
    #[command(flatten)]
    pub base: RenderInternalArgs,
    /// Base step scene as JSON (a `StepScene`, e.g. the `scene` of a step truth
    /// file); `--scene` and the flags override its rig.
    #[arg(long, value_name = "FILE")]
    pub step_scene: Option<PathBuf>,
    /// Prism face the block stands in front of (I1: left, I2: right). Default I1.
    #[arg(long, value_name = "I1|I2", value_parser = parse_face)]
    pub face: Option<MirrorName>,
    /// Lower step's top from the face (mm). Default 30.
    #[arg(long, value_name = "MM")]
    pub standoff_mm: Option<f64>,
    /// Lower step's near end from the prism's top edge, along the face (mm).
    /// Default 30.
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub along_mm: Option<f64>,
    /// World X of the block's mid-width (mm). Default 0.
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub across_mm: Option<f64>,
    /// Turn about the block's width axis (deg; normals stay in the laser plane).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub tilt_deg: Option<f64>,
    /// Turn about the block's length axis (deg; normals leave the laser plane).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub roll_deg: Option<f64>,
    /// Turn about the step normal (deg).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub yaw_deg: Option<f64>,
    /// The other order: the upper step nearest the edge (risers shadow the steps).
    #[arg(long)]
    pub reverse: bool,
    /// Upper step above the middle one (mm). Default 5.
    #[arg(long, value_name = "MM")]
    pub upper_middle_mm: Option<f64>,
}

fn parse_face(s: &str) -> Result<MirrorName, String> {
    match s {
        "I1" | "i1" => Ok(MirrorName::I1),
        "I2" | "i2" => Ok(MirrorName::I2),
        _ => Err(format!("{s:?}: expected I1 or I2")),
    }
}

impl RenderInternalStepArgs {
    /// The scene these flags describe (validated by rendering).
    pub fn to_scene(&self) -> Result<StepScene> {
        let mut s = match &self.step_scene {
            Some(p) => {
                let txt = std::fs::read_to_string(p)
                    .with_context(|| format!("reading step scene {}", p.display()))?;
                serde_json::from_str::<StepScene>(&txt)
                    .map_err(|e| InternalError::Rig(format!("step scene {}: {e}", p.display())))?
            }
            None => StepScene::default(),
        };
        s.rig = if self.base.scene.is_some() {
            self.base.to_scene()?
        } else {
            self.base.apply(s.rig)?
        };
        let p = &mut s.placement;
        if let Some(f) = self.face {
            p.face = f;
        }
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = self.$f { p.$f = v; } )* };
        }
        set!(
            standoff_mm,
            along_mm,
            across_mm,
            tilt_deg,
            roll_deg,
            yaw_deg
        );
        p.reverse |= self.reverse;
        if let Some(v) = self.upper_middle_mm {
            s.block.upper_middle_mm = v;
        }
        Ok(s)
    }
}

/// Runs `threadcam-sim render-internal-step`.
pub fn run_render_internal_step(args: &RenderInternalStepArgs) -> Result<()> {
    let scene = args.to_scene()?;
    let out = &args.base.out;
    let truth_path = args
        .base
        .truth
        .clone()
        .unwrap_or_else(|| out.with_extension("json"));
    if &truth_path == out {
        bail!(InternalError::Image(
            "--truth must differ from --out".into()
        ));
    }
    let (img, t) = render_step(&scene)?;
    img.save(out)
        .with_context(|| format!("writing image {}", out.display()))?;
    std::fs::write(&truth_path, t.to_json().context("serialising truth")?)
        .with_context(|| format!("writing truth {}", truth_path.display()))?;
    let count = |sf: Surface| {
        t.points
            .iter()
            .filter(|p| p.visible && p.surface == sf)
            .count()
    };
    let risers = t
        .points
        .iter()
        .filter(|p| p.visible && matches!(p.surface, Surface::Riser(_)))
        .count();
    let (lo, mi, up) = (
        count(Surface::Lower),
        count(Surface::Middle),
        count(Surface::Upper),
    );
    if args.base.json {
        let doc = serde_json::json!({
            "image": out.display().to_string(),
            "truth": truth_path.display().to_string(),
            "width": t.image_width,
            "height": t.image_height,
            "seed": scene.rig.seed,
            "face": t.face,
            "step_height_mm": t.step_height_mm,
            "upper_middle_mm": t.upper_middle_mm,
            "line_distance_mm": t.line_distance_mm,
            "visible_points": {
                "lower": lo, "middle": mi, "upper": up, "risers": risers,
                "all": t.visible_points,
            },
        });
        println!("{doc}");
    } else {
        println!(
            "{} ({}x{}): step block in front of {}, middle-lower {} mm; visible truth points lower/middle/upper/risers {lo}/{mi}/{up}/{risers}; truth {}",
            out.display(),
            t.image_width,
            t.image_height,
            t.face,
            t.step_height_mm,
            truth_path.display()
        );
    }
    Ok(())
}
