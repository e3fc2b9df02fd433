//! The labeller's table of open components: slots, a union-find over them (a run
//! touching two components joins them), the free list and the bitmap of live
//! slots; and the row's runs, with the state each run leaves its component in.

use super::*;

/// A run of adjacent columns of one row, labelled with its component slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Run {
    pub(super) start: u16,
    pub(super) end: u16,
    pub(super) label: u16,
    pub(super) class: u8,
}

impl Run {
    /// Storage of an unused run (all zero bits; see `Slot::EMPTY`).
    pub(super) const EMPTY: Run = Run {
        start: 0,
        end: 0,
        label: 0,
        class: 0,
    };
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum State {
    Free,
    /// An open component.
    Root,
    /// Merged into `parent` during the current row; freed at the row's end.
    Alias,
}

/// Words of [`Table::live`]: `MAX_OPEN <= 32 * LIVE_WORDS` (`Labeller::VALID`).
pub(super) const LIVE_WORDS: usize = 16;

/// The component table: slots, union-find and the free list.
pub(super) struct Table<const MAX_OPEN: usize> {
    pub(super) slots: [Slot; MAX_OPEN],
    /// Bit `i % 32` of word `i / 32`: slot `i` is not free (a root or an alias).
    /// The end of a row visits only these, in slot order (most handed-out slots
    /// are free again at any time).
    pub(super) live: [u32; LIVE_WORDS],
    /// Stack of released slots (`free[..free_len]`).
    pub(super) free: [u16; MAX_OPEN],
    pub(super) free_len: usize,
    /// Slots `never_used..MAX_OPEN` have not been handed out since the reset.
    pub(super) never_used: usize,
    pub(super) stats: Stats,
    /// Cut components into pieces of at least this many points (0: never).
    pub(super) chunk_points: u32,
    /// Points left out at each end of a component of a class in `trim_mask`.
    pub(super) trim: u8,
    /// Classes (bit `class`, classes below 32) whose components are end-trimmed.
    pub(super) trim_mask: u32,
    /// Classes whose components run right to left as the rows go down: the end trim
    /// takes their runs right to left ([`Labeller::set_end_trim`]).
    pub(super) trim_reversed: u32,
    /// The ends of the run being labelled, when it has two points or more and its
    /// class is end-trimmed (set by [`Labeller::push_row`] just before).
    pub(super) ends: RunEnds,
}

impl<const MAX_OPEN: usize> Table<MAX_OPEN> {
    pub(super) const fn new() -> Self {
        Table {
            slots: [Slot::EMPTY; MAX_OPEN],
            live: [0; LIVE_WORDS],
            free: [0u16; MAX_OPEN],
            free_len: 0,
            never_used: 0,
            chunk_points: 0,
            trim: 0,
            trim_mask: 0,
            trim_reversed: 0,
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

    pub(super) fn slot(&self, i: u16) -> Option<&Slot> {
        self.slots.get(usize::from(i))
    }

    pub(super) fn slot_mut(&mut self, i: u16) -> Option<&mut Slot> {
        self.slots.get_mut(usize::from(i))
    }

    /// Root of `i` (path halving). Chains exist only within a row and are shorter
    /// than `MAX_OPEN`; the loop is bounded anyway.
    pub(super) fn find(&mut self, mut i: u16) -> u16 {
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
    pub(super) fn union(&mut self, a: u16, b: u16) {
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
    pub(super) fn alloc(&mut self) -> Option<u16> {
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
    pub(super) fn set_live(&mut self, i: u16, live: bool) {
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
    pub(super) fn in_use(&self) -> usize {
        self.never_used.saturating_sub(self.free_len)
    }

    pub(super) fn release(&mut self, i: u16) {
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
    pub(super) fn trim_of(&self, class: u8) -> u8 {
        if class < 32 && self.trim_mask & (1 << class) != 0 {
            self.trim
        } else {
            0
        }
    }

    /// Whether the end trim takes runs of `class` right to left.
    pub(super) fn reversed(&self, class: u8) -> bool {
        class < 32 && self.trim_reversed & (1 << class) != 0
    }

    pub(super) fn label_run<const TRIM: bool>(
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
    pub(super) fn close<const TRIM: bool>(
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
    pub(super) fn close_slot<const TRIM: bool>(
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
