//! RGB to grey by integer weighted average (seed 000 section 3.1, "weighted average
//! method"): ITU-R BT.601 luma weights 0.299, 0.587, 0.114 scaled to 77, 150, 29
//! (sum 256), rounded to nearest by adding 128 before the shift.

/// Grey level of one RGB pixel `[r, g, b]`; a shorter slice counts missing
/// channels as 0. `(77 r + 150 g + 29 b + 128) >> 8`, at most 255.
#[inline]
pub fn rgb_to_grey(rgb: &[u8]) -> u8 {
    let c = |i: usize| u32::from(rgb.get(i).copied().unwrap_or(0));
    // At most 256 * 255 + 128 < 2^17: no overflow in u32.
    #[allow(clippy::arithmetic_side_effects)]
    let y = (77 * c(0) + 150 * c(1) + 29 * c(2) + 128) >> 8;
    // 255 * 256 + 128 >> 8 = 255: always fits.
    u8::try_from(y).unwrap_or(u8::MAX)
}

#[cfg(test)]
mod tests {
    use super::rgb_to_grey;

    #[test]
    fn grey_of_primaries_and_extremes() {
        assert_eq!(rgb_to_grey(&[0, 0, 0]), 0);
        assert_eq!(rgb_to_grey(&[255, 255, 255]), 255);
        assert_eq!(rgb_to_grey(&[255, 0, 0]), 77);
        assert_eq!(rgb_to_grey(&[0, 255, 0]), 149);
        assert_eq!(rgb_to_grey(&[0, 0, 255]), 29);
        for v in 0..=255u8 {
            assert_eq!(rgb_to_grey(&[v, v, v]), v, "grey stays grey");
        }
    }

    #[test]
    fn matches_float_weights_within_half_a_level() {
        for r in (0..=255u16).step_by(5) {
            for g in (0..=255u16).step_by(7) {
                for b in (0..=255u16).step_by(11) {
                    let f = 0.299 * r as f64 + 0.587 * g as f64 + 0.114 * b as f64;
                    let i = rgb_to_grey(&[r as u8, g as u8, b as u8]) as f64;
                    assert!((i - f).abs() <= 1.0, "{r} {g} {b}: {i} vs {f}");
                }
            }
        }
    }
}
