//! The simulated image sensors: [`FrameSource`]s that render each row when the
//! device reads it, so no frame buffer exists on either side.
//!
//! * [`RenderedSensor`] (the default of `threadcam-sim serve`): the synthetic camera
//!   of [`crate::render`], exact blur, noise, vignetting and contamination, a new
//!   noise seed per frame.
//! * [`SimSensor`]: a plain test pattern, a hard-edged 60 degree V thread with seeded
//!   noise, cheap to render (for link tests that only need grey levels).
//!
//! Pixel centre of column `x`, row `y` is at `(x, y)`.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use threadcam_firmware::FrameSource;

/// Scene of the simple simulated sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimScene {
    /// Sensor width in pixels.
    pub width: u16,
    /// Sensor height in pixels.
    pub height: u16,
    /// Background (backlight) grey level.
    pub background: u8,
    /// Object grey level.
    pub object: u8,
    /// Thread pitch in pixels.
    pub pitch_px: f64,
    /// Thread depth (crest to root) in pixels.
    pub depth_px: f64,
    /// Half the major diameter in pixels.
    pub half_major_px: f64,
    /// Noise amplitude: uniform in `-noise..=noise` grey levels.
    pub noise: u8,
    /// Noise seed.
    pub seed: u64,
}

impl SimScene {
    /// A scene scaled to a `width` x `height` sensor: the rod spans 60 % of the height.
    pub fn for_sensor(width: u16, height: u16) -> Self {
        let h = f64::from(height);
        SimScene {
            width,
            height,
            background: 220,
            object: 30,
            pitch_px: (h * 0.6 / 10.6).max(4.0),
            depth_px: (h * 0.6 / 10.6 * 0.6).max(2.0),
            half_major_px: h * 0.3,
            noise: 3,
            seed: 1,
        }
    }

    /// Distance of the profile's outline from the axis at axial position `x` for the
    /// upper (`upper = true`) or lower profile, in pixels: a symmetric V of the
    /// configured pitch and depth, the lower profile shifted by half a pitch.
    fn radius_at(&self, x: f64, upper: bool) -> f64 {
        let shift = if upper { 0.0 } else { 0.5 };
        let phase = (x / self.pitch_px + shift).rem_euclid(1.0);
        let tri = 1.0 - 2.0 * (phase - 0.5).abs(); // 0 at root, 1 at crest
        self.half_major_px - self.depth_px * (1.0 - tri)
    }
}

/// The simulated sensor.
pub struct SimSensor {
    scene: SimScene,
    row: u16,
    rng: ChaCha8Rng,
    frames: u64,
}

impl SimSensor {
    /// A sensor showing `scene`.
    pub fn new(scene: SimScene) -> Self {
        SimSensor {
            scene,
            row: 0,
            rng: ChaCha8Rng::seed_from_u64(scene.seed),
            frames: 0,
        }
    }

    /// Frames started so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }
}

impl FrameSource for SimSensor {
    type Error = ();

    fn size(&self) -> (u16, u16) {
        (self.scene.width, self.scene.height)
    }

    fn begin_frame(&mut self) -> Result<(), ()> {
        self.row = 0;
        self.frames += 1;
        Ok(())
    }

    fn read_row(&mut self, row: &mut [u8]) -> Result<(), ()> {
        let s = &self.scene;
        if self.row >= s.height {
            return Err(());
        }
        let axis = f64::from(s.height) / 2.0;
        let dy = f64::from(self.row) - axis;
        for (x, p) in row.iter_mut().enumerate() {
            let r = s.radius_at(x as f64, dy < 0.0);
            let base = if dy.abs() <= r {
                s.object
            } else {
                s.background
            };
            let n = if s.noise > 0 {
                self.rng
                    .random_range(-i16::from(s.noise)..=i16::from(s.noise))
            } else {
                0
            };
            *p = (i16::from(base) + n).clamp(0, 255) as u8;
        }
        self.row += 1;
        Ok(())
    }
}

