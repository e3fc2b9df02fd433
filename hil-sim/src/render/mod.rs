//! The synthetic camera: backlit silhouettes of external threads with exact ground
//! truth (issue 3, item 4; DESIGN.md "The external-thread pipeline").
//!
//! ```text
//!  ThreadParams ──► Profile (world mm, exact outline: segments + root fillet arcs)
//!      + View ──► HelixOutline (telecentric / pinhole: the helicoid's seen outline)
//!  CameraParams ──► Homography H (world mm -> px)            ┐
//!  Contamination + seed ──► dust / filings / oil / particles  ├─► RowRenderer ─► rows (u8)
//!                                                             ┘        │
//!                                                  Truth (JSON) ◄──────┘
//! ```
//!
//! # Pixel convention (the firmware and the host use the same one)
//!
//! **The centre of pixel column `i`, row `j` has pixel coordinates `(x, y) = (i, j)`**:
//! integer coordinates at pixel centres, x to the right, y down. The image therefore
//! covers `-0.5 <= x < width - 0.5`, `-0.5 <= y < height - 0.5`. Every pixel
//! coordinate in the truth file (apexes, flank end points, ...) uses this convention;
//! the intensity of pixel `(i, j)` is the scene sampled (after blur) at exactly that
//! point. There is no pixel-area integration: the blur PSF is the whole optical and
//! pixel response.
//!
//! # World frame and homography
//!
//! World coordinates are mm in the object plane; the thread axis is world x, world y is
//! radial (see [`profile`] for the profile). `H` maps world to pixels as in the seed's
//! Eq. (1), `s [u v 1]^T = H [X Y 1]^T`, and is built as
//! `H = T(centre) · P(g) · R(axis angle) · diag(1/s) · F(tilt)`, see
//! [`CameraParams::homography`]. With axis angle 0, world +x is image +x and world +y
//! is image *up* (so the "upper" profile is at the top of the image).
//!
//! # The 3-D thread (issue 17)
//!
//! [`CameraParams::view`] says how the camera sees the thread (see [`view`] for the
//! exact definitions, [`helix`] for the outline):
//!
//! - `flat`: the world plane holds the axial section as a plane object (the flat
//!   profile of [`profile`]); this is the renderer as it was, bit for bit.
//! - `telecentric` (default) and `pinhole`: the thread is the 3-D helicoid
//!   `rho <= r(x - phase - hand (L / 2 pi) theta)` around the world x axis, with the
//!   world plane as its axial section `z = 0` (z toward the camera). The world point
//!   `w = H^-1 p` of a pixel is where the pixel's ray meets that plane (the "plate
//!   plane"); the pixel is inside the silhouette iff its ray touches the solid, i.e.
//!   `Y_low(X) <= Y <= Y_up(X)` for the exact outline seen in the plate plane. The
//!   outline is precomputed over the visible X range as adaptive polylines (error
//!   below 0.0004 px) and the blur uses the exact distance to them, converted to px
//!   with the local Jacobian as below. For `pinhole`, `H = K [r1 r2 t]` of the
//!   physical camera at `camera_distance_mm` and `camera_tilt_deg`
//!   ([`CameraParams::homography`]); for `telecentric` `H` is the formula below and
//!   `tilt_deg` also tilts the view direction. End faces are drawn in the plate plane
//!   (see [`helix`]). Contaminants stay plane objects in the plate plane, placed on the
//!   axial section's crests and flanks.
//!
//! With a lens ([`CameraParams::lens`], see [`lens`]) `H` maps world mm to
//! *undistorted* pixels: each sensor pixel centre is first undistorted (Newton on the
//! Brown model), then mapped by `H^-1`; blur distances and the skip bound use the
//! Jacobian of the whole chain, and the truth's `_px` points are sensor (distorted)
//! pixels. Without a lens the renderer is bit for bit what it was.
//!
//! # Image formation
//!
//! Backlight: transmittance `T = 1` in the background, `0` in the rod. The grey level
//! of a pixel is `obj + (bg(x, y) - obj) * T_blurred`, plus seeded Gaussian noise,
//! rounded and clamped to 0..=255, where `bg(x, y)` is the vignetted background level.
//!
//! Gaussian blur is rendered from the signed distance `d` (px, positive outside) of the
//! pixel centre to the silhouette outline: `T_blurred = Phi(d / sigma)`, i.e.
//! `I = bg + (obj - bg) Phi(-d / sigma)`. This is the exact convolution of a Gaussian
//! PSF with a straight edge; near corners (crest corners, root fillets, contaminant
//! tips) it is an approximation of the true convolution (it keeps the 50 % level on
//! the true outline everywhere, and rounds a convex corner slightly less than a true
//! blur would). The distance is evaluated **in the world plane** at the back-projected
//! pixel centre (exact distance to the segments and arcs of the outline) and converted
//! to pixels with the local Jacobian of `H^-1` along the outline normal
//! (`d_px = d_mm / |J^T n|`): exact for straight edges under an affine `H`, first
//! order in the perspective terms otherwise (the relative error is about
//! `|g| · d_px`, below 1e-4 for the tilts used here). Contaminants multiply `T` by
//! their own blurred transmittance `1 - opacity · Phi(-d_c / sigma_c)`.
//!
//! That is [`BlurModel::Distance`], the default. [`BlurModel::Psf`]
//! (`--blur-model psf`) replaces `Phi(d / sigma)` by the true 2-D convolution of the
//! rod's hard transmittance with the isotropic Gaussian PSF of sigma `blur_px` in the
//! image plane, at the pixel centre (still point-sampled: the PSF is the whole optical
//! and pixel response). In polar form about the pixel centre the radial integral is
//! exact,
//! `I(p) = (1/2pi) ∫ dθ [T(p) + Σ_k ΔT_k exp(-r_k^2 / 2 sigma^2)]` over the outline
//! crossings `r_k` of the ray at angle θ (derivation and the numerics in [`psf`]), so
//! only the angular integral is numerical. The crossings are found on the very outline
//! the distance model and `classify` use (flat profile, 3-D outline polylines, through
//! the perspective and the lens): sphere tracing with the renderer's distance bound
//! (the classify bound, and below half a pixel the exact nearest distance, each divided
//! by the largest mm-per-px of the local Jacobian times [`PSF_JACOBIAN_MARGIN`]) and
//! regula falsi on the inside test. Where the support disc of radius
//! `BLUR_SUPPORT_SIGMAS sigma` meets no outline, or only one straight piece of it
//! (flat profile: exactly one primitive within reach and it is a segment; 3-D outline:
//! one polyline within [`PSF_STRAIGHT_TOL_PX`] of the tangent line), `Phi(d / sigma)`
//! is the exact convolution and is used as is: those pixels are bit-identical to the
//! distance model. The difference is the point of the model: near a fine thread's
//! root the bright gap is darker and the 50 % level moves into it (M12 x 1.75 at
//! 0.036 mm/px, blur 1.5 px, flat view: up to 0.027 of the contrast, 5.7 grey levels,
//! at the root; the root's 50 % level moves 0.10 px outward, the crest's 0.034 px
//! inward; at a 120 deg crest corner's apex the true blur is 2/3 where the distance
//! model gives 1/2, 35 levels). Measured accuracy: the integrator meets the closed
//! forms (half-plane, right-angle corner, wedge at its apex, strip, disc) to 1.5e-7
//! with the renderer's tolerance [`psf::PSF_TOLERANCE`] = 1e-6, and the rendered value
//! a brute-force 2-D quadrature of the Gaussian times the renderer's inside test to
//! 5e-5 of the contrast (flat, telecentric, lens with perspective; the brute force's
//! own error at its 0.02 px rows is of that order). The 3-D outline's fast path agrees
//! with the full integral to 6e-7 on the default scene.
//! Contaminants keep their own multiplicative model above (their `Phi(-d_c /
//! sigma_c)` is not convolved with the rod's outline). The distance model's frames are
//! unchanged bit for bit (the field is not even written to scene and truth files when
//! it is the default); a `psf` scene's truth records `"blur_model": "psf"` in its
//! `scene.camera`.
//!
//! Only pixels whose world point may lie within `6 sigma + 1` px of the outline
//! evaluate the distance: a Lipschitz bound on the profile height gives a lower bound
//! of the distance in a few flops, and the pixels of the row that the bound proves far
//! from the outline are filled as plain background or object level without further
//! geometry.

