//! CDU (seed 000 section 3.5): collinear flank fragments united, and the flank
//! lines fitted to them (TLS through the united moments).

use super::*;

impl SegmentStore {
    /// CDU (seed 000 section 3.5) over each flank class in axial order, and a line
    /// per united flank into `out.lines` (the store's overflow rule when full).
    pub(super) fn unite_flanks(
        &self,
        axis: u8,
        segs: &[Component],
        order: &[u16],
        out: &mut Vision,
    ) {
        // CDU over each flank class, then lines. A group is a run of fragments (in
        // axial order) near one line; within it the largest fragment anchors the
        // flank and the others are united if collinear with it (refitting after
        // each), otherwise dropped as the outline of something else.
        let mut i = 0;
        while let Some(seg) = order.get(i).and_then(|&k| segs.get(usize::from(k))) {
            let kind = seg.class % KINDS;
            if kind >= UPPER_FLAT {
                i += 1;
                continue;
            }
            let mut group: Vec<u16, MAX_GROUP> = Vec::new();
            let mut anchor = *seg;
            let mut j = i;
            while let Some(&k) = order.get(j) {
                let Some(next) = segs.get(usize::from(k)) else {
                    break;
                };
                let near = j == i || self.near(&anchor, next, GROUP_DISTANCE_Q8);
                if next.class != seg.class || !near || group.push(k).is_err() {
                    break;
                }
                if next.count() > anchor.count() {
                    anchor = *next;
                }
                j += 1;
            }
            i = j.max(i + 1);
            // Anchor: the innermost well-supported candidate. Contamination on a
            // backlit silhouette only ever adds opacity, so a film's or particle's
            // outline parallel to a flank lies outside the true edge; of parallel
            // candidates with real support the innermost is the flank. The anchor
            // goes first, the rest largest first.
            let total: u32 = group
                .iter()
                .filter_map(|&k| segs.get(usize::from(k)))
                .map(|s| s.count())
                .sum();
            let (so, co) = sin_cos_q30(kind_normal_mdeg(kind, axis_mdeg(axis), self.half_mdeg()));
            let outward = |k: u16| {
                let (cx, cy) = segs
                    .get(usize::from(k))
                    .map_or((0, 0), |s| centroid(&s.moments));
                (i128::from(cx) * i128::from(co) - i128::from(cy) * i128::from(so)) >> 30
            };
            let supported = |k: u16| {
                segs.get(usize::from(k)).is_some_and(|s| {
                    s.count() >= 2 * MIN_PIECE_POINTS && s.count().saturating_mul(4) >= total
                })
            };
            let anchor = group
                .iter()
                .copied()
                .filter(|&k| supported(k))
                .min_by_key(|&k| outward(k));
            insertion_sort_by_key(&mut group, |&k| {
                (
                    Some(k) != anchor,
                    core::cmp::Reverse(segs.get(usize::from(k)).map_or(0, |s| s.count())),
                )
            });
            let mut merged: Option<Component> = None;
            let mut fragments = 0u16;
            let mut partial = false;
            for &k in &group {
                let Some(frag) = segs.get(usize::from(k)) else {
                    continue;
                };
                let pieces = self.fragments.get(usize::from(k)).copied().unwrap_or(1);
                match &mut merged {
                    None => merged = Some(*frag),
                    Some(m) if self.collinear(m, frag) => {
                        m.absorb(frag);
                        out.counters.united = out.counters.united.saturating_add(1);
                    }
                    Some(_) => {
                        out.counters.rejected_fragments =
                            out.counters.rejected_fragments.saturating_add(1);
                        continue;
                    }
                }
                fragments = fragments.saturating_add(pieces);
                partial |= self.touches_border(frag);
            }
            let Some(merged) = merged else { continue };
            partial |= self
                .border
                .iter()
                .any(|b| b.class == merged.class && b.gap(&merged) <= PIECE_GAP);
            if merged.count() < self.params.min_area {
                out.counters.filtered_area = out.counters.filtered_area.saturating_add(1);
                continue;
            }
            match flank_line(&merged, kind, fragments, partial) {
                Some(line) => {
                    if let Err(line) = out.lines.push(line) {
                        // Full: the line farthest from the ROI centre along the axis
                        // goes (the segment store's rule, `offer`).
                        out.counters.lines_overflow = out.counters.lines_overflow.saturating_add(1);
                        let dist = |l: &FlankLine| self.line_centre_distance_q8(axis, l);
                        let d_new = dist(&line);
                        let far = out
                            .lines
                            .iter()
                            .map(dist)
                            .enumerate()
                            .max_by_key(|&(_, d)| d);
                        if let Some((i, d)) = far
                            && d > d_new
                            && let Some(slot) = out.lines.get_mut(i)
                        {
                            *slot = line;
                        }
                    }
                }
                None => {
                    out.counters.filtered_inclination =
                        out.counters.filtered_inclination.saturating_add(1);
                }
            }
        }
    }

