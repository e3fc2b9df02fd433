//! Pipeline steps 1-4 (seed 000 sections 3.1-3.2, DESIGN steps 1-4): 3x3 Gaussian,
//! edge candidates, the local 50 % level, sub-pixel edge points, and their class by
//! direction and DEDO response. Streaming: three raw rows and seven smoothed rows are
//! kept, nothing else; memory `10 W` bytes for rows `W` pixels wide.
//!
//! ```text
//! row ─► raw ring (3) ─► 3x3 Gaussian ─► smoothed ring (7) ─► centre row c = newest - 3
//!                                                              │ candidates: local max of
//!                                                              │ the row or column gradient
//!                                                              ▼
//!            levels L, R at +-3 px along the gradient axis, contrast test
//!            50 % crossing of (L + R) / 2, linear between the two samples around it
//!            direction (Sobel) -> nearest class within the gate; flanks: DEDO check
//!                                                              ▼
//!                                                EdgePoint { col, x_q8, y_q8, class }
//! ```
//!
//! # Units and conventions
//!
//! Positions are frame pixel coordinates: the centre of column `i`, row `j` is at
//! `(i, j)`, x right, y down, in 1/256 px (`_q8`). Directions (edge normals, from the
//! dark object towards the bright background) are millidegrees counter-clockwise
//! from +x with y **up**, the convention of [`dedo`](super::dedo).
//!
//! # Why the edge sits at the local 50 % level
//!
//! The binarising threshold (Otsu) lies wherever the histogram puts it, often many
//! grey levels from the midpoint; locating edges there would move both edges of a
//! diameter the same way and bias every diameter by a fraction of the blur width
//! (DESIGN step 2). Each point is instead placed where the smoothed profile crosses
//! the mean of the levels `L` and `R` found 3 px before and after it along the
//! gradient axis: local, so vignetting and uneven backlight do not move it, and for a
//! straight blurred edge the tails of `L` and `R` cancel, so the level is unbiased.
//! An edge must reach [`FULL_EDGE_Q8`] of the frame's object-to-background contrast:
//! the border of an oil film that attenuates the backlight by half or more does not,
//! and neither does the film-to-object step behind it (DESIGN, pitfalls). Its dark
//! side must also be at the object level (within [`OBJECT_LEVEL_Q8`] of the frame's
//! dark level), which the object has everywhere behind a backlight: near a convex
//! crest corner the dark-side sample 3 px into the tooth falls into the blur of the
//! crest edge, the mean level rises and the crossing moves outward (by up to 0.5 px
//! within 3 px of the corner, measured on rendered frames); on a short flank (60 px
//! at 0.027 mm/px) those points turned each flank line by about 0.03 deg. The test
//! removes the worst of them (the first 1-2 px); the rest, 0.15-0.25 px out over
//! the next 2 px, pass it and still bias short flanks slightly.
//!
//! # Files
//!
//! This file holds the stage (its rows, candidates, levels and points); beside it
//! `smooth` (the 3x3 Gaussian), `prescan` (the gradient pre-scan, four columns at a
//! time on the MCU), `classify` (classes, DEDO check, crossings) and `width` (edge
//! width statistics); the byte-lane instructions are in `vision::lanes`,
//! the packed DEDO kernels in [`dedo`](super::dedo).

mod classify;
mod prescan;
mod smooth;
mod width;

pub use classify::{FLAT_GATE_MDEG, kind_normal_mdeg};
pub use width::{MIN_WIDTH_SAMPLES, WIDTH_BINS, WIDTH_LIMIT_Q8};

use super::dedo::{DEDO_SIZE, DedoBank, DedoParams};
use super::lanes::vectorised;
use super::trig::sin_cos_q30;
use super::types::{EdgePoint, KINDS};
use classify::{AxisKernels, Classifier, crossing_q8, isqrt_newton, round_q30_to_q14};
use prescan::{
    COL_MAX, HIT_INDEX, Maxima, ROW_MAX, collect_maxima_words, copy_row_words, levels_words,
};
use smooth::{SmoothRow, smooth_row_swar};
use threadcam_protocol::VisionCounters;
use width::WidthStats;

