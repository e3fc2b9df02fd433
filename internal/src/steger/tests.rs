use super::*;

/// A straight Gaussian stripe at angle `a` through `(cx, cy)`, sigma `s`.
fn stripe(w: u32, h: u32, cx: f64, cy: f64, a: f64, s: f64) -> GrayImage {
    let (nx, ny) = (-a.sin(), a.cos());
    GrayImage::from_fn(w, h, |x, y| {
        let d = (x as f64 - cx) * nx + (y as f64 - cy) * ny;
        image::Luma([(10.0 + 200.0 * (-d * d / (2.0 * s * s)).exp()).round() as u8])
    })
}

#[test]
fn straight_stripes_are_centred_to_a_few_hundredths_of_a_pixel() {
    for mode in [
        CentreMode::Hessian,
        CentreMode::Normal,
        CentreMode::GaussRamp,
    ] {
        for (a, cy) in [(0.0, 30.3), (0.3, 31.77), (1.2, 29.5)] {
            let img = stripe(64, 64, 32.0, cy, a, 1.4);
            let opt = StegerOptions {
                mode,
                ..StegerOptions::default()
            };
            let e = extract(&img, &opt).unwrap();
            let stripe = e.sigma_px / SIGMA_PER_STRIPE_SIGMA;
            assert!((stripe - 1.4).abs() < 0.3, "sigma {stripe}");
            let (nx, ny) = (-f64::sin(a), a.cos());
            let inner: Vec<_> = e
                .points
                .iter()
                .filter(|p| (p.x - 32.0).abs() < 20.0 && (p.y - 32.0).abs() < 20.0)
                .collect();
            assert!(inner.len() > 25, "{mode:?} {a}: {} points", inner.len());
            // Grey levels rounded to u8: a few hundredths of a pixel per point,
            // no bias.
            let mut sum = 0.0;
            for p in &inner {
                let d = (p.x - 32.0) * nx + (p.y - cy) * ny;
                assert!(d.abs() < 0.05, "{mode:?} a {a}: off by {d} px");
                sum += d;
            }
            let mean = sum / inner.len() as f64;
            assert!(mean.abs() < 0.01, "{mode:?} a {a}: mean {mean} px");
        }
    }
}

/// Mean signed offset (px, along the normal) of the centres within 20 px of
/// the middle from the line at angle `a` through `(32, cy)`.
fn mean_offset(img: &GrayImage, mode: CentreMode, a: f64, cy: f64) -> f64 {
    let opt = StegerOptions {
        mode,
        ..StegerOptions::default()
    };
    let e = extract(img, &opt).unwrap();
    let (nx, ny) = (-f64::sin(a), a.cos());
    let d: Vec<f64> = e
        .points
        .iter()
        .filter(|p| (p.x - 32.0).abs() < 20.0 && (p.y - 32.0).abs() < 20.0)
        .map(|p| (p.x - 32.0) * nx + (p.y - cy) * ny)
        .filter(|d| d.abs() < 2.0)
        .collect();
    assert!(d.len() > 25, "{mode:?}: {} points", d.len());
    d.iter().sum::<f64>() / d.len() as f64
}

#[test]
fn the_gauss_ramp_fit_resists_a_ghost_beside_the_stripe() {
    // The renderer's ghost: 8 % of the stripe, twice its width, here 3 px aside.
    let (s, level, off) = (1.4, 0.08, 3.0);
    for a in [0.0, 0.4] {
        let cy = 30.3;
        let (nx, ny) = (-f64::sin(a), a.cos());
        let img = GrayImage::from_fn(64, 64, |x, y| {
            let d = (x as f64 - 32.0) * nx + (y as f64 - cy) * ny;
            let g = (-d * d / (2.0 * s * s)).exp();
            let dg = d - off;
            let ghost = level * (-dg * dg / (8.0 * s * s)).exp();
            image::Luma([(10.0 + 200.0 * (g + ghost)).round() as u8])
        });
        let normal = mean_offset(&img, CentreMode::Normal, a, cy);
        let ramp = mean_offset(&img, CentreMode::GaussRamp, a, cy);
        let ghost = mean_offset(&img, CentreMode::Ghost, a, cy);
        eprintln!(
            "ghost 3 px aside, angle {a}: Normal {normal:+.4} px, GaussRamp {ramp:+.4} px, Ghost {ghost:+.4} px"
        );
        // The derivative rule is pulled towards the ghost; the ramp fit removes
        // most of it.
        assert!(normal > 0.03, "a {a}: Normal {normal} px");
        assert!(
            ramp.abs() < 0.25 * normal,
            "a {a}: GaussRamp {ramp} px, Normal {normal} px"
        );
        // The ghost model is this ghost: nothing left.
        assert!(ghost.abs() < 0.05 * normal, "a {a}: Ghost {ghost} px");
    }
}

/// A ring of radius `r` (Gaussian of the distance to it, as the simulator
/// renders stripes): the mean radial offset of the centres found (px).
fn ring_offset(r: f64, mode: CentreMode) -> f64 {
    let (cx, cy, sigma) = (100.3, 100.7, 1.44);
    let img = GrayImage::from_fn(200, 200, |x, y| {
        let d = (f64::from(x) - cx).hypot(f64::from(y) - cy) - r;
        let v = 6.0 + 200.0 * (-d * d / (2.0 * sigma * sigma)).exp();
        image::Luma([v.round() as u8])
    });
    let opt = StegerOptions {
        mode,
        ..StegerOptions::default()
    };
    let e = extract(&img, &opt).unwrap();
    assert!(e.points.len() as f64 > 5.0 * r, "{} points", e.points.len());
    let off: Vec<f64> = e
        .points
        .iter()
        .map(|p| (p.x - cx).hypot(p.y - cy) - r)
        .collect();
    off.iter().sum::<f64>() / off.len() as f64
}

#[test]
fn curved_stripes_keep_their_centre_along_the_normal_but_not_in_2d() {
    // Along the normal with cubic interpolation: no shift to the centre of
    // curvature (bilinear reads gave about -0.095 / R px: -0.0117 px at R 8,
    // -0.0077 px at R 12; cubic reads -0.0032 and -0.0012 px).
    for r in [8.0, 12.0] {
        for mode in [CentreMode::Normal, CentreMode::Ghost] {
            let o = ring_offset(r, mode);
            assert!(o.abs() < 0.004, "{mode:?} R {r}: {o} px");
        }
    }
    // The 2-D Hessian moves it by kappa sigma_k^2 / 2 (module doc), sigma_k 1.2
    // x 1.44 px: 0.124 px at R 12.
    let o = ring_offset(12.0, CentreMode::Hessian);
    assert!((o + 0.124).abs() < 0.01, "{o} px");
}

#[test]
fn a_flat_or_tiny_image_gives_no_points_and_no_panic() {
    let flat = GrayImage::from_pixel(40, 40, image::Luma([7]));
    assert!(
        extract(&flat, &StegerOptions::default())
            .unwrap()
            .points
            .is_empty()
    );
    assert!(matches!(
        extract(&GrayImage::new(8, 8), &StegerOptions::default()),
        Err(StegerError::TooSmall { .. })
    ));
    let bad = StegerOptions {
        sigma_px: Some(f64::NAN),
        ..StegerOptions::default()
    };
    assert!(extract(&flat, &bad).is_err());
}
