//! The device configuration, validated whole.
//!
//! Units: pixels for geometry, millidegrees (`_mdeg`) for angles, 1/256 px (`_q8`)
//! for sub-pixel distances, microseconds (`_us`) for times. A configuration is checked
//! by [`Config::validate`] against the sensor before the device applies it; a rejected
//! configuration changes nothing.

use core::fmt;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

/// Smallest ROI side in pixels: the 3x3 smoothing plus the 7x7 DEDO kernels need at
/// least this many rows and columns to produce one valid output pixel with margin.
pub const MIN_ROI_SIDE: u16 = 16;

/// A rectangle of the sensor, in pixels, `x`/`y` its top-left corner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Roi {
    /// Left column.
    pub x: u16,
    /// Top row.
    pub y: u16,
    /// Width in pixels.
    pub width: u16,
    /// Height in pixels.
    pub height: u16,
}

impl Roi {
    /// The ROI's part of frame row `y` (`row` the whole frame row), or `None` when row
    /// `y` lies outside the ROI. Columns beyond `row`'s end are cut off.
    pub fn row_of<'a>(&self, y: u16, row: &'a [u8]) -> Option<&'a [u8]> {
        let end = u32::from(self.y).saturating_add(u32::from(self.height));
        if y < self.y || u32::from(y) >= end {
            return None;
        }
        let x0 = usize::from(self.x);
        let x1 = x0.saturating_add(usize::from(self.width)).min(row.len());
        Some(row.get(x0..x1).unwrap_or(&[]))
    }

    /// Whether the ROI is non-empty and lies inside a `width` x `height` frame.
    pub fn fits(&self, width: u16, height: u16) -> bool {
        self.width > 0
            && self.height > 0
            && u32::from(self.x).saturating_add(u32::from(self.width)) <= u32::from(width)
            && u32::from(self.y).saturating_add(u32::from(self.height)) <= u32::from(height)
    }
}

/// How the binarisation threshold reported in `Features::threshold` is chosen.
///
/// Edge points never sit at this level: the vision core places each at the 50 %
/// level between its own local background and object levels (DESIGN step 2), which
/// needs no threshold before the frame ends and is not biased by where Otsu's level
/// falls. The threshold is the frame's binarisation level for users who want one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum ThresholdMode {
    /// Otsu's threshold from the grey-level histogram (seed 000, section 3.1).
    Otsu,
    /// A fixed grey level, 1..=254.
    Fixed {
        /// The level.
        level: u8,
    },
    /// The midpoint between the local background and object levels (DESIGN step 2).
    LocalMidpoint,
}

/// Direction of the thread axis in the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum AxisMode {
    /// Detected per frame.
    Auto,
    /// Along the image rows (within the tilt limit).
    Horizontal,
    /// Along the image columns (within the tilt limit).
    Vertical,
}

/// Parameters of the vision pipeline (seed 000, sections 3.2-3.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct VisionParams {
    /// Nominal included flank angle of the thread, millidegrees (60 000 for API and
    /// unified threads). The DEDO kernels are generated from it.
    pub flank_angle_mdeg: u32,
    /// Seed Eq. (8) `Thred1`: a kernel cell is used while D1 + D2 is below it;
    /// 1/256 px.
    pub dedo_thred1_q8: u16,
    /// Seed Eq. (8) `Thred2`: cells nearer the centre than it get double weight;
    /// 1/256 px.
    pub dedo_thred2_q8: u16,
    /// Smallest edge contrast, grey levels: an edge point needs at least this
    /// difference between its local background and object levels, and a DEDO
    /// response of at least this many grey levels times the kernel's positive
    /// weight sum (the response of a sharp step of this contrast).
    pub edge_threshold: u16,
    /// CDAMRI: components with fewer edge points are dropped.
    pub min_component_area: u16,
    /// CDAMRI: largest deviation of a component's long axis from the expected flank
    /// direction, millidegrees.
    pub inclination_tolerance_mdeg: u32,
    /// CDU: largest distance of a fragment's centroid from the line of its neighbour
    /// for the two to be united, 1/256 px.
    pub union_distance_q8: u16,
    /// Largest tilt of the thread axis from the configured or detected direction,
    /// millidegrees.
    pub max_tilt_mdeg: u32,
    /// Edge points left out at each end of every flank component before its line is
    /// fitted, 0..=[`MAX_FLANK_END_TRIM`]. The last points of a flank next to a root
    /// or crest lie in the blur of the neighbouring edges (their local levels are
    /// sampled 3 px along the row, DESIGN step 2) and turn short flanks steep:
    /// included angle -0.11 deg at 60 px per pitch without the trim, within 0.04 deg
    /// with 2 (BENCHMARKS.md, issue 17). It costs the MCU about 0.5 instructions a
    /// pixel, which the 30-a-pixel budget of the default configuration does not
    /// hold: the default is 0, and the host's measuring commands ask for
    /// [`MEASURING_FLANK_END_TRIM`] with each request.
    pub flank_end_trim: u8,
}

