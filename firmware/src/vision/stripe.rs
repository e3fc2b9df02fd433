//! Streaming sub-pixel laser-stripe centres (issue 7 item 2; seed 001 sec. 5: "local
//! threshold extraction \[30\] and Steger algorithm \[31\]"), fixed point, one row at a
//! time, no frame buffer.
//!
//! ```text
//! row y ─► per column c: g > threshold?  yes: run of c grows, w = (g - threshold)²,
//!                                             Σw += w, Σw·(y - start) += …, peak = max
//!                                        no:  run of c ends ─► gates (peak, width,
//!                                             ROI border) ─► StripePoint { x: c,
//!                                             y_q8 = 256 start + round(256 Σw·dy / Σw) }
//! ```
//!
//! # Method, and why it is equivalent to Steger's along the column
//!
//! The stripes of the internal-thread rig run across the image (along the thread
//! axis), so every column crosses each stripe once. For a straight stripe of any
//! inclination below 90 deg, the grey profile along a column is the stripe's cross
//! profile stretched by `1 / cos(inclination)` and centred on the stripe's centre
//! line: it is symmetric about the crossing, so its centroid is the crossing point,
//! the same point Steger's method finds along the normal (the line is the same line;
//! only the sampling direction differs). Steger's Gaussian-derivative fit smooths
//! over about the same support as the run; the centroid needs no 2D window, only
//! two sums and a few bytes per column, which is what makes it streamable in
//! `12 W` bytes.
//!
//! The weights are `(g - threshold)²`, not `g`: they fall continuously (and with a
//! continuous slope) to zero at the run's ends, so a tail pixel that crosses the
//! threshold (noise, sub-pixel phase) adds or removes almost nothing, and they
//! weight the core of the profile, where the samples are least sensitive to the
//! pixel grid. Measured on pixel-integrated Gaussian stripes (sigma 1-2 px, peak
//! 200, threshold 20-40, grey levels rounded) over all sub-pixel phases, the worst
//! sampling bias of the centroid is 0.006 px with squared weights, 0.033 px with
//! linear weights `g - threshold`, and up to `threshold / Σg` px more for a plain
//! thresholded centroid (unit test: under 0.01 px, any inclination).
//!
//! A run that touches the top or bottom of the ROI is cut and its centroid biased:
//! it is dropped. Runs shorter than `min_width`, longer than `max_width` (a
//! reflection or a blob, not a stripe) or dimmer than `min_peak` (the ghost of a
//! back-silvered mirror, stray light) are dropped too, each counted.
//!
//! # Fixed point and limits
//!
//! A run accumulates at most [`MAX_STRIPE_RUN`] rows: `Σw <= 255² * 64` and
//! `Σw·dy <= 255² * 64 * 63` (2.6e8) fit `u32`; `256 Σw·dy` is formed in `u64` for the
//! one division per point. A longer run is only counted (rejected as wide). Every
//! operation is integer; the result is the exact rounding (half up) of the real
//! centroid to 1/256 px, so x86 and the MCU agree bit for bit.
//!
//! # Memory
//!
//! `12 W` bytes of column state (`u32 + u32 + u16 + u8 + u8`) plus
//! [`MAX_STRIPE_POINTS`] points of 8 bytes: 124 KiB at `W = 5480`, shared with the
//! silhouette pipeline (the device holds one or the other, [`crate::engine`]).

use threadcam_protocol::config::{MAX_STRIPE_RUN, StripeParams};
use threadcam_protocol::features::MAX_STRIPE_POINTS;
use threadcam_protocol::{Roi, StripePoint, StripeSummary};

/// The streaming stripe extractor for rows up to `W` pixels wide.
pub struct StripeStage<const W: usize> {
    /// `Σ w (y - start)` of the open run per column.
    sum_wy: [u32; W],
    /// `Σ w` of the open run per column.
    sum_w: [u32; W],
    /// First row of the open run per column.
    start: [u16; W],
    /// Brightest level of the open run per column.
    peak: [u8; W],
    /// Length of the open run per column (0: no run; above [`MAX_STRIPE_RUN`]:
    /// too long, no longer accumulated).
    len: [u8; W],
    /// Points found; `points[..n_points]` are valid. A plain array, not a
    /// `heapless::Vec`: an all-zero value is built with a `memset`, where the
    /// `MaybeUninit` buffer of a `Vec` became a 60 KiB constant in flash, copied in
    /// on every switch to stripe mode.
    points: [StripePoint; MAX_STRIPE_POINTS],
    n_points: usize,
    summary: StripeSummary,
    params: StripeParams,
    roi: Roi,
    active: bool,
}

