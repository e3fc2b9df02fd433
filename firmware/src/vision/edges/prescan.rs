//! The gradient pre-scan of the edge stage, four columns at a time.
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

use super::{MIN_GRADIENT, SCAN_CHUNK};
use crate::vision::lanes::{Kernel, opaque, uqadd8, uqsub8, usad8, usada8};

/// The gradient pre-scan of a chunk: the indices `i` (into `hits`, in order) where
/// `|left[i] - right[i]|` or `|up[i] - down[i]|` reaches [`MIN_GRADIENT`]; returns
/// how many (the slices are at most [`SCAN_CHUNK`] long).
///
/// A flag pass that vectorises (per byte `(|l - r| | |u - d|) & !(MIN_GRADIENT - 1)`:
/// with [`MIN_GRADIENT`] a power of two, two differences below it have an OR below
/// it, so the flag is non-zero exactly when one reaches it), then the flags read
/// eight at a time as a word (almost all zero), the set bytes of a non-zero word
/// picked out by their trailing zeros. The plain reference of the tests (the
/// desktop runs [`collect_maxima`], the MCU [`collect_maxima_words`]).
#[cfg(test)]
pub(crate) fn collect_hits(rows: [&[u8]; 4], hits: &mut [u16; SCAN_CHUNK]) -> usize {
    const _: () = assert!(MIN_GRADIENT > 0 && (MIN_GRADIENT & (MIN_GRADIENT - 1)) == 0);
    const HIGH: u8 = !((MIN_GRADIENT - 1) as u8);
    let [left, right, up, down] = rows;
    let n = left
        .len()
        .min(right.len())
        .min(up.len())
        .min(down.len())
        .min(SCAN_CHUNK);
    let mut flags = [0u8; SCAN_CHUNK];
    for (f, ((&l, &r), (&u, &d))) in flags
        .iter_mut()
        .zip(left.iter().zip(right).zip(up.iter().zip(down)))
    {
        *f = (l.abs_diff(r) | u.abs_diff(d)) & HIGH;
    }
    let mut n_hits = 0usize;
    let mut push = |at: usize| {
        if let Some(h) = hits.get_mut(n_hits) {
            *h = at as u16;
            n_hits += 1;
        }
    };
    let flags = flags.get(..n).unwrap_or(&[]);
    let words = flags.chunks_exact(8);
    let tail = words.remainder();
    for (w8, bytes) in words.enumerate() {
        let mut set = bytes.try_into().map_or(0, u64::from_le_bytes);
        while set != 0 {
            let j = set.trailing_zeros() / 8;
            set &= !(0xffu64 << (j * 8));
            push(w8 * 8 + j as usize);
        }
    }
    let base = n - tail.len();
    for (j, &b) in tail.iter().enumerate() {
        if b != 0 {
            push(base + j);
        }
    }
    n_hits
}

/// Columns of a block of [`collect_maxima`]: sixteen bytes, one SSE2 register.
pub(crate) const BLOCK: usize = 16;

