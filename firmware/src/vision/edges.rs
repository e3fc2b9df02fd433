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
//! # The 3x3 Gaussian
//!
//! `[1 2 1]^T [1 2 1] / 16`, rounded half up: `(sum + 8) >> 4`. Edge columns repeat
//! their neighbour; the first and last rows of the ROI produce no smoothed row.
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
//! # The gradient pre-scan, four columns at a time
//!
//! A column of the centre row is looked at closely only where its central
//! difference along the row or the column reaches [`MIN_GRADIENT`]: most of a
//! backlit frame is flat background or flat object, so few are. With
//! [`WORD_SCAN`] (on `arm`: the Cortex-M4 has no vector unit but has the DSP
//! extension's byte-lane instructions) the test runs on 32-bit words of four
//! columns: per-byte absolute differences from two saturating byte subtractions
//! (`UQSUB8`, see `uqsub8`), one mask for the four columns, the columns of a word
//! with a hit picked out afterwards; the frame's levels come from the same
//! instructions (per-byte minimum and maximum of four smoothed values). Exact: the
//! same columns, the same levels as the plain per-column scan the desktop runs
//! vectorised (unit test `word_scan_changes_no_output` runs both on the host, with
//! the instructions modelled in plain Rust).
//!
//! # Classes
//!
//! For each axis direction `A` (0 deg horizontal, 90 deg vertical) six classes, by the
//! nominal outward normal: the four flanks of [`Flank`] (normal `A + 180 - b`, `A + b`,
//! `A + 180 + b`, `A - b` for the half angle `b`) and the two flats parallel to the
//! axis: crest or root of the upper profile (normal `A + 90`) and of the lower
//! (`A - 90`). Class id = `6 * axis + kind`. A point takes the class whose normal is
//! nearest its Sobel direction if within the gate (the inclination tolerance); flank
//! points must also have their class's DEDO kernel as the strongest of the four, with
//! a response of at least `edge_threshold` times the kernel's positive weight sum.
//! The gate also trims each flank to its straight part: where the profile turns into
//! the crest or the root arc, the direction leaves the gate (DESIGN, pitfalls). The
//! two flat classes have a narrower gate, [`FLAT_GATE_MDEG`], so that a root point
//! is the root bottom and not the fillets beside it.

use super::components::EdgePoint;
use super::dedo::{DEDO_SIZE, DedoBank, DedoParams, Flank, Kernel};
use super::trig::sin_cos_q30;
use threadcam_protocol::VisionCounters;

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

/// Bins of the edge-width histogram, 1/16 px each (0 to 8 px).
pub const WIDTH_BINS: usize = 128;

/// Edge widths seen before the width test starts.
pub const MIN_WIDTH_SAMPLES: u32 = 48;

/// An edge is broadened when its 25-75 % width exceeds the frame's reference width
/// (the first quartile of all widths so far) times this, 1/256, plus 1/16 px.
pub const WIDTH_LIMIT_Q8: i64 = 320; // 1.25

/// Classes per axis direction (four flanks, two flats).
pub const KINDS: u8 = 6;

/// Direction gate of the two flat classes (crest and root), millidegrees; the
/// configured gate applies if narrower. The flank gate (the inclination tolerance,
/// default 10 deg) would admit the root fillets' points up to `rho (1 - cos 10 deg)`
/// above the root bottom (5 um for the 0.125 P fillet of a 10 TPI thread) and pull
/// the root point, and with it the minor diameter, outward by about 1.3 um a side;
/// within 5 deg of the nominal flat direction that bias is a quarter of it, and a
/// crest or root tilted by up to 3 deg (an axis tilted in the image) still passes.
pub const FLAT_GATE_MDEG: u32 = 5_000;

/// Kind of the flat (crest or root) of the upper profile.
pub const UPPER_FLAT: u8 = 4;

/// Kind of the flat (crest or root) of the lower profile.
pub const LOWER_FLAT: u8 = 5;

/// Class id of `kind` for axis `axis` (0 horizontal, 1 vertical).
pub const fn class_id(axis: u8, kind: u8) -> u8 {
    axis.wrapping_mul(KINDS).wrapping_add(kind)
}

/// Nominal outward normal of `kind` for an axis at `axis_mdeg` and half angle
/// `half_mdeg` (module docs).
pub fn kind_normal_mdeg(kind: u8, axis_mdeg: i64, half_mdeg: i64) -> i64 {
    let rel = match kind {
        0 => Flank::UpperLeft.normal_angle_mdeg(half_mdeg),
        1 => Flank::UpperRight.normal_angle_mdeg(half_mdeg),
        2 => Flank::LowerLeft.normal_angle_mdeg(half_mdeg),
        3 => Flank::LowerRight.normal_angle_mdeg(half_mdeg),
        UPPER_FLAT => 90_000,
        _ => -90_000,
    };
    axis_mdeg.saturating_add(rel)
}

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
    /// Scratch of `find_edges`: a chunk's hits and the words of the word scan
    /// with one (576 B). In the stage rather than on the stack, where they were
    /// cleared every row (measured on the MCU: 0.25 insns/px).
    scan_hits: [u16; SCAN_CHUNK],
    scan_marks: [u8; SCAN_CHUNK / 4],
}

