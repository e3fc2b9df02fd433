//! Synthetic calibration targets and gauge blocks seen by a calibrated camera
//! (issue 5 items 5-6): chessboards and dot grids at given poses, and backlit length
//! and angle gauge blocks lying in a given plane, with exact ground truth.
//!
//! ```text
//!  TargetCamera (K, distortion | telecentric) + Pose ──► pixel -> world-plane map
//!        (per pixel centre: undistort by Newton, ray ∩ plane)
//!  pattern (chessboard / dots / gauge polygon), signed distances in the plane (mm)
//!        ──► px distances through the local Jacobian of the map ──► Gaussian blur
//!        ──► uneven light, seeded noise, rounding ──► 8-bit image + truth
//! ```
//!
//! This module deliberately shares no code with the host's calibration: the projection
//! (pinhole, Rodrigues poses) is written again here and the distortion is hil-sim's one
//! lens model ([`super::lens`], written independently of the host's), so the truth is
//! an independent check of the host.
//!
//! # Conventions
//!
//! Pixel centre of column `i`, row `j` is `(i, j)` (as in [`super`]). Pose: a target
//! point `X_w = (X, Y, 0)` (mm) is `X_c = R X_w + t` in the camera frame, `R` from the
//! Rodrigues vector `rvec` (rad). Pinhole: `(x, y) = (X_c / Z_c, Y_c / Z_c)`,
//! distorted by `[k1, k2, p1, p2, k3]` (OpenCV's formula), then
//! `u = fx x_d + skew y_d + cx`, `v = fy y_d + cy`. Telecentric: `u = m X_c + cx`,
//! `v = m Y_c + cy` with magnification `m` (px/mm) and no distortion.
//!
//! # Image formation and its one approximation
//!
//! Each pixel is the blurred pattern point-sampled at its centre (no pixel-area
//! integration; the Gaussian PSF of sigma `blur_px` is the whole response, as in
//! [`super`]). An edge is blurred exactly as a straight edge: `Phi(d_px / sigma)` with
//! `d_px` the signed world distance divided by the world distance per pixel along the
//! edge normal (the local Jacobian of the map, by central differences over
//! neighbouring pixel centres). A chessboard's inner corner is blurred as the product
//! of its two blurred edges, which is the exact Gaussian convolution only where the two
//! edges are perpendicular in the image; elsewhere it is an approximation that keeps
//! the point symmetry of the junction, so the blurred saddle stays exactly on the true
//! corner (to first order in the curvature of the lines).

use nalgebra::{Rotation3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::SceneError;
use super::geometry::normal_cdf;
use super::target_camera::{PlaneMap, px_distance};

/// The camera moved to [`super::target_camera`]; its paths here stay.
pub use super::target_camera::{TargetCamera, TargetPose};

/// A planar calibration target. Chessboard inner corner (i, j) and dot (i, j) lie at
/// world (i s, j s) mm, i in 0..cols, j in 0..rows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum TargetPattern {
    /// A chessboard of (cols + 1) x (rows + 1) squares on white paper.
    Chessboard {
        /// Inner corners per row.
        cols: u32,
        /// Inner corners per column.
        rows: u32,
        /// Square size, mm.
        square_mm: f64,
    },
    /// Dark dots on white paper.
    Dots {
        /// Dots per row.
        cols: u32,
        /// Dots per column.
        rows: u32,
        /// Centre spacing, mm.
        pitch_mm: f64,
        /// Dot diameter, mm.
        diameter_mm: f64,
    },
}

