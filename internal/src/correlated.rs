//! Standard errors of fits whose neighbouring points share their errors.
//!
//! Stripe centres of neighbouring columns see the same speckle grain, so their errors
//! are correlated (lag-1 autocorrelation about 0.7 on the renderer's speckle). A fit's
//! textbook variance `s² (AᵀA)⁻¹` assumes independent points and then understates the
//! uncertainty. For errors that behave like an AR(1) series with lag-1 correlation
//! `rho`, the variance of a mean grows by `(1 + rho) / (1 - rho)`; slopes and offsets
//! of a line fit to evenly spread points grow by about the same factor. This module
//! estimates `rho` from a fit's residuals in the order of the points along the
//! profile and gives that factor (never below 1: anticorrelation is not credited).

/// Largest |lag-1 autocorrelation| used: 0.9 caps the factor at 19.
pub const MAX_RHO1: f64 = 0.9;

/// Lag-1 autocorrelation of `residuals` (in profile order) and the variance factor
/// `max(1, (1 + rho) / (1 - rho))`. `(0, 1)` for fewer than 3 residuals or all zero.
pub fn variance_factor(residuals: &[f64]) -> (f64, f64) {
    if residuals.len() < 3 {
        return (0.0, 1.0);
    }
    let n = residuals.len() as f64;
    let mean = residuals.iter().sum::<f64>() / n;
    let ss: f64 = residuals.iter().map(|r| (r - mean).powi(2)).sum();
    if ss.is_nan() || ss <= 0.0 {
        return (0.0, 1.0);
    }
    let lag: f64 = residuals
        .windows(2)
        .map(|w| (w[0] - mean) * (w[1] - mean))
        .sum();
    let rho = (lag / ss).clamp(-MAX_RHO1, MAX_RHO1);
    (rho, ((1.0 + rho) / (1.0 - rho)).max(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn independent_alternating_and_smooth_series() {
        // Alternating signs: strongly negative correlation, no inflation.
        let alt: Vec<f64> = (0..100)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let (rho, f) = variance_factor(&alt);
        assert!(rho < -0.8 && f == 1.0, "{rho} {f}");
        // A 3-point moving sum of a zero-mean sequence: rho = 2/3 in theory; with this
        // deterministic pseudo-random input within 0.1, and the factor about 5.
        let mut x = 12345u64;
        let raw: Vec<f64> = (0..20000)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let smooth: Vec<f64> = raw.windows(3).map(|w| w.iter().sum()).collect();
        let (rho, f) = variance_factor(&smooth);
        assert!((rho - 2.0 / 3.0).abs() < 0.1, "{rho}");
        assert!((f - 5.0).abs() < 1.5, "{f}");
        // Too short or constant: no information, factor 1.
        assert_eq!(variance_factor(&[1.0, 2.0]), (0.0, 1.0));
        assert_eq!(variance_factor(&[3.0; 10]), (0.0, 1.0));
    }
}
