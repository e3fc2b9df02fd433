//! Lines and inclinations from a component's exact moments (DESIGN pipeline steps
//! 6-7: the seed's CDAMRI inclination, section 3.3, and its least-squares flank
//! line, section 3.5, done as a total least-squares fit).
//!
//! # Exactness
//!
//! From the raw sums of [`Moments`] (`W = sum w`, `X = sum w x`, `Sxx = sum w x^2`,
//! coordinates Q8) the *scaled central moments*
//!
//! ```text
//! sxx = W Sxx - X^2,   sxy = W Sxy - X Y,   syy = W Syy - Y^2     (= W^2 * covariance)
//! ```
//!
//! are computed exactly in i128: with the bounds proved in
//! [`components`](super::components) (`W < 2^42`, `Sxx < 2^84`, `X < 2^63`) every
//! product is below `2^126`. Units: 1/65 536 px^2 times weight^2.
//!
//! # The line
//!
//! The total least-squares line passes through the centroid along the principal axis
//! of the scatter matrix `[[sxx, sxy], [sxy, syy]]`, at the image-frame angle
//! `theta = atan2(2 sxy, sxx - syy) / 2` (x right, y **down**, so positive angles
//! turn clockwise on the screen). It minimises the sum of squared *perpendicular*
//! distances, so it is orientation-free: vertical flanks are as good as any, unlike
//! the seed's `y = kx + b`. `theta` comes from the integer CORDIC of
//! [`trig`](super::trig) (about 2e-9 rad), so it is bit-identical on every target; no
//! floating point is used.
//!
//! # Inclination vs the seed's minimum-area rectangle (CDAMRI)
//!
//! The seed filters components by the angle of the long side of their minimum-area
//! circumscribed rectangle. We use the principal-axis angle instead: for the thin,
//! elongated fragments the filter is meant to keep (a flank edge, length L, width
//! w << L) both give the fragment's direction, within about `atan(w / L)` of each
//! other; the principal axis is computed from the running moments with no point
//! list or convex hull (which a streaming labeller cannot keep). They differ for
//! compact blobs: for a square or a disc the rectangle angle is arbitrary and the
//! principal axis is undefined; [`LineFit::anisotropy_q16`] says how elongated the
//! component is (0 = isotropic, 65 536 = a perfect line), and a filter should reject
//! components that are not elongated before trusting their inclination. Angles for
//! filters are given counter-clockwise on the screen (y up) in [0, 180 000) mdeg, the
//! convention of [`dedo`](super::dedo); OpenCV's `minAreaRect` angles, which the
//! seed's 150 / 30 deg thresholds refer to, are measured with y down: seed angle =
//! (180 000 - ours) mod 180 000.

use super::trig::{PI_Q30, atan2_q30, q30_to_mdeg, sin_cos_rad_q30};

/// Exact weighted raw moments of a set of points (sub-pixel coordinates, Q8).
///
/// `sum_x` is in 1/256 px times weight, `sum_xx` in 1/65 536 px^2 times weight.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Moments {
    /// Number of points (unweighted).
    pub n: u32,
    /// Sum of weights.
    pub sum_w: u64,
    /// Sum of `w * x_q8`.
    pub sum_x: u64,
    /// Sum of `w * y_q8`.
    pub sum_y: u64,
    /// Sum of `w * x_q8^2`.
    pub sum_xx: u128,
    /// Sum of `w * x_q8 * y_q8`.
    pub sum_xy: u128,
    /// Sum of `w * y_q8^2`.
    pub sum_yy: u128,
}

impl Moments {
    /// No points.
    pub const ZERO: Moments = Moments {
        n: 0,
        sum_w: 0,
        sum_x: 0,
        sum_y: 0,
        sum_xx: 0,
        sum_xy: 0,
        sum_yy: 0,
    };

