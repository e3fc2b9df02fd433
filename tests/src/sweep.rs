//! The measurement accuracy sweep of issue 4: varied, contaminated frames from the
//! simulator's renderer measured by the host's in-process pipeline against the
//! renderer's exact truth.
//!
//! ```text
//! frame_scene(i) ─► render ─► measure_grey (device pipeline + world mapping through
//!   the truth homography) ─► FrameErrors (um, deg) ─► Summary (95th percentile |error|)
//! ```
//!
//! Frame `i` is a pure function of `i` (seeded). Every frame is a real, helical thread
//! (issue 17): the seed's rod (frame 0, every ninth) or ISO M8-M36 ([`ISO_THREADS`]),
//! seen telecentric (frames 0, 1, 4, 5, ...: the object plane and with it the view
//! direction tilted by up to 3 deg about each world axis) or through a pinhole camera
//! (frames 2, 3, 6, 7, ...: 150-800 mm from the axis, tilted up to 2 deg about each
//! axis), measured through the calibration a perfect calibration would write
//! ([`truth_calibration`]) against the axial-section truth. Axis horizontal for even
//! `i`, vertical for odd `i` (and for every scale below [`MIN_HORIZONTAL_MM_PER_PX`],
//! or where the thread does not fit the sensor's height); the axis turned by up to
//! 3 deg; scale 0.005-0.03 mm/px (log-spaced by a golden-ratio sequence, frame 0 is the
//! seed's 0.0119); blur 0.8-1.5 px, noise 1-4 grey levels; dust and iron filings on
//! the thread, oil films, background particles; the thread's axial phase random.

use crate::stats::{Mix, Stat, stat};
use serde::Serialize;
use threadcam_hil_sim::render::{BlurModel, Scene, Truth, View, render};
use threadcam_host::calib::{Calibration, WorldMap};
use threadcam_host::measure::{
    Estimate, HelixOptions, Mapping, Measurement, ThreadHand, measure_grey_with,
};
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

/// The threads of the sweep: the seed's sucker rod (frame 0 and every ninth) and ISO
/// 261 coarse M8-M36 on the ISO 68-1 basic profile (60 deg, crest flat P/8, external
/// minor diameter d3 = d - 1.22687 P, root radius 0.125 P): `(major, pitch)`, mm.
pub const ISO_THREADS: [(f64, f64); 8] = [
    (8.0, 1.25),
    (10.0, 1.5),
    (12.0, 1.75),
    (16.0, 2.0),
    (20.0, 2.5),
    (24.0, 3.0),
    (30.0, 3.5),
    (36.0, 4.0),
];