pub mod contamination;
pub mod geometry;
pub mod helix;
pub mod lens;
pub mod pin;
pub mod profile;
pub mod psf;
mod row_renderer;
pub mod target;
pub mod target_camera;
pub mod truth;
pub mod view;

use serde::{Deserialize, Serialize};

pub use contamination::{Contaminant, ContaminantKind, Contamination};
pub use geometry::{Homography, V2, normal_cdf};
pub use lens::{CameraMap, Lens};
pub use profile::{Hand, ThreadParams};
pub use truth::{ProfileSide, ToothTruth, Truth};
pub use view::View;

use helix::{Helix, HelixOutline};
use profile::Profile;
pub use row_renderer::RowRenderer;

/// Default sensor width (px): the seed's camera, Table 2.
pub const DEFAULT_WIDTH: u32 = 5480;
/// Default sensor height (px): the seed's camera, Table 2.
pub const DEFAULT_HEIGHT: u32 = 3648;
/// Default object-side pixel size (mm/px): 2.4 um pixels behind a 0.202x telecentric
/// lens (seed Table 2) give 0.01188 mm/px; we use 0.0119.
pub const DEFAULT_MM_PER_PX: f64 = 0.0119;
/// The blur is evaluated within this many sigmas of an outline (Phi(-6) = 1e-9).
pub const BLUR_SUPPORT_SIGMAS: f64 = 6.0;
/// [`BlurModel::Psf`]: margin on the local mm-per-px (largest singular value of the
/// pixel -> world Jacobian at the pixel) for its variation over the blur support, so
/// that world distances divided by it bound pixel distances from below.
pub const PSF_JACOBIAN_MARGIN: f64 = 1.02;
/// [`BlurModel::Psf`] on the 3-D outline (polylines): the fast path `Phi(d / sigma)`
/// is taken where the outline within the support deviates from the nearest point's
/// tangent line by at most this (px), a quarter of the polylines' own error from the
/// exact outline (0.0004 px). The blurred value then errs by at most
/// `tol / (sigma sqrt(2 pi))` = 4e-5 / sigma whatever the shape of the deviation, and
/// by about `0.4 tol sigma / R^2` = 1e-6 / sigma for a smoothly curved flank
/// (curvature `2 tol / R^2` over the support radius `R = 6 sigma`).
pub const PSF_STRAIGHT_TOL_PX: f64 = 1e-4;
/// [`BlurModel::Psf`]: the sphere tracing uses the cheap classify lower bound of the
/// distance, and the exact distance to the outline only where that bound is below
/// this (px).
pub const PSF_EXACT_BELOW_PX: f64 = 0.5;

