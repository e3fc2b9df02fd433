//! Shared pieces of threadcam's end-to-end tests and sweeps. The tests themselves live
//! in `tests/`; the full accuracy sweep is `examples/measure_sweep.rs`.

pub mod calib_internal;
pub mod extractors;
pub mod internal_sweep;
pub mod parallel;
pub mod revolution_sweep;
pub mod stats;
pub mod step_sweep;
pub mod sweep;
