//! Gauge pins for `threadcam-sim render-gauge --pin` (issue 17 item 5): a plain
//! cylinder of radius `r` whose axis lies in the plate (axial) plane `z = 0` along
//! world x, at plate height `Y = y0`, seen through the thread renderer's camera
//! ([`CameraParams`]: `--view telecentric|pinhole`, `--camera-distance`,
//! `--camera-tilt`), its ends out of view (the pin is longer than the field).
//!
//! # The exact outline (closed form)
//!
//! Every ray through the plate line `{x = X, z = 0}` lies in one plane (through the
//! camera centre `C`, or along the view direction `v`), whose points are
//! `(X + kappa z, y, z)` ([`super::view`]). The cylinder is `(y - y0)^2 + z^2
//! <= r^2` whatever x is, so in that plane its section is the circle of radius `r`
//! around `(y0, 0)` in the `(y, z)` coordinates, and the plane's points project onto
//! the plate along lines of the `(y, z)` plane:
//!
//! - **Pinhole**: central projection from `(C_y, C_z)`. With `s = C_y - y0`, `h = C_z`,
//!   the line from `(s, h)` (relative to the circle's centre) to the plate point
//!   `(q, 0)` is at distance `|h q| / sqrt((s - q)^2 + h^2)` from the centre; setting
//!   it to `r` gives `(h^2 - r^2) q^2 + 2 r^2 s q - r^2 (s^2 + h^2) = 0`, i.e.
//!   `q = r (-r s -+ h sqrt(s^2 + h^2 - r^2)) / (h^2 - r^2)`. The two tangents cross
//!   the plate at `y0 + q_low` and `y0 + q_up`; with the camera straight above the
//!   axis (`s = 0`, `h = D`) the apparent radius is `r D / sqrt(D^2 - r^2)`.
//! - **Telecentric**: parallel projection along `(v_y, v_z)`: `Y' = y - (v_y / v_z) z`
//!   is extreme on the circle at `y0 -+ r sqrt(1 + (v_y / v_z)^2)`; square on, exactly
//!   `r`.
//!
//! The outline is independent of X (`C_x`, `v_x` only shear the ray planes along the
//! axis): two straight lines `Y = y0 + q` of the plate, parallel to the axis.
//!
//! # Image formation
//!
//! As the thread renderer ([`super::super`]): transmittance 0 inside the silhouette,
//! blurred as `Phi(d / sigma)` of the signed distance `d` (px, positive outside) of the
//! pixel's plate point to the nearer outline line, converted from mm to px with the
//! local Jacobian of the pixel -> plate map along the line's normal; grey level
//! `obj + (bg - obj) T` with the vignetted (and, here, linearly falling) backlight,
//! plus the counter-based Gaussian noise of the thread renderer; rounded, clamped.

use image::GrayImage;
use serde::{Deserialize, Serialize};

use crate::render::{
    BLUR_SUPPORT_SIGMAS, CameraMap, CameraParams, SceneError, V2, View, gaussian_pair, noise_key,
    normal_cdf,
};

/// How the pin is seen: the part of the camera the outline depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PinView {
    /// Parallel rays along the unit direction `v` (towards the camera, `v_z > 0`).
    Telecentric {
        /// The view direction.
        v: [f64; 3],
    },
    /// A pinhole camera centred at `c` (world mm, `c_z > 0`).
    Pinhole {
        /// The camera centre.
        c: [f64; 3],
    },
}

impl PinView {
    /// The view of a thread-renderer camera (`None` for the flat view, where a pin
    /// has no meaning).
    pub fn of_camera(cam: &CameraParams) -> Option<Self> {
        match cam.view {
            View::Flat => None,
            View::Telecentric => cam.view_direction().map(|v| PinView::Telecentric { v }),
            View::Pinhole => Some(PinView::Pinhole {
                c: cam.camera_centre(),
            }),
        }
    }
}

/// The exact outline in the plate plane, `[Y_low, Y_up]` (mm), of a cylinder of radius
/// `r` with its axis on the plate line `Y = y0` (module doc). `None` if the camera is
/// inside the cylinder or behind the plate.
pub fn pin_outline(view: PinView, r: f64, y0: f64) -> Option<[f64; 2]> {
    if !(r > 0.0 && r.is_finite() && y0.is_finite()) {
        return None;
    }
    match view {
        PinView::Telecentric { v } => {
            if v[2] <= 0.0 {
                return None;
            }
            let t = v[1] / v[2];
            let a = r * (1.0 + t * t).sqrt();
            Some([y0 - a, y0 + a])
        }
        PinView::Pinhole { c } => {
            let (s, h) = (c[1] - y0, c[2]);
            let disc = s * s + h * h - r * r;
            if h <= r || disc <= 0.0 {
                return None;
            }
            let den = h * h - r * r;
            let root = h * disc.sqrt();
            let q_low = r * (-r * s - root) / den;
            let q_up = r * (-r * s + root) / den;
            Some([y0 + q_low, y0 + q_up])
        }
    }
}