/// Largest [`VisionParams::flank_end_trim`].
pub const MAX_FLANK_END_TRIM: u8 = 2;

/// The [`VisionParams::flank_end_trim`] the host measures with (the accurate one).
pub const MEASURING_FLANK_END_TRIM: u8 = 2;

impl Default for VisionParams {
    fn default() -> Self {
        VisionParams {
            flank_angle_mdeg: 60_000,
            dedo_thred1_q8: 512,
            dedo_thred2_q8: 362,
            edge_threshold: 40,
            min_component_area: 20,
            inclination_tolerance_mdeg: 10_000,
            union_distance_q8: 128,
            max_tilt_mdeg: 5_000,
            flank_end_trim: 0,
        }
    }
}

/// What the device looks for in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum Mode {
    /// A backlit thread silhouette (seed 000): edges, flank lines, teeth
    /// ([`crate::Vision`]).
    Silhouette,
    /// Bright laser stripes on a dark background (seed 001, internal threads):
    /// sub-pixel stripe centres per column ([`crate::StripeSummary`], points by page).
    Stripe,
}

/// Longest run of stripe pixels along a column the extractor accepts, px: the
/// bound that keeps its per-column sums in 32 bits (`255² * 64 * 63`).
pub const MAX_STRIPE_RUN: u8 = 64;

/// Parameters of the stripe-centre extractor (stripe mode).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct StripeParams {
    /// Grey level a pixel must exceed to belong to a stripe; a pixel's weight in the
    /// centroid is `(grey - threshold)²`, so the weights fall continuously to zero
    /// at the run's ends (the centroid does not jump when a tail pixel crosses it).
    pub threshold: u8,
    /// Brightest pixel a run must reach (rejects ghosts and stray light).
    pub min_peak: u8,
    /// Shortest run kept, px.
    pub min_width: u8,
    /// Longest run kept, px (at most [`MAX_STRIPE_RUN`]).
    pub max_width: u8,
}

impl Default for StripeParams {
    fn default() -> Self {
        StripeParams {
            threshold: 40,
            min_peak: 80,
            min_width: 2,
            max_width: 32,
        }
    }
}

/// The whole device configuration. Replaced only as a whole, after
/// [`Config::validate`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Config {
    /// Region of interest; `None` processes the whole frame.
    pub roi: Option<Roi>,
    /// Threshold selection.
    pub threshold: ThresholdMode,
    /// Thread axis direction.
    pub axis: AxisMode,
    /// Vision pipeline parameters.
    pub vision: VisionParams,
    /// Backlight strobe duration per sensor capture, microseconds.
    pub strobe_us: u32,
    /// What the device looks for.
    pub mode: Mode,
    /// Stripe extractor parameters (stripe mode).
    pub stripe: StripeParams,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            roi: None,
            threshold: ThresholdMode::Otsu,
            axis: AxisMode::Auto,
            vision: VisionParams::default(),
            strobe_us: 500,
            mode: Mode::Silhouette,
            stripe: StripeParams::default(),
        }
    }
}

/// Smallest and largest nominal included flank angle, millidegrees.
pub const FLANK_ANGLE_RANGE_MDEG: (u32, u32) = (20_000, 120_000);

/// A numeric configuration parameter with a documented range.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum Param {
    /// [`VisionParams::dedo_thred1_q8`].
    DedoThred1,
    /// [`VisionParams::dedo_thred2_q8`].
    DedoThred2,
    /// [`VisionParams::edge_threshold`].
    EdgeThreshold,
    /// [`VisionParams::min_component_area`].
    MinComponentArea,
    /// [`VisionParams::inclination_tolerance_mdeg`].
    InclinationTolerance,
    /// [`VisionParams::union_distance_q8`].
    UnionDistance,
    /// [`VisionParams::max_tilt_mdeg`].
    MaxTilt,
    /// [`Config::strobe_us`].
    StrobeUs,
    /// [`StripeParams::threshold`].
    StripeThreshold,
    /// [`StripeParams::min_peak`].
    StripeMinPeak,
    /// [`StripeParams::min_width`].
    StripeMinWidth,
    /// [`StripeParams::max_width`].
    StripeMaxWidth,
    /// [`VisionParams::flank_end_trim`].
    FlankEndTrim,
}

