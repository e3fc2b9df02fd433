//! `threadcam measure`: image files through the device's vision pipeline in-process,
//! or frames from a device over a serial port; mapped to mm; thread parameters,
//! verdicts, overlays, CSV rows and a batch summary (issue 4).
//!
//! Exit codes: 0 every image measured; 2 bad input (unreadable, empty or too wide
//! image, bad calibration or tolerance file, bad flag, port missing); 3 no thread
//! measured in an image (the message says which pipeline stage lost it), or a device
//! / link failure. With several images every image is tried; the exit code is that
//! of the last failure, each failure one line on stderr (the JSON array then holds
//! `{"image", "error"}` objects for them, the CSV an `error` row). A verdict of
//! `fail` is a measurement, not an error: exit 0.

use super::{PortArgs, print_json};
use crate::{BadInput, NotMeasured};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, PoisonError, mpsc};
use std::time::Instant;
use threadcam_host::calib::{Calibration, WorldMap};
use threadcam_host::measure::batch::{csv_header, csv_row, summarise};
use threadcam_host::measure::{
    self, HelixOptions, Mapping, MeasureError, Measurement, ThreadHand, format,
};
use threadcam_host::overlay;
use threadcam_host::tolerance::{self, Tolerance, Verdict};
use threadcam_protocol::AxisMode;
use threadcam_protocol::message::PixelFormat;

/// Axis direction to look for.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum AxisArg {
    /// Whichever direction has more flank points.
    Auto,
    /// Along the rows.
    Horizontal,
    /// Along the columns.
    Vertical,
}

/// Arguments of `threadcam measure`.
#[derive(clap::Args)]
pub struct Args {
    /// Image files or directories of them (PNG, TIFF, BMP, JPEG; 8 or 16 bit; grey,
    /// or colour converted with the device's integer weighted average 77/150/29).
    #[arg(
        value_name = "IMAGE",
        required_unless_present = "port",
        conflicts_with = "port"
    )]
    images: Vec<PathBuf>,
    /// Plain scale: world mm = pixel x S (a telecentric, aligned, undistorted camera).
    /// Within 1e-4..=10 mm/px (0.1 um to 10 mm per pixel: a microscope to a
    /// wide-field camera); anything else is refused.
    #[arg(
        long,
        value_name = "S",
        allow_hyphen_values = true,
        conflicts_with = "calibration",
        required_unless_present = "calibration"
    )]
    mm_per_px: Option<f64>,
    /// Calibration file (JSON: `homography`, optional `camera_matrix`, `distortion`):
    /// points are undistorted and mapped through H^-1.
    #[arg(long, value_name = "FILE")]
    calibration: Option<PathBuf>,
    /// Thread axis direction in the image [default: auto; with --port: the device's
    /// setting]. With --port a given value applies to these frames only (the
    /// device's stored configuration is not changed).
    #[arg(long, value_enum)]
    axis: Option<AxisArg>,
    /// Judge against a built-in tolerance table (`threadcam tolerances` lists them).
    #[arg(long, value_name = "NAME", conflicts_with = "tolerances")]
    standard: Option<String>,
    /// Judge against a tolerance file (TOML; `threadcam tolerances NAME --toml`
    /// writes one to start from).
    #[arg(long, value_name = "FILE")]
    tolerances: Option<PathBuf>,
    /// The measuring system's expanded (k = 2) uncertainty for lengths, um, added in
    /// quadrature to each frame's fit statistics for the verdict (overrides the
    /// tolerance file's `[uncertainty] length_um`), e.g. from `threadcam verify`.
    #[arg(long, value_name = "UM")]
    system_u_um: Option<f64>,
    /// The same for angles, deg (overrides `[uncertainty] angle_deg`).
    #[arg(long, value_name = "DEG")]
    system_u_deg: Option<f64>,
    /// Print JSON: one object per image, an array for several images.
    #[arg(long)]
    json: bool,
    /// Draw the measurement on the image and write it as PNG. With several images:
    /// OUT-STEM-IMAGESTEM.png beside OUT, one per image.
    #[arg(long, value_name = "OUT.png")]
    overlay: Option<PathBuf>,
    /// Write one CSV row per image (values and their k = 2 uncertainties).
    #[arg(long, value_name = "OUT.csv")]
    csv: Option<PathBuf>,
    /// Write the batch summary (n, mean, sigma, min, max, Cp, Cpk per parameter) as
    /// JSON. The text output prints it after the images whenever there are several.
    #[arg(long, value_name = "FILE")]
    summary_json: Option<PathBuf>,
    /// Measure frames from a device (camera or simulator) on this serial port
    /// instead of image files.
    #[arg(long, short, value_name = "PATH")]
    port: Option<PathBuf>,
    /// With --port: frames to trigger (at least 1).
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
    /// With --port: baud rate (ignored by pseudo-terminals and USB links).
    #[arg(long, default_value_t = 921_600, requires = "port")]
    baud: u32,
    /// Hand of the thread's helix (the outline of a helix depends on it under a
    /// perspective lens).
    #[arg(long, value_enum, default_value = "right")]
    hand: ThreadHand,
    /// Number of starts (the lead is starts x pitch), at least 1.
    #[arg(long, default_value_t = 1, value_name = "N")]
    starts: u32,
    /// A flat object (a profile template, a gauge block): no helix model, the outline
    /// is taken for the axial section.
    #[arg(long)]
    planar: bool,
    /// Root fillet radius of the helix model, mm (default 0: a sharp flat root). It
    /// matters only for tilted and perspective views.
    #[arg(long, value_name = "MM")]
    root_radius_mm: Option<f64>,
    /// Images measured at once, at least 1 [default: every core]; 1 measures them one
    /// after the other. The output is the same for every N (input order). Not with
    /// --port (a device's frames come one at a time).
    #[arg(long, value_name = "N", conflicts_with = "port", value_parser = clap::value_parser!(u32).range(1..))]
    jobs: Option<u32>,
}