/// How the renderer blurs the rod's silhouette (module doc, "Image formation").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BlurModel {
    /// `Phi(d / sigma)` of the signed distance `d` to the outline: the exact blur of a
    /// straight edge (the default; every frame as it was).
    #[default]
    Distance,
    /// The outline's transmittance convolved with the isotropic Gaussian PSF of sigma
    /// `blur_px` in the image plane, at the pixel centre ([`psf`]).
    Psf,
}

impl BlurModel {
    /// `"distance"` or `"psf"`.
    pub fn name(self) -> &'static str {
        match self {
            BlurModel::Distance => "distance",
            BlurModel::Psf => "psf",
        }
    }
    fn is_distance(&self) -> bool {
        *self == BlurModel::Distance
    }
}

/// Why a scene cannot be rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// The thread parameters do not describe a profile.
    #[error("invalid thread parameters: {0}")]
    Thread(String),
    /// The camera parameters are out of range.
    #[error("invalid camera parameters: {0}")]
    Camera(String),
    /// The contamination parameters are out of range.
    #[error("invalid contamination parameters: {0}")]
    Contamination(String),
}

/// The camera: sensor, world -> pixel mapping, optics and sensor noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraParams {
    /// Image width (px). Default 5480.
    pub width: u32,
    /// Image height (px). Default 3648.
    pub height: u32,
    /// Object-side pixel size at the world origin (mm/px). Default 0.0119.
    pub mm_per_px: f64,
    /// Angle of the thread axis (world +x) in the image, degrees, counter-clockwise as
    /// seen on screen (from image +x towards image -y). 0: horizontal; 90: vertical,
    /// world +x pointing up. Default 0.
    pub axis_angle_deg: f64,
    /// Pixel position of the world origin (a point on the thread axis);
    /// `None`: the image centre `((width-1)/2, (height-1)/2)`.
    pub centre_px: Option<[f64; 2]>,
    /// Tilt of the object plane (deg) `[about world x, about world y]`, modelled as the
    /// foreshortening of a telecentric view: world y lengths scale by `cos(tilt[0])`,
    /// world x lengths by `cos(tilt[1])`. Default `[0, 0]`.
    pub tilt_deg: [f64; 2],
    /// Perspective coefficients `g` (1/px) about the image centre point `centre_px`:
    /// a centred pixel offset `q` becomes `q / (1 + g . q)`. Default `[0, 0]`
    /// (telecentric). `1e-6` bends about 3 px at the image edge.
    pub perspective: [f64; 2],
    /// Gaussian blur sigma (px, at the image). 0: point-sampled hard edges. Default 1.0.
    pub blur_px: f64,
    /// How the rod's outline is blurred: `distance` (default, `Phi(d / sigma)`) or
    /// `psf` (the 2-D convolution with the Gaussian PSF, [`psf`]). Not written when it
    /// is the default, so existing scene and truth files stay as they were.
    #[serde(skip_serializing_if = "BlurModel::is_distance")]
    pub blur_model: BlurModel,
    /// Standard deviation of the additive Gaussian noise (grey levels). Default 1.0.
    pub noise: f64,
    /// Shot noise: variance per grey level of the pixel's expected level (grey
    /// levels^2 per grey level; a sensor at `1 / shot` electrons per grey level), on
    /// top of `noise`: the pixel's Gaussian then has the variance `noise^2 + shot v`.
    /// Default 0 (none; not written then, so existing scene and truth files stay as
    /// they were).
    #[serde(skip_serializing_if = "is_zero")]
    pub shot: f64,
    /// Vignetting: relative drop of the background level at the image corners
    /// (quadratic in the distance from the image centre). Default 0.08.
    pub vignetting: f64,
    /// Backlight level at the image centre (grey levels). Default 230.
    pub background: f64,
    /// Level of the rod's shadow (grey levels). Default 20.
    pub object: f64,
    /// Lens distortion (see [`lens`]): each sensor pixel is undistorted through this
    /// camera matrix and Brown model before the homography maps it to the world, so
    /// the homography maps world mm to *undistorted* pixels. `None` (the default): no
    /// distortion, and the frame is exactly what it was without this field.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lens: Option<Lens>,
    /// How the camera sees the thread (see [`view`]): `flat` (the axial section as a
    /// plane object, the old model), `telecentric` (default) or `pinhole`.
    pub view: View,
    /// Pinhole view: distance `D` of the camera centre from the world origin (a point
    /// on the thread axis), mm. Default 300. Ignored by the other views.
    pub camera_distance_mm: f64,
    /// Pinhole view: camera tilt `[AX, AY]` (deg): the centre is
    /// `Ry(AY) Rx(AX) (0, 0, D)`. Default `[0, 0]`. Ignored by the other views.
    pub camera_tilt_deg: [f64; 2],
}

