//! A component's slot in the labeller: its bounding box and exact moments, the
//! run being collected in the current row, and the end trim's held points
//! (the labeller's module docs, "End trim").

use super::*;

/// The run being collected in the current row: columns `start..=end` of one class
/// and their moments (the row is the labeller's; smaller than a [`Component`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct OpenRun {
    pub(super) start: u16,
    pub(super) end: u16,
    pub(super) class: u8,
    /// Index of its first point in the row's points (for [`RunEnds::of`]), or
    /// [`FIRST_UNKNOWN`].
    pub(super) first: u16,
    pub(super) moments: Moments,
}

/// The first two and last two points of a run, packed ([`pack`]): `[first, second,
/// second to last, last]` (with 1 point `[p0, 0, 0, p0]`, with 2 `[p0, p1, p0, p1]`,
/// with 3 `[p0, p1, p1, p2]`). Read back from the row's points when a run of an
/// end-trimmed class is labelled, so that collecting a run costs nothing more.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct RunEnds(pub(super) [u64; 4]);

impl RunEnds {
    /// The ends of run `run` (two points or more) of the row's `points`: the points
    /// [`Labeller::push_row`] accepted ([`accepted`]). Reads four points when the
    /// run has no rejected point between its own (always, from the edge stage: then,
    /// and only then, its last point lies `n - 1` after its first), else walks the
    /// row as `push_row` did: the run's points are the accepted ones in its columns.
    #[cold]
    #[inline(never)]
    pub(super) fn of(points: &[EdgePoint], run: &OpenRun) -> RunEnds {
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

    /// The same ends of the run taken right to left: `[last, second to last, second,
    /// first]` (with 1, 2 or 3 points the layout above read backwards is again that
    /// layout, of the reversed run).
    pub(super) fn reversed(self) -> RunEnds {
        let [a, b, c, d] = self.0;
        RunEnds([d, c, b, a])
    }

    /// The run's point `i` from its start (of `n`), if it is one of the ends.
    pub(super) fn point(&self, n: u32, i: u32) -> Option<u64> {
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
pub(super) const FIRST_UNKNOWN: u16 = u16::MAX;

/// Whether [`Labeller::push_row`] takes point `p` after the row's accepted point at
/// `last_col`: coordinates within [`MAX_COORD`], columns strictly increasing.
pub(super) fn accepted(p: &EdgePoint, last_col: Option<u16>) -> bool {
    p.col < MAX_COORD
        && p.x_q8 < MAX_COORD_Q8
        && p.y_q8 < MAX_COORD_Q8
        && last_col.is_none_or(|c| p.col > c)
}

/// Points left out at each end of an end-trimmed component, at most
/// ([`Labeller::set_end_trim`]).
pub const MAX_END_TRIM: u8 = threadcam_protocol::config::MAX_FLANK_END_TRIM;

/// A point packed into 64 bits: x (21 bits), y (21 bits), weight (16 bits).
pub(super) const fn pack(x_q8: u32, y_q8: u32, weight: u16) -> u64 {
    (x_q8 as u64 & 0x1f_ffff) | ((y_q8 as u64 & 0x1f_ffff) << 21) | ((weight as u64) << 42)
}

/// Adds a packed point to `m`.
pub(super) fn add_packed(m: &mut Moments, p: u64) {
    m.add_point(
        (p & 0x1f_ffff) as u32,
        ((p >> 21) & 0x1f_ffff) as u32,
        (p >> 42) as u16,
    );
}

/// The moments of a packed point.
pub(super) fn unpacked(p: u64) -> Moments {
    Moments::of_point(
        (p & 0x1f_ffff) as u32,
        ((p >> 21) & 0x1f_ffff) as u32,
        (p >> 42) as u16,
    )
}

impl Moments {
    /// Removes the moments of a subset of this set's points (exact: the sums were
    /// built by adding them).
    pub(super) fn remove(&mut self, o: &Moments) {
        self.n = self.n.saturating_sub(o.n);
        self.sum_w = self.sum_w.wrapping_sub(o.sum_w);
        self.sum_x = self.sum_x.wrapping_sub(o.sum_x);
        self.sum_y = self.sum_y.wrapping_sub(o.sum_y);
        self.sum_xx = self.sum_xx.wrapping_sub(o.sum_xx);
        self.sum_xy = self.sum_xy.wrapping_sub(o.sum_xy);
        self.sum_yy = self.sum_yy.wrapping_sub(o.sum_yy);
    }
}

/// Bytes of one component slot, an upper bound valid on x86-64 and thumbv7em
/// (checked at compile time on every target): the `MAX_OPEN` RAM cost per slot.
pub const SLOT_BYTES_MAX: usize = 112;

const _: () = assert!(core::mem::size_of::<Slot>() <= SLOT_BYTES_MAX);

/// One component slot.
#[derive(Clone, Copy, Debug)]
pub(super) struct Slot {
    pub(super) comp: Component,
    pub(super) parent: u16,
    pub(super) state: State,
    /// Last row in which a run joined this component.
    pub(super) last_row: u16,
    /// End trim: points left out at each end of this component (its class's).
    pub(super) trim: u8,
    /// End trim: points still to leave out at the component's start.
    pub(super) skip: u8,
    /// End trim: how many of `held` are in use.
    pub(super) held_n: u8,
    /// End trim: the component's latest points (in `comp`), oldest first
    /// ([`Slot::hold`]: x and the low bits of y, 32 bits, so that a slot costs no more
    /// than without them on x86-64 and 8 B more on thumbv7em): taken out if the
    /// component ends here.
    pub(super) held: [u32; MAX_END_TRIM as usize],
}

impl Slot {
    /// Storage of a free slot: all zero bits, so a labeller in a `static` needs no
    /// initial image (it lands in `.bss`). A slot's component is set when it is
    /// handed out.
    pub(super) const EMPTY: Slot = Slot {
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
    pub(super) fn hold(p: u64) -> Option<u32> {
        let (x, y, w) = (p & 0x1f_ffff, (p >> 21) & 0x7ff, p >> 42);
        (w == 1).then_some((x | (y << 21)) as u32)
    }

    /// [`Slot::hold`] of a weight-1 point at `x_q8`, `y_q8` (validated: below 2^21).
    pub(super) fn hold_xy(x_q8: u64, y_q8: u64) -> u32 {
        ((x_q8 & 0x1f_ffff) | ((y_q8 & 0x7ff) << 21)) as u32
    }

    /// The point [`Slot::hold`] packed, the component's latest run being on `row`,
    /// packed as a run point again.
    pub(super) fn unhold(h: u32, row: u16) -> u64 {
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
    pub(super) fn take<const TRIM: bool>(&mut self, run: &OpenRun, ends: &RunEnds) {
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
    pub(super) fn take_ends(&mut self, run: &OpenRun, ends: &RunEnds) {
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
    pub(super) fn remember(&mut self, h: u32) {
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
    pub(super) fn held_moments(&self) -> Moments {
        let mut m = Moments::default();
        for &h in self.held.iter().take(usize::from(self.held_n)) {
            add_packed(&mut m, Slot::unhold(h, self.last_row));
        }
        m
    }

    /// The component as it closes: without its remembered latest points.
    pub(super) fn closing(&self) -> Component {
        let mut c = self.comp;
        if self.held_n > 0 {
            self.drop_held(&mut c);
        }
        c
    }

    /// Takes the remembered latest points out of `c` (out of line: once a component).
    #[cold]
    #[inline(never)]
    pub(super) fn drop_held(&self, c: &mut Component) {
        c.moments.remove(&self.held_moments());
    }

    /// Forgets the remembered latest points (the component continues through a
    /// merge: they are no end of it).
    pub(super) fn commit_held(&mut self) {
        self.held_n = 0;
    }
}