/// The plain scales `--mm-per-px` takes, mm/px (issue 18 item 9: a scale of 1e154
/// overflowed every derived figure to null).
const MM_PER_PX_RANGE: (f64, f64) = (1e-4, 10.0);

/// The most starts `--starts` takes (as the simulator renders).
const MAX_STARTS: u32 = 64;

/// The thread model of the flags (bad input for `--starts 0`).
fn helix_options(args: &Args) -> Result<HelixOptions, BadInput> {
    if args.starts == 0 {
        return Err(BadInput(
            "--starts 0: a thread has at least one start".into(),
        ));
    }
    if args.starts > MAX_STARTS {
        return Err(BadInput(format!(
            "--starts {}: at most {MAX_STARTS} starts are modelled (the simulator's limit)",
            args.starts
        )));
    }
    if let Some(r) = args.root_radius_mm
        && !(r.is_finite() && r >= 0.0)
    {
        return Err(BadInput(format!(
            "--root-radius-mm {r}: must be a finite number >= 0"
        )));
    }
    Ok(HelixOptions {
        hand: args.hand,
        starts: args.starts,
        planar: args.planar,
        root_radius_mm: args.root_radius_mm,
    })
}

fn mapping(args: &Args) -> Result<Mapping, BadInput> {
    if let Some(path) = &args.calibration {
        let cal = Calibration::load(path).map_err(|e| BadInput(e.to_string()))?;
        let map = WorldMap::new(&cal).map_err(|e| BadInput(e.to_string()))?;
        return Ok(Mapping::Calibrated(Box::new(map)));
    }
    match args.mm_per_px {
        Some(s) if (MM_PER_PX_RANGE.0..=MM_PER_PX_RANGE.1).contains(&s) => Ok(Mapping::Scale(s)),
        Some(s) => Err(BadInput(format!(
            "--mm-per-px {s}: must be within {}..={} mm/px (0.1 um to 10 mm per pixel)",
            MM_PER_PX_RANGE.0, MM_PER_PX_RANGE.1
        ))),
        None => Err(BadInput("give --mm-per-px S or --calibration FILE".into())),
    }
}

fn tolerance_of(args: &Args) -> Result<Option<Tolerance>, BadInput> {
    let bad = |e: tolerance::ToleranceError| BadInput(e.to_string());
    let mut tol = match (&args.standard, &args.tolerances) {
        (Some(name), _) => tolerance::builtin(name).map_err(bad)?,
        (None, Some(path)) => Tolerance::load(path).map_err(bad)?,
        (None, None) => {
            if args.system_u_um.is_some() || args.system_u_deg.is_some() {
                return Err(BadInput(
                    "--system-u-um/--system-u-deg need --standard or --tolerances".into(),
                ));
            }
            return Ok(None);
        }
    };
    let check = |flag: &str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(BadInput(format!("{flag} {v}: must be finite and >= 0")))
        }
    };
    if let Some(u) = args.system_u_um {
        tol.system.length_mm = check("--system-u-um", u)? * 1e-3;
    }
    if let Some(u) = args.system_u_deg {
        tol.system.angle_deg = check("--system-u-deg", u)?;
    }
    Ok(Some(tol))
}

