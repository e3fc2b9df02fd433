//! Pitch, tooth height and taper of the internal thread from its two reconstructed
//! profiles in the laser plane (seed 001 sec. 5.3 and API 5B as the seed quotes it:
//! "the pitch is the distance between 10 threads along the axis; the tooth height is
//! the radial distance between the tooth crest (or root) and the corresponding root
//! (or crest) envelope; the taper is the change rate of the diameter over the thread
//! length", the crests and roots "extracted and linearly fitted").
//!
//! ```text
//! real points (camera frame) of I1 (left) and I2 (right), all in the laser plane
//!   ─► 2-D laser-plane coordinates ─► axis: first the bisector of the two sides'
//!      principal lines, then of the two pitch lines (iterated)
//!   ─► per side, in the axis frame (u axial mm, r radial mm, r ⟂ axis):
//!      outliers off (running median) ─► crest runs (smallest r: the internal
//!      thread's tooth tips) and root runs ─► a circle fitted to each crest / root arc,
//!      after removing the cone slope (the form sits on the pitch cone radially) ─►
//!      apex = arc centre ∓ arc radius, radially
//!   ─► per side: crest line and root line with a common slope b (least squares
//!      over the apexes), the start of
//!   ─► per side: the whole-profile form fit (super::form_fit: every point, the
//!      API 5B round form by orthogonal distance): slope b, crest line, tooth height
//!      = root line - crest line (radial, ⟂ axis); the apex lines when it fails
//!   ─► pitch: apex u = c(side, kind) + P n (n integer for crests, +1/2 for roots),
//!      and the same for the flanks' crossings of the side's pitch line (the mid line
//!      of crest and root lines; n + 1/4 rising, n + 3/4 falling: a straight-line fit
//!      over the flank's middle 60 %), least squares over both sides, each side and
//!      kind with its own intercept; lead over N threads = N P
//!   ─► taper on the diameter: b_left + b_right (mm/mm, reported mm/m)
//! ```
//!
//! # Definitions, matched to the simulator's truth (hil-sim `internal/thread.rs`)
//!
//! The thread surface is `rho(z) = r_p + (taper/2) z + delta(w)`: the form `delta` is
//! measured radially (perpendicular to the axis) from the pitch cone. Its crest and
//! root envelopes are straight lines at the apex radii, `h = H - S_c - S_r` apart
//! radially; the apexes are axially `P/2` apart. So the tooth height here is the
//! radial (⟂ axis) distance of the two fitted envelopes, not the distance normal to the
//! cone (which is shorter by `cos(atan(taper/2))`, 0.9 um at 1:16); the pitch is axial;
//! the taper is the diametral change per axial length.
//!
//! # Uncertainty
//!
//! Standard errors (k = 1) of the least-squares fits from their residuals: the pitch
//! from the apex positions and flank crossings (one per feature, not inflated: the
//! features are on different teeth), the tooth height and each side's slope from the
//! form fit (inflated for neighbouring points' correlated errors,
//! [`super::form_fit`]) or, without it, from the apex radii (one per apex, not
//! inflated). They cover the random part of stripe extraction within one frame. Not
//! included: the rig calibration's uncertainty (camera, laser plane, mirrors), biases
//! of the stripe extractor that repeat from tooth to tooth, deviations of the real
//! thread form from its arcs, and temperature. The blur bias that the correction
//! leaves (it repeats on every tooth) is a model term beside the standard error,
//! [`InternalMeasurement::tooth_height_blur_u_mm`] ([`super::uncertainty`]); verdicts
//! use `U = 2 u` with `u` the combined standard uncertainty.

use super::form_fit::{Form, FormFit, Metric, fit_form, radial_mm_per_px};
use super::reconstruct::{Face, RealPoint};
use super::rig::Plane;
use nalgebra::{DMatrix, DVector, Matrix2, Matrix2x3, Vector2, Vector3};
use serde::Serialize;
use threadcam_host::stats::{kept, median, percentile_of};

