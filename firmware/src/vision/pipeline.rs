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
        self.labeller.set_end_trim(
            config.vision.flank_end_trim,
            super::teeth::FLANK_CLASS_MASK,
            super::teeth::FLANK_REVERSED_MASK,
        );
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
        let Some(roi_row) = self.roi.row_of(y, row).filter(|_| self.active) else {
            return;
        };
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

    /// FNV-1a, 64 bit: a stable hash of the output's `Debug` text.
    struct Fnv(u64);

    impl core::fmt::Write for Fnv {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            for b in s.bytes() {
                self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
            }
            Ok(())
        }
    }

    /// A backlit thread silhouette: a trapezoidal 60 deg profile of `pitch` px
    /// (crest and root flats P/8), its axis `tilt_deg` off the rows (or the columns
    /// when `vertical`), blurred over about `blur` px, with vignetting and noise. The
    /// rod's centre line at `centre` (across the axis, px) and radius `radius`: one
    /// profile or both in the frame.
    #[allow(clippy::too_many_arguments)]
    fn thread_scene(
        (w, h): (usize, usize),
        pitch: f64,
        tilt_deg: f64,
        vertical: bool,
        (centre, radius): (f64, f64),
        (dark, bright): (f64, f64),
        (blur, noise): (f64, f64),
        seed: u64,
    ) -> std::vec::Vec<u8> {
        let mut seed = seed | 1;
        let mut uniform = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let depth = 0.6 * pitch;
        let flank = depth * (30f64).to_radians().tan();
        let flat = pitch / 8.0;
        let (st, ct) = tilt_deg.to_radians().sin_cos();
        let (cx, cy) = (0.5 * w as f64, 0.5 * h as f64);
        let mut px = std::vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let (a, b) = if vertical {
                    (y as f64, x as f64)
                } else {
                    (x as f64, y as f64)
                };
                let (u, v) = (a * ct + b * st, -a * st + b * ct);
                // Radius at axial position u: crest flat, falling flank, root flat,
                // rising flank.
                let t = (u / pitch).rem_euclid(1.0) * pitch;
                let (r, slope) = if t < flat {
                    (radius, 0.0)
                } else if t < flat + flank {
                    (radius - depth * (t - flat) / flank, depth / flank)
                } else if t < 2.0 * flat + flank {
                    (radius - depth, 0.0)
                } else {
                    (
                        radius - depth + depth * (t - 2.0 * flat - flank) / flank,
                        depth / flank,
                    )
                };
                let d = ((v - centre).abs() - r) / (1.0 + slope * slope).sqrt();
                let s = (d / blur).clamp(-1.0, 1.0);
                let s = 0.5 + 0.75 * s - 0.25 * s * s * s; // smoothstep on [-1, 1]
                let r2 = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)) / (cx * cx + cy * cy);
                let bg = bright * (1.0 - 0.08 * r2);
                let n = (uniform() + uniform() + uniform() - 1.5) * 2.0 * noise;
                px[y * w + x] = (dark + (bg - dark) * s + n).round().clamp(0.0, 255.0) as u8;
            }
        }
        px
    }

    /// Pathological frame `k` (of 72): noise, stripes, checkerboards, single edges
    /// and 1-px features at block and ROI borders, saturated fields, ramps, steps
    /// around `MIN_GRADIENT`, spikes, diagonal edges. Returns `(w, h, pixels)`.
    fn pathological(k: usize, next: &mut impl FnMut() -> u64) -> (usize, usize, std::vec::Vec<u8>) {
        let widths = [11usize, 12, 16, 17, 33, 63, 64, 65, 100, 257, 513, 1040];
        let w = widths[k % widths.len()];
        let h = 11 + (next() % 40) as usize;
        let period = 1 + (next() % 12) as usize;
        let c = [0usize, 1, 2, 3, 4, 5, 6, 15, 16, 17, 31, 32, 33, 47, 48][k % 15].min(w - 1);
        let cr = [w - 1, w - 2, w - 3, w - 6, c][k % 5];
        let row = [0usize, 1, 2, 5, h / 2, h - 3, h - 2, h - 1][k % 8];
        let (lo, hi) = ((next() % 60) as u8, [255u8, 254, 200, 140, 67][k % 5]);
        let step = [7u8, 8, 9, 15, 16, 40][k % 6];
        let mut px = std::vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let r = next();
                px[y * w + x] = match k % 12 {
                    0 => r as u8,
                    1 => [lo, hi][(x / period) % 2],
                    2 => [lo, hi][(y / period) % 2],
                    3 => [lo, hi][(x / period + y / period) % 2],
                    4 => [lo, hi][usize::from(x >= c)],
                    5 => [lo, hi][usize::from(y >= row)],
                    // 1-px lines and dots at block and ROI borders.
                    6 => {
                        if x == c || x == cr || (y == row && x % 16 == 15) {
                            hi
                        } else {
                            lo.saturating_add((r % 3) as u8)
                        }
                    }
                    7 => [255, 0, 255][usize::from(x >= w / 3) + usize::from(y >= h / 2)],
                    8 => ((x * 7 + y * 13 + k) % 256) as u8,
                    9 => 100 + step * u8::from((x / 13 + y / 7) % 2 == 0),
                    10 => {
                        if r.is_multiple_of(53) {
                            (r >> 8) as u8
                        } else {
                            180 + (r % 4) as u8
                        }
                    }
                    _ => {
                        // A sharp diagonal edge at a random angle.
                        let a = (k * 37 % 180) as f64 * core::f64::consts::PI / 180.0;
                        let d = (x as f64 - w as f64 / 2.0) * a.cos()
                            + (y as f64 - h as f64 / 2.0) * a.sin();
                        if d < 0.0 { lo } else { hi }
                    }
                };
            }
        }
        (w, h, px)
    }

    /// The pipeline's output on a frame (with `roi` and `axis`), through the
    /// MCU's word scan (`word`) or not, with the desktop's loops in their AVX2
    /// build where the CPU has it (`wide`) or not, and the edge stage's points and
    /// levels per row, all as `Debug` text.
    fn output(
        p: &mut Pipeline<1040>,
        (w, h, px): (usize, usize, &[u8]),
        roi: Roi,
        axis: AxisMode,
        (word, wide): (bool, bool),
        flank_end_trim: u8,
    ) -> std::string::String {
        use core::fmt::Write;
        let mut config = Config {
            axis,
            ..Config::default()
        };
        config.vision.flank_end_trim = flank_end_trim;
        let mut text = std::string::String::new();
        let started = p.begin(&config, roi).is_ok();
        if started {
            p.edges.set_word_scan(word);
            p.edges.set_wide(wide);
        }
        for y in 0..h {
            p.push_row(y as u16, &px[y * w..(y + 1) * w]);
        }
        let mut v = Vision::default();
        p.finish(&mut v);
        let _ = write!(text, "{started} {v:?}");
        // The edge points themselves, row by row.
        if p.begin(&config, roi).is_ok() {
            p.edges.set_word_scan(word);
            p.edges.set_wide(wide);
            let mut counters = threadcam_protocol::VisionCounters::default();
            let (x0, x1) = (
                usize::from(roi.x),
                usize::from(roi.x) + usize::from(roi.width),
            );
            for y in usize::from(roi.y)..usize::from(roi.y) + usize::from(roi.height) {
                if let Some((fy, points)) =
                    p.edges.push_row(&px[y * w + x0..y * w + x1], &mut counters)
                {
                    let _ = write!(text, "\n{fy}: {points:?}");
                    let _ = write!(text, " {:?}", p.edges.levels());
                }
            }
            let _ = write!(text, "\n{counters:?}");
        }
        text
    }

    /// Size, pitch, tilt, vertical, (centre, radius), (dark, bright), (blur, noise).
    type Scene = (
        (usize, usize),
        f64,
        f64,
        bool,
        (f64, f64),
        (f64, f64),
        (f64, f64),
    );

    /// Bit-identity guard of the whole streaming pipeline (edge points, levels,
    /// lines, teeth, counters) over rendered thread scenes and 72 pathological
    /// frames in every axis mode, some through an offset ROI: the hash was recorded
    /// before the MCU optimisations of issue 6 and must not change with an
    /// optimisation. Recorded again for deliberate changes of the output only
    /// (issue 17: 2-point crest and root fragments kept, `MIN_NARROW_FLAT_POINTS`).
    /// A second hash covers the flank end trim (`VisionParams::flank_end_trim` 2),
    /// recorded with its first implementation. The edge stage's paths (the word
    /// scan of the MCU, the desktop's in its SSE2 build and, where the CPU has it,
    /// its AVX2 build) are run and must agree.
    #[test]
    fn pipeline_output_hash_is_unchanged() {
        let mut seed = 0x5eed_0f15_5e06_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let mut p: std::boxed::Box<Pipeline<1040>> = std::boxed::Box::default();
        let mut frames: std::vec::Vec<(usize, usize, std::vec::Vec<u8>)> = std::vec![];
        // Thread scenes: horizontal, vertical, tilted; one or both profiles; sharp
        // and blurred, quiet and noisy.
        let scenes: [Scene; 10] = [
            (
                (640, 120),
                40.0,
                0.0,
                false,
                (100.0, 60.0),
                (20.0, 230.0),
                (1.5, 1.0),
            ),
            (
                (640, 160),
                34.0,
                1.5,
                false,
                (80.0, 52.0),
                (18.0, 232.0),
                (1.2, 1.0),
            ),
            (
                (120, 640),
                40.0,
                -1.0,
                true,
                (100.0, 60.0),
                (25.0, 220.0),
                (1.8, 1.5),
            ),
            (
                (512, 200),
                56.0,
                3.0,
                false,
                (150.0, 70.0),
                (30.0, 210.0),
                (2.0, 3.0),
            ),
            (
                (1040, 96),
                48.0,
                0.5,
                false,
                (130.0, 80.0),
                (20.0, 230.0),
                (1.5, 1.0),
            ),
            (
                (300, 300),
                30.0,
                0.0,
                true,
                (150.0, 90.0),
                (40.0, 200.0),
                (1.0, 0.5),
            ),
            (
                (700, 140),
                44.0,
                -2.0,
                false,
                (-20.0, 100.0),
                (15.0, 240.0),
                (1.4, 2.0),
            ),
            (
                (333, 177),
                38.0,
                0.2,
                false,
                (88.0, 70.0),
                (60.0, 180.0),
                (3.0, 1.0),
            ),
            (
                (200, 400),
                52.0,
                2.0,
                true,
                (20.0, 90.0),
                (20.0, 250.0),
                (1.5, 1.0),
            ),
            (
                (640, 140),
                40.0,
                0.0,
                false,
                (70.0, 50.0),
                (0.0, 255.0),
                (0.8, 4.0),
            ),
        ];
        for (i, &(size, pitch, tilt, vertical, geom, levels, look)) in scenes.iter().enumerate() {
            frames.push((
                size.0,
                size.1,
                thread_scene(
                    size,
                    pitch,
                    tilt,
                    vertical,
                    geom,
                    levels,
                    look,
                    i as u64 + 1,
                ),
            ));
        }
        let n_scenes = frames.len();
        for k in 0..72 {
            frames.push(pathological(k, &mut next));
        }
        // Without the flank end trim (the default) and with it.
        let mut hash = [Fnv(0xcbf2_9ce4_8422_2325), Fnv(0xcbf2_9ce4_8422_2325)];
        let mut teeth = 0usize;
        for (i, (w, h, px)) in frames.iter().enumerate() {
            let (w, h) = (*w, *h);
            // The whole frame, and a ROI off the block grid (odd left column and
            // width) when the frame is wide enough.
            let mut rois = std::vec![Roi {
                x: 0,
                y: 0,
                width: w as u16,
                height: h as u16,
            }];
            if w > 40 && h > 12 {
                rois.push(Roi {
                    x: (3 + i % 13) as u16,
                    y: 1,
                    width: (w - 3 - i % 13 - i % 5) as u16,
                    height: (h - 2) as u16,
                });
            }
            for roi in rois {
                for axis in [AxisMode::Auto, AxisMode::Horizontal, AxisMode::Vertical] {
                    for (hash, trim) in hash.iter_mut().zip([0, 2]) {
                        let a = output(&mut p, (w, h, px), roi, axis, (true, false), trim);
                        let b = output(&mut p, (w, h, px), roi, axis, (false, false), trim);
                        let c = output(&mut p, (w, h, px), roi, axis, (false, true), trim);
                        assert_eq!(a, b, "frame {i} ({w} x {h}), {roi:?}, {axis:?}");
                        assert_eq!(a, c, "AVX2: frame {i} ({w} x {h}), {roi:?}, {axis:?}");
                        if i < n_scenes && roi.x == 0 {
                            teeth += a.matches("Tooth {").count();
                        }
                        use core::fmt::Write;
                        let _ = write!(hash, "{i} {axis:?} {roi:?} {a}");
                    }
                }
            }
        }
        // The scenes do have teeth (the property is the hash).
        assert!(teeth > 20, "{teeth} teeth");
        if !crate::vision::lanes::avx2() {
            std::eprintln!("no AVX2 on this CPU: its build of the desktop's loops not run");
        }
        assert_eq!(hash[0].0, 411_158_822_906_459_729, "pipeline output hash");
        // Changed on purpose once: the trim taking right-to-left flanks right to left
        // (`teeth::FLANK_REVERSED_MASK`; was 868_720_768_041_792_863).
        assert_eq!(
            hash[1].0, 663_852_368_067_792_359,
            "pipeline output hash, flank end trim 2"
        );
    }
}
