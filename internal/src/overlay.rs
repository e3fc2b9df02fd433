//! The internal-thread overlay (issue 7 item 4): the frame with the stripe centres of
//! both sides, the crest and root apexes and the fitted crest / root lines drawn back
//! into the image through the rig (seed Eq. 9, forward), and below it the profile
//! plot: each side's real profile in the longitudinal section (axial `u` and radial
//! `r` in mm, ticks labelled), its apexes and its crest and root lines, and the values
//! with their verdicts.
//!
//! ```text
//! ┌──────────────────────────── frame ─────────────────────────────┐
//! │  stripe centres (left orange, right cyan), apexes, crest/root  │
//! │  lines through the mirrors; legend                              │
//! ├──────────────────────── profile plot ──────────────────────────┤
//! │  RIGHT (I2): r(u) mm, crest line green, root line blue         │
//! │  LEFT  (I1): r(u) mm                                            │
//! └────────────────────────────────────────────────────────────────┘
//! ```

use super::measure::InternalRun;
use super::parameters::SideProfile;
use super::reconstruct::{Face, Reconstructor};
use threadcam_host::overlay::canvas::{Canvas, Rgb};
use threadcam_host::tolerance::{Status, Verdict};

const SIDE: [Rgb; 2] = [[255, 150, 0], [0, 200, 255]];
const CREST: Rgb = [60, 230, 60];
const ROOT: Rgb = [90, 130, 255];
const APEX: Rgb = [255, 235, 0];
const AXES: Rgb = [150, 150, 150];
const TEXT: Rgb = [235, 235, 235];
/// The fitted form on the profile plot.
const FORM: Rgb = [255, 255, 255];

fn status_colour(s: Status) -> Rgb {
    match s {
        Status::Pass => [60, 220, 60],
        Status::Indeterminate => [255, 190, 0],
        Status::Fail => [255, 50, 50],
    }
}

/// The pixel of side point `(u, r)`.
fn pixel(
    rec: &Reconstructor,
    run: &InternalRun,
    s: &SideProfile,
    u: f64,
    r: f64,
) -> Option<[f64; 2]> {
    let p = run.measurement.axis.point(u, s.w_sign * r);
    rec.project(&p, s.face)
}

#[allow(clippy::too_many_arguments)]
/// A line `r = a + b u` of a side over `[u0, u1]`, sampled (the mirror and the lens
/// bend nothing here, but distortion would).
fn image_line(
    c: &mut Canvas,
    rec: &Reconstructor,
    run: &InternalRun,
    s: &SideProfile,
    a: f64,
    (u0, u1): (f64, f64),
    w: f64,
    col: Rgb,
) {
    const N: usize = 32;
    let mut last = None;
    for i in 0..=N {
        let u = u0 + (u1 - u0) * i as f64 / N as f64;
        let p = pixel(rec, run, s, u, a + s.lines.slope * u);
        if let (Some(p), Some(q)) = (p, last) {
            c.line(q, p, w, col);
        }
        last = p;
    }
}

fn u_range(s: &SideProfile) -> (f64, f64) {
    s.profile
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p[0]), b.max(p[0]))
        })
}

