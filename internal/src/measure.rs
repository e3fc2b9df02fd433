//! The whole internal-thread measurement of one frame, in-process:
//!
//! ```text
//! grey frame ─► stripe extractor (px) ─► blur correction (px, the rig's PSF: blur/)
//!            ─► Reconstructor (mm, camera frame) ─► profile
//! ```
//!
//! The extractor is a seam: [`measure_points`] takes frame-pixel stripe centres from any
//! extractor; [`measure_grey`] runs one on an image: the device's streaming fixed-point
//! extractor (`threadcam_firmware::vision::stripe`, the very code the device runs, column
//! centroids in 1/256 px) or the f64 Steger reference ([`super::steger`]); with the
//! reference's default [`CentreMode::RigGhost`], [`steger_centres`] first takes the
//! mirror's ghost off the frame through the rig ([`super::ghost`]); the device's
//! centroids are corrected for it by the rig's ghost model ([`device_centres`]):
//!
//! ```text
//! grey frame ─► Steger (Normal) ─► Reconstructor ─► ghost predicted, fitted, removed
//!            ─► Steger (Normal) on the cleaned frame ─► Reconstructor ─► profile
//! ```

use super::blur::{
    BlurModel, CentreKind, Correction, DENSITY_STEP_PX, Optics, background_free_sum, correct,
    correct_forward,
};
use super::device_ghost::{GhostCorrection, correct_centroids, stripe_pixel};
use super::ghost::{GhostEstimate, remove_ghost};
use super::parameters::{ImageErrors, InternalMeasurement, ProfileError, ProfileOptions, measure};
use super::reconstruct::{Dropped, RealPoint, Reconstructor};
use super::rig::GhostModel;
use super::steger::{CentreMode, Extraction, StegerError, StegerOptions, StripeCentre, extract};
use super::uncertainty::BlurBudget;
use std::time::Instant;

/// The stripe-centre extractor of [`measure_grey`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Extractor {
    /// The device's streaming extractor, in-process, with its parameters.
    Device(threadcam_protocol::config::StripeParams),
    /// The f64 reference.
    Steger(StegerOptions),
}

/// Widest frame the in-process device extractor takes (px): the device's row capacity.
pub const DEVICE_MAX_WIDTH: usize = 5480;

/// The device's stripe centres of a grey frame, in frame pixels (as it computes them:
/// no ghost correction).
pub fn device_points(
    img: &image::GrayImage,
    params: &threadcam_protocol::config::StripeParams,
) -> Result<Vec<(f64, f64)>, StegerError> {
    Ok(device_stripe_points(img, params)?
        .iter()
        .map(stripe_pixel)
        .collect())
}

/// The device's stripe points of a grey frame, as it sends them.
pub fn device_stripe_points(
    img: &image::GrayImage,
    params: &threadcam_protocol::config::StripeParams,
) -> Result<Vec<threadcam_protocol::StripePoint>, StegerError> {
    let (w, h) = img.dimensions();
    let (Ok(wu), Ok(hu)) = (u16::try_from(w), u16::try_from(h)) else {
        return Err(StegerError::BadOption(
            "frame too large for the device extractor",
        ));
    };
    if w as usize > DEVICE_MAX_WIDTH || w == 0 || h == 0 {
        return Err(StegerError::BadOption(
            "frame wider than the device extractor's 5480 px (or empty)",
        ));
    }
    let mut st: Box<threadcam_firmware::vision::stripe::StripeStage<DEVICE_MAX_WIDTH>> =
        Box::default();
    let roi = threadcam_protocol::Roi {
        x: 0,
        y: 0,
        width: wu,
        height: hu,
    };
    st.begin(params, roi)
        .map_err(|_| StegerError::BadOption("device extractor refused the frame"))?;
    for (y, row) in img.as_raw().chunks(w as usize).enumerate() {
        st.push_row(y as u16, row);
    }
    st.finish();
    Ok(st.points().to_vec())
}