impl TargetPattern {
    /// Parses `chessboard:COLSxROWS:SQUARE_MM` or `dots:COLSxROWS:PITCH_MM[:DIAMETER_MM]`
    /// (diameter default: half the pitch).
    pub fn parse(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(':').collect();
        let dims = |d: &str| -> Result<(u32, u32), String> {
            let (c, r) = d
                .split_once(['x', 'X'])
                .ok_or_else(|| format!("`{d}`: expected COLSxROWS"))?;
            let c: u32 = c.parse().map_err(|_| format!("`{c}`: bad count"))?;
            let r: u32 = r.parse().map_err(|_| format!("`{r}`: bad count"))?;
            if !(2..=200).contains(&c) || !(2..=200).contains(&r) {
                return Err("counts must be within 2..=200".into());
            }
            Ok((c, r))
        };
        let mm = |v: &str| -> Result<f64, String> {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x > 0.0)
                .ok_or_else(|| format!("`{v}`: expected a positive length in mm"))
        };
        match parts.as_slice() {
            ["chessboard", d, s] => {
                let (cols, rows) = dims(d)?;
                Ok(TargetPattern::Chessboard {
                    cols,
                    rows,
                    square_mm: mm(s)?,
                })
            }
            ["dots", d, p, rest @ ..] if rest.len() <= 1 => {
                let (cols, rows) = dims(d)?;
                let pitch_mm = mm(p)?;
                let diameter_mm = match rest.first() {
                    Some(v) => mm(v)?,
                    None => 0.5 * pitch_mm,
                };
                if diameter_mm >= pitch_mm {
                    return Err("dot diameter must be below the pitch".into());
                }
                Ok(TargetPattern::Dots {
                    cols,
                    rows,
                    pitch_mm,
                    diameter_mm,
                })
            }
            _ => Err(format!(
                "`{s}`: expected chessboard:COLSxROWS:SQUARE_MM or dots:COLSxROWS:PITCH_MM[:DIAMETER_MM]"
            )),
        }
    }

    /// (cols, rows, spacing mm).
    pub fn grid(&self) -> (u32, u32, f64) {
        match *self {
            TargetPattern::Chessboard {
                cols,
                rows,
                square_mm,
            } => (cols, rows, square_mm),
            TargetPattern::Dots {
                cols,
                rows,
                pitch_mm,
                ..
            } => (cols, rows, pitch_mm),
        }
    }

    /// The feature points (inner corners or dot centres), row by row (j outer), mm.
    pub fn points(&self) -> Vec<[f64; 2]> {
        let (c, r, s) = self.grid();
        (0..r)
            .flat_map(|j| (0..c).map(move |i| [i as f64 * s, j as f64 * s]))
            .collect()
    }

    /// World extent [x0, y0, x1, y1] of the printed pattern (mm), without paper.
    pub fn extent(&self) -> [f64; 4] {
        let (c, r, s) = self.grid();
        match self {
            TargetPattern::Chessboard { .. } => [-s, -s, c as f64 * s, r as f64 * s],
            TargetPattern::Dots { diameter_mm, .. } => {
                let m = 0.5 * diameter_mm;
                [-m, -m, (c - 1) as f64 * s + m, (r - 1) as f64 * s + m]
            }
        }
    }

    /// Blackness (0 white .. 1 black) of the blurred pattern at world point `p` with
    /// Jacobian `j` (d(X, Y)/d(u, v), mm/px), blur `sigma` px. Shared with the
    /// internal rig's calibration scenes ([`crate::internal::calib`]).
    pub(crate) fn blackness(&self, p: [f64; 2], j: &[[f64; 2]; 2], sigma: f64) -> f64 {
        let edge = |d_px: f64| -> f64 {
            // Blurred sign: +1 far on the positive side.
            if sigma > 0.0 {
                2.0 * normal_cdf(d_px / sigma) - 1.0
            } else if d_px >= 0.0 {
                1.0
            } else {
                -1.0
            }
        };
        let step = |d_px: f64| -> f64 { 0.5 * (edge(d_px) + 1.0) };
        match *self {
            TargetPattern::Chessboard {
                cols,
                rows,
                square_mm: s,
            } => {
                // Nearest square boundary lines X = a s, Y = b s; the sign of the
                // checker on the positive side of each.
                // Only inner lines: outside the board the checker continues and the
                // extent mask below blanks it (no spurious lines along the border).
                let a = (p[0] / s).round().clamp(0.0, (cols - 1) as f64);
                let b = (p[1] / s).round().clamp(0.0, (rows - 1) as f64);
                let dx = px_distance(p[0] - a * s, [1.0, 0.0], j);
                let dy = px_distance(p[1] - b * s, [0.0, 1.0], j);
                // Square (qa, qb) = floor(X/s), floor(Y/s) is black when qa + qb is even.
                // Right of line a is square a; above line b is square b.
                let sx = if (a as i64).rem_euclid(2) == 0 {
                    1.0
                } else {
                    -1.0
                };
                let sy = if (b as i64).rem_euclid(2) == 0 {
                    1.0
                } else {
                    -1.0
                };
                let black_in = 0.5 * (1.0 + sx * edge(dx) * sy * edge(dy));
                let [x0, y0, x1, y1] = self.extent();
                let mx = step(px_distance(p[0] - x0, [1.0, 0.0], j))
                    * step(px_distance(x1 - p[0], [-1.0, 0.0], j));
                let my = step(px_distance(p[1] - y0, [0.0, 1.0], j))
                    * step(px_distance(y1 - p[1], [0.0, -1.0], j));
                black_in * mx * my
            }
            TargetPattern::Dots {
                cols,
                rows,
                pitch_mm: s,
                diameter_mm,
            } => {
                let a = (p[0] / s).round().clamp(0.0, (cols - 1) as f64);
                let b = (p[1] / s).round().clamp(0.0, (rows - 1) as f64);
                let (ex, ey) = (p[0] - a * s, p[1] - b * s);
                let r = (ex * ex + ey * ey).sqrt();
                let n = if r > 1e-12 {
                    [ex / r, ey / r]
                } else {
                    [1.0, 0.0]
                };
                let d = px_distance(r - 0.5 * diameter_mm, n, j);
                1.0 - step(d)
            }
        }
    }
}

