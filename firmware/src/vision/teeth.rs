//! Pipeline steps 6-8 (seed 000 sections 3.3-3.5): filtering closed components
//! (CDAMRI), centroid sort (CDC), union of collinear fragments (CDU), flank lines,
//! left/right matching (LREM) and the teeth with their apex, crest and root points.
//!
//! ```text
//! closed component ─► area / elongation / inclination filter ─► segment store
//! frame end: axis (configured, or the direction with more flank points)
//!   per profile and flank: sort by axial position (CDC), unite collinear
//!   neighbours (CDU: add moments; each flank component without its first and last
//!   `flank_end_trim` points, when configured), fit (TLS) ─► FlankLine
//!   per profile: left flank + next right flank (LREM) ─► apex = intersection;
//!   robust apex curve (line, or quadratic in u: lens bow) drops irregular teeth;
//!   apex curve ─► crest = deepest flat points between the flanks, root = deepest
//!   flat points up to the next left flank (`flat_points`: depth gates, contamination
//!   only ever adds opacity)
//! ```
//!
//! Positions are frame coordinates (1/256 px, y down). The "axial" coordinate `u`
//! is x for a horizontal axis and -y for a vertical one (the axis points up).

use super::edges::kind_normal_mdeg;
use super::moments::{LineFit, Moments, inclination_deviation_mdeg};
use super::trig::sin_cos_q30;
use super::types::{Component, KINDS, LOWER_FLAT, UPPER_FLAT};
use heapless::Vec;
use threadcam_protocol::features::MAX_LINES;
use threadcam_protocol::{
    Axis, AxisMode, FlankLine, Hand, Point, Roi, Side, Tooth, Vision, VisionCounters,
};

/// Closed components kept for the frame-end steps (RAM about 96 B each). When full,
/// the one farthest from the ROI centre along its axis is dropped (the new one or a
/// kept one, counted in `segments_overflow`), so that on a long view both profiles,
/// their flanks, crests and roots keep the same central axial window.
pub const MAX_SEGMENTS: usize = 256;

/// Smallest elongation `(l1 - l2) / (l1 + l2)` of a kept component, 1/65 536: 0.9
/// (a flank fragment is a line of points; a dust blob's outline is not).
pub const MIN_ANISOTROPY_Q16: u32 = 58_982;

/// Smallest crest or root fragment preferred for a crest or root point, points.
pub const MIN_FLAT_POINTS: u32 = 3;

/// Smallest crest or root fragment kept, points: a narrow root (a fine thread at a
/// coarse scale: 48-60 px per pitch, where the ISO root's flat part is 1-2 px wide
/// under 0.8-1.5 px of blur) gives only 2-point fragments. They are used only where
/// a crest or root has no fragment of [`MIN_FLAT_POINTS`] (`flat_points`): allowed
/// everywhere, a stray 2-point fragment could become a wide root's deepest and move
/// it (sweep frame 6, M24 at 0.018 mm/px: minor +0.7 -> +2.4 um).
pub const MIN_NARROW_FLAT_POINTS: u32 = 2;

/// Points per piece: the labeller cuts flank components into pieces of this many
/// points, so that a stretch of flank displaced by a film or a particle becomes a
/// piece of its own that CDU can leave out instead of a bend in one component.
pub const PIECE_POINTS: u32 = 24;

/// The classes of the four flanks of both axis directions (bit `class_id`): the
/// components the end trim applies to (`VisionParams::flank_end_trim`, the
/// labeller's [`super::components::Labeller::set_end_trim`]). Near a root the local
/// level's bright-side sample (3 px along the row) falls into the blur of the
/// opposite flank and of the root, near a crest the dark-side one into the crest
/// edge's: the last 1-3 px of a flank lie up to 0.16 px into the material at the
/// root and 0.3 px out at the crest (1.5 px blur), which turns short flanks steep
/// (included angle -0.15 deg at 48 px per pitch). Without the first and last two
/// points the half angle is within 0.01 deg from 48 px per pitch up, with the blur
/// rendered either way (`edge_probe`, BENCHMARKS.md). One point is about 1 px of
/// height for both axis directions (one point per row, or per column).
pub const FLANK_CLASS_MASK: u32 = {
    let mut m = 0u32;
    let mut axis = 0u8;
    while axis < 2 {
        let mut kind = 0u8;
        while kind < UPPER_FLAT {
            m |= 1 << super::types::class_id(axis, kind);
            kind += 1;
        }
        axis += 1;
    }
    m
};

