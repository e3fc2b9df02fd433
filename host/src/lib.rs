#![doc = include_str!("../README.md")]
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
