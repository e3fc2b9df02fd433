//! LREM (seed 000 section 3.5): each left flank matched with the next right flank
//! of its profile, the apex at their intersection, and the robust apex curve that
//! drops the teeth whose apex lies off it.

use super::*;

impl SegmentStore {
    pub(super) fn match_side(&self, axis: u8, side: Side, out: &mut Vision) {
        let half = self.half_mdeg();
        let flat = if side == Side::Upper {
            UPPER_FLAT
        } else {
            LOWER_FLAT
        };
        // Outward direction of the profile (y up) -> image frame (y down).
        let (s, c) = sin_cos_q30(kind_normal_mdeg(flat, axis_mdeg(axis), half));
        let outward = (c, -s);
        let line_u =
            |l: &FlankLine| axial(axis, i64::from(l.centroid.x_q8), i64::from(l.centroid.y_q8));
        let idx: Vec<(u8, Hand, i64), MAX_LINES> = out
            .lines
            .iter()
            .enumerate()
            .filter(|(_, l)| l.side == side)
            .map(|(i, l)| (i as u8, l.hand, line_u(l)))
            .collect();
        // Merge the left and right flanks of this profile by axial position.
        let mut seq: Vec<(u8, Hand, i64), MAX_LINES> = idx.clone();
        insertion_sort_by_key(&mut seq, |&(_, _, u)| u);
        // The frame's median flank length: a flank with less than half of it was cut
        // short (film, particle) and would place the apex poorly.
        let mut lens: Vec<u32, MAX_LINES> = out
            .lines
            .iter()
            .filter(|l| !l.partial)
            .map(|l| l.points)
            .collect();
        insertion_sort_by_key(&mut lens, |&n| n);
        let median = lens.get(lens.len() / 2).copied().unwrap_or(0);
        // And its median length (1/256 px): a left and a right flank of one tooth
        // meet within about 0.7 flank lengths of their centroids; a left flank paired
        // with the right flank of the next tooth (its own was lost) meets them more
        // than two lengths away.
        let mut lengths: Vec<i64, MAX_LINES> = out
            .lines
            .iter()
            .filter(|l| !l.partial)
            .map(|l| distance_q8(&l.ends[0], &l.ends[1]))
            .collect();
        insertion_sort_by_key(&mut lengths, |&n| n);
        let median_len = lengths.get(lengths.len() / 2).copied().unwrap_or(0);
        let mut k = 0;
        while let Some(&(li, hand, _)) = seq.get(k) {
            if hand != Hand::Left {
                out.counters.unmatched_flanks = out.counters.unmatched_flanks.saturating_add(1);
                k += 1;
                continue;
            }
            let Some(&(ri, Hand::Right, _)) = seq.get(k + 1) else {
                out.counters.unmatched_flanks = out.counters.unmatched_flanks.saturating_add(1);
                k += 1;
                continue;
            };
            k += 2;
            let (Some(l), Some(r)) = (
                out.lines.get(usize::from(li)),
                out.lines.get(usize::from(ri)),
            ) else {
                continue;
            };
            let Some(apex) = intersect(l, r) else {
                continue;
            };
            // The apex must lie outward of both flanks' centroids.
            let mid = (
                (i64::from(l.centroid.x_q8) + i64::from(r.centroid.x_q8)) / 2,
                (i64::from(l.centroid.y_q8) + i64::from(r.centroid.y_q8)) / 2,
            );
            let out_dot = (i64::from(apex.x_q8) - mid.0) * outward.0
                + (i64::from(apex.y_q8) - mid.1) * outward.1;
            let far = |line: &FlankLine| distance_q8(&line.centroid, &apex) * 4 > median_len * 5;
            if out_dot <= 0 || far(l) || far(r) {
                out.counters.unmatched_flanks = out.counters.unmatched_flanks.saturating_add(2);
                continue;
            }
            if l.partial || r.partial {
                out.counters.partial_teeth = out.counters.partial_teeth.saturating_add(1);
                continue;
            }
            if l.points.min(r.points).saturating_mul(2) < median {
                out.counters.short_flanks = out.counters.short_flanks.saturating_add(1);
                continue;
            }
            // Crest and root points: `flat_points`, once the apex line is known.
            let tooth = Tooth {
                side,
                left: li,
                right: ri,
                apex,
                crest: None,
                root: None,
            };
            if out.teeth.push(tooth).is_err() {
                out.counters.teeth_overflow = out.counters.teeth_overflow.saturating_add(1);
            }
        }
    }
}

