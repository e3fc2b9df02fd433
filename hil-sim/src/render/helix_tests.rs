//! Validation of the 3-D outline (issue 17, item 1) against closed forms and a
//! brute-force ray cast that shares nothing with the renderer's theta search.

use super::helix::{Helix, HelixOutline, Radial, Side};
use super::profile::Profile;
use super::view::{self, Proj};
use super::*;

fn cylinder(r: f64, proj: Proj) -> Helix {
    Helix {
        radial: Radial::Cylinder { r },
        phase: 0.0,
        lead: 1.0,
        hand: 1.0,
        proj,
    }
}

/// Closed form: the apparent outline of a cylinder of radius `r` (axis = world x)
/// from the pinhole centre `c`, `[low, up]` in the plate plane. In the ray plane of
/// any plate line `x = X` the cylinder's section is the disk `y^2 + z^2 <= r^2` in
/// the plane's own `(y, z)` (the plane is sheared along x, which the cylinder does
/// not see), and the projection from `(C_y, C_z)` does not involve `X`: the outline
/// is where the two tangents from `(C_y, C_z)` to that circle meet `z = 0`, the same
/// for every X. For `C = (0, 0, D)` this is `+-r D / sqrt(D^2 - r^2)`.
fn cylinder_pinhole_closed_form(r: f64, c: [f64; 3]) -> [f64; 2] {
    let (cy, cz) = (c[1], c[2]);
    let q = cy.hypot(cz);
    let alpha = (r / q).asin();
    let d0 = (-cy / q, -cz / q);
    let mut ys = [0.0; 2];
    for (k, sgn) in [-1.0, 1.0].into_iter().enumerate() {
        let (sa, ca) = (sgn * alpha).sin_cos();
        let d = (d0.0 * ca - d0.1 * sa, d0.0 * sa + d0.1 * ca);
        let t = -cz / d.1;
        ys[k] = cy + t * d.0;
    }
    [ys[0].min(ys[1]), ys[0].max(ys[1])]
}

#[test]
fn cylinder_apparent_radius_pinhole_and_telecentric() {
    let r = 12.0;
    for d in [150.0, 300.0, 800.0] {
        let c = [0.0, 0.0, d];
        let h = cylinder(r, Proj::Pin { c });
        let want = r * d / (d * d - r * r).sqrt();
        let cf = cylinder_pinhole_closed_form(r, c);
        assert!((cf[1] - want).abs() < 1e-12 && (cf[0] + want).abs() < 1e-12);
        for x in [0.0, 3.7, -20.0, 41.0] {
            let up = h.outline_y(x, Side::Up);
            let low = h.outline_y(x, Side::Low);
            assert!((up - want).abs() < 1e-10, "D {d} X {x}: {up} vs {want}");
            assert!(
                (low + want).abs() < 1e-10,
                "D {d} X {x}: {low} vs {}",
                -want
            );
        }
        // Tilted camera: the tangent closed form, still independent of X.
        for tilt in [[1.5, -2.0], [-2.0, 1.0], [0.0, 3.0]] {
            let c = view::pinhole_centre(d, tilt);
            let h = cylinder(r, Proj::Pin { c });
            let cf = cylinder_pinhole_closed_form(r, c);
            for x in [0.0, -12.5, 30.0] {
                let got = [h.outline_y(x, Side::Low), h.outline_y(x, Side::Up)];
                for k in 0..2 {
                    assert!(
                        (got[k] - cf[k]).abs() < 1e-10,
                        "D {d} tilt {tilt:?} X {x}: {got:?} vs {cf:?}"
                    );
                }
            }
        }
    }
    // Telecentric: exactly r without tilt; r sqrt(1 + (v_y / v_z)^2) with tilt.
    let h = cylinder(r, Proj::Tele { v: [0.0, 0.0, 1.0] });
    for x in [0.0, 5.0, -33.0] {
        assert!((h.outline_y(x, Side::Up) - r).abs() < 1e-12);
        assert!((h.outline_y(x, Side::Low) + r).abs() < 1e-12);
    }
    let v = view::telecentric_direction([2.0, -1.5]).expect("v");
    let h = cylinder(r, Proj::Tele { v });
    let want = r * (1.0 + (v[1] / v[2]).powi(2)).sqrt();
    for x in [0.0, 7.0] {
        assert!((h.outline_y(x, Side::Up) - want).abs() < 1e-10);
        assert!((h.outline_y(x, Side::Low) + want).abs() < 1e-10);
    }
    // The rendered polylines of the cylinder hold the closed form too.
    let c = [0.0, 0.0, 150.0];
    let o = HelixOutline::new(
        cylinder(r, Proj::Pin { c }),
        -20.0,
        20.0,
        f64::NEG_INFINITY,
        f64::INFINITY,
        1e-6,
    );
    let want = r * 150.0 / (150.0f64 * 150.0 - r * r).sqrt();
    for i in 0..50 {
        let x = -19.0 + 0.77 * i as f64;
        let up = o.up.eval(x).expect("in range");
        assert!((up - want).abs() < 1e-10);
        let (dist, _) = o.nearest(V2::new(x, want + 0.01));
        assert!((dist - 0.01).abs() < 1e-9);
    }
}

