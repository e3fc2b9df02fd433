//! One coupling measured over several frames at different rotations: the frames of a
//! revolution on the lathe (`threadcam measure-internal --combine`). Its core,
//! [`combine_figures`], also combines a step block's frames slid along the face
//! (`threadcam measure-step --combine`, [`super::step::combine_steps`]).
//!
//! ```text
//!  frame 1 ─► measure (parameters/) ─► Parameters ─┐
//!  frame 2 ─► measure ─────────────► Parameters ──┼─► reject outlying frames
//!   ...                                            │   (median ± 5 robust sigmas)
//!  frame N ─► measure ─────────────► Parameters ──┘─► means, Type A se (below)
//! ```
//!
//! # Why several frames
//!
//! Within one frame the tooth height and taper are limited by the laser speckle, not
//! by the method: the stripe centre of a speckled stripe moves by a fraction of a
//! pixel, the same way wherever it is measured (Dorsch, Häusler and Herrmann's
//! speckle limit of laser triangulation), and neighbouring points share a speckle
//! grain. On the sweep's frames one frame scatters by 3-14 um in tooth height and
//! 0.2-0.7 mm/m in taper (k = 1, with the speckle contrast; BENCHMARKS.md); seed 001
//! sec. 5.3's mean errors on real couplings, 5.6 um and 0.43 mm/m, are of the same
//! order. A rotation
//! of the coupling moves a new patch of surface under the laser (1 deg is 0.6 mm of
//! arc at a 2-7/8 in coupling's radius, hundreds of speckle grains), so the speckle of
//! two rotations is independent, while pitch, tooth height and taper do not change:
//! the thread is a helix, and a rotation only shifts its profile along the axis in
//! the laser plane by `-P theta / 360 deg` (turned right-handed about the axis;
//! hil-sim `InternalScene::rotated`). Averaging `n` rotations divides the random
//! error by `sqrt(n)`; what repeats from frame to frame (the rig's calibration, the
//! extractor's bias) stays.
//!
//! # Combination
//!
//! The plain mean of each parameter over the frames used. With the per-frame
//! parameters estimated independently (each frame has its own profile phase and axis)
//! the mean is as informative as one joint fit of all frames and needs no model of
//! how the frames relate. A frame is rejected (and reported) when a parameter lies
//! more than [`REJECT_SIGMAS`] robust sigmas from the frames' median: the robust sigma
//! is `1.4826 MAD`, but at least the frames' median standard error, so that frames
//! agreeing better than their own noise are never rejected.
//!
//! # Uncertainty
//!
//! Type A: the standard error of the mean from the frames' scatter, `sd / sqrt(n)`
//! (k = 1), but never below what the frames' own fits predict for the mean,
//! `sqrt(mean(se^2) / n)` (`predicted_se`): with few frames the scatter is itself a
//! rough estimate (one degree of freedom for two frames) and could claim a precision
//! the frames do not have. It covers everything that varies between frames (speckle,
//! noise, the thread's own variation around its circumference); not what repeats
//! (calibration, extractor bias, temperature). When the frames scatter far less than
//! their fits say ([`independence_ratio`]), they are not independent views (the same
//! speckle: the part did not turn) and averaging them gains nothing: the standard
//! errors are then one frame's, `sqrt(mean(se^2))`, and `independent` says so.

use super::parameters::TaperDirection;
use super::parameters::{InternalMeasurement, Parameters};
use serde::Serialize;
use threadcam_host::stats::{median, robust_sigma};

/// Fewest frames a combination needs (one frame has no scatter to judge it by).
pub const MIN_FRAMES: usize = 2;

/// A frame is rejected beyond this many robust sigmas from the median (module doc).
pub const REJECT_SIGMAS: f64 = 5.0;

