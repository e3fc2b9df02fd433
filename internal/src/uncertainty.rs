//! The model terms of the k = 1 uncertainties (issue 19 item 5): what the fits'
//! standard errors cannot see because it repeats from tooth to tooth.
//!
//! # The blur bias of the tooth height
//!
//! A lens blurs the stripe; the ridge of a curved line moves towards its centre of
//! curvature, so the crest and root arcs image short and the tooth height reads low
//! ([`super::blur`]). The correction takes most of it off, not all of it, and what it
//! leaves repeats on every tooth: the form fit's standard error (from the scatter of
//! the points about the form) does not contain it. Measured on speckle-free PSF
//! frames before this term (`internal_sweep -- 20 nospeckle`): rms(error / se) = 4.25.
//!
//! The term is evaluated per frame from the frame itself, by measuring the tooth
//! height three ways ([`BlurBudget`]): from the centres as extracted (`h_raw`), with
//! the correction applied (`h`), and with the other correction:
//!
//! - the **forward model** of the lit band ([`super::blur::correct_forward`]) leaves a
//!   residual of a small fraction of its own correction: mean -0.084, sd 0.055 (20
//!   frames, `internal_sweep -- 20 nospeckle forward` against `... nodeblur`; it
//!   ranged -0.194 to +0.006; before the model read its band as Steger does,
//!   -0.20, sd 0.07). The residual is not taken off (a factor fitted to the sweep's
//!   truth would be no model), so its standard uncertainty about zero is the
//!   fraction's rms, `sqrt(0.084^2 + 0.055^2) = 0.10`: with the forward model
//!   applied, `u = FORWARD_RESIDUAL_FRACTION |h_fwd - h_raw|`.
//! - the **local rule** ([`super::blur::correct`], the default) leaves a residual that
//!   does not scale with its correction (-0.19 to -2.4 of it, the same 20 frames: its
//!   error is the sheet's spread along the curve and the stripe's power gradient at
//!   the arc-flank junctions, which it does not model). Its residual is what the
//!   forward model would add, `h_fwd - h_loc`, plus the forward model's own residual;
//!   both are undercorrections of one bias, of one sign, so they add linearly (GUM
//!   5.2.2 with correlation +1): `u = |h_fwd - h_loc| + FORWARD_RESIDUAL_FRACTION
//!   |h_fwd - h_raw|`.
//!
//! Where the other correction gives no tooth height on the frame (the forward model
//! lost an arc), the term is the whole correction, `|h - h_raw|`: not a bound (the
//! local rule's residual exceeded its correction on 2 of the 20 frames, 2.4 times it
//! on frame 11), so the JSON names the basis it used ([`BlurBasis::WholeCorrection`]).
//!
//! The device's column centroids are not corrected (the column rule overcorrects,
//! [`super::measure::measure_grey`]); their bias lies between none and the column
//! rule's correction `c`, so the term is that interval's standard deviation about
//! zero, `|c| / sqrt(3)` (a rectangular distribution on `[0, c]`: mean `c/2`, variance
//! `c^2/12`, second moment `c^2/3`).
//!
//! A rig without a PSF (`psf_sigma_px` absent) gives no term: the JSON says the blur
//! bias is not included.
//!
//! Checked on frames the constant was not measured on (`internal_sweep -- 20 from=20
//! nospeckle [forward]`): rms(error / u) with the constant 0.10, speckle-free: 0.82
//! with the forward model applied (frames 20-39), 0.93 with the local rule (frames
//! 20-39; 0.91 on 20-25, the test
//! `psf_frames_tooth_height_uncertainty_covers_the_error`); with the constant 0.20
//! before: 0.94 speckle-free, 0.83 speckled (the local rule, 20-39).
//!
//! Over several frames of one coupling ([`super::revolution`]) the blur term does not
//! average down (the same optics on every frame): the combination carries the frames'
//! mean term beside the scatter's standard error.

use serde::Serialize;

/// The forward model's residual tooth-height bias as a fraction of its own correction
/// (module doc: the rms about zero of its mean -0.084 and sd 0.055 on `internal_sweep --
/// 20 nospeckle forward`, frames 0-19; the test of the term, `tests/tests/measure_internal.rs`
/// `psf_frames_tooth_height_uncertainty_covers_the_error`, uses other frames).
pub const FORWARD_RESIDUAL_FRACTION: f64 = 0.10;

