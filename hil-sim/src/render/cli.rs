//! The `threadcam-sim render` and `threadcam-sim batch` subcommands (issue 3, item 4).
//!
//! ```text
//! threadcam-sim render --out F.png [--truth F.json] [scene flags]
//! threadcam-sim batch --count N --out-dir DIR [--seed S] [scene flags] [--vary-* ...]
//! ```
//!
//! Scene flags start from the defaults (the seed's sucker rod on the seed's camera) or
//! from a `--scene FILE.json` (a serialized [`Scene`]; missing fields take their
//! defaults), then override single parameters. Lengths in mm, angles in degrees, blur in
//! px, noise in grey levels. Pairs are written `A,B` (e.g. `--half-angles 29.5,30.5`).
//! Truth coordinates use the pixel convention of [`super`] (pixel centre = integer).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::profile::MM_PER_INCH;
use super::{Scene, render};

fn parse_distortion(s: &str) -> Result<[f64; 5], String> {
    let v: Vec<_> = s.split(',').map(|v| v.trim().parse::<f64>()).collect();
    match v.as_slice() {
        [Ok(a), Ok(b), Ok(c), Ok(d), Ok(e)] if [a, b, c, d, e].iter().all(|x| x.is_finite()) => {
            Ok([*a, *b, *c, *d, *e])
        }
        _ => Err(format!("expected five numbers K1,K2,P1,P2,K3, got {s:?}")),
    }
}

fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    let mut it = s.split(',').map(|v| v.trim().parse::<f64>());
    match (it.next(), it.next(), it.next()) {
        (Some(Ok(a)), Some(Ok(b)), None) if a.is_finite() && b.is_finite() => Ok([a, b]),
        _ => Err(format!("expected two numbers A,B, got {s:?}")),
    }
}

/// How the camera sees the thread, the helix and the blur model: shared by `render`, `batch`,
/// `bench`, `serve` and `render-gauge` (see [`super::view`]). Every flag is optional
/// and overrides the base scene.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ViewArgs {
    /// Projection: `flat` (the axial section as a plane object, the old model),
    /// `telecentric` (the 3-D helix, rays along the view direction) or `pinhole`
    /// (the 3-D helix through a pinhole camera at --camera-distance). Default
    /// telecentric.
    #[arg(long, value_enum, value_name = "VIEW")]
    pub view: Option<super::View>,
    /// Pinhole: distance of the camera centre from the axis point at the world
    /// origin (mm). Default 300.
    #[arg(long, value_name = "MM")]
    pub camera_distance: Option<f64>,
    /// Pinhole: camera tilt AX,AY (deg): centre = Ry(AY) Rx(AX) (0, 0, D). Default 0,0.
    #[arg(long, value_name = "AX,AY", value_parser = parse_pair, allow_hyphen_values = true)]
    pub camera_tilt: Option<[f64; 2]>,
    /// Hand of the helix. Default right.
    #[arg(long, value_enum, value_name = "HAND")]
    pub hand: Option<super::Hand>,
    /// Number of starts (>= 1; the lead is N x pitch). Default 1.
    #[arg(long, value_name = "N")]
    pub starts: Option<u32>,
    /// Blur model of the rod's outline: `distance` (Phi of the signed distance, exact
    /// for straight edges; the default) or `psf` (the exact 2-D convolution with the
    /// Gaussian PSF of sigma --blur-px; slower, differs near corners and narrow gaps).
    #[arg(long, value_enum, value_name = "MODEL")]
    pub blur_model: Option<super::BlurModel>,
}

impl ViewArgs {
    /// Apply the given flags to `s`.
    pub fn apply(&self, s: &mut Scene) {
        if let Some(v) = self.view {
            s.camera.view = v;
        }
        if let Some(v) = self.camera_distance {
            s.camera.camera_distance_mm = v;
        }
        if let Some(v) = self.camera_tilt {
            s.camera.camera_tilt_deg = v;
        }
        if let Some(v) = self.hand {
            s.thread.hand = v;
        }
        if let Some(v) = self.starts {
            s.thread.starts = v;
        }
        if let Some(v) = self.blur_model {
            s.camera.blur_model = v;
        }
    }
}

