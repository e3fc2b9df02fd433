//! Issue 17 probe: where the device's flank edge points leave the true flank line.
//!
//! Renders a flat M12 x 1.75 profile (ISO 68-1: crest flat P/8, root radius 0.125 P,
//! no noise, no vignetting), runs the firmware's edge stage over it (horizontal axis,
//! the default parameters) and compares every flank-class point of the upper profile
//! with the true flank line of its tooth: the mean residual (px, positive into the
//! material) per twentieth of the thread height (0 at the minor radius, 1 at the
//! major), and the mean half-angle error of a total-least-squares line through each
//! flank's points, once with all of them and once with the ends trimmed by height.
//!
//! ```sh
//! cargo run --release -p threadcam-tests --example edge_probe -- [PX_PER_PITCH] [BLUR_PX] [AXIS_DEG] [EDGE_THRESHOLD] [psf]
//! ```
//!
//! Defaults 48 px per pitch, blur 1.5 px, axis 0 deg (an axis angle such as 1.3 deg
//! spreads the sub-pixel phases over the teeth), edge threshold 40 (the default);
//! `psf` renders the blur as the true 2-D convolution (`BlurModel::Psf`) instead of
//! `Phi(distance)`.

use std::collections::BTreeMap;
use threadcam_firmware::vision::edges::{EdgeParams, EdgeStage};
use threadcam_hil_sim::render::{BlurModel, Scene, View, render};
use threadcam_protocol::VisionCounters;
use threadcam_protocol::config::VisionParams;

/// Height bins of the residual table.
const BINS: usize = 20;

