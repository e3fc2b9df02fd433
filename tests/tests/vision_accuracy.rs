//! The device's vision pipeline (the very code the firmware runs) on frames from the
//! simulator's synthetic camera, against its exact ground truth: apex points in
//! pixels, teeth count, flank lines, axis detection, partial teeth at the border,
//! and contamination (dust, iron filings, oil films, background particles).
//!
//! Targets (issue 3): apex RMS <= 0.05 px on clean frames, <= 0.15 px with blur
//! 1.5 px, noise 4 grey levels, dust and oil; teeth count exact on clean frames.
//! Figures are printed (`cargo test --test vision_accuracy -- --nocapture`).
//!
//! The frames are flat profiles (`View::Flat`): this file tests the device's image
//! accuracy, which needs an outline with an exact apex, and a flat profile's outline is
//! the truth's straight flanks. A real (helical) thread's outline is slightly curved
//! along a flank (issue 17), so where its apex lies depends on which part of the flank
//! is fitted (the device's fits and the truth's `apex_seen_px` differ by up to 0.05 px
//! there); the helix is tested where it matters, on the measured parameters
//! (`measure.rs`, `measure_sweep.rs`). Apexes are compared with `apex_seen_px`, which
//! for a flat profile is the apex.

use threadcam_firmware::vision::pipeline::Pipeline;
use threadcam_hil_sim::render::{ProfileSide, Scene, Truth, View, render};
use threadcam_protocol::{Axis, AxisMode, Config, Roi, Side, Tooth, Vision};

/// Runs the device pipeline over a whole grey image, row by row.
fn run(img: &image::GrayImage, config: &Config) -> Vision {
    let (w, h) = img.dimensions();
    let mut p: Box<Pipeline<5480>> = Box::new(Pipeline::new());
    let roi = config.roi.unwrap_or(Roi {
        x: 0,
        y: 0,
        width: w as u16,
        height: h as u16,
    });
    p.begin(config, roi).unwrap();
    for (y, row) in img.rows().enumerate() {
        let row: Vec<u8> = row.map(|p| p.0[0]).collect();
        p.push_row(y as u16, &row);
    }
    let mut v = Vision::default();
    p.finish(&mut v);
    v
}

fn profile(side: Side) -> ProfileSide {
    match side {
        Side::Upper => ProfileSide::Upper,
        Side::Lower => ProfileSide::Lower,
    }
}

/// Distance of a found apex from the nearest true apex of its profile, px.
fn apex_error(t: &Tooth, truth: &Truth) -> f64 {
    let (ax, ay) = (t.apex.x_q8 as f64 / 256.0, t.apex.y_q8 as f64 / 256.0);
    truth
        .teeth
        .iter()
        .filter(|tt| tt.profile == profile(t.side))
        .map(|tt| ((tt.apex_seen_px[0] - ax).powi(2) + (tt.apex_seen_px[1] - ay).powi(2)).sqrt())
        .fold(f64::INFINITY, f64::min)
}

struct Outcome {
    errors: Vec<f64>,
    truth_complete: usize,
    vision: Vision,
    truth: Truth,
}

fn measure(scene: &Scene, config: &Config) -> Outcome {
    let (img, truth) = render(scene).unwrap();
    let vision = run(&img, config);
    let errors = vision.teeth.iter().map(|t| apex_error(t, &truth)).collect();
    let truth_complete = truth.teeth.iter().filter(|t| t.complete).count();
    Outcome {
        errors,
        truth_complete,
        vision,
        truth,
    }
}

fn rms(e: &[f64]) -> f64 {
    (e.iter().map(|x| x * x).sum::<f64>() / e.len().max(1) as f64).sqrt()
}

fn max(e: &[f64]) -> f64 {
    e.iter().copied().fold(0.0, f64::max)
}

/// A 1400 x 2600 window of the seed's camera (0.0119 mm/px): 5 to 6 pitches of the
/// 1-1/16in 10 TPI rod, both profiles. The renderer's defaults otherwise: blur 1 px,
/// noise 1 grey level, 8 % vignetting.
fn window() -> Scene {
    let mut s = Scene::default();
    s.camera.view = View::Flat;
    s.camera.width = 1400;
    s.camera.height = 2600;
    s
}