/// Fewest reconstructed points a side needs to be analysed.
pub const MIN_SIDE_POINTS: usize = 60;

/// Largest axial gap between neighbouring points on a crest or root arc (mm); an arc
/// with a larger one is cut (shadowed, occluded) and not used. 0.15 mm is 3 px axially
/// on the seed's rig.
pub const MAX_ARC_GAP_MM: f64 = 0.15;

/// Most axis refinements (each re-analyses both sides); 2-3 reach 1e-10 rad.
pub const MAX_AXIS_ITERATIONS: usize = 6;

/// Settings of the parameter evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileOptions {
    /// Threads for the "pitch over N threads" figure (the seed, quoting API: 10).
    pub lead_threads: u32,
    /// Points of an arc used for its circle: within this fraction of the tooth height
    /// of the arc's extreme (0.09: 0.16 mm on an 8-round thread, inside the crest arc's
    /// 0.25 mm and the root arc's 0.22 mm depth).
    pub arc_band: f64,
    /// A point is an outlier of the apex analysis (apexes, pitch) when it is this far
    /// (mm) from the running median of its neighbours' radii, or 5 robust sigmas,
    /// whichever is larger.
    pub outlier_mm: f64,
    /// The same limit for the form fit's points: only gross outliers (stray
    /// reflections, a wrong face). At the crests and roots the running median is pulled
    /// towards the flanks, so a tight limit cuts the points beyond an apex more than
    /// those inside and shortens the fitted tooth height under speckle (0.08 mm: -9.6
    /// and -17 um on sweep couplings 11 and 5 over 48 rotations; 0.3 mm: +0.8 and +1.7
    /// um, se 1.5-1.8). The form fit's own rejection, around the fitted form, is
    /// unbiased. The apexes keep the tight limit: their pitch does not see the bias
    /// and a loose one lets stray points into the apex search (single-frame pitch p95
    /// 1.79 -> 2.05 um).
    pub form_outlier_mm: f64,
    /// Which way the stripe centres' errors lie in the image, for the form fit's
    /// image metric (points with a Jacobian only: `form_fit`, "Residuals").
    pub image_errors: ImageErrors,
}

impl Default for ProfileOptions {
    fn default() -> Self {
        ProfileOptions {
            lead_threads: 10,
            arc_band: 0.09,
            outlier_mm: 0.08,
            form_outlier_mm: 0.3,
            image_errors: ImageErrors::Normal,
        }
    }
}

/// The direction of the stripe centres' errors in the image, which the form fit's
/// residual must follow so that the part of an error along the curve does not lengthen
/// the tooth height at the arcs (errors-in-variables: `form_fit`, "Residuals").
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum ImageErrors {
    /// Along the stripe's image normal (Steger's centres): the image's own metric
    /// `G = JᵀJ`.
    Normal,
    /// Along the image columns (the device's column centroids): the row direction
    /// weighted [`COLUMN_METRIC_WEIGHT`] times, so that a point's foot on the curve
    /// stays on its column.
    Columns,
}

/// Weight of the image's row direction (x) against the column (y) in the metric of
/// [`ImageErrors::Columns`]: `G = Jᵀ diag(w, 1) J`. On exact points moved along their
/// columns by 0.3 px (`fit_bias -- 11 100`, `COLUMN=1 SIGMA_PX=0.3 RHO=0.7`) the
/// tooth height is +15.9 um long with mm distances, +1.8 um with the image's metric
/// (w = 1), +0.18 / +0.12 / +0.11 um with w = 25 / 100 / 400 (se 0.83; the trials are
/// paired, so the step from w = 1 is real, but the larger weights do not differ:
/// 100 is a choice near the column-distance limit, not a measured optimum).
pub const COLUMN_METRIC_WEIGHT: f64 = 100.0;

