//! The whole device-side pipeline for one frame, fed one row at a time (DESIGN steps
//! 1-8): [`edges`](super::edges) -> [`components`](super::components) ->
//! [`teeth`](super::teeth).
//!
//! ```text
//! begin(config, frame size) ─► push_row(y, frame row) x height ─► finish(&mut Vision)
//!      ROI, kernels, filters       ROI crop ─► EdgeStage ─► Labeller ─► SegmentStore
//! ```
//!
//! Memory is fixed at construction: for rows up to `W` pixels,
//! `10 W + 16 * MAX_ROW_POINTS` bytes of row state, the labeller
//! (`MAX_OPEN` slots of about 112 B, `MAX_RUNS` runs of 12 B) and the segment store
//! (`MAX_SEGMENTS` x about 96 B). [`Pipeline::RAM_BYTES`] is the exact figure for a
//! given `W` on the build target.

use super::components::Labeller;
use super::edges::{EdgeParams, EdgeStage};
use super::teeth::{SegmentStore, TeethParams};
use threadcam_protocol::{AxisMode, Config, Roi, Vision, VisionCounters};

/// Components open at once. A horizontal 10 TPI rod on the 5480 px sensor keeps
/// about 52 flank and 52 crest/root components of one profile open at a time.
pub const MAX_OPEN: usize = 192;

/// Runs of edge points per row (a crest row has about 52 runs plus the flanks').
pub const MAX_RUNS: usize = 256;

/// The pipeline for rows up to `W` pixels wide.
pub struct Pipeline<const W: usize> {
    edges: EdgeStage<W>,
    labeller: Labeller<MAX_OPEN, MAX_RUNS>,
    store: SegmentStore,
    roi: Roi,
    active: bool,
    counters: VisionCounters,
}

impl<const W: usize> Default for Pipeline<W> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const W: usize> Pipeline<W> {
    /// Static RAM of the pipeline, bytes, on this target.
    pub const RAM_BYTES: usize = core::mem::size_of::<Self>();

    /// An idle pipeline. Its state is all zero bits, so a `static` pipeline needs no
    /// initial image in flash (it lands in `.bss`) and is never built on the stack.
    pub const fn new() -> Self {
        Pipeline {
            edges: EdgeStage::new(),
            labeller: Labeller::new(),
            store: SegmentStore::new(),
            roi: Roi {
                x: 0,
                y: 0,
                width: 0,
                height: 0,
            },
            active: false,
            counters: VisionCounters::ZERO,
        }
    }

    /// Starts a frame of `roi` (frame coordinates) with `config`'s vision
    /// parameters. A ROI wider than `W` or too small is refused.
    pub fn begin(&mut self, config: &Config, roi: Roi) -> Result<(), PipelineError> {
        self.active = false;
        self.counters = VisionCounters::default();
        self.labeller = Labeller::new();
        self.labeller.set_chunk_points(super::teeth::PIECE_POINTS);
        let v = &config.vision;
        let axes = match config.axis {
            AxisMode::Auto => [true, true],
            AxisMode::Horizontal => [true, false],
            AxisMode::Vertical => [false, true],
        };
        let ok = self.edges.begin(
            usize::from(roi.width),
            (roi.x, roi.y),
            EdgeParams {
                included_angle_mdeg: v.flank_angle_mdeg,
                thred1_q8: v.dedo_thred1_q8,
                thred2_q8: v.dedo_thred2_q8,
                axes,
                gate_mdeg: v.inclination_tolerance_mdeg,
                edge_threshold: v.edge_threshold,
            },
        );
        if !ok {
            return Err(PipelineError::RoiWidth {
                width: roi.width,
                max: u16::try_from(W).unwrap_or(u16::MAX),
            });
        }
        self.store.begin(TeethParams {
            included_angle_mdeg: v.flank_angle_mdeg,
            axis: config.axis,
            min_area: u32::from(v.min_component_area),
            inclination_tolerance_mdeg: v.inclination_tolerance_mdeg,
            union_distance_q8: u32::from(v.union_distance_q8),
            roi,
        });
        self.roi = roi;
        self.active = true;
        Ok(())
    }