/// Scene parameters shared by `render` and `batch`. Every flag is optional and
/// overrides the base scene (defaults, or `--scene`).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct SceneArgs {
    /// Base scene as JSON (a `Scene`, e.g. the `scene` object of a truth file).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Pitch (mm). Default 2.54.
    #[arg(long, value_name = "MM")]
    pub pitch_mm: Option<f64>,
    /// Threads per inch (sets the pitch to 25.4/TPI mm; conflicts with --pitch-mm).
    #[arg(long, value_name = "TPI", conflicts_with = "pitch_mm")]
    pub tpi: Option<f64>,
    /// Major diameter (mm). Default 26.90.
    #[arg(long, value_name = "MM")]
    pub major_mm: Option<f64>,
    /// Minor diameter (mm). Default 23.784 (UNR truncation 17H/24).
    #[arg(long, value_name = "MM")]
    pub minor_mm: Option<f64>,
    /// Thread height (mm): sets minor = major - 2 * height (conflicts with --minor-mm).
    #[arg(long, value_name = "MM", conflicts_with = "minor_mm")]
    pub thread_height_mm: Option<f64>,
    /// Included angle (deg), split equally between the flanks. Default 60.
    #[arg(long, value_name = "DEG")]
    pub angle_deg: Option<f64>,
    /// Half angles LEFT,RIGHT (deg from the radial direction; asymmetric flanks).
    #[arg(long, value_name = "L,R", value_parser = parse_pair, allow_hyphen_values = true, conflicts_with = "angle_deg")]
    pub half_angles: Option<[f64; 2]>,
    /// Crest flat width (mm). Default P/8.
    #[arg(long, value_name = "MM")]
    pub crest_flat_mm: Option<f64>,
    /// Root fillet radius (mm), 0 for a sharp flat root. Default 0.125 P.
    #[arg(long, value_name = "MM")]
    pub root_radius_mm: Option<f64>,
    /// Axial phase: world x of the crest centre of upper tooth 0 (mm). Default 0.
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub phase_mm: Option<f64>,
    /// World x of the thread's start face (mm). Default: runs off the image.
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub start_mm: Option<f64>,
    /// World x of the thread's end face (mm). Default: runs off the image.
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub end_mm: Option<f64>,
    /// Thread of N pitches centred on the world origin (sets --start-mm/--end-mm).
    #[arg(long, value_name = "N", conflicts_with_all = ["start_mm", "end_mm"])]
    pub teeth: Option<u32>,
    /// Image width (px). Default 5480.
    #[arg(long, value_name = "PX")]
    pub width: Option<u32>,
    /// Image height (px). Default 3648.
    #[arg(long, value_name = "PX")]
    pub height: Option<u32>,
    /// Object-side pixel size (mm/px). Default 0.0119.
    #[arg(long, value_name = "MM")]
    pub mm_per_px: Option<f64>,
    /// Thread axis angle in the image (deg, counter-clockwise on screen). Default 0.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub axis_angle_deg: Option<f64>,
    /// Pixel position X,Y of the world origin (a point on the axis). Default: image centre.
    #[arg(long, value_name = "X,Y", value_parser = parse_pair, allow_hyphen_values = true)]
    pub centre_px: Option<[f64; 2]>,
    /// Object-plane tilt ABOUT_X,ABOUT_Y (deg), telecentric foreshortening. Default 0,0.
    #[arg(long, value_name = "AX,AY", value_parser = parse_pair, allow_hyphen_values = true)]
    pub tilt_deg: Option<[f64; 2]>,
    /// Perspective coefficients GX,GY (1/px) about the origin's pixel. Default 0,0.
    #[arg(long, value_name = "GX,GY", value_parser = parse_pair, allow_hyphen_values = true)]
    pub perspective: Option<[f64; 2]>,
    /// Lens distortion K1,K2,P1,P2,K3 (OpenCV's model on normalised coordinates), with
    /// the principal point at the image centre and the focal length `--focal-px`; the
    /// truth then holds `camera_matrix` and `distortion`, and its homography maps world
    /// mm to undistorted pixels. Default: none (or the `--scene` file's lens).
    #[arg(long, value_name = "K1,K2,P1,P2,K3", value_parser = parse_distortion, allow_hyphen_values = true)]
    pub distortion: Option<[f64; 5]>,
    /// Focal length (px) of the `--distortion` lens. Default 6667: a 16 mm lens on the
    /// seed camera's 2.4 um pixels ([`super::lens::DEFAULT_FOCAL_PX`]).
    #[arg(long, value_name = "PX", requires = "distortion")]
    pub focal_px: Option<f64>,
    /// Gaussian blur sigma (px); 0 = hard point-sampled edges. Default 1.0.
    #[arg(long, value_name = "PX")]
    pub blur_px: Option<f64>,
    /// Additive Gaussian noise sigma (grey levels). Default 1.0.
    #[arg(long, value_name = "LEVELS")]
    pub noise: Option<f64>,
    /// Vignetting: relative drop of the backlight at the corners (0..1). Default 0.08.
    #[arg(long, value_name = "FRACTION")]
    pub vignetting: Option<f64>,
    /// Backlight grey level at the image centre. Default 230.
    #[arg(long, value_name = "LEVEL")]
    pub background: Option<f64>,
    /// Grey level of the rod's shadow. Default 20.
    #[arg(long, value_name = "LEVEL")]
    pub object: Option<f64>,
    /// Number of dust grains / iron filings on crests and flanks. Default 0.
    #[arg(long, value_name = "N")]
    pub dust: Option<u32>,
    /// Number of oil films straddling flanks. Default 0.
    #[arg(long, value_name = "N")]
    pub oil: Option<u32>,
    /// Number of particles in the background. Default 0.
    #[arg(long, value_name = "N")]
    pub particles: Option<u32>,
    /// Oil attenuation range MIN,MAX (fraction of backlight absorbed). Default 0.5,0.7.
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_pair)]
    pub oil_attenuation: Option<[f64; 2]>,
    /// Seed of noise and contamination (in batch mode: of the whole batch). Default 0.
    #[arg(long, value_name = "SEED")]
    pub seed: Option<u64>,
    /// View and helix.
    #[command(flatten)]
    pub view: ViewArgs,
}

