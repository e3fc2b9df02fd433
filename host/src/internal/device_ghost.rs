//! The mirror's ghost taken off the device's column centroids. The device sends
//! points, not pixels, so the ghost cannot be subtracted from the image as
//! [`super::ghost`] does for Steger; instead each centroid is corrected by the pull the
//! rig's ghost model ([`GhostModel`], from the calibration) predicts for it:
//!
//! ```text
//! device points (column x, centroid row y, peak)
//!   ─► image tangents from the neighbouring columns' points
//!   ─► real points ─► the ghost's centre line through the rig (ghost::ghost_curve, the
//!      model's offset) ─► distance of every pixel to it
//!   ─► per point, the column's profile modelled: b + A m(j - y0) + a q(j)
//!   ─► the firmware's rule on it (the run above the threshold, weights (g - T)²)
//!   ─► y0 such that the modelled centroid is the measured one: the corrected row
//! ```
//!
//! The model of column `x` (rows `j`, grey levels), as the stripe is drawn: `b` the
//! background, `m(j - y0) = exp(-(j - y0)² / (2 s²))` the stripe with `s` its sigma
//! across the line over the cosine of the line's slope in the image (the distance to a
//! straight line along a column), `A` its peak (from the point's brightest pixel, less
//! the ghost there), and `q(j) = exp(-d(x, j)² / (2 sg²))` the ghost with `d` the
//! pixel's distance to the ghost's centre line and `a`, `sg` the model's peak and sigma.
//! `T` is the device's threshold. The firmware's own centroid of the stripe alone is
//! within 0.006 px of `y0` (`threadcam_firmware::stripe`), so solving through the same
//! rule removes the ghost's pull and that sampling bias together.
//!
//! On the sweep's speckle-free frames the device's tooth height was 6.5 um short on
//! average (BENCHMARKS.md, "Internal-thread accuracy sweep"), all of it the ghost: the
//! same frames rendered without one are within 0.4 um.

use super::ghost::{GhostModel, distance_field, faced, ghost_curve};
use super::reconstruct::Reconstructor;
use super::steger::StripeCentre;
use std::collections::HashMap;
use threadcam_protocol::StripePoint;
use threadcam_protocol::config::StripeParams;

/// A point's neighbour in the next column counts for its tangent if its row is this
/// near (px): the stripe's slope on this rig stays within a few px per column where
/// the device finds runs (a steeper stripe makes runs longer than `max_width`).
pub const NEIGHBOUR_ROWS_PX: f64 = 3.0;

/// The column's model extends this many of the stripe's column sigmas either side of
/// the point (the run ends within 2.2 of them for a threshold above a tenth of the
/// peak), plus [`WINDOW_MARGIN_PX`].
const WINDOW_SIGMAS: f64 = 4.0;

/// ... plus this many px.
const WINDOW_MARGIN_PX: f64 = 2.0;

/// A ghost fainter than this (grey levels) within the window pulls by less than the
/// rounding to grey levels does: the point is left as it is.
const MIN_GHOST_LEVEL: f64 = 0.05;

/// Fixed-point iterations on `y0`; each divides the error by about 20 (the centroid
/// moves with `y0` at a slope near 1).
const ITERATIONS: usize = 8;

/// What the correction did to one frame's points.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GhostCorrection {
    /// The model used (the rig's).
    pub model: GhostModel,
    /// Points moved (the rest had no ghost near, no neighbour for a tangent, or no
    /// real point).
    pub corrected: usize,
    /// Mean absolute move, px.
    pub mean_shift_px: f64,
    /// Largest absolute move, px.
    pub max_shift_px: f64,
}

/// The device's points (frame pixels), each row corrected for the ghost of `model`
/// where it reaches the point's run; with what was done. `size` is the frame's
/// (width, height), px.
pub fn correct_centroids(
    points: &[StripePoint],
    rec: &Reconstructor,
    params: &StripeParams,
    model: &GhostModel,
    size: (u32, u32),
) -> (Vec<(f64, f64)>, GhostCorrection) {
    let mut px: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (f64::from(p.x), f64::from(p.y_q8) / 256.0))
        .collect();
    let mut summary = GhostCorrection {
        model: *model,
        corrected: 0,
        mean_shift_px: 0.0,
        max_shift_px: 0.0,
    };
    let (w, h) = size;
    if w == 0 || h == 0 || points.is_empty() {
        return (px, summary);
    }
    let slopes = slopes(&px);
    let centres: Vec<StripeCentre> = px
        .iter()
        .zip(&slopes)
        .filter_map(|(&(x, y), s)| {
            let s = (*s)?;
            let n = s.hypot(1.0);
            // Normal (t_y, -t_x): the ghost module takes the tangent as (-n_y, n_x).
            Some(StripeCentre {
                x,
                y,
                normal: [s / n, -1.0 / n],
                strength: 0.0,
            })
        })
        .collect();
    let seen = faced(rec, &centres);
    let reach = WINDOW_SIGMAS * model.sigma_px + 1.0;
    let field = distance_field(w, h, &ghost_curve(rec, &seen, model.offset_mm), reach);
    let threshold = f64::from(params.threshold);
    let mut total = 0.0;
    for ((p, xy), slope) in points.iter().zip(px.iter_mut()).zip(&slopes) {
        let Some(s) = *slope else { continue };
        let column = Column::new(&field, (w, h), xy.0, xy.1, s, model);
        let Some(y0) = column.solve(xy.1, f64::from(p.peak), threshold) else {
            continue;
        };
        let shift = (y0 - xy.1).abs();
        xy.1 = y0;
        summary.corrected += 1;
        total += shift;
        summary.max_shift_px = summary.max_shift_px.max(shift);
    }
    if summary.corrected > 0 {
        summary.mean_shift_px = total / summary.corrected as f64;
    }
    (px, summary)
}

