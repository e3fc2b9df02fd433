//! `threadcam-sim serve`: the firmware's [`Device`] on a pseudo-terminal.
//!
//! ```text
//!  host ──► /dev/pts/N (slave) ══ pty ══ master ─► PtyLink (faults) ─► Device ◄─ SimSensor
//! ```

use crate::fault::FaultSpec;
use crate::link::PtyLink;
use crate::render::{Scene, SceneError};
use crate::sensor::{AnySensor, RenderedSensor, SimScene, SimSensor};
use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{ErrorType, InputPin, OutputPin};
use std::convert::Infallible;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;
use threadcam_firmware::device::DevicePipeline;
use threadcam_firmware::{Board, Device};

/// The board name the simulated device reports.
pub const SIM_BOARD: &str = "threadcam-sim";

/// What the simulated sensor shows.
#[derive(Clone, Debug)]
pub enum SensorScene {
    /// The synthetic camera (a thread with exact truth).
    Rendered(Box<Scene>),
    /// The plain test pattern.
    Pattern(SimScene),
}

impl SensorScene {
    /// The synthetic camera's default scene (the seed's rod) on a `width` x
    /// `height` sensor, the rod centred.
    pub fn rendered(width: u16, height: u16) -> Self {
        let mut scene = Scene::default();
        scene.camera.width = u32::from(width);
        scene.camera.height = u32::from(height);
        SensorScene::Rendered(Box::new(scene))
    }
}

/// How to run the simulated device.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// What the sensor sees.
    pub scene: SensorScene,
    /// Faults on the link.
    pub faults: FaultSpec,
    /// Also make a symlink at this path pointing to the pty.
    pub link: Option<PathBuf>,
}

impl Default for ServeOptions {
    fn default() -> Self {
        ServeOptions {
            scene: SensorScene::rendered(5480, 3648),
            faults: FaultSpec::default(),
            link: None,
        }
    }
}

/// Backlight strobe: counts its switch-ons so tests can see the light was used.
#[derive(Clone, Default)]
pub struct SimStrobe {
    on: Arc<AtomicBool>,
    flashes: Arc<AtomicU32>,
}

impl SimStrobe {
    /// Times the strobe was switched on.
    pub fn flashes(&self) -> u32 {
        self.flashes.load(Ordering::Relaxed)
    }
}

impl ErrorType for SimStrobe {
    type Error = Infallible;
}

impl OutputPin for SimStrobe {
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.on.store(false, Ordering::Relaxed);
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Infallible> {
        if !self.on.swap(true, Ordering::Relaxed) {
            self.flashes.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    }
}

/// Trigger input, driven from the simulator's side (tests, or a future
/// `--trigger-every`).
#[derive(Clone, Default)]
pub struct SimTrigger(Arc<AtomicBool>);

impl SimTrigger {
    /// Sets the input level.
    pub fn set(&self, high: bool) {
        self.0.store(high, Ordering::Relaxed);
    }
}

impl ErrorType for SimTrigger {
    type Error = Infallible;
}

impl InputPin for SimTrigger {
    fn is_high(&mut self) -> Result<bool, Infallible> {
        Ok(self.0.load(Ordering::Relaxed))
    }
    fn is_low(&mut self) -> Result<bool, Infallible> {
        Ok(!self.0.load(Ordering::Relaxed))
    }
}

/// Delays by sleeping.
pub struct StdDelay;

impl DelayNs for StdDelay {
    fn delay_ns(&mut self, ns: u32) {
        std::thread::sleep(Duration::from_nanos(u64::from(ns)));
    }
}

/// The device's millisecond clock: the host's monotonic clock since the device
/// started.
pub struct StdClock(std::time::Instant);

impl Default for StdClock {
    fn default() -> Self {
        StdClock(std::time::Instant::now())
    }
}

impl threadcam_firmware::Clock for StdClock {
    fn now_ms(&mut self) -> u32 {
        // Wrapping, as the trait allows.
        self.0.elapsed().as_millis() as u32
    }
}

/// What a finished run reports.
#[derive(Clone, Copy, Debug, Default)]
pub struct ServeReport {
    /// Bytes dropped and flipped by fault injection.
    pub faults: (u64, u64),
    /// Link errors the device loop saw (and survived).
    pub link_faults: u64,
    /// Sensor frames started.
    pub frames: u64,
}

/// A simulated device running on its own thread.
pub struct SimDevice {
    path: PathBuf,
    link: Option<PathBuf>,
    stop: Arc<AtomicBool>,
    strobe: SimStrobe,
    trigger: SimTrigger,
    thread: Option<JoinHandle<ServeReport>>,
}

impl SimDevice {
    /// The port path a host opens.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The strobe pin.
    pub fn strobe(&self) -> &SimStrobe {
        &self.strobe
    }

