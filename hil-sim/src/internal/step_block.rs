//! The seed's accuracy check (seed 001 sec. 5.2, Fig. 11): a ceramic step block in
//! the internal rig, the reflected laser fan drawing a stripe across its steps, seen
//! through the same prism face (`threadcam-sim render-internal-step`).
//!
//! ```text
//!  StepScene ─► Rig (render.rs: camera with distortion, laser O_e, fan gamma, I1, I2)
//!      │     ─► StepBlock: 3 boxes (lower, middle, upper), placed by StepPlacement
//!      ▼        in front of face I1 (or I2), step tops parallel to the face
//!  lit plane M_k(fan) ∩ every box face ─► segments, sampled every sample_step_mm
//!      │  exposed?  not inside the neighbour box (the shared faces are inner)
//!      │  lit?      O_e -> face (inside gamma/2, on the prism) -> P, no box in the way
//!      │  seen?     P -> face (on the prism) -> O_c, no box in the way, in the image
//!      ▼
//!  P_real ──mirror──► P_virtual ──K[R t], distortion──► (u, v)   (seed Eq. 8, Eq. 1)
//!      ▼
//!  render.rs form_image: Gaussian stripe, blur, speckle, ghost, noise ─► u8 image
//!      └──────────────────────────────────────────────► StepTruth (JSON)
//! ```
//!
//! Units: mm and degrees in the seed's world frame ([`super::geometry`]: origin on the
//! prism's top edge, `Z` the laser axis); camera frame `X_c = R X_w + t` (mm); pixels in
//! the house convention (pixel centre = integer coordinate); grey levels 0..=255.
//!
//! # The block (seed 5.2: "three steps, each step being 20 mm long and 50 mm wide ...
//! the step surface of the block is placed parallel to the reflective surface, and the
//! height (10 mm) between the middle and the lower steps is selected as the standard")
//!
//! Block coordinates `(a, b, c)`: `a` along the steps (3 x 20 mm), `b` across (50 mm),
//! `c` the height, out of the step tops. Step `k` is the box `a in [A_k, A_k+1]`,
//! `b in [-25, 25]`, `c in [0, top_k]`: `top_lower = base_mm` (10), `top_middle =
//! top_lower + middle_lower_mm` (10, the seed's standard), `top_upper = top_middle +
//! upper_middle_mm`. The seed does not give the upper step; **it is 5 mm above the
//! middle one here**, so that the two heights differ and a mislabelled pair shows.
//!
//! Placement (unrotated): `c` is the face's inward normal (the step tops face the
//! mirror), `b` is world `X` (the 50 mm width across the laser plane), `a` runs in
//! the face and in the laser plane away from the prism's top edge. The lower step is
//! nearest the edge and the block rises towards the mirror step by step away from it
//! (lower `standoff_mm` from the face, middle 10 mm nearer, upper 5 mm nearer still).
//! In this order the reflected fan, which travels away from the edge and away from
//! the face, and the camera's line of sight through the face (about the same
//! direction) see every step top whole and the risers too; the other order would put
//! 5-15 mm of each lower step into the shadow of the riser before it. The anchor, the
//! near end of the lower step's top at mid-width, is at `along_mm` from the edge
//! along the face, `standoff_mm` off it, `across_mm` in `X`; `tilt_deg` (about `b`:
//! the step normals stay in the laser plane), `roll_deg` (about `a`: tips them out of
//! it) and `yaw_deg` (about `c`) turn the block about the anchor. With the seed's
//! structural constants the stripe crosses the whole lower and middle steps and the
//! start of the upper one; the risers are lit and seen; the far end and the base are
//! not lit. `reverse` puts the upper step nearest the edge (anchor still the lower
//! step's near end): then each riser shadows the start of the next lower step.
//!
//! # Visibility (exact, no marching)
//!
//! A box face sample `P` is drawn when it is on the outside of the block (`P` moved
//! 1e-6 mm along the face's normal is in no box), the laser reaches it (the ray from
//! the laser's mirror image to `P` crosses face `k` on the prism within `gamma / 2` of
//! the axis, and neither `O_e -> mirror` nor `mirror -> P` meets a box: slab test), the
//! camera sees it (`O_c -> mirror -> P` on the prism, no box in the way) and its pixel
//! is on the image. The prism itself, the coupling and the other face are not in the
//! scene (the block replaces the coupling).
//!
//! # Image formation
//!
//! The same as `render-internal` ([`super::render`]'s `form_image`; under the PSF
//! model, `rig.stripe_model = "psf"`, an image-space band of sigma `stripe_width_px`
//! across each polyline convolved with the PSF of `blur_px`: the step block's stripes
//! are straight, where the two models agree). Distance model: a Gaussian stripe
//! of sigma `hypot(stripe_width_px, blur_px)` about the projected centre-line polyline
//! (distorted), multiplicative speckle, the mirror ghost, additive noise. Where two
//! surfaces meet (a riser and a step top), the drawn stripe is the union of both
//! polylines' profiles (the nearer one wins).

