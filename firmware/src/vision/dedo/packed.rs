//! DEDO kernels packed for the Cortex-M4's dual 16-bit multiply-accumulate
//! (`SMLAD`): the edge stage's flank check applies them (`edges::classify`).

use super::{DEDO_SIZE, Kernel};
use crate::vision::lanes::{smlad, word};

/// A DEDO kernel packed for the Cortex-M4's dual 16-bit multiply-accumulate
/// (`SMLAD`, see [`smlad`]): per row, the weights of columns `(0, 2)`, `(1, 3)`,
/// `(4, 6)` and `(5, -)` as pairs of 16-bit lanes, in the order in which eight
/// pixels of a row come out of two words split into even and odd bytes
/// (`v & 0x00ff00ff`, `(v >> 8) & 0x00ff00ff`). A row then costs two loads, four
/// splits and four `SMLAD`s, two cells each; the sums are those of
/// [`Kernel::apply`] (integers: exact).
#[derive(Clone, Copy)]
pub(crate) struct PackedKernel {
    pub(crate) rows: [[u32; 4]; DEDO_SIZE],
    /// The plain weights, for a window too close to the row's end for eight-pixel
    /// loads (not reached from `find_edges`, whose columns keep 5 px from it).
    pub(crate) weights: [[i8; DEDO_SIZE]; DEDO_SIZE],
}

impl PackedKernel {
    pub(crate) const EMPTY: PackedKernel = PackedKernel {
        rows: [[0; 4]; DEDO_SIZE],
        weights: [[0; DEDO_SIZE]; DEDO_SIZE],
    };

    pub(crate) fn new(k: &Kernel<DEDO_SIZE>) -> PackedKernel {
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
    pub(crate) fn apply<const W: usize>(
        &self,
        win: &[&[u8; W]; DEDO_SIZE],
        x: usize,
    ) -> Option<i32> {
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
    pub(crate) fn apply_pair<const W: usize>(
        a: &PackedKernel,
        b: &PackedKernel,
        win: &[&[u8; W]; DEDO_SIZE],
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::dedo::{DedoBank, DedoParams};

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
        let rows: Vec<[u8; W]> = (0..DEDO_SIZE)
            .map(|_| core::array::from_fn(|_| next() as u8))
            .collect();
        let win: [&[u8; W]; DEDO_SIZE] = core::array::from_fn(|r| &rows[r]);
        let plain: [&[u8]; DEDO_SIZE] = core::array::from_fn(|r| &rows[r][..]);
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
            }
        }
        // Extreme lanes: full-scale pixels and weights.
        let mut k = Kernel::<DEDO_SIZE> {
            weights: [[-128; DEDO_SIZE]; DEDO_SIZE],
        };
        k.weights[3] = [127; DEDO_SIZE];
        let full = [[255u8; W]; DEDO_SIZE];
        let win: [&[u8; W]; DEDO_SIZE] = core::array::from_fn(|r| &full[r]);
        let plain: [&[u8]; DEDO_SIZE] = core::array::from_fn(|r| &full[r][..]);
        assert_eq!(PackedKernel::new(&k).apply(&win, 10), k.apply(&plain, 10));
    }
}
