//! Plane-to-image homographies: the normalised direct linear transform (Hartley's
//! normalisation) and applying H or H^-1 with de-homogenisation (seed 000 Eq. 1, 6, 7).

use nalgebra::{DMatrix, Matrix3, Vector3};

/// Smallest accepted ratio of the smallest to the largest singular value of a
/// homography after Hartley-style conditioning (see [`is_singular`]). Below it the
/// matrix is treated as singular: its inverse would amplify rounding beyond any use.
pub const SINGULAR_RATIO: f64 = 1e-12;

/// Applies a homography to a 2-D point and de-homogenises (seed 000 Eq. 6-7). `None`
/// when the third homogeneous coordinate is zero (the point maps to infinity) or the
/// result is not finite.
pub fn apply(h: &Matrix3<f64>, x: f64, y: f64) -> Option<(f64, f64)> {
    let p = h * Vector3::new(x, y, 1.0);
    let w = p.z;
    if w == 0.0 || !w.is_finite() {
        return None;
    }
    let (u, v) = (p.x / w, p.y / w);
    (u.is_finite() && v.is_finite()).then_some((u, v))
}

/// Whether `h` is singular for practical purposes: not finite, or its singular values
/// after scaling rows and columns to unit size span more than 1 / [`SINGULAR_RATIO`].
/// (The scaling makes the test independent of units: the seed's Eq. (5) H mixes
/// entries of 1e-3 and 1e6 and is perfectly regular.)
pub fn is_singular(h: &Matrix3<f64>) -> bool {
    if h.iter().any(|v| !v.is_finite()) {
        return true;
    }
    // Equilibrate: divide each row by its largest entry, then each column.
    let mut m = *h;
    for mut r in m.row_iter_mut() {
        let s = r.amax();
        if s == 0.0 {
            return true;
        }
        r /= s;
    }
    for mut c in m.column_iter_mut() {
        let s = c.amax();
        if s == 0.0 {
            return true;
        }
        c /= s;
    }
    let sv = m.singular_values();
    let max = sv.max();
    let min = sv.min();
    !(max > 0.0 && min / max >= SINGULAR_RATIO)
}

/// Hartley's normalising similarity for a point set: moves the centroid to the origin
/// and scales the mean distance from it to sqrt(2). `None` if all points coincide.
pub fn normalising_transform(points: &[(f64, f64)]) -> Option<Matrix3<f64>> {
    let n = points.len() as f64;
    if points.is_empty() {
        return None;
    }
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (cx, cy) = (sx / n, sy / n);
    let mean_dist = points
        .iter()
        .map(|p| ((p.0 - cx).powi(2) + (p.1 - cy).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    if !(mean_dist > 0.0 && mean_dist.is_finite()) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / mean_dist;
    Some(Matrix3::new(
        s,
        0.0,
        -s * cx,
        0.0,
        s,
        -s * cy,
        0.0,
        0.0,
        1.0,
    ))
}

/// Estimates H with `image ~ H * [world; 1]` from at least four correspondences by the
/// normalised DLT (Hartley & Zisserman, Alg. 4.2): both point sets are conditioned by
/// [`normalising_transform`], the 2n x 9 system is solved by SVD, and the result is
/// de-normalised and scaled so that `H[2][2] = 1` when it is not near zero (else to unit
/// Frobenius norm). `None` for fewer than four points, coincident or collinear
/// configurations, or a singular result.
pub fn dlt(world: &[(f64, f64)], image: &[(f64, f64)]) -> Option<Matrix3<f64>> {
    if world.len() != image.len() || world.len() < 4 {
        return None;
    }
    let tw = normalising_transform(world)?;
    let ti = normalising_transform(image)?;
    let n = world.len();
    // At least 9 rows so the thin SVD yields the full 9x9 V^T (zero rows change nothing).
    let rows = (2 * n).max(9);
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for (k, (w, i)) in world.iter().zip(image).enumerate() {
        let (x, y) = apply(&tw, w.0, w.1)?;
        let (u, v) = apply(&ti, i.0, i.1)?;
        let r = 2 * k;
        let row0 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let row1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for c in 0..9 {
            a[(r, c)] = row0[c];
            a[(r + 1, c)] = row1[c];
        }
    }
    let svd = a.svd(false, true);
    let vt = svd.v_t?;
    // Smallest singular value's right vector.
    let (imin, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    // A second near-zero singular value means the points do not fix H (collinear).
    let mut sorted: Vec<f64> = svd.singular_values.iter().copied().collect();
    sorted.sort_by(f64::total_cmp);
    if sorted.len() >= 2 && sorted[1] <= 1e-9 * sorted[sorted.len() - 1] {
        return None;
    }
    let h = vt.row(imin);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let ti_inv = ti.try_inverse()?;
    let mut hm = ti_inv * hn * tw;
    let s = if hm[(2, 2)].abs() > 1e-12 * hm.norm() {
        hm[(2, 2)]
    } else {
        hm.norm()
    };
    hm /= s;
    (!is_singular(&hm)).then_some(hm)
}