    /// The moments of one point: those of [`Moments::add_point`] on
    /// [`Moments::ZERO`].
    pub fn of_point(x_q8: u32, y_q8: u32, weight: u16) -> Self {
        let (x, y, w) = (u64::from(x_q8), u64::from(y_q8), u64::from(weight));
        // The same wrapping products as `add_point` (exact for validated inputs).
        let wx = w.wrapping_mul(x);
        let wy = w.wrapping_mul(y);
        Moments {
            n: 1,
            sum_w: w,
            sum_x: wx,
            sum_y: wy,
            sum_xx: u128::from(wx.wrapping_mul(x)),
            sum_xy: u128::from(wx.wrapping_mul(y)),
            sum_yy: u128::from(wy.wrapping_mul(y)),
        }
    }

    /// Adds one point (coordinates already validated `< MAX_COORD_Q8`).
    pub fn add_point(&mut self, x_q8: u32, y_q8: u32, weight: u16) {
        let (x, y, w) = (u64::from(x_q8), u64::from(y_q8), u64::from(weight));
        // Bounds (the labeller's module docs, `components`): wx < 2^37, wxx < 2^58 in u64 and the sums far
        // below their types' limits for validated inputs, so wrapping arithmetic
        // gives the exact values (and, like saturating, cannot panic on
        // unvalidated ones). This runs for every edge point: on the MCU the
        // saturating 64- and 128-bit forms cost about twice the instructions.
        let wx = w.wrapping_mul(x);
        let wy = w.wrapping_mul(y);
        self.n = self.n.saturating_add(1);
        self.sum_w = self.sum_w.wrapping_add(w);
        self.sum_x = self.sum_x.wrapping_add(wx);
        self.sum_y = self.sum_y.wrapping_add(wy);
        self.sum_xx = self.sum_xx.wrapping_add(u128::from(wx.wrapping_mul(x)));
        self.sum_xy = self.sum_xy.wrapping_add(u128::from(wx.wrapping_mul(y)));
        self.sum_yy = self.sum_yy.wrapping_add(u128::from(wy.wrapping_mul(y)));
    }

    /// Adds another set's moments (the union of two disjoint point sets, seed CDU).
    pub fn add(&mut self, o: &Moments) {
        self.n = self.n.saturating_add(o.n);
        // Disjoint point sets of one frame: their sums are bounded by the frame's
        // (`components` module docs: sum_w < 2^42, sum_x, sum_y < 2^63), so wrapping is exact.
        self.sum_w = self.sum_w.wrapping_add(o.sum_w);
        self.sum_x = self.sum_x.wrapping_add(o.sum_x);
        self.sum_y = self.sum_y.wrapping_add(o.sum_y);
        // The second moments are below 2^84 (`components` module docs): fewer than 2^44 of
        // them cannot wrap a u128, so wrapping is exact and half the instructions
        // of saturating on the MCU.
        self.sum_xx = self.sum_xx.wrapping_add(o.sum_xx);
        self.sum_xy = self.sum_xy.wrapping_add(o.sum_xy);
        self.sum_yy = self.sum_yy.wrapping_add(o.sum_yy);
    }
}

/// Exact scaled central second moments (module docs): `W^2` times the covariance,
/// in 1/65 536 px^2 times weight^2.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Scatter {
    /// `W Sxx - X^2` (>= 0).
    pub sxx: i128,
    /// `W Sxy - X Y`.
    pub sxy: i128,
    /// `W Syy - Y^2` (>= 0).
    pub syy: i128,
}

impl Scatter {
    /// From raw moments. Saturating, so moments outside the proved bounds cannot
    /// panic (they cannot come from the labeller).
    pub fn from_moments(m: &Moments) -> Scatter {
        let w = i128::from(m.sum_w);
        let x = i128::from(m.sum_x);
        let y = i128::from(m.sum_y);
        let sq = |v: u128| i128::try_from(v).unwrap_or(i128::MAX);
        let sxx = w
            .saturating_mul(sq(m.sum_xx))
            .saturating_sub(x.saturating_mul(x));
        let sxy = w
            .saturating_mul(sq(m.sum_xy))
            .saturating_sub(x.saturating_mul(y));
        let syy = w
            .saturating_mul(sq(m.sum_yy))
            .saturating_sub(y.saturating_mul(y));
        Scatter { sxx, sxy, syy }
    }