use image::GrayImage;
use nalgebra::{Matrix3, Rotation3, Unit};
use serde::{Deserialize, Serialize};

use super::calib::{MirrorName, PlaneTruth};
use super::geometry::{Mirror, Plane, V3};
use super::render::{Rig, RigTruth, Side, form_image};
use super::{InternalError, InternalScene};

/// Outward nudge of a face sample for the "exposed" test (mm).
pub const EXPOSED_EPS_MM: f64 = 1e-6;
/// Length kept free at a light path's surface end in the occlusion test (mm).
pub const PATH_END_EPS_MM: f64 = 1e-6;
/// Number of steps of the block.
pub const STEPS: usize = 3;
/// Salt of the noise key (so that a step frame and a thread frame of the same seed
/// carry different noise).
const NOISE_SALT: u64 = 0x7374_6570_626C_6F6B;

/// The ceramic step block (mm; seed 5.2, Fig. 11 a).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepBlock {
    /// Length of each step along the block, lower first (seed: 20 mm each).
    pub lengths_mm: [f64; STEPS],
    /// Width across the steps (seed: 50 mm).
    pub width_mm: f64,
    /// Height of the lower step's top above the base (10).
    pub base_mm: f64,
    /// Middle step above the lower one: the seed's 10 mm standard.
    pub middle_lower_mm: f64,
    /// Upper step above the middle one (not given by the seed; 5 mm here).
    pub upper_middle_mm: f64,
}

impl Default for StepBlock {
    fn default() -> Self {
        StepBlock {
            lengths_mm: [20.0; STEPS],
            width_mm: 50.0,
            base_mm: 10.0,
            middle_lower_mm: 10.0,
            upper_middle_mm: 5.0,
        }
    }
}

impl StepBlock {
    /// Top of step `k` above the base (`c`, mm).
    pub fn top(&self, k: usize) -> f64 {
        match k {
            0 => self.base_mm,
            1 => self.base_mm + self.middle_lower_mm,
            _ => self.base_mm + self.middle_lower_mm + self.upper_middle_mm,
        }
    }

    /// Start of step `k` along the block (`a`, mm); `k = 3`: the far end.
    pub fn start(&self, k: usize) -> f64 {
        self.lengths_mm.iter().take(k).sum()
    }
}

/// Where the block stands (mm, degrees; module doc, "Placement").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepPlacement {
    /// The prism face the block stands in front of.
    pub face: MirrorName,
    /// Distance of the lower step's top from the face, at the anchor.
    pub standoff_mm: f64,
    /// Distance of the anchor from the prism's top edge, along the face.
    pub along_mm: f64,
    /// World `X` of the anchor (across the laser plane).
    pub across_mm: f64,
    /// Rotation about the block's width axis (the step normals stay in the laser plane).
    pub tilt_deg: f64,
    /// Rotation about the block's length axis (tips the step normals out of the laser
    /// plane).
    pub roll_deg: f64,
    /// Rotation about the step normal.
    pub yaw_deg: f64,
    /// The other order: the upper step nearest the edge, the block falling away from
    /// the face step by step (its risers then shadow part of each lower step).
    pub reverse: bool,
}

impl Default for StepPlacement {
    fn default() -> Self {
        StepPlacement {
            face: MirrorName::I1,
            standoff_mm: 30.0,
            along_mm: 30.0,
            across_mm: 0.0,
            tilt_deg: 0.0,
            roll_deg: 0.0,
            yaw_deg: 0.0,
            reverse: false,
        }
    }
}

/// A step-block frame: the rig and image model of `render-internal` (its thread is not
/// drawn; the coupling only sets the default prism radius), the block and its pose.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepScene {
    /// Camera (with lens distortion), laser, prism, stripe image model, noise seed.
    pub rig: InternalScene,
    /// The block.
    pub block: StepBlock,
    /// Its pose.
    pub placement: StepPlacement,
}