/// Clean scenes: phases, tilts of the axis up to 5 deg both ways, a vertical axis.
fn clean_scenes() -> Vec<(String, Scene)> {
    let mut out = vec![];
    for (i, (phase, angle)) in [
        (0.0, 0.0),
        (0.37, 2.0),
        (0.91, -3.5),
        (1.6, 5.0),
        (2.2, -5.0),
        (0.13, 0.7),
    ]
    .into_iter()
    .enumerate()
    {
        let mut s = window();
        s.seed = 100 + i as u64;
        s.thread.phase_mm = phase;
        s.camera.axis_angle_deg = angle;
        out.push((format!("phase {phase} mm, axis {angle} deg"), s));
    }
    let mut v = window();
    v.camera.width = 2600;
    v.camera.height = 1400;
    v.camera.axis_angle_deg = 90.0;
    v.thread.phase_mm = 0.5;
    out.push(("vertical axis".into(), v.clone()));
    let mut v = v.clone();
    v.camera.axis_angle_deg = 93.0;
    out.push(("vertical axis tilted 3 deg".into(), v));
    out
}

#[test]
fn clean_frames_apexes_within_0_05_px_and_teeth_count_exact() {
    let mut all = vec![];
    for (name, scene) in clean_scenes() {
        let o = measure(&scene, &Config::default());
        eprintln!(
            "{name}: teeth {} (truth {}), apex rms {:.4} px, max {:.4} px",
            o.errors.len(),
            o.truth_complete,
            rms(&o.errors),
            max(&o.errors)
        );
        if o.errors.len() != o.truth_complete {
            for t in &o.truth.teeth {
                let found = o.vision.teeth.iter().any(|f| {
                    f.side == Side::Upper
                        && t.profile == ProfileSide::Upper
                        && apex_error(f, &o.truth) < 1.0
                        && ((f.apex.x_q8 as f64 / 256.0 - t.apex_px[0]).abs() < 2.0)
                        || f.side == Side::Lower
                            && t.profile == ProfileSide::Lower
                            && ((f.apex.x_q8 as f64 / 256.0 - t.apex_px[0]).abs() < 2.0)
                });
                eprintln!(
                    "  truth {:?} {} complete {} apex {:?} left {:?} right {:?} found {found}",
                    t.profile, t.index, t.complete, t.apex_px, t.left_flank_px, t.right_flank_px
                );
            }
        }
        assert_eq!(o.errors.len(), o.truth_complete, "{name}: teeth count");
        assert!(
            !o.vision.counters.overflowed(),
            "{name}: {:?}",
            o.vision.counters
        );
        all.extend(o.errors);
    }
    let (r, m) = (rms(&all), max(&all));
    eprintln!(
        "clean: {} teeth, apex rms {r:.4} px, max {m:.4} px",
        all.len()
    );
    assert!(r <= 0.05, "apex rms {r:.4} px");
}

#[test]
fn the_full_seed_frame_is_measured_whole() {
    // 5480 x 3648 at 0.0119 mm/px: the seed's camera and rod, thread running off
    // both image edges.
    let mut full = Scene::default();
    full.camera.view = View::Flat;
    let o = measure(&full, &Config::default());
    let (r, m) = (rms(&o.errors), max(&o.errors));
    eprintln!(
        "full frame: teeth {} (truth {}), lines {}, apex rms {r:.4} px, max {m:.4} px; partial teeth rejected {}",
        o.errors.len(),
        o.truth_complete,
        o.vision.lines.len(),
        o.vision.counters.partial_teeth
    );
    assert_eq!(o.errors.len(), o.truth_complete);
    assert!(r <= 0.05, "{r}");
    assert_eq!(o.vision.axis, Some(Axis::Horizontal));
    // The thread runs off the left and right edges: the cut teeth there are
    // recognised as partial, not measured.
    assert!(
        o.vision.counters.partial_teeth >= 2,
        "{:?}",
        o.vision.counters
    );
    let w = o.truth.image_width as i32 * 256;
    for t in &o.vision.teeth {
        for l in [t.left, t.right] {
            let line = &o.vision.lines[l as usize];
            assert!(!line.partial);
            for e in line.ends {
                assert!(e.x_q8 > 4 * 256 && e.x_q8 < w - 4 * 256);
            }
        }
    }
}

