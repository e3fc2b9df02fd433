//! The measurement drawn on its image (issue 4 item 5; the seed's Figure 25, legible):
//! flank lines, apexes, crest / root / pitch lines, the three diameters as
//! dimension lines, every tooth numbered, and a legend with the values coloured by
//! their verdict.
//!
//! ```text
//! grey image ─► Canvas (RGB) ◄─ device features (pixels): flank segments, apexes,
//!                           ◄─ thread parameters (world mm ─► pixels through the
//!                              mapping's inverse): crest/root/pitch lines, diameters
//!                           ◄─ legend: values ± U, verdict colours
//! ```
//!
//! Sizes scale with the image (`unit` = max(width, height) / 1000 px) so the labels
//! stay readable when a 20 MP frame is viewed whole.

pub mod canvas;
pub mod font;

use crate::measure::{Mapping, Measurement, batch};
use crate::tolerance::{Param, Status, Verdict};
use canvas::{Canvas, Rgb};
use std::path::Path;
use threadcam_protocol::{Hand, Point};

const LEFT_FLANK: Rgb = [255, 140, 0];
const RIGHT_FLANK: Rgb = [0, 200, 255];
const APEX: Rgb = [255, 230, 0];
const CREST: Rgb = [60, 220, 60];
const ROOT: Rgb = [80, 120, 255];
const PITCH: Rgb = [255, 255, 255];
const TOOTH_LABEL: Rgb = [255, 255, 0];
const PASS: Rgb = [60, 220, 60];
const INDETERMINATE: Rgb = [255, 190, 0];
const FAIL: Rgb = [255, 50, 50];
const PLAIN: Rgb = [235, 235, 235];

fn px(p: &Point) -> [f64; 2] {
    [f64::from(p.x_q8) / 256.0, f64::from(p.y_q8) / 256.0]
}

fn to_pixel(map: &Mapping, w: [f64; 2]) -> Option<[f64; 2]> {
    match map {
        Mapping::Scale(s) => Some([w[0] / s, w[1] / s]),
        Mapping::Calibrated(m) => m.world_to_pixel(w[0], w[1]).ok().map(|(u, v)| [u, v]),
    }
}

fn status_colour(s: Option<Status>) -> Rgb {
    match s {
        Some(Status::Pass) => PASS,
        Some(Status::Indeterminate) => INDETERMINATE,
        Some(Status::Fail) => FAIL,
        None => PLAIN,
    }
}

/// A world line of one profile: a point on it and the axis direction.
struct WLine {
    p: [f64; 2],
    d: [f64; 2],
}

impl WLine {
    /// Through the mean of the points, along the axis direction `d` (the lines of
    /// diameters are parallel to the axis as measured).
    fn through(points: &[[f64; 2]], d: [f64; 2]) -> Option<WLine> {
        if points.is_empty() {
            return None;
        }
        let n = points.len() as f64;
        let p = points
            .iter()
            .fold([0.0, 0.0], |a, q| [a[0] + q[0] / n, a[1] + q[1] / n]);
        Some(WLine { p, d })
    }
    fn at(&self, u: f64) -> [f64; 2] {
        // u: axial coordinate (projection on d) of the returned point.
        let u0 = self.p[0] * self.d[0] + self.p[1] * self.d[1];
        [
            self.p[0] + (u - u0) * self.d[0],
            self.p[1] + (u - u0) * self.d[1],
        ]
    }
}