/// Lighting and sensor of a rendered target or gauge image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Imaging {
    /// Gaussian blur sigma, px (0: hard point-sampled edges).
    pub blur_px: f64,
    /// Additive Gaussian noise sigma, grey levels.
    pub noise: f64,
    /// Grey level of white at the image centre.
    pub white: f64,
    /// Grey level of black.
    pub black: f64,
    /// Uneven light: relative linear fall-off of the white level across the image
    /// width (0.3: the right edge 30 % darker than the left).
    pub light_gradient: f64,
    /// Relative drop of the white level at the image corners (quadratic).
    pub vignetting: f64,
}

impl Default for Imaging {
    fn default() -> Self {
        Imaging {
            blur_px: 1.0,
            noise: 1.0,
            white: 220.0,
            black: 30.0,
            light_gradient: 0.2,
            vignetting: 0.1,
        }
    }
}

impl Imaging {
    fn validate(&self) -> Result<(), SceneError> {
        let bad = |w: &str| Err(SceneError::Camera(w.to_string()));
        let v = [
            self.blur_px,
            self.noise,
            self.white,
            self.black,
            self.light_gradient,
            self.vignetting,
        ];
        if v.iter().any(|x| !x.is_finite()) {
            return bad("imaging parameters must be finite");
        }
        if !(0.0..=20.0).contains(&self.blur_px) || self.noise < 0.0 {
            return bad("blur must be within 0..=20 px and noise >= 0");
        }
        if !(0.0..1.0).contains(&self.light_gradient) || !(0.0..1.0).contains(&self.vignetting) {
            return bad("light gradient and vignetting must be within 0..1");
        }
        if !(0.0..=255.0).contains(&self.white) || !(0.0..=255.0).contains(&self.black) {
            return bad("grey levels must be within 0..=255");
        }
        Ok(())
    }

    /// Renders an image whose blackness at each pixel is `f(world point, jacobian)`;
    /// pixels whose ray misses the plane are white.
    fn render(
        &self,
        cam: &TargetCamera,
        pose: &TargetPose,
        seed: u64,
        f: impl Fn([f64; 2], &[[f64; 2]; 2]) -> f64,
    ) -> image::GrayImage {
        let map = PlaneMap::new(cam, pose);
        let (w, h) = (map.w, map.h);
        let key = super::noise_key(seed);
        let (cxi, cyi) = (0.5 * (w as f64 - 1.0), 0.5 * (h as f64 - 1.0));
        let r2max = (cxi * cxi + cyi * cyi).max(1.0);
        let mut buf = vec![0u8; w * h];
        for (j, row) in buf.chunks_exact_mut(w).enumerate() {
            let mut pair = [0.0; 2];
            for (i, px) in row.iter_mut().enumerate() {
                let (p, jac) = map.point_and_jacobian(i, j);
                let q = if p[0].is_finite() && jac.iter().flatten().all(|x| x.is_finite()) {
                    f(p, &jac).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (du, dv) = (i as f64 - cxi, j as f64 - cyi);
                let light = (1.0 - self.light_gradient * i as f64 / w as f64)
                    * (1.0 - self.vignetting * (du * du + dv * dv) / r2max);
                let white = self.white * light;
                let mut val = white + (self.black - white) * q;
                if self.noise > 0.0 {
                    if i % 2 == 0 {
                        pair = super::gaussian_pair(key, (i / 2) as u32, j as u32);
                    }
                    val += self.noise * pair[i % 2];
                }
                *px = (val.clamp(0.0, 255.0) + 0.5) as u8;
            }
        }
        // The buffer has exactly w * h bytes.
        image::GrayImage::from_raw(w as u32, h as u32, buf).unwrap_or_default()
    }
}

/// One rendered target view's truth.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ViewTruth {
    /// Image file name (relative to the truth file).
    pub image: String,
    /// Pose of the target.
    pub pose: TargetPose,
    /// Exact (distorted) pixel of every feature point, in [`TargetPattern::points`]
    /// order.
    pub image_points: Vec<[f64; 2]>,
}

