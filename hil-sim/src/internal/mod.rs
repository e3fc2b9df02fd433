//! The synthetic camera of the internal-thread rig (issue 7, item 1; DESIGN.md "The
//! internal-thread pipeline (seed 001)"): the laser stripes on a tapered API 5B round
//! thread inside a tubing coupling, seen through the two-sided 45 deg prism, with exact
//! truth.
//!
//! ```text
//!  InternalScene ─► RoundThread rho(z, theta)   (thread.rs: helical tapered 8-round)
//!        │        ─► Mirror I1, I2 [I-2nn^T, 2dn] (geometry.rs, seed 3.1 / Eq. 8)
//!        │        ─► Camera O_c=(-h,0,l), phi, f, Sx x Sy (geometry.rs, seed 3.1 / Eq. 1)
//!        ▼
//!  stripe curve: laser plane X=0 ∩ surface, per side (exact, sampled along z)
//!        │  lit?   laser O_e -> mirror (inside fan gamma, on the prism) -> point, no shadow
//!        │  seen?  point -> mirror -> O_c (on the prism, through the bore/face, no tooth)
//!        ▼
//!  P_real ──mirror──► P_virtual ──K[R t]──► (u, v)          (seed Eq. 8, Eq. 1)
//!        ▼
//!  psf: band samples (c, Q_x, power) ─► Gaussians (PSF + sheet) ─┐
//!  distance: distance-to-polyline field ─► Gaussian stripe ───────┴► · speckle + ghost + noise ─► u8 image
//!        └──────────────────────────────────────────────► Truth (JSON)
//! ```
//!
//! The seed's step-block accuracy check (sec. 5.2, Fig. 11) in the same rig is
//! rendered by [`step_block`] (`threadcam-sim render-internal-step`).
//!
//! The calibration images of the same rig (seed 4.2's three steps: camera, laser
//! plane, mirrors) are rendered by [`calib`] (`threadcam-sim render-internal-calib`).
//!
//! # Method: forward, from the laser line to the camera
//!
//! The laser plane of the seed's rig is the longitudinal section `X = 0` (the incident
//! fan from `O_e = (0, 0, d1)` lies in it and both mirror normals have no `X`
//! component, so the reflected plane is `X = 0` too; the clamp keeps the coupling axis
//! in it, seed 5.1). Its intersection with the thread surface is therefore known in
//! closed form, `(0, ∓rho(z, ∓90 deg), z)`, and the image of a real point `P` through
//! mirror `M` is the ordinary projection of its mirror image `M P` (a planar mirror
//! maps the straight ray `O_c -> M P` onto the broken ray `O_c -> mirror -> P`). So the
//! forward direction needs no root finding: every rendered centre-line sample has its
//! exact 3D source point (`real`), virtual point (`virtual`) and pixel, to rounding.
//! Backward pixel tracing (pixel -> mirror -> surface) would need a ray/helix root
//! search per pixel and gives no exact centre line; it is used only as a check
//! ([`trace_pixel`], tests: forward and backward agree to 1e-9 px).
//!
//! Visibility is checked on the real broken paths: the laser ray must leave `O_e`
//! within `gamma / 2` of the axis and meet the mirror on the prism (seed Fig. 3), and
//! the camera ray must meet the mirror on the prism, pass inside the bore (the
//! coupling face is at `Z = dz`, seed 3.2 "thirdly") and neither path may cross the
//! thread material (marched at [`OCCLUSION_STEP_MM`]).
//!
//! The camera may have lens distortion (`distortion`, `[k1, k2, p1, p2, k3]`, the
//! model of seed Eq. (1) and of the host's calibration file): every projected sample
//! is distorted, so the rendered stripe and the truth pixels bend with it; the truth
//! file carries the coefficients (`camera_distortion`).
//!
//! # Image formation
//!
//! Two stripe models ([`StripeModel`], `--stripe-model`):
//!
//! - **psf** (`render-internal`'s default since issue 19): the optics ([`optics`]): the laser sheet
//!   (Gaussian thickness `sheet_mm`) lights a band on the surface, the camera images
//!   its irradiance (Lambertian; the incidence, the fan's spreading and the
//!   foreshortening of the band in it) blurred by the lens's Gaussian PSF of sigma
//!   `blur_px`, a 2-D convolution in the image, in closed form per centre-line sample.
//!   The ridge of a curved stripe moves towards its centre of curvature, as in a real
//!   lens; checked against the closed form of a blurred ring (module doc of
//!   [`optics`]). The ghost is the same band through the mirror's front face, at
//!   `stray` of the level, twice as wide (PSF and sheet doubled). About 0.6 s more per
//!   1440 x 1080 frame than the distance model (1.3 s against 0.8 s, release, one core).
//!   It is the command line's default because it is the physics: the distance model
//!   hides the blur's tooth-height bias. [`InternalScene::default`] (the library, the
//!   tests' scenes) keeps the distance model: the pipeline's regression tests and
//!   their figures stay those of the model they were measured on, and the PSF model's
//!   own tests (`tests/tests/measure_internal.rs`, `psf_`) measure the blur bias and
//!   its correction.
//! - **distance** (the renderer before issue 19; [`InternalScene::default`]; a scene
//!   file without the `stripe_model` key): described next; its ridge lies on the
//!   centre line however the line curves.
//!
//! Distance model: grey level `= background + A g(d) s + A_ghost g_2(d_2) + noise`, rounded and
//! clamped to 0..=255, where `d` is the exact distance (px) from the pixel centre to
//! the projected centre-line polyline, `g(d) = exp(-d^2 / (2 sigma^2))` with
//! `sigma^2 = stripe_width^2 + blur^2` (a Gaussian stripe cross-profile convolved with a
//! Gaussian PSF: exact on straight parts), `s = max(0, 1 + speckle * n)` with `n` a
//! unit-variance Gaussian field smoothed over `speckle_grain_px` (speckle-like
//! multiplicative noise), and `d_2` the distance to the ghost stripe: the same profile
//! seen in a plane parallel to each mirror, `stray_offset_mm` further out (the front
//! face of a back-silvered glass mirror), at relative level `stray` and twice the
//! width. Noise is seeded and reproducible.

