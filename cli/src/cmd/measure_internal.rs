//! `threadcam measure-internal`: internal-thread frames of the prism rig (issue 7 item
//! 4, seed 001): stripe centres, reconstruction through the calibrated rig (seed Eq.
//! 4-9), pitch, tooth height and taper as API 5B defines them, verdicts, overlays.
//!
//! Exit codes: 0 every image measured (a `fail` verdict is a measurement, not an
//! error); 2 bad input (unreadable image, bad calibration or limits file, bad option:
//! one line on stderr); 3 an image holds no measurable thread (the line says which
//! side and why). With several images every image is tried; the exit code is that of
//! the last failure, and the JSON array holds `{"image", "error"}` for failed ones.
//! With `--combine`: 0 when the combination is made (frames without a thread are
//! left out and named, on stderr and in the JSON); 2 bad input as above, or fewer
//! than 2 frames given; 3 fewer than 2 frames measured.

use super::print_json;
use crate::report::internal_thread;
use crate::{BadInput, NotMeasured};
use std::path::{Path, PathBuf};
use threadcam_host::measure::load_grey;
use threadcam_internal::TaperDirection;
use threadcam_internal::blur::BlurModel;
use threadcam_internal::overlay;
use threadcam_internal::verdict::InternalLimits;
use threadcam_internal::{
    CentreMode, Extractor, InternalMeasureError, InternalMeasurement, InternalRig, InternalRun,
    ProfileOptions, Reconstructor, StegerOptions, combine, measure_grey, revolution,
};

/// Stripe-centre extractor.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExtractorArg {
    /// The device's streaming fixed-point extractor (`threadcam_firmware::vision::stripe`),
    /// in-process: what the device reports in stripe mode.
    Device,
    /// The floating-point reference: local threshold + Steger's Hessian method
    /// (internal/src/steger/).
    Steger,
}

/// Where Steger's sub-pixel centre comes from (`internal/src/steger/`, module
/// doc; figures in BENCHMARKS.md).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CentreModeArg {
    /// Derivatives along the normal, the mirror's ghost fitted beside the stripe as a
    /// second, wider Gaussian and removed.
    Ghost,
    /// Derivatives along the normal, the background under the stripe fitted as a
    /// parabola and removed.
    GaussRamp,
    /// Derivatives along the normal, nothing removed.
    Normal,
    /// Steger's 2-D Hessian as published (curvature bias at the crests).
    Hessian,
    /// Derivatives along the normal on the image less the mirror's ghost as the rig
    /// predicts it (one offset of the ghost's plane, one peak and width per frame).
    RigGhost,
}

/// How Steger's centres are corrected for the lens blur (when the rig has
/// `psf_sigma_px`; `internal/src/blur/`, figures in BENCHMARKS.md, issue 19).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlurModelArg {
    /// The forward model of the lit band (the sheet's spread along the curve, the
    /// stripe's power measured from the frame, read as Steger reads it): tooth height
    /// about 2.3 um p95 on speckle-free frames against 8.2 with the local rule; no
    /// better under speckle; weaker where few crests and roots are seen.
    Forward,
    /// The blurred ring's shift at each centre's local curvature: the default; as good
    /// under speckle.
    Local,
}

impl CentreModeArg {
    /// The library's mode.
    pub fn mode(self) -> CentreMode {
        match self {
            CentreModeArg::GaussRamp => CentreMode::GaussRamp,
            CentreModeArg::Ghost => CentreMode::Ghost,
            CentreModeArg::Normal => CentreMode::Normal,
            CentreModeArg::Hessian => CentreMode::Hessian,
            CentreModeArg::RigGhost => CentreMode::RigGhost,
        }
    }
}

/// The device extractor's parameters with `--threshold` (a grey level) applied.
pub fn device_params(
    threshold: Option<f64>,
) -> Result<threadcam_protocol::config::StripeParams, BadInput> {
    let mut p = threadcam_protocol::config::StripeParams::default();
    if let Some(t) = threshold {
        if !(1.0..=254.0).contains(&t) {
            return Err(BadInput(
                "--threshold must be within 1..254 for the device".into(),
            ));
        }
        p.threshold = t.round() as u8;
        // Keep the configuration valid: the peak gate stays above the threshold.
        p.min_peak = p.min_peak.max(p.threshold.saturating_add(1));
    }
    Ok(p)
}