impl Param {
    /// Every parameter, in declaration order.
    pub const ALL: [Param; 13] = [
        Param::DedoThred1,
        Param::DedoThred2,
        Param::EdgeThreshold,
        Param::MinComponentArea,
        Param::InclinationTolerance,
        Param::UnionDistance,
        Param::MaxTilt,
        Param::StrobeUs,
        Param::StripeThreshold,
        Param::StripeMinPeak,
        Param::StripeMinWidth,
        Param::StripeMaxWidth,
        Param::FlankEndTrim,
    ];

    /// Inclusive accepted range.
    pub const fn range(self) -> (u32, u32) {
        match self {
            // The kernel is 7x7: distances beyond its half-diagonal (3*sqrt 2 px) mean
            // every cell, more than that is meaningless.
            Param::DedoThred1 => (64, 6 * 256),
            Param::DedoThred2 => (0, 3 * 256),
            Param::EdgeThreshold => (1, 255),
            Param::MinComponentArea => (1, 10_000),
            Param::InclinationTolerance => (500, 45_000),
            Param::UnionDistance => (0, 64 * 256),
            Param::MaxTilt => (0, 10_000),
            Param::StrobeUs => (1, 1_000_000),
            Param::StripeThreshold => (1, 254),
            Param::StripeMinPeak => (2, 255),
            Param::StripeMinWidth => (1, MAX_STRIPE_RUN as u32),
            Param::StripeMaxWidth => (1, MAX_STRIPE_RUN as u32),
            Param::FlankEndTrim => (0, MAX_FLANK_END_TRIM as u32),
        }
    }

    /// Name as used in the CLI and in error messages.
    pub const fn name(self) -> &'static str {
        match self {
            Param::DedoThred1 => "dedo_thred1_q8",
            Param::DedoThred2 => "dedo_thred2_q8",
            Param::EdgeThreshold => "edge_threshold",
            Param::MinComponentArea => "min_component_area",
            Param::InclinationTolerance => "inclination_tolerance_mdeg",
            Param::UnionDistance => "union_distance_q8",
            Param::MaxTilt => "max_tilt_mdeg",
            Param::StrobeUs => "strobe_us",
            Param::StripeThreshold => "stripe_threshold",
            Param::StripeMinPeak => "stripe_min_peak",
            Param::StripeMinWidth => "stripe_min_width",
            Param::StripeMaxWidth => "stripe_max_width",
            Param::FlankEndTrim => "flank_end_trim",
        }
    }

    /// The parameter's value in `config`.
    pub fn get(self, config: &Config) -> u32 {
        let v = &config.vision;
        match self {
            Param::DedoThred1 => u32::from(v.dedo_thred1_q8),
            Param::DedoThred2 => u32::from(v.dedo_thred2_q8),
            Param::EdgeThreshold => u32::from(v.edge_threshold),
            Param::MinComponentArea => u32::from(v.min_component_area),
            Param::InclinationTolerance => v.inclination_tolerance_mdeg,
            Param::UnionDistance => u32::from(v.union_distance_q8),
            Param::MaxTilt => v.max_tilt_mdeg,
            Param::StrobeUs => config.strobe_us,
            Param::StripeThreshold => u32::from(config.stripe.threshold),
            Param::StripeMinPeak => u32::from(config.stripe.min_peak),
            Param::StripeMinWidth => u32::from(config.stripe.min_width),
            Param::StripeMaxWidth => u32::from(config.stripe.max_width),
            Param::FlankEndTrim => u32::from(v.flank_end_trim),
        }
    }
}

