//! The seed's accuracy check of the internal rig (seed 001 sec. 5.2, Fig. 11): the
//! laser stripe across a ceramic step block standing in front of a prism face, its
//! points reconstructed (seed Eq. 4-9), split into steps, and the height between the
//! middle and the lower step (the seed's 10 mm standard) measured.
//!
//! ```text
//! grey frame ─► stripe centres (device extractor, or Steger)             px
//!   ─► Reconstructor: ray ∩ laser plane, un-mirror                       mm, camera frame
//!   ─► the face most points come through; keep its points
//!   ─► 2-D coordinates in the lit plane L = M_face(laser plane)         (all points lie in L)
//!   ─► step normal nu: the direction within ±search_deg of the face normal
//!      (projected into L) whose offset histogram nu . p is sharpest
//!   ─► clusters: the offset window of ±band_mm holding most points, long enough
//!      (a riser crosses the bands, its points do not make a line) ─► trim ends
//!   ─► per step: total-least-squares line in L, 4 sigma (MAD) outlier loop
//!   ─► lower = farthest from the face, middle, upper
//!   ─► step_height_mm = mean distance of the middle points from the lower line
//!      plane_distance_mm = offset difference of a common-direction (parallel) fit
//! ```
//!
//! Units: millimetres in the camera frame for points, lines and heights; micrometres
//! for the per-point error figures; degrees for angles.
//!
//! # What one stripe measures
//!
//! All stripe points lie in the lit plane, so each step top gives a line, not a plane:
//! a plane fit would be degenerate. The step's "plane" here is the plane through the
//! fitted line perpendicular to the lit plane, and a point's distance from it is its
//! in-plane distance from the line. That is the step height when the step normal lies
//! in the lit plane, as in the seed's setup (the block's step surfaces "placed
//! parallel to the reflective surface", whose normal lies in the fan plane); a step
//! normal tipped by `theta` out of the lit plane reads `H / cos theta` (1 deg: +1.5 um
//! on 10 mm). `mirror_parallel_mm` is the seed's easy route instead: it takes the step
//! planes' normal to be the calibrated face normal and differences the steps' mean
//! distances from the face; it is exact only for a block set truly parallel to the face
//! (a tilt of `alpha` in the lit plane moves it by about `L sin(alpha)`, L the lever
//! between the steps' centres), so it is reported, not used.
//!
//! # Uncertainty (k = 1)
//!
//! From the fits, the points taken as independent: for the seed's figure
//! `u^2 = s_M^2 / n_M + s_L^2 / n_L + (t_M - t_L)^2 s_L^2 / S_tt,L`, the scatter of the
//! middle points about their own line, the lower line's offset and its slope over the
//! lever between the two steps' centres along the line. The calibration's error and the
//! extractor's repeating bias are not in it. The per-point errors of seed Fig. 11 (d)
//! are `e_i = distance_i - nominal` over the middle points: maximum `|e_i|`, mean,
//! RMS, and the standard deviation.

use super::correlated::variance_factor;
use super::measure::{Extractor, device_centres, device_stripe_points, steger_centres};
use super::reconstruct::{Face, RealPoint, Reconstructor};
use super::rig::Plane;
use super::steger::StegerError;
use nalgebra::Vector3;
use serde::Serialize;
use std::time::Instant;
use threadcam_host::stats::median;

/// Width of an offset histogram bin (mm).
pub const BIN_MM: f64 = 0.05;
/// Step of the coarse direction search (deg); refined to 1/50 of it.
pub const SEARCH_STEP_DEG: f64 = 0.25;
/// Robust outlier limit, in MAD-derived sigmas.
pub const OUTLIER_SIGMAS: f64 = 4.0;
/// Largest RMS residual of a step's line fit, as a fraction of the band half-width
/// `band_mm` (issue 18 item 7). Points spread evenly over the band (noise, no step:
/// any band then holds points) give `1 / sqrt(3) = 0.577`; a step top's points lie
/// on a line to within the stripe's speckle (about 30 um on the simulator's frames,
/// 0.1 of the default 0.3 mm band).
pub const MAX_RESIDUAL_BAND_FRACTION: f64 = 0.4;
/// Default plausibility band of the step height about the nominal, as a fraction of
/// the nominal (`StepOptions::plausible_fraction`): a height farther off is not the
/// block the user named (or not a block at all), whatever its fit says.
pub const PLAUSIBLE_FRACTION: f64 = 0.1;