/// The options `measure-internal` and `measure-step` share: where the rig comes from
/// and which stripe extractor runs.
#[derive(clap::Args)]
pub struct RigArgs {
    /// Rig calibration (JSON: `camera_matrix`, `distortion`, `laser_plane`, `mirrors`,
    /// as `threadcam calibrate-internal` writes).
    #[arg(
        long,
        value_name = "FILE",
        conflicts_with = "truth_rig",
        required_unless_present = "truth_rig"
    )]
    calib: Option<PathBuf>,
    /// Take the rig from a simulator truth file (`threadcam-sim render-internal` or
    /// `render-internal-step` writes it beside the image): the exact rig, for
    /// simulator frames.
    #[arg(long, value_name = "TRUTH.json")]
    truth_rig: Option<PathBuf>,
    /// Stripe-centre extractor.
    #[arg(long, value_enum, default_value = "device")]
    pub extractor: ExtractorArg,
    /// With `--extractor steger`: Gaussian sigma (px). Default: 1.2 x the stripe's
    /// estimated sigma.
    #[arg(long, value_name = "PX")]
    stripe_sigma: Option<f64>,
    /// With `--extractor steger`: where the sub-pixel centre comes from.
    #[arg(long, value_enum, default_value = "rig-ghost")]
    pub centre_mode: CentreModeArg,
    /// With `--extractor steger` and a rig with `psf_sigma_px`: how the centres are
    /// corrected for the lens blur.
    #[arg(long, value_enum, default_value = "local")]
    pub blur_model: BlurModelArg,
    /// With `--extractor steger`: local threshold (grey levels above the 15x15 mean).
    /// Default: 20 % of the image's bright-to-median range. With `device`: the
    /// device's stripe threshold (grey level, default 40).
    #[arg(long, value_name = "LEVELS")]
    threshold: Option<f64>,
}

impl RigArgs {
    /// The rig, ready to reconstruct ([`load_rig`]).
    pub fn rig(&self) -> Result<Reconstructor, BadInput> {
        load_rig(self.calib.as_deref(), self.truth_rig.as_deref())
    }

    /// The extractor the options name.
    pub fn extractor(&self) -> Result<Extractor, BadInput> {
        Ok(match self.extractor {
            ExtractorArg::Steger => Extractor::Steger(StegerOptions {
                sigma_px: self.stripe_sigma,
                threshold: self.threshold,
                mode: self.centre_mode.mode(),
                blur_model: match self.blur_model {
                    BlurModelArg::Forward => BlurModel::Forward,
                    BlurModelArg::Local => BlurModel::Local,
                },
                ..StegerOptions::default()
            }),
            ExtractorArg::Device => Extractor::Device(device_params(self.threshold)?),
        })
    }
}

