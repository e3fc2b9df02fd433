//! Step (b) of seed 4.2: the laser plane from the stripe on a board at two or more
//! poses. Per pose, the board's corners give its pose (the board plane in the camera
//! frame, [`super::pnp`]); each stripe centre's ray meets that plane in a 3D point
//! (seed Eq. 4-6 with the board as the plane: "the 3D coordinates of all points on
//! the laser strip"). Over all poses the plane is the total-least-squares fit (seed:
//! "fitted ... by least square"): through the centroid, normal along the smallest
//! principal axis of the points' scatter (SVD), which minimises the sum of squared
//! orthogonal distances.
//!
//! Units: mm, camera frame; the output's `d > 0` (normal from the camera towards the
//! plane).

use super::pnp::{PlanarPose, target_pose};
use super::stripe::column_centroids;
use super::{
    CameraModel, InternalCalibError, MIN_LASER_POSES, MIN_PLANE_SPREAD_RATIO, MIN_STRIPE_POINTS,
};
use crate::rig::Plane;
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use std::path::PathBuf;
use threadcam_host::calib::detect::{GreyF32, TargetSpec, detect};

/// One laser-step pose as used.
#[derive(Clone, Debug, Serialize)]
pub struct LaserPose {
    /// Board image.
    pub board_image: PathBuf,
    /// Stripe image.
    pub stripe_image: PathBuf,
    /// Board pose reprojection RMS (px).
    pub board_rms_px: f64,
    /// Board plane (camera frame).
    pub board_plane: Plane,
    /// Stripe centres used.
    pub points: usize,
    /// RMS distance of this pose's stripe points from the fitted plane (mm).
    pub rms_mm: f64,
    /// The board's outer-corner polygon in the image (px), where stripe centres are
    /// taken (the blur step reuses it).
    #[serde(skip)]
    pub region_px: Vec<(f64, f64)>,
}

/// The fitted laser plane.
#[derive(Clone, Debug, Serialize)]
pub struct LaserFit {
    /// The plane (camera frame, `d > 0`).
    pub plane: Plane,
    /// RMS orthogonal distance of all stripe points (mm).
    pub rms_mm: f64,
    /// Largest orthogonal distance (mm).
    pub max_mm: f64,
    /// Stripe points over all poses.
    pub points: usize,
    /// Per pose.
    pub poses: Vec<LaserPose>,
}

/// Total-least-squares plane through `pts`: the plane, and the ratio of the second to
/// the first principal spread (0 for collinear points).
pub fn tls_plane(pts: &[Vector3<f64>]) -> Option<(Plane, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let c = pts.iter().sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    for p in pts {
        let q = p - c;
        cov += q * q.transpose();
    }
    let eig = cov.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b]));
    let [i0, i1, i2] = idx;
    let (l1, l2) = (eig.eigenvalues[i1].max(0.0), eig.eigenvalues[i2].max(0.0));
    let ratio = if l2 > 0.0 { (l1 / l2).sqrt() } else { 0.0 };
    let mut normal = eig.eigenvectors.column(i0).into_owned();
    if normal.dot(&c) < 0.0 {
        normal = -normal;
    }
    Some((Plane::through(normal, c)?, ratio))
}

/// Step (b): the laser plane from `(board image, stripe image)` pairs (module doc).
pub fn fit_laser_plane(
    cam: &CameraModel,
    pairs: &[(PathBuf, PathBuf)],
    spec: &TargetSpec,
) -> Result<LaserFit, InternalCalibError> {
    if pairs.len() < MIN_LASER_POSES {
        return Err(InternalCalibError::TooFewLaserPoses {
            got: pairs.len(),
            need: MIN_LASER_POSES,
        });
    }
    let (cols, _, _) = spec.grid();
    let mut all = Vec::new();
    let mut per_pose: Vec<(LaserPose, std::ops::Range<usize>)> = Vec::new();
    for (board_path, stripe_path) in pairs {
        let det_err = |source| InternalCalibError::Detect {
            path: board_path.clone(),
            source,
        };
        let board = GreyF32::open(board_path).map_err(det_err)?;
        let stripe = GreyF32::open(stripe_path).map_err(|e| InternalCalibError::Unreadable {
            path: stripe_path.clone(),
            detail: e.to_string(),
        })?;
        let (bw, bh) = (board.width(), board.height());
        if (stripe.width(), stripe.height()) != (bw, bh) {
            return Err(InternalCalibError::SizeMismatch {
                path: stripe_path.clone(),
                got: (stripe.width(), stripe.height()),
                want: (bw, bh),
            });
        }
        let det = detect(&board, spec).map_err(det_err)?;
        let (pose, _) =
            target_pose(cam, spec, &det.points).map_err(|reason| InternalCalibError::Pose {
                path: board_path.clone(),
                reason,
            })?;
        let plane = board_plane(&pose).ok_or(InternalCalibError::Pose {
            path: board_path.clone(),
            reason: "degenerate board plane",
        })?;
        let p = &det.points;
        let n = p.len();
        let region: Vec<(f64, f64)> = [0, cols - 1, n - 1, n - cols]
            .iter()
            .filter_map(|i| p.get(*i).copied())
            .collect();
        let centres = column_centroids(&stripe, &board, &region);
        let start = all.len();
        for (u, v) in &centres {
            if let Some(ray) = cam.ray(*u, *v)
                && let Some(s) = plane.ray_parameter(&ray)
            {
                all.push(ray * s);
            }
        }
        let got = all.len() - start;
        if got < MIN_STRIPE_POINTS {
            return Err(InternalCalibError::NoStripe {
                path: stripe_path.clone(),
                found: got,
                need: MIN_STRIPE_POINTS,
            });
        }
        per_pose.push((
            LaserPose {
                board_image: board_path.clone(),
                stripe_image: stripe_path.clone(),
                board_rms_px: pose.rms_px,
                board_plane: plane,
                points: got,
                rms_mm: 0.0,
                region_px: region.clone(),
            },
            start..all.len(),
        ));
    }
    let (plane, ratio) = tls_plane(&all).ok_or(InternalCalibError::DegenerateLaser {
        ratio: 0.0,
        min: MIN_PLANE_SPREAD_RATIO,
    })?;
    if ratio < MIN_PLANE_SPREAD_RATIO {
        return Err(InternalCalibError::DegenerateLaser {
            ratio,
            min: MIN_PLANE_SPREAD_RATIO,
        });
    }
    let dist: Vec<f64> = all.iter().map(|p| plane.distance(p)).collect();
    let rms = |d: &[f64]| (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt();
    let poses = per_pose
        .into_iter()
        .map(|(mut lp, range)| {
            lp.rms_mm = dist.get(range).map_or(0.0, rms);
            lp
        })
        .collect();
    Ok(LaserFit {
        plane,
        rms_mm: rms(&dist),
        max_mm: dist.iter().fold(0.0f64, |a, x| a.max(x.abs())),
        points: all.len(),
        poses,
    })
}

/// The board's plane in the camera frame, normal towards the camera.
fn board_plane(pose: &PlanarPose) -> Option<Plane> {
    let mut n = pose.normal();
    if n.dot(&pose.t) > 0.0 {
        n = -n;
    }
    Plane::through(n, pose.t)
}