impl<const W: usize> Default for StripeStage<W> {
    fn default() -> Self {
        Self::new()
    }
}

/// Why a frame cannot be processed in stripe mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StripeError {
    /// The ROI is wider than the extractor's row capacity, or empty.
    RoiWidth {
        /// ROI width, px.
        width: u16,
        /// Capacity, px.
        max: u16,
    },
}

impl<const W: usize> StripeStage<W> {
    /// Static RAM of the extractor, bytes, on this target.
    pub const RAM_BYTES: usize = core::mem::size_of::<Self>();

    /// An idle extractor, all zero bits (a `static` lands in `.bss`).
    pub const fn new() -> Self {
        StripeStage {
            sum_wy: [0; W],
            sum_w: [0; W],
            start: [0; W],
            peak: [0; W],
            len: [0; W],
            points: [StripePoint {
                x: 0,
                y_q8: 0,
                peak: 0,
                width: 0,
            }; MAX_STRIPE_POINTS],
            n_points: 0,
            summary: StripeSummary::ZERO,
            params: StripeParams {
                threshold: 0,
                min_peak: 0,
                min_width: 0,
                max_width: 0,
            },
            roi: Roi {
                x: 0,
                y: 0,
                width: 0,
                height: 0,
            },
            active: false,
        }
    }

    /// Starts a frame of `roi` (frame coordinates).
    pub fn begin(&mut self, params: &StripeParams, roi: Roi) -> Result<(), StripeError> {
        self.active = false;
        self.n_points = 0;
        self.summary = StripeSummary::ZERO;
        let w = usize::from(roi.width);
        if w == 0 || w > W || roi.height == 0 {
            return Err(StripeError::RoiWidth {
                width: roi.width,
                max: u16::try_from(W).unwrap_or(u16::MAX),
            });
        }
        self.len.fill(0);
        self.params = *params;
        self.roi = roi;
        self.active = true;
        Ok(())
    }

    /// Takes frame row `y` (the whole frame row; the ROI is cut out here). Rows
    /// outside the ROI, and rows after the ROI's last, are ignored.
    pub fn push_row(&mut self, y: u16, row: &[u8]) {
        let r = self.roi;
        let Some(roi_row) = r.row_of(y, row).filter(|_| self.active) else {
            return;
        };
        let thr = self.params.threshold;
        let cols = self
            .len
            .iter_mut()
            .zip(self.sum_w.iter_mut())
            .zip(self.sum_wy.iter_mut())
            .zip(self.start.iter_mut())
            .zip(self.peak.iter_mut());
        for (c, (&g, ((((len, sw), swy), start), peak))) in roi_row.iter().zip(cols).enumerate() {
            if g > thr {
                let w = g - thr;
                if *len == 0 {
                    *start = y;
                    *sw = 0;
                    *swy = 0;
                    *peak = 0;
                }
                if *len < MAX_STRIPE_RUN {
                    let dy = y.saturating_sub(*start);
                    // <= 255², and Σ over 64 rows stays far below u32::MAX.
                    let w = u32::from(w) * u32::from(w);
                    *sw = sw.saturating_add(w);
                    *swy = swy.saturating_add(w * u32::from(dy));
                    *peak = (*peak).max(g);
                }
                *len = len.saturating_add(1);
            } else if *len != 0 {
                let run = Run {
                    col: c,
                    start: *start,
                    len: *len,
                    sum_w: *sw,
                    sum_wy: *swy,
                    peak: *peak,
                };
                *len = 0;
                close(
                    run,
                    r,
                    &self.params,
                    false,
                    &mut Points {
                        buf: &mut self.points,
                        len: &mut self.n_points,
                    },
                    &mut self.summary,
                );
            }
        }
    }

