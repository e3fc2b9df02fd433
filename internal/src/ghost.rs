//! The mirror's ghost predicted through the rig and taken off the image before the
//! stripe centres are found ([`super::steger::CentreMode::RigGhost`]).
//!
//! ```text
//! Normal-mode centres ─► real points P (Reconstructor; near the prism's ridge the
//!   neighbours' face) ─► ghost pixels g(P, delta)
//!   ─► delta: scan of the grey level at g clear of the stripe, then golden section on
//!      the residual of the peak / width / background fit (Gauss-Newton) along g
//!   ─► ghost points the image contradicts dropped ─► image less the modelled ghost
//!   ─► Steger (Normal) again
//! ```
//!
//! A back-silvered prism face also reflects at its front glass surface: a fainter,
//! wider copy of the stripe, the laser line mirrored in a plane parallel to the face
//! and `delta` mm from it. Mirroring in the plane `n . X = d + delta` instead of
//! `n . X = d` moves the virtual point by `2 delta n` (seed Eq. 8), so from each stripe
//! centre's real point the ghost's pixel is known exactly once `delta` is:
//! `g = project(V + 2 delta n)` (seed Eq. 9, with the lens distortion).
//!
//! Why not fit the ghost in the image alone ([`super::steger::CentreMode::Ghost`]): at
//! the crests the ghost lies on the stripe (offsets near 1 px on the sweep's rig, where
//! two Gaussians cannot be told apart and the fitted peak scatters by half), at the roots
//! it lies beyond the fit window; both pull the centre, and under speckle most of the
//! per-centre fits fail. Through the rig one offset `delta` and one peak and width
//! describe the whole ghost, estimated where it stands clear of the stripe, and the
//! overlap at the crests is then taken off exactly.
//!
//! Units: pixels and grey levels in the image, mm in the camera frame. The ghost's
//! cross-profile is modelled as a Gaussian of the distance to its centre line, as the
//! stripe's own; its peak and width are taken as constant over the frame.

use super::reconstruct::{RealPoint, Reconstructor};
use super::rig::{GHOST_SCAN_MM, GhostModel, Plane};
use super::steger::StripeCentre;
use image::GrayImage;
use threadcam_host::stats::median;

/// Step (mm) of the offset scan; the best step is refined by golden section.
pub const GHOST_SCAN_STEP_MM: f64 = 0.02;

/// A predicted ghost pixel nearer than this many stripe sigmas to the stripe does not
/// score the offset, and a pixel nearer does not fit the ghost's profile: the stripe's
/// tail there is above a tenth of a grey level.
pub const GHOST_CLEAR_SIGMAS: f64 = 4.0;

/// The ghost is modelled only if its scored peak stands this many grey levels above
/// the scan's median (a ghost fainter than that pulls the centres by less than the
/// noise does).
pub const GHOST_MIN_PEAK: f64 = 2.0;

/// At least this fraction of the centres must see their ghost pixel clear of the
/// stripe for an offset to be scored.
const MIN_CLEAR_FRACTION: f64 = 0.2;

/// Radius (ghost sigmas) of the pixels that confirm a ghost point ([`confirmed`]) ...
const CONFIRM_SIGMAS: f64 = 1.5;

/// ... and the fewest that can.
const CONFIRM_MIN_PIXELS: usize = 12;

/// Gauss-Newton iterations of the ghost's profile fit; one that has not converged by
/// then is no fit.
const FIT_ITERATIONS: usize = 40;

/// Fewest centres that can predict a ghost.
const MIN_CENTRES: usize = 50;

/// Fewest pixels the ghost's peak and width are fitted to.
const MIN_FIT_PIXELS: usize = 100;

/// The offset is refined over this many scan steps either side of the scan's best (a
/// narrower bracket missed the renderer's offset by 0.04 mm on frame 7: the scan's
/// median level peaks off it) ...
const GOLDEN_BRACKET_STEPS: f64 = 5.0;

/// ... in this many golden-section steps (0.618^16 of 0.2 mm: 90 nm).
const GOLDEN_STEPS: usize = 16;

