//! Unit tests of the internal-rig calibration's plane fits.

use super::laser::tls_plane;
use super::mirror::{bisector_plane, pair_rms};
use super::*;

#[test]
fn tls_plane_recovers_a_plane_and_flags_collinear_points() {
    let truth =
        Plane::through(Vector3::new(0.1, 0.9, 0.4), Vector3::new(0.0, 20.0, 150.0)).unwrap();
    let n = truth.normal();
    let e1 = n.cross(&Vector3::x()).normalize();
    let e2 = n.cross(&e1);
    let c = n * truth.d;
    let pts: Vec<Vector3<f64>> = (0..50)
        .map(|i| c + e1 * (i as f64 - 25.0) + e2 * ((i % 3) as f64 * 7.0))
        .collect();
    let (p, ratio) = tls_plane(&pts).unwrap();
    assert!(normal_angle_deg(&p, &truth) < 1e-9 && (p.d - truth.d).abs() < 1e-9);
    assert!(p.d > 0.0 && ratio > 0.1);
    let line: Vec<Vector3<f64>> = (0..50).map(|i| c + e1 * i as f64).collect();
    assert!(tls_plane(&line).unwrap().1 < 1e-9);
}

#[test]
fn bisector_plane_of_mirrored_pairs_is_the_mirror_with_d_negative() {
    let m = Plane::through(
        Vector3::new(-0.7, 0.24, -0.66),
        Vector3::new(-20.0, 0.0, 190.0),
    )
    .unwrap();
    // Points on a plate perpendicular to the mirror: midpoints collinear.
    let n = m.normal();
    let u = n.cross(&Vector3::y()).normalize();
    let foot = n * m.d;
    let x: Vec<Vector3<f64>> = (0..12)
        .map(|i| foot + u * (i % 4) as f64 * 2.5 + n * (2.0 + (i / 4) as f64 * 2.5))
        .collect();
    let y: Vec<Vector3<f64>> = x.iter().map(|p| m.reflect_point(p)).collect();
    let b = bisector_plane(&x, &y).unwrap();
    assert!(b.d < 0.0);
    assert!(normal_angle_deg(&b, &m) < 1e-9);
    let s = b.normal().dot(&m.normal()).signum();
    assert!((s * b.d - m.d).abs() < 1e-9);
    assert!(pair_rms(&b, &x, &y) < 1e-9);
}

#[test]
fn camera_ray_and_projection_are_inverse() {
    let cam = CameraModel {
        k: Intrinsics {
            alpha: 3600.0,
            beta: 3590.0,
            gamma: 0.0,
            u0: 719.5,
            v0: 539.5,
        },
        dist: Distortion::from_array([-0.1, 0.05, 1e-4, -2e-4, 0.0]),
    };
    for (u, v) in [(0.0, 0.0), (719.5, 539.5), (1439.0, 1079.0), (300.0, 900.0)] {
        let r = cam.ray(u, v).unwrap();
        let (pu, pv) = cam.project(&(r * 180.0)).unwrap();
        assert!((pu - u).abs() < 1e-6 && (pv - v).abs() < 1e-6);
    }
    assert!(cam.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
}
