//! Crest and root points of the teeth (seed 000 section 4.2), measured from the
//! profile's apex curve.

use super::*;

/// Margin of the depth gates of crest and root candidates (`flat_points`),
/// 1/256 px: 2 px for the blur-rounded ends of the flanks' straight parts.
pub const FLAT_MARGIN_Q8: i64 = 2 * 256;

/// Crest or root candidates this close to the deepest one (in depth) belong to the
/// same surface, 1/256 px (0.5 px: the pieces of a crest broken by a grain).
pub const FLAT_BAND_Q8: i64 = 128;

impl SegmentStore {
    /// Crest and root points of the teeth of one profile (seed 000 section 4.2: the
    /// crest and root points of each tooth). Depth is measured from the profile's
    /// apex curve (the quadratic through its first, middle and last apex across
    /// their chord; the line through first and last with two teeth, the nominal axis
    /// with one) towards the rod, so neither a tilted axis nor a lens's bow of the
    /// profile moves a gate.
    ///
    /// - crest of a tooth: flat-class segments axially between its two flanks'
    ///   centroids, at a depth between the apex and the flanks' outer ends;
    /// - root after it: flat-class segments axially between its right flank and the
    ///   next left flank, at a depth between the flanks' inner ends and the root
    ///   vertex (the intersection of those two flank lines).
    ///
    /// Of the candidates the deepest is the surface: contamination on a backlit
    /// silhouette only adds opacity, so a grain on a crest, a filing in a root or a
    /// background particle in a groove has its flat-class outline outward of the
    /// true crest or root, never inward (DESIGN, pitfalls). The point is the
    /// centroid of the candidates within [`FLAT_BAND_Q8`] of the deepest.
    pub(super) fn flat_points(&self, axis: u8, side: Side, segs: &[Component], out: &mut Vision) {
        let flat = if side == Side::Upper {
            UPPER_FLAT
        } else {
            LOWER_FLAT
        };
        let class = crate::vision::types::class_id(axis, flat);
        // Outward direction of the profile (y up) -> image frame (y down), Q30.
        let (s, c) = sin_cos_q30(kind_normal_mdeg(flat, axis_mdeg(axis), self.half_mdeg()));
        let outward = (c, -s);
        let apexes = || out.teeth.iter().filter(|t| t.side == side).map(|t| t.apex);
        let (Some(first), Some(last)) = (apexes().next(), apexes().next_back()) else {
            return;
        };
        // Axis direction (Q30, image frame): first to last apex, or the nominal one.
        let (dx, dy) = (
            i64::from(last.x_q8) - i64::from(first.x_q8),
            i64::from(last.y_q8) - i64::from(first.y_q8),
        );
        let len = (i128::from(dx) * i128::from(dx) + i128::from(dy) * i128::from(dy))
            .unsigned_abs()
            .isqrt() as i64;
        let dir = if len >= 16 * 256 {
            // |dx|, |dy| <= len < 2^25: the shifted values fit i64.
            ((dx << 30) / len, (dy << 30) / len)
        } else {
            (-outward.1, outward.0)
        };
        // Inward normal: perpendicular to the axis, against the nominal outward.
        let mut inward = (-dir.1, dir.0);
        if i128::from(inward.0) * i128::from(outward.0)
            + i128::from(inward.1) * i128::from(outward.1)
            > 0
        {
            inward = (-inward.0, -inward.1);
        }
        let origin = (i64::from(first.x_q8), i64::from(first.y_q8));
        // Depth from the chord (towards the rod) and axial position, 1/256 px.
        let chord = |x: i64, y: i64| {
            let (px, py) = (x - origin.0, y - origin.1);
            (
                (px * inward.0 + py * inward.1) >> 30,
                (px * dir.0 + py * dir.1) >> 30,
            )
        };
        // The apex curve in that frame: the quadratic through the first, middle and
        // last apex (all within the apex tolerance of the profile's robust curve,
        // `drop_irregular`), which follows the bow of a distorted or slanted image.
        let count = apexes().count();
        let curve = apexes()
            .nth(count / 2)
            .filter(|_| count >= 3 && len >= 16 * 256)
            .and_then(|mid| {
                let uv = |p: Point| {
                    let (d, u) = chord(i64::from(p.x_q8), i64::from(p.y_q8));
                    (i128::from(u), i128::from(d))
                };
                ApexCurve::through([uv(first), uv(mid), uv(last)], 3)
            })
            .unwrap_or(ApexCurve {
                p: [(0, 0); 3],
                n: 1,
            });
        // Depth (towards the rod, from the apex curve) and axial position, 1/256 px.
        let project = |x: i64, y: i64| {
            let (d, u) = chord(x, y);
            let depth = curve.residual(i128::from(u), i128::from(d));
            (i64::try_from(depth).unwrap_or(i64::MAX), u)
        };
        let at = |p: &Point| project(i64::from(p.x_q8), i64::from(p.y_q8));
        let line = |i: u8| out.lines.get(usize::from(i));
        // Shallowest and deepest end of a flank line.
        let ends = |l: &FlankLine| {
            let (a, b) = (at(&l.ends[0]).0, at(&l.ends[1]).0);
            (a.min(b), a.max(b))
        };
        let pick = |axial: (i64, i64), depth: (i64, i64)| -> Option<Point> {
            let (lo, hi) = (axial.0.min(axial.1), axial.0.max(axial.1));
            let within = |min: u32| {
                segs.iter()
                    .filter(move |sg| sg.class == class && sg.count() >= min)
                    .filter_map(move |sg| {
                        let (cx, cy) = centroid(&sg.moments);
                        let (d, u) = project(cx, cy);
                        (u > lo && u < hi && d >= depth.0 && d <= depth.1).then_some((d, sg))
                    })
            };
            // Full fragments if there are any, else the narrow ones.
            let min = if within(MIN_FLAT_POINTS).next().is_some() {
                MIN_FLAT_POINTS
            } else {
                MIN_NARROW_FLAT_POINTS
            };
            let cands = || within(min);
            let deepest = cands().map(|(d, _)| d).max()?;
            let mut m = Moments::default();
            for (_, sg) in cands().filter(|&(d, _)| d >= deepest - FLAT_BAND_Q8) {
                m.add(&sg.moments);
            }
            (m.n > 0).then(|| {
                let (x, y) = centroid(&m);
                Point {
                    x_q8: x as i32,
                    y_q8: y as i32,
                }
            })
        };
        let mut filled: Vec<
            (Option<Point>, Option<Point>),
            { threadcam_protocol::features::MAX_TEETH },
        > = Vec::new();
        for t in out.teeth.iter() {
            let mut crest = None;
            let mut root = None;
            if t.side == side
                && let (Some(l), Some(r)) = (line(t.left), line(t.right))
            {
                let outer = ends(l).0.max(ends(r).0);
                crest = pick(
                    (at(&l.centroid).1, at(&r.centroid).1),
                    (-FLAT_MARGIN_Q8, outer + FLAT_MARGIN_Q8),
                );
                // The next left flank of this profile along the axis.
                let ru = at(&r.centroid).1;
                let next = out
                    .lines
                    .iter()
                    .filter(|n| n.side == side && n.hand == Hand::Left)
                    .map(|n| (at(&n.centroid).1, n))
                    .filter(|&(u, _)| u > ru)
                    .min_by_key(|&(u, _)| u);
                if let Some((nu, n)) = next
                    && let Some(vertex) = intersect(r, n)
                {
                    let inner = ends(r).1.min(ends(n).1);
                    root = pick(
                        (ru, nu),
                        (inner - FLAT_MARGIN_Q8, at(&vertex).0 + FLAT_MARGIN_Q8),
                    );
                }
            }
            let _ = filled.push((crest, root));
        }
        for (t, (crest, root)) in out.teeth.iter_mut().zip(filled) {
            if t.side == side {
                t.crest = crest;
                t.root = root;
            }
        }
    }
}