/// The image files named by the arguments: files as given, directories expanded to
/// their image files (sorted by name).
fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, BadInput> {
    const EXT: [&str; 6] = ["png", "tif", "tiff", "bmp", "jpg", "jpeg"];
    let mut out = vec![];
    for p in paths {
        if p.is_dir() {
            let rd = std::fs::read_dir(p).map_err(|e| BadInput(format!("{}: {e}", p.display())))?;
            let entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
            // Not searched, and said so (issue 18 messages).
            let mut subdirs: Vec<&PathBuf> = entries.iter().filter(|f| f.is_dir()).collect();
            subdirs.sort();
            for d in subdirs {
                eprintln!(
                    "threadcam: {}: a folder inside {}, not searched (give it as an argument to measure its images)",
                    threadcam_host::files::path_text(d),
                    p.display()
                );
            }
            let mut files: Vec<PathBuf> = entries
                .into_iter()
                .filter(|f| {
                    f.is_file()
                        && f.extension()
                            .and_then(|e| e.to_str())
                            .is_some_and(|e| EXT.contains(&e.to_ascii_lowercase().as_str()))
                })
                .collect();
            if files.is_empty() {
                return Err(BadInput(format!(
                    "{}: no image files ({})",
                    p.display(),
                    EXT.join(", ")
                )));
            }
            files.sort();
            out.extend(files);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// One frame to measure: where it came from and how to get its measurement.
struct Frame {
    name: String,
    /// The pixels, when known (files, injected frames): for the overlay.
    image: Option<image::GrayImage>,
    result: Result<Measurement, MeasureError>,
}

/// Everything the run writes, collected as frames come in.
struct Outputs<'a> {
    args: &'a Args,
    map: &'a Mapping,
    tol: Option<&'a Tolerance>,
    cal_name: Option<String>,
    objects: Vec<serde_json::Value>,
    csv: Vec<String>,
    results: Vec<Option<(Measurement, Option<Verdict>)>>,
    last_err: Option<anyhow::Error>,
    count: usize,
    /// The overlay of each image file, planned (and checked) before the first.
    overlays: Vec<PathBuf>,
    /// Every file read (no output may replace one).
    inputs: Vec<PathBuf>,
}

impl Outputs<'_> {
    fn take(
        &mut self,
        f: Frame,
        image_path: Option<&Path>,
        pb: &indicatif::ProgressBar,
    ) -> anyhow::Result<()> {
        match f.result {
            Ok(m) => {
                let verdict = self.tol.map(|t| tolerance::judge(t, &m));
                let mut overlay_path = None;
                if let Some(out) = &self.args.overlay {
                    let path = match self.overlays.get(self.results.len()) {
                        Some(p) => p.clone(),
                        None => {
                            let p = overlay::path_for(
                                out,
                                image_path.unwrap_or(Path::new(&f.name)),
                                self.count,
                            );
                            let inputs: Vec<&Path> =
                                self.inputs.iter().map(PathBuf::as_path).collect();
                            threadcam_host::files::refuse_overwrite(&[&p], &inputs)
                                .map_err(|e| BadInput(e.to_string()))?;
                            p
                        }
                    };
                    let blank;
                    let grey = match &f.image {
                        Some(g) => g,
                        None => {
                            // A device frame without pixels: features on dark grey.
                            blank =
                                image::GrayImage::from_pixel(m.width, m.height, image::Luma([40]));
                            &blank
                        }
                    };
                    let title = match &verdict {
                        Some(v) => format!("{}  ({})", f.name, v.standard),
                        None => f.name.clone(),
                    };
                    let img = overlay::draw(grey, &m, self.map, verdict.as_ref(), &title);
                    overlay::save(&img, &path).map_err(BadInput)?;
                    overlay_path = Some(path);
                }
                if self.args.json {
                    let mut o = format::json(
                        &f.name,
                        format::mapping_json(self.map, self.cal_name.as_deref()),
                        &m,
                    );
                    if let (Some(v), Some(obj)) = (&verdict, o.as_object_mut()) {
                        obj.insert("verdict".into(), serde_json::to_value(v)?);
                    }
                    if let (Some(p), Some(obj)) = (&overlay_path, o.as_object_mut()) {
                        obj.insert("overlay".into(), serde_json::json!(p.display().to_string()));
                    }
                    self.objects.push(o);
                } else {
                    let mut text = format::text(&f.name, &m);
                    if let Some(v) = &verdict {
                        text.push('\n');
                        text.push_str(&format::verdict_text(v));
                    }
                    if let Some(p) = &overlay_path {
                        text.push_str(&format!("\n  overlay: {}", p.display()));
                    }
                    pb.suspend(|| out!("{text}"));
                }
                self.csv.push(csv_row(&f.name, Ok((&m, verdict.as_ref()))));
                self.results.push(Some((m, verdict)));
            }
            Err(e) => {
                if self.args.json && self.count > 1 {
                    self.objects
                        .push(serde_json::json!({"image": f.name, "error": e.to_string()}));
                }
                self.csv.push(csv_row(&f.name, Err(&e.to_string())));
                self.results.push(None);
                if let Some(prev) = self.last_err.take() {
                    pb.suspend(|| eprintln!("threadcam: {prev:#}"));
                }
                self.last_err = Some(match e {
                    MeasureError::Image(e) => {
                        let msg = e.to_string();
                        if msg.starts_with(&f.name) {
                            BadInput(msg).into()
                        } else {
                            BadInput(format!("{}: {msg}", f.name)).into()
                        }
                    }
                    MeasureError::NoThread(_) | MeasureError::Inconsistent(_) => {
                        NotMeasured(format!("{}: {e}", f.name)).into()
                    }
                });
            }
        }
        Ok(())
    }
}

fn progress(n: usize) -> indicatif::ProgressBar {
    if n < 2 || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(n as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} images, {elapsed} elapsed, eta {eta}  {msg}",
    ) {
        pb.set_style(style);
    }
    pb
}

