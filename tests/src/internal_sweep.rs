//! The internal-thread accuracy sweep of issue 7 (item 4's targets): varied simulator
//! frames of the prism rig measured by the host's reference pipeline (Steger stripe
//! centres, reconstruction, API 5B parameters) against the renderer's exact truth,
//! with the rig taken from the truth (what a perfect calibration would give).
//!
//! ```text
//! frame_scene(i) ─► render_internal ─► measure_grey (Steger ─► Eq. 4-9 ─► profile)
//!   ─► FrameErrors (um, mm/m) ─► Summary (95th percentile |error|)
//! ```
//!
//! Frame `i` is a pure function of `i` (seeded): noise seed; the coupling (2-7/8 in
//! for even `i`, 3-1/2 in for odd); axial phase over a pitch; feed depth dz 12-28 mm;
//! tooth height 1.72-1.86 mm (both truncations scaled, as `render-internal
//! --tooth-height-mm` does); taper 60-65.5 mm/m; additive noise 1-4 grey levels,
//! speckle 0.1-0.3, stripe sigma 1.0-1.5 px, blur 0.6-1.0 px, ghost 0-0.12; the
//! camera pose h 46-54 mm, l 136-144 mm, phi 17-23 deg. Frame 0 is the seed's
//! default scene.

use crate::stats::{Mix, Stat, stat};
use serde::Serialize;
use threadcam_hil_sim::internal::{
    Coupling, DEFAULT_SHEET_MM, InternalScene, InternalTruth, StripeModel, render_internal,
};
use threadcam_internal::{
    Extractor, InternalRig, InternalRun, Parameters, ProfileOptions, Reconstructor, StegerOptions,
    measure_grey,
};

/// The issue's targets: 95th percentile |error| over >= 20 frames.
pub mod targets {
    /// Pitch, um.
    pub const PITCH_UM: f64 = 2.0;
    /// Tooth height, um.
    pub const TOOTH_HEIGHT_UM: f64 = 3.0;
    /// Taper, mm/m.
    pub const TAPER_MM_PER_M: f64 = 0.1;
}

/// Margin (px) the stripes of a sweep frame keep from the image border.
pub const FRAME_MARGIN_PX: f64 = 8.0;

/// Pose draws per frame before the sweep gives up on keeping the stripes in view.
const MAX_DRAWS: u32 = 8;

/// Sweep frame `i`: its scene, image and truth (module doc). A draw whose lit stripe
/// comes within [`FRAME_MARGIN_PX`] of the image border (the camera aimed off the
/// thread: a set-up error, not a measurement; frame 17's first draw) is drawn again
/// from the same stream. So the sweep measures in-view frames only; `measure-internal`
/// on an off-view frame refuses it (exit 3, too few whole crests or roots).
///
/// Frame `i` of the distance model (the sweep before issue 19, which the pipeline's
/// regression tests hold); [`frame_with`] for the PSF model.
pub fn frame(i: u32) -> (InternalScene, image::GrayImage, InternalTruth) {
    frame_with(i, &SweepOptics::distance())
}

/// How the sweep's stripes are imaged (issue 19): the renderer's stripe model and the
/// blur range drawn from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepOptics {
    /// The renderer's stripe model.
    pub model: StripeModel,
    /// Blur sigma range (px): the frame's uniform draw is mapped onto it.
    pub blur_px: (f64, f64),
    /// Whether the host corrects the centres for the blur (the truth rig's
    /// `psf_sigma_px`, PSF-model frames only); `false`: as before issue 19.
    pub deblur: bool,
    /// The laser plane off the coupling's axis (mm; `axis_offset_mm` of the scene).
    pub axis_offset_mm: f64,
}

impl Default for SweepOptics {
    /// The PSF model at the issue's sigma 0.6-1.5 px.
    fn default() -> Self {
        SweepOptics {
            model: StripeModel::Psf,
            blur_px: (0.6, 1.5),
            deblur: true,
            axis_offset_mm: 0.0,
        }
    }
}

impl SweepOptics {
    /// The distance model at the sweep's old blur range, 0.6-1.0 px (the figures
    /// before issue 19).
    pub fn distance() -> Self {
        SweepOptics {
            model: StripeModel::Distance,
            blur_px: (0.6, 1.0),
            deblur: true,
            axis_offset_mm: 0.0,
        }
    }

