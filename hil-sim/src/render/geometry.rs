//! Plane geometry used by the renderer: 2-D vectors, the world -> pixel homography,
//! and the outline primitives (segments, circular arcs, capsules) with exact distances.
//!
//! Units: world coordinates are millimetres in the object plane; pixel coordinates
//! follow the crate-wide convention of [`super`] (integer coordinates at pixel
//! centres, x to the right, y down).

use serde::{Deserialize, Serialize};

/// A 2-D point or vector (world mm or pixels, depending on context).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct V2 {
    /// First coordinate (world: along the thread axis; pixels: column).
    pub x: f64,
    /// Second coordinate (world: radial, up; pixels: row, down).
    pub y: f64,
}

impl V2 {
    /// A vector from its coordinates.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    /// Dot product.
    pub fn dot(self, o: V2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// 2-D cross product (z component of the 3-D cross product).
    pub fn cross(self, o: V2) -> f64 {
        self.x * o.y - self.y * o.x
    }
    /// Euclidean length (plain `sqrt(x^2 + y^2)`: no overflow care needed at mm and
    /// px magnitudes, and much faster than `hypot`).
    pub fn norm(self) -> f64 {
        (self.x * self.x + self.y * self.y).sqrt()
    }
    /// This vector scaled to unit length (returns `self` if it is zero).
    pub fn unit(self) -> V2 {
        let n = self.norm();
        if n > 0.0 { self * (1.0 / n) } else { self }
    }
    /// This vector rotated by +90 degrees (counter-clockwise in a y-up frame).
    pub fn perp(self) -> V2 {
        V2::new(-self.y, self.x)
    }
    /// As an array `[x, y]` (the JSON form used in the truth file).
    pub fn arr(self) -> [f64; 2] {
        [self.x, self.y]
    }
}

impl std::ops::Add for V2 {
    type Output = V2;
    fn add(self, o: V2) -> V2 {
        V2::new(self.x + o.x, self.y + o.y)
    }
}
impl std::ops::Sub for V2 {
    type Output = V2;
    fn sub(self, o: V2) -> V2 {
        V2::new(self.x - o.x, self.y - o.y)
    }
}
impl std::ops::Mul<f64> for V2 {
    type Output = V2;
    fn mul(self, k: f64) -> V2 {
        V2::new(self.x * k, self.y * k)
    }
}
impl std::ops::Neg for V2 {
    type Output = V2;
    fn neg(self) -> V2 {
        V2::new(-self.x, -self.y)
    }
}

/// A plane projective map, world mm -> pixels, and its inverse.
///
/// `s [u v 1]^T = H [X Y 1]^T` as in the seed's Eq. (1); `H^-1` maps pixels back to
/// the world plane as in the seed's Eqs. (6)-(7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Homography {
    /// H, row-major, normalised so that `h[2][2] == 1`.
    pub h: [[f64; 3]; 3],
    /// H^-1, row-major.
    pub inv: [[f64; 3]; 3],
}

fn apply(m: &[[f64; 3]; 3], p: V2) -> V2 {
    let w = m[2][0] * p.x + m[2][1] * p.y + m[2][2];
    V2::new(
        (m[0][0] * p.x + m[0][1] * p.y + m[0][2]) / w,
        (m[1][0] * p.x + m[1][1] * p.y + m[1][2]) / w,
    )
}

