//! Thread parameters from the device's features, in world millimetres (DESIGN steps 9
//! and 10; seed 000 sections 4.2-4.3).
//!
//! ```text
//! Vision (1/256 px) ─► every point to the world plane (Mapping: undistort, H^-1)
//!   flank line: 5 points along its fitted segment mapped, TLS line refitted in mm
//!   apex = intersection of the two world flank lines; crest, root points mapped
//! ─► axis direction d: mean of the crest lines' directions (apex lines without crests)
//! ─► per tooth: included angle, half angles against the normal n to d, pitch to the
//!    next apex, crest/root/pitch-line point distances to the other profile's line
//! ─► robust estimates over teeth
//! ```
//!
//! Definitions:
//! - **pitch**: per profile, the least-squares slope of the apexes' axial positions
//!   `apex . d` against their tooth index (a missing tooth leaves a gap of two
//!   indices; the gaps of both profiles are indexed by one pitch, the candidate
//!   `gap / k` that makes the most gaps whole), i.e. the mean axial distance between adjacent apexes; the two profiles
//!   combined weighted by their index spread (inverse variance for equal scatter).
//!   Per tooth: the axial distance to the next apex of its profile.
//! - **major / minor diameter**: the perpendicular distances of one profile's crest
//!   (root) points to the robust TLS line through the other profile's crest (root)
//!   points, estimated each way and averaged (seed 4.2.3).
//! - **pitch diameter** (standard sense): on each tooth, the depth below its apex at
//!   which the axis-parallel width between its two flank lines is P/2 (P the measured
//!   pitch); with ridge + groove = P there the groove is P/2 as well. Those pitch-line
//!   points of one profile against the line through the other profile's, both ways.
//! - **effective diameter**: (major + minor) / 2, the seed's number; not the pitch
//!   diameter.
//! - **angles**: from direction vectors, never slopes: the included angle between the
//!   two flank directions pointing inward from the apex; half angles `[left, right]`
//!   between each flank and the normal to the axis.
//!
//! Robust estimates over teeth ([`Estimate`], [`super::robust`]): values farther than 3.5 sigma from the
//! median (sigma = 1.4826 MAD, never below a floor of 0.1 um or 0.01 deg) are rejected
//! and counted (Hampel's rule); the estimate is the mean of the rest, the uncertainty
//! `2 s / sqrt(n)` (k = 2) from their spread. The pitch's uncertainty is that of the
//! regression slope, `2 s_res / sqrt(sum (k - mean k)^2)`.

use super::Mapping;
use super::outline::{self, HelixModel};
use super::pitch::{combine_pitch, index_pitch, row_pitch};
use super::robust::{
    Estimate, FLOOR_DEG, FLOOR_MM, Line, V, mean_of_two, robust_line, robust_mean, tls,
};
use crate::stats::median_of;
use serde::Serialize;
use threadcam_protocol::{FlankLine, Hand, Side, Vision};

/// Points sampled along each flank segment to map it to the world plane.
pub const LINE_SAMPLES: usize = 5;

/// One tooth in world mm, with its own parameters.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ToothParams {
    /// Profile: `"upper"` or `"lower"` (as the device labels them).
    pub side: &'static str,
    /// Apex: intersection of the world flank lines, mm.
    pub apex_mm: [f64; 2],
    /// Crest point, mm.
    pub crest_mm: Option<[f64; 2]>,
    /// Root point (groove after this tooth), mm.
    pub root_mm: Option<[f64; 2]>,
    /// Pitch-line point (module doc), mm.
    pub pitch_point_mm: Option<[f64; 2]>,
    /// Included angle, deg.
    pub flank_angle_deg: f64,
    /// Half angles `[left, right]` against the normal to the axis, deg.
    pub half_angles_deg: [f64; 2],
    /// Axial distance to the next apex of this profile (divided by the number of
    /// pitches between them), mm; `None` on the last tooth.
    pub pitch_mm: Option<f64>,
    /// Crest point's distance to the other profile's crest line, mm.
    pub major_diameter_mm: Option<f64>,
    /// Root point's distance to the other profile's root line, mm.
    pub minor_diameter_mm: Option<f64>,
    /// Pitch-line point's distance to the other profile's pitch line, mm.
    pub pitch_diameter_mm: Option<f64>,
    /// Index of the left flank in the device's line list.
    pub left_line: u8,
    /// Index of the right flank.
    pub right_line: u8,
}

