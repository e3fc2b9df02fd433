//! One frame of the internal-thread sweep in detail (debugging aid):
//! reconstruction of the truth pixels, the extractor against the truth centre line,
//! the parameters from the truth pixels and from the extracted points.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example internal_frame -- 3 [hessian]
//! ```

use threadcam_hil_sim::internal::render_internal;
use threadcam_internal::{
    CentreMode, ProfileOptions, Reconstructor, StegerOptions, measure_points, steger,
};
use threadcam_tests::internal_sweep::{frame_scene, truth_rig};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let i: u32 = args.iter().find_map(|a| a.parse().ok()).unwrap_or(0);
    let mode = if args.iter().any(|a| a == "hessian") {
        CentreMode::Hessian
    } else {
        CentreMode::Normal
    };
    let mut scene = frame_scene(i);
    let mut sigma = None;
    for a in &args {
        if let Some((k, v)) = a.split_once('=') {
            let v: f64 = v.parse().expect("number");
            match k {
                "speckle" => scene.speckle = v,
                "noise" => scene.noise = v,
                "stray" => scene.stray = v,
                "blur" => scene.blur_px = v,
                "width" => scene.stripe_width_px = v,
                "sigma" => sigma = Some(v),
                _ => panic!("unknown {k}"),
            }
        }
    }
    let (img, truth) = render_internal(&scene).expect("valid scene");
    let rec = Reconstructor::new(&truth_rig(&truth)).expect("rig");
    // 1. Truth pixels -> real points.
    let mut worst: f64 = 0.0;
    let mut px = vec![];
    for (k, sd) in truth.sides.iter().enumerate() {
        for p in sd.points.iter().filter(|p| p.visible) {
            let rp = rec
                .point(p.px[0], p.px[1])
                .expect("truth pixel reconstructs");
            assert_eq!(rp.face.index(), k, "face of {:?}", p.px);
            // Truth real_mm is world; compare in camera frame.
            let r = nalgebra::Matrix3::from_row_slice(&truth.rig.camera_r.concat());
            let t = nalgebra::Vector3::from(truth.rig.camera_t);
            let w = r * nalgebra::Vector3::from(p.real_mm) + t;
            worst = worst.max((w - rp.real_mm).norm());
            px.push((p.px[0], p.px[1]));
        }
    }
    println!(
        "truth pixels: {} points, worst 3D error {worst:.3e} mm",
        px.len()
    );
    let opt = ProfileOptions::default();
    match measure_points(&px, &rec, &opt) {
        Ok((_, _, m)) => {
            println!(
                "from truth px: pitch {:+.4} um, tooth height {:+.4} um, taper {:+.5} mm/m (iterations {})",
                (m.pitch_mm - truth.pitch_mm) * 1e3,
                (m.tooth_height_mm - truth.tooth_height_mm) * 1e3,
                m.taper_mm_per_m - truth.taper_mm_per_m,
                m.iterations
            );
            for s in &m.sides {
                println!(
                    "  {}: {} crests, {} roots, h {:.5} mm, slope {:.6}, rms {:.2} um, outliers {}",
                    s.face.side(),
                    s.crests.len(),
                    s.roots.len(),
                    s.lines.tooth_height_mm,
                    s.lines.slope,
                    s.apex_lines.rms_mm * 1e3,
                    s.outliers
                );
            }
        }
        Err(e) => println!("from truth px: {e}"),
    }
    // 2. Extractor against the truth centre line (dense truth points, 0.02 mm apart).
    let st = StegerOptions {
        mode,
        sigma_px: sigma,
        ..StegerOptions::default()
    };
    let ex = steger::extract(&img, &st).expect("extract");
    let lines: Vec<Vec<[f64; 2]>> = truth
        .sides
        .iter()
        .map(|s| {
            s.points
                .iter()
                .filter(|p| p.visible)
                .map(|p| p.px)
                .collect()
        })
        .collect();
    let mut d = vec![];
    for p in &ex.points {
        let mut best = (f64::INFINITY, 0.0);
        for l in &lines {
            for w in l.windows(2) {
                let (a, b) = (w[0], w[1]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let l2 = dx * dx + dy * dy;
                let t = (((p.x - a[0]) * dx + (p.y - a[1]) * dy) / l2).clamp(0.0, 1.0);
                let (ex_, ey) = (p.x - a[0] - t * dx, p.y - a[1] - t * dy);
                let dist = ex_.hypot(ey);
                if dist < best.0 {
                    // Signed by the image-y direction.
                    best = (dist, if ey >= 0.0 { dist } else { -dist });
                }
            }
        }
        d.push(best.1);
    }
    let n = d.len() as f64;
    let far = d.iter().filter(|x| x.abs() > 0.5).count();
    let near: Vec<f64> = d.iter().copied().filter(|x| x.abs() <= 0.5).collect();
    let mean = near.iter().sum::<f64>() / near.len() as f64;
    let rms = (near.iter().map(|x| x * x).sum::<f64>() / near.len() as f64).sqrt();
    println!(
        "extractor {mode:?}: {} points (sigma {:.2} px, threshold {:.1}, {} candidates), {far} over 0.5 px off; within: mean {mean:+.4} px, rms {rms:.4} px",
        n, ex.sigma_px, ex.threshold, ex.candidates
    );
    let pts: Vec<(f64, f64)> = ex.points.iter().map(|p| (p.x, p.y)).collect();
    match measure_points(&pts, &rec, &opt) {
        Ok((real, dropped, m)) => {
            println!(
                "from extractor: {} real, {} dropped; pitch {:+.4} um, tooth height {:+.4} um, taper {:+.5} mm/m; se {:.3} um {:.3} um {:.4} mm/m",
                real.len(),
                dropped.total(),
                (m.pitch_mm - truth.pitch_mm) * 1e3,
                (m.tooth_height_mm - truth.tooth_height_mm) * 1e3,
                m.taper_mm_per_m - truth.taper_mm_per_m,
                m.pitch_se_mm * 1e3,
                m.tooth_height_se_mm * 1e3,
                m.taper_se_mm_per_m
            );
            for s in &m.sides {
                println!(
                    "  {}: {} crests, {} roots, h {:.5} mm (se {:.2} um), slope {:.6}, rms {:.2} um, outliers {}",
                    s.face.side(),
                    s.crests.len(),
                    s.roots.len(),
                    s.lines.tooth_height_mm,
                    s.lines.tooth_height_se_mm * 1e3,
                    s.lines.slope,
                    s.apex_lines.rms_mm * 1e3,
                    s.outliers
                );
            }
        }
        Err(e) => println!("from extractor: {e}"),
    }
}
