//! Classification of edge points (pipeline step 4) and the sub-pixel crossings.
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

use super::{EdgeParams, RING_ROWS};
use crate::vision::dedo::{DedoBank, Flank, PackedKernel};
use crate::vision::types::{KINDS, UPPER_FLAT, class_id};

/// Direction gate of the two flat classes (crest and root), millidegrees; the
/// configured gate applies if narrower. The flank gate (the inclination tolerance,
/// default 10 deg) would admit the root fillets' points up to `rho (1 - cos 10 deg)`
/// above the root bottom (5 um for the 0.125 P fillet of a 10 TPI thread) and pull
/// the root point, and with it the minor diameter, outward by about 1.3 um a side;
/// within 5 deg of the nominal flat direction that bias is a quarter of it, and a
/// crest or root tilted by up to 3 deg (an axis tilted in the image) still passes.
pub const FLAT_GATE_MDEG: u32 = 5_000;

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

/// The DEDO kernels of one axis direction, ready to apply.
#[derive(Clone, Copy)]
pub(crate) struct AxisKernels {
    pub(crate) kernels: [PackedKernel; 4],
    /// `Some(j)` when kernel `k` is exactly kernel `j < k` negated (for the seed's
    /// antisymmetric kernels: lower-right = -upper-left, lower-left = -upper-right):
    /// its response is then `-response[j]`, not computed again.
    pub(crate) negation_of: [Option<u8>; 4],
    /// Kernels 0 and 1 are computed and 2 and 3 are negations of them (the
    /// seed's kernels: `negation_of` is `[None, None, Some(1), Some(0)]`): the two
    /// computed kernels then share one pass over the window.
    pub(crate) pair: bool,
}

impl AxisKernels {
    pub(crate) const EMPTY: AxisKernels = AxisKernels {
        kernels: [PackedKernel::EMPTY; 4],
        negation_of: [None; 4],
        pair: false,
    };

    pub(crate) fn new(bank: &DedoBank) -> AxisKernels {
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
    pub(crate) fn responses<const W: usize>(
        &self,
        win: &[&[u8; W]; RING_ROWS],
        x: usize,
    ) -> Option<[i32; 4]> {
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
pub(crate) struct Classifier {
    pub(crate) params: EdgeParams,
    /// All zero until [`EdgeStage::begin`] sets both (no `Option`: its `None`
    /// would not be zero bits, and the stage must stay in `.bss`).
    pub(crate) banks: [AxisKernels; 2],
    /// Sum of each kernel's positive weights: its response to a unit step.
    pub(crate) pos_sum: [[i32; 4]; 2],
    pub(crate) normals: [[i64; KINDS as usize]; 2],
    /// The class normals as unit vectors, Q14 (y up).
    pub(crate) units: [[(i32, i32); KINDS as usize]; 2],
    /// cos(gate), Q14.
    pub(crate) cos_gate_q14: i64,
    /// cos(flat gate), Q14: [`FLAT_GATE_MDEG`] or the gate if narrower.
    pub(crate) cos_flat_gate_q14: i64,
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
    pub(crate) fn classify<const W: usize>(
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

/// Sub-pixel offset (1/256 px, relative to the profile's centre sample, index 3)
/// where the profile crosses the level `level4 / 4`, interpolated linearly between
/// the two samples around it; of several crossings the one nearest `near_q8` wins.
/// `None` if the profile does not cross that level.
// Inlined (three calls a candidate): measured on the MCU, 0.06 insns/px fewer.
#[inline(always)]
pub(crate) fn crossing_q8(p: &[i32; 7], level4: i32, near_q8: i32) -> Option<i32> {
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

/// `u32::isqrt` by Newton's iteration from a power of two above the root: each
/// step one division (the core's), about five steps for the Sobel magnitudes
/// (below 2^21), against the bit-by-bit loop's 16 (measured on the MCU: about
/// 140 instructions a call). Exact: from any start at or above `isqrt(n)` the
/// iterates `(x + n / x) / 2` decrease strictly until the first one that does
/// not, which is `isqrt(n)` (Hacker's Delight, 11-1); a unit test compares it
/// with `isqrt` over the whole range it is used on.
pub(crate) fn isqrt_newton(n: u32) -> u32 {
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
pub(crate) fn round_q30_to_q14(v: i64) -> i64 {
    (v + (1 << 15)) >> 16
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn axis_kernels_give_every_plain_response() {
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
                let Ok(bank) = DedoBank::new(crate::vision::dedo::DedoParams {
                    included_angle_mdeg: 60_000,
                    axis_angle_mdeg: axis,
                    thred1_q8: t1,
                    thred2_q8: t2,
                }) else {
                    continue;
                };
                let axis_kernels = AxisKernels::new(&bank);
                for x in 0..W + 2 {
                    let want: Option<Vec<i32>> =
                        bank.kernels.iter().map(|k| k.apply(&plain, x)).collect();
                    let got = axis_kernels.responses(&win, x).map(|r| r.to_vec());
                    assert_eq!(got, want, "x {x}");
                }
            }
        }
    }
}
