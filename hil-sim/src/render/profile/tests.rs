//! Tests of [`super`] (`profile.rs`).

use super::*;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn default_is_the_seed_sucker_rod() {
    let t = ThreadParams::default();
    t.validate().expect("default valid");
    assert!(close(t.pitch_mm, 2.54, 1e-12));
    assert!(close(t.included_angle_deg(), 60.0, 1e-12));
    assert!((26.624..=26.952).contains(&t.major_mm));
    assert!(t.minor_mm <= 23.835, "minor {}", t.minor_mm);
    let pr = Profile::new(&t).expect("profile");
    let d2 = pr.pitch_diameter();
    // Seed Table 1 (labels corrected in DESIGN.md): 25.146 - 25.303.
    assert!((25.146..=25.303).contains(&d2), "pitch diameter {d2}");
    // UN basic relation: d2 = D - 0.649519 P for c = P/8, 60 degrees.
    assert!(close(
        d2,
        t.major_mm - 0.75 * UN_H_PER_P * t.pitch_mm,
        1e-12
    ));
    // Full root radius of the UNR truncation is H/6 = 0.14434 P.
    assert!(close(
        t.max_root_radius_mm(),
        UN_H_PER_P / 6.0 * t.pitch_mm,
        1e-9
    ));
}

#[test]
fn pitch_diameter_symmetric_and_asymmetric_closed_form_vs_bisection() {
    for (al, ar, c, rho) in [
        (30.0, 30.0, 0.3, 0.2),
        (10.0, 30.0, 0.2, 0.1),
        (27.5, 32.5, 0.5, 0.0),
        (14.5, 14.5, 0.6, 0.3),
    ] {
        let t = ThreadParams {
            half_angle_left_deg: al,
            half_angle_right_deg: ar,
            crest_flat_mm: c,
            root_radius_mm: rho,
            minor_mm: 23.8,
            ..ThreadParams::default()
        };
        t.validate().expect("valid");
        let pr = Profile::new(&t).expect("profile");
        let d2 = pr.pitch_diameter();
        let (tl, tr) = (al.to_radians().tan(), ar.to_radians().tan());
        let formula = t.major_mm - 2.0 * (0.5 * t.pitch_mm - c) / (tl + tr);
        assert!(close(d2, formula, 1e-12), "{al},{ar}: {d2} vs {formula}");
        // The exact ridge width at that radius is half a pitch.
        assert!(close(pr.ridge_width(0.5 * d2), 0.5 * t.pitch_mm, 1e-12));
        // And the ridge width decreases monotonically.
        let mut last = f64::INFINITY;
        for i in 0..=100 {
            let r = pr.r_min + (pr.r_maj - pr.r_min) * i as f64 / 100.0;
            let w = pr.ridge_width(r);
            assert!(w <= last + 1e-12);
            last = w;
        }
    }
}

#[test]
fn height_matches_outline_and_area() {
    let t = ThreadParams::default();
    let pr = Profile::new(&t).expect("profile");
    // Every outline primitive point has y = r(x).
    for prim in &pr.prims {
        for i in 0..=20 {
            let s = i as f64 / 20.0;
            let q = match *prim {
                Prim::Seg { a, b } => a + (b - a) * s,
                Prim::Arc { c, r, a0, a1 } => {
                    let phi = a0 + (a1 - a0) * s;
                    c + V2::new(phi.cos(), phi.sin()) * r
                }
            };
            assert!(
                close(pr.height_local(q.x), q.y, 1e-9),
                "{q:?} vs {}",
                pr.height_local(q.x)
            );
        }
    }
    // Period area: exact formula vs fine midpoint rule.
    let n = 200_000;
    let x0 = -0.5 * pr.c;
    let num: f64 = (0..n)
        .map(|i| pr.height_local(x0 + (i as f64 + 0.5) * pr.p / n as f64))
        .sum::<f64>()
        * pr.p
        / n as f64;
    assert!(
        close(pr.period_area(), num, 1e-8),
        "{} vs {num}",
        pr.period_area()
    );
}

#[test]
fn apex_lies_on_both_flank_lines() {
    let t = ThreadParams {
        half_angle_left_deg: 25.0,
        half_angle_right_deg: 35.0,
        phase_mm: 0.37,
        ..ThreadParams::default()
    };
    let pr = Profile::new(&t).expect("profile");
    for lower in [false, true] {
        let g = pr.tooth(3, lower);
        for (a, b) in [g.left, g.right] {
            assert!((g.apex - a).cross(b - a).abs() < 1e-9);
        }
        let r_apex = pr.r_maj + pr.c / (pr.tl + pr.tr);
        assert!(close(g.apex.y.abs(), r_apex, 1e-12));
        let x_expected = 0.37 + 3.0 * t.pitch_mm - 0.5 * pr.c + pr.c * pr.tl / (pr.tl + pr.tr)
            - if lower { 0.5 * t.pitch_mm } else { 0.0 };
        assert!(close(g.apex.x, x_expected, 1e-12));
        assert!(close(g.root_point.y.abs(), pr.r_min, 1e-9) || pr.rho > 0.0);
    }
}

#[test]
fn validation_rejects_nonsense() {
    let base = ThreadParams::default();
    let cases = [
        ThreadParams {
            pitch_mm: 0.0,
            ..base.clone()
        },
        ThreadParams {
            minor_mm: 27.0,
            ..base.clone()
        },
        ThreadParams {
            half_angle_left_deg: 85.0,
            ..base.clone()
        },
        ThreadParams {
            root_radius_mm: 1.0,
            ..base.clone()
        },
        ThreadParams {
            crest_flat_mm: 2.0,
            ..base.clone()
        },
        ThreadParams {
            minor_mm: 20.0,
            ..base.clone()
        },
        ThreadParams {
            pitch_mm: f64::NAN,
            ..base.clone()
        },
        ThreadParams {
            start_mm: Some(3.0),
            end_mm: Some(1.0),
            ..base.clone()
        },
    ];
    for c in cases {
        assert!(c.validate().is_err(), "{c:?}");
    }
}
