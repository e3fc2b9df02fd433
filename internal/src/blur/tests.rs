use super::*;

/// Points of the ridge of a ring blurred by sigma, as the closed form puts them;
/// the correction gives the ring back.
#[test]
fn ridge_points_of_a_blurred_ring_go_back_to_the_ring() {
    for &(r, sigma) in &[(30.0, 1.0), (37.0, 1.5), (12.0, 0.6)] {
        let shifted = r - ring_shift_px(r, sigma);
        let pts: Vec<(f64, f64)> = (0..720)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 720.0 * (r / 30.0).min(1.0);
                (100.0 + shifted * t.cos(), 90.0 + shifted * t.sin())
            })
            .collect();
        let o = Optics {
            sigma_px: sigma,
            sheet_mm: 0.0,
            smooth_px: 0.0,
        };
        let (out, c) = correct(&pts, &o, CentreKind::Ridge, &|_| None);
        assert!(c.corrected > 600, "{c:?}");
        for q in &out[10..600] {
            let rr = (q.0 - 100.0).hypot(q.1 - 90.0);
            // The shift evaluated at the measured radius instead of the true:
            // second order, below 1e-3 px here.
            assert!((rr - r).abs() < 1e-3, "R {r} sigma {sigma}: {rr}");
        }
    }
}

/// Column centroids of a blurred parabola sit `c sigma^2` above it; corrected,
/// they are on it. A straight line is left alone.
#[test]
fn column_centroids_of_a_parabola_are_corrected() {
    let (c0, sigma) = (0.02, 1.2);
    let pts: Vec<(f64, f64)> = (-30..=30)
        .map(|x| {
            let x = f64::from(x);
            (x + 500.0, 40.0 + 0.3 * x + c0 * x * x + c0 * sigma * sigma)
        })
        .collect();
    let o = Optics {
        sigma_px: sigma,
        sheet_mm: 0.0,
        smooth_px: 0.0,
    };
    let (out, _) = correct(&pts, &o, CentreKind::Column, &|_| None);
    // Where the neighbours within WINDOW_PX are enough (the slope below 0.7).
    for q in &out[20..41] {
        let x = q.0 - 500.0;
        let want = 40.0 + 0.3 * x + c0 * x * x;
        assert!((q.1 - want).abs() < 1e-9, "{x}: {} vs {want}", q.1);
    }
    let line: Vec<(f64, f64)> = (0..40)
        .map(|x| (f64::from(x), 0.5 * f64::from(x)))
        .collect();
    let sheet = Optics {
        sheet_mm: 0.07,
        smooth_px: 2.0,
        ..o
    };
    for kind in [CentreKind::Column, CentreKind::Ridge] {
        let (out, _) = correct(&line, &sheet, kind, &|_| Some([3.0, 15.0]));
        for (a, b) in out.iter().zip(&line) {
            assert!((a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9);
        }
    }
}

/// The forward model without a sheet or smoothing is the ring's closed form
/// (to the series' order), and a sheet across the stripe moves it further.
#[test]
fn forward_model_reduces_to_the_ring() {
    for &(r, sigma) in &[(30.0, 1.0), (37.0, 1.5), (12.0, 0.6)] {
        let f = forward_ridge_offset(1.0 / r, [0.0, 0.0], sigma, 0.0);
        let want = ring_shift_px(r, sigma);
        assert!(
            (f - want).abs() < 2e-3 * want.max(0.01),
            "R {r}: {f} vs {want}"
        );
    }
    let thin = forward_ridge_offset(1.0 / 30.0, [0.0, 0.0], 1.0, 2.0);
    let sheared = forward_ridge_offset(1.0 / 30.0, [1.0, 1.0], 1.0, 2.0);
    assert!(sheared > thin + 0.005, "{sheared} vs {thin}");
}

/// A dense thin ring (samples 0.02 px apart, unit power per px) centred at the
/// origin, with the band `a` (px) at every sample.
fn ring_band(r: f64, a: impl Fn(f64) -> [f64; 2]) -> Vec<BandPoint> {
    let n = (std::f64::consts::TAU * r / 0.02) as usize;
    (0..n)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / n as f64;
            BandPoint {
                c: [r * t.cos(), r * t.sin()],
                a: a(t),
                w: std::f64::consts::TAU * r / n as f64,
            }
        })
        .collect()
}