fn rod_profile(hand: Hand, starts: u32) -> Profile {
    let t = ThreadParams {
        hand,
        starts,
        ..ThreadParams::default()
    };
    Profile::new(&t).expect("profile")
}

#[test]
fn telecentric_flank_outline_matches_brute_force_and_the_flank_closed_form() {
    use std::f64::consts::TAU;
    for (hand, starts) in [(Hand::Right, 1), (Hand::Left, 1), (Hand::Right, 2)] {
        let pr = rod_profile(hand, starts);
        let h = Helix::of_profile(&pr, Proj::Tele { v: [0.0, 0.0, 1.0] });
        let lead = pr.lead * pr.hand;
        // Independent evaluation: Y(theta) = r(X - hand L theta / 2 pi - phase) cos theta
        // (telecentric without tilt: the ray plane is x = X), sampled every 1e-6 rad.
        let brute = |x: f64| {
            let n = 1_000_000;
            (0..=n)
                .map(|i| {
                    let t = -0.5 + i as f64 * 1e-6;
                    pr.height_local(x - lead * t / TAU - pr.phase) * t.cos()
                })
                .fold(f64::NEG_INFINITY, f64::max)
        };
        // Points across a period: flanks, crest, root.
        for k in 0..12 {
            let x = 0.013 + pr.p * k as f64 / 12.0;
            let got = h.outline_y(x, Side::Up);
            let b = brute(x);
            assert!(
                got >= b - 1e-10 && got <= b + 2e-6,
                "{hand:?} {starts} X {x}: {got} vs brute {b}"
            );
        }
        // Closed form on a straight flank r(u) = r0 + m (u - u0): the outline is the
        // maximum of (A - B theta) cos theta with A = r(X - phase), B = m L hand / 2 pi,
        // at tan theta = -B / (A - B theta) (Newton on that equation).
        let (c2, r_maj) = (0.5 * pr.c, pr.r_maj);
        let m = -1.0 / pr.tr; // right flank (descending)
        let mut checked = 0;
        for k in 0..20 {
            let u = c2 + (pr.r_maj - pr.r_min) * pr.tr * (0.25 + 0.5 * k as f64 / 20.0);
            let x = u + pr.phase;
            let a = r_maj + m * (u - c2);
            let b = m * lead / TAU;
            let mut t: f64 = 0.0;
            for _ in 0..50 {
                // F(t) = (A - B t) sin t + B cos t = 0 (the derivative of Y, negated).
                let f = (a - b * t) * t.sin() + b * t.cos();
                let df = -b * t.sin() + (a - b * t) * t.cos() - b * t.sin();
                t -= f / df;
            }
            // Only where the grazing point stays on the straight flank.
            let uu = u - lead * t / TAU;
            let (lo, hi) = (c2, pr.fc_tangent_x());
            if uu <= lo + 1e-6 || uu >= hi - 1e-6 {
                continue;
            }
            let want = (a - b * t) * t.cos();
            let (got, tg) = h.outline_y_theta(x, Side::Up);
            assert!(
                (got - want).abs() < 1e-11,
                "{hand:?} {starts} u {u}: {got} vs closed form {want} (theta {tg} vs {t})"
            );
            checked += 1;
        }
        assert!(checked >= 10, "{checked} flank points checked");
    }
}