/// Arguments of `threadcam measure-internal`.
#[derive(clap::Args)]
pub struct Args {
    /// Frames of the laser stripes through the prism (PNG, TIFF, BMP, JPEG; grey).
    #[arg(
        value_name = "IMAGE",
        required_unless_present = "port",
        conflicts_with = "port"
    )]
    images: Vec<PathBuf>,
    /// Measure frames from a device (camera or simulator) on this serial port: the
    /// frames are processed in stripe mode, asked for with each request (the
    /// device's stored configuration is not changed, so nothing needs restoring,
    /// even after Ctrl-C or a kill), captured (or `--inject`ed), and their stripe
    /// points fetched page by page. Requires `--extractor device` (the device's own extractor).
    #[arg(long, value_name = "PATH")]
    port: Option<PathBuf>,
    /// With --port: frames to capture (at least 1).
    #[arg(long, default_value_t = 1, requires = "port", value_parser = clap::value_parser!(u32).range(1..))]
    count: u32,
    /// With --port: send this image to the device instead of using its sensor.
    #[arg(long, value_name = "IMAGE", requires = "port")]
    inject: Option<PathBuf>,
    /// With --port: answer timeout per attempt, milliseconds.
    #[arg(long, default_value_t = 1000, value_name = "MS", requires = "port")]
    timeout_ms: u64,
    /// With --port: resends after the first attempt (0..=100).
    #[arg(long, default_value_t = 4, requires = "port", value_parser = super::retries_range())]
    retries: u32,
    #[command(flatten)]
    rig: RigArgs,
    /// Threads of the "pitch over N threads" figure (the seed, after API: 10).
    #[arg(long, value_name = "N", default_value_t = 10)]
    threads: u32,
    /// Limits (JSON: `pitch_mm`, `taper_mm_per_m`, `tooth_height_mm`,
    /// `lead_deviation_mm`, each `[min, max]`). Default: the built-in API 5B 8-round
    /// table (see `internal/src/tolerance.rs` for its sources).
    #[arg(long, value_name = "FILE")]
    limits: Option<PathBuf>,
    /// Print JSON: one object per image, an array for several (with `--combine`: one
    /// object, the combination, with each frame's figures in `frames.each`).
    #[arg(long)]
    json: bool,
    /// Draw the stripe, apexes, crest/root lines and the profile plot; PNG. With
    /// several images: OUT-STEM-IMAGESTEM.png beside OUT.
    #[arg(long, value_name = "OUT.png")]
    overlay: Option<PathBuf>,
    /// The frames (images, or `--port --count N` captures) are one coupling at
    /// several rotations (a revolution on the lathe): report one measurement, the
    /// means over the frames with the standard error of their scatter, and its
    /// verdict (internal/src/revolution.rs). Frames without a thread are left
    /// out and named; an outlying frame is rejected and named. Needs 2 frames or more.
    #[arg(long)]
    combine: bool,
    /// The end the coupling should open towards: `towards` the camera (its wide end
    /// faces the camera, the seed's rig) or `away`. A measured direction that differs
    /// is flagged: a warning on stderr and `taper_direction_mismatch: true` in the
    /// JSON (the verdict judges the taper's magnitude either way).
    #[arg(long, value_enum, value_name = "towards|away")]
    expect_opening: Option<ExpectOpening>,
}

/// `--expect-opening`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ExpectOpening {
    /// The diameter grows towards the camera.
    Towards,
    /// The diameter grows away from the camera.
    Away,
}

impl ExpectOpening {
    fn direction(self) -> TaperDirection {
        match self {
            ExpectOpening::Towards => TaperDirection::OpeningTowardsCamera,
            ExpectOpening::Away => TaperDirection::Away,
        }
    }
}

/// Adds the taper direction keys to a result object (`taper_direction`, and with
/// `--expect-opening` `taper_direction_expected` and `taper_direction_mismatch`);
/// warns on stderr on a mismatch.
fn with_taper_direction(
    mut o: serde_json::Value,
    name: &str,
    dir: TaperDirection,
    expected: Option<ExpectOpening>,
) -> serde_json::Value {
    if let Some(obj) = o.as_object_mut() {
        obj.insert("taper_direction".into(), serde_json::json!(dir.name()));
        if let Some(e) = expected {
            obj.insert(
                "taper_direction_expected".into(),
                serde_json::json!(e.direction().name()),
            );
            obj.insert(
                "taper_direction_mismatch".into(),
                serde_json::json!(e.direction() != dir),
            );
        }
    }
    warn_direction(name, dir, expected);
    o
}

/// The stderr warning of a taper direction that is not the expected one.
fn warn_direction(name: &str, dir: TaperDirection, expected: Option<ExpectOpening>) {
    if let Some(e) = expected
        && e.direction() != dir
    {
        eprintln!(
            "threadcam: {name}: taper direction {} but --expect-opening {}: the coupling is mounted the other way round, or it is not the expected part",
            dir.name(),
            match e {
                ExpectOpening::Towards => "towards",
                ExpectOpening::Away => "away",
            }
        );
    }
}

/// The measured frames of a `--combine` run, and those that gave no thread.
#[derive(Default)]
struct Frames {
    /// Name, measurement, overlay written.
    measured: Vec<(String, InternalMeasurement, Option<PathBuf>)>,
    /// Name, why it has no thread (without the name).
    failed: Vec<(String, String)>,
}

impl Frames {
    /// The frames left out, on stderr.
    fn say_failed(&self) {
        crate::report::combined::say_left_out(&self.failed);
    }