    /// Takes frame row `y` (the whole frame row; the ROI is cut out here). Rows
    /// outside the ROI are ignored.
    pub fn push_row(&mut self, y: u16, row: &[u8]) {
        let r = self.roi;
        if !self.active || y < r.y || u32::from(y) >= u32::from(r.y) + u32::from(r.height) {
            return;
        }
        let x0 = usize::from(r.x);
        let x1 = x0.saturating_add(usize::from(r.width)).min(row.len());
        let roi_row = row.get(x0..x1).unwrap_or(&[]);
        let Some((frame_row, points)) = self.edges.push_row(roi_row, &mut self.counters) else {
            return;
        };
        let counters = &mut self.counters;
        counters.edge_points = counters
            .edge_points
            .saturating_add(u32::try_from(points.len()).unwrap_or(u32::MAX));
        let store = &mut self.store;
        self.labeller
            .push_row(frame_row, points, &mut |comp| store.offer(comp, counters));
    }

    /// Ends the frame: lines and teeth into `out` (replacing its contents).
    pub fn finish(&mut self, out: &mut Vision) {
        let store = &mut self.store;
        let counters = &mut self.counters;
        let stats = self
            .labeller
            .finish(&mut |comp| store.offer(comp, counters));
        let c = &mut self.counters;
        c.components_opened = stats.opened;
        c.components_closed = stats.closed;
        c.components_merged = stats.merged;
        c.components_overflow = stats.slot_overflows.saturating_add(stats.run_overflows);
        let (dark, bright) = self.edges.levels();
        out.dark = dark;
        out.bright = bright;
        out.counters = self.counters;
        if self.active {
            self.store.finish(out);
        } else {
            out.axis = None;
            out.lines.clear();
            out.teeth.clear();
        }
        self.active = false;
    }
}

/// Why a frame cannot be processed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PipelineError {
    /// The ROI is wider than the pipeline's row capacity, or too narrow for the
    /// kernels, or the kernel parameters are unusable.
    RoiWidth {
        /// ROI width, px.
        width: u16,
        /// The pipeline's capacity, px.
        max: u16,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use threadcam_protocol::{AxisMode, Config, Roi, Vision};

    /// Sensor data can be anything: random noise, stripes, checkerboards, blocks,
    /// in any size and with any axis setting. Debug builds check every arithmetic
    /// operation for overflow, so this finds any panic the pixels can reach.
    #[test]
    fn arbitrary_pixels_never_panic() {
        let mut seed = 0x0123_4567_89ab_cdefu64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let mut p: std::boxed::Box<Pipeline<512>> = std::boxed::Box::default();
        let mut v = Vision::default();
        for case in 0..600u32 {
            let w = 8 + (next() % 500) as usize;
            let h = 8 + (next() % 200) as usize;
            let kind = case % 5;
            let period = 1 + (next() % 12) as usize;
            let axis =
                [AxisMode::Auto, AxisMode::Horizontal, AxisMode::Vertical][case as usize % 3];
            let config = Config {
                axis,
                ..Config::default()
            };
            let roi = Roi {
                x: 0,
                y: 0,
                width: w as u16,
                height: h as u16,
            };
            let started = p.begin(&config, roi).is_ok();
            let mut row = std::vec![0u8; w];
            for y in 0..h {
                for (x, px) in row.iter_mut().enumerate() {
                    *px = match kind {
                        0 => next() as u8,
                        1 => {
                            if (x / period).is_multiple_of(2) {
                                0
                            } else {
                                255
                            }
                        }
                        2 => {
                            if ((x / period) + (y / period)).is_multiple_of(2) {
                                10
                            } else {
                                240
                            }
                        }
                        3 => ((x * 7 + y * 13) % 256) as u8,
                        _ => {
                            if (x + 3 * y) % (period * 8) < period * 4 {
                                20
                            } else {
                                230
                            }
                        }
                    };
                }
                p.push_row(y as u16, &row);
            }
            p.finish(&mut v);
            if !started {
                assert!(v.teeth.is_empty());
            }
            assert!(v.lines.len() <= threadcam_protocol::features::MAX_LINES);
            for t in &v.teeth {
                assert!(
                    usize::from(t.left) < v.lines.len() && usize::from(t.right) < v.lines.len()
                );
            }
        }
    }
}