/// Draws a world polyline (sampled, so distortion bends it as the camera sees it).
fn world_line(c: &mut Canvas, map: &Mapping, a: [f64; 2], b: [f64; 2], w: f64, col: Rgb) {
    const SAMPLES: usize = 24;
    let mut last: Option<[f64; 2]> = None;
    for i in 0..=SAMPLES {
        let t = i as f64 / SAMPLES as f64;
        let p = to_pixel(map, [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        if let (Some(p), Some(q)) = (p, last) {
            c.line(q, p, w, col);
        }
        last = p;
    }
}

/// Draws the overlay of measurement `m` on its grey image.
pub fn draw(
    grey: &image::GrayImage,
    m: &Measurement,
    map: &Mapping,
    verdict: Option<&Verdict>,
    title: &str,
) -> image::RgbImage {
    let mut c = Canvas::from_grey(grey);
    let unit = f64::from(grey.width().max(grey.height())) / 1000.0;
    let lw = (0.5 * unit).max(1.0);
    let text_scale = (1.4 * unit).round().max(1.0) as i64;
    let v = &m.vision;
    let p = &m.params;

    // The legend goes between the profiles at 66 % of the axial range (the dark body
    // of the rod, away from the teeth and the dimension lines); top-left without an
    // axis.
    let mut legend_centre: Option<[f64; 2]> = None;

    // Flank lines: the fitted segments, a little extended.
    for l in &v.lines {
        let (a, b) = (px(&l.ends[0]), px(&l.ends[1]));
        let e = [0.08 * (b[0] - a[0]), 0.08 * (b[1] - a[1])];
        let col = if l.hand == Hand::Left {
            LEFT_FLANK
        } else {
            RIGHT_FLANK
        };
        c.line(
            [a[0] - e[0], a[1] - e[1]],
            [b[0] + e[0], b[1] + e[1]],
            lw,
            col,
        );
    }

    // Crest, root and pitch lines and the diameters, in world coordinates.
    if let Some(d) = p.axis_direction {
        let axial = |q: [f64; 2]| q[0] * d[0] + q[1] * d[1];
        let (lo, hi) = p
            .teeth
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
                (lo.min(axial(t.apex_mm)), hi.max(axial(t.apex_mm)))
            });
        let pitch = p.pitch.map_or(0.0, |e| e.value);
        let (lo, hi) = (lo - 0.5 * pitch, hi + 0.5 * pitch);
        let of = |side: &str, f: fn(&crate::measure::ToothParams) -> Option<[f64; 2]>| {
            let pts: Vec<[f64; 2]> = p
                .teeth
                .iter()
                .filter(|t| t.side == side)
                .filter_map(f)
                .collect();
            WLine::through(&pts, d)
        };
        // (points, colour, parameter, axial position of the dimension line, position
        // of its label along it)
        type Kind = (
            fn(&crate::measure::ToothParams) -> Option<[f64; 2]>,
            Rgb,
            Param,
            f64,
            f64,
        );
        let kinds: [Kind; 3] = [
            (|t| t.crest_mm, CREST, Param::MajorDiameterMm, 0.12, 0.3),
            (
                |t| t.pitch_point_mm,
                PITCH,
                Param::PitchDiameterMm,
                0.22,
                0.5,
            ),
            (|t| t.root_mm, ROOT, Param::MinorDiameterMm, 0.32, 0.7),
        ];
        for (f, col, param, at, label_at) in kinds {
            let (Some(up), Some(down)) = (of("upper", f), of("lower", f)) else {
                continue;
            };
            for l in [&up, &down] {
                world_line(&mut c, map, l.at(lo), l.at(hi), 0.6 * lw, col);
            }
            if param == Param::PitchDiameterMm {
                let u = lo + 0.66 * (hi - lo);
                let (a, b) = (up.at(u), down.at(u));
                legend_centre = to_pixel(map, [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]);
            }
            // The dimension line, perpendicular to the axis.
            let u = lo + at * (hi - lo);
            let (a, b) = (up.at(u), down.at(u));
            world_line(&mut c, map, a, b, lw, col);
            for end in [a, b] {
                if let Some(q) = to_pixel(map, end) {
                    c.disc(q, 2.0 * lw, col);
                }
            }
            if let (Some(a), Some(b), Some(e)) =
                (to_pixel(map, a), to_pixel(map, b), batch::value(m, param))
            {
                let label = format!("{} {:.4}", short(param), e.value);
                let mid = [
                    a[0] + label_at * (b[0] - a[0]),
                    a[1] + label_at * (b[1] - a[1]),
                ];
                let status = verdict.and_then(|v| status_of(v, param));
                let w = Canvas::text_width(&label, text_scale);
                let (x, y) = (
                    mid[0] as i64 + (2.0 * unit) as i64,
                    mid[1] as i64 - 4 * text_scale,
                );
                c.rect(
                    x - text_scale,
                    y - text_scale,
                    w + 2 * text_scale,
                    9 * text_scale,
                    [0, 0, 0],
                    0.6,
                );
                c.text(x, y, &label, text_scale, status_colour(status));
            }
        }
    }

    // Apexes, crest and root points, tooth numbers.
    for t in &v.teeth {
        let apex = px(&t.apex);
        c.disc(apex, 1.5 * lw, APEX);
        for (q, col) in [(t.crest, CREST), (t.root, ROOT)] {
            if let Some(q) = q {
                c.disc(px(&q), 1.2 * lw, col);
            }
        }
    }
    for (k, t) in p.teeth.iter().enumerate() {
        let Some(dev) = v
            .teeth
            .iter()
            .find(|d| d.left == t.left_line && d.right == t.right_line)
        else {
            continue;
        };
        let apex = px(&dev.apex);
        let (Some(l), Some(r)) = (
            v.lines.get(usize::from(dev.left)),
            v.lines.get(usize::from(dev.right)),
        ) else {
            continue;
        };
        let (cl, cr) = (px(&l.centroid), px(&r.centroid));
        let mid = [0.5 * (cl[0] + cr[0]), 0.5 * (cl[1] + cr[1])];
        let out = [apex[0] - mid[0], apex[1] - mid[1]];
        let n = (out[0] * out[0] + out[1] * out[1]).sqrt().max(1e-9);
        let label = format!("{}", k + 1);
        let dist = 9.0 * text_scale as f64;
        let pos = [apex[0] + out[0] / n * dist, apex[1] + out[1] / n * dist];
        let w = Canvas::text_width(&label, text_scale);
        c.text(
            pos[0] as i64 - w / 2,
            pos[1] as i64 - 7 * text_scale / 2,
            &label,
            text_scale,
            TOOTH_LABEL,
        );
    }

    legend(&mut c, m, verdict, title, text_scale, legend_centre);
    c.img
}