    /// Combines and reports (`--combine`); exit 3 when too few frames are usable.
    fn report(&self, args: &Args, limits: &InternalLimits) -> anyhow::Result<()> {
        self.say_failed();
        let ms: Vec<&InternalMeasurement> = self.measured.iter().map(|(_, m, _)| m).collect();
        let c = combine(&ms).map_err(|e| NotMeasured(format!("--combine: {e}")))?;
        let p = &c.parameters;
        let verdict = limits.verdict_of(p);
        if !c.independent {
            eprintln!(
                "threadcam: --combine: the frames scatter far less than one frame's own uncertainty (the same speckle: did the coupling turn between them?); one frame's standard error is kept"
            );
        }
        if args.json {
            let doc = internal_thread::combined_json(&c, &verdict, &self.measured, &self.failed);
            print_json(&with_taper_direction(
                doc,
                "--combine",
                p.taper_direction,
                args.expect_opening,
            ))?;
        } else {
            warn_direction("--combine", p.taper_direction, args.expect_opening);
            let t = internal_thread::combined_text(&c, &verdict, &self.measured, &self.failed);
            out!("{t}");
        }
        Ok(())
    }
}

/// A frame of another size than the rig was calibrated for is bad input (issue 18
/// item 8): its pixels are not the calibration's.
pub fn check_rig_size(rec: &Reconstructor, size: (u32, u32), name: &str) -> Result<(), BadInput> {
    match rec.rig().image_size {
        Some((w, h)) if (w, h) != size => Err(BadInput(format!(
            "{name}: image size {}x{} does not match the rig calibration's image_size {w}x{h}",
            size.0, size.1
        ))),
        _ => Ok(()),
    }
}

/// The rig of `--calib FILE` (a calibration file) or `--truth-rig FILE` (a
/// simulator truth file), ready to reconstruct; shared with `measure-step`.
pub fn load_rig(calib: Option<&Path>, truth_rig: Option<&Path>) -> Result<Reconstructor, BadInput> {
    let (path, truth) = match (calib, truth_rig) {
        (Some(p), _) => (p, false),
        (None, Some(p)) => (p, true),
        (None, None) => return Err(BadInput("give --calib FILE or --truth-rig FILE".into())),
    };
    let text = threadcam_host::files::read_to_string(path).map_err(|e| BadInput(e.to_string()))?;
    let rig = if truth {
        InternalRig::from_truth_json_str(&text)
    } else {
        InternalRig::from_json_str(&text)
    }
    .map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
    Reconstructor::new(&rig).map_err(|e| BadInput(format!("{}: {e}", path.display())))
}

fn limits_of(args: &Args) -> Result<InternalLimits, BadInput> {
    match &args.limits {
        None => Ok(InternalLimits::api_5b_8rd()),
        Some(p) => {
            let text =
                threadcam_host::files::read_to_string(p).map_err(|e| BadInput(e.to_string()))?;
            InternalLimits::from_json_str(&text)
                .map_err(|e| BadInput(format!("{}: {e}", p.display())))
        }
    }
}

