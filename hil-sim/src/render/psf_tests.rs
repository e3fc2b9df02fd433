//! Renderer-level tests of [`BlurModel::Psf`] (the integrator's closed-form tests are
//! in [`super::psf`]).

use super::*;

/// ISO M12 x 1.75 (60 deg, crest flat P/8, root radius P/8, h3 = 0.61343 P) at
/// 0.036 mm/px with a 1.5 px blur: a crest flat of 6 px, a root flat of 2 px between
/// the fillets.
fn m12_scene(view: View, model: BlurModel) -> Scene {
    let p = 1.75;
    Scene {
        thread: ThreadParams {
            pitch_mm: p,
            major_mm: 12.0,
            minor_mm: 12.0 - 2.0 * 0.613_43 * p,
            half_angle_left_deg: 30.0,
            half_angle_right_deg: 30.0,
            crest_flat_mm: p / 8.0,
            root_radius_mm: p / 8.0,
            phase_mm: 0.11,
            ..ThreadParams::default()
        },
        camera: CameraParams {
            width: 640,
            height: 480,
            mm_per_px: 0.036,
            axis_angle_deg: 1.5,
            blur_px: 1.5,
            blur_model: model,
            noise: 0.0,
            vignetting: 0.0,
            view,
            ..CameraParams::default()
        },
        contamination: Contamination::none(),
        seed: 3,
    }
}