    /// The trigger input.
    pub fn trigger(&self) -> &SimTrigger {
        &self.trigger
    }

    /// Stops the device and returns its report.
    pub fn stop(mut self) -> ServeReport {
        self.halt()
    }

    fn halt(&mut self) -> ServeReport {
        self.stop.store(true, Ordering::Relaxed);
        let report = self
            .thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        if let Some(link) = self.link.take() {
            let _ = std::fs::remove_file(link);
        }
        report
    }
}

impl Drop for SimDevice {
    fn drop(&mut self) {
        self.halt();
    }
}

/// Errors starting the simulated device.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The pseudo-terminal could not be opened.
    #[error("cannot open a pseudo-terminal: {0}")]
    Pty(#[from] serialport::Error),
    /// The scene cannot be rendered.
    #[error("bad scene: {0}")]
    Scene(#[from] SceneError),
    /// The `--link` symlink could not be made.
    #[error("cannot create link {path}: {source}")]
    Link {
        /// The symlink path.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Starts the simulated device on a new pty, on its own thread.
pub fn spawn(opts: ServeOptions) -> Result<SimDevice, ServeError> {
    let frames = match opts.scene {
        SensorScene::Rendered(scene) => AnySensor::Rendered(Box::new(RenderedSensor::new(*scene)?)),
        SensorScene::Pattern(scene) => AnySensor::Pattern(Box::new(SimSensor::new(scene))),
    };
    let link = PtyLink::open(opts.faults)?;
    let path = link.path().to_path_buf();
    if let Some(l) = &opts.link {
        let _ = std::fs::remove_file(l);
        std::os::unix::fs::symlink(&path, l).map_err(|source| ServeError::Link {
            path: l.clone(),
            source,
        })?;
    }
    let stop = Arc::new(AtomicBool::new(false));
    let strobe = SimStrobe::default();
    let trigger = SimTrigger::default();
    let board = Board {
        link,
        frames,
        strobe: strobe.clone(),
        trigger: trigger.clone(),
        delay: StdDelay,
        clock: StdClock::default(),
        name: SIM_BOARD,
    };
    let stop_flag = stop.clone();
    let thread = std::thread::Builder::new()
        .name("threadcam-sim-device".into())
        .spawn(move || {
            let pipeline = Box::new(DevicePipeline::new());
            run_device(Device::new(board, pipeline), &stop_flag)
        })
        .map_err(|e| ServeError::Pty(e.into()))?;
    Ok(SimDevice {
        path,
        link: opts.link,
        stop,
        strobe,
        trigger,
        thread: Some(thread),
    })
}

type SimBoardDevice =
    Device<PtyLink, AnySensor, SimStrobe, SimTrigger, StdDelay, StdClock, Box<DevicePipeline>>;

fn run_device(mut dev: SimBoardDevice, stop: &AtomicBool) -> ServeReport {
    let mut link_faults = 0;
    while !stop.load(Ordering::Relaxed) {
        if let Err(e) = dev.poll() {
            // The device survives link failures; a real UART would report framing
            // or overrun errors here.
            link_faults += 1;
            eprintln!("threadcam-sim: {}", e.0);
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    let board = dev.board();
    ServeReport {
        faults: board.link.fault_counts(),
        link_faults,
        frames: board.frames.frames(),
    }
}