/// Smoothed rows kept: the 7x7 DEDO window.
pub const RING_ROWS: usize = DEDO_SIZE;

/// Distance of the local levels from the candidate along the gradient axis, px.
pub const LEVEL_OFFSET: usize = 3;

/// Smallest central difference (grey levels over 2 px) that makes a pixel worth a
/// closer look; the contrast test decides.
pub const MIN_GRADIENT: i32 = 8;

/// Edge points one row can hold (RAM 16 B each). A crest row of a 10 TPI rod on the
/// 5480 px sensor has about 52 x 27 crest points; more are dropped and counted.
pub const MAX_ROW_POINTS: usize = 1024;

/// Columns scanned per block by the fast gradient pass: its buffer of hits (2 B
/// each, in the edge stage) and the per-block overhead of the scan (about 0.2
/// insns/px on the MCU at 256 columns). At most 16 384 (hit indices have 14 bits)
/// and 1024 (word indices are bytes).
pub const SCAN_CHUNK: usize = 1024;
const _: () = assert!(SCAN_CHUNK <= 1024 && SCAN_CHUNK.is_multiple_of(4));

/// Whether the gradient pre-scan and the levels run four columns at a time on
/// 32-bit words (module docs, "The gradient pre-scan"): on `arm` (the MCU, no
/// vector unit, the DSP extension's `UQSUB8`). Elsewhere `false`: the plain
/// per-column loops vectorise. Exact: both paths give the same points and levels
/// (unit test `word_scan_changes_no_output` runs both on the host).
pub const WORD_SCAN: bool = cfg!(target_arch = "arm");

/// Fraction of the frame's `bright - dark` contrast an edge must reach, 1/256.
pub const FULL_EDGE_Q8: i32 = 154; // 0.60

/// Largest distance of an edge's dark-side level above the frame's dark (object)
/// level, in 1/256 of the frame's contrast: 0.2. Behind a backlit silhouette the
/// object level is the same everywhere (no light passes), so a dark side brighter
/// than that is not solid object: the border of an oil film, or a point within
/// about 2 px of a convex corner (a crest corner), where the dark-side sample falls
/// into the blur of the other edge; its 50 % level is raised and the point lies
/// up to 0.5 px outward (module docs). Not tighter: on a straight edge blurred by
/// 1.5 px the dark-side sample 3 px along a row from a 30 deg flank is itself up
/// to 13 % of the contrast above the object level (the blur's tail plus noise);
/// 1/16 dropped most flank points of such frames.
pub const OBJECT_LEVEL_Q8: i32 = 51;

/// Settings of the edge stage, checked once per frame by [`EdgeStage::begin`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EdgeParams {
    /// Nominal included flank angle, millidegrees.
    pub included_angle_mdeg: u32,
    /// DEDO Thred1, 1/256 px.
    pub thred1_q8: u16,
    /// DEDO Thred2, 1/256 px.
    pub thred2_q8: u16,
    /// Which axis directions to look for: `[horizontal, vertical]`.
    pub axes: [bool; 2],
    /// Direction gate, millidegrees.
    pub gate_mdeg: u32,
    /// Smallest edge contrast, grey levels.
    pub edge_threshold: u16,
}

/// The edge stage of one frame.
pub struct EdgeStage<const W: usize> {
    raw: [[u8; W]; 3],
    smooth: [[u8; W]; RING_ROWS],
    width: usize,
    raw_rows: usize,
    smooth_rows: usize,
    /// Frame coordinates of the ROI's top-left pixel.
    origin: (u16, u16),
    classes: Classifier,
    dark: u8,
    bright: u8,
    points: [EdgePoint; MAX_ROW_POINTS],
    n_points: usize,
    widths: WidthStats,
    /// [`WORD_SCAN`], set by `begin`: a field so that a host test can run both
    /// paths (`false` until then, to keep the stage all zero bits).
    word_scan: bool,
    /// Whether the desktop's loops may run compiled for AVX2 when the CPU has it
    /// ([`vectorised`]), set by `begin`: a field so that a host test can run
    /// both widths.
    wide: bool,
    /// Scratch of `find_edges`: a chunk's hits and the words of the word scan
    /// with one (576 B). In the stage rather than on the stack, where they were
    /// cleared every row (measured on the MCU: 0.25 insns/px). The desktop's
    /// smoothing borrows `scan_hits` for its vertical sums before `find_edges`
    /// runs (the same reason: its 2 KB stack buffer was cleared every row).
    scan_hits: [u16; SCAN_CHUNK],
    scan_marks: [u8; SCAN_CHUNK / 4],
}

