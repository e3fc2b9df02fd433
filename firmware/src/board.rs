//! What the device needs from a board: a frame source. Pins, delays and the link come
//! from embedded-hal and embedded-io; the board crate (or the simulator) implements
//! this one trait for its sensor.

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