/// The ghost as estimated on one frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GhostEstimate {
    /// Offset of the ghost's plane from the prism face, along the face's normal
    /// (towards the camera positive), mm.
    pub offset_mm: f64,
    /// Peak above the background, grey levels.
    pub peak: f64,
    /// Gaussian sigma of the cross-profile, px.
    pub sigma_px: f64,
    /// Background under it, grey levels.
    pub background: f64,
    /// Pixels the peak and width were fitted to.
    pub pixels: usize,
}

impl GhostModel {
    /// The model of a frame's estimate, with the stripe's sigma of that frame.
    pub fn from_estimate(e: &GhostEstimate, stripe_sigma_px: f64) -> GhostModel {
        GhostModel {
            offset_mm: e.offset_mm,
            peak: e.peak,
            sigma_px: e.sigma_px,
            background: e.background,
            stripe_sigma_px,
        }
    }
}

/// One stripe centre with what the ghost needs: its real point, the face that shows
/// it, and the image tangent.
pub(super) struct Seen {
    pub(super) point: RealPoint,
    pub(super) tangent: [f64; 2],
}

/// A point of a curve with its unit tangent and the half-length of curve it stands
/// for (px).
#[derive(Clone, Copy)]
pub(super) struct CurvePoint {
    pub(super) at: [f64; 2],
    pub(super) tangent: [f64; 2],
    pub(super) half: f64,
}

/// Squared distance (px²) from every pixel within `reach` px of the curve to the curve
/// (each point a segment along its tangent); `INFINITY` beyond.
pub(super) fn distance_field(w: u32, h: u32, curve: &[CurvePoint], reach: f64) -> Vec<f32> {
    let mut field = vec![f32::INFINITY; w as usize * h as usize];
    let r = reach.ceil() as i64;
    let near = |v: f64, n: u32| v.is_finite() && v > -reach - 1.0 && v < f64::from(n) + reach;
    for c in curve
        .iter()
        .filter(|c| near(c.at[0], w) && near(c.at[1], h))
    {
        let (cx, cy) = (c.at[0].round() as i64, c.at[1].round() as i64);
        for y in (cy - r).max(0)..=(cy + r).min(h as i64 - 1) {
            for x in (cx - r).max(0)..=(cx + r).min(w as i64 - 1) {
                let (dx, dy) = (x as f64 - c.at[0], y as f64 - c.at[1]);
                let along = dx * c.tangent[0] + dy * c.tangent[1];
                let across = -dx * c.tangent[1] + dy * c.tangent[0];
                let beyond = (along.abs() - c.half).max(0.0);
                let d2 = (across * across + beyond * beyond) as f32;
                let i = y as usize * w as usize + x as usize;
                if d2 < field[i] {
                    field[i] = d2;
                }
            }
        }
    }
    field
}

/// Bilinear grey level at `(x, y)`; `None` outside the image.
fn grey(img: &GrayImage, x: f64, y: f64) -> Option<f64> {
    let (w, h) = img.dimensions();
    if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f64 && y <= (h - 1) as f64) {
        return None;
    }
    let (x0, y0) = (x.floor() as u32, y.floor() as u32);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let v = |x: u32, y: u32| f64::from(img.get_pixel(x, y).0[0]);
    Some(
        v(x0, y0) * (1.0 - fx) * (1.0 - fy)
            + v(x1, y0) * fx * (1.0 - fy)
            + v(x0, y1) * (1.0 - fx) * fy
            + v(x1, y1) * fx * fy,
    )
}

/// The ghost pixel of a real point seen through `face`, the ghost plane `offset` mm
/// from the face.
fn ghost_pixel(rec: &Reconstructor, p: &RealPoint, offset: f64) -> Option<[f64; 2]> {
    let m: &Plane = &rec.rig().mirrors[p.face.index()];
    let shifted = Plane {
        n: m.n,
        d: m.d + offset,
    };
    rec.project_virtual(&shifted.reflect_point(&p.real_mm))
}

