//! Order statistics shared by every measuring method: the median, percentiles, a
//! robust scale (the median absolute deviation) and the selection a rejection rule
//! leaves. One copy, so that calibration, the external-thread measurement and the
//! internal-thread method agree on what "the median" of an even count is.
//!
//! Conventions: values are `f64` in whatever unit the caller works in; NaNs sort by
//! [`f64::total_cmp`] (after every number), so a NaN never panics a sort. The median
//! of an even count is the mean of the two middle values. A percentile is the
//! nearest-rank value at index `round((n - 1) q)` of the sorted values, no
//! interpolation.

/// The median absolute deviation of Gaussian data times this is the data's sigma
/// (`1 / Phi^-1(3/4)`, to the four decimals every caller uses).
pub const MAD_TO_SIGMA: f64 = 1.4826;

/// The median of `v`, sorting `v` in place; 0 for no values.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// The median of `v` (left as it is); `None` for no values.
pub fn median_of(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    Some(median(&mut v.to_vec()))
}

/// The `q` percentile (`q` in 0..=1) of `v`, sorting `v` in place; 0 for no values.
pub fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i.min(v.len() - 1)]
}

/// The `q` percentile (`q` in 0..=1) of `v` (left as it is); 0 for no values.
pub fn percentile_of(v: &[f64], q: f64) -> f64 {
    percentile(&mut v.to_vec(), q)
}

/// Robust scale: [`MAD_TO_SIGMA`] times the median of `|x - centre|` over `v`; 0 for
/// no values.
pub fn robust_sigma(v: &[f64], centre: f64) -> f64 {
    let mut dev: Vec<f64> = v.iter().map(|x| (x - centre).abs()).collect();
    MAD_TO_SIGMA * median(&mut dev)
}

/// The items of `v` whose `keep` is true, in order (`keep` has one entry per item):
/// what a rejection rule leaves.
pub fn kept<T: Copy>(v: &[T], keep: &[bool]) -> Vec<T> {
    v.iter().zip(keep).filter(|k| *k.1).map(|k| *k.0).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&mut []), 0.0);
        assert_eq!(median_of(&[]), None);
        let v = [5.0, 1.0, 4.0];
        assert_eq!(median_of(&v), Some(4.0));
        assert_eq!(v, [5.0, 1.0, 4.0], "median_of leaves its input");
    }

    #[test]
    fn percentiles_are_nearest_rank() {
        let v: Vec<f64> = (0..11).rev().map(f64::from).collect();
        assert_eq!(percentile_of(&v, 0.0), 0.0);
        assert_eq!(percentile_of(&v, 0.25), 3.0); // round(2.5) = 3
        assert_eq!(percentile_of(&v, 0.9), 9.0);
        assert_eq!(percentile_of(&v, 1.0), 10.0);
        assert_eq!(percentile_of(&[], 0.5), 0.0);
        let mut w = v.clone();
        assert_eq!(percentile(&mut w, 0.5), 5.0);
        assert!(
            w.windows(2).all(|p| p[0] <= p[1]),
            "percentile sorts in place"
        );
    }

    #[test]
    fn robust_sigma_ignores_an_outlier() {
        let v = [1.0, 2.0, 3.0, 4.0, 1000.0];
        // |x - 3| = 2, 1, 0, 1, 997: median 1.
        assert_eq!(robust_sigma(&v, 3.0), MAD_TO_SIGMA);
        assert_eq!(kept(&v, &[true, false, true, false, false]), vec![1.0, 3.0]);
    }
}
