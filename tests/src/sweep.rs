//! The measurement accuracy sweep of issue 4: varied, contaminated frames from the
//! simulator's renderer measured by the host's in-process pipeline against the
//! renderer's exact truth.
//!
//! ```text
//! frame_scene(i) ─► render ─► measure_grey (device pipeline + world mapping through
//!   the truth homography) ─► FrameErrors (um, deg) ─► Summary (95th percentile |error|)
//! ```
//!
//! Frame `i` is a pure function of `i` (seeded): axis horizontal for even `i`, vertical
//! for odd `i` (and for every scale below [`MIN_HORIZONTAL_MM_PER_PX`], where the rod
//! does not fit the sensor's 3648 px height); the axis turned by up to 3 deg, the object
//! plane tilted by up to 3 deg about each world axis; scale 0.006-0.03 mm/px
//! (log-spaced by a golden-ratio sequence, frame 0 is the seed's 0.0119); blur
//! 0.8-1.5 px, noise 1-4 grey levels; dust and iron filings on the thread, oil films,
//! background particles; the thread's axial phase random.

use crate::stats::{Mix, Stat, stat};
use serde::Serialize;
use threadcam_hil_sim::render::{Scene, Truth, render};
use threadcam_host::calib::{Calibration, WorldMap};
use threadcam_host::measure::{Estimate, Mapping, Measurement, measure_grey};
use threadcam_protocol::AxisMode;

/// Below this scale (mm/px) a horizontal rod (26.9 mm major diameter plus margin)
/// does not fit the 3648 px sensor height; such frames are vertical.
pub const MIN_HORIZONTAL_MM_PER_PX: f64 = 0.0079;

/// The issue's targets: 95th percentile |error|.
pub mod targets {
    /// Pitch, um.
    pub const PITCH_UM: f64 = 0.25;
    /// Major, minor and pitch diameter, um.
    pub const DIAMETER_UM: f64 = 2.0;
    /// Included angle, deg.
    pub const ANGLE_DEG: f64 = 0.03;
}

