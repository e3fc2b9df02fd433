//! Tests of the calibration scenes: the truth is self-consistent and matches the
//! images, bad placements are refused.

use super::*;

fn small() -> CalibScene {
    let d = CalibScene::default();
    CalibScene {
        rig: InternalScene {
            width: 720,
            height: 540,
            ..Default::default()
        },
        laser_boards: d.laser_boards[..2].to_vec(),
        mirror_targets: vec![d.mirror_targets[0], d.mirror_targets[3]],
        ..d
    }
}

fn steps(laser: bool, mirror: bool) -> Steps {
    Steps {
        camera: false,
        laser,
        mirror,
    }
}

fn dist(n: [f64; 3], d: f64, p: [f64; 3]) -> f64 {
    n[0] * p[0] + n[1] * p[1] + n[2] * p[2] - d
}

#[test]
fn mirror_truth_is_a_reflection_and_the_image_shows_both_targets() {
    let set = render_calib(&small(), steps(false, true)).unwrap();
    let t = &set.truth;
    assert_eq!(t.mirror_views.len(), 2);
    for (v, (name, img)) in t.mirror_views.iter().zip(&set.images) {
        assert_eq!(&v.image, name);
        let m = &t.mirrors[v.placement.mirror.index()].plane;
        // The camera (origin) is on the reflecting side: d < 0 in the camera frame.
        assert!(m.d_camera < 0.0);
        for p in &v.pairs {
            let (a, b) = (
                dist(m.n_camera, m.d_camera, p.real_mm),
                dist(m.n_camera, m.d_camera, p.virtual_mm),
            );
            assert!(a > 0.0 && (a + b).abs() < 1e-9, "{a} {b}");
            // Dot centres are dark in both views; the paper between them is light.
            for q in [p.real_px, p.virtual_px] {
                let g = img.get_pixel(q[0].round() as u32, q[1].round() as u32).0[0];
                assert!(g < 80, "{name}: {g} at {q:?}");
            }
        }
        let (a, b) = (v.pairs[0].real_px, v.pairs[1].real_px);
        let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
        let g = img
            .get_pixel(mid[0].round() as u32, mid[1].round() as u32)
            .0[0];
        assert!(g > 150, "{name}: paper {g}");
    }
    // I1 is seen in the left image half, I2 in the right.
    assert!(
        t.mirror_views[0]
            .pairs
            .iter()
            .all(|p| p.virtual_px[0] < 360.0)
    );
    assert!(
        t.mirror_views[1]
            .pairs
            .iter()
            .all(|p| p.virtual_px[0] > 360.0)
    );
}

#[test]
fn laser_truth_lies_on_both_planes_and_the_stripe_is_there() {
    let set = render_calib(&small(), steps(true, false)).unwrap();
    let t = &set.truth;
    let l = &t.laser_plane;
    for v in &t.laser_views {
        let stripe = &set
            .images
            .iter()
            .find(|(n, _)| *n == v.stripe_image)
            .unwrap()
            .1;
        let b = &v.board_plane;
        assert!(v.stripe.len() > 20);
        let mut bright = 0;
        for s in &v.stripe {
            assert!(dist(l.n_camera, l.d_camera, s.camera_mm).abs() < 1e-9);
            assert!(dist(b.n_camera, b.d_camera, s.camera_mm).abs() < 1e-9);
            let g = stripe
                .get_pixel(s.px[0].round() as u32, s.px[1].round() as u32)
                .0[0];
            if g > 100 {
                bright += 1;
            }
        }
        // White squares show the stripe at full level, black ones at 14 %.
        assert!(
            bright * 3 > v.stripe.len(),
            "{bright} of {}",
            v.stripe.len()
        );
    }
}

#[test]
fn bad_placements_are_refused() {
    let mut s = small();
    s.mirror_targets[0].along_mm = 80.0;
    assert!(matches!(
        render_calib(&s, steps(false, true)),
        Err(InternalError::Rig(_))
    ));
    let mut s = small();
    s.laser_boards[0].centre_mm = [200.0, 0.0, -30.0];
    assert!(matches!(
        render_calib(&s, steps(true, false)),
        Err(InternalError::Rig(_))
    ));
    let mut s = small();
    s.laser_level = f64::NAN;
    assert!(matches!(
        render_calib(&s, steps(true, false)),
        Err(InternalError::Image(_))
    ));
}