pub mod calib;
pub mod geometry;
pub mod optics;
pub mod render;
pub mod step_block;
pub mod stripe_truth;
pub mod thread;

#[cfg(test)]
mod tests;

use serde::{Deserialize, Serialize};

pub use render::{InternalTruth, render_internal, trace_pixel};
pub use step_block::{StepScene, StepTruth, render_step};
pub use thread::{Feature, MM_PER_INCH, RoundThread};

/// Default Gaussian sigma of the laser sheet's thickness (mm): on the default rig it
/// images about 1.2 px wide across the stripe on the flanks (the distance model's
/// default `stripe_width_px`).
pub const DEFAULT_SHEET_MM: f64 = 0.075;

/// Largest `axis_offset_mm` (mm): a clamp that misses the axis by more than this is
/// not a set-up the method is for.
pub const MAX_AXIS_OFFSET_MM: f64 = 5.0;

/// How the stripe image is formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StripeModel {
    /// A Gaussian of the pixel's distance to the projected centre line, sigma
    /// `hypot(stripe_width_px, blur_px)` (the renderer before issue 19): its ridge lies
    /// on the centre line however the line curves.
    Distance,
    /// The lit band on the surface imaged through a Gaussian PSF ([`optics`]): the
    /// ridge of a curved stripe moves towards its centre of curvature as optics move
    /// it. `render-internal`'s default.
    Psf,
}

impl StripeModel {
    /// The model of a scene file without the key.
    pub fn legacy() -> Self {
        StripeModel::Distance
    }

    /// Name as written on the command line.
    pub fn name(self) -> &'static str {
        match self {
            StripeModel::Distance => "distance",
            StripeModel::Psf => "psf",
        }
    }
}

/// Step of the occlusion march along a light path near the thread wall (mm).
pub const OCCLUSION_STEP_MM: f64 = 0.02;

/// A scene the internal renderer rejects (bad input: the CLI exits with 2).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InternalError {
    /// The coupling or thread parameters are out of range.
    #[error("invalid thread parameters: {0}")]
    Thread(String),
    /// The rig (camera, laser, prism) parameters are out of range.
    #[error("invalid rig parameters: {0}")]
    Rig(String),
    /// The image parameters are out of range.
    #[error("invalid image parameters: {0}")]
    Image(String),
    /// No stripe point is both lit and seen: the geometry does not image the stripe.
    #[error("no laser stripe point is visible with this geometry ({0})")]
    NothingVisible(String),
}