/// Why the profiles give no parameters (exit 3 in the CLI: nothing measured).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProfileError {
    /// A side has too few points.
    #[error("{side} side: {got} stripe points, need {need}")]
    TooFewPoints {
        /// "left" or "right".
        side: &'static str,
        /// Points reconstructed.
        got: usize,
        /// Needed.
        need: usize,
    },
    /// A side shows too few complete crests or roots.
    #[error("{side} side: {crests} complete crests and {roots} roots, need 2 of each")]
    TooFewTeeth {
        /// "left" or "right".
        side: &'static str,
        /// Crest apexes found.
        crests: usize,
        /// Root apexes found.
        roots: usize,
    },
    /// The laser plane of the rig is unusable.
    #[error("laser plane normal is not a unit vector")]
    BadPlane,
}

/// A crest or root apex on one side.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Apex {
    /// Axial position (mm, along the axis from its origin).
    pub u_mm: f64,
    /// Radius (mm, ⟂ axis).
    pub r_mm: f64,
    /// Thread index: integer for crests, half-integer for roots, increasing with u.
    pub index: f64,
    /// Radius of the fitted arc (mm).
    pub arc_radius_mm: f64,
    /// Points on the arc used.
    pub points: usize,
}

/// Where a flank crosses its side's pitch line (the mid line of the crest and root
/// lines): an axial position with a thread index.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FlankCrossing {
    /// Axial position (mm).
    pub u_mm: f64,
    /// Thread index: `n + 1/4` for a rising flank (crest `n` to root `n + 1/2`),
    /// `n + 3/4` for a falling one.
    pub index: f64,
    /// Radius increases with `u` along it.
    pub rising: bool,
    /// Points of the flank used.
    pub points: usize,
}

/// One side's profile and fits.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SideProfile {
    /// Which face showed it.
    pub face: Face,
    /// Sign of this side's radial coordinate: its points are at `w = w_sign r`
    /// ([`Axis::point`]).
    pub w_sign: f64,
    /// The profile in the axis frame `(u, r)` (mm), sorted by `u`, outliers removed.
    pub profile: Vec<[f64; 2]>,
    /// Points dropped as outliers.
    pub outliers: usize,
    /// Crest apexes (smallest radii).
    pub crests: Vec<Apex>,
    /// Root apexes.
    pub roots: Vec<Apex>,
    /// Flank crossings of the pitch line (for the pitch).
    pub flanks: Vec<FlankCrossing>,
    /// The crest and root lines with their common slope, and the tooth height: from
    /// the whole-profile form fit ([`super::form_fit`]) when it converged, else
    /// [`Self::apex_lines`].
    pub lines: SideLines,
    /// The same fitted to the apexes alone.
    pub apex_lines: SideLines,
    /// The form fit, when it converged.
    pub form: Option<FormFit>,
}

/// A side's crest and root lines `r = intercept + slope u` with a common slope, and
/// the tooth height between them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SideLines {
    /// Slope `dr/du` (mm/mm).
    pub slope: f64,
    /// Its standard error.
    pub slope_se: f64,
    /// Crest line intercept (mm).
    pub crest_intercept_mm: f64,
    /// Root line intercept (mm).
    pub root_intercept_mm: f64,
    /// Root minus crest intercept (mm).
    pub tooth_height_mm: f64,
    /// Its standard error (mm).
    pub tooth_height_se_mm: f64,
    /// RMS of the fit's residuals (mm): apex radii about the lines, or points about
    /// the form.
    pub rms_mm: f64,
}

/// The thread axis in the laser plane (camera frame).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Axis {
    /// A point on the axis (mm): `u = 0`.
    pub origin: [f64; 3],
    /// Unit direction, towards the camera (the coupling face): `+u`.
    pub direction: [f64; 3],
    /// Unit radial direction in the laser plane (`+w`).
    pub radial: [f64; 3],
}