impl fmt::Display for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Config {
    /// Checks the whole configuration against a `sensor_width` x `sensor_height`
    /// sensor. Returns the first violation found.
    pub fn validate(&self, sensor_width: u16, sensor_height: u16) -> Result<(), ConfigError> {
        if let Some(roi) = self.roi {
            if !roi.fits(sensor_width, sensor_height) {
                return Err(ConfigError::RoiOutOfSensor {
                    sensor_width,
                    sensor_height,
                });
            }
            if roi.width < MIN_ROI_SIDE || roi.height < MIN_ROI_SIDE {
                return Err(ConfigError::RoiTooSmall { min: MIN_ROI_SIDE });
            }
        }
        if let ThresholdMode::Fixed { level } = self.threshold
            && (level == 0 || level == 255)
        {
            return Err(ConfigError::ThresholdOutOfRange { level });
        }
        let (lo, hi) = FLANK_ANGLE_RANGE_MDEG;
        let angle = self.vision.flank_angle_mdeg;
        if !(lo..=hi).contains(&angle) {
            return Err(ConfigError::FlankAngleOutOfRange {
                value: angle,
                min: lo,
                max: hi,
            });
        }
        for param in Param::ALL {
            let (lo, hi) = param.range();
            if !(lo..=hi).contains(&param.get(self)) {
                return Err(ConfigError::ParameterOutOfRange { param });
            }
        }
        let st = &self.stripe;
        if st.min_peak <= st.threshold || st.min_width > st.max_width {
            return Err(ConfigError::StripeParamsInconsistent);
        }
        Ok(())
    }
}

/// How long an open injected frame may wait for its next row segment, milliseconds
/// of the device's clock. A frame that gets no `InjectBegin` / `InjectRow` for longer
/// is abandoned (counted in the `Stats` answer's `injections_abandoned`): a host that died or
/// stalled mid-frame cannot leave the device refusing sensor captures with
/// [`crate::error::DeviceError::Busy`]. 5 s: longer than the host's
/// default retry span for one request (5 attempts of 1 s), so a host that is still
/// retrying is never cut off; a `Hello` (a new session) abandons the frame at once.
pub const INJECT_IDLE_TIMEOUT_MS: u32 = 5_000;

/// Why a configuration was rejected. A rejected configuration changes nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum ConfigError {
    /// The region of interest is empty or reaches outside the sensor.
    RoiOutOfSensor {
        /// Sensor width in pixels.
        sensor_width: u16,
        /// Sensor height in pixels.
        sensor_height: u16,
    },
    /// A region of interest narrower or lower than the vision kernels need.
    RoiTooSmall {
        /// Minimum width and height in pixels.
        min: u16,
    },
    /// The nominal included flank angle is outside the supported range.
    FlankAngleOutOfRange {
        /// Given value, millidegrees.
        value: u32,
        /// Smallest accepted value, millidegrees.
        min: u32,
        /// Largest accepted value, millidegrees.
        max: u32,
    },
    /// A parameter is outside its documented range (see [`crate::VisionParams`]).
    ParameterOutOfRange {
        /// Which parameter (a [`crate::config::Param`] index, also its name).
        param: crate::config::Param,
    },
    /// A fixed threshold of 0 or 255 would classify every pixel alike.
    ThresholdOutOfRange {
        /// Given level.
        level: u8,
    },
    /// Stripe parameters that contradict each other: the minimum peak must exceed
    /// the threshold, the minimum width must not exceed the maximum.
    StripeParamsInconsistent,
}

impl ConfigError {
    /// Stable numeric code, 200..=299.
    pub const fn code(&self) -> u16 {
        match self {
            ConfigError::RoiOutOfSensor { .. } => 200,
            ConfigError::RoiTooSmall { .. } => 201,
            ConfigError::FlankAngleOutOfRange { .. } => 202,
            ConfigError::ParameterOutOfRange { .. } => 203,
            ConfigError::ThresholdOutOfRange { .. } => 204,
            ConfigError::StripeParamsInconsistent => 205,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::RoiOutOfSensor {
                sensor_width,
                sensor_height,
            } => write!(
                f,
                "ROI is empty or outside the {sensor_width}x{sensor_height} sensor"
            ),
            ConfigError::RoiTooSmall { min } => {
                write!(f, "ROI smaller than {min}x{min} px")
            }
            ConfigError::FlankAngleOutOfRange { value, min, max } => write!(
                f,
                "flank angle {} deg outside {}..={} deg",
                Milli(*value),
                Milli(*min),
                Milli(*max)
            ),
            ConfigError::ParameterOutOfRange { param } => {
                let (lo, hi) = param.range();
                write!(f, "{} outside {}..={}", param.name(), lo, hi)
            }
            ConfigError::ThresholdOutOfRange { level } => {
                write!(f, "fixed threshold {level} outside 1..=254")
            }
            ConfigError::StripeParamsInconsistent => write!(
                f,
                "stripe parameters inconsistent (need min_peak > threshold and \
                 min_width <= max_width)"
            ),
        }
    }
}

