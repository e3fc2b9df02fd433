//! What every sweep shares: a seeded generator so that a frame is a pure function of
//! its index, and the error statistics of a parameter over the frames.

use serde::Serialize;

/// SplitMix64: a small deterministic generator, so a frame depends on its index only.
pub struct Mix(pub u64);

impl Mix {
    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// Statistics of one parameter's error over the frames that measured it.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Stat {
    /// Frames that measured it.
    pub n: usize,
    /// 95th percentile of |error| (nearest rank).
    pub p95: f64,
    /// Largest |error|.
    pub max: f64,
    /// Mean signed error (bias).
    pub mean: f64,
    /// RMS error.
    pub rms: f64,
}

/// [`Stat`] of the values present (`None`: the frame did not measure it).
pub fn stat(values: impl Iterator<Item = Option<f64>>) -> Stat {
    let v: Vec<f64> = values.flatten().collect();
    let mut a: Vec<f64> = v.iter().map(|x| x.abs()).collect();
    a.sort_by(f64::total_cmp);
    let n = v.len();
    let rank = ((0.95 * n as f64).ceil() as usize).clamp(1, n.max(1));
    Stat {
        n,
        p95: a.get(rank - 1).copied().unwrap_or(f64::NAN),
        max: a.last().copied().unwrap_or(f64::NAN),
        mean: v.iter().sum::<f64>() / n.max(1) as f64,
        rms: (v.iter().map(|x| x * x).sum::<f64>() / n.max(1) as f64).sqrt(),
    }
}

/// Mean, its standard error and the sample standard deviation of `v` (at least 2
/// values; the probes' repeated trials).
pub fn mean_se_sd(v: &[f64]) -> (f64, f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    (m, sd / n.sqrt(), sd)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_p95_and_moments() {
        // 1..=20 with signs alternating, and two frames without a value.
        let v = (1..=20)
            .map(|i| {
                Some(if i % 2 == 0 {
                    f64::from(i)
                } else {
                    -f64::from(i)
                })
            })
            .chain([None, None]);
        let s = stat(v);
        assert_eq!(s.n, 20);
        assert_eq!(s.p95, 19.0); // rank ceil(0.95 * 20) = 19
        assert_eq!(s.max, 20.0);
        assert_eq!(s.mean, 0.5);
        assert!((s.rms - (2870.0f64 / 20.0).sqrt()).abs() < 1e-12);
        let mut m = Mix(7);
        let x: Vec<f64> = (0..1000).map(|_| m.range(2.0, 3.0)).collect();
        assert!(x.iter().all(|v| (2.0..3.0).contains(v)));
        assert_eq!(Mix(7).unit(), Mix(7).unit());
    }
}
