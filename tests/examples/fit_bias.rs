//! The profile fit's own bias under noise: sweep frame `i`'s exact points (from the
//! renderer's truth) with synthetic radial noise added (AR(1) along each side), many
//! trials: the mean tooth-height and taper errors, which the images' speckle cannot
//! separate from the extraction's.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example fit_bias -- 0 200   # SIGMA_UM=50 RHO=0.88
//! SIGMA_PX=0.3 RHO=0.7 METRIC=1 cargo run --release -p threadcam-tests --example fit_bias -- 11 100
//! COLUMN=1 SIGMA_PX=0.3 RHO=0.7 METRIC=1 cargo run ... -- 11 100   # the device's column errors
//! ```
use nalgebra::{Matrix3, Vector3};
use threadcam_hil_sim::internal::render_internal;
use threadcam_internal::{Face, ImageErrors, ProfileOptions, RealPoint, measure};
use threadcam_tests::internal_sweep::{frame_scene, truth_rig};
use threadcam_tests::stats::{Mix, mean_se_sd};

fn main() {
    let a: Vec<u32> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (i, n) = (
        a.first().copied().unwrap_or(0),
        a.get(1).copied().unwrap_or(200),
    );
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let (sigma, rho) = (env("SIGMA_UM", 50.0) * 1e-3, env("RHO", 0.88));
    // The noise's direction: radial, tilted towards the axis by TILT_DEG (the same
    // sense on both sides; MIRROR=1: opposite senses).
    let tilt = env("TILT_DEG", 0.0).to_radians();
    let mirror = std::env::var_os("MIRROR").is_some();
    let mut scene = frame_scene(i);
    scene.speckle = 0.0;
    let (_, truth) = render_internal(&scene).unwrap();
    let rig = truth_rig(&truth);
    let r = Matrix3::from_row_slice(&truth.rig.camera_r.concat());
    let t = Vector3::from(truth.rig.camera_t);
    let mut mix = Mix(0xb1a5 ^ u64::from(i));
    let mut gauss = || {
        let (u1, u2) = (mix.unit().max(1e-300), mix.unit());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let (mut hs, mut ts) = (vec![], vec![]);
    // SIGMA_PX: the noise is along each point's image normal instead (pixels), as
    // Steger's, and the points are reconstructed from the moved pixels.
    let sigma_px = std::env::var("SIGMA_PX")
        .ok()
        .and_then(|v| v.parse::<f64>().ok());
    let rec = threadcam_internal::Reconstructor::new(&rig).unwrap();
    let column = std::env::var_os("COLUMN").is_some();
    let metric = std::env::var_os("METRIC").is_some();
    for _ in 0..n {
        let mut pts = vec![];
        if let Some(sp) = sigma_px {
            for (k, s) in truth.sides.iter().enumerate() {
                let vis: Vec<[f64; 2]> = s
                    .points
                    .iter()
                    .filter(|p| p.lit && p.visible)
                    .map(|p| p.px)
                    .collect();
                let mut e = 0.0;
                for j in 0..vis.len() {
                    let (a, b) = (vis[j.saturating_sub(1)], vis[(j + 1).min(vis.len() - 1)]);
                    let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
                    let l = tx.hypot(ty);
                    if l == 0.0 {
                        continue;
                    }
                    e = rho * e + (1.0 - rho * rho).sqrt() * gauss();
                    // COLUMN=1: along the image column, as the device's centroids err.
                    let (u, v) = if column {
                        (vis[j][0], vis[j][1] + sp * e)
                    } else {
                        (vis[j][0] - ty / l * sp * e, vis[j][1] + tx / l * sp * e)
                    };
                    let face = if k == 0 { Face::I1 } else { Face::I2 };
                    let dir = rec.ray(u, v).unwrap();
                    if let Ok(q) = rec.point_via(u, v, &dir, face) {
                        pts.push(if metric { rec.with_jacobian(q) } else { q });
                    }
                }
            }
            // With METRIC, COLUMN=1 measures in the device's column metric, unless
            // PLAIN=1 (the image's own metric).
            let opt = ProfileOptions {
                image_errors: if column && std::env::var_os("PLAIN").is_none() {
                    ImageErrors::Columns
                } else {
                    ImageErrors::Normal
                },
                ..ProfileOptions::default()
            };
            if let Ok(m) = measure(&pts, &rig.laser_plane, &opt) {
                hs.push((m.tooth_height_mm - truth.tooth_height_mm) * 1e3);
                ts.push(m.taper_mm_per_m - truth.taper_mm_per_m);
            }
            continue;
        }
        for (k, s) in truth.sides.iter().enumerate() {
            let mut e = 0.0;
            for p in s.points.iter().filter(|p| p.lit && p.visible) {
                e = rho * e + (1.0 - rho * rho).sqrt() * gauss();
                let w = Vector3::from(p.real_mm);
                let radial = Vector3::new(w.x, w.y, 0.0).normalize();
                let sense = if mirror && k == 1 { -1.0 } else { 1.0 };
                let dir = radial * tilt.cos() + Vector3::z() * (sense * tilt.sin());
                let w2 = w + dir * (sigma * e);
                let real = r * w2 + t;
                pts.push(RealPoint {
                    px: p.px,
                    face: if k == 0 { Face::I1 } else { Face::I2 },
                    virtual_mm: real,
                    real_mm: real,
                    px_per_mm: None,
                });
            }
        }
        if let Ok(m) = measure(&pts, &rig.laser_plane, &ProfileOptions::default()) {
            hs.push((m.tooth_height_mm - truth.tooth_height_mm) * 1e3);
            ts.push(m.taper_mm_per_m - truth.taper_mm_per_m);
        }
    }
    let (hm, hse, hsd) = mean_se_sd(&hs);
    let (tm, tse, tsd) = mean_se_sd(&ts);
    println!(
        "frame {i}, radial noise {:.0} um, rho {rho}: {} of {n} measured; tooth height mean {hm:+.3} +- {hse:.3} um (sd {hsd:.2}); taper mean {tm:+.4} +- {tse:.4} mm/m (sd {tsd:.3})",
        sigma * 1e3,
        hs.len()
    );
}