/// The device's points as centres (px): corrected for the mirror's ghost when the rig
/// has a model of it ([`correct_centroids`]; `size` the frame's), as they are
/// otherwise.
pub fn device_centres(
    points: &[threadcam_protocol::StripePoint],
    rec: &Reconstructor,
    params: &threadcam_protocol::config::StripeParams,
    size: (u32, u32),
) -> (Vec<(f64, f64)>, Option<GhostCorrection>) {
    match &rec.rig().ghost {
        Some(model) => {
            let (px, c) = correct_centroids(points, rec, params, model, size);
            (px, Some(c))
        }
        None => (points.iter().map(stripe_pixel).collect(), None),
    }
}

/// Why a frame gave no parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InternalMeasureError {
    /// The extractor refused the image (bad input).
    #[error("stripe extraction: {0}")]
    Extract(#[from] StegerError),
    /// The stripe points give no thread (nothing measured).
    #[error("{0}")]
    Profile(#[from] ProfileError),
}

/// One measured frame.
#[derive(Clone, Debug)]
pub struct InternalRun {
    /// The extraction (points, sigma, threshold), when the reference extractor ran.
    pub extraction: Option<Extraction>,
    /// The ghost taken off the image first ([`CentreMode::RigGhost`], when one stood
    /// out).
    pub ghost: Option<GhostEstimate>,
    /// The ghost taken off the device's centroids (the rig's model, when it has one).
    pub ghost_correction: Option<GhostCorrection>,
    /// The PSF sigma (px) the centres were corrected for ([`super::blur`]; the rig's
    /// `psf_sigma_px`), `None`: not corrected.
    pub psf_sigma_px: Option<f64>,
    /// The rig's laser sheet sigma (mm) the correction took.
    pub sheet_mm: Option<f64>,
    /// What the blur correction did (`None`: not corrected).
    pub blur_correction: Option<Correction>,
    /// The blur term of the tooth height's uncertainty and how it was evaluated
    /// ([`super::uncertainty`]; `None`: the rig has no PSF, or the uncorrected centres
    /// gave no tooth height, and the term is not in the uncertainty).
    pub blur_budget: Option<BlurBudget>,
    /// The stripe centres measured (px; blur-corrected when `psf_sigma_px` is given).
    pub points_px: Vec<(f64, f64)>,
    /// Their 3D points (those with one).
    pub real: Vec<RealPoint>,
    /// Centres not measured, by why.
    pub dropped: Dropped,
    /// The parameters.
    pub measurement: InternalMeasurement,
    /// Wall time of extraction + reconstruction + parameters (ms).
    pub elapsed_ms: f64,
}

/// Reconstruction and parameters of stripe centres from any extractor.
pub fn measure_points(
    px: &[(f64, f64)],
    rec: &Reconstructor,
    opt: &ProfileOptions,
) -> Result<(Vec<RealPoint>, Dropped, InternalMeasurement), ProfileError> {
    measure_points_as(px, rec, opt, None)
}

/// [`measure_points`] for centres whose errors have a direction in the image,
/// `errors` (Steger's along the stripe's normal, the device's along the columns): each
/// point carries its image Jacobian and the form fit measures in the image's metric
/// for that direction (`form_fit`, "Residuals"; `opt.image_errors` is replaced). A
/// point without a Jacobian (a step off the image model) is dropped: a side's fit
/// must not fall back to mm distances for one point. `None`: distances in mm.
pub fn measure_points_as(
    px: &[(f64, f64)],
    rec: &Reconstructor,
    opt: &ProfileOptions,
    errors: Option<ImageErrors>,
) -> Result<(Vec<RealPoint>, Dropped, InternalMeasurement), ProfileError> {
    let (mut real, mut dropped) = rec.points(px);
    let mut opt = *opt;
    if let Some(errors) = errors {
        opt.image_errors = errors;
        let n = real.len();
        real = real
            .into_iter()
            .map(|p| rec.with_jacobian(p))
            .filter(|p| p.px_per_mm.is_some())
            .collect();
        dropped.outside_prism += n - real.len();
    }
    let m = measure(&real, &rec.rig().laser_plane, &opt)?;
    Ok((real, dropped, m))
}

/// Steger's centres of a grey frame; with [`CentreMode::RigGhost`], on the frame less
/// the ghost the rig predicts ([`remove_ghost`]; the frame as it is when no ghost
/// stands out), with the ghost's estimate.
pub fn steger_centres(
    img: &image::GrayImage,
    rec: &Reconstructor,
    opt: &StegerOptions,
) -> Result<(Extraction, Option<GhostEstimate>), StegerError> {
    steger_centres_cleaned(img, rec, opt).map(|(e, g, _)| (e, g))
}

/// [`steger_centres`] with the frame less the ghost when one was taken off.
fn steger_centres_cleaned(
    img: &image::GrayImage,
    rec: &Reconstructor,
    opt: &StegerOptions,
) -> Result<(Extraction, Option<GhostEstimate>, Option<image::GrayImage>), StegerError> {
    let e = extract(img, opt)?;
    if opt.mode != CentreMode::RigGhost {
        return Ok((e, None, None));
    }
    match remove_ghost(img, rec, &e.points, e.stripe_sigma_px) {
        Some((clean, ghost)) => Ok((extract(&clean, opt)?, Some(ghost), Some(clean))),
        None => Ok((e, None, None)),
    }
}

/// Half-length of the cross-profile [`line_density`] integrates, in stripe sigmas.
pub const DENSITY_HALF_SIGMAS: f64 = 4.0;

/// The half-length (px) [`line_density`] integrates over for the stripe sigma
/// `stripe_sigma`.
pub fn density_half_px(stripe_sigma: f64) -> f64 {
    DENSITY_HALF_SIGMAS * stripe_sigma
}

/// The stripe's power per px of its length at each centre: the integral of the
/// frame across the stripe along the centre's normal, over
/// `+-DENSITY_HALF_SIGMAS * stripe_sigma` (Keys' cubic samples 0.25 px apart, as
/// Steger reads its profiles: bilinear reads ripple with the pixel grid), less
/// the straight background through the means of the two samples at either end.
/// For a straight band of any profile this is the power per length (the image of
/// a line of power `w` per length, blurred by any PSF, integrates to `w` across
/// it); along a curve it is that, smoothed by the blur. 0 where the profile leaves
/// the frame.
pub fn line_density(
    img: &image::GrayImage,
    centres: &[StripeCentre],
    stripe_sigma: f64,
) -> Vec<f64> {
    let (w, h) = img.dimensions();
    let at = |x: f64, y: f64| -> Option<f64> {
        (x >= 1.0 && y >= 1.0 && x + 2.0 < f64::from(w) && y + 2.0 < f64::from(h))
            .then(|| super::steger::interpolate(img, x, y))
    };
    let k = (density_half_px(stripe_sigma) / DENSITY_STEP_PX).ceil() as i64;
    centres
        .iter()
        .map(|c| {
            let vals: Option<Vec<f64>> = (-k..=k)
                .map(|j| {
                    let s = j as f64 * DENSITY_STEP_PX;
                    at(c.x + s * c.normal[0], c.y + s * c.normal[1])
                })
                .collect();
            vals.map_or(0.0, |v| {
                (background_free_sum(&v) * DENSITY_STEP_PX).max(0.0)
            })
        })
        .collect()
}

/// The rig's ghost model from one stripe frame through the prism (a thread, or any
/// surface the fan lights): Steger's centres, the ghost estimated through the rig
/// ([`remove_ghost`]) with the stripe's sigma; `None` when no ghost stands out.
pub fn ghost_model(
    img: &image::GrayImage,
    rec: &Reconstructor,
) -> Result<Option<GhostModel>, StegerError> {
    let opt = StegerOptions {
        mode: CentreMode::RigGhost,
        ..StegerOptions::default()
    };
    let (e, ghost) = steger_centres(img, rec, &opt)?;
    Ok(ghost.map(|g| GhostModel::from_estimate(&g, e.stripe_sigma_px)))
}

/// Centres `px` less the blur's curvature shift ([`correct`]) for the rig's PSF and
/// sheet (`smooth_px` the extractor's own smoothing along the normal), as they are
/// when the rig has no PSF. The sheet's image direction at each centre is the laser
/// plane's normal (the virtual sheet's thickness direction) through the projection.
/// With `density` (the stripe's power per length at each centre, [`line_density`],
/// and the half-length it integrated over, px) ridge centres take the forward model
/// of the band ([`correct_forward`]; it models Steger's Normal mode, which the ghost
/// modes refine), else the local rule ([`correct`]). [`measure_grey`] measures the
/// density on the frame the centres came from (less the ghost under
/// [`CentreMode::RigGhost`]) for every mode but [`CentreMode::Hessian`].
pub fn deblur(
    px: Vec<(f64, f64)>,
    rec: &Reconstructor,
    kind: CentreKind,
    smooth_px: f64,
    density: Option<(&[f64], f64)>,
) -> (Vec<(f64, f64)>, Option<Correction>) {
    let rig = rec.rig();
    let Some(sigma_px) = rig.psf_sigma_px else {
        return (px, None);
    };
    let optics = Optics {
        sigma_px,
        sheet_mm: rig.sheet_mm.unwrap_or(0.0),
        smooth_px,
    };
    let n = rig.laser_plane.normal();
    let h = 0.01;
    let dir = |i: usize| -> Option<[f64; 2]> {
        let p = px.get(i)?;
        let v = rec.point(p.0, p.1).ok()?.virtual_mm;
        let a = rec.project_virtual(&(v + n * h))?;
        let b = rec.project_virtual(&(v - n * h))?;
        Some([(a[0] - b[0]) / (2.0 * h), (a[1] - b[1]) / (2.0 * h)])
    };
    let (out, c) = match (kind, density) {
        (CentreKind::Ridge, Some((d, half))) => correct_forward(&px, d, half, &optics, &dir),
        _ => correct(&px, &optics, kind, &dir),
    };
    (out, Some(c))
}

/// The pipeline on a grey frame: stripe centres, blur correction (when the rig has
/// a PSF), reconstruction, parameters, and the blur term of the tooth height's
/// uncertainty ([`super::uncertainty`]: the tooth height measured uncorrected and
/// with the other correction too, so a frame with a PSF rig is measured two or three
/// times; the extraction once).
pub fn measure_grey(
    img: &image::GrayImage,
    rec: &Reconstructor,
    extractor: &Extractor,
    opt: &ProfileOptions,
) -> Result<InternalRun, InternalMeasureError> {
    let t0 = Instant::now();
    let (extraction, ghost, ghost_correction, points_px, clean) = match extractor {
        Extractor::Steger(steger) => {
            let (e, ghost, clean) = steger_centres_cleaned(img, rec, steger)?;
            let px: Vec<(f64, f64)> = e.points.iter().map(|p| (p.x, p.y)).collect();
            (Some(e), ghost, None, px, clean)
        }
        Extractor::Device(params) => {
            let points = device_stripe_points(img, params)?;
            let (px, corr) = device_centres(&points, rec, params, img.dimensions());
            (None, None, corr, px, None)
        }
    };
    let frame = clean.as_ref().unwrap_or(img);
    // The forward model needs the stripe's power along it, measured on the frame the
    // centres came from; it models Steger's Normal mode (the ghost modes refine it),
    // not the Hessian's.
    let density = |e: &Extraction| -> Option<Vec<f64>> {
        let Extractor::Steger(steger) = extractor else {
            return None;
        };
        (rec.rig().psf_sigma_px.is_some() && steger.mode != CentreMode::Hessian)
            .then(|| line_density(frame, &e.points, e.stripe_sigma_px))
    };
    let ridge = |px: &[(f64, f64)], e: &Extraction, d: Option<&[f64]>| {
        deblur(
            px.to_vec(),
            rec,
            CentreKind::Ridge,
            e.sigma_px,
            d.map(|d| (d, density_half_px(e.stripe_sigma_px))),
        )
    };
    // Steger's centres err along the stripe's image normal, the device's column
    // centroids along the columns.
    let errors = match extractor {
        Extractor::Steger(_) => ImageErrors::Normal,
        Extractor::Device(_) => ImageErrors::Columns,
    };
    let tooth_height = |px: &[(f64, f64)]| {
        measure_points_as(px, rec, opt, Some(errors))
            .ok()
            .map(|(_, _, m)| m.tooth_height_mm)
    };
    let applied_forward =
        matches!(extractor, Extractor::Steger(s) if s.blur_model == BlurModel::Forward);
    // The blur correction on Steger's ridge centres only: on the device's column
    // centroids the column rule (blur/) was measured to overcorrect (PSF sweep,
    // BENCHMARKS.md: tooth height mean -2.3 um uncorrected, +7.6 um corrected).
    let raw_px = points_px;
    let (points_px, blur_correction, forward_density) = match &extraction {
        Some(e) => {
            let d = density(e);
            let (px, c) = ridge(&raw_px, e, d.as_deref().filter(|_| applied_forward));
            (px, c, d)
        }
        None => (raw_px.clone(), None, None),
    };
    let (real, dropped, mut measurement) = measure_points_as(&points_px, rec, opt, Some(errors))?;
    let blur_budget = match (&extraction, rec.rig().psf_sigma_px) {
        (_, None) => None,
        (Some(e), Some(_)) => tooth_height(&raw_px).map(|raw| {
            // The rule the correction applied (forward asked for but no density, as in
            // the Hessian mode: the local rule).
            let forward_used = blur_correction.is_some_and(|c| c.model == BlurModel::Forward);
            let other = if forward_used {
                None
            } else {
                forward_density
                    .as_deref()
                    .and_then(|d| tooth_height(&ridge(&raw_px, e, Some(d)).0))
            };
            BlurBudget::ridge(raw, measurement.tooth_height_mm, other, forward_used)
        }),
        (None, Some(_)) => column_budget(&raw_px, rec, opt, measurement.tooth_height_mm),
    };
    if let Some(b) = &blur_budget {
        measurement.tooth_height_blur_u_mm = b.tooth_height_u_mm;
    }
    Ok(InternalRun {
        extraction,
        ghost,
        ghost_correction,
        psf_sigma_px: rec.rig().psf_sigma_px,
        sheet_mm: rec.rig().sheet_mm,
        blur_correction,
        blur_budget,
        points_px,
        real,
        dropped,
        measurement,
        elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
    })
}

/// The blur term of the device's uncorrected column centroids `px` whose tooth
/// height is `measured` (mm): the column rule's correction as the bound
/// ([`BlurBudget::columns`]); `None` when the rig has no PSF or the corrected
/// centroids give no tooth height.
fn column_budget(
    px: &[(f64, f64)],
    rec: &Reconstructor,
    opt: &ProfileOptions,
    measured: f64,
) -> Option<BlurBudget> {
    rec.rig().psf_sigma_px?;
    let (col, _) = deblur(px.to_vec(), rec, CentreKind::Column, 0.0, None);
    let (_, _, m) = measure_points_as(&col, rec, opt, Some(ImageErrors::Columns)).ok()?;
    Some(BlurBudget::columns(measured, m.tooth_height_mm))
}

/// The run of the device's column centroids `px` (frame pixels, already corrected
/// for the ghost by [`device_centres`], which gave `ghost_correction`): what
/// [`measure_grey`] does with [`Extractor::Device`] after the extraction, for
/// centroids that came from a device over the link (`measure-internal --port`).
pub fn measure_device_centres(
    px: Vec<(f64, f64)>,
    ghost_correction: Option<GhostCorrection>,
    rec: &Reconstructor,
    opt: &ProfileOptions,
) -> Result<InternalRun, ProfileError> {
    let t0 = Instant::now();
    let (real, dropped, mut measurement) =
        measure_points_as(&px, rec, opt, Some(ImageErrors::Columns))?;
    let blur_budget = column_budget(&px, rec, opt, measurement.tooth_height_mm);
    if let Some(b) = &blur_budget {
        measurement.tooth_height_blur_u_mm = b.tooth_height_u_mm;
    }
    Ok(InternalRun {
        extraction: None,
        ghost: None,
        ghost_correction,
        psf_sigma_px: rec.rig().psf_sigma_px,
        sheet_mm: rec.rig().sheet_mm,
        // No blur correction on the device's column centroids ([`measure_grey`]).
        blur_correction: None,
        blur_budget,
        points_px: px,
        real,
        dropped,
        measurement,
        elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
    })
}
