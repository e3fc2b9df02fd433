//! How close the device's stripe centres come to the best any extractor can do under
//! the simulator's speckle: the Cramér-Rao lower bound (CRLB) of a stripe's row, and
//! the device's own extractor measured on the same model.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example stripe_crlb -- [speckle] [columns] [trials]
//! ```
//!
//! # The model
//!
//! The renderer's image formation (`threadcam_hil_sim::internal`, module doc "Image
//! formation"; `render.rs` `form_image`) on a straight stripe along the rows, `K`
//! columns by `W` rows:
//!
//! ```text
//! g(x, j) = b + A G(j - y0) (1 + c s(x, j)) + n(x, j)
//! G(d) = exp(-d² / 2σ²), σ = hypot(stripe, blur)
//! s: unit-variance white noise box-filtered over (2 r + 1)² px, r = 1 (the renderer's
//!    speckle grain), so corr(s) = (3 - |dx|)(3 - |dj|) / 9 within 2 px
//! n: white, variance noise²
//! ```
//!
//! The renderer's speckle is Gaussian (clipped at `1 + c s >= 0`, five standard
//! deviations away at c = 0.2), so before the renderer rounds to u8 and clips at 255,
//! `g` is Gaussian with mean `μ(θ)` and covariance `C(θ) = c² (A G)(A G)ᵀ ∘ Σ_s +
//! σ_n² I`, and the Fisher information of `θ = (y0, A, b)` is exactly
//!
//! ```text
//! F_ij = μ_iᵀ C⁻¹ μ_j + ½ tr(C⁻¹ C_i C⁻¹ C_j)
//! ```
//!
//! (the second term: the speckle's variance follows the stripe, so where the noise is
//! also tells where the stripe is). Rounding and clipping are functions of these
//! values, so they can only lose information: `sqrt([F⁻¹]_00)` of the unrounded,
//! unclipped model bounds the standard deviation of any unbiased estimate of `y0`
//! from the renderer's pixels too (a bound that is not tight where the peak
//! saturates: at c = 0.2 about a tenth of the core pixels read 255). Averaged here
//! over sub-pixel phases. Across the stripe the bound is for one row `y0` common to `K` columns, so
//! it accounts for neighbouring columns sharing a speckle grain.
//!
//! # What is compared
//!
//! - the firmware's `StripeStage` (default `StripeParams`: threshold 40, weights
//!   `(g - threshold)²`), on the same patches, bit for bit what the device reports;
//! - a per-column log-parabola fit (`ln(g - b)` is a parabola in `j` for a Gaussian
//!   stripe, so its vertex is exact without noise) at three thresholds: an idea for the
//!   device's rule, not used by the pipeline.
//!
//! The tooth height and taper of a frame are linear in the points' errors (the form
//! fit is least squares), so the ratio bound / device for `K` columns scales a
//! frame's measured error to the least any extractor could reach on that frame.
use nalgebra::{Cholesky, DMatrix, DVector};
use threadcam_firmware::vision::stripe::StripeStage;
use threadcam_protocol::Roi;
use threadcam_protocol::config::StripeParams;

/// The renderer's defaults (`InternalScene::default`).
const PEAK: f64 = 200.0;
const BACKGROUND: f64 = 6.0;
const NOISE: f64 = 2.0;
const STRIPE_PX: f64 = 1.2;
const BLUR_PX: f64 = 0.8;
/// The speckle grain (box radius, px), as the renderer's default.
const GRAIN: usize = 1;
/// Rows of the patch; the stripe's centre near the middle.
const ROWS: usize = 17;
const CENTRE_ROW: f64 = 8.0;
/// The firmware stage's width (columns per patch at most).
const MAX_COLUMNS: usize = 64;

/// Correlation of the box-filtered field at lag `d` (px) along one axis.
fn box_corr(d: usize) -> f64 {
    let n = 2 * GRAIN + 1;
    if d >= n {
        0.0
    } else {
        (n - d) as f64 / n as f64
    }
}

