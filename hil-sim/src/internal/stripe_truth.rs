//! The truth file of an internal-thread frame (`threadcam-sim render-internal`): the
//! rig as a perfect calibration would give it and, per prism side, the stripe's centre
//! line with each sample's real 3-D point, virtual (mirror) point and pixel. Lengths
//! in mm (the seed's world frame, [`super::geometry`]), pixels in the house convention.

use serde::{Deserialize, Serialize};

use super::InternalScene;
use super::thread::Feature;

/// One traced centre-line point (truth).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StripePoint {
    /// Real 3D point on the thread surface (mm).
    pub real_mm: [f64; 3],
    /// Its mirror image (where the camera sees it, mm).
    pub virtual_mm: [f64; 3],
    /// Pixel of the stripe centre (house pixel convention); NaN if behind the camera.
    pub px: [f64; 2],
    /// Thread-form feature of the point.
    pub feature: Feature,
    /// The laser reaches the point.
    pub lit: bool,
    /// The camera sees the point through the prism, on the image.
    pub visible: bool,
}

/// A crest or root bisector in a side's meridian.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Apex {
    /// Axial position (mm).
    pub z_mm: f64,
    /// Radius (mm).
    pub radius_mm: f64,
    /// Pixel (NaN if behind the camera).
    pub px: [f64; 2],
    /// Lit and visible.
    pub visible: bool,
}

/// Truth of one side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideTruth {
    /// "left" or "right".
    pub name: String,
    /// "I1" or "I2".
    pub mirror: String,
    /// Meridian angle theta (deg) of the side.
    pub theta_deg: f64,
    /// Centre-line points every `truth_step_mm`, from deep (-z) to the top edge.
    pub points: Vec<StripePoint>,
    /// Crest bisectors (tooth tips) in the traced range.
    pub crests: Vec<Apex>,
    /// Root bisectors in the traced range.
    pub roots: Vec<Apex>,
}

/// A mirror's truth: plane `n . x = d` and the matrix of seed Eq. (8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MirrorTruth {
    /// "I1" or "I2".
    pub name: String,
    /// Unit normal (outward).
    pub n: [f64; 3],
    /// Offset d.
    pub d: f64,
    /// Row-major 4x4 `[I - 2nn^T, 2dn; 0, 1]`.
    pub matrix: [[f64; 4]; 4],
}

/// The rig of a rendered frame, world frame: what a perfect calibration would give.
/// Flattened into the truth files of `render-internal` and `render-internal-step`:
/// its keys are those the host's `InternalRig::from_truth_json_str` reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RigTruth {
    /// Intrinsic matrix K (row-major).
    pub camera_k: [[f64; 3]; 3],
    /// World-to-camera rotation R (row-major).
    pub camera_r: [[f64; 3]; 3],
    /// Translation t (`x_cam = R x + t`).
    pub camera_t: [f64; 3],
    /// Lens distortion `[k1, k2, p1, p2, k3]` (as the calibration file stores it).
    pub camera_distortion: [f64; 5],
    /// Optical centre O_c (mm).
    pub camera_centre_mm: [f64; 3],
    /// Laser centre O_e (mm).
    pub laser_origin_mm: [f64; 3],
    /// The emitted fan's plane, `n . x = d`.
    pub laser_plane: ([f64; 3], f64),
    /// The two mirrors.
    pub mirrors: Vec<MirrorTruth>,
}

/// The truth file of an internal-thread frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InternalTruth {
    /// The scene rendered.
    pub scene: InternalScene,
    /// Image width (px).
    pub image_width: u32,
    /// Image height (px).
    pub image_height: u32,
    /// Pitch (mm), axial.
    pub pitch_mm: f64,
    /// Taper: change of diameter per length (mm/m).
    pub taper_mm_per_m: f64,
    /// Tooth height (mm): radial distance of the crest and root envelopes.
    pub tooth_height_mm: f64,
    /// Sharp-V height H (mm).
    pub sharp_height_mm: f64,
    /// Crest arc radius (mm).
    pub crest_radius_mm: f64,
    /// Root arc radius (mm).
    pub root_radius_mm: f64,
    /// Pitch radius at z = 0 (mm), the seed's r.
    pub pitch_radius_mm: f64,
    /// Prism clip radius (mm).
    pub prism_radius_mm: f64,
    /// The rig (its keys at the top level of the JSON). Its `laser_plane` is `X = 0`:
    /// each face maps it onto itself in this rig, so it is also the reflected plane,
    /// the seed's RSLP.
    #[serde(flatten)]
    pub rig: RigTruth,
    /// Per side: profile and per-point truth.
    pub sides: Vec<SideTruth>,
    /// Number of visible truth points over both sides.
    pub visible_points: usize,
}

impl InternalTruth {
    /// Pretty JSON.
    pub fn to_json(&self) -> serde_json::Result<String> {
        serde_json::to_string_pretty(self)
    }
}