    /// CDU test: `next` continues the line of `cur` (centroid within the union
    /// distance of its line, same direction within the tolerance).
    pub(super) fn collinear(&self, cur: &Component, next: &Component) -> bool {
        self.near(cur, next, u64::from(self.params.union_distance_q8))
    }

    /// `next`'s centroid lies within `dist_q8` of `cur`'s line and the two run in
    /// the same direction within the inclination tolerance.
    pub(super) fn near(&self, cur: &Component, next: &Component, dist_q8: u64) -> bool {
        LineFit::from_moments(&next.moments).is_some_and(|b| self.near_fit(cur, &b, dist_q8))
    }

    /// [`SegmentStore::near`] with `next`'s line fit already at hand.
    pub(super) fn near_fit(&self, cur: &Component, b: &LineFit, dist_q8: u64) -> bool {
        let Some(a) = LineFit::from_moments(&cur.moments) else {
            return false;
        };
        let d = a
            .distance_q8(i64::from(b.cx_q8), i64::from(b.cy_q8))
            .unsigned_abs();
        d <= dist_q8
            && inclination_deviation_mdeg(
                i64::from(a.inclination_mdeg()),
                i64::from(b.inclination_mdeg()),
            ) <= self.params.inclination_tolerance_mdeg
    }
}

/// The reported line of a united flank (None if degenerate).
pub(super) fn flank_line(
    c: &Component,
    kind: u8,
    fragments: u16,
    partial: bool,
) -> Option<FlankLine> {
    let fit = LineFit::from_moments(&c.moments)?;
    let m = &c.moments;
    let w = i128::from(m.sum_w).max(1);
    // Central sums in 1/65 536 px^2: (W S - X Y) / W, rounded.
    let central = |sxy: u128, x: u64, y: u64| -> i64 {
        // Below 2^126 for labeller moments (components.rs); saturating regardless.
        let num = i128::try_from(sxy)
            .unwrap_or(i128::MAX)
            .saturating_mul(w)
            .saturating_sub(i128::from(x).saturating_mul(i128::from(y)));
        let q = (num + w / 2).div_euclid(w);
        i64::try_from(q).unwrap_or(i64::MAX)
    };
    let sxx = central(m.sum_xx, m.sum_x, m.sum_x);
    let sxy = central(m.sum_xy, m.sum_x, m.sum_y);
    let syy = central(m.sum_yy, m.sum_y, m.sum_y);
    // Largest eigenvalue of the central sums, per point; half length sqrt(3 l1).
    let (a, b, cc) = (i128::from(sxx), i128::from(sxy), i128::from(syy));
    let disc = ((a - cc) * (a - cc) + 4 * b * b).unsigned_abs().isqrt() as i128;
    let l1 = ((a + cc + disc) / 2).max(0) / i128::from(m.n.max(1));
    let half = (3 * l1).unsigned_abs().isqrt() as i64; // 1/256 px
    let (dx, dy) = fit.dir_q30;
    let along = |sign: i64| Point {
        x_q8: (i64::from(fit.cx_q8) + sign * ((half * dx) >> 30)) as i32,
        y_q8: (i64::from(fit.cy_q8) + sign * ((half * dy) >> 30)) as i32,
    };
    let (side, hand) = match kind {
        0 => (Side::Upper, Hand::Left),
        1 => (Side::Upper, Hand::Right),
        2 => (Side::Lower, Hand::Left),
        _ => (Side::Lower, Hand::Right),
    };
    Some(FlankLine {
        side,
        hand,
        points: m.n,
        centroid: Point {
            x_q8: fit.cx_q8 as i32,
            y_q8: fit.cy_q8 as i32,
        },
        sxx_q16: sxx,
        sxy_q16: sxy,
        syy_q16: syy,
        ends: [along(-1), along(1)],
        fragments,
        partial,
    })
}