/// The CRLB of `y0` (px) for a stripe centred at `y0` over `k` columns.
fn crlb_px(c: f64, sigma: f64, k: usize, y0: f64) -> f64 {
    let n = k * ROWS;
    let at = |i: usize| (i / ROWS, i % ROWS);
    let g = DVector::from_fn(n, |i, _| {
        let d = at(i).1 as f64 - y0;
        (-d * d / (2.0 * sigma * sigma)).exp()
    });
    let dg = DVector::from_fn(n, |i, _| g[i] * (at(i).1 as f64 - y0) / (sigma * sigma));
    let corr = DMatrix::from_fn(n, n, |i, j| {
        let ((xi, ji), (xj, jj)) = (at(i), at(j));
        box_corr(xi.abs_diff(xj)) * box_corr(ji.abs_diff(jj))
    });
    let var_n = NOISE * NOISE;
    let c2 = c * c * PEAK * PEAK;
    let cov = DMatrix::from_fn(n, n, |i, j| {
        c2 * g[i] * g[j] * corr[(i, j)] + if i == j { var_n } else { 0.0 }
    });
    // Derivatives of the mean and the covariance by (y0, A, b).
    let mu = [dg.scale(PEAK), g.clone(), DVector::from_element(n, 1.0)];
    let d_cov = [
        DMatrix::from_fn(n, n, |i, j| {
            c2 * (dg[i] * g[j] + g[i] * dg[j]) * corr[(i, j)]
        }),
        DMatrix::from_fn(n, n, |i, j| 2.0 * c * c * PEAK * g[i] * g[j] * corr[(i, j)]),
    ];
    let chol = Cholesky::new(cov).expect("a covariance with white noise is positive definite");
    let ci_mu: Vec<DVector<f64>> = mu.iter().map(|m| chol.solve(m)).collect();
    let ci_dc: Vec<DMatrix<f64>> = d_cov.iter().map(|m| chol.solve(m)).collect();
    let mut f = nalgebra::Matrix3::<f64>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            f[(i, j)] = mu[i].dot(&ci_mu[j]);
            if i < 2 && j < 2 {
                // tr(M_i M_j) = sum_kl M_i[k,l] M_j[l,k].
                f[(i, j)] += 0.5 * ci_dc[i].component_mul(&ci_dc[j].transpose()).sum();
            }
        }
    }
    let inv = f.try_inverse().expect("y0, A and b are identifiable");
    inv[(0, 0)].sqrt()
}

/// A reproducible standard normal stream (splitmix64 and Box-Muller).
struct Normal(u64);