const EMPTY_POINT: EdgePoint = EdgePoint {
    col: 0,
    x_q8: 0,
    y_q8: 0,
    weight: 0,
    class: 0,
};

impl<const W: usize> Default for EdgeStage<W> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const W: usize> EdgeStage<W> {
    /// An idle stage (call [`EdgeStage::begin`] before each frame).
    pub const fn new() -> Self {
        EdgeStage {
            raw: [[0; W]; 3],
            smooth: [[0; W]; RING_ROWS],
            width: 0,
            raw_rows: 0,
            smooth_rows: 0,
            origin: (0, 0),
            // All zero bits (a stage in a `static` lands in `.bss`); `begin` sets
            // everything before a frame.
            classes: Classifier {
                params: EdgeParams {
                    included_angle_mdeg: 0,
                    thred1_q8: 0,
                    thred2_q8: 0,
                    axes: [false, false],
                    gate_mdeg: 0,
                    edge_threshold: 0,
                },
                banks: [AxisKernels::EMPTY; 2],
                pos_sum: [[0; 4]; 2],
                normals: [[0; KINDS as usize]; 2],
                units: [[(0, 0); KINDS as usize]; 2],
                cos_gate_q14: 0,
                cos_flat_gate_q14: 0,
            },
            dark: 0,
            bright: 0,
            points: [EMPTY_POINT; MAX_ROW_POINTS],
            n_points: 0,
            widths: WidthStats::EMPTY,
            word_scan: false,
            wide: false,
            scan_hits: [0; SCAN_CHUNK],
            scan_marks: [0; SCAN_CHUNK / 4],
        }
    }

    /// Whether this frame scans words: [`WORD_SCAN`], a constant outside tests
    /// (so the other path is not even compiled in), the field in tests.
    #[inline(always)]
    fn word_scan(&self) -> bool {
        if cfg!(test) {
            self.word_scan
        } else {
            WORD_SCAN
        }
    }

    /// Turns the word scan on or off for the frame begun (tests of its
    /// exactness).
    #[cfg(test)]
    pub(super) fn set_word_scan(&mut self, on: bool) {
        self.word_scan = on;
    }

    /// Allows or forbids the AVX2 build of the desktop's loops for the frame
    /// begun (tests of its exactness).
    #[cfg(test)]
    pub(super) fn set_wide(&mut self, on: bool) {
        self.wide = on;
    }

    /// Starts a frame of ROI rows `width` pixels wide (at most `W`) whose top-left
    /// pixel is at `origin` in the frame. Returns `false` (and processes nothing) if
    /// the width or the DEDO parameters are unusable.
    pub fn begin(&mut self, width: usize, origin: (u16, u16), params: EdgeParams) -> bool {
        self.width = 0;
        self.origin = origin;
        self.raw_rows = 0;
        self.smooth_rows = 0;
        self.dark = u8::MAX;
        self.bright = 0;
        self.n_points = 0;
        self.widths = WidthStats::EMPTY;
        self.word_scan = WORD_SCAN;
        self.wide = true;
        if width > W || width < 2 * (LEVEL_OFFSET + 2) + 1 {
            return false;
        }
        let cls = &mut self.classes;
        cls.params = params;
        cls.cos_gate_q14 = round_q30_to_q14(sin_cos_q30(i64::from(params.gate_mdeg)).1);
        let flat_gate = i64::from(params.gate_mdeg.min(FLAT_GATE_MDEG));
        cls.cos_flat_gate_q14 = round_q30_to_q14(sin_cos_q30(flat_gate).1);
        let half = i64::from(params.included_angle_mdeg / 2);
        for (axis, axis_mdeg) in [(0usize, 0i64), (1, 90_000)] {
            let bank = DedoBank::new(DedoParams {
                included_angle_mdeg: params.included_angle_mdeg,
                axis_angle_mdeg: axis_mdeg as i32,
                thred1_q8: params.thred1_q8,
                thred2_q8: params.thred2_q8,
            })
            .ok();
            let Some(bank) = bank else { return false };
            if let Some(sums) = cls.pos_sum.get_mut(axis) {
                for (sum, k) in sums.iter_mut().zip(bank.kernels.iter()) {
                    *sum = k
                        .weights
                        .iter()
                        .flatten()
                        .map(|&w| i32::from(w.max(0)))
                        .sum();
                }
            }
            if let (Some(n), Some(u)) = (cls.normals.get_mut(axis), cls.units.get_mut(axis)) {
                for ((kind, normal), unit) in (0u8..).zip(n.iter_mut()).zip(u.iter_mut()) {
                    *normal = kind_normal_mdeg(kind, axis_mdeg, half);
                    let (sin, cos) = sin_cos_q30(*normal);
                    // Q14 unit components lie within +-2^14: they fit i32.
                    *unit = (round_q30_to_q14(cos) as i32, round_q30_to_q14(sin) as i32);
                }
            }
            if let Some(b) = cls.banks.get_mut(axis) {
                *b = AxisKernels::new(&bank);
            }
        }
        self.width = width;
        true
    }