/// Histogram of perpendicular 25-75 % edge widths of one frame, 1/16 px bins.
struct WidthStats {
    bins: [u16; WIDTH_BINS],
    n: u32,
    /// Cached [`WidthStats::reference_bin`] and the count in the bins below it.
    ref_bin: usize,
    below: u32,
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
            smooth_row(r0, r1, r2, w, out);
            let (mut dark, mut bright) = levels;
            for &v in out.get(1..w.saturating_sub(1)).unwrap_or(&[]) {
                dark = dark.min(v);
                bright = bright.max(v);
            }
            (dark, bright)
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
        // Fast pass over a chunk: which columns have any gradient at all
        // ([`collect_hits`]); the rest runs only there.
        let mut start = x_lo;
        let word_scan = self.word_scan();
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
            let n_hits = if word_scan {
                let column = [sm2, sm1, s0, sp1, sp2].map(|r| r.as_slice());
                collect_maxima_words(rows, (column, start), hits, marked)
            } else {
                collect_hits(rows, hits)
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
                let gx = m[4] - m[2];
                let gy = b1 - a1;
                // The local-maximum tests along the row and the column (the word
                // scan made them already: bits 15 and 14 of the hit); which one
                // applies (the Sobel direction) is asked only if one passes.
                let (row_max, col_max) = if word_scan {
                    (hit & ROW_MAX != 0, hit & COL_MAX != 0)
                } else {
                    (
                        gx.abs() >= MIN_GRADIENT
                            && gx.abs() > (m[3] - m[1]).abs()
                            && gx.abs() >= (m[5] - m[3]).abs(),
                        gy.abs() >= MIN_GRADIENT
                            && gy.abs() > (m[3] - a2).abs()
                            && gy.abs() >= (b2 - m[3]).abs(),
                    )
                };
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

impl WidthStats {
    const EMPTY: WidthStats = WidthStats {
        bins: [0; WIDTH_BINS],
        n: 0,
        ref_bin: 0,
        below: 0,
    };

    /// The first bin where the cumulative count exceeds `n / 4` (the last bin if
    /// none does). Kept from call to call: the histogram changes by one count per
    /// call, so the bin moves by a step or two, not a scan of all bins.
    fn reference_bin(&mut self) -> usize {
        let quartile = self.n / 4;
        let bin = |b: usize| u32::from(self.bins.get(b).copied().unwrap_or(0));
        // Down while the bins below already hold more than the quartile ...
        while self.ref_bin > 0 && self.below > quartile {
            self.ref_bin -= 1;
            self.below = self.below.saturating_sub(bin(self.ref_bin));
        }
        // ... then up while the cumulative count up to `ref_bin` does not exceed it.
        while self.ref_bin < WIDTH_BINS - 1
            && self.below.saturating_add(bin(self.ref_bin)) <= quartile
        {
            self.below = self.below.saturating_add(bin(self.ref_bin));
            self.ref_bin += 1;
        }
        self.ref_bin
    }

    /// Records an edge width and says whether it is broadened against the frame's
    /// reference (module docs).
    fn broadened(&mut self, width_q8: u32) -> bool {
        let bin = usize::try_from(width_q8 / 16)
            .unwrap_or(usize::MAX)
            .min(WIDTH_BINS - 1);
        let verdict = self.n >= MIN_WIDTH_SAMPLES && {
            let ref_q8 = self.reference_bin() as i64 * 16 + 8;
            i64::from(width_q8) > ref_q8 * WIDTH_LIMIT_Q8 / 256 + 16
        };
        if self.bins.get(bin) == Some(&u16::MAX) {
            // Keep the shape: halve every bin.
            self.bins.iter_mut().for_each(|v| *v /= 2);
            self.n = self.bins.iter().map(|&v| u32::from(v)).sum();
            self.below = self
                .bins
                .iter()
                .take(self.ref_bin)
                .map(|&v| u32::from(v))
                .sum();
        }
        if let Some(n) = self.bins.get_mut(bin) {
            *n = n.saturating_add(1);
            self.n = self.n.saturating_add(1);
            if bin < self.ref_bin {
                self.below = self.below.saturating_add(1);
            }
        }
        verdict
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

/// A DEDO kernel packed for the Cortex-M4's dual 16-bit multiply-accumulate
/// (`SMLAD`, see [`smlad`]): per row, the weights of columns `(0, 2)`, `(1, 3)`,
/// `(4, 6)` and `(5, -)` as pairs of 16-bit lanes, in the order in which eight
/// pixels of a row come out of two words split into even and odd bytes
/// (`v & 0x00ff00ff`, `(v >> 8) & 0x00ff00ff`). A row then costs two loads, four
/// splits and four `SMLAD`s, two cells each; the sums are those of
/// [`Kernel::apply`] (integers: exact).
#[derive(Clone, Copy)]
struct PackedKernel {
    rows: [[u32; 4]; DEDO_SIZE],
    /// The plain weights, for a window too close to the row's end for eight-pixel
    /// loads (not reached from `find_edges`, whose columns keep 5 px from it).
    weights: [[i8; DEDO_SIZE]; DEDO_SIZE],
}

impl PackedKernel {
    const EMPTY: PackedKernel = PackedKernel {
        rows: [[0; 4]; DEDO_SIZE],
        weights: [[0; DEDO_SIZE]; DEDO_SIZE],
    };

    fn new(k: &Kernel<DEDO_SIZE>) -> PackedKernel {
        let mut out = PackedKernel::EMPTY;
        out.weights = k.weights;
        let lane = |row: &[i8; DEDO_SIZE], c: usize| {
            u32::from(row.get(c).map_or(0, |&w| i16::from(w) as u16))
        };
        for (packed, row) in out.rows.iter_mut().zip(k.weights.iter()) {
            for (j, p) in packed.iter_mut().enumerate() {
                // Lanes of pair j: columns (0, 2), (1, 3), (4, 6), (5, 7).
                let c = (j / 2) * 4 + j % 2;
                *p = lane(row, c) | (lane(row, c + 2) << 16);
            }
        }
        out
    }

    /// The response at column `x` of the window, equal to [`Kernel::apply`]'s:
    /// `None` where the 7x7 square does not fit.
    fn apply<const W: usize>(&self, win: &[&[u8; W]; RING_ROWS], x: usize) -> Option<i32> {
        const M: u32 = 0x00ff_00ff;
        let x0 = x.checked_sub(DEDO_SIZE / 2)?;
        if x0.checked_add(DEDO_SIZE)? > W {
            return None;
        }
        let mut acc = 0i32;
        if x0 + 8 > W {
            for (row, weights) in win.iter().zip(self.weights.iter()) {
                let px = row.get(x0..).unwrap_or(&[]);
                for (&p, &w) in px.iter().zip(weights) {
                    acc += i32::from(p) * i32::from(w);
                }
            }
            return Some(acc);
        }
        for (row, w) in win.iter().zip(self.rows.iter()) {
            let Some(px) = row.get(x0..x0 + 8) else {
                continue;
            };
            let (lo, hi) = px.split_at(4);
            let (lo, hi) = (word(lo), word(hi));
            acc = smlad(lo & M, w[0], acc);
            acc = smlad((lo >> 8) & M, w[1], acc);
            acc = smlad(hi & M, w[2], acc);
            acc = smlad((hi >> 8) & M, w[3], acc);
        }
        Some(acc)
    }
}

impl PackedKernel {
    /// [`PackedKernel::apply`] of two kernels in one pass: each row's pixels
    /// loaded and split once for both.
    fn apply_pair<const W: usize>(
        a: &PackedKernel,
        b: &PackedKernel,
        win: &[&[u8; W]; RING_ROWS],
        x: usize,
    ) -> Option<(i32, i32)> {
        const M: u32 = 0x00ff_00ff;
        let x0 = x.checked_sub(DEDO_SIZE / 2)?;
        if x0.checked_add(8)? > W {
            return Some((a.apply(win, x)?, b.apply(win, x)?));
        }
        let (mut acc_a, mut acc_b) = (0i32, 0i32);
        for ((row, wa), wb) in win.iter().zip(a.rows.iter()).zip(b.rows.iter()) {
            let Some(px) = row.get(x0..x0 + 8) else {
                continue;
            };
            let (lo, hi) = px.split_at(4);
            let (lo, hi) = (word(lo), word(hi));
            let lanes = [lo & M, (lo >> 8) & M, hi & M, (hi >> 8) & M];
            for ((&l, &wa), &wb) in lanes.iter().zip(wa).zip(wb) {
                acc_a = smlad(l, wa, acc_a);
                acc_b = smlad(l, wb, acc_b);
            }
        }
        Some((acc_a, acc_b))
    }
}

/// `acc` plus the products of the low and of the high signed 16-bit lanes of `a`
/// and `b`: the Cortex-M4's `SMLAD` (DSP extension) on `arm`, the same in plain
/// Rust elsewhere. The DEDO sums stay far below overflow (49 cells of at most
/// 255 x 128).
#[inline(always)]
fn smlad(a: u32, b: u32, acc: i32) -> i32 {
    #[cfg(target_arch = "arm")]
    {
        let out: i32;
        // SAFETY: SMLAD reads three registers and writes one; it touches no memory
        // and no stack (on overflow it would set the sticky Q flag, which nothing
        // here reads; flags are declared clobbered). thumbv7em has it.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "smlad {out}, {a}, {b}, {acc}",
                out = lateout(reg) out,
                a = in(reg) a,
                b = in(reg) b,
                acc = in(reg) acc,
                options(pure, nomem, nostack)
            );
        }
        out
    }
    #[cfg(not(target_arch = "arm"))]
    {
        let lo = i32::from(a as u16 as i16) * i32::from(b as u16 as i16);
        let hi = i32::from((a >> 16) as u16 as i16) * i32::from((b >> 16) as u16 as i16);
        acc.wrapping_add(lo).wrapping_add(hi)
    }
}

/// The DEDO kernels of one axis direction, ready to apply.
#[derive(Clone, Copy)]
struct AxisKernels {
    kernels: [PackedKernel; 4],
    /// `Some(j)` when kernel `k` is exactly kernel `j < k` negated (for the seed's
    /// antisymmetric kernels: lower-right = -upper-left, lower-left = -upper-right):
    /// its response is then `-response[j]`, not computed again.
    negation_of: [Option<u8>; 4],
    /// Kernels 0 and 1 are computed and 2 and 3 are negations of them (the
    /// seed's kernels: `negation_of` is `[None, None, Some(1), Some(0)]`): the two
    /// computed kernels then share one pass over the window.
    pair: bool,
}

impl AxisKernels {
    const EMPTY: AxisKernels = AxisKernels {
        kernels: [PackedKernel::EMPTY; 4],
        negation_of: [None; 4],
        pair: false,
    };

    fn new(bank: &DedoBank) -> AxisKernels {
        let mut out = AxisKernels::EMPTY;
        for (k, kernel) in bank.kernels.iter().enumerate() {
            if let Some(s) = out.kernels.get_mut(k) {
                *s = PackedKernel::new(kernel);
            }
            let negation = bank.kernels.iter().take(k).position(|other| {
                kernel
                    .weights
                    .iter()
                    .flatten()
                    .zip(other.weights.iter().flatten())
                    .all(|(&a, &b)| i16::from(a) == -i16::from(b))
            });
            if let Some(n) = out.negation_of.get_mut(k) {
                *n = negation.map(|j| j as u8);
            }
        }
        out.pair = matches!(out.negation_of, [None, None, Some(0 | 1), Some(0 | 1)]);
        out
    }

    /// The four responses at column `x`, each equal to [`Kernel::apply`]'s.
    fn responses<const W: usize>(&self, win: &[&[u8; W]; RING_ROWS], x: usize) -> Option<[i32; 4]> {
        if self.pair {
            let [k0, k1, ..] = &self.kernels;
            let (r0, r1) = PackedKernel::apply_pair(k0, k1, win, x)?;
            let of = |k: usize| match self.negation_of.get(k) {
                Some(Some(0)) => r0.wrapping_neg(),
                _ => r1.wrapping_neg(),
            };
            return Some([r0, r1, of(2), of(3)]);
        }
        let mut out = [0i32; 4];
        for k in 0..4usize {
            let r = match self.negation_of.get(k).copied().flatten() {
                Some(j) => out.get(usize::from(j)).copied().unwrap_or(0).wrapping_neg(),
                None => self.kernels.get(k)?.apply(win, x)?,
            };
            if let Some(o) = out.get_mut(k) {
                *o = r;
            }
        }
        Some(out)
    }
}

/// Class nominal directions and the DEDO kernels of one frame.
struct Classifier {
    params: EdgeParams,
    /// All zero until [`EdgeStage::begin`] sets both (no `Option`: its `None`
    /// would not be zero bits, and the stage must stay in `.bss`).
    banks: [AxisKernels; 2],
    /// Sum of each kernel's positive weights: its response to a unit step.
    pos_sum: [[i32; 4]; 2],
    normals: [[i64; KINDS as usize]; 2],
    /// The class normals as unit vectors, Q14 (y up).
    units: [[(i32, i32); KINDS as usize]; 2],
    /// cos(gate), Q14.
    cos_gate_q14: i64,
    /// cos(flat gate), Q14: [`FLAT_GATE_MDEG`] or the gate if narrower.
    cos_flat_gate_q14: i64,
}

impl Classifier {
    /// The class of a point with outward normal `normal` at column `x` of the window:
    /// `None` when no class is within the gate or DEDO disagrees with the direction,
    /// `Some(None)` when the DEDO response is too weak, `Some(Some(class))` otherwise.
    ///
    /// The nearest class direction is the one with the largest dot product with the
    /// gradient `g = (gx, gy)` (y up); it is within the gate when
    /// `n . g >= cos(gate) |g|`, compared squared in integers: no angle is computed
    /// per point.
    fn classify<const W: usize>(
        &self,
        g: (i32, i32),
        win: &[&[u8; W]; RING_ROWS],
        x: usize,
    ) -> Option<Option<u8>> {
        let (gx, gy) = g;
        // The first largest dot product over the enabled axes.
        let mut best: Option<(i32, u8, u8)> = None;
        for (axis, (units, &on)) in (0u8..).zip(self.units.iter().zip(self.params.axes.iter())) {
            if !on {
                continue;
            }
            // |u| <= 2^14 and |g| <= 4 * 255 per component (Sobel): < 2^26.
            let dots = units.map(|(ux, uy)| ux * gx + uy * gy); // Q14
            let (mut d, mut k) = (dots[0], 0u8);
            for (kind, &dot) in (1u8..).zip(dots.iter().skip(1)) {
                if dot > d {
                    (d, k) = (dot, kind);
                }
            }
            if best.is_none_or(|(bd, _, _)| d > bd) {
                best = Some((d, axis, k));
            }
        }
        let (dot, axis, kind) = best?;
        // |g| < 2^11 and the units are Q14: every product below fits i64 easily.
        let (gx, gy, dot) = (i64::from(gx), i64::from(gy), i64::from(dot));
        let g2 = gx * gx + gy * gy;
        if dot <= 0 || dot * dot < self.cos_gate_q14 * self.cos_gate_q14 * g2 {
            return None;
        }
        if kind >= 4 {
            let c = self.cos_flat_gate_q14;
            return (dot * dot >= c * c * g2).then_some(Some(class_id(axis, kind)));
        }
        // DEDO: the class's kernel must respond most, and strongly enough.
        let bank = self.banks.get(usize::from(axis))?;
        let responses = bank.responses(win, x)?;
        let strongest =
            (0u8..4).max_by_key(|&i| responses.get(usize::from(i)).copied().unwrap_or(i32::MIN))?;
        if strongest != kind {
            return None;
        }
        let need = self
            .pos_sum
            .get(usize::from(axis))
            .and_then(|s| s.get(usize::from(kind)))
            .copied()
            .unwrap_or(i32::MAX)
            .saturating_mul(i32::from(self.params.edge_threshold));
        if responses.get(usize::from(kind)).copied().unwrap_or(0) < need {
            return Some(None);
        }
        Some(Some(class_id(axis, kind)))
    }
}

/// The gradient pre-scan of a chunk: the indices `i` (into `hits`, in order) where
/// `|left[i] - right[i]|` or `|up[i] - down[i]|` reaches [`MIN_GRADIENT`]; returns
/// how many (the slices are at most [`SCAN_CHUNK`] long).
///
/// A flag pass that vectorises, then the set flags collected eight at a time
/// (almost all zero): the desktop's. The MCU's is [`collect_maxima_words`].
fn collect_hits(rows: [&[u8]; 4], hits: &mut [u16; SCAN_CHUNK]) -> usize {
    let [left, right, up, down] = rows;
    let min = MIN_GRADIENT as u8;
    let mut n_hits = 0usize;
    let mut flags = [0u8; SCAN_CHUNK];
    for (f, ((&l, &r), (&u, &d))) in flags
        .iter_mut()
        .zip(left.iter().zip(right).zip(up.iter().zip(down)))
    {
        *f = u8::from(l.abs_diff(r) >= min) | u8::from(u.abs_diff(d) >= min);
    }
    let n = left.len().min(SCAN_CHUNK);
    for (w8, bytes) in flags.get(..n).unwrap_or(&[]).chunks(8).enumerate() {
        let mut word = [0u8; 8];
        for (o, &b) in word.iter_mut().zip(bytes) {
            *o = b;
        }
        if u64::from_ne_bytes(word) == 0 {
            continue;
        }
        for (j, &b) in bytes.iter().enumerate() {
            if b != 0
                && let Some(h) = hits.get_mut(n_hits)
            {
                *h = (w8 * 8 + j) as u16;
                n_hits += 1;
            }
        }
    }
    n_hits
}

/// Bit of a word-scan hit: the column is a local maximum of `|gx|` along the row.
const ROW_MAX: u16 = 1 << 15;

/// Bit of a word-scan hit: the column is a local maximum of `|gy|` along the column.
const COL_MAX: u16 = 1 << 14;

/// The column (index into the chunk) of a word-scan hit.
const HIT_INDEX: u16 = COL_MAX - 1;

/// [`collect_hits`] four columns at a time, and the local-maximum tests of
/// `find_edges` with it (module docs, "The gradient pre-scan"): the hits in the
/// same order, each with [`ROW_MAX`] and [`COL_MAX`] set as `find_edges` would set
/// them, and only those with one of them (the others `find_edges` drops).
///
/// `rows` are the pre-scan's slices (as for [`collect_hits`]); `column` the
/// smoothed rows `-2..=2` around the centre row and the chunk's first column.
/// A byte of `|l - r| | |u - d|` (per byte, from [`uqsub8`]) reaches
/// [`MIN_GRADIENT`] (8) exactly when one of its bits 3..7 is set: a word without
/// any costs one test. The words with one are then tested whole: per byte
/// `|gx|` at the column and its two neighbours along the row, `|gy|` at the
/// column and the rows above and below, compared by saturating subtractions,
/// each verdict in bit 7 of its byte (`uqadd8` of `0x7f` or `0x78`: bit 7 set
/// exactly when the byte is non-zero, or at least 8). The last one to three
/// columns go column by column.
// Not inlined: on its own the loop keeps its state in registers (inlined into
// `find_edges` it spilled; measured on the MCU).
#[inline(never)]
fn collect_maxima_words(
    rows: [&[u8]; 4],
    (column, first): ([&[u8]; 5], usize),
    hits: &mut [u16; SCAN_CHUNK],
    marks: &mut [u8; SCAN_CHUNK / 4],
) -> usize {
    let [left, right, up, down] = rows;
    let n = left
        .len()
        .min(right.len())
        .min(up.len())
        .min(down.len())
        .min(SCAN_CHUNK);
    let (Some(left), Some(right), Some(up), Some(down)) =
        (left.get(..n), right.get(..n), up.get(..n), down.get(..n))
    else {
        return 0;
    };
    // First the words with a hit (their indices into `marks`), then their columns.
    let n_marked = mark_words([left, right, up, down], marks);
    let mut n_hits = 0usize;
    let mut push = |hit: u16| {
        if let Some(h) = hits.get_mut(n_hits) {
            *h = hit;
            n_hits += 1;
        }
    };
    let [sm2, sm1, s0, sp1, sp2] = column;
    // The chunk's columns of the five rows (the centre row two more each side), as
    // words of the rows above and below: one check each per word below.
    let words = n / 4;
    let [a2w, a1w, b1w, b2w] = [sm2, sm1, sp1, sp2].map(|r| {
        r.get(first..first + 4 * words)
            .map_or(&[][..], |r| r.as_chunks::<4>().0)
    });
    let centre = first
        .checked_sub(2)
        .and_then(|x| s0.get(x..first + 4 * words + 4))
        .unwrap_or(&[]);
    for &i in marks.iter().take(n_marked) {
        let i = usize::from(i);
        let base = 4 * i;
        // Centre row columns x0-2 .. x0+6, the rows above and below at x0 .. x0+4.
        let (Some(c), Some(a2), Some(a1), Some(b1), Some(b2)) = (
            centre.get(base..base + 8),
            a2w.get(i),
            a1w.get(i),
            b1w.get(i),
            b2w.get(i),
        ) else {
            continue;
        };
        let Ok(c) = <[u8; 8]>::try_from(c) else {
            continue;
        };
        let (row, col) = word_maxima(c, [a2, a1, b1, b2].map(|c| u32::from_le_bytes(*c)));
        let mut any = row | col;
        while any != 0 {
            let bit = any.trailing_zeros();
            let flags = ROW_MAX * ((row >> bit) & 1) as u16 + COL_MAX * ((col >> bit) & 1) as u16;
            push((base + (bit / 8) as usize) as u16 | flags);
            any &= any - 1;
        }
    }
    let min = MIN_GRADIENT as u8;
    let tail = n - n % 4;
    let px = |r: &[u8], x: usize| i32::from(r.get(x).copied().unwrap_or(0));
    for (i, ((&l, &r), (&u, &d))) in left
        .iter()
        .zip(right)
        .zip(up.iter().zip(down))
        .enumerate()
        .skip(tail)
    {
        if l.abs_diff(r) < min && u.abs_diff(d) < min {
            continue;
        }
        let x = first + i;
        let at = |o: usize| px(s0, (x + o).saturating_sub(2));
        let (gx, gy) = ((at(3) - at(1)).abs(), (px(sp1, x) - px(sm1, x)).abs());
        let row = gx >= MIN_GRADIENT && gx > (at(2) - at(0)).abs() && gx >= (at(4) - at(2)).abs();
        let col = gy >= MIN_GRADIENT
            && gy > (at(2) - px(sm2, x)).abs()
            && gy >= (px(sp2, x) - at(2)).abs();
        if row || col {
            push(i as u16 | (ROW_MAX * u16::from(row)) | (COL_MAX * u16::from(col)));
        }
    }
    n_hits
}

/// The local-maximum tests of four columns (the second pass of
/// [`collect_maxima_words`]): `c` the centre row's columns `x0 - 2 .. x0 + 6`,
/// `rows` the words at `x0` of the rows -2, -1, +1, +2. Returns the masks (bit 7
/// of byte `j` for column `x0 + j`) of the maxima along the row and along the
/// column. On its own (not inlined): inlined, its nine words and their
/// differences spilled.
#[inline(never)]
fn word_maxima(c: [u8; 8], rows: [u32; 4]) -> (u32, u32) {
    const BIT7: u32 = 0x8080_8080;
    const NONZERO: u32 = 0x7f7f_7f7f;
    const AT_LEAST_8: u32 = 0x7878_7878;
    const _: () = assert!(MIN_GRADIENT == 8, "the masks test bytes >= 8");
    let absd = |a: u32, b: u32| uqsub8(a, b) | uqsub8(b, a);
    // max: at least 8, above the one before, not below the one after.
    let is_max = |g: u32, before: u32, after: u32| {
        uqadd8(g, AT_LEAST_8)
            & uqadd8(uqsub8(g, before), NONZERO)
            & !uqadd8(uqsub8(after, g), NONZERO)
            & BIT7
    };
    let v = u64::from_le_bytes(c);
    let at = |o: u32| (v >> (8 * o)) as u32;
    let (m2, m1, c0, p1, p2) = (at(0), at(1), at(2), at(3), at(4));
    // |gx| at x, x - 1, x + 1; |gy| at x and one row up and down.
    let row = is_max(absd(m1, p1), absd(m2, c0), absd(c0, p2));
    let [a2, a1, b1, b2] = rows;
    let col = is_max(absd(a1, b1), absd(c0, a2), absd(b2, c0));
    (row, col)
}

/// The first pass of [`collect_maxima_words`]: the indices (into `marks`, in
/// order; returns how many) of the words of four columns where
/// `|left - right|` or `|up - down|` reaches [`MIN_GRADIENT`] in a byte. First
/// the sum of the eight absolute differences (`USAD8`, `USADA8`: two
/// instructions): below 8, no byte can reach 8, and so it is on about 90 % of
/// the words of the rod window (the exact test alone passes 8 %); the others get
/// the exact per-byte test (a `UQSUB8` pair per row pair, a mask of bits 3..7).
/// On its own (not inlined) so that its few live values stay in registers.
#[inline(never)]
fn mark_words(rows: [&[u8]; 4], marks: &mut [u8; SCAN_CHUNK / 4]) -> usize {
    const HIGH: u32 = 0xf8f8_f8f8;
    const _: () = assert!(MIN_GRADIENT == 8, "the mask HIGH tests bytes >= 8");
    let [left, right, up, down] = rows.map(|r| r.as_chunks::<4>().0);
    let words = left.len().min(right.len()).min(up.len()).min(down.len());
    let (Some(left), Some(right), Some(up), Some(down)) = (
        left.get(..words),
        right.get(..words),
        up.get(..words),
        down.get(..words),
    ) else {
        return 0;
    };
    let mut n = 0usize;
    for i in 0..words {
        let (Some(l), Some(r), Some(u), Some(d)) =
            (left.get(i), right.get(i), up.get(i), down.get(i))
        else {
            break;
        };
        let [l, r, u, d] = [l, r, u, d].map(|c| u32::from_le_bytes(*c));
        if usada8(u, d, usad8(l, r)) < MIN_GRADIENT as u32 {
            continue;
        }
        let m = (uqsub8(l, r) | uqsub8(r, l) | uqsub8(u, d) | uqsub8(d, u)) & HIGH;
        if m != 0
            && let Some(slot) = marks.get_mut(n)
        {
            *slot = i as u8;
            n += 1;
        }
    }
    n
}

/// `dst.copy_from_slice(src)` (equal lengths) a word at a time: on the MCU the
/// row comes from the link's frame buffer at any alignment, and the library's
/// `memcpy` takes its misaligned path (aligned loads, shifts and merges: about
/// twice the instructions of an unaligned `LDR`, which the Cortex-M4 has). The
/// word passes [`opaque`] so that the compiler does not turn the loop back into a
/// `memcpy` call.
fn copy_row_words(dst: &mut [u8], src: &[u8]) {
    // Sixteen bytes a step (the loop's overhead a quarter), then the rest.
    let (dw, dt) = dst.as_chunks_mut::<16>();
    let (sw, st) = src.as_chunks::<16>();
    for (d, s) in dw.iter_mut().zip(sw) {
        for (d, s) in d
            .as_chunks_mut::<4>()
            .0
            .iter_mut()
            .zip(s.as_chunks::<4>().0)
        {
            *d = opaque(u32::from_le_bytes(*s)).to_le_bytes();
        }
    }
    for (d, s) in dt.iter_mut().zip(st) {
        *d = *s;
    }
}

/// `v`, hidden from the optimiser on `arm` (an empty `asm!`: no instruction), the
/// identity elsewhere.
#[inline(always)]
fn opaque(v: u32) -> u32 {
    #[cfg(target_arch = "arm")]
    {
        let mut v = v;
        // SAFETY: an empty instruction sequence: it reads and writes only `v`'s
        // register and touches no memory, stack or flags.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!("/* {0} */", inout(reg) v, options(pure, nomem, nostack, preserves_flags));
        }
        v
    }
    #[cfg(not(target_arch = "arm"))]
    {
        v
    }
}

/// Four bytes as a little-endian word (0 if `c` is not four long).
#[inline(always)]
fn word(c: &[u8]) -> u32 {
    <[u8; 4]>::try_from(c).map(u32::from_le_bytes).unwrap_or(0)
}

/// Per-byte saturating subtraction `a - b` of four bytes: the Cortex-M4's `UQSUB8`
/// (DSP extension) on `arm`, the same in plain Rust elsewhere (for the host tests
/// of the word paths).
#[inline(always)]
fn uqsub8(a: u32, b: u32) -> u32 {
    #[cfg(target_arch = "arm")]
    {
        let out: u32;
        // SAFETY: UQSUB8 reads two registers and writes one; it touches no memory,
        // no stack and no flags (unlike USUB8 it leaves the GE bits alone). The
        // firmware's only ARM target is thumbv7em (Cortex-M4F), which has it.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "uqsub8 {out}, {a}, {b}",
                out = lateout(reg) out,
                a = in(reg) a,
                b = in(reg) b,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        out
    }
    #[cfg(not(target_arch = "arm"))]
    {
        let (a, b) = (a.to_le_bytes(), b.to_le_bytes());
        u32::from_le_bytes([
            a[0].saturating_sub(b[0]),
            a[1].saturating_sub(b[1]),
            a[2].saturating_sub(b[2]),
            a[3].saturating_sub(b[3]),
        ])
    }
}

/// Per-byte saturating addition `a + b` of four bytes: `UQADD8` on `arm`, the same
/// in plain Rust elsewhere (see [`uqsub8`]).
#[inline(always)]
fn uqadd8(a: u32, b: u32) -> u32 {
    #[cfg(target_arch = "arm")]
    {
        let out: u32;
        // SAFETY: as for `uqsub8`: registers only, no memory, stack or flags.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "uqadd8 {out}, {a}, {b}",
                out = lateout(reg) out,
                a = in(reg) a,
                b = in(reg) b,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        out
    }
    #[cfg(not(target_arch = "arm"))]
    {
        let (a, b) = (a.to_le_bytes(), b.to_le_bytes());
        u32::from_le_bytes([
            a[0].saturating_add(b[0]),
            a[1].saturating_add(b[1]),
            a[2].saturating_add(b[2]),
            a[3].saturating_add(b[3]),
        ])
    }
}

/// The sum of the four bytes' absolute differences `|a - b|`: the Cortex-M4's
/// `USAD8` (DSP extension) on `arm`, the same in plain Rust elsewhere.
#[inline(always)]
fn usad8(a: u32, b: u32) -> u32 {
    #[cfg(target_arch = "arm")]
    {
        let out: u32;
        // SAFETY: USAD8 reads two registers and writes one; no memory, no stack,
        // no flags. thumbv7em has it.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "usad8 {out}, {a}, {b}",
                out = lateout(reg) out,
                a = in(reg) a,
                b = in(reg) b,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        out
    }
    #[cfg(not(target_arch = "arm"))]
    {
        usada8(a, b, 0)
    }
}

/// `acc` plus [`usad8`]`(a, b)`: `USADA8` on `arm`.
#[inline(always)]
fn usada8(a: u32, b: u32, acc: u32) -> u32 {
    #[cfg(target_arch = "arm")]
    {
        let out: u32;
        // SAFETY: USADA8 reads three registers and writes one; no memory, no
        // stack, no flags. thumbv7em has it.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "usada8 {out}, {a}, {b}, {acc}",
                out = lateout(reg) out,
                a = in(reg) a,
                b = in(reg) b,
                acc = in(reg) acc,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        out
    }
    #[cfg(not(target_arch = "arm"))]
    {
        let (a, b) = (a.to_le_bytes(), b.to_le_bytes());
        a.iter()
            .zip(b)
            .fold(acc, |s, (&x, y)| s.wrapping_add(u32::from(x.abs_diff(y))))
    }
}

/// The levels `(dark, bright)` widened by the values of `px`, four at a time: per
/// byte, `max(a, v) = a + sat(v - a)` and `min(a, v) = a - sat(a - v)` (no carry or
/// borrow crosses a byte), reduced over the four lanes at the end.
fn levels_words(px: &[u8], (dark, bright): (u8, u8)) -> (u8, u8) {
    let (mut lo, mut hi) = (
        u32::from_ne_bytes([dark; 4]),
        u32::from_ne_bytes([bright; 4]),
    );
    // Sixteen bytes a step (the loop's overhead a quarter), then words.
    let (blocks, rest) = px.as_chunks::<16>();
    let (words, rest) = rest.as_chunks::<4>();
    for block in blocks {
        for c in block.as_chunks::<4>().0 {
            let v = u32::from_le_bytes(*c);
            hi += uqsub8(v, hi);
            lo -= uqsub8(lo, v);
        }
    }
    for c in words {
        let v = u32::from_le_bytes(*c);
        hi += uqsub8(v, hi);
        lo -= uqsub8(lo, v);
    }
    let (lo, hi) = (lo.to_le_bytes(), hi.to_le_bytes());
    let dark = lo.iter().chain(rest).fold(u8::MAX, |a, &v| a.min(v));
    let bright = hi.iter().chain(rest).fold(0, |a, &v| a.max(v));
    (dark, bright)
}

/// `u32::isqrt` by Newton's iteration from a power of two above the root: each
/// step one division (the core's), about five steps for the Sobel magnitudes
/// (below 2^21), against the bit-by-bit loop's 16 (measured on the MCU: about
/// 140 instructions a call). Exact: from any start at or above `isqrt(n)` the
/// iterates `(x + n / x) / 2` decrease strictly until the first one that does
/// not, which is `isqrt(n)` (Hacker's Delight, 11-1); a unit test compares it
/// with `isqrt` over the whole range it is used on.
fn isqrt_newton(n: u32) -> u32 {
    if n < 2 {
        return n;
    }
    // 2^ceil(bits / 2) > sqrt(n).
    let bits = 32 - n.leading_zeros();
    let mut x = 1u32 << bits.div_ceil(2);
    loop {
        let y = (x + n / x) / 2;
        if y >= x {
            return x;
        }
        x = y;
    }
}

/// A Q30 value rounded to Q14.
fn round_q30_to_q14(v: i64) -> i64 {
    (v + (1 << 15)) >> 16
}

/// One smoothed row from three raw rows (module docs): `out[x]` for `x < w`.
///
/// In blocks: the vertical `[1 2 1]` sums of a block (plus one column each side) go
/// to a stack buffer, then the horizontal `[1 2 1]`; both loops are plain slice
/// arithmetic that vectorises. Sums stay below `16 * 255 + 8 < 2^16`.
fn smooth_row(r0: &[u8], r1: &[u8], r2: &[u8], w: usize, out: &mut [u8]) {
    let (Some(r0), Some(r1), Some(r2)) = (r0.get(..w), r1.get(..w), r2.get(..w)) else {
        return;
    };
    let Some(out) = out.get_mut(..w) else { return };
    if w < 3 {
        return;
    }
    let mut v = [0u16; SCAN_CHUNK + 2];
    let mut x0 = 0;
    while x0 < w {
        let x1 = x0.saturating_add(SCAN_CHUNK).min(w);
        // Columns x0-1 ..= x1 (mirrored at the frame's ends) into v[0 ..= n+1].
        let lo = x0.saturating_sub(1);
        let hi = x1.saturating_add(1).min(w);
        let (Some(a), Some(b), Some(c)) = (r0.get(lo..hi), r1.get(lo..hi), r2.get(lo..hi)) else {
            return;
        };
        let first = usize::from(x0 == 0); // v[0] is mirrored below when x0 == 0
        for (d, ((&a, &b), &c)) in v.iter_mut().skip(first).zip(a.iter().zip(b).zip(c)) {
            *d = u16::from(a) + 2 * u16::from(b) + u16::from(c);
        }
        let n = x1 - x0;
        if x0 == 0 {
            // Column -1 mirrors column 1.
            let m = v.get(2).copied().unwrap_or(0);
            if let Some(v0) = v.get_mut(0) {
                *v0 = m;
            }
        }
        if x1 == w {
            // Column w mirrors column w - 2.
            let m = v.get(n - 1).copied().unwrap_or(0);
            if let Some(vn) = v.get_mut(n + 1) {
                *vn = m;
            }
        }
        let (Some(left), Some(mid), Some(right), Some(dst)) = (
            v.get(..n),
            v.get(1..n + 1),
            v.get(2..n + 2),
            out.get_mut(x0..x1),
        ) else {
            return;
        };
        for (o, ((&l, &m), &r)) in dst.iter_mut().zip(left.iter().zip(mid).zip(right)) {
            *o = ((l + 2 * m + r + 8) >> 4) as u8;
        }
        x0 = x1;
    }
}

/// [`smooth_row`] four pixels at a time in 32-bit words (SWAR), for MCUs without
/// vector units (used on `arm`; equal to [`smooth_row`] on every input, tested on
/// the host).
///
/// A word of four pixels splits into its even and odd pixels as two 16-bit lanes
/// each (`w & 0x00ff00ff`, `(w >> 8) & 0x00ff00ff`); the vertical `[1 2 1]` sums and
/// then the horizontal ones are lane-wise additions (at most `16 * 255 + 8 < 2^16`:
/// no carry crosses a lane), the neighbours across lanes come by 16-bit shifts, and
/// the rounded results pack back into bytes. The last one to seven pixels (and
/// rows narrower than 8) go through [`smooth_row`]'s scalar rule.
// Not inlined, for the same reason as `collect_maxima_words`.
#[inline(never)]
fn smooth_row_swar(r0: &[u8], r1: &[u8], r2: &[u8], w: usize, out: &mut [u8]) {
    const M: u32 = 0x00ff_00ff;
    const HALF: u32 = 0x0008_0008;
    let (Some(r0), Some(r1), Some(r2)) = (r0.get(..w), r1.get(..w), r2.get(..w)) else {
        return;
    };
    let Some(out) = out.get_mut(..w) else { return };
    if w < 8 {
        smooth_row(r0, r1, r2, w, out);
        return;
    }
    let vertical = |a: u32, b: u32, c: u32| {
        let even = (a & M) + ((b & M) << 1) + (c & M);
        let odd = ((a >> 8) & M) + (((b >> 8) & M) << 1) + ((c >> 8) & M);
        (even, odd)
    };
    // Vertical sums of the current word (the first: columns 0..4).
    let (Some(a), Some(b), Some(c)) = (r0.get(..4), r1.get(..4), r2.get(..4)) else {
        return;
    };
    let (mut even, mut odd) = vertical(word(a), word(b), word(c));
    // Vertical sum of the column left of the current word; column -1 mirrors 1.
    let mut left = odd & 0xffff;
    // One word given the next one's vertical sums: the smoothed even and odd pixels
    // as 16-bit lanes.
    let mut step = |(next_even, next_odd): (u32, u32)| {
        // Even pixels: left odd neighbour, twice the pixel, right odd neighbour.
        let he = (even << 1) + odd + ((odd << 16) | left);
        // Odd pixels: their even neighbours, the right one of the last from the next
        // word.
        let ho = (odd << 1) + even + ((even >> 16) | (next_even << 16));
        left = odd >> 16;
        even = next_even;
        odd = next_odd;
        (((he + HALF) >> 4) & M, ((ho + HALF) >> 4) & M)
    };
    fn from(r: &[u8], x: usize, n: usize) -> core::slice::ChunksExact<'_, u8> {
        r.get(x..).unwrap_or(&[]).chunks_exact(n)
    }
    // Word by word: output word k (columns 4k..4k+4) with the vertical sums of the
    // word after it.
    let mut done = 0usize;
    for (((a, b), c), o) in from(r0, 4, 4)
        .zip(from(r1, 4, 4))
        .zip(from(r2, 4, 4))
        .zip(out.chunks_exact_mut(4))
    {
        let (e, d) = step(vertical(word(a), word(b), word(c)));
        o.copy_from_slice(&(e | (d << 8)).to_le_bytes());
        done += 4;
    }
    // The rest, pixel by pixel (column w mirrors w - 2).
    let v = |x: usize| {
        let x = if x >= w { w - 2 } else { x };
        let at = |r: &[u8]| u16::from(r.get(x).copied().unwrap_or(0));
        at(r0) + 2 * at(r1) + at(r2)
    };
    for (x, o) in out.iter_mut().enumerate().skip(done) {
        let l = if x == 0 { v(1) } else { v(x - 1) };
        *o = ((l + 2 * v(x) + v(x + 1) + 8) >> 4) as u8;
    }
}

