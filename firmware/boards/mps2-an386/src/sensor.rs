//! A test card in place of a sensor: this board has no camera. A `Capture` gets a
//! fixed synthetic frame, a backlit rod with a saw-tooth thread profile on both
//! sides, computed row by row in integers (no frame buffer).
//!
//! ```text
//!  y   0 ┌────────────────────────────┐  background 200
//!     80 │/\/\/\/\/\/\/\/\/\/\/\/\/\/\│  crest..root: 8 px, pitch 32 px
//!        │████████ rod: grey 30 ██████│
//!    160 │\/\/\/\/\/\/\/\/\/\/\/\/\/\/│
//!    239 └────────────────────────────┘ 319
//! ```
//! Real frames reach the device by injection over the link.

use threadcam_firmware::FrameSource;

/// Test card width, pixels.
pub const WIDTH: u16 = 320;
/// Test card height, pixels.
pub const HEIGHT: u16 = 240;

const BACKGROUND: u8 = 200;
const ROD: u8 = 30;
const PITCH: u16 = 32;
const UPPER_ROOT: u16 = 88;
const LOWER_ROOT: u16 = 152;

/// Why the test card cannot give a row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TestCardError {
    /// More rows read than the frame has, or a row buffer of the wrong width.
    Protocol,
}

/// The test card "sensor".
#[derive(Debug, Default)]
pub struct TestCard {
    next_row: u16,
}

/// Depth of the thread at column `x`: a triangle wave 0..=8 px, pitch 32 px.
fn depth(x: u16) -> u16 {
    let phase = x % PITCH;
    let half = PITCH / 2;
    (if phase < half { phase } else { PITCH - phase }) / 2
}

impl FrameSource for TestCard {
    type Error = TestCardError;

    fn size(&self) -> (u16, u16) {
        (WIDTH, HEIGHT)
    }

    fn begin_frame(&mut self) -> Result<(), TestCardError> {
        self.next_row = 0;
        Ok(())
    }

    fn read_row(&mut self, row: &mut [u8]) -> Result<(), TestCardError> {
        let y = self.next_row;
        if y >= HEIGHT || row.len() != usize::from(WIDTH) {
            return Err(TestCardError::Protocol);
        }
        for (x, p) in (0..WIDTH).zip(row.iter_mut()) {
            let d = depth(x);
            let inside = y >= UPPER_ROOT - d && y <= LOWER_ROOT + d;
            *p = if inside { ROD } else { BACKGROUND };
        }
        self.next_row = y + 1;
        Ok(())
    }
}
