//! The internal-thread accuracy sweep of issue 7 (module doc of
//! `threadcam_tests::internal_sweep`): 30 varied simulator frames by default.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example internal_sweep            # 30 frames
//! cargo run --release -p threadcam-tests --example internal_sweep -- 60 --json
//! cargo run --release -p threadcam-tests --example internal_sweep -- 20 device  # the device's extractor
//! cargo run --release -p threadcam-tests --example internal_sweep -- 20 gaussramp  # or normal: other centre modes
//! cargo run --release -p threadcam-tests --example internal_sweep -- 20 nospeckle  # or speckle=0.5: scaled
//! cargo run --release -p threadcam-tests --example internal_sweep -- 20 device ghost=0  # the mirror ghost scaled
//! cargo run --release -p threadcam-tests --example internal_sweep -- 20 model=distance  # the old stripe model, blur 0.6-1.0
//! cargo run --release -p threadcam-tests --example internal_sweep -- 20 blur=1.0-1.5  # the PSF model's blur range (default 0.6-1.5)
//! cargo run --release -p threadcam-tests --example internal_sweep -- 20 nodeblur  # no blur correction on the host (before issue 19)
//! ```
//!
//! Prints one line per frame and the summary table (the one in BENCHMARKS.md); exits
//! 1 when a target is missed.

use threadcam_tests::internal_sweep::{SweepOptics, run_frame_optics, summarise};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().any(|a| a == "--json");
    let n: u32 = args.iter().find_map(|a| a.parse().ok()).unwrap_or(30);
    // `from=K`: frames K..K+n (the uncertainty's check uses frames the model terms
    // were not measured on).
    let from: u32 = args
        .iter()
        .find_map(|a| a.strip_prefix("from=").and_then(|v| v.parse().ok()))
        .unwrap_or(0);
    let extractor = threadcam_tests::extractors::extractor_in(&args);
    let speckle_scale = if args.iter().any(|a| a == "nospeckle") {
        0.0
    } else {
        args.iter()
            .find_map(|a| a.strip_prefix("speckle=").and_then(|v| v.parse().ok()))
            .unwrap_or(1.0)
    };
    let ghost_scale = args
        .iter()
        .find_map(|a| a.strip_prefix("ghost=").and_then(|v| v.parse().ok()))
        .unwrap_or(1.0);
    let optics = SweepOptics::from_args(&args);
    eprintln!(
        "stripe model {}, blur {:.2}-{:.2} px, blur correction {}",
        optics.model.name(),
        optics.blur_px.0,
        optics.blur_px.1,
        if optics.deblur { "on" } else { "off" }
    );
    let mut frames = vec![];
    for i in from..from + n {
        let (f, _) = run_frame_optics(i, &extractor, speckle_scale, ghost_scale, &optics);
        let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:+.3}"));
        eprintln!(
            "frame {i:2}: {} coupling, {}/{} points, apexes L/R {}/{}, {:.0} ms; pitch {} um, tooth height {} um, taper {} mm/m; se {}; u(tooth height) {}{}",
            f.coupling,
            f.points.0,
            f.points.1,
            f.apexes.0,
            f.apexes.1,
            f.elapsed_ms,
            show(f.pitch_um),
            show(f.tooth_height_um),
            show(f.taper_mm_per_m),
            f.se.map(|(a, b, c)| format!("{a:.3} um, {b:.3} um, {c:.3} mm/m"))
                .unwrap_or_default(),
            f.u.map(|u| format!("{:.3} um", u.1)).unwrap_or_default(),
            f.failure
                .as_deref()
                .map(|e| format!("; FAILED: {e}"))
                .unwrap_or_default()
        );
        frames.push(f);
    }
    let s = summarise(&frames);
    let z = threadcam_tests::internal_sweep::z_rms(&frames);
    eprintln!(
        "rms(error / u), k = 1 (about 1 when the uncertainty is honest): pitch {:.2}, tooth height {:.2}, taper {:.2}",
        z.0, z.1, z.2
    );
    if json {
        println!("{}", serde_json::json!({ "summary": s, "frames": frames }));
    } else {
        print!("{}", s.table());
    }
    let missed = s.missed();
    for m in &missed {
        eprintln!("TARGET MISSED: {m}");
    }
    if !missed.is_empty() {
        std::process::exit(1);
    }
}
