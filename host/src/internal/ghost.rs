//! The mirror's ghost predicted through the rig and taken off the image before the
//! stripe centres are found ([`super::steger::CentreMode::RigGhost`]).
//!
//! ```text
//! Normal-mode centres ─► real points P (Reconstructor) ─► ghost pixels g(P, delta)
//!   ─► delta: scan of the grey level at g, clear of the stripe ─► peak, width:
//!   Gauss-Newton on the pixels along g ─► image less the modelled ghost ─► Steger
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
use super::rig::Plane;
use super::steger::StripeCentre;
use image::GrayImage;
use nalgebra::Vector3;

/// Half-range (mm) of the scan for the ghost plane's offset from the face: a prism's
/// glass is thinner than this.
pub const GHOST_SCAN_MM: f64 = 4.0;

/// Step (mm) of the offset scan; the best step is refined by a parabola.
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

/// One stripe centre with what the ghost needs: its real point, the face that shows
/// it, and the image tangent.
struct Seen {
    point: RealPoint,
    tangent: [f64; 2],
}

/// A point of a curve with its unit tangent and the half-length of curve it stands
/// for (px).
#[derive(Clone, Copy)]
struct CurvePoint {
    at: [f64; 2],
    tangent: [f64; 2],
    half: f64,
}

/// Squared distance (px²) from every pixel within `reach` px of the curve to the curve
/// (each point a segment along its tangent); `INFINITY` beyond.
fn distance_field(w: u32, h: u32, curve: &[CurvePoint], reach: f64) -> Vec<f32> {
    let mut field = vec![f32::INFINITY; w as usize * h as usize];
    let r = reach.ceil() as i64;
    for c in curve {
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

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// The pixel of a virtual point (camera frame, mm): project, distort.
fn pixel(rec: &Reconstructor, v: &Vector3<f64>) -> Option<[f64; 2]> {
    rec.project_virtual(v)
}

/// The ghost pixel of a real point seen through `face`, the ghost plane `offset` mm
/// from the face.
fn ghost_pixel(rec: &Reconstructor, p: &RealPoint, offset: f64) -> Option<[f64; 2]> {
    let m: &Plane = &rec.rig().mirrors[p.face.index()];
    let shifted = Plane {
        n: m.n,
        d: m.d + offset,
    };
    pixel(rec, &shifted.reflect_point(&p.real_mm))
}

/// The ghost's centre line at `offset`: each centre's ghost pixel, its tangent (the
/// image of the stripe's tangent) and the length it stands for.
fn ghost_curve(rec: &Reconstructor, seen: &[Seen], offset: f64) -> Vec<CurvePoint> {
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
    let w = img.width() as usize;
    let mut v: Vec<f64> = seen
        .iter()
        .filter_map(|s| {
            let g = ghost_pixel(rec, &s.point, offset)?;
            let i = g[1].round() as i64 as usize * w + g[0].round() as i64 as usize;
            let clear = g[0] >= 0.0 && g[1] >= 0.0 && stripe_d2.get(i).is_none_or(|&d| d >= clear2);
            clear.then(|| grey(img, g[0], g[1])).flatten()
        })
        .collect();
    if (v.len() as f64) < MIN_CLEAR_FRACTION * seen.len() as f64 {
        return None;
    }
    median(&mut v)
}

/// Gauss-Newton on `b + a exp(-d² / (2 w²))` over `(d², grey)` samples, from
/// `(b, a, w)`; `None` unless it ends with `a > 0` and `w` in `lo..hi`.
fn fit_profile(samples: &[(f64, f64)], start: [f64; 3], lo: f64, hi: f64) -> Option<[f64; 3]> {
    use nalgebra::{Matrix3, Vector3 as V3};
    let mut p = V3::from(start);
    for _ in 0..30 {
        let (mut jtj, mut jtr) = (Matrix3::<f64>::zeros(), V3::<f64>::zeros());
        for &(d2, v) in samples {
            let e = (-d2 / (2.0 * p[2] * p[2])).exp();
            let j = V3::new(1.0, e, p[1] * e * d2 / (p[2] * p[2] * p[2]));
            jtj += j * j.transpose();
            jtr += j * (v - p[0] - p[1] * e);
        }
        let step = jtj.cholesky()?.solve(&jtr);
        p += step;
        if !p.iter().all(|v| v.is_finite()) || p[2] <= 0.0 {
            return None;
        }
        if step[2].abs() < 1e-7 && step[1].abs() < 1e-6 {
            break;
        }
    }
    (p[1] > 0.0 && (lo..hi).contains(&p[2])).then_some([p[0], p[1], p[2]])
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
    let seen: Vec<Seen> = centres
        .iter()
        .filter_map(|c| {
            let point = rec.point(c.x, c.y).ok()?;
            Some(Seen {
                point,
                tangent: [-c.normal[1], c.normal[0]],
            })
        })
        .collect();
    if seen.len() < 50 {
        return None;
    }
    let clear = GHOST_CLEAR_SIGMAS * stripe_sigma;
    let stripe_d2 = distance_field(w, h, &stripe_curve(&seen), clear + 1.0);
    let clear2 = (clear * clear) as f32;

    // The offset: where the grey level at the predicted ghost peaks.
    let n = (GHOST_SCAN_MM / GHOST_SCAN_STEP_MM).round() as i64;
    let scan: Vec<(f64, f64)> = (-n..=n)
        .filter_map(|k| {
            let off = k as f64 * GHOST_SCAN_STEP_MM;
            score(img, rec, &seen, &stripe_d2, clear2, off).map(|s| (off, s))
        })
        .collect();
    let mut levels: Vec<f64> = scan.iter().map(|s| s.1).collect();
    let floor = median(&mut levels)?;
    let (k, &(off, top)) = scan
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.1.total_cmp(&b.1.1))?;
    if top - floor < GHOST_MIN_PEAK || k == 0 || k + 1 == scan.len() {
        return None;
    }
    let (l, r) = (scan[k - 1], scan[k + 1]);
    let offset = if (r.0 - l.0 - 2.0 * GHOST_SCAN_STEP_MM).abs() < 1e-9 {
        let den = l.1 - 2.0 * top + r.1;
        if den < 0.0 {
            off + 0.5 * GHOST_SCAN_STEP_MM * (l.1 - r.1) / den
        } else {
            off
        }
    } else {
        off
    };

    // Peak, width and background on the pixels along the ghost, clear of the stripe.
    let curve = ghost_curve(rec, &seen, offset);
    // Reach for a ghost up to three stripe sigmas wide (the fit's upper bound is
    // wider, a subtraction cut there leaves under 0.05 % of the peak).
    let reach = 4.0 * 3.0 * stripe_sigma;
    let ghost_d2 = distance_field(w, h, &curve, reach + 1.0);
    let fit_reach2 = (3.0 * 2.0 * stripe_sigma).powi(2) as f32;
    let samples: Vec<(f64, f64)> = ghost_d2
        .iter()
        .zip(&stripe_d2)
        .zip(img.as_raw())
        .filter(|((g, s), _)| **g <= fit_reach2 && **s >= clear2)
        .map(|((g, _), v)| (f64::from(*g), f64::from(*v)))
        .collect();
    if samples.len() < 100 {
        return None;
    }
    let [background, peak, sigma_px] = fit_profile(
        &samples,
        [floor, top - floor, 2.0 * stripe_sigma],
        0.5 * stripe_sigma,
        6.0 * stripe_sigma,
    )?;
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
            pixels: samples.len(),
        },
    ))
}
