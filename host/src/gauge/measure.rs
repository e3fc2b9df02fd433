//! Measuring a backlit gauge block in an image: sub-pixel edges, mapped to world mm
//! through the calibration (distortion included), then the block's sides.
//!
//! Edges: along every row (for edges within 45 degrees of vertical) and every column
//! (the others), a crossing of the local mid level between the grey levels
//! [`PLATEAU_PX`] px either side; the crossing is interpolated linearly between the two
//! bracketing pixels. For a symmetric blur the 50 % level lies on the true edge in any
//! scan direction. The points are mapped to world mm, ordered by angle around their
//! centroid (the block is convex), split into `sides` chains by Douglas-Peucker, each
//! chain trimmed by [`TRIM_FRACTION`] at both ends (blurred corners), and fitted with a
//! total-least-squares line.
//!
//! Pin (a cylinder across the field, issue 17 item 5): the edge points split by the
//! sign of their gradient along the mean edge normal into the two silhouette edges,
//! each fitted with a total-least-squares line in the plate; their offsets across the
//! axis are the apparent edges, inverted through the calibrated projection
//! ([`pin_diameter`]).
//!
//! Length: the pair of opposite sides (of four) whose separation is nearest the
//! nominal; the separation is the mean of the distances from each side's centroid to
//! the other side's line. Angle: the interior angle, at the vertex of two fitted sides
//! (of three), nearest the nominal.

use crate::calib::WorldMap;
use crate::calib::detect::GreyF32;

/// Distance of the plateau samples either side of a crossing, px.
pub const PLATEAU_PX: isize = 4;
/// Fraction of each side trimmed at both ends.
pub const TRIM_FRACTION: f64 = 0.12;

/// Why a block could not be measured.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GaugeError {
    /// Not enough edge points.
    #[error("only {0} edge points found: no backlit block in the image?")]
    FewEdges(usize),
    /// The outline does not split into the expected sides.
    #[error("the outline does not split into {0} straight sides")]
    Sides(usize),
}

/// Which feature is measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Block {
    /// Length between the measuring faces (a 4-sided block), mm nominal.
    Length(f64),
    /// Angle at a vertex (a 3-sided block), degrees nominal.
    Angle(f64),
}

type P = (f64, f64);

/// Fraction of the image taken as surely inside the block: the dark level is the grey
/// level at this quantile (0.01 %; the blocks cover 0.5-5 % of a gauge image).
pub const DARK_QUANTILE: f64 = 1e-4;

/// The candidate threshold: midway between the block's level (the [`DARK_QUANTILE`]
/// quantile) and the background's (the median; the block covers less than half the
/// image). Not Otsu's: a small block under uneven light (20 % fall-off, vignetting) is
/// a minor mode beside the wide background, and Otsu then splits the background
/// itself, at a level the block's edges on the darker side of the image never cross
/// (5 mm and 45 degree blocks right of centre were lost that way).
fn dark_background_threshold(img: &GreyF32) -> f64 {
    let mut hist = [0usize; 256];
    for y in 0..img.height() as isize {
        for x in 0..img.width() as isize {
            let v = img.get(x, y).clamp(0.0, 255.0) as usize;
            if let Some(h) = hist.get_mut(v) {
                *h += 1;
            }
        }
    }
    let total: usize = hist.iter().sum();
    let quantile = |q: f64| -> f64 {
        let want = ((total as f64 * q).ceil() as usize).max(1);
        let mut acc = 0usize;
        for (t, h) in hist.iter().enumerate() {
            acc += *h;
            if acc >= want {
                return t as f64;
            }
        }
        255.0
    };
    0.5 * (quantile(DARK_QUANTILE) + quantile(0.5))
}

