//! The `threadcam-sim render-internal` subcommand (issue 7, item 1).
//!
//! ```text
//! threadcam-sim render-internal --out F.png [--truth F.json] [--json] [scene flags]
//! ```
//!
//! Flags override the defaults (the seed's section 3.3 rig on the 2-7/8 in coupling)
//! or a `--scene FILE.json` (an [`InternalScene`], e.g. the `scene` of a truth file).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};

use crate::internal::{Coupling, InternalError, InternalScene, render_internal};

/// `threadcam-sim render-internal`: one frame of the laser stripes through the prism.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderInternalArgs {
    /// Output image (format from the extension: .png, .tiff, .bmp).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Output truth JSON. Default: the image path with extension .json.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Print a machine-readable summary (JSON) on stdout.
    #[arg(long)]
    pub json: bool,
    /// Base scene as JSON (an `InternalScene`, e.g. the `scene` of a truth file).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Tubing coupling (API 5B 8-round EUE). Default 2-7/8.
    #[arg(long, value_enum)]
    pub coupling: Option<Coupling>,
    /// Pitch radius r at the prism's top edge (mm). Default: from the coupling.
    #[arg(long, value_name = "MM")]
    pub r_mm: Option<f64>,
    /// Feed depth dz: the coupling face is at Z = dz (mm). Default 20.
    #[arg(long, value_name = "MM")]
    pub dz_mm: Option<f64>,
    /// The laser plane (and the rig) off the coupling's axis along X (mm, within
    /// +-5): the stripe is the helicoid's section off the axis, the truth the axial
    /// section's. Default 0 (the clamp's ideal).
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub axis_offset_mm: Option<f64>,
    /// Threads per inch. Default 8.
    #[arg(long, value_name = "TPI")]
    pub tpi: Option<f64>,
    /// Taper on the diameter, as mm/m. Default 62.5 (1:16).
    #[arg(long, value_name = "MM_PER_M")]
    pub taper_mm_per_m: Option<f64>,
    /// Tooth height (mm): scales both truncations to give it. Default 1.80975.
    #[arg(long, value_name = "MM")]
    pub tooth_height_mm: Option<f64>,
    /// Axial position of a crest bisector at theta = 0 (mm). Default 0.
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub phase_mm: Option<f64>,
    /// The coupling turned by DEG about its axis (right-handed about +Z), after
    /// `--phase-mm`: the helix's profile in the laser plane moves by `-P DEG / 360`
    /// along the axis. Frames of a revolution (`threadcam measure-internal
    /// --combine`) are renders at several rotations, each with its own `--seed` (a new
    /// patch of surface: new speckle). Default 0.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub rotation_deg: Option<f64>,
    /// Camera height h (mm). Default 50.
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub h_mm: Option<f64>,
    /// Camera distance l (mm). Default 140.
    #[arg(long, value_name = "MM")]
    pub l_mm: Option<f64>,
    /// Camera tilt phi (deg). Default 20.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub phi_deg: Option<f64>,
    /// Focal length f (mm). Default 12.
    #[arg(long, value_name = "MM")]
    pub f_mm: Option<f64>,
    /// Sensor size SXxSY (mm). Default 4.8x3.6.
    #[arg(long, value_name = "SXxSY", value_parser = parse_pair_x)]
    pub sensor_mm: Option<(f64, f64)>,
    /// Image size WIDTHxHEIGHT (px). Default 1440x1080.
    #[arg(long, value_name = "WxH", value_parser = parse_pair_x)]
    pub size: Option<(f64, f64)>,
    /// Laser distance d1 from the prism's top edge (mm). Default 90.
    #[arg(long, value_name = "MM")]
    pub d1_mm: Option<f64>,
    /// Laser fan angle gamma (deg). Default 30.
    #[arg(long, value_name = "DEG")]
    pub gamma_deg: Option<f64>,
    /// Prism mirrors' clip radius about the axis (mm). Default: crest envelope - 2 mm.
    #[arg(long, value_name = "MM")]
    pub prism_radius_mm: Option<f64>,
    /// How the stripe image is formed: `psf` (the lit band on the surface imaged
    /// through a Gaussian PSF of sigma `--blur-px`, the sheet `--sheet-mm` thick) or
    /// `distance` (a Gaussian of the distance to the centre line, sigma
    /// hypot(--stripe-width-px, --blur-px): no curvature shift, for comparison).
    /// Default psf; a `--scene` file without the key: distance.
    #[arg(long, value_enum)]
    pub stripe_model: Option<crate::internal::StripeModel>,
    /// Laser sheet thickness, Gaussian sigma (mm; the psf model). Default 0.075.
    #[arg(long, value_name = "MM")]
    pub sheet_mm: Option<f64>,
    /// Stripe cross-profile Gaussian sigma (px; the distance model). Default 1.2.
    #[arg(long, value_name = "PX")]
    pub stripe_width_px: Option<f64>,
    /// Optical blur sigma (px). Default 0.8.
    #[arg(long, value_name = "PX")]
    pub blur_px: Option<f64>,
    /// Additive noise sigma (grey levels). Default 2.
    #[arg(long, value_name = "LEVELS")]
    pub noise: Option<f64>,
    /// Speckle contrast (relative). Default 0.2.
    #[arg(long, value_name = "FRACTION")]
    pub speckle: Option<f64>,
    /// Ghost stripe level (relative). Default 0.08.
    #[arg(long, value_name = "FRACTION")]
    pub stray: Option<f64>,
    /// Ghost mirror offset (mm). Default 1.
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub stray_offset_mm: Option<f64>,
    /// Noise seed. Default 0.
    #[arg(long, value_name = "SEED")]
    pub seed: Option<u64>,
    /// Lens distortion K1,K2,P1,P2,K3 (normalised coordinates, the calibration
    /// file's order). Default none.
    #[arg(long, value_name = "K1,K2,P1,P2,K3", value_parser = parse_distortion, allow_hyphen_values = true)]
    pub distortion: Option<[f64; 5]>,
}

