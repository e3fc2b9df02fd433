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
    if std::env::var_os("DUMP").is_some() {
        img.save(format!(
            "/tmp/dump_{}_{}_{}.png",
            scene.contamination.dust, scene.contamination.oil, scene.seed
        ))
        .unwrap();
    }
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
        if std::env::var_os("DUMP").is_some() && best > 0.15 {
            let l = &v.lines[t.left as usize];
            let r = &v.lines[t.right as usize];
            eprintln!(
                "  bad tooth {:?} apex ({ax:.1},{ay:.1}) err {best:.2}; left n {} frag {} c ({:.1},{:.1}); right n {} frag {} c ({:.1},{:.1})",
                t.side,
                l.points,
                l.fragments,
                l.centroid.x_q8 as f64 / 256.0,
                l.centroid.y_q8 as f64 / 256.0,
                r.points,
                r.fragments,
                r.centroid.x_q8 as f64 / 256.0,
                r.centroid.y_q8 as f64 / 256.0
            );
        }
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

fn report(name: &str, scene: &Scene, config: &Config) -> ApexErrors {
    let (e, v) = apex_errors(scene, config);
    eprintln!(
        "{name}: teeth {} (truth complete {}), apex rms {:.4} px, max {:.4} px; lines {}; axis {:?}; {:?}",
        e.found,
        e.complete_truth,
        e.rms_px,
        e.max_px,
        v.lines.len(),
        v.axis,
        v.counters
    );
    e
}

#[test]
fn explore() {
    let mut s = small_scene();
    s.camera.blur_px = 1.5;
    s.camera.noise = 4.0;
    report("blur1.5 noise4", &s, &Config::default());
    for (name, d, o, p) in [
        ("dust", 20, 0, 0),
        ("oil", 0, 4, 0),
        ("particles", 0, 0, 20),
    ] {
        let mut c = s.clone();
        c.contamination.dust = d;
        c.contamination.oil = o;
        c.contamination.particles = p;
        for seed in 1..4 {
            c.seed = seed;
            report(&format!("{name} seed {seed}"), &c, &Config::default());
        }
    }
    let mut t = small_scene();
    t.camera.axis_angle_deg = 5.0;
    report("tilt 5", &t, &Config::default());
    t.camera.axis_angle_deg = -5.0;
    report("tilt -5", &t, &Config::default());
    let mut v = small_scene();
    v.camera.width = 2600;
    v.camera.height = 1400;
    v.camera.axis_angle_deg = 90.0;
    report("vertical", &v, &Config::default());
    let mut f = Scene::default();
    f.camera.blur_px = 1.5;
    f.camera.noise = 4.0;
    f.contamination.dust = 40;
    f.contamination.oil = 8;
    f.contamination.particles = 40;
    report("full frame dirty", &f, &Config::default());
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