/// How the blur term was evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BlurBasis {
    /// The forward model applied: its residual fraction of its correction.
    ForwardResidual,
    /// The local rule applied: the forward model's difference plus its residual.
    LocalAgainstForward,
    /// The other model gave no tooth height: the whole correction applied.
    WholeCorrection,
    /// Device centroids, uncorrected: the column rule's correction as the bound.
    UncorrectedColumns,
}

impl BlurBasis {
    /// What the JSON says about it.
    pub fn describe(self) -> &'static str {
        match self {
            BlurBasis::ForwardResidual => {
                "forward model applied: its residual fraction (0.10) of its correction"
            }
            BlurBasis::LocalAgainstForward => {
                "local rule applied: |forward - local| + 0.10 |forward - uncorrected| (one bias, added linearly)"
            }
            BlurBasis::WholeCorrection => {
                "the other blur model gave no tooth height on this frame: the whole correction taken as the term"
            }
            BlurBasis::UncorrectedColumns => {
                "device centroids, not corrected: the bias lies between 0 and the column rule's correction c, u = |c|/sqrt(3)"
            }
        }
    }
}

/// The blur term of one frame's tooth height (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BlurBudget {
    /// Tooth height from the centres as extracted (mm).
    pub uncorrected_tooth_height_mm: f64,
    /// Tooth height with the correction the measurement used (mm; the device's: the
    /// uncorrected one).
    pub applied_tooth_height_mm: f64,
    /// Tooth height with the other correction (mm), when it gave one.
    pub other_tooth_height_mm: Option<f64>,
    /// The term (mm, k = 1).
    pub tooth_height_u_mm: f64,
    /// How it was evaluated.
    pub basis: BlurBasis,
}

impl BlurBudget {
    /// The term for Steger's centres corrected by `applied_forward` (the forward model;
    /// else the local rule), from the tooth heights uncorrected, as applied and with
    /// the other model (`None`: it gave none).
    pub fn ridge(raw: f64, applied: f64, other: Option<f64>, applied_forward: bool) -> Self {
        let (u, basis) = match (applied_forward, other) {
            (true, _) => (
                FORWARD_RESIDUAL_FRACTION * (applied - raw).abs(),
                BlurBasis::ForwardResidual,
            ),
            (false, Some(fwd)) => (
                (fwd - applied).abs() + FORWARD_RESIDUAL_FRACTION * (fwd - raw).abs(),
                BlurBasis::LocalAgainstForward,
            ),
            (false, None) => ((applied - raw).abs(), BlurBasis::WholeCorrection),
        };
        BlurBudget {
            uncorrected_tooth_height_mm: raw,
            applied_tooth_height_mm: applied,
            other_tooth_height_mm: other,
            tooth_height_u_mm: u,
            basis,
        }
    }

    /// The term for the device's uncorrected column centroids, from the tooth heights
    /// as measured and with the column rule's correction.
    pub fn columns(raw: f64, column_corrected: f64) -> Self {
        BlurBudget {
            uncorrected_tooth_height_mm: raw,
            applied_tooth_height_mm: raw,
            other_tooth_height_mm: Some(column_corrected),
            tooth_height_u_mm: (column_corrected - raw).abs() / 3f64.sqrt(),
            basis: BlurBasis::UncorrectedColumns,
        }
    }
}

/// The combined standard uncertainty of independent terms (root sum of squares).
pub fn combine(terms: &[f64]) -> f64 {
    terms.iter().map(|t| t * t).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_terms_follow_the_model_applied() {
        // Local rule: raw -15.1 um, local -4.9, forward -2.6 (sweep frame 0, in mm).
        let b = BlurBudget::ridge(-0.0151, -0.0049, Some(-0.0026), false);
        assert_eq!(b.basis, BlurBasis::LocalAgainstForward);
        assert!(
            (b.tooth_height_u_mm - (0.0023 + FORWARD_RESIDUAL_FRACTION * 0.0125)).abs() < 1e-12
        );
        let f = BlurBudget::ridge(-0.0151, -0.0026, Some(-0.0049), true);
        assert_eq!(f.basis, BlurBasis::ForwardResidual);
        assert!((f.tooth_height_u_mm - FORWARD_RESIDUAL_FRACTION * 0.0125).abs() < 1e-12);
        let w = BlurBudget::ridge(-0.0151, -0.0049, None, false);
        assert!((w.tooth_height_u_mm - 0.0102).abs() < 1e-12);
        let c = BlurBudget::columns(-0.0023, 0.0076);
        assert!((c.tooth_height_u_mm - 0.0099 / 3f64.sqrt()).abs() < 1e-12);
        assert!((combine(&[3.0, 4.0]) - 5.0).abs() < 1e-12);
    }
}