/// Frames are not independent views (the coupling did not turn, or one image was
/// given twice) when their scatter, pooled over the judged figures as the mean of
/// `sd^2 / se^2`, is below the square of this fraction of their own fits' standard
/// errors. It is set so that independent frames fall below it by chance with
/// probability [`INDEPENDENCE_FALSE_ALARM`] for 2 frames (far less for more): for
/// `figures` independent figures the pooled statistic of 2 frames is a chi-square of
/// `figures` degrees of freedom over `figures`, so the fraction is the square root of
/// its 1 % quantile over `figures`. Pitch, tooth height and taper count as three
/// (0.196); the step block's two heights, measured on the same points, as one
/// (0.0125: only a frame given twice is caught, not a block left unmoved between
/// frames whose noise alone changed).
pub fn independence_ratio(figures: usize) -> f64 {
    // 1 % quantiles of chi-square with 1, 2, 3 degrees of freedom.
    const Q01: [f64; 3] = [0.000_157, 0.020_10, 0.114_8];
    let k = figures.clamp(1, Q01.len());
    (Q01[k - 1] / k as f64).sqrt()
}

/// The chance that [`independence_ratio`] calls two independent frames dependent.
pub const INDEPENDENCE_FALSE_ALARM: f64 = 0.01;

/// Why frames give no combined measurement.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CombineError {
    /// Too few frames (measured, or left after rejection).
    #[error("{got} frames usable, a combination needs at least {need}")]
    TooFewFrames {
        /// Frames usable.
        got: usize,
        /// Needed.
        need: usize,
    },
    /// The frames were measured with different lead settings.
    #[error("frames disagree on the lead's thread count ({0} and {1})")]
    MixedLead(u32, u32),
    /// Step-block frames seen through different prism faces: their rigs differ by
    /// each mirror's calibration, which the scatter does not cover.
    #[error("frames are through different prism faces ({0} and {1}): combine one face's")]
    MixedFace(&'static str, &'static str),
}

/// A rejected frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rejected {
    /// Index in the frames given.
    pub frame: usize,
    /// The parameter that was out, and by how many robust sigmas.
    pub parameter: &'static str,
    /// Its distance from the median in robust sigmas.
    pub sigmas: f64,
}

/// The combined measurement.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Combined {
    /// The means, with the Type A standard errors of the means.
    pub parameters: Parameters,
    /// Frames given.
    pub frames: usize,
    /// Indices of the frames used.
    pub used: Vec<usize>,
    /// Frames rejected, with why.
    pub rejected: Vec<Rejected>,
    /// The frames' own standard errors for the mean, `sqrt(mean(se^2) / n)` (pitch
    /// mm, tooth height mm, taper mm/m).
    pub predicted_se: PredictedSe,
    /// Standard deviation over the frames used, one frame (pitch mm, tooth height mm,
    /// taper mm/m).
    pub frame_sd: PredictedSe,
    /// Whether the frames scattered as independent views do
    /// ([`independence_ratio`]); when not, the standard errors are one frame's.
    pub independent: bool,
}

/// Pitch, tooth height and taper figures of the same kind (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PredictedSe {
    /// Pitch (mm).
    pub pitch_mm: f64,
    /// Tooth height (mm).
    pub tooth_height_mm: f64,
    /// Taper (mm/m).
    pub taper_mm_per_m: f64,
}

/// One frame's figure to combine: (name, value, its standard error).
pub type Figure = (&'static str, f64, f64);

/// `N` figures combined over frames (module doc): the core of [`combine_parameters`]
/// and of the step block's [`super::step::combine_steps`].
#[derive(Clone, Debug, PartialEq)]
pub struct CombinedFigures<const N: usize> {
    /// Means over the frames used.
    pub mean: [f64; N],
    /// Type A standard errors of the means (module doc, "Uncertainty").
    pub se: [f64; N],
    /// The frames' own standard errors for the mean, `sqrt(mean(se^2) / n)`.
    pub predicted_se: [f64; N],
    /// Standard deviation over the frames used (one frame).
    pub frame_sd: [f64; N],
    /// Frames given.
    pub frames: usize,
    /// Indices of the frames used.
    pub used: Vec<usize>,
    /// Frames rejected, with why.
    pub rejected: Vec<Rejected>,
    /// Whether the frames scattered as independent views do ([`independence_ratio`]).
    pub independent: bool,
}

/// Mean and sample standard deviation.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (mean, var.sqrt())
}

