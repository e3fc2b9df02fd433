//! threadcam host library: the serial client and, as they land, calibration,
//! pixel-to-world mapping, thread parameters and reports. The `threadcam` CLI is a
//! thin layer over it.
//!
//! ```text
//!  threadcam CLI ─► Client ── serialport ──► device (camera or threadcam-sim)
//!                     │  request ids, timeouts, retries, handshake
//!                     ▼
//!                  Features ─► measure: world mapping (calib), thread parameters
//!  image file ─► measure::image (the firmware's vision core, in-process) ─┘
//! ```
#![deny(missing_docs)]

pub mod calib;
pub mod client;
pub mod error;
pub mod files;
pub mod gauge;
pub mod interrupt;
pub mod measure;
pub mod overlay;
pub mod stats;
pub mod tolerance;

pub use client::{Client, ClientOptions};
pub use error::HostError;