/// Largest [`CameraParams::shot`]: 10 grey levels^2 per grey level (0.1 electrons
/// per grey level) is far noisier than any sensor a gauge would use.
pub const MAX_SHOT: f64 = 10.0;

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Default for CameraParams {
    fn default() -> Self {
        Self {
            width: DEFAULT_WIDTH,
            height: DEFAULT_HEIGHT,
            mm_per_px: DEFAULT_MM_PER_PX,
            axis_angle_deg: 0.0,
            centre_px: None,
            tilt_deg: [0.0, 0.0],
            perspective: [0.0, 0.0],
            blur_px: 1.0,
            blur_model: BlurModel::Distance,
            noise: 1.0,
            shot: 0.0,
            vignetting: 0.08,
            background: 230.0,
            object: 20.0,
            lens: None,
            view: View::Telecentric,
            camera_distance_mm: view::DEFAULT_CAMERA_DISTANCE_MM,
            camera_tilt_deg: [0.0, 0.0],
        }
    }
}

impl CameraParams {
    /// Check ranges.
    pub fn validate(&self) -> Result<(), SceneError> {
        let bad = |w: &str| Err(SceneError::Camera(w.to_string()));
        if self.width == 0 || self.height == 0 || self.width > 65_535 || self.height > 65_535 {
            return bad("width and height must be within 1..=65535");
        }
        let nums = [
            self.mm_per_px,
            self.axis_angle_deg,
            self.tilt_deg[0],
            self.tilt_deg[1],
            self.perspective[0],
            self.perspective[1],
            self.blur_px,
            self.noise,
            self.vignetting,
            self.background,
            self.object,
        ];
        if nums.iter().any(|v| !v.is_finite())
            || self
                .centre_px
                .is_some_and(|c| !c.iter().all(|v| v.is_finite()))
        {
            return bad("all camera parameters must be finite numbers");
        }
        if self.mm_per_px <= 0.0 {
            return bad("mm per px must be > 0");
        }
        if self.tilt_deg.iter().any(|t| t.abs() >= 80.0) {
            return bad("tilts must be within +-80 degrees");
        }
        if self.blur_px < 0.0 || self.noise < 0.0 {
            return bad("blur and noise must be >= 0");
        }
        if !(self.shot.is_finite() && (0.0..=MAX_SHOT).contains(&self.shot)) {
            return bad("shot noise must be within 0..=10 grey levels^2 per grey level");
        }
        if !(0.0..1.0).contains(&self.vignetting) {
            return bad("vignetting must be within 0..1");
        }
        if !(0.0..=255.0).contains(&self.background) || !(0.0..=255.0).contains(&self.object) {
            return bad("background and object levels must be within 0..=255");
        }
        // The perspective denominator must stay positive over the whole image.
        let c = self.centre();
        for (x, y) in [
            (0.0, 0.0),
            (self.width as f64, 0.0),
            (0.0, self.height as f64),
            (self.width as f64, self.height as f64),
        ] {
            let q = V2::new(x - 0.5 - c.x, y - 0.5 - c.y);
            if 1.0 - (self.perspective[0] * q.x + self.perspective[1] * q.y) <= 0.1 {
                return bad("perspective too strong: the horizon is in the image");
            }
        }
        if let Some(l) = &self.lens {
            l.validate_on(self.width, self.height)?;
        }
        view::validate(self)
    }