/// Options of [`measure_step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOptions {
    /// Nominal middle-lower height (mm) for the per-point errors (the seed's 10).
    pub nominal_mm: f64,
    /// Half-width of a step's offset band (mm).
    pub band_mm: f64,
    /// Points dropped at each end of a step, along the line (mm): the corners, where
    /// the stripe's profile meets the riser's.
    pub trim_mm: f64,
    /// Fewest points of a step.
    pub min_points: usize,
    /// Shortest step, along the line (mm).
    pub min_length_mm: f64,
    /// The step normal is searched within this angle of the face normal (deg).
    pub search_deg: f64,
    /// The step height must lie within `nominal_mm * (1 +- plausible_fraction)`
    /// ([`PLAUSIBLE_FRACTION`]).
    pub plausible_fraction: f64,
}

impl Default for StepOptions {
    fn default() -> Self {
        StepOptions {
            nominal_mm: 10.0,
            band_mm: 0.3,
            trim_mm: 1.0,
            min_points: 30,
            min_length_mm: 4.0,
            search_deg: 15.0,
            plausible_fraction: PLAUSIBLE_FRACTION,
        }
    }
}

/// Why a frame gave no step height.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The extractor refused the image (bad input).
    #[error("stripe extraction: {0}")]
    Extract(#[from] StegerError),
    /// An option is out of range (bad input).
    #[error("bad option: {0}")]
    BadOption(&'static str),
    /// Too few stripe points reconstruct through a prism face.
    #[error("{found} stripe points reconstruct through a prism face; need {need}")]
    TooFewPoints {
        /// Points found.
        found: usize,
        /// Points needed.
        need: usize,
    },
    /// Fewer than two steps (lower and middle) were found.
    #[error(
        "found {found} step(s) of >= {min_points} points and >= {min_length_mm} mm; need the lower and the middle step"
    )]
    TooFewSteps {
        /// Steps found.
        found: usize,
        /// The points limit.
        min_points: usize,
        /// The length limit (mm).
        min_length_mm: f64,
    },
    /// Steps were found but cannot be a step block's (residuals, height).
    #[error("{0}")]
    Implausible(ImplausibleStep),
}

/// Why the steps found are not a step block (issue 18 item 7): exit 3.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImplausibleStep {
    /// A step's points do not lie on a line: they fill the band as noise would.
    #[error(
        "the {step} step's line-fit residuals are {rms_um:.0} um rms, more than the {limit_um:.0} um a stripe on a step top gives ({fraction} of the {band_mm} mm band; points spread evenly over the band give 0.58): no step in the frame"
    )]
    Residuals {
        /// Which step.
        step: &'static str,
        /// Its residual RMS (um).
        rms_um: f64,
        /// The limit (um).
        limit_um: f64,
        /// [`MAX_RESIDUAL_BAND_FRACTION`].
        fraction: f64,
        /// The band half-width (mm).
        band_mm: f64,
    },
    /// The height is far from the nominal.
    #[error(
        "step height {height_mm:.4} mm is outside the plausibility band {lo:.4}..{hi:.4} mm (nominal {nominal_mm} mm +- {pct}%): not the block named by --nominal-mm"
    )]
    Height {
        /// The height found (mm).
        height_mm: f64,
        /// The nominal (mm).
        nominal_mm: f64,
        /// Band, percent of the nominal.
        pct: f64,
        /// Lower limit (mm).
        lo: f64,
        /// Upper limit (mm).
        hi: f64,
    },
}

impl StepError {
    /// Whether the user can fix it (exit 2), rather than the frame holding no step
    /// block (exit 3).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, StepError::Extract(_) | StepError::BadOption(_))
    }
}

