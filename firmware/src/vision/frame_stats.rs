//! Whole-ROI grey-level statistics, accumulated row by row: histogram, min, max,
//! mean and Otsu's threshold, in exact integer arithmetic.
//!
//! Memory: a 256-bin `u32` histogram (1 KiB) and a few scalars. A `u32` bin cannot
//! overflow: a frame has at most [`crate::MAX_FRAME_WIDTH`] x
//! [`crate::MAX_FRAME_HEIGHT`] < 2^25 pixels.
// Wire-facing: overflow-checked arithmetic only (see the crate docs).
#![cfg_attr(not(test), deny(clippy::arithmetic_side_effects))]

use threadcam_protocol::Roi;
use threadcam_protocol::features::{FrameStats, HISTOGRAM_BINS};

/// Grey levels per bin of the coarse histogram sent on the wire.
const LEVELS_PER_BIN: usize = 256 / HISTOGRAM_BINS;

/// Accumulates the statistics of the pixels of a ROI, one row at a time.
#[derive(Clone, Debug)]
pub struct FrameStatsAccumulator {
    roi: Roi,
    histogram: [u32; 256],
}

impl FrameStatsAccumulator {
    /// Starts a frame whose statistics cover `roi` (frame pixel coordinates).
    pub const fn new(roi: Roi) -> Self {
        FrameStatsAccumulator {
            roi,
            histogram: [0; 256],
        }
    }

    /// The ROI being accumulated.
    pub fn roi(&self) -> Roi {
        self.roi
    }

    /// Adds row `y` of the frame (`row` holds the whole frame row, grey). Rows outside
    /// the ROI are ignored; a row shorter than the ROI contributes what it has.
    pub fn push_row(&mut self, y: u16, row: &[u8]) {
        let top = self.roi.y;
        if y < top || u32::from(y) >= u32::from(top).saturating_add(u32::from(self.roi.height)) {
            return;
        }
        let x0 = usize::from(self.roi.x);
        let x1 = x0
            .saturating_add(usize::from(self.roi.width))
            .min(row.len());
        for &p in row.get(x0..x1).unwrap_or(&[]) {
            if let Some(bin) = self.histogram.get_mut(usize::from(p)) {
                *bin = bin.wrapping_add(1);
            }
        }
    }

    /// The statistics of everything pushed so far.
    pub fn finish(&self) -> FrameStats {
        let h = &self.histogram;
        let mut pixels: u64 = 0;
        let mut sum: u64 = 0;
        let (mut min, mut max) = (None, 0u8);
        let mut coarse = [0u32; HISTOGRAM_BINS];
        for (bin, levels) in coarse.iter_mut().zip(h.chunks(LEVELS_PER_BIN)) {
            *bin = levels.iter().fold(0u32, |a, &b| a.wrapping_add(b));
        }
        for (level, &n) in (0u8..=255).zip(h.iter()) {
            if n > 0 {
                min.get_or_insert(level);
                max = level;
            }
            pixels = pixels.wrapping_add(u64::from(n));
            sum = sum.wrapping_add(u64::from(n).wrapping_mul(u64::from(level)));
        }
        // Rounded mean in 1/256 grey levels: (256 sum + pixels/2) / pixels <= 255*256.
        let mean_q8 = sum
            .wrapping_mul(256)
            .wrapping_add(pixels / 2)
            .checked_div(pixels)
            .unwrap_or(0);
        FrameStats {
            pixels: u32::try_from(pixels).unwrap_or(u32::MAX),
            min: min.unwrap_or(0),
            max,
            mean_q8: u16::try_from(mean_q8).unwrap_or(u16::MAX),
            otsu_threshold: otsu_threshold(h),
            histogram: coarse,
        }
    }
}