/// Runs `threadcam measure-internal`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let rec = args.rig.rig()?;
    let limits = limits_of(args)?;
    if args.threads == 0 {
        return Err(BadInput("--threads must be >= 1".into()).into());
    }
    let extractor = args.rig.extractor()?;
    let given = if args.port.is_some() {
        args.count as usize
    } else {
        args.images.len()
    };
    if args.combine && given < revolution::MIN_FRAMES {
        return Err(BadInput(format!(
            "--combine needs at least {} frames (images, or --count with --port)",
            revolution::MIN_FRAMES
        ))
        .into());
    }
    let opt = ProfileOptions {
        lead_threads: args.threads,
        ..ProfileOptions::default()
    };
    // The overlays, planned and checked against every input before anything is
    // written (issue 18 item 11).
    let overlays = match &args.overlay {
        Some(out) if args.port.is_some() => {
            let tags: Vec<PathBuf> = (1..=args.count)
                .map(|i| PathBuf::from(format!("frame{i}")))
                .collect();
            (1..=tags.len())
                .map(|i| threadcam_host::overlay::path_for(out, &tags[i - 1], tags.len()))
                .collect()
        }
        Some(out) => threadcam_host::overlay::paths_for(out, &args.images),
        None => vec![],
    };
    {
        let inputs: Vec<&Path> = args
            .images
            .iter()
            .chain(&args.rig.calib)
            .chain(&args.rig.truth_rig)
            .chain(&args.limits)
            .chain(&args.inject)
            .map(PathBuf::as_path)
            .collect();
        let outputs: Vec<&Path> = overlays.iter().map(PathBuf::as_path).collect();
        threadcam_host::files::refuse_overwrite(&outputs, &inputs)
            .map_err(|e| BadInput(e.to_string()))?;
    }
    if let Some(port) = &args.port {
        let Extractor::Device(params) = extractor else {
            return Err(BadInput(
                "--port measures with the device's extractor: drop --extractor steger".into(),
            )
            .into());
        };
        return from_device(args, port, &params, &rec, &limits, &opt);
    }
    let count = args.images.len();
    let mut objects = vec![];
    let mut last_err: Option<anyhow::Error> = None;
    let mut frames = Frames::default();
    for (k, path) in args.images.iter().enumerate() {
        let name = path.display().to_string();
        let result = load_grey(path)
            .map_err(|e| anyhow::Error::from(BadInput(e.to_string())))
            .and_then(|img| {
                check_rig_size(&rec, img.dimensions(), &name)?;
                Ok(img)
            })
            .and_then(|img| {
                measure_grey(&img, &rec, &extractor, &opt)
                    .map(|run| (img, run))
                    .map_err(|e| match e {
                        InternalMeasureError::Extract(e) => BadInput(format!("{name}: {e}")).into(),
                        InternalMeasureError::Profile(e) => {
                            NotMeasured(format!("{name}: no thread measured: {e}")).into()
                        }
                    })
            });
        match result {
            Ok((img, run)) => {
                let overlay_path = args.overlay.as_ref().map(|out| {
                    overlays
                        .get(k)
                        .cloned()
                        .unwrap_or_else(|| threadcam_host::overlay::path_for(out, path, count))
                });
                let frame = Frame {
                    name,
                    run,
                    image: Some(&img),
                    overlay: overlay_path,
                    device_stripe: None,
                };
                take(args, &limits, &rec, frame, &mut frames, &mut objects)?;
            }
            Err(e) if args.combine && e.downcast_ref::<NotMeasured>().is_some() => {
                let why = crate::report::combined::left_out_reason(&name, &e);
                frames.failed.push((name, why));
            }
            Err(e) => {
                if args.json && count > 1 {
                    objects.push(serde_json::json!({"image": name, "error": format!("{e:#}")}));
                }
                if let Some(prev) = last_err.take() {
                    eprintln!("threadcam: {prev:#}");
                }
                last_err = Some(e);
            }
        }
    }
    if args.combine {
        // Bad input (an unreadable image) is not combined around: exit 2.
        if let Some(e) = last_err {
            frames.say_failed();
            return Err(e);
        }
        return frames.report(args, &limits);
    }
    if args.json {
        if count == 1 {
            if let Some(o) = objects.first() {
                print_json(o)?;
            }
        } else {
            print_json(&objects)?;
        }
    }
    last_err.map_or(Ok(()), Err)
}