/// Sub-pixel offset (1/256 px, relative to the profile's centre sample, index 3)
/// where the profile crosses the level `level4 / 4`, interpolated linearly between
/// the two samples around it; of several crossings the one nearest `near_q8` wins.
/// `None` if the profile does not cross that level.
// Inlined (three calls a candidate): measured on the MCU, 0.06 insns/px fewer.
#[inline(always)]
fn crossing_q8(p: &[i32; 7], level4: i32, near_q8: i32) -> Option<i32> {
    // Samples are grey levels (0..=255) and `level4` at most 4 * 510: every value
    // below stays far inside i32 (|a| * 512 < 2^21), and the division is the
    // core's 32-bit one (no 64-bit helper on the MCU).
    let mut best: Option<i32> = None;
    let [first, rest @ ..] = *p;
    let mut a = 4 * first - level4;
    for (i, v) in (1i32..).zip(rest) {
        let b = 4 * v - level4;
        // Most intervals lie on one side of the level: `a b > 0` (|a|, |b| <
        // 2^11: the product fits) rules them out with one multiplication.
        if a * b <= 0 {
            let crosses = (a <= 0 && b > 0) || (a >= 0 && b < 0);
            if crosses && a != b {
                // Zero of the line through (0, a) and (1, b): t = a / (a - b), in
                // [0, 1).
                let t_q8 = (a * 256 * 2 + (a - b)) / (2 * (a - b));
                let at = (i - 4) * 256 + t_q8;
                if best.is_none_or(|x| (at - near_q8).abs() < (x - near_q8).abs()) {
                    best = Some(at);
                }
            }
        }
        a = b;
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn word_scan_finds_the_hits_and_maxima_of_the_plain_tests() {
        let mut seed = 0x1357_9bdf_2468_ace0u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for n in [0usize, 1, 3, 4, 5, 7, 8, 9, 100, 255, 256, 1023, SCAN_CHUNK] {
            for spread in [3u64, 9, 12, 40, 256] {
                // Rows -2..=2 around the centre row, columns 0..n+10; the chunk
                // starts at column 5.
                let rows: Vec<Vec<u8>> = (0..5)
                    .map(|_| (0..n + 10).map(|_| (100 + next() % spread) as u8).collect())
                    .collect();
                let [sm2, sm1, s0, sp1, sp2] = [0, 1, 2, 3, 4].map(|k| &rows[k][..]);
                let (start, end) = (5, 5 + n);
                let r = [
                    &s0[start - 1..end - 1],
                    &s0[start + 1..end + 1],
                    &sm1[start..end],
                    &sp1[start..end],
                ];
                let (mut a, mut b) = ([0u16; SCAN_CHUNK], [0u16; SCAN_CHUNK]);
                let mut marks = [0u8; SCAN_CHUNK / 4];
                let column = [sm2, sm1, s0, sp1, sp2];
                let na = collect_maxima_words(r, (column, start), &mut a, &mut marks);
                let nb = collect_hits(r, &mut b);
                // The plain tests of `find_edges` on the plain hits.
                let v = |r: &[u8], x: usize| i32::from(r[x]);
                let want: Vec<u16> = b[..nb]
                    .iter()
                    .filter_map(|&i| {
                        let x = start + usize::from(i);
                        let gx = (v(s0, x + 1) - v(s0, x - 1)).abs();
                        let gy = (v(sp1, x) - v(sm1, x)).abs();
                        let row = gx >= MIN_GRADIENT
                            && gx > (v(s0, x) - v(s0, x - 2)).abs()
                            && gx >= (v(s0, x + 2) - v(s0, x)).abs();
                        let col = gy >= MIN_GRADIENT
                            && gy > (v(s0, x) - v(sm2, x)).abs()
                            && gy >= (v(sp2, x) - v(s0, x)).abs();
                        (row || col)
                            .then_some(i | (ROW_MAX * u16::from(row)) | (COL_MAX * u16::from(col)))
                    })
                    .collect();
                assert_eq!(a[..na], want[..], "n {n} spread {spread}");
            }
        }
    }

    #[test]
    fn word_levels_and_byte_subtraction_are_exact() {
        let mut seed = 0x0bad_cafe_f00d_1234u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for n in 0usize..40 {
            let px: Vec<u8> = (0..n).map(|_| next() as u8).collect();
            for levels in [(u8::MAX, 0u8), (100, 120), (0, 255)] {
                let want = px
                    .iter()
                    .fold(levels, |(lo, hi), &v| (lo.min(v), hi.max(v)));
                assert_eq!(levels_words(&px, levels), want, "{px:?} {levels:?}");
            }
        }
        for _ in 0..1000 {
            let (a, b) = (next() as u32, (next() >> 32) as u32);
            let sad: u32 = a
                .to_le_bytes()
                .iter()
                .zip(b.to_le_bytes())
                .map(|(&x, y)| u32::from(x.abs_diff(y)))
                .sum();
            assert_eq!(usada8(a, b, 7), sad + 7);
            let got = uqsub8(a, b).to_le_bytes();
            for ((g, x), y) in got.iter().zip(a.to_le_bytes()).zip(b.to_le_bytes()) {
                assert_eq!(*g, x.saturating_sub(y));
            }
        }
    }

    #[test]
    fn packed_dedo_kernels_equal_the_plain_ones() {
        let mut seed = 0x7f4a_7c15_9e37_79b9u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        const W: usize = 24;
        let rows: Vec<[u8; W]> = (0..RING_ROWS)
            .map(|_| core::array::from_fn(|_| next() as u8))
            .collect();
        let win: [&[u8; W]; RING_ROWS] = core::array::from_fn(|r| &rows[r]);
        let plain: [&[u8]; RING_ROWS] = core::array::from_fn(|r| &rows[r][..]);
        for axis in [0, 90_000] {
            for (t1, t2) in [(256, 512), (128, 768), (0, 256)] {
                let Ok(bank) = DedoBank::new(DedoParams {
                    included_angle_mdeg: 60_000,
                    axis_angle_mdeg: axis,
                    thred1_q8: t1,
                    thred2_q8: t2,
                }) else {
                    continue;
                };
                for k in &bank.kernels {
                    let packed = PackedKernel::new(k);
                    for x in 0..W + 2 {
                        assert_eq!(packed.apply(&win, x), k.apply(&plain, x), "x {x}");
                    }
                }
                let axis_kernels = AxisKernels::new(&bank);
                for x in 0..W + 2 {
                    let want: Option<Vec<i32>> =
                        bank.kernels.iter().map(|k| k.apply(&plain, x)).collect();
                    let got = axis_kernels.responses(&win, x).map(|r| r.to_vec());
                    assert_eq!(got, want, "x {x}");
                }
            }
        }
        // Extreme lanes: full-scale pixels and weights.
        let mut k = Kernel::<DEDO_SIZE> {
            weights: [[-128; DEDO_SIZE]; DEDO_SIZE],
        };
        k.weights[3] = [127; DEDO_SIZE];
        let full = [[255u8; W]; RING_ROWS];
        let win: [&[u8; W]; RING_ROWS] = core::array::from_fn(|r| &full[r]);
        let plain: [&[u8]; RING_ROWS] = core::array::from_fn(|r| &full[r][..]);
        assert_eq!(PackedKernel::new(&k).apply(&win, 10), k.apply(&plain, 10));
    }

    #[test]
    fn newton_square_root_is_isqrt() {
        // Every Sobel magnitude (|sx|, |sy| <= 4 * 255), then spot checks to u32::MAX.
        for n in 0..=2 * 1020u32 * 1020 + 1 {
            assert_eq!(isqrt_newton(n), n.isqrt(), "{n}");
        }
        for k in [65_535u32, 46_341, 1 << 15, 1 << 11] {
            for n in [k * k - 1, k * k, k.saturating_mul(k).saturating_add(1)] {
                assert_eq!(isqrt_newton(n), n.isqrt(), "{n}");
            }
        }
        assert_eq!(isqrt_newton(u32::MAX), u32::MAX.isqrt());
    }

    #[test]
    fn word_copy_copies_every_length_and_offset() {
        let src: Vec<u8> = (0..80u8).map(|v| v.wrapping_mul(37)).collect();
        for start in 0..4 {
            for n in 0..70 {
                let mut dst = vec![0u8; n];
                copy_row_words(&mut dst, &src[start..start + n]);
                assert_eq!(dst, &src[start..start + n], "start {start} n {n}");
            }
        }
    }

    #[test]
    fn crossing_of_a_linear_ramp_is_exact() {
        let mid = |p: &[i32; 7]| crossing_q8(p, 2 * (p[0] + p[6]), 0);
        // 0, 10, 20, ... 60: midpoint 30 at index 3 exactly.
        let p = [0, 10, 20, 30, 40, 50, 60];
        assert_eq!(mid(&p), Some(0));
        // Quartiles of the ramp: 15 and 45, at -1.5 and +1.5 px.
        assert_eq!(crossing_q8(&p, 60, 0), Some(-384)); // level4 = 3 L + R, L = 0
        assert_eq!(crossing_q8(&p, 180, 0), Some(384)); // level4 = L + 3 R
        // Shifted by a quarter sample: values 2.5 higher.
        let p = [5, 15, 25, 35, 45, 55, 65];
        assert_eq!(mid(&p), Some(0));
        // Mid 30 between index 2 (25) and 3 (35): t = 0.5 -> offset -0.5 px.
        let p = [0, 15, 25, 35, 45, 55, 60];
        assert_eq!(mid(&p), Some(-128));
        // Falling edges too.
        let p = [60, 50, 40, 30, 20, 10, 0];
        assert_eq!(mid(&p), Some(0));
        assert_eq!(mid(&[9; 7]), None);
        // Two crossings: the one nearest the hint wins.
        let p = [0, 100, 0, 100, 0, 100, 100];
        assert_eq!(crossing_q8(&p, 200, 0), Some(-128));
        assert_eq!(crossing_q8(&p, 200, 150), Some(128));
    }

    #[test]
    fn widths_beyond_the_frames_sharp_edges_are_broadened() {
        let mut w = WidthStats::EMPTY;
        // Before enough samples nothing is judged.
        assert!(!w.broadened(2000));
        for i in 0..100 {
            assert!(!w.broadened(600 + (i % 5)), "sharp edge {i}");
        }
        // Reference ~600 (bin 37, centre 600): limit 600 * 1.25 + 16 = 766.
        assert!(!w.broadened(760));
        assert!(w.broadened(800));
        assert!(w.broadened(5000));
    }

    #[test]
    fn blocked_smoothing_equals_the_naive_3x3_on_random_rows() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for w in [3usize, 4, 7, 255, 256, 257, 258, 511, 513, 1000] {
            let rows: Vec<Vec<u8>> = (0..3)
                .map(|_| (0..w).map(|_| next() as u8).collect())
                .collect();
            let mut out = vec![0u8; w];
            smooth_row(&rows[0], &rows[1], &rows[2], w, &mut out);
            let col = |x: isize| {
                // Mirror at the ends: column -1 is column 1, column w is w - 2.
                let x = if x < 0 {
                    1
                } else if x as usize >= w {
                    w - 2
                } else {
                    x as usize
                };
                rows[0][x] as u32 + 2 * rows[1][x] as u32 + rows[2][x] as u32
            };
            for x in 0..w as isize {
                let want = (col(x - 1) + 2 * col(x) + col(x + 1) + 8) >> 4;
                assert_eq!(out[x as usize] as u32, want, "w {w} x {x}");
            }
        }
    }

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
        word_scan: bool,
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
                let with = run_stage(&mut a, true, f, axes);
                let without = run_stage(&mut b, false, f, axes);
                assert_eq!(
                    with, without,
                    "frame {i} ({} x {}), axes {axes:?}",
                    f.0, f.1
                );
                points += with.iter().map(|r| r.1.len()).sum::<usize>();
            }
        }
        // The frames do have edges (1 926 points since the object-level check and the
        // 5 deg flat gate; the test's property is the equality above).
        assert!(points > 1_500, "{points}");
    }

    #[test]
    fn swar_smoothing_equals_the_blocked_one_on_random_rows() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for w in (3usize..40).chain([255, 256, 257, 1000, 1001, 1002, 1003, 5480]) {
            for extreme in [false, true] {
                let rows: Vec<Vec<u8>> = (0..3)
                    .map(|_| {
                        (0..w)
                            .map(|_| {
                                let v = next() as u8;
                                if extreme {
                                    if v & 1 == 0 { 0 } else { 255 }
                                } else {
                                    v
                                }
                            })
                            .collect()
                    })
                    .collect();
                let (mut a, mut b) = (vec![0u8; w], vec![0u8; w]);
                smooth_row(&rows[0], &rows[1], &rows[2], w, &mut a);
                smooth_row_swar(&rows[0], &rows[1], &rows[2], w, &mut b);
                assert_eq!(a, b, "w {w}");
            }
        }
    }

    #[test]
    fn smoothing_is_the_rounded_binomial_and_keeps_flat_rows() {
        let r = [100u8; 8];
        let mut out = [0u8; 8];
        smooth_row(&r, &r, &r, 8, &mut out);
        assert_eq!(out, [100; 8]);
        let r1 = [0u8, 0, 0, 16, 0, 0, 0, 0];
        let z = [0u8; 8];
        smooth_row(&z, &r1, &z, 8, &mut out);
        // 16 * [1 2 1]/16 * 2/4 -> 2, 4, 2 at columns 2, 3, 4.
        assert_eq!(out, [0, 0, 2, 4, 2, 0, 0, 0]);
    }

    #[test]
    fn class_normals_are_thirty_degrees_apart_for_a_sixty_degree_thread() {
        let mut all = vec![];
        for axis in [0i64, 90_000] {
            for kind in 0..KINDS {
                all.push(kind_normal_mdeg(kind, axis, 30_000).rem_euclid(360_000));
            }
        }
        all.sort();
        assert_eq!(all, (0..12).map(|i| i * 30_000).collect::<Vec<_>>());
    }
}
