//! Ground truth of a rendered frame, written as JSON next to the image.
//!
//! Units: `_mm` fields are world millimetres (thread axis = world x, see
//! [`super::profile`]); `_px` fields are pixel coordinates in the convention of
//! [`super`]: **pixel centre of column i, row j is (x, y) = (i, j)**. Points are
//! `[x, y]` arrays; a flank is `[[x, y], [x, y]]` from root end to crest end for the
//! left flank and from crest end to root end for the right flank (both are the
//! straight part only: the root fillets are excluded).
//!
//! # Axial section and outline seen (format version 2)
//!
//! Every field of version 1 keeps its meaning: the **axial section** values the
//! standards define (pitch, diameters, half angles; per tooth the apex, flanks, crest
//! and root points of the axial section `z = 0`, upper at `theta = 0`, lower at
//! `theta = pi`), mapped to pixels by `homography`. Version 2 adds how the camera sees
//! the 3-D thread ([`super::view`], [`super::helix`]):
//!
//! - `projection`: `"flat"` (the axial section drawn as a plane object: the outline
//!   seen is the axial section), `"telecentric"` or `"pinhole"`.
//! - `view_direction` (telecentric): the world unit vector toward the camera,
//!   `(sin t1, sin t0, sqrt(1 - sin^2 t1 - sin^2 t0))` for `tilt_deg = [t0, t1]`.
//! - `camera_centre_mm`, `camera_distance_mm`, `camera_tilt_deg` (pinhole): the camera
//!   centre `C = Ry(AY) Rx(AX) (0, 0, D)` in world mm (x axis, y up, z toward the
//!   camera), `D` and `[AX, AY]` (deg). `camera_matrix` is then the pinhole `K`
//!   (row-major; the lens's K with a lens) and `homography = K [r1 r2 t]` normalised
//!   to `H[2][2] = 1`: it maps the plate plane `z = 0` (world mm) to undistorted px.
//! - `hand` (`"right"` / `"left"`), `starts` (N), `lead_mm` (`N P`).
//! - Per tooth, the outline **as seen** (in the plate plane `z = 0`, where the ray of a
//!   pixel meets it; mm, mapped to px by `homography` and the lens):
//!   `apex_seen_mm` / `apex_seen_px`: the intersection of the total-least-squares
//!   lines fitted to the seen outline's two flanks, each sampled at 48 points evenly
//!   in plate X between where the seen outline crosses the radii `|Y|` of the two
//!   ends of the straight axial flank (`left_flank_mm` / `right_flank_mm`);
//!   `crest_seen_mm` / `root_seen_mm`: the seen outline at the X of `crest_point_mm` /
//!   `root_point_mm`. With `projection = "flat"` they equal the axial values.

use serde::{Deserialize, Serialize};

use super::contamination::Contaminant;
use super::geometry::V2;
use super::helix::{Helix, Side};
use super::lens::CameraMap;
use super::profile::Hand;
use super::profile::{Profile, ToothGeom};
use super::{CameraParams, Scene};

/// Version of the truth file format.
pub const TRUTH_FORMAT_VERSION: u32 = 2;

/// The pixel convention, spelled out in every truth file.
pub const PIXEL_CONVENTION: &str = "pixel centre of column i, row j is (x, y) = (i, j); x right, y down; image spans [-0.5, w-0.5) x [-0.5, h-0.5)";

/// Which silhouette edge a tooth belongs to (defined beside the profile, so that
/// [`super::contamination`] and this module need not import each other).
pub use super::profile::ProfileSide;

