//! What the device needs from a board: a frame source and a clock. Pins, delays and
//! the link come from embedded-hal and embedded-io; the board crate (or the
//! simulator) implements these two traits.

/// A camera sensor delivering grey frames row by row, top to bottom.
///
/// The device calls [`FrameSource::begin_frame`] once per capture (with the strobe on),
/// then [`FrameSource::read_row`] exactly `height` times. No frame buffer is implied:
/// a board may stream rows straight from the sensor's parallel port.
pub trait FrameSource {
    /// Sensor error.
    type Error: core::fmt::Debug;

    /// Sensor size in pixels, `(width, height)`; constant for the sensor's lifetime.
    fn size(&self) -> (u16, u16);

    /// Starts the exposure and readout of a new frame.
    fn begin_frame(&mut self) -> Result<(), Self::Error>;

    /// Reads the next row into `row` (`row.len()` is the sensor width), 8-bit grey.
    fn read_row(&mut self, row: &mut [u8]) -> Result<(), Self::Error>;
}

/// The device's notion of time: a free-running millisecond counter.
///
/// Only differences are used (wrapping, so the 49.7-day wrap of a `u32` is harmless):
/// the device abandons an injected frame that got no row for
/// [`INJECT_IDLE_TIMEOUT_MS`](threadcam_protocol::message::INJECT_IDLE_TIMEOUT_MS).
/// A board derives it from a hardware timer (SysTick on the mps2-an386 image), the
/// simulator from the host's monotonic clock.
pub trait Clock {
    /// Milliseconds since an arbitrary origin, wrapping at 2^32.
    fn now_ms(&mut self) -> u32;
}