#[test]
fn oblique_outline_matches_dense_theta_brute_force() {
    // Pinhole (the ray planes sheared by kappa up to 0.1) and tilted telecentric, both
    // hands, 1 and 3 starts: the theta search against a dense scan of the
    // same boundary (4e-5 rad), each scan's best refined by golden section.
    let cases = [
        (
            Hand::Right,
            1,
            Proj::Pin {
                c: view::pinhole_centre(150.0, [1.0, -1.5]),
            },
        ),
        (
            Hand::Right,
            1,
            Proj::Pin {
                c: view::pinhole_centre(300.0, [0.0, 0.0]),
            },
        ),
        (
            Hand::Left,
            3,
            Proj::Pin {
                c: view::pinhole_centre(300.0, [0.0, 0.0]),
            },
        ),
        (
            Hand::Right,
            2,
            Proj::Tele {
                v: view::telecentric_direction([2.0, 1.5]).expect("v"),
            },
        ),
    ];
    for (hand, starts, proj) in cases {
        let pr = rod_profile(hand, starts);
        let h = Helix::of_profile(&pr, proj);
        for k in 0..25 {
            // (11.263195141: a root where two maxima 0.03 rad apart differ by 4e-5 mm.)
            let x = if k == 24 {
                11.263195141
            } else {
                (if k % 2 == 0 { 14.0 } else { -11.0 }) + pr.p * k as f64 / 24.0
            };
            for side in [Side::Up, Side::Low] {
                let sg = if side == Side::Up { 1.0 } else { -1.0 };
                let tc = if side == Side::Up {
                    0.0
                } else {
                    std::f64::consts::PI
                };
                let g = |t: f64| sg * h.seen(x, tc + t);
                let n = 35_000;
                let (mut bv, mut bt) = (f64::NEG_INFINITY, 0.0);
                for i in 0..=n {
                    let t = -0.7 + 1.4 * i as f64 / n as f64;
                    let v = g(t);
                    if v > bv {
                        (bv, bt) = (v, t);
                    }
                }
                let (mut a, mut b) = (bt - 4e-5, bt + 4e-5);
                for _ in 0..60 {
                    let c = b - 0.618_033_988_75 * (b - a);
                    let d = a + 0.618_033_988_75 * (b - a);
                    if g(c) >= g(d) {
                        b = d;
                    } else {
                        a = c;
                    }
                }
                let brute = sg * bv.max(g(0.5 * (a + b)));
                let got = h.outline_y(x, side);
                assert!(
                    (got - brute).abs() < 1e-9,
                    "{hand:?} {starts} {proj:?} X {x} {side:?}: {got} vs brute {brute}"
                );
            }
        }
    }
}

