//! Bias probe: the mean error over many rotations of one sweep coupling, per side,
//! with scene overrides, to find what biases the combined figures.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example revolution_probe -- 0 64
//! STRAY=0 SPECKLE=0.2 MODE=normal cargo run --release -p threadcam-tests --example revolution_probe -- 0 64
//! ```
//!
//! Environment: `SPECKLE`, `STRAY`, `NOISE` override the scene, `OUTLIER_MM` the form
//! fit's outlier limit; `MODE=normal|gaussramp|ghost` picks Steger's centre mode
//! (default: the rig's ghost); `DEVICE=1` the device's extractor.
use threadcam_hil_sim::internal::render_internal;
use threadcam_internal::{
    CentreMode, Extractor, ProfileOptions, Reconstructor, StegerOptions, measure_grey,
};
use threadcam_tests::internal_sweep::truth_rig;
use threadcam_tests::revolution_sweep::rotation_scene;
use threadcam_tests::stats::mean_se_sd;

fn env(k: &str) -> Option<f64> {
    std::env::var(k).ok().and_then(|v| v.parse().ok())
}

/// `OUTLIER_MM` overrides the form fit's outlier limit (`ProfileOptions::form_outlier_mm`).
fn profile_options() -> ProfileOptions {
    let mut o = ProfileOptions::default();
    if let Some(v) = env("OUTLIER_MM") {
        o.form_outlier_mm = v;
    }
    o
}

fn main() {
    let a: Vec<u32> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (i, n) = (
        a.first().copied().unwrap_or(0),
        a.get(1).copied().unwrap_or(64),
    );
    let extractor = if std::env::var("DEVICE").is_ok() {
        Extractor::Device(threadcam_protocol::config::StripeParams::default())
    } else {
        let mode = std::env::var("MODE")
            .ok()
            .and_then(|m| threadcam_tests::extractors::centre_mode(&m))
            .unwrap_or(CentreMode::RigGhost);
        Extractor::Steger(StegerOptions {
            mode,
            ..StegerOptions::default()
        })
    };
    let ks: Vec<u32> = (0..n).collect();
    let rows: Vec<[f64; 6]> = std::thread::scope(|sc| {
        let hs: Vec<_> = ks
            .chunks(n.div_ceil(2).max(1) as usize)
            .map(|part| {
                let extractor = &extractor;
                sc.spawn(move || {
                    part.iter()
                        .filter_map(|&k| {
                            let mut s = rotation_scene(i, k, n);
                            if let Some(v) = env("SPECKLE") {
                                s.speckle = v;
                            }
                            if let Some(v) = env("STRAY") {
                                s.stray = v;
                            }
                            if let Some(v) = env("NOISE") {
                                s.noise = v;
                            }
                            let (img, t) = render_internal(&s).ok()?;
                            let rec = Reconstructor::new(&truth_rig(&t)).ok()?;
                            let m = measure_grey(&img, &rec, extractor, &profile_options())
                                .ok()?
                                .measurement;
                            // Each side's own slope is its form fit's (the sides'
                            // crest and root lines share one).
                            let side = |k: usize| {
                                let s = &m.sides[k];
                                let slope = s.form.as_ref().map_or(s.lines.slope, |f| f.form.slope);
                                (
                                    (s.lines.tooth_height_mm - t.tooth_height_mm) * 1e3,
                                    slope * 2e3,
                                )
                            };
                            let (h1, s1) = side(0);
                            let (h2, s2) = side(1);
                            Some([
                                (m.tooth_height_mm - t.tooth_height_mm) * 1e3,
                                m.taper_mm_per_m - t.taper_mm_per_m,
                                h1,
                                h2,
                                s1 - t.taper_mm_per_m,
                                s2 - t.taper_mm_per_m,
                            ])
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    let names = [
        "tooth height (um)",
        "taper (mm/m)",
        "I1 tooth height (um)",
        "I2 tooth height (um)",
        "I1 2*slope - taper (mm/m)",
        "I2 2*slope - taper (mm/m)",
    ];
    println!("coupling {i}: {} of {n} frames measured", rows.len());
    for (c, name) in names.iter().enumerate() {
        let v: Vec<f64> = rows.iter().map(|r| r[c]).collect();
        let (m, se, sd) = mean_se_sd(&v);
        println!("  {name:28} mean {m:+.4} +- {se:.4} (se), one frame sd {sd:.4}");
    }
}