/// Runs `threadcam measure`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let map = mapping(args)?;
    let helix = helix_options(args)?;
    let tol = tolerance_of(args)?;
    let axis = args.axis.map(|a| match a {
        AxisArg::Auto => AxisMode::Auto,
        AxisArg::Horizontal => AxisMode::Horizontal,
        AxisArg::Vertical => AxisMode::Vertical,
    });
    let images = if args.port.is_some() {
        vec![]
    } else {
        expand(&args.images)?
    };
    let count = if args.port.is_some() {
        args.count as usize
    } else {
        images.len()
    };
    let overlays = match &args.overlay {
        Some(out) if args.port.is_none() => overlay::paths_for(out, &images),
        _ => vec![],
    };
    let inputs: Vec<PathBuf> = images
        .iter()
        .chain(&args.calibration)
        .chain(&args.tolerances)
        .chain(&args.inject)
        .cloned()
        .collect();
    refuse_overwrite(args, &overlays, &inputs)?;
    let mut o = Outputs {
        args,
        map: &map,
        tol: tol.as_ref(),
        cal_name: args.calibration.as_ref().map(|p| p.display().to_string()),
        objects: vec![],
        csv: vec![csv_header()],
        results: vec![],
        last_err: None,
        count,
        overlays,
        inputs,
    };
    let pb = progress(count);
    if let Some(port) = &args.port {
        from_device(args, port, axis, &map, &helix, &mut o, &pb)?;
    } else {
        let jobs = args.jobs.map_or_else(
            || std::thread::available_parallelism().map_or(1, usize::from),
            |n| usize::try_from(n).unwrap_or(usize::MAX),
        );
        let job = FileJob {
            axis: axis.unwrap_or(AxisMode::Auto),
            map: &map,
            helix: &helix,
            keep_image: args.overlay.is_some(),
        };
        from_files(&images, jobs, &job, &mut o, &pb)?;
    }
    pb.finish_and_clear();
    finish(args, o, tol.as_ref())
}

/// How each image file is measured (shared by the workers of a batch).
struct FileJob<'a> {
    axis: AxisMode,
    map: &'a Mapping,
    helix: &'a HelixOptions,
    /// Keep the decoded pixels in the frame (for its overlay).
    keep_image: bool,
}

