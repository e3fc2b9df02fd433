//! The full measurement accuracy sweep of issue 4 (module doc of
//! `threadcam_tests::sweep`): 30 varied, contaminated 5480 x 3648 frames by default.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example measure_sweep            # 30 frames
//! cargo run --release -p threadcam-tests --example measure_sweep -- 60 --json
//! cargo run --release -p threadcam-tests --example measure_sweep -- 36 --planar  # uncorrected
//! cargo run --release -p threadcam-tests --example measure_sweep -- 36 psf        # the lens's 2-D blur
//! cargo run --release -p threadcam-tests --example measure_sweep -- frames=11,21 psf
//! ```
//!
//! Prints one line per frame and the summary tables (all frames, then the telecentric
//! and the pinhole frames apart: the ones in BENCHMARKS.md); exits 1 when a target is
//! missed. `--planar` measures every frame as a flat object (no helix model: the
//! method before issue 17), for the uncorrected error beside the corrected one. `psf`
//! renders with the true 2-D blur (`BlurModel::Psf`, about 30 s of CPU a frame) instead
//! of the distance model; `frames=A,B,..` runs those frames only.

use threadcam_hil_sim::render::BlurModel;
use threadcam_hil_sim::render::View;
use threadcam_tests::sweep::{Sensor, frame_scene, run_frame_blurred, summarise};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().any(|a| a == "--json");
    let planar = args.iter().any(|a| a == "--planar");
    let blur = if args.iter().any(|a| a == "psf") {
        BlurModel::Psf
    } else {
        BlurModel::Distance
    };
    let n: u32 = args.iter().find_map(|a| a.parse().ok()).unwrap_or(30);
    let chosen: Option<Vec<u32>> = args.iter().find_map(|a| {
        a.strip_prefix("frames=")
            .map(|l| l.split(',').filter_map(|x| x.parse().ok()).collect())
    });
    let mut frames = vec![];
    for i in chosen.unwrap_or_else(|| (0..n).collect()) {
        let f = run_frame_blurred(i, Sensor::SEED, planar, blur);
        let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:+.3}"));
        eprintln!(
            "frame {i:2}: {:.4} mm/px, axis {:+6.2} deg, teeth {}/{}, {:.1} ms; pitch {} um, major {} um, minor {} um, pd {} um, angle {} deg{}",
            f.mm_per_px,
            f.axis_deg,
            f.teeth.0,
            f.teeth.1,
            f.elapsed_ms,
            show(f.pitch_um),
            show(f.major_um),
            show(f.minor_um),
            show(f.pitch_diameter_um),
            show(f.angle_deg),
            f.failure
                .as_deref()
                .map(|e| format!("; FAILED: {e}"))
                .unwrap_or_default()
        );
        frames.push(f);
    }
    let s = summarise(&frames);
    let of = |view: View| -> Vec<_> {
        frames
            .iter()
            .filter(|f| frame_scene(f.frame, Sensor::SEED).camera.view == view)
            .cloned()
            .collect()
    };
    let (tele, pin) = (
        summarise(&of(View::Telecentric)),
        summarise(&of(View::Pinhole)),
    );
    if json {
        println!(
            "{}",
            serde_json::json!({ "summary": s, "telecentric": tele, "pinhole": pin, "frames": frames })
        );
    } else {
        print!("{}", s.table());
        println!("\ntelecentric frames:");
        print!("{}", tele.table());
        println!("\npinhole frames:");
        print!("{}", pin.table());
    }
    let missed = s.missed();
    for m in &missed {
        eprintln!("TARGET MISSED: {m}");
    }
    if !missed.is_empty() {
        std::process::exit(1);
    }
}