/// Combines each frame's `N` figures (module doc). A frame with any figure or standard
/// error not finite is rejected; beyond that the first `judged` figures decide which
/// frames are rejected (robust sigmas) and whether the frames are independent views,
/// counted as `independent_figures` ([`independence_ratio`]); the rest are averaged
/// along (a lead beside the pitch it is made of).
pub fn combine_figures<const N: usize>(
    frames: &[[Figure; N]],
    judged: usize,
    independent_figures: usize,
) -> Result<CombinedFigures<N>, CombineError> {
    debug_assert!(judged <= N, "{judged} judged of {N} figures");
    let judged = judged.min(N);
    if frames.len() < MIN_FRAMES {
        return Err(CombineError::TooFewFrames {
            got: frames.len(),
            need: MIN_FRAMES,
        });
    }
    let mut rejected: Vec<Rejected> = vec![];
    // A frame without finite figures is not a measurement to average.
    for (i, f) in frames.iter().enumerate() {
        if let Some(bad) = f
            .iter()
            .find(|(_, v, se)| !v.is_finite() || !se.is_finite())
        {
            rejected.push(Rejected {
                frame: i,
                parameter: bad.0,
                sigmas: f64::INFINITY,
            });
        }
    }
    // Each judged figure's median and MAD over the finite frames.
    let ok: Vec<usize> = (0..frames.len())
        .filter(|i| !rejected.iter().any(|r| r.frame == *i))
        .collect();
    for k in 0..judged {
        if ok.is_empty() {
            break;
        }
        let figure: Vec<Figure> = frames.iter().map(|f| f[k]).collect();
        let values: Vec<f64> = ok.iter().map(|&i| figure[i].1).collect();
        let med = median(&mut values.clone());
        let se = median(&mut ok.iter().map(|&i| figure[i].2).collect::<Vec<_>>());
        let sigma = robust_sigma(&values, med).max(se);
        if sigma.is_nan() || sigma <= 0.0 {
            continue;
        }
        for &i in &ok {
            let z = (figure[i].1 - med).abs() / sigma;
            if z > REJECT_SIGMAS && !rejected.iter().any(|r| r.frame == i) {
                rejected.push(Rejected {
                    frame: i,
                    parameter: figure[i].0,
                    sigmas: z,
                });
            }
        }
    }
    rejected.sort_by_key(|r| r.frame);
    let used: Vec<usize> = (0..frames.len())
        .filter(|i| !rejected.iter().any(|r| r.frame == *i))
        .collect();
    if used.len() < MIN_FRAMES {
        return Err(CombineError::TooFewFrames {
            got: used.len(),
            need: MIN_FRAMES,
        });
    }
    let n = used.len() as f64;
    // (mean, sd, one frame's se: the root mean square of the frames') of figure k.
    let stats: [(f64, f64, f64); N] = core::array::from_fn(|k| {
        let (m, sd) = mean_sd(&used.iter().map(|&i| frames[i][k].1).collect::<Vec<_>>());
        let ms = used.iter().map(|&i| frames[i][k].2.powi(2)).sum::<f64>() / n;
        (m, sd, ms.sqrt())
    });
    let pooled = stats[..judged]
        .iter()
        .filter(|s| s.2 > 0.0)
        .map(|s| (s.1 / s.2).powi(2))
        .collect::<Vec<f64>>();
    let independent = pooled.is_empty()
        || pooled.iter().sum::<f64>() / pooled.len() as f64
            >= independence_ratio(independent_figures).powi(2);
    Ok(CombinedFigures {
        mean: stats.map(|s| s.0),
        se: stats.map(|s| {
            if independent {
                (s.1 / n.sqrt()).max(s.2 / n.sqrt())
            } else {
                s.2
            }
        }),
        predicted_se: stats.map(|s| s.2 / n.sqrt()),
        frame_sd: stats.map(|s| s.1),
        frames: frames.len(),
        used,
        rejected,
        independent,
    })
}