impl Homography {
    /// A homography from its matrix (any scale); `None` if it is singular or maps
    /// the world origin to infinity.
    pub fn from_matrix(h: [[f64; 3]; 3]) -> Option<Self> {
        let m = nalgebra::Matrix3::from_fn(|r, c| h[r][c]);
        if m[(2, 2)].abs() < 1e-300 || !m.iter().all(|v| v.is_finite()) {
            return None;
        }
        let m = m / m[(2, 2)];
        let inv = m.try_inverse()?;
        let to = |m: nalgebra::Matrix3<f64>| -> [[f64; 3]; 3] {
            [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ]
        };
        Some(Self {
            h: to(m),
            inv: to(inv),
        })
    }
    /// World (mm) -> pixel.
    pub fn to_pixel(&self, w: V2) -> V2 {
        apply(&self.h, w)
    }
    /// Pixel -> world (mm).
    pub fn to_world(&self, p: V2) -> V2 {
        apply(&self.inv, p)
    }
    /// The Jacobian of the pixel -> world map at pixel `p`: `j[r][c] = d world_r / d pixel_c`
    /// (mm per px).
    pub fn world_jacobian(&self, p: V2) -> [[f64; 2]; 2] {
        let m = &self.inv;
        let z = m[2][0] * p.x + m[2][1] * p.y + m[2][2];
        let w = apply(m, p);
        let mut j = [[0.0; 2]; 2];
        for (r, wr) in [w.x, w.y].into_iter().enumerate() {
            for (c, jc) in j[r].iter_mut().enumerate() {
                *jc = (m[r][c] - wr * m[2][c]) / z;
            }
        }
        j
    }
    /// The length in pixels of a world step of 1 mm along the unit world direction
    /// `n`'s *normal field*: returns `|J^T n|`, the mm-per-px rate at which a world
    /// signed distance with gradient `n` changes per pixel at `p`. A world signed
    /// distance `d` divided by this is the pixel signed distance (exact for a straight
    /// edge under an affine H, first order otherwise).
    pub fn mm_per_px_along(&self, p: V2, n: V2) -> f64 {
        let j = self.world_jacobian(p);
        let gx = j[0][0] * n.x + j[1][0] * n.y;
        let gy = j[0][1] * n.x + j[1][1] * n.y;
        gx.hypot(gy)
    }
    /// H as 9 numbers, row-major.
    pub fn row_major(&self) -> [f64; 9] {
        let h = &self.h;
        [
            h[0][0], h[0][1], h[0][2], h[1][0], h[1][1], h[1][2], h[2][0], h[2][1], h[2][2],
        ]
    }
    /// H^-1 as 9 numbers, row-major.
    pub fn inverse_row_major(&self) -> [f64; 9] {
        let h = &self.inv;
        [
            h[0][0], h[0][1], h[0][2], h[1][0], h[1][1], h[1][2], h[2][0], h[2][1], h[2][2],
        ]
    }
}

/// One piece of an outline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Prim {
    /// Straight segment from `a` to `b`.
    Seg { a: V2, b: V2 },
    /// Circular arc, centre `c`, radius `r`, counter-clockwise (y-up) from angle `a0`
    /// to `a1` (radians, `-pi <= a0 <= a1 <= pi`, spanning less than pi).
    Arc { c: V2, r: f64, a0: f64, a1: f64 },
}

/// Unit vector at angle `a`.
fn dir(a: f64) -> V2 {
    let (s, c) = a.sin_cos();
    V2::new(c, s)
}

impl Prim {
    /// The point of the primitive nearest to `p`.
    pub(crate) fn nearest(&self, p: V2) -> V2 {
        match *self {
            Prim::Seg { a, b } => nearest_on_segment(p, a, b),
            Prim::Arc { c, r, a0, a1 } => nearest_on_arc(p, c, r, dir(a0), dir(a1)),
        }
    }

    /// Lower bound of the distance from `p` to the primitive (distance to its
    /// bounding box), cheap.
    pub(crate) fn bbox_distance(&self, p: V2) -> f64 {
        let (lo, hi) = match *self {
            Prim::Seg { a, b } => (
                V2::new(a.x.min(b.x), a.y.min(b.y)),
                V2::new(a.x.max(b.x), a.y.max(b.y)),
            ),
            Prim::Arc { c, r, .. } => (c - V2::new(r, r), c + V2::new(r, r)),
        };
        let dx = (lo.x - p.x).max(p.x - hi.x).max(0.0);
        let dy = (lo.y - p.y).max(p.y - hi.y).max(0.0);
        (dx * dx + dy * dy).sqrt()
    }

    /// Translate by `d`.
    pub(crate) fn shifted(&self, d: V2) -> Prim {
        match *self {
            Prim::Seg { a, b } => Prim::Seg { a: a + d, b: b + d },
            Prim::Arc { c, r, a0, a1 } => Prim::Arc {
                c: c + d,
                r,
                a0,
                a1,
            },
        }
    }

