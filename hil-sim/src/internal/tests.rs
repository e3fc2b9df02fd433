use super::geometry::{Mirror, Plane, V3};
use super::render::{InternalTruth, StripePoint};
use super::*;

fn small_scene() -> InternalScene {
    InternalScene {
        width: 720,
        height: 540,
        noise: 0.0,
        speckle: 0.0,
        stray: 0.0,
        ..InternalScene::default()
    }
}

#[test]
fn mirror_is_an_involution_and_fixes_its_plane() {
    for (n, d) in [
        (V3::new(0.0, -1.0, 1.0), 0.0),
        (V3::new(0.0, 1.0, 1.0), 0.0),
        (V3::new(0.3, -0.7, 0.65), -4.25),
    ] {
        let m = Mirror {
            plane: Plane {
                n: n.normalize(),
                d,
            },
        };
        let mm = m.matrix() * m.matrix();
        assert!((mm - nalgebra::Matrix4::identity()).abs().max() < 1e-14);
        for p in [V3::new(1.0, 2.0, 3.0), V3::new(-7.5, 0.25, 40.0)] {
            // A point of the plane maps to itself.
            let q = p - m.plane.signed_distance(&p) * m.plane.n;
            assert!((m.reflect_point(&q) - q).norm() < 1e-12);
            // Matrix form of Eq. (8) == point form; reflection is an involution.
            let h = m.matrix() * p.push(1.0);
            assert!((h.xyz() - m.reflect_point(&p)).norm() < 1e-12);
            assert!((m.reflect_point(&m.reflect_point(&p)) - p).norm() < 1e-12);
        }
    }
    // The seed's I1 matrix (section 3.1) is diag-swap of y and z, and O_cr = (-h, l, 0).
    let i1 = Mirror {
        plane: Plane::through(V3::zeros(), V3::new(0.0, -1.0, 1.0)),
    };
    let oc = V3::new(-50.0, 0.0, 140.0);
    assert!((i1.reflect_point(&oc) - V3::new(-50.0, 140.0, 0.0)).norm() < 1e-12);
}

fn render(s: &InternalScene) -> (image::GrayImage, InternalTruth) {
    render_internal(s).unwrap()
}

#[test]
fn forward_and_backward_tracing_agree() {
    let s = small_scene();
    let (_, t) = render(&s);
    let mut n = 0;
    for (k, sd) in t.sides.iter().enumerate() {
        for p in sd.points.iter().filter(|p| p.visible).step_by(7) {
            let q = trace_pixel(&s, k, p.px[0], p.px[1]).unwrap();
            let e = (q - V3::from(p.real_mm)).norm();
            assert!(
                e < 1e-9,
                "side {k}: backward {q:?} vs truth {:?}",
                p.real_mm
            );
            n += 1;
        }
    }
    assert!(n > 200, "{n} points checked");
}

#[test]
fn lens_distortion_moves_the_stripe_as_the_model_says_and_tracing_still_agrees() {
    let d = [-0.12, 0.05, 4e-4, -3e-4, 0.0];
    let s = InternalScene {
        distortion: d,
        ..small_scene()
    };
    let (_, t) = render(&s);
    let (_, t0) = render(&small_scene());
    assert_eq!(t.rig.camera_distortion, d);
    let k = t.rig.camera_k;
    let mut moved: f64 = 0.0;
    let mut n = 0;
    for (side, (sd, sd0)) in t.sides.iter().zip(&t0.sides).enumerate() {
        for (p, p0) in sd
            .points
            .iter()
            .zip(&sd0.points)
            .filter(|(p, _)| p.visible)
            .step_by(5)
        {
            // Same 3D point; its pixel is the distorted pinhole pixel.
            assert_eq!(p.real_mm, p0.real_mm);
            let (x, y) = (
                (p0.px[0] - k[0][2]) / k[0][0],
                (p0.px[1] - k[1][2]) / k[1][1],
            );
            let (xd, yd) = geometry::distort(&d, x, y);
            let want = [k[0][2] + k[0][0] * xd, k[1][2] + k[1][1] * yd];
            assert!((p.px[0] - want[0]).abs() < 1e-9 && (p.px[1] - want[1]).abs() < 1e-9);
            moved = moved.max((p.px[0] - p0.px[0]).hypot(p.px[1] - p0.px[1]));
            let q = trace_pixel(&s, side, p.px[0], p.px[1]).unwrap();
            assert!(
                (q - V3::from(p.real_mm)).norm() < 1e-8,
                "side {side}: {q:?} vs {:?}",
                p.real_mm
            );
            n += 1;
        }
    }
    assert!(
        n > 100 && moved > 1.0,
        "{n} points, largest shift {moved} px"
    );
    let bad = InternalScene {
        distortion: [0.0, 0.0, 0.2, 0.0, 0.0],
        ..small_scene()
    };
    assert!(matches!(render_internal(&bad), Err(InternalError::Rig(_))));
}