/// Combines the frames of one coupling (module doc).
pub fn combine(frames: &[&InternalMeasurement]) -> Result<Combined, CombineError> {
    let params: Vec<Parameters> = frames.iter().map(|m| m.parameters()).collect();
    combine_parameters(&params)
}

/// [`combine`] on the frames' parameters: pitch, tooth height and taper judged, the
/// lead averaged along.
pub fn combine_parameters(params: &[Parameters]) -> Result<Combined, CombineError> {
    if let Some(first) = params.first()
        && let Some(p) = params.iter().find(|p| p.lead_threads != first.lead_threads)
    {
        return Err(CombineError::MixedLead(first.lead_threads, p.lead_threads));
    }
    let figures: Vec<[Figure; 4]> = params
        .iter()
        .map(|p| {
            [
                ("pitch_mm", p.pitch_mm, p.pitch_se_mm),
                ("tooth_height_mm", p.tooth_height_mm, p.tooth_height_se_mm),
                ("taper_mm_per_m", p.taper_mm_per_m, p.taper_se_mm_per_m),
                ("lead_mm", p.lead_mm, p.lead_se_mm),
            ]
        })
        .collect();
    let c = combine_figures(&figures, 3, 3)?;
    // The direction most frames give (a tie: the first frame's).
    let towards = params
        .iter()
        .filter(|p| p.taper_direction == TaperDirection::OpeningTowardsCamera)
        .count();
    let taper_direction = if 2 * towards > params.len() {
        TaperDirection::OpeningTowardsCamera
    } else if 2 * towards < params.len() {
        TaperDirection::Away
    } else {
        params[0].taper_direction
    };
    let three = |v: [f64; 4]| PredictedSe {
        pitch_mm: v[0],
        tooth_height_mm: v[1],
        taper_mm_per_m: v[2],
    };
    Ok(Combined {
        parameters: Parameters {
            pitch_mm: c.mean[0],
            pitch_se_mm: c.se[0],
            lead_threads: params[0].lead_threads,
            lead_mm: c.mean[3],
            lead_se_mm: c.se[3],
            taper_mm_per_m: c.mean[2],
            taper_direction,
            taper_se_mm_per_m: c.se[2],
            tooth_height_mm: c.mean[1],
            tooth_height_se_mm: c.se[1],
            // Systematic: the same optics on every frame, not averaged down.
            tooth_height_blur_u_mm: c
                .used
                .iter()
                .map(|&i| params[i].tooth_height_blur_u_mm)
                .sum::<f64>()
                / c.used.len().max(1) as f64,
        },
        frames: c.frames,
        used: c.used,
        rejected: c.rejected,
        predicted_se: three(c.predicted_se),
        frame_sd: three(c.frame_sd),
        independent: c.independent,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(pitch: f64, h: f64, taper: f64) -> Parameters {
        Parameters {
            pitch_mm: pitch,
            pitch_se_mm: 0.0005,
            lead_threads: 10,
            lead_mm: 10.0 * pitch,
            lead_se_mm: 0.005,
            taper_mm_per_m: taper,
            taper_direction: TaperDirection::OpeningTowardsCamera,
            taper_se_mm_per_m: 0.4,
            tooth_height_mm: h,
            tooth_height_se_mm: 0.008,
            tooth_height_blur_u_mm: 0.0,
        }
    }

    #[test]
    fn the_mean_and_its_scatter_error_come_from_the_frames_used() {
        let frames = [
            p(3.175, 1.800, 62.0),
            p(3.176, 1.810, 63.0),
            p(3.174, 1.805, 62.5),
            p(3.175, 1.795, 62.5),
        ];
        let c = combine_parameters(&frames).unwrap();
        assert_eq!(c.used, vec![0, 1, 2, 3]);
        assert!((c.parameters.tooth_height_mm - 1.8025).abs() < 1e-12);
        assert!((c.parameters.taper_mm_per_m - 62.5).abs() < 1e-12);
        // sd of (-2.5, 7.5, 2.5, -7.5) um = 6.455 um; / 2 is below the fits' 8 um /
        // 2: the floor holds.
        assert!((c.frame_sd.tooth_height_mm - 0.0064550).abs() < 1e-6);
        assert!((c.predicted_se.tooth_height_mm - 0.004).abs() < 1e-12);
        assert!((c.parameters.tooth_height_se_mm - 0.004).abs() < 1e-12);
        // The taper scatters more than its fits say (sd 0.408 against 0.4 mm/m), so
        // the scatter rules: 0.408 / 2.
        assert!((c.parameters.taper_mm_per_m - 62.5).abs() < 1e-12);
        assert!((c.parameters.taper_se_mm_per_m - c.frame_sd.taper_mm_per_m / 2.0).abs() < 1e-12);
        assert!(c.independent);
        assert!((c.parameters.lead_mm - 31.75).abs() < 1e-9);
    }

    #[test]
    fn an_outlying_frame_is_rejected_and_named_but_noise_level_scatter_is_kept() {
        let mut frames: Vec<Parameters> = (0..9)
            .map(|i| p(3.175, 1.80 + 0.004 * f64::from(i % 3), 62.5))
            .collect();
        frames.push(p(3.175, 1.95, 62.5)); // 150 um off: a wrong tooth matched
        let c = combine_parameters(&frames).unwrap();
        assert_eq!(c.rejected.len(), 1);
        assert_eq!(c.rejected[0].frame, 9);
        assert_eq!(c.rejected[0].parameter, "tooth_height_mm");
        assert_eq!(c.used.len(), 9);
        assert!((c.parameters.tooth_height_mm - 1.804).abs() < 1e-12);
        // Frames within their own se of each other: MAD is 0 for the taper, and the
        // se floor keeps all of them.
        let same: Vec<Parameters> = (0..5).map(|_| p(3.175, 1.8, 62.5)).collect();
        let c = combine_parameters(&same).unwrap();
        assert!(c.rejected.is_empty());
        // ... and identical frames are not independent views: one frame's se.
        assert!(!c.independent);
        assert_eq!(c.parameters.tooth_height_se_mm, 0.008);
        assert_eq!(c.parameters.taper_se_mm_per_m, 0.4);
    }

    #[test]
    fn a_frame_without_finite_figures_is_rejected() {
        let mut bad = p(3.175, 1.8, 62.5);
        bad.taper_se_mm_per_m = f64::NAN;
        let frames = [p(3.175, 1.80, 62.0), bad, p(3.175, 1.81, 63.0)];
        let c = combine_parameters(&frames).unwrap();
        assert_eq!(c.used, vec![0, 2]);
        assert_eq!(c.rejected[0].parameter, "taper_mm_per_m");
        assert!(c.parameters.taper_se_mm_per_m.is_finite());
    }

    #[test]
    fn the_independence_ratio_is_the_chi_square_quantile_of_its_figures() {
        // 2 frames, k independent figures: P(chi2_k / k < r^2) = 1 %. For k = 1,
        // chi2_1 < x is |z| < sqrt(x): 2 Phi(sqrt(x)) - 1 = 0.01, sqrt(x) = 0.012533.
        assert!((independence_ratio(1) - 0.012_533).abs() < 1e-4);
        // k = 2: P(chi2_2 < x) = 1 - exp(-x / 2).
        let x = independence_ratio(2).powi(2) * 2.0;
        assert!((1.0 - (-x / 2.0).exp() - INDEPENDENCE_FALSE_ALARM).abs() < 1e-4);
        assert!((independence_ratio(3) - 0.1956).abs() < 1e-3);
    }

    #[test]
    fn too_few_frames_or_mixed_leads_are_refused() {
        assert_eq!(
            combine_parameters(&[p(3.175, 1.8, 62.5)]),
            Err(CombineError::TooFewFrames { got: 1, need: 2 })
        );
        let mut b = p(3.175, 1.8, 62.5);
        b.lead_threads = 5;
        assert_eq!(
            combine_parameters(&[p(3.175, 1.8, 62.5), b]),
            Err(CombineError::MixedLead(10, 5))
        );
    }
}
