//! Validation of the renderer itself against closed-form geometry.

use super::profile::Profile;
use super::*;

/// A small scene: 1 mm pitch, 4 mm major, 0.01 mm/px, 600x520 px.
fn small_scene() -> Scene {
    Scene {
        thread: ThreadParams {
            pitch_mm: 1.0,
            major_mm: 4.0,
            minor_mm: 3.0,
            crest_flat_mm: 0.125,
            root_radius_mm: 0.08,
            phase_mm: 0.13,
            ..ThreadParams::default()
        },
        camera: CameraParams {
            width: 600,
            height: 520,
            mm_per_px: 0.01,
            axis_angle_deg: 2.0,
            blur_px: 1.0,
            noise: 0.0,
            vignetting: 0.0,
            view: View::Flat,
            ..CameraParams::default()
        },
        contamination: Contamination::none(),
        seed: 7,
    }
}

fn linear_frame(r: &RowRenderer) -> Vec<f64> {
    let (w, h) = (r.width() as usize, r.height() as usize);
    let mut v = vec![0.0; w * h];
    for (y, row) in v.chunks_exact_mut(w).enumerate() {
        r.render_row_linear(y as u32, row);
    }
    v
}

fn p(a: [f64; 2]) -> V2 {
    V2::new(a[0], a[1])
}

#[test]
fn homography_maps_origin_scale_and_round_trips() {
    let mut cam = small_scene().camera;
    cam.axis_angle_deg = 0.0;
    let h = cam.homography().expect("H");
    let c = cam.centre();
    assert!((h.to_pixel(V2::new(0.0, 0.0)) - c).norm() < 1e-12);
    // +x world -> +x image, +y world -> up in the image, 100 px per mm.
    assert!((h.to_pixel(V2::new(1.0, 0.0)) - (c + V2::new(100.0, 0.0))).norm() < 1e-9);
    assert!((h.to_pixel(V2::new(0.0, 1.0)) - (c + V2::new(0.0, -100.0))).norm() < 1e-9);
    cam.axis_angle_deg = 90.0;
    let h = cam.homography().expect("H");
    assert!((h.to_pixel(V2::new(1.0, 0.0)) - (c + V2::new(0.0, -100.0))).norm() < 1e-9);
    // With tilt and perspective: round trip over the image.
    cam.axis_angle_deg = -3.5;
    cam.tilt_deg = [12.0, -7.0];
    cam.perspective = [2e-5, -3e-5];
    cam.validate().expect("valid");
    let h = cam.homography().expect("H");
    let mut worst: f64 = 0.0;
    for j in (0..cam.height).step_by(37) {
        for i in (0..cam.width).step_by(41) {
            let q = V2::new(i as f64, j as f64);
            worst = worst.max((h.to_pixel(h.to_world(q)) - q).norm());
        }
    }
    assert!(worst < 1e-9, "round trip {worst} px");
    // The origin still maps to the centre pixel; tilt about x shortens world y.
    assert!((h.to_pixel(V2::new(0.0, 0.0)) - c).norm() < 1e-12);
    cam.perspective = [0.0, 0.0];
    cam.axis_angle_deg = 0.0;
    let h = cam.homography().expect("H");
    let dy = (h.to_pixel(V2::new(0.0, 1.0)) - c).norm();
    assert!((dy - 100.0 * 12f64.to_radians().cos()).abs() < 1e-9);
}

#[test]
fn dark_area_matches_analytic_area() {
    let mut s = small_scene();
    s.thread.start_mm = Some(-2.0);
    s.thread.end_mm = Some(2.0); // 4 whole pitches
    let pr = Profile::new(&s.thread).expect("profile");
    // Upper and lower each cover 4 full periods of r(u).
    let area_px = 2.0 * 4.0 * pr.period_area() / (0.01 * 0.01);
    let bg = s.camera.background;
    let ob = s.camera.object;

    // Hard edges: count dark pixels.
    s.camera.blur_px = 0.0;
    let (img, _) = render(&s).expect("render");
    let dark = img.pixels().filter(|q| q.0[0] < 125).count() as f64;
    let rel = (dark - area_px) / area_px;
    eprintln!("hard edges: {dark} dark px vs {area_px:.1} analytic (rel {rel:.2e})");
    assert!(
        rel.abs() < 1e-3,
        "dark pixels {dark} vs {area_px:.1} (rel {rel:.2e})"
    );

    // Blurred, unquantised: the integral of the darkening equals the area (a Gaussian
    // blur preserves it; the distance-based rendering is exact along edges).
    s.camera.blur_px = 1.5;
    let r = RowRenderer::new(&s).expect("renderer");
    let sum: f64 = linear_frame(&r).iter().map(|v| (bg - v) / (bg - ob)).sum();
    let rel = (sum - area_px) / area_px;
    eprintln!("blurred: grey area {sum:.1} vs {area_px:.1} (rel {rel:.2e})");
    assert!(
        rel.abs() < 5e-4,
        "grey area {sum:.1} vs {area_px:.1} (rel {rel:.2e})"
    );
}

