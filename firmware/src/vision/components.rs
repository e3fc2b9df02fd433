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
//! [`Labeller::set_end_trim`] leaves the first and last points (in row order) of the
//! components of chosen classes out of their moments: with
//! `VisionParams::flank_end_trim` 2 the pipeline trims two points off each end of
//! every flank component (`teeth::FLANK_CLASS_MASK`), whose points next to a crest or
//! root are pulled by the neighbouring edges' blur. The first points are skipped as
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

/// The run being collected in the current row: columns `start..=end` of one class
/// and their moments (the row is the labeller's; smaller than a [`Component`]).
#[derive(Clone, Copy, Debug)]
struct OpenRun {
    start: u16,
    end: u16,
    class: u8,
    /// Index of its first point in the row's points (for [`RunEnds::of`]), or
    /// [`FIRST_UNKNOWN`].
    first: u16,
    moments: Moments,
}

/// The first two and last two points of a run, packed ([`pack`]): `[first, second,
/// second to last, last]` (with 1 point `[p0, 0, 0, p0]`, with 2 `[p0, p1, p0, p1]`,
/// with 3 `[p0, p1, p1, p2]`). Read back from the row's points when a run of an
/// end-trimmed class is labelled, so that collecting a run costs nothing more.
#[derive(Clone, Copy, Debug, Default)]
struct RunEnds([u64; 4]);

impl RunEnds {
    /// The ends of run `run` (two points or more) of the row's `points`: the points
    /// [`Labeller::push_row`] accepted ([`accepted`]). Reads four points when the
    /// run has no rejected point between its own (always, from the edge stage: then,
    /// and only then, its last point lies `n - 1` after its first), else walks the
    /// row as `push_row` did: the run's points are the accepted ones in its columns.
    #[cold]
    #[inline(never)]
    fn of(points: &[EdgePoint], run: &OpenRun) -> RunEnds {
        let n = run.moments.n as usize;
        let q = |p: &EdgePoint| pack(p.x_q8, p.y_q8, p.weight);
        let pts = points.get(usize::from(run.first)..).unwrap_or(&[]);
        if let (Some(a), Some(b), Some(c), Some(d)) = (
            pts.first(),
            pts.get(1),
            n.checked_sub(2).and_then(|i| pts.get(i)),
            n.checked_sub(1).and_then(|i| pts.get(i)),
        ) && run.first != FIRST_UNKNOWN
            && d.col == run.end
            && accepted(d, None)
        {
            return RunEnds([q(a), q(b), q(c), q(d)]);
        }
        let mut e = [0u64; 4];
        let mut k = 0usize;
        let mut last_col: Option<u16> = None;
        for p in points {
            if !accepted(p, last_col) {
                continue;
            }
            last_col = Some(p.col);
            if p.col > run.end {
                break;
            }
            if p.col < run.start {
                continue;
            }
            if let Some(slot) = e.get_mut(k).filter(|_| k < 2) {
                *slot = q(p);
            }
            e[2] = e[3];
            e[3] = q(p);
            k += 1;
        }
        RunEnds(e)
    }

    /// The run's point `i` from its start (of `n`), if it is one of the ends.
    fn point(&self, n: u32, i: u32) -> Option<u64> {
        let slot = if i >= n {
            return None;
        } else if i < 2 {
            i
        } else if i + 2 >= n {
            4 - (n - i)
        } else {
            return None;
        };
        self.0.get(slot as usize).copied()
    }
}

/// [`OpenRun::first`] of a run that starts past index `u16::MAX - 1` of its row.
const FIRST_UNKNOWN: u16 = u16::MAX;

/// Whether [`Labeller::push_row`] takes point `p` after the row's accepted point at
/// `last_col`: coordinates within [`MAX_COORD`], columns strictly increasing.
fn accepted(p: &EdgePoint, last_col: Option<u16>) -> bool {
    p.col < MAX_COORD
        && p.x_q8 < MAX_COORD_Q8
        && p.y_q8 < MAX_COORD_Q8
        && last_col.is_none_or(|c| p.col > c)
}

/// Points left out at each end of an end-trimmed component, at most
/// ([`Labeller::set_end_trim`]).
pub const MAX_END_TRIM: u8 = threadcam_protocol::config::MAX_FLANK_END_TRIM;

/// A point packed into 64 bits: x (21 bits), y (21 bits), weight (16 bits).
const fn pack(x_q8: u32, y_q8: u32, weight: u16) -> u64 {
    (x_q8 as u64 & 0x1f_ffff) | ((y_q8 as u64 & 0x1f_ffff) << 21) | ((weight as u64) << 42)
}

/// Adds a packed point to `m`.
fn add_packed(m: &mut Moments, p: u64) {
    m.add_point(
        (p & 0x1f_ffff) as u32,
        ((p >> 21) & 0x1f_ffff) as u32,
        (p >> 42) as u16,
    );
}

/// The moments of a packed point.
fn unpacked(p: u64) -> Moments {
    Moments::of_point(
        (p & 0x1f_ffff) as u32,
        ((p >> 21) & 0x1f_ffff) as u32,
        (p >> 42) as u16,
    )
}

impl Moments {
    /// Removes the moments of a subset of this set's points (exact: the sums were
    /// built by adding them).
    fn remove(&mut self, o: &Moments) {
        self.n = self.n.saturating_sub(o.n);
        self.sum_w = self.sum_w.wrapping_sub(o.sum_w);
        self.sum_x = self.sum_x.wrapping_sub(o.sum_x);
        self.sum_y = self.sum_y.wrapping_sub(o.sum_y);
        self.sum_xx = self.sum_xx.wrapping_sub(o.sum_xx);
        self.sum_xy = self.sum_xy.wrapping_sub(o.sum_xy);
        self.sum_yy = self.sum_yy.wrapping_sub(o.sum_yy);
    }
}

/// A run of adjacent columns of one row, labelled with its component slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Run {
    start: u16,
    end: u16,
    label: u16,
    class: u8,
}