/// The truth file of a rendered target set.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TargetTruth {
    /// The camera.
    pub camera: TargetCamera,
    /// The target.
    pub target: TargetPattern,
    /// Lighting and sensor.
    pub imaging: Imaging,
    /// Seed of the noise (view k uses seed + k) and of the random poses.
    pub seed: u64,
    /// The target's feature points, mm, row by row.
    pub object_points: Vec<[f64; 2]>,
    /// Every view.
    pub views: Vec<ViewTruth>,
}

/// Renders one target view: the image and the exact image points.
pub fn render_target(
    cam: &TargetCamera,
    target: &TargetPattern,
    imaging: &Imaging,
    pose: &TargetPose,
    seed: u64,
) -> Result<(image::GrayImage, Vec<[f64; 2]>), SceneError> {
    cam.validate()?;
    imaging.validate()?;
    let pts = target
        .points()
        .iter()
        .map(|p| cam.project(pose, p[0], p[1]))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| SceneError::Camera("a target point lies behind the camera".into()))?;
    let sigma = imaging.blur_px;
    let img = imaging.render(cam, pose, seed, |p, j| target.blackness(p, j, sigma));
    Ok((img, pts))
}

/// Seeded random poses that keep the whole target (with one spacing of margin) inside
/// the image and at least `margin_px` from its border: tilts of 10-40 degrees (0-8
/// for a telecentric camera, where tilt only foreshortens) about random in-plane axes,
/// random in-plane rotation and position.
pub fn random_poses(
    cam: &TargetCamera,
    target: &TargetPattern,
    count: usize,
    seed: u64,
    margin_px: f64,
) -> Result<Vec<TargetPose>, SceneError> {
    cam.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x706f_7365);
    let [x0, y0, x1, y1] = target.extent();
    let (_, _, s) = target.grid();
    let corners = [
        [x0 - 0.5 * s, y0 - 0.5 * s],
        [x1 + 0.5 * s, y0 - 0.5 * s],
        [x0 - 0.5 * s, y1 + 0.5 * s],
        [x1 + 0.5 * s, y1 + 0.5 * s],
    ];
    let centre = [0.5 * (x0 + x1), 0.5 * (y0 + y1)];
    let size = (x1 - x0).max(y1 - y0);
    let (w, h) = (cam.width as f64, cam.height as f64);
    let mut out = Vec::with_capacity(count);
    let mut tries = 0usize;
    while out.len() < count {
        tries += 1;
        if tries > 200_000 {
            return Err(SceneError::Camera(
                "cannot place the target inside the image: make it smaller or the image larger"
                    .into(),
            ));
        }
        let tele = cam.telecentric_px_per_mm.is_some();
        let tilt = if tele {
            rng.random_range(0.0f64..8.0)
        } else {
            rng.random_range(10.0f64..40.0)
        }
        .to_radians();
        let axis_angle = rng.random_range(0.0..std::f64::consts::TAU);
        let spin = rng.random_range(-0.6f64..0.6);
        let fill = rng.random_range(0.45f64..0.8);
        // Rotation: spin about z, then tilt about an in-plane axis.
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), spin);
        let axis =
            nalgebra::Unit::new_normalize(Vector3::new(axis_angle.cos(), axis_angle.sin(), 0.0));
        let rt = Rotation3::from_axis_angle(&axis, tilt);
        let r = rt * rz;
        // Distance so the target spans `fill` of the smaller image side.
        let side = w.min(h);
        let z = match cam.telecentric_px_per_mm {
            Some(_) => 100.0,
            None => cam.fx * size / (fill * side),
        };
        let off = [
            rng.random_range(-0.3f64..0.3) * w,
            rng.random_range(-0.3f64..0.3) * h,
        ];
        let c_w = r * Vector3::new(centre[0], centre[1], 0.0);
        let (tx, ty) = match cam.telecentric_px_per_mm {
            Some(m) => (off[0] / m, off[1] / m),
            None => (off[0] * z / cam.fx, off[1] * z / cam.fy),
        };
        let t = Vector3::new(tx, ty, z) - c_w;
        let pose = TargetPose {
            rvec: {
                let a = r.scaled_axis();
                [a.x, a.y, a.z]
            },
            t: [t.x, t.y, t.z],
        };
        let inside = corners.iter().all(|c| {
            cam.project(&pose, c[0], c[1]).is_some_and(|p| {
                p[0] >= margin_px
                    && p[1] >= margin_px
                    && p[0] <= w - 1.0 - margin_px
                    && p[1] <= h - 1.0 - margin_px
            })
        });
        if inside {
            out.push(pose);
        }
    }
    Ok(out)
}