/// Truth of one tooth (one ridge of one profile) and the groove on its +x side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ToothTruth {
    /// Upper or lower profile.
    pub profile: ProfileSide,
    /// Tooth index k: the upper tooth k has its crest centred at world
    /// `x = phase + k P`, the lower tooth k at `x = phase + k P - P/2` (an odd
    /// number of starts) or `x = phase + k P` (an even number).
    pub index: i64,
    /// Both flanks' straight parts lie inside the pixel-centre rectangle
    /// `[0, w-1] x [0, h-1]` and inside the thread's axial extent.
    pub complete: bool,
    /// Apex: intersection of the two flank lines (seed Fig. 23, "peak point"), px.
    pub apex_px: [f64; 2],
    /// Apex in the world plane (mm).
    pub apex_mm: [f64; 2],
    /// Straight part of the left (-x facing) flank, root end then crest end, px.
    pub left_flank_px: [[f64; 2]; 2],
    /// Straight part of the right (+x facing) flank, crest end then root end, px.
    pub right_flank_px: [[f64; 2]; 2],
    /// Left flank in mm.
    pub left_flank_mm: [[f64; 2]; 2],
    /// Right flank in mm.
    pub right_flank_mm: [[f64; 2]; 2],
    /// Crest point: on the crest, on the radial line through the apex (seed 4.2), px.
    pub crest_point_px: [f64; 2],
    /// Crest point (mm).
    pub crest_point_mm: [f64; 2],
    /// Root vertex of the groove on the +x side: intersection of its two flank lines, px.
    pub root_vertex_px: [f64; 2],
    /// Root point: on the root outline, on the radial line through the root vertex, px.
    pub root_point_px: [f64; 2],
    /// Root point (mm).
    pub root_point_mm: [f64; 2],
    /// Apex of the outline as seen (plate plane, mm): intersection of the TLS lines
    /// of the seen flanks over the straight axial flank's radial range (module doc).
    #[serde(default)]
    pub apex_seen_mm: [f64; 2],
    /// `apex_seen_mm` in px.
    #[serde(default)]
    pub apex_seen_px: [f64; 2],
    /// The seen outline at the crest point's X (plate plane, mm).
    #[serde(default)]
    pub crest_seen_mm: [f64; 2],
    /// The seen outline at the root point's X (plate plane, mm).
    #[serde(default)]
    pub root_seen_mm: [f64; 2],
}

/// Ground truth of a frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// [`TRUTH_FORMAT_VERSION`].
    pub format_version: u32,
    /// [`PIXEL_CONVENTION`].
    pub pixel_convention: String,
    /// The scene seed.
    pub seed: u64,
    /// Image width (px).
    pub image_width: u32,
    /// Image height (px).
    pub image_height: u32,
    /// Object-side pixel size at the world origin (mm/px).
    pub mm_per_px: f64,
    /// H (world mm -> px), row-major, `H[2][2] = 1`.
    pub homography: [f64; 9],
    /// H^-1 (px -> world mm), row-major.
    pub homography_inverse: [f64; 9],
    /// With a lens ([`super::CameraParams::lens`]) or the pinhole view: the camera
    /// matrix, row-major, in the calibration file's form. `homography` then maps world mm to *undistorted*
    /// pixels, and every `_px` field of this file is a sensor (distorted) pixel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_matrix: Option<[f64; 9]>,
    /// `"flat"`, `"telecentric"` or `"pinhole"` (module doc).
    #[serde(default = "flat_name")]
    pub projection: String,
    /// Telecentric: the unit view direction toward the camera (world).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view_direction: Option<[f64; 3]>,
    /// Pinhole: the camera centre (world mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_centre_mm: Option<[f64; 3]>,
    /// Pinhole: distance of the camera centre from the world origin (mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_distance_mm: Option<f64>,
    /// Pinhole: camera tilt `[AX, AY]` (deg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_tilt_deg: Option<[f64; 2]>,
    /// Hand of the helix.
    #[serde(default)]
    pub hand: Hand,
    /// Number of starts.
    #[serde(default = "one")]
    pub starts: u32,
    /// Lead `starts * pitch` (mm).
    #[serde(default)]
    pub lead_mm: f64,
    /// With a lens: `[k1, k2, p1, p2, k3]` (OpenCV's model on normalised coordinates).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion: Option<[f64; 5]>,
    /// Pitch P (mm).
    pub pitch_mm: f64,
    /// Major diameter (mm).
    pub major_diameter_mm: f64,
    /// Minor diameter (mm).
    pub minor_diameter_mm: f64,
    /// Thread height (major - minor) / 2 (mm).
    pub thread_height_mm: f64,
    /// Standard pitch diameter (mm): the diameter at which ridge and groove are each
    /// half a pitch wide, from the exact profile.
    pub pitch_diameter_mm: f64,
    /// (major + minor) / 2 (mm): the seed's "effective diameter" (Sec. 4.2.3). Not the
    /// pitch diameter.
    pub mean_major_minor_mm: f64,
    /// Included angle (deg).
    pub included_angle_deg: f64,
    /// Half angles `[left, right]` (deg) from the radial direction.
    pub half_angles_deg: [f64; 2],
    /// Crest flat width (mm).
    pub crest_flat_mm: f64,
    /// Root fillet radius (mm).
    pub root_radius_mm: f64,
    /// Radius (from the axis, mm) where the straight flank meets the root fillet,
    /// `[left, right]`: a flank fit must stay above it.
    pub flank_root_radius_mm: [f64; 2],
    /// Thread axis: the images of the world points `(x, 0)` at the left and right
    /// edges of the visible range, px.
    pub axis_px: [[f64; 2]; 2],
    /// Teeth touching the image, upper then lower, by index.
    pub teeth: Vec<ToothTruth>,
    /// Contaminants in the frame.
    pub contaminants: Vec<Contaminant>,
    /// All render parameters.
    pub scene: Scene,
}

