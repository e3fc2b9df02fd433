//! Frames: a sensor capture (strobe, the board's rows through the engine), the
//! start and end of a frame (configuration, ROI, features, frame id), a sensor
//! fault.

use super::*;

impl<P: BorrowMut<DevicePipeline>> Core<P> {
    /// A sensor capture asked for by the host, with `config`: refused while an
    /// injected frame is open.
    pub(super) fn capture_request<L, F, S, T, D, C>(
        &mut self,
        id: u32,
        config: Config,
        board: &mut Board<L, F, S, T, D, C>,
    ) -> Answer
    where
        F: FrameSource,
        S: OutputPin,
        D: DelayNs,
    {
        if self.injection.is_some() {
            ResponseBody::Error(DeviceError::Busy)
        } else {
            self.capture(board, Source::Sensor, config, Some(id))
        }
    }

    /// The ROI of `config` for a `width` x `height` frame, if it fits.
    pub(super) fn roi_for(config: &Config, width: u16, height: u16) -> Option<Roi> {
        match config.roi {
            None => Some(full_roi((width, height))),
            Some(roi) => roi.fits(width, height).then_some(roi),
        }
    }

    pub(super) fn next_frame_id(&self) -> u32 {
        self.frame_counter.wrapping_add(1).max(1)
    }

    pub(super) fn capture<L, F, S, T, D, C>(
        &mut self,
        board: &mut Board<L, F, S, T, D, C>,
        source: Source,
        config: Config,
        request_id: Option<u32>,
    ) -> Answer
    where
        F: FrameSource,
        S: OutputPin,
        D: DelayNs,
    {
        let (width, height) = board.frames.size();
        let roi = match Self::roi_for(&config, width, height) {
            Some(roi) if usize::from(width) <= MAX_FRAME_WIDTH => roi,
            _ => return self.sensor_fault(),
        };
        self.start_frame(roi, config);
        let Some(row) = self.row.get_mut(..usize::from(width)) else {
            return self.sensor_fault();
        };
        // Light on for the exposure; off again even if the sensor fails.
        let exposed = board.strobe.set_high().is_ok() && board.frames.begin_frame().is_ok();
        board.delay.delay_us(self.frame_config.strobe_us);
        let off = board.strobe.set_low().is_ok();
        if !exposed || !off {
            return self.sensor_fault();
        }
        for y in 0..height {
            if board.frames.read_row(row).is_err() {
                return self.sensor_fault();
            }
            self.accumulator.push_row(y, row);
            self.pipeline.borrow_mut().push_row(y, row);
        }
        self.stats.frames_from_sensor = self.stats.frames_from_sensor.saturating_add(1);
        self.finish_frame(source, width, height, request_id)
    }

    /// Resets the statistics and the vision pipeline for a frame of `roi` processed
    /// with `config`. A ROI the pipeline cannot take (narrower than its kernels)
    /// gives statistics only.
    pub(super) fn start_frame(&mut self, roi: Roi, config: Config) {
        self.stripe_frame = None;
        self.accumulator = FrameStatsAccumulator::new(roi);
        self.frame_config = config;
        let _ = self.pipeline.borrow_mut().begin(&config, roi);
    }

    pub(super) fn sensor_fault(&mut self) -> Answer {
        self.stats.sensor_faults = self.stats.sensor_faults.saturating_add(1);
        ResponseBody::Error(DeviceError::SensorFault)
    }

    /// Ends the frame in progress: its features into `self.features`, started by
    /// request `request_id` (`None`: by the trigger).
    pub(super) fn finish_frame(
        &mut self,
        source: Source,
        width: u16,
        height: u16,
        request_id: Option<u32>,
    ) -> Answer {
        self.frame_counter = self.next_frame_id();
        self.features_request = request_id;
        self.stats.frames_processed = self.stats.frames_processed.saturating_add(1);
        let stats = self.accumulator.finish();
        let threshold = match self.frame_config.threshold {
            ThresholdMode::Otsu => stats.otsu_threshold,
            ThresholdMode::Fixed { level } => level,
            // Until the vision core provides local levels: the midpoint of the
            // frame's darkest and brightest level.
            ThresholdMode::LocalMidpoint => {
                let mid = u16::from(stats.min)
                    .saturating_add(u16::from(stats.max))
                    .div_ceil(2);
                u8::try_from(mid).unwrap_or(u8::MAX)
            }
        };
        // Written in place: the features (about 11 KB) never travel the stack.
        let f = &mut self.features;
        f.frame_id = self.frame_counter;
        f.source = source;
        f.width = width;
        f.height = height;
        f.roi = self.accumulator.roi();
        f.stats = stats;
        f.threshold = threshold;
        let engine = self.pipeline.borrow_mut();
        engine.finish(&mut f.vision, &mut f.stripe);
        // The engine's mode, set when the frame began: a `SetConfig` during an
        // injection changes the next frame, not this one.
        f.mode = engine.mode();
        if f.mode == threadcam_protocol::Mode::Stripe {
            self.stripe_frame = Some(self.frame_counter);
        }
        ResponseBody::Features(FeaturesReady)
    }
}
