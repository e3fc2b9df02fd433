//! Directional edge detection operators (DEDO), seed 000 section 3.2, Eq. (8), and the
//! seed's comparison operator, the 8-direction 5x5 Sobel templates (Figure 14).
//!
//! # Coordinates and units
//!
//! A kernel is stored row by row, top to bottom as the rows arrive from the sensor
//! (`weights[r][c]`, `r` = image row offset + N/2, `c` = column offset + N/2). For the
//! geometry the kernel centre is the origin, `x` points right (columns) and `y` points
//! **up** (`y = -(row offset)`), so angles are counter-clockwise as seen on the
//! screen. Angles are millidegrees; Thred1/Thred2 are 1/256 px (Q8).
//!
//! # Our reading of Eq. (8)
//!
//! ```text
//!            | 0                         D1 + D2 >= Thred1
//! f(x, y) =  | sgn(a_e x + b_e y + c_e)  r >= Thred2 and D1 + D2 < Thred1
//!            | 2 sgn(a_e x + b_e y + c_e) r <  Thred2 and D1 + D2 < Thred1
//! ```
//!
//! * The edge line passes through the kernel centre (so `c_e = 0`) along the expected
//!   flank direction; `(a_e, b_e)` is its unit normal `n`, chosen to point from the
//!   object (dark, the rod in a backlit silhouette) towards the background (bright).
//!   `sgn(n . p)` is then +1 on the bright side, -1 on the dark side and 0 on the
//!   line, so a dark-to-bright transition in the expected direction gives a
//!   **positive** response and the opposite transition a negative one.
//! * `D1`, `D2` (Figure 12b): the distances from a cell to two lines through P1 and
//!   P2. The text calls them "the normal lines of the edge line"; we read P1 and P2 as
//!   the two points on the **normal through the centre** at +-h, and the red lines as
//!   the lines through them **parallel to the edge** (perpendicular to that normal).
//!   Then `D1 + D2 = max(2h, 2|n . p|)`, and for any `h < Thred1 / 2` the condition
//!   `D1 + D2 < Thred1` is exactly `|n . p| < Thred1 / 2`: the support is a band of
//!   half-width Thred1/2 along the edge line, clipped by the 7x7 square. (h does not
//!   matter, so the generator uses `|n . p|` directly.)
//!
//!   Why not the literal reading (P1, P2 on the edge line, lines through them along
//!   the normal)? (1) With P1, P2 where the edge line leaves the kernel (3-4.2 px
//!   from the centre), every cell has `D1 + D2 >= |P1 P2| > 6 > Thred1 = 2`: the kernel
//!   would be all zeros. (2) With P1, P2 near the centre the support becomes a strip
//!   about Thred1 = 2 px long *along* the edge and 7 px *across* it: a plain 1-D
//!   derivative with no directional selectivity, contradicting the seed's claim.
//!   (3) Section 3.3 reuses the DEDO as a dilation structuring element that "expands
//!   the edge image as far as possible in the direction of the edge line but keeps
//!   the same as far as possible in the direction of the normal": only a band along
//!   the edge line does that.
//! * `r = sqrt(x^2 + y^2)`, compared with Thred2 exactly in integers
//!   (`256^2 (x^2 + y^2) < Thred2^2`). With the default Thred2 = 362/256 (just below
//!   sqrt 2) the diagonal neighbours (r = sqrt 2) get weight 1, as the seed's
//!   `r >= Thred2` branch says for Thred2 = sqrt 2.
//!
//! The seed prints no numbers of Figure 12c in its text, so the tests check the
//! structure: zero sum, antisymmetry `w(-p) = -w(p)`, support inside the band, weights
//! in {-2, -1, 0, 1, 2}, and the flip relations of Figure 13.
//!
//! # Ties
//!
//! `n . p` is computed in Q30 from the integer [`trig`](super::trig) sine and cosine,
//! deterministically on every target. Cells whose `2|n . p|` lies within
//! [`TIE_EPS_Q30`] of Thred1 count as *on* the band edge (excluded, as `>=` in
//! Eq. (8)), and cells within it of the line get sign 0. So rational cases such as
//! 60 deg, where cells lie exactly on the band edge (`x = 0, y = 2`: `|n . p| = 1`),
//! come out as the exact-arithmetic Eq. (8) says, whatever the last bits of the sine.
//!
//! # The four flank kernels
//!
//! In the thread frame (axis along +x, the "upper" profile on the +y side, object
//! between the profiles) with half angle `b` = included angle / 2, the outward normals
//! are: upper-left flank `(-cos b, sin b)`, upper-right `(cos b, sin b)`, lower-left
//! `(-cos b, -sin b)`, lower-right `(cos b, -sin b)`; all rotated by the axis angle.
//! For a horizontal axis the upper-left flank rises to the right at 90 - b (60 deg for
//! a 60 deg thread). Figure 13's relations follow: upper-right is the left-right
//! mirror of upper-left, lower-left its up-down mirror, lower-right both (which for an
//! antisymmetric kernel is the negation).