/// The brute-force ray cast: does the ray of plate point `w` touch the solid? The
/// ray is marched in depth `z` in 4 um steps over its chord through the major
/// cylinder, the 3-D inside margin `r(x - phase - hand L theta / 2 pi) - rho` is
/// taken at every step, and each local maximum within reach of the best is refined by
/// golden-section search.
fn ray_touches(h: &Helix, r_maj: f64, w: V2) -> bool {
    let margin = |z: f64| {
        let q = h.proj.ray_point(w.x, w.y, z);
        let rho = q[1].hypot(q[2]);
        let theta = q[2].atan2(q[1]);
        h.radius_at(q[0], theta) - rho
    };
    // Chord of the ray inside rho <= r_maj: q(z) is affine in z.
    let q0 = h.proj.ray_point(w.x, w.y, 0.0);
    let q1 = h.proj.ray_point(w.x, w.y, 1.0);
    let (dy, dz) = (q1[1] - q0[1], q1[2] - q0[2]);
    let (a, b, c) = (
        dy * dy + dz * dz,
        2.0 * q0[1] * dy,
        q0[1] * q0[1] - r_maj * r_maj,
    );
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return false;
    }
    let (z0, z1) = (
        (-b - disc.sqrt()) / (2.0 * a),
        (-b + disc.sqrt()) / (2.0 * a),
    );
    let n = (((z1 - z0) / 0.004).ceil() as usize).max(8);
    let dz = (z1 - z0) / n as f64;
    let vals: Vec<f64> = (0..=n).map(|i| margin(z0 + dz * i as f64)).collect();
    let best = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if best >= 0.0 {
        return true;
    }
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for i in 0..=n {
        let v = vals[i];
        let l = if i > 0 {
            vals[i - 1]
        } else {
            f64::NEG_INFINITY
        };
        let r = if i < n {
            vals[i + 1]
        } else {
            f64::NEG_INFINITY
        };
        if v < l || v < r || v < best - 0.02 {
            continue;
        }
        let (mut a, mut b) = (
            z0 + dz * i.saturating_sub(1) as f64,
            z0 + dz * (i + 1).min(n) as f64,
        );
        for _ in 0..60 {
            let c = b - g * (b - a);
            let d = a + g * (b - a);
            if margin(c) >= margin(d) {
                b = d;
            } else {
                a = c;
            }
        }
        if margin(0.5 * (a + b)) >= 0.0 {
            return true;
        }
    }
    false
}

fn small_thread(hand: Hand, starts: u32) -> ThreadParams {
    ThreadParams {
        pitch_mm: 1.0,
        major_mm: 4.0,
        minor_mm: 3.0,
        crest_flat_mm: 0.125,
        root_radius_mm: 0.08,
        phase_mm: 0.13,
        hand,
        starts,
        ..ThreadParams::default()
    }
}

fn helix_scene(view: View, hand: Hand, starts: u32) -> Scene {
    Scene {
        thread: small_thread(hand, starts),
        camera: CameraParams {
            width: 640,
            height: 520,
            mm_per_px: 0.01,
            axis_angle_deg: 2.0,
            blur_px: 1.0,
            noise: 0.0,
            vignetting: 0.0,
            view,
            ..CameraParams::default()
        },
        contamination: Contamination::none(),
        seed: 3,
    }
}