/// The scene of sweep frame `i` (module doc).
pub fn frame_scene(i: u32, sensor: Sensor) -> Scene {
    let mut r = Mix(0x7468_7265_6164_0000 ^ u64::from(i));
    let mut s = Scene::default();
    s.seed = u64::from(i) + 1000;
    // The thread: the seed's rod, then the ISO sizes in turn.
    let k = i % 9;
    if k > 0 {
        let (d, p) = ISO_THREADS[(k - 1) as usize];
        s.thread.major_mm = d;
        s.thread.pitch_mm = p;
        s.thread.minor_mm = d - 1.226_869 * p;
        s.thread.crest_flat_mm = p / 8.0;
        s.thread.root_radius_mm = 0.125 * p;
    }
    // Golden-ratio spread of log(scale) over [0.005, 0.03]; frame 0 the seed's.
    let scale = if i == 0 {
        0.0119
    } else {
        let f = (f64::from(i) * 0.618_033_988_75).fract();
        0.005 * 6f64.powf(f)
    };
    // The smallest scale that shows both profiles of the thread on this sensor.
    let major = s.thread.major_mm;
    let fits = |px: u32| major / f64::from(px) * 1.03;
    let scale = scale.max(fits(sensor.width.max(sensor.height)));
    let vertical = i % 2 == 1 || scale < fits(sensor.height).max(MIN_HORIZONTAL_MM_PER_PX);
    s.camera.width = sensor.width;
    s.camera.height = sensor.height;
    s.camera.mm_per_px = scale;
    s.camera.axis_angle_deg = if vertical { 90.0 } else { 0.0 } + r.range(-3.0, 3.0);
    // The optics: telecentric (its object plane tilted up to 3 deg, the view direction
    // with it) for frames 0, 1, 4, 5, ...; a pinhole camera 150-800 mm from the axis
    // (log-spaced), tilted up to 2 deg about each axis, for frames 2, 3, 6, 7, ...
    let tilt = [r.range(-3.0, 3.0), r.range(-3.0, 3.0)];
    if (i / 2) % 2 == 1 {
        s.camera.view = View::Pinhole;
        let f = (f64::from(i) * 0.754_877_666_246_692_7).fract();
        s.camera.camera_distance_mm = 150.0 * (800.0f64 / 150.0).powf(f);
        s.camera.camera_tilt_deg = [tilt[0] * 2.0 / 3.0, tilt[1] * 2.0 / 3.0];
    } else {
        s.camera.view = View::Telecentric;
        s.camera.tilt_deg = tilt;
    }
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

/// The calibration file a perfect calibration of a rendered frame's camera would
/// write: its exact homography, with the camera matrix and distortion of a lens, and
/// the projection (issue 17): `perspective` (K and H locate the camera) for a pinhole
/// view, `telecentric` with the view direction for a telecentric one, no key for a
/// flat frame (the seed's Eq. 5 case).
pub fn truth_calibration(t: &Truth) -> serde_json::Value {
    truth_calibration_of(&serde_json::to_value(t).expect("a truth serialises"))
}

/// [`truth_calibration`] of any renderer truth file as JSON (a thread's or a gauge
/// pin's: the keys `homography`, `camera_matrix`, `distortion`, `projection`,
/// `view_direction`).
pub fn truth_calibration_of(t: &serde_json::Value) -> serde_json::Value {
    let mut cal = serde_json::json!({ "homography": t["homography"] });
    for key in ["camera_matrix", "distortion"] {
        if !t[key].is_null() {
            cal[key] = t[key].clone();
        }
    }
    match t["projection"].as_str() {
        Some("pinhole") => cal["projection"] = "perspective".into(),
        Some("telecentric") => {
            cal["projection"] = "telecentric".into();
            if !t["view_direction"].is_null() {
                cal["view_direction"] = t["view_direction"].clone();
            }
        }
        _ => {}
    }
    cal
}

/// The world mapping of a rendered frame, through [`truth_calibration`].
pub fn truth_mapping(t: &Truth) -> Mapping {
    let text = truth_calibration(t).to_string();
    let cal = Calibration::from_json_str(&text).expect("the truth calibration is a valid file");
    Mapping::Calibrated(Box::new(
        WorldMap::new(&cal).expect("invertible truth homography"),
    ))
}

/// The thread model of a rendered frame: its hand and starts, planar for a flat one.
pub fn truth_helix(t: &Truth) -> HelixOptions {
    HelixOptions {
        hand: match t.hand {
            threadcam_hil_sim::render::Hand::Left => ThreadHand::Left,
            threadcam_hil_sim::render::Hand::Right => ThreadHand::Right,
        },
        starts: t.starts,
        planar: t.projection == "flat",
        root_radius_mm: None,
    }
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
    run_frame_as(i, sensor, false)
}

/// Renders and measures sweep frame `i`; `planar`: as a flat object (the outline taken
/// for the axial section, the method before issue 17), for the uncorrected figures.
pub fn run_frame_as(i: u32, sensor: Sensor, planar: bool) -> FrameErrors {
    run_frame_blurred(i, sensor, planar, BlurModel::Distance)
}

/// [`run_frame_as`] with the renderer's blur model chosen: [`BlurModel::Psf`] forms the
/// image as the lens does (the outline convolved with the PSF, exact at corners and
/// narrow roots; about 30 s of CPU for a full frame), [`BlurModel::Distance`] is the
/// sweep's default (exact for straight edges only).
pub fn run_frame_blurred(i: u32, sensor: Sensor, planar: bool, blur: BlurModel) -> FrameErrors {
    let mut scene = frame_scene(i, sensor);
    scene.camera.blur_model = blur;
    let (img, truth) = render(&scene).expect("sweep scenes are valid");
    let helix = HelixOptions {
        planar,
        ..truth_helix(&truth)
    };
    match measure_grey_with(&img, AxisMode::Auto, &truth_mapping(&truth), &helix) {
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
