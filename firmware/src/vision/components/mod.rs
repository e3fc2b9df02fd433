//! Single-pass, row-wise, 8-connected component labelling of edge points with exact
//! integer accumulators (DESIGN pipeline step 5; replaces the seed's depth-first
//! search of section 3.4, which needs the whole edge image).
//!
//! # Data flow
//!
//! ```text
//! push_row(y, &[EdgePoint]) --runs of adjacent columns--> touch test against the
//!   previous row's runs (8-connectivity: column ranges overlapping by +-1)
//!   -> new component | join one | union several (add accumulators, bbox union)
//!   -> components with no run in this row are closed and handed to the sink
//! finish(sink) -> every component still open is closed; the labeller is reset
//! ```
//!
//! Only the previous row's runs and the open components are kept: memory is
//! `O(MAX_RUNS + MAX_OPEN)`, independent of the frame height; no frame buffer.
//!
//! # Units and invariants
//!
//! * `col`, `row` (bbox, connectivity): integer pixels, `< MAX_COORD`.
//! * `x_q8`, `y_q8`: the point's sub-pixel position in 1/256 px, `< MAX_COORD_Q8`.
//! * Rows arrive with strictly increasing `y`; points of a row with strictly
//!   increasing `col`. Anything else is rejected and counted, never a panic.
//! * Points carry a class; only points of the same class connect (a component has
//!   one class). Runs of one row are disjoint in columns whatever their classes.
//! * A component's accumulators are exact sums over its points; two components are
//!   merged by adding them, so the result does not depend on the merge order.
//!
//! # End trim
//!
//! [`Labeller::set_end_trim`] leaves the first and last points (in order along the
//! component: by row, and within a row in the direction the component runs as the rows
//! go down) of the components of chosen classes out of their moments: with
//! `VisionParams::flank_end_trim` 2 the pipeline trims two points off each end of
//! every flank component (`teeth::FLANK_CLASS_MASK`), whose points next to a crest or
//! root are pulled by the neighbouring edges' blur. A component that runs right to
//! left (a class in the `reversed` mask) takes each row's run right to left: a
//! shallow flank (a vertical thread axis: 1-2 points a row) then loses its two
//! outermost points, not the two leftmost of its first row and the rightmost of its
//! last. The first points are skipped as
//! they come; the latest ones are held in the slot (packed, in its padding) and
//! committed when later points push them out, dropped when the component closes.
//! The moments stay exact sums over the points kept. The labeller is compiled twice
//! (`push_row_with::<TRIM>`): without a trim it runs none of this (the MCU's
//! instructions a pixel are those of the labeller before it).
//!
//! # Overflow of the accumulators: impossible (proof)
//!
//! Columns and rows are `< MAX_COORD = 2^13`, columns strictly increase within a row
//! and rows strictly increase within a frame, so a frame (and so a component) has at
//! most `2^26` points. Per point: `w < 2^16`, `x, y < MAX_COORD_Q8 = 2^21`, hence
//! `w x < 2^37`, `w x x, w x y, w y y < 2^58` (computed in u64). Sums over at most
//! `2^26` points: `n <= 2^26` (u32), `sum_w < 2^42` (u64), `sum_x, sum_y < 2^63`
//! (u64), `sum_xx, sum_xy, sum_yy < 2^84` (u128). For the 5480 x 3648 sensor with
//! every pixel set and weight 65 535: `sum_x < 2.0e7 * 65 535 * 1.41e6 = 1.8e18 <
//! 2^64`. The additions below are `saturating` (per point, in
//! [`Moments::add_point`]: `wrapping`, the hot path), so even a wrong proof could
//! not panic.
//!
//! # Capacities
//!
//! * `MAX_OPEN` (const generic): components open at once, including ones merged
//!   during the current row. RAM `MAX_OPEN * size_of::<Slot>()` (112 B each on
//!   x86-64 and on thumbv7em, the end trim's held points included) + `2 * MAX_OPEN` B free list + a 64 B bitmap of the
//!   slots in use (so `MAX_OPEN <= 512`). Overflow: a run that
//!   needs a new component when none is free is dropped with its points
//!   ([`Stats::slot_overflows`], [`Stats::points_dropped`]); components later joined
//!   to it are flagged [`Component::incomplete`].
//! * `MAX_RUNS` (const generic): runs (maximal sets of adjacent columns) per row,
//!   at most `width / 2 + 1` for any image. RAM `2 * MAX_RUNS * 6` B. Overflow: the
//!   row's further runs are dropped ([`Stats::run_overflows`]) and every component
//!   that could have touched them (open at, closed at, or continued after that row)
//!   is flagged incomplete.
//!
//! Components whose `incomplete` flag is clear are exactly the true 8-connected
//! components of the points pushed (tested against a flood fill).