/// The desktop's pre-scan with the local-maximum tests of `find_edges` (what
/// [`collect_maxima_words`] is on the MCU, and the same output): the hits in order,
/// each with [`ROW_MAX`] and [`COL_MAX`] set as `find_edges` would set them, and
/// only those with one of them.
///
/// Byte arithmetic that vectorises, no branch per column: the flags
/// `(|l - r| | |u - d|) & !(MIN_GRADIENT - 1)` (non-zero where one difference
/// reaches [`MIN_GRADIENT`], a power of two) of two blocks of [`BLOCK`] columns
/// at a time, tested as words (almost all zero); for a block with a flag, the
/// local-maximum tests of all its columns at once ([`block_maxima`]), the
/// columns with a maximum picked out of its mask by their trailing zeros. The
/// last 1 to 31 columns by the last two blocks again (their columns done before
/// masked out); a chunk narrower than two blocks column by column. Arguments as
/// for [`collect_maxima_words`]. Inlined: into
/// [`vectorised`](crate::vision::lanes::vectorised)'s AVX2 build too.
#[inline(always)]
pub(crate) fn collect_maxima<'a>(
    rows: [&'a [u8]; 4],
    (column, first): ([&'a [u8]; 5], usize),
    hits: &mut [u16; SCAN_CHUNK],
) -> usize {
    const HIGH: u8 = !((MIN_GRADIENT - 1) as u8);
    const PAIR: usize = 2 * BLOCK;
    let [left, right, up, down] = rows;
    let n = left
        .len()
        .min(right.len())
        .min(up.len())
        .min(down.len())
        .min(SCAN_CHUNK);
    let mut n_hits = 0usize;
    let mut push = |hit: u16| {
        if let Some(h) = hits.get_mut(n_hits) {
            *h = hit;
            n_hits += 1;
        }
    };
    let [sm2, sm1, s0, sp1, sp2] = column;
    // The maxima of the block of columns `i0 .. i0 + BLOCK` (it has a flag), those
    // from `i0 + from` on.
    let mut block = |i0: usize, from: usize| {
        let mut hit =
            |i: usize, v: u16| push(i as u16 | (ROW_MAX * (v & 1)) | (COL_MAX * ((v >> 1) & 1)));
        block_hits(column, (first, i0, from), &mut hit);
    };
    // The flags of two blocks in registers, as two words (almost always zero).
    let flags = |l: &[u8; PAIR], r: &[u8; PAIR], u: &[u8; PAIR], d: &[u8; PAIR]| {
        let mut f = [0u8; PAIR];
        for (f, ((&l, &r), (&u, &d))) in f.iter_mut().zip(l.iter().zip(r).zip(u.iter().zip(d))) {
            *f = (l.abs_diff(r) | u.abs_diff(d)) & HIGH;
        }
        let words = f.as_chunks::<8>().0;
        let any = |w: &[[u8; 8]]| w.iter().fold(0u64, |a, c| a | u64::from_ne_bytes(*c));
        (
            any(words.get(..2).unwrap_or(&[])),
            any(words.get(2..).unwrap_or(&[])),
        )
    };
    fn chunks(r: &[u8], n: usize) -> &[[u8; 2 * BLOCK]] {
        r.get(..n).unwrap_or(&[]).as_chunks::<{ 2 * BLOCK }>().0
    }
    let pairs = chunks(left, n)
        .iter()
        .zip(chunks(right, n))
        .zip(chunks(up, n).iter().zip(chunks(down, n)));
    // First a bit per block with a flag (no branch: on noise about one pair in
    // seven has one, at random, a mispredicted branch each), then those blocks.
    const _: () = assert!(SCAN_CHUNK / BLOCK <= 64, "a block's bit in a u64");
    let mut with_flag = 0u64;
    let mut done = 0usize;
    for (p, ((l, r), (u, d))) in pairs.enumerate() {
        let (w0, w1) = flags(l, r, u, d);
        with_flag |= (u64::from(w0 != 0) | (u64::from(w1 != 0) << 1)) << (2 * p);
        done += PAIR;
    }
    while with_flag != 0 {
        let b = with_flag.trailing_zeros() as usize;
        with_flag &= with_flag - 1;
        block(b * BLOCK, 0);
    }
    // The last 1 to 31 columns: the last two blocks again, the columns done
    // before left out.
    if let Some(i0) = n.checked_sub(PAIR).filter(|_| done < n) {
        let last = |r: &'a [u8]| r.get(i0..n).and_then(|r| <&[u8; PAIR]>::try_from(r).ok());
        if let (Some(l), Some(r), Some(u), Some(d)) =
            (last(left), last(right), last(up), last(down))
        {
            let (w0, w1) = flags(l, r, u, d);
            if w0 != 0 {
                block(i0, done - i0);
            }
            if w1 != 0 {
                block(i0 + BLOCK, (done - i0).saturating_sub(BLOCK));
            }
            done = n;
        }
    }
    let min = MIN_GRADIENT as u8;
    let px = |r: &[u8], x: usize| i32::from(r.get(x).copied().unwrap_or(0));
    for (i, ((&l, &r), (&u, &d))) in left
        .iter()
        .zip(right)
        .zip(up.iter().zip(down))
        .enumerate()
        .take(n)
        .skip(done)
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

/// [`collect_maxima`] as a loop for
/// [`vectorised`](crate::vision::lanes::vectorised): its arguments.
pub(crate) struct Maxima<'a, 'h> {
    /// The pre-scan's slices.
    pub rows: [&'a [u8]; 4],
    /// The smoothed rows -2..=2 and the chunk's first column.
    pub column: ([&'a [u8]; 5], usize),
    /// The hits found.
    pub hits: &'h mut [u16; SCAN_CHUNK],
}

impl Kernel for Maxima<'_, '_> {
    type Out = usize;

    #[inline(always)]
    fn run(self) -> usize {
        collect_maxima(self.rows, self.column, self.hits)
    }
}

/// The maxima of one block of [`collect_maxima`]: `hit(i, v)` for each column
/// `i0 + j` (`j >= from`) of the chunk that is one, `v` its bits from
/// [`block_maxima`], in order. Inlined: the block loop of the pre-scan calls it.
#[inline(always)]
fn block_hits(
    [sm2, sm1, s0, sp1, sp2]: [&[u8]; 5],
    (first, i0, from): (usize, usize, usize),
    hit: &mut impl FnMut(usize, u16),
) {
    fn row(r: &[u8], x0: usize) -> Option<&[u8; BLOCK]> {
        r.get(x0..x0 + BLOCK)
            .and_then(|r| <&[u8; BLOCK]>::try_from(r).ok())
    }
    let x0 = first + i0;
    let (Some(c), Some(a2), Some(a1), Some(b1), Some(b2)) = (
        x0.checked_sub(2)
            .and_then(|x| s0.get(x..x + BLOCK + 4))
            .and_then(|r| <&[u8; BLOCK + 4]>::try_from(r).ok()),
        row(sm2, x0),
        row(sm1, x0),
        row(sp1, x0),
        row(sp2, x0),
    ) else {
        return;
    };
    let mask = block_maxima(c, [a2, a1, b1, b2]);
    for (half, bytes) in mask.as_chunks::<8>().0.iter().enumerate() {
        let skip = from.saturating_sub(8 * half);
        let mut set =
            u64::from_le_bytes(*bytes) & u64::MAX.checked_shl(8 * skip as u32).unwrap_or(0);
        while set != 0 {
            let j = set.trailing_zeros() / 8;
            let v = (set >> (8 * j)) as u16;
            set &= !(0xffu64 << (8 * j));
            hit(i0 + half * 8 + j as usize, v);
        }
    }
}

/// The local-maximum tests of a block of [`collect_maxima`]: `c` the centre row's
/// columns `x0 - 2 .. x0 + BLOCK + 2`, `rows` the rows -2, -1, +1, +2 at
/// `x0 .. x0 + BLOCK`. Byte `j` of the result: bit 0 if column `x0 + j` is a local
/// maximum of `|gx|` along the row, bit 1 if of `|gy|` along the column (the tests
/// of `find_edges`: at least [`MIN_GRADIENT`], above the one before, not below
/// the one after). Byte arithmetic only (absolute differences from two saturating
/// subtractions, comparisons as saturating subtractions tested for zero), written
/// so that it vectorises: one SSE2 instruction per step for the sixteen columns.
#[inline(always)]
fn block_maxima(c: &[u8; BLOCK + 4], rows: [&[u8; BLOCK]; 4]) -> [u8; BLOCK] {
    const HIGH: u8 = !((MIN_GRADIENT - 1) as u8);
    #[inline(always)]
    fn absd(a: &[u8], b: &[u8]) -> [u8; BLOCK] {
        let mut o = [0u8; BLOCK];
        for ((o, &a), &b) in o.iter_mut().zip(a).zip(b) {
            *o = a.saturating_sub(b) | b.saturating_sub(a);
        }
        o
    }
    let [a2, a1, b1, b2] = rows;
    let at = |o: usize| c.get(o..).unwrap_or(&[]);
    // |gx| at x, x - 1, x + 1; |gy| at x and one row up and down.
    let (gx, gx_before, gx_after) = (absd(at(3), at(1)), absd(at(2), at(0)), absd(at(4), at(2)));
    let (gy, gy_before, gy_after) = (absd(b1, a1), absd(at(2), a2), absd(b2, at(2)));
    let is_max = |g: u8, before: u8, after: u8| {
        (g & HIGH != 0) & (g.saturating_sub(before) != 0) & (after.saturating_sub(g) == 0)
    };
    let mut out = [0u8; BLOCK];
    for (j, o) in out.iter_mut().enumerate() {
        let (Some(&g), Some(&gb), Some(&ga)) = (gx.get(j), gx_before.get(j), gx_after.get(j))
        else {
            continue;
        };
        let (Some(&h), Some(&hb), Some(&ha)) = (gy.get(j), gy_before.get(j), gy_after.get(j))
        else {
            continue;
        };
        *o = u8::from(is_max(g, gb, ga)) | (u8::from(is_max(h, hb, ha)) << 1);
    }
    out
}

/// Bit of a word-scan hit: the column is a local maximum of `|gx|` along the row.
pub(crate) const ROW_MAX: u16 = 1 << 15;

/// Bit of a word-scan hit: the column is a local maximum of `|gy|` along the column.
pub(crate) const COL_MAX: u16 = 1 << 14;

/// The column (index into the chunk) of a word-scan hit.
pub(crate) const HIT_INDEX: u16 = COL_MAX - 1;

/// The gradient pre-scan (the flags of [`collect_maxima`]) four columns at a time, and the local-maximum tests of
/// `find_edges` with it (module docs, "The gradient pre-scan"): the hits in the
/// same order, each with [`ROW_MAX`] and [`COL_MAX`] set as `find_edges` would set
/// them, and only those with one of them (the others `find_edges` drops).
///
/// `rows` are the pre-scan's slices (as for [`collect_maxima`]); `column` the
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
pub(crate) fn collect_maxima_words(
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
pub(crate) fn word_maxima(c: [u8; 8], rows: [u32; 4]) -> (u32, u32) {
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
pub(crate) fn mark_words(rows: [&[u8]; 4], marks: &mut [u8; SCAN_CHUNK / 4]) -> usize {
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
pub(crate) fn copy_row_words(dst: &mut [u8], src: &[u8]) {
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

/// The levels `(dark, bright)` widened by the values of `px`, four at a time: per
/// byte, `max(a, v) = a + sat(v - a)` and `min(a, v) = a - sat(a - v)` (no carry or
/// borrow crosses a byte), reduced over the four lanes at the end.
pub(crate) fn levels_words(px: &[u8], (dark, bright): (u8, u8)) -> (u8, u8) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn word_and_block_scans_find_the_hits_and_maxima_of_the_plain_tests() {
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
                let mut c = [0u16; SCAN_CHUNK];
                let nc = collect_maxima(r, (column, start), &mut c);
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
                assert_eq!(c[..nc], want[..], "blocks: n {n} spread {spread}");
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
}