    /// Darkest and brightest smoothed level seen so far in this frame.
    pub fn levels(&self) -> (u8, u8) {
        (self.dark, self.bright)
    }

    /// Takes the next ROI row (`row.len()` should be the ROI width; shorter rows are
    /// padded with their last pixel, longer ones cut). When a centre row is complete,
    /// returns its frame row index and its edge points (frame coordinates).
    pub fn push_row(
        &mut self,
        row: &[u8],
        counters: &mut VisionCounters,
    ) -> Option<(u16, &[EdgePoint])> {
        let w = self.width;
        if w == 0 {
            return None;
        }
        let slot = self.raw_rows % 3;
        let word_scan = self.word_scan();
        if let Some(dst) = self.raw.get_mut(slot).and_then(|r| r.get_mut(..w)) {
            match row.get(..w) {
                Some(src) if word_scan => copy_row_words(dst, src),
                Some(src) => dst.copy_from_slice(src),
                None => {
                    // A short row: pad with its last pixel.
                    let last = row.last().copied().unwrap_or(0);
                    for (i, d) in dst.iter_mut().enumerate() {
                        *d = row.get(i).copied().unwrap_or(last);
                    }
                }
            }
        }
        self.raw_rows = self.raw_rows.saturating_add(1);
        if self.raw_rows < 3 {
            return None;
        }
        self.smooth_newest();
        if self.smooth_rows < RING_ROWS {
            return None;
        }
        // Centre row: smoothed row index (ROI rows) newest - 3; smoothed row k is ROI
        // row k + 1 (the first ROI row has no smoothed row).
        let centre_roi_row = self
            .smooth_rows
            .saturating_sub(RING_ROWS / 2 + 1)
            .saturating_add(1);
        self.find_edges(centre_roi_row, counters);
        let points = self.points.get(..self.n_points).unwrap_or(&[]);
        let frame_row = u16::try_from(centre_roi_row)
            .unwrap_or(u16::MAX)
            .saturating_add(self.origin.1);
        Some((frame_row, points))
    }

    /// Smooths the three newest raw rows into the ring and updates the levels.
    fn smooth_newest(&mut self) {
        let w = self.width;
        let word_scan = self.word_scan();
        let n = self.raw_rows;
        // Oldest, middle, newest raw rows.
        let idx = [n % 3, (n + 1) % 3, (n + 2) % 3];
        let (Some(r0), Some(r1), Some(r2)) = (
            self.raw.get(idx[0]),
            self.raw.get(idx[1]),
            self.raw.get(idx[2]),
        ) else {
            return;
        };
        let Some(out) = self.smooth.get_mut(self.smooth_rows % RING_ROWS) else {
            return;
        };
        // Levels from the interior (edge columns repeat a neighbour).
        let levels = (self.dark, self.bright);
        (self.dark, self.bright) = if word_scan {
            smooth_row_swar(r0, r1, r2, w, out);
            levels_words(out.get(1..w.saturating_sub(1)).unwrap_or(&[]), levels)
        } else {
            // The hit buffer (used by `find_edges` only) as scratch.
            let smooth = SmoothRow {
                rows: [r0, r1, r2],
                w,
                out,
                v: &mut self.scan_hits,
                levels,
            };
            vectorised(self.wide, smooth)
        };
        self.smooth_rows = self.smooth_rows.saturating_add(1);
    }