fn short(p: Param) -> &'static str {
    match p {
        Param::PitchMm => "PITCH",
        Param::MajorDiameterMm => "MAJOR",
        Param::MinorDiameterMm => "MINOR",
        Param::PitchDiameterMm => "PITCH DIA",
        Param::EffectiveDiameterMm => "(MAJ+MIN)/2",
        Param::FlankAngleDeg => "FLANK ANGLE",
        Param::HalfAngleLeftDeg => "HALF ANGLE L",
        Param::HalfAngleRightDeg => "HALF ANGLE R",
    }
}

fn status_of(v: &Verdict, p: Param) -> Option<Status> {
    v.parameters
        .iter()
        .find(|q| q.parameter == p.key())
        .map(|q| q.status)
}

fn legend(
    c: &mut Canvas,
    m: &Measurement,
    verdict: Option<&Verdict>,
    title: &str,
    s: i64,
    centre: Option<[f64; 2]>,
) {
    let mut lines: Vec<(String, Rgb)> = vec![(title.to_string(), PLAIN)];
    lines.push((
        format!("{} TEETH, {:.1} MS", m.params.teeth.len(), m.elapsed_ms),
        PLAIN,
    ));
    // How the outline was read: the projection and the helix (or a flat object).
    let md = &m.model;
    lines.push((
        format!(
            "{}{}{} {}",
            md.projection.to_uppercase(),
            if md.assumed { " (ASSUMED)" } else { "" },
            md.camera_distance_mm
                .map_or(String::new(), |d| format!(" AT {d:.0} MM")),
            if md.object == "planar" {
                "PLANAR".to_string()
            } else if !md.applied {
                "HELIX MODEL NOT APPLIED".to_string()
            } else {
                format!(
                    "HELIX {}-HAND {} START{}",
                    md.hand.to_uppercase(),
                    md.starts,
                    if md.starts == 1 { "" } else { "S" }
                )
            }
        ),
        PLAIN,
    ));
    for p in Param::ALL {
        let Some(e) = batch::value(m, p) else {
            lines.push((
                format!("{:<13} NOT MEASURED", short(p)),
                status_colour(verdict.and_then(|v| status_of(v, p))),
            ));
            continue;
        };
        let (digits, unit, uscale, uunit) = if p.unit() == "deg" {
            (3, "DEG", 1.0, "DEG")
        } else {
            (4, "MM", 1e3, "UM")
        };
        let u = e
            .uncertainty
            .map_or("-".into(), |u| format!("{:.2}", u * uscale));
        let st = verdict.and_then(|v| status_of(v, p));
        let tag = st.map_or(String::new(), |s| format!("  {}", s.name().to_uppercase()));
        lines.push((
            format!(
                "{:<13} {:.*} {unit} ± {u} {uunit}{tag}",
                short(p),
                digits,
                e.value
            ),
            status_colour(st),
        ));
    }
    if let Some(v) = verdict {
        lines.push((
            format!(
                "{}: {}",
                v.standard.to_uppercase(),
                v.overall.name().to_uppercase()
            ),
            status_colour(Some(v.overall)),
        ));
    }
    let lh = 9 * s;
    let w = lines
        .iter()
        .map(|(t, _)| Canvas::text_width(t, s))
        .max()
        .unwrap_or(0)
        + 2 * s;
    let h = lines.len() as i64 * lh + s;
    let (x0, y0) = centre.map_or((0, 0), |q| {
        let x = (q[0] as i64 - w / 2).clamp(0, (i64::from(c.img.width()) - w).max(0));
        let y = (q[1] as i64 - h / 2).clamp(0, (i64::from(c.img.height()) - h).max(0));
        (x, y)
    });
    c.rect(x0, y0, w + 2 * s, h + 2 * s, [0, 0, 0], 0.75);
    for (i, (t, col)) in lines.iter().enumerate() {
        c.text(x0 + 2 * s, y0 + 2 * s + i as i64 * lh, t, s, *col);
    }
}