    /// Ends the frame: runs still open at the ROI's last row are cut by the border
    /// and dropped. Returns the frame's summary.
    pub fn finish(&mut self) -> StripeSummary {
        if self.active {
            let w = usize::from(self.roi.width).min(W);
            let cols = self
                .len
                .iter_mut()
                .zip(self.sum_w.iter())
                .zip(self.sum_wy.iter())
                .zip(self.start.iter())
                .zip(self.peak.iter())
                .take(w)
                .enumerate();
            for (c, ((((len, sw), swy), start), peak)) in cols {
                if *len != 0 {
                    let run = Run {
                        col: c,
                        start: *start,
                        len: *len,
                        sum_w: *sw,
                        sum_wy: *swy,
                        peak: *peak,
                    };
                    *len = 0;
                    close(
                        run,
                        self.roi,
                        &self.params,
                        true,
                        &mut Points {
                            buf: &mut self.points,
                            len: &mut self.n_points,
                        },
                        &mut self.summary,
                    );
                }
            }
        }
        self.active = false;
        self.summary.points = u16::try_from(self.n_points).unwrap_or(u16::MAX);
        self.summary
    }

    /// The points of the last finished frame, in the order found (by the row where
    /// each run ended, then by column).
    pub fn points(&self) -> &[StripePoint] {
        self.points.get(..self.n_points).unwrap_or(&[])
    }

    /// The summary of the last finished frame.
    pub fn summary(&self) -> StripeSummary {
        self.summary
    }
}

/// A finished run of one column.
struct Run {
    col: usize,
    start: u16,
    len: u8,
    sum_w: u32,
    sum_wy: u32,
    peak: u8,
}

/// The point buffer and its fill level.
struct Points<'a> {
    buf: &'a mut [StripePoint; MAX_STRIPE_POINTS],
    len: &'a mut usize,
}

impl Points<'_> {
    fn push(&mut self, p: StripePoint) -> Result<(), ()> {
        let slot = self.buf.get_mut(*self.len).ok_or(())?;
        *slot = p;
        *self.len = self.len.saturating_add(1);
        Ok(())
    }
}