/// Truth v of the stripe at column `u` (interpolated on the dense polyline).
fn truth_v(pts: &[StripePoint], u: f64) -> Option<f64> {
    pts.windows(2).find_map(|w| {
        let (a, b) = (&w[0], &w[1]);
        if !(a.visible && b.visible) {
            return None;
        }
        let (lo, hi) = (a.px[0].min(b.px[0]), a.px[0].max(b.px[0]));
        (lo <= u && u <= hi && hi > lo).then(|| {
            let t = (u - a.px[0]) / (b.px[0] - a.px[0]);
            a.px[1] + t * (b.px[1] - a.px[1])
        })
    })
}

#[test]
fn stripe_centre_matches_projected_truth() {
    let s = InternalScene {
        truth_step_mm: 0.005,
        ..small_scene()
    };
    let (img, t) = render(&s);
    let sigma = s.stripe_width_px.hypot(s.blur_px);
    let half = (5.0 * sigma).ceil() as i64;
    let (mut worst_flat, mut n_flat, mut sum2, mut n_all) = (0.0f64, 0, 0.0, 0);
    for sd in &t.sides {
        for u in 0..img.width() {
            let uf = u as f64;
            let (Some(v0), Some(vm), Some(vp)) = (
                truth_v(&sd.points, uf),
                truth_v(&sd.points, uf - 1.5),
                truth_v(&sd.points, uf + 1.5),
            ) else {
                continue;
            };
            let c = v0.round() as i64;
            let (mut sw, mut swv) = (0.0, 0.0);
            for v in (c - half)..=(c + half) {
                if v < 0 || v >= img.height() as i64 {
                    continue;
                }
                let g = img.get_pixel(u, v as u32).0[0] as f64 - s.background;
                sw += g;
                swv += g * v as f64;
            }
            let e = swv / sw - v0;
            sum2 += e * e;
            n_all += 1;
            // Low-curvature columns (flanks): the centroid of a Gaussian tube is exact
            // there; on the crest/root arcs it is biased by about sigma^2 kappa / 2.
            if (vp - 2.0 * v0 + vm).abs() < 0.01 {
                worst_flat = worst_flat.max(e.abs());
                n_flat += 1;
            }
        }
    }
    let rms = (sum2 / n_all as f64).sqrt();
    eprintln!(
        "stripe centre: {n_flat} flank columns worst {worst_flat:.4} px; all {n_all} columns rms {rms:.4} px"
    );
    assert!(n_flat > 100, "{n_flat} flank columns");
    assert!(worst_flat < 0.05, "flank columns worst {worst_flat} px");
    assert!(rms < 0.1, "all columns rms {rms} px");
}