#[test]
fn renderer_signed_distance_agrees_with_a_brute_force_ray_cast() {
    let mut scenes = Vec::new();
    scenes.push(helix_scene(View::Telecentric, Hand::Right, 1));
    let mut s = helix_scene(View::Telecentric, Hand::Left, 2);
    s.camera.tilt_deg = [1.5, -2.0];
    scenes.push(s);
    let mut s = helix_scene(View::Pinhole, Hand::Right, 2);
    s.camera.camera_distance_mm = 150.0;
    s.camera.camera_tilt_deg = [1.0, 2.0];
    scenes.push(s);
    let mut s = helix_scene(View::Pinhole, Hand::Left, 1);
    s.camera.camera_distance_mm = 300.0;
    s.camera.camera_tilt_deg = [-2.0, -1.0];
    s.camera.axis_angle_deg = -15.0;
    scenes.push(s);
    // Pinhole behind a distorting lens (its K is the pinhole's): the ray of a sensor
    // pixel is the ray of its undistorted pixel.
    let mut s = helix_scene(View::Pinhole, Hand::Right, 1);
    s.camera.camera_distance_mm = 200.0;
    s.camera.camera_tilt_deg = [0.5, 1.0];
    s.camera.lens = Some(Lens::centred(
        640,
        520,
        200.0 / 0.01,
        [-60.0, 0.0, 0.0, 0.0, 0.0],
    ));
    scenes.push(s);
    let mut total = 0;
    let mut worst: f64 = 0.0;
    for s in &scenes {
        let r = RowRenderer::new(s).expect("renderer");
        let proj = s.camera.projection().expect("3-D view");
        let pr = Profile::new(&s.thread).expect("profile");
        let helix = Helix::of_profile(&pr, proj);
        let map = r.camera_map();
        let touches = |q: V2| ray_touches(&helix, pr.r_maj, map.to_world(q));
        let mut pts = Vec::new();
        for t in r.truth().teeth.iter().filter(|t| t.complete).take(8) {
            let mid = |f: [[f64; 2]; 2], a: f64| {
                V2::new(
                    f[0][0] + a * (f[1][0] - f[0][0]),
                    f[0][1] + a * (f[1][1] - f[0][1]),
                )
            };
            for a in [0.3, 0.6, 0.95] {
                pts.push(mid(t.left_flank_px, a));
                pts.push(mid(t.right_flank_px, 1.0 - a));
            }
            let h = r.camera_map();
            pts.push(h.to_pixel(V2::new(t.crest_seen_mm[0], t.crest_seen_mm[1])));
            pts.push(h.to_pixel(V2::new(t.root_seen_mm[0], t.root_seen_mm[1])));
            pts.push(h.to_pixel(V2::new(t.crest_seen_mm[0] + 0.06, t.crest_seen_mm[1])));
            pts.push(h.to_pixel(V2::new(t.root_seen_mm[0] - 0.05, t.root_seen_mm[1])));
        }
        let mut n_ok = 0;
        for (k, p0) in pts.iter().enumerate() {
            // Off the outline by -1.7 .. +2.3 px, in a spread of directions.
            let off = -1.7 + 4.0 * ((k * 7919) % 97) as f64 / 96.0;
            let p = *p0 + V2::new(0.37 * off, 0.81 * off);
            let d = r.signed_distance_px(p);
            // Outward normal (px) of the renderer's distance field, by differences.
            let e = 0.05;
            let gx = r.signed_distance_px(p + V2::new(e, 0.0))
                - r.signed_distance_px(p - V2::new(e, 0.0));
            let gy = r.signed_distance_px(p + V2::new(0.0, e))
                - r.signed_distance_px(p - V2::new(0.0, e));
            let n = V2::new(gx, gy).unit();
            // The crossing along -n: q(s) = p - s n touches for s > s*.
            let (mut lo, mut hi) = (d - 0.3, d + 0.3);
            if touches(p - n * lo) || !touches(p - n * hi) {
                continue;
            }
            while hi - lo > 2e-4 {
                let m = 0.5 * (lo + hi);
                if touches(p - n * m) {
                    hi = m;
                } else {
                    lo = m;
                }
            }
            let s_star = 0.5 * (lo + hi);
            let err = (s_star - d).abs();
            worst = worst.max(err);
            assert!(
                err < 0.005,
                "{:?} {:?} {} starts, pixel {p:?}: renderer {d:.5} px, ray cast {s_star:.5} px",
                s.camera.view,
                s.thread.hand,
                s.thread.starts
            );
            n_ok += 1;
        }
        assert!(
            n_ok * 10 >= pts.len() * 9,
            "only {n_ok} of {} points bracketed",
            pts.len()
        );
        total += n_ok;
    }
    eprintln!("{total} pixels ray cast, worst |error| {worst:.5} px");
    assert!(total >= 400, "{total} pixels checked");
}