impl FileJob<'_> {
    /// Reads and measures one image file: a pipeline of its own (boxed,
    /// [`measure::image::run`]) and the decoded image, both dropped on return unless
    /// the image is kept for the overlay.
    fn frame(&self, path: &Path) -> Frame {
        // Non-UTF-8 names escaped, not replaced (files::path_text).
        let name = threadcam_host::files::path_text(path);
        match measure::load_grey(path) {
            Ok(img) => {
                let result = measure::measure_grey_with(&img, self.axis, self.map, self.helix);
                Frame {
                    name,
                    image: self.keep_image.then_some(img),
                    result,
                }
            }
            Err(e) => Frame {
                name,
                image: None,
                result: Err(e.into()),
            },
        }
    }
}

/// Frames a batch may hold at once per worker: one being measured, one measured and
/// waiting for its turn in the input order.
const FRAMES_PER_WORKER: usize = 2;

/// The workers' shared state: how many frames the output has taken, and whether it
/// stopped early (an output could not be written).
struct Window {
    taken: usize,
    stop: bool,
}

/// Stops the other workers when one panics: they would otherwise wait for a window
/// that no longer moves, and the output for a frame that never comes.
struct StopOnPanic<'a>(&'a (Mutex<Window>, Condvar));

impl Drop for StopOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.0.lock().unwrap_or_else(PoisonError::into_inner).stop = true;
            self.0.1.notify_all();
        }
    }
}