/// Smallest piece kept, points (the tail piece of a component may be short).
pub const MIN_PIECE_POINTS: u32 = 8;

/// Largest gap between the bounding boxes of consecutive pieces of one flank, px.
pub const PIECE_GAP: u16 = 4;

/// Flank components touching the ROI border remembered per frame (about 8 on the
/// seed's frame: the flanks cut by the left and right image edges). More are not
/// remembered: a flank cut by the border may then be taken as whole, which the
/// partial-tooth test of its neighbour usually still catches.
pub const MAX_BORDER_TOUCHES: usize = 64;

/// A component's class and bounding box.
#[derive(Clone, Copy, Debug)]
struct Bbox {
    class: u8,
    rows: (u16, u16),
    cols: (u16, u16),
}

impl Bbox {
    fn of(c: &Component) -> Self {
        Bbox {
            class: c.class,
            rows: (c.min_row, c.max_row),
            cols: (c.min_col, c.max_col),
        }
    }

    fn gap(&self, c: &Component) -> u16 {
        let g = |(lo, hi): (u16, u16), lo_b: u16, hi_b: u16| {
            lo_b.saturating_sub(hi).max(lo.saturating_sub(hi_b))
        };
        g(self.rows, c.min_row, c.max_row).max(g(self.cols, c.min_col, c.max_col))
    }
}

/// Fragments one CDU group can hold.
pub const MAX_GROUP: usize = 32;

/// Fragments this near a flank's line (1/256 px) belong to its group: far below the
/// distance between parallel flanks of neighbouring teeth (pitch x cos(half angle),
/// about 185 px on the seed's rod), far above a fragment's noise.
pub const GROUP_DISTANCE_Q8: u64 = 12 * 256;

/// A line whose bounding box comes this close to the ROI border may be cut off by
/// it, px.
pub const BORDER_MARGIN: u16 = 6;

/// Settings of the frame-end steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TeethParams {
    /// Nominal included flank angle, millidegrees.
    pub included_angle_mdeg: u32,
    /// Axis to use (`Auto`: the one with more flank points).
    pub axis: AxisMode,
    /// Smallest flank component, points.
    pub min_area: u32,
    /// Largest inclination error of a component and of a united fragment, mdeg.
    pub inclination_tolerance_mdeg: u32,
    /// Largest distance of a fragment's centroid from its neighbour's line, 1/256 px.
    pub union_distance_q8: u32,
    /// The ROI (frame coordinates).
    pub roi: Roi,
}

/// The components kept during a frame.
pub struct SegmentStore {
    segs: [Component; MAX_SEGMENTS],
    /// Pieces united into each kept segment so far.
    fragments: [u16; MAX_SEGMENTS],
    n: usize,
    /// Flank components that touched the ROI border (kept or not).
    border: Vec<Bbox, MAX_BORDER_TOUCHES>,
    params: TeethParams,
}

const EMPTY: Component = Component::ZERO;

fn axis_mdeg(axis: u8) -> i64 {
    if axis == 0 { 0 } else { 90_000 }
}

/// Axial coordinate of a point (module docs), 1/256 px.
fn axial(axis: u8, x_q8: i64, y_q8: i64) -> i64 {
    if axis == 0 { x_q8 } else { -y_q8 }
}

impl Default for SegmentStore {
    fn default() -> Self {
        Self::new()
    }
}

impl SegmentStore {
    /// An empty store.
    pub const fn new() -> Self {
        SegmentStore {
            segs: [EMPTY; MAX_SEGMENTS],
            fragments: [0; MAX_SEGMENTS],
            n: 0,
            border: Vec::new(),
            // All zero bits (see `EdgeStage::new`); `begin` sets the parameters.
            params: TeethParams {
                included_angle_mdeg: 0,
                axis: AxisMode::Auto,
                min_area: 0,
                inclination_tolerance_mdeg: 0,
                union_distance_q8: 0,
                roi: Roi {
                    x: 0,
                    y: 0,
                    width: 0,
                    height: 0,
                },
            },
        }
    }