/// Otsu's threshold of a 256-bin histogram: the level `t` that maximises the
/// between-class variance of `{<= t}` and `{> t}` (Otsu 1979; seed 000 section 3.1).
///
/// Exact integer form: with `n` pixels, total grey sum `s`, and `w0`, `s0` the count
/// and sum of the levels `<= t`, the between-class variance times `n^2` is
/// `(s0 n - s w0)^2 / (w0 (n - w0))`. For a frame (`n < 2^25`, `s < 2^33`) the
/// numerator is below `(2^58)^2 = 2^116` and fits `u128` exactly; the quotient is
/// compared as an integer (floor), ties going to the lowest `t`. Larger histograms
/// saturate instead of overflowing (deterministic, never a panic). A histogram with
/// fewer than two occupied levels returns its highest occupied level (0 if empty).
pub fn otsu_threshold(histogram: &[u32; 256]) -> u8 {
    let n: u128 = histogram.iter().map(|&c| u128::from(c)).sum();
    let s: u128 = (0u128..)
        .zip(histogram.iter())
        .map(|(l, &c)| l.saturating_mul(u128::from(c)))
        .fold(0, u128::saturating_add);
    let (mut w0, mut s0) = (0u128, 0u128);
    // (variance, first level reaching it, last level of the plateau)
    let mut best: Option<(u128, u8, u8)> = None;
    let mut last_level = 0u8;
    for (level, &c) in (0u8..=255).zip(histogram.iter()) {
        w0 = w0.saturating_add(u128::from(c));
        s0 = s0.saturating_add(u128::from(level).saturating_mul(u128::from(c)));
        if c > 0 {
            last_level = level;
        }
        let w1 = n.saturating_sub(w0);
        if w0 == 0 || w1 == 0 {
            continue;
        }
        let diff = s0.saturating_mul(n).abs_diff(s.saturating_mul(w0));
        let var = diff
            .saturating_mul(diff)
            .checked_div(w0.saturating_mul(w1))
            .unwrap_or(0);
        match &mut best {
            Some((b, _, end)) if var == *b && *end == level.saturating_sub(1) => *end = level,
            Some((b, _, _)) if var <= *b => {}
            _ => best = Some((var, level, level)),
        }
    }
    best.map_or(last_level, |(_, first, end)| {
        // first <= end <= 255: the midpoint fits u8.
        u8::try_from(u16::from(first).saturating_add(u16::from(end)) / 2).unwrap_or(end)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Plain floating-point Otsu, the reference: the middle of the first run of
    /// levels reaching the largest between-class variance.
    fn otsu_f64(h: &[u32; 256]) -> Option<u8> {
        let n: f64 = h.iter().map(|&c| c as f64).sum();
        let s: f64 = h
            .iter()
            .enumerate()
            .map(|(l, &c)| l as f64 * c as f64)
            .sum();
        let (mut w0, mut s0) = (0.0, 0.0);
        let mut var = [f64::NAN; 256];
        for (l, &c) in h.iter().enumerate() {
            w0 += c as f64;
            s0 += l as f64 * c as f64;
            let w1 = n - w0;
            if w0 > 0.0 && w1 > 0.0 {
                let (m0, m1) = (s0 / w0, (s - s0) / w1);
                var[l] = w0 * w1 * (m0 - m1) * (m0 - m1);
            }
        }
        let best = var
            .iter()
            .copied()
            .filter(|v| !v.is_nan())
            .fold(f64::NAN, f64::max);
        if best.is_nan() {
            return None;
        }
        let tie = |v: f64| v >= best * (1.0 - 1e-12);
        let first = var.iter().position(|&v| tie(v))?;
        let len = var[first..].iter().take_while(|&&v| tie(v)).count();
        Some(((2 * first + len - 1) / 2) as u8)
    }

    fn roi(w: u16, h: u16) -> Roi {
        Roi {
            x: 0,
            y: 0,
            width: w,
            height: h,
        }
    }

    #[test]
    fn bimodal_frame_statistics_are_exact() {
        // 100 x 10: left 30 columns at 20, the rest at 230.
        let mut acc = FrameStatsAccumulator::new(roi(100, 10));
        let row: Vec<u8> = (0..100).map(|x| if x < 30 { 20 } else { 230 }).collect();
        for y in 0..10 {
            acc.push_row(y, &row);
        }
        let s = acc.finish();
        assert_eq!(s.pixels, 1000);
        assert_eq!((s.min, s.max), (20, 230));
        // mean = (300*20 + 700*230) / 1000 = 167.0
        assert_eq!(s.mean_q8, 167 * 256);
        // Every t in 20..=229 splits the two modes equally well: the middle is taken.
        assert_eq!(s.otsu_threshold, 124);
        assert_eq!(s.histogram[20 / 8], 300);
        assert_eq!(s.histogram[230 / 8], 700);
        assert_eq!(s.histogram.iter().sum::<u32>(), 1000);
    }

    #[test]
    fn roi_crops_rows_and_columns() {
        let mut acc = FrameStatsAccumulator::new(Roi {
            x: 2,
            y: 1,
            width: 3,
            height: 2,
        });
        for y in 0..5u16 {
            let row: Vec<u8> = (0..8u8).map(|x| x + 10 * y as u8).collect();
            acc.push_row(y, &row);
        }
        let s = acc.finish();
        assert_eq!(s.pixels, 6);
        assert_eq!((s.min, s.max), (12, 24));
        // (12+13+14+22+23+24)/6 = 18
        assert_eq!(s.mean_q8, 18 * 256);
    }

    #[test]
    fn integer_otsu_matches_the_float_reference_on_random_histograms() {
        let mut seed = 0x1234_5678_9abc_def0u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let mut mismatches = 0;
        for _ in 0..2000 {
            let mut h = [0u32; 256];
            // Two noisy modes of random size and position.
            for _ in 0..(next() % 3 + 1) {
                let centre = (next() % 256) as i32;
                let spread = (next() % 30 + 1) as i32;
                let count = next() % 5000 + 1;
                for _ in 0..count {
                    let v = centre + (next() % (2 * spread as u64 + 1)) as i32 - spread;
                    h[v.clamp(0, 255) as usize] += 1;
                }
            }
            let int = otsu_threshold(&h);
            match otsu_f64(&h) {
                Some(f) if f == int => {}
                Some(f) => {
                    // Only a near-tie may differ: check the two variances agree to 1e-9.
                    let var = |t: u8| {
                        let (mut w0, mut s0, mut n, mut s) = (0.0, 0.0, 0.0, 0.0);
                        for (l, &c) in h.iter().enumerate() {
                            n += c as f64;
                            s += l as f64 * c as f64;
                            if l <= t as usize {
                                w0 += c as f64;
                                s0 += l as f64 * c as f64;
                            }
                        }
                        let w1 = n - w0;
                        w0 * w1 * (s0 / w0 - (s - s0) / w1).powi(2)
                    };
                    assert!(
                        (var(f) - var(int)).abs() <= 1e-9 * var(f),
                        "otsu {int} vs float {f}"
                    );
                    mismatches += 1;
                }
                None => {}
            }
        }
        assert!(mismatches < 20, "{mismatches} near-ties");
    }

    #[test]
    fn degenerate_histograms_do_not_panic() {
        assert_eq!(otsu_threshold(&[0; 256]), 0);
        let mut h = [0u32; 256];
        h[77] = 10;
        assert_eq!(otsu_threshold(&h), 77);
        let acc = FrameStatsAccumulator::new(roi(0, 0));
        let s = acc.finish();
        assert_eq!((s.pixels, s.mean_q8), (0, 0));
        // Every pixel of the largest frame at 255: no overflow anywhere.
        let mut h = [0u32; 256];
        h[255] = (crate::MAX_FRAME_WIDTH * crate::MAX_FRAME_HEIGHT) as u32;
        h[0] = 1;
        assert_eq!(otsu_threshold(&h), 127);
    }
}