/// A flank point: x and r (px, world axes) and its height fraction.
type FlankPoint = (f64, f64, f64);

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let arg = |i: usize, d: f64| args.get(i).copied().unwrap_or(d);
    let (ppp, blur, axis_deg) = (arg(0, 48.0), arg(1, 1.5), arg(2, 0.0));
    let threshold = arg(3, 40.0) as u16;
    let (d, p) = (12.0, 1.75);
    let mut s = Scene::default();
    s.thread.major_mm = d;
    s.thread.pitch_mm = p;
    s.thread.minor_mm = d - 1.226_869 * p;
    s.thread.crest_flat_mm = p / 8.0;
    s.thread.root_radius_mm = 0.125 * p;
    s.thread.phase_mm = 0.3 * p;
    s.camera.width = 2740;
    s.camera.height = 1824;
    s.camera.mm_per_px = p / ppp;
    s.camera.axis_angle_deg = axis_deg;
    s.camera.view = View::Flat;
    s.camera.blur_px = blur;
    s.camera.noise = 0.0;
    s.camera.vignetting = 0.0;
    if std::env::args().any(|a| a == "psf") {
        s.camera.blur_model = BlurModel::Psf;
    }
    let (img, _truth) = render(&s).expect("a valid scene");
    let (w, h) = img.dimensions();
    let v = VisionParams::default();
    let params = EdgeParams {
        included_angle_mdeg: v.flank_angle_mdeg,
        thred1_q8: v.dedo_thred1_q8,
        thred2_q8: v.dedo_thred2_q8,
        // The classes of the axis direction the thread is drawn in.
        axes: [axis_deg.abs() < 45.0, axis_deg.abs() >= 45.0],
        gate_mdeg: v.inclination_tolerance_mdeg,
        edge_threshold: threshold,
    };
    let mut stage: Box<EdgeStage<4096>> = Box::default();
    assert!(
        stage.begin(w as usize, (0, 0), params),
        "edge stage refused"
    );
    // Image -> world (flat view: a rotation and the scale about the image centre).
    let mm = s.camera.mm_per_px;
    let (cx, cy) = ((f64::from(w) - 1.0) / 2.0, (f64::from(h) - 1.0) / 2.0);
    let (ca, sa) = (axis_deg.to_radians().cos(), axis_deg.to_radians().sin());
    let (big_r, r_root) = (d / 2.0, s.thread.minor_mm / 2.0);
    let half_crest = s.thread.crest_flat_mm / 2.0;
    let (tan, cos) = (30f64.to_radians().tan(), 30f64.to_radians().cos());
    let mut bins = [[(0.0f64, 0u32); BINS]; 2];
    // Per flank (tooth, left?): (x px, r px, height fraction).
    let mut flanks: BTreeMap<(i64, bool), Vec<FlankPoint>> = BTreeMap::new();
    let mut counters = VisionCounters::default();
    for row in img.as_raw().chunks_exact(w as usize) {
        let Some((_, points)) = stage.push_row(row, &mut counters) else {
            continue;
        };
        for q in points.iter().filter(|q| q.class % 6 < 4) {
            let (ix, iy) = (
                f64::from(q.x_q8) / 256.0 - cx,
                cy - f64::from(q.y_q8) / 256.0,
            );
            let (x, r) = ((ca * ix + sa * iy) * mm, (-sa * ix + ca * iy) * mm);
            if r < 0.0 {
                continue; // the upper profile only
            }
            let k = ((x - s.thread.phase_mm) / p).round();
            let xc = s.thread.phase_mm + k * p;
            let left = x < xc;
            let along = half_crest + (big_r - r) * tan;
            let x_line = if left { xc - along } else { xc + along };
            let residual = if left { x - x_line } else { x_line - x } * cos / mm;
            let f = (r - r_root) / (big_r - r_root);
            if !(0.0..1.0).contains(&f) || residual.abs() > 3.0 {
                continue;
            }
            flanks
                .entry((k as i64, left))
                .or_default()
                .push((x / mm, r / mm, f));
            let b = &mut bins[usize::from(!left)][(f * BINS as f64) as usize];
            b.0 += residual;
            b.1 += 1;
        }
    }
    println!("{ppp} px per pitch, blur {blur} px, axis {axis_deg} deg, edge threshold {threshold}");
    for (lo, hi) in [(0.0, 1.0), (0.15, 0.9), (0.2, 0.85)] {
        let errors: Vec<f64> = flanks
            .values()
            .filter_map(|pts| half_angle_error(pts, lo, hi))
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
        println!(
            "height [{lo:.2}, {hi:.2}]: mean half-angle error {mean:+.4} deg over {} flanks",
            errors.len()
        );
    }
    // Trimmed by count in streaming order (what the device does): the first and last
    // `h` points of each flank left out.
    // The same with each flank's points in order along it (by radius), which is the
    // streaming order only where a row holds one point of the flank.
    for along in [false, true] {
        for h in [2usize, 3, 4, 5] {
            let errors: Vec<f64> = flanks
                .values()
                .filter(|pts| pts.len() > 2 * h + 5)
                .filter_map(|pts| {
                    let mut pts = pts.clone();
                    if along {
                        pts.sort_by(|a, b| a.1.total_cmp(&b.1));
                    }
                    half_angle_error(&pts[h..pts.len() - h], 0.0, 1.0)
                })
                .collect();
            let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
            let order = if along {
                "along the flank"
            } else {
                "in row order"
            };
            println!(
                "first and last {h} points {order} left out: mean half-angle error {mean:+.4} deg over {} flanks",
                errors.len()
            );
        }
    }
    println!("height  left residual (n)   right residual (n), px into the material");
    let mean = |b: (f64, u32)| {
        if b.1 > 0 {
            b.0 / f64::from(b.1)
        } else {
            f64::NAN
        }
    };
    for (i, (l, r)) in bins[0].iter().zip(&bins[1]).enumerate() {
        println!(
            "{:5.3}  {:+7.3} ({:4})   {:+7.3} ({:4})",
            (i as f64 + 0.5) / BINS as f64,
            mean(*l),
            l.1,
            mean(*r),
            r.1
        );
    }
}

/// Half-angle error (deg, against 30) of the TLS line through the points whose
/// height fraction lies in `[lo, hi]`; `None` with fewer than 5.
fn half_angle_error(pts: &[FlankPoint], lo: f64, hi: f64) -> Option<f64> {
    let sel: Vec<_> = pts.iter().filter(|p| p.2 >= lo && p.2 <= hi).collect();
    if sel.len() < 5 {
        return None;
    }
    let n = sel.len() as f64;
    let mx = sel.iter().map(|p| p.0).sum::<f64>() / n;
    let my = sel.iter().map(|p| p.1).sum::<f64>() / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in &sel {
        let (dx, dy) = (p.0 - mx, p.1 - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let direction = 0.5 * (2.0 * sxy).atan2(sxx - syy); // from the axis
    Some((90.0 - direction.to_degrees().abs()).abs() - 30.0)
}