mod packed;

pub(crate) use packed::PackedKernel;

use super::trig::sin_cos_q30;

/// Side of the DEDO kernels, cells (seed Figure 12b: 7x7).
pub const DEDO_SIZE: usize = 7;

/// Seed default Thred1 = 2 px, in 1/256 px.
pub const DEFAULT_THRED1_Q8: u16 = 512;

/// Seed default Thred2 = sqrt 2 px, in 1/256 px (362 = floor(256 sqrt 2)).
pub const DEFAULT_THRED2_Q8: u16 = 362;

/// Cells this close (Q30 px, = 1/4096 px) to the band edge or to the edge line are
/// treated as lying exactly on it; see the module docs ("Ties").
pub const TIE_EPS_Q30: i64 = 1 << 18;

/// Largest accepted Thred1 or Thred2, 1/256 px (16 px: far beyond any 7x7 kernel).
pub const MAX_THRED_Q8: u16 = 16 * 256;

/// A square integer convolution kernel of odd side `N`, stored top row first.
///
/// The response at a pixel is the correlation `sum w[r][c] * I[y - N/2 + r][x - N/2 +
/// c]` (no kernel flip), in grey levels times weight units.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Kernel<const N: usize> {
    /// Weights, `weights[row][col]`, row 0 = top (earliest sensor row).
    pub weights: [[i8; N]; N],
}

impl<const N: usize> Kernel<N> {
    /// Half the side: the centre cell is `weights[HALF][HALF]`.
    pub const HALF: usize = N / 2;

    /// Compile-time guard: `N` must be odd and at most 15 (so a response fits i32
    /// with any i8 weights: 15 * 15 * 128 * 255 < 2^23).
    const VALID: () = assert!(N % 2 == 1 && N <= 15, "kernel side must be odd, <= 15");

    /// Wraps a weight array.
    pub const fn new(weights: [[i8; N]; N]) -> Self {
        let () = Self::VALID;
        Kernel { weights }
    }

    /// Mirror left-right (`x -> -x`).
    pub fn flip_lr(&self) -> Self {
        let mut w = self.weights;
        for row in w.iter_mut() {
            row.reverse();
        }
        Kernel::new(w)
    }

    /// Mirror up-down (`y -> -y`).
    pub fn flip_ud(&self) -> Self {
        let mut w = self.weights;
        w.reverse();
        Kernel::new(w)
    }