/// Each point's image slope `dy/dx` from its neighbours in the adjacent columns
/// (central difference, or one-sided at a run of columns' end); `None` without one.
fn slopes(px: &[(f64, f64)]) -> Vec<Option<f64>> {
    let mut by_column: HashMap<i64, Vec<f64>> = HashMap::new();
    for &(x, y) in px {
        by_column.entry(x.round() as i64).or_default().push(y);
    }
    let nearest = |x: i64, y: f64| -> Option<f64> {
        by_column
            .get(&x)?
            .iter()
            .copied()
            .filter(|v| (v - y).abs() <= NEIGHBOUR_ROWS_PX)
            .min_by(|a, b| (a - y).abs().total_cmp(&(b - y).abs()))
    };
    px.iter()
        .map(|&(x, y)| {
            let c = x.round() as i64;
            match (nearest(c - 1, y), nearest(c + 1, y)) {
                (Some(a), Some(b)) => Some(0.5 * (b - a)),
                (Some(a), None) => Some(y - a),
                (None, Some(b)) => Some(b - y),
                (None, None) => None,
            }
        })
        .collect()
}

/// One column's modelled profile around a point.
struct Column {
    /// First row of the window.
    j0: i64,
    /// The ghost's level `a q(j)` over the window's rows, grey levels.
    ghost: Vec<f64>,
    /// The stripe's sigma along the column, px.
    sigma: f64,
    background: f64,
}

impl Column {
    fn new(
        field: &[f32],
        (w, h): (u32, u32),
        x: f64,
        y: f64,
        slope: f64,
        model: &GhostModel,
    ) -> Column {
        let sigma = model.stripe_sigma_px * slope.hypot(1.0);
        let half = WINDOW_SIGMAS * sigma + WINDOW_MARGIN_PX;
        let j0 = ((y - half).floor() as i64).max(0);
        let j1 = ((y + half).ceil() as i64).min(i64::from(h) - 1);
        let xi = x.round() as i64;
        let ghost = if (0..i64::from(w)).contains(&xi) {
            (j0..=j1)
                .map(|j| {
                    let d2 = f64::from(field[j as usize * w as usize + xi as usize]);
                    if d2.is_finite() {
                        model.peak * (-d2 / (2.0 * model.sigma_px * model.sigma_px)).exp()
                    } else {
                        0.0
                    }
                })
                .collect()
        } else {
            vec![]
        };
        Column {
            j0,
            ghost,
            sigma,
            background: model.background,
        }
    }

    /// `y0` whose modelled centroid (with the ghost) is the measured `y`; `None` when
    /// no ghost reaches the window or the model has no run there.
    fn solve(&self, y: f64, peak: f64, threshold: f64) -> Option<f64> {
        if self.ghost.iter().all(|&g| g < MIN_GHOST_LEVEL) {
            return None;
        }
        let mut y0 = y;
        for _ in 0..ITERATIONS {
            let c = self.centroid(y0, peak, threshold)?;
            let step = y - c;
            y0 += step;
            if step.abs() < 1e-5 {
                break;
            }
        }
        // The solution stays within the run it was measured in.
        ((y0 - y).abs() < self.sigma).then_some(y0)
    }