impl Axis {
    /// The camera-frame point at axial `u`, signed radial offset `w` (mm).
    pub fn point(&self, u: f64, w: f64) -> Vector3<f64> {
        Vector3::from(self.origin)
            + Vector3::from(self.direction) * u
            + Vector3::from(self.radial) * w
    }
}

/// Which way the coupling opens (issue 19 item 4): the end of the thread where the
/// diameter is larger. JSON `taper_direction`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaperDirection {
    /// The diameter grows towards the camera (the coupling face): a coupling seen from
    /// its wide end, as in the seed's rig.
    OpeningTowardsCamera,
    /// The diameter grows away from the camera: seen from the narrow end.
    Away,
}

impl TaperDirection {
    /// The direction of a signed taper (mm/m, positive: the diameter grows towards the
    /// camera; zero counts as towards).
    pub fn of_signed(taper: f64) -> Self {
        if taper >= 0.0 {
            TaperDirection::OpeningTowardsCamera
        } else {
            TaperDirection::Away
        }
    }

    /// The JSON name.
    pub fn name(self) -> &'static str {
        match self {
            TaperDirection::OpeningTowardsCamera => "opening_towards_camera",
            TaperDirection::Away => "away",
        }
    }
}

/// Parameters of one frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InternalMeasurement {
    /// Pitch (mm): the slope of apex position vs thread index.
    pub pitch_mm: f64,
    /// Its standard error (mm).
    pub pitch_se_mm: f64,
    /// Threads of the lead figure.
    pub lead_threads: u32,
    /// Pitch over `lead_threads` threads (mm), `N P`.
    pub lead_mm: f64,
    /// Its standard error.
    pub lead_se_mm: f64,
    /// Whether the view holds `lead_threads` threads (else the lead is extrapolated).
    pub lead_in_view: bool,
    /// RMS of the apex positions about the pitch fit (mm).
    pub pitch_rms_mm: f64,
    /// Taper: the magnitude of the change of diameter per axial length (mm/m), what
    /// the limits judge; its direction is [`InternalMeasurement::taper_direction`].
    pub taper_mm_per_m: f64,
    /// Which way the diameter grows.
    pub taper_direction: TaperDirection,
    /// Its standard error (mm/m).
    pub taper_se_mm_per_m: f64,
    /// Tooth height (mm), mean of the two sides.
    pub tooth_height_mm: f64,
    /// Its standard error (mm).
    pub tooth_height_se_mm: f64,
    /// The blur bias's standard uncertainty (mm, k = 1; [`super::uncertainty`]): 0 as
    /// [`measure`] gives it, set by [`super::measure::measure_grey`] when the rig has a
    /// PSF.
    pub tooth_height_blur_u_mm: f64,
    /// How far the laser plane passes from the thread's axis (mm, >= 0), from the
    /// two sides' phase (`Section` in `parameters/side.rs`); the profiles were mapped
    /// to the axial section with it before the parameters were taken.
    pub axis_offset_mm: f64,
    /// Its standard error (mm; NaN: too few apexes to tell).
    pub axis_offset_se_mm: f64,
    /// Pitch diameter (mm) at the middle of the measured length: twice the mean of
    /// the sides' pitch lines (mid of crest and root lines). Depends on the axis being
    /// in the laser plane (the clamp's job, seed 5.1).
    pub pitch_diameter_mm: f64,
    /// Axial position of that diameter (mm).
    pub pitch_diameter_at_u_mm: f64,
    /// The axis.
    pub axis: Axis,
    /// Left (I1) and right (I2) sides.
    pub sides: [SideProfile; 2],
    /// Axis iterations made.
    pub iterations: usize,
}