/// A gauge pin's scene: its size and where its axis lies.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pin {
    /// True (certified) diameter, mm.
    pub diameter_mm: f64,
    /// Plate Y of the axis (mm); the axis is the plate line along world x.
    pub axis_y_mm: f64,
}

/// The truth of one rendered pin image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PinTruth {
    /// The pin.
    pub pin: Pin,
    /// `telecentric` or `pinhole`.
    pub projection: String,
    /// World mm -> undistorted pixel, row-major (`K [r1 r2 t]` for a pinhole).
    pub homography: [f64; 9],
    /// The camera matrix (pinhole: `K`; telecentric: the lens's, if any).
    pub camera_matrix: Option<[f64; 9]>,
    /// Lens distortion k1,k2,p1,p2,k3, if any.
    pub distortion: Option<[f64; 5]>,
    /// Telecentric view direction (unit, towards the camera).
    pub view_direction: Option<[f64; 3]>,
    /// Pinhole camera centre, world mm.
    pub camera_centre_mm: Option<[f64; 3]>,
    /// The outline seen in the plate plane, `[Y_low, Y_up]`, mm.
    pub outline_mm: [f64; 2],
    /// `Y_up - Y_low`: the diameter an uncorrected (planar) measurement sees, mm.
    pub apparent_diameter_mm: f64,
    /// `apparent - true`, um.
    pub apparent_excess_um: f64,
    /// Image size, px.
    pub image_size: [u32; 2],
    /// The camera as rendered.
    pub camera: CameraParams,
    /// Noise seed.
    pub seed: u64,
}

/// Checks that both outline lines cross the frame from one side to the opposite one
/// (left to right, or top to bottom), each at least `margin` px from the frame's
/// corners, so that the ends of the field see the pin's full width.
fn fits(map: &CameraMap, w: u32, h: u32, outline: [f64; 2], margin: f64) -> bool {
    let (wf, hf) = (w as f64, h as f64);
    // Border samples (every px) of one side, as plate Y; the crossings of each outline
    // line, in px along the side.
    let crossings = |pts: &[V2], y: f64| -> Vec<f64> {
        let mut out = Vec::new();
        let vals: Vec<f64> = pts.iter().map(|p| map.to_world(*p).y - y).collect();
        for (k, pair) in vals.windows(2).enumerate() {
            if let [a, b] = pair
                && a.is_finite()
                && b.is_finite()
                && (a * b < 0.0 || *a == 0.0)
            {
                out.push(k as f64);
            }
        }
        out
    };
    let side = |from: V2, to: V2, n: usize| -> Vec<V2> {
        (0..=n)
            .map(|k| {
                let t = k as f64 / n as f64;
                V2::new(from.x + t * (to.x - from.x), from.y + t * (to.y - from.y))
            })
            .collect()
    };
    let clean = |pts: &[V2]| -> bool {
        let n = pts.len() as f64 - 1.0;
        outline.iter().all(|&y| {
            let c = crossings(pts, y);
            c.len() == 1 && c.iter().all(|&k| k >= margin && k <= n - margin)
        })
    };
    let (nw, nh) = (w as usize, h as usize);
    let left = side(V2::new(0.0, 0.0), V2::new(0.0, hf - 1.0), nh);
    let right = side(V2::new(wf - 1.0, 0.0), V2::new(wf - 1.0, hf - 1.0), nh);
    let top = side(V2::new(0.0, 0.0), V2::new(wf - 1.0, 0.0), nw);
    let bottom = side(V2::new(0.0, hf - 1.0), V2::new(wf - 1.0, hf - 1.0), nw);
    (clean(&left) && clean(&right)) || (clean(&top) && clean(&bottom))
}