    /// Pixel position of the world origin.
    pub fn centre(&self) -> V2 {
        match self.centre_px {
            Some([x, y]) => V2::new(x, y),
            None => V2::new(
                0.5 * (self.width as f64 - 1.0),
                0.5 * (self.height as f64 - 1.0),
            ),
        }
    }

    /// The world (mm) -> pixel homography:
    /// `H = T(centre) · P(g) · R(axis) · diag(1/s) · F(tilt)` where `F` foreshortens
    /// (`diag(cos tilt[1], cos tilt[0])`), `R` turns world +x to the screen direction
    /// `(cos a, -sin a)` and world +y to `(-sin a, -cos a)` (y up on screen), and
    /// `P(g) = [[1,0,0],[0,1,0],[g1,g2,1]]` acts on centred pixel coordinates.
    /// `None` if the parameters are degenerate.
    ///
    /// With [`View::Pinhole`]: `H = K [r1 r2 t]` of the pinhole camera (see [`view`]).
    pub fn homography(&self) -> Option<Homography> {
        if self.view == View::Pinhole {
            let c = self.camera_centre();
            let r = view::pinhole_rotation(c, self.axis_angle_deg);
            return view::pinhole_homography(self.pinhole_camera_matrix(), c, r);
        }
        let a = self.axis_angle_deg.to_radians();
        let (sa, ca) = a.sin_cos();
        let k = 1.0 / self.mm_per_px;
        let fx = self.tilt_deg[1].to_radians().cos();
        let fy = self.tilt_deg[0].to_radians().cos();
        let m = [[ca * k * fx, -sa * k * fy], [-sa * k * fx, -ca * k * fy]];
        let [g1, g2] = self.perspective;
        let c = self.centre();
        // P(g) · [[M, 0], [0, 1]] = [[M, 0], [g^T M, 1]], then T(c) adds c * row 3.
        let r3 = [
            g1 * m[0][0] + g2 * m[1][0],
            g1 * m[0][1] + g2 * m[1][1],
            1.0,
        ];
        let h = [
            [m[0][0] + c.x * r3[0], m[0][1] + c.x * r3[1], c.x],
            [m[1][0] + c.y * r3[0], m[1][1] + c.y * r3[1], c.y],
            r3,
        ];
        Homography::from_matrix(h)
    }
}