/// Least-squares line `y = a + b x`.
fn fit(xy: &[(f64, f64)]) -> (f64, f64) {
    let n = xy.len() as f64;
    let (mx, my) = (
        xy.iter().map(|p| p.0).sum::<f64>() / n,
        xy.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = xy.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let b = sxy / sxx;
    (my - b * mx, b)
}

#[test]
fn truth_profile_has_the_api_5b_parameters() {
    for coupling in [Coupling::Tubing2_7_8, Coupling::Tubing3_1_2] {
        let s = InternalScene {
            coupling,
            truth_step_mm: 0.005,
            ..small_scene()
        };
        let (_, t) = render(&s);
        assert_eq!(t.pitch_mm, 3.175);
        assert!((t.taper_mm_per_m - 62.5).abs() < 1e-12);
        // 0.07125 in (API 5B, rounded) vs the exact form H - S_c - S_r = 0.0712532 in.
        assert!((t.tooth_height_mm - 0.07125 * MM_PER_INCH).abs() < 1e-4);
        for sd in &t.sides {
            // Independent measurement from the real 3D points: detrend, take the local
            // extrema of the radius as crests (min) and roots (max), fit the envelopes.
            let zr: Vec<(f64, f64)> = sd
                .points
                .iter()
                .map(|p| (p.real_mm[2], p.real_mm[1].abs()))
                .collect();
            let (a, b) = fit(&zr);
            let det: Vec<f64> = zr.iter().map(|&(z, r)| r - a - b * z).collect();
            let (mut crests, mut roots) = (Vec::new(), Vec::new());
            for i in 1..det.len() - 1 {
                if det[i] < det[i - 1] && det[i] <= det[i + 1] && det[i] < 0.0 {
                    crests.push(zr[i]);
                }
                if det[i] > det[i - 1] && det[i] >= det[i + 1] && det[i] > 0.0 {
                    roots.push(zr[i]);
                }
            }
            assert!(
                crests.len() >= 10 && roots.len() >= 10,
                "{} teeth",
                crests.len()
            );
            let (ca, cb) = fit(&crests);
            let (ra, rb) = fit(&roots);
            let idx: Vec<(f64, f64)> = crests
                .iter()
                .enumerate()
                .map(|(i, c)| (i as f64, c.0))
                .collect();
            let pitch = fit(&idx).1;
            let zm = crests.iter().map(|c| c.0).sum::<f64>() / crests.len() as f64;
            let height = (ra + rb * zm) - (ca + cb * zm);
            let taper = 1000.0 * (cb + rb); // diameter per length = 2 x mean slope
            assert!((pitch - t.pitch_mm).abs() < 2e-4, "pitch {pitch}");
            assert!((height - t.tooth_height_mm).abs() < 1e-3, "height {height}");
            assert!((taper - 62.5).abs() < 0.1, "taper {taper}");
            // The bisector lists give them exactly.
            let c0 = &sd.crests;
            let p = (c0[c0.len() - 1].z_mm - c0[0].z_mm) / (c0.len() - 1) as f64;
            assert!((p - 3.175).abs() < 1e-12);
        }
        // Opposite sides of the section are half a pitch apart (helix).
        let dz = (t.sides[0].crests[0].z_mm - t.sides[1].crests[0].z_mm).rem_euclid(3.175);
        assert!((dz - 1.5875).abs() < 1e-9, "{dz}");
    }
}

#[test]
fn stripe_is_seen_in_both_image_halves_and_bad_scenes_are_typed() {
    let (_, t) = render(&small_scene());
    let cx = 0.5 * (t.image_width as f64 - 1.0);
    let left = &t.sides[0].points;
    let right = &t.sides[1].points;
    assert!(
        left.iter()
            .filter(|p| p.visible)
            .all(|p| p.px[0] <= cx + 1e-9)
    );
    assert!(
        right
            .iter()
            .filter(|p| p.visible)
            .all(|p| p.px[0] >= cx - 1e-9)
    );
    let vis = |v: &[render::Apex]| v.iter().filter(|a| a.visible).count();
    assert!(vis(&t.sides[0].crests) >= 10 && vis(&t.sides[1].crests) >= 10);
    let bad = InternalScene {
        gamma_deg: 120.0,
        ..small_scene()
    };
    assert!(matches!(render_internal(&bad), Err(InternalError::Rig(_))));
    let bad = InternalScene {
        tpi: 0.0,
        ..small_scene()
    };
    assert!(matches!(
        render_internal(&bad),
        Err(InternalError::Thread(_))
    ));
    let blind = InternalScene {
        h_mm: -400.0,
        ..small_scene()
    };
    assert!(matches!(
        render_internal(&blind),
        Err(InternalError::NothingVisible(_))
    ));
}

#[test]
fn a_rotation_shifts_the_profile_along_the_axis_and_a_full_turn_changes_nothing() {
    use clap::Parser;
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        a: crate::cmd::render_internal::RenderInternalArgs,
    }
    let args = |extra: &[&str]| {
        let mut v = vec!["t", "--out", "x.png"];
        v.extend_from_slice(extra);
        Cli::try_parse_from(v).unwrap().a.apply(small_scene())
    };
    let p = MM_PER_INCH / 8.0;
    let quarter = args(&["--phase-mm", "0.5", "--rotation-deg", "90"]).unwrap();
    assert!((quarter.phase_mm - (0.5 - p / 4.0)).abs() < 1e-12);
    let thread = quarter.thread().unwrap();
    // The surface of the turned coupling at angle theta is the unturned one's at
    // theta - 90 deg.
    let base = args(&["--phase-mm", "0.5"]).unwrap().thread().unwrap();
    for (z, th) in [(3.0, 0.3), (11.0, -1.2), (20.0, 2.0)] {
        let a = thread.form_coordinate(z, th);
        let b = base.form_coordinate(z, th - std::f64::consts::FRAC_PI_2);
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
    let turned = args(&["--rotation-deg", "360"]).unwrap();
    let (img_a, _) = render(&small_scene());
    let (img_b, _) = render(&turned);
    assert_eq!(img_a.as_raw(), img_b.as_raw());
    assert!(args(&["--rotation-deg", "inf"]).is_err());
}

/// `axis_offset_mm`: the stripe is the helicoid's section by the plane `X = e`. Every
/// truth point lies in that plane and on the thread surface, tracing back through the
/// offset rig finds it, and each side's profile is the axial profile moved along the
/// axis by the closed form `± P asin(e / rho) / (2 pi)` (the side at `theta = -90 deg +
/// asin(e / rho)` and the one at `+90 deg - asin(e / rho)`) on the cone of the
/// sampled `z`.
#[test]
fn an_offset_sheet_cuts_the_helicoid_off_its_axis() {
    let e = 2.5;
    let s = InternalScene {
        axis_offset_mm: e,
        ..small_scene()
    };
    let (_, t) = render(&s);
    let thread = s.validate().unwrap();
    let p_mm = 25.4 / s.tpi;
    let mut n = 0;
    for (k, sd) in t.sides.iter().enumerate() {
        let sign = if k == 0 { -1.0 } else { 1.0 };
        for p in sd.points.iter().filter(|p| p.visible).step_by(5) {
            let [x, y, z] = p.real_mm;
            assert!((x - e).abs() < 1e-12, "side {k}: x {x}");
            let rho = x.hypot(y);
            let (r, _) = thread.radius(z, y.atan2(x));
            assert!(
                (rho - r).abs() < 1e-9,
                "side {k}: off the surface by {}",
                rho - r
            );
            // The same radius as the axial section's at z shifted along the axis.
            let shift = -sign * p_mm * (e / rho).asin() / (2.0 * std::f64::consts::PI);
            // (the cone's radius is that at z: the form moves, the cone does not).
            let (r_axial, _) = thread.radius(z - shift, sign * std::f64::consts::FRAC_PI_2);
            let r_axial = r_axial + 0.5 * s.taper * shift;
            assert!((r_axial - r).abs() < 1e-9, "side {k}: {r_axial} vs {r}");
            let q = trace_pixel(&s, k, p.px[0], p.px[1]).unwrap();
            assert!((q - V3::from(p.real_mm)).norm() < 1e-9);
            n += 1;
        }
    }
    assert!(n > 100, "{n} points checked");
    assert_eq!(t.rig.laser_plane, ([1.0, 0.0, 0.0], e));
    let bad = InternalScene {
        axis_offset_mm: 6.0,
        ..small_scene()
    };
    assert!(matches!(bad.validate(), Err(InternalError::Rig(_))));
}