/// Everything measured on one frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ThreadParams {
    /// Pitch, both profiles combined.
    pub pitch: Option<Estimate>,
    /// Pitch of the upper profile.
    pub pitch_upper: Option<Estimate>,
    /// Pitch of the lower profile.
    pub pitch_lower: Option<Estimate>,
    /// Major diameter.
    pub major_diameter: Option<Estimate>,
    /// Minor diameter.
    pub minor_diameter: Option<Estimate>,
    /// Pitch diameter, standard sense.
    pub pitch_diameter: Option<Estimate>,
    /// (major + minor) / 2.
    pub effective_diameter: Option<Estimate>,
    /// Included flank angle, deg.
    pub flank_angle: Option<Estimate>,
    /// Left half angle, deg.
    pub half_angle_left: Option<Estimate>,
    /// Right half angle, deg.
    pub half_angle_right: Option<Estimate>,
    /// Unit direction of the thread axis in the world plane.
    pub axis_direction: Option<[f64; 2]>,
    /// Teeth measured, upper then lower, each in axial order.
    pub teeth: Vec<ToothParams>,
    /// Teeth the device reported that could not be mapped to the world plane.
    pub unmappable_teeth: usize,
}

/// Where the helix model's searches ended on a tooth, to start the next pass from.
#[derive(Clone, Copy, Debug, Default)]
struct Hints {
    flanks: [Option<(f64, f64)>; 2],
    crest: Option<f64>,
    root: Option<f64>,
}

/// A tooth in world coordinates, before its parameters.
#[derive(Clone, Debug)]
struct WTooth {
    side: Side,
    apex: V,
    left: Line,
    right: Line,
    /// The ends of the device's fitted flank segments, mapped: `[left, right]`.
    ends: [(V, V); 2],
    /// The helix model's search hints from the last pass (flanks, crest, root).
    hints: Hints,
    crest: Option<V>,
    root: Option<V>,
    lines: (u8, u8),
    /// The helix model could not be built for this tooth (its flank slopes or radii
    /// are inconsistent): left out of the corrected parameters and counted.
    uncorrected: bool,
}

fn q8(v: i32) -> f64 {
    f64::from(v) / 256.0
}

/// A device flank line mapped to the world plane: points along its fitted segment
/// mapped, a TLS line through them.
fn world_line(l: &FlankLine, map: &Mapping) -> Option<(Line, V, V)> {
    let (cx, cy) = (q8(l.centroid.x_q8), q8(l.centroid.y_q8));
    let s = 1.0 / 65_536.0;
    let (a, b, c) = (
        l.sxx_q16 as f64 * s,
        l.sxy_q16 as f64 * s,
        l.syy_q16 as f64 * s,
    );
    let th = 0.5 * (2.0 * b).atan2(a - c);
    let (ux, uy) = (th.cos(), th.sin());
    let l1 = 0.5 * (a + c + ((a - c).powi(2) + 4.0 * b * b).sqrt());
    let half = (3.0 * l1 / f64::from(l.points.max(1))).sqrt().max(1.0);
    let mut pts = Vec::with_capacity(LINE_SAMPLES);
    for i in 0..LINE_SAMPLES {
        let t = half * (2.0 * i as f64 / (LINE_SAMPLES - 1) as f64 - 1.0);
        let (x, y) = map.to_world(cx + t * ux, cy + t * uy).ok()?;
        pts.push(V::new(x, y));
    }
    Some((tls(&pts)?, pts[0], pts[LINE_SAMPLES - 1]))
}

