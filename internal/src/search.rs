//! One-dimensional searches shared by the internal method's models.

/// The minimum of a unimodal `f` on `lo..hi` by golden section, `steps` steps (the
/// bracket shrinks by 0.618 a step); the middle of the last bracket.
pub fn golden_min(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, steps: usize) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut fa, mut fb) = (f(a), f(b));
    for _ in 0..steps {
        if fa <= fb {
            hi = b;
            (b, fb) = (a, fa);
            a = hi - g * (hi - lo);
            fa = f(a);
        } else {
            lo = a;
            (a, fa) = (b, fb);
            b = lo + g * (hi - lo);
            fb = f(b);
        }
    }
    0.5 * (lo + hi)
}

/// The maximum of a unimodal `f` on `lo..hi`: [`golden_min`] of `-f`.
pub fn golden_max(f: impl Fn(f64) -> f64, lo: f64, hi: f64, steps: usize) -> f64 {
    golden_min(|x| -f(x), lo, hi, steps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_extremum_of_a_parabola_to_the_bracket() {
        // 0.618^48 of a 2-wide bracket: 2e-10.
        let x = golden_max(|x| -(x - 0.3137).powi(2), -1.0, 1.0, 48);
        assert!((x - 0.3137).abs() < 1e-9, "{x}");
        let x = golden_min(|x| (x + 0.05).powi(2) + 1.0, -0.2, 0.3, 16);
        assert!((x + 0.05).abs() < 0.5 * 0.618f64.powi(16), "{x}");
    }
}