    /// Transpose (mirror about the main diagonal: in the y-up frame this maps the
    /// direction angle `t` to `-90 - t`, i.e. `x <-> -y`).
    pub fn transpose(&self) -> Self {
        let mut w = [[0i8; N]; N];
        for (r, row) in self.weights.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                if let Some(cell) = w.get_mut(c).and_then(|wr| wr.get_mut(r)) {
                    *cell = v;
                }
            }
        }
        Kernel::new(w)
    }

    /// Negated weights (opposite polarity). `i8::MIN` saturates to `i8::MAX`.
    pub fn negated(&self) -> Self {
        let mut w = self.weights;
        for v in w.iter_mut().flatten() {
            *v = v.saturating_neg();
        }
        Kernel::new(w)
    }

    /// Sum of all weights.
    pub fn sum(&self) -> i32 {
        self.weights.iter().flatten().map(|&v| i32::from(v)).sum()
    }

    /// Response at column `x` of a window of `N` rows (`window[0]` the top row, the
    /// kernel centre on `window[N/2][x]`).
    ///
    /// Returns `None` when the kernel does not fit: `x < N/2` or `x + N/2` beyond the
    /// shortest row. Integer only; cannot overflow (see [`Kernel::new`]'s bound).
    pub fn apply(&self, window: &[&[u8]; N], x: usize) -> Option<i32> {
        let x0 = x.checked_sub(Self::HALF)?;
        let x1 = x0.checked_add(N)?;
        let mut acc: i32 = 0;
        for (row, wrow) in window.iter().zip(self.weights.iter()) {
            let pix = row.get(x0..x1)?;
            for (&p, &w) in pix.iter().zip(wrow.iter()) {
                acc += i32::from(p) * i32::from(w);
            }
        }
        Some(acc)
    }

    /// Responses for a whole row: `out[x]` = [`Kernel::apply`] at `x`, or 0 where the
    /// kernel does not fit (the `N/2` border columns, and columns beyond the shortest
    /// row). Every entry of `out` is written.
    pub fn apply_row(&self, window: &[&[u8]; N], out: &mut [i32]) {
        for (x, o) in out.iter_mut().enumerate() {
            *o = self.apply(window, x).unwrap_or(0);
        }
    }
}

/// Which flank a DEDO kernel detects (seed Figure 13 (a)-(d)), in the thread frame
/// (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Flank {
    /// (a) left flank of the upper profile: rises to the right, faces up-left.
    UpperLeft = 0,
    /// (b) right flank of the upper profile: falls to the right, faces up-right.
    UpperRight = 1,
    /// (c) left flank of the lower profile: falls to the right, faces down-left.
    LowerLeft = 2,
    /// (d) right flank of the lower profile: rises to the right, faces down-right.
    LowerRight = 3,
}

impl Flank {
    /// The four flanks in Figure 13 order.
    pub const ALL: [Flank; 4] = [
        Flank::UpperLeft,
        Flank::UpperRight,
        Flank::LowerLeft,
        Flank::LowerRight,
    ];

    /// Direction of the outward (object-to-background) normal of this flank,
    /// millidegrees counter-clockwise from the thread axis, for a half flank angle
    /// `half_mdeg`.
    pub fn normal_angle_mdeg(self, half_mdeg: i64) -> i64 {
        match self {
            Flank::UpperLeft => 180_000i64.wrapping_sub(half_mdeg),
            Flank::UpperRight => half_mdeg,
            Flank::LowerLeft => 180_000i64.wrapping_add(half_mdeg),
            Flank::LowerRight => half_mdeg.wrapping_neg(),
        }
    }
}

/// Why a DEDO configuration was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DedoError {
    /// The included angle must lie strictly between 0 and 180 000 mdeg.
    IncludedAngle {
        /// The rejected value, millidegrees.
        mdeg: u32,
    },
    /// Thred1 must be in 1..=[`MAX_THRED_Q8`] (a zero Thred1 gives an empty kernel).
    Thred1 {
        /// The rejected value, 1/256 px.
        q8: u16,
    },
    /// Thred2 must be at most [`MAX_THRED_Q8`].
    Thred2 {
        /// The rejected value, 1/256 px.
        q8: u16,
    },
}

impl core::fmt::Display for DedoError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DedoError::IncludedAngle { mdeg } => {
                write!(f, "included angle {mdeg} mdeg not in (0, 180000)")
            }
            DedoError::Thred1 { q8 } => write!(f, "Thred1 {q8}/256 px not in 1..={MAX_THRED_Q8}"),
            DedoError::Thred2 { q8 } => write!(f, "Thred2 {q8}/256 px above {MAX_THRED_Q8}"),
        }
    }
}

/// Parameters of the four DEDO kernels (seed Eq. (8)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DedoParams {
    /// Nominal included flank angle, millidegrees (60 000 for ISO/UN/API threads).
    pub included_angle_mdeg: u32,
    /// Direction of the thread axis in the image, millidegrees counter-clockwise from
    /// the +x (column) axis with y up: 0 for a horizontal axis, 90 000 for vertical.
    pub axis_angle_mdeg: i32,
    /// Thred1, 1/256 px: cells farther than Thred1/2 from the edge line are 0.
    pub thred1_q8: u16,
    /// Thred2, 1/256 px: cells nearer the centre than Thred2 get weight +-2.
    pub thred2_q8: u16,
}