fn world_point(p: &threadcam_protocol::Point, map: &Mapping) -> Option<V> {
    map.to_world(q8(p.x_q8), q8(p.y_q8))
        .ok()
        .map(|(x, y)| V::new(x, y))
}

/// The device's teeth in world coordinates, and how many could not be mapped.
fn world_teeth(vision: &Vision, map: &Mapping) -> (Vec<WTooth>, usize) {
    let mut unmappable = 0;
    let mut teeth: Vec<WTooth> = vec![];
    for t in &vision.teeth {
        let (Some(l), Some(r)) = (
            vision.lines.get(usize::from(t.left)),
            vision.lines.get(usize::from(t.right)),
        ) else {
            unmappable += 1;
            continue;
        };
        // Device data: a left flank that is not a left flank cannot make a tooth.
        if l.hand != Hand::Left || r.hand != Hand::Right {
            unmappable += 1;
            continue;
        }
        let (Some((left, l0, l1)), Some((right, r0, r1))) =
            (world_line(l, map), world_line(r, map))
        else {
            unmappable += 1;
            continue;
        };
        let Some(apex) = left.intersect(&right) else {
            unmappable += 1;
            continue;
        };
        teeth.push(WTooth {
            side: t.side,
            apex,
            left,
            right,
            ends: [(l0, l1), (r0, r1)],
            hints: Hints::default(),
            uncorrected: false,
            crest: t.crest.as_ref().and_then(|p| world_point(p, map)),
            root: t.root.as_ref().and_then(|p| world_point(p, map)),
            lines: (t.left, t.right),
        });
    }
    (teeth, unmappable)
}

/// Measures the thread parameters from a frame's features as a flat object: the
/// outline taken for the axial section (`--planar`; the model before issue 17).
pub fn thread_params(vision: &Vision, map: &Mapping) -> ThreadParams {
    let (teeth, unmappable) = world_teeth(vision, map);
    params_of(teeth, unmappable)
}

/// What the helix model changed, per parameter: corrected minus uncorrected (um, deg).
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize)]
pub struct OutlineCorrection {
    /// Pitch, um.
    pub pitch_um: Option<f64>,
    /// Major diameter, um.
    pub major_diameter_um: Option<f64>,
    /// Minor diameter, um.
    pub minor_diameter_um: Option<f64>,
    /// Pitch diameter, um.
    pub pitch_diameter_um: Option<f64>,
    /// (major + minor) / 2, um.
    pub effective_diameter_um: Option<f64>,
    /// Included angle, deg.
    pub flank_angle_deg: Option<f64>,
    /// Left half angle, deg.
    pub half_angle_left_deg: Option<f64>,
    /// Right half angle, deg.
    pub half_angle_right_deg: Option<f64>,
    /// Teeth the model could not be built for (inconsistent flank slopes or radii):
    /// left out of the corrected parameters, whose values they would bias by the
    /// whole uncorrected error.
    pub teeth_uncorrected: usize,
}

impl OutlineCorrection {
    fn between(raw: &ThreadParams, cor: &ThreadParams) -> Self {
        let d = |a: Option<Estimate>, b: Option<Estimate>, k: f64| {
            a.zip(b).map(|(a, b)| (b.value - a.value) * k)
        };
        OutlineCorrection {
            pitch_um: d(raw.pitch, cor.pitch, 1e3),
            major_diameter_um: d(raw.major_diameter, cor.major_diameter, 1e3),
            minor_diameter_um: d(raw.minor_diameter, cor.minor_diameter, 1e3),
            pitch_diameter_um: d(raw.pitch_diameter, cor.pitch_diameter, 1e3),
            effective_diameter_um: d(raw.effective_diameter, cor.effective_diameter, 1e3),
            flank_angle_deg: d(raw.flank_angle, cor.flank_angle, 1.0),
            half_angle_left_deg: d(raw.half_angle_left, cor.half_angle_left, 1.0),
            half_angle_right_deg: d(raw.half_angle_right, cor.half_angle_right, 1.0),
            teeth_uncorrected: 0,
        }
    }
}

