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
//!
//! This file holds the capacities, the segment store (filters, CDC) and the frame
//! end's order of steps; beside it `union` (CDU and the flank lines), `lrem` (left
//! and right flanks matched, apexes, the apex curve) and `flats` (crests and roots).

use super::edges::kind_normal_mdeg;
use super::moments::{LineFit, Moments, inclination_deviation_mdeg};
use super::trig::sin_cos_q30;
use super::types::{Component, KINDS, LOWER_FLAT, UPPER_FLAT};
use heapless::Vec;
use threadcam_protocol::features::MAX_LINES;
use threadcam_protocol::{
    Axis, AxisMode, FlankLine, Hand, Point, Roi, Side, Tooth, Vision, VisionCounters,
};

mod flats;
mod lrem;
#[cfg(test)]
mod tests;
mod union;

pub use flats::{FLAT_BAND_Q8, FLAT_MARGIN_Q8};
use lrem::drop_irregular;
pub use lrem::{APEX_TOLERANCE_Q8, MIN_TEETH_FOR_CURVE, MIN_TEETH_FOR_LINE};
use lrem::{ApexCurve, intersect};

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

/// The flank classes (bit `class_id`) whose components run right to left as the rows
/// go down, so that the end trim takes each row's points of them right to left
/// ([`super::components::Labeller::set_end_trim`]): those whose outward normal (y up)
/// has x and y components of opposite signs, for every half angle in (0, 90) deg
/// (`edges::kind_normal_mdeg`): upper-left and lower-right of a horizontal axis
/// (normals at 180 - a and -a deg), upper-right and lower-left of a vertical one
/// (90 + a and 270 + a deg). A vertical axis's flanks are shallow in the image (1-2
/// points a row): taken in plain row order, the trim of a right-to-left flank left its
/// outermost points in and turned the half angle by up to -0.035 deg at 60 px per
/// pitch (`edge_probe`); a horizontal axis's flanks have one point a row, where the
/// order within a row does not arise.
pub const FLANK_REVERSED_MASK: u32 = (1 << super::types::class_id(0, 0))
    | (1 << super::types::class_id(0, 3))
    | (1 << super::types::class_id(1, 1))
    | (1 << super::types::class_id(1, 2));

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

        self.unite_flanks(axis, segs, &order, out);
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

/// Centroid of `m`, 1/256 px, rounded.
fn centroid(m: &Moments) -> (i64, i64) {
    let w = u128::from(m.sum_w.max(1));
    let r = |s: u64| ((u128::from(s) + w / 2) / w) as i64;
    (r(m.sum_x), r(m.sum_y))
}