    /// The three values shifted right by a common amount so the largest magnitude
    /// is below 2^62 (squares and sums then fit u128), and the shift.
    fn reduced(&self) -> (i128, i128, i128, u32) {
        let m = self
            .sxx
            .unsigned_abs()
            .max(self.sxy.unsigned_abs())
            .max(self.syy.unsigned_abs());
        let bits = 128u32.saturating_sub(m.leading_zeros());
        let sh = bits.saturating_sub(62);
        (self.sxx >> sh, self.sxy >> sh, self.syy >> sh, sh)
    }
}

/// A total least-squares line through a component's points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LineFit {
    /// Centroid x, 1/256 px (rounded to nearest), image frame.
    pub cx_q8: u32,
    /// Centroid y, 1/256 px (rounded to nearest), image frame (y down).
    pub cy_q8: u32,
    /// Direction of the principal axis, Q30 radians in (-pi/2, pi/2], image frame
    /// (x right, y down: positive turns clockwise on the screen).
    pub angle_q30: i64,
    /// Unit direction `(cos, sin)` of `angle_q30`, Q30, image frame.
    pub dir_q30: (i64, i64),
    /// `(lambda_max - lambda_min) / (lambda_max + lambda_min)` of the scatter, Q16:
    /// 0 for an isotropic blob (direction meaningless), 65 536 for collinear points.
    pub anisotropy_q16: u32,
}

impl LineFit {
    /// Fits the line. `None` when the weights sum to 0 or all points coincide.
    pub fn from_moments(m: &Moments) -> Option<LineFit> {
        if m.sum_w == 0 {
            return None;
        }
        let w = u128::from(m.sum_w);
        let round_div = |num: u64| -> u32 {
            // In u64 when the rounded numerator fits (always, for labeller
            // moments): the same quotient without a 128-bit division.
            // In u32 (the core's division; a 64-bit one is a library call on the
            // MCU) when both fit: components of up to about 2 000 points.
            let q = match num.checked_add(m.sum_w / 2) {
                Some(n) => match (u32::try_from(n), u32::try_from(m.sum_w)) {
                    (Ok(n), Ok(d)) => u128::from(n / d),
                    _ => u128::from(n / m.sum_w),
                },
                None => (u128::from(num) + w / 2) / w,
            }; // < MAX_COORD_Q8 for labeller moments
            u32::try_from(q).unwrap_or(u32::MAX)
        };
        let (cx_q8, cy_q8) = (round_div(m.sum_x), round_div(m.sum_y));
        let sc = Scatter::from_moments(m);
        let (a, b, c, _) = sc.reduced();
        if a == 0 && b == 0 && c == 0 {
            return None;
        }
        // theta = atan2(2b, a - c) / 2; |a|,|b|,|c| < 2^62 so no overflow.
        let two_theta = atan2_q30(2 * b, a - c); // [-pi, pi]
        let mut angle_q30 = two_theta / 2;
        if angle_q30 <= -(PI_Q30 / 2) {
            angle_q30 += PI_Q30;
        }
        let (s, co) = sin_cos_rad_q30(angle_q30);
        // anisotropy = sqrt((a-c)^2 + 4b^2) / (a + c), all < 2^126 in u128.
        let d2 = ((a - c) * (a - c)).unsigned_abs() + 4 * (b * b).unsigned_abs();
        let d = isqrt_u128(d2);
        let tr = (a + c).unsigned_abs().max(1);
        // d >= tr gives the cap; otherwise d < tr, and below 2^47 the quotient is
        // taken in u64 (the same value).
        let anisotropy_q16 = if d >= tr {
            1 << 16
        } else if tr < 1 << 47 {
            (((d as u64) << 16) / tr as u64) as u32
        } else {
            u32::try_from(((d << 16) / tr).min(1 << 16)).unwrap_or(1 << 16)
        };
        Some(LineFit {
            cx_q8,
            cy_q8,
            angle_q30,
            dir_q30: (co, s),
            anisotropy_q16,
        })
    }