/// Measures the thread parameters of a helical thread (issue 17): the device's
/// outline features corrected by the forward outline of each tooth's helicoid under
/// the calibrated projection ([`super::outline`]), [`outline::PASSES`] times. Also
/// returns what the correction changed. Falls back to the uncorrected parameters
/// (correction `None`) when the frame gives no axis or pitch to build the model on.
pub fn thread_params_helix(
    vision: &Vision,
    map: &Mapping,
    model: &HelixModel,
) -> (ThreadParams, Option<OutlineCorrection>) {
    let (teeth, unmappable) = world_teeth(vision, map);
    let raw = params_of(teeth.clone(), unmappable);
    let mut cur = raw.clone();
    let mut corrected = teeth.clone();
    let mut done = false;
    for _ in 0..outline::PASSES {
        let Some(next) = correct_teeth(&teeth, &corrected, &cur, model) else {
            break;
        };
        corrected = next;
        cur = params_of(
            corrected
                .iter()
                .filter(|t| !t.uncorrected)
                .cloned()
                .collect(),
            unmappable,
        );
        done = true;
    }
    if !done {
        return (raw, None);
    }
    let mut c = OutlineCorrection::between(&raw, &cur);
    c.teeth_uncorrected = corrected.iter().filter(|t| t.uncorrected).count();
    (cur, Some(c))
}

/// One pass of the correction: every measured tooth (`raw`) corrected with the model
/// built from the previous pass (`prev` teeth, `cur` parameters).
fn correct_teeth(
    raw: &[WTooth],
    prev: &[WTooth],
    cur: &ThreadParams,
    model: &HelixModel,
) -> Option<Vec<WTooth>> {
    let d = cur.axis_direction.map(|[x, y]| V::new(x, y))?;
    let p = cur.pitch?.value;
    if !(p > 0.0 && p.is_finite()) {
        return None;
    }
    let nrm = d.perp();
    // The axis: midway between the two profiles' crest points (apexes without them).
    let side_median = |side: Side| -> Option<f64> {
        let crest: Vec<f64> = prev
            .iter()
            .filter(|t| t.side == side)
            .filter_map(|t| t.crest.map(|c| c.dot(nrm)))
            .collect();
        median_of(&crest)
    };
    let apex_median = |side: Side| -> Option<f64> {
        let a: Vec<f64> = prev
            .iter()
            .filter(|t| t.side == side)
            .map(|t| t.apex.dot(nrm))
            .collect();
        median_of(&a)
    };
    let mid = match (side_median(Side::Upper), side_median(Side::Lower)) {
        (Some(a), Some(b)) => 0.5 * (a + b),
        _ => 0.5 * (apex_median(Side::Upper)? + apex_median(Side::Lower)?),
    };
    let frame = outline::Frame::new(nrm.scale(mid), d, model, p)?;
    let half = |e: Option<Estimate>| e.map(|e| 0.5 * e.value);
    let one = |t: &WTooth, q: &WTooth| -> WTooth {
        let (_, ya) = frame.local_of(q.apex);
        let s = if ya >= 0.0 { 1.0 } else { -1.0 };
        // The tooth's model: its previous-pass flanks, the frame's radii and pitch.
        let local = |l: &Line| {
            let (px, py) = frame.local_of(l.p);
            let (dx, dy) = frame.local_of(l.p.add(l.d));
            let (dx, dy) = (dx - px, dy - py);
            // x = a + b r with r = s y.
            let b = if dy.abs() > 1e-12 { dx / (s * dy) } else { 0.0 };
            (px - b * s * py, b)
        };
        let degenerate = || WTooth {
            uncorrected: true,
            ..q.clone()
        };
        let ((al, bl), (ar, br)) = (local(&q.left), local(&q.right));
        if (bl - br).abs() < 1e-9 || bl <= 0.0 || br >= 0.0 {
            return degenerate();
        }
        let ra = (ar - al) / (bl - br);
        let xa = al + bl * ra;
        let r_maj = half(cur.major_diameter)
            .or_else(|| q.crest.map(|c| s * frame.local_of(c).1))
            .unwrap_or(ra);
        let r_min = half(cur.minor_diameter)
            .or_else(|| q.root.map(|c| s * frame.local_of(c).1))
            .unwrap_or(r_maj - 0.6 * p);
        if !(r_min > 0.0 && r_min < r_maj && r_maj <= ra + 1e-9) {
            return degenerate();
        }
        let rho = model
            .root_radius_mm
            .unwrap_or(outline::DEFAULT_ROOT_RADIUS_PER_PITCH * p);
        let m = outline::ToothModel::new(xa, ra, bl, -br, r_maj, r_min, p, rho);
        let side = outline::Side { f: &frame, m, s };
        let radius = |v: V| s * frame.local_of(v).1;
        let mut h = q.hints;
        let left = outline::correct_flank(
            &side,
            &t.left,
            radius(t.ends[0].0),
            radius(t.ends[0].1),
            false,
            &mut h.flanks[0],
        );
        let right = outline::correct_flank(
            &side,
            &t.right,
            radius(t.ends[1].0),
            radius(t.ends[1].1),
            true,
            &mut h.flanks[1],
        );
        let Some(apex) = left.intersect(&right) else {
            return degenerate();
        };
        WTooth {
            side: t.side,
            apex,
            left,
            right,
            ends: t.ends,
            crest: t
                .crest
                .map(|c| outline::correct_point(&side, c, &mut h.crest)),
            root: t
                .root
                .map(|c| outline::correct_point(&side, c, &mut h.root)),
            hints: h,
            lines: t.lines,
            uncorrected: false,
        }
    };
    // Teeth are independent: split them over the cores.
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 8);
    let chunk = raw.len().div_ceil(threads).max(1);
    let out: Vec<WTooth> = std::thread::scope(|sc| {
        let jobs: Vec<_> = raw
            .chunks(chunk)
            .zip(prev.chunks(chunk))
            .map(|(r, q)| {
                sc.spawn(move || r.iter().zip(q).map(|(t, q)| one(t, q)).collect::<Vec<_>>())
            })
            .collect();
        jobs.into_iter()
            .flat_map(|j| j.join().unwrap_or_default())
            .collect()
    });
    if out.len() != raw.len() {
        return None;
    }
    Some(out)
}

