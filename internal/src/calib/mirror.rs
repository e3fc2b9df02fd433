//! Step (c) of seed 4.2: the mirror planes from real/virtual target point pairs.
//!
//! Per image (a dot target standing in front of a face, seen directly and in the
//! face): the target detector finds one grid; that grid's region is painted white and
//! the detector runs again for the other. Each grid's pose comes from
//! [`super::pnp`] (a target's mirror image is a proper planar target too: mirroring
//! `R (x, y, 0) + t` equals a rotation of the same pattern, `(L R diag(1,1,-1)) (x,
//! y, 0)`), so both grids' dot centres are known in the camera frame. The detector's
//! labels are fixed only up to the grid's symmetries (and the mirror image is seen
//! reversed), so the pairing is the relabelling of the second grid (4 for a
//! rectangular grid, 8 for a square one) for which the pairs best fit one reflection.
//!
//! Closed form (seed: "the 3D coordinates of matching point-pairs ... are utilized to
//! calculate the normal vectors ... as well as the points in their planes"): the
//! mirror is the perpendicular bisector plane of every pair `(X_i, Y_i)`: `n` is the
//! principal direction of the differences `X_i - Y_i` (SVD of their scatter, which
//! also holds when the midpoints are collinear, as for a plate perpendicular to the
//! face), `d` the mean of `n . (X_i + Y_i) / 2`.
//!
//! Refinement (optional, default on): per face, Levenberg-Marquardt over the mirror
//! (`n` in a 2-parameter tangent chart, `d`) and one pose per image (the real
//! target's), minimising the pixel reprojection of the real dots and of the virtual
//! dots predicted as `project(M (R m + t))` (seed Eq. 8 then Eq. 1): the maximum
//! likelihood estimate under pixel noise, where the closed form weighs every 3D
//! coordinate alike although the poses' depth is far less certain than their
//! lateral position.
//!
//! Units: mm, camera frame, px. Output `d < 0` (normal towards the camera).

use super::pnp::{PlanarPose, target_pose};
use super::{CameraModel, InternalCalibError, MAX_PAIR_RMS_MM, numeric_jacobian};
use crate::rig::Plane;
use nalgebra::{DVector, Matrix3, Vector3};
use serde::Serialize;
use std::path::{Path, PathBuf};
use threadcam_host::calib::camera::Pose;
use threadcam_host::calib::detect::{DetectError, GreyF32, TargetSpec, detect};
use threadcam_host::calib::refine::{LmOptions, levenberg_marquardt};

/// Image points of a grid (px), model order.
type Points = Vec<(f64, f64)>;

/// Mask growth beyond the first grid's outer dots, in dot spacings.
pub const MASK_MARGIN_SPACINGS: f64 = 0.75;

/// A face's fit.
#[derive(Clone, Debug, Serialize)]
pub struct MirrorFit {
    /// "I1" or "I2".
    pub name: &'static str,
    /// The plane (camera frame, `d < 0`), refined if asked.
    pub plane: Plane,
    /// The closed-form bisector plane over all pairs.
    pub closed_form: Plane,
    /// RMS of `|Y - mirror(X)|` over the pairs with the output plane (mm; the 3D
    /// points from each grid's own pose).
    pub pair_rms_mm: f64,
    /// Reprojection RMS of the refinement (px), if refined.
    pub refined_rms_px: Option<f64>,
    /// Pairs used.
    pub pairs: usize,
    /// Images used.
    pub images: usize,
}

/// What one mirror image gave.
#[derive(Clone, Debug, Serialize)]
pub struct MirrorImage {
    /// The image.
    pub file: PathBuf,
    /// The face it shows ("I1" or "I2").
    pub mirror: &'static str,
    /// RMS of `|Y - mirror(X)|` with this image's own bisector plane (mm).
    pub pair_rms_mm: f64,
    /// Reprojection RMS of the real target's pose (px).
    pub real_rms_px: f64,
    /// Reprojection RMS of the virtual target's pose (px).
    pub virtual_rms_px: f64,
}

/// One image's grids, oriented: real first.
struct Pairs {
    real_pose: PlanarPose,
    real_obs: Vec<(f64, f64)>,
    /// Virtual observations in the real grid's labelling.
    virt_obs: Vec<(f64, f64)>,
    real: Vec<Vector3<f64>>,
    virt: Vec<Vector3<f64>>,
}