impl core::error::Error for ConfigError {}

/// A millidegree value printed in degrees.
struct Milli(u32);

impl fmt::Display for Milli {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{:03}", self.0 / 1000, self.0 % 1000)
    }
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    use super::*;

    #[test]
    fn default_config_is_valid_for_the_seed_sensor() {
        assert_eq!(Config::default().validate(5480, 3648), Ok(()));
    }

    #[test]
    fn roi_outside_the_sensor_is_rejected() {
        let mut c = Config::default();
        c.roi = Some(Roi {
            x: 5400,
            y: 0,
            width: 100,
            height: 100,
        });
        assert_eq!(
            c.validate(5480, 3648),
            Err(ConfigError::RoiOutOfSensor {
                sensor_width: 5480,
                sensor_height: 3648
            })
        );
        c.roi = Some(Roi {
            x: 0,
            y: 0,
            width: 8,
            height: 100,
        });
        assert_eq!(
            c.validate(5480, 3648),
            Err(ConfigError::RoiTooSmall { min: MIN_ROI_SIDE })
        );
    }

    #[test]
    fn every_parameter_range_is_enforced_at_both_ends() {
        for param in Param::ALL {
            let (lo, hi) = param.range();
            for (value, ok) in [(lo, true), (hi, true), (hi + 1, false)]
                .into_iter()
                .chain((lo > 0).then(|| (lo - 1, false)))
            {
                let mut c = Config::default();
                let v = &mut c.vision;
                match param {
                    Param::DedoThred1 => v.dedo_thred1_q8 = value as u16,
                    Param::DedoThred2 => v.dedo_thred2_q8 = value as u16,
                    Param::EdgeThreshold => v.edge_threshold = value as u16,
                    Param::MinComponentArea => v.min_component_area = value as u16,
                    Param::InclinationTolerance => v.inclination_tolerance_mdeg = value,
                    Param::UnionDistance => v.union_distance_q8 = value as u16,
                    Param::MaxTilt => v.max_tilt_mdeg = value,
                    Param::StrobeUs => c.strobe_us = value,
                    Param::StripeThreshold => c.stripe.threshold = value as u8,
                    Param::StripeMinPeak => c.stripe.min_peak = value as u8,
                    Param::StripeMinWidth => c.stripe.min_width = value as u8,
                    Param::StripeMaxWidth => c.stripe.max_width = value as u8,
                    Param::FlankEndTrim => v.flank_end_trim = value as u8,
                }
                // The stripe parameters are also checked against each other: keep
                // the others consistent with the one under test.
                match param {
                    Param::StripeThreshold => c.stripe.min_peak = 255,
                    Param::StripeMinPeak => c.stripe.threshold = 1,
                    Param::StripeMinWidth => c.stripe.max_width = MAX_STRIPE_RUN,
                    Param::StripeMaxWidth => c.stripe.min_width = 1,
                    _ => {}
                }
                // Values that do not fit the field's type cannot be sent at all.
                if param.get(&c) != value {
                    continue;
                }
                let got = c.validate(5480, 3648);
                if ok {
                    assert_eq!(got, Ok(()), "{param} = {value}");
                } else {
                    assert_eq!(
                        got,
                        Err(ConfigError::ParameterOutOfRange { param }),
                        "{param} = {value}"
                    );
                }
            }
        }
    }

    #[test]
    fn stripe_parameters_must_agree() {
        let mut c = Config::default();
        c.stripe.min_peak = c.stripe.threshold;
        assert_eq!(
            c.validate(100, 100),
            Err(ConfigError::StripeParamsInconsistent)
        );
        let mut c = Config::default();
        c.stripe.min_width = 10;
        c.stripe.max_width = 9;
        assert_eq!(
            c.validate(100, 100),
            Err(ConfigError::StripeParamsInconsistent)
        );
        c.stripe.max_width = 10;
        assert_eq!(c.validate(100, 100), Ok(()));
    }

    #[test]
    fn flank_angle_and_fixed_threshold_limits() {
        let mut c = Config::default();
        c.vision.flank_angle_mdeg = 19_999;
        assert!(matches!(
            c.validate(100, 100),
            Err(ConfigError::FlankAngleOutOfRange { .. })
        ));
        let mut c = Config::default();
        c.threshold = ThresholdMode::Fixed { level: 255 };
        assert_eq!(
            c.validate(100, 100),
            Err(ConfigError::ThresholdOutOfRange { level: 255 })
        );
    }
}