/// Checks the camera and that a cylinder of `diameter_mm` on the plate line
/// `Y = axis_y_mm` is seen whole across the frame (both outline lines cross it from one
/// side to the opposite one, clear of the corners by the blur support plus the edge
/// detector's plateau); returns its outline and the camera's pixel <-> plate map.
pub fn cylinder_in_frame(
    cam: &CameraParams,
    diameter_mm: f64,
    axis_y_mm: f64,
) -> Result<([f64; 2], CameraMap), SceneError> {
    let bad = |s: String| SceneError::Camera(s);
    cam.validate()?;
    let view = PinView::of_camera(cam).ok_or_else(|| {
        bad("a gauge pin or plug is a 3-D object: use --view telecentric or pinhole".into())
    })?;
    let r = 0.5 * diameter_mm;
    let outline = pin_outline(view, r, axis_y_mm).ok_or_else(|| {
        bad(format!(
            "cylinder of {diameter_mm} mm: the camera is inside it or behind the plate"
        ))
    })?;
    let h = cam
        .homography()
        .ok_or_else(|| bad("degenerate homography".into()))?;
    let map = CameraMap { h, lens: cam.lens };
    let margin = BLUR_SUPPORT_SIGMAS * cam.blur_px + 8.0;
    if !fits(&map, cam.width, cam.height, outline, margin) {
        return Err(bad(format!(
            "{diameter_mm} mm (seen {:.3} mm wide) does not fit the {}x{} frame: both edges must cross it, {margin:.0} px from its corners",
            outline[1] - outline[0],
            cam.width,
            cam.height
        )));
    }
    Ok((outline, map))
}