    /// From the sweep examples' arguments: `model=distance|psf` (distance: blur
    /// 0.6-1.0 unless given), `blur=LO-HI`, `nodeblur` (no blur correction),
    /// `offset=MM` (the laser plane off the coupling's axis).
    pub fn from_args(args: &[String]) -> Self {
        let mut o = match args.iter().find_map(|a| a.strip_prefix("model=")) {
            Some("distance") => SweepOptics::distance(),
            _ => SweepOptics::default(),
        };
        if let Some((lo, hi)) = args
            .iter()
            .find_map(|a| a.strip_prefix("blur=")?.split_once('-'))
            .and_then(|(a, b)| Some((a.parse().ok()?, b.parse().ok()?)))
        {
            o.blur_px = (lo, hi);
        }
        o.deblur = !args.iter().any(|a| a == "nodeblur");
        if let Some(e) = args
            .iter()
            .find_map(|a| a.strip_prefix("offset=")?.parse().ok())
        {
            o.axis_offset_mm = e;
        }
        o
    }
}

/// [`frame`] imaged with `optics`: the same draws, the blur mapped onto
/// `optics.blur_px`, and the sheet (PSF model) `0.075 / 1.33` mm per px of the
/// frame's drawn stripe sigma (the default sheet of 0.075 mm images about 1.33 px
/// wide: [`threadcam_hil_sim::internal::optics`]).
pub fn frame_with(
    i: u32,
    optics: &SweepOptics,
) -> (InternalScene, image::GrayImage, InternalTruth) {
    let mut r = Mix(0x696e_7465_726e_0000 ^ u64::from(i));
    for _ in 0..MAX_DRAWS {
        let mut scene = draw_scene(i, &mut r);
        scene.stripe_model = optics.model;
        let (lo, hi) = optics.blur_px;
        scene.blur_px = lo + (scene.blur_px - 0.6) / 0.4 * (hi - lo);
        scene.sheet_mm = scene.stripe_width_px * DEFAULT_SHEET_MM / 1.33;
        scene.axis_offset_mm = optics.axis_offset_mm;
        let (img, truth) = render_internal(&scene).expect("sweep scenes are valid");
        if stripes_in_view(&truth, FRAME_MARGIN_PX) {
            return (scene, img, truth);
        }
    }
    panic!("sweep frame {i}: no pose in {MAX_DRAWS} draws keeps the stripes in view");
}

/// The scene of sweep frame `i` ([`frame`]).
pub fn frame_scene(i: u32) -> InternalScene {
    frame(i).0
}

/// Whether every lit stripe point projects at least `margin` px inside the image.
pub fn stripes_in_view(t: &InternalTruth, margin: f64) -> bool {
    let (w, h) = (f64::from(t.image_width), f64::from(t.image_height));
    t.sides
        .iter()
        .flat_map(|s| &s.points)
        .filter(|p| p.lit)
        .all(|p| {
            (margin..=w - 1.0 - margin).contains(&p.px[0])
                && (margin..=h - 1.0 - margin).contains(&p.px[1])
        })
}

/// One draw of frame `i`'s scene from its stream `r`.
fn draw_scene(i: u32, r: &mut Mix) -> InternalScene {
    let mut s = InternalScene::default();
    if i == 0 {
        return s;
    }
    s.seed = u64::from(i) + 7000;
    s.coupling = if i.is_multiple_of(2) {
        Coupling::Tubing2_7_8
    } else {
        Coupling::Tubing3_1_2
    };
    let pitch = threadcam_hil_sim::internal::MM_PER_INCH / s.tpi;
    s.phase_mm = r.range(0.0, pitch);
    s.dz_mm = r.range(12.0, 28.0);
    s.taper = r.range(60.0, 65.5) / 1000.0;
    s.noise = r.range(1.0, 4.0);
    s.speckle = r.range(0.1, 0.3);
    s.stripe_width_px = r.range(1.0, 1.5);
    s.blur_px = r.range(0.6, 1.0);
    s.stray = r.range(0.0, 0.12);
    s.h_mm = r.range(46.0, 54.0);
    s.l_mm = r.range(136.0, 144.0);
    s.phi_deg = r.range(17.0, 23.0);
    let th = r.range(1.72, 1.86);
    if let Ok(t) = s.thread() {
        let k = (t.sharp_height() - th) / (t.crest_trunc + t.root_trunc);
        s.crest_trunc_mm *= k;
        s.root_trunc_mm *= k;
    }
    s
}

/// The rig of a rendered frame, exactly (from its truth).
pub fn truth_rig(t: &InternalTruth) -> InternalRig {
    let text = serde_json::to_string(t).expect("truth serialises");
    InternalRig::from_truth_json_str(&text).expect("the truth rig is valid")
}

