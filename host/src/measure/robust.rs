//! The robust estimates of the thread parameters (module doc of [`super::params`]):
//! 2-D points and lines in world mm, total-least-squares lines refitted without
//! Hampel's outliers, and the robust mean over teeth with its uncertainty.

use crate::stats::{median_of, robust_sigma};
use serde::Serialize;

/// Rejection floor for lengths, mm (0.1 um).
pub const FLOOR_MM: f64 = 1e-4;
/// Rejection floor for angles, deg.
pub const FLOOR_DEG: f64 = 0.01;
/// Hampel's rejection limit, in robust standard deviations.
pub const REJECT_SIGMA: f64 = 3.5;
/// A 2-D point or vector, world mm.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct V {
    /// x, mm.
    pub x: f64,
    /// y, mm.
    pub y: f64,
}

impl V {
    pub(super) fn new(x: f64, y: f64) -> V {
        V { x, y }
    }
    pub(super) fn dot(self, o: V) -> f64 {
        self.x * o.x + self.y * o.y
    }
    pub(super) fn cross(self, o: V) -> f64 {
        self.x * o.y - self.y * o.x
    }
    pub(super) fn add(self, o: V) -> V {
        V::new(self.x + o.x, self.y + o.y)
    }
    pub(super) fn sub(self, o: V) -> V {
        V::new(self.x - o.x, self.y - o.y)
    }
    pub(super) fn scale(self, k: f64) -> V {
        V::new(self.x * k, self.y * k)
    }
    pub(super) fn perp(self) -> V {
        V::new(-self.y, self.x)
    }
    pub(super) fn unit(self) -> V {
        let n = self.dot(self).sqrt();
        if n > 0.0 { self.scale(1.0 / n) } else { self }
    }
    pub(super) fn arr(self) -> [f64; 2] {
        [self.x, self.y]
    }
}

/// A line: a point on it and a unit direction.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Line {
    /// A point (the centroid of the points it was fitted to), mm.
    pub p: V,
    /// Unit direction.
    pub d: V,
}

impl Line {
    /// Signed perpendicular distance of `q` (positive to the left of `d`).
    pub(super) fn offset(&self, q: V) -> f64 {
        self.d.cross(q.sub(self.p))
    }
    pub(super) fn intersect(&self, o: &Line) -> Option<V> {
        let den = self.d.cross(o.d);
        if den.abs() < 1e-12 {
            return None;
        }
        let s = o.p.sub(self.p).cross(o.d) / den;
        Some(self.p.add(self.d.scale(s)))
    }
}

/// Total least-squares line through points (None for fewer than two or coincident
/// points).
pub(super) fn tls(points: &[V]) -> Option<Line> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let c = points
        .iter()
        .fold(V::default(), |a, &p| a.add(p))
        .scale(1.0 / n);
    let (mut a, mut b, mut cc) = (0.0, 0.0, 0.0);
    for p in points {
        let q = p.sub(c);
        a += q.x * q.x;
        b += q.x * q.y;
        cc += q.y * q.y;
    }
    if a + cc <= 0.0 {
        return None;
    }
    let th = 0.5 * (2.0 * b).atan2(a - cc);
    Some(Line {
        p: c,
        d: V::new(th.cos(), th.sin()),
    })
}

/// Which values survive Hampel's rule (module doc).
pub(super) fn inliers(v: &[f64], floor: f64) -> Vec<bool> {
    let Some(m) = median_of(v) else {
        return vec![];
    };
    let cut = (REJECT_SIGMA * robust_sigma(v, m)).max(floor);
    v.iter().map(|x| (x - m).abs() <= cut).collect()
}

/// Refits of [`robust_line`] at most: each drops the Hampel outliers of the residuals
/// of every point from the previous line and refits the rest, until the kept set
/// stops changing (two or three passes in practice).
const ROBUST_LINE_PASSES: usize = 8;

