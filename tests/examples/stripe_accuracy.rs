//! How close the device's stripe centres (firmware `stripe`, fixed point) come to the
//! renderer's exact centre line on seed 001 rig frames.
//!
//! ```text
//! cargo run --release -p threadcam-tests --example stripe_accuracy -- [FRAMES [SPECKLE [NOISE [STRAY [THRESHOLD]]]]]
//! ```
//!
//! SPECKLE, NOISE and STRAY override the scene's speckle contrast (default 0.2),
//! additive noise sigma (default 2 grey levels) and ghost-stripe level (default
//! 0.08): 0 0 0 shows the method's own bias.
//!
//! For every extracted point (column x, row y) the truth row at x is interpolated
//! linearly between the dense truth samples of the visible centre line (0.005 mm
//! apart, about 0.1 px); prints |dy| statistics per frame and overall, in px.

use threadcam_hil_sim::internal::{Feature, InternalScene, render_internal};
use threadcam_protocol::{Config, Mode, Roi};

fn main() {
    let frames: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(5);
    let arg = |i: usize, d: f64| {
        std::env::args()
            .nth(i)
            .and_then(|a| a.parse().ok())
            .unwrap_or(d)
    };
    let (speckle, noise, stray) = (arg(2, 0.2), arg(3, 2.0), arg(4, 0.08));
    let mut config = Config {
        mode: Mode::Stripe,
        ..Config::default()
    };
    if let Some(t) = std::env::args().nth(5).and_then(|a| a.parse().ok()) {
        config.stripe.threshold = t;
        config.stripe.min_peak = config.stripe.min_peak.max(t.saturating_add(1));
    }
    let mut all = Vec::new();
    // Signed mean error (extracted - truth, px, +y down) per feature: crest, flank, root.
    let mut signed = [(0.0f64, 0.0f64); 3];
    println!("frame  points  truth_cols  median_px  p95_px  max_px  unmatched");
    for seed in 0..frames {
        let scene = InternalScene {
            seed,
            phase_mm: 0.37 * seed as f64,
            truth_step_mm: 0.005,
            speckle,
            noise,
            stray,
            ..Default::default()
        };
        let (img, truth) = render_internal(&scene).unwrap();
        let (w, h) = img.dimensions();
        let mut st: Box<threadcam_firmware::vision::stripe::StripeStage<5480>> = Box::default();
        let roi = Roi {
            x: 0,
            y: 0,
            width: w as u16,
            height: h as u16,
        };
        st.begin(&config.stripe, roi).unwrap();
        for (y, row) in img.as_raw().chunks(w as usize).enumerate() {
            st.push_row(y as u16, row);
        }
        let summary = st.finish();
        // Truth polylines (per side, visible runs), as (x, y) segments.
        let mut segs: Vec<([f64; 2], [f64; 2], Feature)> = Vec::new();
        let mut cols = std::collections::BTreeSet::new();
        for side in &truth.sides {
            for pair in side.points.windows(2) {
                if pair[0].visible && pair[1].visible {
                    segs.push((pair[0].px, pair[1].px, pair[0].feature));
                    cols.insert(pair[0].px[0].round() as i64);
                }
            }
        }
        let mut errs = Vec::new();
        let mut unmatched = 0;
        for p in st.points() {
            let x = f64::from(p.x);
            let y = f64::from(p.y_q8) / 256.0;
            let best = segs
                .iter()
                .filter(|(a, b, _)| (a[0] - x) * (b[0] - x) <= 0.0 && a[0] != b[0])
                .map(|(a, b, f)| {
                    let t = (x - a[0]) / (b[0] - a[0]);
                    (y - (a[1] + t * (b[1] - a[1])), *f)
                })
                .min_by(|a, b| a.0.abs().total_cmp(&b.0.abs()));
            match best {
                Some((d, f)) if d.abs() < 3.0 => {
                    errs.push(d.abs());
                    let k = f as usize;
                    signed[k].0 += d;
                    signed[k].1 += 1.0;
                }
                _ => unmatched += 1,
            }
        }
        errs.sort_by(f64::total_cmp);
        let q = |v: &[f64], f: f64| v[((v.len() - 1) as f64 * f) as usize];
        println!(
            "{seed:>5}  {:>6}  {:>10}  {:>9.4}  {:>6.4}  {:>6.3}  {unmatched} ({summary:?})",
            errs.len(),
            cols.len(),
            q(&errs, 0.5),
            q(&errs, 0.95),
            errs.last().copied().unwrap_or(0.0)
        );
        all.extend(errs);
    }
    all.sort_by(f64::total_cmp);
    let q = |f: f64| all[((all.len() - 1) as f64 * f) as usize];
    for (name, (sum, n)) in ["crest", "flank", "root"].iter().zip(signed) {
        println!(
            "{name}: {n} points, mean signed error {:+.4} px",
            sum / n.max(1.0)
        );
    }
    println!(
        "all: {} points, median {:.4} px, p95 {:.4} px, p99 {:.4} px",
        all.len(),
        q(0.5),
        q(0.95),
        q(0.99)
    );
}