use super::moments::Moments;
use super::types::{Component, EdgePoint, MAX_COORD, MAX_COORD_Q8};

/// Run label of a run that was dropped for lack of a component slot.
const DROPPED: u16 = u16::MAX;

/// Counters of one frame's labelling. All saturate at `u32::MAX`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Rows accepted.
    pub rows: u32,
    /// Rows rejected (row index not increasing, or `>= MAX_COORD`).
    pub rows_rejected: u32,
    /// Points accepted.
    pub points: u32,
    /// Points rejected (column not increasing within the row, or a coordinate out
    /// of range).
    pub points_rejected: u32,
    /// Components opened.
    pub opened: u32,
    /// Components closed and emitted.
    pub closed: u32,
    /// Unions of two open components.
    pub merged: u32,
    /// Runs dropped because all `MAX_OPEN` slots were in use.
    pub slot_overflows: u32,
    /// Runs dropped because the row had more than `MAX_RUNS` runs.
    pub run_overflows: u32,
    /// Accepted points lost with dropped runs.
    pub points_dropped: u32,
}

impl Stats {
    /// True when any capacity overflowed this frame (some components are flagged
    /// incomplete or missing).
    pub fn overflowed(&self) -> bool {
        self.slot_overflows > 0 || self.run_overflows > 0
    }
}

mod slot;
mod table;
#[cfg(test)]
mod tests;

use slot::{FIRST_UNKNOWN, OpenRun, RunEnds, Slot};
pub use slot::{MAX_END_TRIM, SLOT_BYTES_MAX};
use table::{LIVE_WORDS, Run, State, Table};

/// Streaming 8-connected labeller; see the module docs for the capacities.
///
/// `MAX_OPEN`: component slots, `1..=512`. `MAX_RUNS`: runs per row, `>= 1`.
pub struct Labeller<const MAX_OPEN: usize, const MAX_RUNS: usize> {
    table: Table<MAX_OPEN>,
    runs: [[Run; MAX_RUNS]; 2],
    run_len: [usize; 2],
    /// Which of `runs` holds the previous row.
    prev: usize,
    prev_row: Option<u16>,
    /// The previous row dropped runs for lack of run space.
    taint_next: bool,
}

impl<const MAX_OPEN: usize, const MAX_RUNS: usize> Default for Labeller<MAX_OPEN, MAX_RUNS> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const MAX_OPEN: usize, const MAX_RUNS: usize> Labeller<MAX_OPEN, MAX_RUNS> {
    const VALID: () = assert!(
        MAX_OPEN >= 1 && MAX_OPEN <= 32 * LIVE_WORDS && MAX_RUNS >= 1,
        "MAX_OPEN must be in 1..=512 and MAX_RUNS >= 1"
    );

    /// Static RAM of one labeller, bytes (this target's layout).
    pub const RAM_BYTES: usize = core::mem::size_of::<Self>();

    /// An empty labeller, ready for a frame.
    pub const fn new() -> Self {
        let () = Self::VALID;
        Labeller {
            table: Table::new(),
            runs: [[Run::EMPTY; MAX_RUNS]; 2],
            run_len: [0; 2],
            prev: 0,
            prev_row: None,
            taint_next: false,
        }
    }

