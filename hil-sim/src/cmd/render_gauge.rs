//! `threadcam-sim render-gauge` (issue 5 item 6): gauge blocks, gauge pins and thread
//! plug gauges with their truth.
//!
//! ```text
//! threadcam-sim render-gauge --truth DIR/truth.json --out-dir GDIR [--main-image 0]
//!   -> GDIR/length_5_p1_a.png .. (3 length + 3 angle blocks x 5 positions x 3 poses)
//!      and GDIR/gauge_truth.json
//! threadcam-sim render-gauge --out-dir GDIR --pin 5,10,20,30 [--pin-offset 0,4]
//!     [--plug 25.2245[:2.54]] [--view telecentric|pinhole --camera-distance 300
//!      --camera-tilt AX,AY | --tilt-deg AX,AY] [--mm-per-px 0.0119 --size 5480x3648]
//!   -> GDIR/pin_10_p1.png + pin_10_p1.json (its truth: true and apparent diameter),
//!      GDIR/plug_25.2245_p1.png + plug_25.2245_p1.json (the thread renderer's truth),
//!      GDIR/pin_truth.json (all of them)
//! ```
//!
//! Gauge pins (plain cylinders, [`pin`]) and thread plug gauges (a thread of the
//! seed's rod form whose pitch diameter is the certified one, rendered by the
//! ordinary thread renderer) lie with their axis along world x in the plate (axial)
//! plane, seen through the thread renderer's camera (`--view`, default telecentric);
//! they need no target set. Blocks (with `--truth`) are flat and seen through the
//! target set's own camera (the `render-target` set's `truth.json`).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::render::SceneError;
use crate::render::profile::{Profile, ThreadParams};
use crate::render::{CameraParams, Scene, View};

use crate::render::pin;

use crate::render::target::{
    GaugeBlock, Imaging, Placement, TargetCamera, TargetPose, TargetTruth, render_gauge,
};

use super::render_target::{ImagingArgs, parse_size};

/// `threadcam-sim render-gauge`.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderGaugeArgs {
    /// A target set's truth.json: its camera, and the plane of its main image (the
    /// calibration's world frame), where the blocks lie. Needed for blocks; pins and
    /// plugs alone use the thread renderer's camera instead.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Which view's target plane holds the blocks (the calibration's --main-image).
    #[arg(long, default_value_t = 0)]
    pub main_image: usize,
    /// Output folder (created).
    #[arg(long, value_name = "DIR")]
    pub out_dir: PathBuf,
    /// Blocks: comma-separated length:MM and angle:DEG (rendered with --truth).
    #[arg(
        long,
        default_value = "length:5,length:8,length:20,angle:45,angle:60,angle:75"
    )]
    pub blocks: String,
    /// Poses (random in-plane rotation and offset) per position.
    #[arg(long, default_value_t = 3)]
    pub poses_per_position: usize,
    /// Gauge pins: true diameters, mm (repeat or comma-separate; gauge pins are
    /// 5-30 mm). Each lies along world x in the plate plane, longer than the field.
    #[arg(
        long,
        value_name = "MM",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub pin: Vec<f64>,
    /// Thread plug gauges: certified pitch diameter d2 (mm), optionally with the
    /// pitch (mm, default 2.54): the seed rod's form (60 deg, crest flat P/8, root
    /// radius P/8, thread height 17H/24) moved radially so its d2 is the certified one.
    #[arg(long, value_name = "D2[:PITCH]", value_delimiter = ',')]
    pub plug: Vec<String>,
    /// Plate Y of the pins' and plugs' axis, mm: one image per value (positions
    /// p1, p2, ..).
    #[arg(
        long,
        value_name = "MM",
        value_delimiter = ',',
        default_value = "0",
        allow_hyphen_values = true
    )]
    pub pin_offset: Vec<f64>,
    /// Pins and plugs: object-side pixel size at the world origin (mm/px).
    #[arg(long, default_value_t = crate::render::DEFAULT_MM_PER_PX, value_name = "MM")]
    pub mm_per_px: f64,
    /// Pins and plugs: image size WxH, px.
    #[arg(long, default_value = "5480x3648", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Pins and plugs: angle of the axis in the image (deg, counter-clockwise).
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "DEG",
        allow_hyphen_values = true
    )]
    pub axis_angle_deg: f64,
    /// Pins and plugs, telecentric: tilt ABOUT_X,ABOUT_Y (deg) of the view direction.
    #[arg(long, value_name = "AX,AY", value_parser = parse_pair, allow_hyphen_values = true)]
    pub tilt_deg: Option<[f64; 2]>,
    /// Lighting and sensor.
    #[command(flatten)]
    pub imaging: ImagingArgs,
    /// How the camera sees the pins and plugs (`--view`, `--camera-distance`,
    /// `--camera-tilt`; `--hand`, `--starts` shape the plugs). A gauge block is a flat
    /// object lying in the target plane, seen through the target set's own camera,
    /// so these flags do not change its images.
    #[command(flatten)]
    pub view: super::args::ViewArgs,
}

fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    let mut it = s.split(',').map(|v| v.trim().parse::<f64>());
    match (it.next(), it.next(), it.next()) {
        (Some(Ok(a)), Some(Ok(b)), None) if a.is_finite() && b.is_finite() => Ok([a, b]),
        _ => Err(format!("expected two numbers A,B, got {s:?}")),
    }
}

/// One rendered gauge image's truth.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct GaugeImageTruth {
    /// Image file name.
    pub image: String,
    /// `length` or `angle`.
    pub kind: String,
    /// True value (mm or degrees): the block is exact.
    pub nominal: f64,
    /// Position 1..=5 (seed Figure 6: centre, then the four quadrants).
    pub position: u32,
    /// The block.
    pub block: GaugeBlock,
    /// Where it lies in the plane.
    pub placement: Placement,
    /// Outline vertices in the plane, mm.
    pub outline_mm: Vec<[f64; 2]>,
}

fn parse_blocks(s: &str) -> Result<Vec<GaugeBlock>> {
    s.split(',')
        .map(|b| {
            let (k, v) = b.trim().split_once(':').ok_or_else(|| {
                SceneError::Camera(format!("`{b}`: expected length:MM or angle:DEG"))
            })?;
            let v: f64 = v
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite() && *x > 0.0)
                .ok_or_else(|| SceneError::Camera(format!("`{b}`: bad value")))?;
            match k {
                "length" => Ok(GaugeBlock::Length {
                    length_mm: v,
                    width_mm: 9.0,
                }),
                "angle" if v < 150.0 => Ok(GaugeBlock::Angle {
                    angle_deg: v,
                    side_a_mm: 16.0,
                    side_b_mm: 10.0,
                }),
                _ => Err(SceneError::Camera(format!(
                    "`{b}`: expected length:MM or angle:DEG < 150"
                ))
                .into()),
            }
        })
        .collect()
}

/// Renders the gauge set (see the module doc) and returns its truth.
pub fn render_gauge_set(
    dir: &std::path::Path,
    cam: &TargetCamera,
    plane: &TargetPose,
    blocks: &[GaugeBlock],
    per_position: usize,
    imaging: &Imaging,
    seed: u64,
) -> Result<Vec<GaugeImageTruth>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let (w, h) = (cam.width as f64, cam.height as f64);
    // Seed Figure 6: the centre, then the four quadrants.
    let spots = [[0.5, 0.5], [0.3, 0.3], [0.7, 0.3], [0.3, 0.7], [0.7, 0.7]];
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0067_6175_6765);
    let mut out = Vec::new();
    let mut k = 0u64;
    for block in blocks {
        let outline = block.outline();
        let n = outline.len() as f64;
        let cen = [
            outline.iter().map(|p| p[0]).sum::<f64>() / n,
            outline.iter().map(|p| p[1]).sum::<f64>() / n,
        ];
        let (kind, nominal) = match *block {
            GaugeBlock::Length { length_mm, .. } => ("length", length_mm),
            GaugeBlock::Angle { angle_deg, .. } => ("angle", angle_deg),
        };
        for (pi, spot) in spots.iter().enumerate() {
            let Some(centre) = cam.back_project(plane, spot[0] * (w - 1.0), spot[1] * (h - 1.0))
            else {
                bail!("position {}: its pixel does not see the plane", pi + 1);
            };
            for q in 0..per_position {
                let angle_deg: f64 = rng.random_range(0.0..360.0);
                let (s, c) = angle_deg.to_radians().sin_cos();
                let jitter = [rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)];
                let origin_mm = [
                    centre[0] + jitter[0] - (c * cen[0] - s * cen[1]),
                    centre[1] + jitter[1] - (s * cen[0] + c * cen[1]),
                ];
                let place = Placement {
                    origin_mm,
                    angle_deg,
                };
                let (img, poly) = render_gauge(
                    cam,
                    imaging,
                    plane,
                    block,
                    &place,
                    seed.wrapping_add(1000 + k),
                )?;
                k += 1;
                let letter = (b'a' + (q % 26) as u8) as char;
                let name = format!("{kind}_{nominal}_p{}_{letter}.png", pi + 1);
                let path = dir.join(&name);
                img.save(&path)
                    .with_context(|| format!("writing {}", path.display()))?;
                out.push(GaugeImageTruth {
                    image: name,
                    kind: kind.into(),
                    nominal,
                    position: pi as u32 + 1,
                    block: *block,
                    placement: place,
                    outline_mm: poly,
                });
            }
        }
    }
    let path = dir.join("gauge_truth.json");
    std::fs::write(&path, serde_json::to_string_pretty(&out)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(out)
}