impl CameraParams {
    /// The pinhole camera matrix K, row-major: the lens's when there is one, else
    /// `f = D / mm_per_px` with the principal point at [`CameraParams::centre`].
    pub fn pinhole_camera_matrix(&self) -> [f64; 9] {
        match &self.lens {
            Some(l) => l.camera_matrix(),
            None => {
                let f = self.camera_distance_mm / self.mm_per_px;
                let c = self.centre();
                [f, 0.0, c.x, 0.0, f, c.y, 0.0, 0.0, 1.0]
            }
        }
    }

    /// The pinhole camera centre (world mm), `Ry(AY) Rx(AX) (0, 0, D)`.
    pub fn camera_centre(&self) -> [f64; 3] {
        view::pinhole_centre(self.camera_distance_mm, self.camera_tilt_deg)
    }

    /// The telecentric view direction (unit, toward the camera) for `tilt_deg`.
    pub fn view_direction(&self) -> Option<[f64; 3]> {
        view::telecentric_direction(self.tilt_deg)
    }

    /// The projection of the 3-D thread, `None` for the flat view.
    pub(crate) fn projection(&self) -> Option<view::Proj> {
        match self.view {
            View::Flat => None,
            View::Telecentric => self.view_direction().map(|v| view::Proj::Tele { v }),
            View::Pinhole => Some(view::Proj::Pin {
                c: self.camera_centre(),
            }),
        }
    }
}

/// Everything that determines a frame: thread, camera, contamination and the seed.
/// Rendering is a pure function of the `Scene`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Scene {
    /// The thread.
    pub thread: ThreadParams,
    /// The camera.
    pub camera: CameraParams,
    /// The contamination (none by default).
    pub contamination: Contamination,
    /// Seed of the noise and of the contamination placement. The noise of pixel
    /// `(i, j)` is a pure function of `(seed, i, j)`, so rows can be rendered in any
    /// order.
    pub seed: u64,
}

/// Render a full frame and its truth. For large frames prefer [`RowRenderer`] if the
/// frame is consumed row by row.
pub fn render(scene: &Scene) -> Result<(image::GrayImage, Truth), SceneError> {
    let r = RowRenderer::new(scene)?;
    let (w, h) = (r.width() as usize, r.height() as usize);
    let mut buf = vec![0u8; w * h];
    for (y, row) in buf.chunks_exact_mut(w).enumerate() {
        r.render_row(y as u32, row);
    }
    let img = image::GrayImage::from_raw(w as u32, h as u32, buf)
        .ok_or_else(|| SceneError::Camera("image buffer size mismatch".into()))?;
    Ok((img, r.truth.clone()))
}

/// SplitMix64 finaliser: a strong 64-bit mix, used as a counter-based generator.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn noise_key(seed: u64) -> u64 {
    splitmix(seed ^ 0x6E6F_6973_655F_6B65)
}

/// Two standard normal deviates for the pixels `(2 i2, j)` and `(2 i2 + 1, j)`:
/// Box-Muller on two 32-bit uniforms from a counter-based hash of `(key, i2, j)`, so
/// any row can be rendered independently. (Tails are exact to 6.6 sigma.)
fn gaussian_pair(key: u64, i2: u32, j: u32) -> [f64; 2] {
    let c = splitmix(key ^ (((j as u64) << 32) | i2 as u64));
    let u1 = ((c >> 32) as f64 + 0.5) * (1.0 / 4_294_967_296.0);
    let u2 = (c & 0xFFFF_FFFF) as f64 * (1.0 / 4_294_967_296.0);
    let r = (-2.0 * u1.ln()).sqrt();
    let (s, co) = (std::f64::consts::TAU * u2).sin_cos();
    [r * co, r * s]
}

#[cfg(test)]
mod helix_tests;
#[cfg(test)]
mod psf_tests;
#[cfg(test)]
mod tests;