    /// Inclination of the line on the screen: counter-clockwise from +x with y up,
    /// millidegrees in [0, 180 000) (the CDAMRI quantity; see the module docs for
    /// the seed's convention).
    pub fn inclination_mdeg(&self) -> u32 {
        let a = (-q30_to_mdeg(self.angle_q30)).rem_euclid(180_000);
        u32::try_from(a).unwrap_or(0)
    }

    /// Signed perpendicular distance of the point (`x_q8`, `y_q8`, image frame) from
    /// the line, 1/256 px, rounded: `n . (p - c)` with `n = (-sin, cos)` of
    /// `angle_q30` in the image frame (y down).
    pub fn distance_q8(&self, x_q8: i64, y_q8: i64) -> i64 {
        let dx = i128::from(x_q8) - i128::from(self.cx_q8);
        let dy = i128::from(y_q8) - i128::from(self.cy_q8);
        let (co, s) = (i128::from(self.dir_q30.0), i128::from(self.dir_q30.1));
        let d = (-s)
            .saturating_mul(dx)
            .saturating_add(co.saturating_mul(dy));
        i64::try_from((d + (1 << 29)) >> 30).unwrap_or(i64::MAX)
    }
}

/// `n.isqrt()` for the line fits' 128-bit discriminants, in 64-bit steps: the
/// root of the top 64 bits (shifted by an even count) gives all but the last
/// `32 - shift / 2` bits of the root, which are then set one by one from the top
/// (a bit stays when the square is still at most `n`). Exact; on the MCU about
/// half the instructions of `u128::isqrt` (measured: about 1 000 a call). A unit
/// test compares the two.
fn isqrt_u128(n: u128) -> u128 {
    if let Ok(n64) = u64::try_from(n) {
        return u128::from(n64.isqrt());
    }
    // n >= 2^64, so 2^32 <= root < 2^64 and the shift is at most 62.
    let shift = n.leading_zeros() & !1;
    let top = u64::try_from((n << shift) >> 64).unwrap_or(u64::MAX);
    let low_bits = 32 - shift / 2;
    // root(n << shift) lies in [r 2^32, (r + 1) 2^32) for r = isqrt(top), so
    // root(n) lies in [r 2^low_bits, (r + 1) 2^low_bits).
    // The root is below 2^64: the candidates and their squares in 64 x 64 -> 128
    // bit products (four multiplications on the MCU, not a full 128-bit one).
    let mut root = top.isqrt() << low_bits;
    for bit in (0..low_bits).rev() {
        let t = root | (1 << bit);
        if u128::from(t) * u128::from(t) <= n {
            root = t;
        }
    }
    u128::from(root)
}