impl Run {
    /// Storage of an unused run (all zero bits; see `Slot::EMPTY`).
    const EMPTY: Run = Run {
        start: 0,
        end: 0,
        label: 0,
        class: 0,
    };
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    Free,
    /// An open component.
    Root,
    /// Merged into `parent` during the current row; freed at the row's end.
    Alias,
}

/// Bytes of one component slot, an upper bound valid on x86-64 and thumbv7em
/// (checked at compile time on every target): the `MAX_OPEN` RAM cost per slot.
pub const SLOT_BYTES_MAX: usize = 112;

const _: () = assert!(core::mem::size_of::<Slot>() <= SLOT_BYTES_MAX);

/// One component slot.
#[derive(Clone, Copy, Debug)]
struct Slot {
    comp: Component,
    parent: u16,
    state: State,
    /// Last row in which a run joined this component.
    last_row: u16,
    /// End trim: points left out at each end of this component (its class's).
    trim: u8,
    /// End trim: points still to leave out at the component's start.
    skip: u8,
    /// End trim: how many of `held` are in use.
    held_n: u8,
    /// End trim: the component's latest points (in `comp`), oldest first
    /// ([`Slot::hold`]: x and the low bits of y, 32 bits, so that a slot costs no more
    /// than without them on x86-64 and 8 B more on thumbv7em): taken out if the
    /// component ends here.
    held: [u32; MAX_END_TRIM as usize],
}

impl Slot {
    /// Storage of a free slot: all zero bits, so a labeller in a `static` needs no
    /// initial image (it lands in `.bss`). A slot's component is set when it is
    /// handed out.
    const EMPTY: Slot = Slot {
        comp: Component::ZERO,
        parent: 0,
        state: State::Free,
        last_row: 0,
        trim: 0,
        skip: 0,
        held_n: 0,
        held: [0; MAX_END_TRIM as usize],
    };

    /// A point to hold, if it can be: weight 1 (every edge point). Packed as x (21
    /// bits) and the low 11 bits of y; [`Slot::unhold`] restores y from the row of the
    /// component's latest run, since a held point lies within 4 rows of it (an edge
    /// point lies within 3 px of its row, and held points are from the last two
    /// rows). Others are never held (committed at once: exact, only not trimmed).
    fn hold(p: u64) -> Option<u32> {
        let (x, y, w) = (p & 0x1f_ffff, (p >> 21) & 0x7ff, p >> 42);
        (w == 1).then_some((x | (y << 21)) as u32)
    }

    /// [`Slot::hold`] of a weight-1 point at `x_q8`, `y_q8` (validated: below 2^21).
    fn hold_xy(x_q8: u64, y_q8: u64) -> u32 {
        ((x_q8 & 0x1f_ffff) | ((y_q8 & 0x7ff) << 21)) as u32
    }

    /// The point [`Slot::hold`] packed, the component's latest run being on `row`,
    /// packed as a run point again.
    fn unhold(h: u32, row: u16) -> u64 {
        let (x, low) = (u64::from(h & 0x1f_ffff), u64::from(h >> 21));
        let base = (u64::from(row) << 8).saturating_sub(4 * 256);
        let y = base + (low.wrapping_sub(base) & 0x7ff);
        pack(x as u32, y as u32, 1)
    }

    /// Adds run `run`'s points to this component, trimming [`Slot::trim`] points at
    /// each end (0: plain addition): the first `skip` points of the component are
    /// left out; the latest `trim` (in `comp` like the rest) are remembered in `held`,
    /// to be taken out when the component closes ([`Slot::closing`]). Call before
    /// `last_row` moves to the run's row. `ends`: the run's ends if it has two points
    /// or more and its class is trimmed ([`Table::ends`]).
    #[inline(always)]
    fn take<const TRIM: bool>(&mut self, run: &OpenRun, ends: &RunEnds) {
        if !TRIM || self.trim == 0 {
            self.comp.moments.add(&run.moments);
            return;
        }
        let m = &run.moments;
        if m.n == 1 {
            // The common case (a flank: one point per row): its moments are the point.
            if self.skip > 0 {
                self.skip -= 1;
            } else {
                self.comp.moments.add(m);
                if m.sum_w == 1 {
                    self.remember(Slot::hold_xy(m.sum_x, m.sum_y));
                } else {
                    // Not holdable: it stays in, and older ones with it.
                    self.held_n = 0;
                }
            }
            return;
        }
        self.take_ends(run, ends);
    }

    /// [`Slot::take`] of a run of several points: out of line, so that the
    /// labeller's per-run path stays short.
    #[cold]
    #[inline(never)]
    fn take_ends(&mut self, run: &OpenRun, ends: &RunEnds) {
        let n = run.moments.n;
        let t = u32::from(self.trim.min(MAX_END_TRIM));
        let mut m = run.moments;
        // Head: the run's first points while the component still skips.
        let skip = u32::from(self.skip).min(n);
        for i in 0..skip {
            if let Some(p) = ends.point(n, i) {
                m.remove(&unpacked(p));
            }
        }
        self.skip = self.skip.saturating_sub(skip as u8);
        self.comp.moments.add(&m);
        // Tail: remember the run's last (up to `t`) points that went in.
        let keep = (n - skip).min(t);
        for j in 0..keep {
            match ends.point(n, n - keep + j).and_then(Slot::hold) {
                Some(h) => self.remember(h),
                // Not holdable (weight > 1): it stays in, and older ones with it.
                None => self.held_n = 0,
            }
        }
    }

    /// Remembers `h` as the latest point, keeping the latest [`Slot::trim`].
    #[inline(always)]
    fn remember(&mut self, h: u32) {
        let n = self.held_n;
        let [a, b] = &mut self.held;
        match (n, self.trim) {
            // The ring full: shift by hand (no memmove call on the MCU).
            (2, 2) => (*a, *b) = (*b, h),
            (1, 1) => *a = h,
            (0, _) => {
                *a = h;
                self.held_n = 1;
            }
            _ => {
                *b = h;
                self.held_n = 2;
            }
        }
    }

    /// The moments of the remembered latest points (their row: `last_row`).
    fn held_moments(&self) -> Moments {
        let mut m = Moments::default();
        for &h in self.held.iter().take(usize::from(self.held_n)) {
            add_packed(&mut m, Slot::unhold(h, self.last_row));
        }
        m
    }

