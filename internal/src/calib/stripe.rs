//! A minimal, private stripe-centre extractor for the laser-step images only: per
//! image column, the background-subtracted grey-level centroid of the stripe's
//! cross-profile (the stripe of the rig's laser runs along the image rows: the fan
//! is the plane `X = 0`, image x is world `Y`). It stands in for the shared
//! extractors (`threadcam_firmware::vision::stripe`, host `internal::steger`) until they
//! land; it is not the measurement path.
//!
//! Per column, inside the board's image region (the polygon of its outer corners,
//! shrunk by `margin`): the brightest row, a window of `±WINDOW_PX` rows around it,
//! the background from [`BACKGROUND_PX`] rows just beyond each end, then the centroid
//! of `max(0, I - background)` over the window, recentred once. A column is kept when
//! its peak is at least [`MIN_PEAK_FRACTION`] of the image's typical (90th-percentile)
//! peak, and when the board image (laser off) is uniform over the window (grey range
//! below [`MAX_PRINT_RANGE`] of its range over the board): the print modulates the
//! stripe, and an edge of the print across the window would pull the centroid.
//!
//! Accuracy on straight Gaussian stripes of sigma <= 1.7 px: the window truncation
//! biases by < 0.003 px; noise sigma `n` grey levels gives about
//! `n sqrt(2 sum k^2) / (A sigma sqrt(2 pi))` px per column (0.02 px for n = 1,
//! A = 200, sigma = 1.44).

use threadcam_host::calib::detect::GreyF32;

/// Half window across the stripe (px).
pub const WINDOW_PX: isize = 6;
/// Rows beyond each window end averaged for the background.
pub const BACKGROUND_PX: isize = 3;
/// Smallest peak, as a fraction of the 90th-percentile peak of the image.
pub const MIN_PEAK_FRACTION: f64 = 0.5;
/// Largest grey range of the board image over a window, as a fraction of the board's
/// range.
pub const MAX_PRINT_RANGE: f64 = 0.1;
/// Smallest peak above the background (grey levels).
pub const MIN_PEAK_LEVELS: f64 = 10.0;

/// Rows `[lo, hi]` of column `u` inside the convex polygon `poly` (px, any order of
/// the vertices along the outline).
fn column_span(poly: &[(f64, f64)], u: f64) -> Option<(f64, f64)> {
    let n = poly.len();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..n {
        let a = *poly.get(k)?;
        let b = *poly.get((k + 1) % n)?;
        if (a.0 - u) * (b.0 - u) <= 0.0 && (a.0 - b.0).abs() > 1e-12 {
            let s = (u - a.0) / (b.0 - a.0);
            let v = a.1 + s * (b.1 - a.1);
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    (lo < hi).then_some((lo, hi))
}

fn centroid(img: &GreyF32, u: isize, c: isize) -> Option<(f64, f64)> {
    let bg_lo: f64 = (1..=BACKGROUND_PX)
        .map(|k| img.get(u, c - WINDOW_PX - k) as f64)
        .sum::<f64>()
        / BACKGROUND_PX as f64;
    let bg_hi: f64 = (1..=BACKGROUND_PX)
        .map(|k| img.get(u, c + WINDOW_PX + k) as f64)
        .sum::<f64>()
        / BACKGROUND_PX as f64;
    let bg = 0.5 * (bg_lo + bg_hi);
    let (mut s, mut sv) = (0.0, 0.0);
    for v in c - WINDOW_PX..=c + WINDOW_PX {
        let w = (img.get(u, v) as f64 - bg).max(0.0);
        s += w;
        sv += w * v as f64;
    }
    (s > 0.0).then(|| (sv / s, s))
}

/// Stripe centres `(u, v)` (px) in `stripe`, inside the polygon `region` of the
/// board, where `board` (the laser-off image of the same pose) is uniform.
pub fn column_centroids(
    stripe: &GreyF32,
    board: &GreyF32,
    region: &[(f64, f64)],
) -> Vec<(f64, f64)> {
    let u0 = region.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let u1 = region.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    if !(u0.is_finite() && u1.is_finite()) {
        return Vec::new();
    }
    let (w, h) = (stripe.width() as isize, stripe.height() as isize);
    let reach = WINDOW_PX + BACKGROUND_PX;
    // Board grey range over the region, for the print-uniformity test.
    let mut cand = Vec::new();
    let (mut bmin, mut bmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for u in (u0.ceil() as isize).max(0)..=(u1.floor() as isize).min(w - 1) {
        let Some((lo, hi)) = column_span(region, u as f64) else {
            continue;
        };
        let (lo, hi) = (
            (lo.ceil() as isize).max(0),
            (hi.floor() as isize).min(h - 1),
        );
        if hi - lo < 2 * reach + 1 {
            continue;
        }
        let mut best = (f64::NEG_INFINITY, 0isize);
        for v in lo..=hi {
            let b = board.get(u, v) as f64;
            bmin = bmin.min(b);
            bmax = bmax.max(b);
            let x = stripe.get(u, v) as f64;
            if x > best.0 {
                best = (x, v);
            }
        }
        if best.1 - reach < lo || best.1 + reach > hi {
            continue;
        }
        cand.push((u, best.1));
    }
    let brange = (bmax - bmin).max(1.0);
    let mut found = Vec::new();
    for (u, c) in cand {
        let Some((v1, _)) = centroid(stripe, u, c) else {
            continue;
        };
        let c2 = v1.round() as isize;
        let Some((v2, mass)) = centroid(stripe, u, c2) else {
            continue;
        };
        let (mut pmin, mut pmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in c2 - WINDOW_PX..=c2 + WINDOW_PX {
            let b = board.get(u, v) as f64;
            pmin = pmin.min(b);
            pmax = pmax.max(b);
        }
        if pmax - pmin > MAX_PRINT_RANGE * brange {
            continue;
        }
        found.push((u, v2, mass));
    }
    // Keep bright enough columns: the peak mass against the typical one.
    let mut masses: Vec<f64> = found.iter().map(|f| f.2).collect();
    masses.sort_by(f64::total_cmp);
    let typical = masses
        .get((masses.len() * 9 / 10).min(masses.len().saturating_sub(1)))
        .copied()
        .unwrap_or(0.0);
    let min_mass = (MIN_PEAK_FRACTION * typical).max(MIN_PEAK_LEVELS);
    found
        .into_iter()
        .filter(|f| f.2 >= min_mass)
        .map(|f| (f.0 as f64, f.1))
        .collect()
}