impl SceneArgs {
    /// The scene these flags describe (not yet validated: rendering validates).
    pub fn to_scene(&self) -> Result<Scene> {
        let mut s = match &self.scene {
            Some(p) => {
                let txt = std::fs::read_to_string(p)
                    .with_context(|| format!("reading scene {}", p.display()))?;
                serde_json::from_str::<Scene>(&txt)
                    .with_context(|| format!("parsing scene {}", p.display()))?
            }
            None => Scene::default(),
        };
        let t = &mut s.thread;
        if let Some(v) = self.pitch_mm {
            t.pitch_mm = v;
        }
        if let Some(v) = self.tpi {
            if v.is_nan() || v.is_infinite() || v <= 0.0 {
                bail!("--tpi must be > 0");
            }
            t.pitch_mm = MM_PER_INCH / v;
        }
        if let Some(v) = self.major_mm {
            t.major_mm = v;
        }
        if let Some(v) = self.minor_mm {
            t.minor_mm = v;
        }
        if let Some(v) = self.thread_height_mm {
            t.minor_mm = t.major_mm - 2.0 * v;
        }
        if let Some(v) = self.angle_deg {
            t.half_angle_left_deg = 0.5 * v;
            t.half_angle_right_deg = 0.5 * v;
        }
        if let Some([l, r]) = self.half_angles {
            t.half_angle_left_deg = l;
            t.half_angle_right_deg = r;
        }
        if let Some(v) = self.crest_flat_mm {
            t.crest_flat_mm = v;
        }
        if let Some(v) = self.root_radius_mm {
            t.root_radius_mm = v;
        }
        if let Some(v) = self.phase_mm {
            t.phase_mm = v;
        }
        if self.start_mm.is_some() {
            t.start_mm = self.start_mm;
        }
        if self.end_mm.is_some() {
            t.end_mm = self.end_mm;
        }
        if let Some(n) = self.teeth {
            let half = 0.5 * n as f64 * t.pitch_mm;
            t.start_mm = Some(-half);
            t.end_mm = Some(half);
        }
        let c = &mut s.camera;
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = self.$f { c.$f = v; } )* };
        }
        set!(
            width,
            height,
            mm_per_px,
            axis_angle_deg,
            tilt_deg,
            perspective,
            blur_px,
            noise,
            vignetting,
            background,
            object
        );
        if self.centre_px.is_some() {
            c.centre_px = self.centre_px;
        }
        if let Some(d) = self.distortion {
            let f = self.focal_px.unwrap_or(super::lens::DEFAULT_FOCAL_PX);
            c.lens = Some(super::Lens::centred(c.width, c.height, f, d));
        }
        let k = &mut s.contamination;
        if let Some(v) = self.dust {
            k.dust = v;
        }
        if let Some(v) = self.oil {
            k.oil = v;
        }
        if let Some(v) = self.particles {
            k.particles = v;
        }
        if let Some(v) = self.oil_attenuation {
            k.oil_attenuation = v;
        }
        if let Some(v) = self.seed {
            s.seed = v;
        }
        self.view.apply(&mut s);
        // A pinhole lens from --distortion: its focal length is the pinhole's
        // D / mm_per_px unless --focal-px says otherwise.
        if let (Some(d), None, super::View::Pinhole) =
            (self.distortion, self.focal_px, s.camera.view)
        {
            let f = s.camera.camera_distance_mm / s.camera.mm_per_px;
            let c = s.camera.centre();
            let mut l = super::Lens::centred(s.camera.width, s.camera.height, f, d);
            l.cx = c.x;
            l.cy = c.y;
            s.camera.lens = Some(l);
        }
        Ok(s)
    }
}