/// API 5B tubing couplings the seed measures (section 5.1: 2-7/8 in and 3-1/2 in,
/// 8 round, i.e. EUE). `r` is the pitch radius at the prism's top edge, from the upset
/// pipe OD minus one thread height (an assumption: the seed gives no diameters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Coupling {
    /// 2-7/8 in EUE tubing coupling (upset OD 3.094 in).
    #[serde(rename = "2-7/8")]
    Tubing2_7_8,
    /// 3-1/2 in EUE tubing coupling (upset OD 3.750 in).
    #[serde(rename = "3-1/2")]
    Tubing3_1_2,
}

impl Coupling {
    /// Upset pipe OD (in).
    pub fn upset_od_in(self) -> f64 {
        match self {
            Coupling::Tubing2_7_8 => 3.094,
            Coupling::Tubing3_1_2 => 3.750,
        }
    }

    /// Default pitch radius at `z = 0` (mm): `(OD - 0.07125 in) / 2`.
    pub fn pitch_radius_mm(self) -> f64 {
        0.5 * (self.upset_od_in() - 0.07125) * MM_PER_INCH
    }

    /// Name as written on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Coupling::Tubing2_7_8 => "2-7/8",
            Coupling::Tubing3_1_2 => "3-1/2",
        }
    }
}

/// Everything that defines one internal-thread frame. Lengths mm, angles degrees,
/// widths px, levels grey levels. Defaults: the seed's section 3.3 structural constants
/// (h 50, l 140, phi 20, d1 90, gamma 30, Sx 4.8, Sy 3.6, f 12, dz 20) on a 1.6 Mpx
/// 1440x1080 sensor (seed 5.1), the 2-7/8 in coupling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InternalScene {
    /// Coupling (sets `r_mm` unless given).
    pub coupling: Coupling,
    /// Pitch radius of the thread at `z = 0` (the seed's r). `None`: from the coupling.
    pub r_mm: Option<f64>,
    /// Feed depth: the coupling face is at `Z = dz` (prism top edge at `Z = 0`).
    pub dz_mm: f64,
    /// How far the laser plane (and the whole rig with it: camera, laser, prism) sits
    /// off the coupling's axis, along `X` (mm; 0: the clamp's ideal, the axis in the
    /// plane, seed 5.1). The stripe is then the section of the helicoid by the plane
    /// `X = axis_offset_mm`, not the axial section: each side sees its surface
    /// `asin(e / rho)` round from the axial plane, its profile shifted `P asin(e /
    /// rho) / (2 pi)` along the axis, the two sides in opposite directions. The truth
    /// stays the axial section's.
    pub axis_offset_mm: f64,
    /// Threads per inch.
    pub tpi: f64,
    /// Taper on the diameter (1/16).
    pub taper: f64,
    /// Flank half angle (30).
    pub half_angle_deg: f64,
    /// Crest truncation (0.020 in).
    pub crest_trunc_mm: f64,
    /// Root truncation (0.017 in).
    pub root_trunc_mm: f64,
    /// Axial position of a crest bisector at `theta = 0`.
    pub phase_mm: f64,
    /// Camera height h: `O_c = (-h, 0, l)`.
    pub h_mm: f64,
    /// Camera distance l from the plane `Z = 0`.
    pub l_mm: f64,
    /// Camera tilt phi from the laser axis.
    pub phi_deg: f64,
    /// Focal length f.
    pub f_mm: f64,
    /// Sensor size along image x (world Y), Sx.
    pub sx_mm: f64,
    /// Sensor size along image y, Sy.
    pub sy_mm: f64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Laser centre distance d1 from the prism's top edge: `O_e = (0, 0, d1)`.
    pub d1_mm: f64,
    /// Laser fan angle gamma (full angle; gamma/2 towards each mirror).
    pub gamma_deg: f64,
    /// Prism mirrors are clipped to this distance from the axis. `None`: the crest
    /// envelope at `z = 0` less 2 mm.
    pub prism_radius_mm: Option<f64>,
    /// How the stripe image is formed (module doc, "Image formation"). A scene file
    /// without the key is a distance-model scene (the only model before issue 19), so
    /// old scene and truth files render as they did.
    #[serde(default = "StripeModel::legacy")]
    pub stripe_model: StripeModel,
    /// Gaussian sigma of the stripe's cross profile (px); the distance model only.
    pub stripe_width_px: f64,
    /// Gaussian sigma of the laser sheet's thickness (mm); the PSF model only.
    pub sheet_mm: f64,
    /// Gaussian blur sigma of the optics (px): the PSF of the PSF model, in quadrature
    /// with `stripe_width_px` in the distance model.
    pub blur_px: f64,
    /// Lens distortion `[k1, k2, p1, p2, k3]` (normalised coordinates; zero: a
    /// pinhole). `|k1|, |k2|, |k3| <= 1`, `|p1|, |p2| <= 0.05`.
    pub distortion: [f64; 5],
    /// Stripe peak level above the background.
    pub laser_level: f64,
    /// Background level.
    pub background: f64,
    /// Additive Gaussian noise sigma.
    pub noise: f64,
    /// Relative speckle contrast (multiplicative, 0 = none).
    pub speckle: f64,
    /// Speckle grain (px, box radius of the smoothing).
    pub speckle_grain_px: u32,
    /// Ghost stripe level relative to the stripe (0 = none).
    pub stray: f64,
    /// Ghost mirror offset along the mirror normal (mm).
    pub stray_offset_mm: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Centre-line sampling step along z (mm) for rendering.
    pub sample_step_mm: f64,
    /// Step of the per-point truth list along z (mm; a multiple of the sample step).
    pub truth_step_mm: f64,
}