/// Linear-interpolated 50 % crossings of each row across the straight part of every
/// complete flank, compared with the row's intersection with the true flank line.
fn flank_crossing_errors(r: &RowRenderer, img: Option<&image::GrayImage>) -> Vec<f64> {
    let s = r.scene();
    let mid = 0.5 * (s.camera.background + s.camera.object);
    let sigma = s.camera.blur_px;
    let w = r.width() as usize;
    let mut row = vec![0.0; w];
    let mut errs = Vec::new();
    for t in r.truth().teeth.iter().filter(|t| t.complete) {
        for f in [t.left_flank_px, t.right_flank_px] {
            let (a, b) = (p(f[0]), p(f[1]));
            let (y0, y1) = (a.y.min(b.y), a.y.max(b.y));
            let margin = 6.0 * sigma + 2.0;
            let mut y = (y0 + margin).ceil();
            while y <= y1 - margin {
                let xt = a.x + (b.x - a.x) * (y - a.y) / (b.y - a.y);
                match img {
                    Some(im) => {
                        for (i, v) in row.iter_mut().enumerate() {
                            *v = im.get_pixel(i as u32, y as u32).0[0] as f64;
                        }
                    }
                    None => r.render_row_linear(y as u32, &mut row),
                }
                let i0 = xt.floor() as usize;
                // Find the crossing near xt.
                let mut found = None;
                for i in i0.saturating_sub(3)..(i0 + 3).min(w - 1) {
                    let (u, v) = (row[i] - mid, row[i + 1] - mid);
                    if u == 0.0 || u * v < 0.0 {
                        found = Some(i as f64 + u / (u - v));
                        break;
                    }
                }
                let x = found.expect("crossing near the true flank");
                errs.push(x - xt);
                y += 1.0;
            }
        }
    }
    errs
}

#[test]
fn straight_edge_half_level_is_on_the_true_flank() {
    let mut s = small_scene();
    s.camera.tilt_deg = [8.0, 0.0];
    s.camera.axis_angle_deg = 3.0;
    let r = RowRenderer::new(&s).expect("renderer");
    let errs = flank_crossing_errors(&r, None);
    assert!(errs.len() > 400, "{} samples", errs.len());
    let max = errs.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    eprintln!(
        "linear: {} crossings, max {max:.4} px, mean {mean:.5} px",
        errs.len()
    );
    // Linear interpolation of a Gaussian edge sampled at 1 px: <= 0.012 px at sigma 1.
    assert!(max < 0.015, "max {max} px");
    assert!(mean.abs() < 0.003, "mean {mean} px");
    // The 8-bit image adds at most half a grey level over the edge slope.
    let (img, _) = render(&s).expect("render");
    let errs = flank_crossing_errors(&r, Some(&img));
    let max = errs.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    eprintln!("8-bit: max {max:.4} px, mean {mean:.5} px");
    assert!(max < 0.02, "8-bit: max {max} px");
    assert!(mean.abs() < 0.005, "8-bit: mean {mean} px");
}

