//! Integer trigonometry for configuration-time work (kernel generation) and for
//! per-component (not per-pixel) geometry.
//!
//! Everything here is pure integer arithmetic, so results are bit-identical on x86 and
//! on `thumbv7em`: no `f32::sin` (absent from `core` on no_std anyway), no platform
//! libm. Angles are in millidegrees (`mdeg`, 1/1000 degree); sines, cosines and unit
//! vectors are Q30 fixed point (`1 << 30` is 1.0).
//!
//! Accuracy: [`sin_cos_q30`] is within 8 Q30 units (7.5e-9) of the exact value for any
//! angle (tested against `f64` in the unit tests).

/// 1.0 in Q30.
pub const ONE_Q30: i64 = 1 << 30;

/// pi in Q30, rounded to nearest (pi * 2^30 = 3 373 259 426.19).
pub const PI_Q30: i64 = 3_373_259_426;

/// Millidegrees in a full turn.
pub const FULL_TURN_MDEG: i64 = 360_000;

/// Sine and cosine of `mdeg` millidegrees, Q30, returned as `(sin, cos)`.
///
/// Any `i64` angle is accepted (reduced modulo a full turn first). The reduced angle
/// is folded into [0, 45] deg, where an 11th-order Taylor polynomial evaluated in i128
/// has a truncation error below 2e-9.
pub fn sin_cos_q30(mdeg: i64) -> (i64, i64) {
    let a = mdeg.rem_euclid(FULL_TURN_MDEG); // 0 <= a < 360 000
    let quadrant = a / 90_000; // 0..=3
    let r = a % 90_000; // 0 <= r < 90 000
    // Fold to [0, 45] deg: sin(r) = cos(90 - r).
    let (s, c) = if r <= 45_000 {
        sin_cos_octant(r)
    } else {
        let (s, c) = sin_cos_octant(90_000 - r);
        (c, s)
    };
    match quadrant {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `(sin, cos)` in Q30 for `0 <= mdeg <= 45 000` (callers guarantee the range, so no
/// overflow: |x| <= 0.79 * 2^30 and every product below fits i128 easily).
fn sin_cos_octant(mdeg: i64) -> (i64, i64) {
    // x in Q30 radians, rounded: mdeg * pi / 180 000. mdeg * PI_Q30 <= 1.6e14.
    sin_cos_poly((i128::from(mdeg) * i128::from(PI_Q30) + 90_000) / 180_000)
}

/// Taylor polynomials for `0 <= x <= pi/4` (Q30 radians).
fn sin_cos_poly(x: i128) -> (i64, i64) {
    // |x| <= pi / 4 in Q30 (< 2^30) from every caller: x^2 and every product
    // below stay under 2^61, so i64 gives the same values as i128 (and is two
    // words on the MCU, not four).
    match i64::try_from(x) {
        Ok(x) if x.unsigned_abs() < 1 << 31 => sin_cos_poly_i64(x),
        _ => sin_cos_poly_i128(x),
    }
}

/// [`sin_cos_poly`] in i64, for `|x| < 2^31`.
fn sin_cos_poly_i64(x: i64) -> (i64, i64) {
    let one = ONE_Q30;
    let x2 = (x * x + (one >> 1)) >> 30;
    // `n / d` for the small positive constants `d` below: in i32 (the core's
    // division, one instruction) when `n` fits, as it does for every `|x| <= pi/4`
    // (the terms stay below 2^31); the same truncating quotient either way. On
    // the MCU a 64-bit division is a library call of about 90 instructions.
    let div = |n: i64, d: i64| match (i32::try_from(n), i32::try_from(d)) {
        (Ok(n), Ok(d)) => i64::from(n / d),
        _ => n / d,
    };
    let mut sin = x;
    let mut term = x;
    let mut k: i64 = 1;
    while k <= 5 {
        term = div(-((term * x2) >> 30), (2 * k) * (2 * k + 1));
        sin += term;
        k += 1;
    }
    let mut cos = one;
    let mut term = one;
    let mut k: i64 = 1;
    while k <= 6 {
        term = div(-((term * x2) >> 30), (2 * k - 1) * (2 * k));
        cos += term;
        k += 1;
    }
    (sin, cos)
}

/// [`sin_cos_poly`] in i128 (any argument the callers could pass).
fn sin_cos_poly_i128(x: i128) -> (i64, i64) {
    let one = i128::from(ONE_Q30);
    let x2 = (x * x + (one >> 1)) >> 30;
    // sin: x - x^3/3! + x^5/5! - ... ; cos: 1 - x^2/2! + x^4/4! - ...
    let mut sin = x;
    let mut term = x;
    let mut k: i128 = 1;
    while k <= 5 {
        term = -((term * x2) >> 30) / ((2 * k) * (2 * k + 1));
        sin += term;
        k += 1;
    }
    let mut cos = one;
    let mut term = one;
    let mut k: i128 = 1;
    while k <= 6 {
        term = -((term * x2) >> 30) / ((2 * k - 1) * (2 * k));
        cos += term;
        k += 1;
    }
    // |sin|, |cos| <= 1 (+ rounding), far inside i64.
    (sin as i64, cos as i64)
}

/// `atan(2^-i)` in Q30 radians for i = 0..32, for [`atan2_mdeg`]'s CORDIC. Checked
/// against `f64::atan` in the tests.
const CORDIC_ATAN_Q30: [i64; 32] = [
    843_314_857,
    497_837_829,
    263_043_837,
    133_525_159,
    67_021_687,
    33_543_516,
    16_775_851,
    8_388_437,
    4_194_283,
    2_097_149,
    1_048_576,
    524_288,
    262_144,
    131_072,
    65_536,
    32_768,
    16_384,
    8_192,
    4_096,
    2_048,
    1_024,
    512,
    256,
    128,
    64,
    32,
    16,
    8,
    4,
    2,
    1,
    1,
];

/// Angle of the vector `(x, y)` from the +x axis, counter-clockwise for a y axis
/// pointing up, in millidegrees in (-180 000, 180 000]; `(0, 0)` gives 0.
///
/// CORDIC in vectoring mode on i128 after scaling the vector to about 2^60, so the
/// result is accurate to about 1e-6 deg for any input magnitude, and deterministic.
pub fn atan2_mdeg(y: i128, x: i128) -> i64 {
    let total_q30 = i128::from(atan2_q30(y, x));
    // Q30 radians -> millidegrees, rounded to nearest: * 180 000 / pi.
    let num = total_q30 * 180_000;
    let den = i128::from(PI_Q30);
    let q = if num >= 0 {
        (num + den / 2) / den
    } else {
        (num - den / 2) / den
    };
    let q = q as i64;
    if q <= -180_000 { q + FULL_TURN_MDEG } else { q }
}

/// Angle of `(x, y)` in Q30 radians, in [-pi, pi] (the CORDIC behind
/// [`atan2_mdeg`]; error about 2 Q30 units); `(0, 0)` gives 0.
pub fn atan2_q30(y: i128, x: i128) -> i64 {
    if x == 0 && y == 0 {
        return 0;
    }
    // Bring the vector into the right half plane, remembering the rotation.
    let (mut x, mut y, base_q30): (i128, i128, i128) = if x >= 0 {
        (x, y, 0)
    } else if y >= 0 {
        // rotate by -90 deg: (x, y) -> (y, -x)
        (y, x.saturating_neg(), i128::from(PI_Q30) / 2)
    } else {
        // rotate by +90 deg: (x, y) -> (-y, x)
        (y.saturating_neg(), x, -(i128::from(PI_Q30) / 2))
    };
    // Normalise the magnitude to below 2^61 (keeps ~60 bits) so the CORDIC gain
    // (1.65) and the additions cannot overflow.
    let mag = x.unsigned_abs().max(y.unsigned_abs());
    let bits = 128 - mag.leading_zeros();
    if bits > 61 {
        let sh = bits - 61;
        x >>= sh;
        y >>= sh;
    } else {
        let sh = 61 - bits;
        x <<= sh;
        y <<= sh;
    }
    // Now |x|, |y| < 2^61 (x >= 0): the iterations only turn the vector and grow
    // it by the CORDIC gain (< 1.65), so every value below stays under
    // 1.65 * sqrt(2) * 2^61 < 2^63 and the loop runs in i64 (two words on the MCU,
    // not four), with the very same results.
    let (mut x, mut y) = (x as i64, y as i64);
    let mut z: i64 = 0;
    // The 32 iterations unrolled, each with its shift a constant: a variable
    // 64-bit shift costs several instructions on the MCU (measured: the loop took
    // about 1 000 instructions a call), a constant one two or three.
    macro_rules! iterations {
        ($($i:literal $a:ident),*) => {
            let [$($a),*] = CORDIC_ATAN_Q30;
            $(cordic_step::<$i>(&mut x, &mut y, &mut z, $a);)*
        };
    }
    iterations!(
        0 a0, 1 a1, 2 a2, 3 a3, 4 a4, 5 a5, 6 a6, 7 a7, 8 a8, 9 a9, 10 a10, 11 a11,
        12 a12, 13 a13, 14 a14, 15 a15, 16 a16, 17 a17, 18 a18, 19 a19, 20 a20, 21 a21,
        22 a22, 23 a23, 24 a24, 25 a25, 26 a26, 27 a27, 28 a28, 29 a29, 30 a30, 31 a31
    );
    // base + z is in [-pi, pi] plus a few units: fits i64.
    (base_q30 as i64) + z
}

/// Iteration `I` of [`atan2_q30`]'s CORDIC: turn `(x, y)` towards the x axis by
/// `atan(2^-I)` (`a`, Q30), accumulating the angle in `z`.
#[inline(always)]
fn cordic_step<const I: u32>(x: &mut i64, y: &mut i64, z: &mut i64, a: i64) {
    let (dx, dy) = (*y >> I, *x >> I);
    if *y > 0 {
        *x += dx;
        *y -= dy;
        *z += a;
    } else {
        *x -= dx;
        *y += dy;
        *z -= a;
    }
}

/// Sine and cosine of `theta_q30` radians (Q30), returned as `(sin, cos)` in Q30.
/// Same accuracy as [`sin_cos_q30`] plus the rounding of pi; any input accepted.
pub fn sin_cos_rad_q30(theta_q30: i64) -> (i64, i64) {
    let half_pi = PI_Q30 / 2;
    let t = i128::from(theta_q30).rem_euclid(4 * i128::from(half_pi)) as i64; // [0, 2pi)
    let quadrant = t / half_pi; // 0..=3
    let r = t % half_pi;
    let quarter = half_pi / 2;
    let (s, c) = if r <= quarter {
        sin_cos_poly(i128::from(r))
    } else {
        let (s, c) = sin_cos_poly(i128::from(half_pi - r));
        (c, s)
    };
    match quadrant {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// Q30 radians -> millidegrees, rounded to nearest.
pub fn q30_to_mdeg(theta_q30: i64) -> i64 {
    if theta_q30.unsigned_abs() < 1 << 40 {
        // The same rounding in i64 (|num| < 2^58): the usual case, angles.
        let num = theta_q30 * 180_000;
        let den = PI_Q30;
        return if num >= 0 {
            (num + den / 2) / den
        } else {
            (num - den / 2) / den
        };
    }
    let num = i128::from(theta_q30) * 180_000;
    let den = i128::from(PI_Q30);
    let q = if num >= 0 {
        (num + den / 2) / den
    } else {
        (num - den / 2) / den
    };
    q as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_matches_f64() {
        let mut worst = 0.0f64;
        for mdeg in (-400_000i64..400_000).step_by(37) {
            let (s, c) = sin_cos_q30(mdeg);
            let r = (mdeg as f64 / 1000.0).to_radians();
            let es = (s as f64 / ONE_Q30 as f64 - r.sin()).abs();
            let ec = (c as f64 / ONE_Q30 as f64 - r.cos()).abs();
            worst = worst.max(es).max(ec);
        }
        assert!(worst < 8.0 / ONE_Q30 as f64, "worst {worst:e}");
        // Exact special values.
        assert_eq!(sin_cos_q30(0), (0, ONE_Q30));
        assert_eq!(sin_cos_q30(90_000), (ONE_Q30, 0));
        assert_eq!(sin_cos_q30(30_000).0, ONE_Q30 / 2);
        for k in -2000i64..2000 {
            let t = k as f64 * 0.00731;
            let (s, c) = sin_cos_rad_q30((t * ONE_Q30 as f64).round() as i64);
            assert!((s as f64 / ONE_Q30 as f64 - t.sin()).abs() < 1e-8, "{t}");
            assert!((c as f64 / ONE_Q30 as f64 - t.cos()).abs() < 1e-8, "{t}");
        }
    }

    #[test]
    fn cordic_table_matches_f64() {
        for (i, &a) in CORDIC_ATAN_Q30.iter().enumerate() {
            let e = (2f64.powi(-(i as i32))).atan() * ONE_Q30 as f64;
            assert!((a as f64 - e).abs() <= 1.0, "i={i}: {a} vs {e}");
        }
    }

    #[test]
    fn atan2_matches_f64() {
        let mut worst = 0.0f64;
        for k in 0..3600 {
            let t = (k as f64 * 0.1 + 0.0123).to_radians();
            for &m in &[1.0e3f64, 7.0e9, 3.0e20, 1.0e30] {
                let (x, y) = ((t.cos() * m) as i128, (t.sin() * m) as i128);
                let got = atan2_mdeg(y, x) as f64 / 1000.0;
                let want = (y as f64).atan2(x as f64).to_degrees();
                let mut d = (got - want).abs();
                if d > 180.0 {
                    d = 360.0 - d;
                }
                worst = worst.max(d);
            }
        }
        assert!(worst < 0.0011, "worst {worst} deg");
        assert_eq!(atan2_mdeg(0, 0), 0);
        assert_eq!(atan2_mdeg(0, -5), 180_000);
        assert_eq!(atan2_mdeg(5, 0), 90_000);
        assert_eq!(atan2_mdeg(-5, 0), -90_000);
        assert_eq!(atan2_mdeg(i128::MIN, i128::MIN), -135_000);
    }
}