/// The parameters of teeth in world coordinates (module doc).
fn params_of(mut teeth: Vec<WTooth>, unmappable: usize) -> ThreadParams {
    let Some(d) = axis_direction(&teeth) else {
        return ThreadParams {
            pitch: None,
            pitch_upper: None,
            pitch_lower: None,
            major_diameter: None,
            minor_diameter: None,
            pitch_diameter: None,
            effective_diameter: None,
            flank_angle: None,
            half_angle_left: None,
            half_angle_right: None,
            axis_direction: None,
            teeth: vec![],
            unmappable_teeth: unmappable + teeth.len(),
        };
    };
    teeth.sort_by(|a, b| {
        (a.side == Side::Lower)
            .cmp(&(b.side == Side::Lower))
            .then(a.apex.dot(d).total_cmp(&b.apex.dot(d)))
    });
    let angles = tooth_angles(&teeth, d);
    let (pitch, row_est, per_pitch) = pitches(&teeth, d);
    let pitch_points = pitch_points(&teeth, &angles, pitch);

    let crests: Vec<Option<V>> = teeth.iter().map(|t| t.crest).collect();
    let roots: Vec<Option<V>> = teeth.iter().map(|t| t.root).collect();
    let (major, per_major) = diameter(&teeth, &crests);
    let (minor, per_minor) = diameter(&teeth, &roots);
    let (pd, per_pd) = diameter(&teeth, &pitch_points);
    let effective = effective_diameter(major, minor);

    let inc: Vec<f64> = angles.iter().map(|a| a.included).collect();
    let hl: Vec<f64> = angles.iter().map(|a| a.half[0]).collect();
    let hr: Vec<f64> = angles.iter().map(|a| a.half[1]).collect();

    let per_tooth = teeth
        .iter()
        .enumerate()
        .map(|(i, t)| ToothParams {
            side: match t.side {
                Side::Upper => "upper",
                Side::Lower => "lower",
            },
            apex_mm: t.apex.arr(),
            crest_mm: t.crest.map(V::arr),
            root_mm: t.root.map(V::arr),
            pitch_point_mm: pitch_points[i].map(V::arr),
            flank_angle_deg: angles[i].included,
            half_angles_deg: angles[i].half,
            pitch_mm: per_pitch[i],
            major_diameter_mm: per_major[i],
            minor_diameter_mm: per_minor[i],
            pitch_diameter_mm: per_pd[i],
            left_line: t.lines.0,
            right_line: t.lines.1,
        })
        .collect();

    ThreadParams {
        pitch,
        pitch_upper: row_est[0],
        pitch_lower: row_est[1],
        major_diameter: major,
        minor_diameter: minor,
        pitch_diameter: pd,
        effective_diameter: effective,
        flank_angle: robust_mean(&inc, FLOOR_DEG),
        half_angle_left: robust_mean(&hl, FLOOR_DEG),
        half_angle_right: robust_mean(&hr, FLOOR_DEG),
        axis_direction: Some(d.arr()),
        teeth: per_tooth,
        unmappable_teeth: unmappable,
    }
}

