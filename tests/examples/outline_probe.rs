//! Issue 17 probe: renders one scene (the seed's rod by default, or a `--scene`
//! JSON) and measures it planar and with the helix model, against the axial-section
//! truth.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example outline_probe -- [SCENE.json]
//! ```

use threadcam_hil_sim::render::{Scene, render};
use threadcam_host::measure::{HelixOptions, measure_grey_with};
use threadcam_protocol::AxisMode;
use threadcam_tests::sweep::truth_mapping;

fn main() {
    let scene: Scene = match std::env::args().nth(1) {
        Some(p) => serde_json::from_str(&std::fs::read_to_string(p).expect("scene file"))
            .expect("scene JSON"),
        None => Scene::default(),
    };
    let (img, truth) = render(&scene).expect("valid scene");
    let map = truth_mapping(&truth);
    for planar in [true, false] {
        let opts = HelixOptions {
            planar,
            ..HelixOptions::default()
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
}