/// Robust TLS line: fitted, residual outliers dropped (Hampel), refitted, repeated
/// until the inliers settle. One refit was not enough: two contaminated roots 60 and
/// 90 um out of 25 (sweep frame 6) tilted the first line so that the second kept one
/// of them, and the other profile's minor diameter moved by 2-5 um per tooth.
pub(super) fn robust_line(points: &[V], floor: f64) -> Option<Line> {
    let mut l = tls(points)?;
    if points.len() < 3 {
        return Some(l);
    }
    let mut keep = vec![true; points.len()];
    for _ in 0..ROBUST_LINE_PASSES {
        let res: Vec<f64> = points.iter().map(|&p| l.offset(p)).collect();
        let next = inliers(&res, floor);
        if next == keep {
            break;
        }
        let kept: Vec<V> = points
            .iter()
            .zip(&next)
            .filter(|(_, k)| **k)
            .map(|(p, _)| *p)
            .collect();
        match tls(&kept) {
            Some(refit) => l = refit,
            None => break,
        }
        keep = next;
    }
    Some(l)
}

/// A parameter estimated over teeth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    /// The estimate (mm or deg).
    pub value: f64,
    /// Expanded uncertainty, k = 2, same unit; `None` when the spread is unknown
    /// (fewer than two values, or two points for a slope).
    pub uncertainty: Option<f64>,
    /// Values used.
    pub n: usize,
    /// Values rejected as outliers.
    pub rejected: usize,
}

/// Hampel-filtered mean of `v` with its k = 2 uncertainty (module doc).
pub fn robust_mean(v: &[f64], floor: f64) -> Option<Estimate> {
    let keep = inliers(v, floor);
    let kept: Vec<f64> = v
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(x, _)| *x)
        .collect();
    if kept.is_empty() {
        return None;
    }
    let n = kept.len();
    let mean = kept.iter().sum::<f64>() / n as f64;
    let uncertainty = (n >= 2).then(|| {
        let var = kept.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        2.0 * var.sqrt() / (n as f64).sqrt()
    });
    Some(Estimate {
        value: mean,
        uncertainty,
        n,
        rejected: v.len() - n,
    })
}

/// The mean of two estimates of one quantity (the "both ways" of a diameter).
pub(super) fn mean_of_two(a: Option<Estimate>, b: Option<Estimate>) -> Option<Estimate> {
    match (a, b) {
        (Some(a), Some(b)) => Some(Estimate {
            value: 0.5 * (a.value + b.value),
            uncertainty: a
                .uncertainty
                .zip(b.uncertainty)
                .map(|(x, y)| 0.5 * (x * x + y * y).sqrt()),
            n: a.n + b.n,
            rejected: a.rejected + b.rejected,
        }),
        (a, b) => a.or(b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robust_line_sheds_two_neighbouring_outliers() {
        // 25 roots on y = 0 with 0.3-2 um of scatter, two neighbouring contaminated
        // ones (dust on the root) 92 and 61 um out, anywhere along the profile, as on
        // sweep frame 6.
        for amp in [3e-4, 1e-3, 2e-3] {
            for i in 0..24 {
                let mut pts: Vec<V> = (0..25)
                    .map(|k| V::new(3.0 * f64::from(k), amp * (f64::from(k) * 1.7).sin()))
                    .collect();
                pts[i].y += 0.092;
                pts[i + 1].y += 0.061;
                let l = robust_line(&pts, FLOOR_MM).unwrap();
                for x in [0.0, 72.0] {
                    let off = l.offset(V::new(x, 0.0)).abs();
                    assert!(
                        off < 2.0 * amp,
                        "scatter {amp}, outliers at {i}: line {:.2} um off at x = {x}",
                        off * 1e3
                    );
                }
            }
        }
    }

    #[test]
    fn hampel_rejects_a_particle_and_keeps_the_rest() {
        let mut v = vec![26.9, 26.9001, 26.8999, 26.9002, 26.8998, 26.9];
        v.push(27.2);
        let e = robust_mean(&v, FLOOR_MM).unwrap();
        assert_eq!(e.rejected, 1);
        assert!((e.value - 26.9).abs() < 1e-6);
        assert!(e.uncertainty.unwrap() < 2e-4);
    }

    #[test]
    fn tls_is_orientation_free() {
        let pts: Vec<V> = (0..5).map(|i| V::new(1.0, i as f64)).collect();
        let l = tls(&pts).unwrap();
        assert!(l.d.x.abs() < 1e-12);
        assert!(l.offset(V::new(3.0, 7.0)).abs() - 2.0 < 1e-12);
    }
}
