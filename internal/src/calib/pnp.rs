//! The pose of a planar target with a calibrated camera (the extrinsic part of Zhang's
//! method, seed 4.2 b-c "the extrinsic matrixes ... by using the Zhang's calibration
//! method"): homography of the undistorted, normalised points (Hartley-normalised
//! DLT), Zhang's Eq. 10 for `[r1 r2 t]`, then Levenberg-Marquardt on the pixel
//! reprojection error (6 parameters: Rodrigues vector, translation). For dot grids
//! with a known diameter the perspective bias of the blob centroids is removed with
//! the pose and the pose recomputed ([`DOT_BIAS_ROUNDS`] rounds), as
//! [`threadcam_host::calib::targets`] does for the camera step.
//!
//! Units: target mm, pixels, camera frame `X_c = R X_t + t` (mm).

use super::{CameraModel, numeric_jacobian};
use nalgebra::{DVector, Matrix3, Vector3};
use threadcam_host::calib::camera::{Intrinsics, Pose};
use threadcam_host::calib::detect::TargetSpec;
use threadcam_host::calib::homography::dlt;
use threadcam_host::calib::refine::{LmOptions, levenberg_marquardt};
use threadcam_host::calib::zhang::extrinsics;

/// Image points (px), model order.
pub type Points = Vec<(f64, f64)>;

/// Rounds of the dot-centroid bias correction.
pub const DOT_BIAS_ROUNDS: usize = 2;
/// Outline samples of a dot for the centroid bias.
pub const DOT_OUTLINE_SAMPLES: usize = 96;

/// A target pose and its fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarPose {
    /// The pose.
    pub pose: Pose,
    /// Rotation matrix of the pose.
    pub r: Matrix3<f64>,
    /// Translation (mm).
    pub t: Vector3<f64>,
    /// Reprojection RMS (px).
    pub rms_px: f64,
}

impl PlanarPose {
    /// Camera-frame point of target point `(x, y)`.
    pub fn point(&self, x: f64, y: f64) -> Vector3<f64> {
        self.r * Vector3::new(x, y, 0.0) + self.t
    }

    /// The target's plane (normal towards the camera's side is not enforced).
    pub fn normal(&self) -> Vector3<f64> {
        self.r.column(2).into_owned()
    }
}

fn pose_from(p: &DVector<f64>) -> Pose {
    Pose {
        rvec: [p[0], p[1], p[2]],
        t: [p[3], p[4], p[5]],
    }
}

/// Reprojection residuals (px) of `model` at pose `p` against `obs`.
fn residuals(
    cam: &CameraModel,
    model: &[(f64, f64)],
    obs: &[(f64, f64)],
    p: &DVector<f64>,
) -> Option<DVector<f64>> {
    let pose = pose_from(p);
    let r = pose.rotation();
    let t = Vector3::from(pose.t);
    let mut out = DVector::zeros(2 * model.len());
    for (k, (m, o)) in model.iter().zip(obs).enumerate() {
        let (u, v) = cam.project(&(r * Vector3::new(m.0, m.1, 0.0) + t))?;
        out[2 * k] = u - o.0;
        out[2 * k + 1] = v - o.1;
    }
    Some(out)
}

/// The pose of a planar target from its model points (mm) and observed pixels.
pub fn planar_pose(
    cam: &CameraModel,
    model: &[(f64, f64)],
    obs: &[(f64, f64)],
) -> Result<PlanarPose, &'static str> {
    if model.len() != obs.len() || model.len() < 4 {
        return Err("fewer than 4 points");
    }
    let norm: Vec<(f64, f64)> = obs
        .iter()
        .map(|&(u, v)| cam.ray(u, v).map(|r| (r.x, r.y)))
        .collect::<Option<_>>()
        .ok_or("a point cannot be undistorted")?;
    let h = dlt(model, &norm).ok_or("collinear or coincident points")?;
    let unit = Intrinsics {
        alpha: 1.0,
        beta: 1.0,
        gamma: 0.0,
        u0: 0.0,
        v0: 0.0,
    };
    let p0 = extrinsics(&unit, &h).ok_or("no rotation from the homography")?;
    let x0 = DVector::from_vec(vec![
        p0.rvec[0], p0.rvec[1], p0.rvec[2], p0.t[0], p0.t[1], p0.t[2],
    ]);
    let f = |p: &DVector<f64>| residuals(cam, model, obs, p);
    let res = levenberg_marquardt(
        f,
        |p| numeric_jacobian(&f, p, 1e-7),
        x0,
        &LmOptions {
            max_iterations: 100,
            ..LmOptions::default()
        },
    )
    .ok_or("the pose refinement failed")?;
    let pose = pose_from(&res.params);
    let rms_px = (res.residuals.norm_squared() / model.len() as f64).sqrt();
    if !rms_px.is_finite() || pose.t[2] <= 0.0 {
        return Err("the target lies behind the camera");
    }
    Ok(PlanarPose {
        pose,
        r: pose.rotation(),
        t: Vector3::from(pose.t),
        rms_px,
    })
}

/// Area centroid of a closed polygon (px).
fn polygon_centroid(p: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = p.len();
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let (x0, y0) = *p.get(k)?;
        let (x1, y1) = *p.get((k + 1) % n)?;
        let c = x0 * y1 - x1 * y0;
        a += c;
        cx += (x0 + x1) * c;
        cy += (y0 + y1) * c;
    }
    (a.abs() > 1e-12).then(|| (cx / (3.0 * a), cy / (3.0 * a)))
}

/// The pose of a detected target; for dots with a known diameter the blob centroids
/// are corrected for the perspective bias first (module doc). Returns the pose and
/// the (corrected) image points.
pub fn target_pose(
    cam: &CameraModel,
    spec: &TargetSpec,
    obs: &[(f64, f64)],
) -> Result<(PlanarPose, Points), &'static str> {
    let model = spec.model();
    let mut pose = planar_pose(cam, &model, obs)?;
    let mut used = obs.to_vec();
    if let TargetSpec::Dots {
        diameter_mm: Some(dia),
        ..
    } = spec
    {
        let rad = 0.5 * dia;
        for _ in 0..DOT_BIAS_ROUNDS {
            let bias: Option<Vec<(f64, f64)>> = model
                .iter()
                .map(|m| {
                    let c = cam.project(&pose.point(m.0, m.1))?;
                    let outline: Option<Vec<(f64, f64)>> = (0..DOT_OUTLINE_SAMPLES)
                        .map(|s| {
                            let a = std::f64::consts::TAU * s as f64 / DOT_OUTLINE_SAMPLES as f64;
                            cam.project(&pose.point(m.0 + rad * a.cos(), m.1 + rad * a.sin()))
                        })
                        .collect();
                    let g = polygon_centroid(&outline?)?;
                    Some((g.0 - c.0, g.1 - c.1))
                })
                .collect();
            let bias = bias.ok_or("a dot projects behind the camera")?;
            used = obs
                .iter()
                .zip(&bias)
                .map(|(o, b)| (o.0 - b.0, o.1 - b.1))
                .collect();
            pose = planar_pose(cam, &model, &used)?;
        }
    }
    Ok((pose, used))
}