/// The candidate threshold for an object that may cover most of the image (a gauge
/// pin across the field): midway between the darkest and the brightest
/// [`DARK_QUANTILE`] quantiles.
fn dark_bright_threshold(img: &GreyF32) -> f64 {
    let mut hist = [0usize; 256];
    for y in 0..img.height() as isize {
        for x in 0..img.width() as isize {
            let v = img.get(x, y).clamp(0.0, 255.0) as usize;
            if let Some(h) = hist.get_mut(v) {
                *h += 1;
            }
        }
    }
    let total: usize = hist.iter().sum();
    let want = ((total as f64 * DARK_QUANTILE).ceil() as usize).max(1);
    let mut acc = 0usize;
    let mut dark = 0.0;
    for (t, h) in hist.iter().enumerate() {
        acc += *h;
        if acc >= want {
            dark = t as f64;
            break;
        }
    }
    acc = 0;
    let mut bright = 255.0;
    for (t, h) in hist.iter().enumerate().rev() {
        acc += *h;
        if acc >= want {
            bright = t as f64;
            break;
        }
    }
    0.5 * (dark + bright)
}

/// Sub-pixel edge points (px) of the dark block.
pub fn edge_points(img: &GreyF32) -> Vec<P> {
    edge_points_at(img, dark_background_threshold(img))
        .into_iter()
        .map(|e| e.0)
        .collect()
}

/// Sub-pixel edge points (px) for the candidate threshold `t0`, each with the image
/// gradient (central differences, grey levels per 2 px) at its nearest pixel.
fn edge_points_at(img: &GreyF32, t0: f64) -> Vec<(P, P)> {
    let (w, h) = (img.width() as isize, img.height() as isize);
    let mut out = Vec::new();
    let k = PLATEAU_PX;
    for horizontal in [true, false] {
        let (n_lines, n_along) = if horizontal { (h, w) } else { (w, h) };
        for line in 0..n_lines {
            let at = |s: isize| -> f64 {
                if horizontal {
                    img.get(s, line) as f64
                } else {
                    img.get(line, s) as f64
                }
            };
            for s in k..n_along - k - 1 {
                let (a, b) = (at(s), at(s + 1));
                if (a - t0) * (b - t0) > 0.0 || a == b {
                    continue;
                }
                let (lo, hi) = (at(s - k), at(s + 1 + k));
                if (hi - lo).abs() < 0.5 * (t0 * 0.5) {
                    continue;
                }
                let mid = 0.5 * (lo + hi);
                // The bracketing pair for the local mid level, near s.
                let mut pos = None;
                for q in s - 2..=s + 2 {
                    let (u, v) = (at(q), at(q + 1));
                    if (u - mid) * (v - mid) <= 0.0 && u != v {
                        pos = Some(q as f64 + (mid - u) / (v - u));
                        break;
                    }
                }
                let Some(p) = pos else { continue };
                // Keep only edges scanned within 45 degrees of their normal.
                let pi = p.round() as isize;
                let (gx, gy) = if horizontal {
                    (
                        at(pi + 1) - at(pi - 1),
                        img.get(pi, line + 1) as f64 - img.get(pi, line - 1) as f64,
                    )
                } else {
                    (
                        img.get(line + 1, pi) as f64 - img.get(line - 1, pi) as f64,
                        at(pi + 1) - at(pi - 1),
                    )
                };
                let along = if horizontal {
                    gx.abs() >= gy.abs()
                } else {
                    gy.abs() > gx.abs()
                };
                if !along {
                    continue;
                }
                out.push(if horizontal {
                    ((p, line as f64), (gx, gy))
                } else {
                    ((line as f64, p), (gx, gy))
                });
            }
        }
    }
    out
}

fn line_fit(pts: &[P]) -> Option<(P, P)> {
    let n = pts.len() as f64;
    if pts.len() < 5 {
        return None;
    }
    let c = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p.0 - c.0, p.1 - c.1);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let ang = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    Some((c, (ang.cos(), ang.sin())))
}

fn dist_to_line(p: P, l: &(P, P)) -> f64 {
    let (c, d) = l;
    ((p.0 - c.0) * d.1 - (p.1 - c.1) * d.0).abs()
}

