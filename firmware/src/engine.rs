//! What the device runs on each frame, by the configured [`Mode`]: the silhouette
//! pipeline ([`crate::vision`], seed 000) or the laser-stripe extractor
//! ([`crate::vision::stripe`], seed 001). One at a time, in the same memory: the engine is
//! the larger of the two (the silhouette pipeline, about 125 KiB at 5480 px), not
//! their sum.
//!
//! ```text
//! Config.mode ─► begin: switch engine if the mode changed (the new one starts idle)
//!   rows ─► push_row ─► Pipeline            ─► finish ─► Vision (lines, teeth)
//!                    └► StripeStage         ─► finish ─► StripeSummary + points (paged)
//! ```

use crate::vision::pipeline::{Pipeline, PipelineError};
use crate::vision::stripe::{StripeError, StripeStage};
use threadcam_protocol::{Config, Mode, Roi, StripePoint, StripeSummary, Vision, VisionCounters};

/// The frame processor of a device with rows up to `W` pixels wide.
///
/// `repr(u8)`: an explicit tag, `Silhouette` = 0, so that the idle engine is all zero
/// bits and a `static` of it lands in `.bss` (left to itself rustc stores the tag in
/// a niche of the larger variant, a `bool` set to 2: the 125 KiB static then needs
/// an initial image in flash), and so that a mode switch can be written in place
/// (`switch`).
#[allow(clippy::large_enum_variant)] // the whole point: one of two large states
#[repr(u8)]
pub enum Engine<const W: usize> {
    /// Backlit silhouette: edges, flank lines, teeth.
    Silhouette(Pipeline<W>) = SILHOUETTE_TAG,
    /// Laser stripes: sub-pixel centres per column.
    Stripe(StripeStage<W>) = STRIPE_TAG,
}

/// Tag of [`Engine::Silhouette`] (zero: the idle engine is all zero bits).
const SILHOUETTE_TAG: u8 = 0;
/// Tag of [`Engine::Stripe`].
const STRIPE_TAG: u8 = 1;

impl<const W: usize> Default for Engine<W> {
    fn default() -> Self {
        Self::new()
    }
}

/// Why a frame cannot be processed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EngineError {
    /// The silhouette pipeline refused the ROI.
    Silhouette(PipelineError),
    /// The stripe extractor refused the ROI.
    Stripe(StripeError),
}

impl<const W: usize> Engine<W> {
    /// Static RAM of the engine, bytes, on this target.
    pub const RAM_BYTES: usize = core::mem::size_of::<Self>();

    /// An idle silhouette engine, all zero bits (a `static` lands in `.bss`).
    pub const fn new() -> Self {
        Engine::Silhouette(Pipeline::new())
    }

    /// The mode the engine is in.
    pub fn mode(&self) -> Mode {
        match self {
            Engine::Silhouette(_) => Mode::Silhouette,
            Engine::Stripe(_) => Mode::Stripe,
        }
    }

    /// Starts a frame of `roi` in `config.mode`, switching the engine first if the
    /// mode changed (the previous engine's results are gone then).
    pub fn begin(&mut self, config: &Config, roi: Roi) -> Result<(), EngineError> {
        if self.mode() != config.mode {
            self.switch(config.mode);
        }
        match self {
            Engine::Silhouette(p) => p.begin(config, roi).map_err(EngineError::Silhouette),
            Engine::Stripe(s) => s.begin(&config.stripe, roi).map_err(EngineError::Stripe),
        }
    }

    /// Turns the engine into the idle engine of `mode`, in place.
    ///
    /// `*self = Engine::Stripe(StripeStage::new())` would be the safe spelling, but
    /// rustc builds the 125 KiB value in a stack temporary first and copies it (156
    /// KiB of stack measured on thumbv7em, against a 24 KiB stack budget: a
    /// HardFault). So the bytes are written where they are.
    #[allow(unsafe_code)]
    fn switch(&mut self, mode: Mode) {
        let tag = match mode {
            Mode::Silhouette => SILHOUETTE_TAG,
            Mode::Stripe => STRIPE_TAG,
        };
        let p = core::ptr::from_mut(self).cast::<u8>();
        // SAFETY: `Engine` is `repr(u8)`: its layout is that of a `repr(C)` union of
        // `repr(C)` structs `(u8 tag, variant fields)` (Rust reference, "Primitive
        // representation of enums with fields"), with the tags given below. The
        // idle value of each variant's payload, `Pipeline::new()` and
        // `StripeStage::new()`, is all zero bits: every field is an integer, an
        // array of integers, a `bool` (false), a zero-tagged enum or a
        // `heapless::Vec` of length 0 (whose buffer may hold anything). That is
        // checked where it matters: the board's `static` engine, built by
        // `Engine::new()`, must land in `.bss` (all zero) or the image does not fit
        // its flash, and tests/tests/qemu.rs asserts `data=0`; the stripe stage's
        // fields are listed in `StripeStage::new()`. So zeroing all bytes and
        // writing the tag produces exactly `Engine::X(X::new())`, a valid value;
        // `self` is a unique reference to `size_of::<Self>()` bytes, and `Engine`
        // has no `Drop` (nothing to run for the old value).
        unsafe {
            core::ptr::write_bytes(p, 0, core::mem::size_of::<Self>());
            p.write(tag);
        }
    }