#[test]
fn pinhole_homography_is_the_camera_and_matches_telecentric_without_tilt() {
    let mut cam = helix_scene(View::Pinhole, Hand::Right, 1).camera;
    for (axis, centre) in [(0.0, None), (17.0, Some([300.0, 200.0])), (-90.0, None)] {
        cam.axis_angle_deg = axis;
        cam.centre_px = centre;
        cam.camera_tilt_deg = [0.0, 0.0];
        cam.view = View::Pinhole;
        let hp = cam.homography().expect("pinhole H");
        cam.view = View::Telecentric;
        let ht = cam.homography().expect("telecentric H");
        // Both normalised to H[2][2] = 1: equal up to scale means equal.
        for (a, b) in hp.h.iter().flatten().zip(ht.h.iter().flatten()) {
            assert!(
                (a - b).abs() < 1e-9 * (1.0 + b.abs()),
                "{:?} vs {:?}",
                hp.h,
                ht.h
            );
        }
    }
    // With tilt: H maps the plate point where a 3-D point's ray meets z = 0 to the
    // pinhole image K R (P - C) of that point.
    cam.view = View::Pinhole;
    cam.camera_tilt_deg = [1.5, -2.5];
    cam.axis_angle_deg = 12.0;
    let h = cam.homography().expect("H");
    let c = cam.camera_centre();
    let rot = view::pinhole_rotation(c, cam.axis_angle_deg);
    let k = cam.pinhole_camera_matrix();
    let proj = Proj::Pin { c };
    for p3 in [[1.0, 2.0, 3.0], [-4.0, -1.5, -2.0], [0.3, 13.0, 0.5]] {
        let d = [p3[0] - c[0], p3[1] - c[1], p3[2] - c[2]];
        let pc: Vec<f64> = rot
            .iter()
            .map(|r| r[0] * d[0] + r[1] * d[1] + r[2] * d[2])
            .collect();
        let img = V2::new(k[0] * pc[0] / pc[2] + k[2], k[4] * pc[1] / pc[2] + k[5]);
        // The plate point on the ray: q(z) = P at depth z = P_z.
        let s = p3[2] / (p3[2] - c[2]);
        let plate = V2::new(p3[0] + s * (c[0] - p3[0]), p3[1] + s * (c[1] - p3[1]));
        let q = proj.ray_point(plate.x, plate.y, p3[2]);
        for i in 0..3 {
            assert!((q[i] - p3[i]).abs() < 1e-9);
        }
        assert!(
            (h.to_pixel(plate) - img).norm() < 1e-7,
            "{:?} vs {img:?}",
            h.to_pixel(plate)
        );
    }
    // The world origin images at the principal point, and the scale there is mm_per_px.
    let o = h.to_pixel(V2::new(0.0, 0.0));
    assert!((o - cam.centre()).norm() < 1e-9);
}

#[test]
fn polyline_is_within_tolerance_of_the_exact_outline() {
    let mut pin = helix_scene(View::Pinhole, Hand::Right, 1);
    pin.camera.camera_distance_mm = 150.0;
    pin.camera.camera_tilt_deg = [1.0, -1.0];
    // Telecentric (one period sampled and repeated), tilted, two starts.
    let mut tele = helix_scene(View::Telecentric, Hand::Left, 2);
    tele.camera.tilt_deg = [1.0, 2.0];
    for s in [pin, tele] {
        let r = RowRenderer::new(&s).expect("renderer");
        let o = r.outline.as_ref().expect("outline");
        let mut worst: f64 = 0.0;
        for i in 0..4000 {
            let x = -3.0 + 6.0 * (i as f64 + 0.377) / 4000.0;
            for (side, pl) in [(Side::Up, &o.up), (Side::Low, &o.low)] {
                let exact = o.helix.outline_y(x, side);
                let w = V2::new(x, exact);
                let mut best = (f64::INFINITY, w);
                pl.nearest(w, &mut best);
                worst = worst.max(best.0);
            }
        }
        // 0.0005 px at 0.01 mm/px.
        assert!(
            worst < 0.0005 * 0.01,
            "{:?}: polyline error {worst} mm",
            s.camera.view
        );
    }
}

