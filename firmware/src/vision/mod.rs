//! The streaming vision core (seed 000, section 3): fixed-point, no allocation, fed
//! one sensor row at a time.
//!
//! ```text
//! rows (u8 grey) --> [dedo] 7-row window x 4 directional kernels --> edge points
//!   edge points (col, Q8 x/y) --> [components] row-wise 8-connected labelling
//!   closed components (count, bbox, exact moments) --> [teeth] filters, union,
//!   line fits, teeth, crests and roots
//! stripe mode (seed 001): rows --> [stripe] column centroids of the laser stripe
//! ```
//!
//! [`types`] holds what the stages hand each other; `frame_stats` and `grey` serve
//! both modes.
//!
//! Units: pixel coordinates are `x` = column (right), `y` = row (down) unless a
//! module says otherwise (the kernel geometry in [`dedo`] uses y up); sub-pixel
//! coordinates are Q8 (1/256 px); angles are millidegrees; trigonometry is integer
//! ([`trig`]) so results are bit-identical on the host and on the MCU.
//!
//! Invariants: no heap, no hidden statics (callers own every buffer and state
//! struct), no panics reachable from pixel data or configuration (clippy's
//! `unwrap_used`, `expect_used`, `panic` and `indexing_slicing` are denied here
//! outside tests), every capacity a const generic or a named `pub const`.
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

pub mod components;
pub mod dedo;
pub mod edges;
pub mod frame_stats;
pub mod grey;
mod lanes;
pub mod moments;
pub mod pipeline;
pub mod stripe;
pub mod teeth;
pub mod trig;
pub mod types;