    /// The component as it closes: without its remembered latest points.
    fn closing(&self) -> Component {
        let mut c = self.comp;
        if self.held_n > 0 {
            self.drop_held(&mut c);
        }
        c
    }

    /// Takes the remembered latest points out of `c` (out of line: once a component).
    #[cold]
    #[inline(never)]
    fn drop_held(&self, c: &mut Component) {
        c.moments.remove(&self.held_moments());
    }

    /// Forgets the remembered latest points (the component continues through a
    /// merge: they are no end of it).
    fn commit_held(&mut self) {
        self.held_n = 0;
    }
}

/// Words of [`Table::live`]: `MAX_OPEN <= 32 * LIVE_WORDS` (`Labeller::VALID`).
const LIVE_WORDS: usize = 16;

/// The component table: slots, union-find and the free list.
struct Table<const MAX_OPEN: usize> {
    slots: [Slot; MAX_OPEN],
    /// Bit `i % 32` of word `i / 32`: slot `i` is not free (a root or an alias).
    /// The end of a row visits only these, in slot order (most handed-out slots
    /// are free again at any time).
    live: [u32; LIVE_WORDS],
    /// Stack of released slots (`free[..free_len]`).
    free: [u16; MAX_OPEN],
    free_len: usize,
    /// Slots `never_used..MAX_OPEN` have not been handed out since the reset.
    never_used: usize,
    stats: Stats,
    /// Cut components into pieces of at least this many points (0: never).
    chunk_points: u32,
    /// Points left out at each end of a component of a class in `trim_mask`.
    trim: u8,
    /// Classes (bit `class`, classes below 32) whose components are end-trimmed.
    trim_mask: u32,
    /// The ends of the run being labelled, when it has two points or more and its
    /// class is end-trimmed (set by [`Labeller::push_row`] just before).
    ends: RunEnds,
}

impl<const MAX_OPEN: usize> Table<MAX_OPEN> {
    const fn new() -> Self {
        Table {
            slots: [Slot::EMPTY; MAX_OPEN],
            live: [0; LIVE_WORDS],
            free: [0u16; MAX_OPEN],
            free_len: 0,
            never_used: 0,
            chunk_points: 0,
            trim: 0,
            trim_mask: 0,
            ends: RunEnds([0; 4]),
            stats: Stats {
                rows: 0,
                rows_rejected: 0,
                points: 0,
                points_rejected: 0,
                opened: 0,
                closed: 0,
                merged: 0,
                slot_overflows: 0,
                run_overflows: 0,
                points_dropped: 0,
            },
        }
    }

    fn slot(&self, i: u16) -> Option<&Slot> {
        self.slots.get(usize::from(i))
    }

    fn slot_mut(&mut self, i: u16) -> Option<&mut Slot> {
        self.slots.get_mut(usize::from(i))
    }

    /// Root of `i` (path halving). Chains exist only within a row and are shorter
    /// than `MAX_OPEN`; the loop is bounded anyway.
    fn find(&mut self, mut i: u16) -> u16 {
        for _ in 0..MAX_OPEN {
            let Some(s) = self.slot(i) else { return i };
            if s.state != State::Alias {
                return i;
            }
            let p = s.parent;
            let gp = match self.slot(p) {
                Some(ps) if ps.state == State::Alias => ps.parent,
                _ => p,
            };
            if let Some(s) = self.slot_mut(i) {
                s.parent = gp;
            }
            i = gp;
        }
        i
    }

    /// Merges root `b` into root `a` (`a != b`).
    fn union(&mut self, a: u16, b: u16) {
        let Some(bs) = self.slot_mut(b) else { return };
        // b's latest points are no end of the merged component.
        bs.commit_held();
        let bc = bs.comp;
        bs.state = State::Alias;
        bs.parent = a;
        if let Some(as_) = self.slot_mut(a) {
            as_.comp.absorb(&bc);
        }
        self.stats.merged = self.stats.merged.saturating_add(1);
    }

    /// A free slot: the most recently released one, else the lowest never used.
    fn alloc(&mut self) -> Option<u16> {
        let i = if let Some(n) = self.free_len.checked_sub(1) {
            let i = *self.free.get(n)?;
            self.free_len = n;
            i
        } else if self.never_used < MAX_OPEN {
            let i = self.never_used as u16; // < MAX_OPEN < u16::MAX
            self.never_used = self.never_used.saturating_add(1);
            i
        } else {
            return None;
        };
        self.set_live(i, true);
        Some(i)
    }

    /// Marks slot `i` in use or free in [`Table::live`].
    fn set_live(&mut self, i: u16, live: bool) {
        if let Some(w) = self.live.get_mut(usize::from(i / 32)) {
            let bit = 1u32 << (i % 32);
            if live {
                *w |= bit;
            } else {
                *w &= !bit;
            }
        }
    }

    /// Slots in use (roots and this row's aliases).
    fn in_use(&self) -> usize {
        self.never_used.saturating_sub(self.free_len)
    }

    fn release(&mut self, i: u16) {
        if let Some(s) = self.slot_mut(i) {
            s.state = State::Free;
        }
        self.set_live(i, false);
        if let Some(f) = self.free.get_mut(self.free_len) {
            *f = i;
            self.free_len = self.free_len.saturating_add(1);
        }
    }

    /// Labels a finished run of row `y`: joins, unites or opens components.
    /// `prev` is the previous row's runs, `j` the sweep position in it.
    /// Points end-trimmed off components of `class`.
    fn trim_of(&self, class: u8) -> u8 {
        if class < 32 && self.trim_mask & (1 << class) != 0 {
            self.trim
        } else {
            0
        }
    }