#[test]
fn telecentric_default_differs_from_flat_where_the_physics_says() {
    // Seed rod, telecentric: crest and root (cylinders) seen unchanged, the flanks
    // seen outward (the ridge looks thicker, its apex higher).
    let s = Scene {
        camera: CameraParams {
            width: 800,
            height: 2400,
            ..CameraParams::default()
        },
        ..Scene::default()
    };
    let r = RowRenderer::new(&s).expect("renderer");
    let t = r.truth();
    assert_eq!(t.projection, "telecentric");
    assert_eq!(t.view_direction, Some([0.0, 0.0, 1.0]));
    for tooth in t.teeth.iter().filter(|x| x.complete) {
        assert!((tooth.crest_seen_mm[1] - tooth.crest_point_mm[1]).abs() < 1e-12);
        assert!((tooth.root_seen_mm[1] - tooth.root_point_mm[1]).abs() < 1e-12);
        let up = tooth.apex_seen_mm[1].abs() - tooth.apex_mm[1].abs();
        assert!((0.01..0.03).contains(&up), "apex seen {up} mm higher");
        assert!((tooth.apex_seen_mm[0] - tooth.apex_mm[0]).abs() < 1e-6);
    }
    // Two starts, left hand: the lower axial section is in phase with the upper one,
    // and the seen crests and roots (cylinders) sit exactly on the truth's points.
    let mut s2 = s.clone();
    s2.thread.starts = 2;
    s2.thread.hand = Hand::Left;
    let r2 = RowRenderer::new(&s2).expect("renderer");
    let t2 = r2.truth();
    assert_eq!((t2.starts, t2.hand), (2, Hand::Left));
    let lower: Vec<_> = t2.complete_teeth(ProfileSide::Lower).collect();
    assert!(!lower.is_empty());
    for tooth in t2.teeth.iter().filter(|x| x.complete) {
        assert!((tooth.crest_seen_mm[1] - tooth.crest_point_mm[1]).abs() < 1e-12);
        assert!((tooth.root_seen_mm[1] - tooth.root_point_mm[1]).abs() < 1e-12);
    }
    for l in &lower {
        // Crest centres at phase + k P (no half-pitch shift for an even start count).
        let k = (l.crest_point_mm[0] - s2.thread.phase_mm) / s2.thread.pitch_mm;
        assert!((k - k.round()).abs() < 1e-9, "lower crest at {k} pitches");
    }
    // Pinhole: magnified crest (the cylinder closed form at the crest); a 70 mm field
    // (0.05 mm/px) for the seen apexes far off the axis.
    let mut s = s;
    s.camera.view = View::Pinhole;
    s.camera.width = 1400;
    s.camera.height = 700;
    s.camera.mm_per_px = 0.05;
    let r = RowRenderer::new(&s).expect("renderer");
    let t = r.truth();
    assert_eq!(t.projection, "pinhole");
    assert_eq!(t.camera_centre_mm, Some([0.0, 0.0, 300.0]));
    let rr = 0.5 * t.major_diameter_mm;
    let want = rr * 300.0 / (300.0f64 * 300.0 - rr * rr).sqrt();
    let k = t.camera_matrix.expect("K");
    assert!((k[0] - 300.0 / 0.05).abs() < 1e-6);
    // The seen apexes move smoothly along the rod (second differences of their
    // offsets from the axial apexes below 5 um; a wrong flank crossing gives 100 um).
    for side in [ProfileSide::Upper, ProfileSide::Lower] {
        let off: Vec<[f64; 2]> = t
            .complete_teeth(side)
            .map(|x| {
                [
                    x.apex_seen_mm[0] - x.apex_mm[0],
                    x.apex_seen_mm[1] - x.apex_mm[1],
                ]
            })
            .collect();
        assert!(off.len() > 20);
        for w in off.windows(3) {
            for k in 0..2 {
                let d2 = w[2][k] - 2.0 * w[1][k] + w[0][k];
                assert!(d2.abs() < 5e-3, "{side:?}: apex offsets {w:?}");
            }
        }
    }
    for tooth in t.teeth.iter().filter(|x| x.complete) {
        // Near the axis the seen crest is the major cylinder's apparent radius (the
        // crest flat's helical band is a cylinder).
        if tooth.crest_point_mm[0].abs() < 1.0 {
            assert!((tooth.crest_seen_mm[1].abs() - want).abs() < 1e-4);
        }
    }
}