/// The ghost's centre line at `offset`: each centre's ghost pixel, its tangent (the
/// image of the stripe's tangent) and the length it stands for.
pub(super) fn ghost_curve(rec: &Reconstructor, seen: &[Seen], offset: f64) -> Vec<CurvePoint> {
    seen.iter()
        .filter_map(|s| {
            let g = ghost_pixel(rec, &s.point, offset)?;
            let step = |k: f64| -> Option<[f64; 2]> {
                let (u, v) = (
                    s.point.px[0] + k * s.tangent[0],
                    s.point.px[1] + k * s.tangent[1],
                );
                let dir = rec.ray(u, v).ok()?;
                let q = rec.point_via(u, v, &dir, s.point.face).ok()?;
                ghost_pixel(rec, &q, offset)
            };
            let (a, b) = (step(-0.5)?, step(0.5)?);
            let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
            let len = tx.hypot(ty);
            (len > 1e-9 && len.is_finite()).then_some(CurvePoint {
                at: g,
                tangent: [tx / len, ty / len],
                half: 0.5 * len.min(3.0),
            })
        })
        .collect()
}

/// The stripe's own centre line, as curve points.
fn stripe_curve(seen: &[Seen]) -> Vec<CurvePoint> {
    seen.iter()
        .map(|s| CurvePoint {
            at: s.point.px,
            tangent: s.tangent,
            half: 0.5,
        })
        .collect()
}

/// The median grey level at the ghost pixels for `offset` that stand clear of the
/// stripe; `None` when too few do.
fn score(
    img: &GrayImage,
    rec: &Reconstructor,
    seen: &[Seen],
    stripe_d2: &[f32],
    clear2: f32,
    offset: f64,
) -> Option<f64> {
    let mut v: Vec<f64> = seen
        .iter()
        .filter_map(|s| {
            let g = ghost_pixel(rec, &s.point, offset)?;
            let level = grey(img, g[0], g[1])?;
            // In the image (grey said so): the nearest pixel's distance to the stripe.
            let i = g[1].round() as usize * img.width() as usize + g[0].round() as usize;
            (stripe_d2[i] >= clear2).then_some(level)
        })
        .collect();
    if (v.len() as f64) < MIN_CLEAR_FRACTION * seen.len() as f64 {
        return None;
    }
    Some(median(&mut v))
}

/// Gauss-Newton on `b + a exp(-d² / (2 w²))` over `(d², grey)` samples, from
/// `(b, a, w)`; `None` unless it ends with `a > 0` and `w` in `lo..hi`.
fn fit_profile(samples: &[(f64, f64)], start: [f64; 3], lo: f64, hi: f64) -> Option<[f64; 3]> {
    use nalgebra::{Matrix3, Vector3 as V3};
    let mut p = V3::from(start);
    for _ in 0..FIT_ITERATIONS {
        let (mut jtj, mut jtr) = (Matrix3::<f64>::zeros(), V3::<f64>::zeros());
        for &(d2, v) in samples {
            // A pixel beyond the distance field's reach sees background only.
            let (e, de) = if d2.is_finite() {
                let e = (-d2 / (2.0 * p[2] * p[2])).exp();
                (e, p[1] * e * d2 / (p[2] * p[2] * p[2]))
            } else {
                (0.0, 0.0)
            };
            let j = V3::new(1.0, e, de);
            jtj += j * j.transpose();
            jtr += j * (v - p[0] - p[1] * e);
        }
        let step = jtj.cholesky()?.solve(&jtr);
        p += step;
        if !p.iter().all(|v| v.is_finite()) || p[2] <= 0.0 {
            return None;
        }
        if step[0].abs() < 1e-6 && step[1].abs() < 1e-6 && step[2].abs() < 1e-7 {
            return (p[1] >= GHOST_MIN_PEAK && (lo..hi).contains(&p[2]))
                .then_some([p[0], p[1], p[2]]);
        }
    }
    None
}

