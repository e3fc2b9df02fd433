//! The outline model against closed forms and a brute-force ray march.

use super::*;

fn rod(p: f64) -> ToothModel {
    // The seed's rod: 60 deg, d = 26.9, crest flat P/8, root radius 0.125 P.
    let t = 30f64.to_radians().tan();
    let r_maj = 13.45;
    let c = p / 8.0;
    ToothModel::new(
        0.0,
        r_maj + 0.5 * c / t,
        t,
        t,
        r_maj,
        r_maj - 17.0 / 24.0 * 0.866_025_403_784_438_6 * p,
        p,
        0.125 * p,
    )
}

fn cylinder(r: f64) -> ToothModel {
    ToothModel::new(0.0, r, 0.577, 0.577, r, r, 2.54, 0.0)
}

fn frame(eye: Eye, hand: ThreadHand) -> Frame {
    let model = HelixModel {
        eye,
        axis_plane_offset_mm: 0.0,
        hand,
        starts: 1,
        root_radius_mm: None,
    };
    Frame::new(V { x: 0.0, y: 0.0 }, V { x: 1.0, y: 0.0 }, &model, 2.54).unwrap()
}

#[test]
fn a_cylinder_under_a_pinhole_looks_r_d_over_sqrt_d2_minus_r2() {
    for d in [150.0, 300.0, 800.0] {
        let f = frame(Eye::Centre([0.0, 0.0, d]), ThreadHand::Right);
        let m = cylinder(10.0);
        let side = Side { f: &f, m, s: 1.0 };
        let got = side.outline(0.0);
        let want = 10.0 * d / (d * d - 100.0f64).sqrt();
        assert!((got - want).abs() < 1e-9, "{d}: {got} vs {want}");
        let low = Side { f: &f, m, s: -1.0 };
        assert!((low.outline(0.0) - want).abs() < 1e-9);
    }
    // Telecentric: the radius itself.
    let f = frame(Eye::Parallel([0.0, 0.0, 1.0]), ThreadHand::Right);
    let m = cylinder(10.0);
    assert!((Side { f: &f, m, s: 1.0 }.outline(3.0) - 10.0).abs() < 1e-12);
}

#[test]
fn telecentric_flank_shift_matches_the_small_angle_closed_form() {
    // A straight flank r = A + lambda phi / t under cos phi: the outline is
    // r + lambda^2 / (2 r t^2) to second order; at the pitch radius of the seed's
    // rod about 19.5 um radially (the issue's +39 um in pitch diameter).
    let f = frame(Eye::Parallel([0.0, 0.0, 1.0]), ThreadHand::Right);
    let m = rod(2.54);
    let side = Side { f: &f, m, s: 1.0 };
    let r = 12.6;
    let x = m.flank_x(r, true);
    let lam = 2.54 / std::f64::consts::TAU;
    let t = m.tr;
    let want = lam * lam / (2.0 * r * t * t);
    let got = side.outline(x) - r;
    assert!((got - want).abs() < 0.03 * want, "{got} vs {want}");
    // Independent brute force: the max of R(x - lambda phi) cos phi on a 1e-6 grid.
    let mut best = f64::NEG_INFINITY;
    let mut phi = -0.3;
    while phi < 0.3 {
        best = best.max(m.radius(x - lam * phi) * phi.cos());
        phi += 1e-6;
    }
    assert!((side.outline(x) - best).abs() < 1e-9);
    // A left-hand thread looks the same square on.
    let fl = frame(Eye::Parallel([0.0, 0.0, 1.0]), ThreadHand::Left);
    let left = Side { f: &fl, m, s: 1.0 };
    assert!((left.outline(x) - side.outline(x)).abs() < 1e-12);
}

/// An independent ray march: does the 3-D ray through plate point `(x, y)` (thread
/// frame) touch the solid of `side`? The plain inside margin of the helicoid,
/// `rho - R(x - lambda theta)`, marched in 0.5 um steps of z through the thread,
/// its least value refined by golden section (a sharp crest edge is touched over
/// less than a step).
fn ray_hits(side: &Side<'_>, x: f64, y: f64) -> bool {
    let f = side.f;
    let zp = f.zp;
    let margin = |z: f64| {
        let (px, py) = match f.eye {
            Eye::Parallel(v) => (x + v[0] / v[2] * (z - zp), y + v[1] / v[2] * (z - zp)),
            Eye::Centre(c) => {
                let s = (z - zp) / (c[2] - zp);
                (x + s * (c[0] - x), y + s * (c[1] - y))
            }
        };
        let rho = (py * py + z * z).sqrt();
        let mut th = z.atan2(py);
        if side.s < 0.0 {
            th -= std::f64::consts::PI * th.signum();
        }
        if th.abs() < 1.5 {
            rho - side.m.radius(px - f.lambda * th)
        } else {
            f64::INFINITY
        }
    };
    let r = side.m.r_maj + 0.01;
    let h = 5e-4;
    let n = (2.0 * r / h) as usize;
    let (mut best, mut bz) = (f64::INFINITY, 0.0);
    for i in 0..=n {
        let z = -r + i as f64 * h;
        let g = margin(z);
        if g <= 0.0 {
            return true;
        }
        if g < best {
            (best, bz) = (g, z);
        }
    }
    let (mut a, mut b) = (bz - h, bz + h);
    let k = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (c, d) = (b - k * (b - a), a + k * (b - a));
        if margin(c) < margin(d) {
            b = d;
        } else {
            a = c;
        }
    }
    margin(0.5 * (a + b)) <= 0.0
}

#[test]
fn the_outline_agrees_with_a_brute_force_ray_march() {
    let m = rod(2.54);
    let cases = [
        (Eye::Parallel([0.0, 0.0, 1.0]), ThreadHand::Right, 1, 0.0),
        (Eye::Parallel([0.03, -0.02, 1.0]), ThreadHand::Left, 2, 0.0),
        (Eye::Centre([0.0, 0.0, 300.0]), ThreadHand::Right, 1, 0.0),
        (Eye::Centre([-20.0, 4.0, 150.0]), ThreadHand::Right, 1, 0.0),
        (Eye::Centre([25.0, -3.0, 200.0]), ThreadHand::Left, 1, 0.0),
        (Eye::Centre([10.0, 0.0, 250.0]), ThreadHand::Right, 3, 0.0),
        (Eye::Centre([10.0, 0.0, 250.0]), ThreadHand::Right, 1, 0.4),
    ];
    for (eye, hand, starts, offset) in cases {
        let model = HelixModel {
            eye,
            axis_plane_offset_mm: offset,
            hand,
            starts,
            root_radius_mm: None,
        };
        let f =
            Frame::new(V { x: 0.0, y: 0.0 }, V { x: 1.0, y: 0.0 }, &model, 2.54).expect("frame");
        for s in [1.0, -1.0] {
            let side = Side { f: &f, m, s };
            // Flanks, the crest, the root's centre and its fillet.
            for x in [
                m.flank_x(12.6, true),
                m.flank_x(12.9, false),
                0.0,
                1.27,
                1.0,
            ] {
                let want = {
                    let (mut lo, mut hi) = (m.r_min - 0.5, m.r_maj + 0.5);
                    for _ in 0..36 {
                        let mid = 0.5 * (lo + hi);
                        if ray_hits(&side, x, s * mid) {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    0.5 * (lo + hi)
                };
                let got = side.outline(x);
                assert!(
                    (got - want).abs() < 2e-6,
                    "{eye:?} {hand:?} {starts} side {s} x {x}: {got} vs ray march {want}"
                );
            }
        }
    }
}
