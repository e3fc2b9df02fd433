//! Edge-width statistics of the edge stage: the frame's reference width (the first
//! quartile of the perpendicular 25-75 % widths seen so far) and the test that
//! rejects broadened edges (defocused, or the soft border of an oil film).

/// Bins of the edge-width histogram, 1/16 px each (0 to 8 px).
pub const WIDTH_BINS: usize = 128;

/// Edge widths seen before the width test starts.
pub const MIN_WIDTH_SAMPLES: u32 = 48;

/// An edge is broadened when its 25-75 % width exceeds the frame's reference width
/// (the first quartile of all widths so far) times this, 1/256, plus 1/16 px.
pub const WIDTH_LIMIT_Q8: i64 = 320; // 1.25

/// Histogram of perpendicular 25-75 % edge widths of one frame, 1/16 px bins.
pub(crate) struct WidthStats {
    pub(crate) bins: [u16; WIDTH_BINS],
    pub(crate) n: u32,
    /// Cached [`WidthStats::reference_bin`] and the count in the bins below it.
    pub(crate) ref_bin: usize,
    pub(crate) below: u32,
}

impl WidthStats {
    pub(crate) const EMPTY: WidthStats = WidthStats {
        bins: [0; WIDTH_BINS],
        n: 0,
        ref_bin: 0,
        below: 0,
    };

    /// The first bin where the cumulative count exceeds `n / 4` (the last bin if
    /// none does). Kept from call to call: the histogram changes by one count per
    /// call, so the bin moves by a step or two, not a scan of all bins.
    pub(crate) fn reference_bin(&mut self) -> usize {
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
    pub(crate) fn broadened(&mut self, width_q8: u32) -> bool {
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
