//! The mirror ghost predicted through the rig (`internal/src/ghost.rs`) against
//! the renderer's own ghost: on noise- and speckle-free sweep frames the estimated
//! offset, peak and width are the scene's, and the image less the modelled ghost is
//! the image rendered without one within 2 grey levels (away from the prism's ridge
//! and the frame's border, which are reported).

use threadcam_hil_sim::internal::render_internal;
use threadcam_internal::ghost::remove_ghost;
use threadcam_internal::steger::extract;
use threadcam_internal::{CentreMode, Reconstructor, StegerOptions};
use threadcam_tests::internal_sweep::{frame_scene, truth_rig};

/// Pixels this close to the prism's ridge (horizontally) are reported, not asserted:
/// centres within a few px of it do not predict the ghost (their face is ambiguous) ...
const RIDGE_MARGIN_PX: f64 = 40.0;

/// ... nor pixels this close to the image's border, where the ghost of stripe parts
/// outside the frame, or too near its border for Steger's kernels, shows.
const EDGE_MARGIN_PX: f64 = 32.0;

fn normal_mode() -> StegerOptions {
    StegerOptions {
        mode: CentreMode::Normal,
        ..StegerOptions::default()
    }
}

#[test]
fn the_predicted_ghost_is_the_rendered_one() {
    // Frames 7 and 12: 3-1/2 and 2-7/8 couplings, ghosts at 7.7 % and 8.9 %.
    for i in [7, 12] {
        let mut scene = frame_scene(i);
        scene.speckle = 0.0;
        scene.noise = 0.0;
        let (img, truth) = render_internal(&scene).unwrap();
        let rec = Reconstructor::new(&truth_rig(&truth)).unwrap();
        let e = extract(&img, &normal_mode()).unwrap();
        let (clean, g) = remove_ghost(&img, &rec, &e.points, e.stripe_sigma_px)
            .unwrap_or_else(|| panic!("frame {i}: no ghost found"));
        eprintln!("frame {i}: {g:?}");
        let sigma = scene.stripe_width_px.hypot(scene.blur_px);
        // The ghost's plane (a back-silvered face's front glass) is nearer the camera.
        assert!(
            (g.offset_mm - scene.stray_offset_mm).abs() < 0.01,
            "frame {i}: offset {} mm, scene {}",
            g.offset_mm,
            scene.stray_offset_mm
        );
        let peak = scene.stray * scene.laser_level;
        assert!(
            (g.peak - peak).abs() < 0.03 * peak,
            "frame {i}: peak {}, scene {peak}",
            g.peak
        );
        assert!(
            (g.sigma_px - 2.0 * sigma).abs() < 0.03 * 2.0 * sigma,
            "frame {i}: sigma {} px, scene {}",
            g.sigma_px,
            2.0 * sigma
        );
        // The image less the ghost against the image without one.
        let mut without = scene.clone();
        without.stray = 0.0;
        let (bare, _) = render_internal(&without).unwrap();
        // Away from the prism's ridge and the image's border.
        let w = img.width();
        let face = |x: f64, y: f64| rec.ray(x, y).and_then(|d| rec.face_of(&d)).ok();
        let (mut worst, mut before, mut at_ridge, mut at_edge) = (0i32, 0i32, 0i32, 0i32);
        for (k, ((a, b), c)) in clean
            .pixels()
            .zip(bare.pixels())
            .zip(img.pixels())
            .enumerate()
        {
            let (x, y) = (f64::from(k as u32 % w), f64::from(k as u32 / w));
            let left = (i32::from(a.0[0]) - i32::from(b.0[0])).abs();
            let ridge = face(x - RIDGE_MARGIN_PX, y) != face(x + RIDGE_MARGIN_PX, y);
            let m = EDGE_MARGIN_PX;
            let edge = x < m || y < m || x >= f64::from(w) - m || y >= f64::from(img.height()) - m;
            if edge {
                at_edge = at_edge.max(left);
            } else if ridge {
                at_ridge = at_ridge.max(left);
            } else {
                worst = worst.max(left);
                before = before.max((i32::from(c.0[0]) - i32::from(b.0[0])).abs());
            }
        }
        eprintln!(
            "frame {i}: largest grey-level difference {before} with the ghost, {worst} without \
             ({at_ridge} near the ridge, {at_edge} near the border)"
        );
        assert!(
            before as f64 > 0.9 * peak,
            "frame {i}: the ghost was {before}"
        );
        assert!(worst <= 2, "frame {i}: {worst} grey levels left");
    }
}

#[test]
fn without_a_ghost_nothing_is_removed() {
    let mut scene = frame_scene(7);
    scene.stray = 0.0;
    let (img, truth) = render_internal(&scene).unwrap();
    let rec = Reconstructor::new(&truth_rig(&truth)).unwrap();
    let e = extract(&img, &normal_mode()).unwrap();
    assert!(remove_ghost(&img, &rec, &e.points, e.stripe_sigma_px).is_none());
}