/// Signed errors of one frame (measured - truth).
#[derive(Clone, Debug, Serialize)]
pub struct FrameErrors {
    /// Frame index.
    pub frame: u32,
    /// Coupling.
    pub coupling: &'static str,
    /// Stripe centres / reconstructed points.
    pub points: (usize, usize),
    /// Crest + root apexes used (left, right).
    pub apexes: (usize, usize),
    /// Pipeline wall time (ms).
    pub elapsed_ms: f64,
    /// Pitch error, um.
    pub pitch_um: Option<f64>,
    /// Tooth height error, um.
    pub tooth_height_um: Option<f64>,
    /// Taper error, mm/m.
    pub taper_mm_per_m: Option<f64>,
    /// The fits' standard errors (pitch um, tooth height um, taper mm/m).
    pub se: Option<(f64, f64, f64)>,
    /// The combined standard uncertainties, model terms included (the same units).
    pub u: Option<(f64, f64, f64)>,
    /// Why the frame gave no measurement.
    pub failure: Option<String>,
}

/// Renders frame `i` and measures it with the reference pipeline (Steger).
pub fn run_frame(i: u32) -> (FrameErrors, Option<InternalRun>) {
    run_frame_with(i, &Extractor::Steger(StegerOptions::default()))
}

/// [`run_frame`] with a given extractor.
pub fn run_frame_with(i: u32, extractor: &Extractor) -> (FrameErrors, Option<InternalRun>) {
    run_frame_scaled(i, extractor, 1.0)
}

/// [`run_frame_with`] with the frame's speckle contrast multiplied by
/// `speckle_scale` (0: none): how the errors grow with the speckle, the dominant
/// random error (BENCHMARKS.md).
pub fn run_frame_scaled(
    i: u32,
    extractor: &Extractor,
    speckle_scale: f64,
) -> (FrameErrors, Option<InternalRun>) {
    run_frame_scaled_ghost(i, extractor, speckle_scale, 1.0)
}

/// [`run_frame_scaled`] with the mirror ghost's strength multiplied by `ghost_scale`
/// too (0: none): what the ghost alone does to an extractor.
pub fn run_frame_scaled_ghost(
    i: u32,
    extractor: &Extractor,
    speckle_scale: f64,
    ghost_scale: f64,
) -> (FrameErrors, Option<InternalRun>) {
    run_frame_optics(
        i,
        extractor,
        speckle_scale,
        ghost_scale,
        &SweepOptics::distance(),
    )
}

/// [`run_frame_scaled_ghost`] imaged with `optics`.
pub fn run_frame_optics(
    i: u32,
    extractor: &Extractor,
    speckle_scale: f64,
    ghost_scale: f64,
    optics: &SweepOptics,
) -> (FrameErrors, Option<InternalRun>) {
    let (mut scene, mut img, mut truth) = frame_with(i, optics);
    if speckle_scale != 1.0 || ghost_scale != 1.0 {
        scene.speckle *= speckle_scale;
        scene.stray *= ghost_scale;
        (img, truth) = render_internal(&scene).expect("sweep scenes are valid");
    }
    let mut rig = truth_rig(&truth);
    if !optics.deblur {
        rig.psf_sigma_px = None;
    }
    let rec = Reconstructor::new(&rig).expect("truth rig reconstructs");
    let mut f = FrameErrors::unmeasured(i, scene.coupling.name());
    match measure_grey(&img, &rec, extractor, &ProfileOptions::default()) {
        Ok(run) => {
            let m = &run.measurement;
            f.points = (run.points_px.len(), run.real.len());
            let n = |k: usize| m.sides[k].crests.len() + m.sides[k].roots.len();
            f.apexes = (n(0), n(1));
            f.elapsed_ms = run.elapsed_ms;
            f.record(&m.parameters(), &truth);
            (f, Some(run))
        }
        Err(e) => {
            f.failure = Some(e.to_string());
            (f, None)
        }
    }
}

/// The sweep's summary.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Frames.
    pub frames: usize,
    /// Frames without a measurement.
    pub failed: usize,
    /// Pitch, um.
    pub pitch_um: Stat,
    /// Tooth height, um.
    pub tooth_height_um: Stat,
    /// Taper, mm/m.
    pub taper_mm_per_m: Stat,
}