/// Splits a closed ordered chain into `n` chains at `n` vertices (Douglas-Peucker
/// style: the farthest point from the centroid, then repeatedly the point farthest
/// from the chord of the longest-deviation chain).
fn split(pts: &[P], n: usize) -> Option<Vec<Vec<P>>> {
    let m = pts.len();
    let c = (
        pts.iter().map(|p| p.0).sum::<f64>() / m as f64,
        pts.iter().map(|p| p.1).sum::<f64>() / m as f64,
    );
    let far = (0..m).max_by(|a, b| {
        let da = pts.get(*a).map_or(0.0, |p| (p.0 - c.0).hypot(p.1 - c.1));
        let db = pts.get(*b).map_or(0.0, |p| (p.0 - c.0).hypot(p.1 - c.1));
        da.total_cmp(&db)
    })?;
    let mut cuts = vec![far];
    while cuts.len() < n {
        cuts.sort_unstable();
        let mut best: Option<(f64, usize)> = None;
        for (ci, &a) in cuts.iter().enumerate() {
            let b = *cuts.get((ci + 1) % cuts.len())?;
            let len = if b > a { b - a } else { b + m - a };
            let (pa, pb) = (*pts.get(a)?, *pts.get(b)?);
            let chord = ((pb.0 - pa.0), (pb.1 - pa.1));
            let cl = chord.0.hypot(chord.1);
            for o in 1..len {
                let k = (a + o) % m;
                let p = *pts.get(k)?;
                let d = if cl > 1e-12 {
                    ((p.0 - pa.0) * chord.1 - (p.1 - pa.1) * chord.0).abs() / cl
                } else {
                    (p.0 - pa.0).hypot(p.1 - pa.1)
                };
                if best.is_none_or(|x| d > x.0) {
                    best = Some((d, k));
                }
            }
        }
        cuts.push(best?.1);
    }
    cuts.sort_unstable();
    let mut out = Vec::new();
    for (ci, &a) in cuts.iter().enumerate() {
        let b = *cuts.get((ci + 1) % cuts.len())?;
        let len = if b > a { b - a } else { b + m - a };
        let trim = ((len as f64) * TRIM_FRACTION).ceil() as usize;
        let chain: Vec<P> = (trim..len.saturating_sub(trim))
            .filter_map(|o| pts.get((a + o) % m).copied())
            .collect();
        out.push(chain);
    }
    Some(out)
}

/// Measures `block` in `img` through `map`; the result in mm or degrees.
pub fn measure_block(img: &GreyF32, map: &WorldMap, block: Block) -> Result<f64, GaugeError> {
    let px = edge_points(img);
    let mut world: Vec<P> = px
        .iter()
        .filter_map(|p| map.pixel_to_world(p.0, p.1).ok())
        .collect();
    if world.len() < 40 {
        return Err(GaugeError::FewEdges(world.len()));
    }
    let n = world.len() as f64;
    let c = (
        world.iter().map(|p| p.0).sum::<f64>() / n,
        world.iter().map(|p| p.1).sum::<f64>() / n,
    );
    world.sort_by(|a, b| {
        (a.1 - c.1)
            .atan2(a.0 - c.0)
            .total_cmp(&(b.1 - c.1).atan2(b.0 - c.0))
    });
    let sides = match block {
        Block::Length(_) => 4,
        Block::Angle(_) => 3,
    };
    let chains = split(&world, sides).ok_or(GaugeError::Sides(sides))?;
    let lines: Vec<(P, P)> = chains
        .iter()
        .map(|ch| line_fit(ch))
        .collect::<Option<Vec<_>>>()
        .ok_or(GaugeError::Sides(sides))?;
    match block {
        Block::Length(nominal) => {
            let mut best: Option<f64> = None;
            for i in 0..2 {
                let (a, b) = (i, i + 2);
                let (la, lb) = (
                    lines.get(a).ok_or(GaugeError::Sides(4))?,
                    lines.get(b).ok_or(GaugeError::Sides(4))?,
                );
                let sep = 0.5 * (dist_to_line(la.0, lb) + dist_to_line(lb.0, la));
                if best.is_none_or(|x| (sep - nominal).abs() < (x - nominal).abs()) {
                    best = Some(sep);
                }
            }
            best.ok_or(GaugeError::Sides(4))
        }
        Block::Angle(nominal) => {
            // Vertices between consecutive sides; interior angle from the two sides'
            // centroids as seen from the vertex.
            let mut best: Option<f64> = None;
            for i in 0..3 {
                let (l1, l2) = (
                    lines.get(i).ok_or(GaugeError::Sides(3))?,
                    lines.get((i + 1) % 3).ok_or(GaugeError::Sides(3))?,
                );
                let den = l1.1.0 * l2.1.1 - l1.1.1 * l2.1.0;
                if den.abs() < 1e-12 {
                    return Err(GaugeError::Sides(3));
                }
                let t = ((l2.0.0 - l1.0.0) * l2.1.1 - (l2.0.1 - l1.0.1) * l2.1.0) / den;
                let v = (l1.0.0 + t * l1.1.0, l1.0.1 + t * l1.1.1);
                let a = (l1.0.0 - v.0, l1.0.1 - v.1);
                let b = (l2.0.0 - v.0, l2.0.1 - v.1);
                // Project onto the line directions so the angle is between the lines.
                let da = if a.0 * l1.1.0 + a.1 * l1.1.1 >= 0.0 {
                    l1.1
                } else {
                    (-l1.1.0, -l1.1.1)
                };
                let db = if b.0 * l2.1.0 + b.1 * l2.1.1 >= 0.0 {
                    l2.1
                } else {
                    (-l2.1.0, -l2.1.1)
                };
                let ang = (da.0 * db.1 - da.1 * db.0)
                    .abs()
                    .atan2(da.0 * db.0 + da.1 * db.1)
                    .to_degrees();
                if best.is_none_or(|x| (ang - nominal).abs() < (x - nominal).abs()) {
                    best = Some(ang);
                }
            }
            best.ok_or(GaugeError::Sides(3))
        }
    }
}