    fn label_run<const TRIM: bool>(
        &mut self,
        run: &OpenRun,
        prev: &[Run],
        j: &mut usize,
        y: u16,
        taint: bool,
    ) -> u16 {
        let (s, e) = (u32::from(run.start), u32::from(run.end));
        // Skip previous-row runs that end left of s - 1: they touch no later run.
        while let Some(pr) = prev.get(*j) {
            if u32::from(pr.end) + 1 < s {
                *j = j.saturating_add(1);
            } else {
                break;
            }
        }
        let mut target: Option<u16> = None;
        let mut incomplete = taint;
        let mut k = *j;
        while let Some(pr) = prev.get(k) {
            if u32::from(pr.start) > e + 1 {
                break;
            }
            if pr.class != run.class {
                // Another class: never connected.
            } else if pr.label == DROPPED {
                incomplete = true;
            } else {
                let root = self.find(pr.label);
                match target {
                    None => target = Some(root),
                    Some(t) if t != root => self.union(t, root),
                    Some(_) => {}
                }
            }
            k = k.saturating_add(1);
        }
        let label = match target {
            Some(t) => t,
            None => match self.alloc() {
                Some(t) => {
                    let trim = if TRIM { self.trim_of(run.class) } else { 0 };
                    if let Some(slot) = self.slot_mut(t) {
                        *slot = Slot {
                            comp: Component {
                                class: run.class,
                                ..Component::EMPTY
                            },
                            parent: t,
                            state: State::Root,
                            last_row: y,
                            trim,
                            skip: trim,
                            ..Slot::EMPTY
                        };
                    }
                    self.stats.opened = self.stats.opened.saturating_add(1);
                    t
                }
                None => {
                    self.stats.slot_overflows = self.stats.slot_overflows.saturating_add(1);
                    self.stats.points_dropped =
                        self.stats.points_dropped.saturating_add(run.moments.n);
                    return DROPPED;
                }
            },
        };
        let ends = &self.ends;
        if let Some(slot) = self.slots.get_mut(usize::from(label)) {
            // `Component::absorb` of the run's component (rows `y..=y`, columns
            // `start..=end`, neither incomplete nor split).
            let c = &mut slot.comp;
            c.min_row = c.min_row.min(y);
            c.min_col = c.min_col.min(run.start);
            c.max_row = c.max_row.max(y);
            c.max_col = c.max_col.max(run.end);
            slot.take::<TRIM>(run, ends);
            slot.comp.incomplete |= incomplete;
            slot.last_row = y;
        }
        label
    }

    /// End of row `y` (or of the frame when `all`): frees aliases, emits roots not
    /// continued in row `y` (every root when `all`), flags the survivors and the
    /// emitted ones `incomplete` when `taint`.
    #[inline(always)]
    fn close<const TRIM: bool>(
        &mut self,
        y: u16,
        all: bool,
        taint: bool,
        sink: &mut impl FnMut(Component),
    ) {
        let chunk = self.chunk_points;
        // The slots in use in slot order (free ones need nothing); a word's bits
        // are read before its slots are released.
        let words = self.never_used.div_ceil(32).min(LIVE_WORDS);
        for w in 0..words {
            let mut bits = self.live.get(w).copied().unwrap_or(0);
            while bits != 0 {
                let b = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                // < never_used <= MAX_OPEN <= 32 * LIVE_WORDS (Labeller::VALID)
                let idx = (w * 32 + b) as u16;
                self.close_slot::<TRIM>(idx, y, all, taint, chunk, sink);
            }
        }
    }