/// One rendered pin or plug image (an entry of `pin_truth.json`).
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct PinImageTruth {
    /// Image file name.
    pub image: String,
    /// Its own truth file: a [`pin::PinTruth`] (pin) or the thread renderer's
    /// [`crate::render::Truth`] (plug).
    pub truth: String,
    /// `pin` or `plug`.
    pub kind: String,
    /// The true diameter (pin) or the certified pitch diameter d2 (plug), mm.
    pub nominal: f64,
    /// Position 1.. (the index in --pin-offset).
    pub position: u32,
    /// Pin: plate Y of the axis (mm); plug: 0 (its axis is the world x axis).
    pub axis_y_mm: f64,
    /// Plug: the axial phase (mm) of this position.
    pub phase_mm: f64,
    /// Pin: the diameter an uncorrected (planar) measurement sees in the plate, mm.
    pub apparent_mm: Option<f64>,
    /// `telecentric` or `pinhole`.
    pub projection: String,
}

/// The camera of pins and plugs from the flags (the thread renderer's
/// [`CameraParams`]).
pub fn gauge_camera(a: &RenderGaugeArgs) -> CameraParams {
    let im = &a.imaging;
    let mut scene = Scene {
        camera: CameraParams {
            width: a.size.0,
            height: a.size.1,
            mm_per_px: a.mm_per_px,
            axis_angle_deg: a.axis_angle_deg,
            tilt_deg: a.tilt_deg.unwrap_or([0.0, 0.0]),
            blur_px: im.blur_px,
            noise: im.noise,
            vignetting: im.vignetting,
            background: im.white,
            object: im.black,
            ..CameraParams::default()
        },
        ..Scene::default()
    };
    a.view.apply(&mut scene);
    scene.camera
}

/// A thread plug gauge of the seed rod's form (60 deg, crest flat P/8, root radius
/// P/8, thread height 17H/24) with pitch diameter `d2` (mm) and pitch `pitch` (mm).
pub fn plug_thread(d2: f64, pitch: f64) -> Result<ThreadParams, SceneError> {
    if !(d2.is_finite() && d2 > 0.0 && pitch.is_finite() && pitch > 0.0) {
        return Err(SceneError::Thread(format!(
            "plug d2 {d2} mm, pitch {pitch} mm: both must be > 0"
        )));
    }
    let h = crate::render::profile::UN_H_PER_P * pitch;
    // The basic form: d2 = d - 3H/4 with the crest truncated by H/8.
    let major = d2 + 0.75 * h;
    let mut t = ThreadParams {
        pitch_mm: pitch,
        major_mm: major,
        minor_mm: major - 2.0 * 17.0 / 24.0 * h,
        crest_flat_mm: pitch / 8.0,
        root_radius_mm: 0.125 * pitch,
        ..ThreadParams::default()
    };
    // A radial move of the whole form moves d2 by the same amount: one step is exact.
    let shift = d2 - Profile::new(&t)?.pitch_diameter();
    t.major_mm += shift;
    t.minor_mm += shift;
    Ok(t)
}