/// The axis direction: the crest lines of both profiles (apex lines where a profile
/// has fewer than two crest points), averaged; `None` when neither gives a line.
fn axis_direction(teeth: &[WTooth]) -> Option<V> {
    let mut dirs: Vec<V> = vec![];
    for side in [Side::Upper, Side::Lower] {
        let crests: Vec<V> = teeth
            .iter()
            .filter(|t| t.side == side)
            .filter_map(|t| t.crest)
            .collect();
        let pts = if crests.len() >= 2 {
            crests
        } else {
            teeth
                .iter()
                .filter(|t| t.side == side)
                .map(|t| t.apex)
                .collect()
        };
        if let Some(l) = robust_line(&pts, FLOOR_MM) {
            dirs.push(l.d);
        }
    }
    match dirs.as_slice() {
        [] => None,
        [d] => Some(*d),
        [a, b, ..] => {
            let b = if a.dot(*b) < 0.0 { b.scale(-1.0) } else { *b };
            Some(a.add(b).unit())
        }
    }
}

/// A tooth's angles, and its ridge width per unit depth.
struct Ang {
    included: f64,
    half: [f64; 2],
    inward: V,
    width_per_depth: f64,
}

/// Each tooth's angles against the axis direction `d`.
fn tooth_angles(teeth: &[WTooth], d: V) -> Vec<Ang> {
    let nrm = d.perp();
    teeth
        .iter()
        .map(|t| {
            let mid = t.left.p.add(t.right.p).scale(0.5);
            let out = if t.apex.sub(mid).dot(nrm) >= 0.0 {
                nrm
            } else {
                nrm.scale(-1.0)
            };
            let inward = |u: V| if u.dot(out) > 0.0 { u.scale(-1.0) } else { u };
            let (ul, ur) = (inward(t.left.d), inward(t.right.d));
            let half = |u: V| u.dot(d).abs().atan2(u.dot(nrm).abs()).to_degrees();
            let axial_per_depth = |u: V| u.dot(d) / u.dot(out).abs().max(1e-12);
            Ang {
                included: ul.dot(ur).clamp(-1.0, 1.0).acos().to_degrees(),
                half: [half(ul), half(ur)],
                inward: out.scale(-1.0),
                width_per_depth: (axial_per_depth(ur) - axial_per_depth(ul)).abs(),
            }
        })
        .collect()
}