/// Frame size of the sweep: the seed's sensor, or a reduced one for `cargo test`.
#[derive(Clone, Copy, Debug)]
pub struct Sensor {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

impl Sensor {
    /// The seed's 5480 x 3648 sensor.
    pub const SEED: Sensor = Sensor {
        width: 5480,
        height: 3648,
    };
}

/// The scene of sweep frame `i` (module doc).
pub fn frame_scene(i: u32, sensor: Sensor) -> Scene {
    let mut r = Mix(0x7468_7265_6164_0000 ^ u64::from(i));
    let mut s = Scene::default();
    s.seed = u64::from(i) + 1000;
    // Golden-ratio spread of log(scale) over [0.006, 0.03]; frame 0 the seed's.
    let scale = if i == 0 {
        0.0119
    } else {
        let f = (f64::from(i) * 0.618_033_988_75).fract();
        0.006 * 5f64.powf(f)
    };
    // The smallest scale that shows both profiles of the rod on this sensor.
    let fits = |px: u32| 26.9 / f64::from(px) * 1.03;
    let scale = scale.max(fits(sensor.width.max(sensor.height)));
    let vertical = i % 2 == 1 || scale < fits(sensor.height).max(MIN_HORIZONTAL_MM_PER_PX);
    s.camera.width = sensor.width;
    s.camera.height = sensor.height;
    s.camera.mm_per_px = scale;
    s.camera.axis_angle_deg = if vertical { 90.0 } else { 0.0 } + r.range(-3.0, 3.0);
    s.camera.tilt_deg = [r.range(-3.0, 3.0), r.range(-3.0, 3.0)];
    s.camera.blur_px = r.range(0.8, 1.5);
    s.camera.noise = r.range(1.0, 4.0);
    s.thread.phase_mm = r.range(0.0, s.thread.pitch_mm);
    // Contamination per frame, scaled with the visible thread length.
    let area = f64::from(sensor.width) * f64::from(sensor.height) / (5480.0 * 3648.0);
    let count = |n: f64| (n * area.sqrt()).round().max(1.0) as u32;
    s.contamination.dust = count(30.0);
    s.contamination.oil = count(4.0);
    s.contamination.particles = count(30.0);
    s
}

/// The world mapping of a rendered frame: its exact homography as a calibration file
/// holding only `homography` (the seed's Eq. 5 case).
pub fn truth_mapping(t: &Truth) -> Mapping {
    let text = serde_json::json!({ "homography": t.homography }).to_string();
    let cal = Calibration::from_json_str(&text).expect("the truth homography is a valid file");
    Mapping::Calibrated(Box::new(
        WorldMap::new(&cal).expect("invertible truth homography"),
    ))
}

/// Signed errors of one frame (measured - truth), um and deg; `None` where the
/// parameter was not measured.
#[derive(Clone, Debug, Serialize)]
pub struct FrameErrors {
    /// Frame index.
    pub frame: u32,
    /// Scale, mm/px.
    pub mm_per_px: f64,
    /// Axis angle in the image, deg.
    pub axis_deg: f64,
    /// Teeth used / complete teeth in the truth.
    pub teeth: (usize, usize),
    /// Pipeline + parameters, ms.
    pub elapsed_ms: f64,
    /// Pitch, um.
    pub pitch_um: Option<f64>,
    /// Major diameter, um.
    pub major_um: Option<f64>,
    /// Minor diameter, um.
    pub minor_um: Option<f64>,
    /// Pitch diameter, um.
    pub pitch_diameter_um: Option<f64>,
    /// Included angle, deg.
    pub angle_deg: Option<f64>,
    /// Why the frame gave no measurement (a failed frame).
    pub failure: Option<String>,
}

/// The errors of a measurement against its truth.
pub fn errors(frame: u32, scene: &Scene, m: &Measurement, t: &Truth) -> FrameErrors {
    let p = &m.params;
    let um = |e: Option<Estimate>, truth: f64| e.map(|e| (e.value - truth) * 1e3);
    FrameErrors {
        frame,
        mm_per_px: scene.camera.mm_per_px,
        axis_deg: scene.camera.axis_angle_deg,
        teeth: (p.teeth.len(), t.teeth.iter().filter(|t| t.complete).count()),
        elapsed_ms: m.elapsed_ms,
        pitch_um: um(p.pitch, t.pitch_mm),
        major_um: um(p.major_diameter, t.major_diameter_mm),
        minor_um: um(p.minor_diameter, t.minor_diameter_mm),
        pitch_diameter_um: um(p.pitch_diameter, t.pitch_diameter_mm),
        angle_deg: p.flank_angle.map(|e| e.value - t.included_angle_deg),
        failure: None,
    }
}

/// Renders and measures sweep frame `i`.
pub fn run_frame(i: u32, sensor: Sensor) -> FrameErrors {
    let scene = frame_scene(i, sensor);
    let (img, truth) = render(&scene).expect("sweep scenes are valid");
    match measure_grey(&img, AxisMode::Auto, &truth_mapping(&truth)) {
        Ok(m) => errors(i, &scene, &m, &truth),
        Err(e) => FrameErrors {
            frame: i,
            mm_per_px: scene.camera.mm_per_px,
            axis_deg: scene.camera.axis_angle_deg,
            teeth: (0, truth.teeth.iter().filter(|t| t.complete).count()),
            elapsed_ms: f64::NAN,
            pitch_um: None,
            major_um: None,
            minor_um: None,
            pitch_diameter_um: None,
            angle_deg: None,
            failure: Some(e.to_string()),
        },
    }
}

/// The sweep's summary.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Frames.
    pub frames: usize,
    /// Frames without a measurement of every parameter.
    pub failed: usize,
    /// Pitch, um.
    pub pitch_um: Stat,
    /// Major diameter, um.
    pub major_um: Stat,
    /// Minor diameter, um.
    pub minor_um: Stat,
    /// Pitch diameter, um.
    pub pitch_diameter_um: Stat,
    /// Included angle, deg.
    pub angle_deg: Stat,
    /// Median pipeline + parameters time, ms.
    pub median_elapsed_ms: f64,
}