    /// The firmware's centroid of the modelled column for a stripe centred at `y0`
    /// whose brightest pixel reads `peak`: the run above `threshold` through the row
    /// nearest `y0`, weights `(g - threshold)²`.
    fn centroid(&self, y0: f64, peak: f64, threshold: f64) -> Option<f64> {
        let n = self.ghost.len() as i64;
        let k = (y0.round() as i64 - self.j0).clamp(0, n - 1);
        let m = |j: i64| {
            let d = (self.j0 + j) as f64 - y0;
            (-d * d / (2.0 * self.sigma * self.sigma)).exp()
        };
        let amplitude = (peak - self.background - self.ghost[k as usize]) / m(k);
        let grey = |j: i64| self.background + amplitude * m(j) + self.ghost[j as usize];
        if !(grey(k) > threshold) {
            return None;
        }
        let (mut lo, mut hi) = (k, k);
        while lo > 0 && grey(lo - 1) > threshold {
            lo -= 1;
        }
        while hi < n - 1 && grey(hi + 1) > threshold {
            hi += 1;
        }
        // A run reaching the window's edge is not modelled whole.
        if lo == 0 || hi == n - 1 {
            return None;
        }
        let (mut sw, mut swj) = (0.0, 0.0);
        for j in lo..=hi {
            let wgt = (grey(j) - threshold).powi(2);
            sw += wgt;
            swj += wgt * (self.j0 + j) as f64;
        }
        (sw > 0.0).then(|| swj / sw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(peak: f64) -> GhostModel {
        GhostModel {
            offset_mm: 1.0,
            peak,
            sigma_px: 3.0,
            background: 6.0,
            stripe_sigma_px: 1.5,
        }
    }

    /// A column with the ghost `offset` rows below the stripe, the stripe at `y0`.
    fn column(y0: f64, offset: f64, g: &GhostModel) -> (Column, f64) {
        let j0 = (y0 - 12.0).floor() as i64;
        let ghost: Vec<f64> = (0..25)
            .map(|k| {
                let d = (j0 + k) as f64 - (y0 + offset);
                g.peak * (-d * d / (2.0 * g.sigma_px * g.sigma_px)).exp()
            })
            .collect();
        let col = Column {
            j0,
            ghost,
            sigma: g.stripe_sigma_px,
            background: g.background,
        };
        // The brightest pixel as the device reads it.
        let peak = (j0..j0 + 25)
            .map(|j| {
                let d = j as f64 - y0;
                let k = (j - j0) as usize;
                g.background + 200.0 * (-d * d / (2.0 * 2.25)).exp() + col.ghost[k]
            })
            .fold(f64::MIN, f64::max);
        (col, peak)
    }

    /// The firmware's rule on the exact column (f64), as the device would compute it.
    fn measured(col: &Column, y0: f64, threshold: f64) -> f64 {
        let grey = |k: usize| {
            let d = (col.j0 + k as i64) as f64 - y0;
            col.background + 200.0 * (-d * d / (2.0 * 2.25)).exp() + col.ghost[k]
        };
        let (mut sw, mut swj) = (0.0, 0.0);
        for k in 0..col.ghost.len() {
            let g = grey(k);
            if g > threshold {
                sw += (g - threshold).powi(2);
                swj += (g - threshold).powi(2) * (col.j0 + k as i64) as f64;
            }
        }
        swj / sw
    }

    #[test]
    fn the_pull_of_a_modelled_ghost_is_undone() {
        let g = model(16.0);
        for y0 in [100.0, 100.25, 100.5, 100.8] {
            for offset in [-3.0, -1.0, 0.5, 1.0, 2.0, 4.0] {
                let (col, peak) = column(y0, offset, &g);
                let y = measured(&col, y0, 40.0);
                let fixed = col.solve(y, peak, 40.0).unwrap();
                // The pull is up to 0.1 px; what is left is a small fraction of it.
                assert!(
                    (fixed - y0).abs() < 2e-3,
                    "y0 {y0}, offset {offset}: measured {y:.4}, corrected {fixed:.4}"
                );
                assert!((y - y0).abs() > 5.0 * (fixed - y0).abs() || (y - y0).abs() < 2e-3);
            }
        }
    }

    #[test]
    fn no_ghost_in_reach_leaves_the_point() {
        let g = model(16.0);
        let col = Column {
            j0: 90,
            ghost: vec![0.0; 21],
            sigma: 1.5,
            background: 6.0,
        };
        assert_eq!(col.solve(100.3, 206.0, 40.0), None);
        // A window without a run above the threshold gives nothing either.
        let (col, _) = column(100.0, 1.0, &g);
        assert_eq!(col.solve(100.0, 30.0, 40.0), None);
    }

    #[test]
    fn slopes_come_from_the_neighbouring_columns() {
        let px = [
            (10.0, 5.0),
            (11.0, 5.5),
            (12.0, 6.0),
            (13.0, 20.0),
            (30.0, 1.0),
        ];
        let s = slopes(&px);
        assert_eq!(s[0], Some(0.5));
        assert_eq!(s[1], Some(0.5));
        assert_eq!(s[2], Some(0.5));
        // Too far in row from its neighbour, and alone: no slope.
        assert_eq!(s[3], None);
        assert_eq!(s[4], None);
    }
}