/// Pitch per profile, the teeth of both indexed by one pitch: the combined pitch,
/// the upper and lower profiles' own, and each tooth's distance to the next apex.
#[allow(clippy::type_complexity)]
fn pitches(teeth: &[WTooth], d: V) -> (Option<Estimate>, [Option<Estimate>; 2], Vec<Option<f64>>) {
    let mut per_pitch = vec![None; teeth.len()];
    let mut rows = vec![];
    let mut row_est = [None, None];
    let profile = |side: Side| -> Vec<usize> {
        (0..teeth.len())
            .filter(|&i| teeth[i].side == side)
            .collect()
    };
    let gaps: Vec<f64> = [Side::Upper, Side::Lower]
        .into_iter()
        .flat_map(|side| {
            let a: Vec<f64> = profile(side)
                .iter()
                .map(|&i| teeth[i].apex.dot(d))
                .collect();
            a.windows(2).map(|w| w[1] - w[0]).collect::<Vec<_>>()
        })
        .collect();
    let p0 = index_pitch(&gaps).unwrap_or(f64::NAN);
    for (si, side) in [Side::Upper, Side::Lower].into_iter().enumerate() {
        let idx = profile(side);
        if idx.len() < 2 {
            continue;
        }
        let axial: Vec<f64> = idx.iter().map(|&i| teeth[i].apex.dot(d)).collect();
        let (row, per) = row_pitch(&axial, p0);
        for (j, &i) in idx.iter().enumerate() {
            per_pitch[i] = per[j];
        }
        if let Some(r) = row {
            row_est[si] = Some(r.estimate());
            rows.push(r);
        }
    }
    (combine_pitch(&rows), row_est, per_pitch)
}

/// Pitch-line points: on each tooth, the depth below its apex where its ridge is
/// half a pitch wide.
fn pitch_points(teeth: &[WTooth], angles: &[Ang], pitch: Option<Estimate>) -> Vec<Option<V>> {
    teeth
        .iter()
        .zip(angles)
        .map(|(t, a)| {
            let p = pitch?.value;
            (a.width_per_depth > 1e-9)
                .then(|| t.apex.add(a.inward.scale(0.5 * p / a.width_per_depth)))
        })
        .collect()
}

/// A diameter: points of one profile against the line through the other's, both
/// ways, and each tooth's own distance.
fn diameter(teeth: &[WTooth], pts: &[Option<V>]) -> (Option<Estimate>, Vec<Option<f64>>) {
    let mut per = vec![None; teeth.len()];
    let of = |side: Side| -> Vec<(usize, V)> {
        (0..teeth.len())
            .filter(|&i| teeth[i].side == side)
            .filter_map(|i| pts[i].map(|p| (i, p)))
            .collect()
    };
    let (up, lo) = (of(Side::Upper), of(Side::Lower));
    let line = |v: &[(usize, V)]| robust_line(&v.iter().map(|p| p.1).collect::<Vec<_>>(), FLOOR_MM);
    let (Some(lu), Some(ll)) = (line(&up), line(&lo)) else {
        return (None, per);
    };
    let mut ways = [None, None];
    for (w, (pts, other)) in [(&up, &ll), (&lo, &lu)].into_iter().enumerate() {
        let vals: Vec<f64> = pts
            .iter()
            .map(|&(i, p)| {
                let v = other.offset(p).abs();
                per[i] = Some(v);
                v
            })
            .collect();
        ways[w] = robust_mean(&vals, FLOOR_MM);
    }
    (mean_of_two(ways[0], ways[1]), per)
}

/// The effective diameter, (major + minor) / 2 (module doc).
fn effective_diameter(major: Option<Estimate>, minor: Option<Estimate>) -> Option<Estimate> {
    major.zip(minor).map(|(a, b)| Estimate {
        value: 0.5 * (a.value + b.value),
        uncertainty: a
            .uncertainty
            .zip(b.uncertainty)
            .map(|(x, y)| 0.5 * (x * x + y * y).sqrt()),
        n: a.n.min(b.n),
        rejected: a.rejected.max(b.rejected),
    })
}
