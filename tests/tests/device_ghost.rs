//! The mirror's ghost taken off the device's column centroids by the rig's ghost model
//! (`internal/src/device_ghost.rs`): against the renderer's exact centre line,
//! and with a model estimated as `calibrate-internal --ghost` does. (The sweep's
//! speckle-free frames against the targets: tests/measure_internal.rs.)

use threadcam_hil_sim::internal::{Feature, InternalScene, render_internal};
use threadcam_internal::{InternalRig, Reconstructor, device_centres, device_stripe_points};
use threadcam_protocol::config::StripeParams;
use threadcam_tests::internal_sweep::truth_rig;

/// Mean signed error (px, +y down) of centres against the renderer's centre line at
/// their columns, per feature (crest, flank, root), with the points matched.
fn signed_errors(
    px: &[(f64, f64)],
    truth: &threadcam_hil_sim::internal::InternalTruth,
) -> [(f64, usize); 3] {
    let mut segs: Vec<([f64; 2], [f64; 2], Feature)> = vec![];
    for side in &truth.sides {
        for pair in side.points.windows(2) {
            if pair[0].visible && pair[1].visible && pair[0].px[0] != pair[1].px[0] {
                segs.push((pair[0].px, pair[1].px, pair[0].feature));
            }
        }
    }
    let mut out = [(0.0, 0usize); 3];
    for &(x, y) in px {
        let best = segs
            .iter()
            .filter(|(a, b, _)| (a[0] - x) * (b[0] - x) <= 0.0)
            .map(|(a, b, f)| {
                let t = (x - a[0]) / (b[0] - a[0]);
                (y - (a[1] + t * (b[1] - a[1])), *f)
            })
            .min_by(|a, b| a.0.abs().total_cmp(&b.0.abs()));
        if let Some((d, f)) = best.filter(|b| b.0.abs() < 3.0) {
            out[f as usize].0 += d;
            out[f as usize].1 += 1;
        }
    }
    out.map(|(s, n)| (s / n.max(1) as f64, n))
}

/// Noise- and speckle-free frames with the default ghost (8 %, 1 mm): the device's
/// centroids are pulled by 0.034 px on the crests on average (BENCHMARKS.md, "Device
/// stripe extractor"); corrected by the truth rig's ghost model the mean errors are
/// those of frames rendered without a ghost, the method's own bias (measured -0.004,
/// -0.000, +0.005 px on crests, flanks, roots), asserted within 0.008 px.
#[test]
fn corrected_centroids_lie_on_the_centre_line() {
    for seed in [0u64, 3] {
        let scene = InternalScene {
            seed,
            phase_mm: 0.37 * seed as f64,
            truth_step_mm: 0.005,
            speckle: 0.0,
            noise: 0.0,
            ..InternalScene::default()
        };
        assert!(scene.stray > 0.0);
        let (img, truth) = render_internal(&scene).unwrap();
        let rig = truth_rig(&truth);
        assert!(rig.ghost.is_some(), "the truth rig carries the ghost");
        let rec = Reconstructor::new(&rig).unwrap();
        let params = StripeParams::default();
        let points = device_stripe_points(&img, &params).unwrap();
        let (fixed, corr) = device_centres(&points, &rec, &params, img.dimensions());
        let corr = corr.expect("a ghost model: a correction");
        let plain = Reconstructor::new(&InternalRig {
            ghost: None,
            ..rig.clone()
        })
        .unwrap();
        let (raw, none) = device_centres(&points, &plain, &params, img.dimensions());
        assert!(none.is_none());
        let (before, after) = (signed_errors(&raw, &truth), signed_errors(&fixed, &truth));
        eprintln!("seed {seed}: {corr:?}\n  before {before:?}\n  after  {after:?}");
        // Most points are moved, none by more than the ghost can pull.
        assert!(corr.corrected * 2 > points.len(), "{corr:?}");
        assert!(corr.max_shift_px < 0.3, "{corr:?}");
        for (k, name) in ["crest", "flank", "root"].iter().enumerate() {
            assert!(after[k].1 > 100, "{name}: {after:?}");
            assert!(
                after[k].0.abs() <= 0.008,
                "{name}: mean error {:+.4} px after (before {:+.4})",
                after[k].0,
                before[k].0
            );
        }
        // The crests were pulled the most: the correction removes most of it.
        assert!(
            before[0].0.abs() > 3.0 * after[0].0.abs(),
            "{before:?} {after:?}"
        );
    }
}

/// The ghost model as `calibrate-internal --ghost` estimates it, from one speckled
/// frame of the default rig (`ghost_model`: Steger's centres, the ghost through the
/// rig): near the renderer's, and as good for the device's points of another frame
/// of the rig (another phase, speckle and noise) as the renderer's own.
#[test]
fn an_estimated_ghost_model_corrects_as_well_as_the_true_one() {
    let (img, truth) = render_internal(&InternalScene::default()).unwrap();
    let exact = truth_rig(&truth);
    let true_ghost = exact.ghost.unwrap();
    let blind = InternalRig {
        ghost: None,
        ..exact.clone()
    };
    let rec = Reconstructor::new(&blind).unwrap();
    let est = threadcam_internal::ghost_model(&img, &rec)
        .unwrap()
        .expect("the default scene's ghost stands out");
    eprintln!("estimated {est:?}\ntrue      {true_ghost:?}");
    assert!(
        (est.offset_mm - true_ghost.offset_mm).abs() < 0.02,
        "{est:?}"
    );
    for (e, t) in [
        (est.peak, true_ghost.peak),
        (est.sigma_px, true_ghost.sigma_px),
        (est.stripe_sigma_px, true_ghost.stripe_sigma_px),
    ] {
        assert!((e - t).abs() < 0.1 * t, "{e} vs {t}: {est:?}");
    }
    // Another frame of the rig, measured with each model and with none.
    let other = InternalScene {
        seed: 7,
        phase_mm: 1.3,
        ..InternalScene::default()
    };
    let (img2, truth2) = render_internal(&other).unwrap();
    let params = StripeParams::default();
    let points = device_stripe_points(&img2, &params).unwrap();
    let height = |ghost| {
        let rec = Reconstructor::new(&InternalRig {
            ghost,
            ..exact.clone()
        })
        .unwrap();
        let (px, _) = device_centres(&points, &rec, &params, img2.dimensions());
        let (_, _, m) = threadcam_internal::measure_points_as(
            &px,
            &rec,
            &threadcam_internal::ProfileOptions::default(),
            Some(threadcam_internal::ImageErrors::Columns),
        )
        .unwrap();
        (m.tooth_height_mm - truth2.tooth_height_mm) * 1e3
    };
    let (with_est, with_true, without) =
        (height(Some(est)), height(Some(true_ghost)), height(None));
    eprintln!(
        "tooth height error: estimated model {with_est:+.3} um, true model {with_true:+.3} um, none {without:+.3} um"
    );
    // The speckle is the same for all three: the models' difference is what shows.
    assert!(
        (with_est - with_true).abs() < 0.5,
        "{with_est} vs {with_true}"
    );
    assert!((with_true - without) > 2.0, "{with_true} vs {without}");
}
