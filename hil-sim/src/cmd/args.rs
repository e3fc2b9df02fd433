//! Flags shared by several subcommands: the view and helix of the thread camera
//! ([`ViewArgs`]: `render`, `batch`, `bench`, `serve`, `render-gauge`) and the scene of
//! `render` and `batch` ([`SceneArgs`]).
//!
//! Scene flags start from the defaults (the seed's sucker rod on the seed's camera) or
//! from a `--scene FILE.json` (a serialized [`Scene`]; missing fields take their
//! defaults), then override single parameters. Lengths in mm, angles in degrees, blur in
//! px, noise in grey levels. Pairs are written `A,B` (e.g. `--half-angles 29.5,30.5`).
//! Truth coordinates use the pixel convention of [`crate::render`] (pixel centre =
//! integer).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};

use crate::render::Scene;
use crate::render::profile::MM_PER_INCH;

pub(crate) fn parse_distortion(s: &str) -> Result<[f64; 5], String> {
    let v: Vec<_> = s.split(',').map(|v| v.trim().parse::<f64>()).collect();
    match v.as_slice() {
        [Ok(a), Ok(b), Ok(c), Ok(d), Ok(e)] if [a, b, c, d, e].iter().all(|x| x.is_finite()) => {
            Ok([*a, *b, *c, *d, *e])
        }
        _ => Err(format!("expected five numbers K1,K2,P1,P2,K3, got {s:?}")),
    }
}

pub(crate) fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    let mut it = s.split(',').map(|v| v.trim().parse::<f64>());
    match (it.next(), it.next(), it.next()) {
        (Some(Ok(a)), Some(Ok(b)), None) if a.is_finite() && b.is_finite() => Ok([a, b]),
        _ => Err(format!("expected two numbers A,B, got {s:?}")),
    }
}

/// How the camera sees the thread, the helix and the blur model: shared by `render`, `batch`,
/// `bench`, `serve` and `render-gauge` (see [`crate::render::view`]). Every flag is optional
/// and overrides the base scene.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ViewArgs {
    /// Projection: `flat` (the axial section as a plane object, the old model),
    /// `telecentric` (the 3-D helix, rays along the view direction) or `pinhole`
    /// (the 3-D helix through a pinhole camera at --camera-distance). Default
    /// telecentric.
    #[arg(long, value_enum, value_name = "VIEW")]
    pub view: Option<crate::render::View>,
    /// Pinhole: distance of the camera centre from the axis point at the world
    /// origin (mm). Default 300.
    #[arg(long, value_name = "MM")]
    pub camera_distance: Option<f64>,
    /// Pinhole: camera tilt AX,AY (deg): centre = Ry(AY) Rx(AX) (0, 0, D). Default 0,0.
    #[arg(long, value_name = "AX,AY", value_parser = parse_pair, allow_hyphen_values = true)]
    pub camera_tilt: Option<[f64; 2]>,
    /// Hand of the helix. Default right.
    #[arg(long, value_enum, value_name = "HAND")]
    pub hand: Option<crate::render::Hand>,
    /// Number of starts (>= 1; the lead is N x pitch). Default 1.
    #[arg(long, value_name = "N")]
    pub starts: Option<u32>,
    /// Blur model of the rod's outline: `distance` (Phi of the signed distance, exact
    /// for straight edges; the default) or `psf` (the exact 2-D convolution with the
    /// Gaussian PSF of sigma --blur-px; slower, differs near corners and narrow gaps).
    #[arg(long, value_enum, value_name = "MODEL")]
    pub blur_model: Option<crate::render::BlurModel>,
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
    /// seed camera's 2.4 um pixels.
    // The doc is the flag's help text (`threadcam-sim render --help` prints it): no
    // intra-doc link in it. The default is `render::lens::DEFAULT_FOCAL_PX`.
    #[arg(long, value_name = "PX", requires = "distortion")]
    pub focal_px: Option<f64>,
    /// Gaussian blur sigma (px); 0 = hard point-sampled edges. Default 1.0.
    #[arg(long, value_name = "PX")]
    pub blur_px: Option<f64>,
    /// Additive Gaussian noise sigma (grey levels). Default 1.0.
    #[arg(long, value_name = "LEVELS")]
    pub noise: Option<f64>,
    /// Shot noise: variance per grey level of the expected level (grey levels^2 per
    /// grey level, 0..=10). Default 0.
    #[arg(long, value_name = "VAR_PER_LEVEL")]
    pub shot: Option<f64>,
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
            shot,
            vignetting,
            background,
            object
        );
        if self.centre_px.is_some() {
            c.centre_px = self.centre_px;
        }
        if let Some(d) = self.distortion {
            let f = self
                .focal_px
                .unwrap_or(crate::render::lens::DEFAULT_FOCAL_PX);
            c.lens = Some(crate::render::Lens::centred(c.width, c.height, f, d));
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
        if let (Some(d), None, crate::render::View::Pinhole) =
            (self.distortion, self.focal_px, s.camera.view)
        {
            let f = s.camera.camera_distance_mm / s.camera.mm_per_px;
            let c = s.camera.centre();
            let mut l = crate::render::Lens::centred(s.camera.width, s.camera.height, f, d);
            l.cx = c.x;
            l.cy = c.y;
            s.camera.lens = Some(l);
        }
        Ok(s)
    }
}