    /// Cuts every component into pieces: at the end of a row, an open component with
    /// at least `points` points is emitted (flagged [`Component::split`]) and goes
    /// on as a new, empty one. The pieces' moments add up to the whole component's.
    /// 0 (the default) never cuts. Kept across frames.
    pub fn set_chunk_points(&mut self, points: u32) {
        self.table.chunk_points = points;
    }

    /// Leaves `points` (at most [`MAX_END_TRIM`]) out of each end of every component
    /// of the classes in `class_mask` (bit `c` for class `c`): the first points of a
    /// component in order along it, and the last ones before it closes. Along a
    /// component is by row, and within a row by column, right to left for the
    /// classes in `reversed_mask` (components that run right to left as the rows go
    /// down) and left to right for the others. A merge keeps the
    /// start of both parts out and its junction in; a cut into pieces
    /// ([`Labeller::set_chunk_points`]) trims nothing. Only points of weight 1 (every
    /// edge point's) are held back at the end; heavier ones go in as they come. 0 (the
    /// default) trims nothing. Kept across frames.
    pub fn set_end_trim(&mut self, points: u8, class_mask: u32, reversed_mask: u32) {
        self.table.trim = points.min(MAX_END_TRIM);
        self.table.trim_mask = class_mask;
        self.table.trim_reversed = reversed_mask;
    }

    /// This frame's counters so far.
    pub fn stats(&self) -> Stats {
        self.table.stats
    }

    /// Components currently open.
    pub fn open_count(&self) -> usize {
        self.table.in_use()
    }

    /// Feeds the edge points of row `y` (strictly increasing `col`; `y` strictly
    /// greater than the previous row's). Components that no point of this row
    /// touches are closed and passed to `sink` in slot order. A gap in `y` closes
    /// everything open first. Invalid rows and points are counted and skipped.
    pub fn push_row(&mut self, y: u16, points: &[EdgePoint], sink: &mut impl FnMut(Component)) {
        // Two copies of the labeller: without the end trim it runs no code of it.
        if self.table.trim > 0 {
            self.push_row_with::<true>(y, points, sink);
        } else {
            self.push_row_with::<false>(y, points, sink);
        }
    }