/// Brute-force 2-D quadrature of the Gaussian PSF times the renderer's inside test
/// over +-6 sigma: rows every `step` px (midpoint rule across them); along each row the
/// inside test is sampled every `step` px, each change of state is bisected to
/// 1e-12 px, and the row's Gaussian integral is the exact sum of `Phi` differences
/// over its outside intervals. Normalised by the same sum with `T = 1`. (A plain 2-D
/// midpoint grid errs by O(step) on edges that run along the grid: 1e-4 at 0.02 px.)
fn brute_force(r: &RowRenderer, p: V2, sigma: f64, step: f64) -> f64 {
    use super::psf::normal_cdf_precise as phi;
    // Rows along a direction 17 deg off the image axes, so that no crest, root or
    // flank runs along them.
    let (sa, ca) = 0.3_f64.sin_cos();
    let (ux, uy) = (V2::new(ca, sa), V2::new(-sa, ca));
    let big = BLUR_SUPPORT_SIGMAS * sigma;
    let n = (2.0 * big / step).round() as i64;
    let h = 2.0 * big / n as f64;
    let k = 0.5 / (sigma * sigma);
    let (mut num, mut den) = (0.0, 0.0);
    for iy in 0..n {
        let dy = -big + (iy as f64 + 0.5) * h;
        let wy = (-k * dy * dy).exp();
        let t = |x: f64| r.hard_transmittance_at(p + ux * x + uy * dy);
        let mut x0 = -big;
        let mut t0 = t(x0);
        let mut row = 0.0;
        for ix in 1..=n {
            let x1 = -big + ix as f64 * h;
            let t1 = t(x1);
            if t1 != t0 {
                let (mut a, mut b) = (x1 - h, x1);
                while b - a > 1e-12 {
                    let m = 0.5 * (a + b);
                    if t(m) == t0 {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                let xc = 0.5 * (a + b);
                row += t0 * (phi(xc / sigma) - phi(x0 / sigma));
                x0 = xc;
                t0 = t1;
            }
        }
        row += t0 * (phi(big / sigma) - phi(x0 / sigma));
        num += wy * row;
        den += wy * (phi(big / sigma) - phi(-big / sigma));
    }
    num / den
}

/// A point on the outline of the flat profile at world `x`, upper profile, with the
/// pixel offset `off` along the image's -y (outward, roughly).
fn upper_outline_px(r: &RowRenderer, x: f64) -> V2 {
    let y = r.profile.upper(x);
    r.camera_map().to_pixel(V2::new(x, y))
}

#[test]
fn straight_flank_psf_equals_the_distance_model() {
    let rp = RowRenderer::new(&m12_scene(View::Flat, BlurModel::Psf)).expect("psf");
    let rd = RowRenderer::new(&m12_scene(View::Flat, BlurModel::Distance)).expect("distance");
    // Mid-flank of the right flank of an upper tooth near the image centre.
    let t = rd
        .truth()
        .teeth
        .iter()
        .filter(|t| t.profile == ProfileSide::Upper && t.complete)
        .min_by(|a, b| {
            (a.apex_px[0] - 320.0)
                .abs()
                .total_cmp(&(b.apex_px[0] - 320.0).abs())
        })
        .cloned()
        .expect("a tooth");
    let [c, e] = t.right_flank_px;
    let mid = V2::new(0.5 * (c[0] + e[0]), 0.5 * (c[1] + e[1]));
    let dir = (V2::new(e[0], e[1]) - V2::new(c[0], c[1])).unit();
    let nrm = dir.perp();
    let mut worst: f64 = 0.0;
    for k in -8..=8 {
        let q = mid + nrm * (0.37 * k as f64) + dir * 0.21;
        let td = rd.transmittance_at(q);
        let tp = rp.transmittance_at(q);
        // The fast path gives the distance model's value...
        assert_eq!(td, tp, "fast path at {k}");
        // ... and the full integral agrees with it.
        let ti = rp.psf_integral_at(q).expect("blur");
        worst = worst.max((ti - td).abs());
        assert!((ti - td).abs() < 1e-6, "offset {k}: {:.3e}", ti - td);
    }
    eprintln!("straight flank: |psf integral - distance| <= {worst:.2e}");
}

#[test]
fn fine_thread_root_and_crest_match_brute_force() {
    let rp = RowRenderer::new(&m12_scene(View::Flat, BlurModel::Psf)).expect("psf");
    let rd = RowRenderer::new(&m12_scene(View::Flat, BlurModel::Distance)).expect("distance");
    let cam = &rp.scene().camera;
    let contrast = cam.background - cam.object;
    let sigma = cam.blur_px;
    let t = rd
        .truth()
        .teeth
        .iter()
        .filter(|t| t.profile == ProfileSide::Upper && t.complete)
        .min_by(|a, b| {
            (a.apex_px[0] - 320.0)
                .abs()
                .total_cmp(&(b.apex_px[0] - 320.0).abs())
        })
        .cloned()
        .expect("a tooth");
    let root = V2::new(t.root_point_px[0], t.root_point_px[1]);
    let crest = V2::new(t.crest_point_px[0], t.crest_point_px[1]);
    // Pixels across the root (bright gap) and the crest (dark flat), along image y.
    let mut worst_bf: f64 = 0.0;
    let mut worst_dm: f64 = 0.0;
    for (name, c) in [("root", root), ("crest", crest)] {
        for k in [-3.0, -1.5, -0.5, 0.0, 0.5, 1.5, 3.0] {
            let q = c + V2::new(0.0, k);
            let tp = rp.transmittance_at(q);
            let tb = brute_force(&rp, q, sigma, 0.02);
            let td = rd.transmittance_at(q);
            worst_bf = worst_bf.max((tp - tb).abs());
            worst_dm = worst_dm.max((tp - td).abs());
            eprintln!(
                "{name} {k:+.1} px: psf {tp:.6} brute {tb:.6} distance {td:.6}; psf - brute {:+.2e}, psf - distance {:+.4} ({:+.2} grey)",
                tp - tb,
                tp - td,
                (tp - td) * contrast
            );
            assert!(
                (tp - tb).abs() < 1e-4,
                "{name} {k}: psf - brute {:.3e}",
                tp - tb
            );
        }
    }
    eprintln!(
        "M12x1.75 at 0.036 mm/px, blur 1.5 px: |psf - brute force| <= {worst_bf:.2e}, |psf - distance| up to {worst_dm:.4} ({:.2} grey levels)",
        worst_dm * contrast
    );
    assert!(worst_dm > 1e-3, "the models should differ near the root");
    // The 50 % level across the root and the crest: where it moves.
    for (name, c, up) in [("root", root, -1.0), ("crest", crest, -1.0)] {
        let level = |r: &RowRenderer, a: f64| r.transmittance_at(c + V2::new(0.0, up * a)) - 0.5;
        let cross = |r: &RowRenderer| {
            // Bracket within +-3 px of the outline point along the image y.
            let (mut a, mut b) = (-3.0, 3.0);
            let fa = level(r, a);
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if (level(r, m) > 0.0) == (fa > 0.0) {
                    a = m;
                } else {
                    b = m;
                }
            }
            0.5 * (a + b)
        };
        let (ep, ed) = (cross(&rp), cross(&rd));
        eprintln!(
            "{name}: 50 % level at {ep:+.4} px (psf) vs {ed:+.4} px (distance) along image -y: edge shift {:+.4} px",
            ep - ed
        );
    }
}

#[test]
fn telecentric_root_matches_brute_force() {
    let rp = RowRenderer::new(&m12_scene(View::Telecentric, BlurModel::Psf)).expect("psf");
    let sigma = rp.scene().camera.blur_px;
    let t = rp
        .truth()
        .teeth
        .iter()
        .filter(|t| t.profile == ProfileSide::Lower && t.complete)
        .min_by(|a, b| {
            (a.apex_px[0] - 320.0)
                .abs()
                .total_cmp(&(b.apex_px[0] - 320.0).abs())
        })
        .cloned()
        .expect("a tooth");
    let x = t.root_seen_mm[0];
    let y = rp.outline_at(x).expect("3-D outline")[0];
    let root = rp.camera_map().to_pixel(V2::new(x, y));
    let mut worst: f64 = 0.0;
    for k in [-1.5, 0.0, 1.0] {
        let q = root + V2::new(0.3, k);
        let tp = rp.transmittance_at(q);
        let tb = brute_force(&rp, q, sigma, 0.02);
        worst = worst.max((tp - tb).abs());
        assert!((tp - tb).abs() < 1e-4, "{k}: psf - brute {:.3e}", tp - tb);
    }
    eprintln!("telecentric root: |psf - brute force| <= {worst:.2e}");
}

#[test]
fn lens_and_perspective_crest_match_brute_force() {
    let mut s = m12_scene(View::Flat, BlurModel::Psf);
    s.camera.tilt_deg = [4.0, -3.0];
    s.camera.perspective = [3e-5, -2e-5];
    s.camera.lens = Some(Lens::centred(
        640,
        480,
        3000.0,
        [-0.05, 0.01, 1e-4, -2e-4, 0.0],
    ));
    let rp = RowRenderer::new(&s).expect("psf");
    let sigma = s.camera.blur_px;
    let x = 0.11 + 1.75 * 2.0;
    let c = upper_outline_px(&rp, x + 0.5 * 1.75 / 8.0);
    let mut worst: f64 = 0.0;
    for k in [-1.0, 0.0, 1.2] {
        let q = c + V2::new(0.2, k);
        let tp = rp.transmittance_at(q);
        let tb = brute_force(&rp, q, sigma, 0.02);
        let tb2 = brute_force(&rp, q, sigma, 0.01);
        eprintln!("lens {k}: psf {tp:.8} brute 0.02 {tb:.8} 0.01 {tb2:.8}");
        worst = worst.max((tp - tb).abs());
        assert!((tp - tb).abs() < 1e-4, "{k}: psf - brute {:.3e}", tp - tb);
    }
    eprintln!("lens + perspective crest corner: |psf - brute force| <= {worst:.2e}");
}

#[test]
fn blur_model_serde_and_truth() {
    // The default is not written: scene and truth JSON stay as they were.
    let s = Scene::default();
    let j = serde_json::to_string(&s).expect("json");
    assert!(!j.contains("blur_model"));
    let back: Scene = serde_json::from_str(&j).expect("parse");
    assert_eq!(back.camera.blur_model, BlurModel::Distance);
    let mut s = m12_scene(View::Flat, BlurModel::Psf);
    s.camera.width = 64;
    s.camera.height = 48;
    let r = RowRenderer::new(&s).expect("psf");
    let tj = serde_json::to_string(r.truth()).expect("truth json");
    assert!(tj.contains("\"blur_model\":\"psf\""), "{tj}");
    let back: Truth = serde_json::from_str(&tj).expect("parse truth");
    assert_eq!(back.scene.camera.blur_model, BlurModel::Psf);
}

#[test]
fn psf_frame_rows_are_deterministic_and_close_to_distance() {
    let mut sp = m12_scene(View::Flat, BlurModel::Psf);
    sp.camera.width = 200;
    sp.camera.height = 240;
    sp.camera.centre_px = Some([100.0, 240.0 - 170.0]);
    let mut sd = sp.clone();
    sd.camera.blur_model = BlurModel::Distance;
    let (ip, _) = render(&sp).expect("psf");
    let (id, _) = render(&sd).expect("distance");
    let (ip2, _) = render(&sp).expect("psf again");
    assert_eq!(ip.as_raw(), ip2.as_raw());
    let max = ip
        .as_raw()
        .iter()
        .zip(id.as_raw())
        .map(|(a, b)| (*a as i32 - *b as i32).abs())
        .max()
        .unwrap_or(0);
    let differ = ip
        .as_raw()
        .iter()
        .zip(id.as_raw())
        .filter(|(a, b)| a != b)
        .count();
    let at = ip
        .as_raw()
        .iter()
        .zip(id.as_raw())
        .position(|(a, b)| (*a as i32 - *b as i32).abs() == max)
        .unwrap_or(0);
    let (ax, ay) = ((at % 200) as f64, (at / 200) as f64);
    let rd = RowRenderer::new(&sd).expect("distance");
    let corner = rd
        .truth()
        .teeth
        .iter()
        .flat_map(|t| [t.left_flank_px[1], t.right_flank_px[0]])
        .map(|c| (c[0] - ax).hypot(c[1] - ay))
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "psf vs distance frame (200 x 240): {differ} pixels differ, by at most {max} grey levels, at ({ax}, {ay}), {corner:.2} px from a crest corner"
    );
    // A 120 deg crest corner: at its apex the true blur covers a third of the PSF
    // (T = 2/3) where the distance model gives 1/2, 35 of the 210 levels.
    assert!(max > 0 && max <= 36 && corner < 2.0);
}