/// The ghost's points the image confirms: around each, the pixels within
/// [`CONFIRM_SIGMAS`] of the ghost's sigma and clear of the stripe hold at least half
/// the modelled ghost above the background. A point with too few such pixels (the ghost
/// on the stripe: nothing to see it by) is kept; one the image contradicts (the ghost of
/// a spurious centre, e.g. at the stripe's end) is dropped.
fn confirmed(
    img: &GrayImage,
    curve: Vec<CurvePoint>,
    stripe_d2: &[f32],
    clear2: f32,
    [background, peak, sigma]: [f64; 3],
) -> Vec<CurvePoint> {
    let (w, h) = img.dimensions();
    let reach = CONFIRM_SIGMAS * sigma;
    let r = reach.ceil() as i64;
    // Points far outside the frame do not matter (and would overflow the loops).
    let near = |v: f64, n: u32| v.is_finite() && v > -64.0 && v < f64::from(n) + 64.0;
    curve
        .into_iter()
        .filter(|c| {
            if !(near(c.at[0], w) && near(c.at[1], h)) {
                return false;
            }
            let (cx, cy) = (c.at[0].round() as i64, c.at[1].round() as i64);
            let (mut seen, mut model, mut n) = (0.0, 0.0, 0usize);
            for y in (cy - r).max(0)..=(cy + r).min(h as i64 - 1) {
                for x in (cx - r).max(0)..=(cx + r).min(w as i64 - 1) {
                    let i = y as usize * w as usize + x as usize;
                    let d2 = (x as f64 - c.at[0]).powi(2) + (y as f64 - c.at[1]).powi(2);
                    if d2 > reach * reach || stripe_d2[i] < clear2 {
                        continue;
                    }
                    seen += f64::from(img.as_raw()[i]) - background;
                    model += peak * (-d2 / (2.0 * sigma * sigma)).exp();
                    n += 1;
                }
            }
            n < CONFIRM_MIN_PIXELS || seen >= 0.5 * model
        })
        .collect()
}

/// A stripe centre as the ghost needs it: its pixel and the stripe's unit image
/// tangent there.
#[derive(Clone, Copy, Debug)]
pub(super) struct Centre {
    pub(super) at: [f64; 2],
    pub(super) tangent: [f64; 2],
}

impl From<&StripeCentre> for Centre {
    fn from(c: &StripeCentre) -> Centre {
        Centre {
            at: [c.x, c.y],
            tangent: [-c.normal[1], c.normal[0]],
        }
    }
}

/// The centres with their real points, each through the face its light came by
/// ([`Reconstructor::faced_points`]); a centre without one is left out.
pub(super) fn faced(rec: &Reconstructor, centres: &[Centre]) -> Vec<Seen> {
    let at: Vec<[f64; 2]> = centres.iter().map(|c| c.at).collect();
    centres
        .iter()
        .zip(rec.faced_points(&at))
        .filter_map(|(c, point)| {
            Some(Seen {
                point: point?,
                tangent: c.tangent,
            })
        })
        .collect()
}

/// The minimum of a unimodal `f` on `lo..hi` by golden section ([`GOLDEN_STEPS`]).
fn golden_section(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    crate::search::golden_min(f, lo, hi, GOLDEN_STEPS)
}