impl Default for InternalScene {
    fn default() -> Self {
        InternalScene {
            coupling: Coupling::Tubing2_7_8,
            r_mm: None,
            dz_mm: 20.0,
            axis_offset_mm: 0.0,
            tpi: 8.0,
            taper: 1.0 / 16.0,
            half_angle_deg: 30.0,
            crest_trunc_mm: 0.020 * MM_PER_INCH,
            root_trunc_mm: 0.017 * MM_PER_INCH,
            phase_mm: 0.0,
            h_mm: 50.0,
            l_mm: 140.0,
            phi_deg: 20.0,
            f_mm: 12.0,
            sx_mm: 4.8,
            sy_mm: 3.6,
            width: 1440,
            height: 1080,
            d1_mm: 90.0,
            gamma_deg: 30.0,
            prism_radius_mm: None,
            stripe_model: StripeModel::Distance,
            stripe_width_px: 1.2,
            sheet_mm: DEFAULT_SHEET_MM,
            blur_px: 0.8,
            distortion: [0.0; 5],
            laser_level: 200.0,
            background: 6.0,
            noise: 2.0,
            speckle: 0.2,
            speckle_grain_px: 1,
            stray: 0.08,
            stray_offset_mm: 1.0,
            seed: 0,
            sample_step_mm: 0.005,
            truth_step_mm: 0.02,
        }
    }
}

impl InternalScene {
    /// The scene with the coupling turned by `deg` about its axis (right-handed about
    /// +Z): the surface at angle `theta` is the unturned one's at `theta - deg`, which
    /// for the helix (thread.rs `form_coordinate`) is its profile moved by
    /// `-P deg / 360` along the axis. Everything else (rig, noise seed) is kept.
    pub fn rotated(&self, deg: f64) -> Result<InternalScene, InternalError> {
        if !(deg.is_finite() && self.tpi.is_finite() && self.tpi > 0.0) {
            return Err(InternalError::Thread(
                "a rotation needs a finite angle and tpi > 0".into(),
            ));
        }
        Ok(InternalScene {
            phase_mm: self.phase_mm - MM_PER_INCH / self.tpi * deg / 360.0,
            ..self.clone()
        })
    }

    /// The seed's r: the pitch radius at `z = 0`.
    pub fn r(&self) -> f64 {
        self.r_mm.unwrap_or_else(|| self.coupling.pitch_radius_mm())
    }

    /// The validated thread.
    pub fn thread(&self) -> Result<RoundThread, InternalError> {
        if !(self.tpi.is_finite() && self.tpi > 0.0) {
            return Err(InternalError::Thread("tpi must be > 0".into()));
        }
        RoundThread::new(
            MM_PER_INCH / self.tpi,
            self.half_angle_deg.to_radians(),
            self.crest_trunc_mm,
            self.root_trunc_mm,
            self.taper,
            self.r(),
            self.phase_mm,
        )
        .map_err(InternalError::Thread)
    }