#[test]
fn flank_lines_match_the_true_flanks() {
    // Each reported flank of a complete tooth against the straight part of the true
    // flank: direction, and the distance of the true segment's ends from our line.
    let o = measure(&window(), &Config::default());
    let (mut ang, mut off) = (vec![], vec![]);
    for t in &o.vision.teeth {
        let truth = o
            .truth
            .teeth
            .iter()
            .filter(|tt| tt.profile == profile(t.side))
            .min_by(|a, b| {
                let d = |tt: &&threadcam_hil_sim::render::ToothTruth| {
                    (tt.apex_px[0] - t.apex.x_q8 as f64 / 256.0).abs()
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        for (li, seg) in [
            (t.left, truth.left_flank_px),
            (t.right, truth.right_flank_px),
        ] {
            let l = &o.vision.lines[li as usize];
            let (a, b, c) = (l.sxx_q16 as f64, l.sxy_q16 as f64, l.syy_q16 as f64);
            let theta = 0.5 * (2.0 * b).atan2(a - c);
            let (dx, dy) = (theta.cos(), theta.sin());
            let t_dir = (seg[1][1] - seg[0][1]).atan2(seg[1][0] - seg[0][0]);
            let mut d = (theta - t_dir).to_degrees().rem_euclid(180.0);
            if d > 90.0 {
                d = 180.0 - d;
            }
            ang.push(d);
            let (cx, cy) = (
                l.centroid.x_q8 as f64 / 256.0,
                l.centroid.y_q8 as f64 / 256.0,
            );
            for p in seg {
                off.push(((p[0] - cx) * -dy + (p[1] - cy) * dx).abs());
            }
        }
    }
    let (ma, mo) = (max(&ang), max(&off));
    eprintln!(
        "flank lines: {} lines, angle error max {ma:.4} deg, end offset max {mo:.4} px",
        ang.len()
    );
    assert!(ang.len() >= 20);
    assert!(ma < 0.05, "angle error {ma} deg");
    assert!(mo < 0.06, "offset {mo} px");
}

#[test]
fn configured_axis_and_auto_detection_agree() {
    let mut v = window();
    v.camera.width = 2600;
    v.camera.height = 1400;
    v.camera.axis_angle_deg = 90.0;
    let auto = measure(&v, &Config::default());
    assert_eq!(auto.vision.axis, Some(Axis::Vertical));
    let cfg = Config {
        axis: AxisMode::Vertical,
        ..Config::default()
    };
    let fixed = measure(&v, &cfg);
    assert_eq!(fixed.vision.axis, Some(Axis::Vertical));
    assert_eq!(fixed.errors.len(), auto.errors.len());
    // Told the wrong axis, it finds nothing rather than nonsense.
    let wrong = Config {
        axis: AxisMode::Horizontal,
        ..Config::default()
    };
    assert!(measure(&v, &wrong).vision.teeth.is_empty());
}

#[test]
fn dirty_frames_apexes_within_0_15_px() {
    // Blur 1.5 px, noise 4 grey levels, dust and iron filings on flanks and crests,
    // oil films along flanks, particles in the background; seeded.
    let mut all = vec![];
    let (mut found, mut truth) = (0, 0);
    for seed in 1..=8u64 {
        let mut s = window();
        s.seed = seed;
        s.thread.phase_mm = 0.31 * seed as f64;
        s.camera.axis_angle_deg = [0.0, 2.5, -4.0, 1.0, -1.5, 4.5, -2.0, 3.0][seed as usize - 1];
        s.camera.blur_px = 1.5;
        s.camera.noise = 4.0;
        s.contamination.dust = 20;
        s.contamination.oil = 4;
        s.contamination.particles = 20;
        let o = measure(&s, &Config::default());
        let c = &o.vision.counters;
        eprintln!(
            "dirty seed {seed}: teeth {} of {}, apex rms {:.4} px, max {:.4} px; rejected: fragments {}, short flanks {}, irregular {}, width {}",
            o.errors.len(),
            o.truth_complete,
            rms(&o.errors),
            max(&o.errors),
            c.rejected_fragments,
            c.short_flanks,
            c.irregular_teeth,
            c.rejected_width
        );
        // No false teeth: every reported apex is a real one.
        assert!(max(&o.errors) < 0.5, "seed {seed}: {:?}", o.errors);
        found += o.errors.len();
        truth += o.truth_complete;
        all.extend(o.errors);
    }
    let (r, m) = (rms(&all), max(&all));
    eprintln!("dirty: {found} of {truth} teeth measured, apex rms {r:.4} px, max {m:.4} px");
    assert!(r <= 0.15, "apex rms {r:.4} px");
    // Contaminated teeth are rejected, not measured wrong; most survive.
    assert!(found * 10 >= truth * 7, "{found} of {truth}");
}
