//! The device's vision pipeline on rendered frames against the renderer's exact
//! truth: apex points in pixels, teeth count.

use threadcam_firmware::vision::pipeline::Pipeline;
use threadcam_hil_sim::render::{ProfileSide, Scene, render};
use threadcam_protocol::{Config, Roi, Side, Vision};

/// Runs the device pipeline over a whole grey image.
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

struct ApexErrors {
    found: usize,
    complete_truth: usize,
    rms_px: f64,
    max_px: f64,
}

fn apex_errors(scene: &Scene, config: &Config) -> (ApexErrors, Vision) {
    let (img, truth) = render(scene).unwrap();
    let v = run(&img, config);
    let mut errs = vec![];
    for t in &v.teeth {
        let (ax, ay) = (t.apex.x_q8 as f64 / 256.0, t.apex.y_q8 as f64 / 256.0);
        let side = match t.side {
            Side::Upper => ProfileSide::Upper,
            Side::Lower => ProfileSide::Lower,
        };
        let best = truth
            .teeth
            .iter()
            .filter(|tt| tt.profile == side)
            .map(|tt| ((tt.apex_px[0] - ax).powi(2) + (tt.apex_px[1] - ay).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min);
        errs.push(best);
    }
    let n = errs.len().max(1) as f64;
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let max = errs.iter().copied().fold(0.0, f64::max);
    let complete = truth.teeth.iter().filter(|t| t.complete).count();
    (
        ApexErrors {
            found: v.teeth.len(),
            complete_truth: complete,
            rms_px: rms,
            max_px: max,
        },
        v,
    )
}

fn small_scene() -> Scene {
    let mut s = Scene::default();
    s.camera.width = 1400;
    s.camera.height = 2600;
    s.camera.noise = 0.0;
    s.camera.blur_px = 1.0;
    s.camera.vignetting = 0.0;
    s
}

#[test]
fn clean_frame_apexes() {
    let scene = small_scene();
    let (e, v) = apex_errors(&scene, &Config::default());
    eprintln!(
        "teeth {} (truth complete {}), apex rms {:.4} px, max {:.4} px; lines {}; counters {:?}",
        e.found,
        e.complete_truth,
        e.rms_px,
        e.max_px,
        v.lines.len(),
        v.counters
    );
    assert!(e.found > 0);
}