    /// Starts a frame.
    pub fn begin(&mut self, params: TeethParams) {
        self.n = 0;
        self.border.clear();
        self.params = params;
    }

    fn half_mdeg(&self) -> i64 {
        i64::from(self.params.included_angle_mdeg / 2)
    }

    /// CDAMRI: keeps `c` if it passes the area, elongation and inclination filters.
    /// A piece of a cut component (see [`PIECE_POINTS`]) is united at once with a
    /// kept flank it continues (same class, near, collinear: online CDU); a piece
    /// off every line it is near is kept as another candidate for that flank, and
    /// [`SegmentStore::finish`] keeps the best supported.
    pub fn offer(&mut self, c: Component, counters: &mut VisionCounters) {
        let kind = c.class % KINDS;
        let axis = c.class / KINDS;
        let min = if kind >= UPPER_FLAT {
            MIN_NARROW_FLAT_POINTS
        } else if c.split {
            // A piece of a long component: its whole passed any area test.
            MIN_PIECE_POINTS
        } else {
            self.params.min_area
        };
        if kind < UPPER_FLAT && self.touches_border(&c) {
            // Remembered even if dropped below: a flank whose last piece at the
            // border is too small to keep is still cut by the border.
            let _ = self.border.push(Bbox::of(&c));
        }
        if c.count() < min {
            counters.filtered_area = counters.filtered_area.saturating_add(1);
            return;
        }
        // Expected line direction: the normal turned by 90 deg (y up, mod 180).
        let expected =
            kind_normal_mdeg(kind, axis_mdeg(axis), self.half_mdeg()).saturating_add(90_000);
        let fit = LineFit::from_moments(&c.moments);
        let ok = fit.is_some_and(|f| {
            f.anisotropy_q16 >= MIN_ANISOTROPY_Q16
                && inclination_deviation_mdeg(i64::from(f.inclination_mdeg()), expected)
                    <= self.params.inclination_tolerance_mdeg
        });
        let Some(fit) = fit.filter(|_| ok) else {
            counters.filtered_inclination = counters.filtered_inclination.saturating_add(1);
            return;
        };
        if kind < UPPER_FLAT && c.split {
            let n = self.n;
            let mut target = None;
            for (i, s) in self.segs.iter().take(n).enumerate() {
                if s.class == c.class
                    && bbox_gap(s, &c) <= PIECE_GAP
                    && self.near_fit(s, &fit, u64::from(self.params.union_distance_q8))
                {
                    target = Some(i);
                    break;
                }
            }
            if let Some(i) = target {
                if let (Some(s), Some(f)) = (self.segs.get_mut(i), self.fragments.get_mut(i)) {
                    s.absorb(&c);
                    *f = f.saturating_add(1);
                }
                return;
            }
        }
        match (self.segs.get_mut(self.n), self.fragments.get_mut(self.n)) {
            (Some(s), Some(f)) => {
                *s = c;
                *f = 1;
                self.n += 1;
            }
            _ => {
                // Full: of the stored segments and `c`, the one farthest from the
                // ROI centre along its axis is dropped, so that every class (both
                // profiles, both flanks, crests and roots) keeps the same central
                // axial window however the rows stream in.
                counters.segments_overflow = counters.segments_overflow.saturating_add(1);
                let d_new = self.centre_distance_q8(&c);
                let far = self
                    .segs
                    .iter()
                    .take(self.n)
                    .map(|s| self.centre_distance_q8(s))
                    .enumerate()
                    .max_by_key(|&(_, d)| d);
                if let Some((i, d)) = far
                    && d > d_new
                    && let (Some(s), Some(f)) = (self.segs.get_mut(i), self.fragments.get_mut(i))
                {
                    *s = c;
                    *f = 1;
                }
            }
        }
    }

