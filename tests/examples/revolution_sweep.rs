//! Issue 7's targets on revolutions (module doc of `threadcam_tests::revolution_sweep`):
//! each of the first M sweep couplings measured over N rotations, frames combined.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example revolution_sweep -- 20 90         # 20 couplings x 90 frames
//! cargo run --release -p threadcam-tests --example revolution_sweep -- 20 90 device  # the device's extractor
//! cargo run --release -p threadcam-tests --example revolution_sweep -- 20 90 --json
//! cargo run --release -p threadcam-tests --example revolution_sweep -- 4 32 model=psf [nodeblur]  # PSF frames
//! ```
//!
//! Prints one line per coupling and the summary table (BENCHMARKS.md "Revolutions");
//! exits 1 when a target is missed.

use threadcam_tests::internal_sweep::{SweepOptics, summarise};
use threadcam_tests::revolution_sweep::run_revolution_with;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().any(|a| a == "--json");
    let nums: Vec<u32> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let m = nums.first().copied().unwrap_or(20);
    let n = nums.get(1).copied().unwrap_or(90);
    let extractor = threadcam_tests::extractors::extractor_in(&args);
    // model=psf [nodeblur] [blur=LO-HI]: the PSF model's frames (issue 19).
    let optics = if args.iter().any(|a| a == "model=psf") {
        SweepOptics::from_args(&args)
    } else {
        SweepOptics::distance()
    };
    let t0 = std::time::Instant::now();
    let mut revs = vec![];
    for i in 0..m {
        let r = run_revolution_with(i, n, &extractor, &optics);
        let e = &r.errors;
        let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:+.3}"));
        eprintln!(
            "coupling {i:2} ({}): {}/{} frames measured, {} used; pitch {} um, tooth height {} um, taper {} mm/m; se {}; one frame's sd {:.3} um, {:.3} um, {:.3} mm/m (its fits say {:.3}, {:.3}, {:.3}){}",
            e.coupling,
            r.measured,
            r.frames,
            r.used,
            show(e.pitch_um),
            show(e.tooth_height_um),
            show(e.taper_mm_per_m),
            e.se.map(|(a, b, c)| format!("{a:.3} um, {b:.3} um, {c:.3} mm/m"))
                .unwrap_or_default(),
            r.frame_sd.0,
            r.frame_sd.1,
            r.frame_sd.2,
            r.frame_fit_se.0,
            r.frame_fit_se.1,
            r.frame_fit_se.2,
            e.failure
                .as_deref()
                .map(|f| format!("; FAILED: {f}"))
                .unwrap_or_default(),
        );
        revs.push(r);
    }
    let errors: Vec<_> = revs.iter().map(|r| r.errors.clone()).collect();
    let s = summarise(&errors);
    if json {
        println!(
            "{}",
            serde_json::json!({ "frames_per_revolution": n, "summary": s, "revolutions": revs })
        );
    } else {
        println!(
            "{m} revolutions of {n} frames ({:.0} s)\n",
            t0.elapsed().as_secs_f64()
        );
        print!("{}", s.table());
    }
    let missed = s.missed();
    for x in &missed {
        eprintln!("TARGET MISSED: {x}");
    }
    if !missed.is_empty() {
        std::process::exit(1);
    }
}