/// The synthetic camera as a sensor: frame `k` is `scene` with seed `scene.seed + k`.
pub struct RenderedSensor {
    scene: crate::render::Scene,
    renderer: Option<crate::render::RowRenderer>,
    row: u32,
    frames: u64,
}

impl RenderedSensor {
    /// A sensor showing `scene` (checked here: a bad scene is an error now, not a
    /// sensor fault later).
    pub fn new(scene: crate::render::Scene) -> Result<Self, crate::render::SceneError> {
        crate::render::RowRenderer::new(&scene)?;
        Ok(RenderedSensor {
            scene,
            renderer: None,
            row: 0,
            frames: 0,
        })
    }

    /// Frames started so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }
}

impl FrameSource for RenderedSensor {
    type Error = ();

    fn size(&self) -> (u16, u16) {
        let c = &self.scene.camera;
        (
            u16::try_from(c.width).unwrap_or(u16::MAX),
            u16::try_from(c.height).unwrap_or(u16::MAX),
        )
    }

    fn begin_frame(&mut self) -> Result<(), ()> {
        let mut scene = self.scene.clone();
        scene.seed = scene.seed.wrapping_add(self.frames);
        self.renderer = Some(crate::render::RowRenderer::new(&scene).map_err(|_| ())?);
        self.row = 0;
        self.frames += 1;
        Ok(())
    }

    fn read_row(&mut self, row: &mut [u8]) -> Result<(), ()> {
        let r = self.renderer.as_ref().ok_or(())?;
        if self.row >= r.height() {
            return Err(());
        }
        r.render_row(self.row, row);
        self.row += 1;
        Ok(())
    }
}

/// Either sensor, chosen at start-up.
pub enum AnySensor {
    /// The synthetic camera.
    Rendered(Box<RenderedSensor>),
    /// The test pattern.
    Pattern(Box<SimSensor>),
}

impl AnySensor {
    /// Frames started so far.
    pub fn frames(&self) -> u64 {
        match self {
            AnySensor::Rendered(s) => s.frames(),
            AnySensor::Pattern(s) => s.frames(),
        }
    }
}

impl FrameSource for AnySensor {
    type Error = ();

    fn size(&self) -> (u16, u16) {
        match self {
            AnySensor::Rendered(s) => s.size(),
            AnySensor::Pattern(s) => s.size(),
        }
    }

    fn begin_frame(&mut self) -> Result<(), ()> {
        match self {
            AnySensor::Rendered(s) => s.begin_frame(),
            AnySensor::Pattern(s) => s.begin_frame(),
        }
    }

    fn read_row(&mut self, row: &mut [u8]) -> Result<(), ()> {
        match self {
            AnySensor::Rendered(s) => s.read_row(row),
            AnySensor::Pattern(s) => s.read_row(row),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silhouette_is_dark_on_the_axis_and_bright_outside() {
        let mut s = SimSensor::new(SimScene {
            noise: 0,
            ..SimScene::for_sensor(200, 100)
        });
        s.begin_frame().unwrap();
        let mut rows = vec![vec![0u8; 200]; 100];
        for r in rows.iter_mut() {
            s.read_row(r).unwrap();
        }
        assert!(rows[50].iter().all(|&p| p == 30), "axis row is object");
        assert!(rows[0].iter().all(|&p| p == 220), "top row is background");
        let dark: usize = rows.iter().flatten().filter(|&&p| p == 30).count();
        // Mean radius = half_major - depth/2 = 30 - 3.4/2: area ~ 200 * 2 * 28.3.
        let expect = 200.0 * 2.0 * (30.0 - s.scene.depth_px / 2.0);
        assert!(
            (dark as f64 - expect).abs() / expect < 0.03,
            "{dark} vs {expect}"
        );
        assert!(s.read_row(&mut rows[0]).is_err(), "no row past the frame");
    }
}