    /// Axial distance of a line's centroid from the ROI centre, 1/256 px.
    fn line_centre_distance_q8(&self, axis: u8, l: &FlankLine) -> i64 {
        let r = self.params.roi;
        let centre_x = (i64::from(r.x) * 2 + i64::from(r.width) - 1) * 128;
        let centre_y = (i64::from(r.y) * 2 + i64::from(r.height) - 1) * 128;
        let (cx, cy) = (i64::from(l.centroid.x_q8), i64::from(l.centroid.y_q8));
        (axial(axis, cx, cy) - axial(axis, centre_x, centre_y)).abs()
    }

    /// Axial distance of a segment's centroid from the ROI centre (along the axis of
    /// its class), 1/256 px.
    fn centre_distance_q8(&self, c: &Component) -> i64 {
        let r = self.params.roi;
        let centre_x = (i64::from(r.x) * 2 + i64::from(r.width) - 1) * 128;
        let centre_y = (i64::from(r.y) * 2 + i64::from(r.height) - 1) * 128;
        let axis = c.class / KINDS;
        let (cx, cy) = centroid(&c.moments);
        (axial(axis, cx, cy) - axial(axis, centre_x, centre_y)).abs()
    }

    fn touches_border(&self, c: &Component) -> bool {
        let r = self.params.roi;
        let m = BORDER_MARGIN;
        let right = r.x.saturating_add(r.width).saturating_sub(1);
        let bottom = r.y.saturating_add(r.height).saturating_sub(1);
        c.incomplete
            || c.min_col <= r.x.saturating_add(m)
            || c.min_row <= r.y.saturating_add(m)
            || c.max_col.saturating_add(m) >= right
            || c.max_row.saturating_add(m) >= bottom
    }