/// The relabellings of a `cols` x `rows` grid that keep its shape: index maps.
fn symmetries(cols: usize, rows: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    for transpose in [false, true] {
        if transpose && cols != rows {
            continue;
        }
        for fi in [false, true] {
            for fj in [false, true] {
                let map = (0..rows)
                    .flat_map(|j| (0..cols).map(move |i| (i, j)))
                    .map(|(i, j)| {
                        let (i, j) = if transpose { (j, i) } else { (i, j) };
                        let i = if fi { cols - 1 - i } else { i };
                        let j = if fj { rows - 1 - j } else { j };
                        j * cols + i
                    })
                    .collect();
                out.push(map);
            }
        }
    }
    out
}

/// The perpendicular-bisector plane of pairs `(x_i, y_i)` (module doc), `d < 0`.
pub fn bisector_plane(x: &[Vector3<f64>], y: &[Vector3<f64>]) -> Option<Plane> {
    if x.len() != y.len() || x.is_empty() {
        return None;
    }
    let mut s = Matrix3::zeros();
    for (a, b) in x.iter().zip(y) {
        let dv = a - b;
        s += dv * dv.transpose();
    }
    let eig = s.symmetric_eigen();
    let imax = (0..3).max_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b]))?;
    let n: Vector3<f64> = eig.eigenvectors.column(imax).into_owned();
    let d = x
        .iter()
        .zip(y)
        .map(|(a, b)| n.dot(&(0.5 * (a + b))))
        .sum::<f64>()
        / x.len() as f64;
    let (n, d) = if d > 0.0 { (-n, -d) } else { (n, d) };
    let p = Plane {
        n: [n.x, n.y, n.z],
        d,
    };
    (n.norm() - 1.0).abs().lt(&1e-9).then_some(p)
}

/// RMS of `|y - mirror(x)|` (mm).
pub fn pair_rms(m: &Plane, x: &[Vector3<f64>], y: &[Vector3<f64>]) -> f64 {
    let s: f64 = x
        .iter()
        .zip(y)
        .map(|(a, b)| (m.reflect_point(a) - b).norm_squared())
        .sum();
    (s / x.len().max(1) as f64).sqrt()
}

/// A copy of `img` with the quadrilateral `quad` (px) painted `level`.
fn paint(img: &GreyF32, quad: &[(f64, f64); 4], level: f32) -> GreyF32 {
    let (w, h) = (img.width(), img.height());
    let inside = |x: f64, y: f64| {
        let mut sign = 0.0f64;
        for k in 0..4 {
            let a = quad[k];
            let b = quad[(k + 1) % 4];
            let c = (b.0 - a.0) * (y - a.1) - (b.1 - a.1) * (x - a.0);
            if c != 0.0 {
                if sign == 0.0 {
                    sign = c.signum();
                } else if c.signum() != sign {
                    return false;
                }
            }
        }
        true
    };
    let data = (0..w * h)
        .map(|k| {
            let (x, y) = ((k % w) as f64, (k / w) as f64);
            if inside(x, y) {
                level
            } else {
                img.get(x as isize, y as isize)
            }
        })
        .collect();
    GreyF32::from_vec(w, h, data).unwrap_or_else(|| img.clone())
}

/// Both grids of a mirror image: the detector's first, then the other.
fn two_grids(img: &GreyF32, spec: &TargetSpec) -> Result<(Points, Points), DetectError> {
    let a = detect(img, spec)?.points;
    let (cols, rows, _) = spec.grid();
    let at = |i: usize, j: usize| a.get(j * cols + i).copied().unwrap_or((f64::NAN, f64::NAN));
    let grow = |p: (f64, f64), q: (f64, f64)| {
        (
            p.0 + MASK_MARGIN_SPACINGS * (p.0 - q.0),
            p.1 + MASK_MARGIN_SPACINGS * (p.1 - q.1),
        )
    };
    let (c1, r1) = (cols - 1, rows - 1);
    let quad = [
        grow(at(0, 0), at(1, 1)),
        grow(at(c1, 0), at(c1 - 1, 1)),
        grow(at(c1, r1), at(c1 - 1, r1 - 1)),
        grow(at(0, r1), at(1, r1 - 1)),
    ];
    // Paint with the paper's white (the image's brightest grey), so no dot is left.
    let mut white = 0.0f32;
    for j in 0..img.height() as isize {
        for i in 0..img.width() as isize {
            white = white.max(img.get(i, j));
        }
    }
    let masked = paint(img, &quad, white);
    let b = detect(&masked, spec)?.points;
    Ok((a, b))
}