/// Apexes of one profile lie on a smooth curve: in the world on a line (the crest
/// line of the flank-line intersections, tapered or not), in the image on that line
/// as the lens bends it (barrel or pincushion distortion: a low-order bow across the
/// frame) and as perspective or tilt slant it. A tooth whose apex is farther than
/// this from the robust curve through all of them (`drop_irregular`) is dropped,
/// 1/256 px (0.5 px, measured across the axis).
pub const APEX_TOLERANCE_Q8: i128 = 128;

/// Teeth a profile needs before the apex-curve test applies (a straight line).
pub const MIN_TEETH_FOR_LINE: usize = 4;

/// Teeth a profile needs before the apex curve is a quadratic in the axial
/// coordinate instead of a line: with three apexes on the candidate curve, the
/// median residual of the other three still rejects one outlier.
pub const MIN_TEETH_FOR_CURVE: usize = 6;

/// A line or quadratic `v = q(u)` through two or three points `(u, v)`, 1/256 px.
#[derive(Clone, Copy, Debug)]
pub(super) struct ApexCurve {
    pub(super) p: [(i128, i128); 3],
    /// Points used: 1 (constant), 2 (line) or 3 (quadratic).
    pub(super) n: u8,
}

impl ApexCurve {
    /// The curve through `p[..n]`; `None` if two of them share `u`.
    pub(super) fn through(p: [(i128, i128); 3], n: u8) -> Option<Self> {
        let [(u1, _), (u2, _), (u3, _)] = p;
        let distinct = match n {
            1 => true,
            2 => u1 != u2,
            _ => u1 != u2 && u1 != u3 && u2 != u3,
        };
        distinct.then_some(ApexCurve { p, n })
    }

    /// `v - q(u)`, 1/256 px (truncated). Exact integer Lagrange interpolation:
    /// coordinates below 2^24 (u16 pixels in 1/256 px), so differences below 2^25,
    /// the products of three of them and a coordinate below 2^100: i128.
    pub(super) fn residual(&self, u: i128, v: i128) -> i128 {
        let [(u1, v1), (u2, v2), (u3, v3)] = self.p;
        match self.n {
            1 => v - v1,
            2 => ((v - v1) * (u2 - u1) - (v2 - v1) * (u - u1)) / (u2 - u1),
            _ => {
                let d = (u1 - u2) * (u1 - u3) * (u2 - u3);
                let q = v1 * (u - u2) * (u - u3) * (u2 - u3) - v2 * (u - u1) * (u - u3) * (u1 - u3)
                    + v3 * (u - u1) * (u - u2) * (u1 - u2);
                (v * d - q) / d
            }
        }
    }
}

/// An [`ApexCurve`]'s residual as a fraction, `N / d` with `N = v d - (A u^2 + B u +
/// C)`: the same numerator and denominator as [`ApexCurve::residual`] computes, its
/// Lagrange products expanded once per curve (four multiplications per point
/// instead of a dozen). The least-median search needs no division per point: for an
/// integer `m >= 0`, `|N / d|` truncated is below `m` exactly when `|N| < m |d|`, and
/// truncation is monotone in `|N|`, so the median residual is the median `|N|`
/// divided once. Same bounds as [`ApexCurve::residual`]: `|v d|`, `|B u|` below
/// 2^100.
struct ExpandedCurve {
    d: i128,
    a: i128,
    b: i128,
    c: i128,
}

impl ExpandedCurve {
    fn of(curve: &ApexCurve) -> Self {
        let [(u1, v1), (u2, v2), (u3, v3)] = curve.p;
        match curve.n {
            1 => ExpandedCurve {
                d: 1,
                a: 0,
                b: 0,
                c: v1,
            },
            2 => {
                let d = u2 - u1;
                let s = v2 - v1;
                ExpandedCurve {
                    d,
                    a: 0,
                    b: s,
                    c: v1 * d - s * u1,
                }
            }
            _ => {
                let d = (u1 - u2) * (u1 - u3) * (u2 - u3);
                let (k1, k2, k3) = (v1 * (u2 - u3), -v2 * (u1 - u3), v3 * (u1 - u2));
                ExpandedCurve {
                    d,
                    a: k1 + k2 + k3,
                    b: -(k1 * (u2 + u3) + k2 * (u1 + u3) + k3 * (u1 + u2)),
                    c: k1 * u2 * u3 + k2 * u1 * u3 + k3 * u1 * u2,
                }
            }
        }
    }