/// Which surface of the block a stripe point lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Surface {
    /// Top of the lower step.
    Lower,
    /// Top of the middle step (the seed's standard: 10 mm above the lower one).
    Middle,
    /// Top of the upper step.
    Upper,
    /// A riser between two steps (`0`: lower-middle, `1`: middle-upper).
    Riser(u8),
    /// Any other face (block ends, sides, base).
    Other,
}

/// One traced stripe centre-line point (truth).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepPoint {
    /// The surface.
    pub surface: Surface,
    /// Real 3D point on the block, world (mm).
    pub real_mm: [f64; 3],
    /// The same, camera frame (mm).
    pub real_camera_mm: [f64; 3],
    /// Its mirror image in the face (where the camera sees it), world (mm).
    pub virtual_mm: [f64; 3],
    /// Pixel of the stripe centre (distorted; NaN behind the camera).
    pub px: [f64; 2],
    /// The laser reaches it.
    pub lit: bool,
    /// Lit, seen through the face, on the image.
    pub visible: bool,
}

/// A step top's plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepPlaneTruth {
    /// "lower", "middle" or "upper".
    pub name: String,
    /// Height above the block's base (mm).
    pub top_mm: f64,
    /// The plane, normal out of the step top (towards the face).
    pub plane: PlaneTruth,
    /// Visible truth points on it.
    pub visible_points: usize,
}

/// The truth file of a step-block frame. The rig keys (`camera_k`, `camera_r`,
/// `camera_t`, `camera_distortion`, `laser_plane`, `mirrors`, `image_width`,
/// `image_height`) are those of `render-internal`'s truth, so the host's
/// `InternalRig::from_truth_json_str` reads the rig from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepTruth {
    /// The scene rendered.
    pub scene: StepScene,
    /// Image width (px).
    pub image_width: u32,
    /// Image height (px).
    pub image_height: u32,
    /// The seed's standard: middle step above the lower one, plane to plane (mm).
    pub step_height_mm: f64,
    /// Upper step above the middle one (mm).
    pub upper_middle_mm: f64,
    /// Distance of the lower and middle stripe lines within the lit laser plane (mm):
    /// `step_height_mm / |n_step projected onto the lit plane|`, equal to the step
    /// height while the step normal lies in the laser plane (no roll).
    pub line_distance_mm: f64,
    /// Angle of the step normal out of the lit laser plane (deg).
    pub normal_out_of_plane_deg: f64,
    /// The mirror that shows the block.
    pub face: String,
    /// The rig (its keys at the top level of the JSON).
    #[serde(flatten)]
    pub rig: RigTruth,
    /// The fan reflected by the face (the plane the real stripe lies in), world and
    /// camera frame.
    pub lit_plane: PlaneTruth,
    /// The step tops, lower first.
    pub steps: Vec<StepPlaneTruth>,
    /// Centre-line points every `truth_step_mm` along each lit face segment.
    pub points: Vec<StepPoint>,
    /// Visible truth points.
    pub visible_points: usize,
}

impl StepTruth {
    /// Pretty JSON.
    pub fn to_json(&self) -> serde_json::Result<String> {
        serde_json::to_string_pretty(self)
    }
}

/// The block placed in the world: rotation (columns: the block's `a`, `b`, `c` axes)
/// and the world position of block coordinates `(0, 0, 0)`.
#[derive(Debug, Clone, Copy)]
struct Placed {
    r: Matrix3<f64>,
    o: V3,
    block: StepBlock,
    reverse: bool,
}

impl Placed {
    fn local(&self, p: &V3) -> V3 {
        self.r.transpose() * (p - self.o)
    }

    fn world(&self, q: &V3) -> V3 {
        self.r * q + self.o
    }

    /// Box `k`: min and max corner, block coordinates.
    fn bounds(&self, k: usize) -> (V3, V3) {
        let b = &self.block;
        let hw = 0.5 * b.width_mm;
        let (a0, a1) = if self.reverse {
            let total = b.start(STEPS);
            (total - b.start(k + 1), total - b.start(k))
        } else {
            (b.start(k), b.start(k + 1))
        };
        (V3::new(a0, -hw, 0.0), V3::new(a1, hw, b.top(k)))
    }

    /// Whether a world point is strictly inside a box.
    fn inside(&self, p: &V3) -> bool {
        let q = self.local(p);
        (0..STEPS).any(|k| {
            let (lo, hi) = self.bounds(k);
            (0..3).all(|i| q[i] > lo[i] && q[i] < hi[i])
        })
    }