/// One step top: its line in the lit plane.
#[derive(Clone, Debug, Serialize)]
pub struct StepLine {
    /// "lower", "middle" or "upper".
    pub name: &'static str,
    /// Points fitted (after trimming and outliers).
    pub points: usize,
    /// Points dropped as outliers.
    pub outliers: usize,
    /// Centroid (camera frame, mm).
    pub centroid_mm: [f64; 3],
    /// Unit direction of the line (camera frame).
    pub direction: [f64; 3],
    /// Unit normal of the line within the lit plane, towards the face (camera frame).
    pub normal: [f64; 3],
    /// Length covered by the points (mm).
    pub length_mm: f64,
    /// RMS distance of the points from the line (um).
    pub rms_um: f64,
    /// Mean distance of the points from the face (mm).
    pub face_distance_mm: f64,
}

/// Per-point errors of the middle step against the nominal (seed Fig. 11 d), um.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PointErrors {
    /// Largest `|distance - nominal|`.
    pub max_abs_um: f64,
    /// Mean of `distance - nominal`.
    pub mean_um: f64,
    /// RMS of `distance - nominal`.
    pub rms_um: f64,
    /// Standard deviation of the distances.
    pub std_um: f64,
}

/// The step measurement of one frame.
#[derive(Clone, Debug, Serialize)]
pub struct StepMeasurement {
    /// The face the block is seen through.
    pub face: Face,
    /// The seed's figure: mean distance of the middle points from the lower step's
    /// plane (mm).
    pub step_height_mm: f64,
    /// Its standard uncertainty (k = 1, mm).
    pub step_height_se_mm: f64,
    /// Plane-to-plane distance of the lower and middle steps from a fit with a common
    /// direction (mm).
    pub plane_distance_mm: f64,
    /// Its standard uncertainty (k = 1, mm).
    pub plane_distance_se_mm: f64,
    /// Difference of the steps' mean distances from the calibrated face (mm; module
    /// doc: exact only for a block parallel to the face).
    pub mirror_parallel_mm: f64,
    /// Upper step above the middle one (mean distance from the middle line), if seen.
    pub upper_middle_mm: Option<f64>,
    /// Angle between the lower and the middle lines (deg).
    pub parallelism_deg: f64,
    /// Angle of the lower line's normal from the face normal, in the lit plane (deg).
    pub tilt_to_face_deg: f64,
    /// Nominal height the errors are taken against (mm).
    pub nominal_mm: f64,
    /// Per-point errors of the middle step (seed Fig. 11 d).
    pub errors: PointErrors,
    /// The steps, lower first.
    pub steps: Vec<StepLine>,
    /// Reconstructed points through the block's face.
    pub face_points: usize,
    /// Points on no step (risers, ends, stray).
    pub unassigned: usize,
}

/// One measured frame.
#[derive(Clone, Debug)]
pub struct StepRun {
    /// Stripe centres (px).
    pub points_px: Vec<(f64, f64)>,
    /// Their 3D points (those with one).
    pub real: Vec<RealPoint>,
    /// Centres not measured, by why.
    pub dropped: super::reconstruct::Dropped,
    /// The measurement.
    pub measurement: StepMeasurement,
    /// The ghost taken off the frame (Steger, rig-ghost) ...
    pub ghost: Option<super::ghost::GhostEstimate>,
    /// ... or off the device's centroids (the rig's model).
    pub ghost_correction: Option<super::device_ghost::GhostCorrection>,
    /// Wall time (ms).
    pub elapsed_ms: f64,
}