/// One image: grids, poses, pairing, orientation (real = in front of the mirror).
fn image_pairs(
    cam: &CameraModel,
    path: &Path,
    spec: &TargetSpec,
) -> Result<(Pairs, Plane, MirrorImage), InternalCalibError> {
    let det_err = |source| InternalCalibError::Detect {
        path: path.to_path_buf(),
        source,
    };
    let img = GreyF32::open(path).map_err(det_err)?;
    let (a, b) = two_grids(&img, spec).map_err(det_err)?;
    let pose_err = |reason| InternalCalibError::Pose {
        path: path.to_path_buf(),
        reason,
    };
    let (pa, oa) = target_pose(cam, spec, &a).map_err(pose_err)?;
    let (pb, ob) = target_pose(cam, spec, &b).map_err(pose_err)?;
    let model = spec.model();
    let (cols, rows, _) = spec.grid();
    let xa: Vec<Vector3<f64>> = model.iter().map(|m| pa.point(m.0, m.1)).collect();
    let mut best: Option<(f64, Plane, Vec<usize>)> = None;
    for map in symmetries(cols, rows) {
        let yb: Vec<Vector3<f64>> = map
            .iter()
            .filter_map(|k| model.get(*k).map(|m| pb.point(m.0, m.1)))
            .collect();
        let Some(pl) = bisector_plane(&xa, &yb) else {
            continue;
        };
        let r = pair_rms(&pl, &xa, &yb);
        if best.as_ref().is_none_or(|b| r < b.0) {
            best = Some((r, pl, map));
        }
    }
    let (rms, plane, map) = best.ok_or(InternalCalibError::NotAReflection {
        path: path.to_path_buf(),
        rms_mm: f64::INFINITY,
        max_mm: MAX_PAIR_RMS_MM,
    })?;
    if rms > MAX_PAIR_RMS_MM {
        return Err(InternalCalibError::NotAReflection {
            path: path.to_path_buf(),
            rms_mm: rms,
            max_mm: MAX_PAIR_RMS_MM,
        });
    }
    let yb: Vec<Vector3<f64>> = map
        .iter()
        .filter_map(|k| model.get(*k).map(|m| pb.point(m.0, m.1)))
        .collect();
    let ob_mapped: Vec<(f64, f64)> = map.iter().filter_map(|k| ob.get(*k).copied()).collect();
    // The real grid is on the camera's side of the mirror.
    let side_a: f64 = xa.iter().map(|p| plane.distance(p)).sum();
    let mirror = if plane.n[0] < 0.0 { "I1" } else { "I2" };
    let pairs = if side_a >= 0.0 {
        let info = MirrorImage {
            file: path.to_path_buf(),
            mirror,
            pair_rms_mm: rms,
            real_rms_px: pa.rms_px,
            virtual_rms_px: pb.rms_px,
        };
        (
            Pairs {
                real_pose: pa,
                real_obs: oa,
                virt_obs: ob_mapped,
                real: xa,
                virt: yb,
            },
            info,
        )
    } else {
        // B is real: relabel A by the inverse map, so both use B's labels.
        let mut inv = vec![0usize; map.len()];
        for (i, k) in map.iter().enumerate() {
            if let Some(s) = inv.get_mut(*k) {
                *s = i;
            }
        }
        let xb: Vec<Vector3<f64>> = model.iter().map(|m| pb.point(m.0, m.1)).collect();
        let ya: Vec<Vector3<f64>> = inv.iter().filter_map(|i| xa.get(*i).copied()).collect();
        let oa_mapped: Vec<(f64, f64)> = inv.iter().filter_map(|i| oa.get(*i).copied()).collect();
        let info = MirrorImage {
            file: path.to_path_buf(),
            mirror,
            pair_rms_mm: rms,
            real_rms_px: pb.rms_px,
            virtual_rms_px: pa.rms_px,
        };
        (
            Pairs {
                real_pose: pb,
                real_obs: ob,
                virt_obs: oa_mapped,
                real: xb,
                virt: ya,
            },
            info,
        )
    };
    Ok((pairs.0, plane, pairs.1))
}

/// An orthonormal pair perpendicular to `n`.
fn tangents(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = n.cross(&a).normalize();
    let e2 = n.cross(&e1);
    (e1, e2)
}

