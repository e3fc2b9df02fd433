//! Calibration on seeded synthetic views (issue 5 items 2-4): distortion round trips,
//! a pinhole set recovered, an outlier view flagged, telecentric and seed-like long
//! focal length views.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use threadcam_host::calib::camera::project;
use threadcam_host::calib::points::Points;
use threadcam_host::calib::zhang::plane_homography;
use threadcam_host::calib::*;

/// An 11 x 8 grid of 10 mm squares, centred-ish (mm).
fn grid() -> Vec<(f64, f64)> {
    let mut g = Vec::new();
    for j in 0..8 {
        for i in 0..11 {
            g.push((i as f64 * 10.0, j as f64 * 10.0));
        }
    }
    g
}

/// Gaussian noise by Box-Muller (px).
fn gauss(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    sigma * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Synthetic views: poses tilted up to `tilt` rad about random axes, the grid centred
/// at distance `dist` mm on the optical axis.
fn synthetic_views(
    k: &Intrinsics,
    d: &Distortion,
    n_views: usize,
    dist: f64,
    tilt: f64,
    noise: f64,
    seed: u64,
) -> (Points, Vec<Points>, Vec<Pose>) {
    let model = grid();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut views = Vec::new();
    let mut poses = Vec::new();
    for _ in 0..n_views {
        let ax = rng.random::<f64>() * 2.0 - 1.0;
        let ay = rng.random::<f64>() * 2.0 - 1.0;
        let az = rng.random::<f64>() * 0.6 - 0.3;
        let n = (ax * ax + ay * ay).sqrt().max(1e-9);
        let ang = tilt * (0.4 + 0.6 * rng.random::<f64>());
        let pose0 = Pose {
            rvec: [ax / n * ang, ay / n * ang, az],
            t: [0.0; 3],
        };
        let r = pose0.rotation();
        // Put the grid centre (50, 35) on the axis at `dist`, with some lateral offset.
        let c = r * nalgebra::Vector3::new(50.0, 35.0, 0.0);
        let off = dist * 0.05;
        let t = [
            -c.x + off * (rng.random::<f64>() - 0.5),
            -c.y + off * (rng.random::<f64>() - 0.5),
            dist - c.z,
        ];
        let pose = Pose { t, ..pose0 };
        let v: Vec<(f64, f64)> = model
            .iter()
            .map(|m| {
                let (u, w) = project(k, d, &r, &t, m.0, m.1).unwrap();
                (u + gauss(&mut rng, noise), w + gauss(&mut rng, noise))
            })
            .collect();
        views.push(v);
        poses.push(pose);
    }
    (model, views, poses)
}

fn truth_k() -> Intrinsics {
    Intrinsics {
        alpha: 1400.0,
        beta: 1396.0,
        gamma: 0.0,
        u0: 650.0,
        v0: 470.0,
    }
}

fn truth_d() -> Distortion {
    Distortion {
        k1: -0.21,
        k2: 0.12,
        p1: 0.0012,
        p2: -0.0008,
        k3: -0.02,
    }
}

#[test]
fn undistortion_inverts_distortion() {
    let d = truth_d();
    for i in -10..=10 {
        for j in -10..=10 {
            let (x, y) = (i as f64 * 0.05, j as f64 * 0.04);
            let (xd, yd) = d.distort(x, y);
            let (xu, yu) = d.undistort(xd, yd).unwrap();
            assert!((xu - x).abs() < 1e-11 && (yu - y).abs() < 1e-11, "{x} {y}");
        }
    }
    // Far outside the field the model folds back: reported, not a wrong answer.
    let strong = Distortion {
        k1: -0.5,
        ..Distortion::default()
    };
    assert!(strong.undistort(3.0, 3.0).is_none());
}

#[test]
fn world_map_with_distortion_round_trips() {
    let k = truth_k();
    let pose = Pose {
        rvec: [0.1, -0.2, 0.05],
        t: [-50.0, -35.0, 600.0],
    };
    let cal = Calibration {
        homography: pose.homography(&k),
        camera: Some(k),
        distortion: truth_d(),
        image_size: Some((1300, 940)),
        rms_px: Some(0.1),
        poses: vec![PoseRecord {
            rvec: pose.rvec,
            t: pose.t,
            rms_px: None,
        }],
        projection: None,
        axis_plane_offset_mm: 0.0,
        view_direction: None,
    };
    let text = cal.to_json_string();
    let back = Calibration::from_json_str(&text).unwrap();
    assert_eq!(back, cal);
    let map = WorldMap::new(&back).unwrap();
    let r = pose.rotation();
    for m in grid() {
        // The map's inverse equals the full camera projection...
        let (u, v) = map.world_to_pixel(m.0, m.1).unwrap();
        let (pu, pv) = project(&k, &truth_d(), &r, &pose.t, m.0, m.1).unwrap();
        assert!((u - pu).abs() < 1e-6 && (v - pv).abs() < 1e-6);
        // ... and pixel -> world recovers the point to 1e-9 mm.
        let (x, y) = map.pixel_to_world(u, v).unwrap();
        assert!(
            (x - m.0).abs() < 1e-9 && (y - m.1).abs() < 1e-9,
            "{m:?} {x} {y}"
        );
    }
    assert!(matches!(
        map.pixel_to_world(f64::NAN, 1.0),
        Err(MapError::NonFinite(..))
    ));
}

#[test]
fn synthetic_pinhole_set_recovers_the_truth() {
    let (k, d) = (truth_k(), truth_d());
    // At 160 mm the 100 x 70 mm grid spans about 870 x 610 px of the 1300 x 940 image
    // (distortion terms are only identifiable over the field they act on).
    let (model, views, poses) = synthetic_views(&k, &d, 20, 160.0, 0.6, 0.1, 7);
    let rep = calibrate(&model, &views, &ZhangOptions::default()).unwrap();
    let e = rep.intrinsics;
    eprintln!(
        "synthetic: {e:?} {:?} rms {:.4} cond {:.2e}",
        rep.distortion, rep.rms_px, rep.condition_number
    );
    // Issue 5 targets: focal within 0.1 %, principal point within 1 px.
    assert!(((e.alpha - k.alpha) / k.alpha).abs() < 1e-3);
    assert!(((e.beta - k.beta) / k.beta).abs() < 1e-3);
    assert!((e.u0 - k.u0).abs() < 1.0 && (e.v0 - k.v0).abs() < 1.0);
    // Reprojection RMS at the noise floor: sqrt(2) * 0.1 px * sqrt((m - n) / m).
    let m = (2 * model.len() * views.len()) as f64;
    let n = (9 + 6 * views.len()) as f64;
    let floor = 0.1 * (2.0 * (m - n) / m).sqrt();
    assert!(
        (rep.rms_px - floor).abs() < 0.1 * floor,
        "rms {} floor {floor}",
        rep.rms_px
    );
    // Distortion: the displacement field over the image matches the truth's.
    let mut sq = 0.0;
    let mut cnt = 0.0;
    for u in (0..1300).step_by(50) {
        for v in (0..940).step_by(50) {
            let (x, y) = k.normalise(u as f64, v as f64);
            let (a, b) = d.distort(x, y);
            let (xe, ye) = e.normalise(u as f64, v as f64);
            let (c, dd) = rep.distortion.distort(xe, ye);
            let (pa, pb) = k.denormalise(a, b);
            let (pc, pd) = e.denormalise(c, dd);
            sq += ((pa - u as f64) - (pc - u as f64)).powi(2)
                + ((pb - v as f64) - (pd - v as f64)).powi(2);
            cnt += 1.0;
        }
    }
    let field_rms = (sq / cnt).sqrt();
    eprintln!("distortion field RMS difference {field_rms:.4} px");
    assert!(field_rms < 0.05, "{field_rms}");
    assert!(!rep.focal_ill_conditioned && rep.outliers.is_empty());
    // Poses: translations to 0.1 % of the distance.
    for (v, p) in rep.views.iter().zip(&poses) {
        for c in 0..3 {
            assert!((v.pose.t[c] - p.t[c]).abs() < 0.16, "{:?} {:?}", v.pose, p);
        }
    }
    // Std devs: the truth lies within 4 sigma.
    let s = rep.std.unwrap();
    assert!((e.alpha - k.alpha).abs() < 4.0 * s.alpha.unwrap());
    assert!((e.u0 - k.u0).abs() < 4.0 * s.u0.unwrap());
}

#[test]
fn an_outlier_view_is_flagged() {
    let (k, d) = (truth_k(), truth_d());
    let (model, mut views, _) = synthetic_views(&k, &d, 8, 160.0, 0.6, 0.1, 11);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for p in &mut views[5] {
        p.0 += gauss(&mut rng, 1.5);
        p.1 += gauss(&mut rng, 1.5);
    }
    let rep = calibrate(&model, &views, &ZhangOptions::default()).unwrap();
    assert_eq!(rep.outliers, vec![5]);
    assert!(rep.views[5].outlier);
    assert!(rep.warnings.iter().any(|w| w.starts_with("view 5")));
}

/// A telecentric (affine) camera like seed 000's: 0.202 x lens, 2.4 um pixels
/// (84.17 px/mm), projection u = m (R X)_xy + c, no perspective at all.
#[test]
fn telecentric_views_are_detected_and_the_plane_homography_maps_to_1_um() {
    let mag = 0.202 / 0.0024; // px per mm
    let model = grid();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut views = Vec::new();
    let mut truths = Vec::new();
    for _ in 0..10 {
        let pose = Pose {
            rvec: [
                0.3 * (rng.random::<f64>() - 0.5),
                0.3 * (rng.random::<f64>() - 0.5),
                0.5 * (rng.random::<f64>() - 0.5),
            ],
            t: [0.0; 3],
        };
        let r = pose.rotation();
        let c = (2740.0 + 200.0 * (rng.random::<f64>() - 0.5), 1824.0);
        let v: Vec<(f64, f64)> = model
            .iter()
            .map(|m| {
                let x = r[(0, 0)] * (m.0 - 50.0) + r[(0, 1)] * (m.1 - 35.0);
                let y = r[(1, 0)] * (m.0 - 50.0) + r[(1, 1)] * (m.1 - 35.0);
                (
                    c.0 + mag * x + gauss(&mut rng, 0.05),
                    c.1 + mag * y + gauss(&mut rng, 0.05),
                )
            })
            .collect();
        views.push(v);
        truths.push(r);
    }
    let err = calibrate(&model, &views, &ZhangOptions::default()).unwrap_err();
    eprintln!("telecentric: {err}");
    assert!(matches!(err, ZhangError::NearAffine { .. }), "{err}");
    // The fallback: view 0's plane homography. Map 20 mm lengths anywhere on the plane.
    let (h, rms) = plane_homography(&model, &views[0]).unwrap();
    assert!(rms < 0.1, "{rms}");
    let map = WorldMap::new(&Calibration::from_homography(h).unwrap()).unwrap();
    let r = truths[0];
    let c0 = (2740.0, 1824.0);
    let _ = c0;
    let mut worst: f64 = 0.0;
    for (a, b) in [
        ((0.0, 0.0), (20.0, 0.0)),
        ((80.0, 70.0), (80.0, 50.0)),
        ((30.0, 10.0), (44.142, 24.142)),
    ] {
        // Pixels of two exact world points (noise-free projection with view 0's truth).
        let proj = |p: (f64, f64)| {
            let x = r[(0, 0)] * (p.0 - 50.0) + r[(0, 1)] * (p.1 - 35.0);
            let y = r[(1, 0)] * (p.0 - 50.0) + r[(1, 1)] * (p.1 - 35.0);
            (mag * x, mag * y)
        };
        let (pa, pb) = (proj(a), proj(b));
        let off = (
            views[0][0].0 - proj(model[0]).0,
            views[0][0].1 - proj(model[0]).1,
        );
        let wa = map.pixel_to_world(pa.0 + off.0, pa.1 + off.1).unwrap();
        let wb = map.pixel_to_world(pb.0 + off.0, pb.1 + off.1).unwrap();
        let len = (wb.0 - wa.0).hypot(wb.1 - wa.1);
        let truth = (b.0 - a.0).hypot(b.1 - a.1);
        worst = worst.max((len - truth).abs());
    }
    eprintln!("telecentric: worst length error {:.3} um", worst * 1000.0);
    assert!(worst < 1e-3, "{worst} mm");
}

fn seed_like(tilt: f64) -> Result<CalibrationReport, ZhangError> {
    let k = Intrinsics {
        alpha: 126105.0,
        beta: 126137.0,
        gamma: 0.0,
        u0: 2740.0,
        v0: 1824.0,
    };
    let (model, views, _) = synthetic_views(&k, &Distortion::default(), 20, 1498.0, tilt, 0.1, 9);
    let rep = calibrate(
        &model,
        &views,
        &ZhangOptions {
            distortion: DistortionModel::None,
            ..ZhangOptions::default()
        },
    );
    match &rep {
        Ok(r) => eprintln!(
            "seed-like, tilt {tilt}: alpha {:.0} +- {:?}, cond {:.2e}, warnings {:?}",
            r.intrinsics.alpha,
            r.std.as_ref().and_then(|s| s.alpha),
            r.condition_number,
            r.warnings
        ),
        Err(e) => eprintln!("seed-like, tilt {tilt}: {e}"),
    }
    rep
}

/// Seed 000 fits its telecentric lens as a pinhole (Eq. 3-4: f = 126 105 px at
/// 1498 mm). Such a pinhole camera, viewed with tilts of 3.4-8.6 deg and 0.1 px noise,
/// still separates focal length and distance: not flagged, and alpha within 0.5 %.
#[test]
fn a_seed_like_long_focal_length_with_tilts_is_determined() {
    let rep = seed_like(0.15).unwrap();
    assert!(!rep.focal_ill_conditioned);
    assert!(((rep.intrinsics.alpha - 126105.0) / 126105.0).abs() < 5e-3);
}

/// The same camera with tilts of 0.05-0.11 deg: the views are near-affine. Either the
/// closed form refuses (NearAffine) or the refined focal length is flagged.
#[test]
fn a_seed_like_long_focal_length_without_tilt_is_flagged() {
    match seed_like(0.002) {
        Ok(rep) => {
            assert!(rep.focal_ill_conditioned);
            assert!(
                rep.warnings
                    .iter()
                    .any(|w| w.contains("focal length poorly determined"))
            );
        }
        Err(e) => assert!(matches!(e, ZhangError::NearAffine { .. }), "{e}"),
    }
}