/// Measures the step height from reconstructed stripe points (module doc).
pub fn measure_points(
    real: &[RealPoint],
    rec: &Reconstructor,
    opt: &StepOptions,
) -> Result<StepMeasurement, StepError> {
    let ok = |v: f64, lo: f64| v.is_finite() && v > lo;
    if !(ok(opt.nominal_mm, 0.0)
        && ok(opt.band_mm, 0.0)
        && ok(opt.trim_mm, -1e-12)
        && ok(opt.min_length_mm, -1e-12)
        && ok(opt.search_deg, -1e-12)
        && opt.search_deg <= 45.0
        && opt.min_points >= 3
        && ok(opt.plausible_fraction, 0.0)
        && opt.plausible_fraction <= 1.0)
    {
        return Err(StepError::BadOption(
            "nominal, band > 0; trim, length, search >= 0 (search <= 45 deg); min points >= 3; plausibility band within (0, 100] %",
        ));
    }
    // The block's face: the one most points come through.
    let count = |f: Face| real.iter().filter(|p| p.face == f).count();
    let face = if count(Face::I2) > count(Face::I1) {
        Face::I2
    } else {
        Face::I1
    };
    let pts: Vec<&RealPoint> = real.iter().filter(|p| p.face == face).collect();
    let need = 2 * opt.min_points;
    if pts.len() < need {
        return Err(StepError::TooFewPoints {
            found: pts.len(),
            need,
        });
    }
    let rig = rec.rig();
    let mirror = rig.mirrors[face.index()];
    let lit = mirror.reflect_plane(&rig.laser_plane);
    // Basis of the lit plane: e_y the face normal's projection (pointing away from
    // the face, to the camera's and the block's side), e_x completing it.
    let n_l = lit.normal();
    let n_f = mirror.normal();
    let mut e_y = n_f - n_l * n_l.dot(&n_f);
    if e_y.norm() < 1e-6 {
        return Err(StepError::BadOption(
            "the lit laser plane is parallel to the prism face",
        ));
    }
    e_y = e_y.normalize();
    let e_x = n_l.cross(&e_y);
    // Orientation: the Reconstructor orients the face normal towards the camera, the
    // side the block stands on; a point's distance from the face is n_f . p - d_f.
    let face_dist = |p: &Vector3<f64>| mirror.distance(p);
    let p2: Vec<P2> = pts
        .iter()
        .map(|p| P2 {
            x: p.real_mm.dot(&e_x),
            y: p.real_mm.dot(&e_y),
        })
        .collect();
    let to3 = |x: f64, y: f64| e_x * x + e_y * y + n_l * lit.d;

    // Step normal: the sharpest offset histogram near the face normal.
    let span = opt.search_deg.to_radians();
    let coarse = SEARCH_STEP_DEG.to_radians();
    let n_coarse = (span / coarse).ceil() as i64;
    let best = (-n_coarse..=n_coarse)
        .map(|i| i as f64 * coarse)
        .map(|th| (th, sharpness(&p2, th)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0.0, |b| b.0);
    let fine = coarse / 50.0;
    let th = (-50..=50)
        .map(|i| best + i as f64 * fine)
        .map(|th| (th, sharpness(&p2, th)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(best, |b| b.0);
    let (sn, cs) = th.sin_cos();
    let offset = |q: &P2| q.x * sn + q.y * cs;

    // Clusters: greedy densest bands.
    let mut free: Vec<bool> = vec![true; p2.len()];
    let mut clusters: Vec<Vec<P2>> = Vec::new();
    loop {
        // The window of width 2 band_mm holding the most free points (two pointers
        // over the sorted offsets); its median is the step's offset.
        let mut offs: Vec<f64> = p2
            .iter()
            .zip(&free)
            .filter(|(_, f)| **f)
            .map(|(q, _)| offset(q))
            .collect();
        offs.sort_by(f64::total_cmp);
        let (mut best_n, mut best_lo, mut hi_i) = (0usize, 0usize, 0usize);
        for lo_i in 0..offs.len() {
            while hi_i < offs.len() && offs[hi_i] - offs[lo_i] <= 2.0 * opt.band_mm {
                hi_i += 1;
            }
            if hi_i - lo_i > best_n {
                (best_n, best_lo) = (hi_i - lo_i, lo_i);
            }
        }
        if best_n < opt.min_points {
            break;
        }
        let centre = median(&mut offs[best_lo..best_lo + best_n]);
        let idx: Vec<usize> = (0..p2.len())
            .filter(|&i| free[i] && (offset(&p2[i]) - centre).abs() <= opt.band_mm)
            .collect();
        if idx.len() < opt.min_points {
            break;
        }
        for &i in &idx {
            free[i] = false;
        }
        let members: Vec<P2> = idx.iter().map(|&i| p2[i]).collect();
        let t: Vec<f64> = members.iter().map(|q| q.x * cs - q.y * sn).collect();
        let (lo, hi) = t
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if hi - lo < opt.min_length_mm + 2.0 * opt.trim_mm {
            continue; // a riser's crossing of the band, or a fragment
        }
        let kept: Vec<P2> = members
            .iter()
            .zip(&t)
            .filter(|(_, tv)| **tv >= lo + opt.trim_mm && **tv <= hi - opt.trim_mm)
            .map(|(q, _)| *q)
            .collect();
        if kept.len() >= opt.min_points {
            clusters.push(kept);
        }
        if clusters.len() >= 8 {
            break;
        }
    }
    let assigned: usize = clusters.iter().map(Vec::len).sum();
    if clusters.len() < 2 {
        return Err(StepError::TooFewSteps {
            found: clusters.len(),
            min_points: opt.min_points,
            min_length_mm: opt.min_length_mm,
        });
    }
    // Fit, and order by distance from the face: lower (farthest) first.
    let mut fits: Vec<(Line, Vec<P2>, usize, f64)> = clusters
        .into_iter()
        .map(|c| {
            let (l, kept, out) = robust_line(c);
            let fd = face_dist(&to3(l.c.0, l.c.1));
            (l, kept, out, fd)
        })
        .collect();
    fits.sort_by(|a, b| b.3.total_cmp(&a.3));
    fits.truncate(3);
    // Orient each line's normal towards the face (e_y points away from it).
    for f in &mut fits {
        if f.0.nrm.1 > 0.0 {
            f.0.nrm = (-f.0.nrm.0, -f.0.nrm.1);
            f.0.dir = (-f.0.dir.0, -f.0.dir.1);
        }
    }
    let (lower, lp) = (&fits[0].0, &fits[0].1);
    let (middle, mp) = (&fits[1].0, &fits[1].1);
    // A step top's points lie on a line; noise fills the band (issue 18 item 7).
    let limit_mm = MAX_RESIDUAL_BAND_FRACTION * opt.band_mm;
    for (name, l) in [("lower", lower), ("middle", middle)] {
        // NaN residuals fail too.
        if l.s.is_nan() || l.s > limit_mm {
            return Err(StepError::Implausible(ImplausibleStep::Residuals {
                step: name,
                rms_um: l.s * 1e3,
                limit_um: limit_mm * 1e3,
                fraction: MAX_RESIDUAL_BAND_FRACTION,
                band_mm: opt.band_mm,
            }));
        }
    }

    // The seed's figure: mean distance of the middle points from the lower line.
    let d: Vec<f64> = mp.iter().map(|q| dist(lower, q)).collect();
    let n_m = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n_m;
    let std = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n_m - 1.0).max(1.0)).sqrt();
    let stt_l: f64 = lp.iter().map(|q| along(lower, q).powi(2)).sum();
    let lever = along(
        lower,
        &P2 {
            x: middle.c.0,
            y: middle.c.1,
        },
    );
    let n_l_pts = lp.len() as f64;
    // Neighbouring points share speckle: each line's variances grow by its residuals'
    // AR(1) factor (super::correlated).
    let (fl, fm) = (
        correlation_factor(lower, lp),
        correlation_factor(middle, mp),
    );
    let se = (fm * middle.s.powi(2) / n_m
        + fl * lower.s.powi(2) / n_l_pts
        + fl * lever * lever * lower.s.powi(2) / stt_l.max(1e-12))
    .sqrt();

    // Common-direction fit: pooled scatter of both centred sets.
    let sl = scatter(lp, lower.c);
    let sm = scatter(mp, middle.c);
    let mut dir = major([sl[0] + sm[0], sl[1] + sm[1], sl[2] + sm[2]]);
    let mut nrm = (-dir.1, dir.0);
    if nrm.1 > 0.0 {
        nrm = (-nrm.0, -nrm.1);
        dir = (-dir.0, -dir.1);
    }
    let common = |c: (f64, f64)| Line {
        c,
        dir,
        nrm,
        s: 0.0,
    };
    let (cl, cm) = (common(lower.c), common(middle.c));
    let plane_distance = dist(
        &cl,
        &P2 {
            x: middle.c.0,
            y: middle.c.1,
        },
    );
    let ss: f64 = lp.iter().map(|q| dist(&cl, q).powi(2)).sum::<f64>()
        + mp.iter().map(|q| dist(&cm, q).powi(2)).sum::<f64>();
    let s_pool = (ss / (lp.len() + mp.len()).saturating_sub(3).max(1) as f64).sqrt();
    let stt: f64 = lp.iter().map(|q| along(&cl, q).powi(2)).sum::<f64>()
        + mp.iter().map(|q| along(&cm, q).powi(2)).sum::<f64>();
    let lever_c = along(
        &cl,
        &P2 {
            x: middle.c.0,
            y: middle.c.1,
        },
    );
    // Offsets of both sets, and the common direction's error over the lever between
    // the centroids.
    let f_pool = (fl * n_l_pts + fm * n_m) / (n_l_pts + n_m);
    let plane_se = (s_pool.powi(2)
        * (fm / n_m + fl / n_l_pts + f_pool * lever_c * lever_c / stt.max(1e-12)))
    .sqrt();

    let e: Vec<f64> = d.iter().map(|v| v - opt.nominal_mm).collect();
    let errors = PointErrors {
        max_abs_um: e.iter().fold(0.0f64, |a, v| a.max(v.abs())) * 1e3,
        mean_um: e.iter().sum::<f64>() / n_m * 1e3,
        rms_um: (e.iter().map(|v| v * v).sum::<f64>() / n_m).sqrt() * 1e3,
        std_um: std * 1e3,
    };
    let upper_middle = fits
        .get(2)
        .map(|(_, up, _, _)| up.iter().map(|q| dist(middle, q)).sum::<f64>() / up.len() as f64);
    let angle = |a: (f64, f64), b: (f64, f64)| (a.0 * b.1 - a.1 * b.0).atan2(a.0 * b.0 + a.1 * b.1);
    let names = ["lower", "middle", "upper"];
    let steps = fits
        .iter()
        .zip(names)
        .map(|((l, kept, out, fd), name)| {
            let ts: Vec<f64> = kept.iter().map(|q| along(l, q)).collect();
            let (lo, hi) = ts
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let v3 = |v: (f64, f64)| {
                let w = e_x * v.0 + e_y * v.1;
                [w.x, w.y, w.z]
            };
            let c = to3(l.c.0, l.c.1);
            let rms = (kept.iter().map(|q| dist(l, q).powi(2)).sum::<f64>()
                / kept.len().max(1) as f64)
                .sqrt();
            StepLine {
                name,
                points: kept.len(),
                outliers: *out,
                centroid_mm: [c.x, c.y, c.z],
                direction: v3(l.dir),
                normal: v3(l.nrm),
                length_mm: hi - lo,
                rms_um: rms * 1e3,
                face_distance_mm: *fd,
            }
        })
        .collect();
    let face_mean =
        |p: &[P2]| p.iter().map(|q| face_dist(&to3(q.x, q.y))).sum::<f64>() / p.len().max(1) as f64;
    let (lo, hi) = (
        opt.nominal_mm * (1.0 - opt.plausible_fraction),
        opt.nominal_mm * (1.0 + opt.plausible_fraction),
    );
    if !(lo..=hi).contains(&mean) {
        return Err(StepError::Implausible(ImplausibleStep::Height {
            height_mm: mean,
            nominal_mm: opt.nominal_mm,
            pct: opt.plausible_fraction * 100.0,
            lo,
            hi,
        }));
    }
    Ok(StepMeasurement {
        face,
        step_height_mm: mean,
        step_height_se_mm: se,
        plane_distance_mm: plane_distance,
        plane_distance_se_mm: plane_se,
        mirror_parallel_mm: face_mean(lp) - face_mean(mp),
        upper_middle_mm: upper_middle,
        parallelism_deg: angle(lower.dir, middle.dir).to_degrees().abs(),
        tilt_to_face_deg: angle((0.0, -1.0), lower.nrm).to_degrees(),
        nominal_mm: opt.nominal_mm,
        errors,
        steps,
        face_points: pts.len(),
        unassigned: pts.len() - assigned,
    })
}

/// The whole check on a grey frame: stripe centres, reconstruction, step height.
pub fn measure_step(
    img: &image::GrayImage,
    rec: &Reconstructor,
    extractor: &Extractor,
    opt: &StepOptions,
) -> Result<StepRun, StepError> {
    let t0 = Instant::now();
    let (points_px, ghost, ghost_correction) = match extractor {
        Extractor::Steger(o) => {
            let (e, ghost) = steger_centres(img, rec, o)?;
            (e.points.iter().map(|p| (p.x, p.y)).collect(), ghost, None)
        }
        Extractor::Device(p) => {
            let (px, c) = device_centres(&device_stripe_points(img, p)?, rec, p, img.dimensions());
            (px, None, c)
        }
    };
    let (real, dropped) = rec.points(&points_px);
    let measurement = measure_points(&real, rec, opt)?;
    Ok(StepRun {
        points_px,
        real,
        dropped,
        measurement,
        ghost,
        ghost_correction,
        elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
    })
}

/// The step height and plane distance of one block over several frames, the block
/// slid along the face between them (`threadcam measure-step --combine`).
///
/// One frame is speckle-limited: about 13 um rms on the sweep's frames, and no
/// extractor could do better than about 5 um (BENCHMARKS.md "The speckle limit").
/// Sliding the block puts a new patch of its surface under the laser, so each frame
/// brings new speckle while the step stays; the frames are combined as a revolution's
/// are ([`super::revolution`], module doc: rejection beyond 5 robust sigmas, the Type A
/// standard error never below the fits', one frame's when the frames are not
/// independent views).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepCombined {
    /// Mean of the frames' seed figures (mm).
    pub step_height_mm: f64,
    /// Its standard error (k = 1, mm).
    pub step_height_se_mm: f64,
    /// Mean of the frames' parallel-fit distances (mm).
    pub plane_distance_mm: f64,
    /// Its standard error (k = 1, mm).
    pub plane_distance_se_mm: f64,
    /// The frames' own standard errors for the means (mm).
    pub predicted_se: StepFigures,
    /// Standard deviations over the frames used, one frame (mm).
    pub frame_sd: StepFigures,
    /// Frames combined (measured; the CLI's `frames.given` adds those that were not).
    pub frames: usize,
    /// Indices of the frames used.
    pub used: Vec<usize>,
    /// Frames rejected, with why.
    pub rejected: Vec<super::revolution::Rejected>,
    /// Whether the frames scattered as independent views do.
    pub independent: bool,
}