/// Renders a gauge pin through `cam` (its view, blur, noise, vignetting, levels;
/// `light_gradient`: the backlight falls by this fraction from the left to the right
/// edge of the frame). Fails (bad input) on a diameter <= 0, the flat view, a camera
/// inside the pin, or a pin that does not cross the frame with both edges.
pub fn render_pin(
    cam: &CameraParams,
    pin: &Pin,
    light_gradient: f64,
    seed: u64,
) -> Result<(GrayImage, PinTruth), SceneError> {
    let bad = |s: String| SceneError::Camera(s);
    if !(pin.diameter_mm.is_finite() && pin.diameter_mm > 0.0) {
        return Err(bad(format!(
            "pin diameter {} mm: must be > 0",
            pin.diameter_mm
        )));
    }
    if !pin.axis_y_mm.is_finite() {
        return Err(bad("pin axis offset must be a finite number".into()));
    }
    if !(0.0..1.0).contains(&light_gradient) {
        return Err(bad("light gradient must be within 0..1".into()));
    }
    let (outline, map) = cylinder_in_frame(cam, pin.diameter_mm, pin.axis_y_mm)?;
    let view = PinView::of_camera(cam).ok_or_else(|| bad("flat view".into()))?;
    let sigma = cam.blur_px;
    let (w, ht) = (cam.width as usize, cam.height as usize);
    let img_centre = V2::new(0.5 * (w as f64 - 1.0), 0.5 * (ht as f64 - 1.0));
    let inv_r2 = 1.0 / img_centre.dot(img_centre).max(1e-9);
    let key = noise_key(seed);
    let mut buf = vec![0u8; w * ht];
    let up = V2::new(0.0, 1.0);
    let down = V2::new(0.0, -1.0);
    for (j, row) in buf.chunks_exact_mut(w).enumerate() {
        let mut pair = [0.0; 2];
        for (i, o) in row.iter_mut().enumerate() {
            let p = V2::new(i as f64, j as f64);
            let wp = map.to_world(p);
            // Signed distance (mm, positive outside) to the nearer line, and its normal.
            let (d_lo, d_up) = (outline[0] - wp.y, wp.y - outline[1]);
            let (d, n) = if d_up >= d_lo {
                (d_up, up)
            } else {
                (d_lo, down)
            };
            let t = if sigma > 0.0 {
                let d_px = d / map.mm_per_px_along(p, n);
                normal_cdf(d_px / sigma)
            } else if d > 0.0 {
                1.0
            } else {
                0.0
            };
            let rr = p - img_centre;
            let bg = cam.background
                * (1.0 - cam.vignetting * rr.dot(rr) * inv_r2)
                * (1.0 - light_gradient * i as f64 / (w as f64 - 1.0).max(1.0));
            let mut v = cam.object + (bg - cam.object) * t;
            if cam.noise > 0.0 {
                if i % 2 == 0 {
                    pair = gaussian_pair(key, (i / 2) as u32, j as u32);
                }
                v += cam.noise * pair[i % 2];
            }
            *o = (v.clamp(0.0, 255.0) + 0.5) as u8;
        }
    }
    let img = GrayImage::from_raw(cam.width, cam.height, buf)
        .ok_or_else(|| bad("image buffer size mismatch".into()))?;
    let pinhole = cam.view == View::Pinhole;
    let apparent = outline[1] - outline[0];
    let truth = PinTruth {
        pin: *pin,
        projection: cam.view.name().to_string(),
        homography: map.h.row_major(),
        camera_matrix: if pinhole {
            Some(cam.pinhole_camera_matrix())
        } else {
            cam.lens.map(|l| l.camera_matrix())
        },
        distortion: cam.lens.map(|l| l.distortion()),
        view_direction: match view {
            PinView::Telecentric { v } => Some(v),
            PinView::Pinhole { .. } => None,
        },
        camera_centre_mm: match view {
            PinView::Pinhole { c } => Some(c),
            PinView::Telecentric { .. } => None,
        },
        outline_mm: outline,
        apparent_diameter_mm: apparent,
        apparent_excess_um: (apparent - pin.diameter_mm) * 1e3,
        image_size: [cam.width, cam.height],
        camera: cam.clone(),
        seed,
    };
    Ok((img, truth))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(view: View, d: f64, tilt: [f64; 2]) -> CameraParams {
        CameraParams {
            width: 1200,
            height: 1000,
            mm_per_px: 0.03,
            view,
            camera_distance_mm: d,
            camera_tilt_deg: tilt,
            noise: 0.0,
            ..CameraParams::default()
        }
    }

    /// The closed form `r D / sqrt(D^2 - r^2)` of the camera straight above the axis,
    /// and a brute-force check of the tilted case: the plate point `y0 + q` is on the
    /// outline iff its ray from `C` is tangent to the circle (distance `r`).
    #[test]
    fn pin_outline_matches_the_closed_form_and_is_tangent() {
        for (r, d) in [(5.0, 200.0), (12.5, 200.0), (2.5, 150.0), (15.0, 600.0)] {
            let o = pin_outline(PinView::Pinhole { c: [0.0, 0.0, d] }, r, 0.0).unwrap();
            let want = r * d / (d * d - r * r).sqrt();
            assert!((o[1] - want).abs() < 1e-12 && (o[0] + want).abs() < 1e-12);
            let t = pin_outline(PinView::Telecentric { v: [0.0, 0.0, 1.0] }, r, 1.0).unwrap();
            assert!((t[0] - (1.0 - r)).abs() < 1e-12 && (t[1] - (1.0 + r)).abs() < 1e-12);
        }
        let c = crate::render::view::pinhole_centre(300.0, [1.5, -2.0]);
        let (r, y0) = (9.0, 2.0);
        let o = pin_outline(PinView::Pinhole { c }, r, y0).unwrap();
        for q in o {
            // Distance from the axis point (y0, 0) to the line (C_y, C_z) -> (q, 0).
            let (dy, dz) = (q - c[1], -c[2]);
            let dist = ((y0 - c[1]) * dz - (0.0 - c[2]) * dy).abs() / dy.hypot(dz);
            assert!((dist - r).abs() < 1e-9, "{dist}");
        }
    }

    /// The rendered image's 50 % crossings sit on the closed-form outline, and the
    /// renderer's refusals.
    #[test]
    fn rendered_pin_edges_sit_on_the_outline() {
        let c = cam(View::Pinhole, 200.0, [0.0, 0.0]);
        let pin = Pin {
            diameter_mm: 10.0,
            axis_y_mm: 0.0,
        };
        let (img, truth) = render_pin(&c, &pin, 0.0, 1).unwrap();
        let want = 5.0 * 200.0 / (200.0f64 * 200.0 - 25.0).sqrt();
        assert!((truth.outline_mm[1] - want).abs() < 1e-12);
        // Column 600: the upper edge at plate Y = want, i.e. pixel row cy - want / s.
        let row = 0.5 * 999.0 - want / 0.03;
        let col: Vec<f64> = (0..1000)
            .map(|j| img.get_pixel(600, j).0[0] as f64)
            .collect();
        let mid = 0.5 * (col[(row - 10.0) as usize] + col[(row + 10.0) as usize]);
        let k = (row as usize - 3..row as usize + 3)
            .find(|&k| (col[k] - mid) * (col[k + 1] - mid) <= 0.0)
            .unwrap();
        let x = k as f64 + (mid - col[k]) / (col[k + 1] - col[k]);
        assert!((x - row).abs() < 0.08, "edge at {x}, outline at {row}");
        for (d, y) in [(0.0, 0.0), (-3.0, 0.0), (40.0, 0.0), (10.0, 14.0)] {
            let e = render_pin(
                &c,
                &Pin {
                    diameter_mm: d,
                    axis_y_mm: y,
                },
                0.0,
                1,
            );
            assert!(e.is_err(), "{d} {y}");
        }
        assert!(render_pin(&cam(View::Flat, 200.0, [0.0, 0.0]), &pin, 0.0, 1).is_err());
    }
}