/// Image files measured by `jobs` workers (`std::thread::scope`: a handful of coarse
/// jobs, no crate needed), their results taken in input order, so that everything
/// written is what one worker would have written. A worker starts frame `i` only when
/// `i < taken + FRAMES_PER_WORKER x jobs`: the frames held while an early slow one
/// holds the output up are bounded.
fn from_files(
    images: &[PathBuf],
    jobs: usize,
    job: &FileJob<'_>,
    o: &mut Outputs<'_>,
    pb: &indicatif::ProgressBar,
) -> anyhow::Result<()> {
    let jobs = jobs.clamp(1, images.len().max(1));
    if jobs == 1 {
        for path in images {
            pb.set_message(threadcam_host::files::path_text(path));
            o.take(job.frame(path), Some(path), pb)?;
            pb.inc(1);
        }
        return Ok(());
    }
    let limit = FRAMES_PER_WORKER.saturating_mul(jobs);
    let next = AtomicUsize::new(0);
    let window = (
        Mutex::new(Window {
            taken: 0,
            stop: false,
        }),
        Condvar::new(),
    );
    let lock = || window.0.lock().unwrap_or_else(PoisonError::into_inner);
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel::<(usize, Frame)>();
        for _ in 0..jobs {
            let tx = tx.clone();
            let (next, window) = (&next, &window);
            scope.spawn(move || {
                let _guard = StopOnPanic(window);
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(path) = images.get(i) else { break };
                    let mut w = window.0.lock().unwrap_or_else(PoisonError::into_inner);
                    while !w.stop && i >= w.taken.saturating_add(limit) {
                        w = window.1.wait(w).unwrap_or_else(PoisonError::into_inner);
                    }
                    if w.stop {
                        break;
                    }
                    drop(w);
                    // The receiver is gone only when the output stopped.
                    if tx.send((i, job.frame(path))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut done: BTreeMap<usize, Frame> = BTreeMap::new();
        let mut result = Ok(());
        for (i, path) in images.iter().enumerate() {
            pb.set_message(threadcam_host::files::path_text(path));
            let frame = loop {
                if let Some(f) = done.remove(&i) {
                    break Some(f);
                }
                match rx.recv() {
                    Ok((j, f)) => {
                        done.insert(j, f);
                    }
                    // Every worker ended without frame i: one panicked and stopped
                    // the others (the scope passes the panic on).
                    Err(_) => break None,
                }
            };
            let Some(frame) = frame else { break };
            if let Err(e) = o.take(frame, Some(path), pb) {
                result = Err(e);
                break;
            }
            pb.inc(1);
            lock().taken = i + 1;
            window.1.notify_all();
        }
        lock().stop = true;
        window.1.notify_all();
        drop(rx);
        result
    })
}

/// Refuses outputs that are inputs or named twice (issue 18 item 11), before anything
/// is measured or written.
fn refuse_overwrite(args: &Args, overlays: &[PathBuf], inputs: &[PathBuf]) -> Result<(), BadInput> {
    let mut outputs: Vec<&Path> = overlays.iter().map(PathBuf::as_path).collect();
    if overlays.is_empty()
        && let Some(p) = &args.overlay
    {
        outputs.push(p);
    }
    outputs.extend(args.csv.as_deref());
    outputs.extend(args.summary_json.as_deref());
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    threadcam_host::files::refuse_overwrite(&outputs, &inputs).map_err(|e| BadInput(e.to_string()))
}

/// Frames from a device: `--count` captures or injections of `--inject`.
fn from_device(
    args: &Args,
    port: &Path,
    axis: Option<AxisMode>,
    map: &Mapping,
    helix: &HelixOptions,
    o: &mut Outputs<'_>,
    pb: &indicatif::ProgressBar,
) -> anyhow::Result<()> {
    let inject = args
        .inject
        .as_deref()
        .map(|p| measure::load_grey(p).map_err(|e| BadInput(e.to_string())))
        .transpose()?;
    let dims = inject
        .as_ref()
        .map(|g| {
            let (w, h) = g.dimensions();
            // As the in-process run would (issue 18 messages: a 1 x 1 image was exit 2
            // in-process, exit 3 over the port).
            measure::image::check_geometry(w, h).map_err(|e| {
                BadInput(format!(
                    "{}: {e}",
                    args.inject.as_deref().unwrap_or(Path::new("")).display()
                ))
            })?;
            match (u16::try_from(w), u16::try_from(h)) {
                (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
                _ => Err(BadInput(format!("image size {w}x{h} not usable"))),
            }
        })
        .transpose()?;
    let mut client = PortArgs {
        port: port.to_path_buf(),
        timeout_ms: args.timeout_ms,
        retries: args.retries,
        baud: args.baud,
    }
    .connect()?;
    // An axis given on the command line, and the flank end trim the host measures
    // with, apply to these frames only (sent with each request): the device's stored
    // configuration is never changed.
    let mut stored = client.get_config()?;
    if let Some(axis) = axis {
        stored.axis = axis;
    }
    stored.vision.flank_end_trim = threadcam_protocol::config::MEASURING_FLANK_END_TRIM;
    let config = Some(stored);
    for _ in 0..args.count {
        let t0 = Instant::now();
        let features = match (&inject, dims) {
            (Some(g), Some((w, h))) => {
                client.inject_with(config, w, h, PixelFormat::Grey8, g.as_raw())?
            }
            _ => client.capture_with(config)?,
        };
        let name = match &args.inject {
            Some(p) => format!(
                "{} via {} frame {}",
                p.display(),
                port.display(),
                features.frame_id
            ),
            None => format!("{} frame {}", port.display(), features.frame_id),
        };
        let result = measure::measure_vision_with(
            features.vision,
            u32::from(features.width),
            u32::from(features.height),
            map,
            t0,
            helix,
        );
        // Overlays named after the frame (OUT-frameN.png), not the injected file: one per
        // frame.
        let tag = PathBuf::from(format!("frame{}", features.frame_id));
        o.take(
            Frame {
                name,
                image: inject.clone(),
                result,
            },
            Some(&tag),
            pb,
        )?;
        pb.inc(1);
    }
    Ok(())
}

fn finish(args: &Args, o: Outputs<'_>, tol: Option<&Tolerance>) -> anyhow::Result<()> {
    if let Some(path) = &args.csv {
        let mut text = o.csv.join("\n");
        text.push('\n');
        threadcam_host::files::write_atomic(path, text.as_bytes())
            .map_err(|e| BadInput(e.to_string()))?;
    }
    let results: Vec<_> = o
        .results
        .iter()
        .map(|r| r.as_ref().map(|(m, v)| (m, v.as_ref())))
        .collect();
    let summary = summarise(&results, tol);
    if let Some(path) = &args.summary_json {
        let text = serde_json::to_string_pretty(&summary)?;
        threadcam_host::files::write_atomic(path, text.as_bytes())
            .map_err(|e| BadInput(e.to_string()))?;
    }
    if args.json {
        if o.count == 1 && o.objects.len() == 1 {
            print_json(&o.objects[0])?;
        } else if o.count != 1 {
            print_json(&o.objects)?;
        }
    } else if o.count > 1 {
        out!("{}", summary.text());
    }
    o.last_err.map_or(Ok(()), Err)
}
