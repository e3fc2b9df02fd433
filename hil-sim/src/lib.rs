#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod cmd;
pub mod fault;
pub mod internal;
pub mod link;
pub mod render;
pub mod sensor;
pub mod serve;