/// The forward model's ridge of a thin ring, no smoothing, against the closed
/// form (the series, exact to O(sigma^6 / R^5)): the model is the optics.
#[test]
fn band_ridge_of_a_thin_ring_is_the_closed_form() {
    for &(r, sigma) in &[(6.0, 1.0), (12.0, 1.5), (30.0, 0.6)] {
        let ring = ring_band(r, |_| [0.0, 0.0]);
        let p = [r * 0.3f64.cos(), r * 0.3f64.sin()];
        let n = [-0.3f64.cos(), -0.3f64.sin()];
        let d = band_ridge_offset(&ring, p, n, sigma, 0.0).unwrap();
        let want = ring_shift_px(r, sigma);
        assert!(
            (d - want).abs() < 1e-3,
            "R {r} sigma {sigma}: {d} vs {want}"
        );
    }
}

/// Steger's read ([`steger_read`]) of a straight Gaussian line from a pixel `t0` off
/// its ridge is one Newton step on the profile of variance `S^2 = sigma^2 +
/// smooth^2`: it lands at `-t0^3 / (S^2 - t0^2)` (not on the ridge), whatever the
/// line's direction.
#[test]
fn steger_read_of_a_straight_line_is_one_newton_step() {
    let (sigma, smooth) = (1.0, 1.4);
    let s2 = sigma * sigma + smooth * smooth;
    for &(ang, t0) in &[(0.0f64, 0.4f64), (0.7, -0.3), (2.0, 0.45)] {
        let (dir, nrm) = ([ang.cos(), ang.sin()], [-ang.sin(), ang.cos()]);
        let line: Vec<BandPoint> = (-1000..=1000)
            .map(|k| {
                let t = k as f64 * 0.02;
                BandPoint {
                    c: [t * dir[0], t * dir[1]],
                    a: [0.0, 0.0],
                    w: 0.02,
                }
            })
            .collect();
        let pix = [t0 * nrm[0], t0 * nrm[1]];
        let r = steger_read(&line, pix, sigma, smooth).unwrap();
        let got = r[0] * nrm[0] + r[1] * nrm[1];
        let want = -t0.powi(3) / (s2 - t0 * t0);
        assert!((got - want).abs() < 1e-6, "{ang} {t0}: {got} vs {want}");
        assert!((r[0] * dir[0] + r[1] * dir[1]).abs() < 1e-6);
    }
}

