//! threadcam's simulated device: the firmware's [`threadcam_firmware::Device`] behind
//! a real pseudo-terminal, with a simulated sensor and a fault-injecting link, so the
//! host talks to it exactly as to a camera on a serial port.
//!
//! ```text
//!  threadcam (host) ── serialport ──► /dev/pts/N ══ pty ══► PtyLink ─► Device
//!                                                  (fault)           ▲
//!                                                          SimSensor ┘ (rows on demand)
//! ```
//!
//! * [`serve`]: start the device on a pty ([`serve::spawn`]), as `threadcam-sim serve` does.
//! * [`link`]: the pty as an `embedded_io` link.
//! * [`fault`]: seeded byte drops and bit flips.
//! * [`sensor`]: the simulated sensor.
//! * [`bench`](mod@bench): the device pipeline timed on a rendered frame (`threadcam-sim bench`).
//! * [`render`]: the synthetic camera: backlit thread silhouettes with exact ground
//!   truth (`threadcam-sim render` / `batch`).
//! * [`internal`]: the internal-thread rig: laser stripes on a coupling's thread seen
//!   through the two-sided prism, with exact truth (`threadcam-sim render-internal`).
#![deny(missing_docs)]

pub mod bench;
pub mod fault;
pub mod internal;
pub mod link;
pub mod render;
pub mod sensor;
pub mod serve;