/// A gauge pin's measurement.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PinMeasurement {
    /// The true diameter through the projection model (the apparent one with
    /// `planar`), mm.
    pub diameter_mm: f64,
    /// The diameter seen in the plate plane (the separation of the two fitted edges),
    /// mm: what an uncorrected measurement reports.
    pub apparent_mm: f64,
    /// The axis's plate position across its direction, mm (from the plate origin,
    /// along the edges' normal).
    pub axis_offset_mm: f64,
    /// The edges' direction in the plate, degrees from world x.
    pub axis_angle_deg: f64,
    /// `telecentric`, `perspective`, or `planar` (no correction).
    pub model: &'static str,
    /// Edge points used per edge.
    pub edge_points: [usize; 2],
}

/// The true radius and axis offset of a cylinder whose apparent edges in the plate are
/// at `q` (offsets across the axis direction, mm), its axis in the plane `z = z0`
/// (world mm, z = x × y of the plate), seen from the 2-D section `(eye_n, eye_z)` of
/// the projection (module doc of `threadcam_hil_sim::render::pin` for the
/// forward model):
///
/// - perspective (`eye` = camera centre `(c_n, h)`): the two rays from `C` through
///   `(q_i, 0)` are tangent to the section circle, so its centre `A` lies on their
///   bisector, at `z0`; `r` is the distance from `A` to either ray. Exact.
/// - telecentric (`eye` = view direction `(v_n, v_z)`): the two tangents are parallel
///   to it, `2 r = |q_2 - q_1| v_z / |(v_n, v_z)|`, the axis midway. Exact.
///
/// Returns `(r, axis offset)`, `None` if degenerate.
pub fn pin_radius(q: [f64; 2], eye: (f64, f64), perspective: bool, z0: f64) -> Option<(f64, f64)> {
    let (q1, q2) = (q[0].min(q[1]), q[0].max(q[1]));
    if perspective {
        let (cn, h) = eye;
        if h == 0.0 {
            return None;
        }
        let ray = |qi: f64| -> (f64, f64) {
            let (dx, dz) = (qi - cn, -h);
            let n = dx.hypot(dz);
            (dx / n, dz / n)
        };
        let (u1, u2) = (ray(q1), ray(q2));
        let b = (u1.0 + u2.0, u1.1 + u2.1);
        if b.1 == 0.0 {
            return None;
        }
        let t = (z0 - h) / b.1;
        let a = (cn + t * b.0, h + t * b.1);
        let r = ((a.0 - cn) * u1.1 - (a.1 - h) * u1.0).abs();
        (r.is_finite() && r > 0.0).then_some((r, a.0))
    } else {
        let (vn, vz) = eye;
        let n = vn.hypot(vz);
        if n == 0.0 || vz == 0.0 {
            return None;
        }
        let r = 0.5 * (q2 - q1) * vz.abs() / n;
        // The axis point (y0, z0) projects along v to y0 - (v_n / v_z) z0 (the middle).
        let mid = 0.5 * (q1 + q2) + vn / vz * z0;
        (r.is_finite() && r > 0.0).then_some((r, mid))
    }
}