impl Default for DedoParams {
    /// The seed's values: 60 deg thread, horizontal axis, Thred1 = 2, Thred2 = sqrt 2.
    fn default() -> Self {
        DedoParams {
            included_angle_mdeg: 60_000,
            axis_angle_mdeg: 0,
            thred1_q8: DEFAULT_THRED1_Q8,
            thred2_q8: DEFAULT_THRED2_Q8,
        }
    }
}

/// The four 7x7 DEDO kernels, generated and validated once at configuration time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DedoBank {
    /// Kernels indexed by `Flank as usize` (Figure 13 order).
    pub kernels: [Kernel<DEDO_SIZE>; 4],
    /// The parameters they were generated from.
    pub params: DedoParams,
}

impl DedoBank {
    /// Validates `params` and generates the four kernels.
    pub fn new(params: DedoParams) -> Result<Self, DedoError> {
        if params.included_angle_mdeg == 0 || params.included_angle_mdeg >= 180_000 {
            return Err(DedoError::IncludedAngle {
                mdeg: params.included_angle_mdeg,
            });
        }
        if params.thred1_q8 == 0 || params.thred1_q8 > MAX_THRED_Q8 {
            return Err(DedoError::Thred1 {
                q8: params.thred1_q8,
            });
        }
        if params.thred2_q8 > MAX_THRED_Q8 {
            return Err(DedoError::Thred2 {
                q8: params.thred2_q8,
            });
        }
        let half = i64::from(params.included_angle_mdeg) / 2;
        let axis = i64::from(params.axis_angle_mdeg);
        let kernels = Flank::ALL.map(|f| {
            directional_kernel(
                f.normal_angle_mdeg(half) + axis,
                params.thred1_q8,
                params.thred2_q8,
            )
        });
        Ok(DedoBank { kernels, params })
    }

    /// The kernel of one flank.
    pub fn kernel(&self, flank: Flank) -> &Kernel<DEDO_SIZE> {
        match flank {
            Flank::UpperLeft => &self.kernels[0],
            Flank::UpperRight => &self.kernels[1],
            Flank::LowerLeft => &self.kernels[2],
            Flank::LowerRight => &self.kernels[3],
        }
    }
}

/// One Eq. (8) kernel for an edge whose outward (dark-to-bright) normal points at
/// `normal_mdeg` (counter-clockwise from +x, y up). See the module docs for the
/// reading of D1/D2 and the tie rule. Any inputs are accepted (no panic); Thred
/// values of 0 give an all-zero kernel / no double-weight cells.
pub fn directional_kernel(normal_mdeg: i64, thred1_q8: u16, thred2_q8: u16) -> Kernel<DEDO_SIZE> {
    let (s, c) = sin_cos_q30(normal_mdeg);
    let t1_q30 = i64::from(thred1_q8) << 22; // Q8 -> Q30
    let t2_sq_q16 = i64::from(thred2_q8) * i64::from(thred2_q8); // Q16
    let half = Kernel::<DEDO_SIZE>::HALF as i64;
    let mut w = [[0i8; DEDO_SIZE]; DEDO_SIZE];
    for (r, row) in w.iter_mut().enumerate() {
        let y = half - r as i64; // y up
        for (col, cell) in row.iter_mut().enumerate() {
            let x = col as i64 - half;
            // Signed distance to the edge line, Q30 px: n . p (|.| < 4.3 * 2^30).
            let d = c * x + s * y;
            // D1 + D2 = 2 |n . p|  (module docs), band edge counted as outside.
            let in_band = 2 * d.abs() < t1_q30 - TIE_EPS_Q30;
            let sign: i8 = if d > TIE_EPS_Q30 {
                1
            } else if d < -TIE_EPS_Q30 {
                -1
            } else {
                0
            };
            let near = (x * x + y * y) << 16 < t2_sq_q16;
            *cell = if !in_band {
                0
            } else if near {
                2 * sign
            } else {
                sign
            };
        }
    }
    Kernel::new(w)
}