    /// `|N|` at `(u, v)`.
    fn abs_numerator(&self, u: i128, v: i128) -> i128 {
        (v * self.d - ((self.a * u + self.b) * u + self.c)).abs()
    }
}

/// Least-median-of-squares apex curve of one profile's apexes `(index, u, v)`:
/// every pair (fewer than [`MIN_TEETH_FOR_CURVE`] apexes) or triple of apexes is
/// tried as the curve; the one whose median residual (counting past the zero
/// residuals of its own points) is smallest wins. O(n^2) or O(n^3) candidates, each
/// O(n) unless it beats the best so far (then sorted once).
pub(super) fn lmeds_curve(pts: &[(usize, i128, i128)]) -> Option<ApexCurve> {
    let n = pts.len();
    let quadratic = n >= MIN_TEETH_FOR_CURVE;
    // Index of the median residual: one further for the quadratic's third point.
    let h = n / 2 + usize::from(quadratic);
    let uv = |i: usize| pts.get(i).map(|p| (p.1, p.2));
    let mut best: Option<(i128, ApexCurve)> = None;
    for i in 0..n {
        for j in i + 1..n {
            let ks = if quadratic { j + 1..n } else { n..n + 1 };
            for k in ks {
                let (Some(a), Some(b)) = (uv(i), uv(j)) else {
                    continue;
                };
                let (c, m) = match uv(k) {
                    Some(c) if quadratic => (c, 3),
                    _ => ((0, 0), 2),
                };
                let Some(curve) = ApexCurve::through([a, b, c], m) else {
                    continue;
                };
                // Residuals as numerators over |d| (ExpandedCurve).
                let e = ExpandedCurve::of(&curve);
                let d = e.d.abs().max(1);
                let num = |p: &(usize, i128, i128)| e.abs_numerator(p.1, p.2);
                if let Some((med, _)) = best {
                    let below = med.saturating_mul(d);
                    if pts.iter().filter(|p| num(p) < below).count() <= h {
                        continue;
                    }
                }
                let mut r: Vec<i128, { threadcam_protocol::features::MAX_TEETH }> =
                    pts.iter().map(num).collect();
                insertion_sort_by_key(&mut r, |&d| d);
                let med = r.get(h).map_or(i128::MAX, |&m| m / d);
                if best.is_none_or(|(m, _)| med < m) {
                    best = Some((med, curve));
                }
            }
        }
    }
    best.map(|(_, c)| c)
}

/// Drops teeth whose apex lies more than [`APEX_TOLERANCE_Q8`] off the
/// least-median-of-squares apex curve of their profile ([`lmeds_curve`]; `u` the
/// axial coordinate, `v` the other one, the residual in `v` scaled to the distance
/// across the chord of the apexes).
pub(super) fn drop_irregular(axis: u8, out: &mut Vision) {
    let mut keep = [true; threadcam_protocol::features::MAX_TEETH];
    for side in [Side::Upper, Side::Lower] {
        let pts: Vec<(usize, i128, i128), { threadcam_protocol::features::MAX_TEETH }> = out
            .teeth
            .iter()
            .enumerate()
            .filter(|(_, t)| t.side == side)
            .map(|(i, t)| {
                let (x, y) = (i64::from(t.apex.x_q8), i64::from(t.apex.y_q8));
                let v = if axis == 0 { y } else { x };
                (i, i128::from(axial(axis, x, y)), i128::from(v))
            })
            .collect();
        if pts.len() < MIN_TEETH_FOR_LINE {
            continue;
        }
        let Some(curve) = lmeds_curve(&pts) else {
            continue;
        };
        // Residual across the axis = residual in v x |du| / |chord| (the axis's tilt).
        let (Some(lo), Some(hi)) = (
            pts.iter().min_by_key(|p| p.1),
            pts.iter().max_by_key(|p| p.1),
        ) else {
            continue;
        };
        let (du, dv) = (hi.1 - lo.1, hi.2 - lo.2);
        let len = (du * du + dv * dv).unsigned_abs().isqrt().max(1) as i128;
        for p in &pts {
            if curve.residual(p.1, p.2).abs() * du > APEX_TOLERANCE_Q8 * len
                && let Some(k) = keep.get_mut(p.0)
            {
                *k = false;
            }
        }
    }
    let mut idx = 0;
    let before = out.teeth.len();
    out.teeth.retain(|_| {
        let k = keep.get(idx).copied().unwrap_or(true);
        idx += 1;
        k
    });
    let dropped = before.saturating_sub(out.teeth.len());
    out.counters.irregular_teeth = out
        .counters
        .irregular_teeth
        .saturating_add(u32::try_from(dropped).unwrap_or(u32::MAX));
}