/// `threadcam-sim render`: render one frame and its truth.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderArgs {
    /// Output image (format from the extension: .png, .tiff, .bmp).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Output truth JSON. Default: the image path with extension .json.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Print a machine-readable summary (JSON) on stdout instead of a line of text.
    #[arg(long)]
    pub json: bool,
    /// Scene parameters.
    #[command(flatten)]
    pub scene: SceneArgs,
}

fn write_frame(scene: &Scene, out: &Path, truth_path: &Path) -> Result<super::Truth> {
    let (img, truth) = render(scene)?;
    img.save(out)
        .with_context(|| format!("writing image {}", out.display()))?;
    let json = truth.to_json().context("serialising truth")?;
    std::fs::write(truth_path, json)
        .with_context(|| format!("writing truth {}", truth_path.display()))?;
    Ok(truth)
}

fn summary(out: &Path, truth_path: &Path, t: &super::Truth) -> serde_json::Value {
    serde_json::json!({
        "image": out.display().to_string(),
        "truth": truth_path.display().to_string(),
        "seed": t.seed,
        "width": t.image_width,
        "height": t.image_height,
        "pitch_mm": t.pitch_mm,
        "major_diameter_mm": t.major_diameter_mm,
        "minor_diameter_mm": t.minor_diameter_mm,
        "pitch_diameter_mm": t.pitch_diameter_mm,
        "included_angle_deg": t.included_angle_deg,
        "complete_teeth": t.teeth.iter().filter(|x| x.complete).count(),
        "contaminants": t.contaminants.len(),
    })
}

/// Run `threadcam-sim render`.
pub fn run_render(args: &RenderArgs) -> Result<()> {
    let scene = args.scene.to_scene()?;
    let truth_path = args
        .truth
        .clone()
        .unwrap_or_else(|| args.out.with_extension("json"));
    if truth_path == args.out {
        bail!("--truth must differ from --out");
    }
    let t = write_frame(&scene, &args.out, &truth_path)?;
    if args.json {
        println!("{}", summary(&args.out, &truth_path, &t));
    } else {
        println!(
            "{} ({}x{}): P {:.4} mm, D {:.4} mm, d {:.4} mm, d2 {:.4} mm, {:.3} deg, {} complete teeth, {} contaminants; truth {}",
            args.out.display(),
            t.image_width,
            t.image_height,
            t.pitch_mm,
            t.major_diameter_mm,
            t.minor_diameter_mm,
            t.pitch_diameter_mm,
            t.included_angle_deg,
            t.teeth.iter().filter(|x| x.complete).count(),
            t.contaminants.len(),
            truth_path.display()
        );
    }
    Ok(())
}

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
    super::RowRenderer::new(&base).context("base scene")?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{CommandFactory, Parser};

    #[derive(Debug, Parser)]
    enum Cmd {
        Render(RenderArgs),
        Batch(BatchArgs),
    }

    fn tmp(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("threadcam-render-{}-{name}", std::process::id()));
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
        let truth: super::super::Truth =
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
        let truth: super::super::Truth =
            serde_json::from_str(&std::fs::read_to_string(d.join("v.json")).expect("truth"))
                .expect("json");
        assert_eq!(truth.format_version, 2);
        assert_eq!(truth.projection, "pinhole");
        assert_eq!(truth.hand, super::super::Hand::Left);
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
            super::super::View::Telecentric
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
                err.chain().any(|c| c.is::<super::super::SceneError>()),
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
        let t: super::super::Truth = serde_json::from_str(
            &std::fs::read_to_string(d.join("frame_0001.json")).expect("truth"),
        )
        .expect("json");
        assert!((t.scene.camera.axis_angle_deg).abs() <= 3.0);
        assert!((t.scene.camera.mm_per_px / 0.03 - 1.0).abs() <= 0.02 + 1e-12);
        let _ = std::fs::remove_dir_all(&d);
    }
}
