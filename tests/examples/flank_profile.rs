//! Debugging aid: residuals of the device's flank-class edge points against the
//! renderer's true flank lines, binned by position along the flank (0 = root end of
//! the straight part, 1 = crest end), for the upper-left flanks of a clean frame.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example flank_profile -- MM_PER_PX [BLUR]
//! ```

use threadcam_firmware::vision::edges::{EdgeParams, EdgeStage};
use threadcam_firmware::vision::types::class_id;
use threadcam_hil_sim::render::{Scene, render};
use threadcam_protocol::{Config, VisionCounters};

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let mut s = Scene::default();
    s.camera.mm_per_px = args.first().copied().unwrap_or(0.027);
    s.camera.blur_px = args.get(1).copied().unwrap_or(1.2);
    s.camera.noise = 1.0;
    let (img, truth) = render(&s).expect("scene");
    let v = Config::default().vision;
    let mut e: Box<EdgeStage<5480>> = Box::new(EdgeStage::new());
    assert!(e.begin(
        img.width() as usize,
        (0, 0),
        EdgeParams {
            included_angle_mdeg: v.flank_angle_mdeg,
            thred1_q8: v.dedo_thred1_q8,
            thred2_q8: v.dedo_thred2_q8,
            axes: [true, false],
            gate_mdeg: v.inclination_tolerance_mdeg,
            edge_threshold: v.edge_threshold,
        },
    ));
    let mut c = VisionCounters::default();
    let mut pts = vec![];
    for row in img.as_raw().chunks_exact(img.width() as usize) {
        if let Some((_, p)) = e.push_row(row, &mut c) {
            pts.extend(p.iter().copied());
        }
    }
    // kinds 0..3 flanks (upper-left, upper-right, lower-left, lower-right)
    for kind in 0..4u8 {
        let class = class_id(0, kind);
        let mut bins = vec![(0.0f64, 0usize); 28];
        for t in truth.teeth.iter().filter(|t| t.complete) {
            let upper = matches!(t.profile, threadcam_hil_sim::render::ProfileSide::Upper);
            if upper != (kind < 2) {
                continue;
            }
            let f = if kind % 2 == 0 {
                t.left_flank_px
            } else {
                t.right_flank_px
            };
            // root end, crest end
            let (root, crest) = if kind % 2 == 0 {
                (f[0], f[1])
            } else {
                (f[1], f[0])
            };
            let d = [crest[0] - root[0], crest[1] - root[1]];
            let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
            let u = [d[0] / len, d[1] / len];
            for p in pts.iter().filter(|p| p.class == class) {
                let (x, y) = (p.x_q8 as f64 / 256.0, p.y_q8 as f64 / 256.0);
                let q = [x - root[0], y - root[1]];
                let along = (q[0] * u[0] + q[1] * u[1]) / len;
                let off = q[0] * u[1] - q[1] * u[0];
                let from_crest = (1.0 - along) * len;
                if off.abs() < 3.0 && (-2.0..12.0).contains(&from_crest) {
                    let b = ((from_crest + 2.0) * 2.0) as usize;
                    bins[b].0 += off;
                    bins[b].1 += 1;
                }
            }
        }
        println!("kind {kind} (flank length {:.1} px)", {
            let t = truth.teeth.iter().find(|t| t.complete).unwrap();
            let f = t.left_flank_px;
            ((f[1][0] - f[0][0]).powi(2) + (f[1][1] - f[0][1]).powi(2)).sqrt()
        });
        for (i, (sum, n)) in bins.iter().enumerate() {
            if *n > 0 {
                println!(
                    "  from crest end {:+.2} px: n {:4} mean offset {:+.3} px",
                    i as f64 / 2.0 - 2.0 + 0.25,
                    n,
                    sum / *n as f64
                );
            }
        }
    }
}