fn parse_distortion(s: &str) -> Result<[f64; 5], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("{s:?}: expected 5 numbers"))
        })
        .collect::<Result<_, _>>()?;
    <[f64; 5]>::try_from(v).map_err(|_| format!("{s:?}: expected 5 comma-separated numbers"))
}

fn parse_pair_x(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s:?}: expected AxB"))?;
    match (a.trim().parse::<f64>(), b.trim().parse::<f64>()) {
        (Ok(a), Ok(b)) if a.is_finite() && b.is_finite() => Ok((a, b)),
        _ => Err(format!("{s:?}: expected two numbers AxB")),
    }
}

impl RenderInternalArgs {
    /// The scene these flags describe (validated by rendering).
    pub fn to_scene(&self) -> Result<InternalScene> {
        let s = match &self.scene {
            Some(p) => {
                let txt = std::fs::read_to_string(p)
                    .with_context(|| format!("reading scene {}", p.display()))?;
                serde_json::from_str::<InternalScene>(&txt)
                    .map_err(|e| InternalError::Rig(format!("scene {}: {e}", p.display())))?
            }
            // The command line renders with the optics unless told otherwise (module
            // doc of `internal`, "Image formation").
            None => InternalScene {
                stripe_model: crate::internal::StripeModel::Psf,
                ..InternalScene::default()
            },
        };
        self.apply(s)
    }