fn parse_plug(s: &str) -> Result<(f64, f64), SceneError> {
    let (d, p) = match s.split_once(':') {
        Some((d, p)) => (d, Some(p)),
        None => (s, None),
    };
    let num = |x: &str| x.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    let d2 =
        num(d).ok_or_else(|| SceneError::Thread(format!("--plug `{s}`: expected D2[:PITCH]")))?;
    let pitch = match p {
        Some(p) => num(p).ok_or_else(|| SceneError::Thread(format!("--plug `{s}`: bad pitch")))?,
        None => crate::render::profile::MM_PER_INCH / 10.0,
    };
    Ok((d2, pitch))
}

/// Renders gauge pins (true diameters, mm) and plug gauges (`(d2, pitch)`, mm), one
/// image per `offsets` entry each (pins: the axis at that plate Y; plugs: an axial
/// phase of `k P / n`), into `dir`; writes `pin_truth.json` and returns it.
#[allow(clippy::too_many_arguments)]
pub fn render_pin_set(
    dir: &std::path::Path,
    cam: &CameraParams,
    pins: &[f64],
    plugs: &[(f64, f64)],
    offsets: &[f64],
    light_gradient: f64,
    view: &super::args::ViewArgs,
    seed: u64,
) -> Result<Vec<PinImageTruth>> {
    // Everything is checked before the first image is written.
    for &d in pins {
        if !(d.is_finite() && d > 0.0) {
            return Err(SceneError::Camera(format!("pin diameter {d} mm: must be > 0")).into());
        }
        for &y in offsets {
            pin::cylinder_in_frame(cam, d, y).map_err(|e| match e {
                SceneError::Camera(m) => SceneError::Camera(format!("pin {m}")),
                e => e,
            })?;
        }
    }
    let mut threads = Vec::new();
    for &(d2, pitch) in plugs {
        let mut t = plug_thread(d2, pitch)?;
        let mut s = Scene {
            thread: t.clone(),
            camera: cam.clone(),
            ..Scene::default()
        };
        view.apply(&mut s);
        t.hand = s.thread.hand;
        t.starts = s.thread.starts;
        t.validate()?;
        pin::cylinder_in_frame(cam, t.major_mm, 0.0).map_err(|e| match e {
            SceneError::Camera(m) => SceneError::Camera(format!("plug's major diameter {m}")),
            e => e,
        })?;
        threads.push((d2, t));
    }
    if cam.view == View::Flat && !(pins.is_empty() && plugs.is_empty()) {
        return Err(
            SceneError::Camera("pins and plugs need --view telecentric or pinhole".into()).into(),
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let write_json = |name: &str, v: &dyn erased::Json| -> Result<()> {
        let path = dir.join(name);
        std::fs::write(&path, v.json()?).with_context(|| format!("writing {}", path.display()))
    };
    let mut out = Vec::new();
    let mut k = 0u64;
    for &d in pins {
        for (pi, &y) in offsets.iter().enumerate() {
            let pin = pin::Pin {
                diameter_mm: d,
                axis_y_mm: y,
            };
            let (img, truth) = pin::render_pin(cam, &pin, light_gradient, seed.wrapping_add(k))?;
            k += 1;
            let stem = format!("pin_{d}_p{}", pi + 1);
            let path = dir.join(format!("{stem}.png"));
            img.save(&path)
                .with_context(|| format!("writing {}", path.display()))?;
            write_json(&format!("{stem}.json"), &truth)?;
            out.push(PinImageTruth {
                image: format!("{stem}.png"),
                truth: format!("{stem}.json"),
                kind: "pin".into(),
                nominal: d,
                position: pi as u32 + 1,
                axis_y_mm: y,
                phase_mm: 0.0,
                apparent_mm: Some(truth.apparent_diameter_mm),
                projection: truth.projection.clone(),
            });
        }
    }
    for (d2, t) in &threads {
        let n = offsets.len().max(1) as f64;
        for pi in 0..offsets.len() {
            let phase = t.pitch_mm * pi as f64 / n;
            let scene = Scene {
                thread: ThreadParams {
                    phase_mm: phase,
                    ..t.clone()
                },
                camera: cam.clone(),
                seed: seed.wrapping_add(k),
                ..Scene::default()
            };
            k += 1;
            let (img, truth) = crate::render::render(&scene)?;
            let stem = format!("plug_{d2}_p{}", pi + 1);
            let path = dir.join(format!("{stem}.png"));
            img.save(&path)
                .with_context(|| format!("writing {}", path.display()))?;
            write_json(&format!("{stem}.json"), &truth)?;
            out.push(PinImageTruth {
                image: format!("{stem}.png"),
                truth: format!("{stem}.json"),
                kind: "plug".into(),
                nominal: truth.pitch_diameter_mm,
                position: pi as u32 + 1,
                axis_y_mm: 0.0,
                phase_mm: phase,
                apparent_mm: None,
                projection: truth.projection.clone(),
            });
        }
    }
    write_json("pin_truth.json", &out)?;
    Ok(out)
}

/// Serialising the truths behind one pointer type.
mod erased {
    /// Pretty JSON of a serialisable value.
    pub trait Json {
        /// The text.
        fn json(&self) -> anyhow::Result<String>;
    }
    impl<T: serde::Serialize> Json for T {
        fn json(&self) -> anyhow::Result<String> {
            Ok(serde_json::to_string_pretty(self)?)
        }
    }
}

/// Runs `threadcam-sim render-gauge`.
pub fn run_render_gauge(a: &RenderGaugeArgs) -> Result<()> {
    if a.truth.is_none() && a.pin.is_empty() && a.plug.is_empty() {
        return Err(SceneError::Camera(
            "nothing to render: give --truth (blocks), --pin or --plug".into(),
        )
        .into());
    }
    if a.pin_offset.is_empty()
        || a.pin_offset.len() > 26
        || a.pin_offset.iter().any(|y| !y.is_finite())
    {
        return Err(SceneError::Camera("--pin-offset: 1 to 26 finite numbers (mm)".into()).into());
    }
    let plugs = a
        .plug
        .iter()
        .map(|s| parse_plug(s))
        .collect::<Result<Vec<_>, _>>()?;
    let mut lines = Vec::new();
    if !a.pin.is_empty() || !plugs.is_empty() {
        let cam = gauge_camera(a);
        let out = render_pin_set(
            &a.out_dir,
            &cam,
            &a.pin,
            &plugs,
            &a.pin_offset,
            a.imaging.light_gradient,
            &a.view,
            a.imaging.seed,
        )?;
        lines.push(format!(
            "{} pin and plug images ({}) in {}; truth {}",
            out.len(),
            cam.view.name(),
            a.out_dir.display(),
            a.out_dir.join("pin_truth.json").display()
        ));
    }
    if let Some(truth_path) = &a.truth {
        let text = std::fs::read_to_string(truth_path)
            .with_context(|| format!("reading {}", truth_path.display()))?;
        let truth: TargetTruth = serde_json::from_str(&text)
            .map_err(|e| SceneError::Camera(format!("{}: {e}", truth_path.display())))?;
        let plane = truth
            .views
            .get(a.main_image)
            .ok_or_else(|| SceneError::Camera(format!("main image {} out of range", a.main_image)))?
            .pose;
        let blocks = parse_blocks(&a.blocks)?;
        if a.poses_per_position == 0 || a.poses_per_position > 26 {
            return Err(
                SceneError::Camera("--poses-per-position must be within 1..=26".into()).into(),
            );
        }
        let out = render_gauge_set(
            &a.out_dir,
            &truth.camera,
            &plane,
            &blocks,
            a.poses_per_position,
            &a.imaging.imaging(),
            a.imaging.seed,
        )?;
        lines.push(format!(
            "{} gauge images in {}; truth {}",
            out.len(),
            a.out_dir.display(),
            a.out_dir.join("gauge_truth.json").display()
        ));
    }
    for l in lines {
        println!("{l}");
    }
    Ok(())
}
