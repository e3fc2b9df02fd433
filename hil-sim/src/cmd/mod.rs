//! The `threadcam-sim` command line: one file per subcommand, each the subcommand's
//! arguments (clap) and a `run_*` that reads files, calls the library and prints. The
//! library's other modules know nothing of clap; [`value_enum`] gives their choice
//! enums (view, hand, blur and stripe models, coupling) their command-line names.
//!
//! ```text
//!  main.rs ── Cli ──► serve | render | batch | render-target | render-gauge
//!                     | render-internal | render-internal-calib | render-internal-step
//!                     | bench
//!  cmd/<subcommand>.rs ──► crate::{serve, render, internal, ...}
//! ```

pub mod args;
pub mod batch;
pub mod bench;
pub mod render;
pub mod render_gauge;
pub mod render_internal;
pub mod render_internal_calib;
pub mod render_internal_step;
pub mod render_target;
pub mod serve;
pub mod value_enum;

#[cfg(test)]
mod tests;