    /// The flags given, applied over `s` (`--scene` is not read here).
    pub fn apply(&self, mut s: InternalScene) -> Result<InternalScene> {
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = self.$f { s.$f = v; } )* };
        }
        set!(
            coupling,
            dz_mm,
            axis_offset_mm,
            tpi,
            phase_mm,
            h_mm,
            l_mm,
            phi_deg,
            f_mm,
            d1_mm,
            gamma_deg,
            stripe_model,
            sheet_mm,
            stripe_width_px,
            blur_px,
            noise,
            speckle,
            stray,
            stray_offset_mm,
            seed,
            distortion
        );
        if self.r_mm.is_some() {
            s.r_mm = self.r_mm;
        }
        if self.prism_radius_mm.is_some() {
            s.prism_radius_mm = self.prism_radius_mm;
        }
        if let Some(a) = self.rotation_deg {
            s = s.rotated(a)?;
        }
        if let Some(v) = self.taper_mm_per_m {
            s.taper = v / 1000.0;
        }
        if let Some((a, b)) = self.sensor_mm {
            s.sx_mm = a;
            s.sy_mm = b;
        }
        if let Some((w, h)) = self.size {
            let ok = |v: f64| v.fract() == 0.0 && (1.0..=16_384.0).contains(&v);
            if !ok(w) || !ok(h) {
                return Err(InternalError::Image(
                    "--size must be two integers in 1..=16384".into(),
                )
                .into());
            }
            s.width = w as u32;
            s.height = h as u32;
        }
        if let Some(th) = self.tooth_height_mm {
            let t = s.thread()?;
            let trunc = t.crest_trunc + t.root_trunc;
            let k = (t.sharp_height() - th) / trunc;
            if !(th.is_finite() && th > 0.0 && k >= 0.0) {
                return Err(InternalError::Thread(format!(
                    "--tooth-height-mm must be within 0..{:.4}",
                    t.sharp_height()
                ))
                .into());
            }
            s.crest_trunc_mm *= k;
            s.root_trunc_mm *= k;
        }
        Ok(s)
    }
}

/// Run `threadcam-sim render-internal`.
pub fn run_render_internal(args: &RenderInternalArgs) -> Result<()> {
    let scene = args.to_scene()?;
    let truth_path = args
        .truth
        .clone()
        .unwrap_or_else(|| args.out.with_extension("json"));
    if truth_path == args.out {
        bail!(InternalError::Image(
            "--truth must differ from --out".into()
        ));
    }
    let t0 = std::time::Instant::now();
    let (img, t) = render_internal(&scene)?;
    let render_ms = t0.elapsed().as_secs_f64() * 1e3;
    img.save(&args.out)
        .with_context(|| format!("writing image {}", args.out.display()))?;
    std::fs::write(&truth_path, t.to_json().context("serialising truth")?)
        .with_context(|| format!("writing truth {}", truth_path.display()))?;
    let vis = |i: usize, c: bool| {
        let sd = &t.sides[i];
        (if c { &sd.crests } else { &sd.roots })
            .iter()
            .filter(|a| a.visible)
            .count()
    };
    if args.json {
        let doc = serde_json::json!({
            "image": args.out.display().to_string(),
            "truth": truth_path.display().to_string(),
            "coupling": scene.coupling.name(),
            "width": t.image_width,
            "height": t.image_height,
            "seed": scene.seed,
            "stripe_model": scene.stripe_model.name(),
            "render_ms": render_ms,
            "pitch_mm": t.pitch_mm,
            "taper_mm_per_m": t.taper_mm_per_m,
            "tooth_height_mm": t.tooth_height_mm,
            "pitch_radius_mm": t.pitch_radius_mm,
            "visible_points": t.visible_points,
            "visible_crests": [vis(0, true), vis(1, true)],
            "visible_roots": [vis(0, false), vis(1, false)],
        });
        println!("{doc}");
    } else {
        println!(
            "{} ({}x{}): {} coupling, r {:.3} mm, P {:.4} mm, taper {:.2} mm/m, h {:.5} mm; visible crests L/R {}/{}, {} truth points; truth {}",
            args.out.display(),
            t.image_width,
            t.image_height,
            scene.coupling.name(),
            t.pitch_radius_mm,
            t.pitch_mm,
            t.taper_mm_per_m,
            t.tooth_height_mm,
            vis(0, true),
            vis(1, true),
            t.visible_points,
            truth_path.display()
        );
    }
    Ok(())
}