/// Measures a gauge pin lying across the field with its axis in the plate plane: its
/// two silhouette edges, mapped to the plate, inverted through the calibrated
/// projection (`planar`: no correction, the apparent diameter).
pub fn pin_diameter(
    img: &GreyF32,
    map: &WorldMap,
    planar: bool,
) -> Result<PinMeasurement, GaugeError> {
    let t0 = dark_bright_threshold(img);
    let px = edge_points_at(img, t0);
    // Mean edge normal (dark -> bright gradient direction, doubled angle: the two
    // edges' gradients are opposite), in pixels.
    let (mut c2, mut s2) = (0.0, 0.0);
    for (_, g) in &px {
        let a = g.1.atan2(g.0);
        let m = g.0.hypot(g.1);
        c2 += m * (2.0 * a).cos();
        s2 += m * (2.0 * a).sin();
    }
    let a = 0.5 * s2.atan2(c2);
    let nrm = (a.cos(), a.sin());
    let mut sides: [Vec<P>; 2] = [Vec::new(), Vec::new()];
    for (p, g) in &px {
        let Ok(w) = map.pixel_to_world(p.0, p.1) else {
            continue;
        };
        let k = usize::from(g.0 * nrm.0 + g.1 * nrm.1 < 0.0);
        if let Some(side) = sides.get_mut(k) {
            side.push(w);
        }
    }
    let counts = [sides[0].len(), sides[1].len()];
    if counts.iter().any(|&n| n < 20) {
        return Err(GaugeError::FewEdges(counts[0].min(counts[1])));
    }
    let l1 = line_fit(&sides[0]).ok_or(GaugeError::Sides(2))?;
    let l2 = line_fit(&sides[1]).ok_or(GaugeError::Sides(2))?;
    // Common direction (l2's aligned with l1's), its normal in the plate.
    let d2 = if l1.1.0 * l2.1.0 + l1.1.1 * l2.1.1 >= 0.0 {
        l2.1
    } else {
        (-l2.1.0, -l2.1.1)
    };
    let d = {
        let (x, y) = (l1.1.0 + d2.0, l1.1.1 + d2.1);
        let n = x.hypot(y);
        (x / n, y / n)
    };
    let n = (-d.1, d.0);
    // Offsets of each edge across the axis: its centroid, and the other line's
    // centroid distance, averaged (the blocks' separation rule).
    let q = [l1.0.0 * n.0 + l1.0.1 * n.1, l2.0.0 * n.0 + l2.0.1 * n.1];
    let apparent = 0.5 * (dist_to_line(l1.0, &l2) + dist_to_line(l2.0, &l1));
    let mid = 0.5 * (q[0] + q[1]);
    let half = 0.5 * apparent;
    let q = [mid - half, mid + half];
    let axis_angle_deg = d.1.atan2(d.0).to_degrees();
    if planar {
        return Ok(PinMeasurement {
            diameter_mm: apparent,
            apparent_mm: apparent,
            axis_offset_mm: mid,
            axis_angle_deg,
            model: "planar",
            edge_points: counts,
        });
    }
    let (proj, _) = map.projection();
    let eye = map.eye();
    let perspective = proj == crate::calib::Projection::Perspective;
    let z0 = if perspective {
        map.axis_plane_offset_mm() * eye[2].signum()
    } else {
        0.0
    };
    let (r, y0) = pin_radius(q, (eye[0] * n.0 + eye[1] * n.1, eye[2]), perspective, z0)
        .ok_or(GaugeError::Sides(2))?;
    Ok(PinMeasurement {
        diameter_mm: 2.0 * r,
        apparent_mm: apparent,
        axis_offset_mm: y0,
        axis_angle_deg,
        model: proj.name(),
        edge_points: counts,
    })
}