    #[inline(always)]
    fn push_row_with<const TRIM: bool>(
        &mut self,
        y: u16,
        points: &[EdgePoint],
        sink: &mut impl FnMut(Component),
    ) {
        let bad_row = y >= MAX_COORD || self.prev_row.is_some_and(|p| y <= p);
        if bad_row {
            self.table.stats.rows_rejected = self.table.stats.rows_rejected.saturating_add(1);
            return;
        }
        let contiguous = self
            .prev_row
            .is_some_and(|p| u32::from(y) == u32::from(p) + 1);
        if !contiguous {
            // Nothing of the previous row can touch this one.
            self.table.close::<TRIM>(y, true, false, sink);
            self.run_len = [0; 2];
            self.taint_next = false;
        }
        self.prev_row = Some(y);
        self.table.stats.rows = self.table.stats.rows.saturating_add(1);
        let taint = core::mem::take(&mut self.taint_next);

        let prev_i = self.prev & 1;
        let [r0, r1] = &mut self.runs;
        let (prev_buf, cur_buf) = if prev_i == 0 { (&*r0, r1) } else { (&*r1, r0) };
        let prev_len = self.run_len.get(prev_i).copied().unwrap_or(0);
        let prev_runs = prev_buf.get(..prev_len).unwrap_or(&[]);
        let mut cur_len = 0usize;
        let mut j = 0usize;
        let mut run_overflow = false;
        let table = &mut self.table;

        let mut finish_run = |run: &OpenRun, cur_len: &mut usize, run_overflow: &mut bool| {
            if *cur_len >= MAX_RUNS {
                // No room to remember this run for the next row: drop it.
                *run_overflow = true;
                table.stats.run_overflows = table.stats.run_overflows.saturating_add(1);
                table.stats.points_dropped =
                    table.stats.points_dropped.saturating_add(run.moments.n);
                return;
            }
            if TRIM && run.moments.n > 1 && table.trim_of(run.class) > 0 {
                let ends = RunEnds::of(points, run);
                table.ends = if table.reversed(run.class) {
                    ends.reversed()
                } else {
                    ends
                };
            }
            let label = table.label_run::<TRIM>(run, prev_runs, &mut j, y, taint);
            if let Some(slot) = cur_buf.get_mut(*cur_len) {
                *slot = Run {
                    start: run.start,
                    end: run.end,
                    label,
                    class: run.class,
                };
                *cur_len = cur_len.saturating_add(1);
            }
        };

        // The run being collected, if `open`: updated in place (an `Option` taken
        // and set again copies its 100 bytes twice a run on the MCU).
        let mut run = OpenRun {
            start: 0,
            end: 0,
            class: 0,
            first: 0,
            moments: Moments::ZERO,
        };
        let mut open = false;
        let mut last_col: Option<u16> = None;
        let mut accepted = 0u32;
        let mut rejected = 0u32;
        for (i, p) in points.iter().enumerate() {
            // [`accepted`], written out (the same test).
            let ok = p.col < MAX_COORD
                && p.x_q8 < MAX_COORD_Q8
                && p.y_q8 < MAX_COORD_Q8
                && last_col.is_none_or(|c| p.col > c);
            if !ok {
                rejected = rejected.saturating_add(1);
                continue;
            }
            accepted = accepted.saturating_add(1);
            let adjacent = open
                && run.class == p.class
                && last_col.is_some_and(|c| u32::from(p.col) == u32::from(c) + 1);
            last_col = Some(p.col);
            if adjacent {
                run.end = p.col;
                run.moments.add_point(p.x_q8, p.y_q8, p.weight);
            } else {
                if open {
                    finish_run(&run, &mut cur_len, &mut run_overflow);
                }
                open = true;
                run.start = p.col;
                run.end = p.col;
                run.class = p.class;
                if TRIM {
                    // The pipeline's rows hold at most MAX_ROW_POINTS (edges.rs).
                    run.first = u16::try_from(i).unwrap_or(FIRST_UNKNOWN);
                }
                // Most runs are one point: its moments set, not added to zero.
                run.moments = Moments::of_point(p.x_q8, p.y_q8, p.weight);
            }
        }
        if open {
            finish_run(&run, &mut cur_len, &mut run_overflow);
        }

        // Resolve this row's labels to roots before the aliases are freed.
        for r in cur_buf.iter_mut().take(cur_len) {
            if r.label != DROPPED {
                r.label = self.table.find(r.label);
            }
        }
        self.table.stats.points = self.table.stats.points.saturating_add(accepted);
        self.table.stats.points_rejected =
            self.table.stats.points_rejected.saturating_add(rejected);
        self.table.close::<TRIM>(y, false, run_overflow, sink);
        let cur_i = prev_i ^ 1;
        if let Some(l) = self.run_len.get_mut(cur_i) {
            *l = cur_len;
        }
        self.prev = cur_i;
        self.taint_next = run_overflow;
    }

    /// Ends the frame: closes every open component (to `sink`, in slot order),
    /// returns the frame's counters and resets the labeller for the next frame.
    pub fn finish(&mut self, sink: &mut impl FnMut(Component)) -> Stats {
        // (Exact without a trim too: nothing is held then.)
        self.table.close::<true>(0, true, false, sink);
        let stats = self.table.stats;
        let (chunk, trim, mask, reversed) = (
            self.table.chunk_points,
            self.table.trim,
            self.table.trim_mask,
            self.table.trim_reversed,
        );
        *self = Self::new();
        self.table.chunk_points = chunk;
        self.table.trim = trim;
        self.table.trim_mask = mask;
        self.table.trim_reversed = reversed;
        stats
    }
}
