#![doc = include_str!("../README.md")]

pub mod calib_internal;
pub mod extractors;
pub mod internal_sweep;
pub mod parallel;
pub mod revolution_sweep;
pub mod stats;
pub mod step_sweep;
pub mod sweep;