    fn find_edges(&mut self, c: usize, counters: &mut VisionCounters) {
        self.n_points = 0;
        let Some(win) = window(&self.smooth, self.smooth_rows) else {
            return;
        };
        let w = self.width;
        let [sm3, sm2, sm1, s0, sp1, sp2, sp3] = win;
        let k = LEVEL_OFFSET;
        let full = (i32::from(self.bright) - i32::from(self.dark)).max(0);
        let contrast_min =
            ((full * FULL_EDGE_Q8) >> 8).max(i32::from(self.classes.params.edge_threshold));
        let object_max = i32::from(self.dark) + ((full * OBJECT_LEVEL_Q8) >> 8);
        let at = |r: &[u8; W], x: usize| i32::from(r.get(x).copied().unwrap_or(0));
        let x_lo = k + 2;
        let x_hi = w.saturating_sub(k + 2);
        // Fast pass over a chunk: which columns have any gradient at all, and of
        // those the local maxima ([`collect_maxima`], [`collect_maxima_words`]);
        // the rest runs only there.
        let mut start = x_lo;
        let word_scan = self.word_scan();
        let wide = self.wide;
        let hits = &mut self.scan_hits;
        // Scratch of the word scan: the words with hits.
        let marked = &mut self.scan_marks;
        while start < x_hi {
            let end = start.saturating_add(SCAN_CHUNK).min(x_hi);
            let (Some(left), Some(right), Some(up), Some(down)) = (
                s0.get(start - 1..end - 1),
                s0.get(start + 1..end + 1),
                sm1.get(start..end),
                sp1.get(start..end),
            ) else {
                break;
            };
            let rows = [left, right, up, down];
            let column = [sm2, sm1, s0, sp1, sp2].map(|r| r.as_slice());
            let n_hits = if word_scan {
                collect_maxima_words(rows, (column, start), hits, marked)
            } else {
                let column = (column, start);
                vectorised(wide, Maxima { rows, column, hits })
            };
            let chunk_start = start;
            start = end;
            for &hit in hits.get(..n_hits).unwrap_or(&[]) {
                let i = usize::from(hit & HIT_INDEX);
                let x = chunk_start + i;
                // Columns x-3..=x+3 of the centre row (x lies in 5..w-5: all within
                // the row; one check a row, not a pixel).
                let Some(m) = s0
                    .get(x - 3..x + 4)
                    .and_then(|px| <&[u8; 7]>::try_from(px).ok())
                else {
                    continue;
                };
                let m = m.map(i32::from);
                let (a2, a1, b1, b2) = (at(sm2, x), at(sm1, x), at(sp1, x), at(sp2, x));
                // The local-maximum tests along the row and the column (the
                // pre-scan made them: bits 15 and 14 of the hit); which one
                // applies (the Sobel direction) is asked only if one passes.
                let (row_max, col_max) = (hit & ROW_MAX != 0, hit & COL_MAX != 0);
                if !row_max && !col_max {
                    continue;
                }
                let (Some(u), Some(d)) = (
                    sm1.get(x - 1..x + 2)
                        .and_then(|px| <&[u8; 3]>::try_from(px).ok()),
                    sp1.get(x - 1..x + 2)
                        .and_then(|px| <&[u8; 3]>::try_from(px).ok()),
                ) else {
                    continue;
                };
                let (u, d) = (u.map(i32::from), d.map(i32::from));
                // Sobel, y down.
                let sx = (u[2] + 2 * m[4] + d[2]) - (u[0] + 2 * m[2] + d[0]);
                let sy = (d[0] + 2 * d[1] + d[2]) - (u[0] + 2 * u[1] + u[2]);
                let along_row = sx.abs() >= sy.abs();
                let is_max = if along_row { row_max } else { col_max };
                if !is_max {
                    continue;
                }
                counters.candidates = counters.candidates.saturating_add(1);
                // The profile across the edge, offsets -3..=3 along the gradient axis.
                let p: [i32; 7] = if along_row {
                    m
                } else {
                    [at(sm3, x), a2, a1, m[3], b1, b2, at(sp3, x)]
                };
                let (l, r) = (p[0], p[6]);
                if (r - l).abs() < contrast_min || l.min(r) > object_max {
                    counters.rejected_contrast = counters.rejected_contrast.saturating_add(1);
                    continue;
                }
                let Some(offset_q8) = crossing_q8(&p, 2 * (l + r), 0) else {
                    counters.rejected_crossing = counters.rejected_crossing.saturating_add(1);
                    continue;
                };
                // Width between the 25 % and 75 % crossings, across the edge.
                let (q1, q3) = (
                    crossing_q8(&p, 3 * l + r, offset_q8),
                    crossing_q8(&p, l + 3 * r, offset_q8),
                );
                // |sx|, |sy| <= 4 * 255 and the quartile offsets lie within +-3 px
                // (768): every product below fits u32, and the division is the
                // core's (no 64-bit helper on the MCU).
                let along = if along_row { sx } else { sy }.unsigned_abs();
                let g = isqrt_newton(sx.unsigned_abs().pow(2) + sy.unsigned_abs().pow(2)).max(1);
                let width_q8 = match (q1, q3) {
                    (Some(a), Some(b)) => (a - b).unsigned_abs() * along / g,
                    // A quartile outside the window: wider than 3 px either way.
                    _ => 6 * 256,
                };
                if self.widths.broadened(width_q8) {
                    counters.rejected_width = counters.rejected_width.saturating_add(1);
                    continue;
                }
                // Outward normal (y up): the gradient, dark to bright.
                let Some(class) = self.classes.classify((sx, -sy), &win, x) else {
                    counters.rejected_direction = counters.rejected_direction.saturating_add(1);
                    continue;
                };
                let Some(class) = class else {
                    counters.rejected_dedo = counters.rejected_dedo.saturating_add(1);
                    continue;
                };
                let col = (x as u16).saturating_add(self.origin.0);
                let xi = i64::from(col) * 256;
                let yi = (c as i64 + i64::from(self.origin.1)) * 256;
                let offset_q8 = i64::from(offset_q8);
                let (px, py) = if along_row {
                    (xi + offset_q8, yi)
                } else {
                    (xi, yi + offset_q8)
                };
                let point = EdgePoint {
                    col,
                    x_q8: px.max(0) as u32,
                    y_q8: py.max(0) as u32,
                    weight: 1,
                    class,
                };
                match self.points.get_mut(self.n_points) {
                    Some(slot) => {
                        *slot = point;
                        self.n_points += 1;
                    }
                    None => counters.points_overflow = counters.points_overflow.saturating_add(1),
                }
            }
        }
    }
}

