//! The edge stage's smoothing, pipeline step 1: the 3x3 Gaussian.
//!
//! `[1 2 1]^T [1 2 1] / 16`, rounded half up: `(sum + 8) >> 4`. Edge columns repeat
//! their neighbour; the first and last rows of the ROI produce no smoothed row.

use super::SCAN_CHUNK;
use crate::vision::lanes::{Kernel, word};

/// One smoothed row from three raw rows (module docs): `out[x]` for `x < w`.
///
/// In blocks: the vertical `[1 2 1]` sums of a block (plus one column each side) go
/// to a stack buffer, then the horizontal `[1 2 1]`; both loops are plain slice
/// arithmetic that vectorises. Sums stay below `16 * 255 + 8 < 2^16`.
pub(crate) fn smooth_row(r0: &[u8], r1: &[u8], r2: &[u8], w: usize, out: &mut [u8]) {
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

/// [`smooth_row`] with the caller's scratch: the desktop's smoothing (the same
/// loops; kept apart so that the MCU's build of [`smooth_row`] and
/// [`smooth_row_swar`], which inlines it, stays as it was: sharing the body moved
/// the register allocation of the SWAR loop, +0.3 insns/px under QEMU).
///
/// In blocks of `v.len() - 2` columns: the vertical `[1 2 1]` sums of a block (plus
/// one column each side) go to `v`, then the horizontal `[1 2 1]`; both loops are
/// plain slice arithmetic that vectorises. Sums stay below `16 * 255 + 8 < 2^16`.
/// `v` is scratch (the edge stage lends its hit buffer: no buffer to clear a row);
/// shorter than 3, nothing is smoothed. Inlined: into
/// [`vectorised`](crate::vision::lanes::vectorised)'s AVX2 build too.
#[inline(always)]
pub(crate) fn smooth_row_in(
    r0: &[u8],
    r1: &[u8],
    r2: &[u8],
    w: usize,
    out: &mut [u8],
    v: &mut [u16],
) {
    let (Some(r0), Some(r1), Some(r2)) = (r0.get(..w), r1.get(..w), r2.get(..w)) else {
        return;
    };
    let Some(out) = out.get_mut(..w) else { return };
    let block = v.len().saturating_sub(2);
    if w < 3 || block == 0 {
        return;
    }
    let mut x0 = 0;
    while x0 < w {
        let x1 = x0.saturating_add(block).min(w);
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

/// The desktop's smoothing of a row and its levels, a loop for
/// [`vectorised`](crate::vision::lanes::vectorised): [`smooth_row_in`], then the
/// darkest and brightest of `out[1..w - 1]` (the edge columns repeat a
/// neighbour) widened by `levels`.
pub(crate) struct SmoothRow<'a> {
    /// The three raw rows, oldest first.
    pub rows: [&'a [u8]; 3],
    /// Row width, pixels.
    pub w: usize,
    /// The smoothed row.
    pub out: &'a mut [u8],
    /// Scratch of [`smooth_row_in`].
    pub v: &'a mut [u16],
    /// The levels so far `(dark, bright)`.
    pub levels: (u8, u8),
}

impl Kernel for SmoothRow<'_> {
    type Out = (u8, u8);

    #[inline(always)]
    fn run(self) -> (u8, u8) {
        let SmoothRow {
            rows: [r0, r1, r2],
            w,
            out,
            v,
            levels,
        } = self;
        smooth_row_in(r0, r1, r2, w, out, v);
        let (mut dark, mut bright) = levels;
        for &v in out.get(1..w.saturating_sub(1)).unwrap_or(&[]) {
            dark = dark.min(v);
            bright = bright.max(v);
        }
        (dark, bright)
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
pub(crate) fn smooth_row_swar(r0: &[u8], r1: &[u8], r2: &[u8], w: usize, out: &mut [u8]) {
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
    pub(crate) fn from(r: &[u8], x: usize, n: usize) -> core::slice::ChunksExact<'_, u8> {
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

#[cfg(test)]
mod tests {
    use super::*;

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
            // Any block length gives the same row.
            for len in [3usize, 4, 19, 256, 1024] {
                let (mut o, mut v) = (vec![0u8; w], vec![0u16; len]);
                smooth_row_in(&rows[0], &rows[1], &rows[2], w, &mut o, &mut v);
                assert_eq!(o, out, "w {w} buffer {len}");
            }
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
}