/// Gates a finished run and turns it into a point.
fn close(
    run: Run,
    roi: Roi,
    params: &StripeParams,
    at_bottom: bool,
    points: &mut Points<'_>,
    summary: &mut StripeSummary,
) {
    summary.runs = summary.runs.saturating_add(1);
    let reject = |c: &mut u32| *c = c.saturating_add(1);
    if at_bottom || run.start == roi.y {
        return reject(&mut summary.rejected_border);
    }
    if run.len > params.max_width || run.len > MAX_STRIPE_RUN {
        return reject(&mut summary.rejected_wide);
    }
    if run.len < params.min_width {
        return reject(&mut summary.rejected_narrow);
    }
    if run.peak < params.min_peak {
        return reject(&mut summary.rejected_dim);
    }
    // Σw >= 1: every pixel of a run is above the threshold. The quotient is below
    // 256 * 64 (a centroid within the run).
    let sw = u64::from(run.sum_w.max(1));
    let frac = (u64::from(run.sum_wy) * 256 + sw / 2) / sw;
    let point = StripePoint {
        x: roi
            .x
            .saturating_add(u16::try_from(run.col).unwrap_or(u16::MAX)),
        y_q8: (u32::from(run.start) << 8).saturating_add(u32::try_from(frac).unwrap_or(0)),
        peak: run.peak,
        width: run.len,
    };
    if points.push(point).is_err() {
        reject(&mut summary.dropped);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    const W: usize = 256;

    fn params() -> StripeParams {
        StripeParams {
            threshold: 20,
            min_peak: 60,
            min_width: 2,
            max_width: 32,
        }
    }

    fn roi(w: u16, h: u16) -> Roi {
        Roi {
            x: 0,
            y: 0,
            width: w,
            height: h,
        }
    }

    /// Runs a frame given as a function of (x, y).
    fn run(
        stage: &mut StripeStage<W>,
        p: &StripeParams,
        r: Roi,
        frame_w: usize,
        frame_h: usize,
        f: impl Fn(usize, usize) -> u8,
    ) -> (StripeSummary, Vec<StripePoint>) {
        stage.begin(p, r).unwrap();
        let mut row = std::vec![0u8; frame_w];
        for y in 0..frame_h {
            for (x, px) in row.iter_mut().enumerate() {
                *px = f(x, y);
            }
            stage.push_row(y as u16, &row);
        }
        let s = stage.finish();
        (s, stage.points().to_vec())
    }

    /// A Gaussian stripe of peak `a` over `bg`, sigma `s` px across the line
    /// `y = y0 + k x`, integrated over each pixel's area (what a sensor sees).
    fn stripe(x: usize, y: usize, y0: f64, k: f64, s: f64, a: f64, bg: f64) -> u8 {
        let n = 4;
        let mut acc = 0.0;
        let cos = 1.0 / (1.0 + k * k).sqrt();
        for i in 0..n {
            for j in 0..n {
                let xs = x as f64 + (i as f64 + 0.5) / n as f64 - 0.5;
                let ys = y as f64 + (j as f64 + 0.5) / n as f64 - 0.5;
                let d = (ys - y0 - k * xs) * cos;
                acc += (-d * d / (2.0 * s * s)).exp();
            }
        }
        (bg + a * acc / (n * n) as f64).round().clamp(0.0, 255.0) as u8
    }

    #[test]
    fn centres_of_inclined_stripes_are_within_a_hundredth_of_a_pixel() {
        let mut st: Box<StripeStage<W>> = Box::default();
        let p = params();
        let mut worst: f64 = 0.0;
        for (i, &k) in [0.0, 0.1, 0.35, -0.5, 0.8, 1.2].iter().enumerate() {
            for s in [1.0, 1.44, 2.0] {
                let y0 = 150.0 + 0.137 * i as f64 + s;
                let (sum, pts) = run(&mut st, &p, roi(100, 300), 100, 300, |x, y| {
                    stripe(x, y, y0, k, s, 200.0, 5.0)
                });
                assert_eq!(usize::from(sum.points), pts.len());
                assert_eq!(pts.len(), 100, "k {k} s {s}: {sum:?}");
                for pt in &pts {
                    let truth = y0 + k * f64::from(pt.x);
                    let got = f64::from(pt.y_q8) / 256.0;
                    worst = worst.max((got - truth).abs());
                }
            }
        }
        assert!(worst < 0.01, "worst centre error {worst} px");
    }

    #[test]
    fn the_fixed_point_centre_is_the_rounded_real_centroid() {
        let mut st: Box<StripeStage<W>> = Box::default();
        let p = params();
        let f = |x: usize, y: usize| stripe(x, y, 30.3 + 0.01 * x as f64, 0.4, 1.6, 180.0, 8.0);
        let (_, pts) = run(&mut st, &p, roi(100, 90), 100, 90, f);
        assert!(pts.len() > 90);
        for pt in &pts {
            let (mut sw, mut swy) = (0.0, 0.0);
            for y in 0..90 {
                let g = f(usize::from(pt.x), y);
                if g > p.threshold {
                    let w = f64::from(g - p.threshold).powi(2);
                    sw += w;
                    swy += w * y as f64;
                }
            }
            let exact = swy / sw * 256.0;
            assert!(
                (f64::from(pt.y_q8) - exact).abs() <= 0.5 + 1e-9,
                "{pt:?} vs {exact}"
            );
        }
    }

    #[test]
    fn gates_drop_dim_narrow_wide_and_border_runs_and_count_them() {
        let mut st: Box<StripeStage<W>> = Box::default();
        let p = params();
        // Column 0..10: a good stripe; 10..20: dim; 20..30: one pixel; 30..40: a
        // 40-row blob; 40..50: touches the top; 50..60: touches the bottom.
        let f = |x: usize, y: usize| -> u8 {
            match x / 10 {
                0 => stripe(x, y, 20.0, 0.0, 1.4, 200.0, 0.0),
                1 => stripe(x, y, 20.0, 0.0, 1.4, 50.0, 0.0),
                2 => {
                    if y == 20 {
                        200
                    } else {
                        0
                    }
                }
                3 => {
                    if (5..45).contains(&y) {
                        200
                    } else {
                        0
                    }
                }
                4 => {
                    if y < 3 {
                        200
                    } else {
                        0
                    }
                }
                _ => {
                    if y > 56 {
                        200
                    } else {
                        0
                    }
                }
            }
        };
        let (s, pts) = run(&mut st, &p, roi(60, 60), 60, 60, f);
        assert_eq!(pts.len(), 10);
        assert!(pts.iter().all(|p| p.x < 10));
        assert_eq!(
            (
                s.rejected_dim,
                s.rejected_narrow,
                s.rejected_wide,
                s.rejected_border
            ),
            (10, 10, 10, 20)
        );
        assert_eq!(s.runs, 60);
    }

    #[test]
    fn a_run_longer_than_the_accumulator_bound_is_rejected_not_wrapped() {
        let mut st: Box<StripeStage<W>> = Box::default();
        let p = StripeParams {
            max_width: MAX_STRIPE_RUN,
            ..params()
        };
        let (s, pts) = run(&mut st, &p, roi(16, 200), 16, 200, |_, y| {
            if (10..150).contains(&y) { 255 } else { 0 }
        });
        assert!(pts.is_empty());
        assert_eq!(s.rejected_wide, 16);
    }

    #[test]
    fn the_roi_is_honoured_and_points_are_in_frame_coordinates() {
        let mut st: Box<StripeStage<W>> = Box::default();
        let r = Roi {
            x: 30,
            y: 10,
            width: 50,
            height: 60,
        };
        let (_, pts) = run(&mut st, &params(), r, 120, 100, |x, y| {
            stripe(x, y, 40.25, 0.0, 1.3, 200.0, 0.0)
        });
        assert_eq!(pts.len(), 50);
        assert_eq!(pts.iter().map(|p| p.x).min(), Some(30));
        assert_eq!(pts.iter().map(|p| p.x).max(), Some(79));
        for p in &pts {
            assert!((f64::from(p.y_q8) / 256.0 - 40.25).abs() < 0.01, "{p:?}");
        }
        // Too wide a ROI is refused and leaves an empty frame behind.
        let wide = Roi {
            x: 0,
            y: 0,
            width: (W + 1) as u16,
            height: 10,
        };
        assert!(st.begin(&params(), wide).is_err());
        st.push_row(0, &[255; W + 1]);
        assert_eq!(st.finish().points, 0);
        assert!(st.points().is_empty());
    }

    #[test]
    fn capacity_overflow_is_counted() {
        let mut st: Box<StripeStage<W>> = Box::default();
        let p = StripeParams {
            min_width: 1,
            ..params()
        };
        // Every other row lit: 64 runs per column x 200 columns > MAX_STRIPE_POINTS.
        let (s, pts) = run(&mut st, &p, roi(200, 130), 200, 130, |_, y| {
            if y % 2 == 1 { 200 } else { 0 }
        });
        assert_eq!(pts.len(), MAX_STRIPE_POINTS);
        assert_eq!(s.dropped as usize, 200 * 64 - MAX_STRIPE_POINTS);
    }

    #[test]
    fn arbitrary_pixels_never_panic() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let mut st: Box<StripeStage<W>> = Box::default();
        for case in 0..300 {
            let w = 1 + (next() % 300) as usize;
            let h = 1 + (next() % 150) as usize;
            let p = StripeParams {
                threshold: (next() % 254) as u8,
                min_peak: 255,
                min_width: 1,
                max_width: 1 + (next() % 64) as u8,
            };
            let r = roi(w as u16, h as u16);
            let ok = st.begin(&p, r).is_ok();
            let mut row = std::vec![0u8; w + (case % 3)];
            for y in 0..h + 2 {
                for px in row.iter_mut() {
                    *px = if case % 2 == 0 {
                        next() as u8
                    } else {
                        (next() % 2 * 255) as u8
                    };
                }
                st.push_row(y as u16, &row);
            }
            let s = st.finish();
            assert_eq!(ok, w <= W);
            assert!(usize::from(s.points) <= MAX_STRIPE_POINTS);
            for pt in st.points() {
                assert!(usize::from(pt.x) < w && pt.y_q8 < (h as u32) << 8);
            }
        }
    }
}
