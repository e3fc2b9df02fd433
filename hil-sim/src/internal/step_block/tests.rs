//! Tests of [`super`] (`step_block.rs`).

use super::*;

fn clean(width: u32, height: u32) -> StepScene {
    StepScene {
        rig: InternalScene {
            width,
            height,
            noise: 0.0,
            speckle: 0.0,
            stray: 0.0,
            truth_step_mm: 0.005,
            ..InternalScene::default()
        },
        ..StepScene::default()
    }
}

fn visible(t: &StepTruth, sf: Surface) -> Vec<&StepPoint> {
    t.points
        .iter()
        .filter(|p| p.visible && p.surface == sf)
        .collect()
}

#[test]
fn truth_points_lie_on_their_planes_and_project_to_their_pixels() {
    let s = StepScene {
        rig: InternalScene {
            distortion: [-0.1, 0.04, 3e-4, -2e-4, 0.0],
            ..clean(720, 540).rig
        },
        ..StepScene::default()
    };
    let (_, t) = render_step(&s).unwrap();
    let rig = Rig::new(&s.rig).unwrap();
    let face = rig.sides[0].mirror;
    let lit = Plane {
        n: V3::from(t.lit_plane.n_world),
        d: t.lit_plane.d_world,
    };
    // Unrotated: the step tops are parallel to face I1, 10 and 5 mm apart.
    for st in &t.steps {
        let n = V3::from(st.plane.n_world);
        assert!((n + face.plane.n).norm() < 1e-12, "{n:?}");
    }
    let d: Vec<f64> = t.steps.iter().map(|p| p.plane.d_world).collect();
    assert!((d[1] - d[0] - 10.0).abs() < 1e-12 && (d[2] - d[1] - 5.0).abs() < 1e-12);
    assert_eq!(t.step_height_mm, 10.0);
    assert!((t.line_distance_mm - 10.0).abs() < 1e-12);
    let cam = rig.camera;
    let mut n = 0;
    for (k, sf) in [Surface::Lower, Surface::Middle].into_iter().enumerate() {
        let pts = visible(&t, sf);
        // The whole 20 mm top is in view (0.005 mm truth step).
        assert!(pts.len() >= 4000, "{sf:?}: {} points", pts.len());
        let pl = Plane {
            n: V3::from(t.steps[k].plane.n_world),
            d: t.steps[k].plane.d_world,
        };
        for p in pts {
            let r = V3::from(p.real_mm);
            assert!(pl.signed_distance(&r).abs() < 1e-9);
            assert!(lit.signed_distance(&r).abs() < 1e-9);
            let v = face.reflect_point(&r);
            assert!((v - V3::from(p.virtual_mm)).norm() < 1e-12);
            let q = cam.project(&v).unwrap();
            assert!((q[0] - p.px[0]).abs() < 1e-9 && (q[1] - p.px[1]).abs() < 1e-9);
            let c = cam.rot * r + cam.t();
            assert!((c - V3::from(p.real_camera_mm)).norm() < 1e-9);
            n += 1;
        }
    }
    assert!(n >= 8000);
    // The risers are lit and seen; the base and the far end are not lit.
    assert!(!visible(&t, Surface::Riser(0)).is_empty());
    assert!(
        t.points
            .iter()
            .filter(|p| p.surface == Surface::Other)
            .all(|p| p.real_mm[2] > -1e-9 || !p.lit || p.visible),
        "an Other face point is lit but not visible below the edge plane"
    );
}

#[test]
fn the_rig_keys_match_render_internal() {
    let s = clean(720, 540);
    let (_, t) = render_step(&s).unwrap();
    let (_, ti) = super::super::render_internal(&s.rig).unwrap();
    assert_eq!(t.rig, ti.rig);
    let v: serde_json::Value = serde_json::from_str(&t.to_json().unwrap()).unwrap();
    for key in [
        "camera_k",
        "camera_r",
        "camera_t",
        "camera_distortion",
        "laser_plane",
        "mirrors",
        "image_width",
        "image_height",
    ] {
        assert!(v.get(key).is_some(), "{key}");
    }
}

