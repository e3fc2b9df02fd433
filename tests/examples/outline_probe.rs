//! Issue 17 probe: renders one scene (the seed's rod by default, or a `--scene`
//! JSON) and measures it planar and with the helix model, against the axial-section
//! truth.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example outline_probe -- [SCENE.json | sweep I [W H]]
//! ```

use std::time::Instant;
use threadcam_hil_sim::render::{Scene, render};
use threadcam_host::measure::{HelixOptions, image, measure_grey_with, measure_vision_with};
use threadcam_protocol::AxisMode;
use threadcam_tests::sweep::truth_mapping;
use threadcam_tests::sweep::{Sensor, frame_scene, truth_helix};

fn main() {
    // A scene file, or `sweep I [W H]`: frame I of the accuracy sweep.
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene: Scene = match args.first().map(String::as_str) {
        Some("sweep") => {
            let i = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(0);
            let w = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(5480);
            let h = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(3648);
            frame_scene(
                i,
                Sensor {
                    width: w,
                    height: h,
                },
            )
        }
        Some(p) => serde_json::from_str(&std::fs::read_to_string(p).expect("scene file"))
            .expect("scene JSON"),
        None => Scene::default(),
    };
    // `PROBE_FLAT=1`: the same scene as a flat profile (the old model), for comparison.
    let mut scene = scene;
    if std::env::var_os("PROBE_FLAT").is_some() {
        scene.camera.view = threadcam_hil_sim::render::View::Flat;
        scene.camera.camera_tilt_deg = [0.0, 0.0];
    }
    // `PROBE_NOTILT=1`: without the telecentric view's tilt.
    if std::env::var_os("PROBE_NOTILT").is_some() {
        scene.camera.tilt_deg = [0.0, 0.0];
    }
    let (img, truth) = render(&scene).expect("valid scene");
    let map = truth_mapping(&truth);
    for planar in [true, false] {
        let opts = HelixOptions {
            planar,
            ..truth_helix(&truth)
        };
        let m = measure_grey_with(&img, AxisMode::Auto, &map, &opts).expect("measured");
        let p = &m.params;
        let e = |v: Option<threadcam_host::measure::Estimate>, t: f64| {
            v.map_or(f64::NAN, |v| (v.value - t) * 1e3)
        };
        println!(
            "{:7} pitch {:+8.3} um  major {:+8.3}  minor {:+8.3}  pd {:+8.3} um  angle {:+7.4} deg  {:.1} ms  corr {:?}",
            if planar { "planar" } else { "helix" },
            e(p.pitch, truth.pitch_mm),
            e(p.major_diameter, truth.major_diameter_mm),
            e(p.minor_diameter, truth.minor_diameter_mm),
            e(p.pitch_diameter, truth.pitch_diameter_mm),
            p.flank_angle
                .map_or(f64::NAN, |v| v.value - truth.included_angle_deg),
            m.elapsed_ms,
            m.outline_correction
        );
    }
    // The model's own cost: the parameters from the same features, 15 times.
    let vision = image::run(&img, AxisMode::Auto).expect("pipeline");
    for planar in [true, false] {
        let opts = HelixOptions {
            planar,
            ..truth_helix(&truth)
        };
        let mut t: Vec<f64> = (0..15)
            .map(|_| {
                let t0 = Instant::now();
                let _ =
                    measure_vision_with(vision.clone(), img.width(), img.height(), &map, t0, &opts);
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        t.sort_by(f64::total_cmp);
        println!(
            "{:7} parameters from the features: best {:.2} ms, median {:.2} ms",
            if planar { "planar" } else { "helix" },
            t[0],
            t[7]
        );
        // elapsed_ms as `threadcam measure` reports it: pipeline + parameters.
        let mut e: Vec<f64> = (0..15)
            .filter_map(|_| measure_grey_with(&img, AxisMode::Auto, &map, &opts).ok())
            .map(|m| m.elapsed_ms)
            .collect();
        e.sort_by(f64::total_cmp);
        if let (Some(best), Some(med)) = (e.first(), e.get(e.len() / 2)) {
            println!(
                "{:7} elapsed_ms (pipeline + parameters), 15 runs: best {best:.2} ms, median {med:.2} ms",
                if planar { "planar" } else { "helix" }
            );
        }
    }
}
