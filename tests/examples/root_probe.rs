//! Issue 17 probe: how the lens's 2-D blur moves the measured minor and major diameter
//! and the included angle of an external thread, against the distance blur model.
//!
//! Renders a flat ISO 68-1 profile (crest flat P/8, root radius 0.125 P, no noise, no
//! vignetting, no contamination) at each px-per-pitch and blur given, once with the
//! distance model (`Phi(distance)`, exact for a straight edge only) and once with the
//! true 2-D convolution (`BlurModel::Psf`), measures it in process (the device
//! pipeline with the flank end trim, then the planar method) and prints the errors
//! beside the first-order curvature shift of a blurred concave arc, `sigma^2 / 2R`
//! (R the root radius in px), as a diameter in um.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example root_probe -- [M] [PX_PER_PITCH,..] [BLUR,..]
//! cargo run --release -p threadcam-tests --example root_probe -- 12 36,48,72,120 0.8,1.2,1.5
//! ```

use threadcam_hil_sim::render::{BlurModel, Scene, View, render};
use threadcam_protocol::AxisMode;
use threadcam_tests::sweep::{ISO_THREADS, truth_helix, truth_mapping};

fn list(a: Option<&String>, d: &[f64]) -> Vec<f64> {
    a.map(|s| s.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| d.to_vec())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let m: f64 = args.first().and_then(|a| a.parse().ok()).unwrap_or(12.0);
    let (d, p) = ISO_THREADS
        .iter()
        .copied()
        .find(|t| t.0 == m)
        .expect("an ISO size of the sweep (8, 10, 12, 16, 20, 24, 30, 36)");
    let ppps = list(args.get(1), &[36.0, 48.0, 72.0, 120.0]);
    let blurs = list(args.get(2), &[0.8, 1.2, 1.5]);
    println!("M{m} x {p}: errors um (minor, major) and deg (angle); sigma^2/2R as a diameter");
    println!(
        "px/pitch  blur  | distance: minor  major  angle | psf: minor  major  angle | 2 sigma^2/2R um"
    );
    for &ppp in &ppps {
        for &blur in &blurs {
            let mut row = format!("{ppp:8.0}  {blur:4.2}  |");
            let mm = p / ppp;
            for model in [BlurModel::Distance, BlurModel::Psf] {
                let mut s = Scene::default();
                s.thread.major_mm = d;
                s.thread.pitch_mm = p;
                s.thread.minor_mm = d - 1.226_869 * p;
                s.thread.crest_flat_mm = p / 8.0;
                s.thread.root_radius_mm = 0.125 * p;
                s.thread.phase_mm = 0.3 * p;
                s.camera.mm_per_px = mm;
                s.camera.width = ((22.0 * ppp) as u32).min(5480);
                s.camera.height = ((d * 1.4 / mm) as u32).min(3648);
                s.camera.axis_angle_deg = 1.3;
                s.camera.view = View::Flat;
                s.camera.blur_px = blur;
                s.camera.blur_model = model;
                s.camera.noise = 0.0;
                s.camera.vignetting = 0.0;
                s.contamination.dust = 0;
                s.contamination.oil = 0;
                s.contamination.particles = 0;
                let (img, t) = render(&s).expect("a valid scene");
                let r = threadcam_host::measure::measure_grey_with(
                    &img,
                    AxisMode::Auto,
                    &truth_mapping(&t),
                    &truth_helix(&t),
                );
                let Ok(r) = r else {
                    row += " failed |";
                    continue;
                };
                let q = &r.params;
                let um = |e: Option<threadcam_host::measure::Estimate>, v: f64| {
                    e.map_or("   -  ".into(), |e| format!("{:+6.2}", (e.value - v) * 1e3))
                };
                row += &format!(
                    " {} {} {} |",
                    um(q.minor_diameter, t.minor_diameter_mm),
                    um(q.major_diameter, t.major_diameter_mm),
                    q.flank_angle.map_or("   -  ".into(), |e| format!(
                        "{:+6.3}",
                        e.value - t.included_angle_deg
                    ))
                );
            }
            let r_px = 0.125 * p / mm;
            row += &format!(" {:+6.2}", 2.0 * blur * blur / (2.0 * r_px) * mm * 1e3);
            println!("{row}");
        }
    }
}