/// Cost of the PSF evaluation on the default scene (telecentric): run with
/// `--ignored --nocapture` (not a timed test).
#[test]
#[ignore]
fn psf_cost_on_the_default_scene() {
    let mut s = Scene::default();
    s.camera.blur_model = BlurModel::Psf;
    s.camera.width = 548;
    let r = RowRenderer::new(&s).expect("scene");
    let psf = r.psf.expect("psf");
    let (mut n_int, mut n_fast, mut rays, mut probes) = (0usize, 0usize, 0usize, 0usize);
    let mut fast_err: f64 = 0.0;
    let t0 = std::time::Instant::now();
    for y in (0..s.camera.height).step_by(7) {
        for x in 0..s.camera.width {
            let p = V2::new(x as f64, y as f64);
            let w = r.map.to_world(p);
            let (inside, lb) = r.classify(w);
            if lb > r.margin_mm {
                continue;
            }
            let (d, n) = r.nearest_normal(w);
            let d_px = d / r.map.mm_per_px_along(p, n);
            let sd = if inside { -d_px } else { d_px };
            match r.psf_value(&psf, p, w, inside, d, sd, n, true) {
                None => {
                    n_fast += 1;
                    // Every 10th fast-path pixel: the full integral there.
                    if n_fast % 10 == 0 {
                        let full = r.psf_integral_at(p).expect("blur");
                        fast_err = fast_err.max((full - normal_cdf(sd / r.sigma)).abs());
                    }
                }
                Some(v) => {
                    n_int += 1;
                    rays += v.rays;
                    probes += v.probes;
                }
            }
        }
    }
    let dt = t0.elapsed().as_secs_f64();
    // How straight the 3-D outline is: pixels near it whose support passes the
    // straightness test at a few tolerances.
    if let Some(o) = &r.outline {
        for tol in [1e-5, 3e-5, 1e-4, 3e-4, 1e-3] {
            let (mut pass, mut all) = (0, 0);
            for y in (0..s.camera.height).step_by(7) {
                for x in 0..s.camera.width {
                    let p = V2::new(x as f64, y as f64);
                    let w = r.map.to_world(p);
                    let (_, lb) = r.classify(w);
                    if lb > r.margin_mm {
                        continue;
                    }
                    let (d, n) = r.nearest_normal(w);
                    let reach = psf.support * s.camera.mm_per_px * PSF_JACOBIAN_MARGIN;
                    if d >= reach {
                        continue;
                    }
                    all += 1;
                    if o.straight_alone(w, reach, w - n * d, n, tol * s.camera.mm_per_px) {
                        pass += 1;
                    }
                }
            }
            eprintln!("straightness {tol:.0e} px: {pass} of {all} pixels pass");
        }
    }
    eprintln!(
        "default scene (548 px wide, every 7th row): {n_fast} fast-path pixels, {n_int} integrated, {:.1} rays and {:.1} probes per integrated pixel, {:.1} probes per ray, {:.1} us per integrated pixel",
        rays as f64 / n_int.max(1) as f64,
        probes as f64 / n_int.max(1) as f64,
        probes as f64 / rays.max(1) as f64,
        1e6 * dt / n_int.max(1) as f64
    );
    eprintln!(
        "fast path vs the full integral (every 10th fast-path pixel): |difference| <= {fast_err:.2e}"
    );
}

