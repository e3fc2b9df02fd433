//! Diagnostics of one internal sweep frame: each side's apex lines and form fit
//! against the truth, the fit's residuals by feature, each measured point's radial
//! error against the true surface by feature (crest, flank, root: where a bias
//! sits), and the same analysis on the renderer's exact points.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example internal_diag -- 5
//! CLEAN=1 STRAY=0.08 cargo run --release -p threadcam-tests --example internal_diag -- 0
//! ```
//!
//! Environment: `CLEAN` (no speckle, noise or ghost), then `SPECKLE`, `NOISE`,
//! `STRAY`, `SEED`, `STRIPE` (px), `BLUR` (px), `SHEET` (mm), `MODEL=distance` override the scene; `MODE=normal|gaussramp`
//! picks Steger's centre mode (default: the ghost model); `IMG=out.png`
//! saves the frame; `NODEBLUR` measures without the blur correction; `DUMP=points.csv` writes each point's face, pixel, z (mm),
//! feature (0 crest, 1 flank, 2 root) and radial error (mm).
use nalgebra::{Matrix3, Vector3};
use threadcam_hil_sim::internal::render_internal;
use threadcam_host::internal::{
    CentreMode, Extractor, Face, ProfileOptions, RealPoint, Reconstructor, StegerOptions, measure,
    measure_grey,
};
use threadcam_tests::internal_sweep::{SweepOptics, frame_with, truth_rig};

fn report(label: &str, m: &threadcam_host::internal::InternalMeasurement, th: f64, taper: f64) {
    println!(
        "{label}: tooth height {:+.2} um (se {:.2}), taper {:+.3} mm/m (se {:.3})",
        (m.tooth_height_mm - th) * 1e3,
        m.tooth_height_se_mm * 1e3,
        m.taper_mm_per_m - taper,
        m.taper_se_mm_per_m,
    );
    for s in &m.sides {
        let a = &s.apex_lines;
        print!(
            "  {:?}: apex lines h {:+.2} um slope*2 {:+.3}",
            s.face,
            (a.tooth_height_mm - th) * 1e3,
            a.slope * 2e3 - taper
        );
        if let Some(f) = &s.form {
            let c = &f.form;
            let mut reg = [(0.0, 0.0, 0usize); 3];
            for p in &s.profile {
                let t = (p[0] - c.u0_mm) / c.pitch_mm;
                let x = ((t - t.round()) * c.pitch_mm).abs();
                let rho_c = c.crest_trunc_mm / (c.flank_slope.hypot(1.0) - 1.0);
                let rho_r = c.root_trunc_mm() / (c.flank_slope.hypot(1.0) - 1.0);
                let l = c.flank_slope.hypot(1.0);
                let k = if x < rho_c * c.flank_slope / l {
                    0
                } else if x > 0.5 * c.pitch_mm - rho_r * c.flank_slope / l {
                    2
                } else {
                    1
                };
                if let Some(d) = c.distance(p[0], p[1])
                    && d.abs() < 0.06
                {
                    reg[k].0 += d;
                    reg[k].1 += d * d;
                    reg[k].2 += 1;
                }
            }
            print!(
                "; form h {:+.2} um (se {:.2}) slope*2 {:+.3} (se {:.3}) angle {:.3} deg Sc {:.4} rms {:.1} um rho1 {:.2} n {} rej {}",
                (c.tooth_height_mm - th) * 1e3,
                f.tooth_height_se() * 1e3,
                c.slope * 2e3 - taper,
                f.slope_se() * 2e3,
                c.included_angle_deg(),
                c.crest_trunc_mm,
                f.rms_mm * 1e3,
                f.rho1,
                f.points,
                f.rejected
            );
            for (name, (s1, s2, n)) in ["crest", "flank", "root"].iter().zip(reg) {
                let n = n.max(1) as f64;
                print!(
                    "; {name} mean {:+.1} sd {:.1} um",
                    s1 / n * 1e3,
                    ((s2 / n) - (s1 / n).powi(2)).max(0.0).sqrt() * 1e3
                );
            }
        }
        println!();
    }
}

