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
//! saves the frame; `FORWARD` corrects the blur by the forward model of the band
//! (`--blur-model forward`; default the local rule); `NODEBLUR` measures without the blur correction; `DUMP=points.csv` writes each point's face, pixel, z (mm),
//! feature (0 crest, 1 flank, 2 root) and radial error (mm). `PROFILE` (truth every
//! sample step) bins each Steger centre's offset from the true centre line's image,
//! raw and corrected, by the form coordinate, beside the renderer's model evaluated on
//! the exact line as Steger reads it (three variants: the host's band direction and
//! the image area as power; the exact band direction; the exact power); `SIDE=0|1`
//! keeps one side.
use nalgebra::{Matrix3, Vector3};
use threadcam_hil_sim::internal::render_internal;
use threadcam_internal::{
    CentreMode, Extractor, Face, ProfileOptions, RealPoint, Reconstructor, StegerOptions, measure,
    measure_grey,
};
use threadcam_tests::internal_sweep::{SweepOptics, frame_with, truth_rig};

fn report(label: &str, m: &threadcam_internal::InternalMeasurement, th: f64, taper: f64) {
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
    if std::env::var_os("PROFILE").is_some() {
        scene.truth_step_mm = scene.sample_step_mm;
    }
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
    let blur_model = if std::env::var_os("FORWARD").is_some() {
        threadcam_internal::blur::BlurModel::Forward
    } else {
        threadcam_internal::blur::BlurModel::Local
    };
    let steger = Extractor::Steger(StegerOptions {
        mode,
        blur_model,
        ..StegerOptions::default()
    });
    match measure_grey(&img, &rec, &steger, &opt) {
        Ok(run) => {
            report("steger", &run.measurement, th, taper);
            if std::env::var_os("PROFILE").is_some()
                && let Some(e) = &run.extraction
            {
                let raw: Vec<(f64, f64)> = e.points.iter().map(|p| (p.x, p.y)).collect();
                along_profile(&scene, &truth, &raw, &run.points_px, e.sigma_px);
            }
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

/// Each centre's signed distance to the true centre line's image (px, and mm in
/// the laser plane along the profile's normal; + radially outward, towards the
/// roots), raw and as corrected, binned by the form coordinate (crest at 0, roots at
/// +-P/2): where along the profile the ridge is off the line.
fn along_profile(
    scene: &threadcam_hil_sim::internal::InternalScene,
    truth: &threadcam_hil_sim::internal::InternalTruth,
    raw: &[(f64, f64)],
    corrected: &[(f64, f64)],
    smooth: f64,
) {
    use threadcam_internal::blur::{BandPoint, band_ridge_offset, steger_read};
    let thread = scene.thread().expect("thread");
    const BINS: usize = 40;
    // Per truth point: pixel, form coordinate, the image of the in-plane outward
    // normal (px per mm).
    struct Tp {
        px: [f64; 2],
        w: f64,
        nrm: [f64; 2],
        scale: f64,
        // Forward-model variants: (a host, w = D), (a exact, w = D), (a exact, w full).
        bands: [BandPoint; 3],
    }
    let r = Matrix3::from_row_slice(&truth.rig.camera_r.concat());
    let t = Vector3::from(truth.rig.camera_t);
    let k = Matrix3::from_row_slice(&truth.rig.camera_k.concat());
    let dist = truth.rig.camera_distortion;
    let project = |v: Vector3<f64>| -> [f64; 2] {
        let c = r * v + t;
        let (x, y) = (c.x / c.z, c.y / c.z);
        let r2 = x * x + y * y;
        let rad = 1.0 + dist[0] * r2 + dist[1] * r2 * r2 + dist[4] * r2 * r2 * r2;
        let xd = x * rad + 2.0 * dist[2] * x * y + dist[3] * (r2 + 2.0 * x * x);
        let yd = y * rad + dist[2] * (r2 + 2.0 * y * y) + 2.0 * dist[3] * x * y;
        let p = k * Vector3::new(xd, yd, 1.0);
        [p.x / p.z, p.y / p.z]
    };
    let mut lines: Vec<Vec<Tp>> = vec![];
    let mut worst_proj: f64 = 0.0;
    for (si, sd) in truth.sides.iter().enumerate() {
        let m = &truth.rig.mirrors[si].matrix;
        let refl = |p: Vector3<f64>| {
            Vector3::new(
                m[0][0] * p.x + m[0][1] * p.y + m[0][2] * p.z + m[0][3],
                m[1][0] * p.x + m[1][1] * p.y + m[1][2] * p.z + m[1][3],
                m[2][0] * p.x + m[2][1] * p.y + m[2][2] * p.z + m[2][3],
            )
        };
        let theta = sd.theta_deg.to_radians();
        let sign = theta.signum();
        let surface = |z: f64, x: f64| {
            let mut rho = thread.radius(z, theta).0;
            let mut th = 0.0;
            for _ in 0..4 {
                th = sign * (std::f64::consts::FRAC_PI_2 - (x / rho).clamp(-1.0, 1.0).asin());
                rho = thread.radius(z, th).0;
            }
            Vector3::new(rho * th.cos(), rho * th.sin(), z)
        };
        let src = refl(Vector3::from(truth.rig.laser_origin_mm));
        let pts: Vec<_> = sd.points.iter().filter(|p| p.visible).collect();
        let mut line = vec![];
        for j in 1..pts.len().saturating_sub(1) {
            let (a, b, c) = (
                Vector3::from(pts[j - 1].real_mm),
                Vector3::from(pts[j].real_mm),
                Vector3::from(pts[j + 1].real_mm),
            );
            let tan = (c - a).normalize();
            let mut n3 = Vector3::x().cross(&tan);
            // Outward: away from the axis.
            if n3.dot(&Vector3::new(0.0, b.y, 0.0)) < 0.0 {
                n3 = -n3;
            }
            let h = 1e-3;
            let q0 = project(refl(b));
            let q1 = project(refl(b + n3 * h));
            worst_proj = worst_proj.max((q0[0] - pts[j].px[0]).hypot(q0[1] - pts[j].px[1]));
            let d = [(q1[0] - q0[0]) / h, (q1[1] - q0[1]) / h];
            let (pa, pc) = (project(refl(a)), project(refl(c)));
            let ti = [pc[0] - pa[0], pc[1] - pa[1]];
            let lt = ti[0].hypot(ti[1]);
            let mut nrm = [-ti[1] / lt, ti[0] / lt];
            let mut scale = nrm[0] * d[0] + nrm[1] * d[1];
            if scale < 0.0 {
                nrm = [-nrm[0], -nrm[1]];
                scale = -scale;
            }
            let hx = 0.01;
            let img = |v: Vector3<f64>| project(refl(v));
            let sub = |p: [f64; 2], q: [f64; 2], k: f64| [(p[0] - q[0]) * k, (p[1] - q[1]) * k];
            let sheet = scene.sheet_mm;
            let a_host = sub(
                img(b + Vector3::x() * hx),
                img(b - Vector3::x() * hx),
                sheet / (2.0 * hx),
            );
            let (sp, sm) = (surface(b.z, hx), surface(b.z, -hx));
            let a_ex = sub(img(sp), img(sm), sheet / (2.0 * hx));
            let dc = sub(pc, pa, 0.5);
            let cross = |u: [f64; 2], v: [f64; 2]| (u[0] * v[1] - u[1] * v[0]).abs();
            let d_host = cross(dc, a_host);
            let d_ex = cross(dc, a_ex);
            let sx = (sp - sm) / (2.0 * hx);
            let area = ((c - a) * 0.5).cross(&sx).norm();
            let dphi = 0.5 * (a - src).angle(&(c - src));
            let _ = src;
            line.push(Tp {
                px: pts[j].px,
                w: thread.form_coordinate(b.z, theta),
                nrm,
                scale,
                bands: [
                    BandPoint {
                        c: pts[j].px,
                        a: a_host,
                        w: d_host,
                    },
                    BandPoint {
                        c: pts[j].px,
                        a: a_ex,
                        w: d_ex,
                    },
                    BandPoint {
                        c: pts[j].px,
                        a: a_ex,
                        w: dphi * d_ex / area,
                    },
                ],
            });
        }
        lines.push(line);
    }
    println!("  projection check: worst {worst_proj:.2e} px");
    let pitch = thread.pitch;
    let mut acc = vec![[0.0f64; 5]; BINS];
    let mut feet = vec![];
    for (p, q) in raw.iter().zip(corrected) {
        let mut best = (f64::INFINITY, 0usize, 0usize);
        for (li, l) in lines.iter().enumerate() {
            for (j, tp) in l.iter().enumerate() {
                let d2 = (tp.px[0] - p.0).powi(2) + (tp.px[1] - p.1).powi(2);
                if d2 < best.0 {
                    best = (d2, li, j);
                }
            }
        }
        if best.0 > 4.0 {
            continue;
        }
        let tp = &lines[best.1][best.2];
        // Signed distance along the local normal (the line is straight to 1e-4 px
        // over one sample step).
        let e_raw = (p.0 - tp.px[0]) * tp.nrm[0] + (p.1 - tp.px[1]) * tp.nrm[1];
        let e_cor = (q.0 - tp.px[0]) * tp.nrm[0] + (q.1 - tp.px[1]) * tp.nrm[1];
        let bin = (((tp.w / pitch + 0.5) * BINS as f64) as usize).min(BINS - 1);
        let bin = if std::env::var_os("SIDE").is_some_and(|v| v == "1") != (best.1 == 1) {
            continue;
        } else {
            bin
        };
        feet.push(([p.0, p.1], best.1, best.2, bin));
        let a = &mut acc[bin];
        a[0] += 1.0;
        a[1] += e_raw;
        a[2] += e_cor;
        a[3] += e_raw / tp.scale * 1e3;
        a[4] += e_cor / tp.scale * 1e3;
    }
    // Forward-model predictions at each centre's nearest truth sample.
    let bands: Vec<Vec<Vec<BandPoint>>> = (0..3)
        .map(|v| {
            lines
                .iter()
                .map(|l| l.iter().map(|tp| tp.bands[v]).collect())
                .collect()
        })
        .collect();
    let mut pred = vec![[0.0f64; 4]; BINS];
    let mut read = vec![(0.0f64, 0.0f64); BINS];
    for &(p, li, j, bin) in &feet {
        let tp = &lines[li][j];
        // Steger's own read of the exact model from the centre's pixel.
        if let Some(r) = steger_read(
            &bands[2][li],
            [p[0].round(), p[1].round()],
            scene.blur_px,
            smooth,
        ) {
            read[bin].0 += 1.0;
            read[bin].1 += (r[0] - tp.px[0]) * tp.nrm[0] + (r[1] - tp.px[1]) * tp.nrm[1];
        }
        let o: Vec<Option<f64>> = (0..3)
            .map(|v| band_ridge_offset(&bands[v][li], tp.px, tp.nrm, scene.blur_px, smooth))
            .collect();
        if let [Some(a), Some(b), Some(c)] = o[..] {
            pred[bin][0] += 1.0;
            pred[bin][1] += a;
            pred[bin][2] += b;
            pred[bin][3] += c;
        }
    }
    println!(
        "  along the profile (w/P, crest 0, roots +-0.5): n, raw px, corrected px, raw um, corrected um (+ outward); forward model px: a host w D, a exact w D, a exact w full; Steger's read of the last from the centre's pixel"
    );
    for (b, ((a, f), rd)) in acc.iter().zip(&pred).zip(&read).enumerate() {
        let n = a[0].max(1.0);
        let m = f[0].max(1.0);
        println!(
            "   {:+.3} {:4} {:+.4} {:+.4} {:+6.2} {:+6.2}   {:+.4} {:+.4} {:+.4} {:+.4}",
            (b as f64 + 0.5) / BINS as f64 - 0.5,
            a[0],
            a[1] / n,
            a[2] / n,
            a[3] / n,
            a[4] / n,
            f[1] / m,
            f[2] / m,
            f[3] / m,
            rd.1 / rd.0.max(1.0)
        );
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
