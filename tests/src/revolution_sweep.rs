//! Issue 7's targets over revolutions: each of the sweep's varied couplings
//! ([`crate::internal_sweep`]'s frame `i`: coupling, pose, thread, noise levels) is
//! measured over `n` rotations and the frames are combined
//! ([`threadcam_internal::revolution`]); the errors of the combined figures are
//! what the targets are checked on.
//!
//! ```text
//! frame_scene(i) ─► rotation k of n: turned -k 360/n deg, own speckle and noise seed
//!   ─► render_internal ─► measure_grey ─┐  (k = 0 .. n-1, on every core)
//!                                       └► combine ─► RevolutionErrors (um, mm/m)
//! ```
//!
//! A rotation by `theta` of a helical thread is its profile shifted along the axis by
//! `-P theta / 360 deg` in the laser plane (both sides alike), so rotation `k` is the
//! base scene turned by `-k 360 / n` deg (`InternalScene::rotated`: the profile moves
//! by `+k P / n`); it lights a different patch of
//! surface, hence a new speckle pattern and new sensor noise (a new seed). Everything
//! else (pose, stripe width, noise levels, the thread) is that of the base scene.

use crate::internal_sweep::{FrameErrors, SweepOptics, frame_scene, frame_with, truth_rig};
use crate::stats::Mix;
use serde::Serialize;
use threadcam_hil_sim::internal::{InternalScene, MM_PER_INCH, render_internal};
use threadcam_internal::{
    Combined, Extractor, ProfileOptions, Reconstructor, combine, measure_grey,
};

/// Rotation `k` of `n` of sweep coupling `i` (module doc).
pub fn rotation_scene(i: u32, k: u32, n: u32) -> InternalScene {
    rotation_scene_with(i, k, n, &SweepOptics::distance())
}

/// [`rotation_scene`] of the sweep coupling imaged with `optics` (issue 19).
pub fn rotation_scene_with(i: u32, k: u32, n: u32, optics: &SweepOptics) -> InternalScene {
    let base = frame_with(i, optics).0;
    let mut s = base
        .rotated(-360.0 * f64::from(k) / f64::from(n.max(1)))
        .expect("sweep scenes have a finite tpi");
    let pitch = MM_PER_INCH / s.tpi;
    s.phase_mm = s.phase_mm.rem_euclid(pitch);
    if k > 0 {
        let mut r = Mix(s.seed ^ (u64::from(k) << 40) ^ 0x7265_766f);
        s.seed = (r.unit() * (1u64 << 52) as f64) as u64;
    }
    s
}

/// The combined errors of one coupling's revolution.
#[derive(Clone, Debug, Serialize)]
pub struct RevolutionErrors {
    /// Sweep coupling index.
    pub coupling_index: u32,
    /// Frames rendered.
    pub frames: u32,
    /// Frames measured (the rest failed: no thread found).
    pub measured: usize,
    /// Frames the combination used.
    pub used: usize,
    /// The combined figures' errors, in [`FrameErrors`]'s units (frame = coupling
    /// index): pitch um, tooth height um, taper mm/m, and the combined se.
    pub errors: FrameErrors,
    /// The frames' own scatter, k = 1 (pitch um, tooth height um, taper mm/m).
    pub frame_sd: (f64, f64, f64),
    /// The frames' fits' mean standard errors, one frame (pitch um, tooth height um,
    /// taper mm/m): what `frame_sd` should be if the fits judge their noise right.
    pub frame_fit_se: (f64, f64, f64),
}

/// Measures coupling `i` over `n` rotations with `extractor` and combines the frames.
pub fn run_revolution(i: u32, n: u32, extractor: &Extractor) -> RevolutionErrors {
    run_revolution_with(i, n, extractor, &SweepOptics::distance())
}

/// [`run_revolution`] with the frames imaged with `optics` (the truth rig's blur
/// correction off unless `optics.deblur`).
pub fn run_revolution_with(
    i: u32,
    n: u32,
    extractor: &Extractor,
    optics: &SweepOptics,
) -> RevolutionErrors {
    let results = crate::parallel::map_frames(n, |k| {
        let (img, truth) =
            render_internal(&rotation_scene_with(i, k, n, optics)).expect("sweep scenes are valid");
        let mut rig = truth_rig(&truth);
        if !optics.deblur {
            rig.psf_sigma_px = None;
        }
        let rec = Reconstructor::new(&rig).expect("truth rig reconstructs");
        measure_grey(&img, &rec, extractor, &ProfileOptions::default())
            .ok()
            .map(|r| r.measurement)
    });
    let measured: Vec<&threadcam_internal::InternalMeasurement> =
        results.iter().filter_map(|r| r.as_ref()).collect();
    let (_, truth) =
        render_internal(&rotation_scene_with(i, 0, n, optics)).expect("sweep scenes are valid");
    let mut errors = FrameErrors::unmeasured(i, frame_scene(i).coupling.name());
    let mut frame_sd = (f64::NAN, f64::NAN, f64::NAN);
    let mut frame_fit_se = (f64::NAN, f64::NAN, f64::NAN);
    let mut used = 0;
    match combine(&measured) {
        Ok(Combined {
            parameters: p,
            used: u,
            frame_sd: sd,
            predicted_se: pse,
            ..
        }) => {
            used = u.len();
            let root_n = (used as f64).sqrt();
            frame_fit_se = (
                pse.pitch_mm * root_n * 1e3,
                pse.tooth_height_mm * root_n * 1e3,
                pse.taper_mm_per_m * root_n,
            );
            errors.record(&p, &truth);
            frame_sd = (
                sd.pitch_mm * 1e3,
                sd.tooth_height_mm * 1e3,
                sd.taper_mm_per_m,
            );
        }
        Err(e) => errors.failure = Some(e.to_string()),
    }
    RevolutionErrors {
        coupling_index: i,
        frames: n,
        measured: measured.len(),
        used,
        errors,
        frame_sd,
        frame_fit_se,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotations_shift_the_phase_and_reseed_but_keep_the_coupling() {
        let base = frame_scene(3);
        let a = rotation_scene(3, 0, 4);
        let b = rotation_scene(3, 1, 4);
        let c = rotation_scene(3, 2, 4);
        assert_eq!(a.seed, base.seed);
        assert_eq!(a.phase_mm, base.phase_mm);
        assert!(b.seed != a.seed && c.seed != b.seed);
        let p = MM_PER_INCH / base.tpi;
        let d = (b.phase_mm - a.phase_mm).rem_euclid(p);
        assert!((d - p / 4.0).abs() < 1e-12, "{d}");
        assert_eq!((b.dz_mm, b.h_mm, b.speckle), (a.dz_mm, a.h_mm, a.speckle));
    }
}