/// Smallest angle between two undirected line inclinations (mdeg, any values,
/// modulo 180 deg), in [0, 90 000]: the CDAMRI test is
/// `inclination_deviation_mdeg(fit, expected) <= tolerance`.
pub fn inclination_deviation_mdeg(a_mdeg: i64, b_mdeg: i64) -> u32 {
    let d = a_mdeg.wrapping_sub(b_mdeg).rem_euclid(180_000);
    let d = d.min(180_000 - d);
    u32::try_from(d).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isqrt_u128_is_isqrt() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for bits in 0..128u32 {
            for _ in 0..200 {
                let v = (u128::from(next()) << 64 | u128::from(next())) >> (127 - bits);
                assert_eq!(isqrt_u128(v), v.isqrt(), "{v}");
            }
        }
        for k in [
            1u128 << 32,
            (1 << 32) + 1,
            (1 << 63) - 1,
            1 << 63,
            u64::MAX as u128,
        ] {
            for v in [k * k - 1, k * k, k * k + 1] {
                assert_eq!(isqrt_u128(v), v.isqrt(), "{v}");
            }
        }
        assert_eq!(isqrt_u128(u128::MAX), u128::MAX.isqrt());
    }
    use crate::vision::components::Labeller;
    use crate::vision::types::{Component, EdgePoint};
    use std::vec::Vec;

    fn fit_points(pts: &[(f64, f64, u16)]) -> (Moments, Option<LineFit>) {
        let mut m = Moments::default();
        for &(x, y, w) in pts {
            m.add_point((x * 256.0).round() as u32, (y * 256.0).round() as u32, w);
        }
        (m, LineFit::from_moments(&m))
    }

    #[test]
    fn scatter_is_exact() {
        // W * sxx == sum w (W x - X)^2, exactly, on random sets.
        let mut s = 0x1234_5678u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        for _ in 0..200 {
            let n = 1 + next() % 50;
            let pts: Vec<(u32, u32, u16)> = (0..n)
                .map(|_| {
                    (
                        (next() % 2_000_000) as u32,
                        (next() % 2_000_000) as u32,
                        (next() % 65_535 + 1) as u16,
                    )
                })
                .collect();
            let mut m = Moments::default();
            for &(x, y, w) in &pts {
                m.add_point(x, y, w);
            }
            let sc = Scatter::from_moments(&m);
            let (w, xs, ys) = (m.sum_w as i128, m.sum_x as i128, m.sum_y as i128);
            let (mut rxx, mut rxy, mut ryy) = (0i128, 0i128, 0i128);
            for &(x, y, wt) in &pts {
                let (dx, dy) = (w * x as i128 - xs, w * y as i128 - ys);
                rxx += wt as i128 * dx * dx; // < 50 * 2^16 * (2^43)^2: fits i128
                rxy += wt as i128 * dx * dy;
                ryy += wt as i128 * dy * dy;
            }
            assert_eq!(rxx % w, 0);
            assert_eq!(sc.sxx, rxx / w);
            assert_eq!(sc.sxy, rxy / w);
            assert_eq!(sc.syy, ryy / w);
        }
    }

    #[test]
    fn straight_edge_reproduces_angle_and_offset() {
        let mut worst_angle = 0.0f64;
        let mut worst_off = 0.0f64;
        let mut worst_vs_f64 = 0.0f64;
        for k in 0..720 {
            let deg = -90.0 + k as f64 * 0.25 + 0.013; // image frame, y down
            let t = deg.to_radians();
            let (c0x, c0y) = (2000.37, 1500.81);
            let pts: Vec<(f64, f64, u16)> = (-300i64..=300)
                .map(|i| {
                    let s = i as f64 * 0.9;
                    (
                        c0x + s * t.cos(),
                        c0y + s * t.sin(),
                        1 + (i.unsigned_abs() % 7) as u16,
                    )
                })
                .collect();
            let (_, fit) = fit_points(&pts);
            let f = fit.unwrap();
            let got = f.angle_q30 as f64 / (1u64 << 30) as f64;
            let adiff = |a: f64, b: f64| {
                let d = (a - b).rem_euclid(core::f64::consts::PI);
                d.min(core::f64::consts::PI - d)
            };
            worst_angle = worst_angle.max(adiff(got, t).to_degrees());
            // f64 TLS fit of the same Q8-rounded points: the integer pipeline must
            // agree to CORDIC precision (the difference to the true line is the
            // quantisation of the coordinates to 1/256 px).
            let q: Vec<(f64, f64, f64)> = pts
                .iter()
                .map(|&(x, y, w)| {
                    (
                        (x * 256.0).round() / 256.0,
                        (y * 256.0).round() / 256.0,
                        w as f64,
                    )
                })
                .collect();
            let sw: f64 = q.iter().map(|p| p.2).sum();
            let mx = q.iter().map(|p| p.0 * p.2).sum::<f64>() / sw;
            let my = q.iter().map(|p| p.1 * p.2).sum::<f64>() / sw;
            let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
            for p in &q {
                a += p.2 * (p.0 - mx) * (p.0 - mx);
                b += p.2 * (p.0 - mx) * (p.1 - my);
                c += p.2 * (p.1 - my) * (p.1 - my);
            }
            let t64 = 0.5 * (2.0 * b).atan2(a - c);
            worst_vs_f64 = worst_vs_f64.max(adiff(got, t64));
            // offset: the true line passes through (c0x, c0y)
            let off = f.distance_q8((c0x * 256.0).round() as i64, (c0y * 256.0).round() as i64)
                as f64
                / 256.0;
            worst_off = worst_off.max(off.abs());
            assert!(f.anisotropy_q16 > 65_500, "{}", f.anisotropy_q16);
            // screen inclination is the negated image angle
            let want_incl = (-deg).rem_euclid(180.0);
            let dev = inclination_deviation_mdeg(
                f.inclination_mdeg() as i64,
                (want_incl * 1000.0).round() as i64,
            );
            assert!(dev <= 2, "incl {} vs {want_incl}", f.inclination_mdeg());
        }
        println!(
            "TLS fit: worst angle error {worst_angle:.2e} deg vs truth (Q8 rounding), \
             {worst_vs_f64:.2e} rad vs f64 TLS of the same points, worst offset {worst_off:.4} px"
        );
        assert!(worst_vs_f64 < 1e-8, "{worst_vs_f64}");
        assert!(worst_angle < 5e-4, "{worst_angle}");
        assert!(worst_off <= 2.0 / 256.0, "{worst_off}");
    }

    #[test]
    fn degenerate_sets() {
        assert_eq!(LineFit::from_moments(&Moments::default()), None);
        let (_, f) = fit_points(&[(5.0, 5.0, 3), (5.0, 5.0, 9)]);
        assert_eq!(f, None);
        // a square of 4 points: isotropic
        let (_, f) = fit_points(&[(0.0, 0.0, 1), (1.0, 0.0, 1), (0.0, 1.0, 1), (1.0, 1.0, 1)]);
        assert_eq!(f.unwrap().anisotropy_q16, 0);
        // extreme moments do not panic
        let m = Moments {
            n: u32::MAX,
            sum_w: u64::MAX,
            sum_x: u64::MAX,
            sum_y: u64::MAX,
            sum_xx: u128::MAX,
            sum_xy: u128::MAX,
            sum_yy: u128::MAX,
        };
        let _ = LineFit::from_moments(&m);
        assert_eq!(inclination_deviation_mdeg(179_000, 1_000), 2_000);
        assert_eq!(inclination_deviation_mdeg(-30_000, 150_000), 0);
        assert_eq!(
            inclination_deviation_mdeg(i64::MIN, i64::MAX),
            inclination_deviation_mdeg(i64::MIN, i64::MAX)
        );
    }

    /// Rasterised thin bars (3 px wide, 80 px long) through the labeller: the
    /// principal-axis inclination matches the bar's angle (= its minimum-area
    /// rectangle's long side) within atan(w / L)-ish, here 0.5 deg.
    #[test]
    fn bar_inclination_through_labeller() {
        for k in 0..36 {
            let deg = k as f64 * 5.0 + 1.7; // screen frame, y up
            let t = deg.to_radians();
            let (w, h) = (120usize, 120usize);
            let mut l: Labeller<64, 64> = Labeller::new();
            let mut comps: Vec<Component> = Vec::new();
            for r in 0..h {
                let pts: Vec<EdgePoint> = (0..w)
                    .filter(|&c| {
                        let (x, y) = (c as f64 - 60.0, 60.0 - r as f64);
                        let along = x * t.cos() + y * t.sin();
                        let across = -x * t.sin() + y * t.cos();
                        along.abs() <= 40.0 && across.abs() <= 1.5
                    })
                    .map(|c| EdgePoint::at_pixel(c as u16, r as u16))
                    .collect();
                l.push_row(r as u16, &pts, &mut |c| comps.push(c));
            }
            l.finish(&mut |c| comps.push(c));
            assert_eq!(comps.len(), 1, "{deg}");
            let f = LineFit::from_moments(&comps[0].moments).unwrap();
            let dev =
                inclination_deviation_mdeg(f.inclination_mdeg() as i64, (deg * 1000.0) as i64);
            assert!(
                dev < 500,
                "bar at {deg}: inclination {} mdeg",
                f.inclination_mdeg()
            );
        }
    }
}
