//! The step-block sweep (issue 7, seed 001 Fig. 11): `threadcam_tests::step_sweep`
//! frames, errors of the three height estimates against the truth (um).
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example step_sweep -- [N] [steger] [nospeckle] [calib] [--json]
//! cargo run --release -p threadcam-tests --example step_sweep -- [N] combine=F [steger] [nospeckle] [calib] [--json]
//! ```
//!
//! `combine=F`: N blocks, each over F frames slid along the face, combined as
//! `threadcam measure-step --combine` does (`threadcam_tests::step_sweep::run_block`;
//! the truth's rig, or with `calib` the calibrated one).
//!
//! `calib`: the rig from `calibrate-internal` on the `render-internal-calib` images of
//! seed 0 (exact camera), instead of the truth's.

use threadcam_tests::step_sweep::{BlockResult, run_block, run_frame};

/// The blocks' combined errors: per block, and a summary.
fn blocks(
    n: u32,
    frames: u32,
    nospeckle: bool,
    steger: bool,
    rig: Option<&threadcam_internal::InternalRig>,
    json: bool,
) {
    let mut rows: Vec<BlockResult> = Vec::new();
    for i in 0..n {
        let r = run_block(i, frames, nospeckle, steger, rig);
        if !json {
            let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:+.2}"));
            println!(
                "block {:>2}: {} of {} frames used; seed fig {} (se {}), parallel fit {} (se {}); one frame's sd {:.1} / {:.1} um",
                r.block,
                r.used,
                r.frames,
                f(r.step_height_um),
                f(r.step_height_se_um),
                f(r.plane_distance_um),
                f(r.plane_distance_se_um),
                r.frame_sd_um.0,
                r.frame_sd_um.1
            );
        }
        rows.push(r);
    }
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&rows).unwrap_or_default()
        );
        return;
    }
    println!(
        "\n| estimate, {frames} frames a block | n | p95 abs (um) | max abs (um) | mean (um) | rms (um) | within 2 um | worst |err| / se |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    type Get = fn(&BlockResult) -> (Option<f64>, Option<f64>);
    let figures: [(&str, Get); 2] = [
        ("step_height_mm (seed)", |r| {
            (r.step_height_um, r.step_height_se_um)
        }),
        ("plane_distance_mm (parallel fit)", |r| {
            (r.plane_distance_um, r.plane_distance_se_um)
        }),
    ];
    for (name, get) in figures {
        let v: Vec<(f64, f64)> = rows
            .iter()
            .filter_map(|r| match get(r) {
                (Some(e), Some(se)) => Some((e, se)),
                _ => None,
            })
            .collect();
        // Nearest-rank p95, as the other sweeps.
        let s = threadcam_tests::stats::stat(v.iter().map(|e| Some(e.0)));
        let within = v.iter().filter(|e| e.0.abs() <= 2.0).count();
        let z = v.iter().map(|e| (e.0 / e.1).abs()).fold(0.0f64, f64::max);
        println!(
            "| {name} | {} | {:.2} | {:.2} | {:+.2} | {:.2} | {within}/{} | {z:.2} |",
            s.n, s.p95, s.max, s.mean, s.rms, s.n
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: u32 = args.iter().find_map(|a| a.parse().ok()).unwrap_or(20);
    let steger = args.iter().any(|a| a == "steger");
    let json = args.iter().any(|a| a == "--json");
    let nospeckle = args.iter().any(|a| a == "nospeckle");
    if let Some(v) = args.iter().find_map(|a| a.strip_prefix("combine=")) {
        let Ok(frames) = v.parse::<u32>() else {
            eprintln!("combine={v}: the frames a block, a whole number");
            std::process::exit(2);
        };
        let rig = args
            .iter()
            .any(|a| a == "calib")
            .then(|| threadcam_tests::step_sweep::calibrated_rig(0));
        blocks(n, frames, nospeckle, steger, rig.as_ref(), json);
        return;
    }
    let rig = args
        .iter()
        .any(|a| a == "calib")
        .then(|| threadcam_tests::step_sweep::calibrated_rig(0));
    let mut rows = Vec::new();
    for i in 0..n {
        let (r, _) = run_frame(i, nospeckle, steger, rig.as_ref());
        if !json {
            let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:+.2}"));
            println!(
                "frame {:>2}: seed fig {} (se {}), parallel fit {} (se {}), face-normal {}  points {:?} {}",
                r.frame,
                f(r.step_height_um),
                f(r.step_height_se_um),
                f(r.plane_distance_um),
                f(r.plane_distance_se_um),
                f(r.mirror_parallel_um),
                r.points,
                r.failure.clone().unwrap_or_default()
            );
        }
        rows.push(r);
    }
    let stats = |get: &dyn Fn(&threadcam_tests::step_sweep::FrameResult) -> Option<f64>| {
        let v: Vec<f64> = rows.iter().filter_map(get).collect();
        let n = v.len().max(1) as f64;
        let max = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let mean = v.iter().sum::<f64>() / n;
        let rms = (v.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        let within = v.iter().filter(|x| x.abs() <= 2.0).count();
        (v.len(), max, mean, rms, within)
    };
    let table = [
        (
            "step_height_mm (seed: middle points from the lower line)",
            stats(&|r| r.step_height_um),
        ),
        (
            "plane_distance_mm (parallel fit)",
            stats(&|r| r.plane_distance_um),
        ),
        (
            "mirror_parallel_mm (face normal)",
            stats(&|r| r.mirror_parallel_um),
        ),
    ];
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&rows).unwrap_or_default()
        );
        return;
    }
    println!("\n| estimate | n | max abs (um) | mean (um) | rms (um) | within 2 um |");
    println!("|---|---|---|---|---|---|");
    for (name, (n, max, mean, rms, within)) in table {
        println!("| {name} | {n} | {max:.2} | {mean:+.2} | {rms:.2} | {within}/{n} |");
    }
}