    /// Whether the open segment `a -> b` (world) passes through a box (slab test).
    fn blocks(&self, a: &V3, b: &V3) -> bool {
        let (qa, qb) = (self.local(a), self.local(b));
        let d = qb - qa;
        (0..STEPS).any(|k| {
            let (lo, hi) = self.bounds(k);
            let (mut t0, mut t1) = (0.0f64, 1.0f64);
            for i in 0..3 {
                if d[i].abs() < 1e-15 {
                    if qa[i] <= lo[i] || qa[i] >= hi[i] {
                        return false;
                    }
                } else {
                    let (u, v) = ((lo[i] - qa[i]) / d[i], (hi[i] - qa[i]) / d[i]);
                    t0 = t0.max(u.min(v));
                    t1 = t1.min(u.max(v));
                }
            }
            t1 - t0 > 1e-12
        })
    }
}

fn rot(axis: V3, deg: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Unit::new_normalize(axis), deg.to_radians()).into_inner()
}

fn arr(v: &V3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn validate(s: &StepScene) -> Result<(), InternalError> {
    let b = &s.block;
    let p = &s.placement;
    let bad = |m: &str| Err(InternalError::Rig(format!("step block: {m}")));
    let dims = [
        b.lengths_mm[0],
        b.lengths_mm[1],
        b.lengths_mm[2],
        b.width_mm,
        b.base_mm,
        b.middle_lower_mm,
        b.upper_middle_mm,
    ];
    if dims
        .iter()
        .any(|v| !(v.is_finite() && *v > 0.0 && *v <= 500.0))
    {
        return bad("lengths, width, base and heights must be within 0..=500 mm (exclusive 0)");
    }
    let pose = [
        p.standoff_mm,
        p.along_mm,
        p.across_mm,
        p.tilt_deg,
        p.roll_deg,
        p.yaw_deg,
    ];
    if pose.iter().any(|v| !v.is_finite()) {
        return bad("the placement must be finite");
    }
    if [p.tilt_deg, p.roll_deg, p.yaw_deg]
        .iter()
        .any(|a| a.abs() > 30.0)
    {
        return bad("tilt, roll and yaw must be within -30..30 deg");
    }
    Ok(())
}

fn place(rig: &Rig, s: &StepScene) -> Result<(Placed, Side), InternalError> {
    let side = rig.sides[s.placement.face.index()];
    let n_f = side.mirror.plane.n;
    // In the face and in the laser plane, away from the top edge (z < 0).
    let mut e_a = n_f.cross(&V3::x()).normalize();
    if e_a.z > 0.0 {
        e_a = -e_a;
    }
    let e_c = -n_f;
    let e_b = e_c.cross(&e_a);
    let r0 = Matrix3::from_columns(&[e_a, e_b, e_c]);
    let p = &s.placement;
    let q = rot(V3::y(), p.tilt_deg) * rot(V3::x(), p.roll_deg) * rot(V3::z(), p.yaw_deg);
    let r = r0 * q;
    let anchor = e_a * p.along_mm + n_f * p.standoff_mm + V3::x() * p.across_mm;
    let a_anchor = if p.reverse {
        s.block.start(STEPS) - s.block.start(1)
    } else {
        0.0
    };
    let o = anchor - r * V3::new(a_anchor, 0.0, s.block.base_mm);
    let placed = Placed {
        r,
        o,
        block: s.block,
        reverse: p.reverse,
    };
    // Every corner in front of both prism faces (outside the prism wedge), and the
    // block clear of the camera and the laser.
    for k in 0..STEPS {
        let (lo, hi) = placed.bounds(k);
        for i in 0..8 {
            let c = V3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            let w = placed.world(&c);
            if side.mirror.plane.signed_distance(&w) <= 0.0 {
                return Err(InternalError::Rig(
                    "step block: the block reaches behind the prism face".into(),
                ));
            }
        }
    }
    if placed.inside(&rig.camera.centre) || placed.inside(&rig.laser) {
        return Err(InternalError::Rig(
            "step block: the block holds the camera or the laser".into(),
        ));
    }
    Ok((placed, side))
}

/// One box face: a corner and two edge vectors (world), its outward normal, surface.
struct Face {
    p0: V3,
    e1: V3,
    e2: V3,
    n: V3,
    surface: Surface,
}

fn faces(pl: &Placed) -> Vec<Face> {
    let mut out = Vec::new();
    for k in 0..STEPS {
        let (lo, hi) = pl.bounds(k);
        let d = hi - lo;
        for axis in 0..3 {
            for hi_side in [false, true] {
                let (i1, i2) = ((axis + 1) % 3, (axis + 2) % 3);
                let mut c0 = lo;
                if hi_side {
                    c0[axis] = hi[axis];
                }
                let mut e1 = V3::zeros();
                e1[i1] = d[i1];
                let mut e2 = V3::zeros();
                e2[i2] = d[i2];
                let mut n = V3::zeros();
                n[axis] = if hi_side { 1.0 } else { -1.0 };
                let surface = match (axis, hi_side) {
                    (2, true) => [Surface::Lower, Surface::Middle, Surface::Upper][k],
                    (0, false) if k > 0 && !pl.reverse => Surface::Riser(k as u8 - 1),
                    (0, true) if k > 0 && pl.reverse => Surface::Riser(k as u8 - 1),
                    _ => Surface::Other,
                };
                out.push(Face {
                    p0: pl.world(&c0),
                    e1: pl.r * e1,
                    e2: pl.r * e2,
                    n: pl.r * n,
                    surface,
                });
            }
        }
    }
    out
}

/// The segment where plane `pl` cuts the face (world end points), if any.
fn cut(face: &Face, pl: &Plane) -> Option<(V3, V3)> {
    let (a1, a2) = (pl.n.dot(&face.e1), pl.n.dot(&face.e2));
    let r = pl.d - pl.n.dot(&face.p0);
    // a1 s + a2 t = r on the unit square; solve for the coordinate with the larger
    // coefficient.
    let (swap, a, b) = if a2.abs() >= a1.abs() {
        (false, a1, a2)
    } else {
        (true, a2, a1)
    };
    if b.abs() < 1e-12 {
        return None;
    }
    // other = (r - a x) / b in [0, 1] for x in [0, 1].
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    if a.abs() < 1e-15 {
        let o = r / b;
        if !(0.0..=1.0).contains(&o) {
            return None;
        }
    } else {
        let (x0, x1) = (r / a, (r - b) / a);
        lo = lo.max(x0.min(x1));
        hi = hi.min(x0.max(x1));
        if hi < lo {
            return None;
        }
    }
    let at = |x: f64| {
        let o = (r - a * x) / b;
        let (s, t) = if swap { (o, x) } else { (x, o) };
        face.p0 + face.e1 * s + face.e2 * t
    };
    Some((at(lo), at(hi)))
}

/// The laser's path to `p` through face `side` (inside the fan, on the prism, no box in
/// the way).
fn lit(rig: &Rig, side: &Side, pl: &Placed, p: &V3, n_out: &V3) -> bool {
    let virt_src = side.mirror.reflect_point(&rig.laser);
    let d = p - virt_src;
    let Some(t) = side.mirror.plane.intersect(&virt_src, &d) else {
        return false;
    };
    if !(0.0..=1.0).contains(&t) {
        return false;
    }
    let m = virt_src + d * t;
    let inc = m - rig.laser;
    let angle = inc.y.abs().atan2(-inc.z);
    let arrive = p - m;
    let len = arrive.norm();
    angle <= rig.half_fan + 1e-12
        && rig.on_face(side, &m)
        && arrive.dot(n_out) < 0.0
        && len > PATH_END_EPS_MM
        && !pl.blocks(&rig.laser, &m)
        && !pl.blocks(&m, &(p - arrive * (PATH_END_EPS_MM / len)))
}

/// The camera's path to `p` through face `side`: the mirror point, if seen.
fn seen(rig: &Rig, side: &Side, pl: &Placed, p: &V3, n_out: &V3) -> Option<V3> {
    let pv = side.mirror.reflect_point(p);
    let o = rig.camera.centre;
    let d = pv - o;
    let t = side.mirror.plane.intersect(&o, &d)?;
    if !(0.0..=1.0).contains(&t) {
        return None;
    }
    let m = o + d * t;
    let back = m - p;
    let len = back.norm();
    (rig.on_face(side, &m)
        && back.dot(n_out) > 0.0
        && len > PATH_END_EPS_MM
        && !pl.blocks(&o, &m)
        && !pl.blocks(&(p + back * (PATH_END_EPS_MM / len)), &m))
    .then_some(m)
}

/// Renders a step-block frame and its truth.
pub fn render_step(s: &StepScene) -> Result<(GrayImage, StepTruth), InternalError> {
    validate(s)?;
    let rig = Rig::new(&s.rig)?;
    let (pl, side) = place(&rig, s)?;
    let cam = &rig.camera;
    let fan = Plane::through(rig.laser, V3::x());
    let lit_n = side.mirror.reflect_dir(&fan.n);
    let lit_plane = Plane {
        n: lit_n,
        d: lit_n.dot(&side.mirror.reflect_point(&rig.laser)),
    };
    let ghost_mirror = Mirror {
        plane: Plane {
            n: side.mirror.plane.n,
            d: side.mirror.plane.d + s.rig.stray_offset_mm,
        },
    };
    let step = s.rig.sample_step_mm;
    let every = ((s.rig.truth_step_mm / step).round() as usize).max(1);
    let to_cam = |p: &V3| cam.rot * p + cam.t();
    let mut main_lines = Vec::new();
    let mut ghost_lines = Vec::new();
    let mut points = Vec::new();
    let mut visible_samples = 0usize;
    for face in faces(&pl) {
        let Some((a, b)) = cut(&face, &lit_plane) else {
            continue;
        };
        let n = (((b - a).norm() / step).ceil() as usize).max(1);
        let mut line = Vec::with_capacity(n + 1);
        let mut ghost = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let p = a + (b - a) * (i as f64 / n as f64);
            let exposed = !pl.inside(&(p + face.n * EXPOSED_EPS_MM));
            let pv = side.mirror.reflect_point(&p);
            let px = cam.project(&pv);
            let is_lit = exposed && lit(&rig, &side, &pl, &p, &face.n);
            let visible = is_lit
                && px.is_some_and(|q| cam.in_image(q))
                && seen(&rig, &side, &pl, &p, &face.n).is_some();
            visible_samples += usize::from(visible);
            line.push(if visible { px } else { None });
            ghost.push(if visible && s.rig.stray > 0.0 {
                cam.project(&ghost_mirror.reflect_point(&p))
            } else {
                None
            });
            if exposed && i % every == 0 {
                points.push(StepPoint {
                    surface: face.surface,
                    real_mm: arr(&p),
                    real_camera_mm: arr(&to_cam(&p)),
                    virtual_mm: arr(&pv),
                    px: px.unwrap_or([f64::NAN; 2]),
                    lit: is_lit,
                    visible,
                });
            }
        }
        main_lines.push(line);
        ghost_lines.push(ghost);
    }
    if visible_samples == 0 {
        return Err(InternalError::NothingVisible(format!(
            "step block at standoff {} mm, along {} mm from the edge",
            s.placement.standoff_mm, s.placement.along_mm
        )));
    }
    let img = form_image(&s.rig, &main_lines, &ghost_lines, None, NOISE_SALT);

    let plane_truth = |p: &Plane| {
        let n = cam.rot * p.n;
        PlaneTruth {
            n_world: arr(&p.n),
            d_world: p.d,
            n_camera: arr(&n),
            d_camera: p.d + n.dot(&cam.t()),
        }
    };
    let e_c = pl.r.column(2).into_owned();
    let names = ["lower", "middle", "upper"];
    let surfaces = [Surface::Lower, Surface::Middle, Surface::Upper];
    let steps = (0..STEPS)
        .map(|k| StepPlaneTruth {
            name: names[k].into(),
            top_mm: s.block.top(k),
            plane: plane_truth(&Plane::through(
                pl.world(&V3::new(0.0, 0.0, s.block.top(k))),
                e_c,
            )),
            visible_points: points
                .iter()
                .filter(|p| p.visible && p.surface == surfaces[k])
                .count(),
        })
        .collect();
    let along = e_c.dot(&lit_plane.n);
    let in_plane = (1.0 - along * along).max(0.0).sqrt();
    let visible_points = points.iter().filter(|p| p.visible).count();
    let truth = StepTruth {
        scene: s.clone(),
        image_width: cam.width,
        image_height: cam.height,
        step_height_mm: s.block.middle_lower_mm,
        upper_middle_mm: s.block.upper_middle_mm,
        line_distance_mm: s.block.middle_lower_mm / in_plane,
        normal_out_of_plane_deg: along.abs().asin().to_degrees(),
        face: side.mirror_name.into(),
        rig: RigTruth::of(&rig, (arr(&fan.n), fan.d)),
        lit_plane: plane_truth(&lit_plane),
        steps,
        points,
        visible_points,
    };
    Ok((img, truth))
}

#[cfg(test)]
mod tests;