/// Truth v of the stripe at column `u` on one surface (its dense polyline).
fn truth_v(pts: &[&StepPoint], u: f64) -> Option<f64> {
    pts.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        let (lo, hi) = (a.px[0].min(b.px[0]), a.px[0].max(b.px[0]));
        (lo <= u && u <= hi && hi > lo).then(|| {
            let t = (u - a.px[0]) / (b.px[0] - a.px[0]);
            a.px[1] + t * (b.px[1] - a.px[1])
        })
    })
}

#[test]
fn stripe_centre_matches_projected_truth() {
    let s = clean(1440, 1080);
    let (img, t) = render_step(&s).unwrap();
    let sigma = s.rig.stripe_width_px.hypot(s.rig.blur_px);
    let half = (5.0 * sigma).ceil() as i64;
    let (mut worst, mut n) = (0.0f64, 0);
    for sf in [Surface::Lower, Surface::Middle] {
        let pts = visible(&t, sf);
        let (u0, u1) = (pts[0].px[0], pts[pts.len() - 1].px[0]);
        let (lo, hi) = (u0.min(u1) + 8.0 * sigma, u0.max(u1) - 8.0 * sigma);
        for u in (lo.ceil() as u32)..=(hi.floor() as u32) {
            let Some(v0) = truth_v(&pts, u as f64) else {
                continue;
            };
            let c = v0.round() as i64;
            let (mut sw, mut swv) = (0.0, 0.0);
            for v in (c - half)..=(c + half) {
                if v < 0 || v >= img.height() as i64 {
                    continue;
                }
                let g = img.get_pixel(u, v as u32).0[0] as f64 - s.rig.background;
                sw += g;
                swv += g * v as f64;
            }
            worst = worst.max((swv / sw - v0).abs());
            n += 1;
        }
    }
    eprintln!("step stripe centre: {n} columns, worst {worst:.4} px");
    assert!(n > 300, "{n} columns");
    assert!(worst < 0.05, "worst {worst} px");
}

#[test]
fn risers_shadow_the_steps_in_the_reverse_order_and_bad_blocks_are_typed() {
    let fwd = clean(720, 540);
    let rev = StepScene {
        placement: StepPlacement {
            reverse: true,
            standoff_mm: 30.0,
            along_mm: 60.0,
            ..StepPlacement::default()
        },
        ..clean(720, 540)
    };
    let (_, tf) = render_step(&fwd).unwrap();
    let (_, tr) = render_step(&rev).unwrap();
    let lit = |t: &StepTruth, sf| {
        t.points.iter().filter(|p| p.surface == sf && p.lit).count() as f64
            / t.points.iter().filter(|p| p.surface == sf).count() as f64
    };
    // Forward: the middle top is lit whole; reversed: the riser before it shadows
    // its start (the middle step is the one after the upper riser there).
    assert!(lit(&tf, Surface::Middle) > 0.999);
    let shadowed = lit(&tr, Surface::Middle);
    assert!(shadowed < 0.9, "reverse: middle lit fraction {shadowed}");
    // Every shadowed point of the reversed middle top is on the riser side.
    let sf: Vec<_> = tr
        .points
        .iter()
        .filter(|p| p.surface == Surface::Middle)
        .collect();
    let first_lit = sf.iter().position(|p| p.lit).unwrap();
    let last_lit = sf.iter().rposition(|p| p.lit).unwrap();
    assert!(sf[first_lit..=last_lit].iter().all(|p| p.lit));

    let bad = |f: &dyn Fn(&mut StepScene)| {
        let mut s = clean(360, 270);
        f(&mut s);
        render_step(&s)
    };
    assert!(matches!(
        bad(&|s| s.placement.standoff_mm = 5.0),
        Err(InternalError::Rig(_))
    ));
    assert!(matches!(
        bad(&|s| s.block.width_mm = f64::NAN),
        Err(InternalError::Rig(_))
    ));
    assert!(matches!(
        bad(&|s| s.placement.tilt_deg = 45.0),
        Err(InternalError::Rig(_))
    ));
    assert!(matches!(
        bad(&|s| s.placement.along_mm = 400.0),
        Err(InternalError::NothingVisible(_))
    ));
}