/// The two heights of a step measurement, as one kind of figure (mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StepFigures {
    /// The seed's figure.
    pub step_height_mm: f64,
    /// The parallel fit.
    pub plane_distance_mm: f64,
}

/// Combines one block's frames ([`StepCombined`]).
pub fn combine_steps(
    frames: &[&StepMeasurement],
) -> Result<StepCombined, super::revolution::CombineError> {
    if let Some(first) = frames.first()
        && let Some(m) = frames.iter().find(|m| m.face != first.face)
    {
        return Err(super::revolution::CombineError::MixedFace(
            first.face.name(),
            m.face.name(),
        ));
    }
    let figures: Vec<[super::revolution::Figure; 2]> = frames
        .iter()
        .map(|m| {
            [
                ("step_height_mm", m.step_height_mm, m.step_height_se_mm),
                (
                    "plane_distance_mm",
                    m.plane_distance_mm,
                    m.plane_distance_se_mm,
                ),
            ]
        })
        .collect();
    // Both heights come from the same points: one figure for the independence test.
    let c = super::revolution::combine_figures(&figures, 2, 1)?;
    let two = |v: [f64; 2]| StepFigures {
        step_height_mm: v[0],
        plane_distance_mm: v[1],
    };
    Ok(StepCombined {
        step_height_mm: c.mean[0],
        step_height_se_mm: c.se[0],
        plane_distance_mm: c.mean[1],
        plane_distance_se_mm: c.se[1],
        predicted_se: two(c.predicted_se),
        frame_sd: two(c.frame_sd),
        frames: c.frames,
        used: c.used,
        rejected: c.rejected,
        independent: c.independent,
    })
}

/// The lit plane of `face` (the fan mirrored in the face), camera frame.
pub fn lit_plane(rec: &Reconstructor, face: Face) -> Plane {
    let rig = rec.rig();
    rig.mirrors[face.index()].reflect_plane(&rig.laser_plane)
}

mod line;
use line::*;