/// The ghost of `centres` (frame pixels, with their normals) estimated through the
/// rig, and the image with it taken off; `None` when no ghost stands out (or too few
/// centres reconstruct): then there is nothing to remove. `stripe_sigma` is the
/// stripe's Gaussian sigma (px).
pub fn remove_ghost(
    img: &GrayImage,
    rec: &Reconstructor,
    centres: &[StripeCentre],
    stripe_sigma: f64,
) -> Option<(GrayImage, GhostEstimate)> {
    let (w, h) = img.dimensions();
    if w < 2 || h < 2 {
        return None;
    }
    let centres: Vec<Centre> = centres.iter().map(Centre::from).collect();
    let seen = faced(rec, &centres);
    if seen.len() < MIN_CENTRES {
        return None;
    }
    let clear = GHOST_CLEAR_SIGMAS * stripe_sigma;
    let stripe_d2 = distance_field(w, h, &stripe_curve(&seen), clear + 1.0);
    let clear2 = (clear * clear) as f32;

    // The offset: where the grey level at the predicted ghost peaks.
    let n = (GHOST_SCAN_MM / GHOST_SCAN_STEP_MM).round() as i64;
    // Every step, scored or not: a best step beside an unscored one is at an edge.
    let scan: Vec<(f64, Option<f64>)> = (-n..=n)
        .map(|k| {
            let off = k as f64 * GHOST_SCAN_STEP_MM;
            (off, score(img, rec, &seen, &stripe_d2, clear2, off))
        })
        .collect();
    let mut levels: Vec<f64> = scan.iter().filter_map(|s| s.1).collect();
    if levels.is_empty() {
        return None;
    }
    let floor = median(&mut levels);
    let (k, off, top) = scan
        .iter()
        .enumerate()
        .filter_map(|(k, &(off, s))| s.map(|s| (k, off, s)))
        .max_by(|a, b| a.2.total_cmp(&b.2))?;
    let inner = k > 0
        && scan.get(k - 1).is_some_and(|s| s.1.is_some())
        && scan.get(k + 1).is_some_and(|s| s.1.is_some());
    if top - floor < GHOST_MIN_PEAK || !inner {
        return None;
    }

    // Peak, width and background on the pixels along the ghost at the scan's best
    // offset and clear of the stripe (a fixed set), by Gauss-Newton; the offset
    // refined by golden section on that fit's residual sum of squares.
    let fit_reach = 3.0 * 2.0 * stripe_sigma;
    let near = distance_field(w, h, &ghost_curve(rec, &seen, off), fit_reach + 1.0);
    let pixels: Vec<usize> = (0..near.len())
        .filter(|&i| near[i] <= (fit_reach * fit_reach) as f32 && stripe_d2[i] >= clear2)
        .collect();
    if pixels.len() < MIN_FIT_PIXELS {
        return None;
    }
    let raw = img.as_raw();
    let start = [floor, top - floor, 2.0 * stripe_sigma];
    let fit_at = |offset: f64| -> Option<([f64; 3], f64)> {
        // The fit's pixels lie within `fit_reach` of the best step's curve; the field
        // reaches 4 px further (on the sweep's rig the curve moves by about 1.2 px
        // over the bracket). A pixel beyond it counts as background only.
        let d2 = distance_field(w, h, &ghost_curve(rec, &seen, offset), fit_reach + 4.0);
        let samples: Vec<(f64, f64)> = pixels
            .iter()
            .map(|&i| (f64::from(d2[i]), f64::from(raw[i])))
            .collect();
        let p = fit_profile(&samples, start, 0.5 * stripe_sigma, 6.0 * stripe_sigma)?;
        let rss = samples
            .iter()
            .map(|&(d2, v)| {
                let e = if d2.is_finite() {
                    (-d2 / (2.0 * p[2] * p[2])).exp()
                } else {
                    0.0
                };
                (v - p[0] - p[1] * e).powi(2)
            })
            .sum();
        Some((p, rss))
    };
    let cost = |o: f64| fit_at(o).map_or(f64::INFINITY, |f| f.1);
    let refined = golden_section(
        cost,
        off - GOLDEN_BRACKET_STEPS * GHOST_SCAN_STEP_MM,
        off + GOLDEN_BRACKET_STEPS * GHOST_SCAN_STEP_MM,
    );
    // The scan's best step, unless the refinement fits better (the cost need not be
    // unimodal over the bracket).
    let offset = if cost(refined) <= cost(off) {
        refined
    } else {
        off
    };
    let ([background, peak, sigma_px], _) = fit_at(offset)?;
    let curve = confirmed(
        img,
        ghost_curve(rec, &seen, offset),
        &stripe_d2,
        clear2,
        [background, peak, sigma_px],
    );
    // Reach for the subtraction: four of the ghost's sigmas.
    let ghost_d2 = distance_field(w, h, &curve, 4.0 * sigma_px + 1.0);
    let reach2 = (4.0 * sigma_px).powi(2);
    let mut clean = img.clone();
    for (px, &d2) in clean.pixels_mut().zip(&ghost_d2) {
        let d2 = f64::from(d2);
        if d2 <= reach2 {
            let v = f64::from(px.0[0]) - peak * (-d2 / (2.0 * sigma_px * sigma_px)).exp();
            px.0[0] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    Some((
        clean,
        GhostEstimate {
            offset_mm: offset,
            peak,
            sigma_px,
            background,
            pixels: pixels.len(),
        },
    ))
}
