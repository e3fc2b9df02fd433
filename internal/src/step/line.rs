//! The step block's robust line fits (module doc of [`super`]): points, total least
//! squares lines, the correlated-error factor, the outlier loop and the edge sharpness.

use super::*;

/// A 2-D point in the lit plane (mm, basis `e_x`, `e_y` of [`measure_points`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct P2 {
    pub(super) x: f64,
    pub(super) y: f64,
}

/// Total-least-squares line: centroid, unit direction, unit normal, residual RMS.
#[derive(Clone, Copy, Debug)]
pub(super) struct Line {
    pub(super) c: (f64, f64),
    pub(super) dir: (f64, f64),
    pub(super) nrm: (f64, f64),
    pub(super) s: f64,
}

pub(super) fn centroid(p: &[P2]) -> (f64, f64) {
    let n = p.len().max(1) as f64;
    (
        p.iter().map(|q| q.x).sum::<f64>() / n,
        p.iter().map(|q| q.y).sum::<f64>() / n,
    )
}

/// Scatter matrix `[sxx, sxy, syy]` about `c`.
pub(super) fn scatter(p: &[P2], c: (f64, f64)) -> [f64; 3] {
    let mut s = [0.0; 3];
    for q in p {
        let (dx, dy) = (q.x - c.0, q.y - c.1);
        s[0] += dx * dx;
        s[1] += dx * dy;
        s[2] += dy * dy;
    }
    s
}

/// Direction of the largest eigenvalue of a 2x2 scatter matrix.
pub(super) fn major(s: [f64; 3]) -> (f64, f64) {
    let th = 0.5 * (2.0 * s[1]).atan2(s[0] - s[2]);
    (th.cos(), th.sin())
}

pub(super) fn fit_line(p: &[P2], dir: Option<(f64, f64)>) -> Line {
    let c = centroid(p);
    let d = dir.unwrap_or_else(|| major(scatter(p, c)));
    let nrm = (-d.1, d.0);
    let dof = p.len().saturating_sub(2).max(1) as f64;
    let ss: f64 = p
        .iter()
        .map(|q| ((q.x - c.0) * nrm.0 + (q.y - c.1) * nrm.1).powi(2))
        .sum();
    Line {
        c,
        dir: d,
        nrm,
        s: (ss / dof).sqrt(),
    }
}

pub(super) fn dist(l: &Line, q: &P2) -> f64 {
    (q.x - l.c.0) * l.nrm.0 + (q.y - l.c.1) * l.nrm.1
}

pub(super) fn along(l: &Line, q: &P2) -> f64 {
    (q.x - l.c.0) * l.dir.0 + (q.y - l.c.1) * l.dir.1
}

/// The variance factor of a line's residuals taken along it
/// ([`super::correlated::variance_factor`]).
pub(super) fn correlation_factor(l: &Line, p: &[P2]) -> f64 {
    let mut r: Vec<(f64, f64)> = p.iter().map(|q| (along(l, q), dist(l, q))).collect();
    r.sort_by(|a, b| a.0.total_cmp(&b.0));
    let res: Vec<f64> = r.iter().map(|v| v.1).collect();
    variance_factor(&res).1
}

/// A TLS line with the 4-sigma (MAD) outlier loop: the line and the points kept.
pub(super) fn robust_line(mut p: Vec<P2>) -> (Line, Vec<P2>, usize) {
    let n0 = p.len();
    let mut l = fit_line(&p, None);
    for _ in 0..5 {
        let mut r: Vec<f64> = p.iter().map(|q| dist(&l, q).abs()).collect();
        let sigma = (1.4826 * median(&mut r)).max(1e-6);
        let keep: Vec<P2> = p
            .iter()
            .copied()
            .filter(|q| dist(&l, q).abs() <= OUTLIER_SIGMAS * sigma)
            .collect();
        if keep.len() == p.len() || keep.len() < 3 {
            break;
        }
        p = keep;
        l = fit_line(&p, None);
    }
    let out = n0 - p.len();
    (l, p, out)
}

/// Sharpness of the offset histogram along the in-plane normal at angle `th` from
/// `e_y` (the face normal's direction in the plane): sum of squared bin counts.
pub(super) fn sharpness(p: &[P2], th: f64) -> f64 {
    let (s, c) = th.sin_cos();
    let mut h: Vec<i64> = p
        .iter()
        .map(|q| ((q.x * s + q.y * c) / BIN_MM).floor() as i64)
        .collect();
    h.sort_unstable();
    let mut score = 0.0;
    let mut run = 0.0f64;
    for (i, b) in h.iter().enumerate() {
        run += 1.0;
        if h.get(i + 1) != Some(b) {
            score += run * run;
            run = 0.0;
        }
    }
    score
}