/// The judged figures of a measurement, one frame's or several frames' combined
/// ([`super::revolution`]): what the verdict ([`super::verdict`]) reads.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Parameters {
    /// Pitch (mm).
    pub pitch_mm: f64,
    /// Its standard error (mm).
    pub pitch_se_mm: f64,
    /// Threads of the lead figure.
    pub lead_threads: u32,
    /// Pitch over `lead_threads` threads (mm).
    pub lead_mm: f64,
    /// Its standard error (mm).
    pub lead_se_mm: f64,
    /// Taper magnitude (mm/m).
    pub taper_mm_per_m: f64,
    /// Which way the diameter grows.
    pub taper_direction: TaperDirection,
    /// Its standard error (mm/m).
    pub taper_se_mm_per_m: f64,
    /// Tooth height (mm).
    pub tooth_height_mm: f64,
    /// Its standard error (mm): the random part (a combination's: from the frames'
    /// scatter).
    pub tooth_height_se_mm: f64,
    /// The blur bias's standard uncertainty (mm; [`super::uncertainty`]): systematic,
    /// the same on every frame of a combination.
    pub tooth_height_blur_u_mm: f64,
}

impl Parameters {
    /// The tooth height's combined standard uncertainty (mm, k = 1): the standard
    /// error and the blur term.
    pub fn tooth_height_u_mm(&self) -> f64 {
        super::uncertainty::combine(&[self.tooth_height_se_mm, self.tooth_height_blur_u_mm])
    }
}

impl InternalMeasurement {
    /// The judged figures.
    pub fn parameters(&self) -> Parameters {
        Parameters {
            pitch_mm: self.pitch_mm,
            pitch_se_mm: self.pitch_se_mm,
            lead_threads: self.lead_threads,
            lead_mm: self.lead_mm,
            lead_se_mm: self.lead_se_mm,
            taper_mm_per_m: self.taper_mm_per_m,
            taper_direction: self.taper_direction,
            taper_se_mm_per_m: self.taper_se_mm_per_m,
            tooth_height_mm: self.tooth_height_mm,
            tooth_height_se_mm: self.tooth_height_se_mm,
            tooth_height_blur_u_mm: self.tooth_height_blur_u_mm,
        }
    }
}

/// An orthonormal basis `(e1, e2)` of a plane's directions.
fn plane_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = (helper - n * n.dot(&helper)).normalize();
    let e2 = n.cross(&e1);
    (e1, e2)
}

/// Principal direction and centroid of 2-D points.
fn principal(pts: &[Vector2<f64>]) -> (Vector2<f64>, Vector2<f64>) {
    let n = pts.len().max(1) as f64;
    let c = pts.iter().fold(Vector2::zeros(), |a, p| a + p) / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let d = p - c;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    (Vector2::new(angle.cos(), angle.sin()), c)
}