#[test]
fn helix_scene_errors() {
    let mut s = helix_scene(View::Telecentric, Hand::Right, 0);
    assert!(matches!(render(&s), Err(SceneError::Thread(_))));
    s.thread.starts = 1;
    s.camera.view = View::Pinhole;
    s.camera.tilt_deg = [1.0, 0.0];
    assert!(matches!(render(&s), Err(SceneError::Camera(_))));
    s.camera.tilt_deg = [0.0, 0.0];
    s.camera.perspective = [1e-6, 0.0];
    assert!(matches!(render(&s), Err(SceneError::Camera(_))));
    s.camera.perspective = [0.0, 0.0];
    s.camera.camera_distance_mm = -5.0;
    assert!(matches!(render(&s), Err(SceneError::Camera(_))));
    s.camera.camera_distance_mm = 2.05; // inside the 2 mm thread
    assert!(matches!(render(&s), Err(SceneError::Camera(_))));
    // A bad hand or view does not parse.
    let mut v = serde_json::to_value(helix_scene(View::Flat, Hand::Left, 1)).expect("json");
    assert_eq!(v["thread"]["hand"], "left");
    v["thread"]["hand"] = "middle".into();
    assert!(serde_json::from_value::<Scene>(v.clone()).is_err());
    v["thread"]["hand"] = "right".into();
    v["camera"]["view"] = "fisheye".into();
    assert!(serde_json::from_value::<Scene>(v).is_err());
    // A scene file without the new keys: telecentric, right hand, one start.
    let old: Scene = serde_json::from_str(r#"{"thread": {"pitch_mm": 2.0}}"#).expect("old");
    assert_eq!(old.camera.view, View::Telecentric);
    assert_eq!((old.thread.hand, old.thread.starts), (Hand::Right, 1));
}

#[test]
fn helix_views_stream_rows_and_cut_at_the_faces() {
    // Row streaming in any order equals the full frame (3-D views, contamination).
    let mut s = helix_scene(View::Pinhole, Hand::Left, 2);
    s.camera.camera_tilt_deg = [1.0, -1.0];
    s.camera.noise = 1.5;
    s.contamination.dust = 3;
    s.contamination.oil = 1;
    let (img, truth) = render(&s).expect("render");
    let r = RowRenderer::new(&s).expect("renderer");
    assert_eq!(&truth, r.truth());
    let mut row = vec![0u8; 640];
    for y in [400u32, 3, 257, 519, 128] {
        r.render_row(y, &mut row);
        let want: Vec<u8> = (0..640).map(|x| img.get_pixel(x, y).0[0]).collect();
        assert_eq!(row, want, "row {y}");
    }
    // With a lens the truth's K is the lens's.
    let mut s = helix_scene(View::Pinhole, Hand::Right, 1);
    let lens = Lens::centred(640, 520, 25_000.0, [-30.0, 0.0, 0.0, 0.0, 0.0]);
    s.camera.lens = Some(lens);
    let r = RowRenderer::new(&s).expect("renderer");
    assert_eq!(r.truth().camera_matrix, Some(lens.camera_matrix()));
    assert_eq!(r.truth().distortion, Some(lens.distortion()));
    // End faces: rod between them, background outside, the face at the 50 % level.
    let mut s = helix_scene(View::Telecentric, Hand::Right, 1);
    s.camera.axis_angle_deg = 0.0;
    s.thread.start_mm = Some(-1.6);
    s.thread.end_mm = Some(1.3);
    let r = RowRenderer::new(&s).expect("renderer");
    let h = *r.homography();
    let y = h.to_pixel(V2::new(0.0, 0.0)).y.round() as u32;
    let mut lin = vec![0.0; 640];
    r.render_row_linear(y, &mut lin);
    let x_end = h.to_pixel(V2::new(1.3, 0.0)).x;
    let x_start = h.to_pixel(V2::new(-1.6, 0.0)).x;
    for (i, v) in lin.iter().enumerate() {
        let x = i as f64;
        if x < x_start - 6.0 || x > x_end + 6.0 {
            assert!((v - 230.0).abs() < 1e-6, "background expected at {i}: {v}");
        } else if x > x_start + 6.0 && x < x_end - 6.0 {
            assert!((v - 20.0).abs() < 1e-6, "rod expected at {i}: {v}");
        }
    }
    let mid = r.linear_at_point(V2::new(x_end, y as f64));
    assert!((mid - 125.0).abs() < 1e-4, "end face level {mid}");
}