/// The psf model's laser stripe on a plane against the closed form (issue 19 item 3;
/// [`super::optics`], "sheared straight line"): the cross-profile's Gaussian sigma is
/// `sqrt(blur^2 + (sheet a . n)^2)`, with `a` the image of a unit step off the laser
/// plane within the board and `n` the line's image normal, both computed here from
/// the truth's planes and the pinhole's Jacobian (not the renderer's differences).
/// The width is measured on noise-free images from the second moment of the column
/// cuts (`sigma_col = w / |n_y|`) in the middle of white squares.
#[test]
fn psf_plane_stripe_has_the_closed_form_width() {
    let mut s = small();
    s.rig.stripe_model = StripeModel::Psf;
    s.imaging.noise = 0.0;
    let v3 = |a: [f64; 3]| nalgebra::Vector3::from(a);
    let mut worst: f64 = 0.0;
    let mut sum = 0.0;
    let mut checked = 0;
    for (blur, sheet) in [(1.0, 0.075), (0.6, 0.1), (1.4, 0.03)] {
        s.imaging.blur_px = blur;
        s.rig.sheet_mm = sheet;
        let set = render_calib(&s, steps(true, false)).unwrap();
        let t = &set.truth;
        let k = t.camera_k;
        let (nl, nb) = (
            v3(t.laser_plane.n_camera),
            v3(t.laser_views[0].board_plane.n_camera),
        );
        for v in &t.laser_views {
            let img = &set
                .images
                .iter()
                .find(|(n, _)| *n == v.stripe_image)
                .unwrap()
                .1;
            let nb = if std::ptr::eq(v, &t.laser_views[0]) {
                nb
            } else {
                v3(v.board_plane.n_camera)
            };
            let g = nl - nl.dot(&nb) * nb;
            let dpdx = g / g.norm_squared();
            let dir = nl.cross(&nb);
            for smp in &v.stripe {
                let p = v3(smp.camera_mm);
                let jac = |d: &nalgebra::Vector3<f64>| {
                    [
                        k[0][0] * (d.x / p.z - p.x * d.z / (p.z * p.z)),
                        k[1][1] * (d.y / p.z - p.y * d.z / (p.z * p.z)),
                    ]
                };
                let (a, tt) = (jac(&dpdx), jac(&dir));
                let lt = tt[0].hypot(tt[1]);
                let n = [-tt[1] / lt, tt[0] / lt];
                let an = sheet * (a[0] * n[0] + a[1] * n[1]);
                let want = (blur * blur + an * an).sqrt();
                // The truth's own width and vectors agree with the closed form.
                assert!(
                    (smp.width_px - want).abs() < 1e-6,
                    "{} {want}",
                    smp.width_px
                );
                assert!((smp.sheet_px_per_mm[0] - a[0]).abs() < 1e-4 * a[1].abs().max(1.0));
                // Column cut through the sample's pixel column.
                let (u, c) = (smp.px[0].round() as i64, smp.px[1]);
                let col = |y: i64| f64::from(img.get_pixel(u as u32, y as u32).0[0]) - s.dark_level;
                let c0 = c.round() as i64;
                let peak = (c0 - 1..=c0 + 1).map(col).fold(0.0, f64::max);
                // White paper, away from the print's edges along the line.
                if peak < 0.9 * s.laser_level || (u as f64 - smp.px[0]).abs() > 0.25 {
                    continue;
                }
                let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
                for y in c0 - 8..=c0 + 8 {
                    let w = col(y);
                    let d = y as f64 - c;
                    m0 += w;
                    m1 += w * d;
                    m2 += w * d * d;
                }
                let var = m2 / m0 - (m1 / m0).powi(2);
                let got = var.sqrt() * n[1].abs();
                let rel = got / want - 1.0;
                worst = worst.max(rel.abs());
                sum += rel;
                checked += 1;
                // Per cut the u8 rounding (0.29 levels rms) gives up to about 1 %.
                assert!(
                    rel.abs() < 0.015,
                    "blur {blur} sheet {sheet}: {got} vs {want}"
                );
            }
        }
    }
    let mean = sum / f64::from(checked);
    eprintln!(
        "psf plane stripe: {checked} column cuts, width / closed form - 1: mean {mean:+.2e}, worst {worst:.2e}"
    );
    assert!(checked > 100, "{checked}");
    // No bias beyond the rounding's: on noise-free images the u8 rounding of the
    // tails (levels below 0.5 read 0) makes the moment width of a sampled Gaussian
    // of peak 200 read 0.25 % short (computed on 2000 random phases for sigma
    // 1.0-2.2 px: -0.250 % to -0.272 %); measured here -0.22 %.
    assert!((mean + 0.0025).abs() < 0.001, "{mean}");
}