/// LM over the mirror and each image's real pose (module doc). Returns the plane
/// and the reprojection RMS (px).
fn refine(
    cam: &CameraModel,
    spec: &TargetSpec,
    init: &Plane,
    imgs: &[&Pairs],
) -> Option<(Plane, f64)> {
    let model = spec.model();
    let n0 = init.normal();
    let (e1, e2) = tangents(&n0);
    let mut p0 = vec![0.0, 0.0, init.d];
    for im in imgs {
        p0.extend_from_slice(&im.real_pose.pose.rvec);
        p0.extend_from_slice(&im.real_pose.pose.t);
    }
    let plane_of = |p: &DVector<f64>| -> Option<Plane> {
        let n = n0 + e1 * p[0] + e2 * p[1];
        let len = n.norm();
        (len > 0.0).then(|| {
            let n = n / len;
            Plane {
                n: [n.x, n.y, n.z],
                d: p[2],
            }
        })
    };
    let f = |p: &DVector<f64>| -> Option<DVector<f64>> {
        let m = plane_of(p)?;
        let mut out = Vec::with_capacity(imgs.len() * model.len() * 4);
        for (k, im) in imgs.iter().enumerate() {
            let o = 3 + 6 * k;
            let pose = Pose {
                rvec: [p[o], p[o + 1], p[o + 2]],
                t: [p[o + 3], p[o + 4], p[o + 5]],
            };
            let r = pose.rotation();
            let t = Vector3::from(pose.t);
            for ((mp, ro), vo) in model.iter().zip(&im.real_obs).zip(&im.virt_obs) {
                let x = r * Vector3::new(mp.0, mp.1, 0.0) + t;
                let (u, v) = cam.project(&x)?;
                out.push(u - ro.0);
                out.push(v - ro.1);
                let (u, v) = cam.project(&m.reflect_point(&x))?;
                out.push(u - vo.0);
                out.push(v - vo.1);
            }
        }
        Some(DVector::from_vec(out))
    };
    let res = levenberg_marquardt(
        f,
        |p| numeric_jacobian(&f, p, 1e-7),
        DVector::from_vec(p0),
        &LmOptions {
            max_iterations: 200,
            ..LmOptions::default()
        },
    )?;
    let m = plane_of(&res.params)?;
    let rms = (res.residuals.norm_squared() / (res.residuals.len() / 2).max(1) as f64).sqrt();
    let m = if m.d > 0.0 {
        Plane {
            n: [-m.n[0], -m.n[1], -m.n[2]],
            d: -m.d,
        }
    } else {
        m
    };
    rms.is_finite().then_some((m, rms))
}

/// Step (c): both mirror planes from the mirror images (module doc).
pub fn fit_mirrors(
    cam: &CameraModel,
    files: &[PathBuf],
    spec: &TargetSpec,
    do_refine: bool,
) -> Result<([MirrorFit; 2], Vec<MirrorImage>), InternalCalibError> {
    if files.len() < 2 {
        return Err(InternalCalibError::TooFewMirrorImages { got: files.len() });
    }
    let mut per: Vec<(Pairs, MirrorImage)> = Vec::new();
    for f in files {
        let (p, _, info) = image_pairs(cam, f, spec)?;
        per.push((p, info));
    }
    let mut fits = Vec::new();
    for name in ["I1", "I2"] {
        let imgs: Vec<&Pairs> = per
            .iter()
            .filter(|(_, i)| i.mirror == name)
            .map(|(p, _)| p)
            .collect();
        if imgs.is_empty() {
            return Err(InternalCalibError::NoMirrorImages { mirror: name });
        }
        let x: Vec<Vector3<f64>> = imgs.iter().flat_map(|p| p.real.iter().copied()).collect();
        let y: Vec<Vector3<f64>> = imgs.iter().flat_map(|p| p.virt.iter().copied()).collect();
        let closed = bisector_plane(&x, &y).ok_or(InternalCalibError::Refine {
            mirror: name,
            reason: "no bisector plane",
        })?;
        let (plane, refined_rms_px) = if do_refine {
            let (p, r) = refine(cam, spec, &closed, &imgs).ok_or(InternalCalibError::Refine {
                mirror: name,
                reason: "the reprojection is undefined (a point behind the camera)",
            })?;
            (p, Some(r))
        } else {
            (closed, None)
        };
        fits.push(MirrorFit {
            name,
            pair_rms_mm: pair_rms(&plane, &x, &y),
            plane,
            closed_form: closed,
            refined_rms_px,
            pairs: x.len(),
            images: imgs.len(),
        });
    }
    let infos = per.into_iter().map(|(_, i)| i).collect();
    let [a, b]: [MirrorFit; 2] = fits.try_into().map_err(|_| InternalCalibError::Refine {
        mirror: "I1",
        reason: "internal: two faces expected",
    })?;
    Ok(([a, b], infos))
}
