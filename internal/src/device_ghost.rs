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
//! `A` is set so that the modelled column's brightest pixel reads the point's `peak`;
//! the modelled levels are clipped at 255 as the pixels are. For a saturated point
//! (peak 255, on a bright speckle) that `A` is a lower bound, so its correction can
//! overshoot by the ratio of the true amplitude to it. `T` is the device's threshold.
//! Solving through the firmware's rule takes off the ghost's pull; what the rule does
//! to the stripe alone is left (at most 0.006 px on pixel-integrated stripes,
//! `threadcam_firmware::vision::stripe`), as is the pull at a point whose window the ghost
//! does not reach.
//!
//! On the sweep's speckle-free frames the device's tooth height was 6.5 um short on
//! average, all of it the ghost: the same frames rendered without one gave 0.36 um
//! p95, -0.10 um mean; corrected, 0.39 um p95 and -0.14 um mean with distances in mm
//! (BENCHMARKS.md, "Internal-thread accuracy sweep").

use super::ghost::{Centre, distance_field, faced, ghost_curve};
use super::reconstruct::Reconstructor;
use super::rig::GhostModel;
use std::collections::HashMap;
use threadcam_protocol::StripePoint;
use threadcam_protocol::config::StripeParams;

/// A device point as a frame pixel `(column, row)`: the row from 1/256 px.
pub fn stripe_pixel(p: &StripePoint) -> (f64, f64) {
    (f64::from(p.x), f64::from(p.y_q8) / 256.0)
}

/// A point's neighbour in the next column counts for its tangent if its row is this
/// near (px): the stripe's slope on this rig stays within a few px per column where
/// the device finds runs (a steeper stripe makes runs longer than `max_width`).
pub const NEIGHBOUR_ROWS_PX: f64 = 3.0;

/// The column's model extends this many of the stripe's column sigmas either side of
/// the point (the run ends within 2.2 of them for a threshold above a tenth of the
/// peak), plus [`WINDOW_MARGIN_PX`].
const WINDOW_SIGMAS: f64 = 4.0;

/// The ghost's distance field reaches this many of its sigmas (beyond, its level is
/// below 0.04 % of its peak).
const GHOST_REACH_SIGMAS: f64 = 4.0;

/// ... plus this many px.
const WINDOW_MARGIN_PX: f64 = 2.0;

/// A ghost fainter than this (grey levels) within the window pulls by less than the
/// rounding to grey levels does: the point is left as it is.
const MIN_GHOST_LEVEL: f64 = 0.05;

/// Fixed-point iterations on `y0`; each divides the error by about 20 (the centroid
/// moves with `y0` at a slope near 1) ...
const ITERATIONS: usize = 8;

/// ... and the last step must be below this (px), else the point is left as it is
/// (the modelled run changed under the iteration).
const CONVERGED_PX: f64 = 1e-4;

/// Largest frame (px) the correction takes: the device's widest row (5480 px) by as
/// many rows; its distance field is 4 bytes a pixel.
pub const MAX_FRAME_PIXELS: usize = 5480 * 5480;

/// The sensor's brightest level: the modelled profile is clipped there, as the
/// pixels are.
const FULL_SCALE: f64 = 255.0;