    /// [`Table::close`] for slot `idx`.
    #[inline(always)]
    fn close_slot<const TRIM: bool>(
        &mut self,
        idx: u16,
        y: u16,
        all: bool,
        taint: bool,
        chunk: u32,
        sink: &mut impl FnMut(Component),
    ) {
        let Some(s) = self.slot_mut(idx) else { return };
        match s.state {
            State::Free => {}
            State::Alias => self.release(idx),
            State::Root => {
                s.comp.incomplete |= taint;
                if all || s.last_row != y {
                    let c = if TRIM { s.closing() } else { s.comp };
                    self.release(idx);
                    // A piece cut at the end of the previous row may have
                    // received nothing since.
                    if c.moments.n > 0 {
                        self.stats.closed = self.stats.closed.saturating_add(1);
                        sink(c);
                    }
                } else if chunk > 0
                    && s.comp
                        .moments
                        .n
                        .saturating_sub(if TRIM { u32::from(s.held_n) } else { 0 })
                        >= chunk
                {
                    // (A piece's size counts the points it keeps: the held ones may
                    // still be the component's end.)
                    // Emit the piece so far; the slot goes on with an empty one
                    // (but for the remembered latest points, which may be its end).
                    let mut piece = if TRIM { s.closing() } else { s.comp };
                    piece.split = true;
                    s.comp = Component {
                        class: piece.class,
                        split: true,
                        moments: if TRIM {
                            s.held_moments()
                        } else {
                            Moments::ZERO
                        },
                        ..Component::EMPTY
                    };
                    self.stats.closed = self.stats.closed.saturating_add(1);
                    sink(piece);
                }
            }
        }
    }
}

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
    /// component in row order, and the last ones before it closes. A merge keeps the
    /// start of both parts out and its junction in; a cut into pieces
    /// ([`Labeller::set_chunk_points`]) trims nothing. Only points of weight 1 (every
    /// edge point's) are held back at the end; heavier ones go in as they come. 0 (the
    /// default) trims nothing. Kept across frames.
    pub fn set_end_trim(&mut self, points: u8, class_mask: u32) {
        self.table.trim = points.min(MAX_END_TRIM);
        self.table.trim_mask = class_mask;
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
                table.ends = RunEnds::of(points, run);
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
        let (chunk, trim, mask) = (
            self.table.chunk_points,
            self.table.trim,
            self.table.trim_mask,
        );
        *self = Self::new();
        self.table.chunk_points = chunk;
        self.table.trim = trim;
        self.table.trim_mask = mask;
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    /// Small deterministic PRNG (xorshift64*), so failures are reproducible.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
    }

    /// A test image: `pts[r][c]` is the point at (c, r), if any.
    struct Img {
        w: usize,
        h: usize,
        pts: Vec<Vec<Option<EdgePoint>>>,
    }

    impl Img {
        fn from_mask(mask: &[Vec<bool>], rng: &mut Rng, weighted: bool) -> Img {
            let h = mask.len();
            let w = mask.first().map_or(0, |r| r.len());
            let pts = mask
                .iter()
                .enumerate()
                .map(|(r, row)| {
                    row.iter()
                        .enumerate()
                        .map(|(c, &on)| {
                            on.then(|| EdgePoint {
                                col: c as u16,
                                // sub-pixel x anywhere in [c, c + 3) px
                                x_q8: c as u32 * 256 + rng.below(768) as u32,
                                y_q8: r as u32 * 256 + rng.below(256) as u32,
                                weight: if weighted {
                                    1 + rng.below(65_535) as u16
                                } else {
                                    1
                                },
                                class: 0,
                            })
                        })
                        .collect()
                })
                .collect();
            Img { w, h, pts }
        }

        fn row(&self, r: usize) -> Vec<EdgePoint> {
            self.pts[r].iter().flatten().copied().collect()
        }
    }

    /// Reference: iterative 8-connected flood fill over the whole image.
    fn reference(img: &Img) -> Vec<Component> {
        let mut seen = vec![vec![false; img.w]; img.h];
        let mut out = Vec::new();
        for r0 in 0..img.h {
            for c0 in 0..img.w {
                if seen[r0][c0] || img.pts[r0][c0].is_none() {
                    continue;
                }
                let mut comp = Component::EMPTY;
                let mut stack = vec![(r0, c0)];
                seen[r0][c0] = true;
                comp.class = img.pts[r0][c0].unwrap().class;
                while let Some((r, c)) = stack.pop() {
                    let p = img.pts[r][c].unwrap();
                    comp.min_row = comp.min_row.min(r as u16);
                    comp.max_row = comp.max_row.max(r as u16);
                    comp.min_col = comp.min_col.min(c as u16);
                    comp.max_col = comp.max_col.max(c as u16);
                    comp.moments.add_point(p.x_q8, p.y_q8, p.weight);
                    for dr in -1i64..=1 {
                        for dc in -1i64..=1 {
                            let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                            if rr < 0 || cc < 0 || rr >= img.h as i64 || cc >= img.w as i64 {
                                continue;
                            }
                            let (rr, cc) = (rr as usize, cc as usize);
                            if !seen[rr][cc] && img.pts[rr][cc].is_some_and(|q| q.class == p.class)
                            {
                                seen[rr][cc] = true;
                                stack.push((rr, cc));
                            }
                        }
                    }
                }
                out.push(comp);
            }
        }
        out.sort();
        out
    }

    /// Runs the labeller over the image's rows; returns the sorted components and
    /// the frame's stats.
    fn label<const O: usize, const R: usize>(
        l: &mut Labeller<O, R>,
        img: &Img,
        row_offset: u16,
    ) -> (Vec<Component>, Stats) {
        let mut out = Vec::new();
        let mut sink = |c: Component| out.push(c);
        for r in 0..img.h {
            l.push_row(r as u16 + row_offset, &img.row(r), &mut sink);
        }
        let st = l.finish(&mut sink);
        out.sort();
        (out, st)
    }

    fn check_exact(mask: &[Vec<bool>], seed: u64, weighted: bool) {
        let mut rng = Rng(seed | 1);
        let img = Img::from_mask(mask, &mut rng, weighted);
        let want = reference(&img);
        let mut l: Labeller<256, 64> = Labeller::new();
        let (got, st) = label(&mut l, &img, 0);
        assert!(!st.overflowed(), "{st:?}");
        assert_eq!(st.points_rejected, 0);
        assert_eq!(got.len(), want.len(), "component count, seed {seed}");
        assert_eq!(got, want, "seed {seed}");
        assert_eq!(st.closed as usize, want.len());
        assert_eq!(st.opened, st.closed + st.merged);
        // The labeller is reusable: a second frame gives the same result.
        let (again, _) = label(&mut l, &img, 0);
        assert_eq!(again, want);
    }

    #[test]
    fn chunked_pieces_add_up_to_the_flood_fill_components() {
        let mut rng = Rng(0x5eed_c4c4);
        for _ in 0..400 {
            let w = 1 + rng.below(40) as usize;
            let h = 1 + rng.below(40) as usize;
            let density = 200 + rng.below(700);
            let mask = random_mask(&mut rng, w, h, density);
            let img = Img::from_mask(&mask, &mut rng, false);
            let want = reference(&img);
            let mut l: Labeller<256, 64> = Labeller::new();
            l.set_chunk_points(1 + rng.below(12) as u32);
            let (pieces, st) = label(&mut l, &img, 0);
            assert!(!st.overflowed());
            // Unsplit pieces are exactly components of the flood fill; all pieces
            // together carry exactly the points of all components.
            assert!(pieces.iter().all(|p| p.count() > 0));
            for p in pieces.iter().filter(|p| !p.split) {
                assert!(want.contains(p), "unsplit piece {p:?}");
            }
            let sums = pieces.iter().map(|p| p.moments).collect::<Vec<_>>();
            let sum_all = sums.iter().fold(Moments::default(), |mut a, m| {
                a.add(m);
                a
            });
            let want_all = want.iter().fold(Moments::default(), |mut a, c| {
                a.add(&c.moments);
                a
            });
            assert_eq!(sum_all, want_all);
        }
    }

    #[test]
    fn classes_never_connect_and_match_a_class_aware_flood_fill() {
        let mut rng = Rng(0x5eed_0000_0c1a);
        for &density in &[300u64, 600, 900, 1000] {
            for _ in 0..300 {
                let w = 1 + rng.below(48) as usize;
                let h = 1 + rng.below(32) as usize;
                let mask = random_mask(&mut rng, w, h, density);
                let mut img = Img::from_mask(&mask, &mut rng, false);
                let classes = 1 + rng.below(4);
                for p in img.pts.iter_mut().flatten().flatten() {
                    p.class = rng.below(classes) as u8;
                }
                let want = reference(&img);
                let mut l: Labeller<512, 64> = Labeller::new();
                let (got, st) = label(&mut l, &img, 0);
                assert!(!st.overflowed());
                assert_eq!(got, want);
            }
        }
        // Two touching lines of different classes stay two components.
        let mut l: Labeller<8, 8> = Labeller::new();
        let mut got = Vec::new();
        let a = |c, r, class| EdgePoint {
            class,
            ..EdgePoint::at_pixel(c, r)
        };
        l.push_row(0, &[a(0, 0, 1), a(1, 0, 2)], &mut |c| got.push(c));
        l.push_row(1, &[a(0, 1, 1), a(1, 1, 2)], &mut |c| got.push(c));
        l.finish(&mut |c| got.push(c));
        assert_eq!(got.len(), 2);
        assert!(got.iter().all(|c| c.count() == 2));
    }

    fn random_mask(rng: &mut Rng, w: usize, h: usize, density_per_mille: u64) -> Vec<Vec<bool>> {
        (0..h)
            .map(|_| {
                (0..w)
                    .map(|_| rng.below(1000) < density_per_mille)
                    .collect()
            })
            .collect()
    }

    #[test]
    fn equals_flood_fill_on_random_images() {
        let mut rng = Rng(0x5eed_0000_0001);
        let mut n = 0;
        for &density in &[20u64, 100, 250, 400, 500, 600, 750, 900, 1000] {
            for _ in 0..400 {
                let w = 1 + rng.below(64) as usize;
                let h = 1 + rng.below(40) as usize;
                let mask = random_mask(&mut rng, w, h, density);
                let seed = rng.next();
                check_exact(&mask, seed, seed & 1 == 0);
                n += 1;
            }
        }
        assert_eq!(n, 3600);
    }

    fn parse(art: &[&str]) -> Vec<Vec<bool>> {
        art.iter()
            .map(|r| r.bytes().map(|b| b == b'#').collect())
            .collect()
    }

    /// A square spiral of 1-px wide arms, 2-px gaps.
    fn spiral(size: usize) -> Vec<Vec<bool>> {
        let mut m = vec![vec![false; size]; size];
        let (mut top, mut left, mut bottom, mut right) =
            (0i64, 0i64, size as i64 - 1, size as i64 - 1);
        while top <= bottom && left <= right {
            for c in left..=right {
                m[top as usize][c as usize] = true;
            }
            for r in top..=bottom {
                m[r as usize][right as usize] = true;
            }
            if bottom - top >= 2 {
                for c in left..=right {
                    m[bottom as usize][c as usize] = true;
                }
            }
            if right - left >= 2 {
                for r in (top + 2)..=bottom {
                    m[r as usize][left as usize] = true;
                }
            }
            top += 2;
            left += 2;
            bottom -= 2;
            right -= 2;
            if top <= bottom {
                m[top as usize][(left - 1).max(0) as usize] = true;
            }
        }
        m
    }

    #[test]
    fn crafted_worst_cases() {
        let cases: Vec<Vec<Vec<bool>>> = vec![
            // nested U shapes that merge only in their last rows
            parse(&[
                "#.....#.#...#.#.....#",
                "#.....#.#...#.#.....#",
                "#.#.#.#.#.#.#.#.#.#.#",
                "#.#.#.#.#.#.#.#.#.#.#",
                "#.#####.#####.#.#.#.#",
                "#.............#.###.#",
                "#####################",
            ]),
            // a comb: many teeth joined by the last row (chain of unions in one row)
            parse(&[
                "#.#.#.#.#.#.#.#.#.#.#.#",
                "#.#.#.#.#.#.#.#.#.#.#.#",
                "#######################",
            ]),
            // diagonal connections only (8- but not 4-connected)
            parse(&[
                "#...#...#",
                ".#.#.#.#.",
                "..#...#..",
                ".#.#.#.#.",
                "#...#...#",
            ]),
            // checkerboard: one component
            (0..20)
                .map(|r| (0..31).map(|c| (r + c) % 2 == 0).collect())
                .collect(),
            // isolated single pixels
            (0..15)
                .map(|r| (0..30).map(|c| r % 2 == 0 && c % 2 == 0).collect())
                .collect(),
            // full rows, full image, empty rows between
            (0..12).map(|r| vec![r % 3 != 1; 40]).collect(),
            vec![vec![true; 64]; 30],
            vec![vec![false; 10]; 5],
            vec![vec![true; 1]; 1],
            // staircase falling left: each row joins the previous diagonally
            (0..30)
                .map(|r| (0..30).map(|c| c == 29 - r).collect())
                .collect(),
            // a V whose arms meet at the bottom: merge in the last row
            (0..20)
                .map(|r| (0..41).map(|c| c == r || c == 40 - r).collect())
                .collect(),
            // inverted V: a split (one component becomes two runs)
            (0..20)
                .map(|r| (0..41).map(|c| c == 20 + r || c == 20 - r).collect())
                .collect(),
            spiral(41),
            spiral(40),
            spiral(7),
        ];
        for (i, m) in cases.iter().enumerate() {
            check_exact(m, i as u64 + 17, i % 2 == 0);
        }
        // the spiral really is one component
        let mut rng = Rng(3);
        assert_eq!(
            reference(&Img::from_mask(&spiral(41), &mut rng, false)).len(),
            1
        );
    }

    #[test]
    fn late_merge_of_many_open_components() {
        // 30 teeth open for 50 rows, then one row joins them all.
        let mut m: Vec<Vec<bool>> = (0..50)
            .map(|_| (0..60).map(|c| c % 2 == 0).collect())
            .collect();
        m.push(vec![true; 60]);
        check_exact(&m, 99, true);
    }

    #[test]
    fn row_gaps_and_offsets_close_components() {
        // Rows pushed with gaps: a gap separates components as an empty row would.
        let mut rng = Rng(5);
        let m = random_mask(&mut rng, 30, 20, 500);
        let img = Img::from_mask(&m, &mut rng, true);
        let mut l: Labeller<128, 32> = Labeller::new();
        let mut got = Vec::new();
        let mut sink = |c: Component| got.push(c);
        // rows 0..10 at y 0..10, rows 10..20 at y 11..21 (gap at y 10)
        for r in 0..20 {
            let y = if r < 10 { r } else { r + 1 } as u16;
            let pts: Vec<EdgePoint> = img.row(r);
            l.push_row(y, &pts, &mut sink);
        }
        l.finish(&mut sink);
        got.sort();
        // reference: same image with an empty row inserted at 10 (and bboxes shifted)
        let mut pts2 = img.pts.clone();
        pts2.insert(10, vec![None; 30]);
        let img2 = Img {
            w: 30,
            h: 21,
            pts: pts2,
        };
        assert_eq!(got, reference(&img2));
    }

    #[test]
    fn invalid_input_is_counted_not_panicking() {
        let mut l: Labeller<8, 4> = Labeller::new();
        let mut n = 0;
        let mut sink = |_c: Component| n += 1;
        let p = EdgePoint::at_pixel(5, 0);
        // unsorted and duplicate columns
        l.push_row(
            0,
            &[p, EdgePoint::at_pixel(3, 0), p, EdgePoint::at_pixel(6, 0)],
            &mut sink,
        );
        assert_eq!(l.stats().points, 2);
        assert_eq!(l.stats().points_rejected, 2);
        // out-of-range coordinates
        let bad = EdgePoint {
            x_q8: u32::MAX,
            ..EdgePoint::at_pixel(9, 1)
        };
        let bad_col = EdgePoint::at_pixel(MAX_COORD, 1);
        l.push_row(1, &[bad, bad_col], &mut sink);
        assert_eq!(l.stats().points_rejected, 4);
        // row not increasing, row out of range
        l.push_row(1, &[p], &mut sink);
        l.push_row(0, &[p], &mut sink);
        l.push_row(MAX_COORD, &[p], &mut sink);
        l.push_row(u16::MAX, &[p], &mut sink);
        assert_eq!(l.stats().rows_rejected, 4);
        let st = l.finish(&mut sink);
        assert_eq!(st.rows, 2);
        assert_eq!(n, 1);
        // extreme but valid values: largest coordinates and weights
        let mut l: Labeller<4, 4> = Labeller::new();
        let top = EdgePoint {
            col: MAX_COORD - 1,
            x_q8: MAX_COORD_Q8 - 1,
            y_q8: MAX_COORD_Q8 - 1,
            weight: u16::MAX,
            class: 0,
        };
        let mut got = Vec::new();
        l.push_row(MAX_COORD - 1, &[top], &mut |c| got.push(c));
        l.finish(&mut |c| got.push(c));
        let m = got[0].moments;
        let x = u128::from(MAX_COORD_Q8 - 1);
        assert_eq!(m.sum_xx, 65_535 * x * x);
    }

    #[test]
    fn capacity_overflow_is_counted_and_flagged() {
        let mut rng = Rng(0xdead_beef);
        let mut total_overflows = 0u32;
        for i in 0..600 {
            let w = 1 + rng.below(48) as usize;
            let h = 1 + rng.below(30) as usize;
            let density = [150u64, 300, 500, 800][i % 4];
            let m = random_mask(&mut rng, w, h, density);
            let img = Img::from_mask(&m, &mut rng, i % 2 == 0);
            let want = reference(&img);
            let mut l: Labeller<3, 4> = Labeller::new();
            let (got, st) = label(&mut l, &img, 0);
            total_overflows += st.slot_overflows + st.run_overflows;
            // Every point is either in an emitted component or counted as dropped.
            let emitted: u32 = got.iter().map(|c| c.count()).sum();
            assert_eq!(emitted + st.points_dropped, st.points, "case {i}: {st:?}");
            // Every component not flagged incomplete is exact.
            for c in got.iter().filter(|c| !c.incomplete) {
                assert!(
                    want.contains(c),
                    "case {i}: unflagged component {c:?} is not exact"
                );
            }
            if !st.overflowed() {
                assert_eq!(got, want);
            }
            assert_eq!(st.opened, st.closed + st.merged);
        }
        assert!(
            total_overflows > 1000,
            "overflow path exercised: {total_overflows}"
        );
    }

    /// Labels `rows` (each a row's points, in order) with an end trim of `trim`
    /// points on class 0 and pieces of `chunk` points (0: none).
    fn label_trimmed(rows: &[Vec<EdgePoint>], trim: u8, chunk: u32) -> Vec<Component> {
        let mut l: Box<Labeller<16, 16>> = Box::default();
        l.set_end_trim(trim, 1);
        l.set_chunk_points(chunk);
        let mut out = Vec::new();
        let mut sink = |c: Component| out.push(c);
        for (y, r) in rows.iter().enumerate() {
            l.push_row(y as u16, r, &mut sink);
        }
        l.finish(&mut sink);
        out
    }

    /// Moments of points, in the order given.
    fn moments_of<'a>(pts: impl IntoIterator<Item = &'a EdgePoint>) -> Moments {
        let mut m = Moments::default();
        for p in pts {
            m.add_point(p.x_q8, p.y_q8, p.weight);
        }
        m
    }

    fn point(col: u16, row: u16, class: u8, sub: u32) -> EdgePoint {
        EdgePoint {
            col,
            x_q8: (u32::from(col) << 8) | sub,
            y_q8: (u32::from(row) << 8) | (sub / 2),
            weight: 1,
            class,
        }
    }

    #[test]
    fn end_trim_leaves_out_the_first_and_last_points_in_row_order() {
        // A steep line, one point per row, and a shallow one, runs of 1-3 points per
        // row (points of one row in column order): each loses exactly its first two
        // and last two points in row order; class 1 (not in the mask) loses none.
        let steep: Vec<Vec<EdgePoint>> = (0..30u16)
            .map(|y| vec![point(10 + y / 2, y, 0, (u32::from(y) * 37) % 256)])
            .collect();
        let shallow: Vec<Vec<EdgePoint>> = (0..12u16)
            .map(|y| {
                let w = 1 + y % 3;
                (0..w)
                    .map(|k| point(40 + y + k, y, 0, (u32::from(y + k) * 53) % 256))
                    .collect()
            })
            .collect();
        for rows in [&steep, &shallow] {
            let all: Vec<EdgePoint> = rows.iter().flatten().copied().collect();
            let n = all.len();
            let got = label_trimmed(rows, 2, 0);
            assert_eq!(got.len(), 1);
            assert_eq!(got[0].moments, moments_of(&all[2..n - 2]));
            // The bounding box still covers every point.
            assert_eq!(got[0].min_row, 0);
            assert_eq!(usize::from(got[0].max_row), rows.len() - 1);
            let other: Vec<Vec<EdgePoint>> = rows
                .iter()
                .map(|r| r.iter().map(|p| EdgePoint { class: 1, ..*p }).collect())
                .collect();
            assert_eq!(label_trimmed(&other, 2, 0)[0].moments, moments_of(&all));
            // One point trimmed, and pieces: the pieces add up to the trimmed whole.
            assert_eq!(
                label_trimmed(rows, 1, 0)[0].moments,
                moments_of(&all[1..n - 1])
            );
            let mut pieces = Moments::default();
            for c in label_trimmed(rows, 2, 5) {
                pieces.add(&c.moments);
            }
            assert_eq!(pieces, moments_of(&all[2..n - 2]));
        }
    }

    #[test]
    fn end_trim_of_random_chains_is_exact() {
        // One 8-connected chain a frame, runs of 1-4 points a row, wandering columns,
        // edge points up to 3 px off their row either way (the edge stage's
        // crossings along a column), some rows with a rejected point inside the run
        // (a repeated column), weight 1 (every edge point's): the trimmed moments are
        // those of every accepted point but the first and last `trim` in row order.
        let mut rng = Rng(0x7e1d_00d5);
        for case in 0..400 {
            let rows_n = 1 + rng.below(40) as u16;
            let trim = 1 + (case % 2) as u8;
            let mut col = 20 + rng.below(10) as u16;
            let mut rows: Vec<Vec<EdgePoint>> = vec![];
            let mut accepted: Vec<EdgePoint> = vec![];
            for y in 0..rows_n {
                let n = 1 + rng.below(4) as u16;
                let mut r = vec![];
                for k in 0..n {
                    let c = col + k;
                    let off = rng.below(1537) as i64 - 768;
                    let p = EdgePoint {
                        col: c,
                        x_q8: (u32::from(c) << 8) + rng.below(256) as u32,
                        y_q8: (i64::from(y) * 256 + off).max(0) as u32,
                        weight: 1,
                        class: 0,
                    };
                    r.push(p);
                    accepted.push(p);
                    if k == 0 && n > 1 && rng.below(8) == 0 {
                        // Rejected: not right of the previous point.
                        r.push(EdgePoint { x_q8: 0, ..p });
                    }
                }
                rows.push(r);
                // The next run overlaps this one (8-connected).
                col = (col + rng.below(3) as u16 + n)
                    .saturating_sub(2)
                    .max(col.saturating_sub(1));
            }
            let t = usize::from(trim);
            let got = label_trimmed(&rows, trim, 0);
            if accepted.len() <= 2 * t {
                let total: u32 = got.iter().map(|c| c.moments.n).sum();
                assert_eq!(total, 0, "case {case}");
                continue;
            }
            assert_eq!(got.len(), 1, "case {case}");
            let want = moments_of(&accepted[t..accepted.len() - t]);
            assert_eq!(got[0].moments, want, "case {case}: {rows:?}");
            // Cut into pieces: they add up to the same.
            let chunk = 2 + (case % 7) as u32;
            let mut pieces = Moments::default();
            for c in label_trimmed(&rows, trim, chunk) {
                pieces.add(&c.moments);
            }
            assert_eq!(pieces, want, "case {case}, pieces of {chunk}: {rows:?}");
        }
    }

    #[test]
    fn end_trim_keeps_a_junction_and_trims_every_start() {
        // A V opening upwards: two arms start in row 0 and meet in row 6, one stem
        // goes on to row 12. Both arms' first two points and the stem's last two are
        // left out; the points at the junction stay.
        let mut rows: Vec<Vec<EdgePoint>> = vec![];
        for y in 0..13u16 {
            let r = if y < 6 {
                vec![point(20 + y, y, 0, 100), point(32 - y, y, 0, 50)]
            } else {
                vec![point(26, y, 0, 10)]
            };
            rows.push(r);
        }
        let got = label_trimmed(&rows, 2, 0);
        assert_eq!(got.len(), 1);
        let all: Vec<EdgePoint> = rows.iter().flatten().copied().collect();
        let left_out = [
            all[0],
            all[1],
            all[2],
            all[3],
            all[all.len() - 2],
            all[all.len() - 1],
        ];
        let mut want = moments_of(&all);
        want.remove(&moments_of(&left_out));
        assert_eq!(got[0].moments, want);
        // A component shorter than both trims gives nothing.
        let short: Vec<Vec<EdgePoint>> = (0..3u16).map(|y| vec![point(5, y, 0, 0)]).collect();
        assert!(label_trimmed(&short, 2, 0).is_empty());
    }

    #[test]
    fn of_point_is_add_point_on_zero() {
        let mut rng = Rng(0x0f_9017);
        for _ in 0..2000 {
            let x = rng.below(u64::from(MAX_COORD_Q8)) as u32;
            let y = rng.below(u64::from(MAX_COORD_Q8)) as u32;
            let w = rng.below(1 << 16) as u16;
            let mut m = Moments::ZERO;
            m.add_point(x, y, w);
            assert_eq!(Moments::of_point(x, y, w), m);
        }
        let mut m = Moments::ZERO;
        m.add_point(u32::MAX, u32::MAX, u16::MAX);
        assert_eq!(Moments::of_point(u32::MAX, u32::MAX, u16::MAX), m);
    }

    #[test]
    fn ram_cost() {
        // Printed for the capacity table (x86-64 layout; thumbv7em aligns u128 to 8).
        println!(
            "Labeller<128, 256>: {} B; per slot {} B; per run {} B",
            Labeller::<128, 256>::RAM_BYTES,
            core::mem::size_of::<Slot>(),
            core::mem::size_of::<Run>()
        );
        const { assert!(Labeller::<128, 256>::RAM_BYTES < 24 * 1024) };
    }

    proptest::proptest! {
        #[test]
        fn prop_equals_flood_fill(
            w in 1usize..40, h in 1usize..24, density in 0u64..=1000, seed in proptest::prelude::any::<u64>()
        ) {
            let mut rng = Rng(seed | 1);
            let m = random_mask(&mut rng, w, h, density);
            check_exact(&m, seed, seed & 2 == 0);
        }
    }
}