/// The smoothed ring rows for centre offsets -3..=3 (oldest first), once seven
/// smoothed rows exist.
fn window<const W: usize>(
    smooth: &[[u8; W]; RING_ROWS],
    rows: usize,
) -> Option<[&[u8; W]; RING_ROWS]> {
    let newest = rows.checked_sub(1)?;
    let mut out: [&[u8; W]; RING_ROWS] = [smooth.first()?; RING_ROWS];
    for (k, o) in out.iter_mut().enumerate() {
        let age = RING_ROWS - 1 - k;
        *o = smooth.get(newest.checked_sub(age)? % RING_ROWS)?;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frames for the exactness tests: noise, blurred discs and a sawtooth
    /// profile (flanks and crests) at several angles, flat fields with sparse
    /// spikes, steps of every size around `MIN_GRADIENT`.
    fn test_frames() -> Vec<(usize, usize, Vec<u8>)> {
        let mut seed = 0x0000_ddb1_a5e5_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let mut out = vec![];
        for k in 0..40usize {
            let w = [11usize, 16, 33, 64, 100, 257, 640, 1001, 5480, 5760][k % 10];
            let h = 10 + (next() % 30) as usize;
            let kind = k % 5;
            let (dark, bright) = (20 + (next() % 40) as i32, 180 + (next() % 70) as i32);
            let angle = (next() % 360) as f64 * core::f64::consts::PI / 180.0;
            let (ca, sa) = (angle.cos(), angle.sin());
            let step = (next() % 12) as u8;
            let mut px = vec![0u8; w * h];
            for y in 0..h {
                for x in 0..w {
                    let r = next();
                    let noise = (r % 3) as i32 - 1;
                    let (xf, yf) = (x as f64, y as f64);
                    let v = match kind {
                        0 => r as u8 as i32,
                        1 => {
                            let d = ((xf - 0.3 * w as f64).powi(2) + (yf - 0.5 * h as f64).powi(2))
                                .sqrt()
                                - 0.2 * w.min(4 * h) as f64;
                            let t = (d / 1.5).clamp(-1.0, 1.0) * 0.5 + 0.5;
                            (dark as f64 + t * (bright - dark) as f64) as i32 + noise
                        }
                        2 => {
                            // A thread-like sawtooth, rotated.
                            let u = xf * ca + yf * sa;
                            let v = -xf * sa + yf * ca;
                            let tooth = (u / 23.0).rem_euclid(1.0);
                            let edge = 0.5 * h as f64 + 8.0 * (2.0 * tooth - 1.0).abs() - 4.0;
                            let t = ((v - edge) / 1.2).clamp(-1.0, 1.0) * 0.5 + 0.5;
                            (dark as f64 + t * (bright - dark) as f64) as i32 + noise
                        }
                        3 => {
                            if r % 97 == 0 {
                                (r >> 8) as u8 as i32
                            } else {
                                bright + noise
                            }
                        }
                        _ => {
                            if (x / 13 + y / 7) % 2 == 0 {
                                100
                            } else {
                                100 + i32::from(step)
                            }
                        }
                    };
                    px[y * w + x] = v.clamp(0, 255) as u8;
                }
            }
            out.push((w, h, px));
        }
        out
    }

    /// One centre row's output: frame row, points, levels after it, counters.
    type RowOut = (u16, Vec<EdgePoint>, (u8, u8), VisionCounters);

    /// Every row's output and the levels of a frame through a stage.
    fn run_stage(
        stage: &mut EdgeStage<5760>,
        (word_scan, wide): (bool, bool),
        (w, h, px): &(usize, usize, Vec<u8>),
        axes: [bool; 2],
    ) -> Vec<RowOut> {
        let params = EdgeParams {
            included_angle_mdeg: 60_000,
            thred1_q8: 256,
            thred2_q8: 512,
            axes,
            gate_mdeg: 10_000,
            edge_threshold: 10,
        };
        assert!(stage.begin(*w, (3, 5), params) || *w < 11);
        stage.set_word_scan(word_scan);
        stage.set_wide(wide);
        let mut out = vec![];
        for row in px.chunks(*w).take(*h) {
            let mut counters = VisionCounters::default();
            let got = stage.push_row(row, &mut counters);
            if let Some((y, points)) = got {
                out.push((y, points.to_vec(), stage.levels(), counters));
            }
        }
        out
    }

    #[test]
    fn word_scan_changes_no_output() {
        let mut a: Box<EdgeStage<5760>> = Box::default();
        let mut b: Box<EdgeStage<5760>> = Box::default();
        let mut points = 0usize;
        for (i, f) in test_frames().iter().enumerate() {
            for axes in [[true, true], [true, false], [false, true]] {
                let with = run_stage(&mut a, (true, false), f, axes);
                let without = run_stage(&mut b, (false, false), f, axes);
                assert_eq!(
                    with, without,
                    "frame {i} ({} x {}), axes {axes:?}",
                    f.0, f.1
                );
                // The desktop's loops in their AVX2 build (where the CPU has it).
                let wide = run_stage(&mut b, (false, true), f, axes);
                assert_eq!(
                    with, wide,
                    "AVX2: frame {i} ({} x {}), axes {axes:?}",
                    f.0, f.1
                );
                points += with.iter().map(|r| r.1.len()).sum::<usize>();
            }
        }
        // The frames do have edges (1 926 points since the object-level check and the
        // 5 deg flat gate; the test's property is the equality above).
        assert!(points > 1_500, "{points}");
    }
}