impl Normal {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn sample(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// One patch (`k` columns, row-major), as the renderer forms it.
fn patch(rng: &mut Normal, c: f64, sigma: f64, k: usize, y0: f64) -> Vec<u8> {
    let (wp, hp) = (k + 2 * GRAIN, ROWS + 2 * GRAIN);
    let white: Vec<f64> = (0..wp * hp).map(|_| rng.sample()).collect();
    let n = (2 * GRAIN + 1) as f64;
    let mut out = vec![0u8; k * ROWS];
    for j in 0..ROWS {
        for x in 0..k {
            let mut s = 0.0;
            for dj in 0..=2 * GRAIN {
                for dx in 0..=2 * GRAIN {
                    s += white[(j + dj) * wp + x + dx];
                }
            }
            s /= n;
            let d = j as f64 - y0;
            let lit = PEAK * (-d * d / (2.0 * sigma * sigma)).exp() * (1.0 + c * s).max(0.0);
            let v = BACKGROUND + lit + NOISE * rng.sample();
            out[j * k + x] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

/// The device's rows per column of a patch (`None` where it found no point).
fn device_rows(img: &[u8], k: usize) -> Vec<Option<f64>> {
    let mut st: Box<StripeStage<MAX_COLUMNS>> = Box::default();
    let roi = Roi {
        x: 0,
        y: 0,
        width: k as u16,
        height: ROWS as u16,
    };
    st.begin(&StripeParams::default(), roi)
        .expect("the patch fits the stage");
    for (y, row) in img.chunks(k).enumerate() {
        st.push_row(y as u16, row);
    }
    st.finish();
    let mut rows = vec![None; k];
    for p in st.points() {
        rows[usize::from(p.x)] = Some(f64::from(p.y_q8) / 256.0);
    }
    rows
}

/// Per column: the vertex of a least-squares parabola through `ln(g - b)` over the
/// run above `threshold` around the column's brightest pixel.
fn log_parabola_rows(img: &[u8], k: usize, threshold: u8) -> Vec<Option<f64>> {
    (0..k)
        .map(|x| {
            let col: Vec<u8> = (0..ROWS).map(|j| img[j * k + x]).collect();
            let top = (0..ROWS).max_by_key(|&j| col[j])?;
            let (mut lo, mut hi) = (top, top);
            while lo > 0 && col[lo - 1] > threshold {
                lo -= 1;
            }
            while hi + 1 < ROWS && col[hi + 1] > threshold {
                hi += 1;
            }
            if hi - lo < 2 || lo == 0 || hi + 1 == ROWS {
                return None;
            }
            let mut a = nalgebra::Matrix3::<f64>::zeros();
            let mut r = nalgebra::Vector3::<f64>::zeros();
            for (t, &g) in col[lo..=hi].iter().enumerate() {
                let t = t as f64;
                let v = (f64::from(g) - BACKGROUND).max(1.0).ln();
                let row = nalgebra::Vector3::new(1.0, t, t * t);
                a += row * row.transpose();
                r += row * v;
            }
            let b = a.lu().solve(&r)?;
            (b[2] < 0.0).then(|| lo as f64 - b[1] / (2.0 * b[2]))
        })
        .collect()
}

/// One estimator's errors over the trials that gave a point in every column (the
/// count is the table's `trials`; leaving the others out flatters an estimator that
/// fails often): one column's, and the mean over the columns.
struct Scatter {
    one: Vec<f64>,
    mean: Vec<f64>,
}

impl Scatter {
    fn add(&mut self, rows: &[Option<f64>], y0: f64) {
        let Some(rows) = rows.iter().copied().collect::<Option<Vec<f64>>>() else {
            return;
        };
        self.one.push(rows[0] - y0);
        self.mean
            .push(rows.iter().sum::<f64>() / rows.len() as f64 - y0);
    }
    fn sd(v: &[f64]) -> f64 {
        let n = v.len().max(1) as f64;
        let m = v.iter().sum::<f64>() / n;
        (v.iter().map(|e| (e - m) * (e - m)).sum::<f64>() / n).sqrt()
    }
    /// 1.4826 x the median absolute deviation: the sd of a normal sample, blind to a
    /// heavy tail (a log-parabola through a flat run can put its vertex far off).
    fn robust_sd(v: &[f64]) -> f64 {
        let med = |mut u: Vec<f64>| {
            u.sort_by(f64::total_cmp);
            u.get(u.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let m = med(v.to_vec());
        1.4826 * med(v.iter().map(|e| (e - m).abs()).collect())
    }
}

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let c = args.first().copied().unwrap_or(0.2);
    let k = (args.get(1).copied().unwrap_or(40.0) as usize).clamp(1, MAX_COLUMNS);
    let trials = args.get(2).copied().unwrap_or(2000.0) as usize;
    let sigma = STRIPE_PX.hypot(BLUR_PX);
    println!(
        "speckle {c}, stripe sigma {sigma:.3} px (stripe {STRIPE_PX}, blur {BLUR_PX}), peak {PEAK}, \
         background {BACKGROUND}, noise {NOISE}, grain radius {GRAIN} px; {k} columns, {trials} trials"
    );
    let phases = [0.0, 0.125, 0.25, 0.375, 0.5];
    let bound = |cols: usize| {
        let v: f64 = phases
            .iter()
            .map(|p| crlb_px(c, sigma, cols, CENTRE_ROW + p).powi(2))
            .sum::<f64>()
            / phases.len() as f64;
        v.sqrt()
    };
    let (b1, bk) = (bound(1), bound(k));
    let names = [
        "device (threshold 40, (g - T)^2)",
        "log-parabola, threshold 40",
        "log-parabola, threshold 30",
        "log-parabola, threshold 20",
    ];
    let mut sc: Vec<Scatter> = names
        .iter()
        .map(|_| Scatter {
            one: Vec::new(),
            mean: Vec::new(),
        })
        .collect();
    let mut rng = Normal(0x7468_7265_6164);
    for _ in 0..trials {
        let y0 = CENTRE_ROW + rng.uniform() - 0.5;
        let img = patch(&mut rng, c, sigma, k, y0);
        sc[0].add(&device_rows(&img, k), y0);
        sc[1].add(&log_parabola_rows(&img, k, 40), y0);
        sc[2].add(&log_parabola_rows(&img, k, 30), y0);
        sc[3].add(&log_parabola_rows(&img, k, 20), y0);
    }
    println!(
        "| estimator | one column sd (px) | mean of {k} columns: sd / robust sd (px) | bound / sd | trials |"
    );
    println!("|---|---|---|---|---|");
    println!("| Cramér-Rao bound | {b1:.4} | {bk:.4} | 1 | - |");
    for (name, s) in names.iter().zip(&sc) {
        let (one, mean) = (Scatter::sd(&s.one), Scatter::sd(&s.mean));
        println!(
            "| {name} | {one:.4} | {mean:.4} / {:.4} | {:.2} | {} |",
            Scatter::robust_sd(&s.mean),
            bk / mean,
            s.mean.len()
        );
    }
}