impl FrameErrors {
    /// Whether every parameter was measured.
    pub fn complete(&self) -> bool {
        self.failure.is_none()
            && [
                self.pitch_um,
                self.major_um,
                self.minor_um,
                self.pitch_diameter_um,
                self.angle_deg,
            ]
            .iter()
            .all(Option::is_some)
    }
}

/// Summarises frames.
pub fn summarise(frames: &[FrameErrors]) -> Summary {
    let mut t: Vec<f64> = frames
        .iter()
        .map(|f| f.elapsed_ms)
        .filter(|t| t.is_finite())
        .collect();
    t.sort_by(f64::total_cmp);
    Summary {
        frames: frames.len(),
        failed: frames.iter().filter(|f| !f.complete()).count(),
        pitch_um: stat(frames.iter().map(|f| f.pitch_um)),
        major_um: stat(frames.iter().map(|f| f.major_um)),
        minor_um: stat(frames.iter().map(|f| f.minor_um)),
        pitch_diameter_um: stat(frames.iter().map(|f| f.pitch_diameter_um)),
        angle_deg: stat(frames.iter().map(|f| f.angle_deg)),
        median_elapsed_ms: t.get(t.len() / 2).copied().unwrap_or(f64::NAN),
    }
}

impl Summary {
    /// The targets missed, one line each (empty: every target met).
    pub fn missed(&self) -> Vec<String> {
        let mut out = vec![];
        if self.failed > 0 {
            out.push(format!("{} of {} frames failed", self.failed, self.frames));
        }
        let mut check = |name: &str, s: &Stat, target: f64, unit: &str| {
            if s.p95.is_nan() || s.p95 > target {
                out.push(format!(
                    "{name}: 95th percentile |error| {:.3} {unit} > {target} {unit}",
                    s.p95
                ));
            }
        };
        check("pitch", &self.pitch_um, targets::PITCH_UM, "um");
        check("major diameter", &self.major_um, targets::DIAMETER_UM, "um");
        check("minor diameter", &self.minor_um, targets::DIAMETER_UM, "um");
        check(
            "pitch diameter",
            &self.pitch_diameter_um,
            targets::DIAMETER_UM,
            "um",
        );
        check("included angle", &self.angle_deg, targets::ANGLE_DEG, "deg");
        out
    }

    /// A table for the terminal and BENCHMARKS.md.
    pub fn table(&self) -> String {
        let row = |name: &str, s: &Stat, unit: &str, target: f64| {
            format!(
                "| {name} | {} | {:.3} {unit} | {:.3} {unit} | {:+.3} {unit} | {target} {unit} |\n",
                s.n, s.p95, s.max, s.mean
            )
        };
        let mut t = String::from(
            "| parameter | frames | p95 abs error | max abs error | mean error | target (p95) |\n\
             |---|---|---|---|---|---|\n",
        );
        t += &row("pitch", &self.pitch_um, "um", targets::PITCH_UM);
        t += &row("major diameter", &self.major_um, "um", targets::DIAMETER_UM);
        t += &row("minor diameter", &self.minor_um, "um", targets::DIAMETER_UM);
        t += &row(
            "pitch diameter",
            &self.pitch_diameter_um,
            "um",
            targets::DIAMETER_UM,
        );
        t += &row("included angle", &self.angle_deg, "deg", targets::ANGLE_DEG);
        t += &format!(
            "\n{} frames, {} failed; median elapsed {:.1} ms (pipeline + parameters)\n",
            self.frames, self.failed, self.median_elapsed_ms
        );
        t
    }
}
