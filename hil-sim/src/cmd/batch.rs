//! `threadcam-sim batch` (issue 3, item 4): a seeded batch of varied thread images with
//! their truth files.
//!
//! ```text
//! threadcam-sim batch --count N --out-dir DIR [--seed S] [scene flags] [--vary-* ...]
//! ```

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::args::SceneArgs;
use super::render::{summary, write_frame};
use crate::render::Scene;

/// `threadcam-sim batch`: N frames with parameters varied around the base scene,
/// reproducibly from `--seed`.
#[derive(Debug, Clone, clap::Args)]
pub struct BatchArgs {
    /// Number of frames.
    #[arg(long, value_name = "N")]
    pub count: u32,
    /// Output directory (created if missing): PREFIX_NNNN.png + PREFIX_NNNN.json and
    /// an index batch.json.
    #[arg(long, value_name = "DIR")]
    pub out_dir: PathBuf,
    /// File name prefix.
    #[arg(long, default_value = "frame")]
    pub prefix: String,
    /// Axis angle varies uniformly within +-DEG around the base.
    #[arg(long, value_name = "DEG", default_value_t = 3.0)]
    pub vary_axis_deg: f64,
    /// Pixel size varies by a relative +-FRACTION.
    #[arg(long, value_name = "FRACTION", default_value_t = 0.02)]
    pub vary_scale: f64,
    /// The world origin's pixel moves within +-PX in x and y.
    #[arg(long, value_name = "PX", default_value_t = 100.0)]
    pub vary_shift_px: f64,
    /// Major and minor diameters vary (independently) within +-MM.
    #[arg(long, value_name = "MM", default_value_t = 0.1)]
    pub vary_diameter_mm: f64,
    /// Each half angle varies within +-DEG.
    #[arg(long, value_name = "DEG", default_value_t = 0.5)]
    pub vary_half_angle_deg: f64,
    /// Blur sigma is drawn within base * (1 +- FRACTION).
    #[arg(long, value_name = "FRACTION", default_value_t = 0.5)]
    pub vary_blur: f64,
    /// Contamination counts are drawn within 0..=base count (else exactly the base).
    #[arg(long)]
    pub vary_contamination: bool,
    /// Print a machine-readable summary (JSON) on stdout.
    #[arg(long)]
    pub json: bool,
    /// Base scene parameters (the phase is always drawn uniformly over a pitch).
    #[command(flatten)]
    pub scene: SceneArgs,
}

/// The scene of frame `i` of a batch (pure function of the base scene, the batch seed
/// and the variation flags).
pub fn batch_scene(base: &Scene, args: &BatchArgs, i: u32) -> Scene {
    let mut rng = ChaCha8Rng::seed_from_u64(base.seed ^ 0x6261_7463_6800_0000 ^ ((i as u64) << 1));
    let mut sym = |a: f64| {
        if a > 0.0 {
            rng.random_range(-a..=a)
        } else {
            0.0
        }
    };
    let mut s = base.clone();
    s.thread.phase_mm = base.thread.phase_mm + base.thread.pitch_mm * sym(0.5);
    s.thread.major_mm += sym(args.vary_diameter_mm);
    s.thread.minor_mm += sym(args.vary_diameter_mm);
    s.thread.half_angle_left_deg += sym(args.vary_half_angle_deg);
    s.thread.half_angle_right_deg += sym(args.vary_half_angle_deg);
    s.camera.axis_angle_deg += sym(args.vary_axis_deg);
    s.camera.mm_per_px *= 1.0 + sym(args.vary_scale);
    s.camera.blur_px *= 1.0 + sym(args.vary_blur.min(1.0));
    let c = base.camera.centre();
    s.camera.centre_px = Some([c.x + sym(args.vary_shift_px), c.y + sym(args.vary_shift_px)]);
    s.seed = rng.random();
    if args.vary_contamination {
        let k = &mut s.contamination;
        k.dust = rng.random_range(0..=k.dust);
        k.oil = rng.random_range(0..=k.oil);
        k.particles = rng.random_range(0..=k.particles);
    }
    // The root radius must still fit the varied profile.
    let max_r = s.thread.max_root_radius_mm();
    if s.thread.root_radius_mm > max_r {
        s.thread.root_radius_mm = max_r;
    }
    s
}

/// Run `threadcam-sim batch`.
pub fn run_batch(args: &BatchArgs) -> Result<()> {
    let base = args.scene.to_scene()?;
    // Fail early on a bad base scene, with its own error message.
    crate::render::RowRenderer::new(&base).context("base scene")?;
    if args.prefix.is_empty() || args.prefix.contains(['/', '\\']) {
        bail!("--prefix must be a plain, non-empty file name prefix");
    }
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("creating {}", args.out_dir.display()))?;
    let mut index = Vec::new();
    for i in 0..args.count {
        let scene = batch_scene(&base, args, i);
        let img = args.out_dir.join(format!("{}_{i:04}.png", args.prefix));
        let tp = args.out_dir.join(format!("{}_{i:04}.json", args.prefix));
        let t = write_frame(&scene, &img, &tp).with_context(|| format!("frame {i}"))?;
        eprintln!("[{}/{}] {}", i + 1, args.count, img.display());
        index.push(summary(&img, &tp, &t));
    }
    let idx = args.out_dir.join("batch.json");
    let doc = serde_json::json!({ "base_scene": base, "frames": index });
    std::fs::write(&idx, serde_json::to_string_pretty(&doc)?)
        .with_context(|| format!("writing {}", idx.display()))?;
    if args.json {
        println!("{doc}");
    } else {
        println!(
            "{} frames in {} (index {})",
            args.count,
            args.out_dir.display(),
            idx.display()
        );
    }
    Ok(())
}