/// `--port`: frames measured by the device in stripe mode, points fetched by page.
fn from_device(
    args: &Args,
    port: &Path,
    params: &threadcam_protocol::config::StripeParams,
    rec: &Reconstructor,
    limits: &InternalLimits,
    opt: &ProfileOptions,
) -> anyhow::Result<()> {
    use threadcam_protocol::message::PixelFormat;
    let inject = args
        .inject
        .as_deref()
        .map(|p| load_grey(p).map_err(|e| BadInput(e.to_string())))
        .transpose()?;
    let dims = match &inject {
        Some(g) => {
            let (w, h) = g.dimensions();
            match (u16::try_from(w), u16::try_from(h)) {
                (Ok(w), Ok(h)) if w > 0 && h > 0 => Some((w, h)),
                _ => return Err(BadInput(format!("image size {w}x{h} not usable")).into()),
            }
        }
        None => None,
    };
    let mut client = super::PortArgs {
        port: port.to_path_buf(),
        timeout_ms: args.timeout_ms,
        retries: args.retries,
        baud: 921_600,
    }
    .connect()?;
    // Stripe mode per request (`CaptureWith` / `InjectBeginWith`), not by
    // `SetConfig`: the stored configuration is never changed, so an interrupted or
    // killed run leaves nothing to restore.
    let stripe = threadcam_protocol::Config {
        mode: threadcam_protocol::Mode::Stripe,
        stripe: *params,
        ..client.get_config()?
    };
    let info = client.info();
    stripe
        .validate(info.sensor_width, info.sensor_height)
        .map_err(|e| BadInput(format!("stripe configuration rejected: {e}")))?;
    // The correction follows the threshold the device applies: the one sent.
    let params = &stripe.stripe;
    (|| -> anyhow::Result<()> {
        let mut objects = vec![];
        let mut frames = Frames::default();
        for i in 0..args.count {
            let f = match (&inject, dims) {
                (Some(g), Some((w, h))) => {
                    client.inject_with(Some(stripe), w, h, PixelFormat::Grey8, g.as_raw())?
                }
                _ => client.capture_with(Some(stripe))?,
            };
            check_rig_size(
                rec,
                (u32::from(f.width), u32::from(f.height)),
                &port.display().to_string(),
            )?;
            let points = client.stripe_points(&f)?;
            // The points are in the frame's pixels.
            let size = (u32::from(f.width), u32::from(f.height));
            let (px, ghost_correction) =
                threadcam_internal::device_centres(&points, rec, params, size);
            let name = match &args.inject {
                Some(p) => format!("{} (frame {} of the device)", p.display(), f.frame_id),
                None => format!("{} frame {}", port.display(), f.frame_id),
            };
            let run =
                match threadcam_internal::measure_device_centres(px, ghost_correction, rec, opt) {
                    Ok(r) => r,
                    Err(e) if args.combine => {
                        frames
                            .failed
                            .push((name, format!("no thread measured: {e}")));
                        continue;
                    }
                    Err(e) => {
                        return Err(NotMeasured(format!("{name}: no thread measured: {e}")).into());
                    }
                };
            let overlay_path = match (&args.overlay, &inject) {
                (Some(out), Some(_)) => Some(threadcam_host::overlay::path_for(
                    out,
                    Path::new(&format!("frame{}", i + 1)),
                    args.count as usize,
                )),
                _ => None,
            };
            let frame = Frame {
                name,
                run,
                image: inject.as_ref(),
                overlay: overlay_path,
                device_stripe: Some(serde_json::json!(f.stripe)),
            };
            take(args, limits, rec, frame, &mut frames, &mut objects)?;
        }
        if args.combine {
            return frames.report(args, limits);
        }
        if args.json {
            if let [o] = &objects[..] {
                print_json(o)?;
            } else {
                print_json(&objects)?;
            }
        }
        Ok(())
    })()
}

/// One measured frame, before its verdict and output.
struct Frame<'a> {
    name: String,
    run: InternalRun,
    /// The frame's pixels, when known (the overlay is drawn on them).
    image: Option<&'a image::GrayImage>,
    /// Where its overlay goes (`--overlay`, and pixels to draw it on).
    overlay: Option<PathBuf>,
    /// The device's stripe header (`--port`): a key of the JSON object.
    device_stripe: Option<serde_json::Value>,
}

/// A measured frame's verdict, overlay and output, the same for image files and
/// frames from a device: kept for `--combine`, a JSON object in `objects`, or text.
fn take(
    args: &Args,
    limits: &InternalLimits,
    rec: &Reconstructor,
    f: Frame<'_>,
    frames: &mut Frames,
    objects: &mut Vec<serde_json::Value>,
) -> anyhow::Result<()> {
    let Frame {
        name,
        run,
        image,
        overlay: overlay_to,
        device_stripe,
    } = f;
    let verdict = limits.verdict(&run.measurement);
    let mut overlay_path = None;
    if let (Some(p), Some(img)) = (overlay_to, image) {
        let pic = overlay::draw(img, &run, rec, Some(&verdict), &name);
        threadcam_host::overlay::save(&pic, &p).map_err(BadInput)?;
        overlay_path = Some(p);
    }
    if args.combine {
        frames.measured.push((name, run.measurement, overlay_path));
    } else if args.json {
        let mut o = with_taper_direction(
            internal_thread::json(&name, &run, &verdict, overlay_path.as_deref()),
            &name,
            run.measurement.taper_direction,
            args.expect_opening,
        );
        if let (Some(stripe), Some(obj)) = (device_stripe, o.as_object_mut()) {
            obj.insert("device_stripe".into(), stripe);
        }
        objects.push(o);
    } else {
        warn_direction(&name, run.measurement.taper_direction, args.expect_opening);
        let mut t = internal_thread::text(&name, &run, &verdict);
        if let Some(p) = &overlay_path {
            t.push_str(&format!("\n  overlay: {}", p.display()));
        }
        out!("{t}");
    }
    Ok(())
}