#[test]
fn end_face_corners_match_brute_force() {
    for view in [View::Flat, View::Telecentric] {
        let mut s = m12_scene(view, BlurModel::Psf);
        s.thread.start_mm = Some(-2.3);
        s.thread.end_mm = Some(3.1);
        let rp = RowRenderer::new(&s).expect("psf");
        let sigma = s.camera.blur_px;
        let mut worst: f64 = 0.0;
        for x in [-2.3, 3.1] {
            // The face meets the upper outline: the classify test's y there.
            let y = match rp.outline_at(x) {
                Some(o) => o[1],
                None => rp.profile.upper(x),
            };
            let c = rp.camera_map().to_pixel(V2::new(x, y));
            for off in [V2::new(0.0, 0.0), V2::new(0.7, -0.4), V2::new(-1.1, 1.3)] {
                let q = c + off;
                let tp = rp.transmittance_at(q);
                let tb = brute_force(&rp, q, sigma, 0.02);
                worst = worst.max((tp - tb).abs());
                assert!(
                    (tp - tb).abs() < 1e-4,
                    "{view:?} face {x} {off:?}: psf {tp} brute {tb}"
                );
            }
        }
        eprintln!("{view:?} end-face corners: |psf - brute force| <= {worst:.2e}");
    }
}