    /// Frame end: lines and teeth into `out` (its counters are added to).
    pub fn finish(&mut self, out: &mut Vision) {
        out.lines.clear();
        out.teeth.clear();
        let segs = self.segs.get(..self.n).unwrap_or(&[]);
        // Axis: configured, or the one with more flank points.
        let axis = match self.params.axis {
            AxisMode::Horizontal => Some(0),
            AxisMode::Vertical => Some(1),
            AxisMode::Auto => {
                let mut pts = [0u64; 2];
                for s in segs.iter().filter(|s| s.class % KINDS < UPPER_FLAT) {
                    if let Some(p) = pts.get_mut(usize::from(s.class / KINDS)) {
                        *p = p.saturating_add(u64::from(s.count()));
                    }
                }
                match pts {
                    [0, 0] => None,
                    [h, v] => Some(if v > h { 1 } else { 0 }),
                }
            }
        };
        out.axis = axis.map(|a| {
            if a == 0 {
                Axis::Horizontal
            } else {
                Axis::Vertical
            }
        });
        let Some(axis) = axis else { return };

        // Sort the segment indices by (class, axial position): CDC.
        let mut order: Vec<u16, MAX_SEGMENTS> = Vec::new();
        for (i, s) in segs.iter().enumerate() {
            if s.class / KINDS == axis {
                let _ = order.push(i as u16);
            }
        }
        let mut keyed: Vec<((u8, i64), u16), MAX_SEGMENTS> = order
            .iter()
            .map(|&i| {
                let s = segs.get(usize::from(i)).unwrap_or(&EMPTY);
                let (cx, cy) = centroid(&s.moments);
                ((s.class, axial(axis, cx, cy)), i)
            })
            .collect();
        insertion_sort_by_key(&mut keyed, |&(k, _)| k);
        for (o, &(_, i)) in order.iter_mut().zip(keyed.iter()) {
            *o = i;
        }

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
        // Fragments were united largest-first: restore axial order within classes.
        insertion_sort_by_key(&mut out.lines, |l| {
            (
                l.side as u8,
                l.hand as u8,
                axial(axis, i64::from(l.centroid.x_q8), i64::from(l.centroid.y_q8)),
            )
        });
        // Lines are in (class, axial) order: Upper-left, upper-right, lower-left,
        // lower-right, each along the axis. LREM per profile.
        for side in [Side::Upper, Side::Lower] {
            self.match_side(axis, side, out);
        }
        drop_irregular(axis, out);
        for side in [Side::Upper, Side::Lower] {
            self.flat_points(axis, side, segs, out);
        }
    }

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
    fn flat_points(&self, axis: u8, side: Side, segs: &[Component], out: &mut Vision) {
        let flat = if side == Side::Upper {
            UPPER_FLAT
        } else {
            LOWER_FLAT
        };
        let class = super::types::class_id(axis, flat);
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

    /// CDU test: `next` continues the line of `cur` (centroid within the union
    /// distance of its line, same direction within the tolerance).
    fn collinear(&self, cur: &Component, next: &Component) -> bool {
        self.near(cur, next, u64::from(self.params.union_distance_q8))
    }

    /// `next`'s centroid lies within `dist_q8` of `cur`'s line and the two run in
    /// the same direction within the inclination tolerance.
    fn near(&self, cur: &Component, next: &Component, dist_q8: u64) -> bool {
        LineFit::from_moments(&next.moments).is_some_and(|b| self.near_fit(cur, &b, dist_q8))
    }

    /// [`SegmentStore::near`] with `next`'s line fit already at hand.
    fn near_fit(&self, cur: &Component, b: &LineFit, dist_q8: u64) -> bool {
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

    fn match_side(&self, axis: u8, side: Side, out: &mut Vision) {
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

/// Gap between two bounding boxes, px (0 when they touch or overlap): the larger of
/// the row and column gaps.
fn bbox_gap(a: &Component, b: &Component) -> u16 {
    let gap = |lo_a: u16, hi_a: u16, lo_b: u16, hi_b: u16| {
        lo_b.saturating_sub(hi_a).max(lo_a.saturating_sub(hi_b))
    };
    gap(a.min_row, a.max_row, b.min_row, b.max_row)
        .max(gap(a.min_col, a.max_col, b.min_col, b.max_col))
}

/// Margin of the depth gates of crest and root candidates (`flat_points`),
/// 1/256 px: 2 px for the blur-rounded ends of the flanks' straight parts.
pub const FLAT_MARGIN_Q8: i64 = 2 * 256;

/// Crest or root candidates this close to the deepest one (in depth) belong to the
/// same surface, 1/256 px (0.5 px: the pieces of a crest broken by a grain).
pub const FLAT_BAND_Q8: i64 = 128;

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
struct ApexCurve {
    p: [(i128, i128); 3],
    /// Points used: 1 (constant), 2 (line) or 3 (quadratic).
    n: u8,
}

impl ApexCurve {
    /// The curve through `p[..n]`; `None` if two of them share `u`.
    fn through(p: [(i128, i128); 3], n: u8) -> Option<Self> {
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
    fn residual(&self, u: i128, v: i128) -> i128 {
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

/// Least-median-of-squares apex curve of one profile's apexes `(index, u, v)`:
/// every pair (fewer than [`MIN_TEETH_FOR_CURVE`] apexes) or triple of apexes is
/// tried as the curve; the one whose median residual (counting past the zero
/// residuals of its own points) is smallest wins. O(n^2) or O(n^3) candidates, each
/// O(n) unless it beats the best so far (then sorted once).
fn lmeds_curve(pts: &[(usize, i128, i128)]) -> Option<ApexCurve> {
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
                let res = |p: &(usize, i128, i128)| curve.residual(p.1, p.2).abs();
                if let Some((med, _)) = best
                    && pts.iter().filter(|p| res(p) < med).count() <= h
                {
                    continue;
                }
                let mut r: Vec<i128, { threadcam_protocol::features::MAX_TEETH }> =
                    pts.iter().map(res).collect();
                insertion_sort_by_key(&mut r, |&d| d);
                let med = r.get(h).copied().unwrap_or(i128::MAX);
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
fn drop_irregular(axis: u8, out: &mut Vision) {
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

/// Stable insertion sort. The lists sorted at frame end hold at most a few hundred
/// entries, mostly nearly in order already; core's `sort_unstable` would add about
/// 250 KB of sorting networks to the MCU image for these element types.
fn insertion_sort_by_key<T, K: Ord>(v: &mut [T], mut key: impl FnMut(&T) -> K) {
    for i in 1..v.len() {
        let mut j = i;
        while j > 0 {
            let (Some(a), Some(b)) = (v.get(j - 1), v.get(j)) else {
                break;
            };
            if key(a) <= key(b) {
                break;
            }
            v.swap(j - 1, j);
            j -= 1;
        }
    }
}

/// Distance between two points, 1/256 px.
fn distance_q8(a: &Point, b: &Point) -> i64 {
    // i32 coordinates: differences below 2^33, squares below 2^66: i128.
    let (dx, dy) = (
        i128::from(a.x_q8) - i128::from(b.x_q8),
        i128::from(a.y_q8) - i128::from(b.y_q8),
    );
    i64::try_from((dx * dx + dy * dy).unsigned_abs().isqrt()).unwrap_or(i64::MAX)
}

/// Centroid of `m`, 1/256 px, rounded.
fn centroid(m: &Moments) -> (i64, i64) {
    let w = u128::from(m.sum_w.max(1));
    let r = |s: u64| ((u128::from(s) + w / 2) / w) as i64;
    (r(m.sum_x), r(m.sum_y))
}

/// The reported line of a united flank (None if degenerate).
fn flank_line(c: &Component, kind: u8, fragments: u16, partial: bool) -> Option<FlankLine> {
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

/// Direction of a line from its central moments, Q30 unit vector (image frame).
fn direction(l: &FlankLine) -> Option<(i128, i128)> {
    let (a, b, c) = (
        i128::from(l.sxx_q16),
        i128::from(l.sxy_q16),
        i128::from(l.syy_q16),
    );
    if a == 0 && b == 0 && c == 0 {
        return None;
    }
    let theta = super::trig::atan2_q30(2 * b, a - c) / 2;
    let (s, co) = super::trig::sin_cos_rad_q30(theta);
    Some((i128::from(co), i128::from(s)))
}

/// Intersection of two flank lines, 1/256 px.
fn intersect(l: &FlankLine, r: &FlankLine) -> Option<Point> {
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
mod tests {
    use super::*;
    use crate::vision::types::class_id;
    use std::vec::Vec as StdVec;

    /// Twelve apexes of one profile on a lens-bowed line (8 px sagitta across
    /// 2400 px, tilted), three of them displaced by films or particles (0.6, 1 and
    /// 3 px across the axis): the quadratic apex curve keeps every bowed apex and
    /// drops exactly the three displaced ones; a straight line would drop the bow.
    #[test]
    fn the_apex_curve_follows_a_lens_bow_and_still_drops_displaced_apexes() {
        let mut v = Vision::default();
        for k in 0..12i64 {
            let x = 100 + 212 * k;
            let c = (x - 1300) as f64;
            let mut y = 220.0 + 0.012 * c - 8.0 * (1.0 - (c / 1200.0).powi(2));
            y += match k {
                3 => 0.6,
                6 => -1.0,
                10 => 3.0,
                _ => 0.0,
            };
            let apex = Point {
                x_q8: (x * 256) as i32,
                y_q8: (y * 256.0).round() as i32,
            };
            v.teeth
                .push(Tooth {
                    side: Side::Upper,
                    left: 0,
                    right: 0,
                    apex,
                    crest: None,
                    root: None,
                })
                .unwrap();
        }
        drop_irregular(0, &mut v);
        assert_eq!(v.counters.irregular_teeth, 3);
        let kept: StdVec<i32> = v
            .teeth
            .iter()
            .map(|t| (t.apex.x_q8 / 256 - 100) / 212)
            .collect();
        assert_eq!(kept, [0, 1, 2, 4, 5, 7, 8, 9, 11]);
    }

    const TAN30: f64 = 0.577_350_269_189_625_8;

    /// A component of one point per row `rows` on the line `x = x0 + slope (y - 100)`,
    /// shifted by `offset` px along x.
    fn piece(
        class: u8,
        x0: f64,
        slope: f64,
        rows: core::ops::Range<u16>,
        offset: f64,
    ) -> Component {
        let mut c = Component {
            min_row: u16::MAX,
            min_col: u16::MAX,
            class,
            ..EMPTY
        };
        for y in rows {
            let x = x0 + slope * (f64::from(y) - 100.0) + offset;
            c.moments
                .add_point((x * 256.0).round() as u32, u32::from(y) * 256, 1);
            c.min_row = c.min_row.min(y);
            c.max_row = c.max_row.max(y);
            c.min_col = c.min_col.min(x as u16);
            c.max_col = c.max_col.max(x as u16);
        }
        c
    }

    fn store() -> SegmentStore {
        let mut s = SegmentStore::new();
        s.begin(TeethParams {
            included_angle_mdeg: 60_000,
            axis: AxisMode::Horizontal,
            min_area: 10,
            inclination_tolerance_mdeg: 10_000,
            union_distance_q8: 128,
            roi: Roi {
                x: 0,
                y: 0,
                width: 1200,
                height: 400,
            },
        });
        s
    }

    /// Upper-profile teeth with apexes at (200 + 200 k, 100): the left flank of tooth
    /// k is `x = apex - tan30 (y - 100)`, the right `x = apex + tan30 (y - 100)`,
    /// rows 120..200.
    fn flank(k: usize, right: bool, rows: core::ops::Range<u16>, offset: f64) -> Component {
        let apex = 200.0 + 200.0 * k as f64;
        if right {
            piece(class_id(0, 1), apex, TAN30, rows, offset)
        } else {
            piece(class_id(0, 0), apex, -TAN30, rows, offset)
        }
    }

    fn apexes(v: &Vision) -> StdVec<(f64, f64)> {
        v.teeth
            .iter()
            .map(|t| {
                (
                    f64::from(t.apex.x_q8) / 256.0,
                    f64::from(t.apex.y_q8) / 256.0,
                )
            })
            .collect()
    }

    #[test]
    #[allow(clippy::single_range_in_vec_init)] // one-piece flanks among split ones
    fn fourteen_fragments_unite_into_eight_lines_and_four_teeth() {
        // The seed's Figure 18 situation: dust breaks the flanks into 14 pieces.
        let splits: [&[core::ops::Range<u16>]; 8] = [
            &[120..150, 156..200],
            &[120..170, 173..200],
            &[120..140, 145..200],
            &[120..200],
            &[120..160, 166..200],
            &[120..130, 134..200],
            &[120..200],
            &[120..180, 184..200],
        ];
        let mut s = store();
        let mut counters = VisionCounters::default();
        let mut n = 0;
        for (i, rows) in splits.iter().enumerate() {
            for r in rows.iter() {
                s.offer(flank(i / 2, i % 2 == 1, r.clone(), 0.0), &mut counters);
                n += 1;
            }
        }
        assert_eq!(n, 14);
        let mut v = Vision::default();
        v.counters = counters;
        s.finish(&mut v);
        assert_eq!(v.lines.len(), 8, "{:?}", v.counters);
        assert_eq!(v.counters.united, 6);
        assert_eq!(v.teeth.len(), 4);
        for (k, (x, y)) in apexes(&v).into_iter().enumerate() {
            let want = 200.0 + 200.0 * k as f64;
            assert!(
                (x - want).abs() < 0.02 && (y - 100.0).abs() < 0.02,
                "tooth {k}: ({x}, {y})"
            );
        }
    }

    /// A crest or root fragment of the upper profile: one point per column `cols`
    /// on row `y`.
    fn flat(cols: core::ops::Range<u16>, y: f64) -> Component {
        let mut c = Component {
            min_row: y as u16,
            max_row: y as u16,
            min_col: cols.start,
            max_col: cols.end - 1,
            class: class_id(0, UPPER_FLAT),
            ..EMPTY
        };
        for x in cols {
            c.moments
                .add_point(u32::from(x) * 256, (y * 256.0).round() as u32, 1);
        }
        c
    }

    #[test]
    fn a_narrow_root_uses_two_point_fragments_only_where_it_has_no_full_one() {
        // Roots between teeth k and k + 1 lie around x = 300 + 200 k, below the
        // flanks' lower ends (row 200). Root 0 has only a 2-point fragment (a fine
        // thread's narrow root); root 1 a full 3-point fragment at row 204 and a
        // deeper 2-point one at row 206 (a stray piece); root 2 none.
        let mut s = store();
        let mut c = VisionCounters::default();
        for k in 0..4 {
            s.offer(flank(k, false, 120..200, 0.0), &mut c);
            s.offer(flank(k, true, 120..200, 0.0), &mut c);
        }
        s.offer(flat(299..301, 205.0), &mut c);
        s.offer(flat(499..502, 204.0), &mut c);
        s.offer(flat(520..522, 206.0), &mut c);
        let mut v = Vision::default();
        s.finish(&mut v);
        assert_eq!(v.teeth.len(), 4, "{:?}", v.counters);
        let root = |k: usize| {
            v.teeth[k]
                .root
                .map(|p| (f64::from(p.x_q8) / 256.0, f64::from(p.y_q8) / 256.0))
        };
        assert_eq!(root(0), Some((299.5, 205.0)), "the narrow root is found");
        assert_eq!(root(1), Some((500.0, 204.0)), "the full fragment wins");
        assert_eq!(root(2), None);
    }

    #[test]
    fn a_parallel_fragment_outside_the_flank_is_left_out() {
        // A particle's outline parallel to the left flank of tooth 1, 2 px outside it
        // (towards -x, the background side of a left flank), as long as the flank.
        let mut s = store();
        let mut c = VisionCounters::default();
        for k in 0..3 {
            s.offer(flank(k, false, 120..200, 0.0), &mut c);
            s.offer(flank(k, true, 120..200, 0.0), &mut c);
        }
        s.offer(flank(1, false, 125..200, -2.0), &mut c);
        let mut v = Vision::default();
        s.finish(&mut v);
        assert_eq!(v.counters.rejected_fragments, 1);
        assert_eq!(v.teeth.len(), 3);
        let (x, y) = apexes(&v)[1];
        assert!(
            (x - 400.0).abs() < 0.02 && (y - 100.0).abs() < 0.02,
            "({x}, {y})"
        );
    }

    #[test]
    fn unequal_left_and_right_counts_pair_only_true_neighbours() {
        // Four left flanks, three right ones (tooth 2's right flank is missing): the
        // left flank of tooth 2 must not be paired with the right flank of tooth 3.
        let mut s = store();
        let mut c = VisionCounters::default();
        for k in 0..4 {
            s.offer(flank(k, false, 120..200, 0.0), &mut c);
            if k != 2 {
                s.offer(flank(k, true, 120..200, 0.0), &mut c);
            }
        }
        let mut v = Vision::default();
        s.finish(&mut v);
        assert_eq!(v.lines.len(), 7);
        let got = apexes(&v);
        assert_eq!(got.len(), 3, "{got:?} {:?}", v.counters);
        for (x, y) in got {
            let k = ((x - 200.0) / 200.0).round();
            assert!(k != 2.0, "no tooth 2");
            assert!((x - (200.0 + 200.0 * k)).abs() < 0.02 && (y - 100.0).abs() < 0.02);
        }
        assert!(v.counters.unmatched_flanks >= 1);
    }

    #[test]
    fn a_flank_at_the_roi_border_makes_its_tooth_partial() {
        let mut s = store();
        let mut c = VisionCounters::default();
        // Tooth 0's left flank reaches x < 6 (the border margin) when shifted.
        s.offer(piece(class_id(0, 0), 60.0, -TAN30, 120..200, 0.0), &mut c);
        s.offer(piece(class_id(0, 1), 60.0, TAN30, 120..200, 0.0), &mut c);
        for k in 1..3 {
            s.offer(flank(k, false, 120..200, 0.0), &mut c);
            s.offer(flank(k, true, 120..200, 0.0), &mut c);
        }
        let mut v = Vision::default();
        s.finish(&mut v);
        assert_eq!(v.counters.partial_teeth, 1);
        assert_eq!(v.teeth.len(), 2);
    }
}