    /// Takes frame row `y` (the whole frame row).
    pub fn push_row(&mut self, y: u16, row: &[u8]) {
        match self {
            Engine::Silhouette(p) => p.push_row(y, row),
            Engine::Stripe(s) => s.push_row(y, row),
        }
    }

    /// Ends the frame: the silhouette features into `vision` or the stripe summary
    /// into `stripe`; the other is emptied.
    pub fn finish(&mut self, vision: &mut Vision, stripe: &mut StripeSummary) {
        match self {
            Engine::Silhouette(p) => {
                p.finish(vision);
                *stripe = StripeSummary::ZERO;
            }
            Engine::Stripe(s) => {
                *stripe = s.finish();
                // Cleared in place (a `Vision::EMPTY` assignment would copy 10 KB).
                vision.axis = None;
                vision.dark = 0;
                vision.bright = 0;
                vision.lines.clear();
                vision.teeth.clear();
                vision.counters = VisionCounters::ZERO;
            }
        }
    }

    /// The last finished frame's stripe points (empty in silhouette mode).
    pub fn stripe_points(&self) -> &[StripePoint] {
        match self {
            Engine::Silhouette(_) => &[],
            Engine::Stripe(s) => s.points(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::boxed::Box;
    use std::vec::Vec;

    const W: usize = 128;

    fn frame(seed: u64, w: usize, h: usize) -> Vec<u8> {
        let mut s = seed | 1;
        (0..w * h)
            .map(|i| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                // A bright band every 20 rows over noise, and a dark block: stripes
                // for one engine, edges for the other.
                let (x, y) = (i % w, i / w);
                let base = (s % 40) as u8;
                if y % 20 == 10 || (x > 40 && x < 80 && y > 30 && y < 60) {
                    base.saturating_add(180)
                } else {
                    base
                }
            })
            .collect()
    }

    fn run(e: &mut Engine<W>, config: &Config, px: &[u8], w: usize) -> (Vision, StripeSummary) {
        let roi = Roi {
            x: 0,
            y: 0,
            width: w as u16,
            height: (px.len() / w) as u16,
        };
        e.begin(config, roi).unwrap();
        for (y, row) in px.chunks(w).enumerate() {
            e.push_row(y as u16, row);
        }
        let (mut v, mut s) = (Vision::default(), StripeSummary::default());
        e.finish(&mut v, &mut s);
        (v, s)
    }

    #[test]
    fn switching_modes_in_place_gives_what_a_fresh_engine_gives() {
        let silhouette = Config::default();
        let stripe = Config {
            mode: Mode::Stripe,
            ..Config::default()
        };
        let mut e: Box<Engine<W>> = Box::default();
        for round in 0..4u64 {
            for config in [&silhouette, &stripe, &stripe, &silhouette] {
                let px = frame(round * 7 + 1, 100, 90);
                let got = run(&mut e, config, &px, 100);
                let points = e.stripe_points().to_vec();
                assert_eq!(e.mode(), config.mode);
                let mut fresh: Box<Engine<W>> = Box::default();
                let want = run(&mut fresh, config, &px, 100);
                assert_eq!(got, want, "round {round}, {:?}", config.mode);
                assert_eq!(points, fresh.stripe_points());
                if config.mode == Mode::Stripe {
                    assert!(got.1.points > 0 && got.0 == Vision::default());
                } else {
                    assert!(got.1 == StripeSummary::ZERO && points.is_empty());
                    assert!(got.0.counters.candidates > 0);
                }
            }
        }
    }
}