#[test]
fn blur_width_along_the_normal_is_sigma_in_pixels() {
    // Anisotropic mapping (tilt) and perspective: the edge profile along the pixel
    // normal must still be Phi(d / sigma) with d in pixels.
    let mut s = small_scene();
    s.camera.tilt_deg = [25.0, 10.0];
    s.camera.perspective = [1e-5, 2e-5];
    s.camera.blur_px = 1.7;
    let r = RowRenderer::new(&s).expect("renderer");
    let (bg, ob) = (s.camera.background, s.camera.object);
    let t = r
        .truth()
        .teeth
        .iter()
        .find(|t| t.complete)
        .expect("a tooth");
    for f in [t.left_flank_px, t.right_flank_px] {
        let (a, b) = (p(f[0]), p(f[1]));
        let m = (a + b) * 0.5;
        let n = (b - a).unit().perp();
        let level = |s: f64| (r.linear_at_point(m + n * s) - ob) / (bg - ob);
        // Side of the normal that is background.
        let sign = if level(5.0) > level(-5.0) { 1.0 } else { -1.0 };
        let find = |target: f64| {
            let (mut lo, mut hi) = (-8.0, 8.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if level(sign * mid) < target {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            0.5 * (lo + hi)
        };
        let x50 = find(0.5);
        let w = find(normal_cdf(1.0)) - find(normal_cdf(-1.0));
        eprintln!("flank normal: 50% at {x50:.2e} px, +-1 sigma width {w:.5} px (want 3.4)");
        assert!(x50.abs() < 1e-6, "50% at {x50} px from the flank");
        assert!(
            (w - 2.0 * 1.7).abs() < 2e-3,
            "+-1 sigma width {w} px, want 3.4"
        );
    }
}

#[test]
fn truth_pitch_diameter_and_apexes() {
    let mut s = small_scene();
    s.camera.perspective = [1e-5, -2e-5];
    s.camera.tilt_deg = [5.0, 3.0];
    let r = RowRenderer::new(&s).expect("renderer");
    let t = r.truth();
    let th = &s.thread;
    let tan = 30f64.to_radians().tan();
    // Symmetric trapezoid: d2 = D - (P/2 - c) / tan(a).
    let d2 = th.major_mm - (0.5 * th.pitch_mm - th.crest_flat_mm) / tan;
    assert!((t.pitch_diameter_mm - d2).abs() < 1e-12);
    assert!((t.mean_major_minor_mm - 3.5).abs() < 1e-12);
    // Apex points back through H^-1 sit at the flank-line intersections.
    let h = r.homography();
    let r_apex = 0.5 * th.major_mm + 0.5 * th.crest_flat_mm / tan;
    let mut n = [0, 0];
    for tooth in &t.teeth {
        let w = h.to_world(p(tooth.apex_px));
        let lower = tooth.profile == ProfileSide::Lower;
        let x = th.phase_mm + tooth.index as f64 * th.pitch_mm
            - if lower { 0.5 * th.pitch_mm } else { 0.0 };
        let y = if lower { -r_apex } else { r_apex };
        assert!((w - V2::new(x, y)).norm() < 1e-9, "{tooth:?}: {w:?}");
        // The apex is on both flank lines in pixels too (H preserves lines).
        for f in [tooth.left_flank_px, tooth.right_flank_px] {
            let (a, b) = (p(f[0]), p(f[1]));
            let off = (p(tooth.apex_px) - a).cross((b - a).unit());
            assert!(off.abs() < 1e-7, "apex {off} px off a flank line");
        }
        if tooth.complete {
            n[lower as usize] += 1;
        }
    }
    // 600 px = 6 mm of 1 mm pitch, flanks 0.58 mm wide: 5 complete teeth per side.
    assert!(n[0] >= 4 && n[1] >= 4, "complete teeth {n:?}");
    // Root points are on the minor diameter (flat root between fillets).
    for tooth in &t.teeth {
        assert!((tooth.root_point_mm[1].abs() - 1.5).abs() < 1e-12);
    }
}

#[test]
fn row_renderer_equals_full_render_in_any_order() {
    let mut s = small_scene();
    s.camera.noise = 3.0;
    s.camera.vignetting = 0.2;
    s.contamination.dust = 6;
    s.contamination.oil = 3;
    s.contamination.particles = 5;
    let (img, truth) = render(&s).expect("render");
    let r = RowRenderer::new(&s).expect("renderer");
    assert_eq!(&truth, r.truth());
    let mut row = vec![0u8; r.width() as usize];
    for y in (0..r.height()).rev() {
        r.render_row(y, &mut row);
        let want: Vec<u8> = (0..r.width()).map(|x| img.get_pixel(x, y).0[0]).collect();
        assert_eq!(row, want, "row {y}");
    }
    // Short or long buffers and rows below the sensor do not panic.
    let mut short = [0u8; 10];
    r.render_row(5, &mut short);
    assert_eq!(&short[..], &row_of(&img, 5)[..10]);
    let mut long = vec![0u8; 1000];
    r.render_row(10_000, &mut long);
}

fn row_of(img: &image::GrayImage, y: u32) -> Vec<u8> {
    (0..img.width()).map(|x| img.get_pixel(x, y).0[0]).collect()
}

#[test]
fn contamination_is_seeded_and_where_it_should_be() {
    let mut s = small_scene();
    s.contamination = Contamination {
        dust: 8,
        oil: 4,
        particles: 6,
        oil_thickness_mm: [0.05, 0.05],
        oil_attenuation: [0.6, 0.6],
        ..Contamination::default()
    };
    let (a, ta) = render(&s).expect("render");
    let (b, tb) = render(&s).expect("render");
    assert_eq!(a.as_raw(), b.as_raw());
    assert_eq!(ta, tb);
    let kinds =
        |t: &Truth, k: ContaminantKind| t.contaminants.iter().filter(|c| c.kind == k).count();
    assert_eq!(
        kinds(&ta, ContaminantKind::Dust) + kinds(&ta, ContaminantKind::Filing),
        8
    );
    assert_eq!(kinds(&ta, ContaminantKind::Oil), 4);
    assert_eq!(kinds(&ta, ContaminantKind::Particle), 6);
    s.seed += 1;
    let (c, tc) = render(&s).expect("render");
    assert_ne!(a.as_raw(), c.as_raw());
    assert_ne!(ta.contaminants, tc.contaminants);
    // Without contamination the image differs (contaminants are visible).
    let mut clean = s.clone();
    clean.seed -= 1;
    clean.contamination = Contamination::none();
    let (d, _) = render(&clean).expect("render");
    let changed = a
        .as_raw()
        .iter()
        .zip(d.as_raw())
        .filter(|(x, y)| x != y)
        .count();
    assert!(changed > 200, "{changed} pixels changed");

    // Oil: halfway out through the film (2.5 px from the flank and from the film's
    // border, sigma 1 px) the backlight is attenuated by 60 %.
    let r = RowRenderer::new(&{
        let mut s = s.clone();
        s.seed -= 1;
        s
    })
    .expect("renderer");
    let h = *r.homography();
    let (bg, ob) = (s.camera.background, s.camera.object);
    let pr = Profile::new(&s.thread).expect("profile");
    for c in r
        .truth()
        .contaminants
        .iter()
        .filter(|c| c.kind == ContaminantKind::Oil)
    {
        let (ca, cb) = (c.a(), c.b());
        let m = (ca + cb) * 0.5;
        let mut n = (cb - ca).unit().perp();
        if pr.contains(m + n * 0.01) {
            n = -n;
        }
        let q = h.to_pixel(m + n * 0.025);
        let v = r.linear_at_point(q);
        let want = ob + (bg - ob) * (1.0 - 0.6);
        // Dust from other draws may sit on top; only check clean spots.
        let dusty = r.truth().contaminants.iter().any(|o| {
            o.kind != ContaminantKind::Oil
                && (super::geometry::nearest_on_segment(m, o.a(), o.b()) - m).norm()
                    < o.radius_mm + 0.1
        });
        if !dusty {
            assert!(
                (v - want).abs() < 0.03 * (bg - ob),
                "oil level {v:.1}, want {want:.1}"
            );
        }
    }
    // Background particles stay clear of the rod.
    for c in r
        .truth()
        .contaminants
        .iter()
        .filter(|c| c.kind == ContaminantKind::Particle)
    {
        assert!(!pr.contains(c.a()) && !pr.contains(c.b()));
    }
}

#[test]
fn noise_and_vignetting_statistics() {
    let mut s = small_scene();
    s.camera.noise = 4.0;
    s.camera.vignetting = 0.1;
    // Move the rod away: only background in view.
    s.camera.centre_px = Some([300.0, 5000.0]);
    let (img, _) = render(&s).expect("render");
    let r = RowRenderer::new(&s).expect("renderer");
    let lin = linear_frame(&r);
    let n = lin.len() as f64;
    let d: Vec<f64> = img
        .as_raw()
        .iter()
        .zip(&lin)
        .map(|(q, l)| *q as f64 - l)
        .collect();
    let mean = d.iter().sum::<f64>() / n;
    let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    // Quantisation adds 1/12 level^2 of variance.
    let want = (16.0f64 + 1.0 / 12.0).sqrt();
    eprintln!("noise: mean {mean:.4}, sd {sd:.4} (want {want:.4})");
    assert!(mean.abs() < 0.03, "noise mean {mean}");
    assert!((sd - want).abs() < 0.03, "noise sd {sd}, want {want}");
    // Vignetting: corner 10 % darker than the centre.
    let centre = lin[260 * 600 + 300];
    let corner = lin[0];
    assert!((centre - 230.0).abs() < 0.01);
    assert!((corner - 0.9 * 230.0).abs() < 0.01, "corner {corner}");
}

#[test]
fn thread_extent_and_partial_teeth() {
    let mut s = small_scene();
    s.camera.axis_angle_deg = 0.0;
    s.thread.start_mm = Some(-1.6);
    s.thread.end_mm = Some(1.3);
    let r = RowRenderer::new(&s).expect("renderer");
    let h = *r.homography();
    let mut row = vec![0.0; 600];
    let y = h.to_pixel(V2::new(0.0, 0.0)).y.round() as u32;
    r.render_row_linear(y, &mut row);
    let x_end = h.to_pixel(V2::new(1.3, 0.0)).x;
    let x_start = h.to_pixel(V2::new(-1.6, 0.0)).x;
    for (i, v) in row.iter().enumerate() {
        let x = i as f64;
        if x < x_start - 6.0 || x > x_end + 6.0 {
            assert!((v - 230.0).abs() < 1e-6, "background expected at {i}: {v}");
        } else if x > x_start + 6.0 && x < x_end - 6.0 {
            assert!((v - 20.0).abs() < 1e-6, "rod expected at {i}: {v}");
        }
    }
    // The end faces are at the 50 % level.
    let mid = r.linear_at_point(V2::new(x_end, y as f64));
    assert!((mid - 125.0).abs() < 1e-4, "end face level {mid}");
    // Teeth cut by the faces are not complete; complete teeth lie inside.
    for t in &r.truth().teeth {
        let xs = [
            t.left_flank_mm[0][0],
            t.left_flank_mm[1][0],
            t.right_flank_mm[0][0],
            t.right_flank_mm[1][0],
        ];
        let inside = xs.iter().all(|x| (-1.6..=1.3).contains(x));
        assert_eq!(t.complete, inside, "{t:?}");
    }
    assert!(r.truth().teeth.iter().any(|t| !t.complete));
}

#[test]
fn asymmetric_flanks_render_their_own_angles() {
    let mut s = small_scene();
    s.thread.half_angle_left_deg = 20.0;
    s.thread.half_angle_right_deg = 35.0;
    s.thread.root_radius_mm = 0.0;
    s.camera.axis_angle_deg = 0.0;
    let r = RowRenderer::new(&s).expect("renderer");
    let t = r.truth();
    assert!((t.included_angle_deg - 55.0).abs() < 1e-12);
    let h = *r.homography();
    // The rendered 50 % crossings along rows fit a line at the flank's angle.
    let errs = flank_crossing_errors(&r, None);
    assert!(errs.iter().all(|e| e.abs() < 0.015));
    for tooth in t
        .teeth
        .iter()
        .filter(|x| x.complete && x.profile == ProfileSide::Upper)
    {
        for (f, a) in [(tooth.left_flank_mm, 20.0f64), (tooth.right_flank_mm, 35.0)] {
            let d = p(f[1]) - p(f[0]);
            let ang = d.x.abs().atan2(d.y.abs()).to_degrees();
            assert!((ang - a).abs() < 1e-9, "{ang} vs {a}");
        }
        let _ = h;
    }
}

#[test]
fn invalid_scenes_are_errors_not_panics() {
    let mut s = small_scene();
    s.camera.width = 0;
    assert!(matches!(render(&s), Err(SceneError::Camera(_))));
    let mut s = small_scene();
    s.thread.minor_mm = 5.0;
    assert!(matches!(render(&s), Err(SceneError::Thread(_))));
    let mut s = small_scene();
    s.camera.blur_px = 20.0; // 6 sigma > P/2
    assert!(RowRenderer::new(&s).is_err());
    let mut s = small_scene();
    s.contamination.oil_attenuation = [0.8, 0.2];
    assert!(matches!(render(&s), Err(SceneError::Contamination(_))));
    let mut s = small_scene();
    s.camera.perspective = [1e-2, 0.0];
    assert!(render(&s).is_err());
}

#[test]
fn truth_json_round_trip_and_keys() {
    let mut s = small_scene();
    s.contamination.dust = 2;
    let r = RowRenderer::new(&s).expect("renderer");
    let json = r.truth().to_json().expect("json");
    let back: Truth = serde_json::from_str(&json).expect("parse");
    assert_eq!(&back, r.truth());
    let v: serde_json::Value = serde_json::from_str(&json).expect("value");
    for key in [
        "pitch_mm",
        "major_diameter_mm",
        "minor_diameter_mm",
        "pitch_diameter_mm",
        "mean_major_minor_mm",
        "included_angle_deg",
        "half_angles_deg",
        "homography",
        "mm_per_px",
        "teeth",
        "pixel_convention",
        "scene",
        "projection",
        "hand",
        "starts",
        "lead_mm",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["homography"].as_array().map(|a| a.len()), Some(9));
    assert!(v["teeth"][0].get("apex_px").is_some());
    for key in [
        "apex_seen_px",
        "apex_seen_mm",
        "crest_seen_mm",
        "root_seen_mm",
    ] {
        assert!(v["teeth"][0].get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["format_version"], 2);
    assert_eq!(v["projection"], "flat");
    // A scene parsed back from the truth renders the same frame.
    let scene: Scene = serde_json::from_value(v["scene"].clone()).expect("scene");
    assert_eq!(scene, s);
}

#[test]
fn full_size_default_scene_smoke() {
    // The seed's rod on the seed's camera: truth and a few rows through a profile.
    let s = Scene::default();
    let r = RowRenderer::new(&s).expect("renderer");
    let t = r.truth();
    assert_eq!((t.image_width, t.image_height), (5480, 3648));
    assert!((25.146..=25.303).contains(&t.pitch_diameter_mm));
    // 65.2 mm of field / 2.54 mm pitch: 24 or 25 complete teeth per profile.
    let up = t.complete_teeth(ProfileSide::Upper).count();
    let lo = t.complete_teeth(ProfileSide::Lower).count();
    assert!(
        (24..=26).contains(&up) && (24..=26).contains(&lo),
        "{up} {lo}"
    );
    // Helix: below an upper crest lies a lower root, so the dark run through a crest
    // is (D + d) / 2 / s = 25.342 / 0.0119 = 2129.6 px.
    let mut col = Vec::new();
    let mut row = vec![0u8; 5480];
    let x = t.teeth[t.teeth.len() / 4].crest_point_px[0].round() as usize;
    for y in (0..3648).step_by(4) {
        r.render_row(y, &mut row);
        col.push(row[x]);
    }
    let dark = col.iter().filter(|v| **v < 125).count() as f64 * 4.0;
    let want = 0.5 * (t.major_diameter_mm + t.minor_diameter_mm) / t.mm_per_px;
    assert!(
        (dark - want).abs() < 8.0,
        "dark run {dark} px at a crest, want {want:.1}"
    );
}

#[test]
#[ignore = "timing: cargo test --release -p threadcam-hil-sim -- --ignored --nocapture"]
fn full_frame_timing() {
    for view in [View::Flat, View::Telecentric, View::Pinhole] {
        let mut s = Scene::default();
        s.camera.view = view;
        let t0 = std::time::Instant::now();
        let r = RowRenderer::new(&s).expect("renderer");
        let t1 = t0.elapsed();
        let mut row = vec![0u8; 5480];
        for y in 0..r.height() {
            r.render_row(y, &mut row);
        }
        println!(
            "{view:?}: setup (outline + truth) {:.0} ms, frame {:.0} ms",
            t1.as_secs_f64() * 1e3,
            t0.elapsed().as_secs_f64() * 1e3
        );
    }
    let mut s = Scene::default();
    s.contamination.dust = 20;
    s.contamination.oil = 10;
    s.contamination.particles = 20;
    for noise in [0.0, 1.0] {
        let mut s = s.clone();
        s.camera.noise = noise;
        s.contamination = Contamination::none();
        let t0 = std::time::Instant::now();
        let _ = render(&s).expect("render");
        println!(
            "clean, noise {noise}: {:.0} ms",
            t0.elapsed().as_secs_f64() * 1e3
        );
    }
    let t0 = std::time::Instant::now();
    let (img, truth) = render(&s).expect("render");
    let dt = t0.elapsed();
    println!(
        "full frame {}x{} with {} contaminants: {:.0} ms ({:.1} Mpx/s)",
        img.width(),
        img.height(),
        truth.contaminants.len(),
        dt.as_secs_f64() * 1e3,
        (img.width() * img.height()) as f64 / dt.as_secs_f64() / 1e6
    );
}
#[test]
fn row_renderer_can_be_shared_across_threads() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<RowRenderer>();
}

/// FNV-1a 64 of a frame's bytes.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The scenes whose flat-view frames are pinned by [`flat_view_is_bit_identical_to_the_old_renderer`].
fn pinned_flat_scenes() -> Vec<Scene> {
    let a = small_scene();
    let mut b = small_scene();
    b.camera.tilt_deg = [3.0, -2.0];
    b.camera.perspective = [2e-5, -1e-5];
    b.camera.noise = 2.0;
    b.camera.vignetting = 0.08;
    b.contamination.dust = 3;
    b.contamination.oil = 2;
    b.contamination.particles = 2;
    b.thread.start_mm = Some(-1.7);
    b.thread.end_mm = Some(2.2);
    b.thread.half_angle_left_deg = 27.0;
    let mut c = small_scene();
    c.camera.lens = Some(Lens::centred(
        600,
        520,
        3000.0,
        [-0.05, 0.01, 1e-4, -2e-4, 0.0],
    ));
    c.camera.noise = 1.0;
    vec![a, b, c]
}

#[test]
fn flat_view_is_bit_identical_to_the_old_renderer() {
    // FNV-1a of the frames rendered by the renderer before the 3-D views existed
    // (commit 9af8d09), for the same scenes.
    let pinned = [
        0x925459c4c4c764f1_u64,
        0x55930d71663d8079,
        0x3c7087d43eb5c5b3,
    ];
    for (i, s) in pinned_flat_scenes().iter().enumerate() {
        assert_eq!(s.camera.view, View::Flat);
        let (img, _) = render(s).expect("render");
        assert_eq!(fnv1a(img.as_raw()), pinned[i], "scene {i}");
    }
}

/// `shot`: each pixel's noise has the variance `noise^2 + shot v` of its expected
/// level `v` (photon noise), measured over whole rows of backlight and of shadow
/// against the noiseless rows (rounding adds 1/12).
#[test]
fn shot_noise_has_the_variance_of_the_level() {
    let mut scene = Scene::default();
    scene.camera.noise = 1.5;
    scene.camera.shot = 0.4;
    scene.camera.vignetting = 0.0;
    let r = RowRenderer::new(&scene).unwrap();
    let w = r.width() as usize;
    let (mut sum, mut expected, mut n) = (0.0, 0.0, 0.0);
    let (mut bright, mut dark) = (0, 0);
    for y in (0..r.height()).step_by(40) {
        let mut out = vec![0u8; w];
        let mut lin = vec![0.0; w];
        r.render_row(y, &mut out);
        r.render_row_linear(y, &mut lin);
        for (&o, &v) in out.iter().zip(&lin) {
            // Flat levels only (not an edge), away from the clamp at 0 and 255.
            if (v - 230.0).abs() < 0.01 || (v - 20.0).abs() < 0.01 {
                let d = f64::from(o) - v;
                sum += d * d;
                expected += 1.5 * 1.5 + 0.4 * v + 1.0 / 12.0;
                n += 1.0;
                if v > 100.0 { bright += 1 } else { dark += 1 }
            }
        }
    }
    assert!(bright > 10_000 && dark > 10_000, "{bright} {dark}");
    let ratio = sum / expected;
    assert!(
        (ratio - 1.0).abs() < 0.02,
        "variance ratio {ratio} over {n} pixels"
    );
}
