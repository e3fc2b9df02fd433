#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

pub mod board;
pub mod device;
pub mod engine;
pub mod vision;

pub use board::{Clock, FrameSource};
pub use device::{Board, Device, LinkFault};

use threadcam_protocol::message::FirmwareVersion;

/// Widest frame the device processes, pixels: the seed's 5480 x 3648 sensor. Sets the
/// row buffer (1 byte per pixel).
pub const MAX_FRAME_WIDTH: usize = 5480;

/// Tallest frame the device processes, pixels.
pub const MAX_FRAME_HEIGHT: usize = 4096;

/// Bytes read from the link per poll. Small: the decoder copies them into its frame
/// buffer anyway; 256 bytes amortise the read call.
pub const RX_CHUNK_LEN: usize = 256;

/// This firmware's version (kept equal to the crate version; a test checks).
pub const FIRMWARE_VERSION: FirmwareVersion = FirmwareVersion {
    major: 0,
    minor: 1,
    patch: 0,
};

#[cfg(test)]
mod tests {
    #[test]
    fn firmware_version_is_the_crate_version() {
        let v = super::FIRMWARE_VERSION;
        assert_eq!(
            format!("{}.{}.{}", v.major, v.minor, v.patch),
            env!("CARGO_PKG_VERSION")
        );
    }
}