/// The seed's Figure 14 (a): its "67.5 deg direction" 5x5 Sobel template, as printed.
///
/// Note: its first moment (`sum w p`) points at -36.9 deg (y up) and its measured
/// peak response is reported by the selectivity test; the seed does not say how the
/// template was derived.
pub const SOBEL5_67_5: Kernel<5> = Kernel::new([
    [0, 0, -1, 0, 0],
    [0, -2, -4, 2, 0],
    [0, -4, 0, 4, 0],
    [0, -2, 4, 2, 0],
    [0, 0, 1, 0, 0],
]);

/// The classic 3x3 Sobel x-derivative, embedded in a 5x5 kernel (bright to the right
/// gives a positive response).
pub const SOBEL5_0: Kernel<5> = Kernel::new([
    [0, 0, 0, 0, 0],
    [0, -1, 0, 1, 0],
    [0, -2, 0, 2, 0],
    [0, -1, 0, 1, 0],
    [0, 0, 0, 0, 0],
]);

/// The classic 3x3 diagonal Sobel (compass) template embedded in 5x5.
pub const SOBEL5_45: Kernel<5> = Kernel::new([
    [0, 0, 0, 0, 0],
    [0, 0, 1, 2, 0],
    [0, -1, 0, 1, 0],
    [0, -2, -1, 0, 0],
    [0, 0, 0, 0, 0],
]);

