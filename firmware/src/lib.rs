//! threadcam firmware (skeleton; filled in by the device and vision modules).
#![cfg_attr(not(test), no_std)]

pub mod vision;