fn flat_name() -> String {
    "flat".into()
}
fn one() -> u32 {
    1
}

impl Truth {
    /// The teeth that are [`ToothTruth::complete`] on one profile.
    pub fn complete_teeth(&self, side: ProfileSide) -> impl Iterator<Item = &ToothTruth> {
        self.teeth
            .iter()
            .filter(move |t| t.profile == side && t.complete)
    }
    /// Write as pretty JSON.
    pub fn to_json(&self) -> serde_json::Result<String> {
        serde_json::to_string_pretty(self)
    }
}

/// World x range seen by the camera (from the image corners), mm.
pub(crate) fn visible_x_range(h: &CameraMap, cam: &CameraParams) -> (f64, f64) {
    let (w, ht) = (cam.width as f64 - 0.5, cam.height as f64 - 0.5);
    let xs =
        [(-0.5, -0.5), (w, -0.5), (-0.5, ht), (w, ht)].map(|(x, y)| h.to_world(V2::new(x, y)).x);
    let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// The teeth of both profiles that touch the image, in world coordinates.
pub(crate) fn teeth(
    pr: &Profile,
    h: &CameraMap,
    cam: &CameraParams,
) -> Vec<(ProfileSide, i64, ToothGeom, bool)> {
    let (lo, hi) = visible_x_range(h, cam);
    let (lo, hi) = (lo.max(pr.start - pr.p), hi.min(pr.end + pr.p));
    let mut out = Vec::new();
    if lo > hi {
        return out;
    }
    let (wf, hf) = (cam.width as f64, cam.height as f64);
    let in_image =
        |p: V2, m: f64| p.x >= -m && p.y >= -m && p.x <= wf - 1.0 + m && p.y <= hf - 1.0 + m;
    for side in [ProfileSide::Upper, ProfileSide::Lower] {
        let lower = side == ProfileSide::Lower;
        let shift = if lower { pr.lower_shift } else { 0.0 };
        let k0 = ((lo + shift - pr.phase) / pr.p).floor() as i64 - 1;
        let k1 = ((hi + shift - pr.phase) / pr.p).ceil() as i64 + 1;
        for k in k0..=k1 {
            let g = pr.tooth(k, lower);
            let pts = [g.left.0, g.left.1, g.right.0, g.right.1];
            let px = pts.map(|p| h.to_pixel(p));
            let touches = px.iter().any(|p| in_image(*p, 0.5))
                && g.right.1.x >= pr.start
                && g.left.0.x <= pr.end;
            if !touches {
                continue;
            }
            let complete = px.iter().all(|p| in_image(*p, 0.0))
                && pts.iter().all(|p| p.x >= pr.start && p.x <= pr.end);
            out.push((side, k, g, complete));
        }
    }
    out
}

/// Total-least-squares line through `pts`: (centroid, unit direction).
fn tls_line(pts: &[V2]) -> (V2, V2) {
    let n = pts.len().max(1) as f64;
    let c = pts.iter().fold(V2::default(), |a, p| a + *p) * (1.0 / n);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let d = *p - c;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    let ang = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    (c, V2::new(ang.cos(), ang.sin()))
}

/// The X near `x0` where `f(X) = level` on a flank that rises with X (`rising`) or
/// falls: the bracket is expanded (up to `reach`) only in the direction in which the
/// flank approaches the level, then the Illinois method; `x0` if there is no
/// crossing in reach.
fn crossing(f: &dyn Fn(f64) -> f64, x0: f64, level: f64, reach: f64, rising: bool) -> f64 {
    let g = |x: f64| f(x) - level;
    let g0 = g(x0);
    if g0 == 0.0 {
        return x0;
    }
    let dir = if (g0 > 0.0) == rising { -1.0 } else { 1.0 };
    let mut d = reach / 64.0;
    let mut br = None;
    while d <= reach * 1.0001 {
        let x = x0 + dir * d;
        let gx = g(x);
        if gx * g0 <= 0.0 {
            br = Some(if x < x0 {
                (x, x0, gx, g0)
            } else {
                (x0, x, g0, gx)
            });
            break;
        }
        d *= 2.0;
    }
    let Some((mut a, mut b, mut fa, mut fb)) = br else {
        return x0;
    };
    for _ in 0..200 {
        if (b - a).abs() < 1e-13 || fb == fa {
            break;
        }
        let c = (a * fb - b * fa) / (fb - fa);
        let fc = g(c);
        if fc == 0.0 {
            return c;
        }
        if fc * fb < 0.0 {
            a = b;
            fa = fb;
        } else {
            fa *= 0.5;
        }
        b = c;
        fb = fc;
    }
    b
}

/// The seen apex, crest and root points of tooth `g` (plate mm).
fn seen_points(pr: &Profile, helix: &Helix, side: ProfileSide, g: &ToothGeom) -> [V2; 3] {
    let hs = if side == ProfileSide::Upper {
        Side::Up
    } else {
        Side::Low
    };
    let s = if side == ProfileSide::Upper {
        1.0
    } else {
        -1.0
    };
    let f = |x: f64| s * helix.outline_y(x, hs);
    let reach = 0.25 * pr.p;
    let flank = |root: V2, crest: V2| -> (V2, V2) {
        let rising = crest.x > root.x;
        let x_root = crossing(&f, root.x, s * root.y, reach, rising);
        let x_crest = crossing(&f, crest.x, s * crest.y, reach, rising);
        let n = 48;
        let pts: Vec<V2> = (0..n)
            .map(|i| {
                let x = x_root + (x_crest - x_root) * (i as f64 + 0.5) / n as f64;
                V2::new(x, s * f(x))
            })
            .collect();
        tls_line(&pts)
    };
    let (cl, dl) = flank(g.left.0, g.left.1);
    let (cr, dr) = flank(g.right.1, g.right.0);
    let apex = super::geometry::line_intersection(cl, dl, cr, dr).unwrap_or(g.apex);
    let at = |p: V2| V2::new(p.x, s * f(p.x));
    [apex, at(g.crest_point), at(g.root_point)]
}

pub(crate) fn build(
    scene: &Scene,
    pr: &Profile,
    h: &CameraMap,
    helix: Option<&Helix>,
    teeth: Vec<(ProfileSide, i64, ToothGeom, bool)>,
    contaminants: Vec<Contaminant>,
) -> Truth {
    let t = &scene.thread;
    let cam = &scene.camera;
    let px = |p: V2| h.to_pixel(p).arr();
    let (lo, hi) = visible_x_range(h, &scene.camera);
    // The seen points of every tooth (two threads: each costs some 150 outline
    // evaluations).
    let seen_of = |part: &[(ProfileSide, i64, ToothGeom, bool)]| -> Vec<[V2; 3]> {
        part.iter()
            .map(|(profile, _, g, _)| match helix {
                Some(hx) => seen_points(pr, hx, *profile, g),
                None => [g.apex, g.crest_point, g.root_point],
            })
            .collect()
    };
    let (first, second) = teeth.split_at(teeth.len() / 2);
    let seen: Vec<[V2; 3]> = std::thread::scope(|sc| {
        let h2 = sc.spawn(|| seen_of(second));
        let mut a = seen_of(first);
        a.extend(h2.join().unwrap_or_else(|_| seen_of(second)));
        a
    });
    let teeth = teeth
        .into_iter()
        .zip(seen)
        .map(|((profile, index, g, complete), seen)| {
            let [apex_seen, crest_seen, root_seen] = seen;
            ToothTruth {
                profile,
                index,
                complete,
                apex_px: px(g.apex),
                apex_mm: g.apex.arr(),
                left_flank_px: [px(g.left.0), px(g.left.1)],
                right_flank_px: [px(g.right.0), px(g.right.1)],
                left_flank_mm: [g.left.0.arr(), g.left.1.arr()],
                right_flank_mm: [g.right.0.arr(), g.right.1.arr()],
                crest_point_px: px(g.crest_point),
                crest_point_mm: g.crest_point.arr(),
                root_vertex_px: px(g.root_vertex),
                root_point_px: px(g.root_point),
                root_point_mm: g.root_point.arr(),
                apex_seen_mm: apex_seen.arr(),
                apex_seen_px: px(apex_seen),
                crest_seen_mm: crest_seen.arr(),
                root_seen_mm: root_seen.arr(),
            }
        })
        .collect();
    let pinhole = cam.view == super::View::Pinhole;
    Truth {
        format_version: TRUTH_FORMAT_VERSION,
        pixel_convention: PIXEL_CONVENTION.to_string(),
        seed: scene.seed,
        image_width: scene.camera.width,
        image_height: scene.camera.height,
        mm_per_px: scene.camera.mm_per_px,
        homography: h.h.row_major(),
        homography_inverse: h.h.inverse_row_major(),
        camera_matrix: if pinhole {
            Some(cam.pinhole_camera_matrix())
        } else {
            cam.lens.map(|l| l.camera_matrix())
        },
        projection: cam.view.name().to_string(),
        view_direction: (cam.view == super::View::Telecentric)
            .then(|| cam.view_direction())
            .flatten(),
        camera_centre_mm: pinhole.then(|| cam.camera_centre()),
        camera_distance_mm: pinhole.then_some(cam.camera_distance_mm),
        camera_tilt_deg: pinhole.then_some(cam.camera_tilt_deg),
        hand: t.hand,
        starts: t.starts,
        lead_mm: t.lead_mm(),
        distortion: scene.camera.lens.map(|l| l.distortion()),
        pitch_mm: t.pitch_mm,
        major_diameter_mm: t.major_mm,
        minor_diameter_mm: t.minor_mm,
        thread_height_mm: t.thread_height_mm(),
        pitch_diameter_mm: pr.pitch_diameter(),
        mean_major_minor_mm: 0.5 * (t.major_mm + t.minor_mm),
        included_angle_deg: t.included_angle_deg(),
        half_angles_deg: [t.half_angle_left_deg, t.half_angle_right_deg],
        crest_flat_mm: t.crest_flat_mm,
        root_radius_mm: t.root_radius_mm,
        flank_root_radius_mm: {
            let (l, r) = pr.flank_root_radius();
            [l, r]
        },
        axis_px: [px(V2::new(lo, 0.0)), px(V2::new(hi, 0.0))],
        teeth,
        contaminants,
        scene: scene.clone(),
    }
}