/// The seed's comparison operator: the eight-direction Sobel templates, directions
/// 0, 22.5, ..., 157.5 deg (index `k` is `k * 22.5` deg).
///
/// 67.5 deg is the seed's Figure 14 (a) as printed ([`SOBEL5_67_5`]); 112.5 deg is its
/// left-right mirror (Figure 14 (b), whose numbers the seed's text does not print);
/// 22.5 and 157.5 are the transposes of those two; 0, 45, 90 and 135 deg are the
/// classic 3x3 Sobel and compass templates embedded in 5x5. Only 67.5 and 112.5 are
/// from the seed; the others complete the set for tests.
pub fn sobel8() -> [Kernel<5>; 8] {
    let k67 = SOBEL5_67_5;
    let k112 = k67.flip_lr();
    [
        SOBEL5_0,
        k67.transpose(),
        SOBEL5_45,
        k67,
        SOBEL5_0.transpose(),
        k112,
        SOBEL5_45.flip_lr(),
        k112.transpose(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Standard normal CDF (Abramowitz-Stegun 7.1.26 erf, |error| < 1.5e-7).
    fn phi(z: f64) -> f64 {
        let x = z / core::f64::consts::SQRT_2;
        let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
        let y = 1.0
            - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736)
                * t
                + 0.254_829_592)
                * t
                * (-x * x).exp();
        let erf = if x >= 0.0 { y } else { -y };
        0.5 * (1.0 + erf)
    }

    const DARK: f64 = 20.0;
    const BRIGHT: f64 = 220.0;

    /// An N x N window of a straight blurred step edge: bright on the side its normal
    /// (angle `normal_deg`, y up) points to, the edge at signed offset `s` px from the
    /// centre, Gaussian blur `sigma` px, point-sampled at pixel centres, rounded to u8.
    fn render<const N: usize>(normal_deg: f64, s: f64, sigma: f64) -> [[u8; N]; N] {
        let (ny, nx) = normal_deg.to_radians().sin_cos();
        let h = (N / 2) as f64;
        let mut img = [[0u8; N]; N];
        for (r, row) in img.iter_mut().enumerate() {
            for (c, px) in row.iter_mut().enumerate() {
                let (x, y) = (c as f64 - h, h - r as f64);
                let d = nx * x + ny * y - s;
                *px = (DARK + (BRIGHT - DARK) * phi(d / sigma)).round() as u8;
            }
        }
        img
    }

    /// Largest response over edge offsets in [-1.5, 1.5] px (a tilted edge may peak
    /// off-centre; take each kernel's best case).
    fn response<const N: usize>(k: &Kernel<N>, normal_deg: f64, sigma: f64) -> i32 {
        let mut best = i32::MIN;
        for i in -30..=30 {
            let img = render::<N>(normal_deg, i as f64 * 0.05, sigma);
            let rows: [&[u8]; N] = core::array::from_fn(|r| &img[r][..]);
            best = best.max(k.apply(&rows, N / 2).unwrap());
        }
        best
    }

    /// Angle (deg, 0.25 deg steps) of the largest response.
    fn peak_angle<const N: usize>(k: &Kernel<N>, sigma: f64) -> f64 {
        let mut best = (i32::MIN, 0.0);
        for i in 0..1440 {
            let a = i as f64 * 0.25;
            let r = response(k, a, sigma);
            if r > best.0 {
                best = (r, a);
            }
        }
        best.1
    }

    fn show<const N: usize>(name: &str, k: &Kernel<N>) {
        println!("{name}:");
        for row in &k.weights {
            println!("  {row:3?}");
        }
    }

    fn ul60() -> Kernel<DEDO_SIZE> {
        *DedoBank::new(DedoParams::default())
            .unwrap()
            .kernel(Flank::UpperLeft)
    }

    #[test]
    fn figure12c_structure_60deg() {
        let k = ul60();
        show("DEDO upper-left, 60 deg, Thred1 2, Thred2 sqrt2", &k);
        assert_eq!(k.sum(), 0);
        let h = DEDO_SIZE as i64 / 2;
        let b = 30f64.to_radians();
        let (nx, ny) = (-b.cos(), b.sin()); // outward normal of the upper-left flank
        let mut support = 0;
        for r in 0..DEDO_SIZE {
            for c in 0..DEDO_SIZE {
                let w = k.weights[r][c];
                // antisymmetry w(-p) = -w(p)
                assert_eq!(w, -k.weights[DEDO_SIZE - 1 - r][DEDO_SIZE - 1 - c]);
                let (x, y) = ((c as i64 - h) as f64, (h - r as i64) as f64);
                let d = nx * x + ny * y;
                let in_band = 2.0 * d.abs() < 2.0 - 1e-9;
                let rr = (x * x + y * y).sqrt();
                let want = if !in_band || d.abs() < 1e-9 {
                    0
                } else {
                    let m = if rr < 2f64.sqrt() - 1e-9 { 2 } else { 1 };
                    m * d.signum() as i8
                };
                assert_eq!(w, want, "cell r={r} c={c} (x={x}, y={y}, d={d:.3})");
                if w != 0 {
                    support += 1;
                    // support within D1 + D2 < Thred1
                    assert!(2.0 * d.abs() < 2.0);
                }
            }
        }
        // The band through a 7x7 square at 60 deg: 7 cells per row would be a
        // horizontal band; the 60 deg band holds 2 cells per row off the line.
        assert!(support >= 10, "support {support}");
        // Positive weights on the bright (up-left) side: the top-left corner region.
        // (row 0, col 4) is (x 1, y 3): n.p = 0.63 > 0, bright side.
        assert_eq!(k.weights[0][4], 1);
        assert_eq!(k.weights[6][2], -1);
        // (x 0, y 2) lies exactly on the band edge (n.p = 1 = Thred1/2): excluded.
        assert_eq!(k.weights[1][3], 0);
        // Double weights only at the 4-neighbours of the centre.
        for r in 0..DEDO_SIZE {
            for c in 0..DEDO_SIZE {
                let near = (r as i64 - h).pow(2) + (c as i64 - h).pow(2) < 2;
                assert!(k.weights[r][c].abs() < 2 || near);
            }
        }
    }

    #[test]
    fn figure13_flip_relations() {
        for &(alpha, axis) in &[
            (60_000u32, 0i32),
            (55_000, 0),
            (29_000, 0),
            (60_000, 90_000),
        ] {
            let bank = DedoBank::new(DedoParams {
                included_angle_mdeg: alpha,
                axis_angle_mdeg: axis,
                ..DedoParams::default()
            })
            .unwrap();
            let ul = *bank.kernel(Flank::UpperLeft);
            let ur = *bank.kernel(Flank::UpperRight);
            let ll = *bank.kernel(Flank::LowerLeft);
            let lr = *bank.kernel(Flank::LowerRight);
            if axis == 0 {
                assert_eq!(ur, ul.flip_lr(), "alpha {alpha}");
                assert_eq!(ll, ul.flip_ud(), "alpha {alpha}");
            } else {
                // vertical axis: the thread frame's "left-right" is the image's up-down
                assert_eq!(ur, ul.flip_ud(), "alpha {alpha}");
                assert_eq!(ll, ul.flip_lr(), "alpha {alpha}");
            }
            assert_eq!(lr, ul.flip_lr().flip_ud());
            assert_eq!(lr, ul.negated());
            for k in &bank.kernels {
                assert_eq!(k.sum(), 0);
            }
        }
    }

    #[test]
    fn config_is_validated() {
        let p = DedoParams::default();
        assert!(
            DedoBank::new(DedoParams {
                included_angle_mdeg: 0,
                ..p
            })
            .is_err()
        );
        assert!(
            DedoBank::new(DedoParams {
                included_angle_mdeg: 180_000,
                ..p
            })
            .is_err()
        );
        assert!(DedoBank::new(DedoParams { thred1_q8: 0, ..p }).is_err());
        assert!(
            DedoBank::new(DedoParams {
                thred2_q8: u16::MAX,
                ..p
            })
            .is_err()
        );
        // A generated kernel for any angle and threshold never panics and is antisymmetric.
        for a in (-720_000i64..720_000).step_by(7_919) {
            for &t1 in &[1u16, 256, 512, 900, MAX_THRED_Q8] {
                let k = directional_kernel(a, t1, 362);
                assert_eq!(k.sum(), 0);
                assert_eq!(k, k.flip_lr().flip_ud().negated());
            }
        }
    }

    #[test]
    fn apply_bounds_and_value() {
        let k = ul60();
        let img = render::<7>(150.0, 0.0, 0.7);
        let rows: [&[u8]; 7] = core::array::from_fn(|r| &img[r][..]);
        assert!(k.apply(&rows, 3).unwrap() > 0);
        assert_eq!(k.apply(&rows, 2), None);
        assert_eq!(k.apply(&rows, 4), None);
        assert_eq!(k.apply(&rows, usize::MAX), None);
        // polarity: the opposite transition gives a negative response
        let img2 = render::<7>(330.0, 0.0, 0.7);
        let rows2: [&[u8]; 7] = core::array::from_fn(|r| &img2[r][..]);
        assert!(k.apply(&rows2, 3).unwrap() < 0);
        let mut out = [7i32; 9];
        k.apply_row(&rows, &mut out);
        assert_eq!(out[0], 0);
        assert_eq!(out[3], k.apply(&rows, 3).unwrap());
        assert_eq!(out[8], 0);
    }

    #[test]
    fn figure14_sobel_reproduced() {
        let s = sobel8();
        assert_eq!(
            s[3].weights,
            [
                [0, 0, -1, 0, 0],
                [0, -2, -4, 2, 0],
                [0, -4, 0, 4, 0],
                [0, -2, 4, 2, 0],
                [0, 0, 1, 0, 0],
            ]
        );
        assert_eq!(s[5], s[3].flip_lr());
        for k in &s {
            assert_eq!(k.sum(), 0);
            assert_eq!(*k, k.flip_lr().flip_ud().negated());
        }
    }

    /// The literal reading of Figure 12b (P1, P2 on the edge line, D1/D2 measured
    /// along it) that the module docs reject: with P1, P2 where the line leaves the
    /// kernel the kernel is empty; with P1 = P2 = centre it is a strip across the
    /// edge, and far less selective than our band reading.
    #[test]
    fn literal_reading_is_rejected_for_a_reason() {
        let b = 30f64.to_radians();
        let (nx, ny) = (-b.cos(), b.sin()); // normal of the upper-left flank
        let (tx, ty) = (ny, -nx); // along the edge line
        let mut strip = [[0i8; 7]; 7];
        let mut empty = true;
        for (r, row) in strip.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                let (x, y) = (c as f64 - 3.0, 3.0 - r as f64);
                let t = tx * x + ty * y;
                let d = nx * x + ny * y;
                // P1, P2 at +-3.46 px (where a 60 deg line leaves the 7x7 square)
                if (t - 3.46).abs() + (t + 3.46).abs() < 2.0 {
                    empty = false;
                }
                if 2.0 * t.abs() < 2.0 - 1e-9 && d.abs() > 1e-9 {
                    let m = if (x * x + y * y).sqrt() < 2f64.sqrt() - 1e-9 {
                        2
                    } else {
                        1
                    };
                    *cell = m * d.signum() as i8;
                }
            }
        }
        assert!(empty);
        let strip = Kernel::new(strip);
        let band = ul60();
        show("literal reading, P1 = P2 = centre", &strip);
        let (s0, b0) = (response(&strip, 150.0, 0.7), response(&band, 150.0, 0.7));
        for d in [15.0, 30.0, 45.0] {
            let sr = response(&strip, 150.0 + d, 0.7).max(response(&strip, 150.0 - d, 0.7)) as f64
                / s0 as f64;
            let br = response(&band, 150.0 + d, 0.7).max(response(&band, 150.0 - d, 0.7)) as f64
                / b0 as f64;
            println!("  {d} deg: literal strip {sr:.3}, band (ours) {br:.3}");
            assert!(br < sr);
        }
    }

    /// Angular selectivity: DEDO vs the seed's 67.5 / 112.5 deg Sobel templates.
    /// Each kernel is probed at its own peak direction and at +-15/30/45 deg from it;
    /// the ratio response(peak + d) / response(peak) is printed; DEDO must fall off
    /// faster at every d, for a blurred (sigma 0.7 px) and a near-binary edge.
    #[test]
    fn angular_selectivity_vs_sobel() {
        let bank = DedoBank::new(DedoParams::default()).unwrap();
        let sob = sobel8();
        let offsets = [15.0, 30.0, 45.0];
        for &sigma in &[0.7f64, 0.25] {
            let mut dedo_worst = [0.0f64; 3]; // largest (least selective) ratio
            for f in Flank::ALL {
                let k = bank.kernel(f);
                let design = (f.normal_angle_mdeg(30_000) as f64 / 1000.0).rem_euclid(360.0);
                let r0 = response(k, design, sigma);
                let peak = peak_angle(k, sigma);
                let mut dd = (peak - design).abs();
                dd = dd.min(360.0 - dd);
                println!(
                    "sigma {sigma}: DEDO {f:?} design normal {design} deg, peak at {peak} deg, R0 {r0}"
                );
                assert!(dd <= 3.0, "DEDO {f:?}: peak {peak} vs design {design}");
                for (i, &d) in offsets.iter().enumerate() {
                    let rp = response(k, design + d, sigma);
                    let rm = response(k, design - d, sigma);
                    println!(
                        "    +{d}: {rp} ({:.3})  -{d}: {rm} ({:.3})",
                        rp as f64 / r0 as f64,
                        rm as f64 / r0 as f64
                    );
                    assert!(rp < r0 && rm < r0, "{f:?} not largest at its angle");
                    dedo_worst[i] = dedo_worst[i].max(rp.max(rm) as f64 / r0 as f64);
                }
                // falls off monotonically
                for w in offsets.windows(2) {
                    assert!(response(k, design + w[1], sigma) < response(k, design + w[0], sigma));
                    assert!(response(k, design - w[1], sigma) < response(k, design - w[0], sigma));
                }
            }
            for (name, k) in [("Sobel 67.5 (Fig. 14a)", &sob[3]), ("Sobel 112.5", &sob[5])] {
                let peak = peak_angle(k, sigma);
                let r0 = response(k, peak, sigma);
                println!("sigma {sigma}: {name} peak normal at {peak} deg, R0 {r0}");
                for (i, &d) in offsets.iter().enumerate() {
                    let rp = response(k, peak + d, sigma);
                    let rm = response(k, peak - d, sigma);
                    let best = rp.min(rm) as f64 / r0 as f64; // Sobel's most selective side
                    println!(
                        "    +{d}: {rp} ({:.3})  -{d}: {rm} ({:.3})   DEDO worst {:.3}",
                        rp as f64 / r0 as f64,
                        rm as f64 / r0 as f64,
                        dedo_worst[i]
                    );
                    assert!(
                        dedo_worst[i] < best,
                        "{name} at {d} deg: DEDO ratio {} not below Sobel {}",
                        dedo_worst[i],
                        best
                    );
                }
            }
        }
    }
}