/// Draws the overlay of a measured frame.
pub fn draw(
    grey: &image::GrayImage,
    run: &InternalRun,
    rec: &Reconstructor,
    verdict: Option<&Verdict>,
    title: &str,
) -> image::RgbImage {
    let (w, h) = grey.dimensions();
    let unit = f64::from(w.max(h)) / 1000.0;
    let lw = (0.6 * unit).max(1.0);
    let ts = (1.4 * unit).round().max(1.0) as i64;
    let plot_h = (f64::from(h) * 0.75).round().max(300.0) as u32;
    let mut full = Canvas::from_grey(&image::GrayImage::new(w, h + plot_h));
    // The frame, brightened so the stripe and the drawing both show.
    for (x, y, p) in grey.enumerate_pixels() {
        let v = p.0[0];
        full.img.put_pixel(x, y, image::Rgb([v, v, v]));
    }
    let m = &run.measurement;
    // Stripe centres.
    for p in &run.real {
        full.disc(p.px, 0.5 * lw, SIDE[p.face.index()]);
    }
    for s in &m.sides {
        let range = u_range(s);
        image_line(
            &mut full,
            rec,
            run,
            s,
            s.lines.crest_intercept_mm,
            range,
            lw,
            CREST,
        );
        image_line(
            &mut full,
            rec,
            run,
            s,
            s.lines.root_intercept_mm,
            range,
            lw,
            ROOT,
        );
        for a in s.crests.iter().chain(&s.roots) {
            if let Some(q) = pixel(rec, run, s, a.u_mm, a.r_mm) {
                full.disc(q, 1.5 * lw, APEX);
            }
        }
    }
    // Legend, top-left.
    let mut lines: Vec<(String, Rgb)> = vec![(title.to_string(), TEXT)];
    let st = |key: &str| {
        verdict
            .and_then(|v| v.parameters.iter().find(|p| p.parameter == key))
            .map_or(TEXT, |p| status_colour(p.status))
    };
    lines.push((
        format!(
            "PITCH {:.4} MM +- {:.4} (LEAD {} THREADS {:.4} MM)",
            m.pitch_mm, m.pitch_se_mm, m.lead_threads, m.lead_mm
        ),
        st("pitch_mm"),
    ));
    lines.push((
        format!(
            "TOOTH HEIGHT {:.4} MM +- {:.4}",
            m.tooth_height_mm, m.tooth_height_se_mm
        ),
        st("tooth_height_mm"),
    ));
    lines.push((
        format!(
            "TAPER {:.2} MM/M +- {:.2}",
            m.taper_mm_per_m, m.taper_se_mm_per_m
        ),
        st("taper_mm_per_m"),
    ));
    if let Some(v) = verdict {
        lines.push((
            format!(
                "{}: {}",
                v.standard.to_uppercase(),
                v.overall.name().to_uppercase()
            ),
            status_colour(v.overall),
        ));
    }
    let lh = 9 * ts;
    let bw = lines
        .iter()
        .map(|(t, _)| Canvas::text_width(t, ts))
        .max()
        .unwrap_or(0)
        + 4 * ts;
    full.rect(0, 0, bw, lines.len() as i64 * lh + 3 * ts, [0, 0, 0], 0.7);
    for (i, (t, col)) in lines.iter().enumerate() {
        full.text(2 * ts, 2 * ts + i as i64 * lh, t, ts, *col);
    }

    // Profile plot: right side on top, left below (a longitudinal section seen from
    // the camera side), each panel with its own radial range.
    let (ua, ub) = m
        .sides
        .iter()
        .map(u_range)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (c, d)| {
            (a.min(c), b.max(d))
        });
    let margin_l = 14 * ts;
    let margin_b = 12 * ts;
    let x0 = margin_l as f64;
    let x1 = f64::from(w) - 4.0 * ts as f64;
    let panel_h = (f64::from(plot_h) - 2.5 * margin_b as f64) / 2.0;
    let sx = (x1 - x0) / (ub - ua).max(1e-6);
    for (slot, face) in [Face::I2, Face::I1].into_iter().enumerate() {
        let s = &m.sides[face.index()];
        let top = f64::from(h) + margin_b as f64 * 0.5 + slot as f64 * (panel_h + margin_b as f64);
        let bottom = top + panel_h;
        let (rlo, rhi) = s
            .profile
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p[1]), b.max(p[1]))
            });
        let pad = 0.08 * (rhi - rlo).max(0.1);
        let (rlo, rhi) = (rlo - pad, rhi + pad);
        let sy = panel_h / (rhi - rlo);
        let to = |u: f64, r: f64| [x0 + (u - ua) * sx, bottom - (r - rlo) * sy];
        // Frame and ticks.
        full.line([x0, top], [x0, bottom], 1.0, AXES);
        full.line([x0, bottom], [x1, bottom], 1.0, AXES);
        let ustep = nice_step(ub - ua, 8.0);
        let mut u = (ua / ustep).ceil() * ustep;
        while u <= ub {
            let p = to(u, rlo);
            full.line(p, [p[0], p[1] + 2.0 * ts as f64], 1.0, AXES);
            full.text(
                p[0] as i64 - 2 * ts,
                p[1] as i64 + 3 * ts,
                &format!("{u:.0}"),
                ts,
                AXES,
            );
            u += ustep;
        }
        let rstep = nice_step(rhi - rlo, 4.0);
        let mut r = (rlo / rstep).ceil() * rstep;
        while r <= rhi {
            let p = to(ua, r);
            full.line([p[0] - 2.0 * ts as f64, p[1]], p, 1.0, AXES);
            full.text(2 * ts, p[1] as i64 - 3 * ts, &format!("{r:.1}"), ts, AXES);
            r += rstep;
        }
        let label = format!(
            "{} ({}): R MM VS AXIAL U MM, H {:.4} MM, {} CRESTS {} ROOTS",
            face.side().to_uppercase(),
            face.name(),
            s.lines.tooth_height_mm,
            s.crests.len(),
            s.roots.len()
        );
        full.text(
            x0 as i64 + 2 * ts,
            top as i64,
            &label,
            ts,
            SIDE[face.index()],
        );
        for p in &s.profile {
            full.disc(to(p[0], p[1]), 0.6 * lw, SIDE[face.index()]);
        }
        let (sa, sb) = u_range(s);
        for (a, col) in [
            (s.lines.crest_intercept_mm, CREST),
            (s.lines.root_intercept_mm, ROOT),
        ] {
            full.line(
                to(sa, a + s.lines.slope * sa),
                to(sb, a + s.lines.slope * sb),
                lw,
                col,
            );
        }
        if let Some(f) = &s.form {
            // The fitted form, every 0.02 mm.
            let n = ((sb - sa) / 0.02).ceil().max(1.0) as usize;
            let pts: Vec<[f64; 2]> = (0..=n)
                .filter_map(|i| {
                    let u = sa + (sb - sa) * i as f64 / n as f64;
                    f.form.radius(u).map(|r| to(u, r))
                })
                .collect();
            for w in pts.windows(2) {
                full.line(w[0], w[1], 0.5 * lw, FORM);
            }
            full.text(
                x0 as i64 + 2 * ts,
                top as i64 + 9 * ts,
                &format!(
                    "FORM FIT: {} POINTS, RMS {:.1} UM, FLANKS {:.2} DEG",
                    f.points,
                    f.rms_mm * 1e3,
                    f.form.included_angle_deg()
                ),
                ts,
                FORM,
            );
        }
        for ap in s.crests.iter().chain(&s.roots) {
            full.disc(to(ap.u_mm, ap.r_mm), 1.5 * lw, APEX);
        }
    }
    full.img
}

/// A round tick step giving about `n` ticks over `span`.
fn nice_step(span: f64, n: f64) -> f64 {
    let raw = (span / n).max(1e-9);
    let p = 10f64.powf(raw.log10().floor());
    let f = raw / p;
    p * if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    }
}