/// Measures pitch, tooth height and taper from the reconstructed points of both sides
/// (module doc). `laser` is the laser plane the points lie in.
pub fn measure(
    points: &[RealPoint],
    laser: &Plane,
    opt: &ProfileOptions,
) -> Result<InternalMeasurement, ProfileError> {
    let n = laser.normal();
    let dev = (n.norm() - 1.0).abs();
    if dev.is_nan() || dev >= 1e-6 {
        return Err(ProfileError::BadPlane);
    }
    let o = n * laser.d; // the foot of the camera centre on the plane
    let (e1, e2) = plane_basis(&n);
    let to2 = |p: &Vector3<f64>| Vector2::new((p - o).dot(&e1), (p - o).dot(&e2));
    let side_pts: [Vec<Vector2<f64>>; 2] = Face::BOTH.map(|f| {
        points
            .iter()
            .filter(|p| p.face == f)
            .map(|p| to2(&p.real_mm))
            .collect()
    });
    // Each point's image Jacobian in the plane's basis (px per mm along e1, e2), when
    // every point of the side has one.
    let side_jac: [Option<Vec<Matrix2<f64>>>; 2] = Face::BOTH.map(|f| {
        points
            .iter()
            .filter(|p| p.face == f)
            .map(|p| {
                p.px_per_mm.map(|j| {
                    let j3 = Matrix2x3::from_row_slice(&[
                        j[0][0], j[0][1], j[0][2], j[1][0], j[1][1], j[1][2],
                    ]);
                    Matrix2::from_columns(&[j3 * e1, j3 * e2])
                })
            })
            .collect()
    });
    for (f, s) in Face::BOTH.iter().zip(&side_pts) {
        if s.len() < MIN_SIDE_POINTS {
            return Err(ProfileError::TooFewPoints {
                side: f.side(),
                got: s.len(),
                need: MIN_SIDE_POINTS,
            });
        }
    }
    // Initial axis: bisector of the two principal lines, towards the camera foot.
    let (dl, cl) = principal(&side_pts[0]);
    let (mut dr, cr) = principal(&side_pts[1]);
    if dr.dot(&dl) < 0.0 {
        dr = -dr;
    }
    let mut a = (dl + dr).normalize();
    let mut q = 0.5 * (cl + cr);
    if a.dot(&(-q)) < 0.0 {
        a = -a;
    }
    let side_in = |k: usize,
                   a: &Vector2<f64>,
                   q: &Vector2<f64>,
                   slope: Option<f64>,
                   section: Option<&Section>| {
        let m = Vector2::new(-a.y, a.x);
        let uw: Vec<[f64; 2]> = side_pts[k]
            .iter()
            .map(|p| [(p - q).dot(a), (p - q).dot(&m)])
            .collect();
        let mean_w = uw.iter().map(|p| p[1]).sum::<f64>() / uw.len() as f64;
        let sign = if mean_w < 0.0 { -1.0 } else { 1.0 };
        let ur: Vec<[f64; 2]> = uw
            .iter()
            .map(|p| {
                let ur = [p[0], sign * p[1]];
                section.map_or(ur, |s| s.axial_point(k, ur))
            })
            .collect();
        // d pixel / d(u, r) = J [a, sign m]; the metric is its Gram matrix, the row
        // direction weighted for column errors; the residuals' px -> mm scale is the
        // unweighted metric's.
        let row_weight = match opt.image_errors {
            ImageErrors::Normal => 1.0,
            ImageErrors::Columns => COLUMN_METRIC_WEIGHT,
        };
        let metric = side_jac[k].as_ref().map(|js| {
            let grams: Vec<(Metric, Metric)> = js
                .iter()
                .map(|j| {
                    let g = Matrix2::from_columns(&[j * a, j * (m * sign)]);
                    let gram = |w: f64| {
                        let (x, y) = (g.row(0), g.row(1));
                        let e = |p: usize, q: usize| w * x[p] * x[q] + y[p] * y[q];
                        [e(0, 0), e(0, 1), e(1, 1)]
                    };
                    (gram(row_weight), gram(1.0))
                })
                .collect();
            let plain: Vec<Metric> = grams.iter().map(|g| g.1).collect();
            (
                grams.iter().map(|g| g.0).collect::<Vec<Metric>>(),
                radial_mm_per_px(&plain),
            )
        });
        analyse_side(Face::BOTH[k], ur, metric, slope, opt).map(|mut s| {
            s.w_sign = sign;
            s
        })
    };
    let mut sides = [
        side_in(0, &a, &q, None, None)?,
        side_in(1, &a, &q, None, None)?,
    ];
    let mut iterations = 1;
    loop {
        // Pitch lines in w: w = sign (mid + b u); the axis is their bisector.
        let [l, r] = &sides;
        let mid = |s: &SideProfile| 0.5 * (s.lines.crest_intercept_mm + s.lines.root_intercept_mm);
        let slope_mid = 0.5 * (l.w_sign * l.lines.slope + r.w_sign * r.lines.slope);
        let offset = 0.5 * (l.w_sign * mid(l) + r.w_sign * mid(r));
        if (slope_mid.abs() < 1e-10 && offset.abs() < 1e-7) || iterations >= MAX_AXIS_ITERATIONS {
            break;
        }
        let m = Vector2::new(-a.y, a.x);
        q += m * offset;
        a = (a + m * slope_mid).normalize();
        let slopes = [Some(l.lines.slope), Some(r.lines.slope)];
        sides = [
            side_in(0, &a, &q, slopes[0], None)?,
            side_in(1, &a, &q, slopes[1], None)?,
        ];
        iterations += 1;
    }
    let too_few = ProfileError::TooFewTeeth {
        side: "both",
        crests: sides[0].crests.len() + sides[1].crests.len(),
        roots: sides[0].roots.len() + sides[1].roots.len(),
    };
    let (p0, _, _) = pitch_fit(&sides, false).ok_or(too_few.clone())?;
    // The section off the axis: map each side to the axial section and analyse again.
    let section = Section::of(&sides, p0);
    if let Some(sec) = &section {
        let slopes = [Some(sides[0].lines.slope), Some(sides[1].lines.slope)];
        sides = [
            side_in(0, &a, &q, slopes[0], Some(sec))?,
            side_in(1, &a, &q, slopes[1], Some(sec))?,
        ];
    }
    let too_few = ProfileError::TooFewTeeth {
        side: "both",
        crests: sides[0].crests.len() + sides[1].crests.len(),
        roots: sides[0].roots.len() + sides[1].roots.len(),
    };
    let (p0, _, _) = pitch_fit(&sides, false).ok_or(too_few.clone())?;
    for s in &mut sides {
        s.flanks = flank_crossings(s, p0);
    }
    let (p, p_se, p_rms) = pitch_fit(&sides, true).ok_or(too_few)?;
    let taper = sides[0].lines.slope + sides[1].lines.slope;
    let taper_se = sides[0].lines.slope_se.hypot(sides[1].lines.slope_se);
    let h = 0.5 * (sides[0].lines.tooth_height_mm + sides[1].lines.tooth_height_mm);
    let h_se = 0.5
        * sides[0]
            .lines
            .tooth_height_se_mm
            .hypot(sides[1].lines.tooth_height_se_mm);
    let (umin, umax) = sides
        .iter()
        .flat_map(|s| s.crests.iter().chain(&s.roots))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), a| {
            (lo.min(a.u_mm), hi.max(a.u_mm))
        });
    let uc = 0.5 * (umin + umax);
    let pitch_line = |s: &SideProfile| {
        0.5 * (s.lines.crest_intercept_mm + s.lines.root_intercept_mm) + s.lines.slope * uc
    };
    let span_threads = (umax - umin) / p;
    let a3 = e1 * a.x + e2 * a.y;
    let m2 = Vector2::new(-a.y, a.x);
    let m3 = e1 * m2.x + e2 * m2.y;
    let q3 = o + e1 * q.x + e2 * q.y;
    let nthreads = f64::from(opt.lead_threads);
    Ok(InternalMeasurement {
        pitch_mm: p,
        pitch_se_mm: p_se,
        lead_threads: opt.lead_threads,
        lead_mm: nthreads * p,
        lead_se_mm: nthreads * p_se,
        lead_in_view: span_threads >= nthreads - 1e-6,
        pitch_rms_mm: p_rms,
        taper_mm_per_m: (taper * 1000.0).abs(),
        taper_direction: TaperDirection::of_signed(taper),
        taper_se_mm_per_m: taper_se * 1000.0,
        tooth_height_mm: h,
        tooth_height_se_mm: h_se,
        tooth_height_blur_u_mm: 0.0,
        axis_offset_mm: section.as_ref().map_or(0.0, |s| s.e_mm),
        axis_offset_se_mm: section.as_ref().map_or(f64::NAN, |s| s.e_se_mm),
        pitch_diameter_mm: pitch_line(&sides[0]) + pitch_line(&sides[1]),
        pitch_diameter_at_u_mm: uc,
        axis: Axis {
            origin: [q3.x, q3.y, q3.z],
            direction: [a3.x, a3.y, a3.z],
            radial: [m3.x, m3.y, m3.z],
        },
        sides,
        iterations,
    })
}

mod side;
use side::*;