/// A gauge block lying flat in the target plane of a pose, seen backlit (dark on a
/// bright background).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum GaugeBlock {
    /// A length gauge block: measuring faces `length_mm` apart, `width_mm` wide.
    Length {
        /// Nominal (true) length between the measuring faces, mm.
        length_mm: f64,
        /// Width, mm (9 mm for rectangular blocks of this size).
        width_mm: f64,
    },
    /// An angle gauge block: a triangle with the measured angle `angle_deg` between two
    /// sides of `side_a_mm` and `side_b_mm`.
    Angle {
        /// True angle, degrees.
        angle_deg: f64,
        /// First side, mm.
        side_a_mm: f64,
        /// Second side, mm.
        side_b_mm: f64,
    },
}

impl GaugeBlock {
    /// The block's outline in its own frame (mm), counter-clockwise, the measured
    /// features at the origin: a length block spans x in [0, L]; an angle block has the
    /// measured vertex at the origin, first side along +x.
    pub fn outline(&self) -> Vec<[f64; 2]> {
        match *self {
            GaugeBlock::Length {
                length_mm,
                width_mm,
            } => vec![
                [0.0, 0.0],
                [length_mm, 0.0],
                [length_mm, width_mm],
                [0.0, width_mm],
            ],
            GaugeBlock::Angle {
                angle_deg,
                side_a_mm,
                side_b_mm,
            } => {
                let a = angle_deg.to_radians();
                vec![
                    [0.0, 0.0],
                    [side_a_mm, 0.0],
                    [side_b_mm * a.cos(), side_b_mm * a.sin()],
                ]
            }
        }
    }
}

/// Signed distance (mm, positive outside) from `p` to a convex polygon (ccw), and its
/// unit gradient.
fn polygon_distance(poly: &[[f64; 2]], p: [f64; 2]) -> (f64, [f64; 2]) {
    let n = poly.len();
    let mut best = f64::INFINITY;
    let mut grad = [1.0, 0.0];
    let mut inside = true;
    for k in 0..n {
        let a = poly[k];
        let b = poly[(k + 1) % n];
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let (px, py) = (p[0] - a[0], p[1] - a[1]);
        // Outward normal of a ccw edge: (ey, -ex).
        if ex * py - ey * px < 0.0 {
            inside = false;
        }
        let l2 = ex * ex + ey * ey;
        let t = if l2 > 0.0 {
            ((px * ex + py * ey) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (qx, qy) = (px - t * ex, py - t * ey);
        let d = (qx * qx + qy * qy).sqrt();
        if d < best {
            best = d;
            grad = if d > 1e-12 {
                [qx / d, qy / d]
            } else {
                let l = l2.sqrt().max(1e-300);
                [ey / l, -ex / l]
            };
        }
    }
    if inside {
        (-best, [-grad[0], -grad[1]])
    } else {
        (best, grad)
    }
}

/// A gauge block placed in the plane: rotation `angle_deg` about the plane's z and the
/// block frame's origin at `origin_mm`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// Block-frame origin in the plane, mm.
    pub origin_mm: [f64; 2],
    /// In-plane rotation, degrees.
    pub angle_deg: f64,
}

/// Renders a backlit gauge block in the plane of `pose`: the image and the outline's
/// vertices in plane mm.
pub fn render_gauge(
    cam: &TargetCamera,
    imaging: &Imaging,
    pose: &TargetPose,
    block: &GaugeBlock,
    place: &Placement,
    seed: u64,
) -> Result<(image::GrayImage, Vec<[f64; 2]>), SceneError> {
    cam.validate()?;
    imaging.validate()?;
    let (s, c) = place.angle_deg.to_radians().sin_cos();
    let poly: Vec<[f64; 2]> = block
        .outline()
        .iter()
        .map(|p| {
            [
                place.origin_mm[0] + c * p[0] - s * p[1],
                place.origin_mm[1] + s * p[0] + c * p[1],
            ]
        })
        .collect();
    // The image is mirrored when the plane's normal faces away; keep ccw in the plane.
    let sigma = imaging.blur_px;
    let img = imaging.render(cam, pose, seed, |p, j| {
        let (d, n) = polygon_distance(&poly, p);
        let dpx = px_distance(d, n, j);
        if sigma > 0.0 {
            normal_cdf(-dpx / sigma)
        } else if dpx <= 0.0 {
            1.0
        } else {
            0.0
        }
    });
    Ok((img, poly))
}