/// Stripe centres of a curve whose curvature jumps (a half ring of 6 px between two
/// straight runs), lit by a sheared band and with its power varying along it, found
/// as Steger's Normal mode finds them (from each pixel near the curve, [`steger_read`],
/// kept where the centre lies in its pixel), go back to the curve under
/// [`correct_forward`] (given the cross-profile integrals the pipeline measures) to
/// a tenth of the raw mean error, where the local rule leaves most of it (the sheared
/// band's shift where the power varies is not local curvature).
#[test]
fn forward_correction_takes_ridge_points_back_to_a_stadium() {
    let (r, sigma, smooth, half) = (6.0, 1.0, 1.4, 6.0);
    let sa = [0.9, 0.8];
    // Arc length s along the curve: straight y = -r (x from -20 to 0), the half
    // ring on the right, straight y = +r back.
    let power = |s: f64| 1.0 + 0.4 * (s / 4.0).sin();
    let at = |s: f64| -> ([f64; 2], [f64; 2]) {
        let arc = std::f64::consts::PI * r;
        if s < 20.0 {
            ([s - 20.0, -r], [0.0, 1.0])
        } else if s < 20.0 + arc {
            let t = (s - 20.0) / r - std::f64::consts::FRAC_PI_2;
            ([r * t.cos(), r * t.sin()], [-t.cos(), -t.sin()])
        } else {
            ([-(s - 20.0 - arc), r], [0.0, -1.0])
        }
    };
    // Signed distance from the curve (+ outwards) and the outward normal there.
    let off = |p: [f64; 2]| -> (f64, [f64; 2]) {
        if p[0] <= 0.0 {
            (p[1].abs() - r, [0.0, p[1].signum()])
        } else {
            let h = p[0].hypot(p[1]);
            (h - r, [p[0] / h, p[1] / h])
        }
    };
    let total = 40.0 + std::f64::consts::PI * r;
    let step = 0.02;
    let dense: Vec<BandPoint> = (0..(total / step) as usize)
        .map(|k| {
            let s = (k as f64 + 0.5) * step;
            BandPoint {
                c: at(s).0,
                a: sa,
                w: power(s) * step,
            }
        })
        .collect();
    // "Measured" centres: Steger's read from every pixel within 1 px of the curve
    // (the candidates a threshold keeps), kept when it lies in its pixel.
    let mut px = vec![];
    let mut density = vec![];
    for y in -9..=9 {
        for x in -21..=9 {
            let pix = [f64::from(x), f64::from(y)];
            if off(pix).0.abs() > 1.0 {
                continue;
            }
            let Some(m) = steger_read(&dense, pix, sigma, smooth) else {
                continue;
            };
            if (m[0] - pix[0]).abs() > 0.5 || (m[1] - pix[1]).abs() > 0.5 {
                continue;
            }
            px.push((m[0], m[1]));
            density.push(cross_integral(&dense, m, off(m).1, sigma, half));
        }
    }
    let optics = Optics {
        sigma_px: sigma,
        sheet_mm: 1.0,
        smooth_px: smooth,
    };
    let (fwd, c) = correct_forward(&px, &density, half, &optics, &|_| Some(sa));
    let (local, _) = correct(&px, &optics, CentreKind::Ridge, &|_| Some(sa));
    // Every centre away from the runs' ends is corrected.
    let inner_kept = px
        .iter()
        .zip(&fwd)
        .filter(|(p, q)| p.0 > -12.0 && p == q)
        .count();
    assert_eq!(inner_kept, 0, "{c:?}");
    let err = |q: &[(f64, f64)]| -> (f64, f64) {
        // Worst and mean |offset| from the curve, away from the runs' ends.
        let inner: Vec<f64> = q
            .iter()
            .filter(|p| p.0 > -12.0)
            .map(|p| off([p.0, p.1]).0.abs())
            .collect();
        (
            inner.iter().copied().fold(0.0, f64::max),
            inner.iter().sum::<f64>() / inner.len() as f64,
        )
    };
    let (raw, f, l) = (err(&px), err(&fwd), err(&local));
    eprintln!(
        "stadium ({} centres): worst / mean |error| raw {raw:?}, forward {f:?}, local rule {l:?}",
        px.len()
    );
    // Measured: raw worst 0.22 px (mean 0.090), forward 0.014 (mean 0.0034), the
    // local rule 0.27 (mean 0.073).
    assert!(raw.0 > 0.05 && raw.1 > 0.05, "{raw:?}");
    assert!(f.0 < 0.02 && f.1 < 0.1 * raw.1, "{f:?}");
    assert!(l.1 > 5.0 * f.1, "{l:?} vs {f:?}");
}

#[test]
fn bad_sigma_is_a_typed_error() {
    assert!(check_sigma(f64::NAN).is_err());
    assert!(check_sigma(-0.1).is_err());
    assert!(check_sigma(9.0).is_err());
    assert_eq!(check_sigma(1.0), Ok(1.0));
}
