//! Issue 17 probe: included-angle error of the device's flank fits on flat profiles
//! (no helix, no noise, no contamination) against blur and pixels per pitch.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example angle_probe -- [MAJOR PITCH]
//! ```

use threadcam_hil_sim::render::{Scene, View, render};
use threadcam_host::measure::{HelixOptions, measure_grey_with};
use threadcam_protocol::AxisMode;
use threadcam_tests::sweep::truth_mapping;

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (d, p) = (
        args.first().copied().unwrap_or(12.0),
        args.get(1).copied().unwrap_or(1.75),
    );
    let root_r = args.get(2).copied().unwrap_or(0.125);
    println!("M{d} x {p}, root radius {root_r} P; flat view, noise 0, 2740 x 1824");
    println!("px/pitch  blur   angle err  left err  right err (deg)   major  minor  pd (um)");
    for ppp in [48.0, 60.0, 80.0, 120.0, 200.0] {
        for blur in [0.3, 0.8, 1.2, 1.5] {
            let mut s = Scene::default();
            s.thread.major_mm = d;
            s.thread.pitch_mm = p;
            s.thread.minor_mm = d - 1.226_869 * p;
            s.thread.crest_flat_mm = p / 8.0;
            s.thread.root_radius_mm = root_r * p;
            s.thread.phase_mm = 0.3 * p;
            s.camera.width = 2740;
            s.camera.height = 1824;
            s.camera.mm_per_px = p / ppp;
            if d / s.camera.mm_per_px > 1700.0 {
                continue;
            }
            s.camera.axis_angle_deg = 1.3;
            s.camera.view = View::Flat;
            s.camera.blur_px = blur;
            s.camera.noise = 0.0;
            let (img, truth) = render(&s).expect("scene");
            let map = truth_mapping(&truth);
            let opts = HelixOptions {
                planar: true,
                ..HelixOptions::default()
            };
            let m = match measure_grey_with(&img, AxisMode::Auto, &map, &opts) {
                Ok(m) => m,
                Err(e) => {
                    println!("{ppp:8.0} {blur:5.2}  {e}");
                    continue;
                }
            };
            let q = &m.params;
            let v = |e: Option<threadcam_host::measure::Estimate>, t: f64| {
                e.map_or(f64::NAN, |e| e.value - t)
            };
            println!(
                "{ppp:8.0} {blur:5.2}  {:+9.4}  {:+8.4}  {:+8.4}   {:+6.2} {:+6.2} {:+6.2}",
                v(q.flank_angle, truth.included_angle_deg),
                v(q.half_angle_left, truth.included_angle_deg / 2.0),
                v(q.half_angle_right, truth.included_angle_deg / 2.0),
                v(q.major_diameter, truth.major_diameter_mm) * 1e3,
                v(q.minor_diameter, truth.minor_diameter_mm) * 1e3,
                v(q.pitch_diameter, truth.pitch_diameter_mm) * 1e3,
            );
        }
    }
}
