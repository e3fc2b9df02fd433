//! Debugging aid for the issue-4 sweep: renders sweep frame `I`, measures it and
//! prints the device counters, per-tooth values and the truth.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example sweep_frame -- I [--png OUT.png]
//! CLEAN=1 FLAT=1 PSF=1 BLUR=0.8 NOISE=0 cargo run --release -p threadcam-tests --example sweep_frame -- 21
//! ```
//!
//! The scene can be changed to find what an error comes from: `CLEAN=1` no
//! contamination, `NOISE=X` the read noise, `BLUR=X` the blur (px), `AXIS=DEG` the axis angle in the image, `FLAT=1` the flat
//! axial-section view (measured planar), `PSF=1` the true 2-D blur
//! (`BlurModel::Psf`).

use threadcam_hil_sim::render::{BlurModel, View, render};
use threadcam_host::measure::measure_grey_with;
use threadcam_protocol::AxisMode;
use threadcam_tests::sweep::{Sensor, errors, frame_scene, truth_helix, truth_mapping};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let i: u32 = args.first().and_then(|a| a.parse().ok()).unwrap_or(0);
    let mut scene = frame_scene(i, Sensor::SEED);
    let env = |k: &str| std::env::var(k).ok();
    let num = |k: &str| env(k).and_then(|v| v.parse::<f64>().ok());
    if env("CLEAN").is_some() {
        scene.contamination.dust = 0;
        scene.contamination.oil = 0;
        scene.contamination.particles = 0;
    }
    if let Some(n) = num("NOISE") {
        scene.camera.noise = n;
    }
    if let Some(b) = num("BLUR") {
        scene.camera.blur_px = b;
    }
    if let Some(a) = num("AXIS") {
        scene.camera.axis_angle_deg = a;
    }
    if env("FLAT").is_some() {
        scene.camera.view = View::Flat;
    }
    if env("PSF").is_some() {
        scene.camera.blur_model = BlurModel::Psf;
    }
    let (img, truth) = render(&scene).expect("valid scene");
    if let Some(p) = args.iter().position(|a| a == "--png") {
        img.save(&args[p + 1]).expect("png written");
    }
    let m = match measure_grey_with(
        &img,
        AxisMode::Auto,
        &truth_mapping(&truth),
        &truth_helix(&truth),
    ) {
        Ok(m) => m,
        Err(e) => {
            println!("FAILED: {e}");
            return;
        }
    };
    println!("scene: {:?}", scene.camera);
    println!("counters: {:?}", m.vision.counters);
    println!(
        "axis {:?}, lines {}, teeth {}",
        m.vision.axis,
        m.vision.lines.len(),
        m.vision.teeth.len()
    );
    for (k, l) in m.vision.lines.iter().enumerate() {
        println!(
            "line {k:3} {:?} {:?} pts {:5} c ({:8.2},{:8.2}) frag {} partial {}",
            l.side,
            l.hand,
            l.points,
            l.centroid.x_q8 as f64 / 256.0,
            l.centroid.y_q8 as f64 / 256.0,
            l.fragments,
            l.partial
        );
    }
    for t in &m.vision.teeth {
        let f = |p: &Option<threadcam_protocol::Point>| {
            p.map(|p| (p.x_q8 as f64 / 256.0, p.y_q8 as f64 / 256.0))
        };
        println!(
            "dev tooth {:?} apex ({:8.2},{:8.2}) crest {:?} root {:?}",
            t.side,
            t.apex.x_q8 as f64 / 256.0,
            t.apex.y_q8 as f64 / 256.0,
            f(&t.crest),
            f(&t.root)
        );
    }
    let p = &m.params;
    println!("axis direction {:?}", p.axis_direction);
    for t in &p.teeth {
        println!(
            "{} apex ({:9.4},{:9.4}) pitch {:?} maj {:?} min {:?} pd {:?} ang {:.4} lines {} {}",
            t.side,
            t.apex_mm[0],
            t.apex_mm[1],
            t.pitch_mm.map(|v| (v - truth.pitch_mm) * 1e3),
            t.major_diameter_mm
                .map(|v| (v - truth.major_diameter_mm) * 1e3),
            t.minor_diameter_mm
                .map(|v| (v - truth.minor_diameter_mm) * 1e3),
            t.pitch_diameter_mm
                .map(|v| (v - truth.pitch_diameter_mm) * 1e3),
            t.flank_angle_deg - truth.included_angle_deg,
            t.left_line,
            t.right_line,
        );
    }
    for t in truth.teeth.iter().filter(|t| t.complete) {
        println!(
            "truth {:?} {:3} apex_mm ({:9.4},{:9.4}) apex_px ({:8.2},{:8.2}) crest_px {:?} root_px {:?}",
            t.profile,
            t.index,
            t.apex_mm[0],
            t.apex_mm[1],
            t.apex_px[0],
            t.apex_px[1],
            t.crest_point_px,
            t.root_point_px
        );
    }
    println!("{:?}", errors(i, &scene, &m, &truth));
    println!(
        "pitch {:?}\nmajor {:?}\nminor {:?}\npd {:?}\nangle {:?}",
        p.pitch, p.major_diameter, p.minor_diameter, p.pitch_diameter, p.flank_angle
    );
}