/// What the correction did to one frame's points.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GhostCorrection {
    /// The model used (the rig's).
    pub model: GhostModel,
    /// Points moved (the rest: no ghost within their window, no neighbour for a
    /// tangent, or no converged solve).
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
    let mut px: Vec<(f64, f64)> = points.iter().map(stripe_pixel).collect();
    let mut summary = GhostCorrection {
        model: *model,
        corrected: 0,
        mean_shift_px: 0.0,
        max_shift_px: 0.0,
    };
    let (w, h) = size;
    // A frame size from the wire beyond any sensor's would make the field's allocation
    // absurd: nothing is corrected then.
    if w == 0 || h == 0 || points.is_empty() || w as usize * h as usize > MAX_FRAME_PIXELS {
        return (px, summary);
    }
    let slopes = slopes(&px);
    let centres: Vec<Centre> = px
        .iter()
        .zip(&slopes)
        .filter_map(|(&(x, y), s)| {
            let s = (*s)?;
            let n = s.hypot(1.0);
            Some(Centre {
                at: [x, y],
                tangent: [1.0 / n, s / n],
            })
        })
        .collect();
    let seen = faced(rec, &centres);
    let reach = GHOST_REACH_SIGMAS * model.sigma_px + 1.0;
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
            if step.abs() < CONVERGED_PX {
                // The solution stays within the run it was measured in.
                return ((y0 - y).abs() < self.sigma).then_some(y0);
            }
        }
        None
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
        // The amplitude that makes the brightest of the rows next to y0 read `peak`
        // (the ghost can move the brightest pixel to a neighbour).
        let amplitude = (k - 1..=k + 1)
            .filter(|j| (0..n).contains(j))
            .map(|j| (peak - self.background - self.ghost[j as usize]) / m(j))
            .fold(f64::INFINITY, f64::min);
        let grey =
            |j: i64| (self.background + amplitude * m(j) + self.ghost[j as usize]).min(FULL_SCALE);
        // (Not `<=`: a NaN level must refuse too.)
        if grey(k).partial_cmp(&threshold) != Some(std::cmp::Ordering::Greater) {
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

    /// The firmware's own extractor on a rendered frame (point-sampled Gaussians of
    /// the distance to each line, as the simulator draws them, rounded to grey
    /// levels): an inclined stripe and its ghost `offset` px below it. The corrected
    /// rows are on the stripe's line; the device's are pulled.
    #[test]
    fn the_firmware_s_centroids_are_corrected_onto_the_line() {
        let g = model(16.0);
        let (w, h) = (64u32, 60u32);
        let slope: f64 = 0.12;
        let cos = 1.0 / slope.hypot(1.0);
        for offset in [0.8, 1.5, 3.0, -2.0] {
            let line = |x: f64| 28.3 + slope * x;
            let ghost_line = |x: f64| 28.3 + offset + slope * x;
            let mut field = vec![f32::INFINITY; (w * h) as usize];
            let mut img = vec![0u8; (w * h) as usize];
            for j in 0..h {
                for x in 0..w {
                    let (xf, jf) = (f64::from(x), f64::from(j));
                    let d = (jf - line(xf)) * cos;
                    let dg = (jf - ghost_line(xf)) * cos;
                    let i = (j * w + x) as usize;
                    field[i] = (dg * dg) as f32;
                    let v = g.background
                        + 200.0 * (-d * d / (2.0 * g.stripe_sigma_px.powi(2))).exp()
                        + g.peak * (-dg * dg / (2.0 * g.sigma_px.powi(2))).exp();
                    img[i] = v.round().clamp(0.0, 255.0) as u8;
                }
            }
            let params = StripeParams::default();
            let mut st: Box<threadcam_firmware::vision::stripe::StripeStage<64>> = Box::default();
            let roi = threadcam_protocol::Roi {
                x: 0,
                y: 0,
                width: w as u16,
                height: h as u16,
            };
            st.begin(&params, roi).unwrap();
            for (y, row) in img.chunks(w as usize).enumerate() {
                st.push_row(y as u16, row);
            }
            st.finish();
            let (mut before, mut after, mut n) = (0.0f64, 0.0f64, 0);
            for p in st.points() {
                let (x, y) = stripe_pixel(p);
                let col = Column::new(&field, (w, h), x, y, slope, &g);
                let fixed = col
                    .solve(y, f64::from(p.peak), f64::from(params.threshold))
                    .expect("a ghost in reach: corrected");
                before = before.max((y - line(x)).abs());
                after = after.max((fixed - line(x)).abs());
                n += 1;
            }
            eprintln!("offset {offset} px: worst {before:.4} -> {after:.4} px over {n} columns");
            assert!(n > 60, "{n} points");
            // Grey-level rounding leaves a few thousandths of a px.
            assert!(
                after < 0.01,
                "offset {offset}: {before:.4} -> {after:.4} px"
            );
            assert!(
                before > 4.0 * after,
                "offset {offset}: {before:.4} -> {after:.4} px"
            );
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