/// Distance between two points, 1/256 px.
pub(super) fn distance_q8(a: &Point, b: &Point) -> i64 {
    // i32 coordinates: differences below 2^33, squares below 2^66: i128.
    let (dx, dy) = (
        i128::from(a.x_q8) - i128::from(b.x_q8),
        i128::from(a.y_q8) - i128::from(b.y_q8),
    );
    i64::try_from((dx * dx + dy * dy).unsigned_abs().isqrt()).unwrap_or(i64::MAX)
}

/// Direction of a line from its central moments, Q30 unit vector (image frame).
pub(super) fn direction(l: &FlankLine) -> Option<(i128, i128)> {
    let (a, b, c) = (
        i128::from(l.sxx_q16),
        i128::from(l.sxy_q16),
        i128::from(l.syy_q16),
    );
    if a == 0 && b == 0 && c == 0 {
        return None;
    }
    let theta = crate::vision::trig::atan2_q30(2 * b, a - c) / 2;
    let (s, co) = crate::vision::trig::sin_cos_rad_q30(theta);
    Some((i128::from(co), i128::from(s)))
}

/// Intersection of two flank lines, 1/256 px.
pub(super) fn intersect(l: &FlankLine, r: &FlankLine) -> Option<Point> {
    let (d1, d2) = (direction(l)?, direction(r)?);
    let cross = d1.0 * d2.1 - d1.1 * d2.0; // Q60
    if cross.unsigned_abs() < (1u128 << 50) {
        return None; // (nearly) parallel
    }
    let (dx, dy) = (
        i128::from(r.centroid.x_q8) - i128::from(l.centroid.x_q8),
        i128::from(r.centroid.y_q8) - i128::from(l.centroid.y_q8),
    );
    // t = cross(c2 - c1, d2) / cross(d1, d2), in 1/256 px.
    let t = ((dx * d2.1 - dy * d2.0) << 30) / cross;
    let x = i128::from(l.centroid.x_q8) + ((t * d1.0) >> 30);
    let y = i128::from(l.centroid.y_q8) + ((t * d1.1) >> 30);
    Some(Point {
        x_q8: i32::try_from(x).ok()?,
        y_q8: i32::try_from(y).ok()?,
    })
}

#[cfg(test)]
mod expanded_tests {
    use super::*;
    use proptest::prelude::*;

    /// Coordinates as the apexes have them: u16 pixels in 1/256 px.
    fn coord() -> impl Strategy<Value = i128> {
        prop_oneof![0i128..(1 << 24), Just(0), Just((1 << 24) - 1)]
    }

    proptest! {
        /// The expanded numerator over |d|, truncated, is the residual's magnitude,
        /// and `|N| < m |d|` decides `|residual| < m` exactly.
        #[test]
        fn expanded_curves_give_the_residuals_exactly(
            p in proptest::array::uniform3((coord(), coord())),
            n in 1u8..=3,
            q in proptest::collection::vec((coord(), coord()), 1..8),
            m in 0i128..(1 << 26),
        ) {
            let Some(curve) = ApexCurve::through(p, n) else {
                return Ok(());
            };
            let e = ExpandedCurve::of(&curve);
            let d = e.d.abs();
            prop_assert!(d > 0);
            for (u, v) in q {
                let r = curve.residual(u, v).abs();
                let num = e.abs_numerator(u, v);
                prop_assert_eq!(num / d, r);
                prop_assert_eq!(num < m * d, r < m);
            }
        }
    }
}