/// Writes the overlay PNG (fast compression: a 20 MP overlay in well under a second).
pub fn save(img: &image::RgbImage, path: &Path) -> Result<(), String> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    // Through a temporary file renamed into place (crate::files): a failed write
    // leaves the old file whole.
    crate::files::write_atomic_with(path, |w| {
        PngEncoder::new_with_quality(w, CompressionType::Fast, FilterType::Adaptive)
            .write_image(
                img.as_raw(),
                img.width(),
                img.height(),
                image::ExtendedColorType::Rgb8,
            )
            .map_err(std::io::Error::other)
    })
    .map_err(|e| e.to_string())
}

/// The overlay paths of a batch of images: [`path_for`] each, made unique: a name an
/// earlier image of the batch took gets `-2`, `-3`, ... before `.png` (two images
/// `x/part.png` and `y/part.png` give `OUT-part.png` and `OUT-part-2.png`).
pub fn paths_for(out: &Path, images: &[std::path::PathBuf]) -> Vec<std::path::PathBuf> {
    let mut taken = std::collections::HashSet::new();
    images
        .iter()
        .map(|img| {
            let first = path_for(out, img, images.len());
            let mut p = first.clone();
            let mut k = 2;
            while !taken.insert(p.clone()) {
                let stem = first
                    .file_stem()
                    .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
                p = first.with_file_name(format!("{stem}-{k}.png"));
                k += 1;
            }
            p
        })
        .collect()
}

/// The overlay path of image `index` of `count`: `out` itself for one image,
/// `STEM-IMAGESTEM.png` beside it for several.
pub fn path_for(out: &Path, image: &Path, count: usize) -> std::path::PathBuf {
    if count <= 1 {
        return out.to_path_buf();
    }
    let stem = out
        .file_stem()
        .map_or_else(|| "overlay".into(), |s| s.to_string_lossy().into_owned());
    let img = image
        .file_stem()
        .map_or_else(|| "image".into(), |s| s.to_string_lossy().into_owned());
    out.with_file_name(format!("{stem}-{img}.png"))
}