impl FrameErrors {
    /// Frame `i` of `coupling` before it is measured: no figures.
    pub fn unmeasured(i: u32, coupling: &'static str) -> FrameErrors {
        FrameErrors {
            frame: i,
            coupling,
            points: (0, 0),
            apexes: (0, 0),
            elapsed_ms: f64::NAN,
            pitch_um: None,
            tooth_height_um: None,
            taper_mm_per_m: None,
            se: None,
            u: None,
            failure: None,
        }
    }

    /// Records measured figures `p` against `truth`: the errors (um, mm/m) and the
    /// standard errors.
    pub fn record(&mut self, p: &Parameters, truth: &InternalTruth) {
        self.pitch_um = Some((p.pitch_mm - truth.pitch_mm) * 1e3);
        self.tooth_height_um = Some((p.tooth_height_mm - truth.tooth_height_mm) * 1e3);
        self.taper_mm_per_m = Some(p.taper_mm_per_m - truth.taper_mm_per_m);
        self.se = Some((
            p.pitch_se_mm * 1e3,
            p.tooth_height_se_mm * 1e3,
            p.taper_se_mm_per_m,
        ));
        self.u = Some((
            p.pitch_se_mm * 1e3,
            p.tooth_height_u_mm() * 1e3,
            p.taper_se_mm_per_m,
        ));
    }

    /// The errors over the combined standard uncertainties (pitch, tooth height,
    /// taper), when measured.
    pub fn z(&self) -> Option<(f64, f64, f64)> {
        let u = self.u?;
        Some((
            self.pitch_um? / u.0,
            self.tooth_height_um? / u.1,
            self.taper_mm_per_m? / u.2,
        ))
    }
}

/// The root mean square of error / u over the measured frames (pitch, tooth height,
/// taper; NaN without frames): about 1 when the uncertainties are honest.
pub fn z_rms(frames: &[FrameErrors]) -> (f64, f64, f64) {
    let z: Vec<(f64, f64, f64)> = frames.iter().filter_map(FrameErrors::z).collect();
    let rms = |f: fn(&(f64, f64, f64)) -> f64| {
        (z.iter().map(|v| f(v).powi(2)).sum::<f64>() / z.len() as f64).sqrt()
    };
    (rms(|v| v.0), rms(|v| v.1), rms(|v| v.2))
}

/// Summarises frames.
pub fn summarise(frames: &[FrameErrors]) -> Summary {
    Summary {
        frames: frames.len(),
        failed: frames.iter().filter(|f| f.failure.is_some()).count(),
        pitch_um: stat(frames.iter().map(|f| f.pitch_um)),
        tooth_height_um: stat(frames.iter().map(|f| f.tooth_height_um)),
        taper_mm_per_m: stat(frames.iter().map(|f| f.taper_mm_per_m)),
    }
}

impl Summary {
    /// The table of BENCHMARKS.md.
    pub fn table(&self) -> String {
        let row = |name: &str, s: &Stat, target: f64, unit: &str| {
            format!(
                "| {name} | {} | {:.3} | {:.3} | {:+.3} | {:.3} | <= {target} {unit} | {} |\n",
                s.n,
                s.p95,
                s.max,
                s.mean,
                s.rms,
                if s.p95 <= target { "met" } else { "MISSED" }
            )
        };
        let mut t = format!(
            "{} frames, {} failed\n\n| parameter | n | p95 abs error | max | mean | rms | target (p95) | |\n|---|---|---|---|---|---|---|---|\n",
            self.frames, self.failed
        );
        t += &row("pitch (um)", &self.pitch_um, targets::PITCH_UM, "um");
        t += &row(
            "tooth height (um)",
            &self.tooth_height_um,
            targets::TOOTH_HEIGHT_UM,
            "um",
        );
        t += &row(
            "taper (mm/m)",
            &self.taper_mm_per_m,
            targets::TAPER_MM_PER_M,
            "mm/m",
        );
        t
    }

    /// The targets missed, as sentences.
    pub fn missed(&self) -> Vec<String> {
        let mut m = vec![];
        if self.failed > 0 {
            m.push(format!("{} frames failed", self.failed));
        }
        for (name, s, t) in [
            ("pitch", &self.pitch_um, targets::PITCH_UM),
            (
                "tooth height",
                &self.tooth_height_um,
                targets::TOOTH_HEIGHT_UM,
            ),
            ("taper", &self.taper_mm_per_m, targets::TAPER_MM_PER_M),
        ] {
            if s.p95.is_nan() || s.p95 > t {
                m.push(format!("{name} p95 {:.3} > {t}", s.p95));
            }
        }
        m
    }
}