fn main() {
    let i: u32 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(0);
    // The PSF model's sweep frame unless MODEL=distance.
    let optics = if std::env::var("MODEL").is_ok_and(|m| m == "distance") {
        SweepOptics::distance()
    } else {
        SweepOptics::default()
    };
    let mut scene = frame_with(i, &optics).0;
    // CLEAN=1: no speckle, noise or ghost (the extraction's systematic part alone).
    if std::env::var_os("CLEAN").is_some() {
        scene.speckle = 0.0;
        scene.noise = 0.0;
        scene.stray = 0.0;
    }
    if let Some(v) = std::env::var("SPECKLE").ok().and_then(|v| v.parse().ok()) {
        scene.speckle = v;
    }
    if let Some(v) = std::env::var("STRAY").ok().and_then(|v| v.parse().ok()) {
        scene.stray = v;
    }
    if let Some(v) = std::env::var("NOISE").ok().and_then(|v| v.parse().ok()) {
        scene.noise = v;
    }
    if let Some(v) = std::env::var("SEED").ok().and_then(|v| v.parse().ok()) {
        scene.seed = v;
    }
    if let Some(w) = std::env::var("STRIPE").ok().and_then(|v| v.parse().ok()) {
        scene.stripe_width_px = w;
    }
    if let Some(b) = std::env::var("BLUR").ok().and_then(|v| v.parse().ok()) {
        scene.blur_px = b;
    }
    if let Some(b) = std::env::var("SHEET").ok().and_then(|v| v.parse().ok()) {
        scene.sheet_mm = b;
    }
    println!(
        "{} model: stripe {} px, sheet {} mm, blur {} px, speckle {}, noise {}, ghost {}",
        scene.stripe_model.name(),
        scene.stripe_width_px,
        scene.sheet_mm,
        scene.blur_px,
        scene.speckle,
        scene.noise,
        scene.stray
    );
    let (img, truth) = render_internal(&scene).expect("valid scene");
    if let Ok(path) = std::env::var("IMG") {
        img.save(&path).expect("image saved");
    }
    println!(
        "lit / near-border points per side: {:?}",
        border_points(&truth)
    );
    let mut rig = truth_rig(&truth);
    if std::env::var_os("NODEBLUR").is_some() {
        rig.psf_sigma_px = None;
    }
    let rec = Reconstructor::new(&rig).expect("rig");
    let th = truth.tooth_height_mm;
    let taper = truth.taper_mm_per_m;
    println!(
        "frame {i}: truth h {th:.4} mm, taper {taper:.3} mm/m, Sc {:.4}, crest radius {:.4}, root radius {:.4}",
        scene.crest_trunc_mm, truth.crest_radius_mm, truth.root_radius_mm
    );
    let opt = ProfileOptions::default();
    let mode = std::env::var("MODE")
        .ok()
        .and_then(|m| threadcam_tests::extractors::centre_mode(&m))
        .unwrap_or(CentreMode::Ghost);
    let steger = Extractor::Steger(StegerOptions {
        mode,
        ..StegerOptions::default()
    });
    match measure_grey(&img, &rec, &steger, &opt) {
        Ok(run) => {
            report("steger", &run.measurement, th, taper);
            // Radial error of each measured point against the true surface.
            let thread = scene.thread().expect("thread");
            let r = Matrix3::from_row_slice(&truth.rig.camera_r.concat());
            let t = Vector3::from(truth.rig.camera_t);
            let mut dump = std::env::var("DUMP")
                .ok()
                .map(|p| std::fs::File::create(p).expect("dump file"));
            for face in [Face::I1, Face::I2] {
                let mut acc = [(0.0f64, 0.0f64, 0usize); 3];
                for p in run.real.iter().filter(|p| p.face == face) {
                    let w = r.transpose() * (p.real_mm - t);
                    let (rho, theta) = (w.x.hypot(w.y), w.y.atan2(w.x));
                    let (rt, f) = thread.radius(w.z, theta);
                    let k = match f {
                        threadcam_hil_sim::internal::Feature::Crest => 0,
                        threadcam_hil_sim::internal::Feature::Flank => 1,
                        threadcam_hil_sim::internal::Feature::Root => 2,
                    };
                    let e = rho - rt;
                    if let Some(out) = dump.as_mut() {
                        use std::io::Write;
                        writeln!(out, "{face:?},{},{},{},{k},{e}", p.px[0], p.px[1], w.z)
                            .expect("dump written");
                    }
                    if e.abs() < 0.2 {
                        acc[k].0 += e;
                        acc[k].1 += e * e;
                        acc[k].2 += 1;
                    }
                }
                print!("  {face:?} radial error vs truth:");
                for (name, (s1, s2, n)) in ["crest", "flank", "root"].iter().zip(acc) {
                    let n = n.max(1) as f64;
                    print!(
                        " {name} n {} mean {:+.1} sd {:.1} um;",
                        n,
                        s1 / n * 1e3,
                        ((s2 / n) - (s1 / n).powi(2)).max(0.0).sqrt() * 1e3
                    );
                }
                println!();
            }
        }
        Err(e) => println!("steger: {e}"),
    }
    // The renderer's exact points, in the camera frame.
    let r = Matrix3::from_row_slice(&truth.rig.camera_r.concat());
    let t = Vector3::from(truth.rig.camera_t);
    let mut pts = vec![];
    for (k, s) in truth.sides.iter().enumerate() {
        for p in s.points.iter().filter(|p| p.lit && p.visible) {
            pts.push(RealPoint {
                px: p.px,
                face: if k == 0 { Face::I1 } else { Face::I2 },
                virtual_mm: r * Vector3::from(p.virtual_mm) + t,
                real_mm: r * Vector3::from(p.real_mm) + t,
                px_per_mm: None,
            });
        }
    }
    match measure(&pts, &rig.laser_plane, &opt) {
        Ok(m) => report("exact points", &m, th, taper),
        Err(e) => println!("exact points: {e}"),
    }
}

/// Lit truth points off the image or within 8 px of its border, per side.
fn border_points(truth: &threadcam_hil_sim::internal::InternalTruth) -> Vec<(usize, usize)> {
    let (w, h) = (f64::from(truth.image_width), f64::from(truth.image_height));
    truth
        .sides
        .iter()
        .map(|s| {
            let lit: Vec<_> = s.points.iter().filter(|p| p.lit).collect();
            let off = lit
                .iter()
                .filter(|p| {
                    !(p.px[0] >= 8.0 && p.px[0] <= w - 9.0 && p.px[1] >= 8.0 && p.px[1] <= h - 9.0)
                })
                .count();
            (lit.len(), off)
        })
        .collect()
}