    /// Check the rig and image parameters.
    pub fn validate(&self) -> Result<RoundThread, InternalError> {
        let t = self.thread()?;
        let rig = |m: &str| Err(InternalError::Rig(m.into()));
        let nums = [
            self.dz_mm,
            self.h_mm,
            self.l_mm,
            self.phi_deg,
            self.f_mm,
            self.sx_mm,
            self.sy_mm,
            self.d1_mm,
            self.gamma_deg,
            self.prism_radius_mm.unwrap_or(1.0),
        ];
        if nums.iter().any(|v| !v.is_finite()) {
            return rig("all rig parameters must be finite");
        }
        if self.f_mm <= 0.0 || self.sx_mm <= 0.0 || self.sy_mm <= 0.0 {
            return rig("f, Sx and Sy must be > 0");
        }
        if self.l_mm <= 0.0 || self.d1_mm <= 0.0 {
            return rig("l and d1 must be > 0 (camera and laser in front of the prism)");
        }
        if !(0.0..=80.0).contains(&self.phi_deg.abs()) {
            return rig("phi must be within -80..80 deg");
        }
        if !(self.gamma_deg > 0.0 && self.gamma_deg < 90.0) {
            return rig("gamma must be within 0..90 deg (exclusive)");
        }
        if self.dz_mm < 0.0 || self.dz_mm >= self.l_mm {
            return rig("dz must be within 0..l");
        }
        if !(self.axis_offset_mm.is_finite() && self.axis_offset_mm.abs() <= MAX_AXIS_OFFSET_MM) {
            return rig("axis offset must be within -5..=5 mm");
        }
        if self.prism_radius_mm.is_some_and(|p| p <= 0.0) {
            return rig("prism radius must be > 0");
        }
        if self.prism_radius() >= t.crest_envelope(-self.prism_radius()) {
            return rig("the prism does not fit inside the coupling's crests");
        }
        let [k1, k2, p1, p2, k3] = self.distortion;
        if !self.distortion.iter().all(|v| v.is_finite())
            || [k1, k2, k3].iter().any(|k| k.abs() > 1.0)
            || [p1, p2].iter().any(|p| p.abs() > 0.05)
        {
            return rig("distortion: |k1|, |k2|, |k3| must be <= 1 and |p1|, |p2| <= 0.05");
        }
        let im = |m: &str| Err(InternalError::Image(m.into()));
        if self.width == 0 || self.height == 0 || self.width > 16_384 || self.height > 16_384 {
            return im("width and height must be within 1..=16384");
        }
        let nums = [
            self.stripe_width_px,
            self.sheet_mm,
            self.blur_px,
            self.laser_level,
            self.background,
            self.noise,
            self.speckle,
            self.stray,
            self.stray_offset_mm,
            self.sample_step_mm,
            self.truth_step_mm,
        ];
        if nums.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return im("widths, levels, noise, speckle, stray and steps must be finite and >= 0");
        }
        match self.stripe_model {
            StripeModel::Distance if self.stripe_width_px.hypot(self.blur_px) < 0.3 => {
                return im("stripe width and blur together must give a sigma >= 0.3 px");
            }
            StripeModel::Psf if self.blur_px < 0.3 => {
                return im("the PSF model needs a blur sigma >= 0.3 px");
            }
            StripeModel::Psf if self.sheet_mm > 1.0 => {
                return im("the laser sheet's sigma must be <= 1 mm");
            }
            _ => {}
        }
        if !(1e-4..=0.1).contains(&self.sample_step_mm) || self.truth_step_mm < self.sample_step_mm
        {
            return im("sample step must be within 1e-4..0.1 mm and <= the truth step");
        }
        if self.speckle_grain_px > 16 {
            return im("speckle grain must be <= 16 px");
        }
        Ok(t)
    }

    /// Prism radius (mm) actually used.
    pub fn prism_radius(&self) -> f64 {
        self.prism_radius_mm.unwrap_or_else(|| {
            let t = self.thread();
            match t {
                Ok(t) => t.crest_envelope(0.0) - 2.0,
                Err(_) => 0.0,
            }
        })
    }
}