    /// The part of the primitive with `lo <= x <= hi`. Arcs must be x-monotone
    /// (all arcs of the thread profile are: they lie within one half circle).
    pub(crate) fn clip_x(&self, lo: f64, hi: f64) -> Option<Prim> {
        match *self {
            Prim::Seg { a, b } => {
                let (x0, x1) = (a.x.min(b.x), a.x.max(b.x));
                if x1 < lo || x0 > hi {
                    return None;
                }
                if x0 >= lo && x1 <= hi {
                    return Some(*self);
                }
                let dx = b.x - a.x;
                // Not vertical here (a vertical segment is either fully in or out).
                let t_at = |x: f64| (x - a.x) / dx;
                let (mut t0, mut t1) = (t_at(lo), t_at(hi));
                if t0 > t1 {
                    std::mem::swap(&mut t0, &mut t1);
                }
                let (t0, t1) = (t0.max(0.0), t1.min(1.0));
                Some(Prim::Seg {
                    a: a + (b - a) * t0,
                    b: a + (b - a) * t1,
                })
            }
            Prim::Arc { c, r, a0, a1 } => {
                let xa = c.x + r * a0.cos();
                let xb = c.x + r * a1.cos();
                let (x0, x1) = (xa.min(xb), xa.max(xb));
                if x1 < lo || x0 > hi {
                    return None;
                }
                if x0 >= lo && x1 <= hi {
                    return Some(*self);
                }
                // x-monotone arc: find the angles where x = lo / hi in [a0, a1].
                let ang = |x: f64| -> f64 {
                    let cx = ((x - c.x) / r).clamp(-1.0, 1.0);
                    let base = cx.acos(); // in [0, pi]
                    // The arc lies in one half circle; pick the branch inside [a0, a1].
                    let mid = 0.5 * (a0 + a1);
                    if mid < 0.0 { -base } else { base }
                };
                let (ta, tb) = (ang(lo.max(x0)), ang(hi.min(x1)));
                let b0 = a0.max(ta.min(tb));
                let b1 = a1.min(ta.max(tb));
                (b0 <= b1).then_some(Prim::Arc {
                    c,
                    r,
                    a0: b0,
                    a1: b1,
                })
            }
        }
    }
}

/// The point nearest to `p` of the arc of centre `c`, radius `r`, running
/// counter-clockwise from unit direction `u0` to `u1` (spanning less than pi).
pub(crate) fn nearest_on_arc(p: V2, c: V2, r: f64, u0: V2, u1: V2) -> V2 {
    let d = p - c;
    let n = d.norm();
    if n > 0.0 && u0.cross(d) >= 0.0 && d.cross(u1) >= 0.0 {
        return c + d * (r / n);
    }
    let e0 = c + u0 * r;
    let e1 = c + u1 * r;
    if (p - e0).norm() <= (p - e1).norm() {
        e0
    } else {
        e1
    }
}

/// The point of segment `ab` nearest to `p`.
pub(crate) fn nearest_on_segment(p: V2, a: V2, b: V2) -> V2 {
    let ab = b - a;
    let l2 = ab.dot(ab);
    if l2 <= 0.0 {
        return a;
    }
    let t = ((p - a).dot(ab) / l2).clamp(0.0, 1.0);
    a + ab * t
}

/// Intersection of the lines through `p0` with direction `d0` and through `p1` with
/// direction `d1`; `None` if parallel.
pub(crate) fn line_intersection(p0: V2, d0: V2, p1: V2, d1: V2) -> Option<V2> {
    let den = d0.cross(d1);
    if den.abs() < 1e-15 {
        return None;
    }
    let t = (p1 - p0).cross(d1) / den;
    Some(p0 + d0 * t)
}

/// The standard normal CDF, `Phi(x) = erfc(-x / sqrt 2) / 2`.
///
/// Uses the Chebyshev-fitted `erfc` of Numerical Recipes (2nd ed., Sec. 6.2, `erfcc`),
/// fractional error < 1.2e-7 everywhere: at most 3e-5 grey levels on a 230-level
/// step, and a shift of the 50 % crossing below 1e-6 px.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x * std::f64::consts::FRAC_1_SQRT_2)
}

fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let ans = t * poly.exp();
    if x >= 0.0 { ans } else { 2.0 - ans }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_cdf_values() {
        // Reference values of Phi.
        for (x, want) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746_068_542_9),
            (-1.0, 0.158_655_253_931_457_05),
            (2.5, 0.993_790_334_674_224),
            (-3.0, 0.001_349_898_031_630_094_6),
        ] {
            let got = normal_cdf(x);
            assert!(
                (got - want).abs() <= 1.2e-7 * want.max(1.0 - want) + 1e-12,
                "{x}: {got} vs {want}"
            );
        }
        assert!((normal_cdf(0.3) + normal_cdf(-0.3) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn homography_round_trip_and_jacobian() {
        let h = Homography::from_matrix([
            [80.0, 3.0, 2700.0],
            [-2.0, -79.0, 1800.0],
            [1e-4, -2e-4, 1.0],
        ])
        .expect("regular");
        let mut max_err: f64 = 0.0;
        for i in 0..50 {
            let w = V2::new(-30.0 + 1.3 * i as f64, 20.0 - 0.77 * i as f64);
            let back = h.to_world(h.to_pixel(w));
            max_err = max_err.max((back - w).norm());
        }
        assert!(max_err < 1e-10, "round trip error {max_err} mm");
        // Jacobian against central differences.
        let p = V2::new(1234.5, 2345.25);
        let j = h.world_jacobian(p);
        let e = 1e-3;
        let dx = (h.to_world(p + V2::new(e, 0.0)) - h.to_world(p - V2::new(e, 0.0))) * (0.5 / e);
        let dy = (h.to_world(p + V2::new(0.0, e)) - h.to_world(p - V2::new(0.0, e))) * (0.5 / e);
        assert!((j[0][0] - dx.x).abs() < 1e-9 && (j[1][0] - dx.y).abs() < 1e-9);
        assert!((j[0][1] - dy.x).abs() < 1e-9 && (j[1][1] - dy.y).abs() < 1e-9);
        assert!(
            Homography::from_matrix([[1.0, 2.0, 0.0], [2.0, 4.0, 0.0], [0.0, 0.0, 1.0]]).is_none()
        );
    }

    #[test]
    fn seed_homography_reproduces_the_seed_pitch() {
        // Seed 000, Eq. (5) and the apex pixels of Fig. 25 (one profile, axis vertical):
        // mapped through H^-1 they must be about a pitch (2.54 mm) apart (DESIGN.md).
        let h = Homography::from_matrix([
            [7088.055, -125_869.124, 3.027e6],
            [125_924.583, 7128.754, 1.65e6],
            [-0.004, 0.009, 1498.156],
        ])
        .expect("seed H is regular");
        let apex = [
            (91.0, 41.0),
            (97.0, 255.0),
            (98.0, 469.0),
            (102.0, 683.0),
            (108.0, 897.0),
            (113.0, 1111.0),
            (117.0, 1324.0),
            (120.0, 1536.0),
        ];
        let w: Vec<V2> = apex
            .iter()
            .map(|&(x, y)| h.to_world(V2::new(x, y)))
            .collect();
        let n = (w.len() - 1) as f64;
        let pitch = w.windows(2).map(|p| (p[1] - p[0]).norm()).sum::<f64>() / n;
        assert!((pitch - 2.54).abs() < 0.01, "seed pitch {pitch} mm");
    }

    #[test]
    fn arc_nearest_and_clip() {
        // Lower half circle of radius 1 about the origin.
        let arc = Prim::Arc {
            c: V2::new(0.0, 0.0),
            r: 1.0,
            a0: -std::f64::consts::PI * 0.75,
            a1: -std::f64::consts::PI * 0.25,
        };
        let q = arc.nearest(V2::new(0.0, -3.0));
        assert!((q - V2::new(0.0, -1.0)).norm() < 1e-12);
        let q = arc.nearest(V2::new(3.0, 0.0));
        let e1 = V2::new(
            (-0.25f64 * std::f64::consts::PI).cos(),
            (-0.25f64 * std::f64::consts::PI).sin(),
        );
        assert!((q - e1).norm() < 1e-12);
        let Some(Prim::Arc { a0, a1, .. }) = arc.clip_x(0.0, 10.0) else {
            panic!("clip lost the arc")
        };
        assert!((a0 + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((a1 + std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!(arc.clip_x(5.0, 6.0).is_none());
        let s = Prim::Seg {
            a: V2::new(0.0, 0.0),
            b: V2::new(2.0, 2.0),
        };
        assert_eq!(
            s.clip_x(1.0, 5.0),
            Some(Prim::Seg {
                a: V2::new(1.0, 1.0),
                b: V2::new(2.0, 2.0)
            })
        );
    }
}
